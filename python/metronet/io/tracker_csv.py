"""Point lists that laser trackers and their software export (SpatialAnalyzer,
PolyWorks: a point name and x, y, z per row, one file per station) as the
Cartesian readings of a network document (docs/datamodel.md, Instrument
files).

Each file is one station, named after the file (its stem), reading each row's
point in the instrument's frame. The columns are found by their headers (the
name: `name`, `point`, `point name`, `id` or `label`; the coordinates: `x`,
`y`, `z`, a unit in the header such as `X (mm)` or `x_mm` read with it), or
given (`columns`: four header names or 1-based column numbers, name first;
with numbers, a first line of numbers is data, not a header).
The delimiter is the first of tab, semicolon and comma found in the header
line; a decimal comma must be stated (`decimal=","`). The unit is the
headers' or the one stated (`unit`); a file with neither is refused, as are
headers of two units, a missing or unreadable cell, a point twice in one
file, and two files of one name: every problem located by file, line and
column, in one pass.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from ..errors import InputError, Problem

#: mm per unit.
UNITS = {"mm": 1.0, "m": 1000.0, "cm": 10.0, "in": 25.4, "ft": 304.8, "um": 1e-3}
NAMES = {"name", "point", "pointname", "id", "label", "pointid"}
#: A coordinate header: the axis and an optional unit ("X", "x_mm", "X (mm)", "Y [in]").
AXIS = re.compile(r"^\s*([xyz])\s*(?:[_\s]*[(\[]?\s*(mm|m|cm|in|ft|um)\s*[)\]]?)?\s*$", re.IGNORECASE)


def _headers(cells: List[str], columns: Optional[Sequence[str]], path: str, problems: List[Problem]
             ) -> Tuple[Optional[List[int]], Optional[str]]:
    """The indices of the name, x, y and z columns and the headers' unit."""
    found: Dict[str, int] = {}
    units = set()
    if columns:
        for key, c in zip(("name", "x", "y", "z"), columns):
            if c.isdigit() and 1 <= int(c) <= len(cells):
                found[key] = int(c) - 1
            elif c in cells:
                found[key] = cells.index(c)
            else:
                problems.append(Problem(f"no column '{c}' (the header has {', '.join(cells)})", file=path, row=1,
                                        row_label="line"))
        for key in ("x", "y", "z"):
            m = AXIS.match(cells[found[key]]) if key in found else None
            if m and m.group(2):
                units.add(m.group(2).lower())
    else:
        candidates: Dict[str, List[int]] = {"name": [], "x": [], "y": [], "z": []}
        for i, c in enumerate(cells):
            m = AXIS.match(c)
            if re.sub(r"[\s_]", "", c.lower()) in NAMES:
                candidates["name"].append(i)
            elif m:
                candidates[m.group(1).lower()].append(i)
                if m.group(2):
                    units.add(m.group(2).lower())
        for key, at in candidates.items():
            if len(at) > 1:
                problems.append(Problem(f"{len(at)} columns could be {key} ({', '.join(cells[i] for i in at)}): say "
                                        "which with --columns", file=path, row=1, row_label="line"))
            elif at:
                found[key] = at[0]
        missing = [k for k, at in candidates.items() if not at]
        if missing:
            problems.append(Problem(f"no column for {', '.join(missing)} in the header ({', '.join(cells)}): name "
                                    "them (name, x, y, z) or give --columns", file=path, row=1, row_label="line"))
    if len(units) > 1:
        problems.append(Problem(f"the coordinates' headers name two units ({', '.join(sorted(units))})", file=path,
                                row=1, row_label="line"))
    if len(found) < 4:
        return None, None
    return [found[k] for k in ("name", "x", "y", "z")], (units.pop() if len(units) == 1 else None)


def _splitter(delimiter: Optional[str]) -> Callable[[str], List[str]]:
    """A line's cells: read as CSV at the delimiter (quoted cells may hold
    it), trimmed; at blanks without one."""
    if delimiter is None:
        return str.split
    return lambda line: [c.strip() for c in next(csv.reader([line], delimiter=delimiter))]


#: A number as point lists write one (no "nan", "inf" or "1_000", which
#: Python's float would take).
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def _number(text: str, decimal: str) -> Optional[float]:
    """A cell's number with `decimal` as its separator, or None."""
    text = text.replace(decimal, ".") if decimal != "." else text
    return float(text) if NUMBER.fullmatch(text) else None


def read(paths: Sequence[Path], unit: Optional[str] = None, columns: Optional[Sequence[str]] = None,
         decimal: str = ".") -> Tuple[Dict[str, Any], List[str]]:
    """The network document of tracker point files, one station each, and
    the warnings; every problem raises one InputError, located."""
    problems: List[Problem] = []
    stations: List[Dict[str, Any]] = []
    points: Dict[str, Dict[str, Any]] = {}
    observations: List[Dict[str, Any]] = []
    if unit is not None and unit not in UNITS:
        raise InputError(f"--unit {unit}: one of {', '.join(UNITS)}")
    for path in map(Path, paths):
        name = str(path)
        try:
            lines = path.read_text(encoding="utf-8-sig").splitlines()
        except UnicodeDecodeError:
            problems.append(Problem("not UTF-8 text", file=name))
            continue
        numbered = [(i, line) for i, line in enumerate(lines, start=1) if line.strip()]
        if not numbered:
            problems.append(Problem("an empty file", file=name))
            continue
        header = numbered[0][1]
        split = _splitter(next((d for d in "\t;," if d in header), None))
        index, header_unit = _headers(split(header), columns, name, problems)
        if index is None:
            continue
        # Columns given by number over a first line of numbers: no header.
        if columns and all(c.isdigit() for c in columns) and all(
                _number(split(header)[i], decimal) is not None for i in index[1:]):
            numbered.insert(0, (0, ""))
        if header_unit and unit and header_unit != unit:
            problems.append(Problem(f"the header says {header_unit}, --unit says {unit}", file=name, row=1,
                                    row_label="line"))
        chosen = header_unit or unit
        if chosen is None:
            problems.append(Problem("no unit: the coordinates' headers name none (x_mm, X (mm)); state it with "
                                    "--unit", file=name, row=1, row_label="line"))
            continue
        station = path.stem
        if any(s["id"] == station for s in stations):
            problems.append(Problem(f"a second file of station {station}: each file is one station, named after "
                                    "the file", file=name))
            continue
        stations.append({"id": station, "instrument": "tracker", "levelled": False})
        seen: Dict[str, int] = {}
        for number, line in numbered[1:]:
            cells = split(line)
            if len(cells) <= max(index):
                problems.append(Problem(f"{len(cells)} cells, the header has {max(index) + 1} or more", file=name,
                                        row=number, row_label="line"))
                continue
            pid = cells[index[0]]
            xyz = []
            for axis, i in zip("xyz", index[1:]):
                value = _number(cells[i], decimal)
                if value is not None:
                    xyz.append(value * UNITS[chosen])
                else:
                    hint = " (a decimal comma? give --decimal ,)" if "," in cells[i] and decimal == "." else ""
                    problems.append(Problem(f"'{cells[i]}' is not a number{hint}", file=name, row=number,
                                            row_label="line", column=axis))
            if not pid:
                problems.append(Problem("no point name", file=name, row=number, row_label="line", column="name"))
            elif pid in seen:
                problems.append(Problem(f"point {pid} again (first at line {seen[pid]})", file=name, row=number,
                                        row_label="line", column="name"))
            seen.setdefault(pid, number)
            if len(xyz) == 3 and pid:
                points.setdefault(pid, {"id": pid, "role": "marker"})
                observations.append({"station": station, "point": pid,
                                     **dict(zip(("x_mm", "y_mm", "z_mm"), xyz))})
    if problems:
        raise InputError(f"{len(problems)} problem(s) in the point files", problems)
    doc = {"instruments": [{"id": "tracker", "kind": "laser_tracker"}], "stations": stations,
           "points": list(points.values()), "observations": observations}
    return doc, []
