"""Station transformation: best fit of `target = S @ source + T` between two
point sets measured in two instrument frames.

Models: ``rigid`` (6 parameters), ``similarity`` (7), ``affine`` (12).
Methods: ``ls`` (errors in the target, unit weights), ``wls`` (errors in the
target, weighted), ``wtls`` (errors in both frames, full 3x3 covariance per
point: the errors-in-variables solution of [LiZhaoLin2015], solved rigorously).
Coordinates in millimetres, covariances in mm^2, angles in radians.
Conventions: rust/core/src/conventions.rs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import _core
from .arrays import real
from .errors import InputError, Problem
from .io.schema import TRANSFORM

#: The models and methods, as the core names them.
MODELS = TRANSFORM.setting("model").choices
METHODS = TRANSFORM.setting("method").choices


def _points(a, name: str) -> np.ndarray:
    arr = real(a, name)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected an (N, 3) array, got shape {arr.shape}")
    return arr


def _sigmas(sigma, name: str) -> np.ndarray:
    """(N, 3) standard deviations, each finite and greater than 0."""
    s = _points(sigma, name)
    bad = np.flatnonzero(~(np.isfinite(s) & (s > 0)).all(axis=1))
    if len(bad):
        raise InputError(f"{name}: {len(bad)} point(s) with standard deviations not finite and greater than 0",
                         [Problem("not a standard deviation: " + ", ".join(f"{v:g}" for v in s[i]),
                                  table=name, index=int(i)) for i in bad[:20]])
    return s


def covariance_from_sigma(sigma, name: str = "sigma") -> np.ndarray:
    """(N, 3) standard deviations to (N, 3, 3) diagonal covariances; each
    must be finite and greater than 0."""
    s = _sigmas(sigma, name)
    cov = np.zeros((len(s), 3, 3))
    idx = np.arange(3)
    cov[:, idx, idx] = s**2
    return cov


def _covariance(cov, sigma, n: int, name: str) -> Optional[np.ndarray]:
    """Covariances as the core takes them: (N, 3, 3), or (N, 3) standard
    deviations (the core makes their diagonal covariances)."""
    if cov is not None and sigma is not None:
        raise ValueError(f"give {name}_cov or {name}_sigma, not both")
    if sigma is not None:
        s = _sigmas(sigma, f"{name}_sigma")
        if s.shape != (n, 3):
            raise ValueError(f"{name}_sigma: expected shape ({n}, 3), got {s.shape}")
        return s
    if cov is None:
        return None
    c = real(cov, f"{name}_cov")
    if c.shape != (n, 3, 3):
        raise ValueError(f"{name}_cov: expected shape ({n}, 3, 3), got {c.shape}")
    return c


@dataclass(frozen=True)
class Transformation:
    """`target = matrix @ source + translation`, with the covariance of the
    parameters in the order of `parameter_names` (rotations as a
    left-perturbation rotation vector in radians)."""

    model: str
    matrix: np.ndarray
    translation: np.ndarray
    scale: float = 1.0
    rotation: Optional[np.ndarray] = None
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    parameter_names: Tuple[str, ...] = ()

    def apply(self, points, cov=None) -> Tuple[np.ndarray, np.ndarray]:
        """Carry source-frame points (N, 3) into the target frame; returns the
        points and their (N, 3, 3) covariance from the parameters and, if given,
        from the points' own covariance `cov` (first-order propagation)."""
        pts = _points(points, "points")
        pc = _covariance(cov, None, len(pts), "points")
        base = self.matrix if self.rotation is None else self.rotation
        # An empty covariance: the parameters taken as exact.
        return _core.apply_transform(
            self.model, np.ascontiguousarray(base, dtype=float),
            np.ascontiguousarray(self.translation, dtype=float), float(self.scale),
            np.ascontiguousarray(self.covariance, dtype=float).reshape(self.covariance.shape or (0, 0)), pts, pc,
        )


class TransformFit:
    """The result of `fit_transform`. Arrays are converted from the core's
    result when first read."""

    __slots__ = ("_core", "_cache")

    def __init__(self, core):
        self._core = core
        self._cache = {}

    def _get(self, name):
        if name not in self._cache:
            self._cache[name] = getattr(self._core, name)
        return self._cache[name]

    @property
    def model(self) -> str:
        """"rigid", "similarity" or "affine"."""
        return self._core.model

    @property
    def method(self) -> str:
        """"ls", "wls" or "wtls"."""
        return self._core.method

    @property
    def matrix(self) -> np.ndarray:
        """S of target = S @ source + T, (3, 3)."""
        return self._get("matrix")

    @property
    def translation(self) -> np.ndarray:
        """T, (3,), mm."""
        return self._get("translation")

    @property
    def scale(self) -> float:
        """s; 1 for rigid, cbrt(det S) for affine."""
        return self._core.scale

    @property
    def rotation(self) -> Optional[np.ndarray]:
        """R for rigid and similarity, else None."""
        return self._get("rotation")

    @property
    def covariance(self) -> np.ndarray:
        """Parameter covariance in the order of `parameter_names`: a posteriori
        (scaled by sigma0^2), a priori when dof = 0."""
        return self._get("covariance")

    @property
    def sigma0(self) -> Optional[float]:
        """A-posteriori standard deviation of unit weight; None when dof = 0."""
        return self._core.sigma0

    @property
    def dof(self) -> int:
        """Degrees of freedom, 3N minus the number of parameters."""
        return self._core.dof

    @property
    def cost(self) -> float:
        """Weighted sum of squared residuals."""
        return self._core.cost

    @property
    def residual_source(self) -> np.ndarray:
        """Measured minus adjusted source points, (N, 3); zero where the source is exact (ls, wls)."""
        return self._get("residual_source")

    @property
    def residual_target(self) -> np.ndarray:
        """Measured minus adjusted target points, (N, 3)."""
        return self._get("residual_target")

    @property
    def report(self) -> Dict[str, Any]:
        """The solver's report: termination, iterations, usable, message,
        brief, cost_history."""
        return self._get("report")

    @property
    def global_test(self) -> Optional[Dict[str, Any]]:
        """The chi-square test of the weighted sum of squares with its
        degrees of freedom at the confidence: chi2, lower, upper, passed
        (None when dof = 0). It says whether the stated uncertainties fit the
        residuals; with unit weights (no sigmas) it tests 1 mm."""
        return self._get("global_test")

    @property
    def iterations(self) -> int:
        """Gauss-Newton iterations."""
        return self.report["iterations"]

    @property
    def termination(self) -> str:
        """"converged", "no_further_decrease", "line_search_failed" or "max_iterations"."""
        return self.report["termination"]

    @property
    def converged(self) -> bool:
        """True for a usable termination."""
        return self.report["usable"]

    @property
    def parameter_names(self) -> Tuple[str, ...]:
        return tuple(self._core.parameter_names)

    @property
    def kept(self) -> List[int]:
        """Indices of the input points the fit uses: all of them, less those
        data snooping rejected; the residuals are of these, in this order."""
        return self._core.kept

    @property
    def rejected(self) -> List[Dict[str, Any]]:
        """Points rejected by data snooping, in order: index, statistic, critical, round."""
        return [dict(zip(("index", "statistic", "critical", "round"), r)) for r in self._core.rejected]

    @property
    def point_statistic(self) -> List[Optional[float]]:
        """Per kept point, its outlier statistic: with snooping the one its test
        used (`test`), without it the chi-square form r^T Q_r^-1 r (3 dof under
        the stated weights); None where the fit leaves the point unchecked."""
        return self._core.point_statistic

    @property
    def test(self) -> Optional[str]:
        """The snooping test used: "chi2(3)" or "F(3, dof-3)" (None without snooping)."""
        return self._core.test

    @property
    def critical(self) -> Optional[float]:
        """The critical value of the snooping test (None without snooping)."""
        return self._core.critical

    @property
    def point_redundancy(self) -> List[float]:
        """Per kept point, its share of the degrees of freedom."""
        return self._core.point_redundancy

    @property
    def transformation(self) -> Transformation:
        if "transformation" not in self._cache:
            self._cache["transformation"] = Transformation(
                model=self.model, matrix=self.matrix, translation=self.translation, scale=self.scale,
                rotation=self.rotation, covariance=self.covariance, parameter_names=self.parameter_names)
        return self._cache["transformation"]

    def apply(self, points, cov=None) -> Tuple[np.ndarray, np.ndarray]:
        """Carry source-frame points into the target frame (see `Transformation.apply`)."""
        return self.transformation.apply(points, cov)

    def __repr__(self) -> str:
        return (f"TransformFit(model={self.model!r}, method={self.method!r}, sigma0={self.sigma0}, "
                f"dof={self.dof}, iterations={self.iterations}, termination={self.termination!r})")


def _settings(given: Dict[str, Any]):
    """Keyword arguments (None: not given) as the core's settings pairs."""
    return [(k, v) for k, v in given.items() if v is not None]


def _arguments(e: InputError, pairs) -> InputError:
    """A core settings problem placed at its keyword argument."""
    return e.relocated(lambda p: Problem(p.message, table="arguments", column=pairs[p.index][0])
                       if p.table == "settings" and p.index is not None else p, "invalid arguments")


def fit_transform(
    source,
    target,
    *,
    model: Optional[str] = None,
    method: Optional[str] = None,
    source_cov=None,
    target_cov=None,
    source_sigma=None,
    target_sigma=None,
    max_iterations: Optional[int] = None,
    tolerance: Optional[float] = None,
    snooping: Optional[bool] = None,
    significance: Optional[float] = None,
    max_rejections: Optional[int] = None,
    confidence: Optional[float] = None,
) -> TransformFit:
    """Fit `target = S @ source + T` to matched (N, 3) point arrays.

    Uncertainties per point, on either side, as (N, 3, 3) covariances or
    (N, 3) standard deviations; a side without them gets unit weights
    (sigma = 1 mm). ``ls`` ignores them, ``wls`` uses the target's only.
    Settings left None take the core's defaults (`TRANSFORM.settings`:
    similarity by wtls). With `snooping`, the common point that fits worst
    is removed while its test fails at `significance` (Baarda's test of the
    point's misclosure: chi-square(3) when every side the method weights has
    stated uncertainties, else F(3, dof - 3) with the variance factor of the
    other points), at most `max_rejections`; see `kept` and `rejected`.
    Raises `UndeterminedError` when the points cannot fix the model (too few,
    collinear, coplanar for affine) and `InputError` for unusable values.
    """
    src, tgt = _points(source, "source"), _points(target, "target")
    cs = _covariance(source_cov, source_sigma, len(src), "source")
    ct = _covariance(target_cov, target_sigma, len(src), "target")
    pairs = _settings({"model": model, "method": method, "max_iterations": max_iterations,
                       "tolerance": tolerance, "snooping": snooping, "significance": significance,
                       "max_rejections": max_rejections, "confidence": confidence})
    try:
        return TransformFit(_core.fit_transform(src, tgt, cs, ct, pairs))
    except InputError as e:
        if any(p.table == "settings" for p in e.problems):
            raise _arguments(e, pairs) from None
        raise


@dataclass(frozen=True)
class IndirectFit:
    """The result of `fit_affine_indirect`."""

    matrix: np.ndarray
    translation: np.ndarray
    sigma0: Optional[float]
    cost: float
    residual_source: np.ndarray
    residual_target: np.ndarray
    iterations: int
    converged: bool


def fit_affine_indirect(
    source, target, source_cov, target_cov, *, max_iterations: int = 100, tolerance: float = 1e-10
) -> IndirectFit:
    """[LiZhaoLin2015]'s own iteration, eqs. (5)-(8), for the affine model with
    errors on the source coordinates. Dense in N: kept for comparison with
    `fit_transform(model="affine", method="wtls")`, which gives the same
    answer in time linear in N."""
    src, tgt = _points(source, "source"), _points(target, "target")
    cs = _covariance(source_cov, None, len(src), "source")
    ct = _covariance(target_cov, None, len(src), "target")
    d = _core.fit_affine_indirect(src, tgt, cs, ct, int(max_iterations), float(tolerance))
    report = d.pop("report")
    return IndirectFit(**d, iterations=report["iterations"], converged=report["usable"])
