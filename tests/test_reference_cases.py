"""Declarative reference cases (tests/reference/), shared with the Rust
tests: each names its source and its tolerance per quantity."""

import json
import math

import numpy as np
import pytest

import metronet
from conftest import REFERENCE
from metronet import Helmert

TRANSFORM_CASES = sorted((REFERENCE / "transform").glob("*.json"))


def _cov(case, side):
    if f"{side}_covariance" in case:
        return {"cov": np.array(case[f"{side}_covariance"])}
    if f"{side}_sigma" in case:
        return {"sigma": np.array(case[f"{side}_sigma"])}
    return {}


@pytest.mark.parametrize("path", TRANSFORM_CASES, ids=lambda p: p.stem)
def test_transform_case(path):
    case = json.loads(path.read_text())
    kw = {}
    for side in ("source", "target"):
        for k, v in _cov(case, side).items():
            kw[f"{side}_{k}"] = v
    call = lambda: metronet.fit_transform(  # noqa: E731
        case["source_points"], case["target_points"], model=case["model"], method=case["method"], **kw)
    if "expect_error" in case:
        with pytest.raises(metronet.MetronetError, match=case["expect_message"]):
            call()
        return
    fit = call()
    got = {
        "scale": lambda: [fit.scale],
        "rotation": lambda: fit.rotation.ravel(),
        "matrix": lambda: fit.matrix.ravel(),
        "translation": lambda: fit.translation,
        "cost": lambda: [fit.cost],
        "sigma0": lambda: [fit.sigma0],
        "sd_scale": lambda: [math.sqrt(fit.covariance[6, 6])],
        "sd_translation": lambda: np.sqrt(np.diag(fit.covariance)[:3]),
    }
    for key, tol in case["tolerance"].items():
        np.testing.assert_allclose(got[key](), np.ravel(case["expected"][key]), rtol=0, atol=tol, err_msg=key)


def test_all_cases_found():
    assert len(TRANSFORM_CASES) >= 13


ARCSEC = math.pi / (180 * 3600)


def _proj_helmert(p, t=None):
    """A PROJ gie Helmert case (metres, arcsec, ppm; rates per year)."""
    if p.get("fourparam"):
        # PROJ's 4-parameter form is the exact coordinate-frame rotation about z
        # with the scale given as a factor.
        return Helmert([p["x"], p["y"], 0.0], [0.0, 0.0, p["theta_arcsec"] * ARCSEC],
                       (p["s_factor"] - 1) * 1e6, "coordinate_frame", exact=True)
    h = Helmert([p.get("x", 0.0), p.get("y", 0.0), p.get("z", 0.0)],
                np.array([p.get("rx", 0.0), p.get("ry", 0.0), p.get("rz", 0.0)]) * ARCSEC,
                p.get("s", 0.0), p["convention"], exact=p.get("exact", False))
    if t is not None:
        rates = Helmert([p.get("dx", 0.0), p.get("dy", 0.0), p.get("dz", 0.0)],
                        np.array([p.get("drx", 0.0), p.get("dry", 0.0), p.get("drz", 0.0)]) * ARCSEC,
                        p.get("ds", 0.0), p["convention"])
        h = h.at_epoch(rates, p["t_epoch"], t)
    return h


PROJ = json.loads((REFERENCE / "helmert" / "proj_helmert_gie_cases.json").read_text())["cases"]


@pytest.mark.parametrize("case", PROJ, ids=lambda c: c["id"])
def test_proj_gie_helmert(case):
    # Source: OSGeo/PROJ test/gie/*.gie via shared/reference/datasets/proj_helmert_gie_cases.json.
    for pt in case["points"]:
        h = _proj_helmert(case["params"], pt.get("t"))
        got = h.apply(pt["input"])[0]
        tol = pt.get("tolerance_m", case["tolerance_m"])
        np.testing.assert_allclose(got, pt["expected"], rtol=0, atol=tol)
        np.testing.assert_allclose(got, pt["independent_recomputation"], rtol=0, atol=2e-6)


IOGP = {c["id"]: c for c in json.loads((REFERENCE / "helmert" / "iogp_gn7-2_helmert_examples.json").read_text())
        ["cases"]}


def _iogp_helmert(p, convention):
    return Helmert([p["tX"], p["tY"], p["tZ"]], np.array([p["rX_arcsec"], p["rY_arcsec"], p["rZ_arcsec"]]) * ARCSEC,
                   p["dS_ppm"], convention)


@pytest.mark.parametrize("cid,convention", [("gn7-2_position_vector_wgs72_wgs84", "position_vector"),
                                            ("gn7-2_coordinate_frame_wgs72_wgs84", "coordinate_frame")])
def test_iogp_seven_parameter(cid, convention):
    # IOGP GN 7-2, EPSG 9606 / 9607: 0.01 m against the published output,
    # 1e-4 m against the exact evaluation.
    c = IOGP[cid]
    got = _iogp_helmert(c["params"], convention).apply(c["input"])[0]
    np.testing.assert_allclose(got, c["expected_published"], atol=c["tolerance_m"], rtol=0)
    np.testing.assert_allclose(got, c["independent_recomputation"], atol=1e-4, rtol=0)


def test_iogp_sign_convention_matters():
    c = IOGP["gn7-2_coordinate_frame_wgs72_wgs84"]
    wrong = _iogp_helmert(c["params"], "position_vector").apply(c["input"])[0]
    np.testing.assert_allclose(wrong[:2], [3657662.1480, 255758.7820], atol=1e-3, rtol=0)


def test_iogp_time_dependent():
    # EPSG 1053/1056 example: units mm, milliarcsec, ppm and their rates per year.
    c = IOGP["gn7-2_time_dependent_position_vector_itrf2008_gda94"]
    p = c["params"]
    mas = ARCSEC / 1000
    base = Helmert(np.array([p["tX_mm"], p["tY_mm"], p["tZ_mm"]]) / 1000,
                   np.array([p["rX_mas"], p["rY_mas"], p["rZ_mas"]]) * mas, p["dS_ppm"], "position_vector")
    rates = Helmert(np.array([p["dtX_mm_yr"], p["dtY_mm_yr"], p["dtZ_mm_yr"]]) / 1000,
                    np.array([p["drX_mas_yr"], p["drY_mas_yr"], p["drZ_mas_yr"]]) * mas, p["ddS_ppm_yr"],
                    "position_vector")
    got = base.at_epoch(rates, p["t0"], p["t"]).apply(c["input"])[0]
    np.testing.assert_allclose(got, c["independent_recomputation"], atol=1e-4, rtol=0)
    np.testing.assert_allclose(got, c["expected_published"], atol=c["tolerance_m"], rtol=0)


def test_iogp_molodensky_badekas():
    c = IOGP["gn7-2_molodensky_badekas_la_canoa_regven"]
    p = c["params"]
    got = _iogp_helmert(p, p["convention"]).apply(c["input"], pivot=[p["Xp"], p["Yp"], p["Zp"]])[0]
    np.testing.assert_allclose(got, c["expected_published"], atol=c["tolerance_m"], rtol=0)
    np.testing.assert_allclose(got, c["independent_recomputation"], atol=1e-4, rtol=0)
