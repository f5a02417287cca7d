"""What goes to CAD: the named points, frames and scale bars of any results
object (network, transformation or laser-target pose), read from a results
file (.json or .xlsx) or taken from a run, and the plain point list.

Frames: `rotation` has the frame's axes as its columns, in the scene's
global frame, and `origin` is the frame's origin there (X = R x + origin).
The global frame of a network is its datum frame; of a transformation the
target frame (the source frame is placed by the fit's rotation and
translation; for an affine fit the rotation is the polar factor of S); of a
laser-target document the instrument frame."""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np
import orjson

from .. import _core
from ..errors import InputError, Problem
from ..io.tables import plain

#: Point roles of a network and the assembly groups they go to.
GROUPS = {"marker": "markers", "temporary": "temporary", "scalebar": "scale_bars", "control": "control"}


@dataclass
class Point:
    id: str
    group: str
    xyz: np.ndarray
    #: semi-axes of the confidence ellipsoid, mm, and their directions (rows)
    semi_axes: Optional[np.ndarray] = None
    axes: Optional[np.ndarray] = None
    #: standard deviations sx, sy, sz, mm, where the results give them
    sigma: Optional[np.ndarray] = None


@dataclass
class Frame:
    name: str
    group: str
    origin: np.ndarray
    rotation: np.ndarray


@dataclass
class Bar:
    """An edge from a to b: a scale bar, or a residual vector."""

    id: str
    a: np.ndarray
    b: np.ndarray
    group: str = "scale_bars"


@dataclass
class Scene:
    name: str
    kind: str
    points: List[Point] = field(default_factory=list)
    frames: List[Frame] = field(default_factory=list)
    bars: List[Bar] = field(default_factory=list)
    #: the confidence level of the ellipsoids
    confidence: Optional[float] = None
    #: where the scene comes from, a line a fact (a STEP header's description)
    description: List[str] = field(default_factory=list)


def kind_of(results: Dict[str, Any]) -> Optional[str]:
    if "stations" in results and "points" in results:
        return "network"
    if "matrix" in results:
        return "transform"
    if "readings" in results:
        return "pose"
    return None


#: What of a results object a scene reads (the rest, a network's
#: observations above all, is neither converted nor read).
READS = ("summary", "provenance", "points", "stations", "scale_bars", "applied", "readings", "matrix", "translation",
         "frames", "model", "method", "sigma0", "delta_alpha_deg")


def from_results(results: Dict[str, Any], name: str, source: str = "results") -> Scene:
    """The scene of a results object (the core's tables or plain, as a
    results file has them); `source` names it in messages."""
    results = {k: plain(v) if isinstance(v, _core.Table) else v for k, v in results.items() if k in READS}
    kind = kind_of(results)
    if kind is None:
        raise InputError(f"{source}: not a metronet results file (no stations and points, matrix, or readings)")
    scene = {"network": _network, "transform": _transform, "pose": _pose}[kind](results, name, source)
    scene.description = describe(results, kind)
    return scene


def describe(results: Dict[str, Any], kind: str) -> List[str]:
    """What a CAD file says of its results: which metronet wrote them, from
    which input and when, and the figures that qualify them (a network's
    datum, sigma0 and confidence; a fit's model, method and sigma0; a
    pose's delta_alpha)."""
    out = []
    p = results.get("provenance") or {}
    if p:
        out.append(f"{kind} results of {p.get('input')} by metronet {p.get('metronet')}, {p.get('written_utc')}")
    s = results.get("summary") or {}
    figures = {"network": [("datum", s.get("datum")), ("sigma0", s.get("sigma0")), ("confidence", s.get("confidence"))],
               "transform": [("model", results.get("model")), ("method", results.get("method")),
                             ("sigma0", results.get("sigma0"))],
               "pose": [("delta_alpha_deg", results.get("delta_alpha_deg"))]}[kind]
    out += [f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {v}" for k, v in figures if v is not None]
    if kind == "transform" and results.get("matrix") and results.get("translation"):
        names = {"source": "source", "target": "target", **(results.get("frames") or {})}
        m, t = results["matrix"], results["translation"]
        rows = "; ".join(" ".join(repr(float(v)) for v in (*m[3 * r:3 * r + 3], t[r])) for r in range(3))
        out.append(f"x_{names['target']} = M x_{names['source']}, M (4x4, mm, row by row): {rows}; 0 0 0 1")
    return out


def _vector(row: Dict[str, Any], keys, where: str, problems: List[Problem], n: Optional[int] = None):
    """Finite numbers from `row` (a list under one key, or several keys)."""
    values = row.get(keys) if isinstance(keys, str) else [row.get(k) for k in keys]
    ok = isinstance(values, (list, tuple)) and (n is None or len(values) == n) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values)
    if not ok:
        names = keys if isinstance(keys, str) else ", ".join(keys)
        problems.append(Problem(f"{where}: {names}: expected {n or len(keys)} finite numbers, got {values!r}"))
        return None
    return np.array(values, dtype=float)


#: A point's standard deviations in results.
SIGMAS = ("sx_mm", "sy_mm", "sz_mm")


def _finite(rows: List[Dict[str, Any]], keys, n: int) -> Optional[np.ndarray]:
    """The `rows`' numbers under `keys` (several keys, or one holding a list
    of `n`) as an array (rows, n), if every row has `n` finite numbers
    there; else None. What `_vector` reads, in bulk: a network's results
    hold ten thousand points and more."""
    if isinstance(keys, str):
        lists = [r.get(keys) for r in rows]
        if set(map(type, lists)) - {list} or set(map(len, lists)) - {n}:
            return None
        values = list(itertools.chain.from_iterable(lists))
    else:
        values = [r.get(k) for r in rows for k in keys]
    if set(map(type, values)) - {int, float}:  # (bool is neither)
        return None
    out = np.array(values, dtype=float).reshape(len(rows), n)
    return out if np.isfinite(out).all() else None


def _points_at_once(rows: List[Dict[str, Any]]) -> Optional[List[Point]]:
    """A network's points read in bulk, if every one is as `_network` reads
    them one by one would accept, with the same optional parts (ellipsoid,
    sigmas) present in all or none; else None."""
    xyz = _finite(rows, ("x_mm", "y_mm", "z_mm"), 3)
    has_ellipsoid = {r.get("ellipsoid_mm") is not None and r.get("ellipsoid_axes") is not None for r in rows}
    has_sigma = {any(r.get(k) is not None for k in SIGMAS) for r in rows}
    if xyz is None or len(has_ellipsoid) > 1 or len(has_sigma) > 1:
        return None
    none = [None] * len(rows)
    semi, axes, sigma = none, none, none
    if True in has_ellipsoid:
        semi, axes = _finite(rows, "ellipsoid_mm", 3), _finite(rows, "ellipsoid_axes", 9)
        if semi is None or axes is None:
            return None
        axes = axes.reshape(-1, 3, 3)
    if True in has_sigma:
        sigma = _finite(rows, SIGMAS, 3)
        if sigma is None:
            return None
    return [Point(str(r["id"]), GROUPS.get(r.get("role"), "points"), x, a, b, c)
            for r, x, a, b, c in zip(rows, xyz, semi, axes, sigma)]


def _sigma(row: Dict[str, Any], where: str, problems: List[Problem]) -> Optional[np.ndarray]:
    """A point's sx_mm, sy_mm, sz_mm, or None where the results give none."""
    return _vector(row, SIGMAS, where, problems) if any(row.get(k) is not None for k in SIGMAS) else None


def _frame(name: str, group: str, origin, rotation) -> Frame:
    return Frame(name, group, np.asarray(origin, float), np.asarray(rotation, float).reshape(3, 3))


def _placed(row: Dict[str, Any], group: str, where: str, problems: List[Problem]) -> Optional[Frame]:
    """The frame of a row placed by its x_mm, y_mm, z_mm and rotation, or
    None (its problems noted)."""
    t = _vector(row, ("x_mm", "y_mm", "z_mm"), where, problems)
    r = _vector(row, "rotation", where, problems, 9)
    return None if t is None or r is None else _frame(str(row["id"]), group, t, r)


def _check(problems: List[Problem], source: str) -> None:
    if problems:
        raise InputError(f"{source}: {len(problems)} problem(s) in the results", problems)


def _network(res: Dict[str, Any], name: str, source: str) -> Scene:
    if (res.get("summary") or {}).get("dimension") == "2d":
        raise InputError(f"{source}: a plan network's results (dimension 2d) have no heights to place points, "
                         "frames or ellipsoids in CAD; its coordinates are in the results' points table")
    problems: List[Problem] = []
    scene = Scene(name, "network", confidence=(res.get("summary") or {}).get("confidence"))
    scene.frames.append(_frame("global", "frames", np.zeros(3), np.eye(3)))
    coords: Dict[str, np.ndarray] = {}
    scene.points = _points_at_once(res["points"]) or []
    coords.update((p.id, p.xyz) for p in scene.points)
    for i, p in enumerate(res["points"] if not scene.points else (), start=1):
        where = f"points record {i} ({p.get('id')})"
        xyz = _vector(p, ("x_mm", "y_mm", "z_mm"), where, problems)
        if xyz is None:
            continue
        semi = axes = None
        if p.get("ellipsoid_mm") is not None and p.get("ellipsoid_axes") is not None:
            semi = _vector(p, "ellipsoid_mm", where, problems, 3)
            axes = _vector(p, "ellipsoid_axes", where, problems, 9)
            axes = None if axes is None else axes.reshape(3, 3)
        coords[str(p["id"])] = xyz
        scene.points.append(Point(str(p["id"]), GROUPS.get(p.get("role"), "points"), xyz, semi, axes,
                                  _sigma(p, where, problems)))
    for i, s in enumerate(res["stations"], start=1):
        frame = _placed(s, "stations", f"stations record {i} ({s.get('id')})", problems)
        if frame is not None:
            scene.frames.append(frame)
    for i, b in enumerate(res.get("scale_bars") or [], start=1):
        ends = [coords.get(str(b.get(k))) for k in ("point_a", "point_b")]
        if any(e is None for e in ends):
            problems.append(Problem(f"scale_bars record {i} ({b.get('id')}): point_a, point_b: "
                                    f"{b.get('point_a')!r}, {b.get('point_b')!r} are not both points of the results"))
            continue
        scene.bars.append(Bar(str(b["id"]), *ends))
    _check(problems, source)
    return scene


def _transform(res: Dict[str, Any], name: str, source: str) -> Scene:
    problems: List[Problem] = []
    s = _vector(res, "matrix", "matrix", problems, 9)
    t = _vector(res, "translation", "translation", problems, 3)
    _check(problems, source)
    rotation = _core.nearest_rotation(s.reshape(3, 3))
    scene = Scene(name, "transform")
    names = {"source": "source", "target": "target", **(res.get("frames") or {})}
    scene.frames += [_frame(str(names["target"]), "frames", np.zeros(3), np.eye(3)),
                     _frame(str(names["source"]), "frames", t, rotation)]
    # The common points as measured in the target frame, the source's carried
    # there by the fit, and the residual vector between them (source -> target).
    for i, p in enumerate(res.get("points") or [], start=1):
        where = f"points record {i} ({p.get('id')})"
        if p.get("target_mm") is None or p.get("source_in_target_mm") is None:
            continue  # results written before they carried the points
        measured = _vector(p, "target_mm", where, problems, 3)
        carried = _vector(p, "source_in_target_mm", where, problems, 3)
        if measured is None or carried is None:
            continue
        scene.points += [Point(str(p["id"]), "target_points", measured), Point(str(p["id"]), "source_points", carried)]
        scene.bars.append(Bar(str(p["id"]), carried, measured, "residuals"))
    for i, a in enumerate(res.get("applied") or [], start=1):
        where = f"applied record {i} ({a.get('id')})"
        xyz = _vector(a, ("x_mm", "y_mm", "z_mm"), where, problems)
        if xyz is not None:
            scene.points.append(Point(str(a["id"]), "applied", xyz, sigma=_sigma(a, where, problems)))
    _check(problems, source)
    return scene


def _pose(res: Dict[str, Any], name: str, source: str) -> Scene:
    """The poses that carry the target's position, as frames; a pose
    without a position cannot be placed and is left out."""
    problems: List[Problem] = []
    scene = Scene(name, "pose")
    scene.frames.append(_frame("instrument", "frames", np.zeros(3), np.eye(3)))
    for i, r in enumerate(res["readings"], start=1):
        if any(r.get(f"{a}_mm") is None for a in "xyz"):
            continue
        frame = _placed(r, "poses", f"readings record {i} ({r.get('id')})", problems)
        if frame is not None:
            scene.frames.append(frame)
    _check(problems, source)
    if len(scene.frames) == 1:
        raise InputError(f"{source}: no reading gives the target's position (target_x_mm, target_y_mm, "
                         "target_z_mm); a pose cannot be placed in CAD without it")
    return scene


# Reading results files -------------------------------------------------------

#: Results sheets whose rows become the results object's lists, by kind.
_SHEETS = {"network": {"points": "points", "stations": "stations", "scalebars": "scale_bars"},
           "transform": {"applied": "applied"},
           "pose": {"poses": "readings"}}
_LISTS = ("rotation", "ellipsoid_mm", "ellipsoid_axes")


def read(path: Path) -> Dict[str, Any]:
    """The results object of a results file: JSON as written, or the parts
    of a results workbook that CAD needs."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    if path.suffix.lower() == ".json":
        # orjson: a network's results hold every observation (37 MB for 10 000 markers: 0.3 s, not 1.5 s).
        try:
            data = orjson.loads(path.read_bytes())
        except orjson.JSONDecodeError as e:
            raise InputError(f"{path}: not a JSON results file ({e})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a JSON object")
        return data
    if path.suffix.lower() == ".xlsx":
        return _read_workbook(path)
    raise InputError(f"{path}: unknown file kind '{path.suffix}'; expected a results .json or .xlsx")


def _read_workbook(path: Path) -> Dict[str, Any]:
    from ..io.excel import read as read_workbook

    tables = read_workbook(path).tables
    kind = "network" if "stations" in tables else "transform" if "matrix" in tables else (
        "pose" if "poses" in tables else None)
    if kind is None:
        raise InputError(f"{path}: not a metronet results workbook (no sheet Stations, Matrix or Poses)")
    out: Dict[str, Any] = {key: _records(tables[sheet]) if sheet in tables else []
                           for sheet, key in _SHEETS[kind].items()}
    if "summary" in tables:
        out["summary"] = {str(r["key"]): r.get("value") for r in tables["summary"].dicts() if r.get("key")}
    if kind == "transform":
        rows = tables["matrix"].dicts()[:3]
        try:
            out["matrix"] = [float(r[f"s_{j}"]) for r in rows for j in (1, 2, 3)]
            out["translation"] = [float(r["t_mm"]) for r in rows]
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{path}: sheet 'Matrix': rows 2-4 must hold S_1, S_2, S_3 and T_mm") from None
    return out


def _records(table) -> List[Dict[str, Any]]:
    """A sheet's rows as objects, the numbered columns of a list field
    (rotation_1 .. rotation_9) gathered into its list."""
    numbered: Dict[str, List[tuple]] = {}
    for h in table.header:
        m = re.fullmatch(r"(.+)_(\d+)", h)
        if m and m.group(1) in _LISTS:
            numbered.setdefault(m.group(1), []).append((int(m.group(2)), h))
    out = []
    for rec in table.dicts():
        for base, cols in numbered.items():
            rec[base] = [rec.pop(h, None) for _, h in sorted(cols)]
        out.append(rec)
    return out
