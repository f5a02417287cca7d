"""The light STEP's confidence ellipsoids (and spheres, an ellipsoid of
equal axes): one part holding every ellipsoid as a solid of its own, named
by its point (`<id>_ell95_x100`, `<id>_SMR_D38.1`),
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

from .. import _core
from .step_properties import Entities, quoted
from .step_text import body_of


@dataclass
class Ellipsoid:
    #: the solid's name, as a STEP string
    name: str
    centre: np.ndarray
    #: columns: the semi-axes' directions times their lengths (A diag(a, b, c))
    axes: np.ndarray


def template_solid(entities: Entities, representation_key: str) -> int:
    """The number of the solid Open CASCADE wrote in the part keyed
    `representation_key`."""
    from OCP.StepShape import StepShape_ManifoldSolidBrep

    for key, _, rep in entities.parts:
        if key != representation_key:
            continue
        solids = [rep.ItemsValue(k) for k in range(1, rep.NbItems() + 1)
                  if isinstance(rep.ItemsValue(k), StepShape_ManifoldSolidBrep)]
        if len(solids) == 1:
            return entities.number(solids[0])
    raise ValueError(f"no single solid in the part {representation_key}")


_REF = re.compile(r"#(\d+)")
_POINT = re.compile(r"^CARTESIAN_POINT\('([^']*)',\(([^()]*)\)\)$")


def replicate(step: bytes, spans, solid: int, ellipsoids: List[Ellipsoid], first: int,
              edits: Dict[int, str]) -> Tuple[List[str], int]:
    """Add to `edits` (step_text's, of the writer's text, where earlier
    copies' edits may be) those that drop the template `solid` and turn its
    referrers (the part's representation; its styled item, and the
    presentation that lists it) to the copies; return the copies' lines (a
    block of entities each), numbered from `first`, and the next free
    number."""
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

    def current(n: int) -> str:
        return edits[n] if n in edits else body_of(step, spans[n])

    dropped = {n for n, body in edits.items() if not body}
    edits.update({n: "" for n in template})
    dropped.update(template)
    for n in _referrers(step, spans, solid, exclude=dropped):
        body = current(n)
        if body.startswith("STYLED_ITEM("):  # a styled item per copy, in the template's style
            styled = [new(f"{body[:body.rindex(',')]},#{s})") for s in solids]
            edits[n] = ""
            dropped.add(n)
            for m in _referrers(step, spans, n, exclude=dropped):
                edits[m] = _listed(current(m), n, styled)
        else:
            edits[n] = _listed(body, solid, solids)
    return lines, number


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
    """The template's entities compiled into one block of text for a copy
    (metronet-io's step::Block): literal pieces between slots, each an
    entity number (the copy's first number plus an offset), a coordinate of
    one of its 3-D points, or the solid's name; written for every copy at
    once in Rust (coordinates to the last bit, step_properties.real), where
    Python takes a microsecond a coordinate."""

    def __init__(self, template: List[int], bodies: Dict[int, str], solid: int):
        self.place = {n: k for k, n in enumerate(template)}
        self.points: List[List[float]] = []
        self.pieces: List[str] = [""]
        #: the slots: ("number", offset), ("real", column of the copy's coordinates) or ("name", 0)
        self.slots: List[Tuple[str, int]] = []
        for n in template:
            body = bodies[n]
            point = _POINT.match(body)
            if self.slots:
                self._text("\n")
            self._text("#")
            self._slot("number", self.place[n])
            if point and len(point.group(2).split(",")) == 3:
                self.points.append([float(v) for v in point.group(2).split(",")])
                self._text(f"=CARTESIAN_POINT('{point.group(1)}',(")
                for axis in range(3):
                    self._text("," if axis else "")
                    self._slot("real", 3 * (len(self.points) - 1) + axis)
                self._text("));")
                continue
            if body.startswith(("DIRECTION(", "VECTOR(", "AXIS2_PLACEMENT")):
                raise ValueError(f"an ellipsoid's template holds {body[:40]}, which an affine map does not carry")
            self._text("=")
            if n == solid:
                self._text("MANIFOLD_SOLID_BREP('")
                self._slot("name", 0)
                body = "'" + body[body.index(","):]
            at = 0
            for m in _REF.finditer(body):
                self._text(body[at:m.start()] + "#")
                self._slot("number", self.place[int(m.group(1))])
                at = m.end()
            self._text(body[at:] + ";")

    def _text(self, text: str) -> None:
        self.pieces[-1] += text

    def _slot(self, kind: str, value: int) -> None:
        self.slots.append((kind, value))
        self.pieces.append("")

    def lines(self, ellipsoids: List[Ellipsoid], first: int) -> List[str]:
        """The copies' text, a block of lines per ellipsoid, numbered from
        `first`."""
        points = np.array(self.points)
        centres, axes = np.array([e.centre for e in ellipsoids]), np.array([e.axes for e in ellipsoids])
        xyz = centres[:, None, :] + np.einsum("nij,pj->npi", axes, points)  # (ellipsoid, point, axis)
        text = _core.step_copies(self.pieces, self.slots, first, len(self.place),
                                 np.ascontiguousarray(xyz.reshape(len(ellipsoids), -1)),
                                 [quoted(e.name) for e in ellipsoids])
        return [text.rstrip("\n")] if text else []
