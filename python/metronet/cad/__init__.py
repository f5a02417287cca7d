"""Exports for CAD, chosen by the output's suffix: STEP (`.step`, `.stp`),
DXF (`.dxf`), or a plain point list (`.csv`, `.txt`)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Dict, Optional

from ..errors import InputError, require_extra
from .points import listed, write_point_list
from .scene import Scene, from_results

SUFFIXES = {".step": "STEP", ".stp": "STEP", ".dxf": "DXF", ".csv": "point list", ".txt": "point list"}
#: the module each kind needs, from the `cad` extra
NEEDS = {"STEP": "cadquery", "DXF": "ezdxf"}
#: A STEP file of more points than this is light (a part per group of named vertices) unless asked for in full:
#: FreeCAD takes a minute to import ten thousand point parts and did not finish them with spheres in thirteen.
LIGHT_ABOVE = 2000


@dataclass
class Options:
    schema: str = "AP242"
    #: diameter of a sphere at every point (STEP), mm; None: none
    sphere_mm: Optional[float] = None
    #: confidence ellipsoids (STEP), their semi-axes multiplied by this; None: none
    ellipsoid_scale: Optional[float] = None
    axis_mm: float = 100.0
    #: a `.csv` point list's layout (points.LAYOUTS)
    layout: str = "metronet"
    #: STEP: a group's points as one part of named vertices; None: if there are more than LIGHT_ABOVE
    light: Optional[bool] = None


def expect(out: Path, kind: str, what: str) -> None:
    """Refuse `out` unless its suffix asks for `kind` (`what` says who asks)."""
    if SUFFIXES.get(Path(out).suffix.lower()) != kind:
        wanted = ", ".join(k for k, v in SUFFIXES.items() if v == kind)
        raise InputError(f"{out}: {what} writes {wanted}")


def kind_of(out: Path) -> str:
    """The export a file name asks for; its extra checked before any work."""
    kind = SUFFIXES.get(Path(out).suffix.lower())
    if kind is None:
        raise InputError(f"{out}: unknown export kind '{Path(out).suffix}'; expected "
                         f"{', '.join(sorted(SUFFIXES))}")
    if kind in NEEDS:
        require_extra(NEEDS[kind], f"{kind} export")
    return kind


@dataclass
class Writer:
    """What writes a scene to a file of its kind (called with the path to
    write), with the options it writes with (`light` decided)."""

    kind: str
    scene: Scene
    options: Options

    def __call__(self, path: Path) -> None:
        write(self.kind, self.scene, path, self.options)


def writer(out: Path, results: Dict[str, Any], name: str, options: Optional[Options] = None,
           source: str = "results") -> Writer:
    """What writes `results` (any results object) to `out`'s kind of file."""
    kind = kind_of(out)
    scene = from_results(results, name, source)
    options = options or Options()
    if kind == "point list" and not listed(scene):
        raise InputError(f"{source}: no points to list (these {scene.kind} results hold frames only; "
                         "export them as step or dxf)")
    if (options.ellipsoid_scale is not None and kind == "STEP" and scene.kind == "network"
            and scene.points and all(p.semi_axes is None for p in scene.points)):
        raise InputError(f"{source}: --ellipsoids: these network results have no confidence ellipsoids (adjusted "
                         "with covariance = none)")
    if options.light is None:
        options = replace(options, light=len(scene.points) > LIGHT_ABOVE)
    return Writer(kind, scene, options)


def write(kind: str, scene: Scene, path: Path, options: Options) -> None:
    if kind == "STEP":
        from .step import write_step

        write_step(scene, path, schema=options.schema, sphere_mm=options.sphere_mm,
                   ellipsoids=options.ellipsoid_scale is not None, ellipsoid_scale=options.ellipsoid_scale or 1.0,
                   axis_mm=options.axis_mm, light=bool(options.light))
    elif kind == "DXF":
        from .dxf import write_dxf

        write_dxf(scene, path, axis_mm=options.axis_mm)
    else:
        write_point_list(scene, path, options.layout)
