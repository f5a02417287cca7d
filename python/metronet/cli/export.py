"""`metronet export`: a results file's points and frames for CAD."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import cad_arguments, cad_options, check_export

#: The suffix and the name of each export kind.
KINDS = {"step": (".step", "STEP"), "dxf": (".dxf", "DXF"), "points": (".csv", "point list")}


def run(args: argparse.Namespace) -> int:
    from .. import cad
    from ..cad import scene
    from ..io.output import write_atomic

    path = Path(args.results)
    suffix, expected = KINDS[args.kind]
    out = Path(args.output) if args.output else path.with_suffix(suffix)
    check_export(out, expected, f"export {args.kind}", path, args.force)
    options = cad_options(args)
    options.layout = args.layout
    write_atomic(out, cad.writer(out, scene.read(path), path.stem, options, str(path)), args.force)
    print(f"{expected} of {path} -> {out}")
    return 0


def register(sub) -> None:
    e = sub.add_parser("export", help="a results file's points and frames for CAD: STEP, DXF or a point list")
    e.add_argument("kind", choices=list(KINDS))
    e.add_argument("results", metavar="RESULTS.(json|xlsx)")
    e.add_argument("-o", "--output", metavar="OUT.(step|dxf|csv|txt)", help="default: RESULTS with the kind's suffix")
    e.add_argument("--force", action="store_true", help="overwrite an existing output file")
    e.add_argument("--layout", choices=["metronet", "sa"], default="metronet",
                   help="points .csv: metronet's (id, group, x_mm .. sz_mm) or SpatialAnalyzer's ASCII import "
                        "(collection, group, point, x, y, z)")
    cad_arguments(e, step=False)
    e.set_defaults(run=run)
