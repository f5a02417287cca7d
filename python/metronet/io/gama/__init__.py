"""GNU Gama's gama-local input documents (XML, `.gkf`) as network documents,
and network documents as gama-local input (docs/datamodel.md, "GNU Gama"):
`reader.py` reads them, `writer.py` writes them.

gama-local (https://www.gnu.org/software/gama/manual/, chapter 2) states
coordinates and lengths in metres, angles in gon (or d-m-s text, degrees)
and their standard deviations in mm and cc (0.1 mgon; arc seconds beside a
d-m-s value). Its axes are named by `axes-xy` (`ne`: x north, y east; eight
choices, four of them left-handed) and its angles turn clockwise
(`angles="left-handed"`, the default) or counter-clockwise. metronet's frame
is x east, y north, z up (`AXES` maps one into the other) and its one
instrument, `gama`, reads hz in the sense gama-local's angles turn.

Each `<obs>` set is one station over its `from` point; a later set from the
same point at the same instrument height is a direction set of that station
(`set` 2, 3, ...: an orientation of its own, its readings without
directions the station's), at another height a station of its own
(`<id>-2`). A set's directions
(or azimuths), horizontal and slope distances and zenith angles to one
target are one reading, its `from_dh` the instrument height, `to_dh` the
target height (which moves slope distances and zenith angles only, as in
gama-local). gama-local's stations stand exactly on their points; metronet
ties a station to its mark within a centring, stated here as `CENTRING_MM`
(1 um). A network with no zenith angle, slope distance, height difference,
vector or height in its points' `fix`/`adj` is a plan network (`dimension =
2d`); one of height differences alone, with nothing in plan, a height
network (`1d`). Constrained coordinates (`adj` in capitals) make their points datum
points: gama-local's minimum-norm datum of what the fixed coordinates leave
free.

An `<angle>` (bs, fs) is a row of the angles table at its set's station.

A standpoint whose sets have no directions (distances and zenith angles
alone) is a station no reading orients: its orientation is held.

Refused, located by line: what metronet does not model yet (correlated
observations of a set, covariances between different vectors or between
points not observed in x, y and z), anything gama-local does not define,
and what cannot be read.
"""

from __future__ import annotations

import re

#: gama-local's axes-xy: (x, y) of metronet (east, north) from gama's (x, y),
#: as the rows of a signed permutation.
AXES = {
    "ne": ((0, 1), (1, 0)), "sw": ((0, -1), (-1, 0)), "es": ((1, 0), (0, -1)), "wn": ((-1, 0), (0, 1)),
    "en": ((1, 0), (0, 1)), "nw": ((0, -1), (1, 0)), "se": ((0, 1), (-1, 0)), "ws": ((-1, 0), (0, -1)),
}
#: hz_direction of the instrument, by gama-local's `angles`.
SENSE = {"left-handed": "cw", "right-handed": "ccw"}
#: Arc seconds per cc (1e-4 gon).
ARCSEC_PER_CC = 0.324
#: The centring, mm (U with coverage_k 1), of the stations gama-local puts
#: exactly on their points: a micrometre, below any forced centring.
CENTRING_MM = 0.001
#: An angle as d-m-s text (degrees), gama-local's form.
DMS = re.compile(r"^[+-]?\d+-\d+-\d+(\.\d*)?$")
INSTRUMENT = "gama"



from .reader import read  # noqa: E402
from .writer import write  # noqa: E402

__all__ = ["read", "write"]
