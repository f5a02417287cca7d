//! Time one similarity WTLS fit of 6 points in the core alone (no Python):
//! `cargo run --release -p metronet-core --example fit_timing`.
use metronet_core::conventions::rot_z;
use metronet_core::transform::{fit, Method, Model, Options, Transform};
use nalgebra::{Matrix3, Vector3};
use std::time::Instant;

fn main() {
    let src: Vec<Vector3<f64>> = (0..6)
        .map(|i| {
            Vector3::new(
                (i * 37 % 11) as f64,
                (i * 53 % 7) as f64,
                (i * 17 % 5) as f64,
            ) * 1000.0
        })
        .collect();
    let truth = Transform::similarity(1.00002, rot_z(0.8), Vector3::new(1500.0, -2500.0, 30.0));
    let mut tgt = truth.apply(&src, None).unwrap().0;
    for (i, p) in tgt.iter_mut().enumerate() {
        p.x += 0.01 * (i as f64).sin();
        p.y -= 0.02 * (i as f64).cos();
    }
    let c = vec![Matrix3::identity() * 0.01; 6];
    let n: usize = std::env::var("FITS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    let start = Instant::now();
    let mut iterations = 0;
    for _ in 0..n {
        let f = fit(
            &src,
            &tgt,
            Some(&c),
            Some(&c),
            Model::Similarity,
            Method::Wtls,
            &Options::default(),
        )
        .unwrap();
        iterations = f.report.iterations;
    }
    let per = start.elapsed().as_secs_f64() / n as f64;
    println!(
        "6 points, {iterations} iterations: {:.2} us per fit",
        per * 1e6
    );
}
