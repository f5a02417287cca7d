//! Pre-analysis: the expected precision of a planned network from its
//! layout alone. The covariance of a least-squares adjustment depends on the
//! geometry and the weights, not on the values measured; so the planned
//! readings are computed from the planned coordinates and set-ups (exact),
//! the network adjusted, and the covariances taken a priori (sigma0 = 1).
//! Redundancy numbers and minimal detectable biases are design quantities
//! too, and come out as in any adjustment.

use super::adjust::{adjust, Adjustment};
use super::model::{vertical, Pose};
use super::types::{EarthModel, Network, Reading, Settings};
use crate::conventions::rot_z;
use crate::{Error, InputProblem, Result};
use nalgebra::Vector3;

/// A planned set-up: where the instrument stands and which way its x axis
/// points (the azimuth about the local vertical); set up level.
#[derive(Clone, Copy, Debug)]
pub struct SetUp {
    pub position_mm: Vector3<f64>,
    pub heading_rad: f64,
}

/// The planned readings of `net` (whose observations say which components
/// each station will read; their values are ignored) from the points'
/// approximate coordinates and the set-ups.
pub fn planned_readings(net: &Network, earth: &EarthModel, setups: &[SetUp]) -> Result<Network> {
    let mut problems = Vec::new();
    for (i, p) in net.points.iter().enumerate() {
        if p.approx.is_none() {
            problems.push(InputProblem {
                field: "points".into(),
                index: i,
                reason: "a planned point needs its coordinates (x_mm, y_mm, z_mm)".into(),
            });
        }
    }
    if setups.len() != net.stations.len() {
        return Err(Error::ShapeMismatch {
            what: "planned set-ups".into(),
            expected: net.stations.len(),
            got: setups.len(),
        });
    }
    if !problems.is_empty() {
        return Err(Error::InvalidInput { problems });
    }
    let poses: Vec<Pose> = net
        .stations
        .iter()
        .zip(setups)
        .map(|(st, s)| Pose {
            t: s.position_mm,
            r: vertical(&s.position_mm, earth).0 * rot_z(s.heading_rad),
            kappa: s.heading_rad,
            s: 1.0,
            levelled: st.levelled,
            free_scale: st.free_scale,
        })
        .collect();
    let mut planned = net.clone();
    for o in planned.observations.iter_mut() {
        let point = net.points[o.point].approx.expect("checked");
        let (x, _, _) = poses[o.station].local(earth, &point);
        o.reading = match &o.reading {
            Reading::Spherical {
                hz_rad,
                v_rad,
                sd_mm,
                ..
            } => {
                let sd = x.norm();
                let mut v = (x.z / sd).acos();
                // The adjustment corrects a levelled station's zenith angles for
                // refraction (v + k d / 2R); the reading is before it.
                if let (
                    EarthModel::Sphere {
                        radius_mm,
                        refraction_k,
                    },
                    true,
                ) = (earth, net.stations[o.station].levelled)
                {
                    v -= refraction_k * sd * v.sin() / (2.0 * radius_mm);
                }
                Reading::Spherical {
                    hz_rad: hz_rad.map(|_| x.y.atan2(x.x)),
                    v_rad: v_rad.map(|_| v),
                    sd_mm: sd_mm.map(|_| sd),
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
    Ok(planned)
}

/// The pre-analysis of a planned network: the adjustment of its planned
/// readings with a-priori covariances.
pub fn pre_analysis(net: &Network, settings: &Settings, setups: &[SetUp]) -> Result<Adjustment> {
    let planned = planned_readings(net, &settings.earth, setups)?;
    let settings = Settings {
        a_priori: true,
        snooping: None,
        robust: None,
        monte_carlo: None,
        ..settings.clone()
    };
    adjust(&planned, &settings)
}
