"""`metronet export`: a results file's points and frames for CAD, or a
network document as GNU Gama's gama-local input."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import cad_arguments, cad_options, check_export, refuse_step_options, step_note

#: The suffix and the name of each export kind.
KINDS = {"step": (".step", "STEP"), "dxf": (".dxf", "DXF"), "points": (".csv", "point list"),
         "gama": (".gkf", "gama-local input")}


def gama(args: argparse.Namespace) -> int:
    """A network document as gama-local input (io/gama/writer.py)."""
    import sys

    from ..errors import InputError
    from ..io import files, gama
    from ..io.output import check_target, write_atomic
    from ..network import Network

    path = Path(args.results)
    out = Path(args.output) if args.output else path.with_suffix(".gkf")
    if out.suffix.lower() not in (".gkf", ".xml"):
        raise InputError(f"{out}: export gama writes gama-local input, .gkf (or .xml)")
    check_target(out, [path], args.force)
    doc = files.load(path, "network")
    text, warnings = gama.write(Network(doc), doc)
    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    write_atomic(out, write, args.force)
    for w in warnings:
        print(f"metronet: warning: {w}", file=sys.stderr)
    print(f"gama-local input of {path} -> {out}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.kind == "gama":
        return gama(args)
    from .. import cad
    from ..cad import scene
    from ..io.output import write_atomic

    path = Path(args.results)
    suffix, expected = KINDS[args.kind]
    out = Path(args.output) if args.output else path.with_suffix(suffix)
    check_export(out, expected, f"export {args.kind}", path, args.force)
    if expected != "STEP":
        refuse_step_options(args, "export step", False)
    options = cad_options(args)
    options.layout = args.layout
    writer = cad.writer(out, scene.read(path), path.stem, options, str(path))
    write_atomic(out, writer, args.force)
    print(f"{expected} of {path} -> {out}{step_note(writer, args, '--full') if expected == 'STEP' else ''}")
    return 0


def register(sub) -> None:
    e = sub.add_parser("export", help="a results file's points and frames for CAD (STEP, DXF or a point "
                                         "list), or a network document as GNU Gama's gama-local input")
    e.add_argument("kind", choices=list(KINDS))
    e.add_argument("results", metavar="RESULTS.(json|xlsx) | NETWORK.(json|xlsx)",
                   help="a results file; for gama, a network document")
    e.add_argument("-o", "--output", metavar="OUT.(step|dxf|csv|txt|gkf)",
                   help="default: the input with the kind's suffix")
    e.add_argument("--force", action="store_true", help="overwrite an existing output file")
    e.add_argument("--layout", choices=["metronet", "sa"], default="metronet",
                   help="points .csv: metronet's (id, group, x_mm .. sz_mm) or SpatialAnalyzer's ASCII import "
                        "(collection, group, point, x, y, z)")
    cad_arguments(e, step=False)
    e.set_defaults(run=run)
