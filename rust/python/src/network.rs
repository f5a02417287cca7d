// The network adjustment's binding: a payload dict of numpy arrays and lists
// to the core's Network, and the Adjustment back as arrays. Conversion only.

use crate::{core_error, run, MatricesPy, RowsPy, Vec3Py};
use metronet_core::network::simulate::RocketSled;
use metronet_core::network::*;
use metronet_core::Error;
use nalgebra::Vector3;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn item<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
    d.get_item(key)?
        .ok_or_else(|| PyKeyError::new_err(format!("network payload: missing '{key}'")))?
        .extract::<T>()
        .map_err(|e| {
            let e: PyErr = e.into();
            PyValueError::new_err(format!("network payload '{key}': {e}"))
        })
}

fn unknown(option: &'static str, value: &str, expected: &'static str) -> Error {
    Error::UnknownOption {
        option,
        value: value.to_string(),
        expected,
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn network(d: &Bound<'_, PyDict>) -> PyResult<Result<Network, Error>> {
    let kinds: Vec<String> = item(d, "instrument_kind")?;
    let inst: PyReadonlyArray2<f64> = item(d, "instrument_sigma")?;
    let inst = inst.as_array();
    let station_instrument: Vec<usize> = item(d, "station_instrument")?;
    let station_levelled: Vec<bool> = item(d, "station_levelled")?;
    let station_free_scale: Vec<bool> = item(d, "station_free_scale")?;
    let roles: Vec<String> = item(d, "point_role")?;
    let approx: PyReadonlyArray2<f64> = item(d, "point_approx")?;
    let approx = approx.as_array();
    let control: PyReadonlyArray1<f64> = item(d, "point_control_sigma")?;
    let control = control.as_array();
    let obs_station: PyReadonlyArray1<i64> = item(d, "obs_station")?;
    let obs_point: PyReadonlyArray1<i64> = item(d, "obs_point")?;
    let obs_kind: PyReadonlyArray1<i64> = item(d, "obs_cartesian")?;
    let obs_values: PyReadonlyArray2<f64> = item(d, "obs_values")?;
    let obs_sdev: PyReadonlyArray2<f64> = item(d, "obs_sdev")?;
    let obs_n: PyReadonlyArray1<i64> = item(d, "obs_n")?;
    let bar_a: Vec<usize> = item(d, "bar_a")?;
    let bar_b: Vec<usize> = item(d, "bar_b")?;
    let bar_length: Vec<f64> = item(d, "bar_length")?;
    let bar_sigma: Vec<f64> = item(d, "bar_sigma")?;
    let bar_constraint: Vec<bool> = item(d, "bar_constraint")?;
    let station_names: Vec<String> = item(d, "station_names")?;
    let point_names: Vec<String> = item(d, "point_names")?;
    let (os, op, ok, ov, osd, on) = (
        obs_station.as_array(),
        obs_point.as_array(),
        obs_kind.as_array(),
        obs_values.as_array(),
        obs_sdev.as_array(),
        obs_n.as_array(),
    );
    let build = || -> Result<Network, Error> {
        let instruments = kinds
            .iter()
            .enumerate()
            .map(|(i, k)| {
                Ok(Instrument {
                    kind: match k.as_str() {
                        "laser_tracker" => InstrumentKind::LaserTracker,
                        "total_station" => InstrumentKind::TotalStation,
                        "generic" => InstrumentKind::Generic,
                        other => {
                            return Err(unknown(
                                "instrument kind",
                                other,
                                "laser_tracker, total_station, generic",
                            ))
                        }
                    },
                    distance_a_mm: inst[[i, 0]],
                    distance_b_ppm: inst[[i, 1]],
                    angle_rad: inst[[i, 2]],
                    point_a_mm: inst[[i, 3]],
                    point_b_ppm: inst[[i, 4]],
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let points = roles
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let a = Vector3::new(approx[[i, 0]], approx[[i, 1]], approx[[i, 2]]);
                Ok(Point {
                    role: match r.as_str() {
                        "marker" => Role::Marker,
                        "temporary" => Role::Temporary,
                        "scalebar" => Role::ScaleBar,
                        "control" => Role::Control,
                        other => {
                            return Err(unknown(
                                "point role",
                                other,
                                "marker, temporary, scalebar, control",
                            ))
                        }
                    },
                    approx: a.iter().all(|v| v.is_finite()).then_some(a),
                    control_sigma_mm: finite(control[i]),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let observations = (0..os.len())
            .map(|i| Observation {
                station: os[i] as usize,
                point: op[i] as usize,
                reading: if ok[i] != 0 {
                    let s = Vector3::new(osd[[i, 0]], osd[[i, 1]], osd[[i, 2]]);
                    Reading::Cartesian {
                        xyz_mm: Vector3::new(ov[[i, 0]], ov[[i, 1]], ov[[i, 2]]),
                        s_xyz_mm: s.iter().all(|v| v.is_finite()).then_some(s),
                    }
                } else {
                    Reading::Spherical {
                        hz_rad: finite(ov[[i, 0]]),
                        v_rad: finite(ov[[i, 1]]),
                        sd_mm: finite(ov[[i, 2]]),
                        s_hz_rad: finite(osd[[i, 0]]),
                        s_v_rad: finite(osd[[i, 1]]),
                        s_sd_mm: finite(osd[[i, 2]]),
                    }
                },
                n: on[i].max(1) as u32,
            })
            .collect();
        Ok(Network {
            instruments,
            stations: (0..station_instrument.len())
                .map(|i| Station {
                    instrument: station_instrument[i],
                    levelled: station_levelled[i],
                    free_scale: station_free_scale[i],
                })
                .collect(),
            points,
            observations,
            scale_bars: (0..bar_a.len())
                .map(|i| ScaleBar {
                    point_a: bar_a[i],
                    point_b: bar_b[i],
                    length_mm: bar_length[i],
                    sigma_mm: bar_sigma[i],
                    use_: if bar_constraint[i] {
                        BarUse::Constraint
                    } else {
                        BarUse::Check
                    },
                })
                .collect(),
            station_names,
            point_names,
        })
    };
    Ok(build())
}

fn settings(d: &Bound<'_, PyDict>) -> PyResult<Result<Settings, Error>> {
    let datum: String = item(d, "datum")?;
    let first: usize = item(d, "first")?;
    let last: usize = item(d, "last")?;
    let weighting: String = item(d, "weighting")?;
    let earth: String = item(d, "earth_model")?;
    let radius_mm: f64 = item(d, "earth_radius_mm")?;
    let refraction_k: f64 = item(d, "refraction_k")?;
    let max_iterations: usize = item(d, "max_iterations")?;
    let tolerance: f64 = item(d, "tolerance")?;
    let confidence: f64 = item(d, "confidence")?;
    let snooping: bool = item(d, "snooping")?;
    let significance: f64 = item(d, "significance")?;
    let max_rejections: usize = item(d, "max_rejections")?;
    let mc_samples: usize = item(d, "monte_carlo_samples")?;
    let mc_seed: u64 = item(d, "monte_carlo_seed")?;
    let robust: String = item(d, "robust")?;
    let robust_k: f64 = item(d, "robust_k")?;
    let a_priori: bool = item(d, "a_priori")?;
    Ok((|| {
        Ok(Settings {
            datum: match datum.as_str() {
                "track" => Datum::Track { first, last },
                "control" => Datum::Control,
                "free" => Datum::Free,
                other => return Err(unknown("datum", other, "track, control, free")),
            },
            weighting: match weighting.as_str() {
                "instrument" => Weighting::Instrument,
                "type_a" => Weighting::TypeA,
                "combined" => Weighting::Combined,
                "lagrange" => Weighting::Lagrange,
                other => {
                    return Err(unknown(
                        "weighting",
                        other,
                        "instrument, type_a, combined, lagrange",
                    ))
                }
            },
            earth: match earth.as_str() {
                "sphere" => EarthModel::Sphere {
                    radius_mm,
                    refraction_k,
                },
                "flat" => EarthModel::Flat,
                other => return Err(unknown("earth_model", other, "sphere, flat")),
            },
            max_iterations,
            tolerance,
            confidence,
            snooping: snooping.then_some(Snooping {
                significance,
                max_rejections,
            }),
            power: 0.80,
            monte_carlo: (mc_samples > 0).then_some(MonteCarlo {
                samples: mc_samples,
                seed: mc_seed,
            }),
            robust: match robust.as_str() {
                "none" => None,
                "huber" => Some(RobustKind::Huber),
                "danish" => Some(RobustKind::Danish),
                other => return Err(unknown("robust", other, "none, huber, danish")),
            }
            .map(|kind| Robust {
                kind,
                k: robust_k,
                max_rounds: 100,
            }),
            a_priori,
        })
    })())
}

fn key(kind: RowKind) -> (&'static str, usize, &'static str) {
    match kind {
        RowKind::Reading { obs, component } => ("reading", obs, component.as_str()),
        RowKind::Bar { bar } => ("bar", bar, "length"),
        RowKind::Control { point, axis } => ("control", point, ["x", "y", "z"][axis]),
    }
}

/// The adjusted network, held in Rust; arrays are made when read.
#[pyclass(frozen, name = "NetworkAdjustment", module = "metronet._core")]
pub struct PyNetworkAdjustment {
    adj: Adjustment,
}

fn rows_of(v: &[Vector3<f64>]) -> Array2<f64> {
    Array2::from_shape_fn((v.len(), 3), |(i, j)| v[i][j])
}

#[pymethods]
impl PyNetworkAdjustment {
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        rows_of(&self.adj.points).into_pyarray(py)
    }
    #[getter]
    fn point_covariance<'py>(&self, py: Python<'py>) -> MatricesPy<'py> {
        let c = &self.adj.point_covariance;
        Array3::from_shape_fn((c.len(), 3, 3), |(i, r, k)| c[i][(r, k)]).into_pyarray(py)
    }
    #[getter]
    fn point_ellipsoids<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        let e = &self.adj.point_ellipsoids;
        Array2::from_shape_fn((e.len(), 3), |(i, j)| e[i].semi_axes_mm[j]).into_pyarray(py)
    }
    /// The ellipsoids' axes: row k of point i is the direction of semi-axis k.
    #[getter]
    fn point_ellipsoid_axes<'py>(&self, py: Python<'py>) -> MatricesPy<'py> {
        let e = &self.adj.point_ellipsoids;
        Array3::from_shape_fn((e.len(), 3, 3), |(i, k, j)| e[i].axes[(j, k)]).into_pyarray(py)
    }
    #[getter]
    fn heights<'py>(&self, py: Python<'py>) -> Option<Vec3Py<'py>> {
        self.adj
            .heights
            .as_ref()
            .map(|h| Array1::from(h.clone()).into_pyarray(py))
    }
    #[getter]
    fn station_positions<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        let t: Vec<_> = self.adj.stations.iter().map(|s| s.t).collect();
        rows_of(&t).into_pyarray(py)
    }
    #[getter]
    fn station_rotations<'py>(&self, py: Python<'py>) -> MatricesPy<'py> {
        let s = &self.adj.stations;
        Array3::from_shape_fn((s.len(), 3, 3), |(i, r, k)| s[i].rotation[(r, k)]).into_pyarray(py)
    }
    #[getter]
    fn station_scales(&self) -> Vec<f64> {
        self.adj.stations.iter().map(|s| s.scale).collect()
    }
    /// Per row: (kind, index, component) with kind "reading" (index = the
    /// observation), "bar" (the scale bar) or "control" (the point).
    #[getter]
    fn row_keys(&self) -> Vec<(&'static str, usize, &'static str)> {
        self.adj.rows.iter().map(|r| key(r.kind)).collect()
    }
    /// Per row: residual, sigma, redundancy, w, minimal detectable bias, its
    /// effect on the observed point (mm; NaN where undefined) and the robust
    /// weight factor.
    #[getter]
    fn row_values<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        let r = &self.adj.rows;
        Array2::from_shape_fn((r.len(), 7), |(i, j)| match j {
            0 => r[i].residual,
            1 => r[i].sigma,
            2 => r[i].redundancy,
            3 => r[i].w.unwrap_or(f64::NAN),
            4 => r[i].mdb.unwrap_or(f64::NAN),
            5 => r[i].mdb_effect_mm.unwrap_or(f64::NAN),
            _ => r[i].weight_factor,
        })
        .into_pyarray(py)
    }
    /// Observations rejected by data snooping: (kind, index, component, w,
    /// residual, round), as `row_keys` names rows.
    #[getter]
    fn rejected(&self) -> Vec<(&'static str, usize, &'static str, f64, f64, usize)> {
        self.adj
            .rejected
            .iter()
            .map(|r| {
                let (k, i, c) = key(r.kind);
                (k, i, c, r.w, r.residual, r.round)
            })
            .collect()
    }
    /// Monte Carlo point covariances (N, 3, 3), a priori, when asked for.
    #[getter]
    fn monte_carlo_covariance<'py>(&self, py: Python<'py>) -> Option<MatricesPy<'py>> {
        self.adj.monte_carlo_covariance.as_ref().map(|c| {
            Array3::from_shape_fn((c.len(), 3, 3), |(i, r, k)| c[i][(r, k)]).into_pyarray(py)
        })
    }
    #[getter]
    fn critical_w(&self) -> Option<f64> {
        self.adj.critical_w
    }
    /// Per scale bar: adjusted length, error, sigma.
    #[getter]
    fn bars<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        let b = &self.adj.bars;
        Array2::from_shape_fn((b.len(), 3), |(i, j)| {
            [b[i].adjusted_mm, b[i].error_mm, b[i].sigma_mm][j]
        })
        .into_pyarray(py)
    }
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let a = &self.adj;
        let d = PyDict::new(py);
        d.set_item("sigma0", a.sigma0)?;
        d.set_item("dof", a.dof)?;
        d.set_item("iterations", a.iterations)?;
        d.set_item("converged", a.termination == Termination::Converged)?;
        d.set_item("termination", format!("{:?}", a.termination).to_lowercase())?;
        d.set_item("chi2", a.cost)?;
        d.set_item("chi2_lower", a.chi2_lower)?;
        d.set_item("chi2_upper", a.chi2_upper)?;
        d.set_item("global_test_passed", a.global_test_passed)?;
        d.set_item("unknowns", a.unknowns)?;
        d.set_item("observations", a.rows.len())?;
        d.set_item("normal_nonzeros", a.normal_nonzeros)?;
        d.set_item("cost_history", a.cost_history.clone())?;
        if let Some(rounds) = a.robust_rounds {
            d.set_item("robust_rounds", rounds)?;
            d.set_item("robust_converged", a.robust_converged)?;
        }
        Ok(d)
    }
}

/// Adjust a network given as the payload of `metronet.network`.
#[pyfunction]
pub fn adjust_network(
    py: Python<'_>,
    payload: &Bound<'_, PyDict>,
    options: &Bound<'_, PyDict>,
) -> PyResult<PyNetworkAdjustment> {
    let net = network(payload)?.map_err(|e| core_error(py, e))?;
    let settings = settings(options)?.map_err(|e| core_error(py, e))?;
    let adj = run(py, || adjust(&net, &settings))?;
    Ok(PyNetworkAdjustment { adj })
}

/// The pre-analysis of a planned network: `setups` (S, 4) are the stations'
/// planned positions (mm) and headings (rad); the observations say which
/// components each station reads.
#[pyfunction]
pub fn plan_network(
    py: Python<'_>,
    payload: &Bound<'_, PyDict>,
    options: &Bound<'_, PyDict>,
    setups: PyReadonlyArray2<'_, f64>,
) -> PyResult<PyNetworkAdjustment> {
    use metronet_core::network::plan::{pre_analysis, SetUp};
    let net = network(payload)?.map_err(|e| core_error(py, e))?;
    let settings = settings(options)?.map_err(|e| core_error(py, e))?;
    let a = setups.as_array();
    if a.ncols() != 4 {
        return Err(PyValueError::new_err(
            "set-ups are (S, 4): x, y, z, heading",
        ));
    }
    let setups: Vec<SetUp> = a
        .rows()
        .into_iter()
        .map(|r| SetUp {
            position_mm: Vector3::new(r[0], r[1], r[2]),
            heading_rad: r[3],
        })
        .collect();
    let adj = run(py, || pre_analysis(&net, &settings, &setups))?;
    Ok(PyNetworkAdjustment { adj })
}

/// Simulate [LiQuLi2020]'s rocket-sled survey; returns a payload (as
/// `adjust_network` takes it) with the truth.
#[pyfunction]
#[pyo3(signature = (markers, spacing_m, seed, noise=1.0, repeats=10, total_station_range_m=700.0, tracker_range_m=80.0, temporary_offset_m=60.0))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_rocket_sled<'py>(
    py: Python<'py>,
    markers: usize,
    spacing_m: f64,
    seed: u64,
    noise: f64,
    repeats: u32,
    total_station_range_m: f64,
    tracker_range_m: f64,
    temporary_offset_m: f64,
) -> PyResult<Bound<'py, PyDict>> {
    if markers < 2 || spacing_m <= 0.0 || repeats == 0 {
        return Err(PyValueError::new_err(
            "simulate: needs at least 2 markers, a positive spacing and repeats",
        ));
    }
    let layout = RocketSled {
        markers,
        spacing_m,
        seed,
        noise,
        repeats,
        total_station_range_m,
        tracker_range_m,
        temporary_offset_m,
        ..Default::default()
    };
    let sim = py.detach(|| layout.simulate());
    let net = &sim.network;
    let d = PyDict::new(py);
    let kind = |k: InstrumentKind| match k {
        InstrumentKind::LaserTracker => "laser_tracker",
        InstrumentKind::TotalStation => "total_station",
        InstrumentKind::Generic => "generic",
    };
    d.set_item(
        "instrument_kind",
        net.instruments
            .iter()
            .map(|i| kind(i.kind))
            .collect::<Vec<_>>(),
    )?;
    let u = &sim.instrument_u;
    d.set_item(
        "instrument_u",
        Array2::from_shape_fn((u.len(), 5), |(i, j)| {
            [
                u[i].distance_a_mm,
                u[i].distance_b_ppm,
                u[i].angle_rad,
                u[i].point_a_mm,
                u[i].point_b_ppm,
            ][j]
        })
        .into_pyarray(py),
    )?;
    d.set_item(
        "station_instrument",
        net.stations
            .iter()
            .map(|s| s.instrument)
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "station_levelled",
        net.stations.iter().map(|s| s.levelled).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "station_free_scale",
        net.stations
            .iter()
            .map(|s| s.free_scale)
            .collect::<Vec<_>>(),
    )?;
    let role = |r: Role| match r {
        Role::Marker => "marker",
        Role::Temporary => "temporary",
        Role::ScaleBar => "scalebar",
        Role::Control => "control",
    };
    d.set_item(
        "point_role",
        net.points.iter().map(|p| role(p.role)).collect::<Vec<_>>(),
    )?;
    let obs = &net.observations;
    let values = Array2::from_shape_fn((obs.len(), 6), |(i, j)| match &obs[i].reading {
        Reading::Spherical {
            hz_rad,
            v_rad,
            sd_mm,
            s_hz_rad,
            s_v_rad,
            s_sd_mm,
        } => [*hz_rad, *v_rad, *sd_mm, *s_hz_rad, *s_v_rad, *s_sd_mm][j].unwrap_or(f64::NAN),
        Reading::Cartesian { .. } => f64::NAN,
    });
    d.set_item(
        "obs_station",
        obs.iter().map(|o| o.station).collect::<Vec<_>>(),
    )?;
    d.set_item("obs_point", obs.iter().map(|o| o.point).collect::<Vec<_>>())?;
    d.set_item("obs_n", obs.iter().map(|o| o.n).collect::<Vec<_>>())?;
    d.set_item("obs_spherical", values.into_pyarray(py))?;
    let bars = &net.scale_bars;
    d.set_item("bar_a", bars.iter().map(|b| b.point_a).collect::<Vec<_>>())?;
    d.set_item("bar_b", bars.iter().map(|b| b.point_b).collect::<Vec<_>>())?;
    d.set_item(
        "bar_length",
        bars.iter().map(|b| b.length_mm).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "bar_sigma",
        bars.iter().map(|b| b.sigma_mm).collect::<Vec<_>>(),
    )?;
    d.set_item("station_names", net.station_names.clone())?;
    d.set_item("point_names", net.point_names.clone())?;
    d.set_item("truth_points", rows_of(&sim.truth_points).into_pyarray(py))?;
    let st: Vec<_> = sim.truth_stations.iter().map(|s| s.t).collect();
    d.set_item("truth_station_positions", rows_of(&st).into_pyarray(py))?;
    let ts = &sim.truth_stations;
    d.set_item(
        "truth_station_rotations",
        Array3::from_shape_fn((ts.len(), 3, 3), |(i, r, k)| ts[i].rotation[(r, k)])
            .into_pyarray(py),
    )?;
    Ok(d)
}
