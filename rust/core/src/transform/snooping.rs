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
use crate::snooping::{Rejection, Snooping};
use crate::Result;
use nalgebra::{Matrix3, Vector3};
use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor};

/// The test of a point's misclosure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointTest {
    /// chi-square(3): the stated standard deviations are trusted.
    ChiSquare,
    /// F(3, dof - 3) with the variance factor of the other points.
    F,
}

impl PointTest {
    /// The chi-square test when every side `method` weights has stated
    /// covariances, else F.
    pub fn for_method(method: Method, source_stated: bool, target_stated: bool) -> PointTest {
        let stated = match method {
            Method::Ls => false,
            Method::Wls => target_stated,
            Method::Wtls => source_stated && target_stated,
        };
        if stated {
            PointTest::ChiSquare
        } else {
            PointTest::F
        }
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            PointTest::ChiSquare => "chi2(3)",
            PointTest::F => "F(3, dof-3)",
        }
    }
}

/// The fit on the points kept, with what was rejected.
#[derive(Clone, Debug)]
pub struct Snooped {
    pub fit: Fit,
    /// Indices (into the input) of the points the fit uses, in input order.
    pub kept: Vec<usize>,
    /// The points rejected (subject: the index in the input), in order.
    pub rejected: Vec<Rejection<usize>>,
    /// Per kept point: its statistic in the final fit (chi-square or F) and
    /// the critical value; `None` where the point is unchecked.
    pub statistic: Vec<Option<f64>>,
    /// The critical value and the test, with snooping.
    pub critical: Option<f64>,
    pub test: Option<PointTest>,
}

/// The statistic and critical value of every point of a fit, or `None`
/// where the test cannot be made (too few degrees of freedom).
fn statistics(f: &Fit, significance: f64, test: PointTest) -> (Vec<Option<f64>>, Option<f64>) {
    if test == PointTest::ChiSquare {
        let critical = ChiSquared::new(3.0)
            .expect("3 dof")
            .inverse_cdf(1.0 - significance);
        return (f.point_test.clone(), Some(critical));
    }
    if f.dof <= 3 {
        return (vec![None; f.point_test.len()], None);
    }
    let rest = (f.dof - 3) as f64;
    let critical = FisherSnedecor::new(3.0, rest)
        .expect("positive dof")
        .inverse_cdf(1.0 - significance);
    let f_value = |t: f64| (t / 3.0) / ((f.cost - t).max(f64::MIN_POSITIVE) / rest);
    (
        f.point_test.iter().map(|t| t.map(f_value)).collect(),
        Some(critical),
    )
}

fn pick<T: Copy>(values: &[T], keep: &[usize]) -> Vec<T> {
    keep.iter().map(|&i| values[i]).collect()
}

/// [`fit`] with data snooping of the common points (`snooping`; without
/// it, one fit with every point's statistic in the chi-square form).
#[allow(clippy::too_many_arguments)]
pub fn fit_with_snooping(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    source_cov: Option<&[Matrix3<f64>]>,
    target_cov: Option<&[Matrix3<f64>]>,
    model: Model,
    method: Method,
    options: &Options,
    snooping: Option<Snooping>,
) -> Result<Snooped> {
    let test = match snooping {
        Some(_) => PointTest::for_method(method, source_cov.is_some(), target_cov.is_some()),
        None => PointTest::ChiSquare,
    };
    let Snooping {
        significance,
        max_rejections,
    } = snooping.unwrap_or(Snooping {
        significance: 0.001,
        max_rejections: 0,
    });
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
        let (statistic, critical) = statistics(&f, significance, test);
        let worst = statistic
            .iter()
            .enumerate()
            .filter_map(|(k, v)| v.map(|v| (k, v)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        // Removing a point must leave the model determined with some redundancy.
        let room = kept.len() > model.min_points() + 1 && rejected.len() < max_rejections;
        match (worst, critical) {
            (Some((k, value)), Some(c)) if value > c && room => {
                rejected.push(Rejection {
                    subject: kept[k],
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
                    critical: critical.filter(|_| snooping.is_some()),
                    test: snooping.map(|_| test),
                })
            }
        }
    }
}
