//! The camera's non-parametric calibration ([Yang2015] step 1): a table
//! from spot centre (x, y) in pixels to the incident beam's (mu, nu) in the
//! camera frame, interpolated; a point outside the calibrated area is
//! refused rather than extrapolated.
//!
//! * A regular grid: bicubic convolution (Keys 1981, a = -1/2, exact for
//!   quadratics), with Keys' boundary rule for the outer cells.
//! * Scattered points: a thin-plate spline per output (Duchon 1977;
//!   phi(r) = r^2 log r plus an affine part), inside their convex hull.

use crate::{Error, InputProblem, Result};
use nalgebra::{DMatrix, DVector};

#[derive(Clone, Debug)]
pub enum CalibrationMap {
    Grid {
        xs: Vec<f64>,
        ys: Vec<f64>,
        /// mu and nu at (xs[i], ys[j]) as [j * nx + i].
        mu: Vec<f64>,
        nu: Vec<f64>,
    },
    Scattered {
        points: Vec<[f64; 2]>,
        hull: Vec<[f64; 2]>,
        /// Spline weights (N) then affine (3) for mu and for nu.
        mu: DVector<f64>,
        nu: DVector<f64>,
    },
}

fn problem(index: usize, reason: String) -> InputProblem {
    InputProblem::at("calibration", index, None, reason)
}

fn keys(t: f64) -> [f64; 4] {
    // Weights of f(-1), f(0), f(1), f(2) at 0 <= t < 1, a = -1/2.
    let (t2, t3) = (t * t, t * t * t);
    [
        -0.5 * t3 + t2 - 0.5 * t,
        1.5 * t3 - 2.5 * t2 + 1.0,
        -1.5 * t3 + 2.0 * t2 + 0.5 * t,
        0.5 * t3 - 0.5 * t2,
    ]
}

/// The value at node `k` of a line of `n` nodes, `get(0..n)`; one node beyond
/// either end by Keys' boundary rule `f(-1) = 3 f(0) - 3 f(1) + f(2)` (linear
/// with only two nodes).
fn keys_node(get: &dyn Fn(isize) -> f64, k: isize, n: usize) -> f64 {
    let m = n as isize - 1;
    let (edge, step) = if k < 0 {
        (0, 1)
    } else if k > m {
        (m, -1)
    } else {
        return get(k);
    };
    if n >= 3 {
        3.0 * get(edge) - 3.0 * get(edge + step) + get(edge + 2 * step)
    } else {
        2.0 * get(edge) - get(edge + step)
    }
}

/// The convex hull of 2-D points, counter-clockwise (Andrew's monotone chain).
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

fn inside(hull: &[[f64; 2]], q: [f64; 2]) -> bool {
    let n = hull.len();
    (0..n).all(|i| {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
            >= -1e-9 * (1.0 + q[0].abs() + q[1].abs())
    })
}

fn tps(r2: f64) -> f64 {
    if r2 <= 0.0 {
        0.0
    } else {
        0.5 * r2 * r2.ln()
    }
}

impl CalibrationMap {
    /// Build the map from a table of (x, y, mu, nu): a full regular grid
    /// becomes a bicubic map, anything else a thin-plate spline.
    pub fn new(table: &[[f64; 4]]) -> Result<CalibrationMap> {
        let mut problems = Vec::new();
        for (i, r) in table.iter().enumerate() {
            if !r.iter().all(|v| v.is_finite()) {
                problems.push(problem(i, "not finite".into()));
            }
        }
        let mut order: Vec<usize> = (0..table.len()).collect();
        order.sort_by(|a, b| {
            table[*a][0]
                .total_cmp(&table[*b][0])
                .then(table[*a][1].total_cmp(&table[*b][1]))
        });
        for w in order.windows(2) {
            if table[w[0]][0] == table[w[1]][0] && table[w[0]][1] == table[w[1]][1] {
                problems.push(problem(
                    w[1],
                    format!(
                        "duplicate spot position ({}, {}), first at entry {}",
                        table[w[1]][0], table[w[1]][1], w[0]
                    ),
                ));
            }
        }
        if table.len() < 4 {
            problems.push(problem(
                0,
                format!(
                    "{} entries; a calibration needs at least 4 (a 2 x 2 grid)",
                    table.len()
                ),
            ));
        }
        if !problems.is_empty() {
            return Err(Error::InvalidInput { problems });
        }
        let mut xs: Vec<f64> = table.iter().map(|r| r[0]).collect();
        let mut ys: Vec<f64> = table.iter().map(|r| r[1]).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        ys.sort_by(f64::total_cmp);
        ys.dedup();
        if xs.len() * ys.len() == table.len() && xs.len() >= 2 && ys.len() >= 2 {
            let (nx, ny) = (xs.len(), ys.len());
            let step = |v: &[f64]| (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64;
            let regular = |v: &[f64]| {
                v.windows(2)
                    .all(|w| ((w[1] - w[0]) - step(v)).abs() < 1e-9 * step(v).abs().max(1.0))
            };
            if regular(&xs) && regular(&ys) {
                let mut mu = vec![0.0; nx * ny];
                let mut nu = vec![0.0; nx * ny];
                for r in table {
                    let i = xs.iter().position(|x| *x == r[0]).unwrap();
                    let j = ys.iter().position(|y| *y == r[1]).unwrap();
                    mu[j * nx + i] = r[2];
                    nu[j * nx + i] = r[3];
                }
                // A camera maps monotonically: mu along x, nu along y.
                let mut bad = Vec::new();
                for j in 0..ny {
                    let row: Vec<f64> = (0..nx).map(|i| mu[j * nx + i]).collect();
                    let dir = (row[nx - 1] - row[0]).signum();
                    if row.windows(2).any(|w| (w[1] - w[0]) * dir <= 0.0) {
                        bad.push(problem(
                            j * nx,
                            format!("mu is not monotonic along x at y = {}", ys[j]),
                        ));
                    }
                }
                for i in 0..nx {
                    let col: Vec<f64> = (0..ny).map(|j| nu[j * nx + i]).collect();
                    let dir = (col[ny - 1] - col[0]).signum();
                    if col.windows(2).any(|w| (w[1] - w[0]) * dir <= 0.0) {
                        bad.push(problem(
                            i,
                            format!("nu is not monotonic along y at x = {}", xs[i]),
                        ));
                    }
                }
                if !bad.is_empty() {
                    return Err(Error::InvalidInput { problems: bad });
                }
                return Ok(CalibrationMap::Grid { xs, ys, mu, nu });
            }
        }
        let points: Vec<[f64; 2]> = table.iter().map(|r| [r[0], r[1]]).collect();
        let n = points.len();
        let mut a = DMatrix::<f64>::zeros(n + 3, n + 3);
        for i in 0..n {
            for j in 0..n {
                let d = [points[i][0] - points[j][0], points[i][1] - points[j][1]];
                a[(i, j)] = tps(d[0] * d[0] + d[1] * d[1]);
            }
            for (k, v) in [1.0, points[i][0], points[i][1]].iter().enumerate() {
                a[(i, n + k)] = *v;
                a[(n + k, i)] = *v;
            }
        }
        let lu = a.lu();
        let rhs = |c: usize| {
            let mut b = DVector::zeros(n + 3);
            for i in 0..n {
                b[i] = table[i][c];
            }
            b
        };
        let (mu, nu) = match (lu.solve(&rhs(2)), lu.solve(&rhs(3))) {
            (Some(m), Some(v)) => (m, v),
            _ => {
                return Err(Error::InvalidInput {
                    problems: vec![problem(
                        0,
                        "the calibration points lie on a line: they do not span an area".into(),
                    )],
                })
            }
        };
        Ok(CalibrationMap::Scattered {
            hull: convex_hull(&points),
            points,
            mu,
            nu,
        })
    }

    /// (mu, nu) at every spot centre, or every centre outside the calibrated
    /// area (the table `spot`, by index): the map is never extrapolated.
    pub fn map_all(&self, x: &[f64], y: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let mut out = (Vec::with_capacity(x.len()), Vec::with_capacity(x.len()));
        let mut problems = Vec::new();
        for (i, (x, y)) in x.iter().zip(y).enumerate() {
            match self.map(*x, *y) {
                Some((m, v)) => {
                    out.0.push(m);
                    out.1.push(v);
                }
                None => problems.push(InputProblem::at(
                    "spot",
                    i,
                    None,
                    format!("({x}, {y}) px is outside the calibrated area; metronet does not extrapolate"),
                )),
            }
        }
        crate::Error::check(problems)?;
        Ok(out)
    }

    /// (mu, nu) at the spot centre (x, y), or None outside the calibrated area.
    pub fn map(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        match self {
            CalibrationMap::Grid { xs, ys, mu, nu } => {
                let (nx, ny) = (xs.len(), ys.len());
                let (hx, hy) = (
                    (xs[nx - 1] - xs[0]) / (nx - 1) as f64,
                    (ys[ny - 1] - ys[0]) / (ny - 1) as f64,
                );
                let (u, v) = ((x - xs[0]) / hx, (y - ys[0]) / hy);
                if !(0.0..=(nx - 1) as f64).contains(&u) || !(0.0..=(ny - 1) as f64).contains(&v) {
                    return None;
                }
                let (i, j) = (
                    (u.floor() as usize).min(nx - 2),
                    (v.floor() as usize).min(ny - 2),
                );
                let (wx, wy) = (keys(u - i as f64), keys(v - j as f64));
                // Nodes outside the grid by Keys' rule, along each axis in turn.
                let at = |f: &Vec<f64>, ii: isize, jj: isize| -> f64 {
                    let col =
                        |a: isize| keys_node(&|b: isize| f[b as usize * nx + a as usize], jj, ny);
                    keys_node(&col, ii, nx)
                };
                let eval = |f: &Vec<f64>| {
                    let mut s = 0.0;
                    for (b, wyb) in wy.iter().enumerate() {
                        for (a, wxa) in wx.iter().enumerate() {
                            s += wxa
                                * wyb
                                * at(f, i as isize + a as isize - 1, j as isize + b as isize - 1);
                        }
                    }
                    s
                };
                Some((eval(mu), eval(nu)))
            }
            CalibrationMap::Scattered {
                points,
                hull,
                mu,
                nu,
            } => {
                if !inside(hull, [x, y]) {
                    return None;
                }
                let n = points.len();
                let eval = |w: &DVector<f64>| {
                    let mut s = w[n] + w[n + 1] * x + w[n + 2] * y;
                    for (k, p) in points.iter().enumerate() {
                        let d = [x - p[0], y - p[1]];
                        s += w[k] * tps(d[0] * d[0] + d[1] * d[1]);
                    }
                    s
                };
                Some((eval(mu), eval(nu)))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn smooth(x: f64, y: f64) -> (f64, f64) {
        // A camera-like map: nearly linear with a little distortion (radians).
        (
            1e-4 * (x - 320.0) + 2e-10 * (x - 320.0).powi(3),
            1e-4 * (y - 240.0) - 1e-10 * (y - 240.0).powi(3),
        )
    }

    fn grid(step: f64) -> CalibrationMap {
        let mut table = Vec::new();
        let (nx, ny) = ((640.0 / step) as usize + 1, (480.0 / step) as usize + 1);
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (i as f64 * step, j as f64 * step);
                let (m, n) = smooth(x, y);
                table.push([x, y, m, n]);
            }
        }
        CalibrationMap::new(&table).unwrap()
    }

    fn worst_error(map: &CalibrationMap) -> f64 {
        let mut worst = 0.0_f64;
        for k in 0..400 {
            let (x, y) = (
                0.3 + (k as f64 * 37.77) % 639.0,
                0.2 + (k as f64 * 23.31) % 479.0,
            );
            let (m, n) = map.map(x, y).unwrap();
            let (tm, tn) = smooth(x, y);
            worst = worst.max((m - tm).abs()).max((n - tn).abs());
        }
        worst
    }

    #[test]
    fn grid_map_is_exact_on_nodes_and_third_order_between() {
        let coarse = grid(40.0);
        assert!(matches!(coarse, CalibrationMap::Grid { .. }));
        let (m, n) = coarse.map(80.0, 120.0).unwrap();
        assert!(
            (m - smooth(80.0, 120.0).0).abs() < 1e-15 && (n - smooth(80.0, 120.0).1).abs() < 1e-15
        );
        // Keys' cubic convolution is third order, boundary cells included:
        // halving the step divides the error by about 8.
        let (e40, e20) = (worst_error(&coarse), worst_error(&grid(20.0)));
        assert!(e40 < 2e-5, "{e40}");
        assert!(e40 / e20 > 6.0, "order: {e40} / {e20}");
        assert!(coarse.map(-1.0, 10.0).is_none() && coarse.map(10.0, 481.0).is_none());
    }

    #[test]
    fn scattered_map_interpolates_inside_its_hull_only() {
        let mut table = Vec::new();
        let mut k = 0u64;
        for _ in 0..150 {
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = (k >> 11) as f64 / (1u64 << 53) as f64 * 640.0;
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let y = (k >> 11) as f64 / (1u64 << 53) as f64 * 480.0;
            let (m, n) = smooth(x, y);
            table.push([x, y, m, n]);
        }
        let map = CalibrationMap::new(&table).unwrap();
        assert!(matches!(map, CalibrationMap::Scattered { .. }));
        let (m, _) = map.map(table[3][0], table[3][1]).unwrap();
        assert!((m - table[3][2]).abs() < 1e-12);
        let (m, n) = map.map(320.0, 240.0).unwrap();
        assert!(
            (m - smooth(320.0, 240.0).0).abs() < 1e-7 && (n - smooth(320.0, 240.0).1).abs() < 1e-7
        );
        assert!(map.map(-50.0, 240.0).is_none());
    }

    #[test]
    fn bad_tables_are_refused() {
        let t = [
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0, 1.0],
            [1.0, 1.0, 2.0, 2.0],
        ];
        assert!(matches!(
            CalibrationMap::new(&t),
            Err(Error::InvalidInput { .. })
        ));
        let non_monotonic = [
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, -1.0, 0.0],
            [2.0, 0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0, 1.0],
            [1.0, 1.0, 0.5, 1.0],
            [2.0, 1.0, 1.0, 1.0],
        ];
        let Err(Error::InvalidInput { problems }) = CalibrationMap::new(&non_monotonic) else {
            panic!()
        };
        assert!(problems[0].reason.contains("not monotonic"));
    }
}
