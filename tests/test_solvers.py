"""The least-squares problem an adjustment solves, handed to other solvers
(metronet-core's network::problem): an independent evaluation of its rows
at metronet's solution gives metronet's chi-square, and Ceres Solver
(bench/ceres/network.cc, Debian's libceres-dev) solving it from the same
start reaches metronet's solution."""

import sys
from pathlib import Path

import numpy as np
import pytest

from metronet import _core, simulate

BENCH = Path(__file__).resolve().parents[1] / "bench"


def sled(markers):
    doc = simulate.rocket_sled_tables(markers=markers, seed=4)
    net = _core.Network([doc[t] for t in ("instruments", "stations", "points", "observations", "scale_bars")])
    return net, list(doc["settings"].items())


def solution(core):
    pts = core.table("points")
    xyz = np.column_stack([pts.column(c) for c in ("x_mm", "y_mm", "z_mm")])
    sd = np.column_stack([pts.column(c) for c in ("sx_mm", "sy_mm", "sz_mm")])
    return xyz, sd


def chi2(rows, xyz, t, rotation, scale):
    """The weighted sum of squares of the problem's rows at these points and
    station poses (X = s R x + t), written out here from the data model."""
    kind, a, b, comp = (np.asarray(rows.column(c)) for c in ("kind", "a", "b", "component"))
    value, sigma = np.asarray(rows.column("value")), np.asarray(rows.column("sigma"))
    res = np.empty(len(kind))
    reading = kind == "reading"
    s, p = a[reading], b[reading]
    x = np.einsum("nji,nj->ni", rotation[s], xyz[p] - t[s]) / scale[s, None]
    predicted = {"hz": np.arctan2(x[:, 1], x[:, 0]), "v": np.arctan2(np.hypot(x[:, 0], x[:, 1]), x[:, 2]),
                 "sd": np.linalg.norm(x, axis=1), "x": x[:, 0], "y": x[:, 1], "z": x[:, 2]}
    c = comp[reading]
    pred = np.select([c == k for k in predicted], list(predicted.values()), np.nan)
    r = value[reading] - pred
    res[reading] = np.where(c == "hz", (r + np.pi) % (2 * np.pi) - np.pi, r)
    bar = kind == "bar"
    res[bar] = value[bar] - np.linalg.norm(xyz[b[bar]] - xyz[a[bar]], axis=1)
    control = kind == "control"
    axis = np.searchsorted(["x", "y", "z"], comp[control])
    res[control] = value[control] - xyz[a[control], axis]
    return float(np.sum((res / sigma) ** 2))


def test_the_problem_is_what_adjust_solves():
    net, settings = sled(120)
    points, stations, rows, earth = net.problem(settings)
    core = net.adjust(settings)
    summary = core.table("summary").record()
    held = np.asarray(points.column("held"), bool)
    params = np.where(stations.column("levelled"), 4, 6) + np.asarray(stations.column("free_scale"), int)
    assert len(rows) == summary["observations"]
    assert (~held).sum() + params.sum() == summary["unknowns"]
    assert earth.record()["radius_mm"] == 6371e6
    xyz, _ = solution(core)
    start = np.asarray(points.column("xyz"))
    # The datum holds the start's coordinates; the rest move.
    assert np.array_equal(xyz[held], start[held])
    assert np.abs(xyz - start)[~held].max() > 1e-3
    st = core.table("stations")
    t = np.column_stack([st.column(c) for c in ("x_mm", "y_mm", "z_mm")])
    rotation = np.asarray(st.column("rotation")).reshape(-1, 3, 3)
    assert chi2(rows, xyz, t, rotation, np.asarray(st.column("scale"))) == pytest.approx(summary["chi2"], rel=1e-9)
    # The start's own poses and points give the start's chi-square, far above.
    t0 = np.asarray(stations.column("t"))
    r0 = np.asarray(stations.column("rotation")).reshape(-1, 3, 3)
    assert chi2(rows, start, t0, r0, np.asarray(stations.column("scale"))) > 10 * summary["chi2"]


@pytest.mark.skipif(not Path("/usr/include/ceres/ceres.h").exists(), reason="Debian's libceres-dev not installed")
def test_ceres_reaches_metronets_solution(tmp_path):
    sys.path.insert(0, str(BENCH))
    import ceres_bench

    assert ceres_bench.build()
    net, settings = sled(300)
    problem = tmp_path / "problem.txt"
    ceres_bench.write_problem(net, dict(settings), problem)
    info, theirs = ceres_bench.ceres(problem, ("SPARSE_NORMAL_CHOLESKY", 1e16, 1e-14))
    assert info["usable"]
    core = net.adjust(settings)
    ours, sd = solution(core)
    assert info["cost"] == pytest.approx(core.table("summary").record()["chi2"], rel=1e-10)
    assert np.abs(theirs - ours).max() <= 1e-4
    # metronet's stopping rule: within 1e-3 of each coordinate's sigma.
    free = sd > 0
    assert (np.abs(theirs - ours)[free] / sd[free]).max() <= 1e-3
