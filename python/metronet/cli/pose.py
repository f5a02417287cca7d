"""`metronet pose`: laser-target yaw, pitch and roll with their uncertainties."""

from __future__ import annotations

import argparse
import sys

from .common import cad_arguments, document_command, paths, report_argument, save, warn


def run(args: argparse.Namespace) -> int:
    from ..documents import pose as document
    from ..io import files

    path, out, step = paths(args)
    doc = files.load(path, "pose")
    warn(doc.warnings)
    res = document.run(doc)
    save(args, path, out, step, res, document.sheets, document.charts, kind="pose")
    print(f"laser target: {len(res['readings'])} poses, delta_alpha {res['delta_alpha_deg']:.5f} deg "
          f"(sd {res['s_delta_alpha_deg']:.5f})")
    worst = max(res["readings"], key=lambda r: r["s_yaw_deg"])
    print(f"  largest yaw sd {worst['s_yaw_deg']:.5f} deg at {worst['id']}; results: {out}")
    cal = res.get("calibration")
    if cal and cal["sigma0"] > 3.0:
        print(f"  warning: the calibration's sigma0 is {cal['sigma0']:.1f}: the prism readings do not fit their "
              "stated s_prism_mm; look for a bad pose before trusting delta_alpha", file=sys.stderr)
    return 0


def register(sub) -> None:
    c = document_command(sub, "pose", "laser-target yaw, pitch and roll with their uncertainties", run)
    report_argument(c)
    cad_arguments(c)
