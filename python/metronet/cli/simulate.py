"""`metronet simulate`: a survey with known truth."""

from __future__ import annotations

import argparse
from pathlib import Path


def run(args: argparse.Namespace) -> int:
    from .. import simulate
    from ..io import files

    if args.case == "laser-target":
        doc = simulate.laser_target(seed=args.seed)
        files.save_document(Path(args.output), doc, args.force)
        print(f"laser-target readings: {len(doc['readings'])} poses -> {args.output}")
        return 0
    doc = simulate.rocket_sled_tables(markers=args.markers, spacing_m=args.spacing, seed=args.seed, noise=args.noise,
                                      repeats=args.repeats, temporary_offset_m=args.temporary_offset,
                                      control_every_m=args.control_every, control_sigma_mm=args.control_sigma)
    files.save_document(Path(args.output), doc, args.force)
    print(f"rocket-sled survey: {len(doc['stations'])} stations, {len(doc['points'])} points, "
          f"{len(doc['observations'])} observations -> {args.output}")
    return 0


def whole(text: str) -> int:
    """A command-line whole number the core can take (64 bits); the core
    checks its range."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if abs(value) >= 2**63:
        raise argparse.ArgumentTypeError(f"{text} is too large")
    return value


def register(sub) -> None:
    s = sub.add_parser("simulate", help="simulate a survey with known truth")
    s.add_argument("case", choices=["rocket-sled", "laser-target"])
    s.add_argument("output", metavar="OUT.(json|xlsx)")
    s.add_argument("--seed", type=whole, default=1)
    s.add_argument("--markers", type=whole, default=1000)
    s.add_argument("--spacing", type=float, default=3.0, help="marker spacing, m (default 3)")
    s.add_argument("--noise", type=float, default=1.0, help="multiplies the instruments' noise (0: exact)")
    s.add_argument("--repeats", type=whole, default=10, help="readings averaged per point (default 10)")
    s.add_argument("--temporary-offset", type=float, default=60.0,
                   help="temporary markers' distance either side of the track, m (default 60)")
    s.add_argument("--control-every", type=float, default=0.0, metavar="M",
                   help="a control point every M metres along the track (and its ends), the control datum "
                        "(default 0: none, the track datum)")
    s.add_argument("--control-sigma", type=float, default=1.0, metavar="MM",
                   help="the control points' standard deviation in each axis, mm (default 1)")
    s.add_argument("--force", action="store_true", help="overwrite an existing output file")
    s.set_defaults(run=run)
