"""The command line: round trips through the templates, JSON and xlsx alike,
and bad input (exit 2 located, exit 3 undetermined, nothing written, the input
untouched)."""

import hashlib
import json
import subprocess
import sys

import numpy as np
import openpyxl
import pytest

from metronet import cli
from metronet.errors import InputError
from metronet.io import templates
from metronet.io.schema import TRANSFORM


def run(*argv):
    return cli.main([str(a) for a in argv])


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def transform_json(tmp_path, source=None, target=None, settings=None, apply=None):
    rows = lambda table: [dict(zip([c.name for c in TRANSFORM.table(table).columns], r))  # noqa: E731
                          for r in templates.TRANSFORM_EXAMPLE[table]]
    doc = {"source": source if source is not None else rows("source"),
           "target": target if target is not None else rows("target"),
           "settings": settings or {}}
    if apply is not None:
        doc["apply"] = apply
    path = tmp_path / "in.json"
    path.write_text(json.dumps(doc))
    return path


def sheet_values(path):
    wb = openpyxl.load_workbook(path, data_only=True)
    return {ws.title: [list(r) for r in ws.iter_rows(values_only=True)] for ws in wb.worksheets}


def test_results_workbook_layout(tmp_path):
    # excel.write's layout, read back by openpyxl: bold frozen header, number
    # formats by unit on every cell of the column, w columns flagged beyond
    # +-3, an empty number (NaN) as an empty cell and an infinite one as
    # Excel's #DIV/0!, a column of k numbers a row as k columns, a Charts sheet.
    from metronet import _core
    from metronet.io import excel

    table = _core.Table("points", {"id": ["P1", "P2"], "x_mm": [1.25, -2.0], "sx_mm": [0.5, 0.25], "w": [3.5, -0.5],
                                   "extra": [float("nan"), float("inf")], "flag": [True, None],
                                   "axes": np.array([[1.0, 2.0], [3.0, 4.0]])}, {"x_mm": "mm", "sx_mm": "mm"})
    charts = [{"title": "t", "x": ("Points", "x_mm"), "y": [("Points", "sx_mm", "sx")]}]
    excel.write(tmp_path / "r.xlsx", [("Points", table)], charts)
    wb = openpyxl.load_workbook(tmp_path / "r.xlsx")
    ws = wb["Points"]
    assert [c.value for c in ws[1]] == ["id", "x_mm", "sx_mm", "w", "extra", "flag", "axes_1", "axes_2"]
    assert all(c.font.bold for c in ws[1]) and ws.freeze_panes == "A2"
    assert [ws.cell(r, 2).number_format for r in (2, 3)] == ["0.0000", "0.0000"]
    assert ws.cell(2, 4).number_format == "0.00" and ws.cell(2, 1).number_format == "General"
    assert [ws.cell(2, j).value for j in (1, 2, 5, 6, 7, 8)] == ["P1", 1.25, None, True, 1.0, 2.0]
    assert ws.cell(3, 5).value == "=#DIV/0!" and ws.cell(3, 6).value is None
    assert openpyxl.load_workbook(tmp_path / "r.xlsx", data_only=True)["Points"].cell(3, 5).value == "#DIV/0!"
    (rule,) = [r for rng in ws.conditional_formatting for r in rng.rules]
    assert rule.operator == "notBetween" and rule.formula == ["-3", "3"]
    assert str(next(iter(ws.conditional_formatting)).sqref) == "D2:D3"
    assert wb.sheetnames == ["Points", "Charts"] and len(wb["Charts"]._charts) == 1
    # Read back, Excel's error value is refused where it is.
    with pytest.raises(InputError, match=r"row 3, column 'extra': the cell holds Excel's error #DIV/0! \(E3\)"):
        excel.read(tmp_path / "r.xlsx")


def test_a_failed_write_is_reported_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    from metronet import _core

    def full_disk(path, *args):
        open(path, "wb").write(b"PK")  # a partial file, to be removed
        raise OSError(28, "No space left on device", path)

    assert run("template", "transform", tmp_path / "t.xlsx") == 0
    monkeypatch.setattr(_core, "write_workbook", full_disk)
    assert run("transform", tmp_path / "t.xlsx", "-o", tmp_path / "r.xlsx") == 1
    assert "No space left on device" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.xlsx"]


@pytest.mark.parametrize("kind", ["transform", "network", "pose"])
def test_shipped_template_is_what_the_generator_writes(tmp_path, kind):
    # `metronet template` copies the package's file; tools/make_templates.py
    # writes it from the schema.
    templates.write(kind, tmp_path / "built.xlsx")
    assert run("template", kind, tmp_path / "t.xlsx") == 0
    assert sheet_values(tmp_path / "t.xlsx") == sheet_values(tmp_path / "built.xlsx")
    assert sheet_values(tmp_path / "t.xlsx") == sheet_values(templates.PACKAGED / f"{kind}.xlsx")


@pytest.mark.parametrize("kind,command", [("network", "adjust"), ("pose", "pose")])
def test_templates_run_as_they_are(tmp_path, kind, command):
    book = tmp_path / f"{kind}.xlsx"
    assert run("template", kind, book) == 0
    assert run(command, book) == 0
    assert (tmp_path / f"{kind}-results.xlsx").exists()


def test_template_round_trip_xlsx_and_json_agree(tmp_path):
    xlsx = tmp_path / "survey.xlsx"
    assert run("template", "transform", xlsx) == 0
    assert run("transform", xlsx) == 0
    out_x = tmp_path / "survey-results.xlsx"
    assert out_x.exists()
    assert run("transform", xlsx, "-o", tmp_path / "r.json") == 0
    res = json.loads((tmp_path / "r.json").read_text())
    # The same document as JSON gives the same answer.
    assert run("transform", transform_json(tmp_path), "-o", tmp_path / "r2.json") == 0
    res2 = json.loads((tmp_path / "r2.json").read_text())
    assert res2["matrix"] == pytest.approx(res["matrix"], abs=1e-15)
    # The workbook holds the JSON's numbers.
    sheets = sheet_values(out_x)
    summary = dict(sheets["Summary"][1:])
    assert summary["sigma0"] == pytest.approx(res["sigma0"], rel=1e-15)
    assert summary["dof"] == res["dof"] == 11
    header = sheets["Points"][0]
    points = {r[0]: dict(zip(header, r)) for r in sheets["Points"][1:]}
    for p in res["points"]:
        for k, a in enumerate("xyz"):
            assert points[p["id"]][f"res_target_{a}_mm"] == pytest.approx(p["residual_target_mm"][k], abs=1e-12)
            assert points[p["id"]][f"res_source_{a}_mm"] == pytest.approx(p["residual_source_mm"][k], abs=1e-12)
    applied = sheets["Applied"][1]
    assert applied[1:4] == pytest.approx([res["applied"][0][k] for k in ("x_mm", "y_mm", "z_mm")], abs=1e-9)
    assert set(res["helmert"]) == {"position_vector", "coordinate_frame"}


def test_model_and_method_options_override_settings(tmp_path):
    path = transform_json(tmp_path, settings={"model": "similarity"})
    assert run("transform", path, "-o", tmp_path / "r.json", "--model", "affine", "--method", "ls") == 0
    res = json.loads((tmp_path / "r.json").read_text())
    assert (res["model"], res["method"], res["rotation"]) == ("affine", "ls", None)
    assert len(res["covariance"]) == 12


def test_console_script_and_module_run():
    out = subprocess.run([sys.executable, "-m", "metronet", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "transform" in out.stdout


def test_demo(tmp_path, capsys):
    assert run("demo", tmp_path / "demo") == 0
    for name in ("rocket-sled.xlsx", "rocket-sled-results.xlsx", "rocket-sled-results.json", "error-along-track.png",
                 "residuals.png", "rocket-sled-report.html", "transform-results.json", "laser-target-results.json"):
        assert (tmp_path / "demo" / name).exists(), name
    out = capsys.readouterr().out
    assert "global test passed" in out
    # The STEP step runs when the cad extra is installed (always under CI), and is skipped with a message otherwise.
    try:
        import cadquery  # noqa: F401

        assert "[9/9]" in out and (tmp_path / "demo" / "rocket-sled.step").exists()
    except ImportError:
        assert "[8/8]" in out and "pip install metronet[cad]" in out
    res = json.loads((tmp_path / "demo" / "rocket-sled-results.json").read_text())
    assert len(res["points"]) == 1118 and len(res["scale_bars"]) == 11


def _example(table):
    cols = [c.name for c in TRANSFORM.table(table).columns]
    return [dict(zip(cols, r)) for r in templates.TRANSFORM_EXAMPLE[table]]


def _bad_json_cases():
    src, tgt = _example("source"), _example("target")

    def edit(rows, i, **kw):
        rows = [dict(r) for r in rows]
        rows[i].update(kw)
        return rows

    yield "text in a number", dict(source=edit(src, 2, y_mm="abc")), ["table 'source'", "record 3", "'y_mm'", "abc"]
    yield "NaN", dict(target=edit(tgt, 0, z_mm="NaN")), ["table 'target'", "record 1", "'z_mm'", "not finite"]
    yield "negative sigma", dict(source=edit(src, 1, s_x_mm=-0.1)), ["record 2", "'s_x_mm'", "greater than 0"]
    yield "duplicate id", dict(target=edit(tgt, 3, id="P1")), ["duplicate id 'P1'", "record 4"]
    yield "unmatched id", dict(source=edit(src, 5, id="P9")), ["'P9' has no match", "table 'source'", "record 6"]
    yield "missing column", dict(source=[{k: v for k, v in r.items() if k != "z_mm"} for r in src]), [
        "missing required column 'z_mm'"]
    yield "bad setting", dict(settings={"model": "projective"}), ["setting 'model'", "projective"]
    yield "empty table", dict(target=[]), ["table 'target'", "no rows"]
    yield "partial sigmas", dict(source=[{k: v for k, v in r.items() if k != "s_y_mm"} for r in src]), [
        "missing s_y_mm"]


@pytest.mark.parametrize("name,edits,needles", list(_bad_json_cases()), ids=lambda v: v if isinstance(v, str) else "")
def test_bad_json_input_exit_2_located(tmp_path, capsys, name, edits, needles):
    path = transform_json(tmp_path, **edits)
    before = digest(path)
    out = tmp_path / "out.json"
    assert run("transform", path, "-o", out) == 2
    err = capsys.readouterr().err
    for n in needles:
        assert n in err, f"{name}: {n!r} not in {err!r}"
    assert str(path) in err
    assert not out.exists() and digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.json"]


def test_every_problem_is_reported_in_one_pass(tmp_path, capsys):
    src = _example("source")
    src[0]["x_mm"] = "x"
    src[3]["s_z_mm"] = 0
    tgt = _example("target")
    tgt[1]["id"] = "P1"
    assert run("transform", transform_json(tmp_path, source=src, target=tgt), "-o", tmp_path / "o.json") == 2
    err = capsys.readouterr().err
    assert "3 problem(s)" in err and "record 1" in err and "record 4" in err and "duplicate" in err


def test_undetermined_exit_3(tmp_path, capsys):
    line = [{"id": f"L{i}", "x_mm": 100.0 * i, "y_mm": 0.0, "z_mm": 0.0} for i in range(4)]
    path = transform_json(tmp_path, source=line, target=line)
    assert run("transform", path, "-o", tmp_path / "o.json") == 3
    assert "rotation about the line" in capsys.readouterr().err
    two = line[:2]
    assert run("transform", transform_json(tmp_path, source=two, target=two), "-o", tmp_path / "o.json") == 3
    assert "at least 3 points" in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


def test_bad_workbooks(tmp_path, capsys):
    # A CSV renamed .xlsx; text in a number and an empty required cell in sheets.
    fake = tmp_path / "fake.xlsx"
    fake.write_text("id,x_mm\nP1,1\n")
    assert run("transform", fake, "-o", tmp_path / "o.json") == 2
    assert "not a readable .xlsx workbook" in capsys.readouterr().err
    book = tmp_path / "book.xlsx"
    run("template", "transform", book)
    wb = openpyxl.load_workbook(book)
    wb["source"]["C4"] = "12,5x"
    wb["target"]["B3"] = None
    wb.save(book)
    before = digest(book)
    assert run("transform", book) == 2
    err = capsys.readouterr().err
    assert "table 'source', row 4, column 'y_mm'" in err
    assert "table 'target', row 3, column 'x_mm': empty" in err
    assert digest(book) == before and not (tmp_path / "book-results.xlsx").exists()


def test_numbers_as_text_and_decimal_commas_are_read(tmp_path):
    src = _example("source")
    src[0]["x_mm"] = "-835,4850"
    src[1]["y_mm"] = " -4188.6381 "
    path = transform_json(tmp_path, source=src)
    assert run("transform", path, "-o", tmp_path / "a.json") == 0
    assert run("transform", transform_json(tmp_path), "-o", tmp_path / "b.json") == 0
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert a["matrix"] == b["matrix"]


def test_output_rules(tmp_path, capsys):
    path = transform_json(tmp_path)
    assert run("transform", path, "-o", path) == 2
    assert "over the input" in capsys.readouterr().err
    out = tmp_path / "o.json"
    assert run("transform", path, "-o", out) == 0
    assert run("transform", path, "-o", out) == 2
    assert "--force" in capsys.readouterr().err
    assert run("transform", path, "-o", out, "--force") == 0
    assert run("transform", path, "-o", tmp_path / "o.csv") == 2
    assert run("transform", tmp_path / "missing.json") == 2


def test_transform_snooping_removes_the_point_that_does_not_fit(tmp_path, capsys):
    """The template's [LiZhaoLin2015] points with 5 mm added to one target
    point: `--snooping` removes that point (the chi-square test, the points
    carry their sigmas), and the fit is then the fit without it."""
    rows = [dict(zip([c.name for c in TRANSFORM.table("target").columns], r))
            for r in templates.TRANSFORM_EXAMPLE["target"]]
    rows[4]["y_mm"] += 5.0
    path = transform_json(tmp_path, target=rows)
    assert run("transform", path, "-o", tmp_path / "out.json", "--snooping") == 0
    res = json.loads((tmp_path / "out.json").read_text())
    assert [r["id"] for r in res["rejected"]] == [rows[4]["id"]] and res["test"] == "chi2(3)"
    assert res["rejected"][0]["reason"].startswith("chi2(3) statistic ")
    assert all(p["statistic"] is None or p["statistic"] <= res["critical"] for p in res["points"])
    assert "rejected (1): point " + rows[4]["id"] in capsys.readouterr().out
    assert run("transform", path, "-o", tmp_path / "out.xlsx", "--snooping") == 0
    assert sheet_values(tmp_path / "out.xlsx")["Rejected"][1][0] == rows[4]["id"]
    others = [r for r in rows if r["id"] != rows[4]["id"]]
    source = [r for r in _example("source") if r["id"] != rows[4]["id"]]
    assert run("transform", transform_json(tmp_path, source=source, target=others), "-o", tmp_path / "o2.json") == 0
    direct = json.loads((tmp_path / "o2.json").read_text())
    assert np.allclose(res["matrix"], direct["matrix"], rtol=0, atol=1e-14)
    assert np.allclose(res["translation"], direct["translation"], rtol=0, atol=1e-9)
    # The rejected point's misclosure is its own plus the 5 mm added.
    s5 = next(r for r in _example("source") if r["id"] == rows[4]["id"])
    t5 = [rows[4]["x_mm"], rows[4]["y_mm"] - 5.0, rows[4]["z_mm"]]
    own = np.array(t5) - (np.reshape(direct["matrix"], (3, 3)) @ [s5["x_mm"], s5["y_mm"], s5["z_mm"]]
                          + direct["translation"])
    assert np.allclose(np.array(res["rejected"][0]["misclosure_mm"]) - own, [0, 5, 0], rtol=0, atol=1e-9)


def test_results_say_where_they_come_from(tmp_path):
    # Every results file opens with its provenance: metronet's version, the
    # input as named, when it was written (UTC, to the second); a results
    # workbook's Summary sheet with the same three rows first.
    from datetime import datetime, timedelta, timezone

    import openpyxl

    import metronet

    survey = tmp_path / "sled.json"
    assert run("simulate", "rocket-sled", survey, "--markers", "30") == 0
    before = datetime.now(timezone.utc).replace(microsecond=0)
    assert run("adjust", survey, "-o", tmp_path / "r.json") == 0
    assert run("adjust", survey, "-o", tmp_path / "r.xlsx") == 0
    res = json.loads((tmp_path / "r.json").read_text())
    assert list(res)[0] == "provenance"
    p = res["provenance"]
    assert (p["metronet"], p["input"]) == (metronet.__version__, str(survey))
    assert before <= datetime.fromisoformat(p["written_utc"]) <= before + timedelta(minutes=5)
    rows = [[c.value for c in r] for r in openpyxl.load_workbook(tmp_path / "r.xlsx")["Summary"].iter_rows(max_row=4)]
    assert [r[0] for r in rows] == ["key", "metronet", "input", "written_utc"]
    assert rows[2][1] == str(survey)
