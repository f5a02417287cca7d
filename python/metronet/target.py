"""Laser-target pose ([Yang2015]): yaw, pitch and roll of a laser target
from its dual-axis inclinometer, the beam's angles in its camera frame (a
spot centre mapped through a calibration table) and the instrument's azimuth;
the camera-to-target offset delta_alpha; first-order and Monte Carlo
uncertainty. Angles in radians; vectorised over numpy arrays.

Conventions (rust/core/src/conventions.rs): R = Rz(yaw) Rx(pitch) Ry(roll)
maps target to instrument frame; the inclinometer reads incl_x = gamma' and
incl_y = beta'; theta is the beam's azimuth as eq. (4) takes it
(`theta_from_hz`).
"""

from __future__ import annotations

import math
from typing import Dict, Tuple

import numpy as np

from . import _core
from .arrays import real
from .errors import InputError
from .io.schema import POSE

#: The inclinometer's range ([Yang2015]'s DA-A45: +-15 degrees), radians: the
#: laser-target document's default (the core's).
INCLINOMETER_RANGE = math.radians(POSE.setting("inclinometer_range_deg").default)


def _cols(**arrays) -> Tuple[np.ndarray, ...]:
    """The arguments, named, broadcast to one shape and flattened; then the shape."""
    b = np.broadcast_arrays(*[real(a, name) for name, a in arrays.items()])
    return tuple(np.ascontiguousarray(x).ravel() for x in b) + (b[0].shape,)


def _columns(**named) -> Tuple[np.ndarray, ...]:
    """Like `_cols`, but a single value stays a one-element column (the core
    broadcasts it) instead of being copied to the full length."""
    arrays = [real(a, name) for name, a in named.items()]
    shape = np.broadcast_shapes(*[a.shape for a in arrays])
    out = [a.ravel() if a.size == 1 else np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in arrays]
    return tuple(out) + (shape,)


def theta_from_hz(hz):
    """Eq. (4)'s theta from the instrument's horizontal angle to the target
    (counter-clockwise from its +x axis, as the data model has it)."""
    return np.asarray(hz, dtype=float) - math.pi / 2


def attitude(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """The attitude matrix R = Rz(yaw) Rx(pitch) Ry(roll), target to
    instrument frame ([Yang2015] eq. 7)."""
    return _core.target_attitude(float(yaw), float(pitch), float(roll))


def pitch_roll(incl_x, incl_y, range_rad: float = INCLINOMETER_RANGE):
    """Pitch and roll from the inclinometer's x (gamma') and y (beta')
    readings, eq. (1). Raises InputError for readings outside the range or
    with |sin(incl_x)| >= cos(incl_y), listing them."""
    x, y, shape = _cols(incl_x=incl_x, incl_y=incl_y)
    p, r = _core.target_pitch_roll(x, y, float(range_rad))
    return p.reshape(shape), r.reshape(shape)


def yaw(theta, mu, nu, pitch, roll, delta_alpha=0.0):
    """Yaw, eqs. (4) and (8)."""
    *cols, shape = _cols(theta=theta, mu=mu, nu=nu, pitch=pitch, roll=roll, delta_alpha=delta_alpha)
    return _core.target_yaw(*cols).reshape(shape)


def roll_std(incl_x, incl_y, s_incl):
    """Roll standard deviation, eq. (9)."""
    *cols, shape = _cols(incl_x=incl_x, incl_y=incl_y, s_incl=s_incl)
    return _core.target_roll_std(*cols).reshape(shape)


def yaw_std(mu, nu, pitch, roll, *, s_mu, s_nu, s_pitch, s_roll, s_delta_alpha=0.0, s_theta=0.0, delta_alpha=0.0):
    """Yaw standard deviation, eq. (10) (independent sigmas, the paper's form)."""
    *cols, shape = _cols(mu=mu, nu=nu, pitch=pitch, roll=roll, delta_alpha=delta_alpha, s_pitch=s_pitch, s_roll=s_roll,
                         s_mu=s_mu, s_nu=s_nu, s_delta_alpha=s_delta_alpha, s_theta=s_theta)
    return _core.target_yaw_std(np.column_stack(cols)).reshape(shape)


def poses(theta, mu, nu, incl_x, incl_y, *, s_incl, s_mu, s_nu, s_delta_alpha=0.0, s_theta=0.0,
          delta_alpha=0.0, range_rad: float = INCLINOMETER_RANGE) -> Dict[str, np.ndarray]:
    """Yaw, pitch, roll and their standard deviations (eqs. 1, 8, 9, 10) in
    one pass, for arrays of readings (broadcast): keys yaw, pitch, roll,
    s_yaw, s_pitch, s_roll. By eq. (1) the pitch is the inclinometer's y
    reading and s_pitch its sigma: those two are read-only views of incl_y
    and s_incl. Raises InputError listing readings outside the inclinometer's
    range or that no attitude can give."""
    *cols, shape = _columns(theta=theta, mu=mu, nu=nu, incl_x=incl_x, incl_y=incl_y, delta_alpha=delta_alpha,
                            s_incl=s_incl, s_mu=s_mu, s_nu=s_nu, s_delta_alpha=s_delta_alpha, s_theta=s_theta)
    yaw, roll, s_yaw, s_roll = (c.reshape(shape) for c in _core.target_poses(list(cols), float(range_rad)))
    pitch, s_pitch = (np.broadcast_to(np.asarray(a, dtype=float), shape) for a in (incl_y, s_incl))
    return {"yaw": yaw, "pitch": pitch, "roll": roll, "s_yaw": s_yaw, "s_pitch": s_pitch, "s_roll": s_roll}


def trig_kernels() -> str:
    """The trigonometric kernels `poses` runs on this machine: glibc's vector
    math library (AVX-512 or AVX2) where the CPU and glibc have it, else
    std's scalar functions."""
    return _core.target_trig()


def monte_carlo(theta, mu, nu, incl_x, incl_y, *, s_incl, s_mu, s_nu, s_delta_alpha=0.0, s_theta=0.0,
                delta_alpha=0.0, samples: int = 100_000, seed: int = 1,
                range_rad: float = INCLINOMETER_RANGE) -> Dict[str, float]:
    """Standard deviations of yaw, pitch and roll of one pose by Monte Carlo
    (the inputs perturbed by their sigmas, both inclinometer axes). A
    reading `poses` refuses is refused here too (InputError)."""
    for name, v in (("samples", samples), ("seed", seed)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (1 if name == "samples" else 0):
            raise ValueError(f"{name}: expected a whole number of at least {1 if name == 'samples' else 0}, "
                             f"got {v!r}")
    values = [float(real(v, name)) for name, v in (("theta", theta), ("mu", mu), ("nu", nu), ("incl_x", incl_x),
                                                      ("incl_y", incl_y), ("delta_alpha", delta_alpha))]
    s = [float(real(v, name)) for name, v in (("s_incl", s_incl), ("s_mu", s_mu), ("s_nu", s_nu),
                                                 ("s_delta_alpha", s_delta_alpha), ("s_theta", s_theta))]
    a, b, g = _core.target_monte_carlo(*values, s, int(samples), int(seed), float(range_rad))
    return {"yaw": a, "pitch": b, "roll": g}


def spot_centre(frame, *, threshold_sigmas: float = 6.0, saturation: float = math.inf, min_pixels: int = 10):
    """The laser spot's centre (x, y) in pixels of a camera frame (a 2-D
    array, or a .npy or image file); refused with the reason (InputError) if
    saturated, clipped by the frame's edge or smaller than `min_pixels`."""
    if isinstance(frame, (str, bytes)) or hasattr(frame, "__fspath__"):
        frame = read_frame(frame)
    f = np.ascontiguousarray(real(frame, "frame"))
    if f.ndim != 2:
        raise ValueError(f"a camera frame is a 2-D array, got shape {f.shape}")
    return _core.target_spot_centre(f, float(threshold_sigmas), float(saturation), int(min_pixels))


def read_frame(path) -> np.ndarray:
    """A camera frame from a .npy file, or an image file (needs Pillow)."""
    from pathlib import Path

    from .errors import InputError

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such camera frame")
    if p.suffix.lower() == ".npy":
        try:
            frame = np.load(p, allow_pickle=False)
        except (ValueError, OSError, EOFError) as e:
            raise InputError(f"{p}: not a readable .npy array of numbers ({e})") from None
        if frame.ndim != 2 or frame.dtype.kind not in "fiu":
            raise InputError(f"{p}: a camera frame is a 2-D array of numbers, this is {frame.ndim}-D of "
                             f"{frame.dtype}")
        return frame
    try:
        from PIL import Image
    except ImportError:
        raise InputError(f"{p}: reading image files needs Pillow: pip install pillow") from None
    try:
        with Image.open(p) as im:
            return np.asarray(im.convert("F") if im.mode not in ("I;16", "I", "F", "L") else im, dtype=float)
    except OSError as e:
        raise InputError(f"{p}: not a readable image ({e})") from None


class CalibrationMap:
    """The camera's look-up table from spot centre (px) to (mu, nu) (rad):
    bicubic on a regular grid, a thin-plate spline on scattered points; no
    extrapolation."""

    def __init__(self, x_px, y_px, mu, nu):
        table = np.column_stack([real(v, name).ravel() for name, v in (("x_px", x_px), ("y_px", y_px), ("mu", mu),
                                                                          ("nu", nu))])
        self._core = _core.CalibrationMap(np.ascontiguousarray(table))

    @property
    def kind(self) -> str:
        return self._core.kind

    def __call__(self, x, y):
        xs, ys, shape = _cols(x=x, y=y)
        mu, nu = self._core.map(xs, ys)
        return mu.reshape(shape), nu.reshape(shape)

    def sigma(self, x, y, s_spot: float, step: float = 0.5):
        """Standard deviations of (mu, nu) for a spot-centre sigma `s_spot` (px),
        from the map's local derivatives."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        mx1, nx1 = self(x + step, y)
        mx0, nx0 = self(x - step, y)
        my1, ny1 = self(x, y + step)
        my0, ny0 = self(x, y - step)
        d = 2 * step
        s_mu = s_spot * np.hypot((mx1 - mx0) / d, (my1 - my0) / d)
        s_nu = s_spot * np.hypot((nx1 - nx0) / d, (ny1 - ny0) / d)
        return s_mu, s_nu


def calibrate_offset(theta, mu, nu, pitch, roll, target_mm, prism_mm, sigma_mm: float) -> Dict:
    """delta_alpha and the reference prism's offset in the target frame from
    poses of the target with the prism (eqs. 5-6), jointly by least squares
    with their covariance (order: delta_alpha, p_x, p_y, p_z); `per_pose` is
    the paper's back-calculation for that offset."""
    *cols, _ = _cols(theta=theta, mu=mu, nu=nu, pitch=pitch, roll=roll)
    points = []
    for name, a in (("target_mm", target_mm), ("prism_mm", prism_mm)):
        a = real(a, name)
        if a.ndim != 2 or a.shape != (len(cols[0]), 3):
            raise ValueError(f"{name}: expected an ({len(cols[0])}, 3) array (a point a pose), got shape {a.shape}")
        points.append(a)
    sigma = float(real(sigma_mm, "sigma_mm"))
    if not (math.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma_mm: {sigma_mm!r} is no standard deviation (finite and greater than 0)")
    poses = np.column_stack(cols + points)
    return _core.target_calibrate_offset(np.ascontiguousarray(poses), sigma)
