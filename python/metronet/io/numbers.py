"""How numbers are shown in results workbooks and reports, stated once:
mm to 4 decimals, angles in arcsec to 2 and degrees to 6 (0.0036"), ppm to
3, normalised residuals and redundancy numbers to 2, sigma0 to 3; other
numbers to at least 3 decimals, trailing zeros beyond them dropped (never
E-notation)."""

from __future__ import annotations

import math
from typing import Any, Optional

#: Decimals by a column's unit ("corr": a correlation coefficient).
BY_UNIT = {"mm": 4, "deg": 6, "arcsec": 2, "ppm": 3, "px": 2, "m": 6, "gon": 5, "corr": 3}
#: Other numbers: this many decimals at least, and at most this many more.
PLAIN, MORE = 3, 6


def decimals(name: str, unit: str) -> Optional[int]:
    """The decimals a column (or a record's field) of `name` in `unit` is
    shown with; None: by the plain rule."""
    if name == "sigma0" or name.startswith("sigma0_"):
        return 3
    if name.startswith(("w_", "r_")) or name in ("w", "r", "redundancy", "critical_w", "rms_w"):
        return 2
    return BY_UNIT.get(unit)


def excel_format(name: str, unit: str) -> Optional[str]:
    """The Excel number format of a column: its decimals, or None (the
    plain rule is `plain_excel`, for record fields)."""
    d = decimals(name, unit)
    return None if d is None else "0." + "0" * d


#: The plain rule as an Excel number format.
PLAIN_EXCEL = "0." + "0" * PLAIN + "#" * MORE


def text(value: Any, name: str = "", unit: str = "") -> str:
    """A value as a report shows it: numbers by the rules above, whole
    numbers as such, None as empty, lists item by item."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        d = decimals(name, unit)
        if d is not None:
            return f"{value:.{d}f}"
        shown = f"{value:.{PLAIN + MORE}f}".rstrip("0")
        head, _, tail = shown.partition(".")
        return f"{head}.{tail.ljust(PLAIN, '0')}"
    if isinstance(value, (list, tuple)):
        return ", ".join(text(v, name, unit) for v in value)
    return str(value)
