"""Benchmark and check: data snooping on the simulated rocket-sled survey
(1000 markers) with 10 injected blunders of 5 to 20 sigma on observations
that something checks (redundancy >= 0.3): time for the snooping run (target
10 s), how many of the blunders are found, and how far the coordinates end
from the clean solution in units of their own (final) standard deviations.

    make bench   (or: python bench/quality_bench.py)
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

import metronet
from metronet.io import jsonfile
from metronet.simulate import inject_blunders
from metronet.simulate import rocket_sled as simulate_rocket_sled

ARCSEC = math.pi / (180 * 3600)


def main() -> None:
    doc = simulate_rocket_sled(markers=1000, seed=5)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "sled.json"
        path.write_text(jsonfile.dumps(doc))
        net = metronet.load_network(path)
        clean = net.adjust()
        rows = clean.observations_table()
        # Ten checked components, spread over the survey, 5 to 20 sigma.
        bad, wanted = inject_blunders(doc, rows, np.linspace(5, 20, 10))
        path.write_text(jsonfile.dumps(bad))
        net_bad = metronet.load_network(path)
        t0 = time.perf_counter()
        snooped = net_bad.adjust(snooping=True, max_rejections=20)
        took = time.perf_counter() - t0
    res = snooped.to_dict()
    found = {(r["station"], r["point"], r["component"]) for r in res["rejected"] if "station" in r}
    wanted = set(wanted)
    # "Within their uncertainty": the snooped solution's own standard
    # deviations (a rejected observation can leave its point less determined
    # than it was in the clean solution).
    sd = np.sqrt(np.diagonal(snooped.point_covariance, axis1=1, axis2=2))
    held = sd == 0
    shift = np.abs(snooped.points - clean.points)[~held] / sd[~held]
    print("data snooping, rocket sled (1000 markers), 10 blunders of 5-20 sigma on checked observations")
    print(f"  {took:.2f} s for {len(res['rejected'])} rejections (target 10 s)")
    print(f"  blunders found {len(found & wanted)}/10; other rejections {len(found - wanted)}")
    print(f"  coordinates against the clean solution: largest shift {shift.max():.2f} sigma, "
          f"RMS {np.sqrt((shift ** 2).mean()):.3f} sigma; sigma0 {res['summary']['sigma0']:.3f}, global test "
          f"{'passed' if res['summary']['global_test_passed'] else 'FAILED'}")
    # Monte Carlo, 1000 samples, against the linear (a priori) covariance.
    t0 = time.perf_counter()
    mc = net.adjust(monte_carlo_samples=1000, monte_carlo_seed=3)
    t_mc = time.perf_counter() - t0
    m = np.sqrt(np.diagonal(mc._core.monte_carlo_covariance, axis1=1, axis2=2))
    lin = np.sqrt(np.diagonal(mc.point_covariance, axis1=1, axis2=2)) / mc.summary["sigma0"]
    free = lin > 0
    ratio = m[free] / lin[free]
    print(f"Monte Carlo, 1000 samples: {t_mc:.2f} s (target 10 s; the adjustment included); Monte Carlo / linear "
          f"standard deviations: mean {ratio.mean():.3f}, 5-95 % {np.percentile(ratio, 5):.3f}-"
          f"{np.percentile(ratio, 95):.3f}")
    out = Path(__file__).parent / "out"
    out.mkdir(exist_ok=True)
    (out / "quality.json").write_text(json.dumps({"seconds": took, "rejections": len(res["rejected"]),
                                                  "found": len(found & wanted), "largest_shift_sigma":
                                                  float(shift.max()), "monte_carlo_s": t_mc,
                                                  "mc_linear_mean_ratio": float(ratio.mean())}, indent=1))


if __name__ == "__main__":
    main()
