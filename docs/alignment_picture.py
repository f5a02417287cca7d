"""The alignment picture in docs/cad-export.md, end to end as a CAD
engineer runs it: a bracket modelled in cadquery with its eight holes as
named points (what a CAD system exports as point features), written to
STEP; the holes "measured" by a tracker after the bracket was placed by a
known rotation and translation, with 0.02 mm of noise; then

    metronet transform measured.json --nominal bracket.step --model rigid \\
        --source-name bracket --target-name tracker -o fit.json --step fit.step

and the bracket's CAD model placed by the fitted frame, drawn with what
fit.step holds (the tracker's and the bracket's frames, the measured holes)
read back by Open CASCADE, rendered off-screen by cadquery's VTK viewer.

    python docs/alignment_picture.py      (needs the cad extra)
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import cadquery as cq
import numpy as np
from cadquery.vis import show
from OCP.gp import gp_Trsf
from OCP.STEPControl import STEPControl_Reader

from metronet import cli

HERE = Path(__file__).parent
#: The bracket: a plate with an upright flange, mm, and its holes (x, y, z in the part's frame).
PLATE, FLANGE = (600.0, 400.0, 20.0), (600.0, 20.0, 250.0)
HOLES = {"H1": (60, 60, 20), "H2": (300, 60, 20), "H3": (540, 60, 20), "H4": (60, 300, 20),
         "H5": (540, 300, 20), "H6": (300, 220, 20), "F1": (120, 400, 180), "F2": (480, 400, 180)}


def bracket() -> cq.Shape:
    plate = cq.Workplane("XY").box(*PLATE, centered=False)
    plate = plate.faces(">Z").workplane(origin=(0, 0, PLATE[2])).pushPoints(
        [(x, y) for x, y, z in list(HOLES.values())[:6]]).hole(12)
    flange = cq.Workplane("XY").box(*FLANGE, centered=False).translate((0, PLATE[1] - FLANGE[1], 0))
    flange = flange.faces(">Y").workplane(origin=(0, PLATE[1], 0)).pushPoints(
        [(-x, z) for x, y, z in list(HOLES.values())[6:]]).hole(12)
    return plate.union(flange).val()


def placement() -> np.ndarray:
    """Where the bracket stands in the tracker's frame: 4x4, mm."""
    a, b = math.radians(35), math.radians(3)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rz @ rx, (1100.0, -450.0, 150.0)
    return m


def location(m: np.ndarray) -> cq.Location:
    trsf = gp_Trsf()
    trsf.SetValues(*m[0], *m[1], *m[2])
    return cq.Location(trsf)


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        part = cq.Assembly(name="bracket")
        part.add(bracket(), name="body")
        for k, xyz in HOLES.items():
            part.add(cq.Compound.makeCompound([cq.Vertex.makeVertex(*xyz)]), name=k)
        part.save(str(folder / "bracket.step"))
        rng = np.random.default_rng(3)
        m = placement()
        measured = [{"id": k, **dict(zip(("x_mm", "y_mm", "z_mm"), m[:3, :3] @ xyz + m[:3, 3]
                                         + rng.normal(0, 0.02, 3))), "s_x_mm": 0.02, "s_y_mm": 0.02, "s_z_mm": 0.02}
                    for k, xyz in HOLES.items()]
        (folder / "measured.json").write_text(json.dumps({"target": measured}))
        assert cli.main(["transform", str(folder / "measured.json"), "--nominal", str(folder / "bracket.step"),
                         "--model", "rigid", "--source-name", "bracket", "--target-name", "tracker",
                         "-o", str(folder / "fit.json"), "--step", str(folder / "fit.step"),
                         "--axis-length", "300"]) == 0
        fit = json.loads((folder / "fit.json").read_text())
        fitted = np.eye(4)
        fitted[:3, :3], fitted[:3, 3] = np.reshape(fit["rotation"], (3, 3)), fit["translation"]
        reader = STEPControl_Reader()
        reader.ReadFile(str(folder / "fit.step"))
        reader.TransferRoots()
        scene = cq.Assembly()
        scene.add(cq.Shape.cast(reader.OneShape()), name="fit", color=cq.Color("black"))
        scene.add(bracket(), name="bracket", loc=location(fitted), color=cq.Color(0.55, 0.6, 0.7))
        for p in measured:
            ball = cq.Solid.makeSphere(10, cq.Vector(p["x_mm"], p["y_mm"], p["z_mm"]), angleDegrees1=-90)
            scene.add(ball, name=p["id"], color=cq.Color(0.85, 0.1, 0.1))
        show(scene, screenshot=str(HERE / "cad-alignment.png"), interact=False, width=1200, height=800,
             elevation=-50, azimuth=-20, roll=0, zoom=1.3, trihedron=False, gradient=False)
    worst = max(math.dist(p["target_mm"], p["source_in_target_mm"]) for p in fit["points"])
    print(f"written {HERE / 'cad-alignment.png'}; largest residual {worst:.3f} mm; "
          f"translation {np.round(fit['translation'], 3)} (placed at {m[:3, 3]})")


if __name__ == "__main__":
    main()
