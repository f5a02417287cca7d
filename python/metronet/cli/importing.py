"""`metronet import`: a network document from the files instruments write."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError

#: The readers, by the input's suffix.
FORMATS = {".gsi": "Leica GSI-8 / GSI-16"}


def run(args: argparse.Namespace) -> int:
    from ..io import files, gsi

    source = Path(args.input)
    if source.suffix.lower() not in FORMATS:
        raise InputError(f"{source}: metronet imports {', '.join(f'{k} ({v})' for k, v in FORMATS.items())}")
    if not source.is_file():
        raise InputError(f"{source}: no such file")
    doc, warnings = gsi.read(source)
    files.save_document(Path(args.output), doc, args.force)
    for w in warnings:
        print(f"metronet: warning: {w}", file=sys.stderr)
    print(f"{FORMATS['.gsi']}: {len(doc['stations'])} set-ups, {len(doc['points'])} points, "
          f"{len(doc['observations'])} observations -> {args.output}; state the instrument's uncertainties and "
          f"station_centring_mm (instruments table) before adjusting")
    return 0


def register(sub) -> None:
    s = sub.add_parser("import", help="a network document from an instrument's file (Leica GSI)")
    s.add_argument("input", metavar="IN.gsi")
    s.add_argument("-o", "--output", required=True, metavar="OUT.(json|xlsx)")
    s.add_argument("--force", action="store_true", help="overwrite an existing output file")
    s.set_defaults(run=run)
