//! The three parameter models of `target = S source + T`
//! ([`crate::conventions`]): rigid (6), similarity (7), affine (12).
//!
//! Parameter order, used for covariances everywhere:
//! * rigid: `tx ty tz wx wy wz` (w: left-perturbation rotation vector, rad);
//! * similarity: `tx ty tz wx wy wz s`;
//! * affine: `s11 s12 s13 s21 s22 s23 s31 s32 s33 tx ty tz`
//!   (row-major S, then T: the order of [LiZhaoLin2015] eq. 3).

use crate::conventions::{orthonormalize, rotation_from_vector, skew};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// A parameter model with `P` parameters.
pub(crate) trait Parametrisation<const P: usize>: Clone {
    /// `S` of `S x + T`.
    fn matrix(&self) -> Matrix3<f64>;
    fn translation(&self) -> Vector3<f64>;
    fn set_translation(&mut self, t: Vector3<f64>);
    /// Index of `tx` in the parameter vector (the three translations follow).
    const TRANSLATION_INDEX: usize;
    /// `d(S x + T) / d(params)` at the current parameters, a 3 x P matrix.
    fn jacobian(&self, x: &Vector3<f64>) -> SMatrix<f64, 3, P>;
    /// `params <- params (+) delta`.
    fn update(&mut self, delta: &SVector<f64, P>);
    /// The largest dimensionless component of a step: translations divided by
    /// `spread` (the size of the point set), angles in radians, scale and
    /// matrix terms as they are.
    fn step_size(&self, delta: &SVector<f64, P>, spread: f64) -> f64;
    /// Remove the rounding that repeated updates leave (re-orthonormalise a
    /// rotation); called once after the iteration.
    fn tidy(&mut self) {}
}

#[derive(Clone, Debug)]
pub(crate) struct Rigid {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

#[derive(Clone, Debug)]
pub(crate) struct Similarity {
    pub rotation: Matrix3<f64>,
    pub scale: f64,
    pub translation: Vector3<f64>,
}

#[derive(Clone, Debug)]
pub(crate) struct Affine {
    pub matrix: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

fn translation_step(delta: &[f64], spread: f64) -> f64 {
    delta.iter().fold(0.0_f64, |m, d| m.max(d.abs())) / spread
}

fn max_abs(delta: &[f64]) -> f64 {
    delta.iter().fold(0.0_f64, |m, d| m.max(d.abs()))
}

/// Left-perturb a rotation, `R <- exp([w]x) R`. The product of two rotations
/// drifts from orthonormality only by rounding; `tidy` removes it at the end.
fn rotate(rotation: &Matrix3<f64>, w: Vector3<f64>) -> Matrix3<f64> {
    rotation_from_vector(&w) * rotation
}

impl Parametrisation<6> for Rigid {
    const TRANSLATION_INDEX: usize = 0;
    fn tidy(&mut self) {
        self.rotation = orthonormalize(&self.rotation);
    }
    fn matrix(&self) -> Matrix3<f64> {
        self.rotation
    }
    fn translation(&self) -> Vector3<f64> {
        self.translation
    }
    fn set_translation(&mut self, t: Vector3<f64>) {
        self.translation = t;
    }
    fn jacobian(&self, x: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
        // d(exp([w]) R x)/dw = -[R x]x at w = 0.
        let mut j = SMatrix::<f64, 3, 6>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&-skew(&(self.rotation * x)));
        j
    }
    fn update(&mut self, d: &SVector<f64, 6>) {
        self.translation += d.fixed_rows::<3>(0);
        self.rotation = rotate(&self.rotation, d.fixed_rows::<3>(3).into());
    }
    fn step_size(&self, d: &SVector<f64, 6>, spread: f64) -> f64 {
        translation_step(&d.as_slice()[0..3], spread).max(max_abs(&d.as_slice()[3..6]))
    }
}

impl Parametrisation<7> for Similarity {
    const TRANSLATION_INDEX: usize = 0;
    fn tidy(&mut self) {
        self.rotation = orthonormalize(&self.rotation);
    }
    fn matrix(&self) -> Matrix3<f64> {
        self.scale * self.rotation
    }
    fn translation(&self) -> Vector3<f64> {
        self.translation
    }
    fn set_translation(&mut self, t: Vector3<f64>) {
        self.translation = t;
    }
    fn jacobian(&self, x: &Vector3<f64>) -> SMatrix<f64, 3, 7> {
        let rx = self.rotation * x;
        let mut j = SMatrix::<f64, 3, 7>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-self.scale * skew(&rx)));
        j.fixed_view_mut::<3, 1>(0, 6).copy_from(&rx);
        j
    }
    fn update(&mut self, d: &SVector<f64, 7>) {
        self.translation += d.fixed_rows::<3>(0);
        self.rotation = rotate(&self.rotation, d.fixed_rows::<3>(3).into());
        self.scale += d[6];
    }
    fn step_size(&self, d: &SVector<f64, 7>, spread: f64) -> f64 {
        translation_step(&d.as_slice()[0..3], spread)
            .max(max_abs(&d.as_slice()[3..6]))
            .max((d[6] / self.scale).abs())
    }
}

impl Parametrisation<12> for Affine {
    const TRANSLATION_INDEX: usize = 9;
    fn matrix(&self) -> Matrix3<f64> {
        self.matrix
    }
    fn translation(&self) -> Vector3<f64> {
        self.translation
    }
    fn set_translation(&mut self, t: Vector3<f64>) {
        self.translation = t;
    }
    fn jacobian(&self, x: &Vector3<f64>) -> SMatrix<f64, 3, 12> {
        // [LiZhaoLin2015] eq. (3): row r holds x^T in columns 3r..3r+3.
        let mut j = SMatrix::<f64, 3, 12>::zeros();
        for r in 0..3 {
            j.fixed_view_mut::<1, 3>(r, 3 * r).copy_from(&x.transpose());
            j[(r, 9 + r)] = 1.0;
        }
        j
    }
    fn update(&mut self, d: &SVector<f64, 12>) {
        for r in 0..3 {
            for c in 0..3 {
                self.matrix[(r, c)] += d[3 * r + c];
            }
        }
        self.translation += d.fixed_rows::<3>(9);
    }
    fn step_size(&self, d: &SVector<f64, 12>, spread: f64) -> f64 {
        // S x changes by dS x: scale the matrix terms by the spread too.
        max_abs(&d.as_slice()[0..9]).max(translation_step(&d.as_slice()[9..12], spread))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::{rot_x, rot_z};

    /// Central differences of `S x + T` along each parameter.
    fn numeric_jacobian<const P: usize, M: Parametrisation<P>>(
        m: &M,
        x: &Vector3<f64>,
    ) -> SMatrix<f64, 3, P> {
        let h = 1e-6;
        let mut j = SMatrix::<f64, 3, P>::zeros();
        for k in 0..P {
            let mut d = SVector::<f64, P>::zeros();
            d[k] = h;
            let (mut plus, mut minus) = (m.clone(), m.clone());
            plus.update(&d);
            minus.update(&-d);
            let f = |p: &M| p.matrix() * x + p.translation();
            j.set_column(k, &((f(&plus) - f(&minus)) / (2.0 * h)));
        }
        j
    }

    fn check<const P: usize, M: Parametrisation<P>>(m: M) {
        let x = Vector3::new(1200.0, -300.0, 45.0);
        let (a, n) = (m.jacobian(&x), numeric_jacobian(&m, &x));
        let err = (a - n).abs().max() / a.abs().max();
        assert!(
            err < 1e-8,
            "analytic vs numeric jacobian: relative error {err}"
        );
    }

    #[test]
    fn analytic_jacobians_match_finite_differences() {
        let r = rot_z(0.7) * rot_x(-0.3);
        let t = Vector3::new(10.0, 20.0, 30.0);
        check(Rigid {
            rotation: r,
            translation: t,
        });
        check(Similarity {
            rotation: r,
            scale: 1.0002,
            translation: t,
        });
        check(Affine {
            matrix: 1.01 * r,
            translation: t,
        });
    }
}
