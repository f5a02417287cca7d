"""A network's results as a transformation's table (issue 16): the points
of a results file, pasted or written as they come (sx_mm .., sxy_mm2 ..),
are weighted with their full covariance, never silently with unit weights.
The expected fit is the API's, given the adjustment's own covariances
(NetworkAdjustment.point_covariance), not the columns."""

import json

import numpy as np
import pytest

import metronet
from metronet import cli, simulate
from metronet.io import files


def run(*argv):
    return cli.main([str(a) for a in argv])


@pytest.fixture(scope="module")
def adjusted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("net")
    survey = folder / "sled.json"
    files.save_document(survey, simulate.rocket_sled_tables(markers=60, seed=4), force=True)
    result = metronet.load_network(survey).adjust()
    out = folder / "r.json"
    assert run("adjust", survey, "-o", out) == 0
    return result, json.loads(out.read_text())


def moved(xyz):
    """A rigid motion of the points (rotation about z by 0.3 rad and a tilt,
    a shift), the source frame of the test."""
    c, s = np.cos(0.3), np.sin(0.3)
    r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, np.cos(0.01), -np.sin(0.01)], [0.0, np.sin(0.01), np.cos(0.01)]])
    return xyz @ r.T + np.array([1000.0, -2000.0, 30.0])


def test_network_results_weigh_a_transformation_with_their_covariance(adjusted, tmp_path):
    result, res = adjusted
    # Spread along and across the track (markers and the temporary points beside it).
    points = [p for p in res["points"] if p["role"] in ("marker", "temporary") and p["sx_mm"] > 0][::5]
    n = len(points)
    ids = [p["id"] for p in points]
    xyz = np.array([[p["x_mm"], p["y_mm"], p["z_mm"]] for p in points])
    rng = np.random.default_rng(2)
    source = moved(xyz) + rng.normal(0, 0.05, xyz.shape)
    doc = {"source": [{"id": i, "x_mm": x, "y_mm": y, "z_mm": z, "s_x_mm": 0.05, "s_y_mm": 0.05, "s_z_mm": 0.05}
                      for i, (x, y, z) in zip(ids, source.tolist())],
           # The results' rows as they are, every column (role, ellipsoid, h_mm: not read, warned of).
           "target": points, "settings": {"model": "rigid", "method": "wtls"}}
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "fit-results.json"
    assert run("transform", path, "-o", out) == 0
    got = json.loads(out.read_text())
    index = {p: k for k, p in enumerate(result.network.point_ids)}
    cov = result.point_covariance[[index[i] for i in ids]]
    assert np.abs(cov[:, 0, 1]).max() > 1e-4   # the covariances matter here
    expected = metronet.fit_transform(source, xyz, model="rigid", method="wtls",
                                      source_sigma=np.full((n, 3), 0.05), target_cov=cov)
    np.testing.assert_allclose(got["matrix"], expected.matrix.ravel(), atol=1e-12)
    np.testing.assert_allclose(got["translation"], expected.translation, atol=1e-9)
    assert got["sigma0"] == pytest.approx(expected.sigma0, rel=1e-9)
    # Without the covariances (sx, sy, sz only) the fit differs: they were read.
    plain = metronet.fit_transform(source, xyz, model="rigid", method="wtls", source_sigma=np.full((n, 3), 0.05),
                                   target_sigma=np.sqrt(np.diagonal(cov, axis1=1, axis2=2)))
    assert abs(plain.sigma0 - expected.sigma0) > 1e-6


def test_both_kinds_of_sigma_or_a_broken_covariance_refused(adjusted, tmp_path, capsys):
    _, res = adjusted
    points = [dict(p) for p in res["points"] if p["role"] == "marker" and p["sx_mm"] > 0][:6]
    source = [{"id": p["id"], "x_mm": p["x_mm"], "y_mm": p["y_mm"], "z_mm": p["z_mm"]} for p in points]
    points[0]["s_x_mm"] = 0.1
    points[2]["sxy_mm2"] = 10.0 * points[2]["sx_mm"] * points[2]["sy_mm"]
    points[3]["syz_mm2"] = None
    for rows, needle in ((points, "give the readings' scatter (s_x_mm) or a result's standard deviations"),
                         ([{k: v for k, v in p.items() if k != "s_x_mm"} for p in points],
                          "record 3, column 'sxy_mm2': sx_mm .. and sxy_mm2 .. are not a covariance")):
        path = tmp_path / "bad.json"
        path.write_text(json.dumps({"source": source, "target": rows}))
        assert run("transform", path, "-o", tmp_path / "out.json") == 2
        err = capsys.readouterr().err
        assert needle in err, err
    assert "record 4, column 'syz_mm2': empty" in err
    # A point the network's datum holds (sigma 0) cannot weigh a fit.
    held = [dict(p, sx_mm=0.0) if k == 1 else p for k, p in enumerate(res["points"][:6])]
    path.write_text(json.dumps({"source": source, "target": held}))
    assert run("transform", path, "-o", tmp_path / "out.json") == 2
    assert "record 2, column 'sx_mm': expected a number greater than 0, got 0" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()
