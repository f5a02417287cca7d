"""Every input checked at the door (issue 13): each case a user, a mutation
fuzzer or a LibreOffice session found is refused with exit 2, located, with
nothing written and the input untouched, or read as the user meant it."""

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import openpyxl
import pytest

import metronet
from metronet import _core, cli, target
from metronet.io import jsonfile
from metronet.io.output import PARTIAL
from metronet.simulate import laser_target, rocket_sled

D = math.pi / 180


def run(*argv):
    return cli.main([str(a) for a in argv])


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def refused(capsys, tmp_path, argv, needles, code=2):
    """Run; the exit code, every needle in the message, no output, no traceback."""
    inputs = {p: digest(p) for p in map(lambda a: a if hasattr(a, "exists") else None, argv) if p and p.is_file()}
    before = set(tmp_path.iterdir())
    assert run(*argv) == code
    err = capsys.readouterr().err
    for n in needles:
        assert n in err, f"{n!r} not in {err!r}"
    assert "Traceback" not in err and "internal error" not in err
    assert set(tmp_path.iterdir()) == before, "something was written"
    assert all(digest(p) == h for p, h in inputs.items()), "the input changed"
    return err


@pytest.fixture(scope="module")
def sled_doc():
    doc = rocket_sled(markers=60, seed=1)
    doc.pop("truth"), doc.pop("truth_stations")
    return doc


def network_json(tmp_path, doc, name="net.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def transform_book(tmp_path):
    path = tmp_path / "t.xlsx"
    assert run("template", "transform", path) == 0
    return path


def set_setting(wb, key, value):
    """Type VALUE into the settings row of KEY (the template lists every key)."""
    for row in wb["settings"].iter_rows(min_row=2):
        if row[0].value == key:
            row[1].value = value
            return
    wb["settings"].append([key, value])


def edit_book(path, change):
    wb = openpyxl.load_workbook(path)
    change(wb)
    wb.save(path)
    return path


# 1. Settings as LibreOffice users type them -----------------------------------

def test_settings_headers_and_keys_are_read_case_insensitively(tmp_path):
    book = transform_book(tmp_path)

    def capitalised(wb):
        ws = wb["settings"]
        ws["A1"], ws["B1"] = "Key", "Value"
        row = next(r for r in ws.iter_rows(min_row=2) if r[0].value == "model")
        row[0].value, row[1].value = "Model", "rigid"
    edit_book(book, capitalised)
    assert run("transform", book, "-o", tmp_path / "r.json") == 0
    assert json.loads((tmp_path / "r.json").read_text())["model"] == "rigid"


def test_a_misspelt_setting_is_refused_naming_the_nearest(tmp_path, capsys):
    book = edit_book(transform_book(tmp_path), lambda wb: wb["settings"].append(["modle", "rigid"]))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["table 'settings'", "unknown setting 'modle'; did you mean 'model'?"])


def test_two_columns_of_one_name_are_refused(tmp_path, capsys):
    def twice(wb):
        ws = wb["target"]
        ws.cell(1, ws.max_column + 1, "X_mm")
        for r in range(2, ws.max_row + 1):
            ws.cell(r, ws.max_column, 1.0)
    book = edit_book(transform_book(tmp_path), twice)
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["table 'target'", "columns B and I are both named 'x_mm'"])


# 3. Excel's error values -------------------------------------------------------

@pytest.mark.parametrize("value", ["#DIV/0!", "#N/A", "#NUM!"])
def test_error_values_are_refused_where_they_are(tmp_path, capsys, value):
    def error(wb):
        c = wb["target"]["C3"]
        c.value, c.data_type = value, "e"
    book = edit_book(transform_book(tmp_path), error)
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["table 'target', row 3, column 'y_mm'", f"Excel's error {value} (C3)"])


def test_a_setting_cached_as_an_error_is_refused(tmp_path, capsys):
    def error(wb):
        ws = wb["settings"]
        row = next(r for r in ws.iter_rows(min_row=2) if r[0].value == "tolerance")
        row[1].value, row[1].data_type = "#NUM!", "e"
    book = edit_book(transform_book(tmp_path), error)
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"], ["table 'settings'", "#NUM!"])


# 4. Decimal commas ---------------------------------------------------------------

def test_a_comma_before_three_digits_is_ambiguous(tmp_path, capsys):
    book = edit_book(transform_book(tmp_path), lambda wb: wb["target"].__setitem__("B2", "4,040"))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["row 2, column 'x_mm'", "'4,040' is ambiguous", "decimal_separator"])


def test_decimal_separator_says_which(tmp_path):
    wb_path = transform_book(tmp_path)
    x = openpyxl.load_workbook(wb_path)["target"]["B2"].value

    def typed(separator, text):
        def change(wb):
            wb["target"]["B2"] = text
            set_setting(wb, "decimal_separator", separator)
        return change
    # The same value typed three ways: a decimal comma (the setting says so),
    # unambiguous decimal comma with spaces, and the plain number.
    results = []
    for k, (sep, text) in enumerate([("comma", f"{x:.4f}".replace(".", ",")),
                                     ("auto", f"{int(x):,}".replace(",", " ") + "," + f"{x:.4f}".split(".")[1]),
                                     ("point", f"{x:.4f}")]):
        book = tmp_path / f"b{k}.xlsx"
        book.write_bytes(wb_path.read_bytes())
        edit_book(book, typed(sep, text))
        assert run("transform", book, "-o", tmp_path / f"r{k}.json") == 0, text
        results.append(json.loads((tmp_path / f"r{k}.json").read_text())["matrix"])
    assert results[0] == results[1] == results[2]


def test_a_thousands_comma_with_the_point_setting(tmp_path):
    from metronet.io.tables import parse_number

    assert parse_number("4,040", "point") == 4040.0
    assert parse_number("4.040,5", "comma") == 4040.5
    assert parse_number("-4188,6381") == -4188.6381
    assert parse_number("4 040,1742") == 4040.1742
    for text in ("4,040", "1,234.5", "1,2,3"):
        with pytest.raises(ValueError):
            parse_number(text)


# 5-8. The Python API -------------------------------------------------------------

def test_api_keywords_are_checked(tmp_path, sled_doc):
    net = metronet.load_network(network_json(tmp_path, sled_doc))
    with pytest.raises(metronet.InputError, match="setting 'snooping': expected true or false"):
        net.adjust(snooping="false")
    with pytest.raises(TypeError, match="did you mean 'datum'"):
        net.adjust(datnum="free")
    with pytest.raises(ValueError, match="setting 'monte_carlo_samples': expected a whole number"):
        net.adjust(monte_carlo_samples=2.5)


def test_calibrate_offset_wants_a_point_a_pose():
    n = 5
    args = [np.zeros(n)] * 5
    with pytest.raises(ValueError, match=r"target_mm: expected an \(5, 3\) array"):
        target.calibrate_offset(*args, np.zeros((3, n)), np.zeros((n, 3)), 0.01)


def test_monte_carlo_refuses_what_poses_refuses():
    kw = dict(s_incl=0.005 * D, s_mu=0.01 * D, s_nu=0.01 * D)
    with pytest.raises(metronet.InputError, match="outside its range"):
        target.monte_carlo(0.0, 0.05, 0.05, 20 * D, 0.0, **kw)
    with pytest.raises(ValueError, match="samples"):
        target.monte_carlo(0.0, 0.05, 0.05, 0.1, 0.1, samples=0, **kw)
    with pytest.raises(metronet.InputError, match="negative standard deviation: s_incl"):
        target.monte_carlo(0.0, 0.05, 0.05, 0.1, 0.1, s_incl=-1.0, s_mu=0.0, s_nu=0.0)


def test_api_values_out_of_range_are_refused():
    kw = dict(s_incl=0.005 * D, s_mu=0.01 * D, s_nu=0.01 * D)
    with pytest.raises(metronet.InputError, match="not finite: theta"):
        target.poses(np.nan, 0.05, 0.05, 0.1, 0.1, **kw)
    with pytest.raises(metronet.InputError, match="negative standard deviation: s_mu"):
        target.poses(0.0, 0.05, 0.05, 0.1, 0.1, s_incl=0.001, s_mu=-0.01, s_nu=0.01)
    with pytest.raises(TypeError, match="theta: complex values"):
        target.poses(np.array([1 + 2j]), 0.05, 0.05, 0.1, 0.1, **kw)
    rng = np.random.default_rng(1)
    src = rng.uniform(-1000, 1000, (6, 3))
    fit = metronet.fit_transform(src, src + 10.0, model="rigid")
    with pytest.raises(metronet.InputError, match="points"):
        fit.apply(np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(TypeError, match="source: complex"):
        metronet.fit_transform(src + 0j, src)
    with pytest.raises(metronet.InputError, match="target_sigma: 6 point"):
        metronet.fit_transform(src, src, target_sigma=np.full((6, 3), -0.1))


@pytest.mark.parametrize("key,value,needle", [
    ("confidence", 0, "strictly between 0 and 1"), ("confidence", 1, "strictly between 0 and 1"),
    ("significance", 2, "strictly between 0 and 1"), ("earth_radius_m", 0, "between 1000 and 1e8"),
    ("earth_radius_m", 1e308, "between 1000"), ("tolerance", 0, "between 1e-12"), ("tolerance", -1, "between 1e-12"),
    ("robust_k", 0, "between 0.5"), ("max_iterations", -1, "between 1 and 10000"),
    ("monte_carlo_seed", 2**70, "too large"),
])
def test_network_settings_are_range_checked(tmp_path, capsys, sled_doc, key, value, needle):
    doc = json.loads(json.dumps(sled_doc))
    doc["settings"][key] = value
    if key == "robust_k":
        doc["settings"]["robust"] = "huber"
    path = network_json(tmp_path, doc)
    refused(capsys, tmp_path, ["adjust", path, "-o", tmp_path / "r.json"], [f"setting '{key}'", needle])


@pytest.mark.parametrize("key,value", [("inclinometer_range_deg", 0), ("s_incl_deg", -0.1), ("s_prism_mm", -1)])
def test_pose_settings_are_range_checked(tmp_path, capsys, key, value):
    doc = laser_target(poses=4, seed=1)
    doc["settings"][key] = value
    path = tmp_path / "lt.json"
    path.write_text(json.dumps(doc))
    refused(capsys, tmp_path, ["pose", path, "-o", tmp_path / "r.json"], [f"setting '{key}'"])


def test_transform_tolerance_is_a_setting_problem(tmp_path, capsys):
    book = edit_book(transform_book(tmp_path), lambda wb: set_setting(wb, "tolerance", -1))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"], ["setting 'tolerance'"])


def test_instrument_figures_that_make_no_weight_are_refused(tmp_path, capsys, sled_doc):
    for column, value, code, needle in (("coverage_k", 1e308, 2, "coverage_k"),
                                        ("angle_arcsec", 1e-300, 2, "no usable standard deviation")):
        doc = json.loads(json.dumps(sled_doc))
        doc["instruments"][0][column] = value
        refused(capsys, tmp_path, ["adjust", network_json(tmp_path, doc, "n.json"), "-o", tmp_path / "r.json"],
                [needle], code)
        (tmp_path / "n.json").unlink()


# Crashes and data loss -----------------------------------------------------------

def test_json_that_python_cannot_hold(tmp_path, capsys):
    path = tmp_path / "big.json"
    path.write_text('{"source": [{"id": "P1", "x_mm": 1' + "0" * 400 + '}], "target": []}')
    refused(capsys, tmp_path, ["transform", path, "-o", tmp_path / "r.json"],
            ["not valid JSON", "line 1: number out of range (column 434)"])
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    refused(capsys, tmp_path, ["transform", deep, "-o", tmp_path / "r.json"],
            ["expected a JSON object with one key per table"])
    deep.write_text('{"source": [{"id": "P1", "x_mm": ' + "[" * 100_000 + "]" * 100_000 + "}]}")
    refused(capsys, tmp_path, ["transform", deep, "-o", tmp_path / "r.json"],
            ["table 'source', record 1, column 'x_mm': expected a number, got a list"])
    deep.write_text('{"source": [{"id": "P1", "x_mm": NaN}]}')
    refused(capsys, tmp_path, ["transform", deep, "-o", tmp_path / "r.json"],
            ["line 1: NaN and Infinity are not JSON: leave the value out or write null"])


def _corrupt(book, part, change):
    """The workbook with one of its parts changed (or removed: change None)."""
    out = book.with_name("corrupt.xlsx")
    with zipfile.ZipFile(book) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == part:
                if change is None:
                    continue
                data = change(data)
            dst.writestr(item, data)
    return out


@pytest.mark.parametrize("name,part,change", [
    ("truncated sheet XML", "xl/worksheets/sheet2.xml", lambda d: d[: len(d) // 2]),
    ("missing sheet part", "xl/worksheets/sheet2.xml", None),
    ("shared string out of range", "xl/worksheets/sheet2.xml",
     lambda d: d.replace(b"<c r=\"A2\"", b"<c r=\"A2\" t=\"s\"><v>99999</v></c><c r=\"Z2\"", 1)),
])
def test_corrupt_workbooks_are_refused(tmp_path, capsys, name, part, change):
    book = transform_book(tmp_path)
    bad = _corrupt(book, part, change)
    book.unlink()
    refused(capsys, tmp_path, ["transform", bad, "-o", tmp_path / "r.json"], ["corrupt.xlsx"])


def test_bad_deflate_data_is_refused(tmp_path, capsys):
    book = transform_book(tmp_path)
    data = bytearray(book.read_bytes())
    with zipfile.ZipFile(book) as z:
        info = z.getinfo("xl/worksheets/sheet2.xml")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for k in range(start + 10, start + 60):
        data[k] ^= 0x5A
    book.write_bytes(bytes(data))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"], ["t.xlsx"])


def test_a_stray_cell_far_from_the_table_is_refused_quickly(tmp_path, capsys):
    book = edit_book(transform_book(tmp_path), lambda wb: wb["target"].__setitem__("XFD1048576", 1))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["table 'target'", "XFD1048576", "delete them"])


def test_results_that_overflow_are_written_as_null():
    text = _core.write_json({"a": float("inf"), "t": _core.Table("t", {"x": np.array([1.0, -np.inf])})})
    assert json.loads(text) == {"a": None, "t": [{"x": 1.0}, {"x": None}]}


@pytest.mark.parametrize("option,value", [("--markers", "0"), ("--markers", "1"), ("--markers", "-5"),
                                          ("--spacing", "0"), ("--spacing", "-1"), ("--spacing", "inf"),
                                          ("--repeats", "0"), ("--seed", "-1"), ("--noise", "inf")])
def test_simulate_options_are_checked(tmp_path, capsys, option, value):
    refused(capsys, tmp_path, ["simulate", "rocket-sled", tmp_path / "s.json", option, value],
            ["simulation", option.strip("-").replace("spacing", "spacing_m")])


def test_simulate_refuses_a_seed_beyond_64_bits(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        run("simulate", "rocket-sled", tmp_path / "s.json", "--seed", str(2**70))
    assert e.value.code == 2 and "too large" in capsys.readouterr().err


@pytest.mark.parametrize("make,needle", [
    (lambda p: np.save(p, np.zeros((4, 4, 3))), "2-D array"),
    (lambda p: p.write_bytes(b"\x93NUMPY garbage"), "not a readable .npy"),
    (lambda p: np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True), "not a readable .npy"),
])
def test_pose_frames_that_are_not_frames(tmp_path, capsys, make, needle):
    doc = laser_target(poses=4, seed=1)
    make(tmp_path / "f.npy")
    for r in doc["readings"]:
        r.pop("spot_x_px"), r.pop("spot_y_px")
        r["image"] = "f.npy"
    path = tmp_path / "lt.json"
    path.write_text(json.dumps(doc))
    refused(capsys, tmp_path, ["pose", path, "-o", tmp_path / "r.json"], ["column 'image'", needle])


def test_an_empty_camera_frame_is_refused():
    with pytest.raises(ValueError):
        target.spot_centre(np.zeros((0, 0)))


def test_export_of_a_malformed_results_file(tmp_path, capsys):
    bad = tmp_path / "res.json"
    bad.write_text(json.dumps({"stations": [{"id": "S"}], "points": [{"id": "P", "x_mm": "a"}]}))
    refused(capsys, tmp_path, ["export", "points", bad, "-o", tmp_path / "p.csv"], ["points record 1"])


def test_demo_does_not_overwrite_without_force(tmp_path, capsys):
    folder = tmp_path / "demo"
    folder.mkdir()
    (folder / "rocket-sled.xlsx").write_text("mine")
    refused(capsys, folder, ["demo", folder], ["would overwrite rocket-sled.xlsx", "--force"])
    assert (folder / "rocket-sled.xlsx").read_text() == "mine"


def test_a_file_that_appears_meanwhile_is_not_overwritten(tmp_path, capsys, monkeypatch):
    # The output is taken by another run while this one computes: this one
    # refuses, and the other's file stays as it was.
    from metronet.io import files

    path = network_json(tmp_path, rocket_sled(markers=60, seed=2))
    out = tmp_path / "out.json"
    real = files.results_writer

    def racing(*args, **kw):
        write = real(*args, **kw)
        out.write_text("the other run's")
        return write
    monkeypatch.setattr(files, "results_writer", racing)
    assert run("adjust", path, "-o", out) == 2
    assert "appeared while metronet was writing it" in capsys.readouterr().err
    assert out.read_text() == "the other run's"
    assert not [p for p in tmp_path.iterdir() if PARTIAL in p.name]


def test_sigterm_while_writing_leaves_nothing(tmp_path):
    doc = rocket_sled(markers=20_000, seed=3)
    path = network_json(tmp_path, doc)
    out = tmp_path / "big.xlsx"
    proc = subprocess.Popen([sys.executable, "-m", "metronet", "adjust", str(path), "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not [p for p in tmp_path.iterdir() if PARTIAL in p.name]:
        if proc.poll() is not None:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=120)
    assert not out.exists() or proc.returncode == 0
    assert not [p for p in tmp_path.iterdir() if PARTIAL in p.name]


def test_a_stale_partial_file_is_removed(tmp_path):
    path = network_json(tmp_path, rocket_sled(markers=60, seed=2))
    out = tmp_path / "r.json"
    # A run killed while it wrote (its process no longer exists) left this.
    stale = tmp_path / f".r.json.999999999.{PARTIAL}.json"
    stale.write_text("partial")
    assert run("adjust", path, "-o", out) == 0
    assert not stale.exists() and out.exists()


def test_outputs_are_checked_before_any_work(tmp_path, capsys, sled_doc):
    path = network_json(tmp_path, sled_doc)
    folder = tmp_path / "results"
    folder.mkdir()
    refused(capsys, tmp_path, ["adjust", path, "-o", folder], ["a folder; name the file"])
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        refused(capsys, tmp_path, ["adjust", path, "-o", locked / "r.json"], ["cannot be written"])


# Workbooks as LibreOffice and Excel users write them --------------------------------

def _soffice():
    import shutil

    return shutil.which("soffice") or shutil.which("libreoffice")


@pytest.mark.skipif(_soffice() is None and not os.environ.get("CI"), reason="LibreOffice is not installed")
def test_ods_reads_like_xlsx_also_when_named_xlsx(tmp_path):
    book = transform_book(tmp_path)
    subprocess.run([_soffice(), "--headless", "--convert-to", "ods", "--outdir", str(tmp_path), str(book)],
                   check=True, capture_output=True, timeout=180)
    ods = tmp_path / "t.ods"
    assert run("transform", book, "-o", tmp_path / "a.json") == 0
    assert run("transform", ods, "-o", tmp_path / "b.json") == 0
    renamed = tmp_path / "renamed.xlsx"
    renamed.write_bytes(ods.read_bytes())
    assert run("transform", renamed, "-o", tmp_path / "c.json") == 0
    a, b, c = (json.loads((tmp_path / f"{k}.json").read_text()) for k in "abc")
    assert a["matrix"] == b["matrix"] == c["matrix"]


def test_hidden_rows_are_used_with_a_warning(tmp_path, capsys):
    def hide(wb):
        wb["target"].row_dimensions[3].hidden = True
    book = edit_book(transform_book(tmp_path), hide)
    assert run("transform", book, "-o", tmp_path / "r.json") == 0
    err = capsys.readouterr().err
    assert "warning" in err and "table 'target'" in err and "rows 3 are hidden" in err
    res = json.loads((tmp_path / "r.json").read_text())
    assert any("hidden" in w for w in res["warnings"])


def test_a_title_row_above_the_header_is_named(tmp_path, capsys):
    book = edit_book(transform_book(tmp_path), lambda wb: wb["source"].insert_rows(1))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["table 'source'", "must be in row 1; they are in row 2"])


def test_a_whole_bad_column_is_summarised(tmp_path, capsys, sled_doc):
    doc = json.loads(json.dumps(sled_doc))
    for o in doc["observations"]:
        o["sd_mm"] = "abc"
    err = refused(capsys, tmp_path, ["adjust", network_json(tmp_path, doc), "-o", tmp_path / "r.json"],
                  ["table 'observations', column 'sd_mm'", "cells: expected a number greater than 0", "and so on"])
    assert len(err.splitlines()) < 10


def test_a_choice_is_named_grammatically(tmp_path, capsys, sled_doc):
    doc = json.loads(json.dumps(sled_doc))
    doc["instruments"][0]["kind"] = "Total Station"
    refused(capsys, tmp_path, ["adjust", network_json(tmp_path, doc), "-o", tmp_path / "r.json"],
            ["expected laser_tracker, total_station or generic, got 'Total Station'"])


def test_bools_as_one_and_zero_and_sheet_names_in_any_case(tmp_path):
    path = tmp_path / "n.xlsx"
    assert run("template", "network", path) == 0

    def change(wb):
        ws = wb["stations"]
        ws.title = "renamed"  # openpyxl refuses a name differing only in case
        ws.title = "Stations"
        col = [c.value for c in ws[1]].index("levelled") + 1
        for r in range(2, ws.max_row + 1):
            ws.cell(r, col).value = 1 if ws.cell(r, col).value in (True, "true") else 0
    edit_book(path, change)
    assert run("adjust", path, "-o", tmp_path / "r.json") == 0


def test_a_missing_sheet_lists_the_sheets(tmp_path, capsys):
    book = edit_book(transform_book(tmp_path), lambda wb: setattr(wb["source"], "title", "sources"))
    refused(capsys, tmp_path, ["transform", book, "-o", tmp_path / "r.json"],
            ["missing table 'source' (the file has", "sources"])


def test_warnings_reach_stderr_json_and_the_summary_sheet(tmp_path, capsys, sled_doc):
    doc = json.loads(json.dumps(sled_doc))
    doc["points"][0]["sigma_mm"] = 0.5  # not a control point
    path = network_json(tmp_path, doc)
    assert run("adjust", path, "-o", tmp_path / "r.json") == 0
    assert "warning" in capsys.readouterr().err
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["summary"]["warnings"] == 1 and "sigma_mm" in res["warnings"][0]
    assert run("adjust", path, "-o", tmp_path / "r.xlsx") == 0
    summary = {r[0]: r[1] for r in openpyxl.load_workbook(tmp_path / "r.xlsx")["Summary"].iter_rows(values_only=True)}
    assert "sigma_mm" in summary["warning_1"]


# Templates -------------------------------------------------------------------------

def test_templates_say_what_to_run_and_read_as_instruments_record(tmp_path):
    path = tmp_path / "n.xlsx"
    assert run("template", "network", path) == 0
    wb = openpyxl.load_workbook(path)
    text = "\n".join(str(r[0].value) for r in wb["instructions"].iter_rows() if r[0].value)
    assert "metronet adjust THIS_FILE.xlsx" in text and "None" not in text
    ws = wb["instruments"]
    header = [c.value for c in ws[1]]
    directions = {r[0].value: r[header.index("hz_direction")].value for r in ws.iter_rows(min_row=2)}
    kinds = {r[0].value: r[header.index("kind")].value for r in ws.iter_rows(min_row=2)}
    assert all(directions[i] == "cw" for i, k in kinds.items() if k == "total_station")
    obs = wb["observations"]
    header = [c.value for c in obs[1]]
    for row in obs.iter_rows(min_row=2, values_only=True):
        hz = row[header.index("hz_deg")]
        assert abs(hz * 360000 - round(hz * 360000)) < 1e-3, hz  # 0.01" at most
    bools = [dv for dv in wb["stations"].data_validations.dataValidation if dv.formula1 == '"true,false"']
    assert bools and all(dv.showErrorMessage for dv in wb["stations"].data_validations.dataValidation)


# Transformations get a verdict -------------------------------------------------------

def test_a_transformation_in_metres_fails_the_global_test(tmp_path, capsys):
    def metres(wb):
        for name in ("source", "target"):
            ws = wb[name]
            for row in ws.iter_rows(min_row=2, min_col=2, max_col=4):
                for c in row:
                    c.value = c.value / 1000.0
    book = edit_book(transform_book(tmp_path), metres)
    assert run("transform", book, "-o", tmp_path / "r.json") == 0
    captured = capsys.readouterr()
    assert "global test FAILED" in captured.out and "check the units" in captured.err
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["global_test"]["passed"] is False and res["rms_residual_mm"] > 0


def test_the_template_transformation_passes_the_global_test(tmp_path, capsys):
    assert run("transform", transform_book(tmp_path), "-o", tmp_path / "r.json") == 0
    assert "global test passed" in capsys.readouterr().out
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["global_test"]["lower"] < res["global_test"]["chi2"] < res["global_test"]["upper"]


def test_jsonfile_reads_keys_case_insensitively_and_refuses_repeats(tmp_path):
    path = tmp_path / "d.json"
    path.write_text('{"Source": [{"ID": "P1", "x_mm": 1, "X_MM": 2}], "settings": {"Model": "rigid"}}')
    with pytest.raises(metronet.InputError) as e:
        jsonfile.read(path)
    assert "gives 'X_MM' twice" in str(e.value) and "record 1" in str(e.value)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_full_disk_is_an_os_error_not_a_panic():
    from metronet.io import excel

    table = _core.Table("t", {"x": np.arange(100_000.0)})
    with pytest.raises(OSError, match="No space left"):
        excel.write(Path("/dev/full"), [("t", table)])


@pytest.mark.parametrize("table,column,near", [("points", "x_m", "x_mm"), ("observations", "hz", "hz_deg"),
                                               ("observations", "s_hz_mgon", "s_hz_arcsec"),
                                               ("points", "sigma_mmm", "sigma_mm")])
def test_a_column_in_another_unit_or_misspelt_is_refused(tmp_path, capsys, sled_doc, table, column, near):
    doc = json.loads(json.dumps(sled_doc))
    doc[table][0][column] = 1.0
    refused(capsys, tmp_path, ["adjust", network_json(tmp_path, doc), "-o", tmp_path / "r.json"],
            [f"table '{table}', column '{column}': not a column of this table; did you mean '{near}'?"])


def test_a_misspelt_table_is_refused_and_a_note_column_warned_of(tmp_path, capsys, sled_doc):
    doc = json.loads(json.dumps(sled_doc))
    doc["scalebars"] = doc.pop("scale_bars")
    refused(capsys, tmp_path, ["adjust", network_json(tmp_path, doc), "-o", tmp_path / "r.json"],
            ["table 'scalebars' is not one of the network document's; did you mean 'scale_bars'?"])
    doc = json.loads(json.dumps(sled_doc))
    doc["points"][0]["comment"] = "nail in the sleeper"
    doc["notes"] = [{"text": "rain"}]
    assert run("adjust", network_json(tmp_path, doc), "-o", tmp_path / "r.json") == 0
    err = capsys.readouterr().err
    assert "table 'points': column(s) 'comment' not read (ignored)" in err
    assert "table 'notes': the table is not one metronet reads (ignored)" in err
