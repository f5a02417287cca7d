"""A laser target's readings simulated with known truth ([Yang2015]'s
set-up): a document (`metronet simulate laser-target`) whose `truth` table
says what the poses were."""

from __future__ import annotations

import math
from typing import Any, Dict

import numpy as np

from .. import target
from ..errors import InputError, Problem
from ..units import ARCSEC
from ..units import DEG as D


def simulate(poses: int = 20, seed: int = 1, delta_alpha_deg: float = 0.3, s_incl_deg: float = 0.005,
             s_spot_px: float = 0.1, s_theta_arcsec: float = 1.0, s_prism_mm: float = 0.01,
             focal_px: float = 800.0) -> Dict[str, Any]:
    """Laser-target readings with known truth: a pinhole camera of focal
    length `focal_px` behind the notch (its calibration grid over the sensor),
    the inclinometer's readings of each true attitude, the instrument's
    azimuth, and a reference prism 150 mm from the target for the calibration;
    every reading with its noise. The truth is in a table `truth`."""
    problems = [Problem(f"{v!r}: {why}", table="simulation", column=name) for name, v, ok, why in (
        ("poses", poses, isinstance(poses, int) and 2 <= poses <= 100_000, "2 to 100000 poses"),
        ("seed", seed, isinstance(seed, int) and seed >= 0, "a whole number of at least 0"),
        ("s_incl_deg", s_incl_deg, 0 <= s_incl_deg <= 1, "0 to 1 degree"),
        ("s_spot_px", s_spot_px, 0 <= s_spot_px <= 10, "0 to 10 pixels"),
        ("s_theta_arcsec", s_theta_arcsec, 0 <= s_theta_arcsec <= 100, "0 to 100 arc seconds"),
        ("s_prism_mm", s_prism_mm, 0 <= s_prism_mm <= 10, "0 to 10 mm")) if not ok]
    if problems:
        raise InputError("the laser-target simulation cannot be made", problems)
    rng = np.random.default_rng(seed)
    da = delta_alpha_deg * D
    cx, cy = 320.0, 240.0
    grid = [(x, y) for y in np.arange(0, 481, 20.0) for x in np.arange(0, 641, 20.0)]
    calibration = [{"x_px": x, "y_px": y, "mu_deg": math.degrees(math.atan((x - cx) / focal_px)),
                    "nu_deg": math.degrees(math.atan((y - cy) / focal_px))} for x, y in grid]
    offset = np.array([150.0, -40.0, 60.0])
    readings, truth = [], []
    for i in range(poses):
        pitch, roll = rng.uniform(-10, 10) * D, rng.uniform(-10, 10) * D
        pos = np.array([rng.uniform(20e3, 60e3), rng.uniform(-20e3, 20e3), rng.uniform(-2e3, 2e3)])
        beam = pos / np.linalg.norm(pos)
        hz = math.atan2(beam[1], beam[0])
        theta = hz - math.pi / 2
        # Face the instrument within the camera's field of view.
        for _ in range(100):
            yaw = theta + rng.uniform(-5, 5) * D
            r = target.attitude(yaw, pitch, roll)
            b = r.T @ beam
            mu0, nu0 = math.atan(b[0] / b[1]), math.atan(b[2] / b[1])
            mu = mu0 - da
            x, y = cx + focal_px * math.tan(mu), cy + focal_px * math.tan(nu0)
            if b[1] > 0 and 10 < x < 630 and 10 < y < 470:
                break
        incl_x = math.asin(-r[2, 0]) + s_incl_deg * D * rng.standard_normal()
        incl_y = math.asin(r[2, 1]) + s_incl_deg * D * rng.standard_normal()
        prism = pos + r @ offset
        noisy = lambda v: v + s_prism_mm * rng.standard_normal(3)  # noqa: E731
        t_n, p_n = noisy(pos), noisy(prism)
        readings.append({"id": f"R{i + 1:02d}", "theta_deg": math.degrees(hz + s_theta_arcsec * ARCSEC *
                                                                           rng.standard_normal()),
                         "incl_x_deg": math.degrees(incl_x), "incl_y_deg": math.degrees(incl_y),
                         "spot_x_px": x + s_spot_px * rng.standard_normal(),
                         "spot_y_px": y + s_spot_px * rng.standard_normal(),
                         **{f"target_{a}_mm": t_n[k] for k, a in enumerate("xyz")},
                         **{f"prism_{a}_mm": p_n[k] for k, a in enumerate("xyz")}})
        truth.append({"id": f"R{i + 1:02d}", "yaw_deg": math.degrees(yaw), "pitch_deg": math.degrees(pitch),
                      "roll_deg": math.degrees(roll)})
    return {"calibration": calibration, "readings": readings,
            "settings": {"calibrate": True, "s_incl_deg": s_incl_deg, "s_spot_px": s_spot_px,
                         "s_theta_arcsec": s_theta_arcsec, "s_prism_mm": s_prism_mm},
            "truth": truth + [{"id": "delta_alpha", "yaw_deg": delta_alpha_deg}]}
