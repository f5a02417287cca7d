"""Seven-parameter Helmert transformations in both sign conventions, and
their conversion to and from a similarity (formulas in
rust/core/src/helmert.rs; conventions in rust/core/src/conventions.rs).

The convention is a required argument, as PROJ insists: ``position_vector``
(EPSG 9606) or ``coordinate_frame`` (EPSG 9607)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from . import _core
from .transform import Transformation

#: The two conventions, as the core names them.
CONVENTIONS = tuple(name for name, _ in _core.helmert_conventions())


@dataclass(frozen=True)
class Helmert:
    """Translation (length unit of the points), rotations rx, ry, rz in
    radians, scale difference in ppm."""

    translation: np.ndarray
    rotation_rad: np.ndarray
    ds_ppm: float
    convention: str
    #: True: the exact rotation matrix; False: EPSG's small-angle matrix
    exact: bool = False

    def forward(self) -> Transformation:
        """The transformation these parameters define: a similarity when exact,
        otherwise the small-angle matrix (not orthonormal) as an affine map."""
        scale, m, t = _core.helmert_forward(
            np.asarray(self.translation, float), np.asarray(self.rotation_rad, float),
            float(self.ds_ppm), self.convention, bool(self.exact),
        )
        if self.exact:
            return Transformation("similarity", scale * m, t, scale=scale, rotation=m)
        return Transformation("affine", scale * m, t, scale=scale)

    def apply(self, points, pivot: Optional[np.ndarray] = None) -> np.ndarray:
        """Transform (N, 3) points; with `pivot` the Molodensky-Badekas form
        (EPSG 9636) `X' = s R (X - p) + p + T`."""
        pts = np.atleast_2d(np.asarray(points, float))
        p = np.zeros(3) if pivot is None else np.asarray(pivot, float)
        return self.forward().apply(pts - p)[0] + p

    def at_epoch(self, rates: Helmert, t0: float, t: float) -> Helmert:
        """The parameters at epoch `t` from their rates per year (EPSG 1053/1056):
        every parameter P(t) = P + dP (t - t0)."""
        dt = t - t0
        return replace(
            self,
            translation=np.asarray(self.translation, float) + dt * np.asarray(rates.translation, float),
            rotation_rad=np.asarray(self.rotation_rad, float) + dt * np.asarray(rates.rotation_rad, float),
            ds_ppm=self.ds_ppm + dt * rates.ds_ppm,
        )

    @classmethod
    def inverse(cls, transformation: Transformation, convention: str, exact: bool = True) -> Helmert:
        """Helmert parameters of a rigid or similarity transformation
        (for example a fitted one)."""
        if transformation.rotation is None:
            raise ValueError("Helmert parameters need a rotation: fit a rigid or similarity model")
        t, r, ds = _core.helmert_inverse(
            float(transformation.scale), np.asarray(transformation.rotation, float),
            np.asarray(transformation.translation, float), convention, bool(exact),
        )
        return cls(t, r, ds, convention, exact)
