"""Benchmark: the Monte Carlo of a simulated rocket-sled network (10 000
markers, 1 000 samples) as a study: in this process one task after another
(the baseline), on a new LocalCluster of two single-threaded worker
processes (its start included) and on a running one, in the same run
(medians of paired runs); the results must be equal bit for bit. Then the
cost per task: tasks without samples through the running cluster, and a
study's start (one such task). Finally the worker's set-up (the network
built and solved once) and the time per sample at 100 000 markers, for
docs/scale-out.md's estimate.

    make bench   (or: python bench/studies_bench.py [--quick])   --quick: 1 000 markers, 200 samples
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from metronet import _core, load_network, studies
from metronet.simulate import rocket_sled
from metronet.studies import sampling
from metronet.studies.runner import run

HERE = Path(__file__).parent
OUT = HERE / "out"


def survey(markers: int) -> Path:
    path = OUT / f"studies-sled-{markers}.json"
    if not path.exists():
        OUT.mkdir(exist_ok=True)
        path.write_text(json.dumps(rocket_sled(markers=markers, seed=1)))
    return path


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def per_sample(markers: int, samples: int) -> dict:
    """The set-up a worker pays once (network and solve) and the time per
    sample, at this size, in this process."""
    net = load_network(survey(markers))
    t_setup, sampler = timed(lambda: net.sampler(net.settings_for("monte_carlo", {})))
    t_chunk, _ = timed(lambda: sampler.sums(1, 0, samples))
    return {"markers": markers, "setup_s": t_setup, "per_sample_s": t_chunk / samples}


def serial_child(markers: int, samples: int) -> None:
    """In a fresh process: the serial study's time (for the machine's ceiling)."""
    net = load_network(survey(markers))
    t, _ = timed(lambda: studies.monte_carlo(net, samples, seed=1, progress=False))
    print(json.dumps(t))


def ceiling(markers: int, samples: int) -> float:
    """What two processes can gain on this machine at all: one serial study
    alone, then two at once (the cores' shared caches and memory), as the
    speed-up 2 t_alone / t_together."""
    child = [sys.executable, __file__, "--serial-child", f"{markers},{samples}"]
    t0 = time.perf_counter()
    subprocess.run(child, check=True, capture_output=True)
    alone = time.perf_counter() - t0
    t0 = time.perf_counter()
    pair = [subprocess.Popen(child, stdout=subprocess.DEVNULL) for _ in range(2)]
    for p in pair:
        p.wait()
    together = time.perf_counter() - t0
    return 2 * alone / together


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--serial-child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serial_child:
        return serial_child(*map(int, args.serial_child.split(",")))
    markers, samples = (1000, 200) if args.quick else (10_000, 1000)
    repeats = 1 if args.quick else args.repeats
    net = load_network(survey(markers))
    tasks = len(_core.monte_carlo_chunks(samples))
    workers = 2
    serial_t, fresh_t, running_t = [], [], []
    import dask
    import distributed

    from metronet.studies.runner import WORKER_ENVIRONMENT

    with dask.config.set(WORKER_ENVIRONMENT), distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
            silence_logs=logging.ERROR) as cluster:
        for _ in range(repeats):
            t, serial = timed(lambda: studies.monte_carlo(net, samples, seed=1, progress=False))
            serial_t.append(t)
            t, fresh = timed(lambda: studies.monte_carlo(net, samples, seed=1, scheduler=f"local:{workers}",
                                                         progress=False))
            fresh_t.append(t)
            t, running = timed(lambda: studies.monte_carlo(net, samples, seed=1, scheduler=cluster.scheduler_address,
                                                           progress=False))
            running_t.append(t)
            assert np.array_equal(serial.covariance, fresh.covariance), "the LocalCluster's result differs"
            assert np.array_equal(serial.covariance, running.covariance), "the cluster's result differs"
        # Tasks without samples: scheduling, and each task's (points, 3, 3)
        # result back; the workers' samplers already built.
        pairs = net.settings_for("monte_carlo", {})
        shared = sampling.Shared(tuple(net.tables), net.planned, tuple(pairs), "bench")
        empty = 200
        list(run(sampling._chunk, shared, [(1, 0, 0)] * (4 * workers), scheduler=cluster.scheduler_address,
                 progress=False))
        def empty_tasks(n):
            return timed(lambda: list(run(sampling._chunk, shared, [(1, 0, 0)] * n,
                                          scheduler=cluster.scheduler_address, progress=False)))[0]

        t_empty = float(np.median([empty_tasks(empty) for _ in range(repeats)]))
        t_start = float(np.median([empty_tasks(1) for _ in range(repeats)]))
    t_serial, t_fresh, t_running = (float(np.median(t)) for t in (serial_t, fresh_t, running_t))
    print(f"Monte Carlo of the rocket sled, {markers} markers, {samples} samples ({tasks} tasks of "
          f"{_core.monte_carlo_chunks(samples)[0][1]} samples); results equal bit for bit")
    print(f"  in this process, serially          {t_serial:8.2f} s")
    print(f"  a new LocalCluster of {workers} workers     {t_fresh:8.2f} s  speed-up {t_serial / t_fresh:.2f}x "
          "(starting the cluster included)")
    print(f"  a running cluster of {workers} workers      {t_running:8.2f} s  speed-up {t_serial / t_running:.2f}x "
          "(target >= 1.8x; each worker builds the network's sampler once)")
    best = ceiling(markers, samples // 4)
    print(f"  the machine's ceiling: two serial studies at once run {best:.2f}x as fast as one after the other "
          f"(metronet's cluster reaches {t_serial / t_running / best:.0%} of it)")
    print(f"  cost per task: {empty} tasks without samples through the running cluster, "
          f"{t_empty / empty * 1e3:.2f} ms each, the study's start included (target <= 5 ms); the start "
          f"alone (a client, the network scattered, one task) {t_start * 1e3:.0f} ms")
    sizes = [per_sample(markers, 10)] + ([] if args.quick else [per_sample(100_000, 3)])
    for s in sizes:
        print(f"  {s['markers']:>7} markers: worker set-up {s['setup_s']:.2f} s, {s['per_sample_s'] * 1e3:.1f} ms "
              "per sample")
    OUT.mkdir(exist_ok=True)
    (OUT / "studies.json").write_text(json.dumps({
        "markers": markers, "samples": samples, "tasks": tasks, "serial_s": t_serial, "new_cluster_s": t_fresh,
        "running_cluster_s": t_running, "speedup_new": t_serial / t_fresh, "speedup_running": t_serial / t_running,
        "task_cost_s": t_empty / empty, "study_start_s": t_start, "machine_ceiling": best,
        "sizes": sizes}, indent=1))


if __name__ == "__main__":
    main()
