//! Data snooping as both estimators do it (Baarda 1968): after each fit the
//! observation (a network's reading component, a transformation's common
//! point) whose test statistic is largest beyond its critical value is
//! rejected and the fit repeated, one at a time, up to `max_rejections`.

use statrs::distribution::{ContinuousCDF, Normal};

/// How data snooping is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snooping {
    /// Significance of each test (alpha_0), e.g. 0.001.
    pub significance: f64,
    pub max_rejections: usize,
}

/// What data snooping rejected: `subject` (what the estimator tests), its
/// statistic when it was rejected and the critical value it exceeded.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection<T> {
    pub subject: T,
    pub statistic: f64,
    pub critical: f64,
    /// 1 for the first rejection.
    pub round: usize,
}

fn standard_normal() -> Normal {
    Normal::new(0.0, 1.0).expect("the standard normal distribution")
}

/// The two-sided critical value of the standard normal distribution at
/// `significance` (3.29 for 0.001); `significance` in (0, 1).
pub fn normal_critical(significance: f64) -> f64 {
    standard_normal().inverse_cdf(1.0 - significance / 2.0)
}

/// Baarda's non-centrality delta0 = z(1 - alpha/2) + z(power): 4.13 for
/// alpha 0.001 and power 0.80; both in (0, 1).
pub fn non_centrality(significance: f64, power: f64) -> f64 {
    normal_critical(significance) + standard_normal().inverse_cdf(power)
}

#[cfg(test)]
mod tests {
    #[test]
    fn baarda_values() {
        // Baarda (1968): 3.29 for alpha 0.001; delta0 4.13 with power 0.80.
        assert!((super::normal_critical(0.001) - 3.2905).abs() < 1e-4);
        assert!((super::non_centrality(0.001, 0.80) - 4.1321).abs() < 1e-4);
    }
}
