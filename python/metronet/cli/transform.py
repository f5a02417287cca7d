"""`metronet transform`: the best-fit transformation between two frames."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional

from ..errors import ConvergenceError
from .common import cad_arguments, choices, document_command, paths, report_argument, save, warn


def run(args: argparse.Namespace) -> int:
    from ..documents import transform as document
    from ..io import files
    from ..io.tables import validate

    path, out, step = paths(args)
    raw = files.read(path)
    if args.nominal:
        from ..cad import nominal

        raw = document.with_nominal(raw, nominal.read_points(Path(args.nominal)), args.nominal)
    doc = validate(raw, document.SCHEMA)
    warn(doc.warnings)
    res = document.run(doc, args.model, args.method, args.snooping,
                       frames={"source": args.source_name, "target": args.target_name})
    if not res["converged"]:
        raise ConvergenceError(f"{path}: the fit did not converge: {res['report']}")
    save(args, path, out, step, res, document.sheets, document.charts, kind="transform")
    report(res, out)
    return 0


def report(res: dict, out: Optional[Path]) -> None:
    import sys

    s0 = "n/a (dof 0)" if res["sigma0"] is None else f"{res['sigma0']:.4f}"
    print(f"{res['model']} by {res['method']}: sigma0 {s0}, dof {res['dof']}, {res['report']}")
    test = res.get("global_test")
    if test:
        verdict = "passed" if test["passed"] else "FAILED"
        print(f"  chi2 {test['chi2']:.2f} in [{test['lower']:.2f}, {test['upper']:.2f}] at {res['confidence']}: "
              f"global test {verdict}")
    print(f"  scale {res['scale']:.9f}   translation [{', '.join(f'{t:.4f}' for t in res['translation'])}] mm")
    print(f"  target residuals: RMS {res['rms_residual_mm']:.4f} mm, largest {res['largest_residual_mm']:.4f} mm "
          f"at {res['largest_residual_id']}")
    if test and not test["passed"]:
        why = "smaller" if test["chi2"] < test["lower"] else "larger"
        print(f"metronet: warning: the residuals are {why} than the stated uncertainties allow (sigma0 {s0}): "
              "check the units (millimetres), the s_*_mm columns, and the points' matching", file=sys.stderr)
    for r in res.get("rejected", []):
        print(f"  rejected ({r['round']}): point {r['id']}, misclosure {r['misclosure_norm_mm']:.4f} mm, "
              f"{res['test']} statistic {r['statistic']:.1f} > {r['critical']:.1f}")
    if out:
        print(f"  results: {out}")


def register(sub) -> None:
    f = document_command(sub, "transform", "best-fit transformation between two frames", run)
    f.add_argument("--model", choices=choices("transform", "model"), help="override the settings table")
    f.add_argument("--method", choices=choices("transform", "method"), help="override the settings table")
    f.add_argument("--snooping", action="store_true", default=None,
                   help="remove common points that do not fit, one at a time (settings: significance, "
                        "max_rejections)")
    f.add_argument("--nominal", metavar="PART.step", help="the source points from a CAD file: its named points "
                   "(parts of one vertex), matched by name to the document's target; the rest carried across "
                   "as applied points (needs the cad extra)")
    f.add_argument("--source-name", metavar="NAME", help="the source frame's name in results and CAD (default "
                   "source); with the CAD nominal as the source, the part's: its frame is the part's placement")
    f.add_argument("--target-name", metavar="NAME", help="the target frame's name (default target)")
    report_argument(f)
    cad_arguments(f)
