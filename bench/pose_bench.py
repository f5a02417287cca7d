"""Benchmark: 1 000 000 laser-target poses with their uncertainties
(pitch and roll, eq. 1; yaw, eq. 8; roll and yaw standard deviations,
eqs. 9, 10) by metronet, against the same formulas written in numpy, in the
same run; and the Monte Carlo of one pose with 1 000 000 samples.

    make bench   (or: python bench/pose_bench.py)
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from metronet import target

D = math.pi / 180
N = 1_000_000


def numpy_poses(theta, mu, nu, incl_x, incl_y, da, s_incl, s_mu, s_nu):
    """eqs. (1), (8), (9), (10) in numpy."""
    beta = incl_y
    gamma = np.arcsin(np.sin(incl_x) / np.cos(beta))
    a, b = np.tan(mu + da), np.tan(nu)
    sb, cb, sg, cg = np.sin(beta), np.cos(beta), np.sin(gamma), np.cos(gamma)
    x0 = cg * a + sg * b
    y0 = cb + sb * (sg * a - cg * b)
    yaw = theta + np.arctan2(x0, y0)
    r2 = x0 * x0 + y0 * y0
    dg = (y0 * (-sg * a + cg * b) - x0 * sb * x0) / r2
    db = (-x0 * (-sb + cb * (sg * a - cg * b))) / r2
    dm = (y0 * cg * (1 + a * a) - x0 * sb * sg * (1 + a * a)) / r2
    dn = (y0 * sg * (1 + b * b) + x0 * sb * cg * (1 + b * b)) / r2
    s_roll = s_incl * np.hypot(np.cos(incl_x) / (cb * cg), np.tan(beta) * np.tan(gamma))
    s_yaw = np.sqrt((dg * s_roll) ** 2 + (db * s_incl) ** 2 + (dm * s_mu) ** 2 + (dn * s_nu) ** 2)
    return yaw, beta, gamma, s_yaw, s_roll


def metronet_poses(theta, mu, nu, incl_x, incl_y, da, s_incl, s_mu, s_nu):
    p = target.poses(theta, mu, nu, incl_x, incl_y, s_incl=s_incl, s_mu=s_mu, s_nu=s_nu, delta_alpha=da)
    return p["yaw"], p["pitch"], p["roll"], p["s_yaw"], p["s_roll"]


def paired(fast, baseline, *args, repeats=15):
    """Both functions called in turn, `repeats` times, after one untimed call
    each (which loads the kernels and touches the memory): the median time
    of each, the median of the pairs' ratios (robust to the machine's load
    changing during the run), the ratios' spread, and the outputs."""
    out_f, out_b = fast(*args), baseline(*args)
    t_f, t_b = [], []
    for _ in range(repeats):
        for fn, times in ((fast, t_f), (baseline, t_b)):
            t0 = time.perf_counter()
            fn(*args)
            times.append(time.perf_counter() - t0)
    ratios = np.array(t_b) / np.array(t_f)
    return (float(np.median(t_f)), float(np.median(t_b)), float(np.median(ratios)),
            (float(ratios.min()), float(ratios.max())), out_f, out_b)


def main():
    rng = np.random.default_rng(1)
    args = (rng.uniform(-3, 3, N), rng.uniform(-8, 8, N) * D, rng.uniform(-8, 8, N) * D,
            rng.uniform(-12, 12, N) * D, rng.uniform(-12, 12, N) * D, np.full(N, 0.3 * D),
            np.full(N, 0.005 * D), np.full(N, 0.01 * D), np.full(N, 0.01 * D))
    t_m, t_n, speedup, (low, high), out_m, out_n = paired(metronet_poses, numpy_poses, *args)
    worst = max(float(np.abs(a - b).max()) for a, b in zip(out_m, out_n))
    print(f"{N:,} poses with uncertainties (eqs. 1, 8, 9, 10); metronet's trigonometry: {target.trig_kernels()}")
    print(f"  metronet {t_m * 1e3:8.1f} ms   numpy {t_n * 1e3:8.1f} ms   speed-up {speedup:5.1f}x "
          f"(median of 15 pairs; {low:.1f}-{high:.1f}x)   largest difference {worst:.1e} rad")
    t0 = time.perf_counter()
    mc = target.monte_carlo(0.0, 5 * D, 5 * D, math.asin(math.cos(10 * D) * math.sin(10 * D)), 10 * D,
                            s_incl=0.005 * D, s_mu=0.01 * D, s_nu=0.01 * D, samples=N, seed=1)
    t_mc = time.perf_counter() - t0
    print(f"  Monte Carlo of one pose, {N:,} samples: {t_mc * 1e3:.1f} ms (yaw sd {mc['yaw'] / D:.6f} deg)")
    out = Path(__file__).parent / "out"
    out.mkdir(exist_ok=True)
    (out / "pose.json").write_text(json.dumps({"metronet_s": t_m, "numpy_s": t_n, "speedup": speedup,
                                               "speedup_range": [low, high],
                                               "max_difference_rad": worst, "monte_carlo_s": t_mc,
                                               "kernels": target.trig_kernels()}, indent=1))


if __name__ == "__main__":
    main()
