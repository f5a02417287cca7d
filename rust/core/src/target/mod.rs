//! The laser target ([Yang2015]): attitude from inclinometer, camera and
//! instrument; the camera's calibration; uncertainty.

pub mod calibration;
pub mod offset;
pub mod pose;
pub mod settings;
pub mod spot;

use crate::trig::{Trig, LANES};
use rand::{rngs::StdRng, Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Monte Carlo of one pose: the inclinometer readings (both axes), mu, nu,
/// delta_alpha and theta perturbed with `sigmas = [incl, mu, nu,
/// delta_alpha, theta]`; returns the standard deviations of yaw, pitch, roll.
/// Samples whose perturbed readings no attitude can give are skipped. A
/// reading [`pose::poses`] refuses (outside the inclinometer's `range_rad`,
/// not finite, a negative sigma) is refused here too, and so are no samples.
/// The samples go through the vector kernels of [`pose::poses`], eight at a
/// time, in chunks each drawn from its own seed and spread over the cores:
/// the result is the same on any number of them.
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
    let (b0, g0) = pose::pitch_roll(incl_x, incl_y).unwrap_or((f64::NAN, f64::NAN));
    let a0 = pose::yaw(theta, mu, nu, b0, g0, delta_alpha);
    let nominal = Nominal {
        readings: [theta, mu, nu, incl_x, incl_y, delta_alpha],
        sigmas,
        attitude: [a0, b0, g0],
    };
    // Chunks of samples, each from its own seed, spread over the cores and
    // summed in order: the same result on any number of threads.
    let chunks = samples.div_ceil(MC_CHUNK);
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let count = |c: usize| MC_CHUNK.min(samples - c * MC_CHUNK);
    let trig = Trig::fastest();
    let parts = crate::parallel::indexed(chunks, threads, |c| {
        let seed = crate::statistics::sample_seed(seed, c as u64);
        nominal.sums(count(c), seed, trig)
    });
    let [sa, sb, sg, n] = parts
        .iter()
        .fold([0.0; 4], |acc, p| std::array::from_fn(|i| acc[i] + p[i]));
    let n = n.max(1.0);
    Ok(((sa / n).sqrt(), (sb / n).sqrt(), (sg / n).sqrt()))
}

/// Samples per chunk of a pose's Monte Carlo (a thread's unit of work).
const MC_CHUNK: usize = 1 << 14;

/// What a pose's samples scatter about: the readings `[theta, mu, nu,
/// incl_x, incl_y, delta_alpha]`, their sigmas (`monte_carlo`'s order) and
/// the attitude `[yaw, pitch, roll]` they give.
struct Nominal {
    readings: [f64; 6],
    sigmas: [f64; 5],
    attitude: [f64; 3],
}

impl Nominal {
    /// Over `count` samples drawn from `seed`, eight at a time through the
    /// vector kernels of [`pose::poses`]: the sums of the squared
    /// deviations of yaw (wrapped), pitch and roll, and how many samples an
    /// attitude gives (the others are skipped).
    fn sums(&self, count: usize, seed: u64, trig: &Trig) -> [f64; 4] {
        let mut rng = StdRng::seed_from_u64(seed);
        let [s_incl, s_mu, s_nu, s_da, s_theta] = self.sigmas;
        // The readings' lanes (POSE_INPUTS) in the order they are drawn, and their sigmas.
        const DRAWN: [usize; 6] = [3, 4, 0, 1, 2, 5];
        let spread = [s_incl, s_incl, s_theta, s_mu, s_nu, s_da];
        let [a0, b0, g0] = self.attitude;
        let mut sums = [0.0; 4];
        trig.widened(
            #[inline(always)]
            || {
                for first in (0..count).step_by(LANES) {
                    // The inputs of poses::POSE_INPUTS, the sigmas zero.
                    let mut lanes = [[0.0; LANES]; 11];
                    let m = LANES.min(count - first);
                    // (k indexes each drawn reading's lanes, not `lanes`)
                    #[allow(clippy::needless_range_loop)]
                    for k in 0..m {
                        for (&lane, s) in DRAWN.iter().zip(spread) {
                            lanes[lane][k] =
                                self.readings[lane] + s * rng.sample::<f64, _>(StandardNormal);
                        }
                    }
                    // (no range: the nominal readings were checked against it)
                    let ([yaw, roll, _, _], ok) = pose::pose_lanes(&lanes, f64::INFINITY, trig);
                    for k in (0..m).filter(|k| ok[*k]) {
                        let da = (yaw[k] - a0 + std::f64::consts::PI)
                            .rem_euclid(std::f64::consts::TAU)
                            - std::f64::consts::PI;
                        sums[0] += da * da;
                        sums[1] += (lanes[4][k] - b0).powi(2);
                        sums[2] += (roll[k] - g0).powi(2);
                        sums[3] += 1.0;
                    }
                }
            },
        );
        sums
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vector path's sums are those of the scalar formulas (`pitch_roll`,
    /// `yaw`) on the same draws, taken in the same order.
    #[test]
    fn vector_samples_are_the_scalar_formulas() {
        let d = std::f64::consts::PI / 180.0;
        let nominal = Nominal {
            readings: [0.3, 5.0 * d, -4.0 * d, 8.0 * d, -6.0 * d, 0.02],
            sigmas: [0.01 * d, 0.02 * d, 0.02 * d, 0.01 * d, 0.005 * d],
            attitude: [0.0; 3],
        };
        let [theta, mu, nu, incl_x, incl_y, delta_alpha] = nominal.readings;
        let (b0, g0) = pose::pitch_roll(incl_x, incl_y).unwrap();
        let a0 = pose::yaw(theta, mu, nu, b0, g0, delta_alpha);
        let nominal = Nominal {
            attitude: [a0, b0, g0],
            ..nominal
        };
        let count = 1003; // not a multiple of the lanes
        let vector = nominal.sums(count, 11, Trig::fastest());
        let mut rng = StdRng::seed_from_u64(11);
        let [s_incl, s_mu, s_nu, s_da, s_theta] = nominal.sigmas;
        let mut scalar = [0.0; 4];
        for _ in 0..count {
            let mut e = || rng.sample::<f64, _>(StandardNormal);
            let (x, y) = (incl_x + s_incl * e(), incl_y + s_incl * e());
            let t = theta + s_theta * e();
            let (m, n) = (mu + s_mu * e(), nu + s_nu * e());
            let da = delta_alpha + s_da * e();
            let (b, g) = pose::pitch_roll(x, y).unwrap();
            let a = pose::yaw(t, m, n, b, g, da);
            let wrapped = (a - a0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            scalar[0] += wrapped * wrapped;
            scalar[1] += (b - b0).powi(2);
            scalar[2] += (g - g0).powi(2);
            scalar[3] += 1.0;
        }
        for (v, s) in vector.iter().zip(&scalar) {
            assert!((v - s).abs() <= 1e-9 * s, "{vector:?} against {scalar:?}");
        }
    }
}
