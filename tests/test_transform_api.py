"""The Python transformation API: the error mapping, the paper's indirect
iteration, propagation through `apply`. (Exact recovery for every model and
method, and invariance under relabelling and translation, are the core's
tests: rust/core/src/transform/tests.rs.)"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import metronet
from metronet import _core, errors


def _truth(model, rotvec, scale):
    r = Rotation.from_rotvec(rotvec).as_matrix()
    if model == "rigid":
        return r
    if model == "similarity":
        return scale * r
    return r @ np.array([[1.001, 0.002, 0.0], [0.0, 0.999, 0.003], [0.001, 0.0, 1.0]])


def _noisy(seed, n=8):
    rng = np.random.default_rng(seed)
    src_true = rng.uniform(-5000, 5000, (n, 3))
    s = _truth("similarity", [0.1, -0.2, 0.9], 1.0001)
    tgt_true = src_true @ s.T + [100.0, 200.0, 300.0]
    return src_true + rng.normal(0, 0.05, (n, 3)), tgt_true + rng.normal(0, 0.1, (n, 3))


def test_every_core_error_maps_to_a_class():
    for kind in _core.error_kinds():
        assert kind in errors.CORE_KINDS, kind
        assert issubclass(errors.CORE_KINDS[kind], metronet.MetronetError)
    families = {metronet.InputError: 2, metronet.UndeterminedError: 3}
    for kind, cls in errors.CORE_KINDS.items():
        if kind != "Internal":
            family = next(f for f in families if issubclass(cls, f))
            assert cls.exit_code == families[family], kind


def test_collinear_points_raise_a_datum_defect_naming_the_motion():
    line = np.outer(np.arange(5), [1.0, 0.0, 0.0]) * 1000
    with pytest.raises(metronet.DatumDefectError) as e:
        metronet.fit_transform(line, line)
    assert e.value.exit_code == 3
    assert "rotation about the line" in e.value.free_motions[0]
    assert "[1.0000, 0.0000, 0.0000]" in e.value.free_motions[0]


def test_too_few_points_carry_their_counts():
    pts = np.eye(3) * 1000
    with pytest.raises(metronet.TooFewPointsError, match="at least 4 points") as e:
        metronet.fit_transform(pts, pts, model="affine")
    assert (e.value.model, e.value.needed, e.value.given) == ("affine", 4, 3)


def test_an_unknown_option_carries_its_fields():
    pts = np.random.default_rng(0).uniform(-1000, 1000, (6, 3))
    with pytest.raises(metronet.UnknownOptionError) as e:
        metronet.Transformation("projective", np.eye(3), np.zeros(3)).apply(pts)
    assert (e.value.option, e.value.value) == ("model", "projective")
    assert e.value.expected == ["rigid", "similarity", "affine"]


def test_bad_values_are_located_and_never_panic():
    src, tgt = _noisy(1, 5)
    cov = np.tile(np.eye(3), (5, 1, 1))
    cov[2, 0, 0] = -1.0
    cov[4] = np.nan
    with pytest.raises(metronet.InputError) as e:
        metronet.fit_transform(src, tgt, target_cov=cov)
    where = [(p.table, p.index) for p in e.value.problems]
    assert where == [("target covariance", 2), ("target covariance", 4)]
    with pytest.raises(metronet.InputError, match="setting 'model': expected one of rigid, similarity, affine"):
        metronet.fit_transform(src, tgt, model="projective")


def test_paper_indirect_iteration_agrees_with_rigorous():
    # [LiZhaoLin2015] eqs. (5)-(8) against the Schur-eliminated solution.
    src, tgt = _noisy(7, 9)
    rng = np.random.default_rng(3)
    cs = np.array([np.diag(rng.uniform(0.01, 0.05, 3) ** 2) for _ in range(9)])
    ct = np.array([np.diag(rng.uniform(0.05, 0.1, 3) ** 2) for _ in range(9)])
    paper = metronet.fit_affine_indirect(src, tgt, cs, ct)
    rigorous = metronet.fit_transform(src, tgt, model="affine", method="wtls", source_cov=cs, target_cov=ct)
    assert paper.converged
    np.testing.assert_allclose(paper.matrix, rigorous.matrix, atol=1e-10)
    np.testing.assert_allclose(paper.translation, rigorous.translation, atol=1e-6)
    assert paper.sigma0 == pytest.approx(rigorous.sigma0, rel=1e-8)


def test_apply_covariance_matches_monte_carlo():
    # Refit on 300 resampled data sets and carry one point across each time:
    # the spread of the carried point against the linear propagation.
    rng = np.random.default_rng(5)
    src_true = rng.uniform(-3000, 3000, (7, 3))
    s = _truth("similarity", [0.0, 0.1, 0.5], 1.0)
    tgt_true = src_true @ s.T
    x = np.array([[8000.0, -6000.0, 1000.0]])
    carried, predicted = [], None
    for _ in range(300):
        fit = metronet.fit_transform(src_true + rng.normal(0, 0.1, (7, 3)), tgt_true + rng.normal(0, 0.1, (7, 3)),
                                     source_sigma=np.full((7, 3), 0.1), target_sigma=np.full((7, 3), 0.1))
        y, c = fit.apply(x)
        carried.append(y[0])
        # The covariance is scaled by sigma0^2; unscale for a priori comparison.
        predicted = c[0] / fit.sigma0**2
    spread = np.var(np.array(carried), axis=0, ddof=1)
    np.testing.assert_allclose(spread / np.diag(predicted), 1.0, atol=0.25)


def test_helmert_round_trip_through_a_fit():
    src, tgt = _noisy(11)
    fit = metronet.fit_transform(src, tgt, model="similarity", method="ls")
    for convention in ("position_vector", "coordinate_frame"):
        h = metronet.Helmert.inverse(fit.transformation, convention, exact=True)
        back = h.forward()
        np.testing.assert_allclose(back.matrix, fit.matrix, atol=1e-14)
        np.testing.assert_allclose(h.apply(src), src @ fit.matrix.T + fit.translation, atol=1e-8)
    pv = metronet.Helmert.inverse(fit.transformation, "position_vector")
    cf = metronet.Helmert.inverse(fit.transformation, "coordinate_frame")
    # To first order the two conventions differ by the sign of the rotations.
    small = metronet.Helmert.inverse(metronet.Helmert([0, 0, 0], [1e-6, -2e-6, 3e-6], 0.0, "position_vector",
                                                      exact=True).forward(), "coordinate_frame", exact=False)
    # second order: products of the angles, ~1e-11 rad
    np.testing.assert_allclose(small.rotation_rad, [-1e-6, 2e-6, -3e-6], rtol=0, atol=1e-11)
    assert pv.ds_ppm == pytest.approx(cf.ds_ppm)
