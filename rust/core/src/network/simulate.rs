//! A simulator of [LiQuLi2020]'s rocket-sled field test: the truth, and the
//! readings each instrument would give of it.
//!
//! The track follows the level surface: markers every `spacing` along an
//! arc of the sphere of radius R through the origin, in the XZ plane, so a
//! marker's height above the sphere is 0 and over 3 km the track drops
//! 0.7 m below the tangent plane. Temporary markers stand on tripods about
//! 60 m either side; scale bars (3 m, along, across and up in turn) beside
//! the track. Total stations are levelled, on the sphere's vertical, and
//! their zenith angles carry refraction `k d / 2R`; laser trackers are set up
//! free (six degrees of freedom), so the temporary markers are what fixes
//! their rotations. Every point in an instrument's range is read `repeats`
//! times; a reading is the mean, with the sample standard deviation of the
//! repeats (Type A). The instrument specification describes a reading as the
//! instrument reports it, the mean ([LiQuLi2020]'s U of a point measured ten
//! times), so each repeat scatters sqrt(repeats) times more.

use super::model::{vertical, Pose};
use super::result::StationResult;
use super::types::*;
use crate::conventions::{rot_x, rot_y, rot_z};
use nalgebra::{Matrix3, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// The field test's layout; lengths in metres as a surveyor states them.
#[derive(Clone, Debug)]
pub struct RocketSled {
    pub markers: usize,
    pub spacing_m: f64,
    /// Temporary markers: every `temporary_every_m` along the track, one at
    /// +`temporary_offset_m` and one at -`temporary_offset_m`.
    pub temporary_every_m: f64,
    pub temporary_offset_m: f64,
    pub total_station_every_m: f64,
    pub total_station_range_m: f64,
    pub tracker_first_m: f64,
    pub tracker_every_m: f64,
    pub tracker_range_m: f64,
    pub scale_bar_every_m: f64,
    pub scale_bar_length_m: f64,
    pub repeats: u32,
    pub earth_radius_m: f64,
    pub refraction_k: f64,
    /// Multiplies every instrument's noise: 0 gives exact readings.
    pub noise: f64,
    pub seed: u64,
}

impl Default for RocketSled {
    fn default() -> Self {
        // [LiQuLi2020]: 1000 markers at 3 m, temporaries about 60 m either
        // side (96 in all), total stations at 0/1/2/3 km, a tracker 60 m from
        // the first marker then every 120 m (25), 11 three-metre bars about
        // every 300 m, ten readings per point.
        RocketSled {
            markers: 1000,
            spacing_m: 3.0,
            temporary_every_m: 62.5,
            temporary_offset_m: 60.0,
            total_station_every_m: 1000.0,
            total_station_range_m: 700.0,
            tracker_first_m: 60.0,
            tracker_every_m: 120.0,
            tracker_range_m: 80.0,
            scale_bar_every_m: 300.0,
            scale_bar_length_m: 3.0,
            repeats: 10,
            earth_radius_m: 6_371_000.0,
            refraction_k: 0.13,
            noise: 1.0,
            seed: 1,
        }
    }
}

/// The simulated survey and the truth it was made from.
#[derive(Clone, Debug)]
pub struct Simulation {
    pub network: Network,
    pub truth_points: Vec<Vector3<f64>>,
    pub truth_stations: Vec<StationResult>,
}

/// Leica TM50: angle 0.5" and distance 0.6 mm + 1 ppm (one sigma, ISO 17123),
/// i.e. [LiQuLi2020]'s U = 1.2 mm + 2 ppm at k = 2.
pub fn total_station() -> Instrument {
    Instrument {
        kind: InstrumentKind::TotalStation,
        distance_a_mm: 0.6,
        distance_b_ppm: 1.0,
        sigma_hz_rad: 0.5 * crate::conventions::ARCSEC,
        sigma_v_rad: 0.5 * crate::conventions::ARCSEC,
        point_a_mm: 0.6,
        point_b_ppm: 2.5,
        target_centring_mm: 0.0,
        station_centring_mm: 0.0,
    }
}

/// A laser tracker with the AT500 MPEs taken as k = 2 (datasets/
/// instrument_uncertainty_models.json): distance 5 um + 0.15 um/m, angle
/// 3 urad (transverse 6 um/m at k = 2), point model 7.5 um + 3 um/m
/// ([LiQuLi2020]'s AT402: U = 15 um + 6 um/m).
pub fn laser_tracker() -> Instrument {
    Instrument {
        kind: InstrumentKind::LaserTracker,
        distance_a_mm: 0.005,
        distance_b_ppm: 0.15,
        sigma_hz_rad: 3e-6,
        sigma_v_rad: 3e-6,
        point_a_mm: 0.0075,
        point_b_ppm: 3.0,
        target_centring_mm: 0.0,
        station_centring_mm: 0.0,
    }
}

impl RocketSled {
    /// The field test's layout from a user's figures (the others as in
    /// [`RocketSled::default`]), if every one can make a survey; else every
    /// one that cannot, named (table `simulation`, column the figure).
    #[allow(clippy::too_many_arguments)]
    pub fn checked(
        markers: i64,
        spacing_m: f64,
        seed: i64,
        noise: f64,
        repeats: i64,
        total_station_range_m: f64,
        tracker_range_m: f64,
        temporary_offset_m: f64,
    ) -> crate::Result<RocketSled> {
        let mut problems = Vec::new();
        let mut refuse = |name: &str, why: String| {
            problems.push(crate::InputProblem::of("simulation", Some(name), why))
        };
        if !(2..=2_000_000).contains(&markers) {
            refuse(
                "markers",
                format!("{markers}: 2 to 2000000 markers make a track"),
            );
        }
        if seed < 0 {
            refuse(
                "seed",
                format!("{seed}: a seed is a whole number of at least 0"),
            );
        }
        if !(1..=1000).contains(&repeats) {
            refuse("repeats", format!("{repeats}: must be between 1 and 1000"));
        }
        for (name, v, low, high) in [
            ("spacing_m", spacing_m, 0.01, 1000.0),
            ("temporary_offset_m", temporary_offset_m, 0.0, 1000.0),
            (
                "total_station_range_m",
                total_station_range_m,
                1.0,
                10_000.0,
            ),
            ("tracker_range_m", tracker_range_m, 1.0, 1000.0),
            ("noise", noise, 0.0, 1000.0),
        ] {
            if !(low..=high).contains(&v) {
                refuse(name, format!("{v}: must be between {low} and {high}"));
            }
        }
        let length_km = (markers.max(1) - 1) as f64 * spacing_m / 1000.0;
        if length_km > 20_000.0 {
            refuse(
                "spacing_m",
                format!("a track of {length_km:.0} km; at most 20000 km"),
            );
        }
        crate::Error::check(problems)?;
        Ok(RocketSled {
            markers: markers as usize,
            spacing_m,
            seed: seed as u64,
            noise,
            repeats: repeats as u32,
            total_station_range_m,
            tracker_range_m,
            temporary_offset_m,
            ..Default::default()
        })
    }

    /// A point at arc length `s_m` along the track, `y_m` across it and
    /// `h_m` above the level surface.
    fn on_track(&self, s_m: f64, y_m: f64, h_m: f64) -> Vector3<f64> {
        let r = self.earth_radius_m * 1000.0;
        let angle = s_m * 1000.0 / r;
        let rho = r + h_m * 1000.0;
        Vector3::new(rho * angle.sin(), y_m * 1000.0, rho * angle.cos() - r)
    }

    pub fn simulate(&self) -> Simulation {
        let mut rng = StdRng::seed_from_u64(self.seed);
        let mut net = Network {
            instruments: vec![total_station(), laser_tracker()],
            instrument_names: vec!["TM50".into(), "AT402".into()],
            ..Default::default()
        };
        let mut truth = Vec::new();
        // Each point's arc length along the track, mm: which stations can see it.
        let mut along = Vec::new();
        let mut add = |net: &mut Network,
                       truth: &mut Vec<Vector3<f64>>,
                       name: String,
                       role: Role,
                       s_m: f64,
                       x: Vector3<f64>| {
            along.push(s_m * 1000.0);
            net.points.push(Point {
                role,
                approx: None,
                control: [None; 3],
                control_whitening: None,
                datum: false,
            });
            net.point_names.push(name);
            truth.push(x);
            net.points.len() - 1
        };
        let length = (self.markers.max(1) - 1) as f64 * self.spacing_m;
        for i in 0..self.markers {
            add(
                &mut net,
                &mut truth,
                format!("M{:04}", i + 1),
                Role::Marker,
                i as f64 * self.spacing_m,
                self.on_track(i as f64 * self.spacing_m, 0.0, 0.0),
            );
        }
        let mut k = 0;
        let mut s = self.temporary_every_m / 2.0;
        while s < length {
            for side in [1.0, -1.0] {
                k += 1;
                // Tripods of different heights, so the set-ups see depth.
                let h = 0.6 + 0.9 * ((k * 7919) % 13) as f64 / 12.0;
                add(
                    &mut net,
                    &mut truth,
                    format!("T{k:03}"),
                    Role::Temporary,
                    s,
                    self.on_track(s, side * self.temporary_offset_m, h),
                );
            }
            s += self.temporary_every_m;
        }
        let mut bars = 0;
        // [LiQuLi2020]: 11 bars about every 300 m over 3 km, the last at the end.
        let count = (length / self.scale_bar_every_m).round() as usize + 1;
        for i in 0..count {
            let s = (i as f64 * self.scale_bar_every_m).min(length);
            let base = self.on_track(s, 5.0, 1.2);
            let (vertical_frame, _) = vertical(
                &base,
                &EarthModel::Sphere {
                    radius_mm: self.earth_radius_m * 1000.0,
                    refraction_k: 0.0,
                },
            );
            let dir = [Vector3::x(), Vector3::y(), Vector3::z()][bars % 3];
            let end = base + vertical_frame * dir * self.scale_bar_length_m * 1000.0;
            bars += 1;
            let a = add(
                &mut net,
                &mut truth,
                format!("B{bars:02}a"),
                Role::ScaleBar,
                s,
                base,
            );
            let b = add(
                &mut net,
                &mut truth,
                format!("B{bars:02}b"),
                Role::ScaleBar,
                s,
                end,
            );
            net.bar_names.push(format!("SB{bars:02}"));
            net.scale_bars.push(ScaleBar {
                point_a: a,
                point_b: b,
                length_mm: (end - base).norm(),
                sigma_mm: 0.002,
                use_: BarUse::Check,
            });
        }

        let earth = EarthModel::Sphere {
            radius_mm: self.earth_radius_m * 1000.0,
            refraction_k: self.refraction_k,
        };
        let mut poses = Vec::new();
        let mut ranges = Vec::new();
        let mut stations_along = Vec::new();
        // At 0, 1, 2, 3 km for a 2997 m track: the last at the whole kilometre.
        let count = (length / self.total_station_every_m).round() as usize + 1;
        for j in 1..=count {
            let s = (j - 1) as f64 * self.total_station_every_m;
            let t = self.on_track(s, -25.0, 1.6);
            poses.push(Pose {
                t,
                r: Matrix3::identity(),
                kappa: 0.3 * j as f64,
                s: 1.0,
                levelled: true,
                free_scale: false,
                sets: Vec::new(),
            });
            net.stations.push(Station {
                instrument: 0,
                levelled: true,
                free_scale: false,
                over: None,
                sets: Vec::new(),
                clockwise: false,
                oriented: true,
            });
            net.station_names.push(format!("TS{j}"));
            ranges.push(self.total_station_range_m * 1000.0);
            stations_along.push(s * 1000.0);
        }
        let mut s = self.tracker_first_m;
        let mut j = 0;
        while s <= length + 1e-9 {
            j += 1;
            let t = self.on_track(s, 3.0, 1.0);
            let (v, _) = vertical(&t, &earth);
            // Set up by eye: about level, in any azimuth.
            let tilt = rot_x(1e-3 * ((j * 31) % 7) as f64 - 3e-3)
                * rot_y(2e-3 * ((j * 17) % 5) as f64 - 4e-3);
            let r = v * tilt * rot_z(1.1 * j as f64);
            poses.push(Pose {
                t,
                r,
                kappa: 0.0,
                s: 1.0,
                levelled: false,
                free_scale: false,
                sets: Vec::new(),
            });
            net.stations.push(Station {
                instrument: 1,
                levelled: false,
                free_scale: false,
                over: None,
                sets: Vec::new(),
                clockwise: false,
                oriented: true,
            });
            net.station_names.push(format!("LT{j:02}"));
            ranges.push(self.tracker_range_m * 1000.0);
            stations_along.push(s * 1000.0);
            s += self.tracker_every_m;
        }

        let n = self.repeats.max(1);
        // The points by arc length: a station reads those within its range
        // along the track (a chord is at least the arc's length less a part
        // in 1e5 at these heights), in the order of the points.
        let mut by_along: Vec<usize> = (0..truth.len()).collect();
        by_along.sort_by(|a, b| along[*a].total_cmp(&along[*b]));
        let sorted: Vec<f64> = by_along.iter().map(|&p| along[p]).collect();
        for (st, pose) in poses.iter().enumerate() {
            let inst = net.instruments[net.stations[st].instrument].clone();
            let window = ranges[st] * 1.001 + 1000.0;
            let low = sorted.partition_point(|&s| s < stations_along[st] - window);
            let high = sorted.partition_point(|&s| s <= stations_along[st] + window);
            let mut near = by_along[low..high].to_vec();
            near.sort_unstable();
            for p in near {
                let x = &truth[p];
                let d = (x - pose.t).norm();
                if d > ranges[st] || d < 1000.0 {
                    continue;
                }
                let (local, _, _) = pose.local(&earth, x);
                let hz = local.y.atan2(local.x);
                let mut v = local.xy().norm().atan2(local.z);
                if pose.levelled {
                    v -= earth.refraction_rad(d, v);
                }
                let sd = local.norm();
                let sigma = [
                    inst.sigma_hz_rad,
                    inst.sigma_v_rad,
                    inst.distance_a_mm + inst.distance_b_ppm * 1e-6 * sd,
                ]
                .map(|s| s * self.noise * f64::from(n.min(32)).sqrt());
                let mut samples = [[0.0; 3]; 32];
                let reads = (n as usize).min(32);
                for sample in samples.iter_mut().take(reads) {
                    for (c, value) in [hz, v, sd].iter().enumerate() {
                        sample[c] = value + sigma[c] * rng.sample::<f64, _>(StandardNormal);
                    }
                }
                let mean =
                    |c: usize| samples[..reads].iter().map(|s| s[c]).sum::<f64>() / reads as f64;
                let sdev = |c: usize, m: f64| {
                    if reads < 2 {
                        None
                    } else {
                        Some(
                            (samples[..reads]
                                .iter()
                                .map(|s| (s[c] - m).powi(2))
                                .sum::<f64>()
                                / (reads - 1) as f64)
                                .sqrt(),
                        )
                    }
                };
                let (mh, mv, ms) = (mean(0), mean(1), mean(2));
                net.observations.push(Observation {
                    station: st,
                    point: p,
                    reading: Reading::Spherical {
                        hz_rad: Some(mh.rem_euclid(std::f64::consts::TAU)),
                        v_rad: Some(mv),
                        sd_mm: Some(ms),
                        hd_mm: None,
                        az_rad: None,
                        s_hz_rad: sdev(0, mh),
                        s_v_rad: sdev(1, mv),
                        s_sd_mm: sdev(2, ms),
                    },
                    n: reads as u32,
                    sigma: [None; 3],
                    target_height_mm: 0.0,
                    set: 0,
                });
            }
        }
        let truth_stations = poses
            .iter()
            .map(|p| StationResult {
                t: p.t,
                rotation: p.rotation(&earth),
                kappa: p.levelled.then_some(p.kappa),
                scale: 1.0,
                sets: Vec::new(),
            })
            .collect();
        Simulation {
            network: net,
            truth_points: truth,
            truth_stations,
        }
    }
}
