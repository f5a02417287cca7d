//! The settings of a network adjustment, declared once ([`specs`]: key,
//! kind, default, range, meaning, in the document's units) and resolved into
//! the core's [`Settings`] against a network ([`Settings::from_values`]).

use super::types::{EarthModel, Network, Role};
use crate::choice;
use crate::options::{self, Choice, Kind, Range, Spec, Value};
use crate::snooping::{self, Snooping};
use crate::Result;

choice! {
    /// The datum setting.
    pub enum DatumKind: "datum" {
        /// Origin at the first point, +X towards the last in plan, +Z up.
        Track = "track",
        /// The control points, fixed or weighted.
        Control = "control",
        /// Inner constraints over the markers (minimum trace).
        Free = "free",
    }
}

choice! {
    /// How the observations are weighted.
    pub enum Weighting: "weighting" {
        /// The instruments' uncertainty models.
        Instrument = "instrument",
        /// The repeats' sample standard deviations of the mean, s / sqrt(n).
        TypeA = "type_a",
        /// Both, root-sum-square.
        Combined = "combined",
        /// [LiQuLi2020] eqs. (7)-(12): per-point station weights.
        Lagrange = "lagrange",
    }
}

choice! {
    /// Which coordinates the network adjusts (`dimension.rs`).
    pub enum Dimension: "dimension" {
        /// x, y and z.
        Three = "3d",
        /// A plan network: x and y from directions and horizontal
        /// distances; heights neither adjusted nor reported.
        Plan = "2d",
        /// A height network: heights from height differences (levelling);
        /// x and y neither adjusted nor reported.
        Height = "1d",
    }
}

impl Dimension {
    /// Whether the network adjusts coordinate `axis` (0 x, 1 y, 2 z).
    pub fn adjusts(&self, axis: usize) -> bool {
        match self {
            Dimension::Three => true,
            Dimension::Plan => axis < 2,
            Dimension::Height => axis == 2,
        }
    }
}

choice! {
    /// The earth model setting.
    pub enum EarthKind: "earth_model" {
        Sphere = "sphere",
        Flat = "flat",
    }
}

choice! {
    /// The weight functions of robust estimation.
    pub enum RobustKind: "robust" {
        /// Huber (1981): f(u) = 1 for |u| <= k, k / |u| beyond.
        Huber = "huber",
        /// The Danish method (Krarup, Juhl and Kubik 1980), in its continuous
        /// form: f(u) = 1 for |u| <= k, exp(1 - (u / k)^2) beyond.
        Danish = "danish",
    }
}

choice! {
    /// Which covariance the results carry.
    pub enum CovarianceKind: "covariance" {
        /// sigma0^2 Q.
        APosteriori = "a_posteriori",
        /// Q: the stated uncertainties taken as right (sigma0 = 1).
        APriori = "a_priori",
        /// None: the coordinates alone (no standard deviations, ellipsoids
        /// or reliability; the solve without the selected inversion).
        None = "none",
    }
}

choice! {
    /// Variance component estimation (`variance.rs`).
    pub enum VarianceComponents: "variance_components" {
        /// None: the stated sigmas as they are.
        None = "none",
        /// Estimate a factor per group and report it; the results keep the stated weights.
        Estimate = "estimate",
        /// Estimate, reweight every group by its factor, and give the reweighted results.
        Apply = "apply",
    }
}

/// The datum, resolved against the network.
#[derive(Clone, Debug, PartialEq)]
pub enum Datum {
    /// Origin at `first`, +X towards `last` in plan, +Z up (levelled
    /// stations); `None`: the first (last) marker.
    Track {
        first: Option<usize>,
        last: Option<usize>,
    },
    /// The control points (fixed or weighted).
    Control,
    /// Inner constraints over all markers (minimum trace).
    Free,
}

/// Robust estimation by iteratively reweighted least squares (`robust.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Robust {
    pub kind: RobustKind,
    pub k: f64,
    pub max_rounds: usize,
}

impl Robust {
    /// The default k (on the normalised residual): Huber's 2.0 leaves good
    /// observations nearly alone (4.6 % of them beyond it, slightly
    /// down-weighted); the Danish method's 2.5 removes blunders beyond about 4.
    pub fn default_k(kind: RobustKind) -> f64 {
        match kind {
            RobustKind::Huber => 2.0,
            RobustKind::Danish => 2.5,
        }
    }

    pub fn factor(&self, u: f64) -> f64 {
        let a = u.abs();
        if a <= self.k {
            return 1.0;
        }
        match self.kind {
            RobustKind::Huber => self.k / a,
            RobustKind::Danish => (1.0 - (a / self.k).powi(2)).exp(),
        }
    }
}

/// Monte Carlo uncertainty: the adjusted observations perturbed with noise
/// from their standard deviations, the network adjusted again from the
/// solution, `samples` times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonteCarlo {
    pub samples: usize,
    pub seed: u64,
}

/// Power of the w-test for the minimal detectable biases.
pub const POWER: f64 = 0.80;
/// Most adjustments robust estimation makes before it reports.
pub const ROBUST_MAX_ROUNDS: usize = 100;

#[derive(Clone, Debug)]
pub struct Settings {
    pub datum: Datum,
    pub weighting: Weighting,
    pub earth: EarthModel,
    pub max_iterations: usize,
    /// The solver stops when a step changes no unknown by more than this
    /// many of its standard deviations (`solver.rs`).
    pub tolerance: f64,
    pub confidence: f64,
    /// Significance of each w-test (alpha_0): the critical |w| results
    /// state, the minimal detectable biases' and data snooping's.
    pub significance: f64,
    /// Data snooping (Baarda's iterative w-test), if any. Its
    /// `significance` is not read by the network: `significance` above is
    /// (the struct is the transformation's too).
    pub snooping: Option<Snooping>,
    /// Power of the w-test for the minimal detectable biases.
    pub power: f64,
    /// Monte Carlo point covariances, if any.
    pub monte_carlo: Option<MonteCarlo>,
    /// Robust estimation instead of plain least squares, if any.
    pub robust: Option<Robust>,
    /// Which covariance the results carry: a posteriori (sigma0^2 Q), a
    /// priori (Q) or none.
    pub covariance: CovarianceKind,
    /// Redundancy numbers, w, MDBs and their effect per observation (they
    /// need the covariance).
    pub reliability: bool,
    pub variance_components: VarianceComponents,
    pub dimension: Dimension,
}

fn robust_names() -> Vec<&'static str> {
    std::iter::once("none").chain(RobustKind::names()).collect()
}

/// Every setting of a network document.
pub fn specs() -> Vec<Spec> {
    let mut out = declared();
    out.extend(crate::options::reading_specs());
    out
}

fn declared() -> Vec<Spec> {
    vec![
        Spec::choice(
            "datum",
            DatumKind::Track,
            "track (origin at first_point, +X towards last_point in plan, +Z up), control or free \
             (inner constraints over the markers)",
        ),
        Spec::new(
            "first_point",
            Kind::Text,
            None,
            "track datum origin: a points id; default the first marker",
        ),
        Spec::new(
            "last_point",
            Kind::Text,
            None,
            "track datum +X direction: a points id; default the last marker",
        ),
        Spec::choice(
            "weighting",
            Weighting::Instrument,
            "instrument, type_a, combined or lagrange",
        ),
        Spec::choice(
            "dimension",
            Dimension::Three,
            "3d; 2d: a plan network (x and y from directions and horizontal distances; heights \
             neither adjusted nor reported); 1d: a height network (heights from height differences; \
             x and y neither); either with the earth model flat",
        ),
        Spec::choice("earth_model", EarthKind::Sphere, "sphere or flat"),
        Spec::number(
            "earth_radius_m",
            6_371_000.0,
            Range::Between(1.0e3, 1.0e8),
            "radius of the sphere, m",
        ),
        Spec::number(
            "refraction_k",
            0.13,
            Range::Between(-5.0, 5.0),
            "coefficient of refraction for levelled stations",
        ),
        Spec::int(
            "max_iterations",
            50,
            Range::Between(1.0, 10_000.0),
            "solver iteration limit",
        ),
        Spec::number(
            "tolerance",
            1e-3,
            Range::Between(1e-12, 0.1),
            "the solver stops when a step changes no unknown by more than this many of its standard deviations",
        ),
        Spec::number(
            "confidence",
            0.95,
            Range::Probability,
            "for ellipsoids and the global test",
        ),
        Spec::bool(
            "snooping",
            false,
            "data snooping: reject blunders one at a time by Baarda's w-test",
        ),
        Spec::number(
            "significance",
            0.001,
            Range::Probability,
            "significance of each w-test (0.001: critical |w| 3.29)",
        ),
        Spec::int(
            "max_rejections",
            10,
            Range::Between(0.0, 1.0e6),
            "most observations data snooping may reject",
        ),
        Spec::int(
            "monte_carlo_samples",
            0,
            Range::Between(0.0, 1.0e7),
            "Monte Carlo point uncertainties: samples (0: none)",
        ),
        Spec::int(
            "monte_carlo_seed",
            1,
            Range::Between(0.0, 9.0e18),
            "seed of the Monte Carlo noise",
        ),
        Spec::new(
            "robust",
            Kind::Choice(robust_names),
            Some(Value::Text("none".into())),
            "robust estimation: none, huber or danish (reweighting; not with snooping)",
        ),
        Spec {
            range: Range::Between(0.5, 10.0),
            ..Spec::new(
                "robust_k",
                Kind::Number,
                None,
                "robust threshold on the normalised residual (default: huber 2.0, danish 2.5)",
            )
        },
        Spec::choice(
            "covariance",
            CovarianceKind::APosteriori,
            "a_posteriori (sigma0^2 Q), a_priori (Q: the stated uncertainties taken as right) or none \
             (coordinates only: no standard deviations, ellipsoids or reliability)",
        ),
        Spec::bool(
            "reliability",
            true,
            "redundancy numbers, w-tests, minimal detectable biases and their effect per observation \
             (false: residuals only); none with covariance = none",
        ),
        Spec::choice(
            "variance_components",
            VarianceComponents::None,
            "none, estimate (a factor per instrument and component kind, reported) or apply \
             (the groups reweighted by their factors)",
        ),
    ]
}

impl Default for Settings {
    /// Every setting at its declared default.
    fn default() -> Self {
        Settings::from_values(None, &[]).expect("the declared defaults are valid")
    }
}

impl Settings {
    /// The settings `given` (key, value; a later value of a key replaces an
    /// earlier one) over the declared defaults, checked; `net` resolves the
    /// track datum's points (its ids) when given. Problems are located in
    /// table `settings` at the entry's index in `given`.
    pub fn from_values(net: Option<&Network>, given: &[(String, Value)]) -> Result<Settings> {
        let specs = specs();
        let mut s = options::parse(&specs, given);
        let point = |key: &str, s: &mut options::Settings<'_>| -> Option<usize> {
            let (net, id) = (net?, s.text(key)?.to_string());
            let found = net.point_names.iter().position(|p| *p == id);
            if found.is_none() {
                let problem = s.problem(
                    key,
                    format!("setting '{key}': '{id}' is not an id of table 'points'"),
                );
                s.problems.push(problem);
            }
            found
        };
        let datum = match s.choice::<DatumKind>("datum") {
            DatumKind::Track => {
                let (first, last) = (point("first_point", &mut s), point("last_point", &mut s));
                if let Some(net) = net {
                    let markers = net.points.iter().any(|p| p.role == Role::Marker);
                    for (key, given) in [("first_point", first), ("last_point", last)] {
                        if given.is_none() && !s.given(key) && !markers {
                            let problem = s.problem(
                                key,
                                format!(
                                    "setting '{key}': the track datum needs {key} or markers in the \
                                     points table"
                                ),
                            );
                            s.problems.push(problem);
                        }
                    }
                }
                Datum::Track { first, last }
            }
            DatumKind::Control => Datum::Control,
            DatumKind::Free => Datum::Free,
        };
        let dimension = s.choice::<Dimension>("dimension");
        let earth = match s.choice::<EarthKind>("earth_model") {
            EarthKind::Sphere if dimension != Dimension::Three => {
                if s.given("earth_model") {
                    let problem = s.problem(
                        "earth_model",
                        "setting 'earth_model': a plan or height network (dimension = 2d or 1d) takes \
                         the earth model flat",
                    );
                    s.problems.push(problem);
                }
                EarthModel::Flat
            }
            EarthKind::Sphere => EarthModel::Sphere {
                radius_mm: s.number("earth_radius_m").unwrap_or(f64::NAN) * 1000.0,
                refraction_k: s.number("refraction_k").unwrap_or(0.0),
            },
            EarthKind::Flat => EarthModel::Flat,
        };
        let significance = s.number("significance").unwrap_or(0.001);
        let snooping = s.bool("snooping").then(|| Snooping {
            significance,
            max_rejections: s.int("max_rejections") as usize,
        });
        let robust = match s.text("robust") {
            Some("none") | None => None,
            Some(kind) => {
                let kind = RobustKind::parse(kind)?;
                Some(Robust {
                    kind,
                    k: s.number("robust_k").unwrap_or(Robust::default_k(kind)),
                    max_rounds: ROBUST_MAX_ROUNDS,
                })
            }
        };
        if robust.is_none() && s.given("robust_k") {
            let problem = s.problem(
                "robust_k",
                "setting 'robust_k': robust_k needs robust = huber or danish",
            );
            s.problems.push(problem);
        }
        let azimuths = net.is_some_and(|net| {
            (net.observations.iter())
                .any(|o| o.reading.value(super::model::Component::Az).is_some())
        });
        if azimuths && datum != Datum::Control {
            let problem = s.problem(
                "datum",
                "setting 'datum': azimuths (az) are of grid north, which only the control datum's \
                 points give; the track and free datums choose their own",
            );
            s.problems.push(problem);
        }
        if dimension == Dimension::Height && matches!(datum, Datum::Track { .. }) {
            let problem = s.problem(
                "datum",
                "setting 'datum': a height network (dimension = 1d) takes the control or free datum",
            );
            s.problems.push(problem);
        }
        if let Some(net) = net {
            s.problems
                .extend(super::dimension::problems(net, dimension));
        }
        let samples = s.int("monte_carlo_samples") as usize;
        let covariance = s.choice::<CovarianceKind>("covariance");
        let reliability = s.bool("reliability") && covariance != CovarianceKind::None;
        if covariance == CovarianceKind::None && s.given("reliability") && s.bool("reliability") {
            let problem = s.problem(
                "reliability",
                "setting 'reliability': redundancy numbers, w-tests and MDBs come from the covariance, \
                 and covariance = none computes none",
            );
            s.problems.push(problem);
        }
        if samples > 0 && covariance == CovarianceKind::None {
            let problem = s.problem(
                "monte_carlo_samples",
                "setting 'monte_carlo_samples': Monte Carlo point covariances with covariance = none \
                 (coordinates only); set covariance to a_posteriori or a_priori",
            );
            s.problems.push(problem);
        }
        let settings = Settings {
            datum,
            weighting: s.choice("weighting"),
            earth,
            max_iterations: s.int("max_iterations") as usize,
            tolerance: s.number("tolerance").unwrap_or(1e-3),
            confidence: s.number("confidence").unwrap_or(0.95),
            significance,
            snooping,
            power: POWER,
            monte_carlo: (samples > 0).then(|| MonteCarlo {
                samples,
                seed: s.int("monte_carlo_seed") as u64,
            }),
            robust,
            covariance,
            reliability,
            variance_components: s.choice("variance_components"),
            dimension,
        };
        if !settings.reliability {
            for (key, why) in settings.needing_reliability() {
                let problem = s.problem(
                    key,
                    format!("setting '{key}': {why}; it needs reliability (reliability = true, covariance not none)"),
                );
                s.problems.push(problem);
            }
        }
        s.check()?;
        Ok(settings)
    }

    /// The settings asked for that test or weight by each observation's w
    /// and redundancy (key, why), which reliability = false (or covariance
    /// = none) does not compute.
    pub fn needing_reliability(&self) -> Vec<(&'static str, &'static str)> {
        [
            (
                self.snooping.is_some(),
                "snooping",
                "data snooping tests each observation's w",
            ),
            (
                self.robust.is_some(),
                "robust",
                "robust estimation weights by each observation's w",
            ),
            (
                self.variance_components != VarianceComponents::None,
                "variance_components",
                "variance component estimation needs the redundancy numbers",
            ),
        ]
        .into_iter()
        .filter_map(|(wanted, key, why)| wanted.then_some((key, why)))
        .collect()
    }

    /// Baarda's non-centrality delta0 for the minimal detectable biases, at
    /// the significance and `power`.
    pub fn reliability_delta0(&self) -> f64 {
        snooping::non_centrality(self.significance, self.power)
    }

    /// The critical |w| of the w-test at the significance (3.29 for 0.001).
    pub fn critical_w(&self) -> f64 {
        snooping::normal_critical(self.significance)
    }

    /// The setting values as the results name them (the summary's).
    pub fn datum_kind(&self) -> DatumKind {
        match self.datum {
            Datum::Track { .. } => DatumKind::Track,
            Datum::Control => DatumKind::Control,
            Datum::Free => DatumKind::Free,
        }
    }

    pub fn earth_kind(&self) -> EarthKind {
        match self.earth {
            EarthModel::Sphere { .. } => EarthKind::Sphere,
            EarthModel::Flat => EarthKind::Flat,
        }
    }
}
