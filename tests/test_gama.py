"""GNU Gama interoperability (docs/datamodel.md, "GNU Gama"): `metronet import
IN.gkf` and `metronet export gama`.

The reference cases are GNU Gama's own test networks with the results
gama-local stored for them (../shared/reference/datasets/gama: the input
*.gkf and the adjustment *.xml, gama-local 1.13a). They are GPL, so they are
read where the machine keeps them (beside the repository, or where
METRONET_GAMA_CASES says), not copied into the project; without them those
tests skip. The round trips run on networks written here."""

import copy
import json
import math
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import List

import numpy as np
import pytest

from metronet import cli


def _beside(repo: Path) -> List[Path]:
    """The reference data beside `repo`, and beside the repository a clone
    of it was made from (a CI run's clean clone of a local one)."""
    out = [repo.parent]
    origin = subprocess.run(["git", "-C", str(repo), "remote", "get-url", "origin"], capture_output=True, text=True)
    if origin.returncode == 0 and Path(origin.stdout.strip()).is_dir():
        out.append(Path(origin.stdout.strip()).resolve().parent)
    return [p / "shared" / "reference" / "datasets" / "gama" for p in out]


#: Where GNU Gama's test networks are kept (not in the project: GPL): the
#: directory METRONET_GAMA_CASES names, or the reference data beside the
#: repository (../shared/reference/datasets/gama).
GAMA = next((p for p in [Path(os.environ.get("METRONET_GAMA_CASES", "/nonexistent")),
                         *_beside(Path(__file__).resolve().parents[1])]
             if (p / "gama_local_cases.json").is_file()), None)
needs_gama = pytest.mark.skipif(GAMA is None, reason="GNU Gama's test networks (GPL) are not on this machine")
NS = {"g": "http://www.gnu.org/software/gama/gama-local-adjustment"}
#: metronet's (x, y) from gama-local's (x, y), by axes-xy (io/gama's AXES,
#: written out again here from the manual: x east, y north).
EAST_NORTH = {"ne": lambda x, y: (y, x), "sw": lambda x, y: (-y, -x)}


def run(*argv):
    return cli.main([str(a) for a in argv])


def cases():
    if GAMA is None:
        return []
    return json.loads((GAMA / "gama_local_cases.json").read_text())["cases"]


def gama_results(path: Path):
    """gama-local's adjustment XML: the adjusted coordinates (m, its axes)
    in the order it lists them, the standard deviations of its unknowns (mm
    for coordinates, cc for orientations) from the diagonal of its
    covariance (rows: the adjusted coordinates in that order, then the
    orientation shifts), the orientation ids, dof and m0."""
    root = ET.parse(path).getroot()
    adjusted = []
    for p in root.find("g:coordinates/g:adjusted", NS):
        pid = p.find("g:id", NS).text
        for c in p:
            if c.tag.endswith("}id"):
                continue
            adjusted.append((pid, c.tag.split("}")[1].lower(), float(c.text)))
    cov = root.find("g:coordinates/g:cov-mat", NS)
    dim, band = int(cov.find("g:dim", NS).text), int(cov.find("g:band", NS).text)
    values = iter(float(f.text) for f in cov.findall("g:flt", NS))
    sd = []
    for i in range(dim):
        row = [next(values) for _ in range(i, min(i + band, dim - 1) + 1)]
        sd.append(math.sqrt(row[0]))
    orientations = [o.find("g:id", NS).text for o in root.find(".//g:orientation-shifts", NS)]
    summary = root.find("g:network-processing-summary", NS)
    dof = int(summary.find("g:project-equations/g:degrees-of-freedom", NS).text)
    m0 = float(summary.find("g:standard-deviation/g:aposteriori", NS).text)
    apriori = float(summary.find("g:standard-deviation/g:apriori", NS).text)
    return adjusted, sd, orientations, dof, m0 / apriori


@needs_gama
@pytest.mark.parametrize("case", cases(), ids=lambda c: c["input"])
def test_gama_networks_adjust_to_gamas_results(case, tmp_path, capsys):
    # Imported and adjusted, each of Gama's networks gives gama-local's
    # coordinates (1e-3 mm), standard deviations of coordinates and
    # orientations (1e-4 relative: the XML prints 8 digits), degrees of
    # freedom and m0 / sigma_apr. gama-local.gkf is a plan network held by
    # two fixed points; tst-tetrahedron-2 a 3-D one whose height only its
    # constrained coordinates hold (the minimum-norm datum) and whose
    # blunder gama-local leaves out by tol-abs.
    doc, res = tmp_path / "doc.json", tmp_path / "res.json"
    assert run("import", GAMA.parent / case["input"], "-o", doc) == 0
    assert run("adjust", doc, "-o", res) == 0
    out = json.loads(res.read_text())
    points = {p["id"]: p for p in out["points"]}
    stations = {s["id"]: s for s in out["stations"]}
    adjusted, sd, orientations, dof, sigma0 = gama_results(GAMA.parent / case["expected_output"])
    assert out["summary"]["dof"] == dof == case["dof"]
    assert out["summary"]["sigma0"] == pytest.approx(sigma0, rel=1e-5)
    to_metronet = EAST_NORTH[case["axes_xy"]]
    for k, (pid, axis, value) in enumerate(adjusted):
        p = points[pid]
        if axis == "z":
            mine, sigma = p["z_mm"], p["sz_mm"]
        else:
            # The other gama axis is the same point's: unit vectors mapped.
            ex, ey = to_metronet(1.0, 0.0) if axis == "x" else to_metronet(0.0, 1.0)
            k_m = 0 if ex else 1
            mine = (p["x_mm"], p["y_mm"])[k_m] * (ex or ey)
            sigma = (p["sx_mm"], p["sy_mm"])[k_m]
        assert mine == pytest.approx(value * 1000.0, abs=1e-3), (pid, axis)
        assert sigma == pytest.approx(sd[k], rel=1e-4), (pid, axis)
    for k, sid in enumerate(orientations):
        s_cc = sd[len(adjusted) + k]
        assert stations[sid]["s_orientation_arcsec"][0] == pytest.approx(s_cc * 0.324, rel=1e-4), sid
    if case["dof"] == 37:  # the plan network leaves heights out of its results
        assert all(p["z_mm"] is None and p["sz_mm"] is None for p in out["points"])
        assert out["summary"]["dimension"] == "2d"
    capsys.readouterr()


@needs_gama
@pytest.mark.parametrize("case", cases(), ids=lambda c: c["input"])
def test_gama_networks_export_and_import_to_the_same_document(case, tmp_path):
    first, gkf, again = tmp_path / "a.json", tmp_path / "a.gkf", tmp_path / "b.json"
    assert run("import", GAMA.parent / case["input"], "-o", first) == 0
    assert run("export", "gama", first, "-o", gkf) == 0
    assert run("import", gkf, "-o", again) == 0
    assert json.loads(first.read_text()) == json.loads(again.read_text())


def _plan_and_height_network(noise=0.3):
    """A network written here: four levelled stations over points of a
    400 m quadrilateral and a fifth point, two fixed in plan and one in
    height, read in hz, v, sd (one in hd), with a height difference and a
    coordinate difference, angles in degrees, gon and d-m-s, the instrument
    model weighting them (no stated sigma), centred as the import centres
    (0.001 mm, one sigma): the readings from the geometry
    and a fixed pattern of small errors."""
    pts = {"A": (0.0, 0.0, 100.0), "B": (400_000.0, 10_000.0, 1_200.0), "C": (390_000.0, 380_000.0, -800.0),
           "D": (-20_000.0, 410_000.0, 500.0), "E": (200_000.0, 190_000.0, 2_000.0)}
    instrument = {"id": "ts", "kind": "total_station", "distance_a_mm": 2.0, "distance_b_ppm": 2.0,
                  "angle_arcsec": 2.0, "coverage_k": 2, "hz_direction": "cw", "station_centring_mm": 0.002}
    stations, observations = [], []
    for n, (s, turn) in enumerate((("A", 10.0), ("B", 200.0), ("C", 33.0), ("D", 290.0))):
        stations.append({"id": f"S{s}", "instrument": "ts", "levelled": True, "point": s,
                         "instrument_height_mm": 1_500.0 + 10 * n})
        t = (pts[s][0], pts[s][1], pts[s][2] + 1_500.0 + 10 * n)
        for k, (q, x) in enumerate(pts.items()):
            if q == s:
                continue
            err = noise * math.sin(7 * n + 3 * k)
            d = [x[i] - t[i] for i in range(3)]
            hd = math.hypot(d[0], d[1])
            azimuth = math.degrees(math.atan2(d[0], d[1]))  # clockwise from north
            hz = (azimuth - turn + err / 3600) % 360.0
            v = math.degrees(math.atan2(hd, d[2])) + err / 3600
            row = {"station": f"S{s}", "point": q}
            if k % 3 == 0:
                row["hz_gon"], row["v_gon"] = hz / 0.9, v / 0.9
            elif k % 3 == 1:
                row["hz_deg"], row["v_deg"] = hz, v
            else:
                deg = int(hz)
                minutes = int((hz - deg) * 60)
                row["hz_dms"] = f"{deg}-{minutes}-{(hz - deg - minutes / 60) * 3600:.6f}"
                row["v_deg"] = v
            if n == 2 and k == 0:
                row["hd_mm"] = hd + err
            else:
                row["sd_mm"] = math.dist(x, t) + err
            observations.append(row)
    points = [{"id": p, "role": "marker", "x_mm": x[0], "y_mm": x[1], "z_mm": x[2]} for p, x in pts.items()]
    points[0].update(role="control", sigma_mm=0.0)
    points[1].update(role="control", sigma_x_mm=0.0, sigma_y_mm=0.0)
    return {"instruments": [instrument], "stations": stations, "points": points, "observations": observations,
            "height_differences": [{"from": "A", "to": "E", "dh_mm": 1_900.4, "sigma_mm": 0.5}],
            "coordinate_differences": [{"from": "B", "to": "E", "dx_mm": -200_000.2, "dy_mm": 180_000.3,
                                        "dz_mm": 800.1, "sigma_x_mm": 1.0, "sigma_y_mm": 1.2, "sigma_z_mm": 2.0,
                                        "sigma_xy_mm2": 0.3, "sigma_xz_mm2": -0.2, "sigma_yz_mm2": 0.1}],
            "settings": {"datum": "control", "earth_model": "flat"}}


def test_a_network_exported_to_gama_adjusts_the_same_once_imported_again(tmp_path, capsys):
    # A metronet network (angles in three units, the instrument model
    # weighting it) written as gama-local input and read back: the same
    # adjustment, to 1e-6 mm and 1e-9 in sigma0; every observation now
    # states the sigma the instrument model gave it.
    doc = tmp_path / "net.json"
    doc.write_text(json.dumps(_plan_and_height_network()))
    gkf, back = tmp_path / "net.gkf", tmp_path / "back.json"
    assert run("export", "gama", doc, "-o", gkf) == 0
    text = gkf.read_text()
    assert '<point id="A" x="0" y="0" z="0.1" fix="xyz" />' in text
    assert "<vectors>" in text and "<height-differences>" in text
    assert run("import", gkf, "-o", back) == 0
    imported = json.loads(back.read_text())
    assert all("sigma_hz_arcsec" in r for r in imported["observations"])
    # Both solved to convergence, so that the comparison sees the documents.
    for d, net in ((doc, _plan_and_height_network()), (back, imported)):
        net["settings"]["tolerance"] = 1e-9
        d.write_text(json.dumps(net))
    results = []
    for d in (doc, back):
        res = tmp_path / f"{d.stem}-res.json"
        assert run("adjust", d, "-o", res) == 0
        results.append(json.loads(res.read_text()))
    a, b = results
    assert b["summary"]["sigma0"] == pytest.approx(a["summary"]["sigma0"], rel=1e-9)
    assert b["summary"]["dof"] == a["summary"]["dof"]
    for p, q in zip(a["points"], b["points"]):
        for k in ("x_mm", "y_mm", "z_mm"):
            assert q[k] == pytest.approx(p[k], abs=1e-6)
        for k in ("sx_mm", "sy_mm", "sz_mm"):
            assert q[k] == pytest.approx(p[k], rel=1e-9, abs=1e-12)
    capsys.readouterr()


def test_coordinates_only_is_written_as_gamas_default_with_a_warning(tmp_path, capsys):
    """covariance = none has no gama-local counterpart (gama always
    computes the covariance): the default's sigma-act, and a warning that
    says so, naming the file."""
    net = _plan_and_height_network()
    net["settings"]["covariance"] = "none"
    doc, gkf = tmp_path / "net.json", tmp_path / "net.gkf"
    doc.write_text(json.dumps(net))
    capsys.readouterr()
    assert run("export", "gama", doc, "-o", gkf) == 0
    assert 'sigma-act="aposteriori"' in gkf.read_text()
    assert f"{doc}: settings: covariance = none has no counterpart in gama-local" in capsys.readouterr().err


def test_a_plan_network_round_trips_and_leaves_heights_out(tmp_path, capsys):
    # The same quadrilateral in plan (directions and horizontal distances,
    # dimension 2d): exported as gama-local, with no heights, and imported
    # back as a plan network; its results give no z.
    net = _plan_and_height_network()
    for r in net["observations"]:
        for k in [k for k in r if k.startswith("v_")]:
            del r[k]
        if "sd_mm" in r:
            r["hd_mm"] = r.pop("sd_mm") * 0.999999  # near enough a horizontal distance for this test
    for s in net["stations"]:
        del s["instrument_height_mm"]
    del net["height_differences"], net["coordinate_differences"]
    net["points"][0].update(sigma_x_mm=0.0, sigma_y_mm=0.0)
    del net["points"][0]["sigma_mm"]
    net["settings"]["dimension"] = "2d"
    # A station over E with directions alone: its backsights turn it.
    net["stations"].append({"id": "SE", "instrument": "ts", "levelled": True, "point": "E"})
    for q, hz in (("A", 12.5), ("B", 140.25), ("C", 217.0)):
        net["observations"].append({"station": "SE", "point": q, "hz_deg": hz})
    doc, gkf, back, res = (tmp_path / n for n in ("plan.json", "plan.gkf", "back.json", "res.json"))
    doc.write_text(json.dumps(net))
    assert run("export", "gama", doc, "-o", gkf) == 0
    assert " z=" not in gkf.read_text()
    assert run("import", gkf, "-o", back) == 0
    imported = json.loads(back.read_text())
    assert imported["settings"]["dimension"] == "2d"
    assert run("adjust", back, "-o", res) == 0
    out = json.loads(res.read_text())
    assert all(p["z_mm"] is None for p in out["points"]) and all(s["z_mm"] is None for s in out["stations"])
    # Its workbook (the chainage without heights) and report are written;
    # CAD, which needs heights, is refused in one line.
    book, page = tmp_path / "res.xlsx", tmp_path / "res.html"
    assert run("adjust", back, "-o", book, "--report", page) == 0
    assert book.stat().st_size > 0 and "Plan view" in page.read_text(encoding="utf-8")
    capsys.readouterr()
    assert run("export", "step", res, "-o", tmp_path / "res.step") == 2
    assert "a plan network's results (dimension 2d) have no heights" in capsys.readouterr().err


def test_a_plan_network_refuses_what_needs_heights(tmp_path, capsys):
    # dimension 2d with a slope distance, a zenith angle, a height
    # difference and a station not over a point: every one located, exit 2.
    net = _plan_and_height_network()
    net["settings"]["dimension"] = "2d"
    net["stations"].append({"id": "free", "instrument": "ts", "levelled": True})
    net["observations"].append({"station": "free", "point": "A", "hz_deg": 1.0, "hd_mm": 5_000.0})
    doc = tmp_path / "plan.json"
    doc.write_text(json.dumps(net))
    assert run("adjust", doc, "-o", tmp_path / "res.json") == 2
    err = capsys.readouterr().err
    assert "column 'sd_mm'" in err and "zenith angles" in err and "table 'height_differences'" in err
    assert "table 'stations', record 5, column 'point'" in err
    assert not (tmp_path / "res.json").exists()


BAD = """<?xml version="1.0" ?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network axes-xy="ne">
<parameters sigma-act="aposteriori" />
<points-observations direction-stdev="10" distance-stdev="5">
<point id="1" x="0" y="0" fix="xy" />
<point id="2" x="100" y="0" fix="xy" colour="red" />
<point id="3" adj="xy" />
<obs from="1">
  <direction to="2" val="0" />
  <direction to="3" val="50.x" />
  <angle bs="2" fs="3" val="50" />
  <distance to="3" val="70.71" />
</obs>
<obs>
  <distance from="2" to="3" val="70.71" />
</obs>
</points-observations>
</network>
</gama-local>
"""


def test_a_gama_document_with_problems_is_refused_every_one_located(tmp_path, capsys):
    source, out = tmp_path / "bad.gkf", tmp_path / "out.json"
    source.write_text(BAD)
    assert run("import", source, "-o", out) == 2
    err = capsys.readouterr().err
    assert "line 7, column 'colour'" in err
    assert "line 11, column 'val': <direction>: val '50.x' is not a number" in err
    assert "line 12, column 'stdev': <angle>: no stdev and no angle-stdev in <points-observations>" in err
    assert "line 15: <obs>: a set without a standpoint" in err
    assert not out.exists()
    # Out-of-range parameters and a levelling line of negative length.
    source.write_text(SPREAD.replace('sigma-apr="4"', 'sigma-apr="-4" tol-abs="-1"').replace('dist="0.25"',
                                                                                            'dist="-0.25"'))
    assert run("import", source, "-o", out) == 2
    err = capsys.readouterr().err
    assert "column 'sigma-apr'" in err and "column 'tol-abs'" in err and "column 'dist'" in err
    assert "Traceback" not in err and not out.exists()


def _adjusted(tmp_path, net, name):
    doc, res = tmp_path / f"{name}.json", tmp_path / f"{name}-res.json"
    doc.write_text(json.dumps(net))
    code = run("adjust", doc, "-o", res)
    return code, (json.loads(res.read_text()) if code == 0 else None)


def _without_height_control():
    net = _plan_and_height_network()
    del net["points"][0]["sigma_mm"]
    net["points"][0].update(sigma_x_mm=0.0, sigma_y_mm=0.0)
    del net["height_differences"]
    net["settings"]["tolerance"] = 1e-9
    return net


def test_datum_points_hold_the_height_the_control_leaves_free(tmp_path, capsys):
    # Two points known in plan, none in height: the height is free (exit
    # 3). One datum point holds it as holding that point's height would (the
    # S-transformation onto one point's z is fixing it): the same
    # coordinates and standard deviations. Two hold their mean height at the
    # mean of their given heights, and that mean has no variance.
    net = _without_height_control()
    assert _adjusted(tmp_path, net, "free")[0] == 3
    assert "the height of the network" in capsys.readouterr().err
    one = _without_height_control()
    one["points"][2]["datum"] = True
    held = _without_height_control()
    held["points"][2].update(role="control", sigma_z_mm=0.0)
    (code_a, a), (code_b, b) = _adjusted(tmp_path, one, "one"), _adjusted(tmp_path, held, "held")
    assert code_a == code_b == 0
    assert a["summary"]["dof"] == b["summary"]["dof"]
    assert a["summary"]["sigma0"] == pytest.approx(b["summary"]["sigma0"], rel=1e-9)
    for p, q in zip(a["points"], b["points"]):
        for k in ("x_mm", "y_mm", "z_mm"):
            assert p[k] == pytest.approx(q[k], abs=1e-6), (p["id"], k)
        for k in ("sx_mm", "sy_mm", "sz_mm"):
            assert p[k] == pytest.approx(q[k], rel=1e-6, abs=1e-9), (p["id"], k)
    two = _without_height_control()
    for p in two["points"][2:4]:
        p["datum"] = True
    code, c = _adjusted(tmp_path, two, "two")
    assert code == 0
    given = [p["z_mm"] for p in two["points"][2:4]]
    got = [p for p in c["points"] if p["id"] in ("C", "D")]
    assert sum(p["z_mm"] for p in got) == pytest.approx(sum(given), abs=1e-6)
    # var(zC + zD) = szC^2 + szD^2 + 2 cov = 0: with szC = szD, cov = -sz^2.
    assert got[0]["sz_mm"] == pytest.approx(got[1]["sz_mm"], rel=1e-6)
    capsys.readouterr()


def test_a_datum_point_needs_its_coordinates(tmp_path, capsys):
    net = _without_height_control()
    del net["points"][2]["z_mm"]
    net["points"][2]["datum"] = True
    assert _adjusted(tmp_path, net, "bad")[0] == 2
    assert "table 'points', record 3, column 'datum'" in capsys.readouterr().err


def test_azimuths_of_the_lines_adjust_as_the_geometry_gives_them(tmp_path, capsys):
    # Noise-free readings with the directions of station SC replaced by the
    # lines' azimuths (clockwise from north, as a gyro-theodolite gives
    # them; one direction kept, which the station's orientation needs): the
    # adjustment gives the points as the noise-free directions do and the
    # azimuths no residual. Exported to gama-local they are <azimuth>s and
    # read back the same. Azimuths refused with the track datum, beside a
    # direction in one row, and as a station's only horizontal readings.
    net = _noise_free()
    geometry = {p["id"]: (p["x_mm"], p["y_mm"]) for p in net["points"]}
    sc = [r for r in net["observations"] if r["station"] == "SC"]
    for r in sc[1:]:
        for k in [k for k in r if k.startswith("hz_")]:
            del r[k]
        dx, dy = (geometry[r["point"]][i] - geometry["C"][i] for i in range(2))
        r["az_deg"] = math.degrees(math.atan2(dx, dy)) % 360.0
    code, res = _adjusted(tmp_path, net, "az")
    assert code == 0
    residuals = [r["res_az_arcsec"] for r in res["observations"] if r.get("res_az_arcsec") is not None]
    assert len(residuals) == 3 and max(map(abs, residuals)) < 1e-6
    for p in res["points"]:
        for k, v in zip(("x_mm", "y_mm"), geometry[p["id"]]):
            assert p[k] == pytest.approx(v, abs=1e-5)
    doc, gkf, back = tmp_path / "az.json", tmp_path / "az.gkf", tmp_path / "az-back.json"
    assert run("export", "gama", doc, "-o", gkf) == 0
    assert gkf.read_text().count("<azimuth ") == 3
    assert run("import", gkf, "-o", back) == 0
    imported = json.loads(back.read_text())
    assert sum(1 for r in imported["observations"] if "az_gon" in r) == 3
    imported["settings"]["tolerance"] = 1e-9
    code, again = _adjusted(tmp_path, imported, "az-again")
    assert code == 0 and again["summary"]["sigma0"] == pytest.approx(res["summary"]["sigma0"], abs=1e-9)
    capsys.readouterr()
    bad = copy.deepcopy(net)
    bad["settings"]["datum"] = "track"
    assert _adjusted(tmp_path, bad, "track")[0] == 2
    assert "setting 'datum': azimuths (az) are of grid north" in capsys.readouterr().err
    bad = copy.deepcopy(net)
    bad["observations"][sc_index(bad)]["hz_deg"] = 1.0
    assert _adjusted(tmp_path, bad, "both")[0] == 2
    assert "column 'az_deg': give a direction (hz) or an azimuth (az), not both" in capsys.readouterr().err
    bad = copy.deepcopy(net)
    for r in bad["observations"]:
        if r["station"] == "SC" and "az_deg" not in r:
            for k in [k for k in r if k.startswith("hz_")]:
                del r[k]
            r["az_deg"] = 10.0
    assert _adjusted(tmp_path, bad, "only")[0] == 2
    assert "table 'stations', record 3: its readings are azimuths and no direction (hz)" in capsys.readouterr().err


def _noise_free():
    """The quadrilateral's readings without errors, without the
    differences (which are not), solved to convergence."""
    net = _plan_and_height_network(noise=0.0)
    del net["height_differences"], net["coordinate_differences"]
    net["settings"]["tolerance"] = 1e-9
    return net


def sc_index(net):
    """The first reading of station SC that has an azimuth."""
    return next(i for i, r in enumerate(net["observations"]) if r["station"] == "SC" and "az_deg" in r)


SPREAD = """<?xml version="1.0" ?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network>
<parameters sigma-apr="4" />
<points-observations direction-stdev="10" distance-stdev="2" zenith-angle-stdev="10">
<point id="A" x="0" y="0" z="0" />
<point id="A" fix="xyz" />
<point id="B" x="100" y="0" fix="xy" />
<point id="B" z="1" fix="z" />
<point id="C" adj="xyz" />
<obs from="A">
  <direction to="B" val="0" />
  <s-distance to="B" val="100.005" />
  <direction to="X" val="50" />
  <s-distance to="X" val="70" />
</obs>
<height-differences>
  <dh from="A" to="B" val="1.002" dist="0.25" />
</height-differences>
<coordinates>
  <point id="D" x="1" y="2" z="3" />
  <cov-mat dim="3" band="0"> 4 9 16 </cov-mat>
</coordinates>
</points-observations>
</network>
</gama-local>
"""


def test_gama_points_spread_over_elements_and_what_gama_drops(tmp_path, capsys):
    # A point's attributes over two <point>s make one point; a point only in
    # <coordinates> is a control point weighted by its covariance; readings
    # of an undeclared point are left out with a warning naming the line
    # (gama-local drops them); a height difference without stdev has
    # sigma-apr sqrt(dist in km) = 4 sqrt(0.25) = 2 mm.
    source, out = tmp_path / "spread.gkf", tmp_path / "spread.json"
    source.write_text(SPREAD)
    assert run("import", source, "-o", out) == 0
    err = capsys.readouterr().err
    assert "line 14: a reading A -> X of undeclared point X: left out" in err
    assert "points without observations, left out: C\n" in err
    doc = json.loads(out.read_text())
    points = {p["id"]: p for p in doc["points"]}
    assert points["A"]["sigma_x_mm"] == points["A"]["sigma_z_mm"] == 0.0
    assert (points["B"]["x_mm"], points["B"]["z_mm"], points["B"]["sigma_z_mm"]) == (0.0, 1000.0, 0.0)
    assert points["D"]["role"] == "control" and points["D"]["sigma_y_mm"] == 2.0  # gama's x: metronet's y
    assert [r["point"] for r in doc["observations"]] == ["B"]
    assert doc["height_differences"] == [{"from": "A", "to": "B", "dh_mm": 1002.0, "sigma_mm": 2.0}]


def _levelling():
    """A levelling network written here: benchmark BM1 held, three marks
    P1-P3, a loop with a misclosure and a cross line."""
    lines = [("BM1", "P1", 1234.5, 1.0), ("P1", "P2", -567.8, 1.5), ("P2", "P3", 890.1, 1.2),
             ("P3", "BM1", -1556.3, 2.0), ("P1", "P3", 322.9, 1.1)]
    return {"instruments": [], "stations": [], "observations": [],
            "points": [{"id": "BM1", "role": "control", "z_mm": 100_000.0, "sigma_z_mm": 0.0},
                       *({"id": p, "role": "marker"} for p in ("P1", "P2", "P3"))],
            "height_differences": [{"from": a, "to": b, "dh_mm": d, "sigma_mm": s} for a, b, d, s in lines],
            "settings": {"datum": "control", "earth_model": "flat", "dimension": "1d"}}, lines


def test_a_height_network_adjusts_as_weighted_least_squares_of_its_levelling(tmp_path, capsys):
    # dimension 1d: the heights by weighted least squares of the height
    # differences, computed here independently with numpy (A z = dh, P =
    # 1/sigma^2, BM1 held): the same heights, a-posteriori sigmas and dof;
    # x and y null. Exported to gama-local and imported back: a height
    # network again, adjusting the same.
    import numpy as np

    net, lines = _levelling()
    code, res = _adjusted(tmp_path, net, "level")
    assert code == 0
    unknown = ["P1", "P2", "P3"]
    a = np.zeros((len(lines), 3))
    b = np.zeros(len(lines))
    for i, (f, t, d, _) in enumerate(lines):
        b[i] = d
        for p, sign in ((f, -1.0), (t, 1.0)):
            if p == "BM1":
                b[i] -= sign * 100_000.0
            else:
                a[i, unknown.index(p)] += sign
    w = np.diag([1 / s ** 2 for *_, s in lines])
    n = a.T @ w @ a
    z = np.linalg.solve(n, a.T @ w @ b)
    v = b - a @ z
    dof = len(lines) - 3
    s0 = math.sqrt(v @ w @ v / dof)
    cov = s0 ** 2 * np.linalg.inv(n)
    points = {p["id"]: p for p in res["points"]}
    assert res["summary"]["dof"] == dof and res["summary"]["sigma0"] == pytest.approx(s0, rel=1e-9)
    assert res["summary"]["dimension"] == "1d"
    for k, p in enumerate(unknown):
        assert points[p]["z_mm"] == pytest.approx(z[k], abs=1e-9)
        assert points[p]["sz_mm"] == pytest.approx(math.sqrt(cov[k, k]), rel=1e-9)
        assert points[p]["x_mm"] is None and points[p]["sx_mm"] is None
    doc, gkf, back = tmp_path / "level.json", tmp_path / "level.gkf", tmp_path / "back.json"
    assert run("export", "gama", doc, "-o", gkf) == 0
    assert run("import", gkf, "-o", back) == 0
    imported = json.loads(back.read_text())
    assert imported["settings"]["dimension"] == "1d"
    code, again = _adjusted(tmp_path, imported, "again")
    assert code == 0 and [p["z_mm"] for p in again["points"]] == pytest.approx([p["z_mm"] for p in res["points"]])
    capsys.readouterr()
    bad, _ = _levelling()
    bad["points"][1].update(role="control", x_mm=0.0, y_mm=0.0, sigma_x_mm=0.0, sigma_y_mm=0.0)
    bad["settings"]["datum"] = "track"
    assert _adjusted(tmp_path, bad, "bad")[0] == 2
    err = capsys.readouterr().err
    assert "a height network (dimension = 1d) takes the control or free datum" in err
    assert "table 'points', record 2, column 'sigma_x_mm'" in err


def test_direction_sets_turned_by_their_offsets_adjust_as_the_geometry_gives_them(tmp_path, capsys):
    # Noise-free readings, every other direction of stations SA and SC in a
    # second set whose circle is turned by 37.5 deg (clockwise, as the
    # instrument counts): the adjustment gives the points as one set does,
    # the offsets 37.5 deg and no residual, at the cost of one degree of
    # freedom per set. Exported to gama-local a set is an <obs> of its own,
    # read back as the station's second set: the same again.
    net = _noise_free()
    code, one = _adjusted(tmp_path, copy.deepcopy(net), "one-set")
    assert code == 0
    turned = 0
    for r in net["observations"]:
        if r["station"] in ("SA", "SC") and "hz_dms" not in r and turned % 2 == 0:
            r["set"] = "II"
            if "hz_deg" in r:
                r["hz_deg"] = (r["hz_deg"] - 37.5) % 360.0
            else:
                r["hz_gon"] = (r["hz_gon"] - 37.5 / 0.9) % 400.0
        turned += r["station"] in ("SA", "SC")
    geometry = {p["id"]: (p["x_mm"], p["y_mm"], p["z_mm"]) for p in net["points"]}
    code, res = _adjusted(tmp_path, net, "sets")
    assert code == 0
    assert res["summary"]["dof"] == one["summary"]["dof"] - 2
    sets = {(s["station"], s["set"]): s for s in res["sets"]}
    assert set(sets) == {("SA", "II"), ("SC", "II")}
    for s in sets.values():
        assert s["offset_deg"] == pytest.approx(37.5, abs=1e-8) and s["s_offset_arcsec"] > 0 and s["readings"] >= 1
    assert max(abs(r["res_hz_arcsec"]) for r in res["observations"] if r.get("res_hz_arcsec") is not None) < 1e-5
    assert {r.get("set") for r in res["observations"] if r["station"] == "SA"} == {None, "II"}
    for p in res["points"]:
        for k, v in zip(("x_mm", "y_mm", "z_mm"), geometry[p["id"]]):
            assert p[k] == pytest.approx(v, abs=1e-5)
    doc, gkf, back = tmp_path / "sets.json", tmp_path / "sets.gkf", tmp_path / "sets-back.json"
    assert run("export", "gama", doc, "-o", gkf) == 0
    assert gkf.read_text().count("<obs ") == 6
    assert run("import", gkf, "-o", back) == 0
    imported = json.loads(back.read_text())
    assert len(imported["stations"]) == 4
    assert sum(1 for r in imported["observations"] if r.get("set") == "2") == sum(
        1 for r in net["observations"] if r.get("set") == "II")
    imported["settings"]["tolerance"] = 1e-9
    code, again = _adjusted(tmp_path, imported, "sets-again")
    assert code == 0 and again["summary"]["dof"] == res["summary"]["dof"]
    assert sorted(s["offset_deg"] for s in again["sets"]) == pytest.approx([37.5, 37.5], abs=1e-8)
    capsys.readouterr()
    bad = copy.deepcopy(net)
    bad["instruments"].append({"id": "scanner", "kind": "generic", "point_a_mm": 0.1})
    bad["stations"].append({"id": "SG", "instrument": "scanner"})
    bad["observations"] += [{"station": "SG", "point": p, "x_mm": x, "y_mm": y, "z_mm": z, "set": "1"}
                            for p, (x, y, z) in geometry.items()]
    assert _adjusted(tmp_path, bad, "cartesian")[0] == 2
    err = capsys.readouterr().err
    assert "column 'set': a set is of directions (hz): a Cartesian reading has none" in err
    assert err.count("a Cartesian reading has none") == len(geometry)


def test_angles_between_two_targets_adjust_as_the_geometry_gives_them(tmp_path, capsys):
    # Noise-free angles at SB and SD from each target to the next (in the
    # instrument's clockwise sense, from the geometry), in degrees, gon
    # and d-m-s, beside the directions: the adjustment gives the points as
    # the geometry and the angles no residual; each angle is one degree of
    # freedom more. Exported to gama-local they are <angle>s
    # (bs, fs), read back the same.
    net = _noise_free()
    code, one = _adjusted(tmp_path, copy.deepcopy(net), "no-angles")
    assert code == 0
    geometry = {p["id"]: (p["x_mm"], p["y_mm"]) for p in net["points"]}

    def bearing(at, p):  # clockwise from north, degrees
        return math.degrees(math.atan2(geometry[p][0] - geometry[at][0], geometry[p][1] - geometry[at][1]))

    angles = []
    for s, at in (("SB", "B"), ("SD", "D")):
        targets = [q for q in geometry if q != at]
        for k, (a, b) in enumerate(zip(targets, targets[1:])):
            value = (bearing(at, b) - bearing(at, a)) % 360.0
            row = {"station": s, "from": a, "to": b}
            if k % 3 == 0:
                row["angle_deg"] = value
            elif k % 3 == 1:
                row["angle_gon"] = value / 0.9
            else:
                d, m = int(value), int((value - int(value)) * 60)
                row["angle_dms"] = f"{d}-{m}-{(value - d - m / 60) * 3600:.7f}"
            angles.append(row)
    net["angles"] = angles
    code, res = _adjusted(tmp_path, net, "angles")
    assert code == 0
    assert res["summary"]["dof"] == one["summary"]["dof"] + len(angles)
    assert len(res["angles"]) == len(angles)
    for r, a in zip(res["angles"], angles):
        assert (r["from"], r["to"]) == (a["from"], a["to"])
        assert abs(r["res_arcsec"]) < 1e-4 and r["r"] > 0
        # sqrt(2) times the instrument's hz sigma (2 arcsec at k = 2)
        assert r["sigma_arcsec"] == pytest.approx(math.sqrt(2.0), rel=1e-12)
    assert res["angles"][0]["angle_deg"] == pytest.approx(angles[0]["angle_deg"], abs=1e-9)
    for p in res["points"]:
        for k, v in zip(("x_mm", "y_mm"), geometry[p["id"]]):
            assert p[k] == pytest.approx(v, abs=1e-5)
    doc, gkf, back = tmp_path / "angles.json", tmp_path / "angles.gkf", tmp_path / "angles-back.json"
    assert run("export", "gama", doc, "-o", gkf) == 0
    assert gkf.read_text().count("<angle ") == len(angles)
    assert run("import", gkf, "-o", back) == 0
    imported = json.loads(back.read_text())
    assert len(imported["angles"]) == len(angles)
    imported["settings"]["tolerance"] = 1e-9
    code, again = _adjusted(tmp_path, imported, "angles-again")
    assert code == 0 and again["summary"]["dof"] == res["summary"]["dof"]
    for p, q in zip(res["points"], again["points"]):
        assert q["x_mm"] == pytest.approx(p["x_mm"], abs=1e-6) and q["y_mm"] == pytest.approx(p["y_mm"], abs=1e-6)
    capsys.readouterr()
    bad = copy.deepcopy(net)
    del bad["angles"][0]["angle_deg"]
    bad["angles"][1]["to"] = bad["angles"][1]["from"]
    bad["instruments"][0]["target_centring_mm"] = 1.0
    bad["angles"][2]["sigma_angle_arcsec"] = 2.0
    assert _adjusted(tmp_path, bad, "bad")[0] == 2
    err = capsys.readouterr().err
    assert "table 'angles', record 1, column 'angle_deg': no angle" in err
    assert "table 'angles', record 2, column 'to': an angle needs two different points" in err
    assert err.count("target_centring_mm needs the distances to the two targets") == len(angles) - 2


TRILATERATION = """<?xml version="1.0" ?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network axes-xy="en">
<parameters sigma-act="apriori" />
<points-observations distance-stdev="2">
<point id="1" x="0" y="0" fix="xy" />
<point id="2" x="400" y="20" fix="xy" />
<point id="3" x="380" y="390" adj="xy" />
<point id="4" x="-10" y="410" adj="xy" />
<obs from="1"> <distance to="3" val="544.8728" /> <distance to="4" val="410.2255" /> </obs>
<obs from="2"> <distance to="3" val="370.7246" /> <distance to="4" val="566.0735" /> </obs>
<obs from="3"> <distance to="4" val="391.0098" stdev="3" /> </obs>
</points-observations>
</network>
</gama-local>
"""


def test_a_trilateration_adjusts_as_weighted_least_squares_of_its_distances(tmp_path, capsys):
    # gama-local sets of distances alone (no directions): stations no
    # reading orients, their orientation held. The adjusted points and their
    # sigmas (a priori) as weighted least squares of the five distances,
    # computed here independently (numpy, Gauss-Newton).
    gkf, doc, res = tmp_path / "tri.gkf", tmp_path / "tri.json", tmp_path / "tri-res.json"
    gkf.write_text(TRILATERATION)
    assert run("import", gkf, "-o", doc) == 0
    net = json.loads(doc.read_text())
    assert net["settings"]["dimension"] == "2d" and len(net["stations"]) == 3
    net["settings"]["tolerance"] = 1e-10
    doc.write_text(json.dumps(net))
    assert run("adjust", doc, "-o", res) == 0
    out = json.loads(res.read_text())
    assert all(s["hz_orientation_deg"] is None for s in out["stations"])
    known = {"1": (0.0, 0.0), "2": (400_000.0, 20_000.0)}
    lines = [("1", "3", 544_872.8, 2.0), ("1", "4", 410_225.5, 2.0), ("2", "3", 370_724.6, 2.0),
             ("2", "4", 566_073.5, 2.0), ("3", "4", 391_009.8, 3.0)]
    q = np.array([380_000.0, 390_000.0, -10_000.0, 410_000.0])

    def residuals(q):
        xy = {**known, "3": q[0:2], "4": q[2:4]}
        return np.array([(d - math.dist(xy[a], xy[b])) / s for a, b, d, s in lines])

    for _ in range(10):
        jac = np.column_stack([(residuals(q + h) - residuals(q - h)) / 2e-3 for h in np.eye(4) * 1e-3])
        q = q - np.linalg.lstsq(jac, residuals(q), rcond=None)[0]
    sd = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)))
    r = residuals(q)
    assert out["summary"]["sigma0"] == pytest.approx(math.sqrt(r @ r / 1), rel=1e-5)
    points = {p["id"]: p for p in out["points"]}
    for k, pid in enumerate(("3", "4")):
        assert [points[pid]["x_mm"], points[pid]["y_mm"]] == pytest.approx(q[2 * k:2 * k + 2].tolist(), abs=1e-4)
        assert [points[pid]["sx_mm"], points[pid]["sy_mm"]] == pytest.approx(sd[2 * k:2 * k + 2].tolist(), rel=1e-4)
    capsys.readouterr()
