"""Leica GSI files (GSI-8 and GSI-16) as network documents
(docs/datamodel.md, "Instrument files").

A GSI file is a list of records, one per line; a record is a list of words,
each `WI` (2 digits, the word index) + 4 characters of information (the last
the unit) + a sign + 8 data characters (GSI-8) or 16 (GSI-16, whose records
start with `*`), blank-separated. Numbers are whole numbers in the unit's last
digit. The words read here:

- 11 point id (its data, leading zeros dropped: GSI pads ids with them);
- 21 hz and 22 v, unit 2 gon, 3 decimal degrees, 4 d-m-s (DDD.MMSSS: seconds
  to 0.1"), 5 mil (6400 a turn); 5 decimal places (mil: 4);
- 31 slope distance, 32 horizontal distance, 87 target height, 88 instrument
  height, 84 / 85 / 86 station easting, northing, height; unit 0 mm, 6 0.1
  mm, 8 0.01 mm, 1 0.001 international ft (0.3048 mm), 7 0.0001 ft; a
  measurement's target height is the one last stated, in file order (on it,
  on a set-up, or in a record of its own; before any, none), and an
  instrument height on a measurement must be its set-up's;
- 33 height difference, 81-83 target coordinates: what the instrument
  computes from the words above, passed over where those are given;
- 12, 13, 17, 18, 19 (serial number, instrument type, date, time), 41-49
  (codes and information), 51, 58, 59 (ppm and prism constant, already
  applied to the distances), 71-79 (remarks): information, passed over.

Any other word is refused with its line. A record with words 84-86 or 88
and no measurement starts a set-up: a station over its point (a re-occupied
point gets a new station, `<id>-2`, ...), levelled, its instrument height
from 88, its point's
approximate coordinates from 84-86 (x east, y north, z up); every measurement
record after it (words 21, 22, 31, 32) is an observation of that station, in
file order (repeats are not averaged). hz is the circle reading as recorded,
clockwise: the one instrument, `GSI`, has `hz_direction = cw`, and its
uncertainties and centring are left for the user to state. A zero slope
distance is no distance.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from ..errors import InputError, Problem

#: A whole word, by data width (8: GSI-8, 16: GSI-16): index, information
#: (digits and dots; the last its unit), sign, data; from blank to blank.
WORD = {w: re.compile(rf"(?:^|(?<=\s))(\d\d)([0-9.]{{4}})([+-])(\S{{{w}}})(?=\s|$)") for w in (8, 16)}

#: Words whose data are information, passed over.
INFORMATION = {12, 13, 17, 18, 19, 51, 58, 59} | set(range(41, 50)) | set(range(71, 80))
#: Words the instrument derives from the others: passed over where those are given.
DERIVED = {33, 81, 82, 83}
STATION = {84, 85, 86, 88}
MEASUREMENT = {21, 22, 31, 32}
READ = {11, 87} | STATION | MEASUREMENT
KNOWN = READ | DERIVED | INFORMATION

#: A length word's unit digit: mm per unit of its last digit as (numerator,
#: denominator), so that a value is rounded once (feet: international, 0.3048 m).
LENGTH_MM = {"0": (1, 1), "6": (1, 10), "8": (1, 100), "1": (3048, 10000), "7": (3048, 100000)}
#: An angle word's unit digit: the document's column suffix, and the units
#: of its last digit as (numerator, denominator) in that column's unit.
ANGLE = {"2": ("gon", (1, 10**5)), "3": ("deg", (1, 10**5)), "4": ("dms", None), "5": ("deg", (360, 6400 * 10**4))}


def word(wi: int, info: str, value: Any, width: int = 16) -> str:
    """One GSI word and the blank after it: the index, 4 information
    characters, the sign and the data (a whole number in the unit of its
    last digit, or text such as a point id), zero-padded to `width` (8:
    GSI-8, 16: GSI-16). What `read` reads, for writing test files."""
    sign = "-" if not isinstance(value, str) and value < 0 else "+"
    data = value if isinstance(value, str) else str(abs(value))
    if len(info) != 4 or len(data) > width:
        raise ValueError(f"word {wi}: information '{info}' or data '{data}' does not fit")
    return f"{wi:02d}{info}{sign}{data.rjust(width, '0')} "


class _Line:
    """One record's words, with the problems found in them."""

    def __init__(self, path: str, number: int, text: str, problems: List[Problem]):
        self.path, self.number, self.problems = path, number, problems
        gsi16 = text.startswith("*")
        body = text[1:] if gsi16 else text
        width = 16 if gsi16 else 8
        found = WORD[width].findall(body)
        self.words: Dict[int, Tuple[str, str, str]] = {int(wi): (info, sign, data) for wi, info, sign, data in found}
        tokens = body.split()
        if len(found) != len(tokens):
            for token in tokens:
                if not WORD[width].fullmatch(token):
                    self.problem(f"'{token}' is not a GSI-{width} word (index, 4 information characters, sign, "
                                 f"{width} data characters)")
        if len(self.words) != len(found):
            for wi in sorted(wi for wi, k in Counter(int(w[0]) for w in found).items() if k > 1):
                self.problem(f"word {wi} twice in one record", wi)
        for wi in sorted(self.words.keys() - KNOWN):
            self.problem(f"word {wi} is not one metronet reads (see docs/datamodel.md, Instrument files)", wi)

    def problem(self, message: str, wi: Optional[int] = None) -> None:
        self.problems.append(Problem(message, file=self.path, row=self.number, row_label="line",
                                     column=None if wi is None else f"word {wi}"))

    def text(self, wi: int) -> Optional[str]:
        if wi not in self.words:
            return None
        return self.words[wi][2].lstrip("0") or "0"

    def _number(self, wi: int, units: Dict[str, Any], kind: str) -> Optional[Tuple[int, Any]]:
        """Word `wi`'s whole number and what its unit digit means in
        `units`; None where the record has no such word, or it is refused."""
        if wi not in self.words:
            return None
        info, sign, data = self.words[wi]
        if info[3] not in units:
            self.problem(f"unit digit '{info[3]}' is not {kind} ({', '.join(units)})", wi)
            return None
        if not data.isdigit():
            self.problem(f"'{data}' is not a number", wi)
            return None
        return int(data) * (-1 if sign == "-" else 1), units[info[3]]

    def length_mm(self, wi: int) -> Optional[float]:
        found = self._number(wi, LENGTH_MM, "a length unit")
        if found is None:
            return None
        n, (num, den) = found
        return n * num / den

    def angle(self, wi: int) -> Optional[Tuple[str, Any]]:
        """(column suffix, value): gon or degrees as numbers, d-m-s as text."""
        found = self._number(wi, ANGLE, "an angle unit")
        if found is None:
            return None
        n, (suffix, step) = found
        if step is None:  # DDD.MMSSS
            d, rest = divmod(abs(n), 100000)
            minutes, tenths = divmod(rest, 1000)
            return "dms", f"{'-' if n < 0 else ''}{d}-{minutes:02d}-{tenths / 10:04.1f}"
        return suffix, n * step[0] / step[1]

def read(path: Path) -> Tuple[Dict[str, Any], List[str]]:
    """The network document of a GSI file (instruments, stations, points,
    observations) and the warnings of what was passed over; every problem
    found raises one InputError, each located by line and word."""
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as e:
        line = path.read_bytes()[: e.start].count(b"\n") + 1
        raise InputError(f"{name}: not a GSI file", [Problem("a character that is not ASCII", file=name, row=line,
                                                              row_label="line")]) from None
    problems: List[Problem] = []
    warnings: List[str] = []
    stations: List[Dict[str, Any]] = []
    points: Dict[str, Dict[str, Any]] = {}
    observations: List[Dict[str, Any]] = []
    visits: Dict[str, int] = {}
    set_up_line: Dict[str, int] = {}  # each station's set-up record
    derived = 0
    target: Optional[float] = None  # the target height last stated, in file order
    for number, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        line = _Line(name, number, raw.strip(), problems)
        pid, words = line.text(11), line.words.keys()
        if pid is None:
            if words - INFORMATION:
                line.problem("a record without a point id (word 11)")
            continue
        if words & MEASUREMENT and words & {84, 85, 86}:
            line.problem("a record with both a station's coordinates (words 84-86) and a measurement (21, 22, 31, "
                         "32)")
            continue
        if words & STATION and not words & MEASUREMENT:
            visits[pid] = visits.get(pid, 0) + 1
            station = {"id": pid if visits[pid] == 1 else f"{pid}-{visits[pid]}", "instrument": "GSI",
                       "levelled": True, "point": pid}
            set_up_line[station["id"]] = number
            height = line.length_mm(88)
            if height is not None:
                station["instrument_height_mm"] = height
            stations.append(station)
            if 87 in words:
                target = line.length_mm(87)
            point = points.setdefault(pid, {"id": pid, "role": "marker"})
            xyz = [line.length_mm(wi) for wi in (84, 85, 86)]
            if all(v is not None for v in xyz):
                given = dict(zip(("x_mm", "y_mm", "z_mm"), xyz))
                if "x_mm" in point and any(abs(point[k] - given[k]) > 1e-9 for k in given):
                    line.problem(f"point {pid}'s coordinates differ from those of its earlier set-up", 84)
                point.update(given)
            elif any(v is not None for v in xyz):
                line.problem("a station's coordinates need words 84, 85 and 86", 84)
            continue
        if not words & MEASUREMENT:
            if 87 in words:  # the target's height, stated on its own
                target = line.length_mm(87)
            if 33 in words:
                line.problem("a height difference without the distance and angles it comes from is not read", 33)
            continue
        if not stations:
            line.problem("a measurement before any set-up (a record with words 84-88)")
            continue
        station = stations[-1]
        height = line.length_mm(88)
        if height is not None and height != station.get("instrument_height_mm"):
            line.problem(f"instrument height {height} mm, its set-up's (line {set_up_line[station['id']]}) "
                         f"{station.get('instrument_height_mm')}", 88)
        obs: Dict[str, Any] = {"station": station["id"], "point": pid}
        for wi, c in ((21, "hz"), (22, "v")):
            a = line.angle(wi)
            if a is not None:
                obs[f"{c}_{a[0]}"] = a[1]
        sd, hd = line.length_mm(31), line.length_mm(32)
        if sd:
            obs["sd_mm"] = sd
        elif hd:
            obs["hd_mm"] = hd
        if words & DERIVED or (sd and hd is not None):
            derived += 1
        if 87 in words:
            target = line.length_mm(87)
        if target is not None:
            obs["target_height_mm"] = target
        points.setdefault(pid, {"id": pid, "role": "marker"})
        observations.append(obs)
    if problems:
        raise InputError(f"{name}: {len(problems)} problem(s) in the GSI file", problems)
    if derived:
        warnings.append(f"{name}: {derived} record(s) also carry what the instrument derives (horizontal distance "
                        "beside the slope distance, height difference, target coordinates): passed over")
    instrument = {"id": "GSI", "kind": "total_station", "hz_direction": "cw"}
    doc = {"instruments": [instrument], "stations": stations, "points": list(points.values()),
           "observations": observations}
    return doc, warnings

