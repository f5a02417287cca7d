"""Benchmark: the simulated rocket-sled network (1000 markers, about 3500
unknowns) adjusted with covariance by metronet, against
scipy.optimize.least_squares (trf, sparse Jacobian by grouped finite
differences) on the same problem in the same run, followed by the point
covariances from a sparse LU of J^T J; then metronet on tracks of 10x and
100x the markers (time and peak memory, each in a fresh process; the median of
several runs below a million markers; the time per marker against the 1 000
markers' timed in the same process just before and after).

The baseline is given a head start: it begins at the truth displaced by
1 mm and 1e-4 rad, where metronet begins from the readings alone (station
chaining). Both must reach the same coordinates. The scaling runs' tracks have
control every 10 km (1 mm in each axis) and the control datum, as a track
of hundreds of kilometres would; `--million` adds one of 3 000 km.

    make bench   (or: python bench/network_bench.py [--quick] [--million])
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares
from scipy.optimize._numdiff import approx_derivative
from scipy.sparse.linalg import splu
from scipy.spatial.transform import Rotation

import metronet
from metronet import _core, simulate
from metronet.io import jsonfile
from metronet.network import Network
from metronet.units import ARCSEC, DEG

HERE = Path(__file__).parent
#: The tracks of the scaling runs have control every 10 km (1 mm), as a long one would.
CONTROL_EVERY_M = 10_000.0


def load(doc) -> Network:
    path = HERE / "out" / "sled.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(jsonfile.dumps(doc))
    return metronet.load_network(path)


def arrays(doc):
    """The survey as the baseline's arrays (its own reading of the document):
    per station its instrument's one-sigma figures (distance a, b, angle in
    radians) and whether it is levelled; per observation its station, point
    and readings in radians and mm."""
    inst = {i["id"]: i for i in doc["instruments"]}
    st_index = {s["id"]: k for k, s in enumerate(doc["stations"])}
    pt_index = {p["id"]: k for k, p in enumerate(doc["points"])}
    sigma = np.array([[inst[s["instrument"]]["distance_a_mm"] / inst[s["instrument"]]["coverage_k"],
                       inst[s["instrument"]]["distance_b_ppm"] / inst[s["instrument"]]["coverage_k"],
                       inst[s["instrument"]]["angle_arcsec"] * ARCSEC / inst[s["instrument"]]["coverage_k"]]
                      for s in doc["stations"]])
    obs = doc["observations"]
    return {"levelled": np.array([bool(s["levelled"]) for s in doc["stations"]]), "sigma": sigma,
            "station": np.array([st_index[o["station"]] for o in obs]),
            "point": np.array([pt_index[o["point"]] for o in obs]),
            "values": np.array([[o["hz_deg"] * DEG, o["v_deg"] * DEG, o["sd_mm"]] for o in obs]),
            "roles": [p["role"] for p in doc["points"]]}


def vertical(t, radius):
    """metronet's local vertical frame V(t) = Ry(beta) Rx(alpha) (model.rs)."""
    p = t + np.array([0.0, 0.0, radius])
    beta = np.arctan2(p[0], p[2])
    alpha = np.arcsin(-p[1] / np.linalg.norm(p))
    # Intrinsic y then x: Ry(beta) Rx(alpha).
    return Rotation.from_euler("YX", [beta, alpha]).as_matrix()


def baseline(doc, truth, truth_stations, result):
    """The same adjustment written with numpy and scipy. Returns its points,
    its number of evaluations, its weighted sum of squares, and its own
    model's weighted sum of squares at metronet's solution (equal to
    metronet's if the two models are the same)."""
    pl = arrays(doc)
    radius, k_refr = 6371e6, 0.13
    levelled = pl["levelled"]
    inst = pl["sigma"]
    obs_s, obs_p = pl["station"], pl["point"]
    hz, v, sd = pl["values"].T
    lev_obs = levelled[obs_s]
    v = v + np.where(lev_obs, k_refr * sd * np.sin(v) / (2 * radius), 0.0)
    sigma = np.concatenate([inst[obs_s, 2], inst[obs_s, 2], inst[obs_s, 0] + inst[obs_s, 1] * 1e-6 * sd])
    npts, nst = len(pl["roles"]), len(levelled)
    markers = [i for i, r in enumerate(pl["roles"]) if r == "marker"]
    first, last = markers[0], markers[-1]
    free = np.ones((npts, 3), bool)
    free[first] = False
    free[last, 1] = False
    npar = np.where(levelled, 4, 6)
    point_cols = np.full((npts, 3), -1)
    point_cols[free] = np.arange(free.sum())
    start = free.sum() + np.concatenate([[0], np.cumsum(npar)[:-1]])
    n = free.sum() + npar.sum()

    def unpack(z):
        pts = np.zeros((npts, 3))
        pts[free] = z[:free.sum()]
        rot = np.zeros((nst, 3, 3))
        pos = np.zeros((nst, 3))
        for s in range(nst):
            q = z[start[s]:start[s] + npar[s]]
            pos[s] = q[:3]
            if levelled[s]:
                rot[s] = vertical(q[:3], radius) @ Rotation.from_euler("z", q[3]).as_matrix()
            else:
                rot[s] = Rotation.from_rotvec(q[3:6]).as_matrix()
        return pts, pos, rot

    def residuals(z):
        pts, pos, rot = unpack(z)
        x = np.einsum("nji,nj->ni", rot[obs_s], pts[obs_p] - pos[obs_s])
        p_hz = np.arctan2(x[:, 1], x[:, 0])
        p_v = np.arctan2(np.hypot(x[:, 0], x[:, 1]), x[:, 2])
        p_sd = np.linalg.norm(x, axis=1)
        dh = (hz - p_hz + np.pi) % (2 * np.pi) - np.pi
        return np.concatenate([dh, v - p_v, sd - p_sd]) / sigma

    # Sparsity: each row touches its station's parameters and its point's.
    rows, cols = [], []
    m = len(obs_s)
    for block in range(3):
        r = block * m + np.arange(m)
        for axis in range(3):
            c = point_cols[obs_p, axis]
            keep = c >= 0
            rows.append(r[keep])
            cols.append(c[keep])
        for j in range(6):
            keep = j < npar[obs_s]
            rows.append(r[keep])
            cols.append(start[obs_s][keep] + j)
    sparsity = sp.coo_matrix((np.ones(sum(len(r) for r in rows)), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(3 * m, n)).tocsr()

    rng = np.random.default_rng(0)
    z0 = np.zeros(n)
    z0[:free.sum()] = truth[free] + rng.normal(0, 1.0, free.sum())
    for s in range(nst):
        t, r = truth_stations[s]
        z0[start[s]:start[s] + 3] = t + rng.normal(0, 1.0, 3)
        if levelled[s]:
            rz = vertical(t, radius).T @ r
            z0[start[s] + 3] = math.atan2(rz[1, 0], rz[0, 0]) + 1e-4
        else:
            z0[start[s] + 3:start[s] + 6] = Rotation.from_matrix(r).as_rotvec() + 1e-4
    sol = least_squares(residuals, z0, jac_sparsity=sparsity, method="trf", x_scale="jac", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, tr_solver="lsmr")
    def point_sd(jac, fun):
        """Point standard deviations (npts, 3; 0 where held) from a sparse LU
        of J^T J solved for every point's columns."""
        jac = sp.csc_matrix(jac)
        lu = splu((jac.T @ jac).tocsc())
        cols = point_cols[point_cols >= 0]
        rhs = np.zeros((n, cols.size))
        rhs[cols, np.arange(cols.size)] = 1.0
        inverse_columns = lu.solve(rhs)
        out = np.zeros((npts, 3))
        out[point_cols >= 0] = np.sqrt(inverse_columns[cols, np.arange(cols.size)] * (fun @ fun) / (len(fun) - n))
        return out

    sd_scipy = point_sd(sol.jac, sol.fun)
    pts, _, _ = unpack(sol.x)
    z = [result.points[free]]
    stations = result.tables["stations"]
    positions = np.column_stack([stations.column(c) for c in ("x_mm", "y_mm", "z_mm")])
    for t, r, lev in zip(positions, stations.column("rotation").reshape(-1, 3, 3), levelled):
        if lev:
            rz = vertical(t, radius).T @ r
            z.append(np.concatenate([t, [math.atan2(rz[1, 0], rz[0, 0])]]))
        else:
            z.append(np.concatenate([t, Rotation.from_matrix(r).as_rotvec()]))
    z = np.concatenate(z)
    at_metronet = residuals(z)

    def check_at_metronet():
        """Untimed: the baseline model's covariance from an accurate (3-point)
        Jacobian at metronet's solution."""
        jac = approx_derivative(residuals, z, method="3-point", sparsity=sparsity)
        return point_sd(jac, at_metronet)

    return pts, sd_scipy, sol.nfev, float(sol.fun @ sol.fun), float(at_metronet @ at_metronet), check_at_metronet


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


#: Runs of each size in its process, the median taken (a million: one, about a minute).
SCALING_REPEATS = {1000: 7, 10000: 5, 100000: 3}
#: The size every other's time per marker is compared with.
BASE_MARKERS = 1000


def adjust_timed(markers: int, repeats: int):
    """The median time of `repeats` adjustments (with covariance) of the
    track of `markers`, and the last result. The survey goes to the core
    as its tables, without a file."""
    doc = simulate.rocket_sled_tables(markers=markers, seed=1, control_every_m=CONTROL_EVERY_M)
    net = _core.Network([doc[t] for t in ("instruments", "stations", "points", "observations", "scale_bars")])
    return timed(lambda: net.adjust([(k, v) for k, v in doc["settings"].items()]), repeats)


def scaling_child(markers: int) -> None:
    """Run in a fresh process: simulate, adjust with covariance (the median
    of `SCALING_REPEATS` runs), print time and peak memory; and the
    1 000-marker track's median time just before and just after, in the
    same process, its baseline (the machine's load drifts over minutes)."""
    around = []
    if markers != BASE_MARKERS:
        around.append(adjust_timed(BASE_MARKERS, SCALING_REPEATS[BASE_MARKERS])[0])
    took, core = adjust_timed(markers, SCALING_REPEATS.get(markers, 1))
    summary = core.table("summary").record()
    # VmHWM belongs to this process image; ru_maxrss would carry the
    # parent's peak across exec.
    status = Path("/proc/self/status").read_text()
    peak_mb = int(next(line for line in status.splitlines() if line.startswith("VmHWM")).split()[1]) / 1024
    if markers != BASE_MARKERS:
        around.append(adjust_timed(BASE_MARKERS, SCALING_REPEATS[BASE_MARKERS])[0])
    base = float(np.median(around)) if around else took
    print(json.dumps({"markers": markers, "seconds": took, "peak_mb": peak_mb, "unknowns": summary["unknowns"],
                      "iterations": summary["iterations"], "base_seconds": base,
                      "ratio_per_marker": took / markers / (base / BASE_MARKERS)}))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 100x track")
    ap.add_argument("--million", action="store_true", help="also the 1000x track (3 000 km; about 8 GB)")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        scaling_child(args.child)
        return
    doc = simulate.rocket_sled(markers=1000, seed=1)
    net = load(doc)
    truth = np.array([[t["x_mm"], t["y_mm"], t["z_mm"]] for t in doc["truth"]])
    t_metronet, res = timed(net.adjust, 7)
    # The truth's station poses, for the baseline's head start.
    truth_stations = [(np.array([s["x_mm"], s["y_mm"], s["z_mm"]]), np.reshape(s["rotation"], (3, 3)))
                      for s in doc["truth_stations"]]
    t_scipy, (pts, sd_scipy, nfev, scipy_cost, model_at_metronet, check) = timed(
        lambda: baseline(doc, truth, truth_stations, res), 1)
    diff = np.abs(pts - res.points).max()
    sd_metronet = np.sqrt(np.diagonal(res.point_covariance, axis1=1, axis2=2))
    held = sd_scipy == 0
    sd_diff = np.abs(sd_scipy[~held] / sd_metronet[~held] - 1).max()
    sd_check = np.abs(check()[~held] / sd_metronet[~held] - 1).max()
    print("rocket-sled network, 1000 markers, adjusted with point covariances")
    print(f"  unknowns {res.summary['unknowns']}, observations {res.summary['observations']}, "
          f"non-zeros in N {res.summary['normal_nonzeros']}, iterations {res.summary['iterations']}")
    print(f"  metronet {t_metronet * 1e3:8.1f} ms (from the readings alone)")
    print(f"  scipy    {t_scipy * 1e3:8.1f} ms (least_squares trf, sparse Jacobian, {nfev} evaluations, "
          "from near the truth)")
    print(f"  speed-up {t_scipy / t_metronet:8.1f}x; largest coordinate difference {diff:.3f} mm")
    print(f"  weighted sum of squares: metronet {res.summary['chi2']:.6f}, scipy {scipy_cost:.6f}; the baseline's "
          f"model at metronet's solution {model_at_metronet:.6f}")
    print("  (same model; scipy's finite-difference Jacobian stops short of the minimum in weakly determined "
          "directions)")
    print(f"  point standard deviations against metronet's: scipy's own (2-point Jacobian at its end point) "
          f"{sd_diff:.1e};\n    the baseline model's with a 3-point Jacobian at metronet's solution {sd_check:.1e}")
    rows = []
    sizes = [1000, 10000] + ([] if args.quick else [100000]) + ([1_000_000] if args.million else [])
    for markers in sizes:
        out = subprocess.run([sys.executable, __file__, "--child", str(markers)], capture_output=True, text=True,
                             check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    # Per marker against the 1 000's, timed in the same process just before and after (issue 17: within 1.5x).
    print(f"{'markers':>8} {'unknowns':>9} {'iter':>5} {'seconds':>9} {'peak MB':>8} {'us/marker':>10} "
          f"{'1000: us/marker':>16} {'ratio':>6}")
    for r in rows:
        print(f"{r['markers']:>8} {r['unknowns']:>9} {r['iterations']:>5} {r['seconds']:>9.3f} {r['peak_mb']:>8.0f} "
              f"{1e6 * r['seconds'] / r['markers']:>10.1f} {1e6 * r['base_seconds'] / BASE_MARKERS:>16.1f} "
              f"{r['ratio_per_marker']:>6.2f}")
    (HERE / "out").mkdir(exist_ok=True)
    (HERE / "out" / "network.json").write_text(json.dumps({
        "metronet_s": t_metronet, "scipy_s": t_scipy, "speedup": t_scipy / t_metronet,
        "max_coordinate_difference_mm": diff, "max_sd_relative_difference_scipy": sd_diff,
        "max_sd_relative_difference_3point_at_metronet": sd_check,
        "chi2_metronet": res.summary["chi2"], "chi2_scipy": scipy_cost,
        "chi2_baseline_model_at_metronet_solution": model_at_metronet,
        "scaling": rows}, indent=1))


if __name__ == "__main__":
    main()
