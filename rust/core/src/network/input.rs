//! The network document as the core takes it (docs/datamodel.md): its
//! tables (declared once in [`super::schema`]), read by column name in the document's
//! units (mm, degrees, arc seconds, expanded uncertainties with their
//! coverage factor) with ids referring between tables. [`NetworkInput::validate`]
//! checks everything a document can get wrong beyond a cell's kind, every
//! problem located by table, row (0-based, in the order given) and column,
//! and converts once into the core's units and indices ([`Network`]).

use super::model::Component;
use super::schema::tables;
use super::types::*;
use crate::conventions::{ARCSEC, DEG};
use crate::table::{Reader, Table};
use crate::{Error, InputProblem, Result};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::Arc;

/// A network document's tables (any not given are empty) and whether its
/// observations are planned (pre-analysis: an observation row without
/// readings plans every component its instrument reads, one with some
/// plans those, their values ignored).
#[derive(Clone, Debug, Default)]
pub struct NetworkInput {
    /// Shared, not copied: a binding hands over the tables it holds.
    pub tables: Vec<Arc<Table>>,
    pub planned: bool,
}

/// The ids of a table, with every duplicate reported.
fn index<'a>(
    table: &str,
    ids: &[&'a str],
    problems: &mut Vec<InputProblem>,
) -> HashMap<&'a str, usize> {
    let mut out = HashMap::with_capacity(ids.len());
    for (row, &id) in ids.iter().enumerate() {
        if id.is_empty() {
            continue;
        }
        if let Some(first) = out.insert(id, row) {
            out.insert(id, first);
            problems.push(InputProblem::at(
                table,
                row,
                Some("id"),
                format!("duplicate id '{id}' (first at row index {first})"),
            ));
        }
    }
    out
}

fn owned(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// Resolves ids of one table from the columns of another.
struct Refs<'a> {
    index: &'a HashMap<&'a str, usize>,
    target: &'static str,
}

impl Refs<'_> {
    fn get(
        &self,
        table: &str,
        row: usize,
        column: &str,
        id: &str,
        problems: &mut Vec<InputProblem>,
    ) -> usize {
        match self.index.get(id) {
            Some(i) => *i,
            None => {
                if !id.is_empty() {
                    problems.push(InputProblem::at(
                        table,
                        row,
                        Some(column),
                        format!("'{id}' is not an id of table '{}'", self.target),
                    ));
                }
                usize::MAX
            }
        }
    }
}

/// An angle of the observations (`hz` or `v`), degrees: from whichever of
/// `{c}_deg`, `{c}_gon` and `{c}_dms` a row gives (`crate::angles`); more
/// than one, or a d-m-s text that is not one (or a zenith angle beyond 0 to
/// 360 deg), is a problem of that row.
fn angle(
    r: &mut Reader<'_>,
    table: &str,
    c: &str,
    problems: &mut Vec<InputProblem>,
) -> Vec<Option<f64>> {
    let names = [format!("{c}_deg"), format!("{c}_gon"), format!("{c}_dms")];
    let (deg, gon, dms) = (
        r.numbers(&names[0]),
        r.numbers(&names[1]),
        r.texts(&names[2]),
    );
    (0..deg.len())
        .map(|i| {
            let given: Vec<&str> = [deg[i].is_some(), gon[i].is_some(), dms[i].is_some()]
                .iter()
                .zip(&names)
                .filter_map(|(g, n)| g.then_some(n.as_str()))
                .collect();
            if given.len() > 1 {
                problems.push(InputProblem::at(
                    table,
                    i,
                    Some(given[1]),
                    format!("{c} is given as {}: give one", given.join(" and ")),
                ));
                return None;
            }
            let text = dms[i]?;
            match crate::angles::dms_to_deg(text) {
                Ok(d) if c == "v" && !(0.0..=360.0).contains(&d) => {
                    problems.push(InputProblem::at(
                        table,
                        i,
                        Some(&names[2]),
                        format!("'{text}': a zenith angle lies from 0 to 360 deg"),
                    ));
                    None
                }
                Ok(d) => Some(d),
                Err(e) => {
                    problems.push(InputProblem::at(table, i, Some(&names[2]), e));
                    None
                }
            }
        })
        .zip(deg.iter().zip(&gon))
        .map(|(from_dms, (deg, gon))| deg.or(gon.map(crate::angles::gon_to_deg)).or(from_dms))
        .collect()
}

/// Each row's two points of `table` (the ids in columns `columns`),
/// resolved; the same point at both ends is a problem of the second column
/// (`what`, each row with its article, needs two).
fn point_pairs(
    table: &str,
    what: &str,
    columns: [&str; 2],
    ids: &[Vec<&str>; 2],
    refs: &Refs<'_>,
    problems: &mut Vec<InputProblem>,
) -> Vec<[usize; 2]> {
    (0..ids[0].len())
        .map(|i| {
            let pair = [0, 1].map(|k| refs.get(table, i, columns[k], ids[k][i], problems));
            if pair[0] == pair[1] && pair[0] != usize::MAX {
                problems.push(InputProblem::at(
                    table,
                    i,
                    Some(columns[1]),
                    format!("{what} needs two different points"),
                ));
            }
            pair
        })
        .collect()
}

/// A control point's standard deviations per axis (each overrides sigma_mm).
/// The whitening W = L^-1 (C = L L^T) of a 3x3 covariance: standard
/// deviations `sigmas` (> 0) and the covariances between the axes, all
/// three or none (none: independent axes), positive definite; else a
/// located problem (table `table`, row `i`, the first covariance column
/// given, or `column`).
fn whitening(
    table: &'static str,
    i: usize,
    column: &'static str,
    sigmas: Option<[f64; 3]>,
    covariance: [Option<f64>; 3],
    problems: &mut Vec<InputProblem>,
) -> Option<Matrix3<f64>> {
    let given: Vec<&'static str> = COVARIANCE_COLUMNS
        .iter()
        .zip(&covariance)
        .filter(|(_, c)| c.is_some())
        .map(|((name, _), _)| *name)
        .collect();
    let at = given.first().copied().unwrap_or(column);
    let mut refuse = |why: String| {
        problems.push(InputProblem::at(table, i, Some(at), why));
        None
    };
    if !given.is_empty() && given.len() < 3 {
        let missing: Vec<&str> = COVARIANCE_COLUMNS
            .iter()
            .map(|(name, _)| *name)
            .filter(|name| !given.contains(name))
            .collect();
        return refuse(format!(
            "a full covariance needs sigma_xy_mm2, sigma_xz_mm2 and sigma_yz_mm2; missing {}",
            missing.join(", ")
        ));
    }
    let Some(sigmas) = sigmas.filter(|s| s.iter().all(|s| *s > 0.0)) else {
        return refuse(
            "a full covariance needs all three axes known with standard deviations > 0".into(),
        );
    };
    let mut c = Matrix3::from_diagonal(&Vector3::from_fn(|k, _| sigmas[k] * sigmas[k]));
    for ((_, (a, b)), v) in COVARIANCE_COLUMNS.iter().zip(covariance) {
        c[(*a, *b)] = v.unwrap_or(0.0);
        c[(*b, *a)] = v.unwrap_or(0.0);
    }
    match c.cholesky() {
        Some(l) => l.l().try_inverse(),
        None => refuse(
            "the standard deviations and covariances are not a covariance (not positive definite)"
                .into(),
        ),
    }
}

const CONTROL_SIGMAS: [&str; 3] = ["sigma_x_mm", "sigma_y_mm", "sigma_z_mm"];
/// The covariances between a point's (or a difference's) axes: (column, axes).
const COVARIANCE_COLUMNS: [(&str, (usize, usize)); 3] = [
    ("sigma_xy_mm2", (0, 1)),
    ("sigma_xz_mm2", (0, 2)),
    ("sigma_yz_mm2", (1, 2)),
];

/// The direction sets of each station (the observations' `set` column):
/// its first set (the readings given none, else the first named in the
/// order its hz readings come) is the station's orientation; each later
/// one has an offset of its own. A reading without hz is of no set (a set turns
/// nothing else); a Cartesian reading has none.
fn sets(
    stations: &mut [Station],
    observations: &mut [Observation],
    set: &[Option<&str>],
    clockwise: &[bool],
    problems: &mut Vec<InputProblem>,
) {
    for st in stations.iter_mut() {
        st.clockwise = clockwise.get(st.instrument).copied().unwrap_or(false);
    }
    // Readings given no set are of the station's first.
    for (i, o) in observations.iter().enumerate() {
        let hz = o.reading.value(Component::Hz).is_some();
        if let (true, None, Some(st)) = (hz, set[i], stations.get_mut(o.station)) {
            if st.sets.is_empty() {
                st.sets.push(String::new());
            }
        }
    }
    for (i, o) in observations.iter_mut().enumerate() {
        let Some(st) = stations.get_mut(o.station) else {
            continue;
        };
        if matches!(o.reading, Reading::Cartesian { .. }) {
            if set[i].is_some() {
                problems.push(InputProblem::at(
                    "observations",
                    i,
                    Some("set"),
                    "a set is of directions (hz): a Cartesian reading has none",
                ));
            }
            continue;
        }
        if o.reading.value(Component::Hz).is_none() {
            continue;
        }
        let id = set[i].unwrap_or("");
        o.set = st.sets.iter().position(|s| s == id).unwrap_or_else(|| {
            st.sets.push(id.to_string());
            st.sets.len() - 1
        });
    }
}

/// The covariance columns of `control_covariances`: cov(a's axis, b's axis).
pub(super) const CROSS_COLUMNS: [&str; 9] = [
    "xx_mm2", "xy_mm2", "xz_mm2", "yx_mm2", "yy_mm2", "yz_mm2", "zx_mm2", "zy_mm2", "zz_mm2",
];

/// The control points known together (table `control_covariances`, each
/// row the 3x3 covariance between the coordinates of two control points):
/// the groups its rows join, each at most [`GROUP_POINTS`] points known in
/// x, y and z with sigmas > 0, whose whole covariance (each point's own,
/// from its sigmas and covariances, and the rows') is positive definite.
fn control_groups(
    t: &Table,
    points: &[Point],
    refs: &Refs<'_>,
    problems: &mut Vec<InputProblem>,
) -> Vec<ControlGroup> {
    const TABLE: &str = "control_covariances";
    let mut r = Reader::new(t);
    let ends = ["point_a", "point_b"].map(|c| r.required_texts(c));
    let cross = CROSS_COLUMNS.map(|c| r.required_numbers(c));
    problems.append(&mut r.problems);
    let pairs = point_pairs(
        TABLE,
        "a covariance",
        ["point_a", "point_b"],
        &ends,
        refs,
        problems,
    );
    let mut groups: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
    for (i, pair) in pairs.iter().enumerate() {
        if pair.contains(&usize::MAX) {
            continue;
        }
        for (k, p) in pair.iter().enumerate() {
            let point = &points[*p];
            if point.role != Role::Control
                || point
                    .control
                    .iter()
                    .any(|c| !c.is_some_and(|c| c.sigma_mm > 0.0))
            {
                problems.push(InputProblem::at(
                    TABLE,
                    i,
                    Some(["point_a", "point_b"][k]),
                    "a covariance between control points needs each known in x, y and z with sigmas > 0",
                ));
            }
        }
        // The groups either end is in, and this row, merged.
        let (mut joined, rest): (Vec<_>, Vec<_>) = groups
            .into_iter()
            .partition(|(g, _)| g.contains(&pair[0]) || g.contains(&pair[1]));
        groups = rest;
        let mut merged = (Vec::new(), vec![i]);
        for (g, rows) in joined.drain(..) {
            merged.0.extend(g);
            merged.1.extend(rows);
        }
        for p in pair {
            if !merged.0.contains(p) {
                merged.0.push(*p);
            }
        }
        groups.push(merged);
    }
    let mut out = Vec::new();
    for (members, mut rows) in groups {
        rows.sort_unstable();
        if members.len() > GROUP_POINTS {
            problems.push(InputProblem::at(
                TABLE,
                rows[0],
                Some("point_a"),
                format!(
                    "these covariances join {} control points: at most {GROUP_POINTS} can be known together",
                    members.len()
                ),
            ));
            continue;
        }
        let n = 3 * members.len();
        let mut c = DMatrix::zeros(n, n);
        let mut values = DVector::zeros(n);
        for (j, p) in members.iter().enumerate() {
            let point = &points[*p];
            let own = match &point.control_whitening {
                Some(w) => (w.transpose() * w)
                    .try_inverse()
                    .unwrap_or_else(Matrix3::zeros),
                None => Matrix3::from_diagonal(&Vector3::from_fn(|k, _| {
                    point.control[k].map_or(0.0, |c| c.sigma_mm.powi(2))
                })),
            };
            c.view_mut((3 * j, 3 * j), (3, 3)).copy_from(&own);
            for k in 0..3 {
                values[3 * j + k] = point.control[k].map_or(0.0, |c| c.value_mm);
            }
        }
        for &i in &rows {
            let at = |p: usize| 3 * members.iter().position(|m| *m == p).expect("a member");
            let (a, b) = (at(pairs[i][0]), at(pairs[i][1]));
            for (k, column) in cross.iter().enumerate() {
                c[(a + k / 3, b + k % 3)] = column[i];
                c[(b + k % 3, a + k / 3)] = column[i];
            }
        }
        let Some(l) = c.clone().cholesky() else {
            problems.push(InputProblem::at(
                TABLE,
                rows[0],
                Some("xx_mm2"),
                "the covariance of these control points (their own with these rows') is not positive definite",
            ));
            continue;
        };
        let whitening = l
            .l()
            .try_inverse()
            .expect("a Cholesky factor is invertible");
        out.push(ControlGroup {
            points: members,
            rows,
            values_mm: values,
            covariance: c,
            whitening,
        });
    }
    out
}

fn xyz(c: [&Option<f64>; 3]) -> Option<Vector3<f64>> {
    Some(Vector3::new((*c[0])?, (*c[1])?, (*c[2])?))
}

impl NetworkInput {
    fn table(&self, name: &str) -> Cow<'_, Table> {
        match self.tables.iter().find(|t| t.name == name) {
            Some(t) => Cow::Borrowed(t.as_ref()),
            None => Cow::Owned(Table::new(name, crate::table::Shape::Rows)),
        }
    }

    /// The network, or every problem found.
    pub fn validate(&self) -> Result<Network> {
        let mut problems = Vec::new();
        let mut warnings = Vec::new();
        let known: Vec<&str> = tables().iter().map(|t| t.name).collect();
        for t in &self.tables {
            if !known.contains(&t.name.as_str()) {
                problems.push(InputProblem::of(
                    &t.name,
                    None,
                    format!("unknown table; a network document has {}", known.join(", ")),
                ));
            }
        }

        let t = self.table("instruments");
        let mut r = Reader::new(&t);
        let instrument_names = r.required_texts("id");
        let kinds = r.required_choices::<InstrumentKind>("kind");
        let figures = [
            "distance_a_mm",
            "distance_b_ppm",
            "angle_arcsec",
            "point_a_mm",
            "point_b_ppm",
            "angle_v_arcsec",
            "target_centring_mm",
            "station_centring_mm",
        ]
        .map(|c| r.numbers(c));
        let coverage = r.numbers("coverage_k");
        let hz_direction = r.choices::<HzDirection>("hz_direction");
        problems.append(&mut r.problems);
        let instruments: Vec<Instrument> = (0..t.rows())
            .map(|i| {
                let k = coverage[i].unwrap_or(2.0);
                let u = |c: usize| figures[c][i].unwrap_or(0.0) / k;
                Instrument {
                    kind: kinds[i].unwrap_or(InstrumentKind::Generic),
                    distance_a_mm: u(0),
                    distance_b_ppm: u(1),
                    sigma_hz_rad: u(2) * ARCSEC,
                    // The zenith angle's own U, or the angles' one.
                    sigma_v_rad: if figures[5][i].is_some() { u(5) } else { u(2) } * ARCSEC,
                    point_a_mm: u(3),
                    point_b_ppm: u(4),
                    target_centring_mm: u(6),
                    station_centring_mm: u(7),
                }
            })
            .collect();
        let clockwise: Vec<bool> = hz_direction
            .iter()
            .map(|d| *d == Some(HzDirection::Cw))
            .collect();
        let instrument_index = index("instruments", &instrument_names, &mut problems);

        let t = self.table("stations");
        let mut r = Reader::new(&t);
        let station_names = r.required_texts("id");
        let station_instruments = r.required_texts("instrument");
        let levelled = r.bools("levelled");
        let free_scale = r.bools("free_scale");
        let over = r.texts("point");
        let instrument_height = r.numbers("instrument_height_mm");
        let position = ["x_mm", "y_mm", "z_mm"].map(|c| r.numbers(c));
        let heading = r.numbers("heading_deg");
        problems.append(&mut r.problems);
        let refs = Refs {
            index: &instrument_index,
            target: "instruments",
        };
        let mut stations: Vec<Station> = (0..t.rows())
            .map(|i| Station {
                instrument: refs.get(
                    "stations",
                    i,
                    "instrument",
                    station_instruments[i],
                    &mut problems,
                ),
                levelled: levelled[i].unwrap_or(false),
                free_scale: free_scale[i].unwrap_or(false),
                over: None,
                sets: Vec::new(),
                clockwise: false,
                oriented: true,
            })
            .collect();
        let station_index = index("stations", &station_names, &mut problems);

        let t = self.table("points");
        let mut r = Reader::new(&t);
        let point_names = r.required_texts("id");
        let roles = r.required_choices::<Role>("role");
        let approx = ["x_mm", "y_mm", "z_mm"].map(|c| r.numbers(c));
        let sigma = r.numbers("sigma_mm");
        let sigma_axis = CONTROL_SIGMAS.map(|c| r.numbers(c));
        let covariance = COVARIANCE_COLUMNS.map(|(c, _)| r.numbers(c));
        let datum = r.bools("datum");
        problems.append(&mut r.problems);
        let points: Vec<Point> = (0..t.rows())
            .map(|i| {
                let role = roles[i].unwrap_or(Role::Marker);
                let given = std::iter::once(("sigma_mm", sigma[i]))
                    .chain(
                        CONTROL_SIGMAS
                            .iter()
                            .zip(&sigma_axis)
                            .map(|(c, s)| (*c, s[i])),
                    )
                    .chain(
                        COVARIANCE_COLUMNS
                            .iter()
                            .zip(&covariance)
                            .map(|((c, _), s)| (*c, s[i])),
                    );
                let mut control = [None; 3];
                for (column, s) in given {
                    if s.is_some() && role != Role::Control {
                        warnings.push(InputProblem::at(
                            "points",
                            i,
                            Some(column),
                            format!(
                                "ignored: {column} applies to control points, this one is a {}",
                                role.as_str()
                            ),
                        ));
                    }
                }
                if role == Role::Control {
                    for (k, c) in control.iter_mut().enumerate() {
                        let Some(s) = sigma_axis[k][i].or(sigma[i]) else {
                            continue;
                        };
                        match approx[k][i] {
                            Some(value_mm) => {
                                *c = Some(Known {
                                    value_mm,
                                    sigma_mm: s,
                                })
                            }
                            None => problems.push(InputProblem::at(
                                "points",
                                i,
                                Some(["x_mm", "y_mm", "z_mm"][k]),
                                format!(
                                    "a controlled coordinate needs its value ({} is given)",
                                    if sigma_axis[k][i].is_some() {
                                        CONTROL_SIGMAS[k]
                                    } else {
                                        "sigma_mm"
                                    }
                                ),
                            )),
                        }
                    }
                }
                let given = covariance.each_ref().map(|c| c[i]);
                let control_whitening =
                    if role == Role::Control && given.iter().any(Option::is_some) {
                        let sigmas: Option<Vec<f64>> =
                            control.iter().map(|k| k.map(|k| k.sigma_mm)).collect();
                        let sigmas = sigmas.map(|s| [s[0], s[1], s[2]]);
                        whitening("points", i, "sigma_xy_mm2", sigmas, given, &mut problems)
                    } else {
                        None
                    };
                let approx = xyz([&approx[0][i], &approx[1][i], &approx[2][i]]);
                let datum = datum[i].unwrap_or(false);
                if datum && approx.is_none() {
                    problems.push(InputProblem::at(
                        "points",
                        i,
                        Some("datum"),
                        "a datum point needs its coordinates (x_mm, y_mm, z_mm): the datum keeps it near them",
                    ));
                }
                Point {
                    role,
                    approx,
                    control,
                    control_whitening,
                    datum,
                }
            })
            .collect();
        let point_index = index("points", &point_names, &mut problems);
        let point_refs = Refs {
            index: &point_index,
            target: "points",
        };
        for (i, st) in stations.iter_mut().enumerate() {
            let height_mm = instrument_height[i];
            let Some(id) = over[i] else {
                if height_mm.is_some() {
                    problems.push(InputProblem::at(
                        "stations",
                        i,
                        Some("instrument_height_mm"),
                        "an instrument height needs the point the station is set up over (column point)",
                    ));
                }
                continue;
            };
            let point = point_refs.get("stations", i, "point", id, &mut problems);
            let centring = instruments
                .get(st.instrument)
                .map(|i| i.station_centring_mm);
            if centring == Some(0.0) {
                problems.push(InputProblem::at(
                    "stations",
                    i,
                    Some("point"),
                    format!(
                        "a station set up over a point needs its instrument's station_centring_mm \
                         (instrument '{}'): how well it is centred over the mark (forced centring \
                         about 0.1 mm, an optical or laser plummet 0.5 to 1 mm)",
                        station_instruments[i]
                    ),
                ));
            }
            st.over = (point != usize::MAX).then_some(SetUpOver {
                point,
                height_mm: height_mm.unwrap_or(0.0),
            });
        }

        let t = self.table("observations");
        let mut r = Reader::new(&t);
        let obs_station = r.required_texts("station");
        let obs_point = r.required_texts("point");
        let obs_set = r.texts("set");
        let spherical = [
            angle(&mut r, "observations", "hz", &mut problems),
            angle(&mut r, "observations", "v", &mut problems),
            r.numbers("sd_mm"),
            r.numbers("hd_mm"),
            angle(&mut r, "observations", "az", &mut problems),
        ];
        let cartesian = ["x_mm", "y_mm", "z_mm"].map(|c| r.numbers(c));
        let repeats = r.numbers("n");
        let target_height = r.numbers("target_height_mm");
        let s_spherical = ["s_hz_arcsec", "s_v_arcsec", "s_sd_mm"].map(|c| r.numbers(c));
        let s_cartesian = ["s_x_mm", "s_y_mm", "s_z_mm"].map(|c| r.numbers(c));
        let stated = Component::ALL.map(|c| r.numbers(c.sigma_column()));
        problems.append(&mut r.problems);
        let station_refs = Refs {
            index: &station_index,
            target: "stations",
        };
        let mut observations = Vec::with_capacity(t.rows());
        let mut face_two = 0;
        for i in 0..t.rows() {
            let station =
                station_refs.get("observations", i, "station", obs_station[i], &mut problems);
            let point = point_refs.get("observations", i, "point", obs_point[i], &mut problems);
            let sph = spherical.each_ref().map(|c| c[i]);
            let car = cartesian.each_ref().map(|c| c[i]);
            let has = |v: &[Option<f64>]| v.iter().any(Option::is_some);
            let kind = stations
                .get(station)
                .and_then(|s| instruments.get(s.instrument))
                .map(|inst| inst.kind);
            let reading = if has(&car) {
                if has(&sph) {
                    problems.push(InputProblem::at(
                        "observations",
                        i,
                        None,
                        "give a spherical reading (hz_deg, v_deg, sd_mm) or a Cartesian one \
                         (x_mm, y_mm, z_mm), not both",
                    ));
                }
                if let Some(k) = car.iter().position(Option::is_none) {
                    problems.push(InputProblem::at(
                        "observations",
                        i,
                        Some(["x_mm", "y_mm", "z_mm"][k]),
                        "a Cartesian reading needs x_mm, y_mm and z_mm",
                    ));
                }
                let s = s_cartesian.each_ref().map(|c| c[i]);
                Reading::Cartesian {
                    xyz_mm: Vector3::new(
                        car[0].unwrap_or(0.0),
                        car[1].unwrap_or(0.0),
                        car[2].unwrap_or(0.0),
                    ),
                    s_xyz_mm: xyz([&s[0], &s[1], &s[2]]),
                }
            } else if !has(&sph) && self.planned {
                // Placeholders: the plan computes every component from the layout.
                if kind == Some(InstrumentKind::Generic) {
                    Reading::Cartesian {
                        xyz_mm: Vector3::zeros(),
                        s_xyz_mm: None,
                    }
                } else {
                    Reading::Spherical {
                        hz_rad: Some(0.0),
                        v_rad: Some(0.0),
                        sd_mm: Some(0.0),
                        hd_mm: None,
                        az_rad: None,
                        s_hz_rad: None,
                        s_v_rad: None,
                        s_sd_mm: None,
                    }
                }
            } else if !has(&sph) {
                problems.push(InputProblem::at(
                    "observations",
                    i,
                    None,
                    "no reading: give hz_deg, v_deg, sd_mm (any of them) or x_mm, y_mm, z_mm",
                ));
                Reading::Cartesian {
                    xyz_mm: Vector3::zeros(),
                    s_xyz_mm: None,
                }
            } else {
                if sph[2].is_some() && sph[3].is_some() {
                    problems.push(InputProblem::at(
                        "observations",
                        i,
                        Some("hd_mm"),
                        "give the slope distance sd_mm or the horizontal distance hd_mm, not both \
                         (the instrument derives one from the other)",
                    ));
                }
                if sph[4].is_some() {
                    if sph[0].is_some() {
                        problems.push(InputProblem::at(
                            "observations",
                            i,
                            Some("az_deg"),
                            "give a direction (hz) or an azimuth (az), not both",
                        ));
                    }
                    if stations.get(station).is_some_and(|s| !s.levelled) {
                        problems.push(InputProblem::at(
                            "observations",
                            i,
                            Some("az_deg"),
                            "an azimuth is about the vertical: its station must be levelled",
                        ));
                    }
                }
                let cw = stations
                    .get(station)
                    .is_some_and(|s| clockwise.get(s.instrument).copied().unwrap_or(false));
                let s = s_spherical.each_ref().map(|c| c[i]);
                let (hz, v) = match (sph[0], sph[1]) {
                    (hz, Some(v)) if v > 180.0 => {
                        face_two += 1;
                        (hz.map(|hz| (hz + 180.0) % 360.0), Some(360.0 - v))
                    }
                    other => other,
                };
                Reading::Spherical {
                    hz_rad: hz.map(|hz| if cw { -hz } else { hz } * DEG),
                    v_rad: v.map(|v| v * DEG),
                    sd_mm: sph[2],
                    hd_mm: sph[3],
                    // Of the line, whichever face read it.
                    az_rad: sph[4].map(|az| az * DEG),
                    s_hz_rad: s[0].map(|s| s * ARCSEC),
                    s_v_rad: s[1].map(|s| s * ARCSEC),
                    s_sd_mm: s[2],
                }
            };
            let mut sigma = [None; 3];
            for (c, column) in Component::ALL.iter().zip(&stated) {
                let Some(s) = column[i] else { continue };
                if reading.value(*c).is_none() {
                    problems.push(InputProblem::at(
                        "observations",
                        i,
                        Some(c.sigma_column()),
                        format!(
                            "a standard deviation of {} for a reading without it",
                            c.as_str()
                        ),
                    ));
                }
                sigma[c.slot()] = Some(s / c.unit().1);
            }
            observations.push(Observation {
                station,
                point,
                reading,
                n: repeats[i].map_or(1, |n| n as u32),
                sigma,
                target_height_mm: target_height[i].unwrap_or(0.0),
                set: 0,
            });
        }
        sets(
            &mut stations,
            &mut observations,
            &obs_set,
            &clockwise,
            &mut problems,
        );
        // What orients a station: a direction or a Cartesian reading.
        let mut orients = vec![false; stations.len()];
        for o in observations.iter().filter(|o| o.station < stations.len()) {
            orients[o.station] |= matches!(o.reading, Reading::Cartesian { .. })
                || o.reading.value(Component::Hz).is_some();
        }
        for (st, orients) in stations.iter_mut().zip(orients) {
            st.oriented = !st.levelled || orients;
        }
        // An azimuth does not see the station's orientation: a direction must.
        let mut reads = vec![[false; 2]; stations.len()];
        for o in observations.iter().filter(|o| o.station < stations.len()) {
            for (k, c) in [Component::Az, Component::Hz].iter().enumerate() {
                reads[o.station][k] |= o.reading.value(*c).is_some();
            }
        }
        for (s, station) in stations.iter().enumerate() {
            if reads[s] == [true, false] && station.levelled {
                problems.push(InputProblem::at(
                    "stations",
                    s,
                    None,
                    "its readings are azimuths and no direction (hz): a station's orientation is seen \
                     only by its directions; give one, or read the azimuths from a station that has some",
                ));
            }
        }

        let t = self.table("scale_bars");
        let mut r = Reader::new(&t);
        let bar_names = r.required_texts("id");
        let ends = ["point_a", "point_b"].map(|c| r.required_texts(c));
        let length = r.required_numbers("length_mm");
        let bar_sigma = r.required_numbers("sigma_mm");
        let uses = r.choices::<BarUse>("use");
        problems.append(&mut r.problems);
        index("scale_bars", &bar_names, &mut problems);
        let ends = point_pairs(
            "scale_bars",
            "a scale bar",
            ["point_a", "point_b"],
            &ends,
            &point_refs,
            &mut problems,
        );
        let scale_bars: Vec<ScaleBar> = (0..t.rows())
            .map(|i| ScaleBar {
                point_a: ends[i][0],
                point_b: ends[i][1],
                length_mm: length[i],
                sigma_mm: bar_sigma[i],
                use_: uses[i].unwrap_or(BarUse::Check),
            })
            .collect();

        let t = self.table("height_differences");
        let mut r = Reader::new(&t);
        let ends = ["from", "to"].map(|c| r.required_texts(c));
        let dh = r.required_numbers("dh_mm");
        let dh_sigma = r.required_numbers("sigma_mm");
        problems.append(&mut r.problems);
        let ends = point_pairs(
            "height_differences",
            "a height difference",
            ["from", "to"],
            &ends,
            &point_refs,
            &mut problems,
        );
        let height_differences: Vec<HeightDifference> = (0..t.rows())
            .map(|i| HeightDifference {
                from: ends[i][0],
                to: ends[i][1],
                dh_mm: dh[i],
                sigma_mm: dh_sigma[i],
            })
            .collect();

        let t = self.table("coordinate_differences");
        let mut r = Reader::new(&t);
        let ends = ["from", "to"].map(|c| r.required_texts(c));
        let d = ["dx_mm", "dy_mm", "dz_mm"].map(|c| r.required_numbers(c));
        let d_sigma = CONTROL_SIGMAS.map(|c| r.required_numbers(c));
        let d_cov = COVARIANCE_COLUMNS.map(|(c, _)| r.numbers(c));
        problems.append(&mut r.problems);
        let ends = point_pairs(
            "coordinate_differences",
            "a coordinate difference",
            ["from", "to"],
            &ends,
            &point_refs,
            &mut problems,
        );
        let coordinate_differences: Vec<CoordinateDifference> = (0..t.rows())
            .filter_map(|i| {
                let whitening = whitening(
                    "coordinate_differences",
                    i,
                    "sigma_x_mm",
                    Some(d_sigma.each_ref().map(|s| s[i])),
                    d_cov.each_ref().map(|c| c[i]),
                    &mut problems,
                )?;
                Some(CoordinateDifference {
                    from: ends[i][0],
                    to: ends[i][1],
                    d_mm: Vector3::new(d[0][i], d[1][i], d[2][i]),
                    whitening,
                })
            })
            .collect();

        let control_groups = control_groups(
            &self.table("control_covariances"),
            &points,
            &point_refs,
            &mut problems,
        );

        let t = self.table("angles");
        let mut r = Reader::new(&t);
        let angle_station = r.required_texts("station");
        let ends = ["from", "to"].map(|c| r.required_texts(c));
        let value = angle(&mut r, "angles", "angle", &mut problems);
        let stated = r.numbers("sigma_angle_arcsec");
        problems.append(&mut r.problems);
        let ends = point_pairs(
            "angles",
            "an angle",
            ["from", "to"],
            &ends,
            &point_refs,
            &mut problems,
        );
        let mut angles = Vec::with_capacity(t.rows());
        for i in 0..t.rows() {
            let station = station_refs.get("angles", i, "station", angle_station[i], &mut problems);
            let inst = stations
                .get(station)
                .and_then(|s| instruments.get(s.instrument));
            let Some(deg) = value[i] else {
                if (problems.iter()).all(|p| p.table != "angles" || p.row != Some(i)) {
                    problems.push(InputProblem::at(
                        "angles",
                        i,
                        Some("angle_deg"),
                        "no angle: give angle_deg, angle_gon or angle_dms",
                    ));
                }
                continue;
            };
            let Some(inst) = inst else { continue };
            // Two directions' worth of the instrument's hz model, without
            // the centring (which needs the distances).
            let sigma = match stated[i] {
                Some(s) => s * ARCSEC,
                None if inst.target_centring_mm > 0.0 => {
                    problems.push(InputProblem::at(
                        "angles",
                        i,
                        Some("sigma_angle_arcsec"),
                        "the instrument's target_centring_mm needs the distances to the two targets: \
                         state the angle's sigma_angle_arcsec",
                    ));
                    continue;
                }
                None => std::f64::consts::SQRT_2 * inst.sigma_hz_rad,
            };
            if sigma <= 0.0 {
                problems.push(InputProblem::at(
                    "angles",
                    i,
                    Some("sigma_angle_arcsec"),
                    "no standard deviation: the instrument's angle_arcsec is 0; state sigma_angle_arcsec",
                ));
                continue;
            }
            let cw = clockwise
                .get(stations[station].instrument)
                .copied()
                .unwrap_or(false);
            angles.push(Angle {
                station,
                from: ends[i][0],
                to: ends[i][1],
                angle_rad: if cw { -deg } else { deg } * DEG,
                sigma_rad: sigma,
            });
        }

        let mut setups = None;
        if self.planned {
            for (i, p) in points.iter().enumerate() {
                if p.approx.is_none() {
                    let k = (0..3).find(|k| approx[*k][i].is_none()).unwrap_or(0);
                    problems.push(InputProblem::at(
                        "points",
                        i,
                        Some(["x_mm", "y_mm", "z_mm"][k]),
                        "a planned point needs its coordinates",
                    ));
                }
            }
            let mut planned = Vec::with_capacity(stations.len());
            for i in 0..stations.len() {
                let given = xyz([&position[0][i], &position[1][i], &position[2][i]]);
                let heading_rad = heading[i].unwrap_or(0.0) * DEG;
                if over[i].is_some() {
                    // It stands over its point (plan.rs raises it there).
                    if let Some(k) = (0..3).find(|k| position[*k][i].is_some()) {
                        problems.push(InputProblem::at(
                            "stations",
                            i,
                            Some(["x_mm", "y_mm", "z_mm"][k]),
                            "a station set up over a point stands there: give its position or its \
                             point, not both",
                        ));
                    }
                } else if given.is_none() {
                    let k = (0..3).find(|k| position[*k][i].is_none()).unwrap_or(0);
                    problems.push(InputProblem::at(
                        "stations",
                        i,
                        Some(["x_mm", "y_mm", "z_mm"][k]),
                        "a planned station needs its position (x_mm, y_mm, z_mm) or the point it \
                         is set up over",
                    ));
                }
                planned.push(SetUp {
                    position_mm: given,
                    heading_rad,
                });
            }
            setups = Some(planned);
        }
        Error::check(problems)?;
        Ok(Network {
            angles,
            control_groups,
            instruments,
            stations,
            points,
            observations,
            scale_bars,
            height_differences,
            coordinate_differences,
            instrument_names: owned(&instrument_names),
            station_names: owned(&station_names),
            point_names: owned(&point_names),
            bar_names: owned(&bar_names),
            setups,
            planned: self.planned,
            warnings,
            face_two,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::schema::document;
    use crate::network::simulate::RocketSled;

    /// Every problem of a document is found in one pass, located.
    #[test]
    fn problems_are_located() {
        let sim = RocketSled {
            markers: 20,
            ..Default::default()
        }
        .simulate();
        let mut tables = document(&sim.network, 2.0);
        // An observation of a point that does not exist, and a station of an unknown instrument.
        if let crate::table::Values::Text(v) = &mut tables[3].columns[1].values {
            v[4] = Some("NOPE".into());
        }
        if let crate::table::Values::Text(v) = &mut tables[1].columns[1].values {
            v[0] = Some("XX".into());
        }
        let Err(Error::InvalidInput { problems }) = (NetworkInput {
            tables: tables.into_iter().map(Arc::new).collect(),
            planned: false,
        })
        .validate() else {
            panic!("accepted");
        };
        let at: Vec<(&str, Option<usize>, Option<&str>)> = problems
            .iter()
            .map(|p| (p.table.as_str(), p.row, p.column.as_deref()))
            .collect();
        assert_eq!(
            at,
            vec![
                ("stations", Some(0), Some("instrument")),
                ("observations", Some(4), Some("point"))
            ]
        );
    }
}
