//! The adjustment on simulated rocket-sled surveys (network/simulate.rs),
//! whose truth is known exactly.

use metronet_core::network::simulate::RocketSled;
use metronet_core::network::*;

fn short_track(noise: f64, seed: u64) -> RocketSled {
    RocketSled {
        markers: 200,
        noise,
        seed,
        ..Default::default()
    }
}

fn settings(
    sim: &metronet_core::network::simulate::Simulation,
    earth: EarthModel,
    weighting: Weighting,
) -> Settings {
    let n = sim
        .network
        .points
        .iter()
        .filter(|p| p.role == Role::Marker)
        .count();
    Settings {
        datum: Datum::Track {
            first: 0,
            last: n - 1,
        },
        earth,
        weighting,
        ..Default::default()
    }
}

#[test]
fn noise_free_rocket_sled_on_the_sphere_is_recovered() {
    // The truth is in the track frame: M0001 at the origin, the track in the
    // XZ plane, +Z the vertical at the origin. Exact readings must give it
    // back (the case's 1e-9 m).
    let sim = short_track(0.0, 1).simulate();
    let sphere = EarthModel::Sphere {
        radius_mm: 6.371e9,
        refraction_k: 0.13,
    };
    let adj = adjust(&sim.network, &settings(&sim, sphere, Weighting::Instrument)).unwrap();
    let worst = adj
        .points
        .iter()
        .zip(&sim.truth_points)
        .map(|(a, t)| (a - t).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6,
        "largest error {worst} mm after {} iterations",
        adj.iterations
    );
    assert_eq!(adj.termination, Termination::Converged);
    for (s, t) in adj.stations.iter().zip(&sim.truth_stations) {
        assert!((s.t - t.t).norm() < 1e-6);
        assert!((s.rotation - t.rotation).abs().max() < 1e-12);
    }
}

#[test]
fn stated_covariance_matches_the_spread_over_many_surveys() {
    // 60 surveys of a 300 m track: the spread of each point's error against
    // the truth, against the mean stated variance. Sampling error of a
    // variance from 60 samples: about 18 %; the test takes the mean ratio over
    // all points and axes, and bounds each coordinate loosely.
    let sphere = EarthModel::Sphere {
        radius_mm: 6.371e9,
        refraction_k: 0.13,
    };
    let mut sum_sq = vec![[0.0; 3]; 0];
    let mut stated = vec![[0.0; 3]; 0];
    let runs = 60;
    for seed in 0..runs {
        let sim = RocketSled {
            markers: 100,
            seed,
            ..Default::default()
        }
        .simulate();
        let adj = adjust(&sim.network, &settings(&sim, sphere, Weighting::Instrument)).unwrap();
        if sum_sq.is_empty() {
            sum_sq = vec![[0.0; 3]; adj.points.len()];
            stated = vec![[0.0; 3]; adj.points.len()];
        }
        for p in 0..adj.points.len() {
            let e = adj.points[p] - sim.truth_points[p];
            for k in 0..3 {
                sum_sq[p][k] += e[k] * e[k];
                stated[p][k] += adj.point_covariance[p][(k, k)];
            }
        }
    }
    let mut ratios = Vec::new();
    for p in 0..sum_sq.len() {
        for k in 0..3 {
            if stated[p][k] > 0.0 {
                let r = sum_sq[p][k] / stated[p][k];
                assert!(r > 0.3 && r < 2.5, "point {p} axis {k}: spread/stated {r}");
                ratios.push(r);
            }
        }
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    assert!((mean - 1.0).abs() < 0.1, "mean spread/stated {mean}");
}
