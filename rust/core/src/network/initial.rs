//! Initial values from the observations alone ([LiQuLi2020] section on the
//! solver: station poses from multi-point transformations).
//!
//! Every reading with all three components is a point in its instrument's
//! frame. A reference station is placed at the origin (a levelled one when
//! there is one, so that +Z is up); then, repeatedly, the unplaced station
//! sharing the most points with those already placed is fitted to them: rigid
//! (or similarity, with a free scale) by the transformation estimators, a
//! levelled station in closed form (rotation about the vertical and a
//! translation), and its other points are placed. A levelled station set up
//! over a placed point stands on it, and one placed point turns it.

use super::model::{raised, vertical, Pose};
use super::types::{EarthModel, Network, Reading};
use crate::conventions::rot_z;
use crate::transform::{self, Method, Model, Options};
use crate::{Error, Result};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The instrument-frame point of a full reading.
pub(crate) fn local_point(reading: &Reading) -> Option<Vector3<f64>> {
    match reading {
        Reading::Spherical {
            hz_rad: Some(hz),
            v_rad: Some(v),
            sd_mm: Some(sd),
            ..
        } => Some(crate::conventions::spherical_to_cartesian(*hz, *v, *sd)),
        // The slope distance from the horizontal one.
        Reading::Spherical {
            hz_rad: Some(hz),
            v_rad: Some(v),
            hd_mm: Some(hd),
            ..
        } => Some(crate::conventions::spherical_to_cartesian(
            *hz,
            *v,
            hd / v.sin(),
        )),
        // Direction and horizontal distance alone (a plan network's):
        // level with the instrument.
        Reading::Spherical {
            hz_rad: Some(hz),
            v_rad: None,
            hd_mm: Some(hd),
            ..
        } => Some(crate::conventions::spherical_to_cartesian(
            *hz,
            std::f64::consts::FRAC_PI_2,
            *hd,
        )),
        Reading::Cartesian { xyz_mm, .. } => Some(*xyz_mm),
        _ => None,
    }
}

/// The points `placed` so far, and those placed by nothing else but tied
/// by a coordinate difference (turned by `turn` into the chain's frame
/// where approximate coordinates give it) or a height difference to one
/// placed: there. A difference is linear in the points, so a frame off by
/// a turn costs an iteration, not convergence. Err naming the points still
/// unplaced.
fn by_differences(
    net: &Network,
    mut placed: Vec<Option<Vector3<f64>>>,
    turn: &Matrix3<f64>,
) -> Result<Vec<Vector3<f64>>> {
    let steps = (net.coordinate_differences.iter())
        .map(|d| (d.from, d.to, turn * d.d_mm))
        .chain((net.height_differences.iter()).map(|d| (d.from, d.to, Vector3::z() * d.dh_mm)))
        .collect::<Vec<_>>();
    let mut changed = true;
    while changed {
        changed = false;
        for (from, to, step) in &steps {
            match (placed[*from], placed[*to]) {
                (Some(a), None) => placed[*to] = Some(a + step),
                (None, Some(b)) => placed[*from] = Some(b - step),
                _ => continue,
            }
            changed = true;
        }
    }
    let mut missing = Vec::new();
    let out: Vec<Vector3<f64>> = (0..placed.len())
        .map(|i| {
            placed[i].unwrap_or_else(|| {
                missing.push(net.point_names[i].clone());
                Vector3::zeros()
            })
        })
        .collect();
    if !missing.is_empty() {
        return Err(Error::DatumDefect {
            free_motions: vec![format!(
                "the position of {}: no station has a full reading (hz, v and sd) of {}, no coordinate \
                 or height difference ties {} to a placed point, and no approximate coordinates are given",
                missing.join(", "),
                if missing.len() > 1 { "them" } else { "it" },
                if missing.len() > 1 { "them" } else { "it" }
            )],
        });
    }
    Ok(out)
}

/// A network without stations (a height network): its points where their
/// approximate coordinates or their control put them (a coordinate not
/// known: 0), and where the differences carry them from there.
fn stationless(net: &Network) -> Result<Initial> {
    let placed = net
        .points
        .iter()
        .map(|p| {
            p.approx.or_else(|| {
                p.controls(2)
                    .then(|| Vector3::from_fn(|k, _| p.control[k].map_or(0.0, |c| c.value_mm)))
            })
        })
        .collect();
    Ok(Initial {
        poses: Vec::new(),
        points: by_differences(net, placed, &Matrix3::identity())?,
    })
}

/// Rotation about the vertical and translation, `X = Rz(kappa) x + t`, by
/// least squares (horizontal Procrustes, mean height difference).
pub(crate) fn levelled_fit(local: &[Vector3<f64>], global: &[Vector3<f64>]) -> (f64, Vector3<f64>) {
    let n = local.len() as f64;
    let ml = local.iter().sum::<Vector3<f64>>() / n;
    let mg = global.iter().sum::<Vector3<f64>>() / n;
    let kappa = turn(local.iter().map(|l| l - ml), global.iter().map(|g| g - mg));
    (kappa, mg - rot_z(kappa) * ml)
}

/// The motion `X = R x + t` of a network of levelled stations that best
/// puts the points `local` on `global` in plan: on a flat earth a turn
/// about the vertical and a shift ([`levelled_fit`]); on the sphere a
/// rotation about its centre (the one motion that keeps every vertical a
/// vertical): the centroids' directions from the centre first, then a turn
/// about the vertical there. Heights stay as they are, near enough.
pub(crate) fn levelled_motion(
    local: &[Vector3<f64>],
    global: &[Vector3<f64>],
    earth: &EarthModel,
) -> (Matrix3<f64>, Vector3<f64>) {
    let Some(c) = earth.centre() else {
        let (kappa, t) = levelled_fit(local, global);
        return (rot_z(kappa), t);
    };
    let n = local.len() as f64;
    let ml = local.iter().sum::<Vector3<f64>>() / n;
    let mg = global.iter().sum::<Vector3<f64>>() / n;
    let towards = Rotation3::rotation_between(&(ml - c), &(mg - c))
        .map_or(Matrix3::identity(), |r| *r.matrix());
    let v = vertical(&mg, earth).0;
    let kappa = turn(
        local.iter().map(|l| v.transpose() * towards * (l - ml)),
        global.iter().map(|g| v.transpose() * (g - mg)),
    );
    let r = v * rot_z(kappa) * v.transpose() * towards;
    (r, c - r * c)
}

/// The point at plan position `(x, y)` at the height of `at`: above the
/// flat earth, or above the sphere.
pub(crate) fn at_height(x: f64, y: f64, at: &Vector3<f64>, earth: &EarthModel) -> Vector3<f64> {
    let z = earth.centre().map_or(at.z, |c| {
        let across = (x - c.x).powi(2) + (y - c.y).powi(2);
        c.z + ((at - c).norm_squared() - across).max(0.0).sqrt()
    });
    Vector3::new(x, y, z)
}

/// The rotation about z that best turns the vectors `a` onto `b` in plan.
fn turn(a: impl Iterator<Item = Vector3<f64>>, b: impl Iterator<Item = Vector3<f64>>) -> f64 {
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (a, b) in a.zip(b) {
        sxx += a.x * b.x + a.y * b.y;
        sxy += a.x * b.y - a.y * b.x;
    }
    sxy.atan2(sxx)
}

/// Whether points determine a station: for a free set-up, three or more off
/// a line (lateral spread at least 1e-3 of the length: a station seeing only
/// the markers of a straight track is not fixed about it); for a levelled
/// one, two or more apart in plan.
fn well_spread(points: &[Vector3<f64>], levelled: bool) -> bool {
    if points.len() < if levelled { 2 } else { 3 } {
        return false;
    }
    let ev = crate::transform::geometry::extents(points);
    if levelled {
        ev[0] > 1.0
    } else {
        ev[1] > 1e-3 * ev[0]
    }
}

/// The rotation and translation of `X = R x + t` from matched points, by
/// least squares.
pub(crate) fn rigid_fit(
    local: &[Vector3<f64>],
    global: &[Vector3<f64>],
) -> Result<(Matrix3<f64>, Vector3<f64>)> {
    let f = transform::fit(
        local,
        global,
        None,
        None,
        Model::Rigid,
        Method::Ls,
        &Options::default(),
    )?;
    Ok((
        f.transform.rotation().expect("rigid"),
        f.transform.translation(),
    ))
}

pub(crate) struct Initial {
    pub poses: Vec<Pose>,
    pub points: Vec<Vector3<f64>>,
}

/// The offsets of a station's later direction sets (`pose.sets`, NaN where
/// not yet known) from the placed points their hz readings (`later`: the
/// observations of those sets) see, as the mean turn of the circle; then
/// the points those sets' full readings are first to see, placed. Returns
/// the points placed.
fn set_offsets(
    net: &Network,
    earth: &EarthModel,
    later: &[usize],
    pose: &mut Pose,
    points: &mut [Option<Vector3<f64>>],
) -> Vec<usize> {
    let target =
        |o: &super::types::Observation, x: &Vector3<f64>| raised(earth, x, o.target_height_mm).0;
    for k in 1..=pose.sets.len() {
        if !pose.sets[k - 1].is_nan() {
            continue;
        }
        let (mut c, mut s) = (0.0, 0.0);
        for o in later.iter().map(|i| &net.observations[*i]) {
            let (
                Reading::Spherical {
                    hz_rad: Some(hz), ..
                },
                Some(x),
            ) = (&o.reading, points[o.point])
            else {
                continue;
            };
            if o.set != k {
                continue;
            }
            let (local, _, _) = pose.local(earth, &target(o, &x));
            let turn = local.y.atan2(local.x) - hz;
            (c, s) = (c + turn.cos(), s + turn.sin());
        }
        if c != 0.0 || s != 0.0 {
            pose.sets[k - 1] = s.atan2(c);
        }
    }
    let r = pose.rotation(earth);
    let mut new = Vec::new();
    for o in later.iter().map(|i| &net.observations[*i]) {
        let delta = pose.offset(o.set);
        if points[o.point].is_some() || delta.is_nan() {
            continue;
        }
        if let Some(x) = local_point(&o.reading) {
            let down = if pose.levelled {
                o.target_height_mm
            } else {
                0.0
            };
            let x = rot_z(delta) * x - Vector3::z() * down;
            points[o.point] = Some(pose.s * r * x + pose.t);
            new.push(o.point);
        }
    }
    new
}

/// Chain the stations; `readings[s]` lists (point, local point) of station s.
pub(crate) fn chain(net: &Network, earth: &EarthModel) -> Result<Initial> {
    let ns = net.stations.len();
    if ns == 0 {
        return stationless(net);
    }
    let mut readings: Vec<Vec<(usize, Vector3<f64>)>> = vec![Vec::new(); ns];
    let mut directions: Vec<Vec<(usize, Vector3<f64>)>> = vec![Vec::new(); ns];
    // (An azimuth places nothing: it is of grid north, which the chain's
    // frame is not until the datum turns it.)
    // Readings of a station's later direction sets: placed once the set's
    // offset is known, from points already placed.
    let mut later: Vec<Vec<usize>> = vec![Vec::new(); ns];
    for (i, o) in net.observations.iter().enumerate() {
        if o.set > 0 {
            later[o.station].push(i);
            continue;
        }
        if let Some(x) = local_point(&o.reading) {
            // A levelled instrument's z is the vertical: the point is the
            // target's height below it (others: near enough to start from).
            let down = if net.stations[o.station].levelled {
                o.target_height_mm
            } else {
                0.0
            };
            readings[o.station].push((o.point, x - Vector3::z() * down));
        } else if let Reading::Spherical {
            hz_rad: Some(hz), ..
        } = o.reading
        {
            // A direction alone places nothing, but turns a station on its mark.
            let unit =
                crate::conventions::spherical_to_cartesian(hz, std::f64::consts::FRAC_PI_2, 1.0);
            directions[o.station].push((o.point, unit));
        }
    }
    // The stations set up over each point.
    let mut over_by: Vec<Vec<usize>> = vec![Vec::new(); net.points.len()];
    for (s, st) in net.stations.iter().enumerate() {
        if let Some(over) = st.over {
            over_by[over.point].push(s);
        }
    }
    let mut points: Vec<Option<Vector3<f64>>> = vec![None; net.points.len()];
    let mut poses: Vec<Option<Pose>> = vec![None; ns];
    let reference = (0..ns)
        .filter(|s| !readings[*s].is_empty())
        .max_by_key(|s| {
            // Ties go to the first station by id, whatever the table order.
            let name = std::cmp::Reverse(&net.station_names[*s]);
            (net.stations[*s].levelled, readings[*s].len(), name)
        });
    // Place a station and the points it is first to see; returns those points.
    let place = |s: usize,
                 mut pose: Pose,
                 points: &mut Vec<Option<Vector3<f64>>>,
                 poses: &mut Vec<Option<Pose>>| {
        let r = pose.rotation(earth);
        let mut new = Vec::new();
        for (p, x) in &readings[s] {
            if points[*p].is_none() {
                points[*p] = Some(pose.s * r * x + pose.t);
                new.push(*p);
            }
        }
        // The mark it stands over, the instrument height below it.
        if let Some(over) = net.stations[s].over {
            if points[over.point].is_none() {
                let up = vertical(&pose.t, earth).0 * Vector3::z();
                points[over.point] = Some(pose.t - up * over.height_mm);
                new.push(over.point);
            }
        }
        pose.sets = vec![f64::NAN; net.stations[s].offsets()];
        new.extend(set_offsets(net, earth, &later[s], &mut pose, points));
        poses[s] = Some(pose);
        new
    };
    let first = match reference {
        Some(reference) => {
            let st = &net.stations[reference];
            place(
                reference,
                Pose {
                    t: Vector3::zeros(),
                    r: Matrix3::identity(),
                    kappa: 0.0,
                    s: 1.0,
                    levelled: st.levelled,
                    free_scale: st.free_scale,
                    sets: Vec::new(),
                },
                &mut points,
                &mut poses,
            )
        }
        // No station reads a point in full (a trilateration): the chain
        // starts from the approximate coordinates, in the global frame.
        None => {
            let given: Vec<usize> = (0..points.len())
                .filter(|p| net.points[*p].approx.is_some())
                .collect();
            if given.is_empty() {
                return Err(Error::DatumDefect {
                    free_motions: vec![
                        "everything: no station has a reading with hz, v and sd (or x, y, z), and no \
                         point has approximate coordinates"
                            .into(),
                    ],
                });
            }
            for p in &given {
                points[*p] = net.points[*p].approx;
            }
            given
        }
    };
    // Stations seeing each point, and every station's count of placed points.
    let mut seen_by: Vec<Vec<usize>> = vec![Vec::new(); net.points.len()];
    for (s, list) in readings.iter().zip(&directions).enumerate() {
        for (p, _) in list.0.iter().chain(list.1) {
            seen_by[*p].push(s);
        }
    }
    // Every station's count of placed points it sees, and the stations
    // that see some or stand over a placed mark (the frontier), in a heap
    // by that count, then by name: a track's trackers all see points its
    // total stations placed, so sorting the frontier at every step would
    // be quadratic in the stations. An entry whose count has grown since
    // is stale, and skipped.
    let mut by_name: Vec<usize> = (0..ns).collect();
    by_name.sort_by_key(|s| &net.station_names[*s]);
    let mut name_rank = vec![0; ns];
    for (k, s) in by_name.into_iter().enumerate() {
        name_rank[s] = k;
    }
    let mut placed_count = vec![0usize; ns];
    let mut frontier: BinaryHeap<(usize, Reverse<usize>, usize)> = BinaryHeap::new();
    let count_new = |new: &[usize], placed_count: &mut Vec<usize>, frontier: &mut BinaryHeap<_>| {
        let mut touched = Vec::new();
        for p in new {
            for s in &seen_by[*p] {
                placed_count[*s] += 1;
                touched.push(*s);
            }
            touched.extend(&over_by[*p]);
        }
        touched.sort_unstable();
        touched.dedup();
        frontier.extend(
            touched
                .into_iter()
                .map(|s| (placed_count[s], Reverse(name_rank[s]), s)),
        );
    };
    // A levelled station over a placed mark: it stands there, and one
    // placed point it reads turns it.
    let on_mark = |s: usize, points: &[Option<Vector3<f64>>]| -> Option<Vector3<f64>> {
        let over = net.stations[s].over.filter(|_| net.stations[s].levelled)?;
        Some(raised(earth, &points[over.point]?, over.height_mm).0)
    };
    // Whether a station's placed points fix it: enough of them, and spread
    // off a line (a station that sees only markers on the track would take
    // a wrong rotation about it).
    let fixes = |s: usize, points: &[Option<Vector3<f64>>]| {
        let common: Vec<Vector3<f64>> =
            readings[s].iter().filter_map(|(p, _)| points[*p]).collect();
        let sighted = directions[s].iter().any(|(p, _)| points[*p].is_some());
        // (one that no reading orients stands there in any azimuth)
        well_spread(&common, net.stations[s].levelled)
            || (on_mark(s, points).is_some()
                && (sighted || !common.is_empty() || !net.stations[s].oriented))
    };
    count_new(&first, &mut placed_count, &mut frontier);
    loop {
        // The unplaced station with the most placed points that fix it.
        let (mut unfit, mut last) = (Vec::new(), None);
        let chosen = loop {
            let Some(entry) = frontier.pop() else {
                break None;
            };
            let (count, _, s) = entry;
            if poses[s].is_some() || count != placed_count[s] || last == Some(entry) {
                continue;
            }
            last = Some(entry);
            if fixes(s, &points) {
                break Some(s);
            }
            unfit.push(entry);
        };
        frontier.extend(unfit);
        let Some(s) = chosen else {
            let mut order: Vec<usize> = (0..ns).filter(|s| poses[*s].is_none()).collect();
            if order.is_empty() {
                break;
            }
            order.sort_by_key(|s| (Reverse(placed_count[*s]), &net.station_names[*s]));
            let names: Vec<String> = order
                .iter()
                .map(|s| net.station_names[*s].clone())
                .collect();
            let worst = order[0];
            let common = placed_count[worst];
            let needed = if net.stations[worst].levelled { 2 } else { 3 };
            return Err(Error::DatumDefect {
                free_motions: vec![format!(
                    "the pose of station{} {}: {} shares {common} points with the rest of the network{}",
                    if names.len() > 1 { "s" } else { "" },
                    names.join(", "),
                    net.station_names[worst],
                    if common < needed {
                        format!(", needs {needed}")
                    } else {
                        " and they lie on a line, so its rotation about that line is free (add points off the \
                         line, such as temporary markers)"
                            .to_string()
                    }
                )],
            });
        };
        let st = &net.stations[s];
        let (local, global): (Vec<_>, Vec<_>) = readings[s]
            .iter()
            .filter_map(|(p, x)| points[*p].map(|g| (*x, g)))
            .unzip();
        let pose = if let Some(t) = on_mark(s, &points) {
            let v = vertical(&t, earth).0;
            // Directions to placed points turn it too, as unit vectors.
            let (local, global): (Vec<_>, Vec<_>) = directions[s]
                .iter()
                .filter_map(|(p, x)| {
                    points[*p].map(|g| (*x, (v.transpose() * (g - t)).normalize()))
                })
                .chain(
                    local
                        .iter()
                        .zip(&global)
                        .map(|(x, g)| (*x, v.transpose() * (g - t))),
                )
                .unzip();
            Pose {
                t,
                r: Matrix3::identity(),
                kappa: turn(local.iter().copied(), global.iter().copied()),
                s: 1.0,
                levelled: true,
                free_scale: st.free_scale,
                sets: Vec::new(),
            }
        } else if st.levelled {
            // Flat first, then once more in the vertical frame at that place.
            let (_, t) = levelled_fit(&local, &global);
            let v = vertical(&t, earth).0;
            let in_vertical: Vec<_> = global.iter().map(|g| v.transpose() * g).collect();
            let (kappa, tv) = levelled_fit(&local, &in_vertical);
            Pose {
                t: v * tv,
                r: Matrix3::identity(),
                kappa,
                s: 1.0,
                levelled: true,
                free_scale: st.free_scale,
                sets: Vec::new(),
            }
        } else {
            let model = if st.free_scale {
                Model::Similarity
            } else {
                Model::Rigid
            };
            let fit = transform::fit(
                &local,
                &global,
                None,
                None,
                model,
                Method::Ls,
                &Options::default(),
            )
            .map_err(|e| Error::DatumDefect {
                free_motions: vec![format!("the pose of station {}: {e}", net.station_names[s])],
            })?;
            Pose {
                t: fit.transform.translation(),
                r: fit.transform.rotation().expect("rigid or similarity"),
                kappa: 0.0,
                s: fit.transform.scale(),
                levelled: false,
                free_scale: st.free_scale,
                sets: Vec::new(),
            }
        };
        let new = place(s, pose, &mut points, &mut poses);
        count_new(&new, &mut placed_count, &mut frontier);
    }
    // Sets that saw no placed point when their station was placed: from
    // the points placed since.
    for s in 0..ns {
        let mut pose = poses[s].take().expect("all placed");
        set_offsets(net, earth, &later[s], &mut pose, &mut points);
        if let Some(k) = pose.sets.iter().position(|d| d.is_nan()) {
            return Err(Error::DatumDefect {
                free_motions: vec![format!(
                    "the orientation of set {} of station {}: none of the points it reads in hz is \
                     placed by the station's first set or by other stations",
                    net.stations[s].sets[k + 1], net.station_names[s]
                )],
            });
        }
        poses[s] = Some(pose);
    }
    // Approximate coordinates are in the global frame, the chain in the
    // first station's: carried across by a rigid fit over the points that
    // have both, when three or more do (else taken as they are).
    let both: Vec<usize> = (0..points.len())
        .filter(|i| points[*i].is_some() && net.points[*i].approx.is_some())
        .collect();
    let to_chain = (both.len() >= 3)
        .then(|| {
            let global: Vec<_> = both
                .iter()
                .map(|i| net.points[*i].approx.unwrap())
                .collect();
            let chained: Vec<_> = both.iter().map(|i| points[*i].unwrap()).collect();
            transform::fit(
                &global,
                &chained,
                None,
                None,
                Model::Rigid,
                Method::Ls,
                &Options::default(),
            )
            .ok()
        })
        .flatten();
    let placed: Vec<Option<Vector3<f64>>> = (0..points.len())
        .map(|i| match (points[i], net.points[i].approx) {
            (Some(x), _) => Some(x),
            (None, Some(a)) => Some(match &to_chain {
                Some(f) => f.transform.matrix() * a + f.transform.translation(),
                None => a,
            }),
            (None, None) => None,
        })
        .collect();
    let turn = to_chain
        .as_ref()
        .map_or(Matrix3::identity(), |f| f.transform.matrix());
    let out = by_differences(net, placed, &turn)?;
    Ok(Initial {
        poses: poses.into_iter().map(|p| p.expect("all placed")).collect(),
        points: out,
    })
}
