//! Time the one-pass pose formulas over 1 000 000 readings in the core alone,
//! on one thread and on two: `cargo run --release -p metronet-core --example pose_timing`.
use metronet_core::target::pose::{pose_with_sigmas, PoseSigmas};
use std::time::Instant;

/// A reading spread over the inclinometer's and camera's ranges, by `f` in [0, 1).
fn reading(f: f64, sig: &PoseSigmas) -> Option<[f64; 6]> {
    pose_with_sigmas(
        f,
        (f - 0.5) * 0.2,
        (0.5 - f) * 0.2,
        (f - 0.5) * 0.4,
        (0.3 - f) * 0.3,
        0.005,
        sig,
    )
}

fn main() {
    let n = 1_000_000;
    let d = std::f64::consts::PI / 180.0;
    let sig = PoseSigmas {
        incl: 0.005 * d,
        mu: 0.01 * d,
        nu: 0.01 * d,
        delta_alpha: 0.0,
        theta: 0.0,
    };
    let start = Instant::now();
    let acc: f64 = (0..n)
        .filter_map(|i| reading(i as f64 / n as f64, &sig))
        .map(|v| v[0] + v[3])
        .sum();
    println!(
        "{n} poses: {:.1} ms single-threaded ({acc:.3})",
        start.elapsed().as_secs_f64() * 1e3
    );
    let mut out = vec![0.0; 6 * n];
    let start = Instant::now();
    let chunk = n.div_ceil(2);
    std::thread::scope(|scope| {
        for (k, block) in out.chunks_mut(6 * chunk).enumerate() {
            let sig = &sig;
            scope.spawn(move || {
                for (j, row) in block.chunks_mut(6).enumerate() {
                    if let Some(v) = reading((k * chunk + j) as f64 / n as f64, sig) {
                        row.copy_from_slice(&v);
                    }
                }
            });
        }
    });
    println!(
        "{n} poses: {:.1} ms on two threads, into an output array",
        start.elapsed().as_secs_f64() * 1e3
    );
}
