"""CAD export: STEP through cadquery read back with Open CASCADE's own XCAF
reader (tests/step_reader.py), DXF read back with ezdxf, the point list read
back as CSV; every name, coordinate and frame against the results file."""

import copy
import csv
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import chi2

from metronet import cli, simulate
from metronet.cad import scene
from metronet.errors import InputError
from metronet.io import templates
from metronet.io.files import save_document

# Under CI (CI=true) the extra is installed and its absence fails instead of skipping.
if not os.environ.get("CI"):
    pytest.importorskip("cadquery", reason="the cad extra (pip install metronet[cad]) is not installed")
import ezdxf  # noqa: E402
import step_reader  # noqa: E402

GROUPS = {"marker": "markers", "temporary": "temporary", "scalebar": "scale_bars", "control": "control"}


@pytest.fixture(scope="module")
def sled(tmp_path_factory):
    """The demo's rocket sled (1000 markers over 3 km) adjusted, its results
    as JSON and workbook, and the STEP written by `adjust --step` with
    spheres and ellipsoids, read back."""
    d = tmp_path_factory.mktemp("sled")
    save_document(d / "sled.json", simulate.rocket_sled_tables(markers=1000, seed=3))
    assert cli.main([
        "adjust", str(d / "sled.json"), "-o", str(d / "sled-results.json"), "--step", str(d / "sled.step"),
        "--sphere", "38.1", "--ellipsoids", "100"]) == 0
    assert cli.main(["adjust", str(d / "sled.json"), "-o", str(d / "sled-results.xlsx")]) == 0
    return d, json.loads((d / "sled-results.json").read_text()), step_reader.read(d / "sled.step")


def _close(a, b, tol):
    return np.max(np.abs(np.asarray(a, float) - np.asarray(b, float))) <= tol


def _frame(parts, *path):
    """A frame's placement: its X arrow's (the triad's parts sit at the
    frame's origin)."""
    return parts[(*path, f"{path[-1]}_X")].placement


def test_rocket_sled_step_round_trip(sled):
    d, res, parts = sled
    root = "sled"
    assert _close(_frame(parts, root, "global"), np.eye(4), 0)
    for p in res["points"]:
        part = parts[(root, GROUPS[p["role"]], p["id"])]
        # One vertex at the point's coordinates, in a part at the identity.
        assert _close(part.placement, np.eye(4), 0)
        assert len(part.vertices) == 1
        assert _close(part.vertices[0], [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9), p["id"]
        sphere = parts[(root, "spheres", p["id"])]
        assert _close(sphere.placement[:3, 3], [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9)
        assert _close(sphere.box, [[-19.05] * 3, [19.05] * 3], 1e-6)
    frames = [("global", (root, "global"), np.eye(4))] + [
        (s["id"], (root, "stations", s["id"]), np.block([[np.reshape(s["rotation"], (3, 3)),
                                                         np.c_[[s["x_mm"], s["y_mm"], s["z_mm"]]]], [0, 0, 0, 1]]))
        for s in res["stations"]]
    for name, path, placement in frames:
        # The triad: three arrows of 100 mm, X red, Y green, Z blue, each named after the frame and its axis.
        for k, axis in enumerate("XYZ"):
            arrow = parts[(*path, f"{name}_{axis}")]
            assert _close(arrow.placement[:3, 3], placement[:3, 3], 1e-9), name
            assert _close(arrow.placement[:3, :3], placement[:3, :3], 1e-14), name
            assert _close(arrow.box[1], 100 * np.eye(3)[k] + 4 * (1 - np.eye(3)[k]), 1e-6), name
            assert int(np.argmax(arrow.colour)) == k and max(arrow.colour) > 2 * sorted(arrow.colour)[1]
    # Scale bars: an edge between the ends.
    coords = {p["id"]: [p["x_mm"], p["y_mm"], p["z_mm"]] for p in res["points"]}
    for b in res["scale_bars"]:
        ends = parts[(root, "scale_bars", "bars", b["id"])].vertices
        assert _close(sorted(ends), sorted([coords[b["point_a"]], coords[b["point_b"]]]), 1e-9)
    n = len(res["points"])
    assert len(parts) == 3 * (1 + len(res["stations"])) + 3 * n - 1 + len(res["scale_bars"])


def test_ellipsoids_are_the_points_confidence_ellipsoids(sled):
    """Each ellipsoid part sits on its point with the ellipsoid's axes, its
    surface the ellipsoid of the semi-axes (times the scale 100); the
    semi-axes and axes give
    back the covariance's diagonal, sx^2 = sum_k (a_k / c)^2 u_kx^2 with
    c = sqrt(chi2_3(confidence)) from scipy."""
    d, res, parts = sled
    c = math.sqrt(chi2.ppf(res["summary"]["confidence"], 3))
    assert ("sled", "ellipsoids", res["points"][0]["id"]) not in parts  # the track datum's origin
    for p in res["points"][1::50]:
        semi, axes = np.array(p["ellipsoid_mm"]), np.reshape(p["ellipsoid_axes"], (3, 3))
        assert _close(axes @ axes.T, np.eye(3), 1e-12) and np.linalg.det(axes) > 0
        variances = ((semi[:, None] / c) ** 2 * axes**2).sum(axis=0)
        assert _close(np.sqrt(variances), [p["sx_mm"], p["sy_mm"], p["sz_mm"]], 1e-9)
        part = parts[("sled", "ellipsoids", p["id"])]
        assert _close(part.placement[:3, 3], [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9)
        assert _close(part.placement[:3, :3], axes.T, 1e-12)
        # Every point of its surface on the ellipsoid, and the surface reaching out to each semi-axis (the
        # grid of the NURBS's parameters misses the extremes by a little).
        q = part.surface_samples(61)
        assert np.allclose(((q / (100 * semi)) ** 2).sum(axis=1), 1.0, rtol=0, atol=1e-9)
        assert np.allclose(np.abs(q).max(axis=0), 100 * semi, rtol=3e-3, atol=0)


def test_export_from_the_results_workbook(sled, tmp_path):
    """`export step` from the .xlsx gives what the workbook holds."""
    d = sled[0]
    out = tmp_path / "from-xlsx.step"
    assert cli.main(["export", "step", str(d / "sled-results.xlsx"), "-o", str(out), "--schema", "AP214",
                     "--ellipsoids", "100"]) == 0
    assert "AUTOMOTIVE_DESIGN" in out.read_text()[:2000]
    assert "AP242_MANAGED_MODEL_BASED_3D_ENGINEERING" in (d / "sled.step").read_text()[:2000]
    res = scene.read(d / "sled-results.xlsx")
    parts = step_reader.read(out)
    for p in res["points"]:
        assert _close(parts[("sled-results", GROUPS[p["role"]], p["id"])].vertices[0],
                      [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9)
    for s in res["stations"]:
        m = _frame(parts, "sled-results", "stations", s["id"])
        assert _close(m[:3, 3], [s["x_mm"], s["y_mm"], s["z_mm"]], 1e-9)
        assert _close(m[:3, :3], np.reshape(s["rotation"], (3, 3)), 1e-14)
    # The ellipsoids, from the workbook's ellipsoid_axes_1 .. _9, placed as from the JSON.
    with_ellipsoid = [p for p in res["points"] if max(p["ellipsoid_mm"]) > 0]
    assert len(with_ellipsoid) == len(res["points"]) - 1  # all but the track datum's origin
    for p in with_ellipsoid[::50]:
        m = parts[("sled-results", "ellipsoids", p["id"])].placement
        assert _close(m[:3, 3], [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9)
        assert _close(m[:3, :3], np.reshape(p["ellipsoid_axes"], (3, 3)).T, 1e-12)
    # The workbook holds exactly what the JSON holds (both write the shortest
    # decimal that reads back as the same double).
    js = json.loads((d / "sled-results.json").read_text())
    assert _close([[p["x_mm"], p["y_mm"], p["z_mm"]] for p in res["points"]],
                  [[p["x_mm"], p["y_mm"], p["z_mm"]] for p in js["points"]], 0.0)


def test_dxf_and_point_list_round_trip(sled, tmp_path):
    d, res, _ = sled
    assert cli.main(["export", "dxf", str(d / "sled-results.json"), "-o", str(tmp_path / "s.dxf")]) == 0
    doc = ezdxf.readfile(tmp_path / "s.dxf")
    assert doc.units == ezdxf.units.MM
    # Plain entities in world coordinates (no blocks, no object coordinate
    # systems, no attributes): a POINT and a TEXT of its name at every point.
    msp = doc.modelspace()
    assert not msp.query("INSERT") and not [b.name for b in doc.blocks if not b.name.startswith("*")]
    assert all(tuple(e.dxf.extrusion) == (0, 0, 1) for e in msp.query("TEXT LINE POINT"))
    texts = {(e.dxf.layer, e.dxf.text): e for e in msp.query("TEXT")}
    points = {e.dxf.layer: [] for e in msp.query("POINT")}
    for e in msp.query("POINT"):
        points[e.dxf.layer].append(tuple(e.dxf.location))
    for p in res["points"]:
        xyz = [p["x_mm"], p["y_mm"], p["z_mm"]]
        assert _close(texts[(GROUPS[p["role"]], p["id"])].dxf.insert, xyz, 1e-9)
        assert any(_close(q, xyz, 1e-9) for q in points[GROUPS[p["role"]]])
    # A frame: three LINEs of 100 mm from its origin along its axes, red,
    # green, blue, labelled X, Y, Z at their ends, and its name at the origin.
    lines = list(msp.query("LINE[layer=='stations']"))
    for s in res["stations"]:
        origin = [s["x_mm"], s["y_mm"], s["z_mm"]]
        assert _close(texts[("stations", s["id"])].dxf.insert, origin, 1e-9)
        mine = sorted((e for e in lines if _close(e.dxf.start, origin, 1e-9)), key=lambda e: e.dxf.color)
        assert [e.dxf.color for e in mine] == [1, 3, 5]
        axes = np.array([np.subtract(e.dxf.end, e.dxf.start) for e in mine]).T / 100.0
        # (to the rounding of ends some 1e5 mm from the origin: 1e-11 mm)
        assert _close(axes, np.reshape(s["rotation"], (3, 3)), 1e-12 * max(1.0, float(np.abs(origin).max()) / 100))
    assert len(lines) == 3 * len(res["stations"])
    assert len(msp.query("LINE[layer=='scale_bars']")) == len(res["scale_bars"])

    assert cli.main(["export", "points", str(d / "sled-results.json"), "-o", str(tmp_path / "p.csv")]) == 0
    with open(tmp_path / "p.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["id"] for r in rows] == [p["id"] for p in res["points"]]
    assert [r["group"] for r in rows] == [GROUPS[p["role"]] for p in res["points"]]
    keys = ("x_mm", "y_mm", "z_mm", "sx_mm", "sy_mm", "sz_mm")
    assert all(float(r[k]) == p[k] for r, p in zip(rows, res["points"]) for k in keys)


def test_transformation_and_pose_frames(tmp_path, capsys):
    """The fit's source frame placed by its rotation and translation, the
    applied points in the target frame; the poses' frames at the target's
    position with the attitude R = Rz(yaw) Rx(pitch) Ry(roll)."""
    templates.write("transform", tmp_path / "t.xlsx")
    assert cli.main(["transform", str(tmp_path / "t.xlsx"), "-o", str(tmp_path / "t.json"),
                     "--step", str(tmp_path / "t.step")]) == 0
    fit = json.loads((tmp_path / "t.json").read_text())
    parts = step_reader.read(tmp_path / "t.step")
    source = _frame(parts, "t", "source")
    assert _close(_frame(parts, "t", "target"), np.eye(4), 0)
    assert _close(source[:3, :3], np.reshape(fit["rotation"], (3, 3)), 1e-14)
    assert _close(source[:3, 3], fit["translation"], 1e-9)
    assert fit["applied"]
    for a in fit["applied"]:
        assert _close(parts[("t", "applied", a["id"])].vertices[0], [a["x_mm"], a["y_mm"], a["z_mm"]], 1e-9)

    save_document(tmp_path / "p.json", simulate.laser_target(poses=6, seed=2))
    assert cli.main(["pose", str(tmp_path / "p.json"), "-o", str(tmp_path / "p-res.json"),
                     "--step", str(tmp_path / "p.step")]) == 0
    poses = json.loads((tmp_path / "p-res.json").read_text())
    parts = step_reader.read(tmp_path / "p.step")
    d = math.pi / 180
    for r in poses["readings"]:
        m = _frame(parts, "p", "poses", r["id"])
        y, p, g = r["yaw_deg"] * d, r["pitch_deg"] * d, r["roll_deg"] * d
        rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
        rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
        ry = np.array([[math.cos(g), 0, math.sin(g)], [0, 1, 0], [-math.sin(g), 0, math.cos(g)]])
        assert _close(m[:3, :3], rz @ rx @ ry, 1e-14)
        assert _close(m[:3, 3], [r["x_mm"], r["y_mm"], r["z_mm"]], 1e-9)
    # A point list of the applied points carries their sigmas; pose results
    # list the targets' positions (SpatialAnalyzer's layout here); a pose
    # without a position has nothing to list: refused, nothing written.
    assert cli.main(["export", "points", str(tmp_path / "t.json"), "-o", str(tmp_path / "a.csv")]) == 0
    with open(tmp_path / "a.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["id"], r["group"], float(r["sx_mm"])) for r in rows if r["group"] == "applied"] == [
        (a["id"], "applied", a["sx_mm"]) for a in fit["applied"]]
    assert cli.main(["export", "points", str(tmp_path / "p-res.json"), "-o", str(tmp_path / "sa.csv"),
                     "--layout", "sa"]) == 0
    with open(tmp_path / "sa.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["collection"], r["group"], r["point"], *(float(r[a]) for a in "xyz")) for r in rows] == [
        ("p-res", "poses", r["id"], r["x_mm"], r["y_mm"], r["z_mm"]) for r in poses["readings"]]
    unplaced = dict(poses, readings=[{k: v for k, v in r.items() if k not in ("x_mm", "y_mm", "z_mm")}
                                     for r in poses["readings"]])
    (tmp_path / "unplaced.json").write_text(json.dumps(unplaced))
    assert cli.main(["export", "points", str(tmp_path / "unplaced.json"), "-o", str(tmp_path / "none.csv")]) == 2
    assert "a pose cannot be placed in CAD without it" in capsys.readouterr().err
    assert not (tmp_path / "none.csv").exists()


def test_bad_export_input(tmp_path, capsys):
    (tmp_path / "in.json").write_text(json.dumps({"points": [{"id": "A"}]}))
    assert cli.main(["export", "step", str(tmp_path / "in.json")]) == 2
    assert "not a metronet results file" in capsys.readouterr().err
    bad = {"points": [{"id": "A", "role": "marker", "x_mm": 1.0, "y_mm": "one", "z_mm": 0.0},
                      {"id": "B", "role": "marker", "x_mm": 1.0, "y_mm": 2.0}],
           "stations": [{"id": "S", "x_mm": 0.0, "y_mm": 0.0, "z_mm": 0.0, "rotation": [1, 0, 0]}]}
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert cli.main(["export", "dxf", str(tmp_path / "bad.json")]) == 2
    err = capsys.readouterr().err
    assert "3 problem(s)" in err and "points record 1 (A)" in err and "points record 2 (B)" in err
    assert "stations record 1 (S): rotation" in err
    assert cli.main(["export", "step", str(tmp_path / "bad.json"), "-o", str(tmp_path / "x.dxf")]) == 2
    # Not JSON, or not UTF-8: refused, the file named.
    (tmp_path / "cut.json").write_text('{"points": [{"id": "A",')
    (tmp_path / "latin.json").write_bytes('{"points": [], "stations": [], "x": "Gr\xfc\xdf"}'.encode("latin-1"))
    for name in ("cut.json", "latin.json"):
        assert cli.main(["export", "points", str(tmp_path / name), "-o", str(tmp_path / "p.csv")]) == 2
        assert f"{tmp_path / name}: not a JSON results file" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "cut.json", "in.json", "latin.json"]


def test_without_the_extra_a_clear_message_and_nothing_written(tmp_path):
    """cadquery hidden from the import system: exit 4 before any work, the
    message names the extra, no results file either."""
    save_document(tmp_path / "s.json", simulate.rocket_sled_tables(markers=20, seed=1))
    code = ("import sys; sys.modules['cadquery'] = None; from metronet import cli; "
            f"sys.exit(cli.main(['adjust', {str(tmp_path / 's.json')!r}, '--step', {str(tmp_path / 's.step')!r}]))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 4, run.stderr
    assert "pip install metronet[cad]" in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_names_are_unique_meaningful_and_read_back_exactly(tmp_path):
    # Non-ASCII, an apostrophe, a backslash and an emoji in ids; spheres and
    # ellipsoids. Open CASCADE's own reader gives every instance its
    # point's id back exactly; the file holds one sphere part SMR_D38.1,
    # an ellipsoid part <id>_ell95_x100 each, and every CARTESIAN_POINT
    # named, all in ISO 10303-21 escapes.
    from metronet.cad.step import step_string, write_step

    ids = ["Punkt-ä", "Bohrung Ø12 #1", "O'Brien", "a\\b", "Ziel 😀", "M0001"]
    s = scene.Scene("Prüfstand", "network", confidence=0.95)
    for k, i in enumerate(ids):
        s.points.append(scene.Point(i, "markers", np.array([k * 100.0, 1.0, 2.0]), np.array([0.3, 0.2, 0.1]),
                                    np.eye(3)))
    path = tmp_path / "names.step"
    write_step(s, path, sphere_mm=38.1, ellipsoids=True, ellipsoid_scale=100)
    parts = step_reader.read(path)
    for group in ("markers", "spheres", "ellipsoids"):
        assert {k[2] for k in parts if k[1] == group} == set(ids), group
    assert {k[0] for k in parts} == {"Prüfstand"}
    text = path.read_bytes().decode("ascii")  # escapes only: pure ASCII
    products = re.findall(r"= PRODUCT\('((?:[^']|'')*)'", text)
    assert products.count("SMR_D38.1") == 1
    for i in ids:
        assert f"PRODUCT('{step_string(i).replace(chr(39), chr(39) * 2)}_ell95_x100'" in text
        assert f"CARTESIAN_POINT('{step_string(i).replace(chr(39), chr(39) * 2)}'" in text
    assert "Punkt-\\X2\\00E4\\X0\\" in text and "\\X4\\0001F600\\X0\\" in text and "a\\X2\\005C\\X0\\b" in text
    assert len(products) == len(set(products)), "duplicate part names"


def test_points_carry_their_attributes_and_frames_their_coordinate_systems(sled, tmp_path):
    """Every point part carries its role and standard deviations as
    user-defined attributes, read back by Open CASCADE's metadata reader
    equal to the results (sigmas to the last bit); every frame (AP242) has
    a coordinate system named by it, at its part's origin with its part's
    axes, in supplemental geometry of that part; AP214 has none."""
    d, res, _ = sled
    meta = step_reader.metadata(d / "sled.step")
    for p in res["points"]:
        assert meta[p["id"]] == {"role": p["role"], "sx_mm": p["sx_mm"], "sy_mm": p["sy_mm"],
                                 "sz_mm": p["sz_mm"]}, p["id"]
    systems = step_reader.coordinate_systems(d / "sled.step")
    frames = ["global"] + [s["id"] for s in res["stations"]]
    assert sorted(systems) == sorted(frames)
    for name in frames:
        assert systems[name] == (name, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), name
    out = tmp_path / "ap214.step"
    assert cli.main(["export", "step", str(d / "sled-results.json"), "-o", str(out), "--schema", "AP214"]) == 0
    assert step_reader.coordinate_systems(out) == {}
    assert step_reader.metadata(out)[res["points"][5]["id"]]["role"] == res["points"][5]["role"]


def test_step_header_says_what_the_file_holds(sled):
    """The header names metronet, the input, the datum, sigma0, the
    confidence and the ellipsoids' magnification; the ellipsoids are
    see-through (SURFACE_STYLE_TRANSPARENT, 1 - alpha)."""
    d, res, _ = sled
    text = (d / "sled.step").read_text(encoding="ascii")
    header = text[:text.index("ENDSEC;")]
    description = re.search(r"FILE_DESCRIPTION\(\((.*?)\),'2;1'\)", header, re.S).group(1)
    lines = [re.sub(r"\s+", " ", s) for s in re.findall(r"'([^']*)'", description)]
    s = res["summary"]
    assert lines[0].startswith(f"network results of {d / 'sled.json'} by metronet ")
    assert f"datum {s['datum']}" in lines and f"sigma0 {s['sigma0']:.6g}" in lines
    assert f"ellipsoids at confidence {s['confidence']:g}, semi-axes x 100" in lines
    assert re.search(r"FILE_NAME\('sled',.*'metronet [0-9.]+'", header, re.S)
    transparent = re.findall(r"SURFACE_STYLE_TRANSPARENT\(([0-9.E+-]+)\)", text)
    held = sum(1 for p in res["points"] if max(p["sx_mm"], p["sy_mm"], p["sz_mm"]) == 0)
    assert len(transparent) == len(res["points"]) - held and held >= 1
    assert all(abs(float(t) - 0.65) < 1e-6 for t in transparent)


def test_alignment_of_a_cad_part(tmp_path):
    """The alignment as a CAD engineer runs it: a bracket's named holes
    (nominal, in part coordinates) measured by a tracker after the part was
    placed by a known rotation and translation, plus 0.02 mm of noise;
    `transform --model rigid` with the nominal as the source. The bracket's
    frame in the STEP file is the part's placement (the known one, to the
    noise), the measured and the fitted nominal points and the residual
    vectors between them are there, and the header states the 4x4 matrix."""
    rng = np.random.default_rng(11)
    holes = {f"H{k}": xyz for k, xyz in enumerate(rng.uniform(-400, 400, (8, 3)), start=1)}
    a, b = 0.7, 0.05
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    rotation, shift = rz @ rx, np.array([5200.0, -1800.0, 950.0])
    nominal = [{"id": k, "x_mm": v[0], "y_mm": v[1], "z_mm": v[2]} for k, v in holes.items()]
    measured = [{"id": k, **dict(zip(("x_mm", "y_mm", "z_mm"), rotation @ v + shift + rng.normal(0, 0.02, 3))),
                 "s_x_mm": 0.02, "s_y_mm": 0.02, "s_z_mm": 0.02} for k, v in holes.items()]
    (tmp_path / "align.json").write_text(json.dumps({"source": nominal, "target": measured,
                                                     "settings": {"model": "rigid", "method": "wls"}}))
    assert cli.main(["transform", str(tmp_path / "align.json"), "-o", str(tmp_path / "fit.json"), "--step",
                     str(tmp_path / "fit.step"), "--source-name", "bracket", "--target-name", "tracker"]) == 0
    fit = json.loads((tmp_path / "fit.json").read_text())
    assert fit["frames"] == {"source": "bracket", "target": "tracker"}
    parts = step_reader.read(tmp_path / "fit.step")
    placement = _frame(parts, "align", "bracket")
    assert _close(placement[:3, :3], rotation, 1e-4) and _close(placement[:3, 3], shift, 0.1)
    assert _close(_frame(parts, "align", "tracker"), np.eye(4), 0)
    for p in fit["points"]:
        assert _close(parts[("align", "target_points", p["id"])].vertices[0], p["target_mm"], 1e-9)
        assert _close(parts[("align", "source_points", p["id"])].vertices[0], p["source_in_target_mm"], 1e-9)
        ends = parts[("align", "residuals", p["id"])].vertices
        assert _close(sorted(map(tuple, ends)), sorted([tuple(p["source_in_target_mm"]), tuple(p["target_mm"])]),
                      1e-9)
        carried = np.reshape(fit["matrix"], (3, 3)) @ [holes[p["id"]][k] for k in range(3)] + fit["translation"]
        assert _close(p["source_in_target_mm"], carried, 1e-9)
    header = (tmp_path / "fit.step").read_text(encoding="ascii").split("ENDSEC;")[0]
    assert "x_tracker = M x_bracket, M (4x4, mm, row by row): " in re.sub(r"\s+", " ", header)


def test_light_step_names_every_vertex(sled, tmp_path):
    """--light: a part per group holding its points' vertices, each
    CARTESIAN_POINT named by its point with its exact coordinates (read
    from the file's text, independently of the writer's bookkeeping)."""
    d, res, _ = sled
    out = tmp_path / "light.step"
    assert cli.main(["export", "step", str(d / "sled-results.json"), "-o", str(out), "--light"]) == 0
    text = out.read_text(encoding="ascii")
    found = {}
    for name, xyz in re.findall(r"CARTESIAN_POINT\('([^']+)',\(([^)]*)\)\)", re.sub(r"\s+", "", text)):
        found.setdefault(name, []).append([float(v) for v in xyz.split(",")])
    for p in res["points"]:
        assert found.get(p["id"]) == [[p["x_mm"], p["y_mm"], p["z_mm"]]], p["id"]
    parts = step_reader.read(out)
    for role, group in GROUPS.items():
        members = [p for p in res["points"] if p["role"] == role]
        if members:
            assert len(parts[("sled-results", group, f"{group}_points")].vertices) == len(members)
    assert not any(key[-1] == res["points"][0]["id"] for key in parts)
    roles = {name: values["role"] for name, values in step_reader.metadata(out).items()}
    assert roles == {f"{group}_points": role for role, group in GROUPS.items()
                     if any(p["role"] == role for p in res["points"])}
    # Every frame holds one instance of the shared triad, named <frame>_triad and placed as the frame; the
    # triad's edges (shaft and barbs of each arrow) coloured by the axis they run along, X red, Y green, Z blue.
    frames = [("global", ("sled-results", "global"), np.eye(4))] + [
        (s["id"], ("sled-results", "stations", s["id"]),
         np.block([[np.reshape(s["rotation"], (3, 3)), np.c_[[s["x_mm"], s["y_mm"], s["z_mm"]]]], [0, 0, 0, 1]]))
        for s in res["stations"]]
    for name, path, placement in frames:
        triad = parts[(*path, f"{name}_triad")]
        assert _close(triad.placement[:3, 3], placement[:3, 3], 1e-9), name
        assert _close(triad.placement[:3, :3], placement[:3, :3], 1e-14), name
        assert len(triad.edge_colours) == 15
        for ends, colour in triad.edge_colours:
            along = int(np.argmax(np.abs(np.subtract(*ends))))
            assert int(np.argmax(colour)) == along and max(colour) > 2 * sorted(colour)[1], (name, ends, colour)
    assert len([k for k in parts if k[-1].endswith("_triad")]) == len(frames)


def test_big_results_go_light_unless_asked_in_full(sled, tmp_path, monkeypatch, capsys):
    """Above cad.LIGHT_ABOVE points a STEP export is light, and the
    console says so and how to ask for a part per point; --full gives one."""
    from metronet import cad

    d, res, _ = sled
    n, first = len(res["points"]), res["points"][0]
    monkeypatch.setattr(cad, "LIGHT_ABOVE", n - 1)
    auto, full = tmp_path / "auto.step", tmp_path / "full.step"
    assert cli.main(["export", "step", str(d / "sled-results.json"), "-o", str(auto)]) == 0
    assert f"(light: {n} points, more than {n - 1}, each group's one part; --full for a part each)" in \
        capsys.readouterr().out
    parts = step_reader.read(auto)
    assert ("sled-results", "markers", "markers_points") in parts and not any(k[-1] == first["id"] for k in parts)
    assert cli.main(["export", "step", str(d / "sled-results.json"), "-o", str(full), "--full"]) == 0
    assert "(light:" not in capsys.readouterr().out
    part = step_reader.read(full)[("sled-results", GROUPS[first["role"]], first["id"])]
    assert _close(part.vertices, [[first["x_mm"], first["y_mm"], first["z_mm"]]], 1e-9)


def test_step_options_without_a_step_file_are_refused(sled, tmp_path, capsys):
    """--sphere, --ellipsoids, --step-light / --step-full without --step
    (or --light, --full on an export that is not STEP) would be ignored:
    refused, each named, exit 2, nothing written."""
    d, _, _ = sled
    out = tmp_path / "r.json"
    assert cli.main(["adjust", str(d / "sled.json"), "-o", str(out), "--sphere", "38.1", "--step-full"]) == 2
    assert "--sphere, --step-full: STEP options, which go with --step" in capsys.readouterr().err
    dxf = tmp_path / "r.dxf"
    assert cli.main(["export", "dxf", str(d / "sled-results.json"), "-o", str(dxf), "--light"]) == 2
    assert "--light: STEP options, which go with export step" in capsys.readouterr().err
    assert not out.exists() and not dxf.exists()


def test_light_step_ellipsoids(sled, tmp_path):
    """--light --ellipsoids --sphere: one part of ellipsoids, each named by
    its point and on its confidence ellipsoid (semi-axes times 100) to
    1e-9 mm, found by its centre, none for the point the datum holds; one
    part of spheres, each named by its point, centred on it, its radius
    half the diameter."""
    d, res, _ = sled
    out = tmp_path / "light-ellipsoids.step"
    assert cli.main(["export", "step", str(d / "sled-results.json"), "-o", str(out), "--light",
                     "--ellipsoids", "100", "--sphere", "38.1"]) == 0
    names = re.findall(r"MANIFOLD_SOLID_BREP\('([^']*)'", out.read_text(encoding="ascii"))
    held = [p for p in res["points"] if max(p["ellipsoid_mm"]) == 0]
    assert len(held) == 1
    assert sorted(names) == sorted([f"{p['id']}_ell95_x100" for p in res["points"] if p not in held] +
                                   [f"{p['id']}_SMR_D38.1" for p in res["points"]])
    parts = step_reader.read(out)
    (spheres,) = [v for k, v in parts.items() if k[-2:] == ("spheres", "spheres_SMR_D38.1")]
    assert spheres.colour is not None and _close(spheres.placement, np.eye(4), 0)
    balls = step_reader.solids(spheres.shape)
    assert len(balls) == len(res["points"])
    centres = []
    for ball in balls:
        q = step_reader.surface_samples(ball, 9)
        centre = (q.max(axis=0) + q.min(axis=0)) / 2
        # (the samples' rounding at 2 km: 1.4e-9 mm)
        assert np.allclose(np.linalg.norm(q - centre, axis=1), 19.05, rtol=0, atol=1e-8)
        centres.append(centre)
    for p, c in zip(sorted(res["points"], key=lambda p: p["x_mm"] + 1e-3 * p["y_mm"]),
                    sorted(centres, key=lambda c: c[0] + 1e-3 * c[1])):
        assert _close(c, [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9), p["id"]
    (part,) = [v for k, v in parts.items() if k[-2] == "ellipsoids"]
    assert part.colour is not None and _close(part.placement, np.eye(4), 0)
    solids = step_reader.solids(part.shape)
    assert len(solids) == len(names) - len(balls)
    expected = {p["id"]: p for p in res["points"]}
    for solid in solids[::25]:
        q = step_reader.surface_samples(solid, 31)
        centre = (q.max(axis=0) + q.min(axis=0)) / 2
        p = min(res["points"], key=lambda p: np.linalg.norm(np.subtract([p["x_mm"], p["y_mm"], p["z_mm"]], centre)))
        p = expected[p["id"]]
        axes, semi = np.reshape(p["ellipsoid_axes"], (3, 3)), 100 * np.array(p["ellipsoid_mm"])
        local = (q - [p["x_mm"], p["y_mm"], p["z_mm"]]) @ axes.T
        assert np.allclose(((local / semi) ** 2).sum(axis=1), 1.0, rtol=0, atol=1e-9), p["id"]
        assert np.allclose(np.abs(local).max(axis=0), semi, rtol=3e-3, atol=0)


def test_nominal_points_from_a_cad_file(tmp_path, capsys):
    """`transform --nominal part.step`: the source points from a CAD file
    built here with cadquery as a CAD system would write it (a part per
    hole, one vertex each, inside a placed sub-assembly: the placement must
    be applied), matched by name to the measured table; a hole nobody
    measured is carried across as an applied point. The same fit as the
    document with the nominal written out as its source table."""
    import cadquery as cq
    from OCP.gp import gp_Trsf, gp_Vec

    rng = np.random.default_rng(5)
    local = {f"H{k}": xyz for k, xyz in enumerate(rng.uniform(-300, 300, (9, 3)), start=1)}
    offset = np.array([10.0, 20.0, -5.0])
    trsf = gp_Trsf()
    trsf.SetTranslation(gp_Vec(*offset))
    holes = cq.Assembly(name="holes", loc=cq.Location(trsf))
    for k, xyz in local.items():
        holes.add(cq.Compound.makeCompound([cq.Vertex.makeVertex(*xyz)]), name=k)
    part = cq.Assembly(name="bracket")
    part.add(cq.Solid.makeBox(10, 10, 10), name="body")
    part.add(holes)
    part.save(str(tmp_path / "bracket.step"))
    nominal = {k: v + offset for k, v in local.items()}
    placed = {k: v @ np.eye(3) + np.array([3000.0, 100.0, 50.0]) for k, v in nominal.items()}
    measured = [{"id": k, "x_mm": v[0] + rng.normal(0, 0.02), "y_mm": v[1], "z_mm": v[2]}
                for k, v in placed.items() if k != "H9"]
    (tmp_path / "m.json").write_text(json.dumps({"target": measured, "settings": {"model": "rigid", "method": "ls"}}))
    assert cli.main(["transform", str(tmp_path / "m.json"), "--nominal", str(tmp_path / "bracket.step"),
                     "-o", str(tmp_path / "fit.json")]) == 0
    fit = json.loads((tmp_path / "fit.json").read_text())
    source = [{"id": k, "x_mm": v[0], "y_mm": v[1], "z_mm": v[2]} for k, v in nominal.items() if k != "H9"]
    apply = [{"id": "H9", "x_mm": nominal["H9"][0], "y_mm": nominal["H9"][1], "z_mm": nominal["H9"][2]}]
    (tmp_path / "full.json").write_text(json.dumps({"source": source, "target": measured, "apply": apply,
                                                    "settings": {"model": "rigid", "method": "ls"}}))
    assert cli.main(["transform", str(tmp_path / "full.json"), "-o", str(tmp_path / "full-fit.json")]) == 0
    full = json.loads((tmp_path / "full-fit.json").read_text())
    assert _close(fit["matrix"], full["matrix"], 1e-12) and _close(fit["translation"], full["translation"], 1e-9)
    assert [a["id"] for a in fit["applied"]] == ["H9"]
    assert _close([fit["applied"][0][k] for k in ("x_mm", "y_mm", "z_mm")],
                  [full["applied"][0][k] for k in ("x_mm", "y_mm", "z_mm")], 1e-9)
    # A document with a source table of its own as well is refused, nothing written.
    assert cli.main(["transform", str(tmp_path / "full.json"), "--nominal", str(tmp_path / "bracket.step"),
                     "-o", str(tmp_path / "twice.json")]) == 2
    assert "gives the source points; the document has a table 'source' too" in capsys.readouterr().err
    assert not (tmp_path / "twice.json").exists()


def _named_faces(text, names):
    """The STEP text with the cylindrical faces named, in the file's order,
    as a CAD system names hole features (ADVANCED_FACE's name)."""
    surfaces = re.findall(r"#(\d+) = CYLINDRICAL_SURFACE", text)
    assert len(surfaces) == len(names)
    for surface, name in zip(surfaces, names):
        text, n = re.subn(rf"ADVANCED_FACE\(''(,\([^)]*\),#{surface},)", rf"ADVANCED_FACE('{name}'\1", text)
        assert n == 1
    return text


def test_nominal_feature_centres_from_a_cad_file(sled, tmp_path, capsys):
    """Hole centres and a tooling ball from a CAD part built with cadquery:
    a plate of holes at random places (their cylindrical faces named as a
    CAD system names features), in a sub-assembly placed by a translation,
    and a tooling ball part placed in it: each hole's centre is on its axis
    at mid-plate, the ball's its sphere's centre, all carried by the
    placement (exact to 1e-9 mm). Faces of one name that share no axis are
    refused with the feature's name. metronet's own STEP with spheres
    gives each point once, at its coordinates."""
    import cadquery as cq

    from metronet.cad import nominal

    rng = np.random.default_rng(8)
    holes = rng.uniform([-90, -40], [90, 40], (5, 2))
    plate = cq.Workplane("XY").box(200, 100, 12).faces(">Z").workplane().pushPoints(
        [tuple(h) for h in holes]).hole(8)
    offset = np.array([250.0, -40.0, 1000.0])
    part = cq.Assembly(name="fixture", loc=cq.Location(cq.Vector(*offset)))
    part.add(plate, name="plate")
    part.add(cq.Solid.makeSphere(6.35, angleDegrees1=-90), name="TB1", loc=cq.Location(cq.Vector(10, 20, 40)))
    root = cq.Assembly(name="cell")
    root.add(part)
    root.save(str(tmp_path / "fixture.step"))
    text = (tmp_path / "fixture.step").read_text()
    # Which hole a name is: any (the file's order); each centre must be one hole's.
    names = [f"H{k}" for k in range(1, 6)]
    (tmp_path / "named.step").write_text(_named_faces(text, names))
    found = dict(nominal.read_points(tmp_path / "named.step"))
    assert set(found) == set(names) | {"TB1"}
    expected = {tuple(np.round(np.r_[h, 0.0] + offset, 6)) for h in holes}
    assert {tuple(np.round(found[n], 6)) for n in names} == expected
    for n in names:
        assert any(_close(found[n], np.r_[h, 0.0] + offset, 1e-9) for h in holes), n
    assert _close(found["TB1"], offset + [10, 20, 40], 1e-9)
    # Two holes given one name: no common axis.
    (tmp_path / "twice.step").write_text(_named_faces(text, ["H1", "H1", "H3", "H4", "H5"]))
    with pytest.raises(Exception) as refused:
        nominal.read_points(tmp_path / "twice.step")
    assert "the feature 'H1': its 2 cylindrical faces have no common axis" in str(refused.value.problems[0])
    # metronet's own STEP: a vertex and a sphere of every point's name, one point each.
    d, res, _ = sled
    own = dict(nominal.read_points(d / "sled.step"))
    for p in res["points"]:
        assert _close(own[p["id"]], [p["x_mm"], p["y_mm"], p["z_mm"]], 1e-9), p["id"]


def test_scene_reads_only_what_it_converts():
    """Every key scene.py reads of a results object is in scene.READS (the
    keys from_results keeps): a key read but not kept would go missing from
    the CAD file silently."""
    import ast
    tree = ast.parse(open(scene.__file__, encoding="utf-8").read())
    holders = {"results", "res"}

    def key(node):
        return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None

    read = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id in holders:
            read.add(key(node.slice))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get"
              and isinstance(node.func.value, ast.Name) and node.func.value.id in holders and node.args):
            read.add(key(node.args[0]))
        elif (isinstance(node, ast.Compare) and isinstance(node.ops[0], ast.In)
              and isinstance(node.comparators[0], ast.Name) and node.comparators[0].id in holders):
            read.add(key(node.left))
    assert None not in read, "a results key read by a computed name: list it in READS by hand"
    assert len(read) > 10  # the walk found the reads
    assert read <= set(scene.READS), sorted(read - set(scene.READS))


def test_points_read_at_once_are_those_read_one_by_one(sled):
    """A network's points are read in bulk when every one is readable with
    the same optional parts; the same points, exactly, as read one by one
    (which the one point without sigmas below forces; it reads without)."""
    _, res, _ = sled
    at_once = scene.from_results(res, "sled").points
    mixed = copy.deepcopy(res)
    for k in scene.SIGMAS:
        mixed["points"][0][k] = None
    one_by_one = scene.from_results(mixed, "sled").points
    assert one_by_one[0].sigma is None and at_once[0].sigma is not None
    assert len(at_once) == len(one_by_one) == len(res["points"])
    for a, b in zip(at_once, one_by_one):
        assert (a.id, a.group) == (b.id, b.group)
        for field in ("xyz", "semi_axes", "axes") + (("sigma",) if b.sigma is not None else ()):
            assert np.array_equal(getattr(a, field), getattr(b, field)), (a.id, field)
    # A point the bulk read cannot take is found, located, by the one-by-one read.
    mixed["points"][5]["y_mm"] = True
    with pytest.raises(InputError, match=r"points record 6 \(M0006\): x_mm, y_mm, z_mm"):
        scene.from_results(mixed, "sled")
