"""The plain point list: every point of a scene with its group, coordinates
and standard deviations as `.csv`, or its coordinates as space-separated
`.txt`."""

from __future__ import annotations

import csv
import re
from pathlib import Path

from ..errors import InputError
from .scene import Scene


def write_point_list(scene: Scene, path: Path) -> None:
    """Points as text: `.csv` with the header `id,group,x_mm,y_mm,z_mm,
    sx_mm,sy_mm,sz_mm` (the standard deviations empty where the results
    give none), or `.txt` with one `id x y z` line a point; every number
    with the digits that give its double back exactly."""
    with open(path, "w", encoding="utf-8", newline="") as f:
        if Path(path).suffix.lower() == ".csv":
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(["id", "group", "x_mm", "y_mm", "z_mm", "sx_mm", "sy_mm", "sz_mm"])
            for p in scene.points:
                sigma = ["" for _ in range(3)] if p.sigma is None else [_digits(v) for v in p.sigma]
                writer.writerow([p.id, p.group, *(_digits(v) for v in p.xyz), *sigma])
            return
        for p in scene.points:
            if re.search(r"\s", p.id):
                raise InputError(f"point '{p.id}': a name with spaces cannot go into a space-separated list; "
                                 "use .csv")
            f.write(" ".join([p.id, *(_digits(v) for v in p.xyz)]) + "\n")


def _digits(v: float) -> str:
    """The shortest text that reads back as the same double."""
    return repr(float(v))
