"""The plain point list: every point of a scene with its group, coordinates
and standard deviations as `.csv`, or its coordinates as space-separated
`.txt`."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import List

from ..errors import InputError
from .scene import Point, Scene

#: The layouts of a `.csv` list: metronet's own, and SpatialAnalyzer's
#: ASCII import (collection, group, point, x, y, z).
LAYOUTS = ("metronet", "sa")


def listed(scene: Scene) -> List[Point]:
    """The points a list holds: the scene's points, or for poses the
    targets' positions (each frame's origin, named by its reading)."""
    if scene.points or scene.kind != "pose":
        return scene.points
    return [Point(f.name, f.group, f.origin) for f in scene.frames if f.group == "poses"]


def write_point_list(scene: Scene, path: Path, layout: str = "metronet") -> None:
    """Points as text: `.csv` with the header `id,group,x_mm,y_mm,z_mm,
    sx_mm,sy_mm,sz_mm` (the standard deviations empty where the results
    give none) or, `layout` "sa", SpatialAnalyzer's `collection,group,
    point,x,y,z` (the collection the scene's name, mm); or `.txt` with one
    `id x y z` line a point (what PolyWorks and most readers take); every
    number with the digits that give its double back exactly."""
    points = listed(scene)
    with open(path, "w", encoding="utf-8", newline="") as f:
        if Path(path).suffix.lower() == ".csv":
            writer = csv.writer(f, lineterminator="\n")
            if layout == "sa":
                writer.writerow(["collection", "group", "point", "x", "y", "z"])
                for p in points:
                    writer.writerow([scene.name, p.group, p.id, *(_digits(v) for v in p.xyz)])
                return
            writer.writerow(["id", "group", "x_mm", "y_mm", "z_mm", "sx_mm", "sy_mm", "sz_mm"])
            for p in points:
                sigma = ["" for _ in range(3)] if p.sigma is None else [_digits(v) for v in p.sigma]
                writer.writerow([p.id, p.group, *(_digits(v) for v in p.xyz), *sigma])
            return
        for p in points:
            if re.search(r"\s", p.id):
                raise InputError(f"point '{p.id}': a name with spaces cannot go into a space-separated list; "
                                 "use .csv")
            f.write(" ".join([p.id, *(_digits(v) for v in p.xyz)]) + "\n")


def _digits(v: float) -> str:
    """The shortest text that reads back as the same double."""
    return repr(float(v))
