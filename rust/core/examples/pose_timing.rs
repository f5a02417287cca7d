//! Time the one-pass pose formulas over 1 000 000 readings in the core alone,
//! with every set of trigonometric kernels this machine has (`--fastest`:
//! only the fastest): `cargo run --release -p metronet-core --example pose_timing`.
use metronet_core::target::pose::poses;
use metronet_core::trig::Trig;
use std::time::Instant;

fn main() {
    let n = 1_000_000;
    let d = std::f64::consts::PI / 180.0;
    // Readings spread over the inclinometer's and camera's ranges.
    let f = |i: usize, k: f64| ((i as f64 + 0.5) * k).fract();
    let col = |k: f64, lo: f64, hi: f64| -> Vec<f64> {
        (0..n).map(|i| lo + (hi - lo) * f(i, k)).collect()
    };
    let r = [
        col(0.618, -3.0, 3.0),
        col(0.414, -8.0 * d, 8.0 * d),
        col(0.732, -8.0 * d, 8.0 * d),
        col(0.236, -12.0 * d, 12.0 * d),
        col(0.302, -12.0 * d, 12.0 * d),
    ];
    let (da, s_incl, s_mu, zero) = ([0.3 * d], [0.005 * d], [0.01 * d], [0.0]);
    let columns: [&[f64]; 11] = [
        &r[0], &r[1], &r[2], &r[3], &r[4], &da, &s_incl, &s_mu, &s_mu, &zero, &zero,
    ];
    let only_fastest = std::env::args().any(|a| a == "--fastest");
    let all = Trig::all();
    for trig in if only_fastest { &all[..1] } else { all } {
        let mut best = f64::INFINITY;
        let mut out = vec![vec![0.0; n]; 4];
        for _ in 0..5 {
            let [a, b, c, d] = &mut out[..] else {
                unreachable!("four columns")
            };
            let start = Instant::now();
            poses(&columns, [a, b, c, d], 0.3, trig).expect("readings within range");
            best = best.min(start.elapsed().as_secs_f64());
        }
        println!("{n} poses with {}: {:.1} ms", trig.name(), best * 1e3);
    }
}
