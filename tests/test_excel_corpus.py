"""A corpus of broken workbooks, made here from the templates: every one
gets exit 2, a message that names the sheet (and the row and column where
there is one), and no output file."""

import datetime
import hashlib
import shutil

import openpyxl
import pytest

from metronet import cli


def run(*argv):
    return cli.main([str(a) for a in argv])


def template(tmp_path, kind):
    path = tmp_path / f"{kind}.xlsx"
    assert run("template", kind, path) == 0
    return path


def edited(tmp_path, kind, change):
    path = template(tmp_path, kind)
    wb = openpyxl.load_workbook(path)
    change(wb)
    wb.save(path)
    return path


def cell(sheet, ref, value):
    def change(wb):
        wb[sheet][ref] = value
    return change


def drop_column(sheet, col):
    def change(wb):
        wb[sheet].delete_cols(col)
    return change


def rename(old, new):
    def change(wb):
        wb[old].title = new
    return change


def remove(sheet):
    def change(wb):
        del wb[sheet]
    return change


def merge(sheet, rng):
    def change(wb):
        wb[sheet].merge_cells(rng)
    return change


def empty_sheet(sheet):
    def change(wb):
        ws = wb[sheet]
        ws.delete_rows(2, ws.max_row)
    return change


def raw(content: bytes):
    def make(tmp_path):
        path = tmp_path / "broken.xlsx"
        path.write_bytes(content)
        return path
    return make


def truncated(tmp_path):
    path = template(tmp_path, "transform")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


# (name, command, kind, change or maker, expected text in the message)
CORPUS = [
    ("wrong sheet name", "transform", "transform", rename("source", "Sources"), ["missing table 'source'"]),
    ("missing sheet", "adjust", "network", remove("instruments"), ["missing table 'instruments'"]),
    ("missing column", "transform", "transform", drop_column("target", 4), ["table 'target'", "'z_mm'"]),
    ("header typo", "transform", "transform", cell("source", "B1", "x_m"), ["missing required column 'x_mm'"]),
    ("text in a number", "transform", "transform", cell("source", "C3", "12,3,4"),
     ["table 'source', row 3, column 'y_mm'"]),
    ("nan as text", "transform", "transform", cell("target", "D2", "nan"), ["row 2, column 'z_mm'", "not finite"]),
    ("boolean in a number", "transform", "transform", cell("target", "B4", True), ["row 4, column 'x_mm'"]),
    ("date in a number", "transform", "transform", cell("target", "B5", datetime.datetime(2026, 1, 2)),
     ["row 5, column 'x_mm'"]),
    ("negative sigma", "transform", "transform", cell("source", "E3", -0.1), ["row 3, column 's_x_mm'"]),
    ("duplicate id", "transform", "transform", cell("target", "A3", "P1"), ["duplicate id 'P1'", "row 3"]),
    ("unmatched id", "transform", "transform", cell("source", "A4", "Q9"), ["'Q9' has no match", "row 4"]),
    ("merged cells", "transform", "transform", merge("source", "B2:B3"), ["table 'source', row 3, column 'x_mm'"]),
    ("empty sheet", "transform", "transform", empty_sheet("target"), ["table 'target'", "no rows"]),
    ("formula without a value", "transform", "transform", cell("source", "B2", "=1+2"),
     ["table 'source', row 2, column 'x_mm'", "cached value"]),
    ("bad setting", "transform", "transform", cell("settings", "B2", "projective"), ["setting 'model'"]),
    ("unknown station", "adjust", "network", cell("observations", "A2", "LT99"), ["table 'observations'", "LT99"]),
    ("bad boolean", "adjust", "network", cell("stations", "C2", "maybe"), ["table 'stations'", "'levelled'"]),
    ("bad role", "adjust", "network", cell("points", "B3", "benchmark"), ["table 'points', row 3, column 'role'"]),
    ("non-positive bar sigma", "adjust", "network", cell("scale_bars", "E2", 0), ["table 'scale_bars'", "'sigma_mm'"]),
    ("inclinometer out of range", "pose", "pose", cell("readings", "C2", 16.0), ["table 'readings', row 2",
                                                                                 "outside its range"]),
    ("duplicate calibration entry", "pose", "pose", cell("calibration", "A3", 0.0), ["table 'calibration'",
                                                                                     "duplicate"]),
]
MADE = [
    ("csv renamed .xlsx", raw(b"id,x_mm,y_mm\nP1,1,2\n"), ["not a readable .xlsx workbook"]),
    ("empty file", raw(b""), ["not a readable .xlsx workbook"]),
    ("encrypted workbook", raw(bytes.fromhex("D0CF11E0A1B11AE1") + b"\0" * 504), ["password"]),
    ("truncated zip", truncated, ["not a readable .xlsx workbook"]),
]


def check(tmp_path, capsys, command, path, needles):
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    out = tmp_path / "out.json"
    assert run(command, path, "-o", out) == 2
    err = capsys.readouterr().err
    for n in needles:
        assert n in err, f"{n!r} not in {err!r}"
    assert str(path) in err
    assert not out.exists()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


@pytest.mark.parametrize("name,command,kind,change,needles", CORPUS, ids=[c[0] for c in CORPUS])
def test_broken_workbooks(tmp_path, capsys, name, command, kind, change, needles):
    check(tmp_path, capsys, command, edited(tmp_path, kind, change), needles)


@pytest.mark.parametrize("name,make,needles", MADE, ids=[c[0] for c in MADE])
def test_unreadable_files(tmp_path, capsys, name, make, needles):
    check(tmp_path, capsys, "transform", make(tmp_path), needles)


def test_corpus_size():
    assert len(CORPUS) + len(MADE) >= 20


def test_what_a_user_would_expect_is_read(tmp_path):
    # Decimal commas, numbers typed as text, empty trailing rows, a blank
    # column without a header, and sheet protection (not encryption) are fine.
    path = template(tmp_path, "transform")
    wb = openpyxl.load_workbook(path)
    ws = wb["source"]
    ws["B2"] = f"{ws['B2'].value:.4f}".replace(".", ",")
    ws["C3"] = f" {ws['C3'].value} "
    for r in range(20, 25):
        ws[f"A{r}"] = "  "
    ws.protection.sheet = True
    wb.save(path)
    shutil.copy(path, tmp_path / "copy.xlsx")
    assert run("transform", tmp_path / "copy.xlsx", "-o", tmp_path / "r.json") == 0
