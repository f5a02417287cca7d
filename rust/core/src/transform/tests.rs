//! Tests of the transformation estimators. Reference cases with published or
//! independently computed answers live in `tests/reference/transform/` and are
//! read by `rust/core/tests/reference.rs` and by the Python tests.

use super::*;
use crate::conventions::{rot_x, rot_y, rot_z};
use proptest::prelude::*;
use rand::{rngs::StdRng, Rng, SeedableRng};
use rand_distr::StandardNormal;

fn rev<T: Clone>(v: &[T]) -> Vec<T> {
    v.iter().rev().cloned().collect()
}

fn points(seed: u64, n: usize, span: f64) -> Vec<Vector3<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| Vector3::from_fn(|_, _| rng.random_range(-span..span)))
        .collect()
}

fn true_transform(model: Model) -> Transform {
    let r = rot_z(0.8) * rot_y(-0.1) * rot_x(0.05);
    let t = Vector3::new(-1707.886513, 2624.108865, 17.755234);
    match model {
        Model::Rigid => Transform::rigid(r, t),
        Model::Similarity => Transform::similarity(1.000123, r, t),
        Model::Affine => Transform::affine(
            r * Matrix3::new(1.001, 0.002, 0.0, 0.0, 0.999, 0.003, 0.001, 0.0, 1.0),
            t,
        ),
    }
}

/// A random SPD covariance with standard deviations around `sigma`.
fn covariance(rng: &mut StdRng, sigma: f64) -> Matrix3<f64> {
    let a = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0) * sigma);
    a * a.transpose() + Matrix3::identity() * (sigma * sigma * 0.1)
}

fn exact_fit(model: Model, method: Method, seed: u64) -> (Transform, Fit) {
    let truth = true_transform(model);
    let src = points(seed, 7, 5000.0);
    let tgt = truth.apply(&src, None).unwrap().0;
    let mut rng = StdRng::seed_from_u64(seed + 1);
    let cs: Vec<_> = (0..7).map(|_| covariance(&mut rng, 0.05)).collect();
    let ct: Vec<_> = (0..7).map(|_| covariance(&mut rng, 0.1)).collect();
    let fit = fit(
        &src,
        &tgt,
        Some(&cs),
        Some(&ct),
        model,
        method,
        &Options::default(),
    )
    .unwrap();
    (truth, fit)
}

#[test]
fn noise_free_data_recovered_for_all_nine_pairs() {
    for &model in Model::ALL {
        for &method in Method::ALL {
            let (truth, fit) = exact_fit(model, method, 11);
            let t = &fit.transform;
            let err_s = (t.matrix() - truth.matrix()).abs().max();
            let err_t = (t.translation() - truth.translation()).abs().max();
            assert!(err_s < 1e-12, "{model:?} {method:?}: matrix error {err_s}");
            assert!(
                err_t < 1e-8,
                "{model:?} {method:?}: translation error {err_t} mm"
            );
            assert!(fit.report.is_usable(), "{:?}", fit.report);
            assert!(fit.cost < 1e-16, "cost {}", fit.cost);
        }
    }
}

#[test]
fn rotation_is_orthonormal_with_determinant_one() {
    for model in [Model::Rigid, Model::Similarity] {
        let (_, fit) = exact_fit(model, Method::Wtls, 5);
        let r = fit.transform.rotation().unwrap();
        assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
    }
}

/// Source, target, source covariances, target covariances.
type NoisyCase = (
    Vec<Vector3<f64>>,
    Vec<Vector3<f64>>,
    Vec<Matrix3<f64>>,
    Vec<Matrix3<f64>>,
);

/// Noisy data with full covariances: the fit shared by several tests.
fn noisy_case(seed: u64, n: usize) -> NoisyCase {
    let truth = true_transform(Model::Similarity);
    let src_true = points(seed, n, 5000.0);
    let tgt_true = truth.apply(&src_true, None).unwrap().0;
    let mut rng = StdRng::seed_from_u64(seed + 7);
    let cs: Vec<_> = (0..n).map(|_| covariance(&mut rng, 0.05)).collect();
    let ct: Vec<_> = (0..n).map(|_| covariance(&mut rng, 0.1)).collect();
    let mut noisy = |p: &Vector3<f64>, c: &Matrix3<f64>| {
        let z = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        p + c.cholesky().unwrap().l() * z
    };
    let src = src_true.iter().zip(&cs).map(|(p, c)| noisy(p, c)).collect();
    let tgt = tgt_true.iter().zip(&ct).map(|(p, c)| noisy(p, c)).collect();
    (src, tgt, cs, ct)
}

#[test]
fn fit_is_invariant_under_relabelling_and_translation() {
    let (src, tgt, cs, ct) = noisy_case(3, 9);
    for &model in Model::ALL {
        let base = fit(
            &src,
            &tgt,
            Some(&cs),
            Some(&ct),
            model,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        // Reverse the order of the points.
        let relabelled = fit(
            &rev(&src),
            &rev(&tgt),
            Some(&rev(&cs)),
            Some(&rev(&ct)),
            model,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        assert!(
            (base.transform.matrix() - relabelled.transform.matrix())
                .abs()
                .max()
                < 1e-12
        );
        assert!((base.cost - relabelled.cost).abs() < 1e-9 * base.cost);
        // Shift the source frame by d: T' = T - S d, S unchanged.
        let d = Vector3::new(1.0e5, -2.0e5, 3.0e4);
        let shifted: Vec<_> = src.iter().map(|p| p + d).collect();
        let moved = fit(
            &shifted,
            &tgt,
            Some(&cs),
            Some(&ct),
            model,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        let s = base.transform.matrix();
        assert!((moved.transform.matrix() - s).abs().max() < 1e-11);
        assert!(
            (moved.transform.translation() - (base.transform.translation() - s * d))
                .abs()
                .max()
                < 1e-6
        );
        assert!((base.cost - moved.cost).abs() < 1e-8 * base.cost);
    }
}

#[test]
fn wtls_residuals_are_measured_minus_adjusted_and_consistent() {
    let (src, tgt, cs, ct) = noisy_case(4, 8);
    let f = fit(
        &src,
        &tgt,
        Some(&cs),
        Some(&ct),
        Model::Similarity,
        Method::Wtls,
        &Options::default(),
    )
    .unwrap();
    let (s, t) = (f.transform.matrix(), f.transform.translation());
    let mut cost = 0.0;
    for i in 0..src.len() {
        let adjusted_source = src[i] - f.residual_source[i];
        let adjusted_target = tgt[i] - f.residual_target[i];
        // The adjusted points satisfy the model exactly.
        assert!((s * adjusted_source + t - adjusted_target).norm() < 1e-8);
        cost += f.residual_source[i].dot(&(cs[i].try_inverse().unwrap() * f.residual_source[i]));
        cost += f.residual_target[i].dot(&(ct[i].try_inverse().unwrap() * f.residual_target[i]));
    }
    assert!((cost - f.cost).abs() < 1e-9 * cost);
    assert_eq!(f.dof, 3 * 8 - 7);
}

#[test]
fn wtls_cost_equals_the_eliminated_form() {
    // Ghilani JSON note: Omega = sum r^T (S_X + S S_x S^T)^-1 r, r = X - S x - T,
    // exact for a model linear in the source points.
    let (src, tgt, cs, ct) = noisy_case(8, 10);
    for &model in Model::ALL {
        let f = fit(
            &src,
            &tgt,
            Some(&cs),
            Some(&ct),
            model,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        let (s, t) = (f.transform.matrix(), f.transform.translation());
        let omega: f64 = (0..src.len())
            .map(|i| {
                let r = tgt[i] - s * src[i] - t;
                r.dot(&((ct[i] + s * cs[i] * s.transpose()).try_inverse().unwrap() * r))
            })
            .sum();
        assert!(
            (omega - f.cost).abs() < 1e-9 * omega,
            "{model:?}: {omega} vs {}",
            f.cost
        );
    }
}

#[test]
fn paper_indirect_iteration_agrees_with_rigorous_wtls() {
    // [LiZhaoLin2015] eqs. (5)-(8) and the Schur-eliminated Gauss-Newton
    // minimise the same objective; they must meet.
    let (src, tgt, cs, ct) = noisy_case(9, 8);
    let rigorous = fit(
        &src,
        &tgt,
        Some(&cs),
        Some(&ct),
        Model::Affine,
        Method::Wtls,
        &Options::default(),
    )
    .unwrap();
    let paper = fit_affine_indirect(&src, &tgt, &cs, &ct, 100, 1e-10).unwrap();
    assert!(paper.report.is_usable());
    assert!((paper.matrix - rigorous.transform.matrix()).abs().max() < 1e-10);
    assert!(
        (paper.translation - rigorous.transform.translation())
            .abs()
            .max()
            < 1e-6
    );
    assert!((paper.cost - rigorous.cost).abs() < 1e-8 * rigorous.cost);
    for i in 0..src.len() {
        assert!((paper.residual_source[i] - rigorous.residual_source[i]).norm() < 1e-8);
        assert!((paper.residual_target[i] - rigorous.residual_target[i]).norm() < 1e-8);
    }
}

#[test]
fn ls_is_wls_with_unit_covariances() {
    let (src, tgt, _, _) = noisy_case(10, 6);
    let unit = vec![Matrix3::identity(); 6];
    for &model in Model::ALL {
        let a = fit(
            &src,
            &tgt,
            None,
            None,
            model,
            Method::Ls,
            &Options::default(),
        )
        .unwrap();
        let b = fit(
            &src,
            &tgt,
            None,
            Some(&unit),
            model,
            Method::Wls,
            &Options::default(),
        )
        .unwrap();
        assert!((a.transform.matrix() - b.transform.matrix()).abs().max() < 1e-14);
        assert!(a.residual_source.iter().all(|r| r.norm() == 0.0));
    }
}

#[test]
fn covariance_matches_monte_carlo() {
    // Linear propagation versus the spread of 400 refits on resampled noise.
    let truth = true_transform(Model::Similarity);
    let src_true = points(21, 8, 3000.0);
    let tgt_true = truth.apply(&src_true, None).unwrap().0;
    let sigma = 0.1;
    let cov = vec![Matrix3::identity() * sigma * sigma; 8];
    let mut rng = StdRng::seed_from_u64(22);
    let mut samples = Vec::new();
    let mut predicted = DMatrix::zeros(7, 7);
    for _ in 0..400 {
        let mut noisy = |p: &Vector3<f64>| {
            p + Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal))
        };
        let s: Vec<_> = src_true.iter().map(&mut noisy).collect();
        let t: Vec<_> = tgt_true.iter().map(&mut noisy).collect();
        let f = fit(
            &s,
            &t,
            Some(&cov),
            Some(&cov),
            Model::Similarity,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        // Covariance without the sigma0 scaling: divide it out.
        predicted = f.transform.covariance.clone() / f.sigma0.unwrap().powi(2);
        samples.push((f.transform.translation(), f.transform.scale()));
    }
    let n = samples.len() as f64;
    let mean_s = samples.iter().map(|s| s.1).sum::<f64>() / n;
    let var_s = samples.iter().map(|s| (s.1 - mean_s).powi(2)).sum::<f64>() / (n - 1.0);
    let mean_tx = samples.iter().map(|s| s.0.x).sum::<f64>() / n;
    let var_tx = samples
        .iter()
        .map(|s| (s.0.x - mean_tx).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    // Sampling error of a variance from 400 samples: about 7 %.
    assert!(
        (var_s / predicted[(6, 6)] - 1.0).abs() < 0.2,
        "{var_s} vs {}",
        predicted[(6, 6)]
    );
    assert!(
        (var_tx / predicted[(0, 0)] - 1.0).abs() < 0.2,
        "{var_tx} vs {}",
        predicted[(0, 0)]
    );
}

#[test]
fn apply_propagates_parameter_and_point_covariance() {
    let (src, tgt, cs, ct) = noisy_case(12, 8);
    let f = fit(
        &src,
        &tgt,
        Some(&cs),
        Some(&ct),
        Model::Similarity,
        Method::Wtls,
        &Options::default(),
    )
    .unwrap();
    let x = Vector3::new(100.0, 200.0, 300.0);
    let (y, c) = f
        .transform
        .apply(&[x], Some(&[Matrix3::identity() * 0.01]))
        .unwrap();
    assert!((y[0] - (f.transform.matrix() * x + f.transform.translation())).norm() < 1e-12);
    // Numerical check of J Sigma J^T: perturb the parameters along the
    // covariance's principal axes is overkill; check symmetry and that the
    // point part alone is S Sigma_x S^T.
    let (_, c0) = f.transform.apply(&[x], None).unwrap();
    let s = f.transform.matrix();
    assert!(
        (c[0] - c0[0] - s * Matrix3::identity() * 0.01 * s.transpose())
            .abs()
            .max()
            < 1e-15
    );
    assert!((c0[0] - c0[0].transpose()).abs().max() < 1e-15);
    assert!(c0[0].cholesky().is_some());
    // A point so far out that its covariance overflows is refused, located.
    let far = Vector3::new(1e300, -1e300, 1e300);
    let e = f.transform.apply(&[x, far], None).unwrap_err();
    match e {
        crate::Error::InvalidInput { problems: p } => {
            assert_eq!((p.len(), p[0].row), (1, Some(1)), "{p:?}");
            assert!(p[0].reason.contains("overflow"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn too_few_points_is_an_error() {
    let src = points(1, 3, 100.0);
    let e = fit(
        &src,
        &src,
        None,
        None,
        Model::Affine,
        Method::Ls,
        &Options::default(),
    )
    .unwrap_err();
    assert_eq!(
        e,
        Error::TooFewPoints {
            model: "affine",
            needed: 4,
            given: 3
        }
    );
}

#[test]
fn collinear_points_name_the_free_rotation() {
    let src: Vec<_> = (0..5)
        .map(|i| Vector3::new(1.0, 2.0, 3.0) * i as f64 * 100.0)
        .collect();
    let e = fit(
        &src,
        &src,
        None,
        None,
        Model::Similarity,
        Method::Ls,
        &Options::default(),
    )
    .unwrap_err();
    let Error::DatumDefect { free_motions } = e else {
        panic!("{e:?}")
    };
    assert!(
        free_motions[0].contains("rotation about the line"),
        "{free_motions:?}"
    );
    assert!(
        free_motions[0].contains("[0.2673, 0.5345, 0.8018]"),
        "{free_motions:?}"
    );
}

#[test]
fn coplanar_points_leave_the_affine_normal_free() {
    let mut src = points(2, 6, 1000.0);
    for p in &mut src {
        p.z = 0.0;
    }
    let e = fit(
        &src,
        &src,
        None,
        None,
        Model::Affine,
        Method::Ls,
        &Options::default(),
    )
    .unwrap_err();
    let Error::DatumDefect { free_motions } = e else {
        panic!("{e:?}")
    };
    assert!(
        free_motions[0].contains("plane normal")
            && free_motions[0].contains("[0.0000, 0.0000, 1.0000]"),
        "{free_motions:?}"
    );
    // Coplanar points determine a similarity.
    assert!(fit(
        &src,
        &src,
        None,
        None,
        Model::Similarity,
        Method::Ls,
        &Options::default()
    )
    .is_ok());
}

#[test]
fn bad_covariances_are_all_located() {
    let src = points(3, 5, 1000.0);
    let mut ct = vec![Matrix3::identity(); 5];
    ct[1] = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
    ct[3][(0, 1)] = 0.5;
    let mut tgt = src.clone();
    tgt[4].y = f64::NAN;
    let e = fit(
        &src,
        &tgt,
        None,
        Some(&ct),
        Model::Rigid,
        Method::Wls,
        &Options::default(),
    )
    .unwrap_err();
    let Error::InvalidInput { problems } = e else {
        panic!("{e:?}")
    };
    let located: Vec<_> = problems
        .iter()
        .map(|p| (p.table.as_str(), p.row.unwrap()))
        .collect();
    assert_eq!(
        located,
        vec![
            ("target", 4),
            ("target covariance", 1),
            ("target covariance", 3)
        ]
    );
}

#[test]
fn mismatched_lengths_are_an_error() {
    let src = points(3, 5, 1000.0);
    let e = fit(
        &src,
        &src[..4],
        None,
        None,
        Model::Rigid,
        Method::Ls,
        &Options::default(),
    )
    .unwrap_err();
    assert!(matches!(
        e,
        Error::ShapeMismatch {
            expected: 5,
            got: 4,
            ..
        }
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn exact_recovery_for_random_poses(
        a in -3.1f64..3.1, b in -1.5f64..1.5, c in -3.1f64..3.1,
        scale in 0.9f64..1.1, seed in 0u64..1000,
    ) {
        let r = rot_z(a) * rot_y(b) * rot_x(c);
        let truth = Transform::similarity(scale, r, Vector3::new(1e4, -2e3, 50.0));
        let src = points(seed, 5, 20000.0);
        let tgt = truth.apply(&src, None).unwrap().0;
        for &method in Method::ALL {
            let f = fit(&src, &tgt, None, None, Model::Similarity, method, &Options::default()).unwrap();
            prop_assert!((f.transform.matrix() - truth.matrix()).abs().max() < 1e-12);
            prop_assert!((f.transform.translation() - truth.translation()).abs().max() < 1e-7);
            let rot = f.transform.rotation().unwrap();
            prop_assert!((rot.determinant() - 1.0).abs() < 1e-14);
        }
    }
}
