//! The adjustment on simulated rocket-sled surveys (network/simulate.rs),
//! whose truth is known exactly.

use metronet_core::network::model::Component;
use metronet_core::network::simulate::{RocketSled, Simulation};
use metronet_core::network::*;
use metronet_core::snooping::Snooping;
use metronet_core::solve::Termination;

fn short_track(noise: f64, seed: u64) -> RocketSled {
    RocketSled {
        markers: 200,
        noise,
        seed,
        ..Default::default()
    }
}

fn settings(
    sim: &metronet_core::network::simulate::Simulation,
    earth: EarthModel,
    weighting: Weighting,
) -> Settings {
    let n = sim
        .network
        .points
        .iter()
        .filter(|p| p.role == Role::Marker)
        .count();
    Settings {
        datum: Datum::Track {
            first: Some(0),
            last: Some(n - 1),
        },
        earth,
        weighting,
        ..Default::default()
    }
}

#[test]
fn noise_free_rocket_sled_on_the_sphere_is_recovered() {
    // The truth is in the track frame: M0001 at the origin, the track in the
    // XZ plane, +Z the vertical at the origin. Exact readings must give it
    // back (the case's 1e-9 m).
    let sim = short_track(0.0, 1).simulate();
    let adj = adjust(
        &sim.network,
        &settings(&sim, sphere(), Weighting::Instrument),
    )
    .unwrap();
    let worst = adj
        .points
        .iter()
        .zip(&sim.truth_points)
        .map(|(a, t)| (a - t).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6,
        "largest error {worst} mm: {}",
        adj.report.brief()
    );
    assert_eq!(adj.report.termination, Termination::Converged);
    for (s, t) in adj.stations.iter().zip(&sim.truth_stations) {
        assert!((s.t - t.t).norm() < 1e-6);
        assert!((s.rotation - t.rotation).abs().max() < 1e-12);
    }
}

#[test]
fn the_default_stopping_point_is_within_tolerance_of_every_sigma() {
    // docs/datamodel.md: converged when no unknown moves by `tolerance` of
    // its standard deviation. At the default 1e-3, every coordinate of a
    // 6 km track (2 000 markers) is within 1e-3 of its standard deviation
    // of the solution iterated to 1e-12.
    let sim = RocketSled {
        markers: 2000,
        ..Default::default()
    }
    .simulate();
    let base = settings(&sim, sphere(), Weighting::Instrument);
    let default = adjust(&sim.network, &base).unwrap();
    let tight = adjust(
        &sim.network,
        &Settings {
            tolerance: 1e-12,
            max_iterations: 100,
            ..base
        },
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    for p in 0..default.points.len() {
        for k in 0..3 {
            let sd = default.point_covariance[p][(k, k)].sqrt();
            if sd > 0.0 {
                worst = worst.max((default.points[p][k] - tight.points[p][k]).abs() / sd);
            }
        }
    }
    assert!(
        worst <= 1e-3,
        "{worst} of a standard deviation from converged"
    );
}

#[test]
fn stated_covariance_matches_the_spread_over_many_surveys() {
    // 60 surveys of a 300 m track: the spread of each point's error against
    // the truth, against the mean stated variance. Sampling error of a
    // variance from 60 samples: about 18 %; the test takes the mean ratio over
    // all points and axes, and bounds each coordinate loosely.
    let mut sum_sq = vec![[0.0; 3]; 0];
    let mut stated = vec![[0.0; 3]; 0];
    let runs = 60;
    for seed in 0..runs {
        let sim = RocketSled {
            markers: 100,
            seed,
            ..Default::default()
        }
        .simulate();
        let adj = adjust(
            &sim.network,
            &settings(&sim, sphere(), Weighting::Instrument),
        )
        .unwrap();
        if sum_sq.is_empty() {
            sum_sq = vec![[0.0; 3]; adj.points.len()];
            stated = vec![[0.0; 3]; adj.points.len()];
        }
        for p in 0..adj.points.len() {
            let e = adj.points[p] - sim.truth_points[p];
            for k in 0..3 {
                sum_sq[p][k] += e[k] * e[k];
                stated[p][k] += adj.point_covariance[p][(k, k)];
            }
        }
    }
    let mut ratios = Vec::new();
    for p in 0..sum_sq.len() {
        for k in 0..3 {
            if stated[p][k] > 0.0 {
                let r = sum_sq[p][k] / stated[p][k];
                assert!(r > 0.3 && r < 2.5, "point {p} axis {k}: spread/stated {r}");
                ratios.push(r);
            }
        }
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    assert!((mean - 1.0).abs() < 0.1, "mean spread/stated {mean}");
}

fn snooping(significance: f64) -> Option<Snooping> {
    Some(Snooping {
        significance,
        max_rejections: 30,
    })
}

/// Six blunders of 8 to 20 sigma on slope distances and angles that
/// something checks: components whose redundancy in the clean adjustment is
/// at least 0.3 (a point seen from one station only has none, and no test
/// can find its blunder), spread over the survey.
fn with_blunders(sim: &Simulation, clean: &Adjustment) -> (Network, Vec<(usize, Component, f64)>) {
    let checked: Vec<(usize, Component)> = clean
        .rows
        .iter()
        .filter_map(|r| match r.kind {
            RowKind::Reading { obs, component } if r.redundancy >= 0.3 => Some((obs, component)),
            _ => None,
        })
        .collect();
    let sizes = [8.0, 12.0, 20.0, 15.0, 10.0, 9.0];
    let picks: Vec<(usize, Component, f64)> = (0..6)
        .map(|k| {
            (
                checked[k * checked.len() / 6].0,
                checked[k * checked.len() / 6].1,
                sizes[k],
            )
        })
        .collect();
    let mut net = sim.network.clone();
    for &(obs, comp, size) in &picks {
        let o = &mut net.observations[obs];
        let inst = &sim.network.instruments[sim.network.stations[o.station].instrument];
        if let Reading::Spherical {
            hz_rad,
            v_rad,
            sd_mm,
            ..
        } = &mut o.reading
        {
            match comp {
                Component::Hz => *hz_rad = hz_rad.map(|v| v + size * inst.sigma_hz_rad),
                Component::V => *v_rad = v_rad.map(|v| v + size * inst.sigma_v_rad),
                _ => {
                    *sd_mm = sd_mm
                        .map(|v| v + size * (inst.distance_a_mm + inst.distance_b_ppm * 1e-6 * v))
                }
            }
        }
    }
    (net, picks)
}

/// How far the coordinates of `adj` are from the clean solution, in units
/// of the clean standard deviations: the largest and the RMS.
fn from_clean(adj: &Adjustment, clean: &Adjustment) -> (f64, f64) {
    let mut d: Vec<f64> = Vec::new();
    for (p, (a, c)) in adj.points.iter().zip(&clean.points).enumerate() {
        let sd = clean.point_covariance[p].diagonal().map(|v| v.sqrt());
        d.extend(
            (0..3)
                .filter(|k| sd[*k] > 0.0)
                .map(|k| (a[k] - c[k]).abs() / sd[k]),
        );
    }
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    (d.iter().copied().fold(0.0, f64::max), rms)
}

fn sphere() -> EarthModel {
    EarthModel::Sphere {
        radius_mm: 6.371e9,
        refraction_k: 0.13,
    }
}

#[test]
fn data_snooping_finds_injected_blunders() {
    // Baarda's w-test at alpha 0.001 (critical |w| 3.29) must find every
    // blunder, and the coordinates must then agree with the clean survey's
    // solution.
    let sim = short_track(1.0, 11).simulate();
    let mut s = settings(&sim, sphere(), Weighting::Instrument);
    let clean = adjust(&sim.network, &s).unwrap();
    let (net, picks) = with_blunders(&sim, &clean);
    s.snooping = snooping(0.001);
    let adj = adjust(&net, &s).unwrap();
    let found: Vec<(usize, Component)> = adj
        .rejected
        .iter()
        .filter_map(|r| match r.subject.kind {
            RowKind::Reading { obs, component } => Some((obs, component)),
            _ => None,
        })
        .collect();
    for &(obs, comp, size) in &picks {
        assert!(
            found.contains(&(obs, comp)),
            "blunder of {size} sigma at {obs} {comp:?} not found: {found:?}"
        );
    }
    assert!(
        adj.rejected.len() <= picks.len() + 3,
        "{} rejections",
        adj.rejected.len()
    );
    // The largest remaining |w| is below the critical value.
    assert!(adj
        .rows
        .iter()
        .filter_map(|r| r.w)
        .all(|w| w.abs() <= s.critical_w()));
    assert!(from_clean(&adj, &clean).0 < 0.5);
}

#[test]
fn robust_estimation_downweights_injected_blunders() {
    // The same blunders: plain least squares is pulled away from the clean
    // solution (RMS 1.0 of the clean sigmas, the largest 2.5); the Danish
    // method (k = 2.5) all but removes every blunder's weight and comes back
    // to it in RMS (0.22), but also removes the clean survey's own few good
    // observations beyond |w| = 3 (the largest shift 3.2 sigma, at such a
    // point); Huber (k = 2) keeps a fraction of each blunder's weight (RMS
    // 0.28, largest 1.3).
    let sim = short_track(1.0, 11).simulate();
    let mut s = settings(&sim, sphere(), Weighting::Instrument);
    let clean = adjust(&sim.network, &s).unwrap();
    let (net, picks) = with_blunders(&sim, &clean);
    let (_, ls_rms) = from_clean(&adjust(&net, &s).unwrap(), &clean);
    for (kind, k, floor, max_sd, rms_sd) in [
        (RobustKind::Danish, 2.5, 1e-3, 4.0, 0.3),
        (RobustKind::Huber, 2.0, 0.3, 2.0, 0.5),
    ] {
        s.robust = Some(Robust {
            kind,
            k,
            max_rounds: 50,
        });
        let adj = adjust(&net, &s).unwrap();
        assert!(adj.robust_rounds.unwrap() < 50, "{kind:?} did not settle");
        for &(obs, comp, size) in &picks {
            let row = adj
                .rows
                .iter()
                .find(|r| {
                    r.kind
                        == RowKind::Reading {
                            obs,
                            component: comp,
                        }
                })
                .unwrap();
            assert!(
                row.weight_factor < floor,
                "{kind:?}: blunder of {size} sigma kept weight {}",
                row.weight_factor
            );
        }
        let (worst, rms) = from_clean(&adj, &clean);
        assert!(
            worst < max_sd && rms < rms_sd,
            "{kind:?}: {worst} sd, RMS {rms} sd"
        );
        assert!(
            rms < ls_rms / 2.0,
            "{kind:?}: RMS {rms} sd against least squares' {ls_rms}"
        );
    }
    // Weight functions: 1 inside k; Huber k/|u|, Danish exp(1 - (u/k)^2) beyond.
    let h = Robust {
        kind: RobustKind::Huber,
        k: 2.0,
        max_rounds: 1,
    };
    let d = Robust {
        kind: RobustKind::Danish,
        ..h
    };
    assert_eq!((h.factor(1.9), h.factor(-4.0)), (1.0, 0.5));
    assert_eq!(d.factor(2.0), 1.0);
    assert!((d.factor(4.0) - (-3.0f64).exp()).abs() < 1e-15);
}

#[test]
fn data_snooping_false_rejections_follow_the_significance() {
    // Clean surveys: the rate of rejections per tested observation is about
    // alpha (each of n tests rejects with probability alpha when it is the
    // largest; iterating changes little at these rates).
    let (mut rejected, mut tested) = (0usize, 0usize);
    for seed in 0..12 {
        let sim = RocketSled {
            markers: 100,
            seed: 200 + seed,
            ..Default::default()
        }
        .simulate();
        let mut s = settings(&sim, sphere(), Weighting::Instrument);
        s.snooping = snooping(0.01);
        s.significance = 0.01;
        let adj = adjust(&sim.network, &s).unwrap();
        rejected += adj.rejected.len();
        tested += adj.rows.len() + adj.rejected.len();
    }
    let rate = rejected as f64 / tested as f64;
    // About 12 x 900 = 10 800 tests at alpha 0.01: about 108 expected.
    assert!(
        rate > 0.004 && rate < 0.02,
        "false rejection rate {rate} ({rejected} of {tested})"
    );
}

#[test]
fn minimal_detectable_bias_is_baardas() {
    // Baarda (1968): delta0 = 4.13 for alpha 0.001 and power 0.80; the MDB of
    // an observation is delta0 sigma / sqrt(r).
    let sim = short_track(1.0, 3).simulate();
    let s = settings(&sim, sphere(), Weighting::Instrument);
    // z(0.9995) + z(0.80) = 3.2905 + 0.8416.
    assert!(
        (s.reliability_delta0() - 4.1321).abs() < 1e-4,
        "{}",
        s.reliability_delta0()
    );
    let adj = adjust(&sim.network, &s).unwrap();
    let mut checked = 0;
    for r in &adj.rows {
        if let Some(mdb) = r.mdb {
            assert!((mdb * r.redundancy.sqrt() / r.sigma - s.reliability_delta0()).abs() < 1e-9);
            checked += 1;
        } else {
            assert!(r.redundancy < 1e-3);
        }
    }
    assert!(checked > adj.rows.len() / 2);
}

#[test]
fn monte_carlo_agrees_with_the_linear_covariance() {
    // 400 samples: the sampling error of a standard deviation is 3.5 %; the
    // mean ratio over all free coordinates must be within 5 % of 1 and each
    // within 25 %. The noise comes from the weights, so the linear covariance
    // to compare is the a-priori one (sigma0 = 1). In the free datum each
    // sample is carried to the inner constraints as the solution is, and
    // the covariance to compare is the S-transformed one.
    let sim = RocketSled {
        markers: 100,
        seed: 17,
        ..Default::default()
    }
    .simulate();
    let mut s = settings(&sim, sphere(), Weighting::Instrument);
    s.monte_carlo = Some(MonteCarlo {
        samples: 400,
        seed: 5,
    });
    for datum in [s.datum.clone(), Datum::Free] {
        s.datum = datum;
        let adj = adjust(&sim.network, &s).unwrap();
        let mc = adj.monte_carlo_covariance.as_ref().unwrap();
        let variance = adj.sigma0 * adj.sigma0;
        let mut ratios = Vec::new();
        for (m, c) in mc.iter().zip(&adj.point_covariance) {
            for k in 0..3 {
                let linear = c[(k, k)] / variance;
                if linear > 0.0 {
                    let r = (m[(k, k)] / linear).sqrt();
                    assert!((r - 1.0).abs() < 0.25, "{:?}: {r}", s.datum);
                    ratios.push(r);
                }
            }
        }
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        assert!(
            (mean - 1.0).abs() < 0.05,
            "{:?}: mean Monte Carlo / linear sd {mean}",
            s.datum
        );
    }
}

#[test]
fn monte_carlo_is_the_same_for_any_number_of_threads_and_chunks_summed_in_order() {
    // Samples are seeded each by its index and summed chunk by chunk in
    // chunk order: one thread, three threads, the adjustment's own Monte
    // Carlo and the chunks summed by hand (as a study does) agree bit for bit.
    let sim = RocketSled {
        markers: 30,
        seed: 3,
        ..Default::default()
    }
    .simulate();
    let mut s = settings(&sim, sphere(), Weighting::Instrument);
    let mc = MonteCarlo {
        samples: 2 * metronet_core::network::monte_carlo::CHUNK + 7,
        seed: 11,
    };
    for datum in [s.datum.clone(), Datum::Free] {
        s.datum = datum;
        let sampler = sampler(&sim.network, &s).unwrap();
        let one = sampler.covariance(&sim.network, mc, 1);
        assert_eq!(one, sampler.covariance(&sim.network, mc, 3));
        s.monte_carlo = Some(mc);
        let adj = adjust(&sim.network, &s).unwrap();
        assert_eq!(&one, adj.monte_carlo_covariance.as_ref().unwrap());
        s.monte_carlo = None;
        let mut total = vec![nalgebra::Matrix3::zeros(); sampler.points()];
        for (first, count) in metronet_core::network::monte_carlo::chunks(mc.samples) {
            for (t, p) in total
                .iter_mut()
                .zip(sampler.sums(&sim.network, mc.seed, first, count))
            {
                *t += p;
            }
        }
        let by_hand: Vec<_> = total.iter().map(|t| t / mc.samples as f64).collect();
        assert_eq!(one, by_hand);
        // Another seed, other samples.
        assert_ne!(
            one,
            sampler.covariance(&sim.network, MonteCarlo { seed: 12, ..mc }, 2)
        );
    }
}

#[test]
fn external_reliability_is_the_shift_a_bias_of_mdb_size_causes() {
    // Noise-free survey: bias one slope distance and one horizontal angle by
    // their MDBs, adjust again; the observed point moves by what
    // `mdb_effect_mm` says (first order: the bias is small).
    let sim = short_track(0.0, 4).simulate();
    let s = settings(&sim, sphere(), Weighting::Instrument);
    let clean = adjust(&sim.network, &s).unwrap();
    let mut tried = 0;
    for want in [Component::Sd, Component::Hz] {
        let row = clean
            .rows
            .iter()
            .find(|r| {
                matches!(r.kind, RowKind::Reading { component, .. } if component == want)
                    && r.mdb.is_some()
                    && r.redundancy > 0.3
            })
            .unwrap();
        let RowKind::Reading { obs, .. } = row.kind else {
            unreachable!()
        };
        let (mdb, effect) = (row.mdb.unwrap(), row.mdb_effect_mm.unwrap());
        let mut net = sim.network.clone();
        if let Reading::Spherical { hz_rad, sd_mm, .. } = &mut net.observations[obs].reading {
            match want {
                Component::Sd => *sd_mm = sd_mm.map(|v| v + mdb),
                _ => *hz_rad = hz_rad.map(|v| v + mdb),
            }
        }
        let biased = adjust(&net, &s).unwrap();
        let p = net.observations[obs].point;
        let shift = (biased.points[p] - clean.points[p]).norm();
        assert!(
            (shift - effect).abs() < 1e-3 * effect + 1e-6,
            "{want:?}: shift {shift} mm, predicted {effect} mm"
        );
        tried += 1;
    }
    assert_eq!(tried, 2);
}

#[test]
fn pre_analysis_matches_the_adjustment_of_simulated_data() {
    // Plan the simulated survey from its true layout (the trackers taken as
    // set up level; the simulation tilts them by up to 3 mrad) and compare
    // the planned standard deviations with the a-priori ones of the
    // adjustment of the simulated readings.
    use metronet_core::network::model::vertical;
    use metronet_core::network::plan::pre_analysis;
    let sim = short_track(1.0, 21).simulate();
    let s = settings(&sim, sphere(), Weighting::Instrument);
    let adj = adjust(&sim.network, &s).unwrap();
    let mut planned = sim.network.clone();
    for (p, x) in planned.points.iter_mut().zip(&sim.truth_points) {
        p.approx = Some(*x);
    }
    let setups: Vec<SetUp> = sim
        .truth_stations
        .iter()
        .map(|st| {
            let local = vertical(&st.t, &sphere()).0.transpose() * st.rotation;
            SetUp {
                position_mm: Some(st.t),
                heading_rad: local[(1, 0)].atan2(local[(0, 0)]),
            }
        })
        .collect();
    planned.setups = Some(setups);
    let plan = pre_analysis(&planned, &s).unwrap();
    let variance = adj.sigma0 * adj.sigma0;
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut count = 0;
    for (a, p) in adj.point_covariance.iter().zip(&plan.point_covariance) {
        for k in 0..3 {
            if a[(k, k)] > 0.0 {
                let ratio = (p[(k, k)] / (a[(k, k)] / variance)).sqrt();
                worst = worst.max((ratio - 1.0).abs());
                sum += ratio;
                count += 1;
            }
        }
    }
    let mean = sum / count as f64;
    assert!(
        (mean - 1.0).abs() < 1e-3,
        "mean planned / adjusted sd {mean}"
    );
    assert!(worst < 5e-3, "largest difference {worst}");
    // The same redundancy numbers, observation by observation.
    let mut r_worst: f64 = 0.0;
    for (a, p) in adj.rows.iter().zip(&plan.rows) {
        assert_eq!(a.kind, p.kind);
        r_worst = r_worst.max((a.redundancy - p.redundancy).abs());
    }
    assert!(r_worst < 0.02, "redundancy {r_worst}");
}

#[test]
fn variance_components_recover_mis_stated_sigmas() {
    // 100 surveys of a 300 m track whose total station's angle sigmas are
    // stated half what its noise is (factor 2) and its distance sigmas
    // twice (factor 0.5); the trackers' as they are (1). Every group's mean
    // factor must be its truth within three standard errors of the mean
    // (from the factors' own spread), and the spread small. The stated
    // standard deviations (Helmert's, linear) must tell the spread: (factor
    // - truth) / sd has an RMS within 0.8 to 1.3 (measured 0.97 to 1.22;
    // the group-alone figure gave 1.3 to 1.5) and the truth is inside
    // factor +- 1.96 sd in 85 % or more of the surveys (90 % expected at
    // 1.2; binomial sd 3 %). Each group's test at 95 % must fail the
    // mis-stated groups nearly always, and pass the trackers' hz and v
    // (stated right) in 85 % or more.
    use metronet_core::network::settings::VarianceComponents;
    use metronet_core::network::variance::VarianceComponent;
    use std::collections::BTreeMap;
    let mut found: BTreeMap<(bool, &str), Vec<VarianceComponent>> = BTreeMap::new();
    for seed in 0..100 {
        let mut sim = RocketSled {
            markers: 100,
            seed: 700 + seed,
            ..Default::default()
        }
        .simulate();
        let ts = sim
            .network
            .instruments
            .iter()
            .position(|i| i.kind == InstrumentKind::TotalStation)
            .unwrap();
        let inst = &mut sim.network.instruments[ts];
        inst.sigma_hz_rad *= 0.5;
        inst.sigma_v_rad *= 0.5;
        inst.distance_a_mm *= 2.0;
        inst.distance_b_ppm *= 2.0;
        let mut s = settings(&sim, sphere(), Weighting::Instrument);
        s.variance_components = VarianceComponents::Estimate;
        let adj = adjust(&sim.network, &s).unwrap();
        let v = adj.variance.expect("estimated");
        assert!(v.converged && !v.applied, "{} rounds", v.rounds);
        for c in &v.components {
            // The trackers' distances have 2 to 10 of redundancy: too
            // little to tell their factor.
            if c.redundancy >= 10.0 {
                found
                    .entry((c.instrument == ts, c.component))
                    .or_default()
                    .push(c.clone());
            }
        }
    }
    found.retain(|_, f| f.len() >= 90);
    assert_eq!(found.len(), 5, "{:?}", found.keys());
    for (&(total_station, group), found) in &found {
        let truth = match (total_station, group) {
            (true, "sd") => 0.5,
            (true, _) => 2.0,
            _ => 1.0,
        };
        let f: Vec<f64> = found.iter().map(|c| c.factor).collect();
        let z: Vec<f64> = found.iter().map(|c| (c.factor - truth) / c.sd).collect();
        let n = f.len() as f64;
        let mean = f.iter().sum::<f64>() / n;
        let spread = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let z_spread = (z.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let covered = z.iter().filter(|z| z.abs() < 1.96).count() as f64 / n;
        let passed = found.iter().filter(|c| c.passed == Some(true)).count() as f64 / n;
        let sd = found.iter().map(|c| c.sd).sum::<f64>() / n;
        eprintln!(
            "{group}, total station {total_station}: {n} factors, mean {mean:.4}, spread {spread:.4}, \
             mean sd {sd:.4}, z spread {z_spread:.3}, covered {covered:.2}, passed {passed:.2}"
        );
        assert!(
            (mean - truth).abs() < 3.0 * spread / n.sqrt(),
            "{group}: mean {mean}, truth {truth}"
        );
        assert!(spread < 0.2 * truth, "{group}: spread {spread}");
        assert!(
            (0.8..1.25).contains(&z_spread),
            "{group}: z spread {z_spread}"
        );
        assert!(covered >= 0.85, "{group}: covered {covered}");
        if truth == 1.0 {
            assert!(passed >= 0.85, "{group}: passed {passed}");
        } else {
            assert!(passed <= 0.05, "{group}: passed {passed}");
        }
    }
}

/// covariance = none and reliability = false leave the solve alone: the
/// same coordinates, stations, sigma0 and residuals bit for bit as the full
/// adjustment (track and free datums), without what they skip: no
/// covariance (NaN), no redundancy, w or MDB, and the result tables
/// without those columns.
#[test]
fn coordinates_only_are_those_of_the_full_adjustment() {
    let sim = short_track(1.0, 5).simulate();
    use metronet_core::options::Value;
    for datum in ["track", "free"] {
        let settings_of = |extra: Option<(&str, Value)>| {
            let mut all = vec![("datum".to_string(), Value::Text(datum.into()))];
            all.extend(extra.map(|(k, v)| (k.to_string(), v)));
            Settings::from_values(Some(&sim.network), &all).unwrap()
        };
        let full = adjust(&sim.network, &settings_of(None)).unwrap();
        for (extra, covariance) in [
            (("covariance", Value::Text("none".into())), false),
            (("reliability", Value::Bool(false)), true),
        ] {
            let settings = settings_of(Some(extra.clone()));
            let adj = adjust(&sim.network, &settings).unwrap();
            assert_eq!(adj.points, full.points, "{datum} {extra:?}");
            assert_eq!(adj.sigma0.to_bits(), full.sigma0.to_bits());
            for (a, b) in adj.stations.iter().zip(&full.stations) {
                assert_eq!((a.t, a.rotation), (b.t, b.rotation));
            }
            for (a, b) in adj.rows.iter().zip(&full.rows) {
                assert_eq!(a.residual.to_bits(), b.residual.to_bits());
                assert!(a.redundancy.is_nan() && a.w.is_none() && a.mdb.is_none());
            }
            assert_eq!(adj.covariance, covariance);
            assert!(!adj.reliability);
            let nan = |c: &nalgebra::Matrix3<f64>| c.iter().all(|v| v.is_nan());
            assert!(adj.point_covariance.iter().all(|c| nan(c) != covariance));
            assert!(adj.bars.iter().all(|b| b.sigma_mm.is_nan() != covariance));
            if covariance {
                assert_eq!(adj.point_covariance, full.point_covariance);
            }
            let points = report::table(&sim.network, &settings, &adj, "points").unwrap();
            let observations =
                report::table(&sim.network, &settings, &adj, "observations").unwrap();
            assert_eq!(points.column("sx_mm").is_some(), covariance);
            assert_eq!(points.column("ellipsoid_mm").is_some(), covariance);
            assert!(points.column("x_mm").is_some());
            assert!(observations.column("res_sd_mm").is_some());
            for gone in ["w", "w_sd", "r_sd", "mdb_sd_mm", "ext_sd_mm"] {
                assert!(observations.column(gone).is_none(), "{gone}");
            }
            let names = report::names(&sim.network, &settings, &adj);
            assert!(!names.contains(&"unchecked"));
        }
    }
}

/// What needs the covariance or the reliability is refused with them off,
/// every problem in one pass, each at its setting.
#[test]
fn coordinates_only_refuse_what_needs_the_covariance() {
    let sim = short_track(1.0, 5).simulate();
    use metronet_core::options::Value;
    let given = vec![
        ("covariance".to_string(), Value::Text("none".into())),
        ("reliability".to_string(), Value::Bool(true)),
        ("snooping".to_string(), Value::Bool(true)),
        ("robust".to_string(), Value::Text("huber".into())),
        ("monte_carlo_samples".to_string(), Value::Int(10)),
    ];
    let err = Settings::from_values(Some(&sim.network), &given).unwrap_err();
    let text = err.to_string();
    for key in ["reliability", "snooping", "robust", "monte_carlo_samples"] {
        assert!(text.contains(&format!("setting '{key}'")), "{key}: {text}");
    }
    let off = vec![
        ("reliability".to_string(), Value::Bool(false)),
        (
            "variance_components".to_string(),
            Value::Text("estimate".into()),
        ),
    ];
    let text = Settings::from_values(Some(&sim.network), &off)
        .unwrap_err()
        .to_string();
    assert!(text.contains("setting 'variance_components'"), "{text}");
    // Settings made in code are refused by the adjustment.
    let settings = Settings {
        reliability: false,
        snooping: snooping(0.001),
        ..settings(&sim, EarthModel::Flat, Weighting::Instrument)
    };
    let err = adjust(&sim.network, &settings).unwrap_err().to_string();
    assert!(
        err.contains("snooping") && err.contains("reliability"),
        "{err}"
    );
}
