//! The conventions of metronet, stated once. Every other module links here.
//!
//! # Units
//! Inside the core, lengths are millimetres and angles are radians. Files and
//! the command line may use degrees or arc seconds (the column name says
//! which); they are converted once, at the edge, by the adapters.
//!
//! # Frames
//! Every frame is right-handed. The global frame has +Z up (the normal of the
//! level plane at its origin).
//!
//! # Transform naming and direction
//! A transform from frame `a` to frame `b` is written
//!
//! ```text
//! x_b = S_ba x_a + t_ba,      S_ba = s R_ba (similarity), R_ba (rigid), general (affine)
//! ```
//!
//! so the point in the source frame is on the right, the matrix multiplies a
//! column vector, and `t_ba` is the origin of frame `a` expressed in frame `b`.
//! A station transformation fits `target = S source + T`; a station pose maps
//! instrument to global, `X = s R x + t`.
//!
//! # Rotation composition
//! Rotations compose as matrix products acting on column vectors:
//! `R = Ra Rb` first applies `Rb`, then `Ra`. The elementary rotations are
//! active (they turn a vector counter-clockwise about the axis, seen from its
//! positive end): [`rot_x`], [`rot_y`], [`rot_z`].
//!
//! A small change of an estimated rotation is a left perturbation
//! `R <- exp([w]x) R`, `w` a rotation vector in the target frame, radians;
//! parameter covariances of rotations are given for `w`.
//!
//! # Station orientation angles
//! Results state a station's rotation also as three angles,
//! `R = Rz(rz) Ry(ry) Rx(rx)`: about the fixed X axis first, then Y, then Z
//! (SpatialAnalyzer's "Fixed XYZ"), `ry` within +-90 deg ([`fixed_xyz`]);
//! their standard deviations follow from those of `w` ([`fixed_xyz_rates`]).
//!
//! # Helmert parameters
//! Seven-parameter Helmert transformations come in two sign conventions, and
//! both are common, so the choice is a required argument ([`HelmertConvention`]):
//! * position vector (EPSG 9606): `X' = T + (1 + ds) R X` with the exact
//!   `R = Rx(rx) Ry(ry) Rz(rz)`, small-angle `[[1,-rz,ry],[rz,1,-rx],[-ry,rx,1]]`;
//! * coordinate frame (EPSG 9607): `R` transposed (the same matrix of the same
//!   angles). To first order this negates every rotation; the exact forms
//!   differ at second order (PROJ's `exact` option does the same).
//!
//! # Spherical readings
//! An instrument reads horizontal angle `hz`, zenith angle `v` and slope
//! distance `sd` ([LiQuLi2020] eq. 1):
//! `x = sd sin v cos hz, y = sd sin v sin hz, z = sd cos v`.
//! `hz` is counter-clockwise from the instrument's +x axis (an instrument that
//! counts clockwise is converted at the edge, `hz -> -hz`); `v` is measured from
//! the instrument's +z axis. See [`spherical_to_cartesian`].
//!
//! # Laser-target attitude
//! [Yang2015] eq. (7): yaw (azimuth) `alpha`, pitch `beta`, roll `gamma` in Z-X-Y
//! order; a point of the target frame reaches the reference (instrument)
//! frame by `R = Rz(alpha) Rx(beta) Ry(gamma)` ([`target_attitude`]). The
//! inclinometer reads `gamma' = asin(-R[2,0])` on its x axis and
//! `beta' = asin(R[2,1])` on its y axis. The camera sees the beam along
//! `(tan mu', 1, tan nu)` in the target frame, `mu' = mu + delta_alpha`; eq. (4)
//! `alpha = theta + alpha'` takes `theta` as the azimuth of the beam's
//! direction of travel from the reference frame's +y axis, counter-clockwise,
//! i.e. `theta = hz - 90 deg` for the instrument's horizontal angle `hz` to the
//! target (converted at the edge).
//!
//! # Standard deviations
//! One sigma everywhere. Instrument specifications quoted as expanded
//! uncertainties `U` with coverage factor `k` become `sigma = U / k` at the edge.

use nalgebra::{Matrix3, Vector3};

/// One degree in radians: the unit of angles in files (`_deg`).
pub const DEG: f64 = std::f64::consts::PI / 180.0;
/// One arc second in radians (`_arcsec`).
pub const ARCSEC: f64 = DEG / 3600.0;

/// Active rotation by `a` radians about +x: `[[1,0,0],[0,c,-s],[0,s,c]]`.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Active rotation by `a` radians about +y: `[[c,0,s],[0,1,0],[-s,0,c]]`.
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Active rotation by `a` radians about +z: `[[c,-s,0],[s,c,0],[0,0,1]]`.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The cross-product matrix: `skew(v) * u == v.cross(u)`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    v.cross_matrix()
}

/// The rotation `exp([w]x)` of a rotation vector `w` (axis times angle, radians).
pub fn rotation_from_vector(w: &Vector3<f64>) -> Matrix3<f64> {
    *nalgebra::Rotation3::new(*w).matrix()
}

/// The angles `(rx, ry, rz)` of `R = Rz(rz) Ry(ry) Rx(rx)`, radians,
/// `ry` in [-pi/2, pi/2] (module doc, station orientation angles).
pub fn fixed_xyz(r: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        r[(2, 1)].atan2(r[(2, 2)]),
        (-r[(2, 0)]).clamp(-1.0, 1.0).asin(),
        r[(1, 0)].atan2(r[(0, 0)]),
    )
}

/// `d(rx, ry, rz) = A w` for a small rotation `R <- exp([w]x) R` at the
/// angles `a` of [`fixed_xyz`]: `A` the inverse of
/// `E = [Rz Ry e_x | Rz e_y | e_z]`, None at `ry = +-90 deg` (gimbal lock).
pub fn fixed_xyz_rates(a: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let rz = rot_z(a.z);
    let e = Matrix3::from_columns(&[
        rz * rot_y(a.y) * Vector3::x(),
        rz * Vector3::y(),
        Vector3::z(),
    ]);
    if a.y.cos().abs() < 1e-9 {
        return None;
    }
    e.try_inverse()
}

/// The nearest rotation matrix (polar decomposition), to keep an iterated
/// rotation orthonormal with determinant +1.
pub fn orthonormalize(r: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = r.svd(true, true);
    let (u, v_t) = (svd.u.unwrap(), svd.v_t.unwrap());
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, (u * v_t).determinant().signum()));
    u * d * v_t
}

crate::choice! {
    /// The sign convention of 7-parameter Helmert rotations (see the module doc).
    pub enum HelmertConvention: "convention" {
        /// EPSG 9606: `R = Rx(rx) Ry(ry) Rz(rz)`.
        PositionVector = "position_vector",
        /// EPSG 9607: the transpose, every rotation sign reversed.
        CoordinateFrame = "coordinate_frame",
    }
}

impl HelmertConvention {
    /// The exact rotation matrix of the angles, as results state it: position
    /// vector `Rx(rx) Ry(ry) Rz(rz)`; coordinate frame its transpose,
    /// `(Rx(rx) Ry(ry) Rz(rz))^T = Rz(-rz) Ry(-ry) Rx(-rx)`.
    pub fn rotation_order(&self) -> &'static str {
        match self {
            HelmertConvention::PositionVector => "R = Rx(rx) Ry(ry) Rz(rz)",
            HelmertConvention::CoordinateFrame => "R = Rz(-rz) Ry(-ry) Rx(-rx)",
        }
    }

    /// The exact rotation matrix of the angles (radians) in this convention.
    pub fn rotation(&self, r: &Vector3<f64>) -> Matrix3<f64> {
        let m = rot_x(r.x) * rot_y(r.y) * rot_z(r.z);
        match self {
            HelmertConvention::PositionVector => m,
            HelmertConvention::CoordinateFrame => m.transpose(),
        }
    }
}

/// [Yang2015] eq. (7): `R = Rz(yaw) Rx(pitch) Ry(roll)`, target to reference.
pub fn target_attitude(yaw_rad: f64, pitch_rad: f64, roll_rad: f64) -> Matrix3<f64> {
    rot_z(yaw_rad) * rot_x(pitch_rad) * rot_y(roll_rad)
}

/// Spherical reading to instrument-frame Cartesian ([LiQuLi2020] eq. 1).
pub fn spherical_to_cartesian(hz_rad: f64, zenith_rad: f64, sd_mm: f64) -> Vector3<f64> {
    let (sv, cv) = zenith_rad.sin_cos();
    let (sh, ch) = hz_rad.sin_cos();
    Vector3::new(sd_mm * sv * ch, sd_mm * sv * sh, sd_mm * cv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: &Matrix3<f64>, b: &Matrix3<f64>) -> bool {
        (a - b).abs().max() < 1e-15
    }

    #[test]
    fn elementary_rotations_are_active_and_right_handed() {
        // A quarter turn about +z takes +x to +y; about +x takes +y to +z;
        // about +y takes +z to +x: the right-hand rule.
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        assert!((rot_z(FRAC_PI_2) * x - y).norm() < 1e-15);
        assert!((rot_x(FRAC_PI_2) * y - z).norm() < 1e-15);
        assert!((rot_y(FRAC_PI_2) * z - x).norm() < 1e-15);
    }

    #[test]
    fn composition_is_a_matrix_product_applied_right_to_left() {
        // Rz(90) Rx(90) y: Rx first takes y to z, Rz leaves z alone.
        let r = rot_z(FRAC_PI_2) * rot_x(FRAC_PI_2);
        assert!((r * Vector3::y() - Vector3::z()).norm() < 1e-15);
    }

    #[test]
    fn rotation_vector_matches_elementary_rotations() {
        let a = 0.3;
        assert!(close(
            &rotation_from_vector(&Vector3::new(a, 0.0, 0.0)),
            &rot_x(a)
        ));
        assert!(close(
            &rotation_from_vector(&Vector3::new(0.0, a, 0.0)),
            &rot_y(a)
        ));
        assert!(close(
            &rotation_from_vector(&Vector3::new(0.0, 0.0, a)),
            &rot_z(a)
        ));
    }

    #[test]
    fn fixed_xyz_angles_rebuild_the_rotation_and_their_rates_match_finite_differences() {
        let a = Vector3::new(0.4, -1.1, 2.7);
        let r = rot_z(a.z) * rot_y(a.y) * rot_x(a.x);
        assert!((fixed_xyz(&r) - a).norm() < 1e-14);
        let rates = fixed_xyz_rates(&a).unwrap();
        let h = 1e-6;
        for k in 0..3 {
            let mut w = Vector3::zeros();
            w[k] = h;
            let up = fixed_xyz(&(rotation_from_vector(&w) * r));
            let down = fixed_xyz(&(rotation_from_vector(&-w) * r));
            let numeric = (up - down) / (2.0 * h);
            assert!(
                (numeric - rates.column(k)).norm() < 1e-8,
                "{k}: {numeric} vs {}",
                rates.column(k)
            );
        }
        // Levelled (rx = ry = 0): a rotation about Z turns rz alone.
        let flat = fixed_xyz_rates(&Vector3::new(0.0, 0.0, 0.3)).unwrap();
        assert!((flat.column(2) - Vector3::z()).norm() < 1e-15);
        assert!(fixed_xyz_rates(&Vector3::new(0.1, FRAC_PI_2, 0.2)).is_none());
    }

    #[test]
    fn skew_is_the_cross_product() {
        let (v, u) = (Vector3::new(1.0, -2.0, 3.0), Vector3::new(0.5, 4.0, -1.0));
        assert_eq!(skew(&v) * u, v.cross(&u));
    }

    #[test]
    fn orthonormalize_recovers_a_perturbed_rotation() {
        let r = rot_z(0.4) * rot_y(-0.2);
        let mut noisy = r;
        noisy[(0, 1)] += 1e-9;
        let fixed = orthonormalize(&noisy);
        assert!(
            (fixed.transpose() * fixed - Matrix3::identity())
                .abs()
                .max()
                < 1e-15
        );
        assert!((fixed.determinant() - 1.0).abs() < 1e-15);
        assert!((fixed - r).abs().max() < 1e-9);
    }

    #[test]
    fn the_stated_rotation_order_is_the_matrix() {
        // Each convention's text, read as a product of elementary rotations,
        // equals the matrix the convention computes.
        let r = Vector3::new(0.3, -0.2, 0.7);
        let pv = rot_x(r.x) * rot_y(r.y) * rot_z(r.z);
        let cf = rot_z(-r.z) * rot_y(-r.y) * rot_x(-r.x);
        assert_eq!(
            HelmertConvention::PositionVector.rotation_order(),
            "R = Rx(rx) Ry(ry) Rz(rz)"
        );
        assert_eq!(
            HelmertConvention::CoordinateFrame.rotation_order(),
            "R = Rz(-rz) Ry(-ry) Rx(-rx)"
        );
        assert!(close(&HelmertConvention::PositionVector.rotation(&r), &pv));
        assert!(close(&HelmertConvention::CoordinateFrame.rotation(&r), &cf));
    }

    #[test]
    fn spherical_reading_formula() {
        // [LiQuLi2020] eq. (1): hz from +x counter-clockwise, v from +z.
        let p = spherical_to_cartesian(FRAC_PI_2, FRAC_PI_2, 10.0);
        assert!((p - Vector3::new(0.0, 10.0, 0.0)).norm() < 1e-14);
        let q = spherical_to_cartesian(0.0, 0.0, 10.0);
        assert!((q - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-14);
        let (hz, v, sd) = (0.7_f64, 1.2_f64, 1234.5);
        let r = spherical_to_cartesian(hz, v, sd);
        assert!((r.norm() - sd).abs() < 1e-10);
        assert!((r.y.atan2(r.x) - hz).abs() < 1e-15);
        assert!((r.xy().norm().atan2(r.z) - v).abs() < 1e-15);
    }
}
