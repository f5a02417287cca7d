"""Studies on dask.distributed (metronet.studies): the Monte Carlo of a
network gives bit for bit the same covariances in this process, on a
LocalCluster of two worker processes, and as the adjustment's own
`monte_carlo_samples`; a worker killed during a study changes nothing; the
command line shows progress and refuses a bad scheduler."""

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from metronet import cli, load_network, studies
from metronet.errors import InputError
from metronet.simulate import rocket_sled

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def sled(tmp_path_factory):
    path = tmp_path_factory.mktemp("studies") / "sled.json"
    path.write_text(json.dumps(rocket_sled(markers=40, seed=5)))
    return path


def cluster():
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                    silence_logs=logging.ERROR)


def test_the_monte_carlo_is_the_same_serially_on_two_workers_and_in_the_core(sled):
    net = load_network(sled)
    samples = 130  # three chunks, the last one short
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
    samples = 2000  # 40 tasks
    serial = studies.monte_carlo(net, samples, seed=3, progress=False)
    killed = []
    with cluster() as c:

        def kill_one_worker_after_the_first_result():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                states = [t.state for t in list(c.scheduler.tasks.values()) if "_chunk" in str(t.key)]
                if "memory" in states:
                    nanny = next(iter(c.workers.values()))
                    killed.append((nanny.process.pid, states.count("memory"), len(states)))
                    os.kill(nanny.process.pid, signal.SIGKILL)
                    return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_one_worker_after_the_first_result)
        killer.start()
        mc = studies.monte_carlo(net, samples, seed=3, scheduler=c.scheduler_address, progress=False)
        killer.join()
    assert killed, "no worker was killed during the study"
    pid, done, tasks = killed[0]
    assert done < tasks  # killed while tasks remained
    assert np.array_equal(mc.covariance, serial.covariance)


def test_the_command_line_runs_the_monte_carlo_where_told_and_shows_progress(sled, tmp_path):
    out = tmp_path / "r.json"
    run = subprocess.run([sys.executable, "-m", "metronet", "adjust", str(sled), "-o", str(out), "--monte-carlo",
                          "120", "--scheduler", "local:2"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "Monte Carlo, 120 samples" in run.stderr and "3/3" in run.stderr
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
    assert e.value.code == 2 and "expected a whole number >= 1, got '0'" in capsys.readouterr().err
    net = load_network(sled)
    for bad in (0, 2.5, True, -1):
        with pytest.raises(ValueError, match="samples"):
            studies.monte_carlo(net, bad, progress=False)
    with pytest.raises(InputError, match="snooping"):
        studies.monte_carlo(net, 10, snooping=True, progress=False)
    with pytest.raises(TypeError, match="datnum"):
        studies.monte_carlo(net, 10, datnum="free", progress=False)
