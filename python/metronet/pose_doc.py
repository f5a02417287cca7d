"""The laser-target document (DATAMODEL.md, `metronet pose`): readings to
poses with their standard deviations, the camera offset calibration, and a
simulator of readings with known truth."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

from . import target
from .errors import InputError, Problem
from .tables import Document

D = math.pi / 180
ARCSEC = D / 3600


def run(doc: Document) -> Dict[str, Any]:
    s = doc.settings
    readings = doc.tables["readings"]
    problems: List[Problem] = []
    cal_rows = doc.tables["calibration"]
    cmap = None
    if cal_rows:
        try:
            cmap = target.CalibrationMap(*[[r.values[c] for r in cal_rows] for c in ("x_px", "y_px")],
                                         *[[r.values[c] * D for r in cal_rows] for c in ("mu_deg", "nu_deg")])
        except InputError as e:
            raise InputError(f"{doc.file}: table 'calibration': the calibration cannot be used",
                             [Problem(p.message, file=doc.file, table="calibration",
                                      row=cal_rows[p.index].row if p.index is not None else None)
                              for p in e.problems]) from None
    mu = np.zeros(len(readings))
    nu = np.zeros(len(readings))
    s_mu = np.full(len(readings), s["s_mapping_deg"] * D)
    s_nu = s_mu.copy()
    for i, rec in enumerate(readings):
        v = rec.values
        spot = None
        if v.get("mu_deg") is not None and v.get("nu_deg") is not None:
            mu[i], nu[i] = v["mu_deg"] * D, v["nu_deg"] * D
            continue
        if v.get("image"):
            try:
                spot = target.spot_centre(Path(doc.file).parent / v["image"])
            except InputError as e:
                reason = "; ".join(p.message for p in e.problems) or str(e)
                problems.append(doc.problem("readings", rec, "image", reason))
                continue
        elif v.get("spot_x_px") is not None and v.get("spot_y_px") is not None:
            spot = (v["spot_x_px"], v["spot_y_px"])
        else:
            problems.append(doc.problem("readings", rec, None, "no beam angles: give spot_x_px and spot_y_px, an "
                                        "image, or mu_deg and nu_deg"))
            continue
        if cmap is None:
            problems.append(doc.problem("readings", rec, "spot_x_px", "a spot needs the 'calibration' table"))
            continue
        try:
            m, n = cmap(*spot)
            sm, sn = cmap.sigma(*spot, s["s_spot_px"])
        except InputError as e:
            problems.append(doc.problem("readings", rec, "spot_x_px", e.problems[0].message if e.problems else str(e)))
            continue
        mu[i], nu[i] = m, n
        s_mu[i] = math.hypot(sm, s_mu[i])
        s_nu[i] = math.hypot(sn, s_nu[i])
    incl_x = np.array([r.values["incl_x_deg"] for r in readings]) * D
    incl_y = np.array([r.values["incl_y_deg"] for r in readings]) * D
    try:
        pitch, roll = target.pitch_roll(incl_x, incl_y, s["inclinometer_range_deg"] * D)
    except InputError as e:
        problems += [doc.problem("readings", readings[p.index], "incl_x_deg", p.message) for p in e.problems]
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the pose document", problems)
    theta = target.theta_from_hz(np.array([r.values["theta_deg"] for r in readings]) * D)

    delta_alpha, s_da = s["delta_alpha_deg"] * D, s["s_delta_alpha_deg"] * D
    calibration = None
    if s["calibrate"]:
        cols = [f"{w}_{a}_mm" for w in ("target", "prism") for a in "xyz"]
        with_prism = [i for i, r in enumerate(readings) if all(r.values.get(c) is not None for c in cols)]
        if len(with_prism) < 2:
            raise InputError(f"{doc.file}: calibrate = true needs at least 2 readings with target_*_mm and "
                             f"prism_*_mm; {len(with_prism)} given")
        idx = np.array(with_prism)
        tgt = np.array([[readings[i].values[f"target_{a}_mm"] for a in "xyz"] for i in idx])
        prm = np.array([[readings[i].values[f"prism_{a}_mm"] for a in "xyz"] for i in idx])
        cal = target.calibrate_offset(theta[idx], mu[idx], nu[idx], pitch[idx], roll[idx], tgt, prm,
                                      s["s_prism_mm"])
        delta_alpha, s_da = cal["delta_alpha"], math.sqrt(cal["covariance"][0][0])
        calibration = {"delta_alpha_deg": delta_alpha / D, "s_delta_alpha_deg": s_da / D,
                       "prism_offset_mm": cal["prism_offset_mm"], "sigma0": cal["sigma0"],
                       "per_pose_delta_alpha_deg": (np.asarray(cal["per_pose"]) / D).tolist(),
                       "per_pose_mean_deg": float(np.mean(cal["per_pose"]) / D),
                       "readings": [readings[i].values["id"] for i in idx]}
    p = target.poses(theta, mu, nu, incl_x, incl_y, s_incl=s["s_incl_deg"] * D, s_mu=s_mu, s_nu=s_nu,
                     s_delta_alpha=s_da, s_theta=s["s_theta_arcsec"] * ARCSEC, delta_alpha=delta_alpha,
                     range_rad=s["inclinometer_range_deg"] * D)
    out = {
        "readings": [{"id": r.values["id"], **{f"{k}_deg": float(p[k][i] / D) for k in ("yaw", "pitch", "roll")},
                      **{f"s_{k}_deg": float(p[f"s_{k}"][i] / D) for k in ("yaw", "pitch", "roll")},
                      "mu_deg": float(mu[i] / D), "nu_deg": float(nu[i] / D),
                      # The target's position (instrument frame) where the reading gives it, and its attitude.
                      **{f"{a}_mm": r.values.get(f"target_{a}_mm") for a in "xyz"},
                      "rotation": target.attitude(p["yaw"][i], p["pitch"][i], p["roll"][i]).ravel().tolist()}
                     for i, r in enumerate(readings)],
        "delta_alpha_deg": delta_alpha / D,
        "s_delta_alpha_deg": s_da / D,
    }
    if calibration:
        out["calibration"] = calibration
    return out


def sheets(res: Dict[str, Any]) -> list:
    keys = [k for k in res["readings"][0] if k != "rotation"]
    out = [("Poses", keys + [f"rotation_{i + 1}" for i in range(9)],
            [[r[k] for k in keys] + r["rotation"] for r in res["readings"]]),
           ("Summary", ["key", "value"], [("delta_alpha_deg", res["delta_alpha_deg"]),
                                          ("s_delta_alpha_deg", res["s_delta_alpha_deg"])])]
    if "calibration" in res:
        c = res["calibration"]
        out.append(("Calibration", ["key", "value"],
                    [(k, v if not isinstance(v, list) else ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x)
                                                                       for x in v)) for k, v in c.items()]))
    return out


def simulate(poses: int = 20, seed: int = 1, delta_alpha_deg: float = 0.3, s_incl_deg: float = 0.005,
             s_spot_px: float = 0.1, s_theta_arcsec: float = 1.0, s_prism_mm: float = 0.01,
             focal_px: float = 800.0) -> Dict[str, Any]:
    """Laser-target readings with known truth: a pinhole camera of focal
    length `focal_px` behind the notch (its calibration grid over the sensor),
    the inclinometer's readings of each true attitude, the instrument's
    azimuth, and a reference prism 150 mm from the target for the calibration;
    every reading with its noise. The truth is in a table `truth`."""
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
