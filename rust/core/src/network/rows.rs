//! The observations as scalar rows with their standard deviations: the
//! readings' components weighted by the chosen rule ([LiQuLi2020] eqs.
//! 7-12 for the Lagrange rule), zenith angles of levelled stations corrected
//! for refraction, the centring of stations set up over points, constraint
//! scale bars, height differences and weighted control coordinates.

use super::initial::local_point;
use super::model::Component;
use super::result::RowKind;
use super::settings::{Datum, Settings, Weighting};
use super::types::*;
use crate::{Error, InputProblem, Result};
use nalgebra::Vector3;

/// One scalar observation: what it measures, its value and sigma.
#[derive(Clone, Debug)]
pub(super) struct Row {
    pub kind: RowKind,
    /// Measured value (zenith angles corrected for refraction).
    pub value: f64,
    pub sigma: f64,
}

/// Weight and correct the readings into scalar rows; every reading
/// without a usable standard deviation is reported.
pub(super) fn rows(net: &Network, settings: &Settings) -> Result<Vec<Row>> {
    let mut out = Vec::new();
    let mut problems = Vec::new();
    let lagrange = (settings.weighting == Weighting::Lagrange).then(|| lagrange_weights(net));
    for (i, o) in net.observations.iter().enumerate() {
        let inst = &net.instruments[net.stations[o.station].instrument];
        let n = f64::from(o.n.max(1)).sqrt();
        let full = local_point(&o.reading);
        // The target's centring, c in every direction, as the instrument
        // model's part of each component: c on a length, c over the
        // distance (horizontal for hz) on an angle; an angle read without
        // a distance cannot take it.
        let c = inst.target_centring_mm;
        if let Reading::Spherical {
            hz_rad,
            az_rad,
            v_rad,
            sd_mm: None,
            hd_mm: None,
            ..
        } = &o.reading
        {
            let model = matches!(
                settings.weighting,
                Weighting::Instrument | Weighting::Combined
            );
            let unstated: Vec<&str> = [
                (hz_rad, Component::Hz),
                (az_rad, Component::Az),
                (v_rad, Component::V),
            ]
            .iter()
            .filter(|(x, a)| x.is_some() && o.sigma[a.slot()].is_none())
            .map(|(_, a)| a.sigma_column())
            .collect();
            if c > 0.0 && model && !unstated.is_empty() {
                problems.push(InputProblem::at(
                    "observations",
                    i,
                    Some("sd_mm"),
                    format!(
                        "the instrument's target_centring_mm needs the distance to turn it into an \
                         angle: give sd_mm or hd_mm, or {}",
                        unstated.join(" and ")
                    ),
                ));
            }
        }
        let mut push = |component: Component,
                        value: f64,
                        instrument: f64,
                        type_a: Option<f64>,
                        unit: f64| {
            let stated = o.sigma[component.slot()];
            if stated.is_some() && settings.weighting == Weighting::Lagrange {
                problems.push(InputProblem::at(
                    "observations",
                    i,
                    Some(component.sigma_column()),
                    "a stated standard deviation under lagrange weighting, which derives every \
                     weight from the repeats' Type A figures: leave it out or choose another \
                     weighting",
                ));
                return;
            }
            let sigma = stated.or(match settings.weighting {
                Weighting::Instrument => Some(instrument),
                Weighting::TypeA => type_a.map(|s| s / n),
                Weighting::Combined => Some(type_a.map_or(instrument, |s| instrument.hypot(s / n))),
                // [LiQuLi2020] eq. (12): the weight multiplies the residual, in mm.
                Weighting::Lagrange => lagrange.as_ref().and_then(|w| w[i]).map(|w| unit / w),
            });
            match sigma {
                // Beyond 1e-12 to 1e12 (mm or rad) a weight is no longer a number to trust.
                Some(s) if (1e-12..=1e12).contains(&s) => out.push(Row {
                    kind: RowKind::Reading { obs: i, component },
                    value,
                    sigma: s,
                }),
                _ => problems.push(InputProblem::at(
                    "observations",
                    i,
                    None,
                    format!(
                        "no usable standard deviation for {} under {} weighting (the s_* column of the \
                         repeats, or a positive instrument uncertainty; 1e-12 to 1e12 mm or rad)",
                        component.as_str(),
                        settings.weighting.as_str()
                    ),
                )),
            }
        };
        match &o.reading {
            Reading::Spherical {
                hz_rad,
                az_rad,
                v_rad,
                sd_mm,
                hd_mm,
                s_hz_rad,
                s_v_rad,
                s_sd_mm,
            } => {
                let sd_for_units = sd_mm.or_else(|| full.map(|x| x.norm())).unwrap_or(1.0);
                let sin_v = v_rad.map_or(1.0, |v| v.sin().abs().max(1e-3));
                // The slope distance, read or from the horizontal one.
                let slope = sd_mm.or(hd_mm.map(|hd| hd / sin_v));
                // Without a distance the angles' part is refused above.
                let centring = |over: f64| slope.map_or(0.0, |sd| c / (sd * over));
                if let Some(hz) = hz_rad {
                    push(
                        Component::Hz,
                        *hz,
                        inst.sigma_hz_rad.hypot(centring(sin_v)),
                        *s_hz_rad,
                        1.0 / (sd_for_units * sin_v),
                    );
                }
                if let Some(az) = az_rad {
                    // As a direction of the instrument; no Type A figure.
                    push(
                        Component::Az,
                        *az,
                        inst.sigma_hz_rad.hypot(centring(sin_v)),
                        None,
                        1.0 / (sd_for_units * sin_v),
                    );
                }
                if let Some(v) = v_rad {
                    let refraction = match (net.stations[o.station].levelled, slope) {
                        (true, Some(sd)) => settings.earth.refraction_rad(sd, *v),
                        _ => 0.0,
                    };
                    push(
                        Component::V,
                        v + refraction,
                        inst.sigma_v_rad.hypot(centring(1.0)),
                        *s_v_rad,
                        1.0 / sd_for_units,
                    );
                }
                let distance =
                    |d: f64| (inst.distance_a_mm + inst.distance_b_ppm * 1e-6 * d).hypot(c);
                if let Some(sd) = sd_mm {
                    push(Component::Sd, *sd, distance(*sd), *s_sd_mm, 1.0);
                }
                if let Some(hd) = hd_mm {
                    push(Component::Hd, *hd, distance(*hd), None, 1.0);
                }
            }
            Reading::Cartesian { xyz_mm, s_xyz_mm } => {
                let sigma = (inst.point_a_mm + inst.point_b_ppm * 1e-6 * xyz_mm.norm()).hypot(c);
                for (k, c) in [Component::X, Component::Y, Component::Z]
                    .into_iter()
                    .enumerate()
                {
                    push(c, xyz_mm[k], sigma, s_xyz_mm.map(|s| s[k]), 1.0);
                }
            }
        }
    }
    for (b, bar) in net.scale_bars.iter().enumerate() {
        if bar.use_ == BarUse::Constraint {
            out.push(Row {
                kind: RowKind::Bar { bar: b },
                value: bar.length_mm,
                sigma: bar.sigma_mm,
            });
        }
    }
    for (index, d) in net.height_differences.iter().enumerate() {
        out.push(Row {
            kind: RowKind::HeightDifference { index },
            value: d.dh_mm,
            sigma: d.sigma_mm,
        });
    }
    for (index, d) in net.coordinate_differences.iter().enumerate() {
        let white = d.whitening * d.d_mm;
        for axis in 0..3 {
            out.push(Row {
                kind: RowKind::CoordinateDifference { index, axis },
                value: white[axis],
                sigma: 1.0,
            });
        }
    }
    for (index, a) in net.angles.iter().enumerate() {
        out.push(Row {
            kind: RowKind::Angle { index },
            value: a.angle_rad,
            sigma: a.sigma_rad,
        });
    }
    for (station, st) in net.stations.iter().enumerate() {
        if !st.oriented {
            out.push(Row {
                kind: RowKind::Orientation { station },
                value: 0.0,
                sigma: 1.0,
            });
        }
    }
    for (st, station) in net.stations.iter().enumerate() {
        if station.over.is_some() {
            let sigma = net.instruments[station.instrument].station_centring_mm;
            for axis in 0..3 {
                out.push(Row {
                    kind: RowKind::Centring { station: st, axis },
                    value: 0.0,
                    sigma,
                });
            }
        }
    }
    if settings.datum == Datum::Control {
        for (group, g) in net.control_groups.iter().enumerate() {
            let white = &g.whitening * &g.values_mm;
            for (row, value) in white.iter().enumerate() {
                out.push(Row {
                    kind: RowKind::ControlGroup { group, row },
                    value: *value,
                    sigma: 1.0,
                });
            }
        }
        let mut grouped = vec![false; net.points.len()];
        for p in net.control_groups.iter().flat_map(|g| &g.points) {
            grouped[*p] = true;
        }
        for (p, point) in net.points.iter().enumerate() {
            if grouped[p] {
                continue;
            }
            if let Some(w) = &point.control_whitening {
                // A full covariance: the whitened rows W v, sigma 1 each.
                let v =
                    Vector3::from_fn(|k, _| point.control[k].expect("all three known").value_mm);
                let white = w * v;
                for axis in 0..3 {
                    out.push(Row {
                        kind: RowKind::Control { point: p, axis },
                        value: white[axis],
                        sigma: 1.0,
                    });
                }
                continue;
            }
            // Control of the axes the network adjusts (a plan network's x
            // and y, a height network's z).
            for (axis, known) in point.control.iter().enumerate() {
                if !settings.dimension.adjusts(axis) {
                    continue;
                }
                if let Some(k) = known.filter(|k| k.sigma_mm > 0.0) {
                    out.push(Row {
                        kind: RowKind::Control { point: p, axis },
                        value: k.value_mm,
                        sigma: k.sigma_mm,
                    });
                }
            }
        }
    }
    Error::check(problems)?;
    Ok(out)
}

/// [LiQuLi2020] eqs. (7)-(11): for every point, the stations that see it get
/// weights proportional to 1 / (u_x^2 + u_y^2 + u_z^2) of their Type A
/// uncertainties of the mean, normalised to sum 1 (the closed form of the
/// Lagrange minimisation). `None` where a reading has no Type A figures.
fn lagrange_weights(net: &Network) -> Vec<Option<f64>> {
    let u2: Vec<Option<f64>> = net
        .observations
        .iter()
        .map(|o| {
            let n = f64::from(o.n.max(1));
            match &o.reading {
                Reading::Cartesian { s_xyz_mm, .. } => s_xyz_mm.map(|s| s.norm_squared() / n),
                Reading::Spherical {
                    v_rad,
                    sd_mm,
                    s_hz_rad,
                    s_v_rad,
                    s_sd_mm,
                    ..
                } => {
                    let (sd, v) = (
                        sd_mm.unwrap_or(0.0),
                        v_rad.unwrap_or(std::f64::consts::FRAC_PI_2),
                    );
                    Some(
                        (s_sd_mm.unwrap_or(0.0).powi(2)
                            + sd * sd
                                * (s_v_rad.unwrap_or(0.0).powi(2)
                                    + (v.sin() * s_hz_rad.unwrap_or(0.0)).powi(2)))
                            / n,
                    )
                    .filter(|u| *u > 0.0)
                }
            }
        })
        .collect();
    let mut total = vec![0.0; net.points.len()];
    for (o, u) in net.observations.iter().zip(&u2) {
        if let Some(u) = u {
            total[o.point] += 1.0 / u;
        }
    }
    net.observations
        .iter()
        .zip(&u2)
        .map(|(o, u)| u.map(|u| (1.0 / u) / total[o.point]))
        .collect()
}

/// The station and point a row joins: a reading's, or a set-up's station
/// and the point it stands over.
pub(super) fn station_point(net: &Network, kind: RowKind) -> Option<(usize, usize)> {
    match kind {
        RowKind::Reading { obs, .. } => {
            let o = &net.observations[obs];
            Some((o.station, o.point))
        }
        RowKind::Centring { station, .. } => Some((
            station,
            net.stations[station]
                .over
                .expect("set up over a point")
                .point,
        )),
        _ => None,
    }
}

/// The station a row is read at: a reading's, a centring's or an angle's.
pub(super) fn station_of(net: &Network, kind: RowKind) -> Option<usize> {
    match kind {
        RowKind::Angle { index } => Some(net.angles[index].station),
        RowKind::Orientation { station } => Some(station),
        _ => station_point(net, kind).map(|(s, _)| s),
    }
}

/// The two points a scale bar's length, a height difference or a
/// coordinate difference joins.
pub(super) fn point_pair(net: &Network, kind: RowKind) -> Option<(usize, usize)> {
    match kind {
        RowKind::Bar { bar } => Some((net.scale_bars[bar].point_a, net.scale_bars[bar].point_b)),
        RowKind::HeightDifference { index } => {
            let d = &net.height_differences[index];
            Some((d.from, d.to))
        }
        RowKind::CoordinateDifference { index, .. } => {
            let d = &net.coordinate_differences[index];
            Some((d.from, d.to))
        }
        _ => None,
    }
}

/// The points a row measures.
pub(super) fn observed_points(net: &Network, kind: RowKind) -> impl Iterator<Item = usize> {
    let mut out = [None; GROUP_POINTS];
    let (a, b) = match kind {
        RowKind::Reading { .. } | RowKind::Centring { .. } => {
            (station_point(net, kind).expect("a station's row").1, None)
        }
        RowKind::Angle { index } => (net.angles[index].from, Some(net.angles[index].to)),
        RowKind::Bar { .. }
        | RowKind::HeightDifference { .. }
        | RowKind::CoordinateDifference { .. } => {
            let (a, b) = point_pair(net, kind).expect("two points");
            (a, Some(b))
        }
        RowKind::Control { point, .. } => (point, None),
        RowKind::ControlGroup { group, .. } => {
            for (o, p) in out.iter_mut().zip(&net.control_groups[group].points) {
                *o = Some(*p);
            }
            return out.into_iter().flatten();
        }
        RowKind::Orientation { .. } => return out.into_iter().flatten(),
    };
    (out[0], out[1]) = (Some(a), b);
    out.into_iter().flatten()
}
