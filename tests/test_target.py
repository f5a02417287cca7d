"""The laser target ([Yang2015]): the API against Monte Carlo, the 95 %
coverage of the stated uncertainty over many simulated poses, the camera
offset by both calibration methods, spots and maps, and bad input."""

import copy
import json
import math

import numpy as np
import pytest

import metronet
from metronet import cli, target
from metronet.simulate import laser_target as simulate

D = math.pi / 180


def run(*argv):
    return cli.main([str(a) for a in argv])


def incl_of(pitch, roll):
    """The inclinometer's readings of an attitude (conventions.rs)."""
    return math.asin(math.cos(pitch) * math.sin(roll)), pitch


def test_vectorised_api_matches_the_scalar_formulas():
    pitch = np.array([10.0, -5.0, 3.0]) * D
    roll = np.array([10.0, 8.0, -12.0]) * D
    x = np.arcsin(np.cos(pitch) * np.sin(roll))
    p, r = target.pitch_roll(x, pitch)
    np.testing.assert_allclose(p, pitch, atol=1e-15)
    np.testing.assert_allclose(r, roll, atol=1e-15)
    y = target.yaw(0.2, 5 * D, 5 * D, pitch, roll, 0.1 * D)
    assert y.shape == (3,)
    assert target.yaw(0.2, 5 * D, 5 * D, pitch[0], roll[0], 0.1 * D) == pytest.approx(y[0], abs=1e-15)


def test_bulk_poses_equal_the_separate_formulas():
    # 2003 readings (more than one block of eight, with a tail), on the
    # fastest kernels this machine has (named by trig_kernels), against the
    # scalar functions pitch_roll, yaw, roll_std and yaw_std.
    rng = np.random.default_rng(3)
    n = 2003
    theta, mu, nu = rng.uniform(-3, 3, n), rng.uniform(-8, 8, n) * D, rng.uniform(-8, 8, n) * D
    incl_x, incl_y = rng.uniform(-12, 12, n) * D, rng.uniform(-12, 12, n) * D
    s = dict(s_incl=0.005 * D, s_mu=0.01 * D, s_nu=0.02 * D)
    p = target.poses(theta, mu, nu, incl_x, incl_y, delta_alpha=0.3 * D, **s)
    assert target.trig_kernels() in ("libmvec AVX-512", "libmvec AVX2", "std (scalar)")
    pitch, roll = target.pitch_roll(incl_x, incl_y)
    np.testing.assert_allclose(p["yaw"], target.yaw(theta, mu, nu, pitch, roll, 0.3 * D), rtol=0, atol=4e-15)
    np.testing.assert_allclose(p["roll"], roll, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p["s_roll"], target.roll_std(incl_x, incl_y, s["s_incl"]), rtol=4e-15)
    s_yaw = target.yaw_std(mu, nu, pitch, roll, s_mu=s["s_mu"], s_nu=s["s_nu"], s_pitch=s["s_incl"],
                           s_roll=p["s_roll"], delta_alpha=0.3 * D)
    np.testing.assert_allclose(p["s_yaw"], s_yaw, rtol=4e-15)
    # eq. (1): the pitch is the y reading, its sigma the inclinometer's; views, not copies.
    assert np.shares_memory(p["pitch"], incl_y) and not p["pitch"].flags.writeable
    np.testing.assert_array_equal(p["s_pitch"], np.full(n, s["s_incl"]))
    assert all(p[k].flags.c_contiguous for k in ("yaw", "roll", "s_yaw", "s_roll"))


@pytest.mark.parametrize("pitch_deg,roll_deg,mu_deg,nu_deg", [(10, 10, 5, 5), (-8, 4, -3, 6), (12, -11, 8, -2)])
def test_first_order_propagation_matches_monte_carlo(pitch_deg, roll_deg, mu_deg, nu_deg):
    # [Yang2015] combined case and two others: inclinometer 0.005 deg, mapping 0.01 deg.
    pitch, roll = pitch_deg * D, roll_deg * D
    ix, iy = incl_of(pitch, roll)
    s_roll = float(target.roll_std(ix, iy, 0.005 * D))
    s_yaw = float(target.yaw_std(mu_deg * D, nu_deg * D, pitch, roll, s_mu=0.01 * D, s_nu=0.01 * D,
                                 s_pitch=0.005 * D, s_roll=s_roll, s_theta=1 / 3600 * D, s_delta_alpha=0.002 * D))
    mc = target.monte_carlo(0.0, mu_deg * D, nu_deg * D, ix, iy, s_incl=0.005 * D, s_mu=0.01 * D, s_nu=0.01 * D,
                            s_theta=1 / 3600 * D, s_delta_alpha=0.002 * D, samples=200_000, seed=3)
    # 200 000 samples: the sampling error of a standard deviation is 0.16 %;
    # eq. (10) ignores the correlation of pitch and roll, a second-order effect.
    assert mc["yaw"] == pytest.approx(s_yaw, rel=0.02)
    assert mc["roll"] == pytest.approx(s_roll, rel=0.01)
    assert mc["pitch"] == pytest.approx(0.005 * D, rel=0.01)


def _results(tmp_path, doc, name="lt.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    out = tmp_path / (name + ".out.json")
    assert run("pose", path, "-o", out, "--force") == 0
    return json.loads(out.read_text())


def test_stated_uncertainty_covers_95_percent(tmp_path):
    # With delta_alpha known exactly, yaw, pitch and roll errors against the
    # truth fall within 1.96 stated sigmas in about 95 % of 300 poses.
    inside = {"yaw": [], "pitch": [], "roll": []}
    for seed in range(15):
        doc = simulate(poses=20, seed=seed)
        truth = {t["id"]: t for t in doc["truth"]}
        doc["settings"].update(calibrate=False, delta_alpha_deg=truth["delta_alpha"]["yaw_deg"])
        for r in _results(tmp_path, doc)["readings"]:
            for k in inside:
                inside[k].append(abs(r[f"{k}_deg"] - truth[r["id"]][f"{k}_deg"]) < 1.96 * r[f"s_{k}_deg"])
    for k, v in inside.items():
        # 300 trials: the binomial sd of the rate is 1.3 %.
        assert 0.90 < np.mean(v) < 0.99, (k, np.mean(v))


def test_delta_alpha_by_both_calibration_methods(tmp_path):
    doc = simulate(poses=30, seed=4, delta_alpha_deg=0.3)
    res = _results(tmp_path, doc)
    c = res["calibration"]
    assert abs(c["delta_alpha_deg"] - 0.3) < 3 * c["s_delta_alpha_deg"]
    assert abs(c["per_pose_mean_deg"] - 0.3) < 3 * c["s_delta_alpha_deg"]
    np.testing.assert_allclose(c["prism_offset_mm"], [150.0, -40.0, 60.0], atol=0.1)


def _frame(cx, cy, sigma=1.6, peak=3000.0, seed=0):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:48, 0:64]
    return 200 + peak * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * sigma**2)) + rng.normal(0, 8, x.shape)


def test_spot_centre_and_refusals(tmp_path):
    worst = max(np.abs(np.array(target.spot_centre(_frame(30.3 + k * 0.1, 20.7, seed=k))) -
                       [30.3 + k * 0.1, 20.7]).max() for k in range(20))
    assert worst < 0.1
    path = tmp_path / "frame.npy"
    np.save(path, _frame(25.25, 18.5))
    assert target.spot_centre(path) == pytest.approx((25.25, 18.5), abs=0.1)
    from PIL import Image

    png = tmp_path / "frame.png"
    Image.fromarray(np.clip(_frame(40.5, 22.25, peak=200.0) - 150, 0, 255).astype(np.uint8)).save(png)
    assert target.spot_centre(png) == pytest.approx((40.5, 22.25), abs=0.1)
    with pytest.raises(metronet.InputError, match="not a readable image"):
        (tmp_path / "bad.png").write_text("not an image")
        target.spot_centre(tmp_path / "bad.png")
    with pytest.raises(metronet.InputError, match="saturated"):
        target.spot_centre(_frame(30, 20), saturation=2000.0)
    with pytest.raises(metronet.InputError, match="edge"):
        target.spot_centre(_frame(0.2, 20))
    with pytest.raises(metronet.InputError, match="at least 10"):
        target.spot_centre(_frame(30, 20, sigma=0.4))


def test_calibration_map_refuses_to_extrapolate():
    xs, ys = np.meshgrid(np.arange(0, 641, 40.0), np.arange(0, 481, 40.0))
    m = target.CalibrationMap(xs, ys, np.arctan((xs - 320) / 800), np.arctan((ys - 240) / 800))
    assert m.kind == "grid"
    mu, nu = m(100.0, 100.0)
    assert float(mu) == pytest.approx(math.atan(-220 / 800), abs=1e-5)
    with pytest.raises(metronet.InputError, match="outside the calibrated area") as e:
        m([10.0, 700.0, 20.0], [10.0, 10.0, -5.0])
    assert [p.index for p in e.value.problems] == [1, 2]


def _broken_pose_docs():
    base = simulate(poses=6, seed=2)

    def edit(i, **kw):
        d = copy.deepcopy(base)
        d["readings"][i].update(kw)
        return d

    yield "inclinometer out of range", edit(2, incl_x_deg=16.0), ["record 3", "outside its range"], 2
    d = copy.deepcopy(base)
    d["settings"]["inclinometer_range_deg"] = 90.0
    d["readings"][1].update(incl_x_deg=80.0, incl_y_deg=30.0)
    yield "no attitude gives it", d, ["record 2", "no attitude"], 2
    yield "spot outside", edit(0, spot_x_px=700.0), ["record 1", "outside the calibrated area"], 2
    d = copy.deepcopy(base)
    d["calibration"].append(dict(d["calibration"][5]))
    yield "duplicate calibration", d, ["table 'calibration'", "duplicate"], 2
    d = copy.deepcopy(base)
    d["calibration"][3]["mu_deg"] = 50.0
    yield "non-monotonic calibration", d, ["table 'calibration'", "not monotonic"], 2
    d = copy.deepcopy(base)
    for r in d["readings"][1:]:
        for k in list(r):
            if k.startswith("prism_"):
                del r[k]
    yield "too few prism poses", d, ["at least 2 readings"], 2
    d = copy.deepcopy(base)
    for r in d["readings"]:
        r["incl_x_deg"] = r["incl_y_deg"] = 0.0
    yield "level prism poses", d, ["pitch or roll"], 3


CASES = list(_broken_pose_docs())


@pytest.mark.parametrize("name,doc,needles,code", CASES, ids=[c[0] for c in CASES])
def test_bad_pose_input(tmp_path, capsys, name, doc, needles, code):
    path = tmp_path / "lt.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "out.json"
    assert run("pose", path, "-o", out) == code
    err = capsys.readouterr().err
    for n in needles:
        assert n in err, f"{name}: {n!r} not in {err!r}"
    assert not out.exists()


def test_a_bad_calibration_pose_is_flagged(tmp_path, capsys):
    doc = simulate(poses=10, seed=5)
    doc["readings"][3]["prism_x_mm"] += 5.0
    path = tmp_path / "lt.json"
    path.write_text(json.dumps(doc))
    assert run("pose", path, "-o", tmp_path / "o.json") == 0
    assert "sigma0" in capsys.readouterr().err


def test_cli_simulate_and_pose_xlsx(tmp_path):
    book = tmp_path / "lt.xlsx"
    assert run("simulate", "laser-target", book) == 0
    assert run("pose", book) == 0
    assert (tmp_path / "lt-results.xlsx").exists()
