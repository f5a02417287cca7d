"""Arrays from the API's arguments: real numbers only (a complex array would
lose its imaginary part, an object array is not numbers), each refused with
the argument's name."""

from __future__ import annotations

from typing import Any

import numpy as np


def real(value: Any, name: str) -> np.ndarray:
    """`value` as an array of float64, or TypeError naming the argument."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    if np.iscomplexobj(value):
        raise TypeError(f"{name}: complex values (their imaginary part would be dropped)")
    a = np.asarray(value)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{name}: expected numbers, got {'true/false' if a.dtype == np.bool_ else a.dtype}")
    return a.astype(float, copy=False)
