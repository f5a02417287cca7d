"""`metronet plan`: the pre-analysis of a planned network."""

from __future__ import annotations

import argparse

from .common import cad_arguments, choices, document_command, paths, save, warn


def run(args: argparse.Namespace) -> int:
    from .. import network
    from ..documents import network as document

    path, out, step = paths(args)
    net = network.load_network(path, planned=True)
    warn(net.warnings)
    result = net.plan(datum=args.datum, earth_model=args.earth_model)
    save(args, path, out, step, result.results(), document.sheets, document.charts)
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


def register(sub) -> None:
    p = document_command(sub, "plan", "pre-analysis: the expected precision of a planned network from its layout",
                         run)
    p.add_argument("--datum", choices=choices("network", "datum"), help="override the settings table")
    p.add_argument("--earth-model", choices=choices("network", "earth_model"))
    cad_arguments(p)
