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
