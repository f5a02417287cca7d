"""Studies on dask.distributed (metronet.studies): the Monte Carlo of a
network gives bit for bit the same covariances in this process, on a
LocalCluster of two worker processes, and as the adjustment's own
`monte_carlo_samples`; a worker killed during a study changes nothing; the
command line shows progress and refuses a bad scheduler; a batch runs each
document by its kind, the same files from two workers, and goes on past a
bad one."""

import json
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from metronet import _core, cli, load_network, studies
from metronet.errors import InputError
from metronet.simulate import rocket_sled

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def sled(tmp_path_factory):
    path = tmp_path_factory.mktemp("studies") / "sled.json"
    path.write_text(json.dumps(rocket_sled(markers=40, seed=5)))
    return path


def cluster():
    import dask

    from metronet.studies.runner import WORKER_ENVIRONMENT

    with dask.config.set(WORKER_ENVIRONMENT):
        return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                        silence_logs=logging.ERROR)


def test_the_monte_carlo_is_the_same_serially_on_two_workers_and_in_the_core(sled):
    net = load_network(sled)
    samples = 130  # seven chunks, the last one short
    own = net.adjust(monte_carlo_samples=samples, monte_carlo_seed=9).monte_carlo_covariance
    serial = studies.monte_carlo(net, samples, seed=9, progress=False)
    local = studies.monte_carlo(net, samples, seed=9, scheduler="local:2", progress=False)
    assert serial.point_ids == net.point_ids and serial.covariance.shape == (len(net.point_ids), 3, 3)
    assert np.array_equal(serial.covariance, own)
    assert np.array_equal(local.covariance, own)
    other = studies.monte_carlo(net, samples, seed=10, progress=False)
    assert not np.array_equal(other.covariance, own)
    # The same in the free datum (each sample S-transformed as the solution).
    free = net.adjust(datum="free", monte_carlo_samples=60, monte_carlo_seed=2).monte_carlo_covariance
    assert np.array_equal(studies.monte_carlo(net, 60, seed=2, datum="free", progress=False).covariance, free)


def test_a_worker_killed_during_a_study_changes_nothing(sled):
    net = load_network(sled)
    samples = 1000  # 50 tasks
    serial = studies.monte_carlo(net, samples, seed=3, progress=False)
    killed = []
    with cluster() as c:

        def kill_one_worker_after_the_first_result():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                states = [t.state for t in list(c.scheduler.tasks.values()) if "_chunk" in str(t.key)]
                if "memory" in states:
                    nanny = next(iter(c.workers.values()))
                    killed.append((nanny.process.pid, states.count("memory")))
                    os.kill(nanny.process.pid, signal.SIGKILL)
                    return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_one_worker_after_the_first_result)
        killer.start()
        mc = studies.monte_carlo(net, samples, seed=3, scheduler=c.scheduler_address, progress=False)
        killer.join()
    assert killed, "no worker was killed during the study"
    pid, done = killed[0]
    assert done < len(_core.monte_carlo_chunks(samples))  # killed while tasks remained
    assert np.array_equal(mc.covariance, serial.covariance)


def test_the_command_line_runs_the_monte_carlo_where_told_and_shows_progress(sled, tmp_path):
    out = tmp_path / "r.json"
    run = subprocess.run([sys.executable, "-m", "metronet", "adjust", str(sled), "-o", str(out), "--monte-carlo",
                          "120", "--scheduler", "local:2"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "Monte Carlo, 120 samples" in run.stderr and "6/6" in run.stderr
    points = json.loads(out.read_text())["points"]
    net = load_network(sled)
    seed = net.doc.resolved("network")["monte_carlo_seed"]
    expected = net.adjust(monte_carlo_samples=120, monte_carlo_seed=seed).tables["points"]
    for k in ("mc_sx_mm", "mc_sy_mm", "mc_sz_mm"):
        got = np.array([np.nan if p[k] is None else p[k] for p in points])
        np.testing.assert_array_equal(got, expected.column(k))


@pytest.mark.parametrize("argv, message", [
    (["--scheduler", "locale"], "scheduler 'locale': expected none, local, local:K"),
    (["--scheduler", "local:0"], "scheduler 'local:0'"),
])
def test_a_bad_scheduler_is_refused_before_any_work(sled, tmp_path, capsys, argv, message):
    out = tmp_path / "r.json"
    assert cli.main(["adjust", str(sled), "-o", str(out), "--monte-carlo", "10", *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_counts_are_refused(sled, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["adjust", str(sled), "-o", str(tmp_path / "r.json"), "--monte-carlo", "0"])
    assert e.value.code == 2 and "expected a whole number from 1 to 1e+07, got '0'" in capsys.readouterr().err
    net = load_network(sled)
    for bad in (0, 2.5, True, -1, 10**21):
        with pytest.raises(ValueError, match="samples"):
            studies.monte_carlo(net, bad, progress=False)
    with pytest.raises(InputError, match="snooping"):
        studies.monte_carlo(net, 10, snooping=True, progress=False)
    with pytest.raises(TypeError, match="datnum"):
        studies.monte_carlo(net, 10, datnum="free", progress=False)


def unstamped(path):
    """A results file's bytes but for when it was written (its provenance's
    written_utc)."""
    stamp = re.compile(rb'"written_utc": "[^"]*"')
    assert len(stamp.findall(path.read_bytes())) == 1
    return stamp.sub(b'"written_utc": ""', path.read_bytes())


def test_a_batch_runs_each_document_by_its_kind_and_goes_on_past_a_bad_one(sled, tmp_path, capsys):
    transform = tmp_path / "fit.xlsx"
    assert cli.main(["template", "transform", str(transform)]) == 0
    pose = tmp_path / "target.json"
    assert cli.main(["simulate", "laser-target", str(pose)]) == 0
    bad = tmp_path / "notes.json"
    bad.write_text('{"notes": [{"text": "no survey here"}]}')
    broken = tmp_path / "broken.json"
    broken.write_text('{"source": [{"id": "A", "x_mm": "4,040"}], "target": []}')
    inputs = [str(sled), str(transform), str(bad), str(pose), str(broken)]
    capsys.readouterr()
    assert cli.main(["batch", *inputs, "-o", str(tmp_path / "serial")]) == 2
    out, err = capsys.readouterr()
    assert "3 of 5 done" in out and "batch, 5 documents" in err
    assert "notes.json: not one network (observations)" in err and "its tables: notes" in err
    assert "broken.json" in err and "'4,040'" in err  # located, as the command would say it
    made = sorted(p.name for p in (tmp_path / "serial").iterdir())
    assert made == ["fit-results.json", "sled-results.json", "target-results.json"]
    # The same files, bit for bit, from two worker processes.
    outcomes = studies.batch(inputs, tmp_path / "local", scheduler="local:2", progress=False)
    assert [o.status for o in outcomes] == [0, 0, 2, 0, 2]
    assert [o.kind for o in outcomes] == ["network", "transform", None, "pose", "transform"]
    for name in made:
        assert unstamped(tmp_path / "local" / name) == unstamped(tmp_path / "serial" / name)


def test_a_batch_refuses_two_inputs_of_one_name_before_any_work(sled, tmp_path, capsys):
    other = tmp_path / "sled.xlsx"
    other.write_bytes(b"")
    assert cli.main(["batch", str(sled), str(other), "-o", str(tmp_path / "out")]) == 2
    assert "would both write" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The simulated sled as a plan: readings taken away, the points' true
    coordinates and the stations' adjusted set-ups given."""
    import math

    folder = tmp_path_factory.mktemp("plan")
    doc = rocket_sled(markers=200, seed=8)
    sim = folder / "sim.json"
    sim.write_text(json.dumps(doc))
    res = load_network(sim).adjust().to_dict()
    truth = {t["id"]: t for t in doc.pop("truth")}
    doc.pop("truth_stations", None)
    for p in doc["points"]:
        p.update({k: truth[p["id"]][k] for k in ("x_mm", "y_mm", "z_mm")})
    for s, r in zip(doc["stations"], res["stations"]):
        rot = np.reshape(r["rotation"], (3, 3))
        s.update(x_mm=r["x_mm"], y_mm=r["y_mm"], z_mm=r["z_mm"],
                 heading_deg=math.degrees(math.atan2(rot[1, 0], rot[0, 0])))
    for o in doc["observations"]:
        for k in ("hz_deg", "v_deg", "sd_mm", "s_hz_arcsec", "s_v_arcsec", "s_sd_mm"):
            o.pop(k, None)
    path = folder / "plan.json"
    path.write_text(json.dumps(doc))
    return path, doc


def test_layouts_are_pre_analysed_and_compared(planned, tmp_path, capsys):
    path, doc = planned
    ids = [s["id"] for s in doc["stations"]]
    first = doc["stations"][0]
    rows = ([{"variant": "all", "station": s} for s in ids]
            + [{"variant": "all, the first where it is", "station": s} for s in ids[1:]]
            + [{"variant": "all, the first where it is", "station": ids[0], "x_mm": first["x_mm"]}]
            + [{"variant": f"without {ids[-1]}", "station": s} for s in ids[:-1]]
            + [{"variant": "the first moved 5 m", "station": s} for s in ids[1:]]
            + [{"variant": "the first moved 5 m", "station": ids[0], "y_mm": first["y_mm"] + 5000}]
            + [{"variant": "one station", "station": ids[1]}, {"variant": "nowhere", "station": "S-none"}])
    variants = tmp_path / "variants.json"
    variants.write_text(json.dumps({"variants": rows}))
    out = tmp_path / "cmp.json"
    assert cli.main(["plan", str(path), "--variants", str(variants), "-o", str(out)]) == 0
    assert "pre-analysis of 6 layouts" in capsys.readouterr().out
    got = {r["variant"]: r for r in json.loads(out.read_text())["variants"]}
    # The layout of every station is the plan itself.
    plan = load_network(path, planned=True).plan()
    sd = np.column_stack([plan.tables["points"].column(c) for c in ("sx_mm", "sy_mm", "sz_mm")])
    assert got["all"]["largest_sd_mm"] == float(np.nanmax(sd))
    assert got["all"]["observations"] == plan.summary["observations"]
    assert got["all, the first where it is"] == {**got["all"], "variant": "all, the first where it is"}
    assert got[f"without {ids[-1]}"]["observations"] < got["all"]["observations"]
    assert got[f"without {ids[-1]}"]["rms_sd_mm"] > got["all"]["rms_sd_mm"]
    assert got["the first moved 5 m"]["rms_sd_mm"] != got["all"]["rms_sd_mm"]
    assert got["one station"]["status"] != "ok" and got["one station"]["largest_sd_mm"] is None
    assert got["nowhere"]["status"] == "no station S-none in the planned network"
    # The same comparison from two worker processes.
    local = tmp_path / "cmp-local.json"
    assert cli.main(["plan", str(path), "--variants", str(variants), "-o", str(local), "--scheduler",
                     "local:2"]) == 0
    assert unstamped(local) == unstamped(out)
    # A STEP file is of one pre-analysis: refused with --variants, before any work.
    step = tmp_path / "cmp.step"
    assert cli.main(["plan", str(path), "--variants", str(variants), "-o", str(tmp_path / "c2.json"), "--step",
                     str(step)]) == 2
    assert "--step goes with one pre-analysis" in capsys.readouterr().err
    assert not step.exists() and not (tmp_path / "c2.json").exists()


def test_a_batch_of_which_nothing_was_done_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["batch", str(tmp_path / "missing.json"), "-o", str(out)]) == 2
    assert "missing.json: no such file" in capsys.readouterr().err
    assert not out.exists()


def test_without_the_distributed_extra_a_study_runs_here_and_says_so_once(sled, monkeypatch, capsys):
    from metronet.studies import runner

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed: ImportError
    monkeypatch.setattr(runner, "_said_serial", False)
    net = load_network(sled)
    serial = studies.monte_carlo(net, 60, seed=1, progress=False)
    first = studies.monte_carlo(net, 60, seed=1, scheduler="local:2", progress=False)
    again = studies.monte_carlo(net, 60, seed=1, scheduler="local", progress=False)
    err = capsys.readouterr().err
    assert err.count("dask.distributed is not installed (pip install metronet[distributed])") == 1
    assert np.array_equal(first.covariance, serial.covariance) and np.array_equal(again.covariance, serial.covariance)


def test_a_local_cluster_s_workers_keep_glibc_s_own_malloc_thresholds():
    # dask sets MALLOC_TRIM_THRESHOLD_ in its workers, which fixes glibc's
    # mmap threshold: every large block the solver frees faults in again.
    from contextlib import ExitStack

    from metronet.studies import runner

    with ExitStack() as stack:
        client = runner._client(distributed, "local:1", stack)
        env = list(client.run(lambda: (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                                       os.environ.get("MALLOC_ARENA_MAX"))).values())
    assert env == [(None, "1")]


def _third_fails(shared, i):
    if i == 3:
        raise ValueError(f"task {i} of {shared}")
    return i * i


def test_tasks_submitted_together_come_back_by_index_and_a_task_s_error_reaches_the_caller():
    from metronet.studies.runner import run

    with cluster() as c:
        done = dict(run(_third_fails, "s", [(i,) for i in (0, 1, 2, 4, 5)], scheduler=c.scheduler_address,
                        progress=False))
        assert done == {0: 0, 1: 1, 2: 4, 3: 16, 4: 25}
        with pytest.raises(ValueError, match="task 3 of s"):
            list(run(_third_fails, "s", [(i,) for i in range(6)], scheduler=c.scheduler_address, progress=False))
        assert list(run(_third_fails, "s", [], scheduler=c.scheduler_address, progress=False)) == []
