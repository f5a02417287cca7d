//! The report of one iterative solve, shared by transformations and
//! networks (as Ceres's `Solver::Summary`): how it ended, after how many
//! iterations, and the cost on the way. Callers print [`SolveReport::brief`]
//! and ask [`SolveReport::is_usable`]; they do not rebuild the text.

use crate::choice;

choice! {
    /// How an iterative solve ended.
    pub enum Termination: "termination" {
        /// The step (or the relative decrease of the cost) fell below the tolerance.
        Converged = "converged",
        /// The cost could not be reduced along a step already below the
        /// square root of the tolerance: the solution is at the limit of
        /// floating-point resolution.
        NoFurtherDecrease = "no_further_decrease",
        /// The cost could not be reduced along a large step.
        LineSearchFailed = "line_search_failed",
        /// The iteration limit was reached first.
        MaxIterations = "max_iterations",
    }
}

impl Termination {
    pub fn is_usable(&self) -> bool {
        matches!(
            self,
            Termination::Converged | Termination::NoFurtherDecrease
        )
    }

    fn meaning(&self) -> &'static str {
        match self {
            Termination::Converged => "the step fell below the tolerance",
            Termination::NoFurtherDecrease => {
                "the cost cannot be reduced further at floating-point resolution"
            }
            Termination::LineSearchFailed => "the cost could not be reduced along a large step",
            Termination::MaxIterations => "the iteration limit was reached first",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct SolveReport {
    pub termination: Termination,
    pub iterations: usize,
    /// The weighted sum of squares after each accepted step, the start's first.
    pub cost_history: Vec<f64>,
}

impl SolveReport {
    pub fn is_usable(&self) -> bool {
        self.termination.is_usable()
    }

    pub fn final_cost(&self) -> f64 {
        self.cost_history.last().copied().unwrap_or(f64::NAN)
    }

    /// Why the solve stopped, in words.
    pub fn message(&self) -> String {
        format!(
            "{}: {}",
            self.termination.as_str(),
            self.termination.meaning()
        )
    }

    /// One line: how it ended and the cost from start to end.
    pub fn brief(&self) -> String {
        let start = self.cost_history.first().copied().unwrap_or(f64::NAN);
        format!(
            "{} after {} iteration{} (weighted sum of squares {} from {})",
            self.termination.as_str(),
            self.iterations,
            if self.iterations == 1 { "" } else { "s" },
            significant(self.final_cost()),
            significant(start)
        )
    }
}

/// `x` to six significant digits, without trailing zeros.
fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    if !(-4..15).contains(&magnitude) {
        return format!("{x:.5e}");
    }
    let text = format!("{:.*}", (5 - magnitude).max(0) as usize, x);
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brief_and_usable() {
        let r = SolveReport {
            termination: Termination::Converged,
            iterations: 3,
            cost_history: vec![1.0e6, 20.0, 12.5],
        };
        assert!(r.is_usable());
        assert_eq!(
            r.brief(),
            "converged after 3 iterations (weighted sum of squares 12.5 from 1000000)"
        );
        let r = SolveReport {
            termination: Termination::MaxIterations,
            ..r
        };
        assert!(!r.is_usable());
        assert_eq!(
            r.message(),
            "max_iterations: the iteration limit was reached first"
        );
    }
}
