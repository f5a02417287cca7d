"""What the commands share: their inputs and outputs checked before any
work, results and CAD files written together, and the options of CAD
export. Calls only the public API and the adapters."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional, Sequence

from ..io.schema import DOCUMENTS


def choices(kind: str, key: str) -> Sequence[str]:
    """The values a setting of a `kind` document takes (the core's list)."""
    return DOCUMENTS[kind].setting(key).choices


def paths(args: argparse.Namespace):
    """The input, the output (default IN-results with the input's kind) and
    the STEP file if asked for, each refused before any work if unusable."""
    from ..io import files
    from ..io.output import check_target, default_output

    path = Path(args.input)
    out = Path(args.output) if args.output else default_output(path)
    files.check_suffix(out)
    check_target(out, [path], args.force)
    step = Path(args.step) if getattr(args, "step", None) else None
    if step:
        # Its suffix (.step, .stp) cannot be the results file's (.json, .xlsx).
        check_export(step, "STEP", "--step", path, args.force)
    elif hasattr(args, "step"):
        refuse_step_options(args, "--step", True)
    if getattr(args, "report", None):
        from .. import report

        report.check(Path(args.report))
        check_target(Path(args.report), [path], args.force)
    return path, out, step


def refuse_step_options(args: argparse.Namespace, needed: str, step: bool) -> None:
    """Refuse the STEP file's options where no STEP file is written (they
    would be ignored): `needed` says what writes one."""
    from ..errors import InputError

    light, full = ("--step-light", "--step-full") if step else ("--light", "--full")
    given = [name for name, value in (("--sphere", args.sphere), ("--ellipsoids", args.ellipsoids),
                                      (light if args.light else full, args.light)) if value is not None]
    if given:
        raise InputError(f"{', '.join(given)}: STEP options, which go with {needed}")


def check_export(out: Path, kind: str, what: str, source: Path, force: bool) -> None:
    """Refuse a CAD output before any work: a suffix not of `kind`, a file in
    the way, a missing extra."""
    from .. import cad
    from ..io.output import check_target

    cad.expect(out, kind, what)
    check_target(out, [source], force)
    cad.kind_of(out)


def save(args: argparse.Namespace, path: Path, out: Path, step: Optional[Path], res: dict, sheets,
         charts=None, kind: Optional[str] = None) -> None:
    """The results file, and the STEP file and the report (of results of
    `kind`) if asked for, written together."""
    from .. import cad
    from ..io import files
    from ..io.output import write_together

    stated = files.with_provenance(res, [path])
    outputs = [(out, files.results_writer(out, stated, sheets, charts))]
    if step:
        step_writer = cad.writer(step, stated, path.stem, cad_options(args), str(path))
        outputs.append((step, step_writer))
    report = Path(args.report) if getattr(args, "report", None) else None
    if report:
        from .. import report as reports

        outputs.append((report, reports.writer(kind, stated, path.name)))
    write_together(outputs, args.force)
    if step:
        print(f"  STEP: {step}{step_note(step_writer, args, '--step-full')}")
    if report:
        print(f"  report: {report}")


def cad_options(args: argparse.Namespace):
    from .. import cad

    return cad.Options(schema=args.schema, sphere_mm=args.sphere, ellipsoid_scale=args.ellipsoids,
                       axis_mm=args.axis_length, light=args.light)


def step_note(writer, args: argparse.Namespace, full: str) -> str:
    """What the STEP file is where metronet chose: light, for its size
    (`full`: the option that asks for a part per point)."""
    from .. import cad

    if args.light is not None or not writer.options.light:
        return ""
    return (f" (light: {len(writer.scene.points)} points, more than {cad.LIGHT_ABOVE}, each group's one part; "
            f"{full} for a part each)")


def cad_arguments(c: argparse.ArgumentParser, step: bool = True) -> None:
    from ..cad import LIGHT_ABOVE

    g = c.add_argument_group("CAD export (pip install metronet[cad])")
    if step:
        g.add_argument("--step", metavar="OUT.step", help="also write the points and frames as STEP for CAD")
    g.add_argument("--schema", choices=["AP242", "AP214"], default="AP242", help="STEP application protocol")
    g.add_argument("--sphere", type=float, metavar="MM", help="STEP: a sphere of this diameter at every point "
                   "(an SMR: 38.1)")
    g.add_argument("--ellipsoids", type=float, nargs="?", const=1.0, metavar="SCALE",
                   help="STEP: every point's confidence ellipsoid, its semi-axes multiplied by SCALE (default 1)")
    g.add_argument("--axis-length", type=float, default=100.0, metavar="MM", help="frames' axes, mm (default 100)")
    size = g.add_mutually_exclusive_group()
    size.add_argument("--step-light" if step else "--light", dest="light", action="store_const", const=True,
                      help="STEP: each group's points as one part of named vertices, not a part each (big networks "
                           f"import in seconds; the default above {LIGHT_ABOVE} points)")
    size.add_argument("--step-full" if step else "--full", dest="light", action="store_const", const=False,
                      help=f"STEP: a part per point also above {LIGHT_ABOVE} points")


def report_argument(c: argparse.ArgumentParser) -> None:
    c.add_argument("--report", metavar="OUT.html", help="also write a report: one self-contained HTML page with the "
                   "summary, tables and figures (pip install metronet[plot])")


def document_command(sub, name: str, help: str, run) -> argparse.ArgumentParser:
    """A command that reads a document and writes results: IN, -o OUT, --force."""
    c = sub.add_parser(name, help=help)
    c.add_argument("input", metavar="IN.(json|xlsx)")
    c.add_argument("-o", "--output", metavar="OUT.(json|xlsx)", help="default: IN-results with the input's kind")
    c.add_argument("--force", action="store_true", help="overwrite an existing output file")
    c.set_defaults(run=run)
    return c


def warn(warnings) -> None:
    """Print what was read but looks suspicious, to stderr."""
    import sys

    for w in warnings:
        print(f"metronet: warning: {w}", file=sys.stderr)
