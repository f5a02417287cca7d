"""Reports people read (issue 14): the HTML report of adjust, transform and
pose opened in a real browser (headless Chromium, Debian's chromium, which
.ci/run installs), its figures checked against independent geometry, and
the results workbook's Summary and chainage chart data. Expected values come
from the results JSON of the same run or are computed here."""

import json
import math
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import openpyxl
import pytest

import metronet
from metronet import _core, cli
from metronet.documents import network as network_document
from metronet.io import numbers
from metronet.report import figures

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def run(*argv):
    return cli.main([str(a) for a in argv])


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo's inputs: a rocket-sled survey, the transformation of
    [LiZhaoLin2015] Table 2, the laser-target readings."""
    folder = tmp_path_factory.mktemp("demo")
    assert run("demo", folder) == 0
    return folder


class Page(HTMLParser):
    """What a report holds: its text, its images' sources, scripts and
    links."""

    def __init__(self, text):
        super().__init__()
        self.text, self.sources, self.scripts, self.links, self.cells = [], [], 0, [], []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.sources.append(a.get("src", ""))
        if tag == "script":
            self.scripts += 1
        if "href" in a:
            self.links.append(a["href"])

    def handle_data(self, data):
        self.text.append(data)


def in_browser(tmp_path, page):
    """Open `page` in headless Chromium: the screenshot's picture and what
    the browser logged."""
    assert CHROMIUM, "chromium is not installed"
    shot = tmp_path / (page.stem + ".png")
    done = subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--enable-logging=stderr", "--v=0", f"--user-data-dir={tmp_path / 'chromium'}",
                           "--window-size=1200,2400", f"--screenshot={shot}", page.as_uri()],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    from PIL import Image

    return Image.open(shot).convert("RGB"), done.stderr


def check_page(tmp_path, report, figures=True):
    """A self-contained page (no scripts, no links, every image inline, and
    some unless not `figures`) that loads in Chromium without console
    messages and shows something."""
    page = Page(report.read_text(encoding="utf-8"))
    assert page.scripts == 0 and page.links == []
    assert bool(page.sources) == figures and all(s.startswith("data:image/png;base64,") for s in page.sources)
    if CHROMIUM or os.environ.get("CI"):
        picture, log = in_browser(tmp_path, report)
        assert ":CONSOLE" not in log, log
        colours = picture.getcolors(maxcolors=1 << 20)
        assert colours is None or len(colours) > 50, "a blank page"
    return " ".join(page.text)


def test_network_report(demo, tmp_path, capsys):
    out, report = tmp_path / "r.json", tmp_path / "r.html"
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", out, "--report", report) == 0
    assert f"report: {report}" in capsys.readouterr().out
    res = json.loads(out.read_text())
    text = check_page(tmp_path, report)
    s = res["summary"]
    assert network_document.verdict(s) in text
    assert f"sigma0 {s['sigma0']:.3f}" in text and str(s["dof"]) in text
    # The largest |w| of the JSON, shown to 2 decimals, first in its table.
    w = max((abs(r[k]), r[k], r["station"], r["point"]) for r in res["observations"] for k in r
            if k.startswith("w_") and r[k] is not None)
    assert re.search(rf"{w[2]}\s+{w[3]}\s+\S+\s+\S+ \w+\s+{w[1]:.2f}", text)
    for station in res["stations"]:
        assert f"{station['x_mm']:.4f}" in text
    assert res["provenance"]["written_utc"] in text


def test_transform_and_pose_reports(demo, tmp_path):
    out, report = tmp_path / "t.json", tmp_path / "t.html"
    assert run("transform", demo / "transform.xlsx", "-o", out, "--report", report) == 0
    res = json.loads(out.read_text())
    text = check_page(tmp_path, report)
    assert "global test passed" in text and f"{res['sigma0']:.3f}" in text
    # Rotation sds in arcsec, the scale's in ppm, translations in mm.
    sd = dict(zip(res["parameter_names"], res["parameter_sd"]))
    assert f"{sd['wz'] * 180 / math.pi * 3600:.2f}" in text and f"{sd['s'] * 1e6:.3f}" in text
    assert f"{sd['tx']:.4f}" in text
    assert res["helmert"]["coordinate_frame"]["rotation_order"] in text
    for p in res["points"]:
        assert f"{p['residual_target_mm'][0]:.4f}" in text
    out, report = tmp_path / "p.json", tmp_path / "p.html"
    assert run("pose", demo / "laser-target.json", "-o", out, "--report", report) == 0
    res = json.loads(out.read_text())
    text = check_page(tmp_path, report)
    for r in res["readings"]:
        assert f"{r['yaw_deg']:.6f}" in text and f"{r['s_roll_deg']:.6f}" in text


def test_a_report_is_refused_before_any_work(demo, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", out, "--report", tmp_path / "r.txt") == 2
    assert "--report writes HTML" in capsys.readouterr().err
    (tmp_path / "r.html").write_text("mine")
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", out, "--report", tmp_path / "r.html") == 2
    assert "exists" in capsys.readouterr().err
    assert not out.exists() and (tmp_path / "r.html").read_text() == "mine"


def test_numbers_as_shown():
    # The rules of metronet.io.numbers, case by case.
    assert numbers.text(1.23456789, "x_mm", "mm") == "1.2346"
    assert numbers.text(0.5, "res_hz_arcsec", "arcsec") == "0.50"
    assert numbers.text(1.0161354, "sigma0") == "1.016"
    assert numbers.text(-3.2905, "w_hz") == "-3.29"
    assert numbers.text(0.999924646134, "scale") == "0.999924646"
    assert numbers.text(12.0, "chi2") == "12.000"
    assert numbers.text(1e-12, "tolerance") == "0.000"
    assert numbers.text(7) == "7" and numbers.text(True) == "yes" and numbers.text(None) == ""
    assert numbers.excel_format("sy_mm", "mm") == "0.0000" and numbers.excel_format("id", "") is None


def test_ellipsoid_shadows_against_sampled_outlines():
    """The plan view's ellipses are the outlines of the 3-D ellipsoids seen
    from above: checked against the ellipsoids' surfaces sampled densely and
    projected (the support function in each plan direction)."""
    rng = np.random.default_rng(5)
    semi, axes = [], []
    for _ in range(4):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        semi.append(np.sort(rng.uniform(0.1, 2.0, 3))[::-1])
        axes.append(q.T.ravel())
    major, minor, angle = figures.shadows(np.array(semi), np.array(axes))
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 721), np.linspace(0, np.pi, 361))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], -1).reshape(-1, 3)
    theta = np.linspace(0, np.pi, 37)
    plan = np.stack([np.cos(theta), np.sin(theta)], -1)
    for k in range(4):
        surface = (sphere * semi[k]) @ np.array(axes[k]).reshape(3, 3)
        sampled = (surface[:, :2] @ plan.T).max(axis=0)
        phi = np.radians(angle[k])
        support = np.sqrt((major[k] * np.cos(theta - phi)) ** 2 + (minor[k] * np.sin(theta - phi)) ** 2)
        np.testing.assert_allclose(sampled, support, rtol=2e-4)


def test_residual_vectors_against_their_spherical_parts(demo, tmp_path):
    """A polar reading's residual vector has, to first order, the length of
    its residuals' displacements along the three orthogonal spherical
    directions: sd's radial, sd sin(v) hz across, sd v along the meridian
    (computed here from the results' columns, whatever the angle sense);
    the plan view draws one arrow per reading."""
    out = tmp_path / "r.json"
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", out) == 0
    rows = json.loads(out.read_text())["observations"]
    polar = [r for r in rows if r.get("res_sd_mm") is not None and r.get("res_hz_arcsec") is not None
             and r.get("res_v_arcsec") is not None]
    assert len(polar) > 100
    for r in polar:
        sd, v = r["measured_sd_mm"], math.radians(r["measured_v_deg"])
        hz, zen = math.radians(r["res_hz_arcsec"] / 3600), math.radians(r["res_v_arcsec"] / 3600)
        expected = math.sqrt(r["res_sd_mm"] ** 2 + (sd * math.sin(v) * hz) ** 2 + (sd * zen) ** 2)
        length = math.sqrt(sum(r[f"vector_{a}_mm"] ** 2 for a in "xyz"))
        assert length == pytest.approx(expected, rel=1e-4, abs=1e-9), r["point"]
    res = metronet.load_network(demo / "rocket-sled.xlsx").adjust()
    fig, caption = figures.plan(res.tables["points"], res.tables["stations"], 0.95, res.tables["observations"])
    (arrows,) = [c for c in fig.axes[0].collections if type(c).__name__ == "Quiver"]
    assert arrows.N == len(rows) and "residual vector" in caption


def test_chainage_orders_the_markers_along_their_line():
    # Markers at known distances along (3, 4, 0)/5 from (100, 200, 50) mm,
    # shuffled, beside a temporary point and a bar end off the line.
    along = np.array([0.0, 2500.0, 7000.0, 1200.0, 9100.0])
    xyz = np.array([100.0, 200.0, 50.0]) + np.outer(along, [0.6, 0.8, 0.0])
    ids = ["M1", "M3", "M4", "M2", "M5"]
    columns = {"id": ids + ["T1", "B1"], "role": ["marker"] * 5 + ["temporary", "scalebar"]}
    for j, a in enumerate("xyz"):
        columns[f"{a}_mm"] = np.r_[xyz[:, j], 5000.0, -3000.0]
        columns[f"s{a}_mm"] = np.r_[np.arange(5) + j, 9.0, 9.0]
    table = network_document.chainage(_core.Table("points", columns))
    order = np.argsort(along)
    assert list(table.column("id")) == [ids[i] for i in order]
    np.testing.assert_allclose(table.column("chainage_m"), along[order] / 1000.0, atol=1e-12)
    np.testing.assert_array_equal(table.column("sy_mm"), (np.arange(5) + 1)[order])


def test_results_workbook_summary_and_chainage(demo, tmp_path):
    out = tmp_path / "r.xlsx"
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", out) == 0
    wb = openpyxl.load_workbook(out)
    summary = {r[0].value: r[1] for r in wb["Summary"].iter_rows(min_row=2)}
    assert summary["verdict"].value.startswith("global test passed: sigma0")
    assert summary["sigma0"].number_format == "0.000"
    assert summary["dof"].number_format == "0" and summary["chi2"].number_format == numbers.PLAIN_EXCEL
    assert wb["Summary"].column_dimensions["A"].width >= len("unchecked_observations")
    # The largest |w| named, as the JSON has it.
    res = json.loads((demo / "rocket-sled-results.json").read_text())
    w = max((abs(r[k]), r[k], r["station"], r["point"], k[2:]) for r in res["observations"] for k in r
            if k.startswith("w_") and r[k] is not None)
    assert summary["largest_w_1"].value.startswith(f"{w[2]} -> {w[3]} {w[4]}: w {w[1]:+.2f}")
    sd = max((p[f"s{a}_mm"], p["id"], a) for p in res["points"] for a in "xyz")
    assert summary["largest_point_sigma_mm"].value == pytest.approx(sd[0], rel=1e-12)
    assert summary["largest_point_sigma_at"].value == f"s{sd[2]} of {sd[1]}"
    rows = list(wb["Chainage"].iter_rows(min_row=2, values_only=True))
    chain = [r[1] for r in rows]
    assert chain == sorted(chain) and len(rows) == sum(
        1 for r in wb["Points"].iter_rows(min_row=2, values_only=True) if r[1] == "marker")


def test_transformation_and_pose_workbooks(demo, tmp_path):
    out, js = tmp_path / "t.xlsx", tmp_path / "t.json"
    assert run("transform", demo / "transform.xlsx", "-o", out) == 0
    assert run("transform", demo / "transform.xlsx", "-o", js) == 0
    res = json.loads(js.read_text())
    wb = openpyxl.load_workbook(out)
    fields = {r[0].value: r[1] for r in wb["Parameters"].iter_rows(min_row=2)}
    sd = dict(zip(res["parameter_names"], res["parameter_sd"]))
    assert fields["s_wz_arcsec"].value == pytest.approx(sd["wz"] / (math.pi / 180 / 3600), rel=1e-12)
    assert fields["s_wz_arcsec"].number_format == "0.00" and fields["tx_mm"].number_format == "0.0000"
    assert fields["s_scale_ppm"].value == pytest.approx(sd["s"] * 1e6, rel=1e-12)
    corr = np.array([[c.value for c in r[1:]] for r in wb["Correlation"].iter_rows(min_row=2)])
    c = np.array(res["covariance"])
    np.testing.assert_allclose(corr, c / np.sqrt(np.outer(np.diag(c), np.diag(c))), atol=1e-12)
    assert [c.value for c in wb["Matrix"][5]] == ["row 4", 0, 0, 0, 1]
    out, js = tmp_path / "p.xlsx", tmp_path / "p.json"
    assert run("pose", demo / "laser-target.json", "-o", out) == 0
    assert run("pose", demo / "laser-target.json", "-o", js) == 0
    res = json.loads(js.read_text())
    wb = openpyxl.load_workbook(out)
    header = [c.value for c in wb["Bands"][1]]
    bands = [dict(zip(header, r)) for r in wb["Bands"].iter_rows(min_row=2, values_only=True)]
    for band, r in zip(bands, res["readings"]):
        assert band["yaw_high_deg"] - band["yaw_deg"] == pytest.approx(1.959964 * r["s_yaw_deg"], rel=1e-6)
    calibration = {r[0]: r[1] for r in wb["Calibration"].iter_rows(min_row=2, values_only=True)}
    assert [calibration[f"prism_offset_{a}_mm"] for a in "xyz"] == pytest.approx(
        res["calibration"]["prism_offset_mm"], rel=1e-12)


def test_observations_sheet_one_row_per_component(demo, tmp_path):
    """JAG3D's layout: a row per component in input order, measured and
    adjusted values (measured = the document's, adjusted = measured minus
    the residual), one unit per column, the test's decision from w."""
    out, js = tmp_path / "r.xlsx", tmp_path / "r.json"
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", out) == 0
    assert run("adjust", demo / "rocket-sled.xlsx", "-o", js) == 0
    res = json.loads(js.read_text())
    from metronet.io import excel

    survey = excel.read(demo / "rocket-sled.xlsx").tables["observations"]
    given = survey.dicts()
    ws = openpyxl.load_workbook(out)["Observations"]
    header = [c.value for c in ws[1]]
    rows = [dict(zip(header, r)) for r in ws.iter_rows(min_row=2, values_only=True)]
    critical = res["summary"]["critical_w"]
    expected = []
    for o, g in zip(res["observations"], given):
        for c, angle in (("hz", True), ("v", True), ("sd", False)):
            unit = "arcsec" if angle else "mm"
            if o.get(f"sigma_{c}_{unit}") is None:
                continue
            expected.append((o, g, c, angle, unit))
    assert len(rows) == len(expected)
    for row, (o, g, c, angle, unit) in zip(rows, expected):
        assert (row["station"], row["point"], row["component"]) == (o["station"], o["point"], c)
        value = "deg" if angle else "mm"
        if c != "v":   # a zenith angle is measured as corrected for refraction
            assert row[f"measured_{value}"] == pytest.approx(g[f"{c}_{value}"], abs=1e-12)
        residual = o[f"res_{c}_{unit}"] / (3600.0 if angle else 1.0)
        assert row[f"adjusted_{value}"] == pytest.approx(row[f"measured_{value}"] - residual, abs=1e-9)
        assert row[f"sigma_{unit}"] == o[f"sigma_{c}_{unit}"] and row["w"] == o[f"w_{c}"]
        w = o[f"w_{c}"]
        assert row["test"] == ("unchecked" if w is None else "FAILED" if abs(w) > critical else "passed")


def test_coordinates_only_results(tmp_path, capsys):
    """covariance = none (coordinates only): the same coordinates as the full
    adjustment to the last bit; results, workbook and report without
    standard deviations, ellipsoids or w (and not the tables' empty
    columns); the API refuses the covariance; STEP ellipsoids refused
    (exit 2). reliability = false keeps the sigmas, drops the w."""
    from metronet import simulate
    from metronet.io import jsonfile

    doc = simulate.rocket_sled(markers=150, seed=3)
    paths = {}
    for name, extra in (("full", {}), ("none", {"covariance": "none"}), ("unreliable", {"reliability": False})):
        doc["settings"] = {**{k: v for k, v in doc["settings"].items() if k not in ("covariance", "reliability")},
                           **extra}
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text(jsonfile.dumps(doc))
    full_out = tmp_path / "full-results.json"
    assert run("adjust", paths["full"], "-o", full_out) == 0
    full = json.loads(full_out.read_text())
    out, book, report = tmp_path / "none-results.json", tmp_path / "none.xlsx", tmp_path / "none.html"
    assert run("adjust", paths["none"], "-o", out, "--report", report) == 0
    assert run("adjust", paths["none"], "-o", book) == 0
    res = json.loads(out.read_text())
    assert [p["x_mm"] for p in res["points"]] == [p["x_mm"] for p in full["points"]]
    assert res["summary"]["sigma0"] == full["summary"]["sigma0"]
    assert res["summary"]["covariance"] == "none" and res["summary"]["reliability"] is False
    gone = {"sx_mm", "sy_mm", "sz_mm", "sxy_mm2", "ellipsoid_mm", "ellipsoid_axes"}
    assert not gone & set(res["points"][0]) and not {"sx_mm", "rms_w"} & set(res["stations"][0])
    assert not [k for k in res["observations"][0] if k.startswith(("w_", "r_", "mdb_"))]
    assert "res_sd_mm" in res["observations"][0] and "unchecked" not in res
    sheets = openpyxl.load_workbook(book, read_only=True)
    header = [c.value for c in next(sheets["Points"].iter_rows(max_row=1))]
    assert "x_mm" in header and "sx_mm" not in header and "Histogram" not in sheets.sheetnames
    text = check_page(tmp_path, report)  # (the plan view alone: the others show sigmas, ellipses and w)
    assert "not computed (covariance = none)" in text and f"sigma0 {res['summary']['sigma0']:.3f}" in text
    assert "Plan view: the points (coordinates only: no confidence ellipsoids, covariance = none)" in text
    assert "residual vector" in text and "confidence ellipsoid seen from above" not in text
    net = metronet.load_network(paths["none"])
    with pytest.raises(ValueError, match="covariance = none"):
        _ = net.adjust().point_covariance
    capsys.readouterr()
    assert run("export", "step", out, "-o", tmp_path / "e.step", "--ellipsoids") == 2
    assert "--ellipsoids" in capsys.readouterr().err and not (tmp_path / "e.step").exists()
    kept = tmp_path / "unreliable-results.json"
    assert run("adjust", paths["unreliable"], "-o", kept) == 0
    kept = json.loads(kept.read_text())
    assert [p["sx_mm"] for p in kept["points"]] == [p["sx_mm"] for p in full["points"]]
    assert "w_sd" not in kept["observations"][0] and "critical_w" not in kept["summary"]


def test_coordinates_only_refuse_what_needs_the_covariance(tmp_path, capsys):
    """Reliability asked for with covariance = none, and data snooping without
    reliability: both refused in one pass, located in the settings; exit 2,
    nothing written."""
    from metronet import simulate
    from metronet.io import jsonfile

    doc = simulate.rocket_sled(markers=60, seed=3)
    doc["settings"].update(covariance="none", reliability=True, snooping=True)
    path = tmp_path / "net.json"
    path.write_text(jsonfile.dumps(doc))
    assert run("adjust", path, "-o", tmp_path / "out.json") == 2
    err = capsys.readouterr().err
    assert "setting 'reliability'" in err and "setting 'snooping'" in err
    assert not (tmp_path / "out.json").exists()
