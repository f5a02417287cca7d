"""`metronet import`: a network document from the files instruments write."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError

#: The readers, by the inputs' suffix.
FORMATS = {".gsi": "Leica GSI-8 / GSI-16", ".gkf": "GNU Gama gama-local input", ".xml": "GNU Gama gama-local input",
           ".csv": "tracker point lists", ".txt": "tracker point lists"}
#: The formats whose file holds a whole network (imported on its own).
WHOLE = {".gsi": "a GSI file", ".gkf": "a gama-local document", ".xml": "a gama-local document"}


def run(args: argparse.Namespace) -> int:
    from ..io import files, gama, gsi, tracker_csv

    sources = [Path(p) for p in args.inputs]
    kinds = {s.suffix.lower() for s in sources}
    if not kinds <= set(FORMATS):
        raise InputError(f"{', '.join(map(str, sources))}: metronet imports "
                         f"{', '.join(f'{k} ({v})' for k, v in FORMATS.items())}")
    missing = [s for s in sources if not s.is_file()]
    if missing:
        raise InputError(f"{', '.join(map(str, missing))}: no such file")
    whole = kinds & set(WHOLE)
    if whole:
        kind = whole.pop()
        if len(sources) > 1:
            raise InputError(f"{WHOLE[kind]} is imported on its own (it holds its set-ups)")
        if args.unit or args.columns or args.decimal != ".":
            raise InputError(f"--unit, --columns and --decimal are for tracker point lists; {WHOLE[kind]} states "
                             "its units")
        doc, warnings = (gsi if kind == ".gsi" else gama).read(sources[0])
        what = FORMATS[kind]
    else:
        columns = args.columns.split(",") if args.columns else None
        if columns is not None and len(columns) != 4:
            raise InputError(f"--columns {args.columns}: four columns, name,x,y,z")
        doc, warnings = tracker_csv.read(sources, unit=args.unit, columns=columns, decimal=args.decimal)
        what = FORMATS[".csv"]
    files.save_document(Path(args.output), doc, args.force)
    for w in warnings:
        print(f"metronet: warning: {w}", file=sys.stderr)
    print(f"{what}: {len(doc['stations'])} set-ups, {len(doc['points'])} points, "
          f"{len(doc['observations'])} observations -> {args.output}" + (
              "" if kinds & {".gkf", ".xml"} else
              "; state the instruments' uncertainties"
              f"{' and station_centring_mm' if '.gsi' in kinds else ''} (instruments table) before adjusting"))
    return 0


def register(sub) -> None:
    s = sub.add_parser("import", help="a network document from instrument files (Leica GSI, tracker point lists) or "
                                         "GNU Gama's gama-local input")
    s.add_argument("inputs", nargs="+", metavar="IN.gsi | IN.gkf | STATION.csv ...")
    s.add_argument("-o", "--output", required=True, metavar="OUT.(json|xlsx)")
    s.add_argument("--unit", help="point lists: the coordinates' unit (mm, m, cm, in, ft, um) where the headers "
                                  "name none")
    s.add_argument("--columns", metavar="NAME,X,Y,Z", help="point lists: the name, x, y, z columns (headers or "
                                                           "1-based numbers)")
    s.add_argument("--decimal", default=".", choices=[".", ","], help="point lists: the decimal separator")
    s.add_argument("--force", action="store_true", help="overwrite an existing output file")
    s.set_defaults(run=run)
