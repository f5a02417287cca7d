"""Plots of results (PNG, matplotlib imported only here, when asked)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional

import numpy as np


def largest_truth_error(res: Dict, truth: List[Dict]) -> float:
    t = {r["id"]: np.array([r["x_mm"], r["y_mm"], r["z_mm"]]) for r in truth}
    return max(float(np.linalg.norm(np.array([p["x_mm"], p["y_mm"], p["z_mm"]]) - t[p["id"]]))
               for p in res["points"] if p["id"] in t)


def network_plots(res: Dict, truth: Optional[List[Dict]], folder: Path) -> List[Path]:
    """Error along the track (against the truth, or the stated sigmas) and the
    distribution of normalised residuals; returns the files written."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib not installed: no plots; pip install metronet[plot])", end=" ")
        return []
    markers = [p for p in res["points"] if p["role"] == "marker"]
    x = np.array([p["x_mm"] for p in markers]) / 1000.0
    out = []
    fig, ax = plt.subplots(figsize=(9, 4))
    sd = np.array([np.sqrt(p["sx_mm"] ** 2 + p["sy_mm"] ** 2 + p["sz_mm"] ** 2) for p in markers])
    ax.plot(x, sd, label="stated 3D standard deviation")
    if truth:
        t = {r["id"]: np.array([r["x_mm"], r["y_mm"], r["z_mm"]]) for r in truth}
        err = [np.linalg.norm(np.array([p["x_mm"], p["y_mm"], p["z_mm"]]) - t[p["id"]]) for p in markers]
        ax.plot(x, err, lw=0.7, label="error against the simulation's truth")
    ax.set(xlabel="distance along the track, m", ylabel="mm", title="markers along the track")
    ax.legend()
    fig.tight_layout()
    path = folder / "error-along-track.png"
    fig.savefig(path, dpi=100)
    out.append(path)
    fig, ax = plt.subplots(figsize=(6, 4))
    w = [r[k] for r in res["observations"] for k in r if k.startswith("w_") and r[k] is not None]
    ax.hist(w, bins=60, density=True, alpha=0.7, label="normalised residuals w")
    g = np.linspace(-4, 4, 200)
    ax.plot(g, np.exp(-g * g / 2) / np.sqrt(2 * np.pi), label="N(0, 1)")
    ax.set(xlabel="w", title="residual distribution")
    ax.legend()
    fig.tight_layout()
    path = folder / "residuals.png"
    fig.savefig(path, dpi=100)
    out.append(path)
    plt.close("all")
    return out
