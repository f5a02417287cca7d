"""Mutation fuzzing of everything a user hands metronet: the three documents
(JSON), workbooks (written by metronet, edited as openpyxl edits them, and
saved by LibreOffice as .ods and .xlsx), settings, command-line options and
the Python API.

Two oracles. A mutation that should not matter (rows shuffled, ids renamed
throughout, names in another case, numbers typed as text, a note column,
JSON turned into a workbook) leaves the results equal. One that should
(a value that is no number, a reference to nothing, a column in another
unit, a setting out of range, ...) is refused: exit 2, the table (and
column) named. Every case, whatever the mutation: exit 0, 2 or 3 only, no
traceback, no panic, the input untouched, nothing written unless exit 0 and
no temporary file left behind.

Hypothesis draws the mutations with fixed seeds (`derandomize`), so every
run tries the same cases; `METRONET_FUZZ_SCALE` multiplies the number of
cases (1 in CI: a few minutes; the closing note's figures use more). The
cases run per class are printed at the end of the test session."""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import io
import json
import math
import os
import random
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import openpyxl
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import metronet
from conftest import FUZZ_CASES
from metronet import cli, target
from metronet.io import files
from metronet.io.schema import DOCUMENTS
from metronet.io.templates import TRANSFORM_EXAMPLE
from metronet.simulate import laser_target, rocket_sled

SCALE = float(os.environ.get("METRONET_FUZZ_SCALE", "1"))


def fuzz(examples: int):
    """Hypothesis settings for a class of cases: fixed seeds, no deadline
    (the machine is shared), no example database."""
    return settings(max_examples=max(1, int(examples * SCALE)), derandomize=True, deadline=None, database=None,
                    suppress_health_check=list(HealthCheck), print_blob=False)


class Drawn:
    """The choices a mutation makes, drawn by hypothesis."""

    def __init__(self, data):
        self.data = data

    def pick(self, options):
        return self.data.draw(st.sampled_from(list(options)))

    def integer(self, low: int, high: int) -> int:
        return self.data.draw(st.integers(low, high))


class Seeded:
    """The same choices drawn from a seeded generator (for the one
    LibreOffice conversion of a batch of workbooks)."""

    def __init__(self, seed: int):
        self.rng = random.Random(seed)

    def pick(self, options):
        return self.rng.choice(list(options))

    def integer(self, low: int, high: int) -> int:
        return self.rng.randint(low, high)


COMMAND = {"network": "adjust", "transform": "transform", "pose": "pose"}

# The documents ---------------------------------------------------------------


def _transform_doc() -> Dict[str, Any]:
    header = ["id", "x_mm", "y_mm", "z_mm", "s_x_mm", "s_y_mm", "s_z_mm", "n"]
    doc: Dict[str, Any] = {t: [dict(zip(header, r)) for r in rows] for t, rows in TRANSFORM_EXAMPLE.items()}
    doc["settings"] = {"model": "similarity", "method": "wtls"}
    return doc


def _network_doc() -> Dict[str, Any]:
    doc = rocket_sled(markers=30, seed=3)
    doc.pop("truth"), doc.pop("truth_stations")
    return doc


def _pose_doc() -> Dict[str, Any]:
    doc = laser_target(poses=6, seed=2)
    doc.pop("truth")
    doc["calibration"] = [r for r in doc["calibration"] if r["x_px"] % 80 == 0 and r["y_px"] % 80 == 0]
    return doc


BASE = {"transform": _transform_doc(), "network": _network_doc(), "pose": _pose_doc()}

#: Which columns name a row of which table (the ids a rename must follow),
#: and which settings name points. Source and target share their ids.
NAMESPACES = {
    "transform": [[("source", "id"), ("target", "id")], [("apply", "id")]],
    "network": [[("instruments", "id"), ("stations", "instrument")],
                [("stations", "id"), ("observations", "station")],
                [("points", "id"), ("observations", "point"), ("scale_bars", "point_a"), ("scale_bars", "point_b"),
                 ("settings", "first_point"), ("settings", "last_point")]],
    "pose": [[("readings", "id")]],
}
#: Columns that must name an existing row: (table, column) -> the table named.
REFERENCES = {
    "network": {("stations", "instrument"): "instruments", ("observations", "station"): "stations",
                ("observations", "point"): "points", ("scale_bars", "point_a"): "points",
                ("scale_bars", "point_b"): "points"},
    "transform": {},
    "pose": {},
}


def tables(doc: Dict[str, Any]) -> List[str]:
    return [t for t, rows in doc.items() if t != "settings" and isinstance(rows, list) and rows]


def columns(schema_kind: str, table: str, kinds=("number", "int", "text", "bool", "choice")) -> List[Any]:
    return [c for c in DOCUMENTS[schema_kind].table(table).columns if c.kind in kinds]


# Running a case --------------------------------------------------------------

def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_cli(argv: List[str]) -> Tuple[int, str]:
    """metronet's command line in this process: (exit code, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main([str(a) for a in argv])
        except SystemExit as e:  # argparse refusing an option
            code = e.code if isinstance(e.code, int) else 2
    return code, err.getvalue()


def clean(code: int, err: str, allowed=(0, 2, 3)) -> None:
    """What every case must satisfy, whatever the mutation."""
    assert code in allowed, f"exit {code}: {err}"
    for sign in ("Traceback", "internal error", "panicked", "PanicException"):
        assert sign not in err, err
    if code == 2:
        assert "metronet: error:" in err or "usage:" in err, err


def run_document(kind: str, path: Path) -> Tuple[int, str, Optional[Dict]]:
    """Run the document at `path` (alone in its folder) through its command:
    the exit code, stderr and the results; the input untouched and nothing
    written unless exit 0."""
    folder = path.parent
    out = folder / "results.json"
    before, listing = digest(path), set(folder.iterdir())
    code, err = run_cli([COMMAND[kind], path, "-o", out])
    clean(code, err)
    assert digest(path) == before, "the input changed"
    written = set(folder.iterdir()) - listing
    if code == 0:
        assert written == {out}, written
        return code, err, json.loads(out.read_text())
    assert not written, f"exit {code} wrote {written}"
    return code, err, None


def case(kind: str, doc: Dict[str, Any], suffix: str = ".json",
         edit: Optional[Callable[[openpyxl.Workbook], None]] = None) -> Tuple[int, str, Optional[Dict]]:
    """Write `doc` as JSON or as a workbook (edited by `edit`) and run it."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"doc{suffix}"
        write(doc, path, edit)
        return run_document(kind, path)


def write(doc: Dict[str, Any], path: Path, edit=None) -> None:
    if path.suffix == ".json":
        path.write_text(json.dumps(doc, allow_nan=True))
        return
    files.save_document(path, doc)
    if edit:
        wb = openpyxl.load_workbook(path)
        edit(wb)
        wb.save(path)


# What results are compared by -------------------------------------------------

def _numbers(row: Dict[str, Any]) -> Dict[str, float]:
    out = {}
    for k, v in row.items():
        if isinstance(v, bool) or v is None:
            continue
        if isinstance(v, (int, float)):
            out[k] = float(v)
        elif isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
            out.update({f"{k}[{i}]": float(x) for i, x in enumerate(v)})
    return out


def fingerprint(kind: str, res: Dict[str, Any], rename: Dict[str, str]) -> Dict[str, float]:
    """The results' numbers by name, ids mapped back through `rename`."""
    back = {new: old for old, new in rename.items()}
    fp: Dict[str, float] = {}
    keyed = {"network": ["points", "stations"], "transform": ["points", "applied"], "pose": ["readings"]}[kind]
    for table in keyed:
        for row in res.get(table, []):
            ident = back.get(row["id"], row["id"])
            fp.update({f"{table}/{ident}/{k}": v for k, v in _numbers(row).items()})
    scalars = {"network": res.get("summary", {}), "transform": res, "pose": res.get("calibration") or {}}[kind]
    fp.update({f"/{k}": v for k, v in _numbers(scalars).items() if not k.startswith("per_pose")})
    if kind == "pose" and res.get("calibration"):
        per = res["calibration"]["per_pose_delta_alpha_deg"]
        ids = [back.get(i, i) for i in res["calibration"]["readings"]]
        fp.update({f"per_pose/{i}": v for i, v in zip(ids, per)})
    return fp


def assert_same(kind: str, base: Dict, got: Dict, rename: Dict[str, str]) -> None:
    a, b = fingerprint(kind, base, {}), fingerprint(kind, got, rename)
    assert a.keys() == b.keys(), sorted(set(a) ^ set(b))[:10]
    for k in a:
        assert math.isclose(a[k], b[k], rel_tol=1e-7, abs_tol=1e-6), (k, a[k], b[k])


@functools.cache
def _base_result(kind: str) -> str:
    code, err, res = case(kind, BASE[kind])
    assert code == 0, err
    return json.dumps(res)


def base_result(kind: str) -> Dict[str, Any]:
    """The results of the unmutated document."""
    return json.loads(_base_result(kind))


# Mutations that should not matter --------------------------------------------

def _rename(doc, kind, data) -> Dict[str, str]:
    """Rename every id of one namespace wherever it is named."""
    space = data.pick(NAMESPACES[kind])
    prefix = data.pick(["Q-", "nail ", "Ø", "x"])
    mapping: Dict[str, str] = {}
    for table, column in space:
        rows = [doc["settings"]] if table == "settings" else doc.get(table, [])
        for row in rows:
            if row.get(column) is not None:
                old = row[column]
                row[column] = mapping.setdefault(old, f"{prefix}{old}")
    return mapping


def neutral(doc: Dict[str, Any], kind: str, data) -> Tuple[str, Dict[str, str]]:
    """Apply one mutation that should not change the results: its name and
    the ids it renamed."""
    table = data.pick(tables(doc))
    rows = doc[table]
    ops = ["shuffle", "rename", "column case", "key order", "explicit default", "note column", "unread table"]
    if columns(kind, table, ("text", "choice")):
        ops.append("spaces")
    if columns(kind, table, ("number",)):
        ops.append("number as text")
    if doc["settings"]:
        ops.append("setting case")
    op = data.pick(ops)
    rename: Dict[str, str] = {}
    if op == "shuffle":
        random.Random(data.integer(0, 2**32)).shuffle(rows)
    elif op == "rename":
        rename = _rename(doc, kind, data)
    elif op == "column case":
        col = data.pick(sorted({k for r in rows for k in r}))
        for r in rows:
            if col in r:
                r[col.upper()] = r.pop(col)
    elif op == "key order":
        doc[table] = [dict(reversed(list(r.items()))) for r in rows]
    elif op == "spaces":
        col = data.pick([c.name for c in columns(kind, table, ("text", "choice"))])
        for r in rows:
            if isinstance(r.get(col), str):
                r[col] = f"  {r[col]} "
        if (table, col) in [pair for space in NAMESPACES[kind] for pair in space]:
            for key in ("first_point", "last_point"):
                if table == "points" and key in doc["settings"]:
                    doc["settings"][key] = f" {doc['settings'][key]}  "
    elif op == "number as text":
        col = data.pick([c.name for c in columns(kind, table, ("number",))])
        for r in rows:
            if isinstance(r.get(col), float):
                r[col] = repr(float(r[col]))
    elif op == "explicit default":
        s = data.pick([s for s in DOCUMENTS[kind].settings if s.default is not None])
        doc["settings"].setdefault(s.key, s.default)
    elif op == "setting case":
        key = data.pick(sorted(doc["settings"]))
        value = doc["settings"].pop(key)
        doc["settings"][key.upper()] = value.upper() if isinstance(value, str) and kind != "network" else value
    elif op == "note column":
        for k, r in enumerate(rows):
            r["comment"] = f"checked {k}"
    elif op == "unread table":
        doc["notes"] = [{"text": "rain after noon"}]
    return op, rename


@pytest.mark.parametrize("kind", list(BASE))
@fuzz(200)
@given(data=st.data())
def test_documents_neutral(kind, data):
    data = Drawn(data)
    doc = copy.deepcopy(BASE[kind])
    op, rename = neutral(doc, kind, data)
    code, err, res = case(kind, doc)
    assert code == 0, (op, err)
    assert_same(kind, base_result(kind), res, rename)
    FUZZ_CASES[f"documents, neutral ({op})"] += 1


# Mutations that should be refused --------------------------------------------

JUNK = ["abc", "1.2.3", "4,040", "#N/A", "1e999", "nan", "-inf", "12 mm", [], {"a": 1}, True]


def harmful(doc: Dict[str, Any], kind: str, data) -> Tuple[str, str, Optional[str]]:
    """Apply one mutation that must be refused: its name and the table (and
    column) the refusal must name."""
    table = data.pick(tables(doc))
    schema = DOCUMENTS[kind].table(table)
    rows = doc[table]
    k = data.integer(0, len(rows) - 1)
    ops = ["junk number", "required empty", "resembling column", "not a list", "not an object",
           "required column dropped"]
    if schema.key:
        ops.append("duplicate key")
    if any(t == table for t, _ in REFERENCES[kind]):
        ops.append("unknown reference")
    if any(c.range.words() for c in schema.columns if c.kind in ("number", "int")):
        ops.append("out of range")
    if columns(kind, table, ("choice",)):
        ops.append("unknown choice")
    if columns(kind, table, ("int",)):
        ops.append("fraction for a whole number")
    if columns(kind, table, ("bool",)):
        ops.append("not a bool")
    op = data.pick(ops)
    if op == "junk number":
        col = data.pick(columns(kind, table, ("number", "int"))).name
        rows[k][col] = data.pick(JUNK)
        return op, table, col
    if op == "required empty":
        col = data.pick([c.name for c in schema.columns if c.required])
        value = data.pick([None, "", "   ", "drop"])
        if value == "drop":
            rows[k].pop(col, None)
        else:
            rows[k][col] = value
        return op, table, col
    if op == "resembling column":
        # (a one-letter column misspelt is no longer recognisable as it)
        present = [c.name for c in schema.columns if len(c.name) > 3
                   and any(isinstance(r, dict) and c.name in r for r in rows)]
        col = data.pick(present)
        new = col[:-3] + "_m" if col.endswith("_mm") else col[:-4] + "_rad" if col.endswith("_deg") else col + "s"
        for r in rows:
            if col in r:
                r[new] = r.pop(col)
        return op, table, new
    if op == "not a list":
        doc[table] = data.pick([{"id": "P1"}, 3, "rows", None])
        return op, table, None
    if op == "not an object":
        rows[k] = data.pick([3, "row", [1, 2], None])
        return op, table, None
    if op == "required column dropped":
        col = data.pick([c.name for c in schema.columns if c.required])
        for r in rows:
            r.pop(col, None)
        return op, table, col
    if op == "duplicate key":
        if len(rows) < 2:
            rows.append(copy.deepcopy(rows[0]))
        j = (k + 1) % len(rows)
        rows[j][schema.key] = rows[k][schema.key]
        return op, table, schema.key
    if op == "unknown reference":
        col = data.pick([c for t, c in REFERENCES[kind] if t == table])
        rows[k][col] = "NO-SUCH-ID"
        return op, table, col
    if op == "out of range":
        col = data.pick([c for c in schema.columns if c.kind in ("number", "int")
                                         and c.range.words()])
        r = col.range
        bad = [x for x in (r.low, r.low - 1, -1e9, r.high, r.high + 1, 1e300)
               if math.isfinite(x) and col.range.refuses(x)]
        rows[k][col.name] = data.pick(bad)
        return op, table, col.name
    if op == "unknown choice":
        col = data.pick(columns(kind, table, ("choice",))).name
        rows[k][col] = data.pick(["bogus", "total station", "trackk", 1])
        return op, table, col
    if op == "fraction for a whole number":
        col = data.pick(columns(kind, table, ("int",))).name
        rows[k][col] = 2.5
        return op, table, col
    col = data.pick(columns(kind, table, ("bool",))).name
    rows[k][col] = data.pick(["maybe", 2, "ja"])
    return op, table, col


def assert_refused(err: str, code: int, table: str, column: Optional[str], what: str) -> None:
    assert code == 2, f"{what}: exit {code}, {err}"
    assert f"table '{table}'" in err or f"missing table '{table}'" in err, f"{what}: {err}"
    if column:
        assert f"column '{column}'" in err, f"{what}: {err}"


@pytest.mark.parametrize("kind", list(BASE))
@fuzz(350)
@given(data=st.data())
def test_documents_harmful(kind, data):
    data = Drawn(data)
    doc = copy.deepcopy(BASE[kind])
    op, table, column = harmful(doc, kind, data)
    code, err, _ = case(kind, doc)
    assert_refused(err, code, table, column, op)
    FUZZ_CASES[f"documents, harmful ({op})"] += 1


def robust(doc: Dict[str, Any], kind: str, data) -> str:
    """A mutation whose effect is the data's to decide (a coordinate far
    off, a row gone or repeated, a value emptied): any answer, but a clean
    one."""
    table = data.pick(tables(doc))
    rows = doc[table]
    k = data.integer(0, len(rows) - 1)
    op = data.pick(["scale", "offset", "delete rows", "repeat row", "empty optional", "swap"])
    numeric = [c.name for c in columns(kind, table, ("number",)) if c.name in rows[k]]
    if op in ("scale", "offset") and numeric:
        col = data.pick(numeric)
        x = rows[k][col] if isinstance(rows[k][col], (int, float)) else 1.0
        f = data.pick([0.0, -1.0, 1e-9, 1e3, 1e9, 1e15])
        rows[k][col] = x * f if op == "scale" else x + f
    elif op == "delete rows":
        n = data.integer(1, len(rows))
        del rows[k:k + n]
    elif op == "repeat row":
        rows.insert(k, copy.deepcopy(rows[k]))
    elif op == "empty optional":
        optional = [c.name for c in DOCUMENTS[kind].table(table).columns if not c.required]
        if optional:
            rows[k][data.pick(optional)] = None
    else:
        j = data.integer(0, len(rows) - 1)
        col = data.pick(sorted(rows[k]))
        rows[k][col], rows[j][col] = rows[j].get(col), rows[k][col]
    return op


@pytest.mark.parametrize("kind", list(BASE))
@fuzz(200)
@given(data=st.data())
def test_documents_robust(kind, data):
    data = Drawn(data)
    doc = copy.deepcopy(BASE[kind])
    op = robust(doc, kind, data)
    code, err, res = case(kind, doc)
    if code == 0:
        assert all(math.isfinite(v) for v in fingerprint(kind, res, {}).values() if not math.isnan(v)), op
    FUZZ_CASES[f"documents, robust ({op})"] += 1


# Settings --------------------------------------------------------------------

def bad_setting(kind: str, data) -> Tuple[str, Any, str]:
    """A settings entry that must be refused: (key, value, what)."""
    specs = DOCUMENTS[kind].settings
    s = data.pick(specs)
    what = data.pick(["misspelt key", "wrong kind", "out of range", "unknown choice"])
    if what == "misspelt key":
        i = data.integer(0, len(s.key) - 1)
        return s.key[:i] + s.key[i + 1:] + ("x" if i == len(s.key) - 1 else ""), s.default, what
    if s.kind == "choice":
        return s.key, data.pick(["bogus", 3, True]), "unknown choice"
    if s.kind == "bool":
        return s.key, data.pick(["maybe", 2, "yes please"]), "not a bool"
    if s.kind == "text":
        return s.key, data.pick([[1], {"a": 1}]), "not text"
    if what == "out of range" and s.range.words():
        r = s.range
        bad = [x for x in (r.low, r.low - 1, -1.0, r.high, r.high * 10 + 1, 2.0**70) if math.isfinite(x)
               and r.refuses(x)]
        value = data.pick(bad)
        return s.key, int(value) if s.kind == "int" and float(value).is_integer() else value, what
    return s.key, data.pick(["abc", "1,5e", [], 2.5 if s.kind == "int" else "#NUM!"]), "wrong kind"


@pytest.mark.parametrize("kind", list(BASE))
@fuzz(200)
@given(data=st.data())
def test_settings_harmful(kind, data):
    data = Drawn(data)
    doc = copy.deepcopy(BASE[kind])
    key, value, what = bad_setting(kind, data)
    if what == "misspelt key" and key in [s.key for s in DOCUMENTS[kind].settings]:
        return
    doc["settings"][key] = value
    suffix = data.pick([".json", ".xlsx"])
    if suffix == ".xlsx" and not isinstance(value, (str, int, float)):
        suffix = ".json"
    code, err, _ = case(kind, doc, suffix)
    assert code == 2, f"{key} = {value!r} ({what}): exit {code}, {err}"
    assert "settings" in err and key in err, err
    FUZZ_CASES[f"settings, harmful ({what})"] += 1


# Workbooks -------------------------------------------------------------------

def _sheet(wb, table):
    return next(ws for ws in wb.worksheets if ws.title.lower() == table)


def _header(ws) -> List[str]:
    return [c.value for c in ws[1]]


def workbook_neutral(kind: str, data) -> Tuple[str, Callable]:
    table = data.pick(tables(BASE[kind]))
    op = data.pick(["header case", "sheet case", "sheet order", "row order", "column order",
                                    "empty row", "number as text", "bool as 1/0", "hidden row", "notes sheet",
                                    "note column"])
    seed = data.integer(0, 2**32)

    def edit(wb):
        ws = _sheet(wb, table)
        rng = random.Random(seed)
        header = _header(ws)
        if op == "header case":
            j = rng.randrange(len(header))
            ws.cell(1, j + 1).value = str(header[j]).upper()
        elif op == "sheet case":
            ws.title = "tmp"
            ws.title = table.upper()
        elif op == "sheet order":
            rng.shuffle(wb._sheets)
        elif op == "row order":
            body = [[c.value for c in row] for row in ws.iter_rows(min_row=2)]
            rng.shuffle(body)
            for i, values in enumerate(body, start=2):
                for j, v in enumerate(values, start=1):
                    ws.cell(i, j).value = v
        elif op == "column order":
            cols = [[c.value for c in col] for col in ws.iter_cols()]
            rng.shuffle(cols)
            for j, values in enumerate(cols, start=1):
                for i, v in enumerate(values, start=1):
                    ws.cell(i, j).value = v
        elif op == "empty row":
            ws.insert_rows(rng.randrange(3, max(4, ws.max_row)))
        elif op == "number as text":
            for row in ws.iter_rows(min_row=2):
                for c in row:
                    if isinstance(c.value, float):
                        c.value = repr(float(c.value))
        elif op == "bool as 1/0":
            for row in wb.worksheets[0].parent.worksheets:
                for r in row.iter_rows(min_row=2):
                    for c in r:
                        if isinstance(c.value, bool):
                            c.value = int(c.value)
        elif op == "hidden row":
            ws.row_dimensions[rng.randrange(2, ws.max_row + 1)].hidden = True
        elif op == "notes sheet":
            wb.create_sheet("notes").append(["rain after noon"])
        elif op == "note column":
            j = ws.max_column + 1
            ws.cell(1, j).value = "comment"
            for i in range(2, ws.max_row + 1):
                ws.cell(i, j).value = f"seen {i}"
    return op, edit


@pytest.mark.parametrize("kind", list(BASE))
@fuzz(50)
@given(data=st.data())
def test_workbooks_neutral(kind, data):
    data = Drawn(data)
    op, edit = workbook_neutral(kind, data)
    code, err, res = case(kind, copy.deepcopy(BASE[kind]), ".xlsx", edit)
    assert code == 0, (op, err)
    assert_same(kind, base_result(kind), res, {})
    FUZZ_CASES[f"workbooks, neutral ({op})"] += 1


def workbook_harmful(kind: str, data) -> Tuple[str, str, Optional[str], Callable]:
    table = data.pick(tables(BASE[kind]))
    schema = DOCUMENTS[kind].table(table)
    numeric = [c.name for c in schema.columns if c.kind in ("number", "int") and c.name in BASE[kind][table][0]]
    required = [c.name for c in schema.columns if c.required]
    ops = ["duplicate header", "title row", "stray cell", "required emptied", "resembling header"]
    if numeric:
        ops += ["junk text", "error value", "formula without value"]
    op = data.pick(ops)
    col = data.pick(numeric if op in ("junk text", "error value", "formula without value")
                                    else required)
    row = data.integer(2, len(BASE[kind][table]) + 1)
    junk = data.pick(["abc", "1..5", "4,040", "12 mm"])
    error = data.pick(["#DIV/0!", "#N/A", "#NUM!", "#VALUE!", "#REF!"])
    expected_column: Optional[str] = col

    def edit(wb):
        ws = _sheet(wb, table)
        header = _header(ws)
        j = header.index(col) + 1
        if op == "junk text":
            ws.cell(row, j).value = junk
        elif op == "error value":
            ws.cell(row, j).value = error
        elif op == "formula without value":
            ws.cell(row, j).value = "=1/0"
        elif op == "duplicate header":
            ws.cell(1, ws.max_column + 1).value = col
        elif op == "title row":
            ws.insert_rows(1)
            ws.cell(1, 1).value = "Survey of 12 March"
        elif op == "stray cell":
            ws["XFD1048576"] = 1
        elif op == "required emptied":
            ws.cell(row, j).value = None
        elif op == "resembling header":
            ws.cell(1, j).value = col.rpartition("_")[0] + "_m" if "_" in col else col + "s"
    if op in ("duplicate header", "title row", "stray cell"):
        expected_column = None
    if op == "resembling header":
        expected_column = col.rpartition("_")[0] + "_m" if "_" in col else col + "s"
    return op, table, expected_column, edit


@pytest.mark.parametrize("kind", list(BASE))
@fuzz(80)
@given(data=st.data())
def test_workbooks_harmful(kind, data):
    data = Drawn(data)
    op, table, column, edit = workbook_harmful(kind, data)
    code, err, _ = case(kind, copy.deepcopy(BASE[kind]), ".xlsx", edit)
    assert_refused(err, code, table, column, op)
    FUZZ_CASES[f"workbooks, harmful ({op})"] += 1


def _soffice() -> Optional[str]:
    return shutil.which("soffice") or shutil.which("libreoffice")


@pytest.mark.skipif(_soffice() is None and not os.environ.get("CI"), reason="LibreOffice is not installed")
def test_workbooks_saved_by_libreoffice(tmp_path):
    """Workbooks, mutated and then saved by LibreOffice as .ods and as .xlsx
    (one conversion of all of them): the same oracles. The mutations are
    drawn with a fixed seed."""
    rng = random.Random(13)
    cases = []  # (file stem, kind, mutation, expectation)
    (tmp_path / "edited").mkdir()
    for kind in BASE:
        for k in range(max(1, int(6 * SCALE))):
            draw = Seeded(rng.randrange(2**32))
            if k == 0:
                op, edit = "as it is", None
                expect: Any = "same"
            elif k % 2:
                op, edit = workbook_neutral(kind, draw)
                expect = "same"
            else:
                op, table, column, edit = workbook_harmful(kind, draw)
                expect = (table, column)
            stem = f"{kind}-{k}"
            write(copy.deepcopy(BASE[kind]), tmp_path / "edited" / f"{stem}.xlsx", edit)
            cases.append((stem, kind, op, expect))
    edited = sorted(str(p) for p in (tmp_path / "edited").iterdir())
    for fmt, folder in (("ods", "ods"), ("xlsx:Calc MS Excel 2007 XML", "xlsx")):
        subprocess.run([_soffice(), "--headless", "--norestore", f"-env:UserInstallation=file://{tmp_path}/profile",
                        "--convert-to", fmt, "--outdir", str(tmp_path / folder), *edited],
                       check=True, capture_output=True, timeout=600)
    for stem, kind, op, expect in cases:
        for suffix in (".ods", ".xlsx"):
            src = tmp_path / suffix[1:] / f"{stem}{suffix}"
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / src.name
                shutil.copy(src, path)
                code, err, res = run_document(kind, path)
            if expect == "same":
                assert code == 0, (stem, op, err)
                assert_same(kind, base_result(kind), res, {})
            else:
                assert_refused(err, code, expect[0], expect[1], f"{stem} {op} {suffix}")
            FUZZ_CASES[f"workbooks saved by LibreOffice ({'neutral' if expect == 'same' else 'harmful'})"] += 1


# Command-line options --------------------------------------------------------

VALUES = ["0", "1", "-1", "2", "10", "-5", "0.5", "nan", "inf", "-inf", "1e308", "abc", "", "1180591620717411303424",
          "similarity", "free", "json"]


def _actions():
    """Every subcommand's options, from the parser itself."""
    out = {}
    parser = cli.parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        out[name] = [a for a in p._actions if a.option_strings and a.dest != "help"]
    return out


ACTIONS = _actions()


@fuzz(500)
@given(data=st.data())
def test_command_line_options(data):
    data = Drawn(data)
    command = data.pick(sorted(c for c in ACTIONS if c != "demo"))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        argv: List[str] = [command]
        kind = {"adjust": "network", "plan": "network", "transform": "transform", "pose": "pose",
                "export": "network"}.get(command)
        if command == "template":
            argv += [data.pick(["network", "transform", "pose", "nets"]), tmp / "t.xlsx"]
        elif command == "export":
            argv += [data.pick(["points", "dxf", "steps"]), tmp / "r.json", "-o", tmp / "p.csv"]
            (tmp / "r.json").write_text(json.dumps({"points": [{"id": "A", "x_mm": 1, "y_mm": 2, "z_mm": 3}]}))
        elif kind:
            doc = data.pick(list(BASE))
            path = tmp / data.pick(["d.json", "d.xlsx", "missing.json", "d.txt"])
            if path.name != "missing.json":
                write(copy.deepcopy(BASE[doc]), path if path.suffix != ".txt" else tmp / "d.json")
                if path.suffix == ".txt":
                    (tmp / "d.json").rename(path)
            argv += [path, "-o", tmp / data.pick(["r.json", "r.xlsx", "r.pdf", "."])]
        else:  # simulate
            argv += [data.pick(["rocket-sled", "laser-target", "moon"]),
                     "-o", tmp / "s.json"]
        for action in data.data.draw(st.lists(st.sampled_from(ACTIONS[command]), max_size=4, unique_by=id)):
            flag = action.option_strings[-1]
            if action.nargs == 0:
                argv.append(flag)
            elif action.dest in ("output", "out", "o"):
                continue
            else:
                pool = list(action.choices or []) + VALUES
                value = data.pick(pool)
                if action.dest == "markers" and value.isdigit() and int(value) > 5000:
                    value = "-1"
                argv += [flag, value]
        before = {p: digest(p) for p in tmp.iterdir() if p.is_file()}
        code, err = run_cli(argv)
        clean(code, err, allowed=(0, 2, 3, 4))
        assert all(digest(p) == h for p, h in before.items()), argv
        assert not [p for p in tmp.iterdir() if "metronet-partial" in p.name], argv
    FUZZ_CASES[f"command line ({command})"] += 1


# The Python API --------------------------------------------------------------

RNG = np.random.default_rng(5)
SRC = RNG.uniform(-3000, 3000, (8, 3))
ARRAYS = {
    "good": SRC, "nan": np.where(np.eye(8, 3) == 1, np.nan, SRC), "inf": SRC * np.inf, "complex": SRC + 1j,
    "object": SRC.astype(object), "transposed": SRC.T, "flat": SRC.ravel(), "empty": np.zeros((0, 3)),
    "strings": np.array([["a", "b", "c"]] * 8), "list": SRC.tolist(), "scalar": 3.0, "none": None,
    "few": SRC[:2], "huge": SRC * 1e300,
}
SCALARS = [0.0, -1.0, 1e-300, 1e300, np.nan, np.inf, "abc", None, 2.5, True, 1j, -0.01, 0.01]


def _api_call(data):
    """One call of the API with drawn arguments: (name, thunk, must_refuse)."""
    pick = data.pick(["fit_transform", "apply", "poses", "monte_carlo", "calibrate_offset",
                                      "adjust"])
    a = data.pick(list(ARRAYS))
    b = data.pick(list(ARRAYS))
    bad = {"nan", "inf", "complex", "object", "transposed", "flat", "strings", "scalar", "none"}
    if pick == "fit_transform":
        model = data.pick(["rigid", "similarity", "affine", "Rigid", "helmert"])
        method = data.pick(["ls", "wls", "wtls", "lsq"])
        sig = data.pick([None, 0.1, -0.1, 0.0, np.nan])
        kw: Dict[str, Any] = {}
        if sig is not None:
            kw["target_sigma"] = np.full((len(SRC), 3), sig)
        tgt = ARRAYS[b] if b != "good" else SRC + 10.0
        refuse = a in bad or b in bad or model == "helmert" or method == "lsq" or (sig is not None and not sig > 0)
        return pick, lambda: metronet.fit_transform(ARRAYS[a], tgt, model=model, method=method, **kw), refuse
    if pick == "apply":
        fit = metronet.fit_transform(SRC, SRC + 10.0, model="rigid")
        return pick, lambda: fit.apply(ARRAYS[a]), a in bad
    if pick in ("poses", "monte_carlo"):
        theta = data.pick(SCALARS)
        s_mu = data.pick(SCALARS)
        kw = dict(s_incl=1e-4, s_mu=s_mu, s_nu=1e-4)
        if pick == "monte_carlo":
            kw.update(samples=data.pick([0, 1, 100, -5, 2.5]), seed=1)
        fn = getattr(target, pick)
        refuse = not (isinstance(theta, float) and math.isfinite(theta)) or not (
            isinstance(s_mu, float) and math.isfinite(s_mu) and s_mu >= 0)
        if pick == "monte_carlo":
            refuse = refuse or kw["samples"] not in (1, 100)
        return pick, lambda: fn(theta, 0.05, 0.05, 0.1, 0.1, **kw), refuse
    if pick == "calibrate_offset":
        v = data.pick(SCALARS)
        n = 6
        return pick, lambda: target.calibrate_offset(np.full(n, 0.3), np.full(n, 0.01), np.full(n, 0.02),
                                                     np.full(n, 0.01), np.full(n, 0.02), ARRAYS[a][:n]
                                                     if isinstance(ARRAYS[a], np.ndarray) else ARRAYS[a],
                                                     ARRAYS[a][:n] + 100.0 if isinstance(ARRAYS[a], np.ndarray)
                                                     and ARRAYS[a].dtype.kind == "f" else ARRAYS[a], v), \
            not (isinstance(v, float) and 0 < v < math.inf)
    key = data.pick([s.key for s in DOCUMENTS["network"].settings] + ["datnum", "Datum"])
    value = data.pick(SCALARS + ["free", "false", "track", 3, 2**70])
    return pick, lambda: NETWORK.adjust(**{key: value}), False


NETWORK = None


@fuzz(600)
@given(data=st.data())
def test_python_api(data):
    data = Drawn(data)
    global NETWORK
    if NETWORK is None:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "n.json"
            write(copy.deepcopy(BASE["network"]), path)
            NETWORK = metronet.load_network(path)
    name, call, must_refuse = _api_call(data)
    try:
        out = call()
    except (metronet.MetronetError, TypeError, ValueError) as e:
        assert not isinstance(e, metronet.InternalError), e
        FUZZ_CASES[f"python API ({name}, refused)"] += 1
        return
    assert not must_refuse, f"{name} accepted what it must refuse"
    for v in _floats(out):
        assert not math.isnan(v), f"{name} returned NaN"
    FUZZ_CASES[f"python API ({name}, answered)"] += 1


def _floats(out) -> List[float]:
    if isinstance(out, dict):
        return [x for v in out.values() for x in _floats(v)]
    if isinstance(out, tuple):
        return [x for v in out for x in _floats(v)]
    if isinstance(out, np.ndarray) and out.dtype.kind == "f":
        return out.ravel().tolist()
    if isinstance(out, float):
        return [out]
    return []
