"""The Python transformation API: properties (hypothesis), the error
mapping, the paper's indirect iteration, propagation through `apply`."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import metronet
from metronet import _core, errors
from metronet.transform import METHODS, MODELS


def _truth(model, rotvec, scale):
    r = Rotation.from_rotvec(rotvec).as_matrix()
    if model == "rigid":
        return r
    if model == "similarity":
        return scale * r
    return r @ np.array([[1.001, 0.002, 0.0], [0.0, 0.999, 0.003], [0.001, 0.0, 1.0]])


@settings(max_examples=30, deadline=None)
@given(
    rotvec=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
    scale=st.floats(0.9, 1.1),
    seed=st.integers(0, 10_000),
)
def test_noise_free_recovery_all_nine_pairs(rotvec, scale, seed):
    rng = np.random.default_rng(seed)
    src = rng.uniform(-10_000, 10_000, (6, 3))
    t = np.array([1234.5, -987.6, 55.0])
    cov = np.array([np.diag(rng.uniform(0.01, 0.1, 3)) for _ in range(6)])
    for model in MODELS:
        s = _truth(model, rotvec, scale)
        tgt = src @ s.T + t
        for method in METHODS:
            fit = metronet.fit_transform(src, tgt, model=model, method=method, source_cov=cov, target_cov=cov)
            np.testing.assert_allclose(fit.matrix, s, atol=1e-11)
            np.testing.assert_allclose(fit.translation, t, atol=1e-7)
            if fit.rotation is not None:
                np.testing.assert_allclose(fit.rotation @ fit.rotation.T, np.eye(3), atol=1e-14)
                assert abs(np.linalg.det(fit.rotation) - 1) < 1e-14


def _noisy(seed, n=8):
    rng = np.random.default_rng(seed)
    src_true = rng.uniform(-5000, 5000, (n, 3))
    s = _truth("similarity", [0.1, -0.2, 0.9], 1.0001)
    tgt_true = src_true @ s.T + [100.0, 200.0, 300.0]
    return src_true + rng.normal(0, 0.05, (n, 3)), tgt_true + rng.normal(0, 0.1, (n, 3))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), shift=st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3))
def test_invariant_under_relabelling_and_translation(seed, shift):
    src, tgt = _noisy(seed)
    sig_s, sig_t = np.full_like(src, 0.05), np.full_like(tgt, 0.1)
    base = metronet.fit_transform(src, tgt, source_sigma=sig_s, target_sigma=sig_t)
    perm = np.random.default_rng(seed).permutation(len(src))
    relabelled = metronet.fit_transform(src[perm], tgt[perm], source_sigma=sig_s, target_sigma=sig_t)
    np.testing.assert_allclose(relabelled.matrix, base.matrix, atol=1e-12)
    np.testing.assert_allclose(relabelled.residual_target, base.residual_target[perm], atol=1e-8)
    moved = metronet.fit_transform(src + shift, tgt, source_sigma=sig_s, target_sigma=sig_t)
    np.testing.assert_allclose(moved.matrix, base.matrix, atol=1e-11)
    np.testing.assert_allclose(moved.translation, base.translation - base.matrix @ shift, atol=1e-5)
    assert moved.cost == pytest.approx(base.cost, rel=1e-7)


def test_every_core_error_maps_to_a_class():
    for kind in _core.error_kinds():
        assert kind in errors.CORE_KINDS, kind
        assert issubclass(errors.CORE_KINDS[kind], metronet.MetronetError)


def test_collinear_points_raise_undetermined_naming_the_motion():
    line = np.outer(np.arange(5), [1.0, 0.0, 0.0]) * 1000
    with pytest.raises(metronet.UndeterminedError) as e:
        metronet.fit_transform(line, line)
    assert e.value.exit_code == 3
    assert "rotation about the line" in e.value.free_motions[0]
    assert "[1.0000, 0.0000, 0.0000]" in e.value.free_motions[0]


def test_too_few_points():
    pts = np.eye(3) * 1000
    with pytest.raises(metronet.UndeterminedError, match="at least 4 points"):
        metronet.fit_transform(pts, pts, model="affine")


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
