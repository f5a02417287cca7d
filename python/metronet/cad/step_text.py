"""ISO 10303-21 text as Open CASCADE's writer leaves it, edited in place:
where each entity's text runs, its body, and the text with bodies replaced
and entities added (the light STEP's ellipsoids and points, written as
text: microseconds an entity, where Open CASCADE takes milliseconds a
shape). Each edit is made against the writer's text: its entities' spans
are found once, and the edits and the added entities of all are applied
in one pass."""

from __future__ import annotations

import re
from typing import Dict, List, Sequence, Tuple

from .step_properties import insert, quoted, real

_ENTITY = re.compile(rb"^#(\d+)\s*=", re.M)


def spans_of(step: bytes) -> Dict[int, Tuple[int, int]]:
    """Each entity's number: where its text runs (to its closing ';')."""
    starts = [(int(m.group(1)), m.start()) for m in _ENTITY.finditer(step)]
    end = step.rindex(b"ENDSEC;")
    out = {}
    for k, (n, a) in enumerate(starts):
        b = starts[k + 1][1] if k + 1 < len(starts) else end
        out[n] = (a, step.rindex(b";", a, b) + 1)
    return out


def body_of(step: bytes, span: Tuple[int, int]) -> str:
    """An entity's text after its '=', whitespace collapsed (the writer
    breaks lines between tokens), without its ';'."""
    a, b = span
    body = step[a:b - 1].decode("ascii")
    return " ".join(body[body.index("=") + 1:].split())


def edited(step: bytes, spans, edits: Dict[int, str], lines: Sequence[str] = ()) -> bytes:
    """The text with each edited entity's body replaced ('': dropped), and
    `lines` at the end of its DATA section."""
    parts, at = [], 0
    for n in sorted(edits, key=lambda n: spans[n][0]):
        a, b = spans[n]
        parts.append(step[at:a])
        if edits[n]:
            parts.append(f"#{n}={edits[n]};".encode("ascii"))
        at = b
    parts.append(step[at:])
    return insert(b"".join(parts), list(lines))


def point_sets(step: bytes, spans, sets: Sequence[Tuple[int, List[str], Sequence[Sequence[float]]]],
               first: int) -> Tuple[Dict[int, str], List[str], int]:
    """The edits and lines that make every `(curve set, names,
    coordinates)`'s GEOMETRIC_CURVE_SET (Open CASCADE wrote it with one
    vertex) hold a named CARTESIAN_POINT for each name (names as STEP
    strings): the first is the one it holds, the others new lines numbered
    from `first`; and the next free number."""
    lines: List[str] = []
    edits: Dict[int, str] = {}
    for number, names, xyz in sets:
        body = body_of(step, spans[number])
        (own,) = re.findall(r"#(\d+)", body)
        refs = [int(own)] + list(range(first + len(lines), first + len(lines) + len(names) - 1))
        for n, name, (x, y, z) in zip(refs, names, xyz):
            point = f"CARTESIAN_POINT('{quoted(name)}',({real(x)},{real(y)},{real(z)}))"
            if n == refs[0]:
                edits[n] = point
            else:
                lines.append(f"#{n}={point};")
        edits[number] = f"{body[:body.index('(#')]}({','.join(f'#{n}' for n in refs)}))"
    return edits, lines, first + len(lines)
