//! Observation equations of the network and their analytic Jacobians.
//!
//! A station's pose maps instrument to global, `X = s R x + t`
//! ([`crate::conventions`]), so a point predicts the instrument-frame reading
//! `x = R^T (X - t) / s`, and from it
//! `hz = atan2(y, x)`, `v = atan2(hypot(x, y), z)`, `sd = |x|`
//! ([LiQuLi2020] eq. 1 inverted).
//!
//! Station unknowns, in this order: `t` (3), then the rotation, then `s` if the
//! station has a free scale, then the offsets `delta` of its direction sets
//! after the first (a set's circle turned by `delta` about the instrument's
//! z axis reads `hz - delta`; its zenith angles and distances are the
//! pose's):
//! * not levelled: `R <- exp([w]x) R`, `w` a rotation vector in the global
//!   frame (3 unknowns);
//! * levelled: `R = V(t) Rz(kappa)`, one unknown `kappa`, with `V(t)` the
//!   local vertical frame: the identity in the flat earth model; on the
//!   sphere of centre `c`, `V = Ry(beta) Rx(alpha)` with `p = t - c`,
//!   `beta = atan2(p_x, p_z)`, `alpha = asin(-p_y / |p|)`, so that
//!   `V e_z = p / |p|`.

use super::types::{EarthModel, Reading};
use crate::conventions::{rot_x, rot_y, rot_z, rotation_from_vector, skew};
use nalgebra::{Matrix3, RowVector3, SMatrix, Vector3};

/// Most unknowns a station can have: position 3, rotation 3, scale 1.
pub const MAX_STATION_PARAMS: usize = 7;

/// A predicted instrument-frame point `x` with `dx/d(station params)` (3 x
/// param_count, padded with zeros) and `dx/dX`.
pub type Local = (
    Vector3<f64>,
    SMatrix<f64, 3, MAX_STATION_PARAMS>,
    Matrix3<f64>,
);

/// The current pose of a station.
#[derive(Clone, Debug)]
pub struct Pose {
    pub t: Vector3<f64>,
    /// Not levelled: the rotation R. Levelled: unused.
    pub r: Matrix3<f64>,
    /// Levelled: the azimuth of the instrument's x axis about the vertical.
    pub kappa: f64,
    pub s: f64,
    pub levelled: bool,
    pub free_scale: bool,
    /// The offsets of the station's direction sets after its first, rad.
    pub sets: Vec<f64>,
}

impl Pose {
    /// The unknowns of the pose: position, rotation, scale.
    pub fn param_count(&self) -> usize {
        3 + if self.levelled { 1 } else { 3 } + usize::from(self.free_scale)
    }

    /// All the station's unknowns: the pose's, then its sets' offsets.
    pub fn unknowns(&self) -> usize {
        self.param_count() + self.sets.len()
    }

    /// The offset of direction set `set` ([`super::types::Observation::set`]).
    pub fn offset(&self, set: usize) -> f64 {
        if set == 0 {
            0.0
        } else {
            self.sets[set - 1]
        }
    }

    /// `R` of `X = s R x + t`.
    pub fn rotation(&self, earth: &EarthModel) -> Matrix3<f64> {
        if self.levelled {
            vertical(&self.t, earth).0 * rot_z(self.kappa)
        } else {
            self.r
        }
    }

    /// `params <- params (+) delta` (delta in the order of the module doc).
    pub fn update(&mut self, delta: &[f64]) {
        self.t += Vector3::new(delta[0], delta[1], delta[2]);
        let next = if self.levelled {
            self.kappa += delta[3];
            4
        } else {
            let w = Vector3::new(delta[3], delta[4], delta[5]);
            self.r = rotation_from_vector(&w) * self.r;
            6
        };
        if self.free_scale {
            self.s += delta[next];
        }
        let next = self.param_count();
        for (k, d) in self.sets.iter_mut().enumerate() {
            *d += delta[next + k];
        }
    }

    /// The predicted instrument-frame point `x` for the global point `X`, with
    /// `dx/d(station params)` (3 x param_count, padded with zeros) and
    /// `dx/dX`.
    pub fn local(&self, earth: &EarthModel, point: &Vector3<f64>) -> Local {
        self.frame(earth).local(self, point)
    }

    /// What every reading of the station shares at this pose: `R^T` and,
    /// levelled, the turning of the vertical with the position.
    pub fn frame(&self, earth: &EarthModel) -> Frame {
        if self.levelled {
            let (v, dvt) = vertical(&self.t, earth);
            let rzt = rot_z(self.kappa).transpose();
            Frame {
                rt: rzt * v.transpose(),
                turning: dvt.map(|dv| rzt * dv),
            }
        } else {
            Frame {
                rt: self.r.transpose(),
                turning: [Matrix3::zeros(); 3],
            }
        }
    }
}

/// A station's `R^T` at one pose and, levelled, `Rz(kappa)^T dV^T/dt_j`:
/// computed once for all the station's readings ([`Pose::frame`]).
pub struct Frame {
    rt: Matrix3<f64>,
    turning: [Matrix3<f64>; 3],
}

impl Frame {
    /// [`Pose::local`] for the pose this frame is of.
    pub fn local(&self, pose: &Pose, point: &Vector3<f64>) -> Local {
        let (rt, s) = (self.rt, pose.s);
        let d = point - pose.t;
        let x = rt * d / s;
        let mut js = SMatrix::<f64, 3, MAX_STATION_PARAMS>::zeros();
        let next = if pose.levelled {
            // dx/dt: the direct term, plus the turning of the vertical.
            let mut jt = -rt / s;
            for (j, turning) in self.turning.iter().enumerate() {
                jt.set_column(j, &(jt.column(j) + turning * d / s));
            }
            js.fixed_view_mut::<3, 3>(0, 0).copy_from(&jt);
            // dx/dkappa = -[e_z]x x.
            js.set_column(3, &Vector3::new(x.y, -x.x, 0.0));
            4
        } else {
            js.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-rt / s));
            // x(w) = R^T exp(-[w]) d / s, so dx/dw = R^T [d]x / s.
            js.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(rt * skew(&d) / s));
            6
        };
        if pose.free_scale {
            js.set_column(next, &(-x / s));
        }
        (x, js, rt / s)
    }
}

/// The height of `x` along the local vertical, `|x - c| - R` above the
/// sphere through the origin (z in the flat model), and its gradient, the
/// vertical there.
pub fn level(earth: &EarthModel, x: &Vector3<f64>) -> (f64, Vector3<f64>) {
    match (earth.centre(), earth.height_mm(x)) {
        (Some(c), Some(h)) => (h, (x - c).normalize()),
        _ => (x.z, Vector3::z()),
    }
}

/// `x` raised by `h` along the local vertical there (a target above its
/// point, an instrument above its mark): `x + h u(x)` with `u` the sphere's
/// normal `(x - c) / |x - c|` (+Z in the flat model), and its derivative
/// `I + h (I - u u^T) / |x - c|`.
pub fn raised(earth: &EarthModel, x: &Vector3<f64>, h: f64) -> (Vector3<f64>, Matrix3<f64>) {
    match earth.centre() {
        _ if h == 0.0 => (*x, Matrix3::identity()),
        None => (x + Vector3::z() * h, Matrix3::identity()),
        Some(c) => {
            let p = x - c;
            let rho = p.norm();
            let u = p / rho;
            (
                x + u * h,
                Matrix3::identity() + (Matrix3::identity() - u * u.transpose()) * (h / rho),
            )
        }
    }
}

/// The local vertical frame `V(t)` and `dV^T/dt_j` for j = x, y, z.
pub fn vertical(t: &Vector3<f64>, earth: &EarthModel) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
    let Some(c) = earth.centre() else {
        return (Matrix3::identity(), [Matrix3::zeros(); 3]);
    };
    let p = t - c;
    let rho2 = p.norm_squared();
    let h2 = p.x * p.x + p.z * p.z;
    let h = h2.sqrt();
    let beta = p.x.atan2(p.z);
    let alpha = (-p.y / rho2.sqrt()).asin();
    let v = rot_y(beta) * rot_x(alpha);
    // V^T = Rx(-alpha) Ry(-beta); d Rx(-a)/da = -[e_x]x Rx(-a), likewise for y.
    let (rxt, ryt) = (rot_x(-alpha), rot_y(-beta));
    let dvt_dalpha = -skew(&Vector3::x()) * rxt * ryt;
    let dvt_dbeta = -rxt * skew(&Vector3::y()) * ryt;
    let dbeta = Vector3::new(p.z, 0.0, -p.x) / h2;
    let dalpha = -(Vector3::y() * rho2 - p * p.y) / (rho2 * h);
    let dvt = [0, 1, 2].map(|j| dvt_dalpha * dalpha[j] + dvt_dbeta * dbeta[j]);
    (v, dvt)
}

/// One scalar component of a reading.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Component {
    Hz,
    /// An azimuth: clockwise from north, `pi/2 - (hz + kappa)` of a
    /// levelled station (the solver adds the station's part).
    Az,
    V,
    Sd,
    /// Horizontal distance: in the instrument's xy plane (a levelled
    /// station's horizontal).
    Hd,
    X,
    Y,
    Z,
}

impl Reading {
    /// The value of component `c`, where the reading has it (rad, mm).
    pub fn value(&self, c: Component) -> Option<f64> {
        match (self, c) {
            (Reading::Spherical { hz_rad, .. }, Component::Hz) => *hz_rad,
            (Reading::Spherical { az_rad, .. }, Component::Az) => *az_rad,
            (Reading::Spherical { v_rad, .. }, Component::V) => *v_rad,
            (Reading::Spherical { sd_mm, .. }, Component::Sd) => *sd_mm,
            (Reading::Spherical { hd_mm, .. }, Component::Hd) => *hd_mm,
            (Reading::Cartesian { xyz_mm, .. }, c) if !c.spherical() => Some(xyz_mm[c.slot()]),
            _ => None,
        }
    }
}

impl Component {
    /// Every component, in the order results list them.
    pub const ALL: [Component; 8] = [
        Component::Hz,
        Component::Az,
        Component::V,
        Component::Sd,
        Component::Hd,
        Component::X,
        Component::Y,
        Component::Z,
    ];

    /// The unit results state the component in, and the factor from the
    /// core's (radians, mm): angles in arc seconds, lengths in mm.
    pub fn unit(&self) -> (&'static str, f64) {
        match self {
            Component::Hz | Component::Az | Component::V => {
                ("arcsec", 1.0 / crate::conventions::ARCSEC)
            }
            _ => ("mm", 1.0),
        }
    }

    /// The unit results state the component's value in, and the factor
    /// from the core's: angles in degrees, lengths in mm.
    pub fn value_unit(&self) -> (&'static str, f64) {
        match self {
            Component::Hz | Component::Az | Component::V => ("deg", 1.0 / crate::conventions::DEG),
            _ => ("mm", 1.0),
        }
    }

    /// Whether a spherical reading has it (hz, v, sd or hd), not a Cartesian one.
    pub fn spherical(&self) -> bool {
        matches!(
            self,
            Component::Hz | Component::Az | Component::V | Component::Sd | Component::Hd
        )
    }

    /// Its place in its reading: the horizontal angle (hz or az: a reading
    /// has one), v, the distance (sd or hd: a reading has one) in a
    /// spherical one; x, y, z in a Cartesian one.
    pub fn slot(&self) -> usize {
        match self {
            Component::Hz | Component::Az | Component::X => 0,
            Component::V | Component::Y => 1,
            Component::Sd | Component::Hd | Component::Z => 2,
        }
    }

    /// The column that states its standard deviation, in the unit of
    /// [`Component::unit`] (the observations' input and results alike).
    pub fn sigma_column(&self) -> &'static str {
        match self {
            Component::Hz => "sigma_hz_arcsec",
            Component::Az => "sigma_az_arcsec",
            Component::V => "sigma_v_arcsec",
            Component::Sd => "sigma_sd_mm",
            Component::Hd => "sigma_hd_mm",
            Component::X => "sigma_x_mm",
            Component::Y => "sigma_y_mm",
            Component::Z => "sigma_z_mm",
        }
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            Component::Hz => "hz",
            Component::Az => "az",
            Component::V => "v",
            Component::Sd => "sd",
            Component::Hd => "hd",
            Component::X => "x",
            Component::Y => "y",
            Component::Z => "z",
        }
    }

    /// The component's value from the instrument-frame point and its
    /// gradient; an azimuth's less its station's part, `pi/2 - kappa`
    /// ([`Component::station_part`]).
    pub fn predict(&self, x: &Vector3<f64>) -> (f64, RowVector3<f64>) {
        match self {
            Component::Hz => {
                let h2 = x.x * x.x + x.y * x.y;
                (x.y.atan2(x.x), RowVector3::new(-x.y / h2, x.x / h2, 0.0))
            }
            Component::Az => {
                let (hz, g) = Component::Hz.predict(x);
                (-hz, -g)
            }
            Component::V => {
                let h = x.xy().norm();
                let r2 = x.norm_squared();
                (
                    h.atan2(x.z),
                    RowVector3::new(x.x * x.z / (r2 * h), x.y * x.z / (r2 * h), -h / r2),
                )
            }
            Component::Sd => {
                let r = x.norm();
                (r, x.transpose() / r)
            }
            Component::Hd => {
                let h = x.xy().norm();
                (h, RowVector3::new(x.x / h, x.y / h, 0.0))
            }
            Component::X => (x.x, RowVector3::new(1.0, 0.0, 0.0)),
            Component::Y => (x.y, RowVector3::new(0.0, 1.0, 0.0)),
            Component::Z => (x.z, RowVector3::new(0.0, 0.0, 1.0)),
        }
    }

    /// What a levelled station's pose adds to the prediction beyond the
    /// instrument-frame point, and its derivative by `kappa`: an azimuth is
    /// `pi/2 - (hz + kappa)`, clockwise from north.
    pub fn station_part(&self, pose: &Pose) -> Option<(f64, f64)> {
        (*self == Component::Az).then(|| (std::f64::consts::FRAC_PI_2 - pose.kappa, -1.0))
    }

    /// Measured minus predicted; horizontal angles wrapped to (-pi, pi].
    pub fn residual(&self, measured: f64, predicted: f64) -> f64 {
        let r = measured - predicted;
        if matches!(self, Component::Hz | Component::Az) {
            let two_pi = std::f64::consts::TAU;
            r - two_pi * ((r + std::f64::consts::PI) / two_pi).floor()
        } else {
            r
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poses() -> Vec<Pose> {
        let mut out = Vec::new();
        for levelled in [false, true] {
            for free_scale in [false, true] {
                out.push(Pose {
                    t: Vector3::new(1_500_000.0, -40_000.0, 1_200.0),
                    r: rot_z(0.7) * rot_x(0.02) * rot_y(-0.01),
                    kappa: 0.7,
                    s: 1.00003,
                    levelled,
                    free_scale,
                    sets: Vec::new(),
                });
            }
        }
        out
    }

    #[test]
    fn station_and_point_jacobians_match_finite_differences() {
        let earths = [
            EarthModel::Flat,
            EarthModel::Sphere {
                radius_mm: 6.371e9,
                refraction_k: 0.13,
            },
        ];
        let point = Vector3::new(1_560_000.0, -10_000.0, 800.0);
        for earth in &earths {
            for pose in poses() {
                let (_, js, jp) = pose.local(earth, &point);
                let np = pose.param_count();
                for k in 0..np {
                    // Steps: 1e-3 mm for lengths, 1e-9 rad and 1e-9 for scale.
                    let h = if k < 3 { 1e-3 } else { 1e-9 };
                    let mut delta = vec![0.0; np];
                    delta[k] = h;
                    let (mut plus, mut minus) = (pose.clone(), pose.clone());
                    plus.update(&delta);
                    delta[k] = -h;
                    minus.update(&delta);
                    let numeric =
                        (plus.local(earth, &point).0 - minus.local(earth, &point).0) / (2.0 * h);
                    let err = (numeric - js.column(k)).norm() / js.column(k).norm().max(1e-12);
                    assert!(
                        err < 1e-6,
                        "{earth:?} levelled={} param {k}: {err}",
                        pose.levelled
                    );
                }
                for k in 0..3 {
                    let mut e = Vector3::zeros();
                    e[k] = 1e-3;
                    let numeric = (pose.local(earth, &(point + e)).0
                        - pose.local(earth, &(point - e)).0)
                        / 2e-3;
                    // Rounding of a central difference at 1e6 mm with a 1e-3 step: ~1e-7.
                    assert!((numeric - jp.column(k)).norm() < 1e-6 * jp.column(k).norm());
                }
            }
        }
    }

    #[test]
    fn component_gradients_match_finite_differences() {
        let x = Vector3::new(12_000.0, -5_000.0, 700.0);
        for c in Component::ALL {
            let (_, g) = c.predict(&x);
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = 1e-3;
                let numeric = (c.predict(&(x + e)).0 - c.predict(&(x - e)).0) / 2e-3;
                assert!(
                    (numeric - g[k]).abs() < 1e-9 * g.norm().max(1.0),
                    "{c:?} {k}"
                );
            }
        }
    }

    #[test]
    fn vertical_points_away_from_the_centre() {
        // DATAMODEL: the local vertical of a levelled station at t is
        // (t - c)/|t - c| with c = (0, 0, -R).
        let earth = EarthModel::Sphere {
            radius_mm: 6.371e9,
            refraction_k: 0.0,
        };
        let t = Vector3::new(3.0e6, -2.0e5, 1.0e3);
        let (v, _) = vertical(&t, &earth);
        let n = (t - earth.centre().unwrap()).normalize();
        assert!((v * Vector3::z() - n).norm() < 1e-15);
        assert!((v.transpose() * v - Matrix3::identity()).abs().max() < 1e-15);
        // About 97 arcsec over 3 km (DATAMODEL).
        let tilt = n.z.acos().to_degrees() * 3600.0;
        assert!((tilt - 97.1).abs() < 0.5, "{tilt}");
    }

    #[test]
    fn raised_points_follow_the_vertical_and_their_derivative_the_differences() {
        // A target 1.8 m above a point 3 km out on the sphere: along the
        // sphere's normal there, and dx/dX against central differences.
        let earth = EarthModel::Sphere {
            radius_mm: 6.371e9,
            refraction_k: 0.0,
        };
        let x = Vector3::new(3.0e6, -2.0e5, 1.0e3);
        let (r, d) = raised(&earth, &x, 1800.0);
        let n = (x - earth.centre().unwrap()).normalize();
        assert!((r - x - n * 1800.0).norm() < 1e-9);
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            let numeric =
                (raised(&earth, &(x + e), 1800.0).0 - raised(&earth, &(x - e), 1800.0).0) / 2.0;
            assert!((numeric - d.column(k)).norm() < 1e-9, "{k}");
        }
        // The off-identity part is h / R, some 3e-7.
        assert!((d - Matrix3::identity()).abs().max() > 1e-7);
        let (flat, d) = raised(&EarthModel::Flat, &x, 1800.0);
        assert_eq!(
            (flat - x, d),
            (Vector3::new(0.0, 0.0, 1800.0), Matrix3::identity())
        );
    }

    #[test]
    fn hz_residual_wraps() {
        let r = Component::Hz.residual(0.001, std::f64::consts::TAU - 0.001);
        assert!((r - 0.002).abs() < 1e-15);
    }
}
