"""`metronet adjust`: a network document adjusted, results and STEP written."""

from __future__ import annotations

import argparse
import datetime
import math

from ..errors import ConvergenceError
from .common import cad_arguments, choices, document_command, paths, report_argument, save, warn

#: Normalised residuals and scale bars listed on the console (the results have them all).
SHOWN = 10


def run(args: argparse.Namespace) -> int:
    from .. import network, studies
    from ..documents import network as document

    path, out, step = paths(args)
    study = args.monte_carlo is not None or args.scheduler is not None
    if study:
        studies.check_scheduler(args.scheduler)
    net = network.load_network(path)
    warn(net.warnings)
    header(path, net)
    options = {"datum": args.datum, "weighting": args.weighting, "earth_model": args.earth_model,
               "snooping": args.snooping, "robust": args.robust}
    if study:
        # The Monte Carlo as a study (its chunks where --scheduler says); the
        # adjustment without the core's own.
        options["monte_carlo_samples"] = 0
    result = net.adjust(**options)
    r = result.report
    if not r["usable"]:
        raise ConvergenceError(f"{path}: the adjustment did not converge: {r['brief']}", r)
    if study:
        given = net.doc.resolved("network")
        samples = args.monte_carlo if args.monte_carlo is not None else given["monte_carlo_samples"]
        if samples:
            mc = studies.monte_carlo(net, samples, seed=given["monte_carlo_seed"], scheduler=args.scheduler,
                                     **options)
            result = result.with_monte_carlo(mc)
    res = result.results()
    save(args, path, out, step, res, document.sheets, document.charts, kind="network")
    summarise(net, result)
    print(f"  results: {out}")
    return 0


def header(path, net) -> None:
    """What is being adjusted, before the work (a large network takes a
    while): version, time, input."""
    from .. import __version__

    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"metronet {__version__}, {when}: adjust {path} ({len(net.station_ids)} stations, "
          f"{len(net.point_ids)} points) ...", flush=True)


def summarise(net, result) -> None:
    """The adjustment in a few lines: what was adjusted and how, sigma0 and
    the global test, the largest normalised residuals (named as the likely
    culprits when the test fails), rejections, the largest point sigma, the
    scale bars against their sigmas."""
    from ..documents import network as document

    s, r = result.summary, result.report
    print(f"network: {len(net.station_ids)} stations, {len(net.point_ids)} points, "
          f"{len(result.tables['observations'])} observations ({s['observations']} components), "
          f"{s['unknowns']} unknowns, redundancy {s['dof']}")
    print(f"  datum {s['datum']}, weighting {s['weighting']}, earth {s['earth_model']}: {r['brief']}")
    dof, critical = s["dof"], s.get("critical_w")  # (none with reliability = false)
    test = "passed" if s["global_test_passed"] else "FAILED"
    print(f"  sigma0 {s['sigma0']:.4f}, expected {math.sqrt(s['chi2_lower'] / dof):.4f} to "
          f"{math.sqrt(s['chi2_upper'] / dof):.4f} at {s['confidence']:.0%} (chi2 {s['chi2']:.1f} in "
          f"[{s['chi2_lower']:.1f}, {s['chi2_upper']:.1f}]): global test {test}")
    worst = document.largest_w(result.tables["observations"], SHOWN)
    if worst:
        head = ("the observations most likely to blame" if not s["global_test_passed"]
                else f"the largest normalised residuals (critical |w| {critical:.2f})")
        print(f"  {head}:")
        for w, station, point, component, residual, unit in worst:
            flag = ", beyond the critical value" if abs(w) > critical else ""
            print(f"    {station} -> {point} {component}: w {w:+.2f}, residual {residual:+.4g} {unit}{flag}")
    if "variance_components" in result.tables:
        settled = "" if s["variance_components_converged"] else ", not settled: read with care"
        print(f"  variance components ({s['variance_components']}, {s['variance_component_rounds']} adjustments"
              f"{settled}): the factor on each group's stated sigmas")
        for row in result.tables["variance_components"].rows():
            factor = ("not estimated" if row["factor"] is None else
                      f"x {row['factor']:.3f} +- {row['sd_factor']:.3f}, test "
                      f"{'passed' if row['passed'] else 'FAILED'}")
            print(f"    {row['instrument']} {row['component']}: {factor} ({row['rows']} rows, redundancy "
                  f"{row['redundancy']:.1f})")
    for row in result.rejected_table():
        where = (row.get("station") or "") + " -> " + (row.get("point") or row.get("scale_bar") or "")
        print(f"  rejected ({row['round']}): {where} {row['component']}: {row['reason']}")
    if "downweighted" in result.tables:
        settled = "" if s["robust_converged"] else " (the weights had not settled: read with care)"
        down = result.tables["downweighted"].rows()
        print(f"  robust ({s['robust']}, k {s['robust_k']}): {s['robust_rounds']} adjustments{settled}, "
              f"{len(down)} observation components below half weight")
        for row in sorted(down, key=lambda row: row["factor"])[:SHOWN]:
            print(f"    {row['station']} -> {row['point']} {row['component']}: weight x {row['factor']:.3g} "
                  f"(w {row['w']:.1f})")
    if s.get("covariance") == "none":
        print("  coordinates only (covariance = none): no standard deviations, ellipsoids or reliability")
    elif s.get("reliability") is False:
        print("  no reliability (reliability = false): no redundancy numbers, w-tests or MDBs")
    largest = document.largest_sigma(result.tables["points"])
    if largest:
        sd, point, axis = largest
        print(f"  largest point sigma: {sd:.4f} mm ({axis} of {point})")
    bars = result.scale_bars_table()
    if bars and critical is not None and s.get("covariance") != "none":
        failed = sum(1 for b in bars if b["passed"] is False)
        print(f"  scale bars: {len(bars)}, {failed} beyond |w| {critical:.2f}"
              + (f"; the {SHOWN} with the largest |w| (all in the results):" if len(bars) > SHOWN else ":"))
        for bar in sorted(bars, key=lambda b: -abs(b["w"]) if b["w"] is not None else 0.0)[:SHOWN]:
            w = "" if bar["w"] is None else f", w {bar['w']:+.2f}" + ("" if bar["passed"] else " FAILED")
            print(f"    {bar['id']} ({bar['use']}): error {bar['error_mm']:+.4f} mm, sigma {bar['sigma_mm']:.4f}{w}")


def register(sub) -> None:
    a = document_command(sub, "adjust", "adjust a network of laser trackers and total stations", run)
    a.add_argument("--datum", choices=choices("network", "datum"), help="override the settings table")
    a.add_argument("--weighting", choices=choices("network", "weighting"))
    a.add_argument("--earth-model", choices=choices("network", "earth_model"))
    a.add_argument("--snooping", action="store_true", default=None,
                   help="reject blunders one at a time by Baarda's w-test (settings: significance, max_rejections)")
    a.add_argument("--robust", choices=choices("network", "robust"),
                   help="robust estimation by reweighting (settings: robust_k)")
    a.add_argument("--monte-carlo", type=positive, metavar="N",
                   help="Monte Carlo point uncertainties from N samples (settings: monte_carlo_seed), run where "
                        "--scheduler says")
    a.add_argument("--scheduler", metavar="none|local|local:K|tcp://HOST:PORT",
                   help="where the Monte Carlo's samples run: none (this process, the default), local (a "
                        "dask LocalCluster, a worker per core), local:K (K workers), or a dask scheduler's "
                        "address; needs the distributed extra (else this process)")
    report_argument(a)
    cad_arguments(a)


def positive(text: str) -> int:
    """A number of samples: a whole number from 1 to the setting's most
    (argparse's type)."""
    from ..io.schema import NETWORK

    most = NETWORK.setting("monte_carlo_samples").range.high
    if not text.strip().isdigit() or not 1 <= int(text) <= most:
        raise argparse.ArgumentTypeError(f"expected a whole number from 1 to {most:g}, got '{text}'")
    return int(text)
