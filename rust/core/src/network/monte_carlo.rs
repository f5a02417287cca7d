//! Monte Carlo point covariances: every sample perturbs the adjusted
//! observations with noise from their standard deviations and iterates from
//! the solution; the covariance is taken about the solution (the expectation
//! of the perturbed estimates to first order). Each thread keeps one solver
//! (pattern and symbolic analysis reused) for its samples. With a free
//! datum, every sample and the solution are compared in its frame (the
//! S-transformation's motion applied to each).

use super::datum::FreeDatum;
use super::settings::{MonteCarlo, Settings};
use super::solver::{Layout, Linearised, Solver, State};
use super::types::Network;
use nalgebra::{Matrix3, Vector3};

#[allow(clippy::too_many_arguments)]
pub(super) fn covariance(
    net: &Network,
    settings: &Settings,
    base: &Solver<'_>,
    state: &State,
    lin: &Linearised,
    fixed: &[[bool; 3]],
    free: Option<&FreeDatum>,
    mc: MonteCarlo,
) -> Vec<Matrix3<f64>> {
    let in_datum = |points: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
        match free {
            Some(f) => {
                let m = f.motion(points);
                points.iter().map(|x| m.apply(x)).collect()
            }
            None => points.to_vec(),
        }
    };
    let reference = in_datum(&state.points);
    use rand::{rngs::StdRng, Rng, SeedableRng};
    use rand_distr::StandardNormal;
    let predicted: Vec<f64> = base
        .rows
        .iter()
        .zip(&lin.residual)
        .map(|(r, v)| r.value - v)
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .clamp(1, 8);
    let per = mc.samples.div_ceil(threads);
    let parts: Vec<Vec<Matrix3<f64>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (predicted, reference, in_datum) = (&predicted, &reference, &in_datum);
                scope.spawn(move || {
                    let count = per.min(mc.samples.saturating_sub(t * per));
                    let layout = Layout::new(fixed, &state.poses);
                    let mut solver =
                        Solver::new(net, base.earth, base.rows.clone(), layout, &state.poses);
                    let mut rng = StdRng::seed_from_u64(mc.seed.wrapping_add(t as u64));
                    let mut sums = vec![Matrix3::zeros(); state.points.len()];
                    for _ in 0..count {
                        for (row, p) in solver.rows.iter_mut().zip(predicted) {
                            row.value = p + row.sigma * rng.sample::<f64, _>(StandardNormal);
                        }
                        let start = solver.start(state.clone());
                        let out =
                            solver.iterate(start, settings.max_iterations, settings.tolerance);
                        let sample = in_datum(&out.state.points);
                        for (sum, (x, x0)) in sums.iter_mut().zip(sample.iter().zip(reference)) {
                            let d = x - x0;
                            *sum += d * d.transpose();
                        }
                    }
                    sums
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("Monte Carlo thread"))
            .collect()
    });
    let mut total = vec![Matrix3::zeros(); state.points.len()];
    for part in parts {
        for (t, p) in total.iter_mut().zip(part) {
            *t += p;
        }
    }
    total.iter().map(|t| t / mc.samples as f64).collect()
}
