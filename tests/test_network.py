"""The network adjustment from Python and the command line: an independent
scipy solution, simulated surveys with known truth, datum invariance, and bad
input (exit 2 located, exit 3 naming what is undetermined)."""

import copy
import hashlib
import json
import math
import re

import numpy as np
import pytest

import metronet
from conftest import REFERENCE
from metronet import cli
from metronet.simulate import rocket_sled as simulate_rocket_sled

ARCSEC = math.pi / (180 * 3600)


def run(*argv):
    return cli.main([str(a) for a in argv])


def write(tmp_path, doc, name="net.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture(scope="module")
def sled():
    # A 600 m track: 200 markers at 3 m, one total station, five trackers.
    return simulate_rocket_sled(markers=200, seed=7)


def test_scipy_reference_network(tmp_path):
    # tests/reference/generate_network_cases.py: least_squares on all
    # unknowns; datum-invariant quantities compared.
    case = json.loads((REFERENCE / "network" / "scipy_tracker_noisy.json").read_text())
    s = case["instrument_sigma"]
    doc = {
        "instruments": [{"id": "LT", "kind": "laser_tracker", "distance_a_mm": 2 * s["distance_a_mm"],
                         "distance_b_ppm": 2 * s["distance_b_ppm"], "angle_arcsec": 2 * s["angle_rad"] / ARCSEC,
                         "coverage_k": 2}],
        "stations": [{"id": st, "instrument": "LT"} for st in case["stations"]],
        "points": [{"id": p, "role": "marker"} for p in case["points"]],
        "observations": [{"station": o["station"], "point": o["point"], "hz_deg": math.degrees(o["hz"]),
                          "v_deg": math.degrees(o["v"]), "sd_mm": o["sd"]} for o in case["observations"]],
        "scale_bars": [{"id": f"D{i}", "point_a": d["a"], "point_b": d["b"], "length_mm": d["distance_mm"],
                        "sigma_mm": 1.0, "use": "check"} for i, d in enumerate(case["expected"]["distances"])],
        "settings": {"datum": "free", "earth_model": "flat"},
    }
    result = metronet.load_network(write(tmp_path, doc)).adjust()
    e, tol = case["expected"], case["tolerance"]
    assert result.summary["dof"] == e["dof"]
    assert result.summary["chi2"] == pytest.approx(e["omega"], rel=tol["omega_relative"])
    for bar, d in zip(result.scale_bars_table(), e["distances"]):
        assert bar["adjusted_mm"] == pytest.approx(d["distance_mm"], abs=tol["distance_mm"])
        assert bar["sigma_mm"] == pytest.approx(d["sigma_mm"], rel=tol["sigma_relative"])


def test_simulated_sled_against_its_truth(tmp_path, sled):
    result = metronet.load_network(write(tmp_path, sled)).adjust()
    s = result.summary
    assert s["converged"] and s["global_test_passed"]
    assert 0.9 < s["sigma0"] < 1.1
    truth = np.array([[t["x_mm"], t["y_mm"], t["z_mm"]] for t in sled["truth"]])
    err = result.points - truth
    # Errors within their stated standard deviations (one survey: the errors
    # of neighbouring points share their station's, so the honesty of the
    # covariance is tested over many surveys in rust/core/tests/network_simulated.rs).
    sd = np.sqrt(np.diagonal(result.point_covariance, axis1=1, axis2=2))
    held = sd == 0
    assert np.all(np.abs(err[~held]) < 5 * sd[~held])
    assert np.abs(err).max() < 1.0


def test_simulated_control_along_the_track(tmp_path, capsys):
    """`simulate --control-every 300`: the first marker, every hundredth
    (3 m spacing) and the last become control points known to 1 mm, the
    datum the control; adjusted, every point within 5 sd of its truth
    (the control's noise is in the sd), the control points' coordinates
    as given (their own noise, 1 mm, at most 5 sd off) and their sds below
    their 1 mm; nonsense refused, named."""
    sim = tmp_path / "sled.json"
    assert run("simulate", "rocket-sled", sim, "--markers", "301", "--control-every", "300") == 0
    doc = json.loads(sim.read_text())
    control = [p for p in doc["points"] if p["role"] == "control"]
    assert [p["id"] for p in control] == ["M0001", "M0101", "M0201", "M0301"]
    assert doc["settings"]["datum"] == "control" and all(p["sigma_mm"] == 1.0 for p in control)
    truth = {t["id"]: np.array([t["x_mm"], t["y_mm"], t["z_mm"]]) for t in doc["truth"]}
    for p in control:
        assert 0 < np.abs(np.array([p["x_mm"], p["y_mm"], p["z_mm"]]) - truth[p["id"]]).max() < 5.0
    result = metronet.load_network(sim).adjust()
    assert result.summary["converged"] and result.summary["global_test_passed"]
    sd = np.sqrt(np.diagonal(result.point_covariance, axis1=1, axis2=2))
    ids = result.network.point_ids
    err = result.points - np.array([truth[i] for i in ids])
    assert np.all(np.abs(err) < 5 * sd) and np.all(sd > 0)
    held = [ids.index(p["id"]) for p in control]
    assert np.all(sd[held] < 1.0)
    assert run("simulate", "rocket-sled", tmp_path / "bad.json", "--control-every", "-3") == 2
    assert "control_every_m: -3.0: must be a finite number of at least 0" in capsys.readouterr().err
    assert not (tmp_path / "bad.json").exists()


def test_every_datum_gives_the_same_shape(tmp_path, sled):
    net = metronet.load_network(write(tmp_path, sled))
    track, free = net.adjust(datum="track"), net.adjust(datum="free")
    assert free.summary["sigma0"] == pytest.approx(track.summary["sigma0"], rel=1e-9)
    assert free.summary["dof"] == track.summary["dof"]
    ids = net.point_ids
    for a, b in [(0, 199), (10, 150), (5, 220)]:
        da = np.linalg.norm(track.points[a] - track.points[b])
        db = np.linalg.norm(free.points[a] - free.points[b])
        assert da == pytest.approx(db, abs=1e-6), (ids[a], ids[b])
    for bt, bf in zip(track.scale_bars_table(), free.scale_bars_table()):
        assert bt["adjusted_mm"] == pytest.approx(bf["adjusted_mm"], abs=1e-7)
        assert bt["sigma_mm"] == pytest.approx(bf["sigma_mm"], rel=1e-6)
    # The free datum's covariance has the smaller trace (minimum trace).
    assert np.trace(free.point_covariance, axis1=1, axis2=2).sum() < \
        np.trace(track.point_covariance, axis1=1, axis2=2).sum()


def test_flat_model_shows_the_earth_curvature(tmp_path):
    doc = simulate_rocket_sled(markers=1000, seed=3)
    net = metronet.load_network(write(tmp_path, doc))
    sphere, flat = net.adjust(earth_model="sphere"), net.adjust(earth_model="flat")
    assert sphere.summary["global_test_passed"]
    assert not flat.summary["global_test_passed"] and flat.summary["sigma0"] > 2 * sphere.summary["sigma0"]
    # h_mm: the track's markers lie on the level surface.
    heights = [p["h_mm"] for p in sphere.points_table() if p["role"] == "marker"]
    assert max(abs(h) for h in heights) < 1.0


def test_cli_simulate_adjust_json_and_xlsx(tmp_path, capsys):
    sim = tmp_path / "sled.json"
    assert run("simulate", "rocket-sled", sim, "--markers", "120", "--seed", "2") == 0
    assert run("adjust", sim) == 0
    res = json.loads((tmp_path / "sled-results.json").read_text())
    assert set(res) >= {"summary", "points", "stations", "observations", "scale_bars"}
    assert set(res["summary"]) >= {"sigma0", "dof", "iterations", "converged", "chi2", "chi2_lower", "chi2_upper",
                                   "global_test_passed"}
    p = res["points"][0]
    assert set(p) >= {"id", "role", "x_mm", "y_mm", "z_mm", "sx_mm", "sy_mm", "sz_mm", "ellipsoid_mm", "h_mm"}
    assert len(res["stations"][0]["rotation"]) == 9
    assert "w" in res["observations"][0] and "res_hz_arcsec" in res["observations"][0]
    # The same survey as a workbook gives the same answer.
    book = tmp_path / "sled.xlsx"
    assert run("simulate", "rocket-sled", book, "--markers", "120", "--seed", "2") == 0
    assert run("adjust", book, "-o", tmp_path / "b.json") == 0
    res_b = json.loads((tmp_path / "b.json").read_text())
    # Numbers pass through the spreadsheet's decimal text: 1e-12 relative.
    assert res_b["summary"]["sigma0"] == pytest.approx(res["summary"]["sigma0"], rel=1e-9)
    assert run("adjust", book) == 0
    assert (tmp_path / "sled-results.xlsx").exists()
    assert "global test passed" in capsys.readouterr().out


def _broken(sled):
    small = {k: copy.deepcopy(v) for k, v in sled.items()}

    def edit(table, i, **kw):
        d = copy.deepcopy(small)
        d[table][i].update(kw)
        return d

    yield "unknown instrument", edit("stations", 0, instrument="TS99"), ["table 'stations'", "record 1",
                                                                          "'instrument'", "TS99"]
    yield "unknown point", edit("observations", 4, point="X1"), ["table 'observations'", "record 5", "'X1'"]
    yield "text in a number", edit("observations", 2, sd_mm="12o4.5"), ["record 3", "'sd_mm'", "12o4.5"]
    yield "NaN", edit("observations", 3, v_deg="nan"), ["record 4", "'v_deg'", "not finite"]
    yield "duplicate id", edit("points", 1, id=small["points"][0]["id"]), ["duplicate id", "table 'points'"]
    yield "negative sigma", edit("scale_bars", 0, sigma_mm=-0.1), ["table 'scale_bars'", "'sigma_mm'"]
    yield "both readings", edit("observations", 0, x_mm=1.0, y_mm=2.0, z_mm=3.0), ["record 1", "not both"]
    yield "bad choice", edit("points", 0, role="benchmark"), ["'role'", "benchmark"]
    d = copy.deepcopy(small)
    for s in d["stations"]:
        del s["instrument"]
    yield "missing column", d, ["missing required column 'instrument'"]
    d = copy.deepcopy(small)
    d["settings"]["datum"] = "gauss"
    yield "bad setting", d, ["setting 'datum'", "gauss"]


CASES = list(_broken(simulate_rocket_sled(markers=60, seed=1)))


@pytest.mark.parametrize("name,doc,needles", CASES, ids=[c[0] for c in CASES])
def test_bad_network_input_exit_2(tmp_path, capsys, name, doc, needles):
    path = write(tmp_path, doc)
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    assert run("adjust", path, "-o", tmp_path / "out.json") == 2
    err = capsys.readouterr().err
    for n in needles:
        assert n in err, f"{name}: {n!r} not in {err!r}"
    assert not (tmp_path / "out.json").exists()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def test_markers_on_a_line_without_temporaries_exit_3(tmp_path, capsys):
    doc = simulate_rocket_sled(markers=100, seed=4)
    temporary = {p["id"] for p in doc["points"] if p["role"] == "temporary"}
    doc["observations"] = [o for o in doc["observations"] if o["point"] not in temporary]
    doc["scale_bars"], doc["points"] = [], [p for p in doc["points"] if p["role"] == "marker"]
    doc["observations"] = [o for o in doc["observations"] if o["point"].startswith("M")]
    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "o.json") == 3
    err = capsys.readouterr().err
    assert "LT" in err and "line" in err


def test_station_seeing_too_few_points_exit_3(tmp_path, capsys):
    doc = simulate_rocket_sled(markers=100, seed=5)
    seen = [o for o in doc["observations"] if o["station"] == "LT02"]
    keep = {id(o) for o in seen[:2]}
    doc["observations"] = [o for o in doc["observations"] if o["station"] != "LT02" or id(o) in keep]
    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "o.json") == 3
    err = capsys.readouterr().err
    assert "LT02" in err and "needs 3" in err


def test_no_convergence_exit_3(tmp_path, capsys):
    doc = simulate_rocket_sled(markers=100, seed=6)
    doc["settings"]["max_iterations"] = 1
    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "o.json") == 3
    assert "did not converge" in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


def test_unknown_track_points_are_located(tmp_path, capsys):
    doc = simulate_rocket_sled(markers=60, seed=1)
    doc["settings"]["first_point"] = "NOPE"
    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "o.json") == 2
    assert "table 'settings', key first_point, column 'value': setting 'first_point': 'NOPE' is not an id of " \
        "table 'points'" in capsys.readouterr().err


def test_type_a_weighting_needs_the_repeats(tmp_path, capsys):
    doc = simulate_rocket_sled(markers=60, seed=1)
    del doc["observations"][3]["s_sd_mm"]
    doc["settings"]["weighting"] = "type_a"
    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "o.json") == 2
    err = capsys.readouterr().err
    assert "table 'observations', record 4" in err and "sd" in err


def test_data_snooping_from_the_command_line(tmp_path, capsys):
    # A 5 mm blunder on one tracker distance (some 700 sigma): found, named,
    # and reported with its w in the results.
    doc = simulate_rocket_sled(markers=120, seed=8)
    target = next(i for i, o in enumerate(doc["observations"]) if o["station"] == "LT02" and o["point"] == "M0040")
    doc["observations"][target]["sd_mm"] += 5.0
    path = write(tmp_path, doc)
    assert run("adjust", path, "-o", tmp_path / "r.json", "--snooping") == 0
    res = json.loads((tmp_path / "r.json").read_text())
    first = res["rejected"][0]
    assert (first["station"], first["point"], first["component"]) == ("LT02", "M0040", "sd")
    assert abs(first["w"]) > res["summary"]["critical_w"] > 3.2
    assert "rejected (1): LT02 -> M0040 sd" in capsys.readouterr().out
    assert res["summary"]["global_test_passed"]


@pytest.mark.parametrize("method", ["huber", "danish"])
def test_robust_estimation_from_the_command_line(tmp_path, capsys, method):
    # The same 5 mm blunder on LT02's distance to M0040 (w 205 by least
    # squares, which moves M0040 2.2 mm along the track from where the clean
    # survey puts it): robust estimation takes nearly all the distance's
    # weight and brings M0040 back at least half way. Not all the way: the
    # point's other tracker distance (LT01) took a share of the blunder in
    # the first solution and is down-weighted too (docs/quality-study.md).
    doc = simulate_rocket_sled(markers=120, seed=8)
    clean = metronet.load_network(write(tmp_path, doc, "clean.json")).adjust().to_dict()
    target = next(i for i, o in enumerate(doc["observations"]) if o["station"] == "LT02" and o["point"] == "M0040")
    doc["observations"][target]["sd_mm"] += 5.0
    path = write(tmp_path, doc)
    ls = metronet.load_network(path).adjust().to_dict()
    assert run("adjust", path, "-o", tmp_path / "r.json", "--robust", method) == 0
    res = json.loads((tmp_path / "r.json").read_text())
    row = next(r for r in res["downweighted"] if (r["station"], r["point"], r["component"]) == ("LT02", "M0040", "sd"))
    assert row["factor"] < 0.01
    assert res["summary"]["robust"] == method and res["summary"]["robust_k"] == {"huber": 2.0, "danish": 2.5}[method]
    assert "LT02 -> M0040 sd: weight x" in capsys.readouterr().out
    x = {r["id"]: r["x_mm"] for r in res["points"]}["M0040"]
    x_clean = {r["id"]: r["x_mm"] for r in clean["points"]}["M0040"]
    x_ls = {r["id"]: r["x_mm"] for r in ls["points"]}["M0040"]
    assert abs(x - x_clean) < abs(x_ls - x_clean) / 2
    assert run("adjust", path, "-o", tmp_path / "r.xlsx", "--robust", method) == 0
    import openpyxl

    assert "Downweighted" in openpyxl.load_workbook(tmp_path / "r.xlsx", read_only=True).sheetnames
    assert run("adjust", path, "-o", tmp_path / "r2.json", "--robust", method, "--snooping") == 2
    assert "choose one" in capsys.readouterr().err


def test_observations_nothing_checks_are_listed(tmp_path):
    # A temporary marker seen from one station only: its readings have no
    # redundancy, no minimal detectable bias, and are listed as unchecked.
    doc = simulate_rocket_sled(markers=120, seed=9)
    seen = [o for o in doc["observations"] if o["point"] == "T001"]
    keep = seen[0]["station"]
    doc["observations"] = [o for o in doc["observations"] if o["point"] != "T001" or o["station"] == keep]
    res = metronet.load_network(write(tmp_path, doc)).adjust().to_dict()
    assert {f"{keep} -> T001 hz", f"{keep} -> T001 v", f"{keep} -> T001 sd"} <= set(res["unchecked"])
    assert res["summary"]["unchecked_observations"] >= 3
    row = next(r for r in res["observations"] if r["point"] == "T001")
    assert row["mdb_sd_mm"] is None
    other = next(r for r in res["observations"] if r["point"] == "M0050")
    assert other["mdb_sd_mm"] > 0
    # External reliability: none where nothing checks.
    assert row["ext_mm"] is None and other["ext_mm"] > 0


def test_datum_defects_are_named_as_motions(tmp_path, capsys):
    # Every station with a free scale and no scale bar: the track datum
    # holds the first marker at the origin, so the network's scale about the
    # origin is free. A temporary marker read by one station without a
    # distance (its approximate coordinates given): it can move along that
    # station's line of sight, which the message gives.
    doc = simulate_rocket_sled(markers=120, seed=3)
    for s in doc["stations"]:
        s["free_scale"] = True
    bars = {p["id"] for p in doc["points"] if p["role"] == "scalebar"}
    doc["scale_bars"] = []
    doc["points"] = [p for p in doc["points"] if p["id"] not in bars]
    doc["observations"] = [o for o in doc["observations"] if o["point"] not in bars]
    assert run("adjust", write(tmp_path, doc, "scale.json"), "-o", tmp_path / "o.json") == 3
    err = capsys.readouterr().err
    assert "the whole network: a change of scale about (0, 0, 0) mm" in err and "translation" not in err

    doc = simulate_rocket_sled(markers=120, seed=3)
    truth = {t["id"]: np.array([t["x_mm"], t["y_mm"], t["z_mm"]]) for t in doc["truth"]}
    station = next(o["station"] for o in doc["observations"] if o["point"] == "T001")
    clean = metronet.load_network(write(tmp_path, doc, "clean.json")).adjust().to_dict()
    at = {r["id"]: np.array([r["x_mm"], r["y_mm"], r["z_mm"]]) for r in clean["points"] + clean["stations"]}
    doc["observations"] = [o for o in doc["observations"] if o["point"] != "T001" or o["station"] == station]
    for o in doc["observations"]:
        if o["point"] == "T001":
            o["sd_mm"] = None
    # Approximate coordinates for the markers too, which tie them to the network's frame.
    for p in doc["points"]:
        if p["id"] == "T001":
            p.update(x_mm=truth["T001"][0] + 3.0, y_mm=truth["T001"][1] - 2.0, z_mm=truth["T001"][2])
        elif p["role"] == "marker":
            p.update(x_mm=truth[p["id"]][0], y_mm=truth[p["id"]][1], z_mm=truth[p["id"]][2])
    assert run("adjust", write(tmp_path, doc, "sight.json"), "-o", tmp_path / "o.json") == 3
    err = capsys.readouterr().err
    found = re.search(r"point T001: it can move along \(([-\d.]+), ([-\d.]+), ([-\d.]+)\)", err)
    assert found, err
    sight = at["T001"] - at[station]
    assert abs(abs(np.dot(np.array([float(v) for v in found.groups()]), sight / np.linalg.norm(sight))) - 1) < 1e-3
    assert not (tmp_path / "o.json").exists()


def test_pre_analysis_of_a_planned_layout(tmp_path, capsys):
    # The simulated survey as a plan: its readings taken away, the points'
    # true coordinates and the stations' set-ups (position, heading from the
    # adjusted rotation) given. The planned standard deviations are those
    # the adjustment of the simulated readings states a priori (sd / sigma0);
    # rows with only hz_deg plan only hz.
    doc = simulate_rocket_sled(markers=120, seed=12)
    res = metronet.load_network(write(tmp_path, doc, "sim.json")).adjust().to_dict()
    truth = {t["id"]: t for t in doc["truth"]}
    plan = copy.deepcopy(doc)
    del plan["truth"]
    for p in plan["points"]:
        p.update({k: truth[p["id"]][k] for k in ("x_mm", "y_mm", "z_mm")})
    for s, r in zip(plan["stations"], res["stations"]):
        rot = np.reshape(r["rotation"], (3, 3))
        s.update(x_mm=r["x_mm"], y_mm=r["y_mm"], z_mm=r["z_mm"], heading_deg=math.degrees(math.atan2(rot[1, 0],
                                                                                                     rot[0, 0])))
    for o in plan["observations"]:
        for k in ("hz_deg", "v_deg", "sd_mm", "s_hz_arcsec", "s_v_arcsec", "s_sd_mm"):
            o.pop(k, None)
    report = tmp_path / "plan.html"
    assert run("plan", write(tmp_path, plan, "plan.json"), "-o", tmp_path / "plan-results.json",
               "--report", report) == 0
    out = capsys.readouterr().out
    assert "pre-analysis:" in out and "expected point sd" in out
    got = json.loads((tmp_path / "plan-results.json").read_text())
    assert got["summary"]["pre_analysis"] and "sigma0" not in got["summary"]
    # The report of a pre-analysis: its a-priori precision, no test, no w.
    from test_report import check_page

    text = check_page(tmp_path, report)
    assert "pre-analysis: the precision the planned observations are expected to give" in text
    assert "sigma0" not in text and "normalised residuals" not in text
    worst = max(got["points"], key=lambda p: max(p["sx_mm"], p["sy_mm"], p["sz_mm"]))
    assert f"of {worst['id']})" in text
    s0 = res["summary"]["sigma0"]
    ratios = [p[k] / (a[k] / s0) for p, a in zip(got["points"], res["points"]) for k in ("sx_mm", "sy_mm", "sz_mm")
              if a[k] > 0]
    assert abs(np.mean(ratios) - 1) < 1e-3 and max(abs(r - 1) for r in ratios) < 1e-2
    for a, b in zip(res["observations"], got["observations"]):
        assert all(abs(a[k] - b[k]) < 0.01 for k in a if k.startswith("r_"))
    plan["observations"][0]["hz_deg"] = 0.0
    assert run("plan", write(tmp_path, plan, "plan2.json"), "-o", tmp_path / "plan2-results.json") == 0
    got = json.loads((tmp_path / "plan2-results.json").read_text())
    first = got["observations"][0]
    assert [k for k in first if k.startswith("r_") and first[k] is not None] == ["r_hz"]
    # A plan without a station's position or a point's coordinates: located, nothing written.
    del plan["stations"][1]["y_mm"]
    del plan["points"][3]["z_mm"]
    assert run("plan", write(tmp_path, plan, "bad.json"), "-o", tmp_path / "bad-results.json") == 2
    err = capsys.readouterr().err
    assert "table 'stations'" in err and "column 'y_mm'" in err and "table 'points'" in err
    assert not (tmp_path / "bad-results.json").exists()


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _station_values(result, onto=None):
    """Per station: position (mm), rx, ry, rz and the hz orientation (rad),
    scale; what the stations table's standard deviations are of. `onto`:
    the markers of a solution the network is first moved onto (a
    translation and a turn about the vertical, least squares over the
    markers: the free datum's inner constraints, about fixed coordinates)."""
    turn, shift = np.eye(3), np.zeros(3)
    if onto is not None:
        x = result.points[[r["role"] == "marker" for r in result.points_table()]]
        c = x.mean(axis=0)
        # onto - x = T + delta e_z x (x - c), to first order.
        g = np.zeros((len(x), 3, 4))
        g[:, :, :3] = np.eye(3)
        g[:, 0, 3], g[:, 1, 3] = -(x[:, 1] - c[1]), x[:, 0] - c[0]
        t_and_delta = np.linalg.lstsq(g.reshape(-1, 4), (onto - x).ravel(), rcond=None)[0]
        turn, shift = _rz(t_and_delta[3]), c + t_and_delta[:3] - _rz(t_and_delta[3]) @ c
    out = []
    for s in result.stations_table():
        r = turn @ np.array(s["rotation"]).reshape(3, 3)
        angles = [math.atan2(r[2, 1], r[2, 2]), math.asin(-r[2, 0]), math.atan2(r[1, 0], r[0, 0])]
        hz = 0.0
        if s["hz_orientation_deg"] is not None:
            hz = math.radians(s["hz_orientation_deg"]) + math.atan2(turn[1, 0], turn[0, 0])
        out.append([*(turn @ [s["x_mm"], s["y_mm"], s["z_mm"]] + shift), *angles, hz, s["scale"]])
    return np.array(out)


@pytest.mark.parametrize("datum", ["track", "free"])
def test_station_sigmas_are_those_of_the_adjusted_poses(tmp_path, datum):
    # Independent of the covariance code: how each station's adjusted pose
    # moves with every observation component (central differences of
    # whole adjustments), propagated from the observations' sigmas
    # (type_a: s / sqrt(n), a priori), against the stations table. A
    # levelled total station and a free tracker with a free scale, on the
    # sphere; the free datum's S-transformation carries orientations too.
    doc = simulate_rocket_sled(markers=24, seed=3, tracker_range_m=40.0, temporary_offset_m=20.0)
    doc["stations"][1]["free_scale"] = True
    doc["settings"].update(datum=datum, weighting="type_a", covariance="a_priori", tolerance=1e-12,
                           max_iterations=200)
    if datum == "free":
        for key in ("first_point", "last_point"):
            doc["settings"].pop(key)
    base = metronet.load_network(write(tmp_path, doc)).adjust()
    rows = base.stations_table()
    # The free datum's approximate coordinates come from the readings, so
    # they move with them: each solution is moved onto this one's markers.
    onto = base.points[[r["role"] == "marker" for r in base.points_table()]] if datum == "free" else None
    assert np.allclose(_station_values(base, onto), _station_values(base), rtol=0, atol=1e-9)
    assert [r["readings"] for r in rows] == [sum(o["station"] == s["id"] for o in doc["observations"])
                                              for s in doc["stations"]]
    jac = []
    for i, o in enumerate(doc["observations"]):
        for key, unit in (("hz_deg", ARCSEC * 180 / math.pi), ("v_deg", ARCSEC * 180 / math.pi), ("sd_mm", 1.0)):
            sigma = o["s_" + key.split("_")[0] + ("_arcsec" if key != "sd_mm" else "_mm")] / math.sqrt(o["n"]) * unit
            moved = []
            for sign in (1, -1):
                d = copy.deepcopy(doc)
                d["observations"][i][key] += sign * 0.01 * sigma
                moved.append(_station_values(metronet.load_network(write(tmp_path, d, "moved.json")).adjust(), onto))
            diff = moved[0] - moved[1]
            diff[:, 3:7] = (diff[:, 3:7] + math.pi) % (2 * math.pi) - math.pi
            jac.append(diff / 0.02)  # per sigma of this component
    jac = np.array(jac)  # (components, stations, values)
    sd = np.sqrt((jac ** 2).sum(axis=0))
    for s, r in enumerate(rows):
        assert np.allclose([r["sx_mm"], r["sy_mm"], r["sz_mm"]], sd[s, :3], rtol=2e-4), (r["id"], sd[s, :3])
        orientation = r["s_orientation_arcsec"]
        if doc["stations"][s]["levelled"]:
            assert len(orientation) == 1 and r["s_scale_ppm"] is None
            assert np.allclose(orientation, sd[s, 6] / ARCSEC, rtol=2e-4), (r["id"], sd[s, 6] / ARCSEC)
        else:
            assert len(orientation) == 3 and r["hz_orientation_deg"] is None
            assert np.allclose(orientation, sd[s, 3:6] / ARCSEC, rtol=2e-4), (r["id"], sd[s, 3:6] / ARCSEC)
            assert np.isclose(r["s_scale_ppm"], sd[s, 7] * 1e6, rtol=2e-4)


def test_face_two_readings_are_reduced_to_face_one(tmp_path, capsys):
    # A face II reading of a point is the face I one through the telescope:
    # hz + 180, zenith 360 - v. Every third reading given so adjusts as
    # the face I document does, and the summary counts them.
    doc = simulate_rocket_sled(markers=24, seed=3, tracker_range_m=40.0, temporary_offset_m=20.0)
    face_two = copy.deepcopy(doc)
    for o in face_two["observations"][::3]:
        o["hz_deg"] = (o["hz_deg"] + 180.0) % 360.0
        o["v_deg"] = 360.0 - o["v_deg"]
    one = metronet.load_network(write(tmp_path, doc)).adjust()
    two = metronet.load_network(write(tmp_path, face_two, "two.json")).adjust()
    assert two.summary["face_two_reduced"] == len(doc["observations"][::3]) and one.summary["face_two_reduced"] == 0
    assert np.allclose(two.points, one.points, rtol=0, atol=1e-9)
    assert two.summary["sigma0"] == pytest.approx(one.summary["sigma0"], rel=1e-9)
    bad = copy.deepcopy(doc)
    bad["observations"][4]["v_deg"] = 361.0
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "out.json") == 2
    err = capsys.readouterr().err
    assert "observations" in err and "record 5" in err and "v_deg" in err and "between 0 and 360" in err
    assert not (tmp_path / "out.json").exists()


def test_the_console_names_the_culprit_when_the_global_test_fails(tmp_path, capsys, sled):
    from metronet.simulate import inject_blunders

    clean = metronet.load_network(write(tmp_path, sled)).adjust().observations_table()
    bad, [(station, point, component)] = inject_blunders(sled, clean, [40.0])
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "out.json") == 0
    out = capsys.readouterr().out
    assert f"metronet {metronet.__version__}, " in out and "bad.json" in out
    assert "global test FAILED" in out and "redundancy" in out
    lines = out.splitlines()
    blame = lines.index("  the observations most likely to blame:")
    assert lines[blame + 1].startswith(f"    {station} -> {point} {component}: w ")
    assert lines[blame + 1].endswith("beyond the critical value")
    assert re.search(r"largest point sigma: \d+\.\d{4} mm \(s[xyz] of \w+\)", out)
    assert re.search(r"scale bars: 3, 0 beyond \|w\| 3\.29", out)


def test_variance_components_reweight_the_groups_to_sigma0_one(tmp_path, capsys, sled):
    # Applied, the estimation's fixed point has v^T P v = r_g in every
    # group, so sigma0 = 1 (to the settling rule); estimated, the results
    # keep the stated weights. Both list one factor per instrument and
    # component kind; with data snooping it is refused.
    doc = copy.deepcopy(sled)
    doc["settings"]["variance_components"] = "apply"
    path = write(tmp_path, doc)
    assert run("adjust", path, "-o", tmp_path / "out.json") == 0
    out = capsys.readouterr().out
    res = json.loads((tmp_path / "out.json").read_text())
    groups = res["variance_components"]
    assert {(g["instrument"], g["component"]) for g in groups} == {
        (i["id"], c) for i in sled["instruments"] for c in ("hz", "v", "sd")}
    assert all(set(g) == {"instrument", "component", "factor", "sd_factor", "passed", "redundancy", "rows"}
               for g in groups)
    # Each estimated factor has its standard deviation (Helmert's, checked
    # against simulations in rust/core/tests/network_simulated.rs) and test.
    estimated_groups = [g for g in groups if g["factor"] is not None]
    assert estimated_groups and all(0 < g["sd_factor"] < g["factor"] and isinstance(g["passed"], bool)
                                    for g in estimated_groups)
    assert res["summary"]["sigma0"] == pytest.approx(1.0, abs=2e-3)
    assert sum(g["redundancy"] for g in groups) == pytest.approx(res["summary"]["dof"], rel=1e-6)
    assert "variance components (apply, " in out and "TM50 hz: x " in out and ", test " in out
    # The results workbook has them on a sheet of their own.
    import openpyxl

    assert run("adjust", path, "-o", tmp_path / "out.xlsx") == 0
    ws = openpyxl.load_workbook(tmp_path / "out.xlsx")["VarianceComponents"]
    header = [c.value for c in ws[1]]
    sheet = [dict(zip(header, r)) for r in ws.iter_rows(min_row=2, values_only=True)]
    assert [(g["instrument"], g["component"], g["factor"]) for g in sheet] == [
        (g["instrument"], g["component"], pytest.approx(g["factor"], rel=1e-12)) for g in groups]
    plain = metronet.load_network(write(tmp_path, sled, "plain.json")).adjust()
    estimated = metronet.load_network(path).adjust(variance_components="estimate")
    assert np.array_equal(estimated.points, plain.points)
    assert [g["factor"] for g in estimated.tables["variance_components"].rows()] == pytest.approx(
        [g["factor"] for g in groups], rel=1e-9)
    assert run("adjust", path, "--snooping", "-o", tmp_path / "no.json") == 2
    assert "variance_components" in capsys.readouterr().err and not (tmp_path / "no.json").exists()


def _dms(deg):
    """Degrees as d-m-s text, the seconds to 1e-7 (1e-11 deg)."""
    d = int(deg)
    m = int((deg - d) * 60)
    s = (deg - d - m / 60) * 3600
    return f"{d}-{m}-{s:.7f}"


def test_angles_in_gon_and_d_m_s_read_as_degrees(tmp_path, capsys):
    # The same survey with its angles in gon (hz_gon, v_gon) and as d-m-s
    # text (hz_dms, v_dms) on alternate rows adjusts as in degrees.
    doc = simulate_rocket_sled(markers=24, seed=3, tracker_range_m=40.0, temporary_offset_m=20.0)
    mixed = copy.deepcopy(doc)
    for k, o in enumerate(mixed["observations"]):
        hz, v = o.pop("hz_deg"), o.pop("v_deg")
        if k % 2:
            o["hz_gon"], o["v_gon"] = hz / 0.9, v / 0.9
        else:
            o["hz_dms"], o["v_dms"] = _dms(hz), _dms(v)
    one = metronet.load_network(write(tmp_path, doc)).adjust()
    two = metronet.load_network(write(tmp_path, mixed, "mixed.json")).adjust()
    assert np.allclose(two.points, one.points, rtol=0, atol=1e-6)
    assert two.summary["sigma0"] == pytest.approx(one.summary["sigma0"], rel=1e-6)
    bad = copy.deepcopy(mixed)
    bad["observations"][0]["hz_deg"] = 12.0  # beside its hz_dms
    bad["observations"][2]["v_dms"] = "93-61-00"
    bad["observations"][4]["v_dms"] = "400-00-00"
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "out.json") == 2
    err = capsys.readouterr().err
    assert "record 1" in err and "hz is given as hz_deg and hz_dms: give one" in err
    assert "record 3" in err and "'93-61-00' is not a d-m-s angle (minutes must be below 60" in err
    assert "record 5" in err and "'400-00-00': a zenith angle lies from 0 to 360 deg" in err
    assert not (tmp_path / "out.json").exists()


def test_the_zenith_angle_takes_its_own_sigma(tmp_path):
    # An instrument whose zenith angles are three times worse than its
    # directions (angle_v_arcsec) weighs as the same survey weighted by
    # per-observation sigmas that say so (type_a with n = 1: s itself):
    # the same points and sigma0 (to what the stopping rule leaves: both
    # stop within 1e-3 sigma of the one minimum).
    doc = simulate_rocket_sled(markers=24, seed=3, tracker_range_m=40.0, temporary_offset_m=20.0)
    for i in doc["instruments"]:
        i["angle_v_arcsec"] = 3 * i["angle_arcsec"]
    doc["settings"]["weighting"] = "instrument"
    explicit = copy.deepcopy(doc)
    explicit["settings"]["weighting"] = "type_a"
    instruments = {i["id"]: i for i in doc["instruments"]}
    station_instrument = {s["id"]: instruments[s["instrument"]] for s in doc["stations"]}
    for o in explicit["observations"]:
        inst = station_instrument[o["station"]]
        k = inst.get("coverage_k", 2)
        o["n"] = 1
        o["s_hz_arcsec"] = inst["angle_arcsec"] / k
        o["s_v_arcsec"] = inst["angle_v_arcsec"] / k
        o["s_sd_mm"] = (inst["distance_a_mm"] + inst["distance_b_ppm"] * 1e-6 * o["sd_mm"]) / k
    model = metronet.load_network(write(tmp_path, doc)).adjust()
    stated = metronet.load_network(write(tmp_path, explicit, "explicit.json")).adjust()
    assert np.allclose(model.points, stated.points, rtol=0, atol=1e-9)
    assert model.summary["sigma0"] == pytest.approx(stated.summary["sigma0"], rel=1e-9)
    same = copy.deepcopy(doc)
    for i in same["instruments"]:
        del i["angle_v_arcsec"]
    assert metronet.load_network(write(tmp_path, same, "same.json")).adjust().summary["sigma0"] != pytest.approx(
        model.summary["sigma0"], rel=1e-3)


def _model_sigmas(inst, o, centring=0.0):
    """The instrument model's one-sigma figures of a spherical reading (hz,
    v in arcsec, sd in mm), with the target centring c (U, mm): c on the
    distance, c over the horizontal distance on hz, over the distance on v
    (docs/datamodel.md), written out here from the document's figures."""
    k = inst.get("coverage_k", 2)
    c = centring / k
    sd, sin_v = o["sd_mm"], abs(math.sin(math.radians(o["v_deg"])))
    return (math.hypot(inst["angle_arcsec"] / k, c / (sd * sin_v) / ARCSEC),
            math.hypot(inst["angle_v_arcsec"] / k, c / sd / ARCSEC),
            math.hypot((inst["distance_a_mm"] + inst["distance_b_ppm"] * 1e-6 * sd) / k, c))


@pytest.mark.parametrize("weighting", ["instrument", "type_a"])
def test_stated_sigmas_take_the_place_of_the_weighting_rule(tmp_path, weighting):
    # Every reading given sigma_* equal to what the instrument model gives:
    # the same adjustment as the model itself under any rule the stated
    # figures replace; one reading's sd stated ten times worse carries that
    # sigma into its weight (the results' sigma_sd_mm, its redundancy).
    doc = simulate_rocket_sled(markers=24, seed=3, tracker_range_m=40.0, temporary_offset_m=20.0)
    for i in doc["instruments"]:
        i["angle_v_arcsec"] = 3 * i["angle_arcsec"]
    stated = copy.deepcopy(doc)
    stated["settings"]["weighting"] = weighting
    instruments = {i["id"]: i for i in doc["instruments"]}
    station_instrument = {s["id"]: instruments[s["instrument"]] for s in doc["stations"]}
    for o in stated["observations"]:
        o["sigma_hz_arcsec"], o["sigma_v_arcsec"], o["sigma_sd_mm"] = _model_sigmas(
            station_instrument[o["station"]], o)
    model = metronet.load_network(write(tmp_path, doc)).adjust()
    same = metronet.load_network(write(tmp_path, stated, "stated.json")).adjust()
    assert np.allclose(model.points, same.points, rtol=0, atol=1e-9)
    assert model.summary["sigma0"] == pytest.approx(same.summary["sigma0"], rel=1e-9)
    before = model.to_dict()["observations"]
    i = min(range(len(before)), key=lambda i: abs(before[i]["r_sd"] - 0.5))  # a distance the others check
    worse = copy.deepcopy(stated)
    worse["observations"][i]["sigma_sd_mm"] *= 10
    result = metronet.load_network(write(tmp_path, worse, "worse.json")).adjust()
    rows = result.to_dict()["observations"]
    for j in (i, i + 1):
        assert rows[j]["sigma_sd_mm"] == pytest.approx(worse["observations"][j]["sigma_sd_mm"], rel=1e-12)
    # Weighed 100 times less, the distance is checked more by the others
    # (1 - r, its own share, shrinks by about as much).
    assert 0.05 < before[i]["r_sd"] < 0.99
    assert 1 - rows[i]["r_sd"] < 0.1 * (1 - before[i]["r_sd"])
    assert result.summary["sigma0"] != pytest.approx(model.summary["sigma0"], rel=1e-6)


def test_target_centring_weighs_every_component(tmp_path):
    # target_centring_mm (U, k = 2): the sigma each component is weighted
    # with, as the results state it, is the model's with c in every
    # direction, written out independently above; spherical and Cartesian
    # readings alike.
    doc = simulate_rocket_sled(markers=24, seed=3)
    for i in doc["instruments"]:
        i["target_centring_mm"] = 0.05 if i["kind"] == "laser_tracker" else 1.0
    instruments = {i["id"]: i for i in doc["instruments"]}
    station_instrument = {s["id"]: instruments[s["instrument"]] for s in doc["stations"]}
    # One tracker's readings as the Cartesian points it also reports.
    tracker = next(s["id"] for s in doc["stations"] if station_instrument[s["id"]]["kind"] == "laser_tracker")
    for o in doc["observations"]:
        if o["station"] == tracker:
            hz, v, sd = math.radians(o.pop("hz_deg")), math.radians(o.pop("v_deg")), o.pop("sd_mm")
            o["x_mm"], o["y_mm"], o["z_mm"] = (sd * math.sin(v) * math.cos(hz), sd * math.sin(v) * math.sin(hz),
                                               sd * math.cos(v))
            for c in ("s_hz_arcsec", "s_v_arcsec", "s_sd_mm"):
                o.pop(c)
    rows = metronet.load_network(write(tmp_path, doc)).adjust().to_dict()["observations"]
    seen = {"spherical": 0, "cartesian": 0}
    for o, r in zip(doc["observations"], rows):
        inst = station_instrument[o["station"]]
        if "x_mm" in o:
            k, d = inst["coverage_k"], math.dist((0, 0, 0), (o["x_mm"], o["y_mm"], o["z_mm"]))
            want = math.hypot((inst["point_a_mm"] + inst["point_b_ppm"] * 1e-6 * d) / k, inst["target_centring_mm"] / k)
            assert [r[f"sigma_{a}_mm"] for a in "xyz"] == pytest.approx([want] * 3, rel=1e-12)
            seen["cartesian"] += 1
        else:
            want = _model_sigmas(inst, o, inst["target_centring_mm"])
            # v_deg as the document gives it (reduced to face I when read:
            # sin v is the same).
            assert (r["sigma_hz_arcsec"], r["sigma_v_arcsec"], r["sigma_sd_mm"]) == pytest.approx(want, rel=1e-9)
            seen["spherical"] += 1
    assert seen["cartesian"] > 10 and seen["spherical"] > 10


def test_stated_sigmas_that_cannot_apply_are_refused_in_one_pass(tmp_path, capsys):
    doc = simulate_rocket_sled(markers=24, seed=3)
    doc["observations"][2]["sigma_x_mm"] = 0.1  # a spherical reading
    del doc["observations"][4]["sd_mm"]
    doc["observations"][4]["sigma_sd_mm"] = 0.5  # no distance read
    del doc["observations"][7]["sd_mm"]  # direction only, with centring
    doc["instruments"][0]["target_centring_mm"] = 1.0
    doc["instruments"][1]["target_centring_mm"] = 0.02
    out = tmp_path / "out.json"
    assert run("adjust", write(tmp_path, doc), "-o", out) == 2
    err = capsys.readouterr().err
    assert "record 3, column 'sigma_x_mm': a standard deviation of x for a reading without it" in err
    assert "record 5, column 'sigma_sd_mm': a standard deviation of sd for a reading without it" in err
    assert not out.exists()
    zero = copy.deepcopy(doc)
    zero["observations"][9]["sigma_v_arcsec"] = 0.0
    assert run("adjust", write(tmp_path, zero, "zero.json"), "-o", out) == 2
    assert "record 10, column 'sigma_v_arcsec': expected a number greater than 0, got 0" in capsys.readouterr().err
    fixed = copy.deepcopy(doc)
    for i in (2, 4):
        for c in ("sigma_x_mm", "sigma_sd_mm"):
            fixed["observations"][i].pop(c, None)
    assert run("adjust", write(tmp_path, fixed, "fixed.json"), "-o", out) == 2
    err = capsys.readouterr().err
    assert "record 8, column 'sd_mm': the instrument's target_centring_mm needs the distance" in err
    assert "record 5, column 'sd_mm'" in err and "give sd_mm or hd_mm, or sigma_hz_arcsec and sigma_v_arcsec" in err
    assert err.count("target_centring_mm needs the distance") == 2
    lagrange = copy.deepcopy(simulate_rocket_sled(markers=24, seed=3))
    lagrange["settings"]["weighting"] = "lagrange"
    lagrange["observations"][1]["sigma_hz_arcsec"] = 0.5
    assert run("adjust", write(tmp_path, lagrange, "lagrange.json"), "-o", out) == 2
    assert "record 2, column 'sigma_hz_arcsec': a stated standard deviation under lagrange weighting" in \
        capsys.readouterr().err
    assert not out.exists()


R_MM = 6_371_000_000.0  # the default earth_radius_m, in mm


def _up(x):
    """The sphere's normal at x (centre (0, 0, -R), docs/datamodel.md)."""
    p = np.asarray(x, float) - (0.0, 0.0, -R_MM)
    return p / np.linalg.norm(p)


def _surveyed_with_set_ups():
    """A 300 m track surveyed by three levelled total stations, each set up
    over a mark of its own (instrument heights 1.45-1.62 m), reading the
    markers through prisms on poles (target heights 0 to 2 m) and the other
    stations' marks, and a fourth set up again over the third's mark that
    reads one marker to orient it and a new point N1 that nothing else sees
    (a side shot): the readings computed here, noise-free, from the geometry
    (the instrument's frame any one with z along the sphere's normal: its
    turn about the vertical is the station's azimuth unknown). Returns the
    document, the true points and the true instrument centres."""
    rng = np.random.default_rng(5)
    truth = {f"M{i:02d}": np.array([15_000.0 * i, 300.0 * math.sin(i), -20.0 * i]) for i in range(21)}
    truth.update({f"T{i}": np.array([75_000.0 * i + 5_000.0, (-1) ** i * 12_000.0, 1_500.0]) for i in range(4)})
    marks = {"S1": np.array([40_000.0, 6_000.0, -400.0]), "S2": np.array([150_000.0, -7_000.0, -1_900.0]),
             "S3": np.array([260_000.0, 5_000.0, -5_600.0])}
    truth.update(marks)
    truth["N1"] = np.array([300_000.0, 30_000.0, -3_000.0])
    # (station, mark, instrument height, the points it reads)
    near = lambda m: [p for p in truth if p not in (m, "N1") and abs(truth[p][0] - marks[m][0]) <= 120_000.0]  # noqa: E731
    set_ups = [("TS1", "S1", 1_450.0, near("S1")), ("TS2", "S2", 1_618.0, near("S2")),
               ("TS3", "S3", 1_532.0, near("S3")), ("TS4", "S3", 1_390.0, ["M20", "N1"])]
    centre = {s: marks[m] + h * _up(marks[m]) for s, m, h, _ in set_ups}
    observations = []
    for s, _, _, seen in set_ups:
        t = centre[s]
        up = _up(t)
        east = np.cross((0.0, 0.0, 1.0), up)
        east /= np.linalg.norm(east)
        frame = np.column_stack([east, np.cross(up, east), up])  # instrument x, y, z in the global frame
        turn = rng.uniform(0, 2 * math.pi)
        c, si = math.cos(turn), math.sin(turn)
        frame = frame @ np.array([[c, -si, 0.0], [si, c, 0.0], [0.0, 0.0, 1.0]])
        for pid in seen:
            x = truth[pid]
            height = float(rng.choice([0.0, 1_300.0, 2_000.0]))
            local = frame.T @ (x + height * _up(x) - t)
            observations.append({"station": s, "point": pid,
                                 "hz_deg": math.degrees(math.atan2(local[1], local[0])) % 360.0,
                                 "v_deg": math.degrees(math.atan2(math.hypot(local[0], local[1]), local[2])),
                                 "sd_mm": float(np.linalg.norm(local)), "target_height_mm": height})
    doc = {
        "instruments": [{"id": "TS60", "kind": "total_station", "distance_a_mm": 1.2, "distance_b_ppm": 2.0,
                         "angle_arcsec": 1.0, "station_centring_mm": 0.6, "target_centring_mm": 1.0}],
        "stations": [{"id": s, "instrument": "TS60", "levelled": True, "point": m, "instrument_height_mm": h}
                     for s, m, h, _ in set_ups],
        "points": [{"id": pid, "role": "control" if pid in ("S1", "S3") else
                    ("marker" if pid.startswith("M") else "temporary"),
                    **({"x_mm": x[0], "y_mm": x[1], "z_mm": x[2], "sigma_mm": 0.0} if pid in ("S1", "S3") else {})}
                   for pid, x in truth.items()],
        "observations": observations,
        "settings": {"datum": "control", "refraction_k": 0.0},
    }
    return doc, truth, centre


def test_stations_set_up_over_points_with_instrument_and_target_heights(tmp_path):
    # Noise-free readings computed independently above: the adjustment
    # returns the true points and instrument centres (1e-6 mm), with the
    # two held marks as the datum; each station's centring adds three
    # observations. TS4 stands on its mark and turns on one marker: without
    # its set-up nothing places it (exit 3).
    doc, truth, centre = _surveyed_with_set_ups()
    result = metronet.load_network(write(tmp_path, doc)).adjust()
    got = dict(zip(result.network.point_ids, result.points))
    assert max(np.linalg.norm(got[p] - x) for p, x in truth.items()) < 1e-6
    stations = {s["id"]: s for s in result.to_dict()["stations"]}
    for s, t in centre.items():
        assert np.linalg.norm(np.array([stations[s][f"{a}_mm"] for a in "xyz"]) - t) < 1e-6
    readings = 3 * len(doc["observations"])
    unknowns = 3 * (len(truth) - 2) + 4 * len(centre)
    assert result.summary["dof"] == readings + 3 * len(centre) - unknowns
    loose = copy.deepcopy(doc)
    next(s for s in loose["stations"] if s["id"] == "TS4").pop("point")
    next(s for s in loose["stations"] if s["id"] == "TS4").pop("instrument_height_mm")
    assert run("adjust", write(tmp_path, loose, "loose.json"), "-o", tmp_path / "o.json") == 3
    # Without the heights the same readings no longer close: the marks and
    # targets are metres off (the residuals say so).
    flat = copy.deepcopy(doc)
    for o in flat["observations"]:
        o.pop("target_height_mm")
    off = metronet.load_network(write(tmp_path, flat, "flat.json")).adjust()
    assert off.summary["sigma0"] > 100


def test_horizontal_distances_weigh_as_the_instrument_reads_them(tmp_path, capsys):
    # Every third reading of the survey above with its horizontal distance
    # (sd sin v) in place of the slope distance: the true points again, and
    # hd weighed by the distance model and the target centring (U, k = 2):
    # sqrt(((a + b 1e-6 hd) / 2)^2 + (c / 2)^2). A reading with both is
    # refused.
    doc, truth, _ = _surveyed_with_set_ups()
    changed = doc["observations"][::3]
    for o in changed:
        o["hd_mm"] = o.pop("sd_mm") * math.sin(math.radians(o["v_deg"]))
    result = metronet.load_network(write(tmp_path, doc)).adjust()
    got = dict(zip(result.network.point_ids, result.points))
    assert max(np.linalg.norm(got[p] - x) for p, x in truth.items()) < 1e-6
    rows = result.to_dict()["observations"][::3]
    inst = doc["instruments"][0]
    for o, r in zip(changed, rows):
        want = math.hypot((inst["distance_a_mm"] + inst["distance_b_ppm"] * 1e-6 * o["hd_mm"]) / 2,
                          inst["target_centring_mm"] / 2)
        assert r["sigma_hd_mm"] == pytest.approx(want, rel=1e-12) and r["sigma_sd_mm"] is None
        assert abs(r["res_hd_mm"]) < 1e-6
    both = copy.deepcopy(doc)
    both["observations"][0]["sd_mm"] = 1000.0
    assert run("adjust", write(tmp_path, both, "both.json"), "-o", tmp_path / "o.json") == 2
    assert "record 1, column 'hd_mm': give the slope distance sd_mm or the horizontal distance hd_mm, not both" \
        in capsys.readouterr().err


def _height(x):
    """Height above the sphere through the origin, |X - c| - R, written as
    (|X - c|^2 - R^2) / (|X - c| + R) to keep its micrometres."""
    x = np.asarray(x, float)
    return (x @ x + 2 * x[2] * R_MM) / (np.linalg.norm(x - (0.0, 0.0, -R_MM)) + R_MM)


def test_levelled_height_differences_join_the_adjustment(tmp_path, capsys):
    # The rails levelled marker to marker (sigma 0.3 mm) beside the survey
    # above: exact differences keep the true points; one off by 3 mm is
    # named by data snooping; each joins as one observation with its own
    # results (residual, w, redundancy, MDB). A difference of a point with
    # itself, or of an unknown point, is refused, located.
    doc, truth, _ = _surveyed_with_set_ups()
    doc["settings"]["covariance"] = "a_priori"  # (noise-free: sigma0 near 0)
    markers = [p for p in truth if p.startswith("M")]
    doc["height_differences"] = [{"from": a, "to": b, "dh_mm": _height(truth[b]) - _height(truth[a]), "sigma_mm": 0.3}
                                 for a, b in zip(markers, markers[1:])]
    alone = metronet.load_network(write(tmp_path, {k: v for k, v in doc.items() if k != "height_differences"},
                                        "alone.json")).adjust()
    result = metronet.load_network(write(tmp_path, doc)).adjust()
    got = dict(zip(result.network.point_ids, result.points))
    assert max(np.linalg.norm(got[p] - x) for p, x in truth.items()) < 1e-6
    assert result.summary["dof"] == alone.summary["dof"] + len(markers) - 1
    rows = result.to_dict()["height_differences"]
    assert [(r["from"], r["to"]) for r in rows] == list(zip(markers, markers[1:]))
    import openpyxl

    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "r.xlsx") == 0
    sheet = openpyxl.load_workbook(tmp_path / "r.xlsx")["HeightDifferences"]
    assert [c.value for c in sheet[1]][:4] == ["from", "to", "dh_mm", "sigma_mm"] and sheet.max_row == len(rows) + 1
    assert max(abs(r["res_mm"]) for r in rows) < 1e-6 and all(0 < r["r"] < 1 and r["mdb_mm"] > 0 for r in rows)
    # The levelling makes every marker's height better than the survey
    # alone does.
    sz = {r["id"]: r["sz_mm"] for r in result.points_table()}
    sz_alone = {r["id"]: r["sz_mm"] for r in alone.points_table()}
    assert all(sz[m] < 0.9 * sz_alone[m] for m in markers)
    blunder = copy.deepcopy(doc)
    blunder["height_differences"][7]["dh_mm"] += 3.0
    blunder["settings"]["snooping"] = True
    snooped = metronet.load_network(write(tmp_path, blunder, "blunder.json")).adjust().to_dict()
    assert [(r["component"], r["point"]) for r in snooped["rejected"]] == [("dh", f"{markers[7]} to {markers[8]}")]
    bad = copy.deepcopy(doc)
    bad["height_differences"][2]["to"] = bad["height_differences"][2]["from"]
    bad["height_differences"][4]["from"] = "NOPE"
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "o.json") == 2
    err = capsys.readouterr().err
    assert "table 'height_differences', record 3, column 'to': a height difference needs two different points" in err
    assert "table 'height_differences', record 5, column 'from': 'NOPE' is not an id of table 'points'" in err
    assert not (tmp_path / "o.json").exists()


def test_a_planned_station_stands_over_its_point(tmp_path, capsys):
    # The survey above as a plan: the points' true coordinates, the
    # stations only over their marks (no position), the readings taken
    # away. The planned sigmas are the a-priori sigmas of the adjustment of
    # the exact readings (the same geometry and weights). A planned station
    # with both a position and a point is refused.
    doc, truth, _ = _surveyed_with_set_ups()
    doc["settings"]["covariance"] = "a_priori"
    res = metronet.load_network(write(tmp_path, doc)).adjust().to_dict()
    plan = copy.deepcopy(doc)
    for p in plan["points"]:
        p.update(x_mm=truth[p["id"]][0], y_mm=truth[p["id"]][1], z_mm=truth[p["id"]][2])
    for o in plan["observations"]:
        for k in ("hz_deg", "v_deg", "sd_mm"):
            o.pop(k)
    assert run("plan", write(tmp_path, plan, "plan.json"), "-o", tmp_path / "plan-results.json") == 0
    got = json.loads((tmp_path / "plan-results.json").read_text())
    pairs = [(p[k], a[k]) for p, a in zip(got["points"], res["points"]) for k in ("sx_mm", "sy_mm", "sz_mm")]
    assert max(abs(p - a) for p, a in pairs) < 1e-9 and max(a for _, a in pairs) > 0.5
    plan["stations"][2]["x_mm"] = 1.0
    assert run("plan", write(tmp_path, plan, "bad.json"), "-o", tmp_path / "bad-results.json") == 2
    assert "table 'stations', record 3, column 'x_mm': a station set up over a point stands there: give its " \
        "position or its point, not both" in capsys.readouterr().err


def test_set_ups_that_cannot_be_read_are_refused_in_one_pass(tmp_path, capsys):
    doc, _, _ = _surveyed_with_set_ups()
    doc["instruments"][0]["station_centring_mm"] = 0.0
    doc["stations"][1]["point"] = "NOPE"
    doc["stations"].append({"id": "TS9", "instrument": "TS60", "levelled": True, "instrument_height_mm": 1500.0})
    out = tmp_path / "out.json"
    assert run("adjust", write(tmp_path, doc), "-o", out) == 2
    err = capsys.readouterr().err
    assert "table 'stations', record 1, column 'point': a station set up over a point needs its instrument's " \
        "station_centring_mm (instrument 'TS60')" in err
    assert "record 2, column 'point': 'NOPE' is not an id of table 'points'" in err
    assert "record 5, column 'instrument_height_mm': an instrument height needs the point the station is set " \
        "up over" in err
    assert not out.exists()


def test_the_workbook_highlights_w_beyond_the_critical_value(tmp_path, sled):
    # Not beyond a fixed 3: beyond the w-test's critical value (3.29 at the
    # default significance 0.001; 2.58 at 0.01).
    import openpyxl

    doc = copy.deepcopy(sled)
    doc["settings"]["significance"] = 0.01
    assert run("adjust", write(tmp_path, doc), "-o", tmp_path / "r.xlsx") == 0
    ws = openpyxl.load_workbook(tmp_path / "r.xlsx")["Observations"]
    rules = [r for rng in ws.conditional_formatting for r in rng.rules]
    assert rules and all(r.operator == "notBetween" for r in rules)
    assert {tuple(round(float(f), 6) for f in r.formula) for r in rules} == {(-2.575829, 2.575829)}


def test_control_known_in_plan_only_or_in_height_only(tmp_path, capsys):
    # Two points held in plan only and one in height only, at the track
    # datum's adjusted coordinates: the same datum's geometry (their plan
    # distance is the track solution's), so the same coordinates. Only
    # plan control leaves the height free (exit 3, named); a controlled
    # axis without its coordinate is refused where it is (exit 2).
    doc = simulate_rocket_sled(markers=24, seed=3, tracker_range_m=40.0, temporary_offset_m=20.0)
    track = metronet.load_network(write(tmp_path, doc)).adjust()
    xyz = dict(zip(track.network.point_ids, track.points))
    ids = [p["id"] for p in doc["points"] if p["role"] == "marker"]
    control = copy.deepcopy(doc)
    control["settings"] = {"datum": "control", "weighting": "instrument", "earth_model": "sphere"}
    rows = {p["id"]: p for p in control["points"]}
    for pid, axes in ((ids[0], "xy"), (ids[-1], "xy"), (ids[10], "z")):
        rows[pid].update(role="control", **{f"{a}_mm": float(xyz[pid]["xyz".index(a)]) for a in axes},
                         **{f"sigma_{a}_mm": 0.0 for a in axes})
    held = metronet.load_network(write(tmp_path, control, "control.json")).adjust()
    assert np.allclose(held.points, track.points, rtol=0, atol=1e-6)
    # The same sum of squares, with one more degree of freedom (five
    # coordinates held where the track datum holds four).
    assert held.summary["chi2"] == pytest.approx(track.summary["chi2"], rel=1e-9)
    assert held.summary["dof"] == track.summary["dof"] + 1
    sd = {r["id"]: r for r in held.points_table()}
    assert sd[ids[0]]["sx_mm"] == 0 and sd[ids[0]]["sz_mm"] > 0 and sd[ids[10]]["sz_mm"] == 0
    plan_only = copy.deepcopy(control)
    plan_only["points"] = [p for p in plan_only["points"] if p["id"] != ids[10]] + [
        {"id": ids[10], "role": "marker"}]
    assert run("adjust", write(tmp_path, plan_only, "plan.json"), "-o", tmp_path / "o.json") == 3
    assert "the height of the network" in capsys.readouterr().err
    bad = copy.deepcopy(control)
    next(p for p in bad["points"] if p["id"] == ids[10]).pop("z_mm")
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "o.json") == 2
    err = capsys.readouterr().err
    assert "'z_mm'" in err and "a controlled coordinate needs its value (sigma_z_mm is given)" in err
    assert not (tmp_path / "o.json").exists()


def _tracker_on_control():
    """Six control points, each known with a full 3x3 covariance (sigma_x/y/z_mm
    and sigma_xy/xz/yz_mm2, as an earlier adjustment gives them), read by one
    free tracker station (errors isotropic, 0.02 mm): the document, the known
    coordinates, their covariances and the readings."""
    rng = np.random.default_rng(8)
    control = rng.uniform(-5_000, 5_000, (6, 3))
    covariances = []
    for _ in control:
        a = rng.normal(0, 0.05, (3, 3))
        covariances.append(a @ a.T + np.eye(3) * 1e-4)
    c, s = math.cos(0.4), math.sin(0.4)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, math.cos(0.02), -math.sin(0.02)], [0.0, math.sin(0.02), math.cos(0.02)]])
    shift = np.array([120.0, -340.0, 25.0])
    known = np.array([x + rng.multivariate_normal(np.zeros(3), cv) for x, cv in zip(control, covariances)])
    readings = (control - shift) @ rotation + rng.normal(0, 0.02, control.shape)
    ids = [f"C{k}" for k in range(len(control))]
    doc = {
        "instruments": [{"id": "LT", "kind": "laser_tracker", "distance_a_mm": 0.01, "distance_b_ppm": 0.5,
                         "angle_arcsec": 1.0}],
        "stations": [{"id": "ST", "instrument": "LT", "levelled": False}],
        "points": [{"id": i, "role": "control", "x_mm": x[0], "y_mm": x[1], "z_mm": x[2],
                    "sigma_x_mm": math.sqrt(cv[0, 0]), "sigma_y_mm": math.sqrt(cv[1, 1]),
                    "sigma_z_mm": math.sqrt(cv[2, 2]), "sigma_xy_mm2": cv[0, 1], "sigma_xz_mm2": cv[0, 2],
                    "sigma_yz_mm2": cv[1, 2]} for i, x, cv in zip(ids, known, covariances)],
        "observations": [{"station": "ST", "point": i, "x_mm": r[0], "y_mm": r[1], "z_mm": r[2],
                          "sigma_x_mm": 0.02, "sigma_y_mm": 0.02, "sigma_z_mm": 0.02}
                         for i, r in zip(ids, readings)],
        "settings": {"datum": "control", "earth_model": "flat", "tolerance": 1e-9},
    }
    return doc, known, covariances, readings


def test_control_known_with_a_full_covariance_is_the_transformation_it_implies(tmp_path, capsys):
    """The station's pose is a rigid fit between its readings and the
    control with its covariances, which metronet's transformation estimator
    (WTLS, a different method and code, [LiZhaoLin2015]) computes
    independently. A covariance that is not one is refused, located."""
    doc, known, covariances, readings = _tracker_on_control()
    result = metronet.load_network(write(tmp_path, doc)).adjust()
    station = result.to_dict()["stations"][0]
    fit = metronet.fit_transform(readings, known, model="rigid", method="wtls", source_sigma=np.full((6, 3), 0.02),
                                 target_cov=np.array(covariances), tolerance=1e-12, max_iterations=200)
    np.testing.assert_allclose(np.reshape(station["rotation"], (3, 3)), fit.matrix, atol=1e-10)
    np.testing.assert_allclose([station[f"{a}_mm"] for a in "xyz"], fit.translation, atol=1e-7)
    assert result.summary["sigma0"] == pytest.approx(fit.sigma0, rel=1e-6)
    # Without the covariances the pose differs: they were used.
    plain = copy.deepcopy(doc)
    for p in plain["points"]:
        for k in ("sigma_xy_mm2", "sigma_xz_mm2", "sigma_yz_mm2"):
            p.pop(k)
    other = metronet.load_network(write(tmp_path, plain, "plain.json")).adjust().to_dict()["stations"][0]
    assert max(abs(other[f"{a}_mm"] - station[f"{a}_mm"]) for a in "xyz") > 1e-4
    bad = copy.deepcopy(doc)
    bad["points"][1]["sigma_xy_mm2"] = 10.0
    bad["points"][2].pop("sigma_yz_mm2")
    bad["points"][3]["sigma_z_mm"] = 0.0
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "o.json") == 2
    err = capsys.readouterr().err
    assert "record 2, column 'sigma_xy_mm2': the standard deviations and covariances are not a covariance" in err
    assert "record 3, column 'sigma_xy_mm2': a full covariance needs sigma_xy_mm2, sigma_xz_mm2 and " \
           "sigma_yz_mm2; missing sigma_yz_mm2" in err
    assert "record 4, column 'sigma_xy_mm2': a full covariance needs all three axes known with standard " \
           "deviations > 0" in err


def test_a_coordinate_difference_from_a_held_point_is_control_of_the_other(tmp_path, capsys):
    """A coordinate difference C0 -> C1 (a GNSS baseline) with C1's
    covariance, C0 held exactly, gives the adjustment that C1 known with
    that covariance gives: the same normal equations by another row kind.
    Incomplete covariances and unknown points are refused, located."""
    doc, known, covariances, _ = _tracker_on_control()
    for p in doc["points"]:
        if p["id"] == "C0":
            p.update(sigma_x_mm=0.0, sigma_y_mm=0.0, sigma_z_mm=0.0)
            for k in ("sigma_xy_mm2", "sigma_xz_mm2", "sigma_yz_mm2"):
                p.pop(k)
    control = metronet.load_network(write(tmp_path, doc, "control.json")).adjust()
    tied = copy.deepcopy(doc)
    c1 = next(p for p in tied["points"] if p["id"] == "C1")
    for k in ("sigma_x_mm", "sigma_y_mm", "sigma_z_mm", "sigma_xy_mm2", "sigma_xz_mm2", "sigma_yz_mm2"):
        c1.pop(k)
    c1["role"] = "marker"
    d, cv = known[1] - known[0], covariances[1]
    tied["coordinate_differences"] = [{
        "from": "C0", "to": "C1", "dx_mm": d[0], "dy_mm": d[1], "dz_mm": d[2],
        "sigma_x_mm": math.sqrt(cv[0, 0]), "sigma_y_mm": math.sqrt(cv[1, 1]), "sigma_z_mm": math.sqrt(cv[2, 2]),
        "sigma_xy_mm2": cv[0, 1], "sigma_xz_mm2": cv[0, 2], "sigma_yz_mm2": cv[1, 2]}]
    path = write(tmp_path, tied, "tied.json")
    baseline = metronet.load_network(path).adjust()
    np.testing.assert_allclose(baseline.points, control.points, atol=1e-8)
    np.testing.assert_allclose(baseline.point_covariance, control.point_covariance, atol=1e-12)
    assert baseline.summary["sigma0"] == pytest.approx(control.summary["sigma0"], rel=1e-9)
    assert baseline.summary["dof"] == control.summary["dof"]
    assert run("adjust", path, "-o", tmp_path / "r.json", "--report", tmp_path / "r.html") == 0
    assert "<h2>Coordinate differences</h2>" in (tmp_path / "r.html").read_text(encoding="utf-8")
    row = json.loads((tmp_path / "r.json").read_text())["coordinate_differences"][0]
    adjusted = baseline.points[1] - baseline.points[0]
    assert [row[f"res_{a}_mm"] for a in ("dx", "dy", "dz")] == pytest.approx(list(d - adjusted), abs=1e-9)
    bad = copy.deepcopy(tied)
    bad["coordinate_differences"][0].pop("sigma_xz_mm2")
    bad["coordinate_differences"].append(dict(bad["coordinate_differences"][0], to="NOPE", sigma_xz_mm2=0.0))
    assert run("adjust", write(tmp_path, bad, "bad.json"), "-o", tmp_path / "o.json") == 2
    err = capsys.readouterr().err
    assert "table 'coordinate_differences', record 1, column 'sigma_xy_mm2': a full covariance needs " \
           "sigma_xy_mm2, sigma_xz_mm2 and sigma_yz_mm2; missing sigma_xz_mm2" in err
    assert "record 2, column 'to': 'NOPE' is not an id of table 'points'" in err


def test_a_point_only_a_coordinate_difference_reaches_is_placed_by_it(tmp_path):
    """A new point N that no station reads, tied to C1 by a coordinate
    difference alone (a GNSS baseline to a point off the network), without
    approximate coordinates: placed by the difference, it adjusts to C1
    plus the difference (nothing checks it), with C1's covariance plus the
    difference's, and leaves the rest of the adjustment alone."""
    doc, _, _, _ = _tracker_on_control()
    alone = metronet.load_network(write(tmp_path, doc, "alone.json")).adjust()
    tied = copy.deepcopy(doc)
    tied["points"].append({"id": "N", "role": "marker"})
    cd = np.array([[4.0, 0.5, -0.3], [0.5, 2.25, 0.2], [-0.3, 0.2, 9.0]])
    d = np.array([123_456.7, -98_765.4, 4_321.0])
    tied["coordinate_differences"] = [{
        "from": "C1", "to": "N", "dx_mm": d[0], "dy_mm": d[1], "dz_mm": d[2],
        "sigma_x_mm": 2.0, "sigma_y_mm": 1.5, "sigma_z_mm": 3.0,
        "sigma_xy_mm2": cd[0, 1], "sigma_xz_mm2": cd[0, 2], "sigma_yz_mm2": cd[1, 2]}]
    res = metronet.load_network(write(tmp_path, tied, "tied.json")).adjust()
    c1 = next(i for i, p in enumerate(doc["points"]) if p["id"] == "C1")
    np.testing.assert_allclose(res.points[:-1], alone.points, atol=1e-8)
    np.testing.assert_allclose(res.points[-1], res.points[c1] + d, atol=1e-8)
    assert res.summary["dof"] == alone.summary["dof"]
    # Var(N) = Var(C1) + C_d (a posteriori: both scaled by sigma0^2).
    s2 = res.summary["sigma0"] ** 2
    expected = res.point_covariance[c1] + cd * s2
    np.testing.assert_allclose(res.point_covariance[-1], expected, rtol=1e-8, atol=1e-10)
