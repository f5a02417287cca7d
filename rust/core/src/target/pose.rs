//! Laser-target attitude from the inclinometer, the beam's angles in the
//! camera frame and the instrument's azimuth ([Yang2015] eqs. 1-4, 8), with
//! the partial derivatives of first-order propagation (eqs. 9, 10).
//! Conventions: [`crate::conventions`] (attitude `R = Rz Rx Ry`).

use crate::trig::{Lanes, Trig, LANES};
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

/// Why an inclinometer reading is refused, if it is: outside the range, or
/// no attitude gives it.
fn inclinometer_refusal(incl_x: f64, incl_y: f64, range_rad: f64) -> Option<String> {
    if !(incl_x.abs() <= range_rad && incl_y.abs() <= range_rad) {
        Some(format!(
            "inclinometer reading outside its range of +-{:.4} deg",
            range_rad.to_degrees()
        ))
    } else if pitch_roll(incl_x, incl_y).is_none() {
        Some("|sin(incl_x)| >= cos(incl_y): no attitude gives this reading".to_string())
    } else {
        None
    }
}

/// The error listing inclinometer readings `(index, incl_x, incl_y)` that
/// are refused, or Ok if none is.
fn refuse_inclinometer(
    readings: impl Iterator<Item = (usize, f64, f64)>,
    range_rad: f64,
) -> Result<()> {
    let problems: Vec<InputProblem> = readings
        .filter_map(|(index, x, y)| {
            inclinometer_refusal(x, y, range_rad)
                .map(|reason| InputProblem::at("readings", index, None, reason))
        })
        .collect();
    Error::check(problems)
}

/// The error for inclinometer readings that no attitude can give.
pub fn check_inclinometer(readings: &[(f64, f64)], range_rad: f64) -> Result<()> {
    refuse_inclinometer(
        readings.iter().enumerate().map(|(i, (x, y))| (i, *x, *y)),
        range_rad,
    )
}

/// The input columns of [`poses`], in order. Each holds a value per pose,
/// or one value that stands for all.
pub const POSE_INPUTS: [&str; 11] = [
    "theta",
    "mu",
    "nu",
    "incl_x",
    "incl_y",
    "delta_alpha",
    "s_incl",
    "s_mu",
    "s_nu",
    "s_delta_alpha",
    "s_theta",
];

/// The columns [`poses`] writes, in order. The pitch and its standard
/// deviation are not among them: by eq. (1) they are the inclinometer's y
/// reading and its sigma (beta = beta').
pub const POSE_OUTPUTS: [&str; 4] = ["yaw", "roll", "s_yaw", "s_roll"];

/// Poses at or below this many are computed on the calling thread.
const ONE_THREAD_POSES: usize = 16_384;

/// Yaw, pitch, roll and their standard deviations (eqs. 1, 8, 9, 10) of
/// every reading, the columns named by [`POSE_INPUTS`], into the columns
/// of [`POSE_OUTPUTS`] (each as long as there are readings); on the
/// machine's cores, eight readings at a time through `trig`. The formulas are those of `pitch_roll`, `yaw`,
/// `roll_partials` and `yaw_partials`, every trigonometric term computed
/// once (a test holds them equal). Readings outside `range_rad` or that no
/// attitude can give are refused, all of them listed.
pub fn poses(
    columns: &[&[f64]; 11],
    mut out: [&mut [f64]; 4],
    range_rad: f64,
    trig: &Trig,
) -> Result<()> {
    let n = out[0].len();
    let lengths = columns
        .iter()
        .zip(POSE_INPUTS)
        .filter(|(c, _)| c.len() != n && c.len() != 1);
    let outputs = out.iter().zip(POSE_OUTPUTS).filter(|(c, _)| c.len() != n);
    let problems: Vec<InputProblem> = lengths
        .map(|(c, name)| (name, c.len()))
        .chain(outputs.map(|(c, name)| (name, c.len())))
        .map(|(name, len)| InputProblem::of(name, None, format!("{len} values for {n} poses")))
        .collect();
    if !problems.is_empty() {
        return Err(Error::InvalidInput { problems });
    }
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(n.div_ceil(ONE_THREAD_POSES))
        .max(1);
    let chunk = n.div_ceil(threads).next_multiple_of(LANES).max(LANES);
    let mut parts = out.each_mut().map(|c| c.chunks_mut(chunk));
    let mut work = Vec::new();
    while let [Some(a), Some(b), Some(c), Some(d)] = parts.each_mut().map(|p| p.next()) {
        work.push([a, b, c, d]);
    }
    // Each part's readings start at t * chunk.
    let run = |t: usize, part| {
        trig.widened(
            #[inline(always)]
            || pose_rows(columns, t * chunk, part, range_rad, trig),
        )
    };
    let refused: Vec<usize> =
        crate::parallel::each(work.into_iter().enumerate().collect(), |(t, part)| {
            run(t, part)
        })
        .into_iter()
        .flatten()
        .collect();
    // A reading at the edge of the attitudes (|sin gamma'| = cos beta to the
    // last bit) may fall either side in the vector kernels: std decides.
    let mut problems = Vec::new();
    for i in refused {
        let lanes = lanes_from(columns, i);
        let (values, ok) = pose_lanes(&lanes, range_rad, Trig::std());
        if ok[0] {
            for (c, v) in out.iter_mut().zip(values) {
                c[i] = v[0];
            }
        } else {
            let inputs: [f64; 11] = std::array::from_fn(|j| lanes[j][0]);
            let reason = refusal(&inputs, range_rad).unwrap_or_else(|| "refused".into());
            problems.push(InputProblem::at("readings", i, None, reason));
        }
    }
    Error::check(problems)
}

/// Where the standard deviations begin among [`POSE_INPUTS`].
const SIGMAS: usize = 6;

/// Why [`poses`] refuses a reading (its [`POSE_INPUTS`]), if it does.
pub(crate) fn refusal(inputs: &[f64; 11], range_rad: f64) -> Option<String> {
    let bad: Vec<&str> = (inputs.iter().zip(POSE_INPUTS))
        .filter(|(v, _)| !v.is_finite())
        .map(|(_, name)| name)
        .collect();
    if !bad.is_empty() {
        return Some(format!("not finite: {}", bad.join(", ")));
    }
    let negative: Vec<&str> = (inputs[SIGMAS..].iter().zip(&POSE_INPUTS[SIGMAS..]))
        .filter(|(v, _)| **v < 0.0)
        .map(|(_, name)| *name)
        .collect();
    if !negative.is_empty() {
        return Some(format!(
            "a negative standard deviation: {}",
            negative.join(", ")
        ));
    }
    inclinometer_refusal(inputs[3], inputs[4], range_rad)
}

/// The inputs of readings `first..first + 8` (a single value repeated; past
/// the last reading, zeros: a level target looking straight ahead).
#[inline(always)]
fn lanes_from(columns: &[&[f64]; 11], first: usize) -> [Lanes; 11] {
    let mut lanes = [[0.0; LANES]; 11];
    for (l, c) in lanes.iter_mut().zip(columns) {
        match c {
            [one] => *l = [*one; LANES],
            c if first + LANES <= c.len() => {
                // A copy of a length known here (copy_from_slice calls memmove).
                *l = *<&Lanes>::try_from(&c[first..first + LANES]).expect("eight")
            }
            c => {
                let rest = c.get(first..).unwrap_or_default();
                l[..rest.len()].copy_from_slice(rest);
            }
        }
    }
    lanes
}

/// Writes the poses of readings `first..` into `out` (its columns, all of
/// one length; refused readings as NaN); returns the readings refused.
/// Inlined into [`Trig::widened`], as are the two below.
#[inline(always)]
fn pose_rows(
    columns: &[&[f64]; 11],
    first: usize,
    mut out: [&mut [f64]; 4],
    range_rad: f64,
    trig: &Trig,
) -> Vec<usize> {
    let mut refused = Vec::new();
    let len = out[0].len();
    for at in (0..len).step_by(LANES) {
        let (values, ok) = pose_lanes(&lanes_from(columns, first + at), range_rad, trig);
        let m = LANES.min(len - at);
        for (column, v) in out.iter_mut().zip(&values) {
            if m == LANES && ok == [true; LANES] {
                column[at..at + LANES].copy_from_slice(v);
                continue;
            }
            for (k, slot) in column[at..at + m].iter_mut().enumerate() {
                *slot = if ok[k] { v[k] } else { f64::NAN };
            }
        }
        refused.extend((0..m).filter(|k| !ok[*k]).map(|k| first + at + k));
    }
    refused
}

/// Eight poses: their [`POSE_OUTPUTS`], and which readings an attitude gives
/// within the range (the others are computed as level, and not to be used).
#[inline(always)]
pub(crate) fn pose_lanes(
    c: &[Lanes; 11],
    range_rad: f64,
    trig: &Trig,
) -> ([Lanes; 4], [bool; LANES]) {
    let [theta, mu, nu, incl_x, incl_y, delta_alpha, s_incl, s_mu, s_nu, s_da, s_theta] = c;
    let (sx, cx) = (trig.sin(incl_x), trig.cos(incl_x));
    let (sb, cb) = (trig.sin(incl_y), trig.cos(incl_y));
    // (Loops over the lanes rather than array::from_fn, which is not
    // inlined into `Trig::widened`.)
    let (mut ok, mut sg, mut m) = ([false; LANES], [0.0; LANES], [0.0; LANES]);
    for k in 0..LANES {
        // eq. (1): sin gamma = sin gamma' / cos beta.
        let s = sx[k] / cb[k];
        let in_range = incl_x[k].abs() <= range_rad && incl_y[k].abs() <= range_rad;
        // Every reading finite, every standard deviation finite and >= 0.
        let mut valid = true;
        for (j, column) in c.iter().enumerate() {
            valid &= column[k].is_finite() && (j < SIGMAS || column[k] >= 0.0);
        }
        ok[k] = in_range && s.abs() < 1.0 && cb[k] > 0.0 && valid;
        sg[k] = if ok[k] { s } else { 0.0 };
        m[k] = mu[k] + delta_alpha[k];
    }
    let (a, b) = (trig.tan(&m), trig.tan(nu));
    let (mut x0, mut y0, mut s_yaw, mut s_roll) =
        ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for k in 0..LANES {
        let (sb, cb, sg, a, b) = (sb[k], cb[k], sg[k], a[k], b[k]);
        let cg = (1.0 - sg * sg).sqrt();
        let (sec2a, sec2b) = (1.0 + a * a, 1.0 + b * b);
        // eq. (3), as in `x0_y0`.
        let x = cg * a + sg * b;
        let w = sg * a - cg * b;
        let y = cb + sb * w;
        // eq. (10)'s partials, as in `yaw_partials`; eq. (9)'s, as in `roll_partials`.
        let r2 = x * x + y * y;
        let d = |dx: f64, dy: f64| (y * dx - x * dy) / r2;
        let (dg, db) = (d(-sg * a + cg * b, sb * x), d(0.0, -sb + cb * w));
        let (dm, dn) = (
            d(cg * sec2a, sb * sg * sec2a),
            d(sg * sec2b, -sb * cg * sec2b),
        );
        let (rx, rb) = (cx[k] / (cb * cg), (sb / cb) * (sg / cg));
        // sqrt for hypot: the values are far from overflow, and libm's hypot
        // pays for guarding against it.
        s_roll[k] = s_incl[k] * (rx * rx + rb * rb).sqrt();
        s_yaw[k] = ((dg * s_roll[k]).powi(2)
            + (db * s_incl[k]).powi(2)
            + (dm * s_mu[k]).powi(2)
            + (dn * s_nu[k]).powi(2)
            + (dm * s_da[k]).powi(2)
            + s_theta[k] * s_theta[k])
            .sqrt();
        (x0[k], y0[k]) = (x, y);
    }
    // eqs. (4), (8) and (1).
    let mut yaw = trig.atan2(&x0, &y0);
    for k in 0..LANES {
        yaw[k] += theta[k];
    }
    ([yaw, trig.asin(&sg), s_yaw, s_roll], ok)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::{rot_x, rot_y, rot_z, target_attitude};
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

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
        /// Attitude round trip: an attitude within the inclinometer's and
        /// camera's ranges, its inclinometer readings and the beam's angles
        /// in the camera frame give back its pitch, roll (eq. 1) and yaw
        /// (eqs. 4, 8).
        #[test]
        fn attitude_round_trip(
            yaw_deg in -180.0f64..180.0,
            pitch_deg in -14.0f64..14.0,
            roll_deg in -14.0f64..14.0,
            off_deg in -10.0f64..10.0,
            up_deg in -10.0f64..10.0,
        ) {
            let (alpha, beta, gamma) = (yaw_deg * D, pitch_deg * D, roll_deg * D);
            let r = target_attitude(alpha, beta, gamma);
            let (b, g) = pitch_roll((-r[(2, 0)]).asin(), r[(2, 1)].asin()).unwrap();
            proptest::prop_assert!((b - beta).abs() < 1e-12 && (g - gamma).abs() < 1e-12);
            // A beam that meets the camera within its field of view: travelling
            // along the target's +y axis turned by off and up, seen from the
            // reference frame; eq. (4)'s theta is its azimuth from +y.
            let beam = r * (rot_z(off_deg * D) * rot_x(up_deg * D) * Vector3::y());
            let theta = (-beam.x).atan2(beam.y);
            let local = r.transpose() * beam;
            let (mu, nu) = ((local.x / local.y).atan(), (local.z / local.y).atan());
            let a = yaw(theta, mu, nu, b, g, 0.0);
            let d = (a - alpha + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            proptest::prop_assert!(d.abs() < 1e-9, "yaw {} vs {}", a, alpha);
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

    /// Readings spread over the inclinometer's and camera's ranges (`f` in [0, 1)).
    fn spread(n: usize) -> Vec<Vec<f64>> {
        let f = |i: usize, k: f64| ((i as f64 + 0.5) * k).fract();
        vec![
            (0..n).map(|i| 6.0 * f(i, 0.618) - 3.0).collect(),
            (0..n).map(|i| 0.3 * f(i, 0.414) - 0.15).collect(),
            (0..n).map(|i| 0.3 * f(i, 0.732) - 0.15).collect(),
            (0..n).map(|i| 0.4 * f(i, 0.236) - 0.2).collect(),
            (0..n).map(|i| 0.4 * f(i, 0.302) - 0.2).collect(),
            (0..n).map(|i| 0.02 * f(i, 0.577) - 0.01).collect(),
        ]
    }

    fn slices(out: &mut [Vec<f64>]) -> [&mut [f64]; 4] {
        let [a, b, c, d] = out else {
            panic!("four columns")
        };
        [a, b, c, d]
    }

    #[test]
    fn the_one_pass_form_equals_the_separate_formulas() {
        // 1003 readings: blocks of eight and a tail; the sigmas one value
        // for all but s_mu, one per reading; on every set of kernels this
        // machine has (here AVX-512, AVX2 and std's).
        let n = 1003;
        let r = spread(n);
        let s_mu: Vec<f64> = (0..n).map(|i| 1e-4 * (1.0 + (i % 7) as f64)).collect();
        let (s_incl, s_nu, s_da, s_theta) = ([1e-4], [3e-4], [5e-5], [5e-6]);
        let columns: [&[f64]; 11] = [
            &r[0], &r[1], &r[2], &r[3], &r[4], &r[5], &s_incl, &s_mu, &s_nu, &s_da, &s_theta,
        ];
        let std = Trig::std();
        for trig in Trig::all() {
            let mut out = vec![vec![0.0; n]; 4];
            poses(&columns, slices(&mut out), 0.3, trig).unwrap();
            for i in 0..n {
                let v: [f64; 4] = std::array::from_fn(|k| out[k][i]);
                let (t, m, nu, x, y, da) = (r[0][i], r[1][i], r[2][i], r[3][i], r[4][i], r[5][i]);
                let (b, g) = pitch_roll(x, y).unwrap();
                let s_roll = roll_std(x, y, s_incl[0]).unwrap();
                let want = [
                    yaw(t, m, nu, b, g, da),
                    g,
                    yaw_std(
                        m, nu, b, g, da, s_incl[0], s_roll, s_mu[i], s_nu[0], s_da[0], s_theta[0],
                    ),
                    s_roll,
                ];
                // std: the same operations up to tan = sin / cos; the vector
                // kernels within 4 ulp of each function. Angles to so many
                // ulp of 1 rad, their sigmas relative.
                let tol = if std::ptr::eq(trig, std) { 4.0 } else { 16.0 } * f64::EPSILON;
                for k in 0..4 {
                    let scale = if k < 2 { 1.0 } else { want[k].abs() };
                    assert!(
                        (v[k] - want[k]).abs() <= tol * scale,
                        "{} reading {i}, {}: {} vs {}",
                        trig.name(),
                        POSE_OUTPUTS[k],
                        v[k],
                        want[k]
                    );
                }
            }
        }
    }

    /// The columns of `spread` readings with `nu` in place of the third, and
    /// one value for every sigma.
    fn readings<'a>(r: &'a [Vec<f64>], nu: &'a [f64], one: &'a [f64]) -> [&'a [f64]; 11] {
        [
            &r[0], &r[1], nu, &r[3], &r[4], &r[5], one, one, one, one, one,
        ]
    }

    #[test]
    fn every_refused_reading_is_listed_and_columns_must_agree() {
        let n = 40_000; // on more than one thread
        let mut r = spread(n);
        let mut out = vec![vec![0.0; n]; 4];
        // Two readings outside a 15 deg range, one within it.
        for (i, x, y) in [(5, 16.0, 0.0), (17_001, 14.9, 14.9), (39_999, 0.0, -15.5)] {
            (r[3][i], r[4][i]) = (x * D, y * D);
        }
        let one = [1e-4];
        let Err(Error::InvalidInput { problems }) = poses(
            &readings(&r, &r[2], &one),
            slices(&mut out),
            15.0 * D,
            Trig::fastest(),
        ) else {
            panic!("accepted")
        };
        let at: Vec<usize> = problems.iter().map(|p| p.row.unwrap()).collect();
        assert_eq!(at, [5, 39_999]);
        assert!(
            problems[0].reason.contains("range"),
            "{}",
            problems[0].reason
        );
        // One that no attitude gives: sin 14 deg > cos 76.5 deg.
        (r[3][17_001], r[4][17_001]) = (14.0 * D, 76.5 * D);
        let Err(Error::InvalidInput { problems }) = poses(
            &readings(&r, &r[2], &one),
            slices(&mut out),
            80.0 * D,
            Trig::fastest(),
        ) else {
            panic!("accepted")
        };
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert_eq!(problems[0].row, Some(17_001));
        assert!(problems[0].reason.contains("no attitude"));
        let short = [0.0; 3];
        let Err(Error::InvalidInput { problems }) = poses(
            &readings(&r, &short, &one),
            slices(&mut out),
            15.0 * D,
            Trig::std(),
        ) else {
            panic!("accepted")
        };
        assert_eq!(problems[0].table, "nu");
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
        assert_eq!(problems[0].row, Some(1));
    }
}
