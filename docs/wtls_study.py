"""[LiZhaoLin2015]'s simulation, reproduced over many trials: six points in
a 10 m^3 volume (Table 1), two tracker stations, ten readings per point,
fitted by LS, WLS and WTLS for the affine model (the paper's S) and the
similarity model. Reported: the distribution of sigma0 (the paper's
figure), and what matters more, the parameter and point errors against the
known truth, and how often WTLS beats WLS, under three noise conditions.

    python docs/wtls_study.py [--trials 2000]

writes docs/wtls-study.png and the results section of docs/wtls-study.md.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

import metronet

HERE = Path(__file__).parent

# [LiZhaoLin2015] Table 1 (mm), station A coordinates; and the simulation's
# rotation (printed to 6 decimals, made exactly orthonormal here) and
# translation T = -T0 (the sign note in PAPERS.md part C).
TABLE1_A = np.array([
    [-835.6096, -4201.3058, 1448.4090], [7.8882, -4188.4910, 3184.8787], [334.8346, -4123.6698, -405.8641],
    [-3695.4548, 2071.2475, -2410.7936], [-1793.1513, -877.5948, -1839.0218], [-2697.0803, -4147.5990, -4234.6223],
])
R_PRINTED = np.array([[0.716882, -0.697192, 0.001681], [0.697191, 0.716871, -0.004548],
                      [0.001966, 0.004432, 0.999988]])
T_TRUE = -np.array([-1707.886513, 2624.108865, 17.755234])
READINGS = 10


def nearest_rotation(m):
    u, _, vt = np.linalg.svd(m)
    return u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt


R_TRUE = nearest_rotation(R_PRINTED)
TABLE1_B = TABLE1_A @ R_TRUE.T + T_TRUE
# Check points: a 3x3x3 grid over the box of the common points, where the
# transformation is used.
_lo, _hi = TABLE1_A.min(0), TABLE1_A.max(0)
CHECK = np.stack(np.meshgrid(*[np.linspace(a, b, 3) for a, b in zip(_lo, _hi)]), -1).reshape(-1, 3)


def isotropic(sigma_reading):
    def cov(points):
        return np.tile(np.eye(3) * sigma_reading**2 / READINGS, (len(points), 1, 1))
    return cov


def tracker(points):
    """A laser tracker at its frame's origin: radial (distance) and
    transverse (angle) standard deviations of one reading, from the AT500
    MPEs (10 um + 0.3 um/m; 15 um + 6 um/m) taken as k = 2, so the
    covariance is elongated across the line of sight."""
    d = np.linalg.norm(points, axis=1)
    u = points / d[:, None]
    s_r = (0.010 + 0.3e-6 * d) / 2
    s_t = (0.015 + 6e-6 * d) / 2
    uu = np.einsum("ni,nj->nij", u, u)
    return (s_r[:, None, None] ** 2 * uu + s_t[:, None, None] ** 2 * (np.eye(3) - uu)) / READINGS


def uneven(sigmas):
    """Isotropic, with a standard deviation of one reading per point: some
    points were hard to see from this station."""
    def cov(points):
        return np.array([np.eye(3) * s**2 / READINGS for s in sigmas])
    return cov


CONDITIONS = {
    "paper: 0.1 mm both frames": (isotropic(0.1), isotropic(0.1)),
    "source 3x noisier": (isotropic(0.3), isotropic(0.1)),
    "tracker model, anisotropic": (tracker, tracker),
    "uneven source (0.02-0.5 mm)": (uneven([0.02, 0.5, 0.05, 0.3, 0.02, 0.4]), isotropic(0.05)),
}


SHORT = dict(zip(CONDITIONS, ("paper", "source 3x", "tracker", "uneven")))


def sample(rng, points, cov):
    return points + np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.standard_normal(points.shape))


def rotation_angle_arcsec(a, b):
    c = (np.trace(a.T @ b) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1))) * 3600


def trial(rng, cov_src, cov_tgt, model):
    # Each tracker stands at the origin of its own frame.
    cs, ct = cov_src(TABLE1_A), cov_tgt(TABLE1_B)
    src, tgt = sample(rng, TABLE1_A, cs), sample(rng, TABLE1_B, ct)
    truth = CHECK @ R_TRUE.T + T_TRUE
    out = {}
    for method in ("ls", "wls", "wtls"):
        fit = metronet.fit_transform(src, tgt, model=model, method=method, source_cov=cs, target_cov=ct)
        mapped, mapped_cov = fit.apply(CHECK)
        err = np.linalg.norm(mapped - truth, axis=1)
        s0 = fit.sigma0
        out[method] = {
            "sigma0": s0,
            "point_rms_mm": float(np.sqrt((err**2).mean())),
            # the uncertainty the fit states for the check points: as returned
            # (scaled by sigma0^2), and a priori (the weights taken as true)
            "stated_rms_mm": float(np.sqrt(np.trace(mapped_cov, axis1=1, axis2=2).mean())),
            "apriori_rms_mm": float(np.sqrt(np.trace(mapped_cov, axis1=1, axis2=2).mean()) / s0),
            "matrix_err": float(np.linalg.norm(fit.matrix - R_TRUE)),
            "t_err_mm": float(np.linalg.norm(fit.translation - T_TRUE)),
            "rot_err_arcsec": rotation_angle_arcsec(fit.rotation, R_TRUE) if fit.rotation is not None else np.nan,
            "scale_err_ppm": (fit.scale - 1) * 1e6,
        }
    if model == "affine":
        paper = metronet.fit_affine_indirect(src, tgt, cs, ct)
        wtls = metronet.fit_transform(src, tgt, model="affine", method="wtls", source_cov=cs, target_cov=ct)
        out["paper_vs_wtls_matrix"] = float(np.abs(paper.matrix - wtls.matrix).max())
    return out


def run(trials, seed=2015):
    rng = np.random.default_rng(seed)
    results = {}
    for name, (cs, ct) in CONDITIONS.items():
        for model in ("affine", "similarity"):
            results[name, model] = [trial(rng, cs, ct, model) for _ in range(trials)]
    return results


def summarise(results):
    rows = []
    for (cond, model), runs in results.items():
        for method in ("ls", "wls", "wtls"):
            v = lambda k: np.array([r[method][k] for r in runs], dtype=float)  # noqa: B023, E731
            rows.append({
                "condition": cond, "model": model, "method": method,
                "sigma0_mean": v("sigma0").mean(), "sigma0_sd": v("sigma0").std(ddof=1),
                "point_rms_um": 1e3 * np.sqrt((v("point_rms_mm") ** 2).mean()),
                "stated_um": 1e3 * np.sqrt((v("stated_rms_mm") ** 2).mean()),
                "apriori_um": 1e3 * np.sqrt((v("apriori_rms_mm") ** 2).mean()),
                "t_err_um": 1e3 * np.sqrt((v("t_err_mm") ** 2).mean()),
                "rot_err_arcsec": np.sqrt((v("rot_err_arcsec") ** 2).mean()),
                "wins_vs_wls": np.mean(v("point_rms_mm") < np.array([r["wls"]["point_rms_mm"] for r in runs])),
            })
        if model == "affine":
            rows[-1]["paper_vs_wtls"] = max(r["paper_vs_wtls_matrix"] for r in runs)
    return rows


def table(rows, trials):
    head = ("| condition | model | method | sigma0 mean (sd) | check-point error, um rms | stated (a posteriori) | "
            "stated (a priori) | T error, um rms | rotation error, arcsec rms | trials with point error below WLS's |")
    lines = [f"Results of `python docs/wtls_study.py --trials {trials}` ({trials} trials per condition and model).",
             "", head, "|" + "---|" * 10]
    for r in rows:
        rot = "-" if np.isnan(r["rot_err_arcsec"]) else f"{r['rot_err_arcsec']:.2f}"
        wins = "-" if r["method"] == "wls" else f"{100 * r['wins_vs_wls']:.0f} %"
        lines.append(f"| {r['condition']} | {r['model']} | {r['method']} | {r['sigma0_mean']:.3f} "
                     f"({r['sigma0_sd']:.3f}) | {r['point_rms_um']:.2f} | {r['stated_um']:.2f} | "
                     f"{r['apriori_um']:.2f} | {r['t_err_um']:.2f} | {rot} | {wins} |")
    worst = max(r.get("paper_vs_wtls", 0.0) for r in rows)
    lines += ["", f"The paper's indirect iteration (eqs. 5-8) and metronet's WTLS agree in every affine trial: "
                  f"largest difference of a matrix term {worst:.1e}."]
    return "\n".join(lines)


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    runs = results["paper: 0.1 mm both frames", "affine"]
    for method, colour in (("wls", "tab:orange"), ("wtls", "tab:blue")):
        axes[0].hist([r[method]["sigma0"] for r in runs], bins=40, alpha=0.6, color=colour, label=method.upper())
    axes[0].set(title="sigma0, affine, paper's noise (paper Table 5)", xlabel="sigma0", ylabel="trials")
    axes[0].legend()
    labels, data = [], []
    for cond in CONDITIONS:
        for method in ("wls", "wtls"):
            labels.append(f"{SHORT[cond]}\n{method}")
            data.append([1e3 * r[method]["point_rms_mm"] for r in results[cond, "similarity"]])
    axes[1].boxplot(data, showfliers=False)
    axes[1].set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
    axes[1].set(title="check-point error against truth, similarity", ylabel="um rms")
    runs = results["uneven source (0.02-0.5 mm)", "similarity"]
    wls = [1e3 * r["wls"]["point_rms_mm"] for r in runs]
    wtls = [1e3 * r["wtls"]["point_rms_mm"] for r in runs]
    axes[2].scatter(wls, wtls, s=4, alpha=0.5)
    lim = max(max(wls), max(wtls))
    axes[2].plot([0, lim], [0, lim], "k--", lw=1)
    axes[2].set(title="uneven source noise: WTLS vs WLS per trial", xlabel="WLS error, um rms",
                ylabel="WTLS error, um rms")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=2000)
    args = ap.parse_args()
    results = run(args.trials)
    text = table(summarise(results), args.trials)
    print(text)
    plot(results, HERE / "wtls-study.png")
    doc = HERE / "wtls-study.md"
    body = doc.read_text()
    body = re.sub(r"<!-- results -->.*<!-- /results -->", f"<!-- results -->\n{text}\n<!-- /results -->", body,
                  flags=re.S)
    doc.write_text(body)


if __name__ == "__main__":
    main()
