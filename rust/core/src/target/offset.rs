//! The camera-to-target azimuth offset delta_alpha ([Yang2015] eqs. 5-6) from
//! reference-prism poses: `A_i = R_i p + X_i`, `R_i = Rz(alpha_i) Rx(beta_i)
//! Ry(gamma_i)`, `alpha_i` from eq. (8) with `mu_i + delta_alpha`.
//!
//! * [`joint`]: delta_alpha and the prism offset p (target frame) together by
//!   least squares over all poses, with their covariance (the paper notes this
//!   would be better than its per-pose mean);
//! * [`per_pose`]: the paper's back-calculation, one delta_alpha per pose for
//!   a known p, and their mean.

use super::pose::{yaw, yaw_partials};
use crate::conventions::{skew, target_attitude};
use crate::{Error, Result};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// One pose of the target with the reference prism.
#[derive(Clone, Copy, Debug)]
pub struct PrismPose {
    pub theta: f64,
    pub mu: f64,
    pub nu: f64,
    pub pitch: f64,
    pub roll: f64,
    /// The target (its prism's reflection centre) and the reference prism in
    /// the instrument frame, mm.
    pub target_mm: Vector3<f64>,
    pub prism_mm: Vector3<f64>,
}

impl PrismPose {
    fn rotation(&self, delta_alpha: f64) -> Matrix3<f64> {
        let alpha = yaw(
            self.theta,
            self.mu,
            self.nu,
            self.pitch,
            self.roll,
            delta_alpha,
        );
        target_attitude(alpha, self.pitch, self.roll)
    }
}

#[derive(Clone, Debug)]
pub struct OffsetCalibration {
    pub delta_alpha: f64,
    pub prism_offset_mm: Vector3<f64>,
    /// Covariance of (delta_alpha, p_x, p_y, p_z), a posteriori.
    pub covariance: Matrix4<f64>,
    pub sigma0: f64,
    pub iterations: usize,
}

/// Joint least squares of delta_alpha and p; `sigma_mm` is the standard
/// deviation of each coordinate of the prism and target positions.
pub fn joint(poses: &[PrismPose], sigma_mm: f64) -> Result<OffsetCalibration> {
    if poses.len() < 2 {
        return Err(Error::TooFewPoints {
            model: "camera offset",
            needed: 2,
            given: poses.len(),
        });
    }
    let mut da = 0.0;
    let mut p: Vector3<f64> = poses
        .iter()
        .map(|q| q.rotation(0.0).transpose() * (q.prism_mm - q.target_mm))
        .sum::<Vector3<f64>>()
        / poses.len() as f64;
    let mut iterations = 0;
    let (mut n, mut cost) = (Matrix4::zeros(), 0.0);
    for _ in 0..50 {
        iterations += 1;
        n = Matrix4::zeros();
        let mut b = Vector4::zeros();
        cost = 0.0;
        for q in poses {
            let r = q.rotation(da);
            let res = q.prism_mm - q.target_mm - r * p;
            // d(R p)/d delta_alpha = [e_z]x R p * d alpha / d mu.
            let dalpha = yaw_partials(q.mu, q.nu, q.pitch, q.roll, da)[2];
            let mut j = nalgebra::Matrix3x4::zeros();
            j.set_column(0, &(skew(&Vector3::z()) * r * p * dalpha));
            j.fixed_view_mut::<3, 3>(0, 1).copy_from(&r);
            n += j.transpose() * j;
            b += j.transpose() * res;
            cost += res.norm_squared();
        }
        let step = n.cholesky().ok_or_else(|| Error::DatumDefect {
            free_motions: vec!["delta_alpha against a turn of the prism offset about the vertical: the poses need \
                                different pitch or roll to tell them apart"
                .into()],
        })?;
        let d = step.solve(&b);
        // Relative conditioning: a near-singular N means the same defect.
        let ev = n.symmetric_eigenvalues();
        if ev.min() < 1e-12 * ev.max() {
            return Err(Error::DatumDefect {
                free_motions: vec![
                    "delta_alpha against a turn of the prism offset about the vertical: the poses \
                                    need different pitch or roll to tell them apart"
                        .into(),
                ],
            });
        }
        da += d[0];
        p += Vector3::new(d[1], d[2], d[3]);
        if d[0].abs() < 1e-15 && d.fixed_rows::<3>(1).norm() < 1e-12 {
            break;
        }
    }
    let dof = 3 * poses.len() - 4;
    let sigma0 = if dof > 0 {
        (cost / dof as f64).sqrt() / sigma_mm
    } else {
        1.0
    };
    let covariance = n.try_inverse().expect("checked above") * (sigma0 * sigma_mm).powi(2);
    Ok(OffsetCalibration {
        delta_alpha: da,
        prism_offset_mm: p,
        covariance,
        sigma0,
        iterations,
    })
}

/// The paper's back-calculation: for a known prism offset p, each pose's yaw
/// from the horizontal direction of `A_i - X_i` against `Rx Ry p`, and the
/// delta_alpha that eq. (8) needs for it (Newton in one unknown).
pub fn per_pose(poses: &[PrismPose], prism_offset_mm: &Vector3<f64>) -> Vec<f64> {
    poses
        .iter()
        .map(|q| {
            let d = q.prism_mm - q.target_mm;
            let v = target_attitude(0.0, q.pitch, q.roll) * prism_offset_mm;
            let alpha = d.y.atan2(d.x) - v.y.atan2(v.x);
            let mut da = 0.0;
            for _ in 0..20 {
                let f = yaw(q.theta, q.mu, q.nu, q.pitch, q.roll, da) - alpha;
                let f = (f + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                let step = f / yaw_partials(q.mu, q.nu, q.pitch, q.roll, da)[2];
                da -= step;
                if step.abs() < 1e-15 {
                    break;
                }
            }
            da
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::StdRng, Rng, SeedableRng};
    use rand_distr::StandardNormal;

    const D: f64 = std::f64::consts::PI / 180.0;

    pub fn poses(
        delta_alpha: f64,
        p: Vector3<f64>,
        sigma: f64,
        seed: u64,
        tilted: bool,
    ) -> Vec<PrismPose> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..12)
            .map(|i| {
                let (pitch, roll) = if tilted {
                    ((i as f64 * 2.3 - 12.0) * D, (9.0 - i as f64 * 1.7) * D)
                } else {
                    (0.0, 0.0)
                };
                let (theta, mu, nu) = (
                    i as f64 * 0.4,
                    (2.0 - 0.3 * i as f64) * D,
                    (1.0 + 0.2 * i as f64) * D,
                );
                let target = Vector3::new(10_000.0 + 100.0 * i as f64, 5_000.0, 300.0);
                let alpha = yaw(theta, mu, nu, pitch, roll, delta_alpha);
                let r = target_attitude(alpha, pitch, roll);
                let mut noise =
                    || Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal));
                PrismPose {
                    theta,
                    mu,
                    nu,
                    pitch,
                    roll,
                    target_mm: target + noise(),
                    prism_mm: target + r * p + noise(),
                }
            })
            .collect()
    }

    #[test]
    fn joint_estimate_recovers_offset_and_prism() {
        let p = Vector3::new(150.0, -40.0, 60.0);
        let exact = joint(&poses(0.25 * D, p, 0.0, 1, true), 0.01).unwrap();
        assert!((exact.delta_alpha - 0.25 * D).abs() < 1e-12);
        assert!((exact.prism_offset_mm - p).norm() < 1e-9);
        // With 0.01 mm noise: within 3 stated sigmas.
        let noisy = joint(&poses(0.25 * D, p, 0.01, 2, true), 0.01).unwrap();
        let sd = noisy.covariance[(0, 0)].sqrt();
        assert!(
            (noisy.delta_alpha - 0.25 * D).abs() < 3.0 * sd,
            "{} vs sd {sd}",
            noisy.delta_alpha - 0.25 * D
        );
    }

    #[test]
    fn per_pose_back_calculation_agrees() {
        let p = Vector3::new(150.0, -40.0, 60.0);
        let each = per_pose(&poses(0.25 * D, p, 0.0, 1, true), &p);
        assert!(
            each.iter().all(|d| (d - 0.25 * D).abs() < 1e-12),
            "{each:?}"
        );
    }

    #[test]
    fn level_poses_cannot_separate_offset_and_prism() {
        let e = joint(
            &poses(0.25 * D, Vector3::new(150.0, -40.0, 60.0), 0.0, 1, false),
            0.01,
        )
        .unwrap_err();
        assert!(matches!(e, Error::DatumDefect { .. }), "{e:?}");
        assert!(matches!(
            joint(&poses(0.0, Vector3::zeros(), 0.0, 1, true)[..1], 0.01),
            Err(Error::TooFewPoints { .. })
        ));
    }
}
