"""`metronet plan`: the pre-analysis of a planned network."""

from __future__ import annotations

import argparse

from .common import cad_arguments, choices, document_command, paths, report_argument, save, warn


def run(args: argparse.Namespace) -> int:
    from .. import network
    from ..documents import network as document

    path, out, step = paths(args)
    if args.variants:
        return variants(args, path, out)
    net = network.load_network(path, planned=True)
    warn(net.warnings)
    result = net.plan(datum=args.datum, earth_model=args.earth_model)
    save(args, path, out, step, result.results(), document.sheets, document.charts, kind="plan")
    s = result.summary
    points = result.points_table()
    largest = [max(p["sx_mm"], p["sy_mm"], p["sz_mm"]) for p in points]
    worst = max(range(len(points)), key=lambda i: largest[i])
    rms = (sum(p["sx_mm"] ** 2 + p["sy_mm"] ** 2 + p["sz_mm"] ** 2 for p in points) / (3 * len(points))) ** 0.5
    unchecked = result.tables["unchecked"].values()
    print(f"pre-analysis: {len(net.station_ids)} stations, {len(net.point_ids)} points, {s['observations']} planned "
          f"observation components, {s['unknowns']} unknowns, dof {s['dof']}")
    print(f"  datum {s['datum']}, earth {s['earth_model']}; standard deviations a priori (the instruments' "
          "specifications taken as right)")
    print(f"  expected point sd: RMS {rms:.4f} mm, largest {largest[worst]:.4f} mm at {points[worst]['id']}")
    if unchecked:
        print(f"  {len(unchecked)} planned observation components nothing would check, e.g. {unchecked[0]}")
    print(f"  results: {out}")
    return 0


def variants(args: argparse.Namespace, path, out) -> int:
    """One pre-analysis per layout of the variants document, compared."""
    from pathlib import Path

    from rich.console import Console
    from rich.table import Table

    from .. import network, studies
    from ..errors import InputError
    from ..io import files
    from ..io.tables import table_from_rows
    from ..studies.variants import COLUMNS, layouts

    if args.step or args.report:
        raise InputError(f"{'--step' if args.step else '--report'} goes with one pre-analysis, not with --variants "
                         "(export a layout's own plan)")
    studies.check_scheduler(args.scheduler)
    net = network.load_network(path, planned=True)
    warn(net.warnings)
    doc = files.load(Path(args.variants), "variants")
    warn(doc.warnings)
    rows = studies.plan_variants(net, layouts(doc), scheduler=args.scheduler, datum=args.datum,
                                 earth_model=args.earth_model)
    comparison = table_from_rows("variants", rows, list(COLUMNS))
    files.save(out, {"variants": comparison}, lambda res: [("Variants", res["variants"])], [path, Path(args.variants)],
               args.force)
    table = Table(*COLUMNS, title=f"pre-analysis of {len(rows)} layouts of {path.name}")
    for r in rows:
        table.add_row(*("" if r[c] is None else f"{r[c]:.4f}" if isinstance(r[c], float) else str(r[c])
                        for c in COLUMNS))
    Console().print(table)
    print(f"  results: {out}")
    return 0


def register(sub) -> None:
    p = document_command(sub, "plan", "pre-analysis: the expected precision of a planned network from its layout",
                         run)
    p.add_argument("--datum", choices=choices("network", "datum"), help="override the settings table")
    p.add_argument("--earth-model", choices=choices("network", "earth_model"))
    p.add_argument("--variants", metavar="VARIANTS.(xlsx|json)",
                   help="candidate layouts (table variants: variant, station, x_mm, y_mm, z_mm, heading_deg): one "
                        "pre-analysis per layout, compared")
    p.add_argument("--scheduler", metavar="none|local|local:K|tcp://HOST:PORT",
                   help="where the layouts' pre-analyses run (as for adjust --scheduler)")
    cad_arguments(p)
    report_argument(p)
