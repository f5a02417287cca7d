// The network adjustment's binding: a document's tables (metronet._core.Table)
// to the core's validated Network, settings as (key, value) pairs, and the
// adjustment's result tables and arrays back. Conversion only.

use crate::table::PyTable;
use crate::{core_error, matrices_to_numpy, report, rows_to_numpy, run, MatricesPy, RowsPy};
use metronet_core::network::input::NetworkInput;
use metronet_core::network::plan::pre_analysis;
use metronet_core::network::schema::document;
use metronet_core::network::simulate::RocketSled;
use metronet_core::network::*;
use metronet_core::table::{Shape, Table};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

/// A validated network document, held in Rust.
#[pyclass(frozen, name = "Network", module = "metronet._core")]
pub struct PyNetwork {
    net: Arc<Network>,
}

/// A problem as (table, row, column, message).
type Located = (String, Option<usize>, Option<String>, String);

#[pymethods]
impl PyNetwork {
    /// The network of a document's tables (any missing are empty); raises
    /// InputError listing every problem, located by table, row index and column.
    #[new]
    #[pyo3(signature = (tables, planned=false))]
    fn new(py: Python<'_>, tables: Vec<PyRef<'_, PyTable>>, planned: bool) -> PyResult<Self> {
        let input = NetworkInput {
            tables: tables.iter().map(|t| t.table.clone()).collect(),
            planned,
        };
        let net = run(py, || input.validate())?;
        Ok(PyNetwork { net: Arc::new(net) })
    }

    /// What was read but looks suspicious: (table, row, column, message).
    #[getter]
    fn warnings(&self) -> Vec<Located> {
        self.net
            .warnings
            .iter()
            .map(|p| (p.table.clone(), p.row, p.column.clone(), p.reason.clone()))
            .collect()
    }
    #[getter]
    fn point_ids(&self) -> Vec<String> {
        self.net.point_names.clone()
    }
    #[getter]
    fn station_ids(&self) -> Vec<String> {
        self.net.station_names.clone()
    }
    #[getter]
    fn planned(&self) -> bool {
        self.net.planned
    }

    /// Adjust with the settings `given` as (key, value) pairs over the
    /// declared defaults (a later pair of a key wins).
    fn adjust(
        &self,
        py: Python<'_>,
        given: Vec<(String, Bound<'_, PyAny>)>,
    ) -> PyResult<PyNetworkAdjustment> {
        self.run(py, given, adjust)
    }

    /// What the samples of a Monte Carlo study start from: the
    /// least-squares adjustment with the settings `given`.
    fn sampler(
        &self,
        py: Python<'_>,
        given: Vec<(String, Bound<'_, PyAny>)>,
    ) -> PyResult<PyMonteCarloSampler> {
        let settings = self.settings(py, &given)?;
        let net = self.net.clone();
        let sampler = run(py, || sampler(&net, &settings))?;
        Ok(PyMonteCarloSampler { net, sampler })
    }

    /// The least-squares problem the settings `given` pose, as the tables
    /// points, stations and rows (metronet-core's `network::problem`).
    fn problem(
        &self,
        py: Python<'_>,
        given: Vec<(String, Bound<'_, PyAny>)>,
    ) -> PyResult<Vec<PyTable>> {
        let settings = self.settings(py, &given)?;
        let net = self.net.clone();
        let tables = run(py, || problem(&net, &settings))?;
        Ok(tables.into_iter().map(PyTable::of).collect())
    }

    /// Every reading component's standard deviation under the settings
    /// `given`: the table weights (metronet-core's `network::weights`).
    fn weights(&self, py: Python<'_>, given: Vec<(String, Bound<'_, PyAny>)>) -> PyResult<PyTable> {
        let settings = self.settings(py, &given)?;
        let net = self.net.clone();
        Ok(PyTable::of(run(py, || weights(&net, &settings))?))
    }

    /// The pre-analysis of a planned network (a-priori covariances).
    fn plan(
        &self,
        py: Python<'_>,
        given: Vec<(String, Bound<'_, PyAny>)>,
    ) -> PyResult<PyNetworkAdjustment> {
        self.run(py, given, pre_analysis)
    }
}

impl PyNetwork {
    /// The settings `given` as (key, value) pairs over the declared defaults.
    fn settings(&self, py: Python<'_>, given: &[(String, Bound<'_, PyAny>)]) -> PyResult<Settings> {
        let values = crate::options::given(given)?;
        Settings::from_values(Some(&self.net), &values).map_err(|e| core_error(py, e))
    }

    fn run(
        &self,
        py: Python<'_>,
        given: Vec<(String, Bound<'_, PyAny>)>,
        how: fn(&Network, &Settings) -> metronet_core::Result<Adjustment>,
    ) -> PyResult<PyNetworkAdjustment> {
        let settings = self.settings(py, &given)?;
        let net = self.net.clone();
        let adj = run(py, || how(&net, &settings))?;
        Ok(PyNetworkAdjustment { net, settings, adj })
    }
}

/// The start of a Monte Carlo study's samples, held in Rust
/// (metronet-core's `network::monte_carlo`).
#[pyclass(frozen, name = "MonteCarloSampler", module = "metronet._core")]
pub struct PyMonteCarloSampler {
    net: Arc<Network>,
    sampler: Sampler,
}

#[pymethods]
impl PyMonteCarloSampler {
    /// Per point, the sum of d d^T over samples first .. first + count of
    /// the Monte Carlo with root `seed`, as its six distinct entries (xx,
    /// yy, zz, xy, xz, yz: the sum is symmetric exactly, d_i d_j being
    /// d_j d_i): an (points, 6) array, two thirds of the full one to send.
    fn sums<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
        first: usize,
        count: usize,
    ) -> Bound<'py, numpy::PyArray2<f64>> {
        let sums = py.detach(|| self.sampler.sums(&self.net, seed, first, count));
        numpy::ndarray::Array2::from_shape_fn((sums.len(), 6), |(i, k)| {
            let (r, c) = SYMMETRIC[k];
            sums[i][(r, c)]
        })
        .into_pyarray(py)
    }
    #[getter]
    fn point_ids(&self) -> Vec<String> {
        self.net.point_names.clone()
    }
}

/// The six distinct entries of a symmetric 3x3 matrix, in the order of
/// `MonteCarloSampler.sums`.
const SYMMETRIC: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// The chunks of a Monte Carlo of `samples` samples, (first, count) in the
/// order their sums are added.
#[pyfunction]
pub fn monte_carlo_chunks(samples: usize) -> Vec<(usize, usize)> {
    metronet_core::network::monte_carlo::chunks(samples)
}

/// An adjusted network, held in Rust; tables and arrays are made when read.
#[pyclass(frozen, name = "NetworkAdjustment", module = "metronet._core")]
pub struct PyNetworkAdjustment {
    net: Arc<Network>,
    settings: Settings,
    adj: Adjustment,
}

#[pymethods]
impl PyNetworkAdjustment {
    /// The names of the result tables (summary, points, stations,
    /// observations, scale_bars, and as the network and the run ask
    /// height_differences, rejected, downweighted, unchecked, solver), in
    /// order.
    fn table_names(&self) -> Vec<&'static str> {
        report::names(&self.net, &self.settings, &self.adj)
    }
    /// The result table `name`, in the data model's units.
    fn table(&self, py: Python<'_>, name: &str) -> PyResult<PyTable> {
        py.detach(|| report::table(&self.net, &self.settings, &self.adj, name))
            .map(PyTable::of)
            .ok_or_else(|| {
                pyo3::exceptions::PyKeyError::new_err(format!("no result table '{name}'"))
            })
    }
    /// This adjustment with the point covariances of a Monte Carlo study
    /// (metronet.studies): an (points, 3, 3) array, which the points table
    /// then gives as mc_sx_mm, mc_sy_mm, mc_sz_mm.
    fn with_monte_carlo(&self, covariance: numpy::PyReadonlyArray3<'_, f64>) -> PyResult<Self> {
        let mc = crate::transform::matrices(&covariance, "covariance")?;
        if mc.len() != self.adj.points.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "covariance: {} points, the network has {}",
                mc.len(),
                self.adj.points.len()
            )));
        }
        let mut adj = self.adj.clone();
        adj.monte_carlo_covariance = Some(mc);
        Ok(PyNetworkAdjustment {
            net: self.net.clone(),
            settings: self.settings.clone(),
            adj,
        })
    }
    /// The solver's report: termination, iterations, usable, message, brief, cost_history.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        report(py, &self.adj.report)
    }
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        rows_to_numpy(py, &self.adj.points)
    }
    /// Every point's 3x3 covariance (N, 3, 3), mm^2; None with covariance = none.
    #[getter]
    fn point_covariance<'py>(&self, py: Python<'py>) -> Option<MatricesPy<'py>> {
        (self.adj.covariance).then(|| matrices_to_numpy(py, &self.adj.point_covariance))
    }
    /// Every station position's 3x3 covariance (S, 3, 3), mm^2; None with covariance = none.
    #[getter]
    fn station_position_covariance<'py>(&self, py: Python<'py>) -> Option<MatricesPy<'py>> {
        let blocks: Vec<_> = (0..self.adj.stations.len())
            .map(|s| self.adj.station_position_covariance(s))
            .collect();
        (self.adj.covariance).then(|| matrices_to_numpy(py, &blocks))
    }
    /// Monte Carlo point covariances (N, 3, 3), a priori, when asked for.
    #[getter]
    fn monte_carlo_covariance<'py>(&self, py: Python<'py>) -> Option<MatricesPy<'py>> {
        self.adj
            .monte_carlo_covariance
            .as_ref()
            .map(|c| matrices_to_numpy(py, c))
    }
}

/// [LiQuLi2020]'s rocket-sled survey, simulated: the network document's
/// tables (instruments as expanded uncertainties, k = 2), the true points
/// and the true station poses.
#[pyfunction]
#[pyo3(signature = (markers, spacing_m, seed, noise=1.0, repeats=10, total_station_range_m=700.0, tracker_range_m=80.0, temporary_offset_m=60.0))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_rocket_sled(
    py: Python<'_>,
    markers: i64,
    spacing_m: f64,
    seed: i64,
    noise: f64,
    repeats: i64,
    total_station_range_m: f64,
    tracker_range_m: f64,
    temporary_offset_m: f64,
) -> PyResult<(Vec<PyTable>, PyTable, PyTable)> {
    let checked = run(py, || {
        RocketSled::checked(
            markers,
            spacing_m,
            seed,
            noise,
            repeats,
            total_station_range_m,
            tracker_range_m,
            temporary_offset_m,
        )
    })?;
    let sim = py.detach(|| checked.simulate());
    let mut truth = Table::new("truth", Shape::Rows);
    truth.text(
        "id",
        sim.network.point_names.iter().cloned().map(Some).collect(),
    );
    for (k, c) in ["x_mm", "y_mm", "z_mm"].iter().enumerate() {
        truth.number(c, "mm", sim.truth_points.iter().map(|p| p[k]).collect());
    }
    let stations = &sim.truth_stations;
    let mut truth_stations = Table::new("truth_stations", Shape::Rows);
    truth_stations.text(
        "id",
        sim.network
            .station_names
            .iter()
            .cloned()
            .map(Some)
            .collect(),
    );
    for (k, c) in ["x_mm", "y_mm", "z_mm"].iter().enumerate() {
        truth_stations.number(c, "mm", stations.iter().map(|s| s.t[k]).collect());
    }
    truth_stations.vectors(
        "rotation",
        "",
        9,
        stations
            .iter()
            .flat_map(|s| (0..9).map(move |i| s.rotation[(i / 3, i % 3)]))
            .collect(),
    );
    Ok((
        document(&sim.network, 2.0)
            .into_iter()
            .map(PyTable::of)
            .collect(),
        PyTable::of(truth),
        PyTable::of(truth_stations),
    ))
}
