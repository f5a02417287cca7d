//! The laser target ([Yang2015]): attitude from inclinometer, camera and
//! instrument; the camera's calibration; uncertainty.

pub mod calibration;
pub mod offset;
pub mod pose;
pub mod settings;
pub mod spot;

use rand::{rngs::StdRng, Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Monte Carlo of one pose: the inclinometer readings (both axes), mu, nu,
/// delta_alpha and theta perturbed with `sigmas = [incl, mu, nu,
/// delta_alpha, theta]`; returns the standard deviations of yaw, pitch, roll.
/// Samples whose perturbed readings no attitude can give are skipped. A
/// reading [`pose::poses`] refuses (outside the inclinometer's `range_rad`,
/// not finite, a negative sigma) is refused here too, and so are no samples.
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo(
    theta: f64,
    mu: f64,
    nu: f64,
    incl_x: f64,
    incl_y: f64,
    delta_alpha: f64,
    sigmas: [f64; 5],
    samples: usize,
    seed: u64,
    range_rad: f64,
) -> crate::Result<(f64, f64, f64)> {
    let inputs = [
        theta,
        mu,
        nu,
        incl_x,
        incl_y,
        delta_alpha,
        sigmas[0],
        sigmas[1],
        sigmas[2],
        sigmas[3],
        sigmas[4],
    ];
    let mut problems: Vec<crate::InputProblem> = pose::refusal(&inputs, range_rad)
        .map(|reason| crate::InputProblem::at("readings", 0, None, reason))
        .into_iter()
        .collect();
    if samples == 0 {
        problems.push(crate::InputProblem::of(
            "samples",
            None,
            "at least one sample",
        ));
    }
    crate::Error::check(problems)?;
    let mut rng = StdRng::seed_from_u64(seed);
    let (b0, g0) = pose::pitch_roll(incl_x, incl_y).unwrap_or((f64::NAN, f64::NAN));
    let a0 = pose::yaw(theta, mu, nu, b0, g0, delta_alpha);
    let (mut sa, mut sb, mut sg, mut n) = (0.0, 0.0, 0.0, 0usize);
    for _ in 0..samples {
        let mut e = || rng.sample::<f64, _>(StandardNormal);
        let (x, y) = (incl_x + sigmas[0] * e(), incl_y + sigmas[0] * e());
        let Some((b, g)) = pose::pitch_roll(x, y) else {
            continue;
        };
        let a = pose::yaw(
            theta + sigmas[4] * e(),
            mu + sigmas[1] * e(),
            nu + sigmas[2] * e(),
            b,
            g,
            delta_alpha + sigmas[3] * e(),
        );
        let da = (a - a0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        sa += da * da;
        sb += (b - b0).powi(2);
        sg += (g - g0).powi(2);
        n += 1;
    }
    let n = n.max(1) as f64;
    Ok(((sa / n).sqrt(), (sb / n).sqrt(), (sg / n).sqrt()))
}
