"""The laser-target document (docs/datamodel.md, `metronet pose`): readings
to poses with their standard deviations, the camera offset calibration, and
the results workbook's sheets."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

from .. import target
from ..errors import InputError, Problem
from ..io.tables import Document, record, table_from_rows
from ..units import ARCSEC
from ..units import DEG as D
from .network import with_warnings


def run(doc: Document) -> Dict[str, Any]:
    s = doc.resolved("pose")
    readings = doc.tables["readings"]
    problems: List[Problem] = []
    cal = doc.tables["calibration"]
    cmap = None
    if len(cal):
        try:
            cmap = target.CalibrationMap(cal["x_px"], cal["y_px"], cal["mu_deg"] * D, cal["nu_deg"] * D)
        except InputError as e:
            raise InputError(f"{doc.file}: table 'calibration': the calibration cannot be used",
                             [doc.problem("calibration", p.index, None, p.message) for p in e.problems]) from None
    mu = np.zeros(len(readings))
    nu = np.zeros(len(readings))
    s_mu = np.full(len(readings), s["s_mapping_deg"] * D)
    s_nu = s_mu.copy()
    for i, rec in enumerate(readings.records()):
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
                problems.append(doc.problem("readings", i, "image", reason))
                continue
        elif v.get("spot_x_px") is not None and v.get("spot_y_px") is not None:
            spot = (v["spot_x_px"], v["spot_y_px"])
        else:
            problems.append(doc.problem("readings", i, None, "no beam angles: give spot_x_px and spot_y_px, an "
                                        "image, or mu_deg and nu_deg"))
            continue
        if cmap is None:
            problems.append(doc.problem("readings", i, "spot_x_px", "a spot needs the 'calibration' table"))
            continue
        try:
            m, n = cmap(*spot)
            sm, sn = cmap.sigma(*spot, s["s_spot_px"])
        except InputError as e:
            problems.append(doc.problem("readings", i, "spot_x_px", e.problems[0].message if e.problems else str(e)))
            continue
        mu[i], nu[i] = m, n
        s_mu[i] = math.hypot(sm, s_mu[i])
        s_nu[i] = math.hypot(sn, s_nu[i])
    incl_x, incl_y = readings["incl_x_deg"] * D, readings["incl_y_deg"] * D
    try:
        pitch, roll = target.pitch_roll(incl_x, incl_y, s["inclinometer_range_deg"] * D)
    except InputError as e:
        problems += [doc.problem("readings", p.index, "incl_x_deg", p.message) for p in e.problems]
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the pose document", problems)
    theta = target.theta_from_hz(readings["theta_deg"] * D)

    delta_alpha, s_da = s["delta_alpha_deg"] * D, s["s_delta_alpha_deg"] * D
    calibration = None
    if s["calibrate"]:
        tgt, prm = (np.column_stack([readings.numbers(f"{w}_{a}_mm") for a in "xyz"]) for w in ("target", "prism"))
        idx = np.flatnonzero(~np.isnan(np.hstack([tgt, prm])).any(axis=1))
        if len(idx) < 2:
            raise InputError(f"{doc.file}: calibrate = true needs at least 2 readings with target_*_mm and "
                             f"prism_*_mm; {len(idx)} given")
        tgt, prm = tgt[idx], prm[idx]
        cal = target.calibrate_offset(theta[idx], mu[idx], nu[idx], pitch[idx], roll[idx], tgt, prm,
                                      s["s_prism_mm"])
        delta_alpha, s_da = cal["delta_alpha"], math.sqrt(cal["covariance"][0][0])
        calibration = {"delta_alpha_deg": delta_alpha / D, "s_delta_alpha_deg": s_da / D,
                       "prism_offset_mm": cal["prism_offset_mm"], "sigma0": cal["sigma0"],
                       "per_pose_delta_alpha_deg": (np.asarray(cal["per_pose"]) / D).tolist(),
                       "per_pose_mean_deg": float(np.mean(cal["per_pose"]) / D),
                       "readings": [readings["id"][i] for i in idx]}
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
                     for i, r in enumerate(readings.records())],
        "delta_alpha_deg": delta_alpha / D,
        "s_delta_alpha_deg": s_da / D,
        "warnings": [str(w) for w in doc.warnings],
    }
    if calibration:
        out["calibration"] = calibration
    return out


def sheets(res: Dict[str, Any]) -> list:
    """The results workbook's sheets: (name, table)."""
    readings = res["readings"]
    summary: Dict[str, Any] = {"readings": len(readings), "delta_alpha_deg": res["delta_alpha_deg"],
                               "s_delta_alpha_deg": res["s_delta_alpha_deg"], "calibrated": "calibration" in res}
    for angle in ("yaw", "pitch", "roll"):
        if readings:
            worst = max(readings, key=lambda r: r[f"s_{angle}_deg"])
            summary[f"largest_s_{angle}_deg"] = worst[f"s_{angle}_deg"]
            summary[f"largest_s_{angle}_reading"] = worst["id"]
    out = [("Summary", with_warnings(summary, res)), ("Poses", table_from_rows("poses", readings)),
           ("Bands", bands(readings))]
    if "calibration" in res:
        c = res["calibration"]
        fields = {k: v for k, v in c.items() if not isinstance(v, list)}
        fields.update({f"prism_offset_{a}_mm": v for a, v in zip("xyz", c["prism_offset_mm"])})
        out.append(("Calibration", record("calibration", fields)))
        out.append(("CalibrationPoses", table_from_rows("calibration_poses", [
            {"reading": r, "delta_alpha_deg": d} for r, d in zip(c["readings"], c["per_pose_delta_alpha_deg"])])))
    return out


#: The 95 % band of an angle: +- this many standard deviations.
BAND = 1.959963984540054


def bands(readings: List[Dict[str, Any]]) -> Any:
    """Each reading's yaw, pitch and roll with their 95 % bands (value -+
    1.96 sd), numbered in the document's order: the charts' data."""
    rows = []
    for k, r in enumerate(readings, start=1):
        row: Dict[str, Any] = {"reading": k, "id": r["id"]}
        for angle in ("yaw", "pitch", "roll"):
            value, sd = r[f"{angle}_deg"], r[f"s_{angle}_deg"]
            row.update({f"{angle}_deg": value, f"{angle}_low_deg": value - BAND * sd,
                        f"{angle}_high_deg": value + BAND * sd})
        rows.append(row)
    return table_from_rows("bands", rows)


def charts(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The results workbook's charts: yaw, pitch and roll along the
    readings, each between its 95 % band."""
    return [{"title": f"{angle} along the readings, with its 95 % band", "x": ("Bands", "reading"),
             "y": [("Bands", f"{angle}_deg", angle), ("Bands", f"{angle}_low_deg", "-95 %"),
                   ("Bands", f"{angle}_high_deg", "+95 %")], "x_title": "reading", "y_title": "deg"}
            for angle in ("yaw", "pitch", "roll")]
