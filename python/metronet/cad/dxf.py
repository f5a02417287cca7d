"""DXF of a scene through ezdxf (the `cad` extra); millimetres, R2013.

Every point is an INSERT of the block METRONET_POINT (a POINT at the block's
origin) at the point's coordinates, with the attribute ID holding its name,
on the layer of its group (markers, temporary, scale_bars, control,
applied). Every frame is an INSERT of the block METRONET_FRAME (three LINEs
of unit length along x, y, z) placed by the frame's origin and axes and
scaled to `axis_mm`, with the attribute ID, on the layer of its group
(frames, stations, poses). Scale bars are LINEs on the layer scale_bars.
ezdxf writes every coordinate with the digits that give its double back."""

from __future__ import annotations

from pathlib import Path

from ..errors import require_extra
from .scene import Scene

POINT_BLOCK = "METRONET_POINT"
FRAME_BLOCK = "METRONET_FRAME"
#: AutoCAD colour indices of the groups' layers
COLOURS = {"markers": 5, "temporary": 30, "scale_bars": 3, "control": 1, "applied": 5, "frames": 7, "stations": 8,
           "poses": 6}


def write_dxf(scene: Scene, path: Path, *, axis_mm: float = 100.0) -> None:
    ezdxf = require_extra("ezdxf", "DXF export")
    from ezdxf.math import Matrix44

    doc = ezdxf.new("R2013", setup=False)
    doc.units = ezdxf.units.MM
    for name, colour in COLOURS.items():
        doc.layers.add(name, color=colour)
    point = doc.blocks.new(POINT_BLOCK)
    point.add_point((0, 0, 0))
    point.add_attdef("ID", (0, 0, 0), dxfattribs={"height": 5.0})
    frame = doc.blocks.new(FRAME_BLOCK)
    for axis, colour in (((1, 0, 0), 1), ((0, 1, 0), 3), ((0, 0, 1), 5)):
        frame.add_line((0, 0, 0), axis, dxfattribs={"color": colour})
    frame.add_attdef("ID", (0, 0, 0), dxfattribs={"height": 0.05})
    msp = doc.modelspace()
    for p in scene.points:
        msp.add_blockref(POINT_BLOCK, tuple(p.xyz), dxfattribs={"layer": p.group}).add_auto_attribs({"ID": p.id})
    for f in scene.frames:
        ref = msp.add_blockref(FRAME_BLOCK, (0, 0, 0), dxfattribs={"layer": f.group})
        r = f.rotation
        ref.transform(Matrix44.scale(axis_mm) @ Matrix44.ucs(ux=r[:, 0], uy=r[:, 1], uz=r[:, 2], origin=f.origin))
        ref.add_auto_attribs({"ID": f.name})
    for b in scene.bars:
        msp.add_line(tuple(b.a), tuple(b.b), dxfattribs={"layer": "scale_bars"})
    doc.saveas(path)
