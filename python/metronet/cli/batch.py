"""`metronet batch`: many documents, each by its kind, results into one
folder; a summary table at the end. Exit status: 0 when every input was
done, else the highest status of those that were not (2 bad input, 3
undetermined)."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    import sys

    from rich.console import Console
    from rich.table import Table

    from .. import studies

    studies.check_scheduler(args.scheduler)
    outcomes = studies.batch(args.inputs, args.output, format=args.format, force=args.force,
                             scheduler=args.scheduler)
    table = Table("input", "kind", "status", "result", title=f"metronet batch: {len(outcomes)} documents")
    for o in outcomes:
        lines = (o.console if o.status == 0 else o.errors).strip().splitlines()
        table.add_row(o.input, o.kind or "?", "done" if o.status == 0 else f"exit {o.status}",
                      "\n".join(lines[:1] + ([o.output] if o.output else [])))
        if o.status:
            print(f"{o.input}:\n{o.errors.rstrip()}", file=sys.stderr)
    Console().print(table)
    failed = [o.status for o in outcomes if o.status]
    print(f"{len(outcomes) - len(failed)} of {len(outcomes)} done; results in {args.output}")
    return max(failed, default=0)


def register(sub) -> None:
    b = sub.add_parser("batch", help="adjust, transform or pose many documents, each by its kind")
    b.add_argument("inputs", nargs="+", metavar="IN.(json|xlsx)")
    b.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                   help="the folder for the results (STEM-results.json), made if needed")
    b.add_argument("--format", choices=("json", "xlsx"), default="json", help="the results' kind (default json)")
    b.add_argument("--force", action="store_true", help="overwrite existing results")
    b.add_argument("--scheduler", metavar="none|local|local:K|tcp://HOST:PORT",
                   help="where the documents run (as for adjust --scheduler; default: this process)")
    b.set_defaults(run=run)
