"""The report's figures (matplotlib, the `plot` extra, imported when a
report is asked for): each function returns a figure and its caption."""

from __future__ import annotations

import math
from typing import Any, Sequence, Tuple

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def along_track(chainage: Any) -> Tuple[Any, str]:
    """The markers' standard deviations against chainage, as markers (a
    line would join points that are not neighbours)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.8))
    x = np.asarray(chainage.column("chainage_m"), float)
    for name, colour in (("sx_mm", "tab:red"), ("sy_mm", "tab:green"), ("sz_mm", "tab:blue")):
        sd = np.asarray(chainage.column(name), float)
        if not np.all(np.isnan(sd)):  # (a plan network has no sz)
            ax.plot(x, sd, ".", ms=3, color=colour, label=name[:2])
    ax.set(xlabel="chainage, m", ylabel="standard deviation, mm")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", ncol=3)
    fig.tight_layout()
    return fig, ("Standard deviations of the markers (role marker) by chainage: the distance along the line their "
                 "positions lie closest to, from the first.")


def nice(x: float) -> float:
    """The largest of 1, 2 and 5 times a power of ten not above x > 0."""
    power = 10.0 ** math.floor(math.log10(x))
    return max(m * power for m in (1, 2, 5) if m * power <= x * (1 + 1e-12))


def plan(points: Any, stations: Any, confidence: float, observations: Any = None) -> Tuple[Any, str]:
    """A plan view (x, y, m): every point's confidence ellipsoid seen from
    above (its outline projected on the plane), magnified by a round
    factor so the largest spans about 3 % of the network, with a scale bar
    in true millimetres; stations as triangles; with `observations` that
    have them, each reading's residual vector from its point (where the
    reading puts it), magnified as the ellipses. Coordinates only (no
    ellipsoids: covariance = none): the points and the residual vectors,
    magnified so the largest spans about 3 %."""
    plt = _pyplot()
    from matplotlib.collections import EllipseCollection
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    xyz = np.column_stack([np.asarray(points.column(f"{a}_mm"), float) for a in "xyz"]) / 1000.0
    ellipses = "ellipsoid_mm" in points.columns
    vectors = residual_vectors(points, observations, xyz)
    if ellipses:
        major, minor, angle = shadows(np.asarray(points.column("ellipsoid_mm"), float),
                                      np.asarray(points.column("ellipsoid_axes"), float))
        largest = float(major.max()) if len(major) else 0.0
    else:
        largest = float(np.hypot(*vectors[1].T).max()) if vectors is not None else 0.0
    station_xy = np.column_stack([np.asarray(stations.column(f"{a}_mm"), float) for a in "xy"]) / 1000.0
    every = np.vstack([xyz[:, :2], station_xy]) if len(station_xy) else xyz[:, :2]
    span = np.ptp(every, axis=0) if len(every) > 1 else np.ones(2)
    extent = float(span.max())
    scale = nice(0.03 * extent * 1000.0 / largest) if largest > 0 and extent > 0 else 1.0
    # As tall as the network is deep, within reason (a track is a strip).
    height = float(np.clip(9.0 * (span[1] + 0.1 * extent) / max(span[0], 1e-9), 2.8, 8.0))
    fig, ax = plt.subplots(figsize=(10, height))
    if ellipses:
        ax.add_collection(EllipseCollection(2 * major * scale / 1000.0, 2 * minor * scale / 1000.0, angle,
                                            units="xy", offsets=xyz[:, :2], offset_transform=ax.transData,
                                            facecolors="none", edgecolors="tab:blue", linewidths=0.6))
    ax.plot(xyz[:, 0], xyz[:, 1], ".", ms=1.5 if ellipses else 3.0, color="0.3")
    if vectors is not None:
        at, v = vectors
        ax.quiver(at[:, 0], at[:, 1], v[:, 0] * scale / 1000.0, v[:, 1] * scale / 1000.0, angles="xy",
                  scale_units="xy", scale=1.0, width=0.0015, color="tab:red", label="residual vectors")
    if len(station_xy):
        ax.plot(station_xy[:, 0], station_xy[:, 1], "^", ms=6, color="tab:orange", label="stations")
    if len(station_xy) or vectors is not None:
        ax.legend(loc="upper right")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set(xlabel="x, m", ylabel="y, m")
    ax.grid(alpha=0.3)
    magnified = "ellipses" if ellipses else "vectors"
    if largest > 0:
        bar_mm = nice(largest)
        ax.add_artist(AnchoredSizeBar(ax.transData, bar_mm * scale / 1000.0, f"{bar_mm:g} mm "
                                      f"({magnified} x {scale:g})", "lower left", frameon=True, size_vertical=0))
    fig.tight_layout()
    shown = ("; in red each reading's residual vector from its point (where the reading puts the point), "
             f"magnified {'as the ellipses' if ellipses else f'{scale:g} times'}" if vectors is not None else "")
    if ellipses:
        return fig, (f"Plan view: each point's {confidence:.0%} confidence ellipsoid seen from above, magnified "
                     f"{scale:g} times (the bar is the length in true millimetres); stations as triangles{shown}.")
    return fig, (f"Plan view: the points (coordinates only: no confidence ellipsoids, covariance = none); stations "
                 f"as triangles{shown}{' (the bar is the length in true millimetres)' if largest > 0 else ''}.")


def residual_vectors(points: Any, observations: Any, xyz: np.ndarray) -> Any:
    """Where each reading's residual vector starts (its point, m) and its x
    and y, mm; None without them (a pre-analysis)."""
    if observations is None or "vector_x_mm" not in observations.columns or not len(observations):
        return None
    where = {p: i for i, p in enumerate(points.column("id"))}
    v = np.column_stack([np.asarray(observations.column(f"vector_{a}_mm"), float) for a in "xy"])
    at = xyz[[where[p] for p in observations.column("point")], :2]
    keep = np.all(np.isfinite(v), axis=1)
    return (at[keep], v[keep]) if keep.any() else None


def shadows(semi_mm: np.ndarray, axes: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The outlines seen from above of ellipsoids with semi-axes `semi_mm`
    (n, 3) along the rows of `axes` (n, 9, row k the direction of semi-axis
    k): the ellipses' semi-major and semi-minor axes, mm, and the major
    axis's angle from x, degrees. The ellipsoid is x^T M^-1 x = 1 with M =
    sum_k a_k^2 d_k d_k^T; its shadow on the plane is the ellipse of M's xy
    block (the marginal of a covariance)."""
    semi = semi_mm.reshape(-1, 3)
    d = axes.reshape(-1, 3, 3)
    m = np.einsum("nk,nki,nkj->nij", semi**2, d, d)[:, :2, :2]
    values, vectors = np.linalg.eigh(m)
    major, minor = np.sqrt(np.clip(values[:, 1], 0, None)), np.sqrt(np.clip(values[:, 0], 0, None))
    return major, minor, np.degrees(np.arctan2(vectors[:, 1, 1], vectors[:, 0, 1]))


def histogram(table: Any) -> Tuple[Any, str]:
    """The normalised residuals' counts against the counts N(0, 1) gives."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    w = np.asarray(table.column("w"), float)
    ax.bar(w, np.asarray(table.column("count"), float), width=0.25, alpha=0.7, label="normalised residuals w")
    ax.plot(w, np.asarray(table.column("expected"), float), color="tab:red", label="N(0, 1)")
    ax.set(xlabel="w", ylabel="count")
    ax.legend()
    fig.tight_layout()
    return fig, "Distribution of the normalised residuals w against the standard normal (bins of 0.25)."


def residuals_per_point(ids: Sequence[str], residual: np.ndarray, side: str) -> Tuple[Any, str]:
    """A transformation's residuals, point by point, x, y and z side by side."""
    plt = _pyplot()
    n = len(ids)
    fig, ax = plt.subplots(figsize=(max(6, min(14, 0.45 * n + 2)), 3.8))
    k = np.arange(n)
    for j, (axis, colour) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        ax.bar(k + (j - 1) * 0.27, residual[:, j], width=0.27, color=colour, label=axis)
    ax.set_xticks(k, list(ids), rotation=90 if n > 12 else 0, fontsize=8)
    ax.axhline(0, color="0.3", lw=0.6)
    ax.set(ylabel="residual, mm")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(ncol=3)
    fig.tight_layout()
    return fig, f"Residuals of the {side} points (measured minus adjusted), per point and axis."


def attitude(bands: Any) -> Tuple[Any, str]:
    """Yaw, pitch and roll along the readings between their 95 % bands
    (the table of `documents.pose.bands`)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 6.5), sharex=True)
    k = np.asarray(bands.column("reading"), float)
    for ax, name in zip(axes, ("yaw", "pitch", "roll")):
        low, high = (np.asarray(bands.column(f"{name}_{side}_deg"), float) for side in ("low", "high"))
        ax.fill_between(k, low, high, color="tab:blue", alpha=0.25, label="95 %")
        ax.plot(k, np.asarray(bands.column(f"{name}_deg"), float), ".-", ms=3, lw=0.8, color="tab:blue", label=name)
        ax.set_ylabel(f"{name}, deg")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncol=2)
    axes[-1].set_xlabel("reading (in the order of the document)")
    fig.tight_layout()
    return fig, "Yaw, pitch and roll of each reading with its 95 % band (1.96 standard deviations either side)."
