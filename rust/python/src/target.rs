// The laser target's binding: numpy arrays in and out, GIL released,
// core errors mapped. No mathematics here.

use crate::{core_error, run};
use metronet_core::target::calibration::CalibrationMap;
use metronet_core::target::offset::{self, PrismPose};
use metronet_core::target::pose;
use metronet_core::target::spot::{self, SpotSettings};
use metronet_core::trig::Trig;
use nalgebra::Vector3;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

type Col<'py> = Bound<'py, PyArray1<f64>>;

fn col(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().to_vec()
}

fn same_len(cols: &[&Vec<f64>]) -> PyResult<usize> {
    let n = cols[0].len();
    if cols.iter().any(|c| c.len() != n) {
        return Err(PyValueError::new_err("arrays of different lengths"));
    }
    Ok(n)
}

/// Pitch and roll from inclinometer readings (eq. 1); raises for readings no
/// attitude can give, listing them.
#[pyfunction]
pub fn target_pitch_roll<'py>(
    py: Python<'py>,
    incl_x: PyReadonlyArray1<'py, f64>,
    incl_y: PyReadonlyArray1<'py, f64>,
    range_rad: f64,
) -> PyResult<(Col<'py>, Col<'py>)> {
    let (x, y) = (col(&incl_x), col(&incl_y));
    let n = same_len(&[&x, &y])?;
    let (pitch, roll) = run(py, || {
        let readings: Vec<(f64, f64)> = x.iter().copied().zip(y.iter().copied()).collect();
        pose::check_inclinometer(&readings, range_rad)?;
        Ok((0..n)
            .map(|i| pose::pitch_roll(x[i], y[i]).expect("checked"))
            .unzip::<f64, f64, Vec<_>, Vec<_>>())
    })?;
    Ok((
        Array1::from(pitch).into_pyarray(py),
        Array1::from(roll).into_pyarray(py),
    ))
}

/// Yaw, eq. (8), vectorised (equal-length arrays).
#[pyfunction]
pub fn target_yaw<'py>(
    py: Python<'py>,
    theta: PyReadonlyArray1<'py, f64>,
    mu: PyReadonlyArray1<'py, f64>,
    nu: PyReadonlyArray1<'py, f64>,
    pitch: PyReadonlyArray1<'py, f64>,
    roll: PyReadonlyArray1<'py, f64>,
    delta_alpha: PyReadonlyArray1<'py, f64>,
) -> PyResult<Col<'py>> {
    let (t, m, v, b, g, d) = (
        col(&theta),
        col(&mu),
        col(&nu),
        col(&pitch),
        col(&roll),
        col(&delta_alpha),
    );
    let n = same_len(&[&t, &m, &v, &b, &g, &d])?;
    let out = py.detach(|| {
        (0..n)
            .map(|i| pose::yaw(t[i], m[i], v[i], b[i], g[i], d[i]))
            .collect::<Vec<_>>()
    });
    Ok(Array1::from(out).into_pyarray(py))
}

/// Roll standard deviation, eq. (9).
#[pyfunction]
pub fn target_roll_std<'py>(
    py: Python<'py>,
    incl_x: PyReadonlyArray1<'py, f64>,
    incl_y: PyReadonlyArray1<'py, f64>,
    s_incl: PyReadonlyArray1<'py, f64>,
) -> PyResult<Col<'py>> {
    let (x, y, s) = (col(&incl_x), col(&incl_y), col(&s_incl));
    let n = same_len(&[&x, &y, &s])?;
    let out = py.detach(|| {
        (0..n)
            .map(|i| pose::roll_std(x[i], y[i], s[i]).unwrap_or(f64::NAN))
            .collect::<Vec<_>>()
    });
    Ok(Array1::from(out).into_pyarray(py))
}

/// Yaw standard deviation, eq. (10); `values` is (N, 11): mu, nu, pitch,
/// roll, delta_alpha, s_pitch, s_roll, s_mu, s_nu, s_delta_alpha, s_theta.
#[pyfunction]
pub fn target_yaw_std<'py>(
    py: Python<'py>,
    values: PyReadonlyArray2<'py, f64>,
) -> PyResult<Col<'py>> {
    let v = values.as_array();
    if v.ncols() != 11 {
        return Err(PyValueError::new_err("yaw_std: expected (N, 11)"));
    }
    let rows: Vec<[f64; 11]> = v
        .rows()
        .into_iter()
        .map(|r| std::array::from_fn(|k| r[k]))
        .collect();
    let out = py.detach(|| {
        rows.iter()
            .map(|r| {
                pose::yaw_std(
                    r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10],
                )
            })
            .collect::<Vec<_>>()
    });
    Ok(Array1::from(out).into_pyarray(py))
}

/// Yaw, pitch, roll and their standard deviations of N readings (core
/// `pose::poses`) from the arrays, borrowed, not copied: `values` are the
/// columns of `pose::POSE_INPUTS`, each contiguous, of length N or 1.
/// Returns the four columns of `pose::POSE_OUTPUTS`; readings no attitude
/// can give are raised, listed.
#[pyfunction]
pub fn target_poses<'py>(
    py: Python<'py>,
    values: Vec<PyReadonlyArray1<'py, f64>>,
    range_rad: f64,
) -> PyResult<Vec<Col<'py>>> {
    let cols: Vec<&[f64]> = values
        .iter()
        .map(|c| {
            c.as_slice()
                .map_err(|_| PyValueError::new_err("poses: columns must be contiguous"))
        })
        .collect::<PyResult<_>>()?;
    let cols: &[&[f64]; 11] = cols
        .as_slice()
        .try_into()
        .map_err(|_| PyValueError::new_err("poses: expected 11 columns"))?;
    let n = cols.iter().map(|c| c.len()).max().unwrap_or(0);
    // numpy's own arrays (it asks the kernel for huge pages), written in place.
    let out: Vec<Col<'py>> = (0..4).map(|_| PyArray1::zeros(py, n, false)).collect();
    let mut views: Vec<_> = out.iter().map(|c| c.readwrite()).collect();
    let [a, b, c, d] = &mut views[..] else {
        unreachable!("four columns")
    };
    let slices = [a, b, c, d].map(|v| v.as_slice_mut().expect("a new array is contiguous"));
    run(py, || pose::poses(cols, slices, range_rad, Trig::fastest()))?;
    drop(views);
    Ok(out)
}

/// Which trigonometric kernels the poses are computed with (e.g. "libmvec AVX-512").
#[pyfunction]
pub fn target_trig() -> &'static str {
    Trig::fastest().name()
}

/// The attitude matrix R = Rz(yaw) Rx(pitch) Ry(roll) (conventions.rs).
#[pyfunction]
pub fn target_attitude<'py>(
    py: Python<'py>,
    yaw: f64,
    pitch: f64,
    roll: f64,
) -> Bound<'py, numpy::PyArray2<f64>> {
    let r = metronet_core::conventions::target_attitude(yaw, pitch, roll);
    numpy::ndarray::Array2::from_shape_fn((3, 3), |(i, j)| r[(i, j)]).into_pyarray(py)
}

/// Monte Carlo of one pose: inclinometer, beam angles, delta_alpha and theta
/// perturbed by their sigmas; returns the standard deviations of yaw, pitch
/// and roll over `samples`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn target_monte_carlo(
    py: Python<'_>,
    theta: f64,
    mu: f64,
    nu: f64,
    incl_x: f64,
    incl_y: f64,
    delta_alpha: f64,
    sigmas: [f64; 5],
    samples: usize,
    seed: u64,
    range_rad: f64,
) -> PyResult<(f64, f64, f64)> {
    run(py, || {
        metronet_core::target::monte_carlo(
            theta,
            mu,
            nu,
            incl_x,
            incl_y,
            delta_alpha,
            sigmas,
            samples,
            seed,
            range_rad,
        )
    })
}

/// The spot centre of a camera frame (2-D array); raises with the reason.
#[pyfunction]
pub fn target_spot_centre(
    py: Python<'_>,
    frame: PyReadonlyArray2<'_, f64>,
    threshold_sigmas: f64,
    saturation: f64,
    min_pixels: usize,
) -> PyResult<(f64, f64)> {
    let f = frame.as_array();
    let width = f.ncols();
    let data: Vec<f64> = f.iter().copied().collect();
    let settings = SpotSettings {
        threshold_sigmas,
        saturation,
        min_pixels,
    };
    run(py, || spot::centre(&data, width, &settings))
}

/// A calibration map built from a table (N, 4): x_px, y_px, mu, nu (rad).
#[pyclass(frozen, name = "CalibrationMap", module = "metronet._core")]
pub struct PyCalibrationMap {
    map: CalibrationMap,
}

#[pymethods]
impl PyCalibrationMap {
    #[new]
    fn new(py: Python<'_>, table: PyReadonlyArray2<'_, f64>) -> PyResult<Self> {
        let t = table.as_array();
        if t.ncols() != 4 {
            return Err(PyValueError::new_err("calibration table: expected (N, 4)"));
        }
        let rows: Vec<[f64; 4]> = t
            .rows()
            .into_iter()
            .map(|r| [r[0], r[1], r[2], r[3]])
            .collect();
        let map = CalibrationMap::new(&rows).map_err(|e| core_error(py, e))?;
        Ok(PyCalibrationMap { map })
    }
    #[getter]
    fn kind(&self) -> &'static str {
        match self.map {
            CalibrationMap::Grid { .. } => "grid",
            CalibrationMap::Scattered { .. } => "scattered",
        }
    }
    /// (mu, nu) at spot centres; raises for points outside the calibrated area.
    fn map<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'py, f64>,
        y: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Col<'py>, Col<'py>)> {
        let (x, y) = (col(&x), col(&y));
        same_len(&[&x, &y])?;
        let (mu, nu) = run(py, || self.map.map_all(&x, &y))?;
        Ok((
            Array1::from(mu).into_pyarray(py),
            Array1::from(nu).into_pyarray(py),
        ))
    }
}

fn prism_poses(values: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<PrismPose>> {
    let v = values.as_array();
    if v.ncols() != 11 {
        return Err(PyValueError::new_err(
            "poses: expected (N, 11): theta, mu, nu, pitch, roll, target xyz, prism xyz",
        ));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| PrismPose {
            theta: r[0],
            mu: r[1],
            nu: r[2],
            pitch: r[3],
            roll: r[4],
            target_mm: Vector3::new(r[5], r[6], r[7]),
            prism_mm: Vector3::new(r[8], r[9], r[10]),
        })
        .collect())
}

/// delta_alpha and the prism offset jointly, with covariance; and the
/// paper's per-pose values for that offset.
#[pyfunction]
pub fn target_calibrate_offset<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    sigma_mm: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let poses = prism_poses(&poses)?;
    let (cal, each) = run(py, || {
        let cal = offset::joint(&poses, sigma_mm)?;
        let each = offset::per_pose(&poses, &cal.prism_offset_mm);
        Ok((cal, each))
    })?;
    let d = PyDict::new(py);
    d.set_item("delta_alpha", cal.delta_alpha)?;
    d.set_item("prism_offset_mm", cal.prism_offset_mm.as_slice().to_vec())?;
    let c = cal.covariance;
    d.set_item(
        "covariance",
        (0..4)
            .map(|r| (0..4).map(|k| c[(r, k)]).collect::<Vec<f64>>())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("sigma0", cal.sigma0)?;
    d.set_item("iterations", cal.iterations)?;
    d.set_item("per_pose", Array1::from(each).into_pyarray(py))?;
    Ok(d)
}

/// The paper's per-pose back-calculation for a known prism offset.
#[pyfunction]
pub fn target_offset_per_pose<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    prism_offset_mm: [f64; 3],
) -> PyResult<Col<'py>> {
    let poses = prism_poses(&poses)?;
    let p = Vector3::from(prism_offset_mm);
    Ok(Array1::from(py.detach(|| offset::per_pose(&poses, &p))).into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCalibrationMap>()?;
    for f in [
        wrap_pyfunction!(target_pitch_roll, m)?,
        wrap_pyfunction!(target_poses, m)?,
        wrap_pyfunction!(target_trig, m)?,
        wrap_pyfunction!(target_attitude, m)?,
        wrap_pyfunction!(target_yaw, m)?,
        wrap_pyfunction!(target_roll_std, m)?,
        wrap_pyfunction!(target_yaw_std, m)?,
        wrap_pyfunction!(target_monte_carlo, m)?,
        wrap_pyfunction!(target_spot_centre, m)?,
        wrap_pyfunction!(target_calibrate_offset, m)?,
        wrap_pyfunction!(target_offset_per_pose, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
