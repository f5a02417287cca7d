"""Control points known together: covariances between the coordinates of
different control points (table control_covariances), against a weighted
least-squares solution computed here independently (numpy, Gauss-Newton
on central-difference Jacobians of the observation equations as
docs/datamodel.md states them)."""

import copy
import json
import math

import numpy as np
import pytest

from metronet import cli

#: Four points; A and B control, known together.
POINTS = {"A": (0.0, 0.0, 0.0), "B": (90_000.0, 10_000.0, 400.0), "C": (50_000.0, 70_000.0, -300.0),
          "D": (-30_000.0, 60_000.0, 800.0)}
STATION = (20_000.0, 30_000.0, 1_500.0)
KAPPA = 0.4
#: The control values: the geometry off by a few tenths of a mm.
KNOWN = {"A": (0.3, -0.2, 0.1), "B": (90_000.1, 10_000.4, 399.7)}
SIGMA = 0.5  # mm, each control coordinate
#: cov(A's axis, B's axis), mm^2: A and B known closely together.
CROSS = np.array([[0.2, 0.02, 0.0], [0.01, 0.18, 0.0], [0.0, 0.0, 0.15]])
#: The instrument: 1 arcsec (U 2 at k 2), 0.5 mm (U 1 at k 2).
SIGMA_ANGLE, SIGMA_SD = math.radians(1.0 / 3600.0), 0.5
NOISE = {"A": (0.4, -0.3, 0.2), "B": (-0.2, 0.5, -0.1), "C": (0.3, 0.1, -0.4), "D": (-0.5, 0.2, 0.3)}


def _reading(t, kappa, x):
    d = np.subtract(x, t)
    c, s = math.cos(kappa), math.sin(kappa)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    hd = math.hypot(local[0], local[1])
    return np.array([math.atan2(local[1], local[0]), math.atan2(hd, local[2]), float(np.linalg.norm(local))])


def _measured():
    out = {}
    for p, x in POINTS.items():
        hz, v, sd = _reading(STATION, KAPPA, x)
        n = NOISE[p]
        out[p] = (hz + n[0] * SIGMA_ANGLE, v + n[1] * SIGMA_ANGLE, sd + n[2] * SIGMA_SD)
    return out


def _document(cross=CROSS):
    measured = _measured()
    doc = {
        "instruments": [{"id": "ts", "kind": "total_station", "angle_arcsec": 2.0, "distance_a_mm": 1.0,
                         "coverage_k": 2}],
        "stations": [{"id": "S", "instrument": "ts", "levelled": True}],
        "points": [{"id": p, "role": "control", "x_mm": KNOWN[p][0], "y_mm": KNOWN[p][1], "z_mm": KNOWN[p][2],
                    "sigma_mm": SIGMA} if p in KNOWN else {"id": p, "role": "marker"} for p in POINTS],
        "observations": [{"station": "S", "point": p, "hz_deg": math.degrees(m[0]), "v_deg": math.degrees(m[1]),
                          "sd_mm": m[2]} for p, m in measured.items()],
        "control_covariances": [{"point_a": "A", "point_b": "B",
                                 **{f"{a}{b}_mm2": float(cross[i, j]) for i, a in enumerate("xyz")
                                    for j, b in enumerate("xyz")}}],
        "settings": {"datum": "control", "earth_model": "flat", "tolerance": 1e-10},
    }
    return doc


def _independent(cross=CROSS):
    """Gauss-Newton over (A, B, C, D, station t, kappa): readings and the
    control with their 6x6 covariance, whitened; Jacobians by central
    differences. Returns the points, their standard deviations and sigma0."""
    measured = _measured()
    c = np.diag([SIGMA ** 2] * 6)
    c[:3, 3:], c[3:, :3] = cross, cross.T
    control_white = np.linalg.inv(np.linalg.cholesky(c))
    known = np.array(KNOWN["A"] + KNOWN["B"])

    def residuals(q):
        xs = {p: q[3 * k:3 * k + 3] for k, p in enumerate(POINTS)}
        t, kappa = q[12:15], q[15]
        out = []
        for p, m in measured.items():
            r = np.asarray(m) - _reading(t, kappa, xs[p])
            r[0] = (r[0] + math.pi) % (2 * math.pi) - math.pi
            out += list(r / [SIGMA_ANGLE, SIGMA_ANGLE, SIGMA_SD])
        out += list(control_white @ (known - np.concatenate([xs["A"], xs["B"]])))
        return np.array(out)

    q = np.concatenate([np.array(POINTS[p], float) for p in POINTS] + [np.array(STATION), [KAPPA]])
    for _ in range(10):
        r = residuals(q)
        steps = np.concatenate([np.full(15, 1e-3), [1e-9]])
        jac = np.column_stack([(residuals(q - np.eye(16)[i] * h) - residuals(q + np.eye(16)[i] * h)) / (2 * h)
                               for i, h in enumerate(steps)])
        q = q + np.linalg.lstsq(jac, r, rcond=None)[0]  # jac = -dr/dq
    r = residuals(q)
    dof = len(r) - 16
    sigma0 = math.sqrt(r @ r / dof)
    cov = np.linalg.inv(jac.T @ jac) * sigma0 ** 2
    return {p: (q[3 * k:3 * k + 3], np.sqrt(np.diag(cov)[3 * k:3 * k + 3])) for k, p in enumerate(POINTS)}, sigma0


def _adjust(tmp_path, doc, name):
    path, res = tmp_path / f"{name}.json", tmp_path / f"{name}-res.json"
    path.write_text(json.dumps(doc))
    code = cli.main(["adjust", str(path), "-o", str(res)])
    return code, (json.loads(res.read_text()) if code == 0 else None)


def test_control_points_known_together_adjust_as_weighted_least_squares(tmp_path, capsys):
    code, res = _adjust(tmp_path, _document(), "group")
    assert code == 0
    expected, sigma0 = _independent()
    assert res["summary"]["sigma0"] == pytest.approx(sigma0, rel=1e-6)
    for p in res["points"]:
        x, s = expected[p["id"]]
        np.testing.assert_allclose([p["x_mm"], p["y_mm"], p["z_mm"]], x, atol=1e-6)
        np.testing.assert_allclose([p["sx_mm"], p["sy_mm"], p["sz_mm"]], s, rtol=1e-5)
    # Without the covariances between A and B the answer differs (the test sees them).
    code, apart = _adjust(tmp_path, _document(np.zeros((3, 3))), "apart")
    assert code == 0
    expected_apart, _ = _independent(np.zeros((3, 3)))
    moved = max(abs(p["x_mm"] - q["x_mm"]) for p, q in zip(res["points"], apart["points"]))
    assert moved > 1e-3
    for p in apart["points"]:
        np.testing.assert_allclose([p["x_mm"], p["y_mm"], p["z_mm"]], expected_apart[p["id"]][0], atol=1e-6)
    capsys.readouterr()


def test_covariances_between_control_points_are_refused_where_they_cannot_hold(tmp_path, capsys):
    doc = _document()
    doc["points"][1]["sigma_mm"] = 0.0  # B held: nothing to correlate
    doc["control_covariances"].append({**doc["control_covariances"][0], "point_b": "C"})
    bad = copy.deepcopy(doc)
    bad["control_covariances"][0]["xx_mm2"] = 5.0  # beyond the sigmas: not positive definite
    assert _adjust(tmp_path, doc, "bad")[0] == 2
    err = capsys.readouterr().err
    assert "table 'control_covariances', record 1, column 'point_b': a covariance between control points needs " \
           "each known in x, y and z with sigmas > 0" in err
    assert "table 'control_covariances', record 2, column 'point_b'" in err
    doc = _document()
    doc["control_covariances"][0]["xx_mm2"] = 5.0
    assert _adjust(tmp_path, doc, "indefinite")[0] == 2
    assert "is not positive definite" in capsys.readouterr().err


def test_control_points_known_together_round_trip_through_gama(tmp_path, capsys):
    # The station over a mark (as gama-local's stand), exported: the
    # <coordinates> of A and B with one 6x6 <cov-mat>, read back as
    # control_covariances: the same adjustment.
    doc = _document()
    doc["instruments"][0]["station_centring_mm"] = 0.002  # 1 um at k 2, as the import centres
    doc["stations"][0]["point"] = "M"
    doc["points"].append({"id": "M", "role": "temporary"})
    path, gkf, back = tmp_path / "net.json", tmp_path / "net.gkf", tmp_path / "back.json"
    path.write_text(json.dumps(doc))
    assert cli.main(["export", "gama", str(path), "-o", str(gkf)]) == 0
    assert '<cov-mat dim="6"' in gkf.read_text()
    assert cli.main(["import", str(gkf), "-o", str(back)]) == 0
    imported = json.loads(back.read_text())
    (row,) = imported["control_covariances"]
    assert (row["point_a"], row["point_b"]) == ("A", "B")
    assert [row[f"{a}{b}_mm2"] for a in "xyz" for b in "xyz"] == pytest.approx(CROSS.ravel().tolist(), abs=1e-12)
    imported["settings"]["tolerance"] = 1e-10
    results = [_adjust(tmp_path, d, name)[1] for d, name in ((doc, "original"), (imported, "imported"))]
    a, b = results
    assert b["summary"]["sigma0"] == pytest.approx(a["summary"]["sigma0"], rel=1e-6)
    for p, q in zip(sorted(a["points"], key=lambda p: p["id"]), sorted(b["points"], key=lambda p: p["id"])):
        assert [q[k] for k in ("x_mm", "y_mm", "z_mm")] == pytest.approx([p[k] for k in ("x_mm", "y_mm", "z_mm")],
                                                                        abs=1e-6)
    capsys.readouterr()
