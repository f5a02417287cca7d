"""What a release promises: one version everywhere (the Cargo workspace's,
the wheel's metadata, `metronet.__version__`, `metronet --version`), and the
trigonometry's portable path (std's functions, as on Windows and macOS,
where there is no libmvec) giving the same poses as the fastest kernels."""

import importlib.metadata
import json
import os
import re
import subprocess
import sys

import numpy as np

import metronet
from metronet import target


def test_the_version_is_the_workspaces_everywhere(repo):
    cargo = (repo / "Cargo.toml").read_text()
    workspace = re.search(r'\[workspace\.package\][^\[]*?\nversion = "([^"]+)"', cargo).group(1)
    assert metronet.__version__ == workspace
    assert importlib.metadata.version("metronet") == workspace
    out = subprocess.run([sys.executable, "-m", "metronet", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"metronet {workspace}"


POSES = """
import json, sys
import numpy as np
from metronet import target
rng = np.random.default_rng(7)
n = 1003  # not a multiple of the lanes: the tail too
args = [rng.uniform(-3, 3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n),
        rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n)]
p = target.poses(*args, s_incl=1e-5, s_mu=1e-4, s_nu=1e-4)
print(json.dumps({"kernels": target.trig_kernels(),
                  "values": {k: np.asarray(v).tolist() for k, v in p.items() if np.ndim(v) == 1}}))
"""


def poses(env):
    out = subprocess.run([sys.executable, "-c", POSES], capture_output=True, text=True, check=True,
                         env={**os.environ, **env})
    return json.loads(out.stdout)


def test_the_portable_trigonometry_gives_the_same_poses():
    forced = poses({"METRONET_TRIG": "std"})
    fastest = poses({})
    assert forced["kernels"] == "std (scalar)"
    assert fastest["kernels"] == target.trig_kernels()
    assert forced["values"].keys() == fastest["values"].keys() and forced["values"]
    for k, v in fastest["values"].items():
        # libmvec's functions are within 4 ulp of the correctly rounded value.
        np.testing.assert_allclose(forced["values"][k], v, rtol=1e-14, atol=1e-15, err_msg=k)
