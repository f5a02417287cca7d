"""`metronet transform`: the best-fit transformation between two frames."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional

from ..errors import ConvergenceError
from .common import cad_arguments, choices, document_command, paths, save


def run(args: argparse.Namespace) -> int:
    from ..documents import transform as document
    from ..io import files

    path, out, step = paths(args)
    doc = files.load(path, "transform")
    res = document.run(doc, args.model, args.method, args.snooping)
    if not res["converged"]:
        raise ConvergenceError(f"{path}: the fit did not converge: {res['report']}")
    save(args, path, out, step, res, document.sheets)
    report(res, out)
    return 0


def report(res: dict, out: Optional[Path]) -> None:
    s0 = "n/a (dof 0)" if res["sigma0"] is None else f"{res['sigma0']:.4f}"
    print(f"{res['model']} by {res['method']}: sigma0 {s0}, dof {res['dof']}, {res['report']}")
    print(f"  scale {res['scale']:.9f}   translation [{', '.join(f'{t:.4f}' for t in res['translation'])}] mm")
    worst = max(res["points"], key=lambda p: sum(v * v for v in p["residual_target_mm"]))
    norm = sum(v * v for v in worst["residual_target_mm"]) ** 0.5
    print(f"  largest target residual {norm:.4f} mm at {worst['id']}")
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
    cad_arguments(f)
