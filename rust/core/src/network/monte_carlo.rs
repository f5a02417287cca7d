//! Monte Carlo point covariances: every sample perturbs the adjusted
//! observations with noise from their standard deviations and iterates from
//! the solution; the covariance is taken about the solution (the expectation
//! of the perturbed estimates to first order). With a free datum, every
//! sample and the solution are compared in its frame (the
//! S-transformation's motion applied to each).
//!
//! Sample k draws its noise from a generator of its own, seeded by
//! [`sample_seed`]`(seed, k)`, and the samples' products are summed chunk by
//! chunk ([`CHUNK`] samples each, the last one shorter), the chunks' sums
//! added in chunk order. So the result depends on the seed and the number
//! of samples only: not on the threads, nor on the processes or machines a
//! study (metronet.studies) spreads the chunks over.

use super::adjust::solve;
use super::datum::FreeDatum;
use super::rows::{rows, Row};
use super::settings::{MonteCarlo, Settings};
use super::solver::{Layout, Linearised, Solver, State};
use super::types::{EarthModel, Network};
use crate::{Error, Result};
use nalgebra::{Matrix3, Vector3};
use rand::{rngs::StdRng, Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Samples per chunk: the unit of work of a thread or a study's task.
pub const CHUNK: usize = 20;

pub use crate::statistics::sample_seed;

/// What every sample starts from: the observations with their sigmas and
/// adjusted values, the solution, and the datum.
pub struct Sampler {
    earth: EarthModel,
    rows: Vec<Row>,
    /// Each row's adjusted value (the reading minus its residual).
    adjusted: Vec<f64>,
    state: State,
    fixed: Vec<[bool; 3]>,
    free: Option<FreeDatum>,
    /// The solution's points in the datum's frame.
    reference: Vec<Vector3<f64>>,
    max_iterations: usize,
    tolerance: f64,
}

/// The sampler of a network's least-squares adjustment with these
/// settings (its Monte Carlo setting is not used: a study says how many
/// samples). Snooping and robust estimation are refused: their samples
/// would need their rejections and weights decided again.
pub fn sampler(net: &Network, settings: &Settings) -> Result<Sampler> {
    if settings.snooping.is_some() || settings.robust.is_some() {
        return Err(Error::ConflictingOptions {
            options: ["monte_carlo", "snooping or robust"],
            reason: "a Monte Carlo study samples the least-squares adjustment; leave out data \
                     snooping and robust estimation"
                .into(),
        });
    }
    let solved = solve(net, settings, rows(net, settings)?)?;
    Ok(Sampler::new(
        &solved.solver,
        &solved.state,
        &solved.lin,
        &solved.held.fixed,
        solved.held.free.as_ref(),
        settings,
    ))
}

impl Sampler {
    pub(super) fn new(
        solver: &Solver<'_>,
        state: &State,
        lin: &Linearised,
        fixed: &[[bool; 3]],
        free: Option<&FreeDatum>,
        settings: &Settings,
    ) -> Self {
        let adjusted = solver
            .rows
            .iter()
            .zip(&lin.residual)
            .map(|(r, v)| r.value - v)
            .collect();
        let mut sampler = Sampler {
            earth: solver.earth,
            rows: solver.rows.clone(),
            adjusted,
            state: state.clone(),
            fixed: fixed.to_vec(),
            free: free.cloned(),
            reference: Vec::new(),
            max_iterations: settings.max_iterations,
            tolerance: settings.tolerance,
        };
        sampler.reference = sampler.in_datum(&state.points);
        sampler
    }

    /// How many points each sum has.
    pub fn points(&self) -> usize {
        self.state.points.len()
    }

    fn in_datum(&self, points: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        match &self.free {
            Some(f) => {
                let m = f.motion(points);
                points.iter().map(|x| m.apply(x)).collect()
            }
            None => points.to_vec(),
        }
    }

    /// Per point, the sum over samples `first .. first + count` of d d^T,
    /// d the sample's point less the solution's. One solver (pattern and
    /// symbolic analysis) serves the chunk.
    pub fn sums(&self, net: &Network, seed: u64, first: usize, count: usize) -> Vec<Matrix3<f64>> {
        let mut sums = vec![Matrix3::zeros(); self.points()];
        if count == 0 {
            return sums;
        }
        let layout = Layout::new(&self.fixed, &self.state.poses);
        let mut solver = Solver::new(
            net,
            self.earth,
            self.rows.clone(),
            layout,
            &self.state.poses,
        );
        for k in first..first + count {
            let mut rng = StdRng::seed_from_u64(sample_seed(seed, k as u64));
            for (row, p) in solver.rows.iter_mut().zip(&self.adjusted) {
                row.value = p + row.sigma * rng.sample::<f64, _>(StandardNormal);
            }
            let start = solver.start(self.state.clone());
            // (the datum was checked on the solution these samples scatter about)
            let Ok(out) = solver.iterate(start, self.max_iterations, self.tolerance, false) else {
                unreachable!("iterate fails only in its datum check")
            };
            let sample = self.in_datum(&out.state.points);
            for (sum, (x, x0)) in sums.iter_mut().zip(sample.iter().zip(&self.reference)) {
                let d = x - x0;
                *sum += d * d.transpose();
            }
        }
        sums
    }

    /// The point covariances of `mc.samples` samples, the chunks spread
    /// over `threads` threads (the result is the same for any number).
    pub fn covariance(&self, net: &Network, mc: MonteCarlo, threads: usize) -> Vec<Matrix3<f64>> {
        let chunks = chunks(mc.samples);
        let parts = crate::parallel::indexed(chunks.len(), threads, |c| {
            self.sums(net, mc.seed, chunks[c].0, chunks[c].1)
        });
        let mut total = vec![Matrix3::zeros(); self.points()];
        for part in parts {
            for (t, p) in total.iter_mut().zip(part) {
                *t += p;
            }
        }
        total.iter().map(|t| t / mc.samples as f64).collect()
    }
}

/// The chunks of `samples` samples: (first sample, count), in order.
pub fn chunks(samples: usize) -> Vec<(usize, usize)> {
    (0..samples)
        .step_by(CHUNK)
        .map(|first| (first, CHUNK.min(samples - first)))
        .collect()
}

/// The threads a Monte Carlo inside an adjustment uses: the cores, up to 8.
pub(super) fn threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .clamp(1, 8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_samples_in_order() {
        assert_eq!(chunks(0), vec![]);
        assert_eq!(chunks(CHUNK), vec![(0, CHUNK)]);
        assert_eq!(
            chunks(2 * CHUNK + 3),
            vec![(0, CHUNK), (CHUNK, CHUNK), (2 * CHUNK, 3)]
        );
    }

    #[test]
    fn sample_seeds_differ_between_samples_and_roots() {
        let seeds: std::collections::HashSet<u64> = (0..2)
            .flat_map(|root| (0..10_000).map(move |k| sample_seed(root, k)))
            .collect();
        assert_eq!(seeds.len(), 20_000);
    }
}
