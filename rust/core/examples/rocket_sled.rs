//! Simulate and adjust the rocket-sled network in the core alone, printing
//! size, time and quality: `cargo run --release -p metronet-core --example rocket_sled [MARKERS]`.
use metronet_core::network::simulate::RocketSled;
use metronet_core::network::*;
use std::time::Instant;

fn main() {
    let markers: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let sim = RocketSled {
        markers,
        ..Default::default()
    }
    .simulate();
    let settings = Settings {
        datum: Datum::Track {
            first: Some(0),
            last: Some(markers - 1),
        },
        weighting: Weighting::TypeA,
        ..Default::default()
    };
    let start = Instant::now();
    let adj = adjust(&sim.network, &settings).unwrap();
    let took = start.elapsed().as_secs_f64();
    let worst = adj
        .points
        .iter()
        .zip(&sim.truth_points)
        .map(|(a, t)| (a - t).norm())
        .fold(0.0, f64::max);
    // Normalised squared errors; the datum's held coordinates have no variance.
    let normalised: Vec<f64> = adj
        .points
        .iter()
        .zip(&sim.truth_points)
        .zip(&adj.point_covariance)
        .filter_map(|((a, t), c)| c.try_inverse().map(|ci| (a - t).dot(&(ci * (a - t)))))
        .collect();
    let z2 = normalised.iter().sum::<f64>() / (3 * normalised.len()) as f64;
    println!(
        "markers {markers}: {} stations, {} points, {} observations, {} unknowns, {} non-zeros in N",
        sim.network.stations.len(),
        sim.network.points.len(),
        adj.rows.len(),
        adj.unknowns,
        adj.normal_nonzeros
    );
    println!(
        "  {took:.3} s, {}, sigma0 {:.3}, dof {}, global test {}",
        adj.report.brief(),
        adj.sigma0,
        adj.dof,
        adj.global_test.passed
    );
    println!(
        "  largest error against the truth {worst:.3} mm; mean squared normalised error {z2:.3}"
    );
    if std::env::var("HISTORY").is_ok() {
        println!("  cost history {:?}", adj.report.cost_history);
    }
}
