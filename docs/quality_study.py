"""Blunders on the rocket sled: data snooping against robust estimation
(docs/quality-study.md). Each of 5 simulated surveys (1000 markers, 3 km) is
adjusted clean, then with 10 blunders of 5 to 20 sigma on observations that
something checks (metronet.simulate.inject_blunders), by plain least squares,
by Baarda's data snooping (alpha 0.001), by Huber (k 2) and by the Danish
method (k 2.5). For each: the blunders handled (rejected, or weight below
0.1), the other observations rejected or so down-weighted, how far the
coordinates end from the clean solution (in the clean standard deviations),
and the time; and on the clean surveys what each method takes away.

    python docs/quality_study.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

import metronet
from metronet.io import jsonfile
from metronet.simulate import inject_blunders
from metronet.simulate import rocket_sled as simulate_rocket_sled

METHODS = {"least squares": {}, "data snooping": {"snooping": True, "max_rejections": 30},
           "Huber, k 2": {"robust": "huber"}, "Danish, k 2.5": {"robust": "danish"}}
HERE = Path(__file__).parent


def removed(res) -> set:
    """The observation components a method rejected or down-weighted below 0.1."""
    if "rejected" in res:
        return {(r["station"], r["point"], r["component"]) for r in res["rejected"] if "station" in r}
    return {(r["station"], r["point"], r["component"]) for r in res.get("downweighted", []) if r["factor"] < 0.1}


def weight_left(res, wanted) -> float:
    """The mean weight factor the blunders keep (0 when rejected)."""
    got = removed(res) if "rejected" in res else set()
    f = {(r["station"], r["point"], k[2:]): v for r in res["observations"] for k, v in r.items() if k.startswith("f_")}
    return float(np.mean([0.0 if b in got else f.get(b, 1.0) for b in wanted]))


def shifts(res, clean, own: bool = False) -> np.ndarray:
    """|coordinates - clean coordinates| in units of the clean solution's
    standard deviations, or with `own` of the method's own."""
    a = np.array([[p["x_mm"], p["y_mm"], p["z_mm"]] for p in res["points"]])
    c = np.array([[p["x_mm"], p["y_mm"], p["z_mm"]] for p in clean["points"]])
    sd = np.array([[p["sx_mm"], p["sy_mm"], p["sz_mm"]] for p in (res if own else clean)["points"]])
    held = sd == 0
    return np.abs(a - c)[~held] / sd[~held]


def main() -> None:
    rows = {m: [] for m in METHODS}
    clean_rows = {m: [] for m in METHODS}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "sled.json"
        for seed in range(21, 26):
            doc = simulate_rocket_sled(markers=1000, seed=seed)
            path.write_text(jsonfile.dumps(doc))
            net = metronet.load_network(path)
            clean = net.adjust().to_dict()
            for m, kw in METHODS.items():
                if kw:
                    clean_rows[m].append(len(removed(net.adjust(**kw).to_dict())))
            bad, wanted = inject_blunders(doc, clean["observations"], np.linspace(5, 20, 10))
            path.write_text(jsonfile.dumps(bad))
            net_bad = metronet.load_network(path)
            for m, kw in METHODS.items():
                t0 = time.perf_counter()
                res = net_bad.adjust(**kw).to_dict()
                took = time.perf_counter() - t0
                got = removed(res)
                d = shifts(res, clean)
                rows[m].append((len(got & set(wanted)), len(got - set(wanted)), np.sqrt((d**2).mean()), d.max(), took,
                                res["summary"]["sigma0"], weight_left(res, wanted), shifts(res, clean, own=True).max(),
                                res["summary"].get("robust_converged", True)))
    lines = ["| method | blunders handled (of 10) | weight left on them | others removed | RMS shift (clean sd) | "
             "largest shift | largest shift (own sd) | sigma0 | time, s | removed from the clean survey |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for m in METHODS:
        r = np.array([x[:8] for x in rows[m]], float)
        settled = all(x[8] for x in rows[m])
        on_clean = f"{np.mean(clean_rows[m]):.1f}" if clean_rows[m] else "-"
        lines.append(f"| {m}{'' if settled else ' (weights not settled in some)'} | {r[:, 0].mean():.1f} | "
                     f"{r[:, 6].mean():.3f} | {r[:, 1].mean():.1f} | {r[:, 2].mean():.3f} | {r[:, 3].mean():.2f} | "
                     f"{r[:, 7].mean():.2f} | "
                     f"{r[:, 5].mean():.3f} | {r[:, 4].mean():.2f} | {on_clean} |")
    table = "\n".join(lines)
    print(table)
    print("(this table is in docs/quality-study.md)")


if __name__ == "__main__":
    main()
