"""The light STEP's confidence ellipsoids: one part holding every
ellipsoid as a solid of its own, named by its point (`<id>_ell95_x100`),
written as ISO 10303-21 text from the one solid Open CASCADE has written
for the part (the unit sphere as a rational B-spline surface, a face
bounded by a vertex loop): for each ellipsoid a copy of that solid's
entities, every 3-D point carried by the ellipsoid's affine map
X = c + A diag(a, b, c) x (B-splines are exact under affine maps: the
surface is the ellipsoid, not an approximation of it). Open CASCADE takes
milliseconds per ellipsoid (its B-spline conversion and its writer);
copying text takes microseconds.

The template is dropped; the part's representation lists the copies, and
each copy is styled as the template was (one colour with transparency)."""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np

from .step_properties import part_shapes, real
from .step_text import body_of, edited, spans_of


@dataclass
class Ellipsoid:
    #: the solid's name, as a STEP string
    name: str
    centre: np.ndarray
    #: columns: the semi-axes' directions times their lengths (A diag(a, b, c))
    axes: np.ndarray


def template_solid(entities: list, representation_key: str) -> int:
    """The number of the solid Open CASCADE wrote in the part keyed
    `representation_key` (the model's entities, in order, their wrappers
    kept alive: an entity's number is its place, step_properties)."""
    from OCP.StepShape import StepShape_ManifoldSolidBrep

    number = {id(e): i for i, e in enumerate(entities, start=1)}
    for key, _, rep in part_shapes(entities):
        if key != representation_key:
            continue
        solids = [rep.ItemsValue(k) for k in range(1, rep.NbItems() + 1)
                  if isinstance(rep.ItemsValue(k), StepShape_ManifoldSolidBrep)]
        if len(solids) == 1:
            return number[id(solids[0])]
    raise ValueError(f"no single solid in the part {representation_key}")


_REF = re.compile(r"#(\d+)")
_POINT = re.compile(r"^CARTESIAN_POINT\('([^']*)',\(([^()]*)\)\)$")


def replicate(step: bytes, solid: int, ellipsoids: List[Ellipsoid], first: int) -> Tuple[bytes, List[str]]:
    """The STEP text with the template `solid` dropped and its referrers
    (the part's representation; its styled item, and the presentation that
    lists it) turned to the copies; and the copies' lines, numbered from
    `first`."""
    spans = spans_of(step)
    template = sorted(_reachable(step, spans, solid))
    bodies = {n: body_of(step, spans[n]) for n in template}
    copies = _Copies(template, bodies, solid)
    lines = copies.lines(ellipsoids, first)
    solids = [first + copies.place[solid] + k * len(template) for k in range(len(ellipsoids))]
    number = first + len(template) * len(ellipsoids)

    def new(body: str) -> int:
        nonlocal number
        lines.append(f"#{number}={body};")
        number += 1
        return number - 1

    edits: Dict[int, str] = {n: "" for n in template}
    for n in _referrers(step, spans, solid, exclude=edits):
        body = body_of(step, spans[n])
        if body.startswith("STYLED_ITEM("):  # a styled item per copy, in the template's style
            styled = [new(f"{body[:body.rindex(',')]},#{s})") for s in solids]
            edits[n] = ""
            for m in _referrers(step, spans, n, exclude=edits):
                edits[m] = _listed(body_of(step, spans[m]), n, styled)
        else:
            edits[n] = _listed(body, solid, solids)
    return edited(step, spans, edits), lines


def _referrers(step: bytes, spans, n: int, exclude) -> List[int]:
    """The entities whose text refers to #n (but those in `exclude`)."""
    starts = sorted((a, m) for m, (a, _) in spans.items())
    at = [a for a, _ in starts]
    found = {starts[bisect.bisect_right(at, r.start()) - 1][1] for r in re.finditer(rb"#%d(?!\d)" % n, step)}
    return sorted(m for m in found if m != n and m not in exclude)


def _listed(body: str, ref: int, refs: List[int]) -> str:
    return re.sub(rf"#{ref}(?!\d)", ",".join(f"#{r}" for r in refs), body)


def _reachable(step: bytes, spans, start: int) -> set:
    seen, todo = set(), [start]
    while todo:
        n = todo.pop()
        if n not in seen:
            seen.add(n)
            todo += [int(r) for r in _REF.findall(body_of(step, spans[n]))]
    return seen


class _Copies:
    """The template's entities compiled into one format string for a copy,
    its slots (in order) an entity number (the copy's first number plus an
    offset), a coordinate of one of its 3-D points, or the solid's name."""

    def __init__(self, template: List[int], bodies: Dict[int, str], solid: int):
        self.place = {n: k for k, n in enumerate(template)}
        self.points: List[List[float]] = []
        #: the slots: ("ref", offset), ("xyz", point, axis) or ("name",)
        self.slots: List[tuple] = []
        lines = []
        for n in template:
            body = bodies[n]
            point = _POINT.match(body)
            self.slots.append(("ref", self.place[n]))
            if point and len(point.group(2).split(",")) == 3:
                self.points.append([float(v) for v in point.group(2).split(",")])
                self.slots += [("xyz", len(self.points) - 1, a) for a in range(3)]
                lines.append(f"#%s=CARTESIAN_POINT('{_escaped(point.group(1))}',(%s,%s,%s));")
                continue
            if body.startswith(("DIRECTION(", "VECTOR(", "AXIS2_PLACEMENT")):
                raise ValueError(f"an ellipsoid's template holds {body[:40]}, which an affine map does not carry")
            if n == solid:
                self.slots.append(("name",))
                body = "MANIFOLD_SOLID_BREP('%s'" + body[body.index(","):]
            else:
                body = _escaped(body)
            for m in _REF.finditer(body):
                self.slots.append(("ref", self.place[int(m.group(1))]))
            lines.append("#%s=" + _REF.sub("#%s", body) + ";")
        self.format = "\n".join(lines)

    def lines(self, ellipsoids: List[Ellipsoid], first: int) -> List[str]:
        """The copies' text, a block of lines per ellipsoid, numbered from
        `first`."""
        n, size = len(ellipsoids), len(self.place)
        points = np.array(self.points)
        xyz = np.stack([e.centre + points @ e.axes.T for e in ellipsoids])  # (n, points, 3)
        coordinates = np.array([real(v) for v in xyz.ravel().tolist()], dtype=object).reshape(n, -1, 3)
        kinds = [s[0] for s in self.slots]
        values = np.empty((n, len(self.slots)), dtype=object)
        refs = [k for k, s in enumerate(self.slots) if s[0] == "ref"]
        offsets = np.array([self.slots[k][1] for k in refs])
        numbers = first + size * np.arange(n)[:, None] + offsets[None, :]
        values[:, refs] = np.array(list(map(str, numbers.ravel().tolist())), dtype=object).reshape(n, -1)
        for k in (k for k, kind in enumerate(kinds) if kind == "xyz"):
            values[:, k] = coordinates[:, self.slots[k][1], self.slots[k][2]]
        for k in (k for k, kind in enumerate(kinds) if kind == "name"):
            values[:, k] = [e.name.replace("'", "''") for e in ellipsoids]
        return [self.format % tuple(row) for row in values.tolist()]


def _escaped(text: str) -> str:
    """Text put into a format string, its '%' doubled."""
    return text.replace("%", "%%")
