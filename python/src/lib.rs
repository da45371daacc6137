//! `gaitd._gaitd`: the native part of the `gaitd` Python package, a thin
//! layer over `gaitd-core`. Every number comes from the core; this file
//! only converts arguments and answers, maps the core's errors onto
//! Python exceptions, and runs long computations without the GIL while
//! the calling thread watches for Ctrl-C and delivers progress.
//!
//! The calls follow the command line's (src/cli): `solve` as `gaitd
//! solve` (every orbit of the gait at the speed, most stable first, on the
//! targeted atlas of the gait), `atlas` as `gaitd atlas`, `residual` and
//! `correct` as theirs, `Orbit.trajectory` as `gaitd trajectory --format
//! json`.

use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::Duration;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use gaitd_core::atlas::{self, AtlasOptions, BranchOrbit, SolveError, SOLVE_SPEED_RANGE};
use gaitd_core::gait::Gait;
use gaitd_core::joints::{GeometryField, KneeDirection, LegGeometry};
use gaitd_core::model::{ModelParams, PARAMETER_NAMES};
use gaitd_core::observe::{Observer, Progress};
use gaitd_core::orbit::layout::NAMES;
use gaitd_core::orbit::stride::{max_abs, residual_with};
use gaitd_core::orbit::{Constraint, Corrector, OrbitVector};
use gaitd_core::trajectory::{Grid, Sampler, Sampling, TrajectoryError};

create_exception!(
    gaitd,
    GaitAbsent,
    PyException,
    "The gait does not exist at the speed asked for on this model.\n\n\
     Attributes: ``gait`` (str), ``speed`` (as given: m/s for a robot), \
     ``intervals`` (list of (lo, hi): the speeds where the gait exists, in \
     the unit of ``speed``) and ``apex_intervals`` (the same in the model's \
     apex speed, sqrt(g l0))."
);

/// How often the calling thread looks at the signals and delivers progress.
const WATCH_INTERVAL: Duration = Duration::from_millis(50);

// ---------------------------------------------------------------------------
// JSON values (the core's serde forms) as Python objects.

fn json_to_py(py: Python<'_>, value: &serde_json::Value) -> PyResult<PyObject> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any().unbind()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any().unbind()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any().unbind()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Array(items) => {
            let items = items.iter().map(|v| json_to_py(py, v)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, json_to_py(py, v)?)?;
            }
            dict.into_any().unbind()
        }
    })
}

fn serde_to_py<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<PyObject> {
    let value = serde_json::to_value(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    json_to_py(py, &value)
}

fn array1<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    let array = PyArray1::from_slice(py, values);
    // Read-only: an orbit's numbers are its identity.
    array.readwrite().make_nonwriteable();
    array
}

// ---------------------------------------------------------------------------
// Progress and cancellation.

/// The observer the core sees: it keeps the latest progress for the
/// calling thread to deliver, and answers `cancelled` from a flag the
/// calling thread sets on Ctrl-C (or when the progress callback raised).
#[derive(Default)]
struct Watch {
    cancel: AtomicBool,
    latest: Mutex<Option<Progress>>,
}

impl Observer for Watch {
    fn progress(&self, progress: &Progress) {
        if let Ok(mut latest) = self.latest.lock() {
            *latest = Some(progress.clone());
        }
    }
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

impl Watch {
    fn take(&self) -> Option<Progress> {
        self.latest.lock().ok().and_then(|mut l| l.take())
    }
}

/// Runs `work` on a thread of its own with the GIL released. The calling
/// thread (Python's, which alone sees signals) wakes every
/// [`WATCH_INTERVAL`], takes the GIL, runs `Python::check_signals` and
/// hands the latest progress to `progress(fraction, message)`. A
/// KeyboardInterrupt (or an exception from the callback) cancels the work
/// through the observer; once it has stopped, that exception is raised.
fn observed<T, F>(py: Python<'_>, progress: Option<&Bound<'_, PyAny>>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&dyn Observer) -> T + Send,
{
    let callback: Option<PyObject> = match progress {
        Some(p) if !p.is_none() => {
            if !p.is_callable() {
                return Err(PyTypeError::new_err(
                    "progress must be a callable(fraction: float, message: str) or None",
                ));
            }
            Some(p.clone().unbind())
        }
        _ => None,
    };
    let watch = Watch::default();
    let deliver = |py: Python<'_>, error: &mut Option<PyErr>| {
        if let (Some(callback), Some(p)) = (&callback, watch.take()) {
            if let Err(e) = callback.call1(py, (p.fraction, p.current)) {
                *error = Some(e);
                watch.cancel.store(true, Ordering::Relaxed);
            }
        }
    };
    let (outcome, mut error) = py.allow_threads(|| {
        std::thread::scope(|scope| {
            let (done, finished) = mpsc::channel();
            let watch = &watch;
            scope.spawn(move || {
                let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| work(watch)));
                let _ = done.send(outcome);
            });
            let mut error: Option<PyErr> = None;
            loop {
                match finished.recv_timeout(WATCH_INTERVAL) {
                    Ok(outcome) => return (Some(outcome), error),
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        if error.is_some() {
                            continue; // cancelled: wait for the work to stop
                        }
                        Python::with_gil(|py| {
                            if let Err(e) = py.check_signals() {
                                error = Some(e);
                                watch.cancel.store(true, Ordering::Relaxed);
                                return;
                            }
                            deliver(py, &mut error);
                        });
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => return (None, error),
                }
            }
        })
    });
    if error.is_none() {
        deliver(py, &mut error);
    }
    if let Some(e) = error {
        return Err(e);
    }
    match outcome {
        Some(Ok(value)) => Ok(value),
        Some(Err(panic)) => {
            let detail = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            Err(PyRuntimeError::new_err(format!("internal error: {detail}")))
        }
        None => Err(PyRuntimeError::new_err(
            "internal error: the computation thread ended without an answer",
        )),
    }
}

// ---------------------------------------------------------------------------
// Model and Robot.

/// The model's parameters, dimensionless (torso mass, gravity and torso
/// length 1). Every keyword is optional and overrides the reference
/// model's value; the paper's symbols are accepted as aliases:
///
/// ``leg_stiffness`` (``k``, 10), ``swing_stiffness`` (``ks``, 20),
/// ``pitch_inertia`` (``J``, 2), ``leg_length`` (``l``, 1),
/// ``com_from_hind_hip`` (``lb``, 0.5), ``stiffness_ratio`` (``kr``, 1).
///
/// A value out of range raises ValueError naming the parameter and the
/// range it accepts; an unknown keyword raises TypeError.
#[pyclass(frozen, eq, module = "gaitd._gaitd", name = "Model")]
#[derive(Clone, PartialEq)]
pub struct Model {
    params: ModelParams,
}

fn set_param(params: &mut ModelParams, index: usize, value: f64) {
    match index {
        0 => params.leg_stiffness = value,
        1 => params.swing_stiffness = value,
        2 => params.pitch_inertia = value,
        3 => params.leg_length = value,
        4 => params.com_from_hind_hip = value,
        _ => params.stiffness_ratio = value,
    }
}

impl Model {
    fn from_kwargs(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut params = ModelParams::default();
        let mut written: [Option<String>; 6] = Default::default();
        if let Some(kwargs) = kwargs {
            for (key, value) in kwargs.iter() {
                let key: String = key.extract()?;
                let Some(i) = PARAMETER_NAMES.iter().position(|(n, s)| *n == key || *s == key) else {
                    let names: Vec<String> = PARAMETER_NAMES.iter().map(|(n, s)| format!("{n} ({s})")).collect();
                    return Err(PyTypeError::new_err(format!(
                        "`{key}` is not a model parameter: must be one of {} (by name or symbol)",
                        names.join(", ")
                    )));
                };
                if let Some(before) = &written[i] {
                    return Err(PyTypeError::new_err(format!(
                        "`{key}` gives `{}` again (also given as `{before}`): each parameter once, by its name or its symbol",
                        PARAMETER_NAMES[i].0
                    )));
                }
                let number: f64 = value.extract().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "model parameter `{}` (given as `{key}`) is {}, not a number",
                        PARAMETER_NAMES[i].0,
                        value.get_type().name().map(|n| n.to_string()).unwrap_or_default()
                    ))
                })?;
                set_param(&mut params, i, number);
                written[i] = Some(key);
            }
        }
        params.validate().map_err(|e| {
            let given = PARAMETER_NAMES
                .iter()
                .position(|(n, _)| *n == e.field)
                .and_then(|i| written[i].clone())
                .filter(|g| g != e.field)
                .map(|g| format!(" (given as `{g}`)"))
                .unwrap_or_default();
            PyValueError::new_err(format!("{e}{given}"))
        })?;
        Ok(Model { params })
    }
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (**params))]
    fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Model::from_kwargs(params)
    }

    /// Linear stiffness of one leg ``k`` [M g / l0].
    #[getter]
    fn leg_stiffness(&self) -> f64 {
        self.params.leg_stiffness
    }
    /// Torsional swing stiffness ``ks``.
    #[getter]
    fn swing_stiffness(&self) -> f64 {
        self.params.swing_stiffness
    }
    /// Torso pitch inertia ``J`` [M l0^2].
    #[getter]
    fn pitch_inertia(&self) -> f64 {
        self.params.pitch_inertia
    }
    /// Resting leg length ``l`` [torso lengths].
    #[getter]
    fn leg_length(&self) -> f64 {
        self.params.leg_length
    }
    /// Hind hip to COM distance ``lb`` [torso lengths].
    #[getter]
    fn com_from_hind_hip(&self) -> f64 {
        self.params.com_from_hind_hip
    }
    /// Hind/front leg stiffness ratio ``kr``.
    #[getter]
    fn stiffness_ratio(&self) -> f64 {
        self.params.stiffness_ratio
    }

    /// Whether the model is fore-aft symmetric (``lb = 0.5`` and ``kr = 1``).
    #[getter]
    fn is_fore_aft_symmetric(&self) -> bool {
        self.params.is_fore_aft_symmetric()
    }

    /// The parameters as a dict by their readable names (the
    /// ``parameters_used`` of the command line and the service).
    fn to_dict(&self, py: Python<'_>) -> PyResult<PyObject> {
        serde_to_py(py, &self.params)
    }

    fn __repr__(&self) -> String {
        let p = &self.params;
        format!(
            "Model(leg_stiffness={:?}, swing_stiffness={:?}, pitch_inertia={:?}, leg_length={:?}, com_from_hind_hip={:?}, stiffness_ratio={:?})",
            p.leg_stiffness, p.swing_stiffness, p.pitch_inertia, p.leg_length, p.com_from_hind_hip, p.stiffness_ratio
        )
    }
}

/// A robot in SI units. Required: ``mass_kg``, ``leg_length_m``,
/// ``leg_stiffness_n_per_m``, ``pitch_inertia_kg_m2``,
/// ``com_from_hind_hip_m``, ``swing_frequency_hz``; optional:
/// ``torso_length_m`` (default: the leg length), ``gravity`` (9.81),
/// ``stiffness_ratio`` (1). A bad, missing or unknown field raises
/// ValueError naming the field and the range it accepts.
///
/// With a robot, ``solve`` takes the speed in m/s, and orbits carry SI
/// figures (``Orbit.si``) and give trajectories in SI units.
#[pyclass(frozen, eq, module = "gaitd._gaitd", name = "Robot")]
#[derive(Clone, PartialEq)]
pub struct Robot {
    robot: gaitd_core::Robot,
    params: ModelParams,
}

impl Robot {
    fn from_kwargs(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut object = serde_json::Map::new();
        if let Some(kwargs) = kwargs {
            for (key, value) in kwargs.iter() {
                let key: String = key.extract()?;
                let json = if value.is_none() {
                    serde_json::Value::Null
                } else if let Ok(b) = value.downcast::<pyo3::types::PyBool>() {
                    serde_json::Value::Bool(b.is_true())
                } else if let Ok(v) = value.extract::<f64>() {
                    match serde_json::Number::from_f64(v) {
                        Some(n) => serde_json::Value::Number(n),
                        None => {
                            let allowed = gaitd_core::robot::field(&key)
                                .map(|f| f.allowed)
                                .unwrap_or("a finite number");
                            return Err(PyValueError::new_err(format!(
                                "robot field `{key}` = {v:?} is out of range: must be {allowed}"
                            )));
                        }
                    }
                } else {
                    serde_json::Value::String(value.str()?.to_string())
                };
                object.insert(key, json);
            }
        }
        let robot = gaitd_core::Robot::from_json(&object).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let params = robot.to_params().map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Robot { robot, params })
    }

    fn units(&self) -> gaitd_core::robot::Units {
        self.robot.units(&self.params)
    }
}

#[pymethods]
impl Robot {
    #[new]
    #[pyo3(signature = (**fields))]
    fn new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Robot::from_kwargs(fields)
    }

    /// Total mass [kg].
    #[getter]
    fn mass_kg(&self) -> f64 {
        self.robot.mass_kg
    }
    /// Resting leg length [m].
    #[getter]
    fn leg_length_m(&self) -> f64 {
        self.robot.leg_length_m
    }
    /// Hip-to-shoulder distance [m], or None (the leg length).
    #[getter]
    fn torso_length_m(&self) -> Option<f64> {
        self.robot.torso_length_m
    }
    /// Gravity [m/s^2].
    #[getter]
    fn gravity(&self) -> f64 {
        self.robot.gravity
    }
    /// Linear stiffness of one leg [N/m].
    #[getter]
    fn leg_stiffness_n_per_m(&self) -> f64 {
        self.robot.leg_stiffness_n_per_m
    }
    /// Torso pitch inertia about the COM [kg m^2].
    #[getter]
    fn pitch_inertia_kg_m2(&self) -> f64 {
        self.robot.pitch_inertia_kg_m2
    }
    /// Hind hip to COM distance [m].
    #[getter]
    fn com_from_hind_hip_m(&self) -> f64 {
        self.robot.com_from_hind_hip_m
    }
    /// Natural frequency of a swinging leg [Hz].
    #[getter]
    fn swing_frequency_hz(&self) -> f64 {
        self.robot.swing_frequency_hz
    }
    /// Hind/front stiffness ratio.
    #[getter]
    fn stiffness_ratio(&self) -> f64 {
        self.robot.stiffness_ratio
    }

    /// The dimensionless model of this robot (``gaitd_core::Robot::to_params``).
    fn model(&self) -> Model {
        Model { params: self.params }
    }

    /// The SI value of each model unit: time [s], length [m], speed [m/s],
    /// angular_rate [rad/s], force [N].
    #[getter(units)]
    fn units_py(&self, py: Python<'_>) -> PyResult<PyObject> {
        serde_to_py(py, &self.units())
    }

    /// The robot's fields as a dict (what ``--robot`` takes as JSON).
    fn to_dict(&self, py: Python<'_>) -> PyResult<PyObject> {
        serde_to_py(py, &self.robot)
    }

    fn __repr__(&self) -> String {
        let r = &self.robot;
        let torso = r
            .torso_length_m
            .map(|t| format!(", torso_length_m={t:?}"))
            .unwrap_or_default();
        format!(
            "Robot(mass_kg={:?}, leg_length_m={:?}{torso}, gravity={:?}, leg_stiffness_n_per_m={:?}, pitch_inertia_kg_m2={:?}, com_from_hind_hip_m={:?}, swing_frequency_hz={:?}, stiffness_ratio={:?})",
            r.mass_kg, r.leg_length_m, r.gravity, r.leg_stiffness_n_per_m, r.pitch_inertia_kg_m2, r.com_from_hind_hip_m, r.swing_frequency_hz, r.stiffness_ratio
        )
    }
}

/// A model argument: a Model, a Robot (its model, and SI units), a dict of
/// model parameters, or None (the reference model).
fn model_arg(value: Option<&Bound<'_, PyAny>>) -> PyResult<(ModelParams, Option<Robot>)> {
    let Some(value) = value.filter(|v| !v.is_none()) else {
        return Ok((ModelParams::default(), None));
    };
    if let Ok(model) = value.downcast::<Model>() {
        return Ok((model.get().params, None));
    }
    if let Ok(robot) = value.downcast::<Robot>() {
        let robot = robot.get().clone();
        return Ok((robot.params, Some(robot)));
    }
    if let Ok(dict) = value.downcast::<PyDict>() {
        return Ok((Model::from_kwargs(Some(dict))?.params, None));
    }
    Err(PyTypeError::new_err(format!(
        "expected a gaitd.Model, a gaitd.Robot, a dict of model parameters or None, not {}",
        value.get_type().name()?
    )))
}

fn build(params: &ModelParams) -> PyResult<gaitd_core::Model> {
    params.build().map_err(|e| PyValueError::new_err(e.to_string()))
}

fn orbit_arg(vector: Vec<f64>) -> PyResult<OrbitVector> {
    OrbitVector::from_slice(&vector).map_err(|e| PyValueError::new_err(e.to_string()))
}

fn gait_arg(gait: &str) -> PyResult<Gait> {
    gait.parse::<Gait>()
        .map_err(|e| PyValueError::new_err(format!("gait: {e}")))
}

// ---------------------------------------------------------------------------
// Orbit.

/// A periodic orbit of the model: a gait at an apex speed. Read-only.
///
/// ``vector`` holds its 22 numbers in the reference layout (``layout``
/// names them: ``dx, y, dy, phi, dphi``, each leg's ``alpha, dalpha``
/// (BL, FL, BR, FR), each leg's touchdown and liftoff time, the period
/// ``T``), in the model's units. Solved for a robot, ``si`` has the SI
/// figures and ``trajectory()`` is in SI units.
#[pyclass(frozen, module = "gaitd._gaitd", name = "Orbit")]
#[derive(Clone)]
pub struct Orbit {
    orbit: BranchOrbit,
    params: ModelParams,
    robot: Option<Robot>,
    branch: Option<usize>,
    iterations: Option<usize>,
}

impl Orbit {
    /// The orbit's fields as the command line's `solve` prints one orbit
    /// ([`gaitd_core::robot::orbit_report`]), with its branch.
    fn json(&self) -> serde_json::Value {
        let model = self.params.build().ok();
        let units = self.robot.as_ref().map(|r| r.units());
        let mut json = gaitd_core::robot::orbit_report(&self.orbit, model.as_ref(), units);
        json["branch"] = serde_json::json!(self.branch);
        json
    }
}

#[pymethods]
impl Orbit {
    /// The gait's two-letter code (PF, BG, BE, HG, HE, FG, FE, GG, GE).
    #[getter]
    fn gait(&self) -> &'static str {
        self.orbit.gait.name()
    }
    /// Apex forward speed, sqrt(g l0).
    #[getter]
    fn speed(&self) -> f64 {
        self.orbit.speed
    }
    /// Mean forward speed x(T) / T, sqrt(g l0).
    #[getter]
    fn mean_speed(&self) -> f64 {
        self.orbit.mean_speed
    }
    /// Stride period T, sqrt(l0/g).
    #[getter]
    fn period(&self) -> f64 {
        self.orbit.period
    }
    /// Apex pitch rate.
    #[getter]
    fn dphi(&self) -> f64 {
        self.orbit.dphi
    }
    /// Whether every non-trivial Floquet multiplier is on or inside the unit circle.
    #[getter]
    fn stable(&self) -> bool {
        self.orbit.stable
    }
    /// Largest modulus of the non-trivial Floquet multipliers, or None if unknown.
    #[getter]
    fn spectral_radius(&self) -> Option<f64> {
        self.orbit.spectral_radius
    }
    /// Floquet multipliers of the apex return map, as complex numbers.
    #[getter]
    fn multipliers(&self) -> Vec<num_complex_like::C> {
        self.orbit
            .multipliers
            .iter()
            .map(|[re, im]| num_complex_like::C(*re, *im))
            .collect()
    }
    /// Largest |residual| of the 22 under the integrator's default tolerance.
    #[getter]
    fn max_abs_residual(&self) -> f64 {
        self.orbit.max_abs_residual
    }
    /// The legs in touchdown order from the apex (BL, FL, BR, FR names).
    #[getter]
    fn footfalls(&self) -> Vec<&'static str> {
        self.orbit.footfalls.iter().map(|l| l.name()).collect()
    }
    /// The suspension read off the apex geometry (its name).
    #[getter]
    fn suspension(&self, py: Python<'_>) -> PyResult<PyObject> {
        serde_to_py(py, &self.orbit.suspension)
    }
    /// The 22 numbers (numpy float64, read-only), in the order of ``layout``.
    #[getter]
    fn vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.orbit.orbit.as_array())
    }
    /// The names of the 22 numbers of ``vector``.
    #[getter]
    fn layout(&self) -> Vec<&'static str> {
        NAMES.to_vec()
    }
    /// The symmetries the orbit has (leg permutations, time reversal).
    #[getter]
    fn symmetries(&self, py: Python<'_>) -> PyResult<PyObject> {
        let model = build(&self.params)?;
        serde_to_py(py, &gaitd_core::gait::symmetries(&model, &self.orbit.orbit))
    }
    /// The atlas branch it was solved on, or None.
    #[getter]
    fn branch(&self) -> Option<usize> {
        self.branch
    }
    /// Newton steps taken (an orbit from ``correct``), else None.
    #[getter]
    fn iterations(&self) -> Option<usize> {
        self.iterations
    }
    /// The model of the orbit.
    #[getter]
    fn model(&self) -> Model {
        Model { params: self.params }
    }
    /// The robot it was solved for, or None.
    #[getter]
    fn robot(&self) -> Option<Robot> {
        self.robot.clone()
    }
    /// With a robot: period_s, speed_m_per_s, mean_speed_m_per_s and units; else None.
    #[getter]
    fn si(&self, py: Python<'_>) -> PyResult<PyObject> {
        json_to_py(py, &self.json()["si"])
    }

    /// The orbit as the command line's ``solve`` prints it (a dict:
    /// ``orbit`` is the list of the 22 numbers).
    fn to_dict(&self, py: Python<'_>) -> PyResult<PyObject> {
        json_to_py(py, &self.json())
    }

    /// The sampled reference trajectory of this orbit: the columns, units
    /// and numbers of ``gaitd trajectory --format json``.
    ///
    /// ``rate_hz``: samples per second with a robot (else per sqrt(l0/g));
    /// ``strides``: consecutive strides; ``robot``: SI units for this
    /// robot (default: the robot the orbit was solved for, if any; pass
    /// ``False`` for the model's units); ``grid``: ``"uniform"`` or
    /// ``"exact"``; ``loop``: one stride without its endpoint; ``thigh``
    /// and ``shank`` (m with a robot, else leg lengths): the two-link
    /// joint columns, with ``knee`` (``"backward"``/``"forward"``) and the
    /// swing feet's ``clearance``.
    #[pyo3(
        signature = (rate_hz=500.0, strides=2, robot=None, grid="uniform", r#loop=false, thigh=None, shank=None, knee=None, clearance=None),
        text_signature = "($self, rate_hz=500.0, strides=2, robot=None, grid='uniform', loop=False, thigh=None, shank=None, knee=None, clearance=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn trajectory(
        &self,
        py: Python<'_>,
        rate_hz: f64,
        strides: u64,
        robot: Option<&Bound<'_, PyAny>>,
        grid: &str,
        r#loop: bool,
        thigh: Option<f64>,
        shank: Option<f64>,
        knee: Option<&str>,
        clearance: Option<f64>,
    ) -> PyResult<PyObject> {
        let grid = Grid::from_name(grid)
            .ok_or_else(|| PyValueError::new_err(format!("grid: `{grid}` is not a grid: must be uniform or exact")))?;
        let knee = match knee {
            None => KneeDirection::default(),
            Some(name) => KneeDirection::from_name(name).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "knee: `{name}` is not a knee direction: must be forward or backward"
                ))
            })?,
        };
        let robot: Option<Robot> = match robot {
            None => self.robot.clone(),
            Some(r) if r.is_none() => self.robot.clone(),
            Some(r) => match r.downcast::<Robot>() {
                Ok(r) => Some(r.get().clone()),
                Err(_) if r.extract::<bool>().ok() == Some(false) => None,
                Err(_) => return Err(PyTypeError::new_err("robot must be a gaitd.Robot, None or False")),
            },
        };
        let strides = gaitd_core::trajectory::check_strides(strides).map_err(trajectory_error)?;
        let sampling = Sampling {
            rate_hz,
            strides,
            grid,
            looped: r#loop,
        };
        sampling.check().map_err(trajectory_error)?;
        let model = build(&self.params)?;
        let scaling = robot.as_ref().map(|r| r.robot.scaling());
        let metres = scaling.map(|s| s.units(&model).length).unwrap_or(1.0);
        let rest = model.params.leg_length;
        let geometry = match (thigh, shank) {
            (None, None) => None,
            (Some(thigh), Some(shank)) => {
                let geometry = LegGeometry::from_lengths(thigh, shank, knee, clearance, metres, rest).map_err(|e| {
                    let unit = if scaling.is_some() { " m" } else { " leg lengths" };
                    let name = e.field.input();
                    match e.field {
                        GeometryField::Reach => PyValueError::new_err(format!(
                            "shank: thigh + shank = {} is too short: must reach {} (a straight knee is singular)",
                            e.value * metres,
                            e.allowed(metres)
                        )),
                        _ => PyValueError::new_err(format!(
                            "{name} = {} is out of range: must be {}{unit}",
                            e.value * metres,
                            e.allowed(metres)
                        )),
                    }
                })?;
                Some(geometry)
            }
            _ => {
                return Err(PyValueError::new_err(
                    "thigh and shank go together: give both or neither",
                ))
            }
        };
        let orbit = self.orbit.orbit;
        let (meta, values) = py
            .allow_threads(|| -> Result<_, TrajectoryError> {
                let sampler = Sampler::new(&model, &orbit, &sampling, scaling.as_ref())?;
                let sampler = match geometry {
                    Some(g) => sampler.with_joints(g)?,
                    None => sampler,
                };
                let meta = sampler.metadata();
                let samples = sampler.samples(0..sampler.len());
                let mut values = Vec::with_capacity(samples.len() * meta.columns.len());
                for s in &samples {
                    values.extend(s.all_values());
                }
                Ok((meta, values))
            })
            .map_err(trajectory_error)?;
        let width = meta.columns.len();
        let rows = values.len() / width.max(1);
        let table = PyArray1::from_vec(py, values).reshape([rows, width])?;
        let names: Vec<&str> = meta.columns.iter().map(|c| c.name.as_str()).collect();
        let units: Vec<&str> = meta.columns.iter().map(|c| c.unit.as_str()).collect();
        let head = serde_json::json!({
            "rate_hz": meta.rate_hz,
            "sample_interval": meta.sample_interval,
            "strides": meta.strides,
            "grid": meta.grid,
            "loop": meta.looped,
            "wrap_interval": meta.wrap_interval,
            "period": meta.period,
            "stride_displacement": meta.stride_displacement,
            "scaled": meta.scaled,
            "time_unit": meta.time_unit(),
            "events": meta.events,
        });
        let class = py.import("gaitd._trajectory")?.getattr("Trajectory")?;
        let made = class.call_method1("_from_table", (names, units, table, json_to_py(py, &head)?))?;
        Ok(made.unbind())
    }

    fn __repr__(&self) -> String {
        let o = &self.orbit;
        format!(
            "Orbit(gait={}, speed={:?}, period={:?}, stable={}, max_abs_residual={:.3e})",
            o.gait.name(),
            o.speed,
            o.period,
            if o.stable { "True" } else { "False" },
            o.max_abs_residual
        )
    }
}

/// Complex multipliers without a complex-number crate: (re, im) as a
/// Python complex.
mod num_complex_like {
    use pyo3::prelude::*;
    use pyo3::types::PyComplex;

    pub struct C(pub f64, pub f64);

    impl<'py> IntoPyObject<'py> for C {
        type Target = PyComplex;
        type Output = Bound<'py, PyComplex>;
        type Error = std::convert::Infallible;
        fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
            Ok(PyComplex::from_doubles(py, self.0, self.1))
        }
    }
}

fn trajectory_error(e: TrajectoryError) -> PyErr {
    match e {
        TrajectoryError::OutOfRange { .. }
        | TrajectoryError::LoopOfOneStride { .. }
        | TrajectoryError::TooManySamples { .. }
        | TrajectoryError::TooFewSamples { .. }
        | TrajectoryError::Scaling(_)
        | TrajectoryError::Geometry(_)
        | TrajectoryError::Joint(_) => PyValueError::new_err(e.to_string()),
        e => PyRuntimeError::new_err(e.to_string()),
    }
}

// ---------------------------------------------------------------------------
// Atlas.

/// One branch of an atlas: a one-parameter family of orbits in one
/// symmetry subspace.
#[pyclass(frozen, module = "gaitd._gaitd", name = "Branch")]
pub struct Branch {
    branch: gaitd_core::atlas::Branch,
    params: ModelParams,
    robot: Option<Robot>,
}

#[pymethods]
#[allow(clippy::wrong_self_convention)]
impl Branch {
    /// Its index in ``Atlas.branches``.
    #[getter]
    fn index(&self) -> usize {
        self.branch.id
    }
    /// The gait of its first orbits.
    #[getter]
    fn gait(&self) -> &'static str {
        self.branch.gait.name()
    }
    /// Every gait along it, in order.
    #[getter]
    fn gaits(&self) -> Vec<&'static str> {
        self.branch.gaits.iter().map(|g| g.name()).collect()
    }
    /// Its symmetry subspace.
    #[getter]
    fn subspace(&self) -> &'static str {
        self.branch.subspace.name()
    }
    /// The index of the branch it bifurcates from, or None (the root).
    #[getter]
    fn parent(&self) -> Option<usize> {
        self.branch.parent
    }
    /// The index of the bifurcation point it starts at, or None.
    #[getter]
    fn from_bifurcation(&self) -> Option<usize> {
        self.branch.from_bifurcation
    }
    /// The branch it is the mirror image of, or None.
    #[getter]
    fn mirror_of(&self) -> Option<usize> {
        self.branch.mirror_of
    }
    /// Lowest apex speed on it.
    #[getter]
    fn speed_min(&self) -> f64 {
        self.branch.speed_min
    }
    /// Highest apex speed on it.
    #[getter]
    fn speed_max(&self) -> f64 {
        self.branch.speed_max
    }
    /// Why it ended (a dict: ``kind``, and ``detail`` where there is one).
    #[getter]
    fn stop_reason(&self, py: Python<'_>) -> PyResult<PyObject> {
        serde_to_py(py, &self.branch.stop_reason)
    }
    /// Where it turns back in speed (list of dicts: index, speed, maximum).
    #[getter]
    fn speed_folds(&self, py: Python<'_>) -> PyResult<PyObject> {
        serde_to_py(py, &self.branch.speed_folds())
    }
    /// The apex speed of each orbit (numpy float64), in branch order.
    #[getter]
    fn speeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let speeds: Vec<f64> = self.branch.orbits.iter().map(|o| o.speed).collect();
        array1(py, &speeds)
    }
    /// Its orbits, in branch order.
    #[getter]
    fn orbits(&self) -> Vec<Orbit> {
        self.branch
            .orbits
            .iter()
            .map(|o| Orbit {
                orbit: o.clone(),
                params: self.params,
                robot: self.robot.clone(),
                branch: Some(self.branch.id),
                iterations: None,
            })
            .collect()
    }
    fn __len__(&self) -> usize {
        self.branch.orbits.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Branch(index={}, gait={}, subspace={}, parent={:?}, orbits={}, speeds=[{:.4}, {:.4}])",
            self.branch.id,
            self.branch.gait.name(),
            self.branch.subspace.name(),
            self.branch.parent,
            self.branch.orbits.len(),
            self.branch.speed_min,
            self.branch.speed_max
        )
    }
}

/// A bifurcation point of an atlas: where a branch of lower symmetry
/// branches off.
#[pyclass(frozen, module = "gaitd._gaitd", name = "Bifurcation")]
pub struct Bifurcation {
    point: gaitd_core::atlas::Bifurcation,
}

#[pymethods]
impl Bifurcation {
    /// Its index in ``Atlas.bifurcations``.
    #[getter]
    fn index(&self) -> usize {
        self.point.id
    }
    /// Its label (A, B, ...).
    #[getter]
    fn label(&self) -> &str {
        &self.point.label
    }
    /// Its apex speed.
    #[getter]
    fn speed(&self) -> f64 {
        self.point.speed
    }
    /// The branch it lies on.
    #[getter]
    fn on_branch(&self) -> usize {
        self.point.on_branch
    }
    /// The subspace of the branches it leads into.
    #[getter]
    fn into(&self) -> &'static str {
        self.point.into.name()
    }
    /// The branches that start at it.
    #[getter]
    fn daughters(&self) -> Vec<usize> {
        self.point.daughters.clone()
    }
    /// The orbit at the point (22 numbers).
    #[getter]
    fn vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.point.orbit.as_array())
    }
    fn __repr__(&self) -> String {
        format!(
            "Bifurcation(label={:?}, speed={:.6}, on_branch={}, into={})",
            self.point.label,
            self.point.speed,
            self.point.on_branch,
            self.point.into.name()
        )
    }
}

/// The gait atlas of a model: every branch and bifurcation point found by
/// continuation from the in-place hop, up to the speed window's top.
#[pyclass(frozen, module = "gaitd._gaitd", name = "Atlas")]
pub struct Atlas {
    atlas: gaitd_core::Atlas,
    robot: Option<Robot>,
}

#[pymethods]
impl Atlas {
    /// The branches, by index.
    #[getter]
    fn branches(&self) -> Vec<Branch> {
        self.atlas
            .branches
            .iter()
            .map(|b| Branch {
                branch: b.clone(),
                params: self.atlas.model.params,
                robot: self.robot.clone(),
            })
            .collect()
    }
    /// The bifurcation points, by index.
    #[getter]
    fn bifurcations(&self) -> Vec<Bifurcation> {
        self.atlas
            .bifurcations
            .iter()
            .map(|b| Bifurcation { point: b.clone() })
            .collect()
    }
    /// The (lowest, highest) apex speed of the atlas's window.
    #[getter]
    fn window(&self) -> (f64, f64) {
        self.atlas.window
    }
    /// The model of the atlas.
    #[getter]
    fn model(&self) -> Model {
        Model {
            params: self.atlas.model.params,
        }
    }
    /// Which gait at which speeds: gait code -> list of (lo, hi) apex speed
    /// intervals (the command line's ``gaits``).
    fn gait_intervals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for (gait, intervals) in self.atlas.gait_intervals() {
            out.set_item(gait.name(), intervals)?;
        }
        Ok(out)
    }
    /// Every orbit of ``gait`` at apex speed ``speed`` (model units) on this
    /// atlas, most stable first; GaitAbsent if it has none there.
    fn solve(&self, py: Python<'_>, gait: &str, speed: f64) -> PyResult<Vec<Orbit>> {
        let gait = gait_arg(gait)?;
        let speed = atlas::speed_within(speed, SOLVE_SPEED_RANGE).ok_or_else(|| speed_error(speed))?;
        let atlas = &self.atlas;
        let solutions = py.allow_threads(|| atlas.solve_all(gait, speed));
        answer(py, solutions, self.atlas.model.params, None, speed)
    }
    fn __repr__(&self) -> String {
        format!(
            "Atlas(branches={}, bifurcations={}, window=({}, {}))",
            self.atlas.branches.len(),
            self.atlas.bifurcations.len(),
            self.atlas.window.0,
            self.atlas.window.1
        )
    }
}

// ---------------------------------------------------------------------------
// Functions.

fn speed_error(speed: f64) -> PyErr {
    let (lo, hi) = SOLVE_SPEED_RANGE;
    PyValueError::new_err(format!(
        "`speed` = {speed:?} is out of range: must be finite and in [{lo}, {hi}]"
    ))
}

/// The orbits of a solve, or GaitAbsent / RuntimeError. `given` is the
/// speed as the caller gave it (m/s with a robot).
fn answer(
    py: Python<'_>,
    solutions: Result<Vec<gaitd_core::Solution>, SolveError>,
    params: ModelParams,
    robot: Option<Robot>,
    given: f64,
) -> PyResult<Vec<Orbit>> {
    match solutions {
        Ok(solutions) => Ok(solutions
            .into_iter()
            .map(|s| Orbit {
                orbit: s.orbit,
                params,
                robot: robot.clone(),
                branch: Some(s.branch),
                iterations: None,
            })
            .collect()),
        Err(SolveError::GaitAbsent { gait, speed, intervals }) => {
            let (message, shown) = match &robot {
                Some(r) => {
                    let units = r.units();
                    (
                        gaitd_core::robot::absent_message(gait, speed, &intervals, &units),
                        gaitd_core::robot::intervals_m_per_s(&intervals, &units),
                    )
                }
                None => (
                    SolveError::GaitAbsent {
                        gait,
                        speed,
                        intervals: intervals.clone(),
                    }
                    .to_string(),
                    intervals.clone(),
                ),
            };
            let err = GaitAbsent::new_err(message);
            let value = err.value(py);
            value.setattr("gait", gait.name())?;
            value.setattr("speed", given)?;
            value.setattr("intervals", shown)?;
            value.setattr("apex_intervals", intervals)?;
            Err(err)
        }
        Err(e) => Err(PyRuntimeError::new_err(e.to_string())),
    }
}

fn atlas_error(e: gaitd_core::AtlasError) -> PyErr {
    match e {
        gaitd_core::AtlasError::Options(w) => PyValueError::new_err(w.to_string()),
        e => PyRuntimeError::new_err(e.to_string()),
    }
}

/// Every orbit of ``gait`` at apex speed ``speed``, most stable first (the
/// orbits of ``gaitd solve``): the targeted atlas of the gait is computed
/// up to the speed window, then each orbit of the gait bracketing the
/// speed is corrected onto it exactly.
///
/// ``model``: a Model, a dict of its parameters, None (the reference
/// model), or a Robot: then ``speed`` is in m/s. ``progress``:
/// callable(fraction, message), called with the GIL held at most every
/// 50 ms. Ctrl-C cancels the computation and raises KeyboardInterrupt.
///
/// Raises GaitAbsent (with ``intervals``) if the gait does not exist at
/// the speed, ValueError for a bad gait, speed or model.
#[pyfunction]
#[pyo3(signature = (model, gait, speed, progress=None))]
fn solve(
    py: Python<'_>,
    model: Option<&Bound<'_, PyAny>>,
    gait: &str,
    speed: f64,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<Orbit>> {
    let gait = gait_arg(gait)?;
    let (params, robot) = model_arg(model)?;
    let core = build(&params)?;
    let apex = match &robot {
        Some(r) => {
            let units = r.units();
            let model_speed = gaitd_core::robot::model_speed(speed, &units);
            let (lo, hi) = SOLVE_SPEED_RANGE;
            atlas::speed_within(model_speed, SOLVE_SPEED_RANGE).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "`speed` = {speed:?} m/s is out of range for this robot: must be finite and in [{:.4}, {:.4}] m/s \
                     (apex speed [{lo}, {hi}] in units of sqrt(g L) = {:.4} m/s)",
                    lo * units.speed,
                    hi * units.speed,
                    units.speed
                ))
            })?
        }
        None => atlas::speed_within(speed, SOLVE_SPEED_RANGE).ok_or_else(|| speed_error(speed))?,
    };
    let options = AtlasOptions {
        max_speed: gaitd_core::speed_window(apex),
        scope: gaitd_core::scope_of(gait),
        ..AtlasOptions::default()
    };
    let computed = observed(py, progress, |observer| atlas::compute(&core, &options, observer))?;
    let computed = computed.map_err(atlas_error)?;
    let solutions = py.allow_threads(|| computed.solve_all(gait, apex));
    answer(py, solutions, params, robot, speed)
}

/// The gait atlas of a model (``gaitd atlas``): every branch and
/// bifurcation point up to apex speed ``max_speed`` (model units, also
/// for a Robot). ``progress`` and Ctrl-C as for ``solve``.
#[pyfunction(name = "atlas")]
#[pyo3(signature = (model=None, max_speed=atlas::DEFAULT_MAX_SPEED, progress=None))]
fn atlas_py(
    py: Python<'_>,
    model: Option<&Bound<'_, PyAny>>,
    max_speed: f64,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Atlas> {
    let (params, robot) = model_arg(model)?;
    let core = build(&params)?;
    let options = AtlasOptions {
        max_speed,
        ..AtlasOptions::default()
    };
    options
        .validate()
        .map_err(|e| PyValueError::new_err(format!("max_speed: {e}")))?;
    let computed = observed(py, progress, |observer| atlas::compute(&core, &options, observer))?;
    Ok(Atlas {
        atlas: computed.map_err(atlas_error)?,
        robot,
    })
}

/// The 22 residuals of an orbit (numpy float64): what ``gaitd residual``
/// prints as ``residual``. Zero for a periodic orbit.
#[pyfunction]
#[pyo3(signature = (model, vector))]
fn residual<'py>(
    py: Python<'py>,
    model: Option<&Bound<'py, PyAny>>,
    vector: Vec<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (params, _) = model_arg(model)?;
    let core = build(&params)?;
    let orbit = orbit_arg(vector)?;
    let (record, _) = py
        .allow_threads(|| gaitd_core::orbit::admissible::evaluate(&core, orbit.as_array()))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(array1(py, &record.residual))
}

/// Everything ``gaitd residual`` prints: a dict of ``max_abs_residual``,
/// ``residual`` (list), ``admissible``, ``violation`` and
/// ``admissibility`` (whether the orbit is a gait of the model).
#[pyfunction]
#[pyo3(signature = (model, vector))]
fn check(py: Python<'_>, model: Option<&Bound<'_, PyAny>>, vector: Vec<f64>) -> PyResult<PyObject> {
    let (params, _) = model_arg(model)?;
    let core = build(&params)?;
    let orbit = orbit_arg(vector)?;
    let (record, admissibility) = py
        .allow_threads(|| gaitd_core::orbit::admissible::evaluate(&core, orbit.as_array()))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let value = serde_json::json!({
        "max_abs_residual": max_abs(&record.residual),
        "residual": record.residual.to_vec(),
        "admissible": admissibility.is_admissible(),
        "violation": admissibility.violation().map(|c| c.to_string()),
        "admissibility": admissibility,
    });
    json_to_py(py, &value)
}

/// Corrects an orbit guess to a periodic orbit of the model (``gaitd
/// correct``), then, with ``speed``, moves it along its branch to that
/// apex speed (in [-20, 20], model units). Returns an Orbit (with
/// ``iterations``); RuntimeError if the correction fails.
#[pyfunction]
#[pyo3(signature = (model, vector, speed=None))]
fn correct(py: Python<'_>, model: Option<&Bound<'_, PyAny>>, vector: Vec<f64>, speed: Option<f64>) -> PyResult<Orbit> {
    const CORRECT_SPEED_RANGE: (f64, f64) = (-20.0, 20.0);
    let speed = speed
        .map(|v| {
            atlas::speed_within(v, CORRECT_SPEED_RANGE).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "`speed` = {v:?} is out of range: must be finite and in [{}, {}]",
                    CORRECT_SPEED_RANGE.0, CORRECT_SPEED_RANGE.1
                ))
            })
        })
        .transpose()?;
    let (params, robot) = model_arg(model)?;
    let core = build(&params)?;
    let guess = orbit_arg(vector)?;
    let outcome = py.allow_threads(|| -> Result<(BranchOrbit, usize), String> {
        let corrector = Corrector::default();
        let corrected = corrector
            .correct(&core, &guess, &Constraint::None)
            .map_err(|e| format!("correction failed: {e}"))?;
        let out = match speed {
            None => corrected,
            Some(v) => corrector
                .correct_to_speed(&core, &corrected.orbit, v)
                .map_err(|e| format!("could not reach speed {v} on this branch: {e}"))?,
        };
        let (_, end) = residual_with(&core, &corrector.solver, out.orbit.as_array(), &mut Default::default())
            .map_err(|e| e.to_string())?;
        let mut described = atlas::describe(&core, &out.orbit).map_err(|e| e.to_string())?;
        // The command line's figures: the corrector's residual, x(T) / T.
        described.max_abs_residual = out.max_abs_residual;
        described.mean_speed = end[0] / out.orbit.period();
        Ok((described, out.iterations))
    });
    let (described, iterations) = outcome.map_err(PyRuntimeError::new_err)?;
    Ok(Orbit {
        orbit: described,
        params,
        robot,
        branch: None,
        iterations: Some(iterations),
    })
}

/// The names of the 22 numbers of an orbit, in the reference layout.
#[pyfunction]
fn layout() -> Vec<&'static str> {
    NAMES.to_vec()
}

/// The gait codes and what each means.
#[pyfunction]
fn gaits() -> Vec<(&'static str, &'static str)> {
    Gait::ALL.iter().map(|g| (g.name(), g.description())).collect()
}

#[pymodule]
fn _gaitd(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Model>()?;
    m.add_class::<Robot>()?;
    m.add_class::<Orbit>()?;
    m.add_class::<Branch>()?;
    m.add_class::<Bifurcation>()?;
    m.add_class::<Atlas>()?;
    m.add("GaitAbsent", py.get_type::<GaitAbsent>())?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(atlas_py, m)?)?;
    m.add_function(wrap_pyfunction!(residual, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(correct, m)?)?;
    m.add_function(wrap_pyfunction!(layout, m)?)?;
    m.add_function(wrap_pyfunction!(gaits, m)?)?;
    m.add("ORBIT_DIM", gaitd_core::orbit::layout::ORBIT_DIM)?;
    m.add("DEFAULT_MAX_SPEED", atlas::DEFAULT_MAX_SPEED)?;
    Ok(())
}
