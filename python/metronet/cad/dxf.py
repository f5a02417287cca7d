"""DXF of a scene through ezdxf (the `cad` extra); millimetres, R2013.

Everything is written in world coordinates, as plain entities that every
reader places alike (FreeCAD's misplaced blocks inserted through a tilted
object coordinate system by up to 2 m, and imports no attributes): every
point a POINT at its coordinates and a TEXT of its name there, on the layer
of its group (markers, temporary, scale_bars, control, applied); every frame
three LINEs of `axis_mm` from its origin along its x, y and z axes (red,
green, blue), a TEXT `X`, `Y`, `Z` at each end and one of its name at the
origin, on the layer of its group (frames, stations, poses). Scale bars are
LINEs on the layer scale_bars. ezdxf writes every coordinate with the digits
that give its double back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import require_extra
from .scene import Scene

#: AutoCAD colour indices of the groups' layers
COLOURS = {"markers": 5, "temporary": 30, "scale_bars": 3, "control": 1, "applied": 5, "frames": 7, "stations": 8,
           "poses": 6, "target_points": 5, "source_points": 8, "residuals": 1}
#: A frame's axes: their label and colour (red, green, blue).
AXES = (("X", 1), ("Y", 3), ("Z", 5))
#: Text heights: a point's name, mm; a frame's labels, of its axis length.
POINT_TEXT_MM = 5.0
FRAME_TEXT = 0.1


def write_dxf(scene: Scene, path: Path, *, axis_mm: float = 100.0) -> None:
    ezdxf = require_extra("ezdxf", "DXF export")

    doc = ezdxf.new("R2013", setup=False)
    doc.units = ezdxf.units.MM
    for name, colour in COLOURS.items():
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()

    def text(label: str, at, layer: str, height: float, **attribs) -> None:
        msp.add_text(label, height=height, dxfattribs={"layer": layer, "insert": tuple(at), **attribs})

    for p in scene.points:
        msp.add_point(tuple(p.xyz), dxfattribs={"layer": p.group})
        text(p.id, p.xyz, p.group, POINT_TEXT_MM)
    for f in scene.frames:
        origin = np.asarray(f.origin, float)
        for k, (label, colour) in enumerate(AXES):
            end = origin + axis_mm * np.asarray(f.rotation, float)[:, k]
            msp.add_line(tuple(origin), tuple(end), dxfattribs={"layer": f.group, "color": colour})
            text(label, end, f.group, FRAME_TEXT * axis_mm, color=colour)
        text(f.name, origin, f.group, FRAME_TEXT * axis_mm)
    for b in scene.bars:
        msp.add_line(tuple(b.a), tuple(b.b), dxfattribs={"layer": b.group})
    doc.saveas(path)
