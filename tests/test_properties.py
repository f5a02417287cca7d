"""Properties of the network adjustment that any survey must have: the
results do not depend on the order of the tables' rows (points and
stations are matched by id), in the track datum (its points named in the
settings) and the free one, on the sphere and the flat earth model."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import metronet
from metronet.simulate import rocket_sled


def _by_id(result):
    points = {p["id"]: p for p in result.points_table()}
    return points, result.summary


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(1, 1000), markers=st.integers(40, 80), order=st.randoms(use_true_random=False),
       datum=st.sampled_from([("track", "sphere"), ("free", "sphere"), ("free", "flat")]))
def test_results_do_not_depend_on_table_order(tmp_path, seed, markers, order, datum):
    doc = rocket_sled(markers=markers, seed=seed)
    doc.pop("truth"), doc.pop("truth_stations")
    shuffled = {k: (order.sample(v, len(v)) if isinstance(v, list) else v) for k, v in doc.items()}
    results = []
    for name, d in (("a.json", doc), ("b.json", shuffled)):
        path = tmp_path / name
        path.write_text(json.dumps(d))
        results.append(_by_id(metronet.load_network(path).adjust(datum=datum[0], earth_model=datum[1])))
    (pa, sa), (pb, sb) = results
    assert sb["sigma0"] == pytest.approx(sa["sigma0"], rel=1e-10)
    assert sa["dof"] == sb["dof"]
    for pid, a in pa.items():
        b = pb[pid]
        xyz = [k + "_mm" for k in "xyz"]
        assert np.allclose([a[k] for k in xyz], [b[k] for k in xyz], rtol=0, atol=1e-6), pid
        sd = ["s" + k for k in xyz]
        assert np.allclose([a[k] for k in sd], [b[k] for k in sd], rtol=1e-9, atol=1e-12), pid

