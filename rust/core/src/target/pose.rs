//! Laser-target attitude from the inclinometer, the beam's angles in the
//! camera frame and the instrument's azimuth ([Yang2015] eqs. 1-4, 8), with
//! the partial derivatives of first-order propagation (eqs. 9, 10).
//! Conventions: [`crate::conventions`] (attitude `R = Rz Rx Ry`).

use crate::{Error, InputProblem, Result};

/// Pitch and roll from the inclinometer's readings, eq. (1):
/// `beta = beta'`, `gamma = asin(sin gamma' / cos beta)`.
/// Fails where `|sin gamma'| >= cos beta` (no attitude gives that reading).
pub fn pitch_roll(incl_x_rad: f64, incl_y_rad: f64) -> Option<(f64, f64)> {
    let beta = incl_y_rad;
    let s = incl_x_rad.sin() / beta.cos();
    (s.abs() < 1.0 && beta.cos() > 0.0).then(|| (beta, s.asin()))
}

/// Partials of the roll, eq. (9): `(d gamma / d gamma', d gamma / d beta)`.
pub fn roll_partials(incl_x_rad: f64, pitch_rad: f64, roll_rad: f64) -> (f64, f64) {
    let (cb, cg) = (pitch_rad.cos(), roll_rad.cos());
    (
        incl_x_rad.cos() / (cb * cg),
        pitch_rad.tan() * roll_rad.tan(),
    )
}

/// The beam's azimuth in the target frame, eq. (3) with the camera offset of
/// eq. (6) (`mu + delta_alpha`), written with atan2 so that it holds in every
/// quadrant (the paper's atan assumes y0 > 0).
fn x0_y0(mu: f64, nu: f64, pitch: f64, roll: f64, delta_alpha: f64) -> (f64, f64) {
    let (a, b) = ((mu + delta_alpha).tan(), nu.tan());
    let (sb, cb) = pitch.sin_cos();
    let (sg, cg) = roll.sin_cos();
    (cg * a + sg * b, cb + sb * (sg * a - cg * b))
}

/// Yaw, eqs. (4), (8): `alpha = theta + atan2(x0, y0)`.
pub fn yaw(theta: f64, mu: f64, nu: f64, pitch: f64, roll: f64, delta_alpha: f64) -> f64 {
    let (x0, y0) = x0_y0(mu, nu, pitch, roll, delta_alpha);
    theta + x0.atan2(y0)
}

/// Partials of the yaw, eq. (10): d alpha / d (roll, pitch, mu, nu); the
/// partial by delta_alpha equals that by mu, and by theta is 1.
pub fn yaw_partials(mu: f64, nu: f64, pitch: f64, roll: f64, delta_alpha: f64) -> [f64; 4] {
    let m = mu + delta_alpha;
    let (a, b) = (m.tan(), nu.tan());
    let (sec2a, sec2b) = (1.0 + a * a, 1.0 + b * b);
    let (sb, cb) = pitch.sin_cos();
    let (sg, cg) = roll.sin_cos();
    let (x0, y0) = x0_y0(mu, nu, pitch, roll, delta_alpha);
    let r2 = x0 * x0 + y0 * y0;
    let d = |dx: f64, dy: f64| (y0 * dx - x0 * dy) / r2;
    [
        d(-sg * a + cg * b, sb * x0),
        d(0.0, -sb + cb * (sg * a - cg * b)),
        d(cg * sec2a, sb * sg * sec2a),
        d(sg * sec2b, -sb * cg * sec2b),
    ]
}

/// Standard deviations of a pose by eqs. (9) and (10).
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseSigmas {
    pub incl: f64,
    pub mu: f64,
    pub nu: f64,
    pub delta_alpha: f64,
    pub theta: f64,
}

/// Roll standard deviation, eq. (9), from the inclinometer's sigma on both
/// axes: `sqrt((dg/dg' s)^2 + (dg/db s)^2)`.
pub fn roll_std(incl_x: f64, incl_y: f64, s_incl: f64) -> Option<f64> {
    let (pitch, roll) = pitch_roll(incl_x, incl_y)?;
    let (dgg, dgb) = roll_partials(incl_x, pitch, roll);
    Some(((dgg * s_incl).powi(2) + (dgb * s_incl).powi(2)).sqrt())
}

/// Yaw standard deviation, eq. (10), with independent sigmas of roll, pitch,
/// mu, nu, delta_alpha and theta (the paper's form).
#[allow(clippy::too_many_arguments)]
pub fn yaw_std(
    mu: f64,
    nu: f64,
    pitch: f64,
    roll: f64,
    delta_alpha: f64,
    s_pitch: f64,
    s_roll: f64,
    s_mu: f64,
    s_nu: f64,
    s_delta_alpha: f64,
    s_theta: f64,
) -> f64 {
    let [dg, db, dm, dn] = yaw_partials(mu, nu, pitch, roll, delta_alpha);
    ((dg * s_roll).powi(2)
        + (db * s_pitch).powi(2)
        + (dm * s_mu).powi(2)
        + (dn * s_nu).powi(2)
        + (dm * s_delta_alpha).powi(2)
        + s_theta * s_theta)
        .sqrt()
}

/// The error for inclinometer readings that no attitude can give.
pub fn check_inclinometer(readings: &[(f64, f64)], range_rad: f64) -> Result<()> {
    let problems: Vec<InputProblem> = readings
        .iter()
        .enumerate()
        .filter_map(|(i, (x, y))| {
            let reason = if x.abs() > range_rad || y.abs() > range_rad {
                format!(
                    "inclinometer reading outside its range of +-{:.4} deg",
                    range_rad.to_degrees()
                )
            } else if pitch_roll(*x, *y).is_none() {
                "|sin(incl_x)| >= cos(incl_y): no attitude gives this reading".to_string()
            } else {
                return None;
            };
            Some(InputProblem {
                field: "readings".into(),
                index: i,
                reason,
            })
        })
        .collect();
    if problems.is_empty() {
        Ok(())
    } else {
        Err(Error::InvalidInput { problems })
    }
}

/// Yaw, pitch, roll and their standard deviations (eqs. 1, 8, 9, 10) of one
/// reading, every trigonometric term computed once (the same formulas as
/// `pitch_roll`, `yaw`, `roll_partials`, `yaw_partials`; a test holds them
/// equal). `None` where no attitude gives the inclinometer readings;
/// `s_pitch = s_incl` (eq. 1: beta = beta').
#[allow(clippy::too_many_arguments)]
pub fn pose_with_sigmas(
    theta: f64,
    mu: f64,
    nu: f64,
    incl_x: f64,
    incl_y: f64,
    delta_alpha: f64,
    sigmas: &PoseSigmas,
) -> Option<[f64; 6]> {
    let (sb, cb) = incl_y.sin_cos();
    let (sx, cx) = incl_x.sin_cos();
    let sg = sx / cb;
    if sg.abs() >= 1.0 || cb <= 0.0 {
        return None;
    }
    let cg = (1.0 - sg * sg).sqrt();
    // tan from sin_cos (one call each), and sqrt for hypot: the values are
    // far from overflow, and libm's hypot pays for guarding against it.
    let (sa, ca) = (mu + delta_alpha).sin_cos();
    let (sn, cn) = nu.sin_cos();
    let (a, b) = (sa / ca, sn / cn);
    let (sec2a, sec2b) = (1.0 + a * a, 1.0 + b * b);
    let x0 = cg * a + sg * b;
    let w = sg * a - cg * b;
    let y0 = cb + sb * w;
    let r2 = x0 * x0 + y0 * y0;
    let d = |dx: f64, dy: f64| (y0 * dx - x0 * dy) / r2;
    let (dg, db) = (d(-sg * a + cg * b, sb * x0), d(0.0, -sb + cb * w));
    let (dm, dn) = (
        d(cg * sec2a, sb * sg * sec2a),
        d(sg * sec2b, -sb * cg * sec2b),
    );
    let (rx, rb) = (cx / (cb * cg), (sb / cb) * (sg / cg));
    let s_roll = sigmas.incl * (rx * rx + rb * rb).sqrt();
    let s_yaw = ((dg * s_roll).powi(2)
        + (db * sigmas.incl).powi(2)
        + (dm * sigmas.mu).powi(2)
        + (dn * sigmas.nu).powi(2)
        + (dm * sigmas.delta_alpha).powi(2)
        + sigmas.theta * sigmas.theta)
        .sqrt();
    Some([
        theta + x0.atan2(y0),
        incl_y,
        sg.asin(),
        s_yaw,
        sigmas.incl,
        s_roll,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::{rot_x, rot_y, target_attitude};
    use nalgebra::Vector3;

    const D: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn eq3_is_the_matrix_form_of_eq2() {
        // [Yang2015] eq. (2): [x0 y0 z0] = Rx(beta) Ry(gamma) [tan a0, 1, tan b0];
        // eq. (3): alpha' = atan(x0 / y0).
        for (a0, b0, beta, gamma) in [
            (5.0, 5.0, 10.0, 10.0),
            (-3.0, 7.0, -4.0, 12.0),
            (20.0, -8.0, 14.0, -9.0),
        ] {
            let v = rot_x(beta * D)
                * rot_y(gamma * D)
                * Vector3::new((a0 * D).tan(), 1.0, (b0 * D).tan());
            let direct = (v.x / v.y).atan();
            assert!((yaw(0.0, a0 * D, b0 * D, beta * D, gamma * D, 0.0) - direct).abs() < 1e-14);
        }
    }

    #[test]
    fn inclinometer_readings_of_a_known_attitude() {
        // The inclinometer measures the tilt of the target's axes: for
        // R = Rz Rx(beta) Ry(gamma), the x axis' elevation is asin(R[2,0])
        // and the y axis' is asin(R[2,1]); eq. (1) inverts exactly that.
        for (beta, gamma) in [(10.0, 10.0), (-12.0, 5.0), (3.0, -14.0)] {
            let r = target_attitude(0.7, beta * D, gamma * D);
            let incl_x = (-r[(2, 0)]).asin();
            let incl_y = r[(2, 1)].asin();
            let (b, g) = pitch_roll(incl_x, incl_y).unwrap();
            assert!(
                (b - beta * D).abs() < 1e-14 && (g - gamma * D).abs() < 1e-14,
                "{b} {g}"
            );
        }
    }

    #[test]
    fn partials_match_finite_differences() {
        let (mu, nu, b, g, da) = (5.0 * D, 5.0 * D, 10.0 * D, 10.0 * D, 0.3 * D);
        let p = yaw_partials(mu, nu, b, g, da);
        let h = 1e-7;
        let f = |mu: f64, nu: f64, b: f64, g: f64| yaw(0.0, mu, nu, b, g, da);
        let fd = [
            (f(mu, nu, b, g + h) - f(mu, nu, b, g - h)) / (2.0 * h),
            (f(mu, nu, b + h, g) - f(mu, nu, b - h, g)) / (2.0 * h),
            (f(mu + h, nu, b, g) - f(mu - h, nu, b, g)) / (2.0 * h),
            (f(mu, nu + h, b, g) - f(mu, nu - h, b, g)) / (2.0 * h),
        ];
        for k in 0..4 {
            assert!((p[k] - fd[k]).abs() < 1e-8, "{k}: {} vs {}", p[k], fd[k]);
        }
        let (gx, gy) = (0.17, 0.15);
        let (pb, pg) = pitch_roll(gx, gy).unwrap();
        let (dgg, dgb) = roll_partials(gx, pb, pg);
        let roll = |x: f64, y: f64| pitch_roll(x, y).unwrap().1;
        assert!((dgg - (roll(gx + h, gy) - roll(gx - h, gy)) / (2.0 * h)).abs() < 1e-8);
        assert!((dgb - (roll(gx, gy + h) - roll(gx, gy - h)) / (2.0 * h)).abs() < 1e-8);
    }

    #[test]
    fn the_one_pass_form_equals_the_separate_formulas() {
        let sigmas = PoseSigmas {
            incl: 1e-4,
            mu: 2e-4,
            nu: 3e-4,
            delta_alpha: 5e-5,
            theta: 5e-6,
        };
        for (t, m, n, x, y, da) in [
            (0.3, 0.08, 0.05, 0.17, 0.15, 0.005),
            (-2.0, -0.1, 0.12, -0.2, 0.1, -0.01),
        ] {
            let v = pose_with_sigmas(t, m, n, x, y, da, &sigmas).unwrap();
            let (b, g) = pitch_roll(x, y).unwrap();
            let s_roll = roll_std(x, y, sigmas.incl).unwrap();
            let want = [
                yaw(t, m, n, b, g, da),
                b,
                g,
                yaw_std(
                    m,
                    n,
                    b,
                    g,
                    da,
                    sigmas.incl,
                    s_roll,
                    sigmas.mu,
                    sigmas.nu,
                    sigmas.delta_alpha,
                    sigmas.theta,
                ),
                sigmas.incl,
                s_roll,
            ];
            for k in 0..6 {
                assert!(
                    (v[k] - want[k]).abs() < 1e-15 * want[k].abs().max(1e-3),
                    "{k}: {} vs {}",
                    v[k],
                    want[k]
                );
            }
        }
    }

    #[test]
    fn impossible_readings_are_refused() {
        assert!(pitch_roll(80.0 * D, 30.0 * D).is_none());
        let e = check_inclinometer(&[(1.0 * D, 2.0 * D), (16.0 * D, 0.0), (0.0, 0.0)], 15.0 * D)
            .unwrap_err();
        let Error::InvalidInput { problems } = e else {
            panic!()
        };
        assert_eq!(problems.len(), 1);
        assert_eq!(problems[0].index, 1);
    }
}
