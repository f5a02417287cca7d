"""`metronet template`: an Excel template with example rows."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError


def run(args: argparse.Namespace) -> int:
    from ..io import templates
    from ..io.output import check_target, write_atomic

    out = Path(args.output)
    if out.suffix.lower() != ".xlsx":
        raise InputError(f"{out}: a template is an .xlsx workbook")
    check_target(out, [], args.force)
    write_atomic(out, lambda tmp: templates.copy(args.kind, tmp), args.force)
    print(f"{args.kind} template written to {out}")
    return 0


def register(sub) -> None:
    t = sub.add_parser("template", help="write an empty Excel template with example rows")
    t.add_argument("kind", choices=["network", "transform", "pose"])
    t.add_argument("output", metavar="OUT.xlsx")
    t.add_argument("--force", action="store_true", help="overwrite an existing file")
    t.set_defaults(run=run)
