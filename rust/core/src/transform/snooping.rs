//! Data snooping for transformations: the common point that does not fit.
//!
//! A blunder in a common point (a wrong target, a moved nest) biases its
//! misclosure `r = S x + T - X`, a 3-vector. Baarda's test of that
//! hypothesis is `T = r^T Q_r^-1 r` (`adjust.rs`), chi-square with 3
//! degrees of freedom when the stated standard deviations are right
//! (`a_priori`). Without stated weights (unit weights, or sigmas only known
//! up to a factor) the variance factor comes from the other points:
//! `F = (T / 3) / ((Omega - T) / (dof - 3))`, Fisher's F(3, dof - 3), the
//! externally studentised form. The point with the largest statistic beyond
//! its critical value is removed and the transformation fitted again, one
//! at a time, while enough points remain to check the rest.

use super::{fit, Fit, Method, Model, Options};
use crate::Result;
use nalgebra::{Matrix3, Vector3};
use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor};

#[derive(Clone, Copy, Debug)]
pub struct PointSnooping {
    /// Significance of each test (0.001: about 1 false rejection in 1000
    /// good points).
    pub significance: f64,
    pub max_rejections: usize,
    /// The stated standard deviations are trusted (the chi-square test);
    /// otherwise the F test with the variance factor of the other points.
    pub a_priori: bool,
}

/// A common point removed by data snooping.
#[derive(Clone, Debug)]
pub struct PointRejection {
    /// Its index in the input.
    pub index: usize,
    /// Its test statistic (chi-square or F) and the critical value it exceeded.
    pub statistic: f64,
    pub critical: f64,
    pub round: usize,
}

/// The fit on the points kept, with what was rejected.
#[derive(Clone, Debug)]
pub struct Snooped {
    pub fit: Fit,
    /// Indices (into the input) of the points the fit uses, in input order.
    pub kept: Vec<usize>,
    pub rejected: Vec<PointRejection>,
    /// Per kept point: its statistic in the final fit (chi-square or F) and
    /// the critical value; `None` where the point is unchecked.
    pub statistic: Vec<Option<f64>>,
    pub critical: Option<f64>,
}

/// The statistic and critical value of every point of a fit, or `None`
/// where the test cannot be made (too few degrees of freedom).
fn statistics(f: &Fit, s: &PointSnooping) -> (Vec<Option<f64>>, Option<f64>) {
    if s.a_priori {
        let critical = ChiSquared::new(3.0)
            .expect("3 dof")
            .inverse_cdf(1.0 - s.significance);
        return (f.point_test.clone(), Some(critical));
    }
    if f.dof <= 3 {
        return (vec![None; f.point_test.len()], None);
    }
    let rest = (f.dof - 3) as f64;
    let critical = FisherSnedecor::new(3.0, rest)
        .expect("positive dof")
        .inverse_cdf(1.0 - s.significance);
    let f_value = |t: f64| (t / 3.0) / ((f.cost - t).max(f64::MIN_POSITIVE) / rest);
    (
        f.point_test.iter().map(|t| t.map(f_value)).collect(),
        Some(critical),
    )
}

fn pick<T: Copy>(values: &[T], keep: &[usize]) -> Vec<T> {
    keep.iter().map(|&i| values[i]).collect()
}

/// [`fit`] with data snooping of the common points.
#[allow(clippy::too_many_arguments)]
pub fn fit_with_snooping(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    source_cov: Option<&[Matrix3<f64>]>,
    target_cov: Option<&[Matrix3<f64>]>,
    model: Model,
    method: Method,
    options: &Options,
    snooping: &PointSnooping,
) -> Result<Snooped> {
    let mut kept: Vec<usize> = (0..source.len()).collect();
    let mut rejected = Vec::new();
    loop {
        // The first fit (and the only one without rejections) on the inputs as they are.
        let f = if rejected.is_empty() {
            fit(
                source, target, source_cov, target_cov, model, method, options,
            )?
        } else {
            let (cs, ct) = (
                source_cov.map(|c| pick(c, &kept)),
                target_cov.map(|c| pick(c, &kept)),
            );
            let (s, t) = (pick(source, &kept), pick(target, &kept));
            fit(&s, &t, cs.as_deref(), ct.as_deref(), model, method, options)?
        };
        let (statistic, critical) = statistics(&f, snooping);
        let worst = statistic
            .iter()
            .enumerate()
            .filter_map(|(k, v)| v.map(|v| (k, v)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        // Removing a point must leave the model determined with some redundancy.
        let room = kept.len() > model.min_points() + 1 && rejected.len() < snooping.max_rejections;
        match (worst, critical) {
            (Some((k, value)), Some(c)) if value > c && room => {
                rejected.push(PointRejection {
                    index: kept[k],
                    statistic: value,
                    critical: c,
                    round: rejected.len() + 1,
                });
                kept.remove(k);
            }
            _ => {
                return Ok(Snooped {
                    fit: f,
                    kept,
                    rejected,
                    statistic,
                    critical,
                })
            }
        }
    }
}
