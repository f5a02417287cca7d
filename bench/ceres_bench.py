"""Benchmark: metronet's network adjustment against Ceres Solver (issue 17)
on the simulated rocket-sled track of 1 000, 10 000 and 100 000 markers.

Ceres solves the very problem metronet poses (metronet-core's
`network::problem`: the same start from the readings alone, the same held
coordinates, rows, values and standard deviations) with the same
observation equations and analytic Jacobians (bench/ceres/network.cc, built
against Debian's libceres-dev). Before any time is reported, Ceres's
solution must agree with metronet's to 1e-4 mm in every coordinate, plus
1e-4 of the coordinate's sigma (at 100 000 markers the track's weakest
coordinates have sigmas near a metre; there Ceres at its default tolerance
stops 0.007 mm, 2e-5 sigma, from its own tightly converged solution, and
metronet 1e-4 mm, 2e-7 sigma); how far
metronet's default stopping rule leaves it from Ceres's tightly converged
solution is printed in units of each coordinate's sigma (the rule promises
1e-3).

Timed: metronet's whole adjustment (initial values, solve, covariances of
every point and station, redundancy numbers, w and MDBs) against Ceres's
`Solve` alone (from metronet's start, no covariance): each linear solver
Ceres offers for the problem, at the loosest function tolerance from
Ceres's default 1e-6 down that agrees to 1e-4 mm, tried once and the
fastest kept; then paired runs, metronet and Ceres in turn, reported as
medians with their spread. The reference for the sigma check is Ceres at
function tolerance 1e-14.
Both use the machine's cores (Ceres num_threads; metronet linearises on
them).

    make bench   (or: python bench/ceres_bench.py [--quick] [--repeats N])
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from metronet import _core, simulate

HERE = Path(__file__).parent
OUT = HERE / "out"
BINARY = OUT / "ceres_network"
SOURCE = HERE / "ceres" / "network.cc"
# Dense Schur forms the reduced system of all station parameters densely:
# tried while that stays small. (ITERATIVE_SCHUR was tried and left out: 1 s
# at 1 000 markers, and at 10 000 it had not converged within 200 iterations.)
SOLVERS = ("SPARSE_SCHUR", "SPARSE_NORMAL_CHOLESKY", "DENSE_SCHUR")
DENSE_LIMIT = 2000


def build() -> bool:
    """Build the comparator if Ceres's headers are installed (Debian's
    libceres-dev); False if they are not."""
    if not Path("/usr/include/ceres/ceres.h").exists() or shutil.which("g++") is None:
        return False
    if not BINARY.exists() or BINARY.stat().st_mtime < SOURCE.stat().st_mtime:
        OUT.mkdir(exist_ok=True)
        subprocess.run(["g++", "-O3", "-DNDEBUG", "-std=c++17", "-I/usr/include/eigen3", str(SOURCE), "-o",
                        str(BINARY), "-lceres", "-lglog"], check=True)
    return True


def write_problem(net: _core.Network, settings: dict, path: Path) -> None:
    """metronet's problem as the comparator's text input."""
    points, stations, rows, earth = net.problem(list(settings.items()))
    xyz = points.column("xyz")
    held = points.column("held")
    with path.open("w") as f:
        f.write(f"earth {earth.record()['radius_mm']!r}\n")
        f.write(f"points {len(points)}\n")
        for x, h in zip(xyz, held):
            f.write(" ".join(repr(float(v)) for v in x) + " " + " ".join(str(int(v)) for v in h) + "\n")
        f.write(f"stations {len(stations)}\n")
        if any(stations.column("free_scale")):
            raise SystemExit("ceres_bench: the comparator does not model a station's free scale")
        for lev, t, kappa, rot in zip(stations.column("levelled"), stations.column("t"), stations.column("kappa"),
                                      stations.column("rotation")):
            f.write(f"{int(lev)} " + " ".join(repr(float(v)) for v in (*t, kappa, *rot)) + "\n")
        f.write(f"rows {len(rows)}\n")
        for kind, a, b, comp, value, sigma in zip(*(rows.column(c) for c in
                                                    ("kind", "a", "b", "component", "value", "sigma"))):
            f.write(f"{kind} {a} {b} {comp} {float(value)!r} {float(sigma)!r}\n")


TOLERANCES = (1e-6, 1e-8, 1e-10, 1e-12, 1e-14)
# Levenberg-Marquardt's initial trust region: Ceres's default, and so wide
# that the first steps are Gauss-Newton's (fastest here).
RADII = (1e4, 1e16)


def ceres(problem: Path, config: tuple[str, float, float]) -> tuple[dict, np.ndarray]:
    solver, radius, tolerance = config
    solution = problem.with_suffix(f".{solver}.txt")
    out = subprocess.run([str(BINARY), str(problem), str(solution), solver, str(os.cpu_count() or 1),
                          repr(tolerance), repr(radius)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1]), np.loadtxt(solution).reshape(-1, 3)


def agree(a: np.ndarray, b: np.ndarray, sd: np.ndarray) -> bool:
    """Every coordinate within 1e-4 mm + 1e-4 of its sigma."""
    return bool((np.abs(a - b) <= 1e-4 + 1e-4 * sd).all())


def label(config: tuple[str, float, float]) -> str:
    """solver/initial trust region/function tolerance"""
    return f"{config[0]}/{config[1]:.0e}/{config[2]:.0e}"


def metronet_adjust(net: _core.Network, settings: dict):
    t0 = time.perf_counter()
    core = net.adjust(list(settings.items()))
    took = time.perf_counter() - t0
    pts = core.table("points")
    xyz = np.column_stack([pts.column(c) for c in ("x_mm", "y_mm", "z_mm")])
    sd = np.column_stack([pts.column(c) for c in ("sx_mm", "sy_mm", "sz_mm")])
    return took, xyz, sd, core.table("summary").record()


def compare(markers: int, repeats: int) -> dict:
    doc = simulate.rocket_sled_tables(markers=markers, seed=1)
    net = _core.Network([doc[t] for t in ("instruments", "stations", "points", "observations", "scale_bars")])
    settings = doc["settings"]
    problem = OUT / f"ceres_{markers}.txt"
    write_problem(net, settings, problem)
    _, xyz, sd, summary = metronet_adjust(net, settings)
    stations = len(net.station_ids)
    tried = {}
    for solver in SOLVERS:
        if solver == "DENSE_SCHUR" and 6 * stations > DENSE_LIMIT:
            continue
        for radius in RADII:
            for tolerance in TOLERANCES:
                info, solution = ceres(problem, (solver, radius, tolerance))
                diff = float(np.abs(solution - xyz).max())
                if info["usable"] and agree(solution, xyz, sd):
                    tried[solver, radius, tolerance] = info
                    break
            else:
                print(f"  Ceres {solver}, trust region {radius:.0e}: {info['termination']}, {diff:.2e} mm from "
                      "metronet: not timed")
    if not tried:
        raise SystemExit(f"ceres_bench: no Ceres solver agreed with metronet (1e-4 mm + 1e-4 sigma) at {markers} "
                         "markers")
    best = min(tried, key=lambda c: tried[c]["seconds"])
    info = tried[best]
    reference = ceres(problem, (best[0], best[1], 1e-14))[1]
    held = sd == 0
    off = float((np.abs(reference - xyz)[~held] / sd[~held]).max())
    pairs = []
    for _ in range(repeats):
        t_m = metronet_adjust(net, settings)[0]
        t_c = ceres(problem, best)[0]["seconds"]
        pairs.append((t_m, t_c))
    pairs = np.array(pairs)
    ratio = pairs[:, 0] / pairs[:, 1]
    return {"markers": markers, "unknowns": summary["unknowns"], "iterations": summary["iterations"],
            "ceres_solver": label(best), "ceres_iterations": info["iterations"],
            "ceres_tried": {label(c): round(v["seconds"], 4) for c, v in tried.items()},
            "metronet_s": float(np.median(pairs[:, 0])), "ceres_s": float(np.median(pairs[:, 1])),
            "ratio": float(np.median(ratio)), "ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()),
            "largest_difference_mm": float(np.abs(reference - xyz).max()), "off_in_sigma": off,
            "chi2_metronet": summary["chi2"], "chi2_ceres": info["cost"]}


def main() -> None:
    sys.stdout.reconfigure(line_buffering=True)
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="1 000 and 10 000 markers only")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--markers", type=int, nargs="*")
    args = ap.parse_args()
    if not build():
        print("ceres_bench: Ceres Solver is not installed (apt-get install libceres-dev); skipped")
        return
    sizes = args.markers or ([1000, 10_000] if args.quick else [1000, 10_000, 100_000])
    print("metronet adjust (with covariances and reliability) against Ceres's best solve alone, "
          f"same problem and start, {os.cpu_count()} threads each; medians of {args.repeats} paired runs")
    print(f"{'markers':>8} {'unknowns':>9} {'metronet':>10} {'it':>3} {'Ceres':>10} {'it':>3} "
          f"{'Ceres solver/radius/tol':>34} {'ratio (range)':>20} {'us/marker':>9} {'|d| mm':>8} {'d/sigma':>8}")
    for m in sizes:
        r = compare(m, args.repeats if m < 100_000 else max(1, min(args.repeats, 3)))
        print(f"{r['markers']:>8} {r['unknowns']:>9} {r['metronet_s'] * 1e3:>8.1f}ms {r['iterations']:>3} "
              f"{r['ceres_s'] * 1e3:>8.1f}ms {r['ceres_iterations']:>3} {r['ceres_solver']:>34} "
              f"{r['ratio']:>7.2f} ({r['ratio_min']:.2f}-{r['ratio_max']:.2f}) "
              f"{r['metronet_s'] / m * 1e6:>9.1f} {r['largest_difference_mm']:>8.1e} {r['off_in_sigma']:>8.1e}")
        print(f"{'':>8} Ceres solvers tried once: {r['ceres_tried']}; chi2 metronet {r['chi2_metronet']:.6f}, "
              f"Ceres {r['chi2_ceres']:.6f}")
        sys.stdout.flush()
    print("ratio: metronet's time over Ceres's (below 1: metronet faster); d/sigma: metronet's default "
          "stopping point from Ceres's tightly converged solution, in each coordinate's sigma")


if __name__ == "__main__":
    main()
