//! The network document's tables, declared once ([`tables`]: names, kinds,
//! ranges, meanings; the Python layer's schema, templates and cell
//! conversion take them), and a network written back as those tables
//! ([`document`]: what [`super::input::NetworkInput::validate`] reads back to
//! the same network).

use super::model::Component;
use super::types::*;
use crate::conventions::{ARCSEC, DEG};
use crate::options::{Choice, Kind, Range};
use crate::table::{ColumnSpec, Table, TableSpec};

fn column(name: &'static str, kind: Kind, required: bool, help: &'static str) -> ColumnSpec {
    ColumnSpec {
        name,
        kind,
        required,
        range: Range::Any,
        help,
    }
}

fn number(name: &'static str, range: Range, help: &'static str) -> ColumnSpec {
    ColumnSpec {
        range,
        ..column(name, Kind::Number, false, help)
    }
}

fn required(c: ColumnSpec) -> ColumnSpec {
    ColumnSpec {
        required: true,
        ..c
    }
}

fn choice<T: Choice>(name: &'static str, required: bool, help: &'static str) -> ColumnSpec {
    column(name, Kind::Choice(T::names), required, help)
}

/// The tables of a network document.
pub fn tables() -> Vec<TableSpec> {
    use Range::*;
    let id = |help| column("id", Kind::Text, true, help);
    vec![
        TableSpec {
            name: "instruments",
            required: true,
            key: Some("id"),
            help: "instrument uncertainty models (expanded uncertainties U)",
            columns: vec![
                id("instrument name"),
                choice::<InstrumentKind>("kind", true, "laser_tracker, total_station or generic"),
                number(
                    "distance_a_mm",
                    Between(0.0, 1.0e4),
                    "range uncertainty U = a + b 1e-6 sd: a, mm",
                ),
                number(
                    "distance_b_ppm",
                    Between(0.0, 1.0e5),
                    "range uncertainty: b, ppm",
                ),
                number(
                    "angle_arcsec",
                    Between(0.0, 3600.0),
                    "uncertainty U of hz (and of v unless angle_v_arcsec), arcsec",
                ),
                number(
                    "angle_v_arcsec",
                    Between(0.0, 3600.0),
                    "uncertainty U of the zenith angle v, arcsec; default angle_arcsec",
                ),
                number(
                    "point_a_mm",
                    Between(0.0, 1.0e4),
                    "point model U = a + b 1e-6 D for Cartesian readings: a, mm",
                ),
                number("point_b_ppm", Between(0.0, 1.0e5), "point model: b, ppm"),
                number(
                    "target_centring_mm",
                    Between(0.0, 1.0e3),
                    "centring U of the targets it sights (SMR in its nest, prism over the mark), \
                     mm, in every direction; default 0",
                ),
                number(
                    "station_centring_mm",
                    Between(0.0, 1.0e3),
                    "centring U of the instrument over the mark of a station set up over a point, \
                     mm, in every direction",
                ),
                number(
                    "coverage_k",
                    Between(0.5, 10.0),
                    "coverage factor of the U above; default 2",
                ),
                choice::<HzDirection>("hz_direction", false, "ccw (default) or cw"),
            ],
        },
        TableSpec {
            name: "stations",
            required: true,
            key: Some("id"),
            help: "instrument set-ups",
            columns: vec![
                id("station name"),
                column("instrument", Kind::Text, true, "an instruments id"),
                column(
                    "levelled",
                    Kind::Bool,
                    false,
                    "true: z axis is the local vertical (4 unknowns); default false",
                ),
                column(
                    "free_scale",
                    Kind::Bool,
                    false,
                    "true: one more unknown, the station's scale; default false",
                ),
                column(
                    "point",
                    Kind::Text,
                    false,
                    "set up over this points id: the instrument stands over its mark",
                ),
                number(
                    "instrument_height_mm",
                    Between(-1.0e5, 1.0e5),
                    "the instrument's centre above the mark of its point, mm; default 0",
                ),
                number("x_mm", Any, "planned position x, mm (metronet plan only)"),
                number("y_mm", Any, "planned position y, mm (metronet plan only)"),
                number("z_mm", Any, "planned position z, mm (metronet plan only)"),
                number(
                    "heading_deg",
                    Any,
                    "planned azimuth of the instrument's x axis about the vertical, degrees \
                     (metronet plan only; default 0)",
                ),
            ],
        },
        TableSpec {
            name: "points",
            required: true,
            key: Some("id"),
            help: "markers, temporary markers, scale-bar ends and control points",
            columns: vec![
                id("point name"),
                choice::<Role>("role", true, "marker, temporary, scalebar or control"),
                number("x_mm", Any, "approximate x (known, for control), mm"),
                number("y_mm", Any, "approximate y, mm"),
                number("z_mm", Any, "approximate z, mm"),
                number(
                    "sigma_mm",
                    NonNegative,
                    "control points: standard deviation of the known coordinates (0 = fixed)",
                ),
                number(
                    "sigma_x_mm",
                    NonNegative,
                    "control points: standard deviation of x (overrides sigma_mm)",
                ),
                number("sigma_y_mm", NonNegative, "control points: of y (overrides sigma_mm)"),
                number(
                    "sigma_z_mm",
                    NonNegative,
                    "control points: of z (overrides sigma_mm); give only the axes known",
                ),
                number(
                    "sigma_xy_mm2",
                    Any,
                    "control points known in all three axes: covariance of x and y, mm^2 \
                     (with sigma_xz_mm2 and sigma_yz_mm2: a full covariance, as results give it)",
                ),
                number("sigma_xz_mm2", Any, "control points: covariance of x and z, mm^2"),
                number("sigma_yz_mm2", Any, "control points: covariance of y and z, mm^2"),
                column(
                    "datum",
                    Kind::Bool,
                    false,
                    "true: a datum point (GNU Gama's constrained coordinates): the free datum's inner \
                     constraints, and those of the motions the control datum leaves free, are over these \
                     points at their given x_mm, y_mm, z_mm; default false (the free datum: the markers)",
                ),
            ],
        },
        TableSpec {
            name: "observations",
            required: true,
            key: None,
            help: "one row per station and point: the mean of the repeats",
            columns: vec![
                column("station", Kind::Text, true, "a stations id"),
                column("point", Kind::Text, true, "a points id"),
                column(
                    "set",
                    Kind::Text,
                    false,
                    "the direction set of the reading's hz (any id): a station's first set (its \
                     readings without a set, else the first named) is its orientation, each later one \
                     turns the circle by an offset of its own; default: one set",
                ),
                number(
                    "hz_deg",
                    Any,
                    "horizontal angle, degrees (ccw from the instrument's x axis unless cw)",
                ),
                number(
                    "v_deg",
                    Between(0.0, 360.0),
                    "zenith angle, degrees; beyond 180 a face II reading, reduced to face I \
                     (hz + 180, 360 - v)",
                ),
                number("hz_gon", Any, "horizontal angle in gon (400 a turn), instead of hz_deg"),
                number("v_gon", Between(0.0, 400.0), "zenith angle in gon, instead of v_deg"),
                column(
                    "hz_dms",
                    Kind::Text,
                    false,
                    "horizontal angle as d-m-s text (59-59-59.628 or 59°59'59.628\"), instead of hz_deg",
                ),
                column("v_dms", Kind::Text, false, "zenith angle as d-m-s text, instead of v_deg"),
                number(
                    "az_deg",
                    Any,
                    "azimuth of the line to the point, degrees clockwise from grid north (+y), instead \
                     of hz (a gyro-theodolite's; levelled stations)",
                ),
                number("az_gon", Any, "azimuth in gon, instead of az_deg"),
                column("az_dms", Kind::Text, false, "azimuth as d-m-s text, instead of az_deg"),
                number("sd_mm", Positive, "slope distance, mm"),
                number(
                    "hd_mm",
                    Positive,
                    "horizontal distance, mm (in the instrument's horizontal plane), instead of sd_mm",
                ),
                number(
                    "target_height_mm",
                    Between(-1.0e5, 1.0e5),
                    "the target's centre above the point, along the local vertical, mm; default 0",
                ),
                number("x_mm", Any, "Cartesian reading in the instrument frame, mm"),
                number("y_mm", Any, "Cartesian reading, mm"),
                number("z_mm", Any, "Cartesian reading, mm"),
                ColumnSpec {
                    range: Between(1.0, 1.0e6),
                    ..column(
                        "n",
                        Kind::Int,
                        false,
                        "number of repeats averaged; default 1",
                    )
                },
                number(
                    "s_hz_arcsec",
                    NonNegative,
                    "sample standard deviation of the repeats (Type A)",
                ),
                number("s_v_arcsec", NonNegative, "Type A, arcsec"),
                number("s_sd_mm", NonNegative, "Type A, mm"),
                number("s_x_mm", NonNegative, "Type A, mm"),
                number("s_y_mm", NonNegative, "Type A, mm"),
                number("s_z_mm", NonNegative, "Type A, mm"),
                number(
                    "sigma_hz_arcsec",
                    Positive,
                    "stated standard deviation of hz (of the mean), arcsec: in place of the \
                     weighting rule's",
                ),
                number("sigma_v_arcsec", Positive, "stated standard deviation of v, arcsec"),
                number(
                    "sigma_az_arcsec",
                    Positive,
                    "stated standard deviation of az, arcsec (default: the instrument's hz model)",
                ),
                number("sigma_sd_mm", Positive, "stated standard deviation of sd, mm"),
                number("sigma_hd_mm", Positive, "stated standard deviation of hd, mm"),
                number("sigma_x_mm", Positive, "stated standard deviation of x, mm"),
                number("sigma_y_mm", Positive, "stated standard deviation of y, mm"),
                number("sigma_z_mm", Positive, "stated standard deviation of z, mm"),
            ],
        },
        TableSpec {
            name: "control_covariances",
            required: false,
            key: None,
            help: "covariances between the coordinates of two control points (the control datum)",
            columns: vec![
                column("point_a", Kind::Text, true, "a points id: a control point known in x, y and z"),
                column("point_b", Kind::Text, true, "a points id: another"),
                required(number("xx_mm2", Any, "covariance of a's x and b's x, mm^2")),
                required(number("xy_mm2", Any, "of a's x and b's y, mm^2")),
                required(number("xz_mm2", Any, "of a's x and b's z, mm^2")),
                required(number("yx_mm2", Any, "of a's y and b's x, mm^2")),
                required(number("yy_mm2", Any, "of a's y and b's y, mm^2")),
                required(number("yz_mm2", Any, "of a's y and b's z, mm^2")),
                required(number("zx_mm2", Any, "of a's z and b's x, mm^2")),
                required(number("zy_mm2", Any, "of a's z and b's y, mm^2")),
                required(number("zz_mm2", Any, "of a's z and b's z, mm^2")),
            ],
        },
        TableSpec {
            name: "angles",
            required: false,
            key: None,
            help: "horizontal angles read at a station from one target to another",
            columns: vec![
                column("station", Kind::Text, true, "a stations id"),
                column("from", Kind::Text, true, "a points id: the target the angle starts at"),
                column("to", Kind::Text, true, "a points id: the target it ends at"),
                number(
                    "angle_deg",
                    Any,
                    "the angle from `from` to `to`, degrees, in the sense the instrument's hz counts",
                ),
                number("angle_gon", Any, "the angle in gon, instead of angle_deg"),
                column("angle_dms", Kind::Text, false, "the angle as d-m-s text, instead of angle_deg"),
                number(
                    "sigma_angle_arcsec",
                    Positive,
                    "its standard deviation, arcsec; default sqrt(2) times the instrument's hz model \
                     (no target centring: with one, state it)",
                ),
            ],
        },
        TableSpec {
            name: "scale_bars",
            required: false,
            key: Some("id"),
            help: "calibrated lengths",
            columns: vec![
                id("scale bar name"),
                column("point_a", Kind::Text, true, "a points id"),
                column("point_b", Kind::Text, true, "a points id"),
                ColumnSpec {
                    range: Positive,
                    ..column("length_mm", Kind::Number, true, "calibrated length, mm")
                },
                ColumnSpec {
                    range: Positive,
                    ..column(
                        "sigma_mm",
                        Kind::Number,
                        true,
                        "standard deviation of the length, mm",
                    )
                },
                choice::<BarUse>("use", false, "constraint or check (default)"),
            ],
        },
        TableSpec {
            name: "height_differences",
            required: false,
            key: None,
            help: "levelled height differences between points",
            columns: vec![
                column("from", Kind::Text, true, "a points id"),
                column("to", Kind::Text, true, "a points id"),
                ColumnSpec {
                    range: Between(-1.0e7, 1.0e7),
                    ..column(
                        "dh_mm",
                        Kind::Number,
                        true,
                        "the height of 'to' less that of 'from', mm",
                    )
                },
                ColumnSpec {
                    range: Positive,
                    ..column(
                        "sigma_mm",
                        Kind::Number,
                        true,
                        "its standard deviation, mm (levelling: s_km sqrt(length in km))",
                    )
                },
            ],
        },
        TableSpec {
            name: "coordinate_differences",
            required: false,
            key: None,
            help: "coordinate differences between points (GNSS baselines, ties between trackers), \
                   in the global frame, with their covariance",
            columns: vec![
                column("from", Kind::Text, true, "a points id"),
                column("to", Kind::Text, true, "a points id"),
                required(number("dx_mm", Between(-1.0e10, 1.0e10), "x of 'to' less that of 'from', mm")),
                required(number("dy_mm", Between(-1.0e10, 1.0e10), "y of 'to' less that of 'from', mm")),
                required(number("dz_mm", Between(-1.0e10, 1.0e10), "z of 'to' less that of 'from', mm")),
                required(number("sigma_x_mm", Positive, "standard deviation of dx, mm")),
                required(number("sigma_y_mm", Positive, "standard deviation of dy, mm")),
                required(number("sigma_z_mm", Positive, "standard deviation of dz, mm")),
                number("sigma_xy_mm2", Any, "covariance of dx and dy, mm^2 (all three or none)"),
                number("sigma_xz_mm2", Any, "covariance of dx and dz, mm^2"),
                number("sigma_yz_mm2", Any, "covariance of dy and dz, mm^2"),
            ],
        },
    ]
}

/// A network as the document tables [`NetworkInput::validate`] reads back
/// to the same network, in the data model's units: the instruments'
/// figures as expanded uncertainties with coverage factor `k`, horizontal
/// angles counter-clockwise, only the observation columns some row has.
pub fn document(net: &Network, k: f64) -> Vec<Table> {
    use crate::table::Shape::Rows;
    let text = |v: &[String]| v.iter().cloned().map(Some).collect::<Vec<_>>();
    let name = |v: &[String], i: usize| Some(v[i].clone());
    let inst = &net.instruments;
    let mut instruments = Table::new("instruments", Rows);
    instruments.text("id", text(&net.instrument_names)).text(
        "kind",
        inst.iter().map(|i| Some(i.kind.as_str().into())).collect(),
    );
    // Each figure one sigma in the core, U = k sigma in the document.
    type Figure = fn(&Instrument) -> f64;
    let figures: [(&str, &str, Figure); 9] = [
        ("distance_a_mm", "mm", |i| i.distance_a_mm),
        ("distance_b_ppm", "ppm", |i| i.distance_b_ppm),
        ("angle_arcsec", "arcsec", |i| i.sigma_hz_rad / ARCSEC),
        ("angle_v_arcsec", "arcsec", |i| i.sigma_v_rad / ARCSEC),
        ("point_a_mm", "mm", |i| i.point_a_mm),
        ("point_b_ppm", "ppm", |i| i.point_b_ppm),
        ("target_centring_mm", "mm", |i| i.target_centring_mm),
        ("station_centring_mm", "mm", |i| i.station_centring_mm),
        ("coverage_k", "", |_| 1.0), // (k itself)
    ];
    for (column, unit, figure) in figures {
        instruments.number(column, unit, inst.iter().map(|i| figure(i) * k).collect());
    }
    instruments.text("hz_direction", vec![Some("ccw".into()); inst.len()]);
    let st = &net.stations;
    let mut stations = Table::new("stations", Rows);
    stations
        .text("id", text(&net.station_names))
        .text(
            "instrument",
            st.iter()
                .map(|s| name(&net.instrument_names, s.instrument))
                .collect(),
        )
        .bool("levelled", st.iter().map(|s| Some(s.levelled)).collect())
        .bool(
            "free_scale",
            st.iter().map(|s| Some(s.free_scale)).collect(),
        );
    if st.iter().any(|s| s.over.is_some()) {
        stations
            .text(
                "point",
                st.iter()
                    .map(|s| s.over.map(|o| net.point_names[o.point].clone()))
                    .collect(),
            )
            .number(
                "instrument_height_mm",
                "mm",
                st.iter()
                    .map(|s| s.over.map_or(f64::NAN, |o| o.height_mm))
                    .collect(),
            );
    }
    let pts = &net.points;
    let mut points = Table::new("points", Rows);
    points.text("id", text(&net.point_names)).text(
        "role",
        pts.iter().map(|p| Some(p.role.as_str().into())).collect(),
    );
    // A coordinate: the approximate one, or the known one of a point
    // controlled on that axis alone.
    let coordinate = |p: &Point, k: usize| {
        p.approx
            .map(|x| x[k])
            .or(p.control[k].map(|c| c.value_mm))
            .unwrap_or(f64::NAN)
    };
    if pts
        .iter()
        .any(|p| (0..3).any(|k| !coordinate(p, k).is_nan()))
    {
        for (axis, c) in ["x_mm", "y_mm", "z_mm"].iter().enumerate() {
            points.number(c, "mm", pts.iter().map(|p| coordinate(p, axis)).collect());
        }
    }
    let sigma = |p: &Point, k: usize| p.control[k].map_or(f64::NAN, |c| c.sigma_mm);
    // One sigma_mm where every control point has one for all three axes,
    // else one column per axis.
    let isotropic = pts.iter().all(|p| {
        let s = [0, 1, 2].map(|k| sigma(p, k));
        s.iter().all(|v| v.is_nan()) || (s[0] == s[1] && s[1] == s[2])
    });
    if pts.iter().any(|p| p.control.iter().any(Option::is_some)) {
        if isotropic {
            points.number("sigma_mm", "mm", pts.iter().map(|p| sigma(p, 0)).collect());
        } else {
            for (k, c) in ["sigma_x_mm", "sigma_y_mm", "sigma_z_mm"]
                .iter()
                .enumerate()
            {
                points.number(c, "mm", pts.iter().map(|p| sigma(p, k)).collect());
            }
        }
    }
    let obs = &net.observations;
    // Per row: hz, v, sd (deg, deg, mm), their Type A (arcsec, arcsec, mm),
    // x, y, z and their Type A (mm); NaN where the row has none.
    let values: Vec<[f64; 12]> = obs
        .iter()
        .map(|o| {
            let mut v = [f64::NAN; 12];
            let some = |x: Option<f64>, f: f64| x.map_or(f64::NAN, |x| x * f);
            match &o.reading {
                Reading::Spherical {
                    hz_rad,
                    v_rad,
                    sd_mm,
                    hd_mm: _,
                    az_rad: _,
                    s_hz_rad,
                    s_v_rad,
                    s_sd_mm,
                } => {
                    v[..6].copy_from_slice(&[
                        some(*hz_rad, 1.0 / DEG),
                        some(*v_rad, 1.0 / DEG),
                        some(*sd_mm, 1.0),
                        some(*s_hz_rad, 1.0 / ARCSEC),
                        some(*s_v_rad, 1.0 / ARCSEC),
                        some(*s_sd_mm, 1.0),
                    ]);
                }
                Reading::Cartesian { xyz_mm, s_xyz_mm } => {
                    v[6..9].copy_from_slice(xyz_mm.as_slice());
                    if let Some(s) = s_xyz_mm {
                        v[9..].copy_from_slice(s.as_slice());
                    }
                }
            }
            v
        })
        .collect();
    let mut observations = Table::new("observations", Rows);
    observations
        .text(
            "station",
            obs.iter()
                .map(|o| name(&net.station_names, o.station))
                .collect(),
        )
        .text(
            "point",
            obs.iter()
                .map(|o| name(&net.point_names, o.point))
                .collect(),
        );
    if net.stations.iter().any(|s| s.offsets() > 0) {
        observations.text(
            "set",
            obs.iter().map(|o| super::report::set_of(net, o)).collect(),
        );
    }
    let columns = [
        ("hz_deg", "deg"),
        ("v_deg", "deg"),
        ("sd_mm", "mm"),
        ("s_hz_arcsec", "arcsec"),
        ("s_v_arcsec", "arcsec"),
        ("s_sd_mm", "mm"),
        ("x_mm", "mm"),
        ("y_mm", "mm"),
        ("z_mm", "mm"),
        ("s_x_mm", "mm"),
        ("s_y_mm", "mm"),
        ("s_z_mm", "mm"),
    ];
    let add = |t: &mut Table, k: usize| {
        if values.iter().any(|v| !v[k].is_nan()) {
            t.number(
                columns[k].0,
                columns[k].1,
                values.iter().map(|v| v[k]).collect(),
            );
        }
    };
    for k in 0..3 {
        add(&mut observations, k);
    }
    let hd: Vec<f64> = obs
        .iter()
        .map(|o| o.reading.value(Component::Hd).unwrap_or(f64::NAN))
        .collect();
    if hd.iter().any(|d| !d.is_nan()) {
        observations.number("hd_mm", "mm", hd);
    }
    if obs.iter().any(|o| o.target_height_mm != 0.0) {
        observations.number(
            "target_height_mm",
            "mm",
            obs.iter().map(|o| o.target_height_mm).collect(),
        );
    }
    observations.integer("n", obs.iter().map(|o| i64::from(o.n)).collect());
    for k in 3..12 {
        add(&mut observations, k);
    }
    for c in Component::ALL {
        let (unit, factor) = c.unit();
        let stated: Vec<f64> = obs
            .iter()
            .map(|o| match o.sigma[c.slot()] {
                Some(s) if o.reading.value(c).is_some() => s * factor,
                _ => f64::NAN,
            })
            .collect();
        if stated.iter().any(|s| !s.is_nan()) {
            observations.number(c.sigma_column(), unit, stated);
        }
    }
    let bars = &net.scale_bars;
    let mut scale_bars = Table::new("scale_bars", Rows);
    scale_bars
        .text("id", text(&net.bar_names))
        .text(
            "point_a",
            bars.iter()
                .map(|b| name(&net.point_names, b.point_a))
                .collect(),
        )
        .text(
            "point_b",
            bars.iter()
                .map(|b| name(&net.point_names, b.point_b))
                .collect(),
        )
        .number(
            "length_mm",
            "mm",
            bars.iter().map(|b| b.length_mm).collect(),
        )
        .number("sigma_mm", "mm", bars.iter().map(|b| b.sigma_mm).collect())
        .text(
            "use",
            bars.iter().map(|b| Some(b.use_.as_str().into())).collect(),
        );
    let mut out = vec![instruments, stations, points, observations, scale_bars];
    let dh = &net.height_differences;
    if !dh.is_empty() {
        let mut t = Table::new("height_differences", Rows);
        t.text(
            "from",
            dh.iter().map(|d| name(&net.point_names, d.from)).collect(),
        )
        .text(
            "to",
            dh.iter().map(|d| name(&net.point_names, d.to)).collect(),
        )
        .number("dh_mm", "mm", dh.iter().map(|d| d.dh_mm).collect())
        .number("sigma_mm", "mm", dh.iter().map(|d| d.sigma_mm).collect());
        out.push(t);
    }
    let cd = &net.coordinate_differences;
    if !cd.is_empty() {
        // The covariance back from its whitening: C = (W^T W)^-1.
        let cov: Vec<nalgebra::Matrix3<f64>> = cd
            .iter()
            .map(|d| {
                (d.whitening.transpose() * d.whitening)
                    .try_inverse()
                    .expect("a whitening is invertible")
            })
            .collect();
        let mut t = Table::new("coordinate_differences", Rows);
        t.text(
            "from",
            cd.iter().map(|d| name(&net.point_names, d.from)).collect(),
        )
        .text(
            "to",
            cd.iter().map(|d| name(&net.point_names, d.to)).collect(),
        );
        for (k, c) in ["dx_mm", "dy_mm", "dz_mm"].iter().enumerate() {
            t.number(c, "mm", cd.iter().map(|d| d.d_mm[k]).collect());
        }
        for (k, c) in ["sigma_x_mm", "sigma_y_mm", "sigma_z_mm"]
            .iter()
            .enumerate()
        {
            t.number(c, "mm", cov.iter().map(|m| m[(k, k)].sqrt()).collect());
        }
        for (c, (a, b)) in [
            ("sigma_xy_mm2", (0, 1)),
            ("sigma_xz_mm2", (0, 2)),
            ("sigma_yz_mm2", (1, 2)),
        ] {
            t.number(c, "mm2", cov.iter().map(|m| m[(a, b)]).collect());
        }
        out.push(t);
    }
    let groups = &net.control_groups;
    if !groups.is_empty() {
        // Each pair of a group's points whose covariance block is not zero.
        let mut pairs = Vec::new();
        for g in groups {
            for a in 0..g.points.len() {
                for b in a + 1..g.points.len() {
                    let block = g.covariance.view((3 * a, 3 * b), (3, 3)).into_owned();
                    if block.iter().any(|v| *v != 0.0) {
                        pairs.push((g.points[a], g.points[b], block));
                    }
                }
            }
        }
        let mut t = Table::new("control_covariances", Rows);
        t.text(
            "point_a",
            pairs.iter().map(|p| name(&net.point_names, p.0)).collect(),
        )
        .text(
            "point_b",
            pairs.iter().map(|p| name(&net.point_names, p.1)).collect(),
        );
        for (k, c) in super::input::CROSS_COLUMNS.iter().enumerate() {
            t.number(
                c,
                "mm2",
                pairs.iter().map(|p| p.2[(k / 3, k % 3)]).collect(),
            );
        }
        out.push(t);
    }
    let angles = &net.angles;
    if !angles.is_empty() {
        let mut t = Table::new("angles", Rows);
        t.text(
            "station",
            angles
                .iter()
                .map(|a| name(&net.station_names, a.station))
                .collect(),
        )
        .text(
            "from",
            angles
                .iter()
                .map(|a| name(&net.point_names, a.from))
                .collect(),
        )
        .text(
            "to",
            angles
                .iter()
                .map(|a| name(&net.point_names, a.to))
                .collect(),
        )
        .number(
            "angle_deg",
            "deg",
            angles.iter().map(|a| a.angle_rad / DEG).collect(),
        )
        .number(
            "sigma_angle_arcsec",
            "arcsec",
            angles.iter().map(|a| a.sigma_rad / ARCSEC).collect(),
        );
        out.push(t);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::input::NetworkInput;
    use crate::network::simulate::RocketSled;

    /// A simulated network written as its document tables reads back as the
    /// same network.
    #[test]
    fn document_round_trip() {
        let sim = RocketSled {
            markers: 20,
            ..Default::default()
        }
        .simulate();
        let mut net = sim.network;
        // Stated sigmas on some readings, and a target centring.
        net.observations[3].sigma = [Some(2e-6), None, Some(0.3)];
        net.observations[7].sigma = [None, Some(4e-6), None];
        net.instruments[0].target_centring_mm = 0.4;
        let net = &net;
        let back = NetworkInput {
            tables: document(net, 2.0)
                .into_iter()
                .map(std::sync::Arc::new)
                .collect(),
            planned: false,
        }
        .validate()
        .unwrap();
        assert_eq!(back.point_names, net.point_names);
        assert_eq!(back.station_names, net.station_names);
        assert_eq!(back.observations.len(), net.observations.len());
        for (a, b) in back.observations.iter().zip(&net.observations) {
            assert_eq!((a.station, a.point, a.n), (b.station, b.point, b.n));
            for (x, y) in a.sigma.iter().zip(&b.sigma) {
                assert_eq!(x.is_some(), y.is_some());
                assert!((x.unwrap_or(0.0) - y.unwrap_or(0.0)).abs() < 1e-15 * y.unwrap_or(1.0));
            }
            let (
                Reading::Spherical {
                    hz_rad: h1,
                    v_rad: v1,
                    sd_mm: d1,
                    ..
                },
                Reading::Spherical {
                    hz_rad: h2,
                    v_rad: v2,
                    sd_mm: d2,
                    ..
                },
            ) = (&a.reading, &b.reading)
            else {
                panic!("spherical")
            };
            assert!((h1.unwrap() - h2.unwrap()).abs() < 1e-15);
            assert!((v1.unwrap() - v2.unwrap()).abs() < 1e-15);
            assert_eq!(d1, d2);
        }
        for (a, b) in back.instruments.iter().zip(&net.instruments) {
            assert!((a.sigma_hz_rad - b.sigma_hz_rad).abs() < 1e-18);
            assert!((a.sigma_v_rad - b.sigma_v_rad).abs() < 1e-18);
            assert!((a.distance_a_mm - b.distance_a_mm).abs() < 1e-15);
            assert!((a.target_centring_mm - b.target_centring_mm).abs() < 1e-15);
        }
    }
}
