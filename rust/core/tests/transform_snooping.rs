//! Data snooping of transformations: the per-point outlier statistic
//! against an independent computation, its distribution under good data,
//! and blunders found.

use metronet_core::snooping::Snooping;
use metronet_core::transform::{
    fit, fit_with_snooping, Method, Model, Options, PointTest, Transform,
};
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{rngs::StdRng, Rng, SeedableRng};
use rand_distr::StandardNormal;

fn truth() -> Transform {
    Transform::similarity(
        1.0002,
        Rotation3::from_euler_angles(0.02, -0.01, 0.7).into_inner(),
        Vector3::new(1200.0, -300.0, 45.0),
    )
}

/// Source points, target points and the target's covariances.
type Survey = (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<Matrix3<f64>>);

/// `n` points over a 10 m hall, their images under `truth`, noise of
/// `sigma` mm on the target side (and its covariances).
fn survey(n: usize, sigma: f64, seed: u64) -> Survey {
    let mut rng = StdRng::seed_from_u64(seed);
    let t = truth();
    let source: Vec<Vector3<f64>> = (0..n)
        .map(|_| Vector3::from_fn(|_, _| rng.random_range(-5000.0..5000.0)))
        .collect();
    let target = source
        .iter()
        .map(|x| {
            t.matrix() * x
                + t.translation()
                + Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal))
        })
        .collect();
    (source, target, vec![Matrix3::identity() * sigma * sigma; n])
}

/// For a model linear in its parameters (affine by WLS), the statistic of
/// a point is exactly the drop of the cost when the point is left out
/// (a free bias vector absorbs it): T_i = Omega - Omega_without_i.
#[test]
fn point_statistic_is_the_cost_drop_without_the_point() {
    let (s, t, c) = survey(9, 0.05, 1);
    let opts = Options::default();
    let all = fit(&s, &t, None, Some(&c), Model::Affine, Method::Wls, &opts).unwrap();
    for i in 0..s.len() {
        let keep: Vec<usize> = (0..s.len()).filter(|&k| k != i).collect();
        let pick = |v: &[Vector3<f64>]| keep.iter().map(|&k| v[k]).collect::<Vec<_>>();
        let cc: Vec<Matrix3<f64>> = keep.iter().map(|&k| c[k]).collect();
        let without = fit(
            &pick(&s),
            &pick(&t),
            None,
            Some(&cc),
            Model::Affine,
            Method::Wls,
            &opts,
        )
        .unwrap();
        let drop = all.cost - without.cost;
        let stat = all.point_test[i].unwrap();
        assert!(
            (stat - drop).abs() < 1e-8 * all.cost,
            "{i}: {stat} vs {drop}"
        );
    }
    let total: f64 = all.point_redundancy.iter().sum();
    assert!((total - all.dof as f64).abs() < 1e-9);
}

/// With the stated sigmas right, the statistic follows chi-square(3): mean
/// 3 and about 1 % beyond its 99 % quantile (2000 fits of 8 points, WTLS
/// similarity with noise on both sides).
#[test]
fn point_statistic_follows_chi_square_3() {
    let mut rng = StdRng::seed_from_u64(7);
    let (mut sum, mut beyond, mut count) = (0.0, 0usize, 0usize);
    let q99 = 11.344866730144373; // chi2.ppf(0.99, 3), scipy
    for trial in 0..2000 {
        let (s, t, c) = survey(8, 0.05, 100 + trial);
        let s: Vec<Vector3<f64>> = s
            .iter()
            .map(|x| x + Vector3::from_fn(|_, _| 0.03 * rng.sample::<f64, _>(StandardNormal)))
            .collect();
        let cs = vec![Matrix3::identity() * 0.03 * 0.03; s.len()];
        let f = fit(
            &s,
            &t,
            Some(&cs),
            Some(&c),
            Model::Similarity,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        for v in f.point_test.iter().flatten() {
            sum += v;
            beyond += (*v > q99) as usize;
            count += 1;
        }
    }
    let mean = sum / count as f64;
    let rate = beyond as f64 / count as f64;
    assert!((mean - 3.0).abs() < 0.1, "mean {mean}");
    assert!((0.006..0.015).contains(&rate), "rate {rate}");
}

/// A 1 mm blunder in one of 10 points (sigma 0.05 mm) is found first and
/// removed, by the a-priori test and by the F test (unit weights); the
/// final fit is the fit without it.
#[test]
fn a_blunder_is_found_and_removed() {
    let (s, mut t, c) = survey(10, 0.05, 3);
    t[6] += Vector3::new(0.6, -0.5, 0.6);
    let opts = Options::default();
    for (test, method, cov) in [
        (PointTest::ChiSquare, Method::Wls, Some(&c[..])),
        (PointTest::F, Method::Ls, None),
    ] {
        let snooping = Snooping {
            significance: 0.001,
            max_rejections: 3,
        };
        let out = fit_with_snooping(
            &s,
            &t,
            None,
            cov,
            Model::Similarity,
            method,
            &opts,
            Some(snooping),
        )
        .unwrap();
        assert_eq!(out.test, Some(test));
        assert_eq!(out.rejected.len(), 1, "{test:?}");
        assert_eq!(out.rejected[0].subject, 6);
        assert!(out.rejected[0].statistic > out.rejected[0].critical);
        assert_eq!(out.kept, vec![0, 1, 2, 3, 4, 5, 7, 8, 9]);
        let keep = |v: &[Vector3<f64>]| out.kept.iter().map(|&k| v[k]).collect::<Vec<_>>();
        let cc: Option<Vec<Matrix3<f64>>> = cov.map(|c| out.kept.iter().map(|&k| c[k]).collect());
        let direct = fit(
            &keep(&s),
            &keep(&t),
            None,
            cc.as_deref(),
            Model::Similarity,
            method,
            &opts,
        )
        .unwrap();
        assert!(
            (direct.transform.matrix() - out.fit.transform.matrix())
                .abs()
                .max()
                < 1e-15
        );
        let critical = out.critical.unwrap();
        assert!(out.statistic.iter().flatten().all(|v| *v <= critical));
    }
}
