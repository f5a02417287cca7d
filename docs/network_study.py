"""[LiQuLi2020] Fig. 7 by simulation: the error along a 3 km rocket-sled
track for the laser trackers alone (transfers through common points), the
total stations alone, and the combined network, each adjusted with the
`sphere` and the `flat` earth model; from the known truth and from the
scale-bar checks; over several simulated surveys.

    python docs/network_study.py [--surveys 10]

writes docs/network-study.png and the results section of docs/network-study.md.

Errors against the truth are taken after a rigid fit of each adjusted network
to the truth over its points within the first 150 m (markers, temporaries,
bar ends): the frame a surveyor would start from, so that the error shows
how it grows along the track.
"""

from __future__ import annotations

import argparse
import copy
import re
import tempfile
from pathlib import Path

import numpy as np

import metronet
from metronet.io import jsonfile
from metronet.simulate import rocket_sled as simulate_rocket_sled

HERE = Path(__file__).parent
VARIANTS = {"combined": ("TS", "LT"), "total stations only": ("TS",), "trackers only": ("LT",)}
#: Errors are taken after a rigid fit to the truth over the points closer than this to the start.
START_MM = 150_000.0


def subset(doc, prefixes):
    """The survey with only the stations whose names start with `prefixes`,
    and the points and scale bars they still see."""
    d = copy.deepcopy(doc)
    d["stations"] = [s for s in d["stations"] if s["id"].startswith(prefixes)]
    keep = {s["id"] for s in d["stations"]}
    d["observations"] = [o for o in d["observations"] if o["station"] in keep]
    seen = {o["point"] for o in d["observations"]}
    d["points"] = [p for p in d["points"] if p["id"] in seen]
    d["scale_bars"] = [b for b in d["scale_bars"] if b["point_a"] in seen and b["point_b"] in seen]
    if not any(s["instrument"] == "TM50" for s in d["stations"]):
        # Free set-ups only: no levelled station says which way is up.
        d["settings"]["datum"] = "free"
    return d


def errors(doc, earth, folder):
    path = Path(folder) / "survey.json"
    path.write_text(jsonfile.dumps(doc))
    result = metronet.load_network(path).adjust(earth_model=earth)
    truth = {t["id"]: np.array([t["x_mm"], t["y_mm"], t["z_mm"]]) for t in doc["truth"]}
    ids = [p["id"] for p in doc["points"]]
    markers = [i for i, p in enumerate(doc["points"]) if p["role"] == "marker"]
    # Every point of the first 150 m, temporaries and bar ends included: the
    # markers alone lie on a line and would leave the roll about it free.
    start = [i for i in range(len(ids)) if truth[ids[i]][0] < START_MM]
    fit = metronet.fit_transform(result.points[start], np.array([truth[ids[i]] for i in start]), model="rigid",
                                 method="ls")
    aligned, _ = fit.apply(result.points[markers])
    err = aligned - np.array([truth[ids[i]] for i in markers])
    along = np.array([truth[ids[i]][0] for i in markers]) / 1000.0
    bars = [(truth[b["point_a"]][0] / 1000.0, bar["error_mm"])
            for b, bar in zip(doc["scale_bars"], result.scale_bars_table())]
    # Networks with levelled stations are in the track datum, the truth's own
    # frame (first marker at the origin, last on +X): compare without a fit.
    in_datum = None
    if result.summary["datum"] == "track":
        in_datum = np.linalg.norm(result.points[markers] - np.array([truth[ids[i]] for i in markers]), axis=1)
    return along, np.linalg.norm(err, axis=1), err[:, 0], in_datum, bars, result.summary


def paper_layout_trackers_only():
    """With the paper's layout (temporaries 60 m either side, tracker range
    80 m) no two trackers share a temporary marker: what does metronet say?"""
    doc = subset(simulate_rocket_sled(markers=1000, seed=1), ("LT",))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "survey.json"
        path.write_text(jsonfile.dumps(doc))
        try:
            metronet.load_network(path).adjust()
        except metronet.UndeterminedError as e:
            return str(e)
    return "solvable"


def run(surveys, reach_m):
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        for seed in range(1, surveys + 1):
            doc = simulate_rocket_sled(markers=1000, seed=seed, tracker_range_m=reach_m)
            for name, prefixes in VARIANTS.items():
                d = subset(doc, prefixes)
                for earth in ("sphere", "flat"):
                    along, err, err_x, in_datum, bars, summary = errors(d, earth, folder)
                    r = out.setdefault((name, earth), {"err": [], "err_x": [], "datum": [], "bars": [],
                                                       "sigma0": [], "passed": []})
                    if in_datum is not None:
                        r["datum"].append(in_datum)
                    r["err"].append(err)
                    r["err_x"].append(err_x)
                    r["along"] = along
                    r["bars"] += bars
                    r["sigma0"].append(summary["sigma0"])
                    r["passed"].append(summary["global_test_passed"])
    return out


def table(out, surveys, reach_m, paper):
    lines = [f"Results of `python docs/network_study.py --surveys {surveys}` (1000 markers, 3 km, temporary "
             f"markers 60 m either side, tracker reach {reach_m:g} m; {surveys} simulated surveys; errors after a "
             "rigid fit over the points of the first 150 m).", "",
             f"Trackers alone with the paper's layout (reach 80 m): metronet says *{paper}*", "",
             "| network | earth model | sigma0 (mean) | global test passed | RMS 3D error at 1 km, mm | at 2 km | "
             "at 3 km | largest 3D error, mm | RMS along-track error at 3 km, mm | largest 3D error in the track "
             "datum (no fit), mm | scale-bar errors RMS, mm |",
             "|" + "---|" * 11]
    for (name, earth), r in out.items():
        err = np.array(r["err"])
        along = r["along"]
        near = [np.abs(along - km * 1000) < 30 for km in (1, 2, 3)]
        at = [np.sqrt((err[:, m] ** 2).mean()) for m in near]
        at_x = np.sqrt((np.array(r["err_x"])[:, near[2]] ** 2).mean())
        bars = np.array([e for _, e in r["bars"]])
        datum_err = f"{np.max(r['datum']):.2f}" if r["datum"] else "- (free datum)"
        lines.append(f"| {name} | {earth} | {np.mean(r['sigma0']):.2f} | {sum(r['passed'])}/{len(r['passed'])} | "
                     f"{at[0]:.2f} | {at[1]:.2f} | {at[2]:.2f} | {err.max():.2f} | {at_x:.2f} | "
                     f"{datum_err} | "
                     f"{np.sqrt((bars ** 2).mean()):.3f} |")
    return "\n".join(lines)


def plot(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(14, 5), sharey=False)
    colours = {"combined": "tab:blue", "total stations only": "tab:orange", "trackers only": "tab:green"}
    for ax, earth in zip(axes, ("sphere", "flat")):
        for name in VARIANTS:
            r = out[name, earth]
            err = np.array(r["err"])
            rms = np.sqrt((err ** 2).mean(axis=0))
            ax.plot(r["along"], rms, color=colours[name], label=f"{name} (RMS of surveys)")
            ax.plot(r["along"], err.max(axis=0), color=colours[name], lw=0.6, ls=":")
        ax.axhline(3.0, color="k", lw=0.8, ls="--", label="3 mm")
        ax.set(title=f"error along the track, earth model '{earth}'", xlabel="distance along the track, m",
               ylabel="3D error against the truth, mm", yscale="log")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--surveys", type=int, default=10)
    ap.add_argument("--tracker-reach", type=float, default=120.0,
                    help="m; at 120 neighbouring trackers (120 m apart) share temporary markers")
    args = ap.parse_args()
    out = run(args.surveys, args.tracker_reach)
    text = table(out, args.surveys, args.tracker_reach, paper_layout_trackers_only())
    print(text)
    plot(out, HERE / "network-study.png")
    doc = HERE / "network-study.md"
    body = doc.read_text() if doc.exists() else "<!-- results -->\n<!-- /results -->\n"
    body = re.sub(r"<!-- results -->.*<!-- /results -->", f"<!-- results -->\n{text}\n<!-- /results -->", body,
                  flags=re.S)
    doc.write_text(body)


if __name__ == "__main__":
    main()
