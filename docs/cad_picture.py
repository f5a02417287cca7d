"""The picture in docs/cad-export.md: a short rocket-sled survey (30 markers,
90 m) adjusted, exported with `metronet adjust --step` (spheres of 800 mm,
ellipsoids magnified 10 000 times, 5 m axes so that they show at this scale),
the STEP file read back by Open CASCADE's reader and rendered off-screen
by cadquery's VTK viewer. (cadquery's own Assembly.importStep refuses a
coloured compound of edges placed by a location, even one cadquery wrote
itself, so the plain reader is used.)

    python docs/cad_picture.py      (needs the cad extra)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cadquery as cq
from cadquery.vis import show
from OCP.STEPControl import STEPControl_Reader

from metronet import cli, simulate
from metronet.io.files import save_document

HERE = Path(__file__).parent


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        save_document(folder / "sled.json", simulate.rocket_sled(markers=30, seed=5))
        step = folder / "sled.step"
        assert cli.main(["adjust", str(folder / "sled.json"), "--step", str(step), "--sphere", "800",
                         "--ellipsoids", "10000", "--axis-length", "5000"]) == 0
        reader = STEPControl_Reader()
        reader.ReadFile(str(step))
        reader.TransferRoots()
        show(cq.Shape.cast(reader.OneShape()), screenshot=str(HERE / "cad-export.png"), interact=False,
             width=1400, height=700, elevation=-55, azimuth=-25, roll=-5, zoom=1.3, trihedron=True, gradient=False)
    print(f"written {HERE / 'cad-export.png'}")


if __name__ == "__main__":
    main()
