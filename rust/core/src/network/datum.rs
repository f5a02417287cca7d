//! The datum: which coordinates the adjustment holds (track, control,
//! or a minimal set for the free datum), how the initial chain is carried
//! into the datum's frame, and the free datum's S-transformation from the
//! minimal datum to the inner constraints over the markers.

use super::initial;
use super::model::{vertical, Pose, MAX_STATION_PARAMS};
use super::settings::{Datum, Dimension};
use super::solver::{Solver, State, NONE};
use super::types::*;
use crate::conventions::rot_z;
use crate::{Error, Result};
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

/// `X' = r X + t`, points and station poses alike. A levelled station
/// keeps the vertical of its new place, turned about it by what `r` turns
/// its old frame: on a flat earth `r` is a turn about the vertical, on the
/// sphere a rotation about its centre, which carries each vertical onto the
/// new place's.
fn move_network(state: &mut State, r: &Matrix3<f64>, t: &Vector3<f64>, earth: &EarthModel) {
    for p in &mut state.points {
        *p = r * *p + t;
    }
    for pose in &mut state.poses {
        let before = vertical(&pose.t, earth).0;
        let rot = pose.rotation(earth);
        pose.t = r * pose.t + t;
        if pose.levelled {
            let m = vertical(&pose.t, earth).0.transpose() * r * before;
            pose.kappa += m[(1, 0)].atan2(m[(0, 0)]);
        } else {
            pose.r = r * rot;
        }
    }
}

/// The track frame: origin at `first`, +X towards `last` in plan. On the
/// sphere the network turns about its centre until `first`'s vertical is
/// the frame's z (a shift in plan would tilt every vertical by the distance
/// over the radius: 1.4e-3 rad, 200 m of height at the ends of a 300 km
/// track chained from a station 9 km along it).
fn to_track_frame(state: &mut State, first: usize, last: usize, earth: &EarthModel) {
    let origin = state.points[first];
    let up = earth.centre().map_or(Matrix3::identity(), |c| {
        Rotation3::rotation_between(&(origin - c), &Vector3::z())
            .map_or(Matrix3::identity(), |r| *r.matrix())
    });
    let d = up * (state.points[last] - origin);
    let r = rot_z(-d.y.atan2(d.x)) * up;
    move_network(state, &r, &(-r * origin), earth);
}

/// What the datum holds, with the state carried into its frame; the free
/// datum's S-transformation needs `free`.
pub(super) struct Held {
    pub fixed: Vec<[bool; 3]>,
    pub free: Option<FreeDatum>,
}

/// Carry the initial `state` into the datum's frame and choose the
/// coordinates it holds; every coordinate the `dimension` does not adjust
/// too, at 0 (`dimension.rs`: a plan network's heights, whose stations
/// stand over their points; a height network's x and y).
pub(super) fn hold(
    net: &Network,
    datum: &Datum,
    earth: &EarthModel,
    dimension: Dimension,
    state: &mut State,
) -> Result<Held> {
    let mut held = hold_datum(net, datum, earth, dimension, state)?;
    for axis in (0..3).filter(|k| !dimension.adjusts(*k)) {
        for (p, f) in state.points.iter_mut().zip(&mut held.fixed) {
            p[axis] = 0.0;
            f[axis] = true;
        }
        for pose in &mut state.poses {
            pose.t[axis] = 0.0;
        }
    }
    Ok(held)
}

fn hold_datum(
    net: &Network,
    datum: &Datum,
    earth: &EarthModel,
    dimension: Dimension,
    state: &mut State,
) -> Result<Held> {
    let plan = dimension == Dimension::Plan;
    let heights_only = dimension == Dimension::Height;
    // A height network is as levelled ones: its plan is not the datum's.
    let any_levelled = net.stations.iter().any(|s| s.levelled) || heights_only;
    let scale_free = net.stations.iter().all(|s| s.free_scale)
        && !net.scale_bars.iter().any(|b| b.use_ == BarUse::Constraint);
    let mut fixed = vec![[false; 3]; net.points.len()];
    match datum {
        Datum::Track { first, last } => {
            if !any_levelled {
                return Err(Error::DatumDefect {
                    free_motions: vec![
                        "the rotations about x and y: the track datum needs at least one levelled \
                         station to say which way is up"
                            .into(),
                    ],
                });
            }
            let markers = net.datum_points();
            let first = first.unwrap_or(markers[0]);
            let last = last.unwrap_or(markers[markers.len() - 1]);
            to_track_frame(state, first, last, earth);
            state.points[first] = Vector3::zeros();
            state.points[last].y = 0.0;
            fixed[first] = [true; 3];
            fixed[last][1] = true;
            Ok(Held { fixed, free: None })
        }
        Datum::Control => {
            let with = |axes: &[usize]| -> Vec<usize> {
                (0..net.points.len())
                    .filter(|p| axes.iter().all(|k| net.points[*p].controls(*k)))
                    .collect()
            };
            let (in_plan, height, full) = (with(&[0, 1]), with(&[2]), with(&[0, 1, 2]));
            let mut missing = Vec::new();
            if any_levelled {
                if in_plan.len() < 2 && !heights_only {
                    missing.push(format!(
                        "the position and azimuth of the network in plan: the control datum needs at least 2 \
                         control points known in plan (x and y), {} given",
                        in_plan.len()
                    ));
                }
                if height.is_empty() && !plan {
                    missing.push(
                        "the height of the network: the control datum needs a control point known in height (z)"
                            .to_string(),
                    );
                }
            } else if full.len() < 3 {
                missing.push(format!(
                    "the position and orientation of the network: the control datum needs at least 3 control \
                     points known in x, y and z (with no levelled station), {} given",
                    full.len()
                ));
            }
            let mut free = None;
            if !missing.is_empty() {
                // What the control leaves free, held by inner constraints
                // over the datum points where the control does not touch it.
                let open = Open {
                    plan: !any_levelled || (in_plan.len() < 2 && !heights_only),
                    height: !any_levelled || (height.is_empty() && !plan),
                };
                let untouched = |axes: &[usize]| {
                    !net.points
                        .iter()
                        .any(|p| axes.iter().any(|k| p.controls(*k)))
                };
                let flagged = net.flagged_datum_points();
                let usable = !flagged.is_empty()
                    && (!open.plan || untouched(&[0, 1]))
                    && (!open.height || untouched(&[2]))
                    && (!open.plan || open.height || !scale_free);
                if !usable {
                    return Err(Error::DatumDefect {
                        free_motions: missing,
                    });
                }
                free = Some((open, flagged));
            }
            let given = |p: usize, k: usize| {
                net.points[p].approx.expect("datum points have coordinates")[k]
            };
            let control =
                |p: usize, k: usize| net.points[p].control[k].expect("controlled").value_mm;
            match &free {
                None => move_to(
                    state,
                    control,
                    [&in_plan, &height, &full],
                    any_levelled,
                    earth,
                )?,
                Some((open, flagged)) => {
                    let source = |p: usize, k: usize| {
                        if (k == 2 && open.height) || (k < 2 && open.plan) {
                            given(p, k)
                        } else {
                            control(p, k)
                        }
                    };
                    let lists: [&[usize]; 3] = [
                        if open.plan { flagged } else { &in_plan },
                        if open.height { flagged } else { &height },
                        flagged,
                    ];
                    move_to(state, source, lists, any_levelled, earth)?;
                }
            }
            for (p, point) in net.points.iter().enumerate() {
                for (k, known) in point.control.iter().enumerate() {
                    if let Some(c) = known.filter(|c| c.sigma_mm == 0.0) {
                        fixed[p][k] = true;
                        state.points[p][k] = c.value_mm;
                    }
                }
            }
            let Some((open, flagged)) = free else {
                return Ok(Held { fixed, free: None });
            };
            let scale_free = scale_free && open.plan;
            let mut datum = flagged;
            datum.sort_by(|a, b| net.point_names[*a].cmp(&net.point_names[*b]));
            for (p, f) in minimal_fixing(&datum, &state.points, any_levelled, scale_free, open)
                .iter()
                .enumerate()
            {
                for k in 0..3 {
                    fixed[p][k] |= f[k];
                }
            }
            let free = FreeDatum::over(net, state, datum, any_levelled, scale_free, open);
            free.check(&state.points, "the datum points")?;
            Ok(Held {
                fixed,
                free: Some(free),
            })
        }
        Datum::Free => {
            // In the order of their ids, so that nothing depends on the order
            // of the points table.
            let flagged = net.flagged_datum_points();
            let mut datum = if flagged.is_empty() {
                net.datum_points()
            } else {
                flagged
            };
            datum.sort_by(|a, b| net.point_names[*a].cmp(&net.point_names[*b]));
            let given = |p: usize| net.points[p].approx.expect("datum points have coordinates");
            if net.points[datum[0]].datum {
                // Into the frame of the datum points' coordinates.
                move_to(
                    state,
                    |p, k| given(p)[k],
                    [&datum, &datum, &datum],
                    any_levelled,
                    earth,
                )?;
            } else if any_levelled {
                // The sphere's centre is tied to the frame's origin, so the
                // free datum starts from the track frame (origin at the datum
                // point with the first id, +X towards the one with the last)
                // and the inner constraints then move it by no more than the
                // adjustment's corrections.
                to_track_frame(state, datum[0], datum[datum.len() - 1], earth);
            }
            // A plan network holds every height, a height network its plan.
            let open = Open {
                plan: !heights_only,
                height: !plan,
            };
            let fixed = minimal_fixing(&datum, &state.points, any_levelled, scale_free, open);
            let free = FreeDatum::over(net, state, datum, any_levelled, scale_free, open);
            free.check(&state.points, "the markers")?;
            Ok(Held {
                fixed,
                free: Some(free),
            })
        }
    }
}

/// A minimal set of coordinates to hold for the free datum's `open`
/// motions: the first datum point (its height for a free height; x and y
/// for a free plan, z too without levelled stations), then components of
/// the farthest one (1 across the line when the stations are levelled, 2
/// otherwise), then one of a third point off their line (not levelled).
fn minimal_fixing(
    candidates: &[usize],
    points: &[Vector3<f64>],
    levelled: bool,
    scale_free: bool,
    open: Open,
) -> Vec<[bool; 3]> {
    let mut fixed = vec![[false; 3]; points.len()];
    let a = candidates[0];
    fixed[a] = [open.plan, open.plan, open.height];
    if !open.plan {
        return fixed;
    }
    let distance = |i: &usize| (points[*i] - points[a]).norm();
    let far = *candidates
        .iter()
        .max_by(|i, j| distance(i).total_cmp(&distance(j)))
        .expect("datum points");
    let u = (points[far] - points[a]).normalize();
    if levelled {
        // Rotation about the vertical: the horizontal component across the line.
        fixed[far][if u.x.abs() > u.y.abs() { 1 } else { 0 }] = true;
    } else {
        let dominant = u.iamax();
        for (axis, f) in fixed[far].iter_mut().enumerate() {
            *f = axis != dominant;
        }
        // Rotation about the line a-far: the point that it moves most, along
        // the axis it moves it most.
        let (c, d) = candidates
            .iter()
            .map(|c| (*c, u.cross(&(points[*c] - points[a]))))
            .max_by(|x, y| x.1.norm().total_cmp(&y.1.norm()))
            .expect("datum points");
        fixed[c][d.iamax()] = true;
    }
    if scale_free {
        fixed[far] = [true; 3];
    }
    fixed
}

/// Carry the initial chain into the frame of the control points (their
/// coordinates `known`, point and axis): with levelled stations a turn about
/// the vertical (about the earth's centre on the sphere) from the points
/// known in plan, then a shift in z from those known in height; a rigid fit
/// over the points known in all three otherwise.
/// `control`: the points known in plan, in height, in all three.
fn move_to(
    state: &mut State,
    known: impl Fn(usize, usize) -> f64,
    control: [&[usize]; 3],
    levelled: bool,
    earth: &EarthModel,
) -> Result<()> {
    let (r, t) = if levelled {
        let [plan, height, _] = control;
        let local: Vec<_> = plan.iter().map(|p| state.points[*p]).collect();
        let global: Vec<_> = plan
            .iter()
            .zip(&local)
            .map(|(p, l)| initial::at_height(known(*p, 0), known(*p, 1), l, earth))
            .collect();
        // (No plan: a height network's.)
        let (r, mut t) = if plan.is_empty() {
            (Matrix3::identity(), Vector3::zeros())
        } else {
            initial::levelled_motion(&local, &global, earth)
        };
        // Then the mean of known minus chained heights (none in a plan
        // network), in z.
        t.z += height
            .iter()
            .map(|p| known(*p, 2) - (r * state.points[*p] + t).z)
            .sum::<f64>()
            / height.len().max(1) as f64;
        (r, t)
    } else {
        let full = control[2];
        let local: Vec<_> = full.iter().map(|p| state.points[*p]).collect();
        let global: Vec<_> = full
            .iter()
            .map(|p| Vector3::new(known(*p, 0), known(*p, 1), known(*p, 2)))
            .collect();
        initial::rigid_fit(&local, &global)?
    };
    move_network(state, &r, &t, earth);
    Ok(())
}

/// The displacements of the motions of a whole network at a point `d`
/// from their centre: translations, rotations (about z only when
/// `levelled`) and, with `scale`, a change of scale; one vector each.
pub(super) fn motion_basis(d: &Vector3<f64>, levelled: bool, scale: bool) -> Vec<Vector3<f64>> {
    let mut cols: Vec<Vector3<f64>> = vec![Vector3::x(), Vector3::y(), Vector3::z()];
    if levelled {
        cols.push(Vector3::z().cross(d));
    } else {
        cols.extend([
            Vector3::x().cross(d),
            Vector3::y().cross(d),
            Vector3::z().cross(d),
        ]);
    }
    if scale {
        cols.push(*d);
    }
    cols
}

/// What the free datum's S-transformation needs: the datum points, their
/// approximate coordinates, and which motions are free.
#[derive(Clone)]
pub(super) struct FreeDatum {
    pub datum: Vec<usize>,
    pub approx: Vec<Vector3<f64>>,
    pub levelled: bool,
    pub scale_free: bool,
    pub open: Open,
}

/// Which motions a free datum holds by its inner constraints (the rest the
/// control holds): the plan (shifts in x and y and the rotations; every
/// rotation without levelled stations) and the height (the shift in z).
#[derive(Clone, Copy, Debug)]
pub(super) struct Open {
    pub plan: bool,
    pub height: bool,
}

/// The motion carrying a solution to the inner constraints: least squares
/// of G xi = approx - x over the datum points, about their centroid.
pub(super) struct Motion {
    centre: Vector3<f64>,
    t: Vector3<f64>,
    w: Vector3<f64>,
    r: Matrix3<f64>,
    scale: f64,
    /// (G^T G)^-1 over the datum points at the solution the motion starts from.
    a: DMatrix<f64>,
}

impl FreeDatum {
    /// Over `datum`, kept near the state's coordinates, or near their
    /// given ones for points flagged `datum`.
    fn over(
        net: &Network,
        state: &State,
        datum: Vec<usize>,
        levelled: bool,
        scale_free: bool,
        open: Open,
    ) -> FreeDatum {
        let mut approx = state.points.clone();
        for p in datum.iter().filter(|p| net.points[**p].datum) {
            approx[*p] = net.points[*p]
                .approx
                .expect("datum points have coordinates");
        }
        FreeDatum {
            datum,
            approx,
            levelled,
            scale_free,
            open,
        }
    }

    /// The free motions at `x`, about `centre`; one column each.
    fn columns(&self, centre: &Vector3<f64>, x: &Vector3<f64>) -> DMatrix<f64> {
        let d = x - centre;
        let cols: Vec<Vector3<f64>> = if self.open.plan && self.open.height {
            motion_basis(&d, self.levelled, self.scale_free)
        } else if self.open.height {
            vec![Vector3::z()]
        } else {
            // The plan of levelled stations: shifts in x, y, the turn about z.
            let mut c = vec![Vector3::x(), Vector3::y(), Vector3::z().cross(&d)];
            if self.scale_free {
                c.push(d);
            }
            c
        };
        DMatrix::from_fn(3, cols.len(), |r, c| cols[c][r])
    }

    /// The free shifts, in the columns' order: x, y (a free plan), z (a
    /// free height).
    fn shifts(&self) -> Vec<usize> {
        let mut out = Vec::new();
        if self.open.plan {
            out.extend([0, 1]);
        }
        if self.open.height {
            out.push(2);
        }
        out
    }

    /// Err naming the free motions the datum points cannot hold.
    fn check(&self, points: &[Vector3<f64>], which: &str) -> Result<()> {
        if self.try_motion(points).is_some() {
            return Ok(());
        }
        let motions = match (self.open.plan, self.open.height, self.levelled) {
            (true, true, true) => "position and azimuth",
            (true, true, false) => "position and rotations",
            (true, false, _) => "position and azimuth in plan",
            _ => "height",
        };
        Err(Error::DatumDefect {
            free_motions: vec![format!(
                "the free datum's inner constraints: its {} datum points ({which}) cannot hold the network's \
                 {motions}; add datum points off their line or use the track or control datum",
                self.datum.len()
            )],
        })
    }

    /// How the free motions change these unknowns, one row per unknown
    /// (in the order of `Unknowns::idx`), one column per motion. A
    /// station's position moves as a point; its rotation vector turns with
    /// the network (`R <- exp([w]x) R`), its `kappa` with the rotation
    /// about the vertical, its scale `s` by `s` times the change of scale.
    fn motions(&self, centre: &Vector3<f64>, u: &Unknowns) -> DMatrix<f64> {
        let pose = match &u.subject {
            Subject::Point(x) => return self.columns(centre, x),
            Subject::Station(pose) => pose,
        };
        let dims = self.columns(centre, &pose.t).ncols();
        let mut g = DMatrix::<f64>::zeros(u.len, dims);
        g.view_mut((0, 0), (3, dims))
            .copy_from(&self.columns(centre, &pose.t));
        // The rotation about axis k is column t + k after the t shifts
        // (only z, column t, when levelled; none when the plan is held).
        let t = self.shifts().len();
        let rotation_column = |k: usize| {
            if !self.open.plan {
                None
            } else if self.levelled {
                (k == 2).then_some(t)
            } else {
                Some(t + k)
            }
        };
        let mut row = 3;
        for k in if pose.levelled { 2..3 } else { 0..3 } {
            if let Some(c) = rotation_column(k) {
                g[(row, c)] = 1.0;
            }
            row += 1;
        }
        if pose.free_scale && self.scale_free {
            g[(row, dims - 1)] = pose.s;
        }
        g
    }

    /// The motion, at a solution whose datum points span the free motions
    /// (checked when the datum is chosen, `hold`).
    pub fn motion(&self, points: &[Vector3<f64>]) -> Motion {
        self.try_motion(points)
            .expect("the datum points span the motions (checked by `hold`)")
    }

    /// The motion, or None when the datum points do not span the motions.
    fn try_motion(&self, points: &[Vector3<f64>]) -> Option<Motion> {
        let centre =
            self.datum.iter().map(|p| points[*p]).sum::<Vector3<f64>>() / self.datum.len() as f64;
        let dims = self.columns(&centre, &centre).ncols();
        let mut gtg = DMatrix::<f64>::zeros(dims, dims);
        let mut gtr = DMatrix::<f64>::zeros(dims, 1);
        for p in &self.datum {
            let g = self.columns(&centre, &points[*p]);
            gtg += g.transpose() * &g;
            gtr += g.transpose()
                * DMatrix::from_column_slice(3, 1, (self.approx[*p] - points[*p]).as_slice());
        }
        // Scaled to a unit diagonal (rotations and translations differ by the
        // network's size squared), nearly singular is singular.
        let d = DMatrix::from_diagonal(
            &gtg.diagonal()
                .map(|v| 1.0 / v.max(f64::MIN_POSITIVE).sqrt()),
        );
        if (&d * &gtg * &d).symmetric_eigenvalues().min() < 1e-10 {
            return None;
        }
        let a = gtg.try_inverse()?;
        let xi = &a * gtr;
        let shifts = self.shifts();
        let mut t = Vector3::zeros();
        for (c, axis) in shifts.iter().enumerate() {
            t[*axis] = xi[c];
        }
        let r = shifts.len();
        let w = if !self.open.plan {
            Vector3::zeros()
        } else if self.levelled {
            Vector3::new(0.0, 0.0, xi[r])
        } else {
            Vector3::new(xi[r], xi[r + 1], xi[r + 2])
        };
        Some(Motion {
            centre,
            t,
            w,
            r: crate::conventions::rotation_from_vector(&w),
            scale: if self.scale_free {
                1.0 + xi[dims - 1]
            } else {
                1.0
            },
            a,
        })
    }
}

impl Motion {
    /// Applied exactly: translation, rotation (vector w), scale.
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.centre + self.scale * self.r * (x - self.centre) + self.t
    }

    /// Move points and station poses.
    pub fn move_state(&self, state: &mut State, earth: &EarthModel) {
        for p in state.points.iter_mut() {
            *p = self.apply(p);
        }
        for pose in state.poses.iter_mut() {
            let rot = pose.rotation(earth);
            pose.t = self.apply(&pose.t);
            pose.s *= self.scale;
            if pose.levelled {
                pose.kappa += self.w.z;
            } else {
                pose.r = self.r * rot;
            }
        }
    }

    /// How the motion changes these unknowns to first order (the block
    /// diagonal matrix `M` of `d' = M d`): positions `s R`, rotation vectors
    /// `R` (in the global frame), `kappa` 1, a station's scale `s`.
    fn jacobian(&self, u: &Unknowns) -> DMatrix<f64> {
        let mut m = DMatrix::<f64>::identity(u.len, u.len);
        m.view_mut((0, 0), (3, 3)).copy_from(&(self.scale * self.r));
        if let Subject::Station(pose) = &u.subject {
            if !pose.levelled {
                m.view_mut((3, 3), (3, 3)).copy_from(&self.r);
            }
            if pose.free_scale {
                let last = u.len - 1;
                m[(last, last)] = self.scale;
            }
        }
        m
    }

    /// A cross-covariance block of `a` and `b` carried into the moved frame:
    /// `M_a q M_b^T`.
    pub fn carry(&self, q: &DMatrix<f64>, a: &Unknowns, b: &Unknowns) -> DMatrix<f64> {
        self.jacobian(a) * q * self.jacobian(b).transpose()
    }
}

/// What a set of unknowns belongs to: a point (where it is) or a station
/// (its pose).
pub(super) enum Subject {
    Point(Vector3<f64>),
    Station(Pose),
}

/// Unknowns of the solution whose covariance block the results carry:
/// their indices (NONE where the minimal datum holds one) and what they
/// belong to, at the solution in the minimal datum. A point's three
/// coordinates; a station's parameters in the order of `model.rs`.
pub(super) struct Unknowns {
    slots: [usize; MAX_STATION_PARAMS],
    len: usize,
    pub subject: Subject,
}

impl Unknowns {
    /// Unknowns `idx` (at most a station's) of `subject`; no allocation, as
    /// there is one per point.
    pub fn new(idx: &[usize], subject: Subject) -> Unknowns {
        let mut slots = [NONE; MAX_STATION_PARAMS];
        slots[..idx.len()].copy_from_slice(idx);
        Unknowns {
            slots,
            len: idx.len(),
            subject,
        }
    }

    pub fn idx(&self) -> &[usize] {
        &self.slots[..self.len]
    }
}

/// The S-transformation from the minimal datum to the inner constraints
/// over the datum points (minimum trace), `S = I - G (G^T W G)^-1 G^T W`
/// with G the null-space motions and W the selection of the datum points'
/// coordinates, applied to 3x3 blocks of the minimal datum's cofactor:
/// `S Q S^T = Q - G A Y^T - Y A^T G^T + G A (G^T W Y) A^T G^T` with
/// `Y = Q W G`, `A = (G^T W G)^-1`. Everything is in the minimal datum's
/// frame (G at the solution before the motion); [`Motion::carry`] then
/// takes each block into the moved frame.
pub(super) struct Projection<'a> {
    free: &'a FreeDatum,
    centre: Vector3<f64>,
    a: &'a DMatrix<f64>,
    /// Y = Q W G, one column (over the unknowns) per motion.
    y: Vec<Vec<f64>>,
    middle: DMatrix<f64>,
}

impl<'a> Projection<'a> {
    /// `solver.normal` holds the undamped factor at `points`, the solution
    /// in the minimal datum.
    pub fn new(
        solver: &mut Solver<'_>,
        free: &'a FreeDatum,
        motion: &'a Motion,
        points: &[Vector3<f64>],
    ) -> Projection<'a> {
        let (a, dims) = (&motion.a, motion.a.nrows());
        let n = solver.layout.n;
        let mut wg = vec![vec![0.0; n]; dims];
        for p in &free.datum {
            let g = free.columns(&motion.centre, &points[*p]);
            for (axis, &i) in solver.layout.point[*p].iter().enumerate() {
                if i != NONE {
                    for (m, col) in wg.iter_mut().enumerate() {
                        col[i] = g[(axis, m)];
                    }
                }
            }
        }
        let y: Vec<Vec<f64>> = wg
            .iter()
            .map(|col| {
                let mut v = col.clone();
                solver.normal.solve(&mut v);
                v
            })
            .collect();
        let gwy = DMatrix::from_fn(dims, dims, |m1, m2| {
            wg[m1].iter().zip(&y[m2]).map(|(a, b)| a * b).sum()
        });
        let middle = a * gwy * a.transpose();
        Projection {
            free,
            centre: motion.centre,
            a,
            y,
            middle,
        }
    }

    fn y_of(&self, idx: &[usize]) -> DMatrix<f64> {
        DMatrix::from_fn(idx.len(), self.y.len(), |row, m| {
            if idx[row] == NONE {
                0.0
            } else {
                self.y[m][idx[row]]
            }
        })
    }

    /// The block `(S Q S^T)_ab` from `q = Q_ab` (minimal datum's frame).
    pub fn block(&self, q: &DMatrix<f64>, a: &Unknowns, b: &Unknowns) -> DMatrix<f64> {
        let (ga, gb) = (
            self.free.motions(&self.centre, a),
            self.free.motions(&self.centre, b),
        );
        let (ya, yb) = (self.y_of(a.idx()), self.y_of(b.idx()));
        q - &ga * self.a * yb.transpose() - &ya * self.a.transpose() * gb.transpose()
            + &ga * &self.middle * gb.transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::simulate::{RocketSled, Simulation};

    /// A noise-free 1.2 km sled on the sphere and its chain: the chain is
    /// the truth moved (its reference, TS2, at the origin; no refraction,
    /// which the chain does not undo).
    fn chained() -> (Simulation, State, EarthModel) {
        let sim = RocketSled {
            markers: 400,
            noise: 0.0,
            refraction_k: 0.0,
            ..Default::default()
        }
        .simulate();
        let earth = EarthModel::Sphere {
            radius_mm: 6.371e9,
            refraction_k: 0.0,
        };
        let start = initial::chain(&sim.network, &earth).unwrap();
        let state = State {
            points: start.points,
            poses: start.poses,
        };
        (sim, state, earth)
    }

    fn worst(state: &State, truth: &[Vector3<f64>]) -> f64 {
        (state.points.iter().zip(truth))
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_rotation_about_the_centre_leaves_every_reading_as_it_was() {
        // The motions the sphere allows: each station's view of each point
        // it reads the same after the move, to rounding.
        let (sim, mut state, earth) = chained();
        let before = state.clone();
        let c = earth.centre().unwrap();
        let r = *Rotation3::from_scaled_axis(Vector3::new(0.01, -0.03, 0.4)).matrix();
        move_network(&mut state, &r, &(c - r * c), &earth);
        let mut largest = 0.0_f64;
        for o in &sim.network.observations {
            let seen = |s: &State| s.poses[o.station].local(&earth, &s.points[o.point]).0;
            largest = largest.max((seen(&state) - seen(&before)).norm());
        }
        assert!(largest < 1e-6, "a reading moved by {largest} mm");
        assert!(worst(&state, &before.points) > 1e8);
    }

    #[test]
    fn the_chain_is_carried_onto_the_control_about_the_centre() {
        // Control: the first and last markers in plan, the first in height.
        // A shift in plan (the chain's reference 1 km along the track) would
        // tilt the chain by 1 km / R: 0.2 m at the far end.
        let (sim, mut state, earth) = chained();
        let truth = &sim.truth_points;
        let (first, last) = (0, 399);
        move_to(
            &mut state,
            |p, k| truth[p][k],
            [&[first, last], &[first], &[]],
            true,
            &earth,
        )
        .unwrap();
        assert!(worst(&state, truth) < 1e-2, "{} mm", worst(&state, truth));
    }

    #[test]
    fn the_track_frame_on_the_sphere_is_the_truths() {
        // The simulation's truth is in the track frame (M0001 at the origin,
        // +X towards the last marker, +Z its vertical).
        let (sim, mut state, earth) = chained();
        to_track_frame(&mut state, 0, 399, &earth);
        let truth = &sim.truth_points;
        assert!(worst(&state, truth) < 1e-2, "{} mm", worst(&state, truth));
        for (pose, t) in state.poses.iter().zip(&sim.truth_stations) {
            assert!((pose.rotation(&earth) - t.rotation).abs().max() < 1e-9);
        }
    }
}
