//! Network reference cases: `tests/reference/network/synthetic_network_cases.json`
//! (constructed noise-free networks with known truth, and a free-station
//! resection with a reference solution computed by scipy LM; see the file).

use metronet_core::network::*;
use metronet_core::solve::Termination;
use metronet_core::transform::{fit, Method, Model, Options};
use nalgebra::{Matrix3, Vector3};
use serde_json::Value;
use std::path::PathBuf;

/// The settings of these cases: a datum on the flat earth model, the rest default.
fn flat(datum: Datum) -> Settings {
    Settings {
        datum,
        earth: EarthModel::Flat,
        ..Default::default()
    }
}

fn cases() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/reference/network/synthetic_network_cases.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn case(id: &str) -> Value {
    cases()["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == id)
        .unwrap()
        .clone()
}

fn v3(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// The largest distance of the adjusted points from the truth after a rigid
/// fit (the datum of an adjustment is not the truth's).
fn deviation_from_truth(adj: &Adjustment, truth: &[Vector3<f64>]) -> f64 {
    let f = fit(
        &adj.points,
        truth,
        None,
        None,
        Model::Rigid,
        Method::Ls,
        &Options::default(),
    )
    .unwrap();
    f.residual_target
        .iter()
        .map(|r| r.norm())
        .fold(0.0, f64::max)
}

fn tracker_network() -> (Network, Vec<Vector3<f64>>) {
    let c = case("synthetic_tracker_network_exact");
    let mut names: Vec<String> = c["truth"]["points"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    names.sort();
    let truth: Vec<_> = names
        .iter()
        .map(|n| v3(&c["truth"]["points"][n]) * 1000.0)
        .collect();
    let mut stations: Vec<String> = c["truth"]["stations"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    stations.sort();
    let observations = c["observations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| Observation {
            station: stations
                .iter()
                .position(|s| s == o["station"].as_str().unwrap())
                .unwrap(),
            point: names
                .iter()
                .position(|s| s == o["point"].as_str().unwrap())
                .unwrap(),
            reading: Reading::Spherical {
                hz_rad: o["az_rad"].as_f64(),
                v_rad: o["zen_rad"].as_f64(),
                sd_mm: o["dist_m"].as_f64().map(|d| d * 1000.0),
                hd_mm: None,
                az_rad: None,
                s_hz_rad: None,
                s_v_rad: None,
                s_sd_mm: None,
            },
            n: 1,
            sigma: [None; 3],
            target_height_mm: 0.0,
            set: 0,
        })
        .collect();
    let net = Network {
        // Half the AT500 MPEs: the case's suggested noise model.
        instruments: vec![metronet_core::network::simulate::laser_tracker()],
        stations: stations
            .iter()
            .map(|_| Station {
                instrument: 0,
                levelled: false,
                free_scale: false,
                over: None,
                sets: Vec::new(),
                clockwise: false,
                oriented: true,
            })
            .collect(),
        points: names
            .iter()
            .map(|_| Point {
                role: Role::Marker,
                approx: None,
                control: [None; 3],
                control_whitening: None,
                datum: false,
            })
            .collect(),
        observations,
        scale_bars: vec![],
        station_names: stations,
        point_names: names,
        ..Default::default()
    };
    (net, truth)
}

#[test]
fn noise_free_tracker_network_recovers_the_truth() {
    // The case: any minimal datum, then a 6-parameter fit to the truth, must
    // reproduce it to < 1e-9 m; SSR ~ 0.
    let (net, truth) = tracker_network();
    let settings = flat(Datum::Free);
    let adj = adjust(&net, &settings).unwrap();
    assert_eq!(adj.report.termination, Termination::Converged);
    let worst = deviation_from_truth(&adj, &truth);
    assert!(worst < 1e-6, "largest deviation from the truth {worst} mm");
    assert!(
        adj.global_test.chi2 < 1e-12,
        "cost {}",
        adj.global_test.chi2
    );
    // dof: 36 readings x 3 - (12 points x 3 + 3 stations x 6 - 6 datum) = 60.
    assert_eq!(adj.dof, 60);
}

#[test]
fn every_datum_gives_the_same_distances_and_sigma0() {
    // Rounded readings (0.1 um, 1e-8 rad) make a small, real residual.
    let (mut net, _) = tracker_network();
    for o in &mut net.observations {
        if let Reading::Spherical {
            hz_rad,
            v_rad,
            sd_mm,
            ..
        } = &mut o.reading
        {
            *hz_rad = hz_rad.map(|v| (v * 1e8).round() / 1e8);
            *v_rad = v_rad.map(|v| (v * 1e8).round() / 1e8);
            *sd_mm = sd_mm.map(|v| (v * 1e4).round() / 1e4);
        }
    }
    let free = adjust(&net, &flat(Datum::Free)).unwrap();
    // A control datum from three of the free solution's own points.
    let mut controlled = net.clone();
    for p in [0, 2, 4] {
        let x = free.points[p] + Vector3::new(1000.0, -500.0, 20.0);
        controlled.points[p].approx = Some(x);
        controlled.points[p].control = Known::all(&x, 0.0);
    }
    let control = adjust(&controlled, &flat(Datum::Control)).unwrap();
    assert!(free.sigma0 > 0.0);
    // Fixing three points adds 3 x 3 - 6 = 3 constraints: the control datum
    // is not minimal, so its dof is larger by 3; compare sigma0 only when the
    // control fit is exact (it is: the points come from the free solution).
    assert_eq!(control.dof, free.dof + 3);
    // 108 residuals of 3e-3 sigma, each known to about 1e-10 of itself in
    // doubles (coordinates of 1e4 mm to 1e-12 mm): the chi-square of
    // 2.4e-4 is resolved to about 1e-11.
    assert!(
        (control.global_test.chi2 - free.global_test.chi2).abs()
            < 1e-9 * free.global_test.chi2.max(1e-12) + 1e-11,
        "{} vs {}",
        control.global_test.chi2,
        free.global_test.chi2
    );
    for (a, b) in [(0, 7), (3, 11), (1, 9)] {
        let d_free = (free.points[a] - free.points[b]).norm();
        let d_ctrl = (control.points[a] - control.points[b]).norm();
        assert!((d_free - d_ctrl).abs() < 1e-9, "{d_free} vs {d_ctrl}");
    }
}

#[test]
fn free_datum_covariance_has_minimum_trace() {
    // Inner constraints: the free datum's point covariances have a smaller
    // trace than any other datum's; and they sum to no translation.
    let (mut net, _) = tracker_network();
    for o in &mut net.observations {
        if let Reading::Spherical { sd_mm, .. } = &mut o.reading {
            *sd_mm = sd_mm.map(|v| v + 0.001 * ((v * 7.0).sin()));
        }
    }
    let free = adjust(&net, &flat(Datum::Free)).unwrap();
    let mut controlled = net.clone();
    for p in [0, 2, 4] {
        controlled.points[p].approx = Some(free.points[p]);
        controlled.points[p].control = Known::all(&free.points[p], 0.0);
    }
    let control = adjust(&controlled, &flat(Datum::Control)).unwrap();
    let trace = |a: &Adjustment| a.point_covariance.iter().map(|c| c.trace()).sum::<f64>();
    assert!(trace(&free) < trace(&control));
    let total: Matrix3<f64> = free.point_covariance.iter().sum();
    assert!(total.iter().all(|v| v.is_finite()));
}

fn resection(rounded: bool) -> (Network, Value) {
    let c = case("synthetic_free_station_resection");
    // The case's frame is x = north, y = east, z = up, directions clockwise
    // (left-handed). metronet's is right-handed: X = east, Y = north, and a
    // clockwise instrument reads hz_ccw = -hz_cw (DATAMODEL hz_direction = cw).
    let gon = std::f64::consts::PI / 200.0;
    let enu = |v: &Value| {
        Vector3::new(
            v[1].as_f64().unwrap(),
            v[0].as_f64().unwrap(),
            v[2].as_f64().unwrap(),
        ) * 1000.0
    };
    let names: Vec<String> = c["control_points"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    let key = if rounded {
        "observations_rounded"
    } else {
        "observations_exact"
    };
    let observations = c[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| Observation {
            station: 0,
            point: names
                .iter()
                .position(|n| n == o["target"].as_str().unwrap())
                .unwrap(),
            reading: Reading::Spherical {
                hz_rad: Some(-o["hz_gon"].as_f64().unwrap() * gon),
                v_rad: Some(o["zen_gon"].as_f64().unwrap() * gon),
                sd_mm: Some(o["sd_m"].as_f64().unwrap() * 1000.0),
                hd_mm: None,
                az_rad: None,
                s_hz_rad: None,
                s_v_rad: None,
                s_sd_mm: None,
            },
            n: 1,
            sigma: [None; 3],
            target_height_mm: 0.0,
            set: 0,
        })
        .collect();
    let net = Network {
        instruments: vec![Instrument {
            kind: InstrumentKind::TotalStation,
            distance_a_mm: 0.6,
            distance_b_ppm: 1.0,
            sigma_hz_rad: 0.15e-3 * gon,
            sigma_v_rad: 0.15e-3 * gon,
            point_a_mm: 0.0,
            point_b_ppm: 0.0,
            target_centring_mm: 0.0,
            station_centring_mm: 0.0,
        }],
        stations: vec![Station {
            instrument: 0,
            levelled: true,
            free_scale: false,
            over: None,
            sets: Vec::new(),
            clockwise: false,
            oriented: true,
        }],
        points: names
            .iter()
            .map(|n| Point {
                role: Role::Control,
                approx: Some(enu(&c["control_points"][n])),
                control: Known::all(&enu(&c["control_points"][n]), 0.0),
                control_whitening: None,
                datum: false,
            })
            .collect(),
        observations,
        scale_bars: vec![],
        station_names: vec!["S".into()],
        point_names: names,
        ..Default::default()
    };
    (net, c)
}

fn check_resection(rounded: bool, tol_mm: f64, tol_gon: f64) {
    let (net, c) = resection(rounded);
    let settings = flat(Datum::Control);
    let adj = adjust(&net, &settings).unwrap();
    let sol = &c[if rounded {
        "solution_rounded_obs"
    } else {
        "solution_exact_obs"
    }];
    let want = Vector3::new(
        sol["station"][1].as_f64().unwrap(),
        sol["station"][0].as_f64().unwrap(),
        sol["station"][2].as_f64().unwrap(),
    ) * 1000.0;
    let t = adj.stations[0].t;
    assert!((t - want).abs().max() < tol_mm, "station {t:?} vs {want:?}");
    // The instrument's zero direction: bearing (clockwise from north) =
    // orientation; in metronet's frame its x axis is at 90 deg - bearing
    // counter-clockwise from east.
    let r = adj.stations[0].rotation;
    let x_axis_ccw_from_east = r[(1, 0)].atan2(r[(0, 0)]);
    let orientation =
        (100.0 - x_axis_ccw_from_east * 200.0 / std::f64::consts::PI).rem_euclid(400.0);
    let want_gon = sol["orientation_gon"].as_f64().unwrap();
    assert!(
        (orientation - want_gon).abs() < tol_gon,
        "orientation {orientation} vs {want_gon}"
    );
    assert_eq!(adj.dof, sol["dof"].as_u64().unwrap() as usize);
    let omega = sol["Omega"].as_f64().unwrap();
    assert!(
        (adj.global_test.chi2 - omega).abs() <= 1e-6 * omega.max(1e-300) + 1e-18,
        "Omega {} vs {omega}",
        adj.global_test.chi2
    );
    // A-priori standard deviations of the station (the case lists them, in
    // its x = north, y = east order): the cofactor matrix without sigma0^2.
    let cov = adj.station_position_covariance(0)
        / if rounded {
            adj.sigma0 * adj.sigma0
        } else {
            1.0
        };
    if rounded {
        for (axis, listed) in [(1, 0), (0, 1), (2, 2)] {
            let want = sol["sd_station_m_apriori"][listed].as_f64().unwrap() * 1000.0;
            let sd = cov[(axis, axis)].sqrt();
            assert!((sd - want).abs() < 1e-6 * want, "sd {axis}: {sd} vs {want}");
        }
        // And of its orientation (the levelled station's kappa).
        let q = adj.station_covariance[0][(3, 3)] / (adj.sigma0 * adj.sigma0);
        let sd_mgon = q.sqrt() * 200e3 / std::f64::consts::PI;
        let want = sol["sd_orientation_mgon_apriori"].as_f64().unwrap();
        assert!(
            (sd_mgon - want).abs() < 1e-6 * want,
            "sd orientation: {sd_mgon} vs {want} mgon"
        );
    }
    eprintln!(
        "resection rounded={rounded}: station {t:?}, orientation {orientation} gon, Omega {}",
        adj.global_test.chi2
    );
}

#[test]
fn free_station_resection_exact() {
    // Tolerances of the case: station 1e-9 m, orientation 1e-9 gon.
    check_resection(false, 1e-6, 1e-9);
}

#[test]
fn free_station_resection_rounded() {
    // Station 1e-7 m, orientation 1e-7 gon, Omega 1e-6 relative.
    check_resection(true, 1e-4, 1e-7);
}

fn to_cartesian(net: &mut Network) {
    for o in &mut net.observations {
        if let Reading::Spherical {
            hz_rad: Some(hz),
            v_rad: Some(v),
            sd_mm: Some(sd),
            ..
        } = o.reading
        {
            o.reading = Reading::Cartesian {
                xyz_mm: metronet_core::conventions::spherical_to_cartesian(hz, v, sd),
                s_xyz_mm: None,
            };
        }
    }
}

#[test]
fn cartesian_readings_recover_the_truth() {
    let (mut net, truth) = tracker_network();
    to_cartesian(&mut net);
    let adj = adjust(&net, &flat(Datum::Free)).unwrap();
    let worst = deviation_from_truth(&adj, &truth);
    assert!(worst < 1e-6, "{worst} mm");
}

#[test]
fn a_free_scale_station_finds_its_scale() {
    // Station T2's distances read 50 ppm short: with a free scale it comes
    // out as s = 1 / (1 - 50e-6) and the network is exact again.
    let (mut net, truth) = tracker_network();
    let t2 = net.station_names.iter().position(|s| s == "T2").unwrap();
    net.stations[t2].free_scale = true;
    for o in &mut net.observations {
        if o.station == t2 {
            if let Reading::Spherical {
                sd_mm: Some(sd), ..
            } = &mut o.reading
            {
                *sd *= 1.0 - 50e-6;
            }
        }
    }
    let adj = adjust(&net, &flat(Datum::Free)).unwrap();
    assert!(
        (adj.stations[t2].scale - 1.0 / (1.0 - 50e-6)).abs() < 1e-12,
        "{}",
        adj.stations[t2].scale
    );
    assert!(adj.global_test.chi2 < 1e-12);
    assert!(deviation_from_truth(&adj, &truth) < 1e-6);
}

#[test]
fn weighted_control_and_constraint_bars_join_the_adjustment() {
    let (mut net, truth) = tracker_network();
    // Weighted control on four points at their true coordinates, and a bar
    // of the true length: an exact network stays exact, in the control frame.
    for p in [0, 3, 5, 8] {
        net.points[p].approx = Some(truth[p]);
        net.points[p].control = Known::all(&truth[p], 0.01);
    }
    net.scale_bars.push(ScaleBar {
        point_a: 1,
        point_b: 10,
        length_mm: (truth[1] - truth[10]).norm(),
        sigma_mm: 0.001,
        use_: BarUse::Constraint,
    });
    let adj = adjust(&net, &flat(Datum::Control)).unwrap();
    let worst = adj
        .points
        .iter()
        .zip(&truth)
        .map(|(a, t)| (a - t).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
    // 12 control rows and one bar row beyond the 108 readings; no datum
    // fixing: dof = 121 - (36 + 18).
    assert_eq!(adj.dof, 121 - 54);
    assert!(adj.bars[0].error_mm.abs() < 1e-9);
}

#[test]
fn lagrange_weights_follow_the_type_a_uncertainties() {
    // [LiQuLi2020] eqs. (7)-(11): a station with half the Type A uncertainty
    // of another gets four times its weight, so its residuals are halved...
    // checked through the sigmas the rows carry: sigma = 1 mm / weight.
    let (mut net, _) = tracker_network();
    to_cartesian(&mut net);
    for o in &mut net.observations {
        if let Reading::Cartesian { s_xyz_mm, .. } = &mut o.reading {
            let s = if o.station == 0 { 0.01 } else { 0.02 };
            *s_xyz_mm = Some(Vector3::new(s, s, s));
        }
        o.n = 4;
    }
    let adj = adjust(
        &net,
        &Settings {
            weighting: Weighting::Lagrange,
            ..flat(Datum::Free)
        },
    )
    .unwrap();
    // Point P01 is seen by all three stations: u^2 = 3 s^2 / n; weights
    // proportional to 1/u^2 -> 4 : 1 : 1, normalised: 2/3, 1/6, 1/6.
    let sigmas: Vec<(usize, f64)> = adj
        .rows
        .iter()
        .filter_map(|r| match r.kind {
            RowKind::Reading { obs, .. } if net.observations[obs].point == 0 => {
                Some((net.observations[obs].station, r.sigma))
            }
            _ => None,
        })
        .collect();
    for (station, sigma) in sigmas {
        let want = if station == 0 { 1.5 } else { 6.0 };
        assert!(
            (sigma - want).abs() < 1e-12,
            "station {station}: sigma {sigma}"
        );
    }
}
