"""Benchmark: similarity WTLS on 6, 100, 1000 and 10 000 points, metronet
against the same estimator written in numpy/scipy (weighted Umeyama start,
Gauss-Newton with the point blocks eliminated, vectorised with einsum), in
the same run. Both must give the same answer; the report gives times and
ratios, and time per point to show the scaling.

    make bench            (or: python bench/transform_bench.py [--quick])
"""

from __future__ import annotations

import argparse
import json
import time
from functools import partial
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import metronet


def skew(v: np.ndarray) -> np.ndarray:
    """Batched cross-product matrices, (N, 3) -> (N, 3, 3)."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], 1)


def wtls_similarity_numpy(src, tgt, cs, ct, tol=1e-12, max_iterations=100):
    """The baseline: metronet's WTLS similarity algorithm in numpy."""
    cs_mean, ct_mean = src.mean(0), tgt.mean(0)
    x, y = src - cs_mean, tgt - ct_mean
    ws, wt = np.linalg.inv(cs), np.linalg.inv(ct)
    w = 3.0 / (np.trace(cs, axis1=1, axis2=2) + np.trace(ct, axis1=1, axis2=2))
    mx, my = (w[:, None] * x).sum(0) / w.sum(), (w[:, None] * y).sum(0) / w.sum()
    dx, dy = x - mx, y - my
    cross = np.einsum("n,ni,nj->ij", w, dy, dx) / w.sum()
    u, d, vt = np.linalg.svd(cross)
    sign = np.diag([1, 1, np.sign(np.linalg.det(u) * np.linalg.det(vt))])
    r = u @ sign @ vt
    s = np.trace(np.diag(d) @ sign) / (np.einsum("n,ni,ni->", w, dx, dx) / w.sum())
    t = my - s * r @ mx

    def true_points(r, s, t):
        m = s * r
        uu = ws + np.einsum("ji,njk,kl->nil", m, wt, m)
        rhs = np.einsum("nij,nj->ni", ws, x) + np.einsum("ji,njk,nk->ni", m, wt, y - t)
        xi = np.linalg.solve(uu, rhs[..., None])[..., 0]
        fs, ft = xi - x, xi @ m.T + t - y
        cost = np.einsum("ni,nij,nj->", fs, ws, fs) + np.einsum("ni,nij,nj->", ft, wt, ft)
        return xi, cost, uu

    xi, cost, uu = true_points(r, s, t)
    spread = np.sqrt((x**2).sum(1).mean())
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        m = s * r
        rx = xi @ r.T
        g = np.concatenate([np.broadcast_to(np.eye(3), (len(x), 3, 3)), -s * skew(rx), rx[..., None]], axis=2)
        ft = xi @ m.T + t - y
        gw = np.einsum("nji,njk->nik", g, wt)
        n = np.einsum("nij,njk->ik", gw, g)
        b = -np.einsum("nij,nj->i", gw, ft)
        c = np.einsum("nij,jk->nik", gw, m)
        n -= np.einsum("nij,nkj->ik", c, np.linalg.solve(uu, np.transpose(c, (0, 2, 1))).transpose(0, 2, 1))
        step = np.linalg.solve(n, b)
        scale = 1.0
        while True:
            r2 = Rotation.from_rotvec(scale * step[3:6]).as_matrix() @ r
            s2, t2 = s + scale * step[6], t + scale * step[0:3]
            xi2, cost2, uu2 = true_points(r2, s2, t2)
            if cost2 <= cost * (1 + 1e-12) or scale < 1e-6:
                break
            scale *= 0.5
        r, s, t, xi, cost, uu = r2, s2, t2, xi2, cost2, uu2
        size = max(np.abs(step[0:3]).max() / spread, np.abs(step[3:6]).max(), abs(step[6] / s))
        if size < tol:
            break
    return s * r, ct_mean + t - s * r @ cs_mean, cost, iterations


def problem(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    src_true = rng.uniform(-5000, 5000, (n, 3))
    r = Rotation.from_rotvec([0.02, -0.03, 0.8]).as_matrix()
    tgt_true = src_true @ (1.00002 * r).T + [1500.0, -2500.0, 30.0]
    a = rng.uniform(-1, 1, (n, 3, 3)) * 0.05
    cs = a @ a.transpose(0, 2, 1) + np.eye(3) * 2.5e-4
    a = rng.uniform(-1, 1, (n, 3, 3)) * 0.1
    ct = a @ a.transpose(0, 2, 1) + np.eye(3) * 1e-3
    src = src_true + np.einsum("nij,nj->ni", np.linalg.cholesky(cs), rng.standard_normal((n, 3)))
    tgt = tgt_true + np.einsum("nij,nj->ni", np.linalg.cholesky(ct), rng.standard_normal((n, 3)))
    return src, tgt, cs, ct


def best_time(fn, budget: float) -> float:
    """Median of repeated timings of fn(), each repetition at least ~5 ms."""
    fn()
    t0 = time.perf_counter()
    fn()
    once = time.perf_counter() - t0
    inner = max(1, int(0.005 / max(once, 1e-9)))
    reps = max(3, min(50, int(budget / max(once * inner, 1e-9))))
    samples = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner)
    return float(np.median(samples))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter timings")
    args = ap.parse_args()
    budget = 0.3 if args.quick else 2.0
    rows = []
    for n in (6, 100, 1000, 10000):
        src, tgt, cs, ct = problem(n)
        fit = metronet.fit_transform(src, tgt, source_cov=cs, target_cov=ct)
        m, t, cost, _ = wtls_similarity_numpy(src, tgt, cs, ct)
        assert np.allclose(m, fit.matrix, atol=1e-10) and np.allclose(t, fit.translation, atol=1e-6), n
        assert abs(cost - fit.cost) < 1e-8 * cost, (cost, fit.cost)
        t_metronet = best_time(partial(metronet.fit_transform, src, tgt, source_cov=cs, target_cov=ct), budget)
        t_numpy = best_time(partial(wtls_similarity_numpy, src, tgt, cs, ct), budget)
        rows.append({"points": n, "iterations": fit.iterations, "metronet_s": t_metronet, "numpy_s": t_numpy,
                     "speedup": t_numpy / t_metronet, "metronet_us_per_point": 1e6 * t_metronet / n})
    print("similarity WTLS, full 3x3 covariances on both sides; baseline: the same algorithm in numpy/scipy")
    print(f"{'points':>7} {'iter':>5} {'metronet':>12} {'numpy':>12} {'speedup':>8} {'us/point':>9}")
    for r in rows:
        print(f"{r['points']:>7} {r['iterations']:>5} {r['metronet_s'] * 1e3:>10.3f}ms {r['numpy_s'] * 1e3:>10.3f}ms "
              f"{r['speedup']:>7.1f}x {r['metronet_us_per_point']:>9.3f}")
    scaling = rows[-1]["metronet_s"] / rows[1]["metronet_s"] / (rows[-1]["points"] / rows[1]["points"])
    print(f"time(10000)/time(100) per point: {scaling:.2f} (1.0 = linear)")
    out = Path(__file__).parent / "out"
    out.mkdir(exist_ok=True)
    (out / "transform.json").write_text(json.dumps({"rows": rows, "scaling_10000_vs_100": scaling}, indent=1))


if __name__ == "__main__":
    main()
