"""Benchmark: documents of a million rows through the command line, each
figure beside a baseline measured in the same run (medians of paired runs;
every run a fresh process, its peak memory from the kernel's rusage).

1. `metronet adjust` of a simulated rocket-sled survey with a million
   observation rows (333 334 markers): wall time and peak memory of the
   whole command, beside `json.load` of the same document (the file held as
   Python objects, which is what reading it row by row would cost).
2. The results JSON of that adjustment written by metronet (streamed from
   the result columns), beside `json.dump(indent=1)` of the same results as
   Python rows (how metronet wrote them before).
3. `metronet transform` of a million points (rigid, with s_x_mm..s_z_mm),
   beside the fit alone through the numpy API on the arrays.

Targets (issue 13): 1e6-row adjustment <= 2 GB; its results JSON <= 3 s;
the 1e6-point transformation through the command line <= 5 s.

    make bench   (or: python bench/scale_bench.py [--quick])   --quick: 1e5 rows
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
OUT = HERE / "out" / "scale"
METRONET = [sys.executable, "-m", "metronet"]


def run(argv) -> tuple:
    """Run a command in a fresh process: (wall seconds, peak resident MB)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    took = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(map(str, argv))} failed:\n{err}")
    return took, usage.ru_maxrss / 1024


def paired(a, b, repeats: int, clean=()) -> tuple:
    """Medians of `repeats` paired runs of commands a and b (their outputs
    removed before each run): ((seconds, MB) of a, (seconds, MB) of b)."""
    ra, rb = [], []
    for _ in range(repeats):
        for argv, out in ((a, ra), (b, rb)):
            for path in clean:
                path.unlink(missing_ok=True)
            out.append(run(argv))
    med = lambda rows: tuple(float(np.median([r[k] for r in rows])) for k in range(2))  # noqa: E731
    return med(ra), med(rb)


def write_child(survey: str) -> None:
    """Adjust the survey, then time writing its results JSON both ways; print
    (metronet seconds, baseline seconds, rows) as JSON."""
    from metronet import _core, load_network

    res = load_network(survey).adjust()
    results = res.results()
    rows = sum(len(v) for v in results.values() if hasattr(v, "rows"))
    t0 = time.perf_counter()
    _core.write_json_file(str(OUT / "r-metronet.json"), results)
    t_metronet = time.perf_counter() - t0
    t0 = time.perf_counter()
    plain = {k: (v.rows() if hasattr(v, "rows") else v) for k, v in results.items()}
    with open(OUT / "r-baseline.json", "w") as f:
        json.dump(plain, f, indent=1, default=float)
    t_baseline = time.perf_counter() - t0
    print(json.dumps([t_metronet, t_baseline, rows]))


def transform_document(points: int, path: Path) -> None:
    """A rigid transformation of `points` points with 0.05 mm noise on both
    sides, as a transform document."""
    from metronet import _core

    rng = np.random.default_rng(1)
    src = rng.uniform(-5000, 5000, (points, 3))
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    tgt = src @ rot.T + [100, 200, 300] + rng.normal(0, 0.05, (points, 3))
    src = src + rng.normal(0, 0.05, (points, 3))
    ids = [f"P{i}" for i in range(points)]

    def table(name, xyz):
        sigma = np.full(points, 0.05)
        return _core.Table(name, {"id": ids, "x_mm": xyz[:, 0], "y_mm": xyz[:, 1], "z_mm": xyz[:, 2],
                                  "s_x_mm": sigma, "s_y_mm": sigma, "s_z_mm": sigma})

    _core.write_json_file(str(path), {"source": table("source", src), "target": table("target", tgt),
                                      "settings": {"model": "rigid", "method": "wls"}})


def fit_child(path: str) -> None:
    """The fit alone: the document's arrays through the numpy API."""
    import metronet

    doc = json.loads(Path(path).read_text())
    side = {k: np.array([[p["x_mm"], p["y_mm"], p["z_mm"]] for p in doc[k]]) for k in ("source", "target")}
    sigma = {k: np.array([[p["s_x_mm"], p["s_y_mm"], p["s_z_mm"]] for p in doc[k]]) for k in ("source", "target")}
    del doc
    t0 = time.perf_counter()
    metronet.fit_transform(side["source"], side["target"], model="rigid", method="wls",
                           source_sigma=sigma["source"], target_sigma=sigma["target"])
    print(json.dumps(time.perf_counter() - t0))


def network(rows: int, repeats: int) -> dict:
    markers = rows // 3 + 1
    survey, results = OUT / "survey.json", OUT / "survey-results.json"
    survey.unlink(missing_ok=True)
    subprocess.run(METRONET + ["simulate", "rocket-sled", str(survey), "--markers", str(markers)], check=True,
                   stdout=subprocess.DEVNULL)
    (t_adj, mb_adj), (t_load, mb_load) = paired(
        METRONET + ["adjust", str(survey), "-o", str(results)],
        [sys.executable, "-c", f"import json; json.load(open({str(survey)!r}))"], repeats, clean=[results])
    observations = len(json.loads(survey.read_text())["observations"])
    print(f"metronet adjust, rocket sled of {markers} markers ({observations} observation rows, "
          f"{survey.stat().st_size / 1e6:.0f} MB of JSON)")
    print(f"  metronet adjust   {t_adj:7.1f} s  peak {mb_adj:7.0f} MB  (target <= 2048 MB at 1e6 rows)")
    print(f"  json.load only    {t_load:7.1f} s  peak {mb_load:7.0f} MB")
    print(f"  ratio adjust / json.load: memory {mb_adj / mb_load:.2f}")
    writes = [json.loads(subprocess.run([sys.executable, __file__, "--write-child", str(survey)], check=True,
                                        capture_output=True, text=True).stdout) for _ in range(repeats)]
    w_metronet, w_baseline = (float(np.median([w[k] for w in writes])) for k in range(2))
    print(f"results JSON ({writes[0][2]} rows)")
    print(f"  metronet          {w_metronet:7.2f} s  (target <= 3 s at 1e6 rows)")
    print(f"  json.dump(indent=1) of the same rows {w_baseline:7.2f} s  ratio {w_baseline / w_metronet:.1f}x")
    return {"observation_rows": observations, "adjust_s": t_adj, "adjust_peak_mb": mb_adj,
            "json_load_peak_mb": mb_load, "results_rows": writes[0][2], "results_json_s": w_metronet,
            "results_json_baseline_s": w_baseline}


def transformation(rows: int, repeats: int) -> dict:
    doc, fitted = OUT / "transform.json", OUT / "transform-results.json"
    transform_document(rows, doc)
    t_fit = float(np.median([json.loads(subprocess.run([sys.executable, __file__, "--fit-child", str(doc)],
                                                       check=True, capture_output=True, text=True).stdout)
                             for _ in range(repeats)]))
    (t_cli, mb_cli), _ = paired(METRONET + ["transform", str(doc), "-o", str(fitted)],
                                [sys.executable, "-c", "pass"], repeats, clean=[fitted])
    print(f"metronet transform of {rows} points (rigid, wls, sigmas on both sides)")
    print(f"  command line      {t_cli:7.2f} s  peak {mb_cli:7.0f} MB  (target <= 5 s at 1e6 points)")
    print(f"  the fit alone     {t_fit:7.2f} s  ratio command line / fit {t_cli / t_fit:.1f}")
    return {"transform_points": rows, "transform_cli_s": t_cli, "transform_cli_peak_mb": mb_cli,
            "fit_alone_s": t_fit}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="1e5 rows instead of 1e6")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--part", choices=("all", "network", "transform"), default="all")
    ap.add_argument("--write-child", help=argparse.SUPPRESS)
    ap.add_argument("--fit-child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.write_child:
        return write_child(args.write_child)
    if args.fit_child:
        return fit_child(args.fit_child)
    OUT.mkdir(parents=True, exist_ok=True)
    rows = 100_000 if args.quick else 1_000_000
    figures = {}
    if args.part in ("all", "network"):
        figures.update(network(rows, args.repeats))
    if args.part in ("all", "transform"):
        figures.update(transformation(rows, args.repeats))
    (HERE / "out" / f"scale-{args.part}.json").write_text(json.dumps(figures, indent=1))
    for path in OUT.glob("*.json"):
        path.unlink()


if __name__ == "__main__":
    main()
