//! The global test of an adjustment, as networks and transformations report
//! it: the weighted sum of squares against the chi-square interval of its
//! degrees of freedom at the confidence; and the seeds of Monte Carlo
//! samples.

use statrs::distribution::{ChiSquared, ContinuousCDF};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalTest {
    pub chi2: f64,
    pub lower: f64,
    pub upper: f64,
    pub passed: bool,
}

/// The two-sided chi-square test of `chi2` with `dof` (> 0) degrees of
/// freedom at `confidence` (in (0, 1)).
pub fn global_test(chi2: f64, dof: usize, confidence: f64) -> GlobalTest {
    let (lower, upper) = chi_square_interval(dof as f64, confidence);
    GlobalTest {
        chi2,
        lower,
        upper,
        passed: (lower..=upper).contains(&chi2),
    }
}

/// The two-sided interval of the chi-square distribution of `dof` (> 0,
/// not necessarily whole) degrees of freedom at `confidence`.
pub fn chi_square_interval(dof: f64, confidence: f64) -> (f64, f64) {
    let d = ChiSquared::new(dof).expect("dof > 0");
    let alpha = 1.0 - confidence;
    (d.inverse_cdf(alpha / 2.0), d.inverse_cdf(1.0 - alpha / 2.0))
}

/// The seed of sample `k` of a Monte Carlo with root `seed`: SplitMix64's
/// finaliser of the two (Steele, Lea and Flood 2014), so that neighbouring
/// samples and neighbouring roots get unrelated generators.
pub fn sample_seed(seed: u64, k: u64) -> u64 {
    let mut z = seed ^ k.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    #[test]
    fn chi_square_interval() {
        // chi2(10) quantiles 0.025 and 0.975: 3.247 and 20.483 (any table).
        let t = super::global_test(12.0, 10, 0.95);
        assert!((t.lower - 3.2470).abs() < 1e-3 && (t.upper - 20.4832).abs() < 1e-3);
        assert!(t.passed && !super::global_test(25.0, 10, 0.95).passed);
    }
}
