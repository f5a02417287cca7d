"""The plain point list: every point of a scene with its coordinates, as
`.csv` or as space-separated `.txt`."""

from __future__ import annotations

import csv
import re
from pathlib import Path

from ..errors import InputError
from .scene import Scene


def write_point_list(scene: Scene, path: Path) -> None:
    """Points as text: `.csv` with the header `id,x_mm,y_mm,z_mm`, or `.txt`
    with one `id x y z` line a point; every coordinate with the digits that
    give its double back exactly."""
    rows = [[p.id, *(repr(float(v)) for v in p.xyz)] for p in scene.points]
    with open(path, "w", encoding="utf-8", newline="") as f:
        if Path(path).suffix.lower() == ".csv":
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(["id", "x_mm", "y_mm", "z_mm"])
            writer.writerows(rows)
            return
        for row in rows:
            if re.search(r"\s", row[0]):
                raise InputError(f"point '{row[0]}': a name with spaces cannot go into a space-separated list; "
                                 "use .csv")
            f.write(" ".join(row) + "\n")
