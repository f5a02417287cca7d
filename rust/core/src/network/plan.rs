//! Pre-analysis: the expected precision of a planned network from its
//! layout alone. The covariance of a least-squares adjustment depends on the
//! geometry and the weights, not on the values measured; so the planned
//! readings are computed from the planned coordinates and set-ups (exact),
//! the network adjusted, and the covariances taken a priori (sigma0 = 1).
//! Redundancy numbers and minimal detectable biases are design quantities
//! too, and come out as in any adjustment.

use super::adjust::adjust;
use super::model::{raised, vertical, Component, Pose};
use super::result::Adjustment;
use super::settings::{CovarianceKind, Settings, VarianceComponents};
use super::types::{EarthModel, Network, Reading, SetUp};
use crate::conventions::rot_z;
use crate::{Error, InputProblem, Result};

/// The planned readings of `net` (whose observations say which components
/// each station will read; their values are ignored) from the points'
/// approximate coordinates and the stations' set-ups.
pub fn planned_readings(net: &Network, earth: &EarthModel) -> Result<Network> {
    let Some(setups) = net.setups.as_deref() else {
        return Err(Error::InvalidInput {
            problems: vec![InputProblem::of(
                "stations",
                None,
                "a pre-analysis needs every station's planned position (x_mm, y_mm, z_mm)",
            )],
        });
    };
    let problems: Vec<InputProblem> = (net.points.iter().enumerate())
        .filter(|(_, p)| p.approx.is_none())
        .map(|(i, _)| {
            InputProblem::at(
                "points",
                i,
                Some("x_mm"),
                "a planned point needs its coordinates",
            )
        })
        .collect();
    Error::check(problems)?;
    let approx = |p: usize| net.points[p].approx.expect("checked");
    let poses: Vec<Pose> = net
        .stations
        .iter()
        .zip(setups)
        .map(|(st, s): (_, &SetUp)| {
            // A station over a point stands there, raised by its height.
            let t = s.position_mm.unwrap_or_else(|| {
                let over = st
                    .over
                    .expect("a set-up without a position is over a point");
                raised(earth, &approx(over.point), over.height_mm).0
            });
            Pose {
                t,
                r: vertical(&t, earth).0 * rot_z(s.heading_rad),
                kappa: s.heading_rad,
                s: 1.0,
                levelled: st.levelled,
                free_scale: st.free_scale,
                // A planned set's circle reads as the first's.
                sets: vec![0.0; st.offsets()],
            }
        })
        .collect();
    let mut planned = net.clone();
    for o in planned.observations.iter_mut() {
        let target = raised(earth, &approx(o.point), o.target_height_mm).0;
        let (x, _, _) = poses[o.station].local(earth, &target);
        o.reading = match &o.reading {
            Reading::Spherical {
                hz_rad,
                az_rad,
                v_rad,
                sd_mm,
                hd_mm,
                ..
            } => {
                let sd = x.norm();
                let mut v = (x.z / sd).acos();
                // The adjustment corrects a levelled station's zenith angles for
                // refraction; the reading is before it.
                if net.stations[o.station].levelled {
                    v -= earth.refraction_rad(sd, v);
                }
                Reading::Spherical {
                    hz_rad: hz_rad.map(|_| x.y.atan2(x.x)),
                    v_rad: v_rad.map(|_| v),
                    sd_mm: sd_mm.map(|_| sd),
                    hd_mm: hd_mm.map(|_| x.xy().norm()),
                    az_rad: az_rad.map(|_| {
                        let (az, _) = Component::Az.predict(&x);
                        let (part, _) = Component::Az
                            .station_part(&poses[o.station])
                            .expect("an azimuth's station part");
                        az + part
                    }),
                    s_hz_rad: None,
                    s_v_rad: None,
                    s_sd_mm: None,
                }
            }
            Reading::Cartesian { .. } => Reading::Cartesian {
                xyz_mm: x,
                s_xyz_mm: None,
            },
        };
    }
    for a in planned.angles.iter_mut() {
        let pose = &poses[a.station];
        let [from, to] = [a.from, a.to].map(|p| pose.local(earth, &approx(p)).0);
        a.angle_rad = to.y.atan2(to.x) - from.y.atan2(from.x);
    }
    Ok(planned)
}

/// The pre-analysis of a planned network: the adjustment of its planned
/// readings with a-priori covariances and reliability (whatever the
/// settings `covariance` and `reliability` say), without data snooping,
/// robust estimation or Monte Carlo.
pub fn pre_analysis(net: &Network, settings: &Settings) -> Result<Adjustment> {
    let planned = planned_readings(net, &settings.earth)?;
    let settings = Settings {
        covariance: CovarianceKind::APriori,
        reliability: true,
        snooping: None,
        robust: None,
        monte_carlo: None,
        variance_components: VarianceComponents::None,
        ..settings.clone()
    };
    let mut adj = adjust(&planned, &settings)?;
    adj.pre_analysis = true;
    Ok(adj)
}
