//! The existence map of the gaits over one or two model parameters
//! (issue #16, "a map"): on a grid of models sampled in the parameters,
//! the exact apex speed intervals of every gait at each sample, each end
//! with what it is and how it moves with the parameters.
//!
//! Method. Each grid point is a model (the base model with the axis
//! parameters set; for a robot, the robot with the axis fields set, in SI,
//! through [`Robot::to_params`]). Its atlas is computed as
//! [`crate::atlas::compute`] does for any model (the whole tree, or the
//! targeted tree of one gait, [`crate::scope_of`]), and each gait's
//! intervals are [`Atlas::intervals`]; both ends of each are classified
//! and differentiated by [`crate::sensitivity::interval_ends`] (a fold is
//! located, so its speed is the fold's, not the slowest sampled orbit's).
//! An end that module leaves out is the atlas's speed window's
//! ([`MapEndKind::SpeedWindow`]) or not classified
//! ([`MapEndKind::Unclassified`]). A grid point whose model is invalid or
//! whose atlas fails is kept with its error, and the map goes on.
//!
//! The map owns the request's checks ([`check`]), the grid, the atlases'
//! progress and cancellation, and the map's JSON ([`ExistenceMap`], serde)
//! and CSV ([`ExistenceMap::to_csv`]) forms.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::atlas::{self, Atlas, AtlasOptions, ATLAS_SPEED_RANGE};
use crate::continuation::StopReason;
use crate::design::ROBOT_FREE_FIELDS;
use crate::gait::Gait;
use crate::locus::Parameter;
use crate::model::ModelParams;
use crate::observe::{Observer, Progress, Stage};
use crate::robot::Robot;
use crate::sensitivity::{interval_ends, EndKind};

/// Fewest samples on an axis.
pub const MIN_SAMPLES: usize = 2;
/// Most samples on an axis.
pub const MAX_SAMPLES: usize = 64;
/// Most grid points (models, each an atlas) of one map.
pub const MAX_MODELS: usize = 256;

/// What the map is drawn around: a model, or a robot in SI units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Base {
    /// A model; the axes are its parameters, in model units.
    Model(ModelParams),
    /// A robot; the axes are its SI fields ([`ROBOT_FREE_FIELDS`]), the
    /// speeds in m/s.
    Robot(Robot),
}

/// One axis of the grid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The model parameter (with a robot, the field of
    /// [`ROBOT_FREE_FIELDS`] that sets it).
    pub parameter: Parameter,
    /// The lowest value (model units; with a robot, the field's SI unit).
    pub min: f64,
    /// The highest value, above `min`.
    pub max: f64,
    /// How many values, evenly spaced from `min` to `max` inclusive
    /// ([`MIN_SAMPLES`]..=[`MAX_SAMPLES`]).
    pub samples: usize,
}

impl Axis {
    /// The sampled values, `min` first and `max` last exactly.
    pub fn values(&self) -> Vec<f64> {
        let n = self.samples.max(1);
        (0..n)
            .map(|i| {
                if i + 1 == n {
                    self.max
                } else {
                    self.min + (self.max - self.min) * (i as f64 / (n - 1).max(1) as f64)
                }
            })
            .collect()
    }
}

/// What to map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapRequest {
    /// The model or robot whose other parameters stay as they are.
    pub base: Base,
    /// One or two axes, of distinct parameters.
    pub axes: Vec<Axis>,
    /// The highest apex speed of each atlas (model units, as
    /// [`AtlasOptions::max_speed`]).
    pub max_speed: f64,
    /// Only this gait (its targeted atlas, much cheaper); `None`: every gait.
    #[serde(default)]
    pub gait: Option<Gait>,
}

/// Why a map could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MapError {
    /// The request is refused: the field at fault and what is allowed.
    #[error("`{field}` {problem}")]
    Request {
        /// The field at fault (`axes`, `axes.pitch_inertia.samples`, `max_speed`, ...).
        field: String,
        /// What is wrong with it, and what is allowed.
        problem: String,
    },
    /// The observer asked to stop ([`Observer::cancelled`]).
    #[error("cancelled")]
    Cancelled,
}

fn refuse(field: impl Into<String>, problem: impl Into<String>) -> MapError {
    MapError::Request {
        field: field.into(),
        problem: problem.into(),
    }
}

/// The robot field that sets `parameter`, if a robot's axis can be it.
fn robot_field(parameter: Parameter) -> Option<&'static str> {
    ROBOT_FREE_FIELDS.iter().find(|(_, p)| *p == parameter).map(|(f, _)| *f)
}

/// The name of an axis as the request gives it: the model parameter's, or
/// the robot field's.
fn axis_name(base: &Base, parameter: Parameter) -> &'static str {
    match base {
        Base::Model(_) => parameter.name(),
        Base::Robot(_) => robot_field(parameter).unwrap_or(parameter.name()),
    }
}

/// The robot with its SI field `field` set to `value`, checked (through its
/// JSON form, so that a failure names the field and its range).
fn robot_with(robot: &Robot, field: &str, value: f64) -> Result<Robot, String> {
    let mut object = match serde_json::to_value(robot) {
        Ok(serde_json::Value::Object(o)) => o,
        _ => return Err("the robot has no JSON form".into()),
    };
    let number = serde_json::Number::from_f64(value).ok_or_else(|| format!("`{field}` = {value:?} is not finite"))?;
    object.insert(field.to_string(), serde_json::Value::Number(number));
    Robot::from_json(&object).map_err(|e| e.to_string())
}

/// The model (and, with a robot, the robot) at the axis values `values`.
fn point_model(request: &MapRequest, values: &[f64]) -> Result<(ModelParams, Option<Robot>), String> {
    match &request.base {
        Base::Model(params) => {
            let mut p = *params;
            for (axis, &v) in request.axes.iter().zip(values) {
                p = axis.parameter.set(&p, v);
            }
            p.validate().map_err(|e| e.to_string())?;
            Ok((p, None))
        }
        Base::Robot(robot) => {
            let mut r = *robot;
            for (axis, &v) in request.axes.iter().zip(values) {
                let field = robot_field(axis.parameter)
                    .ok_or_else(|| format!("`{}` is not a field of a robot", axis.parameter.name()))?;
                r = robot_with(&r, field, v)?;
            }
            let p = r.to_params().map_err(|e| e.to_string())?;
            p.validate().map_err(|e| e.to_string())?;
            Ok((p, Some(r)))
        }
    }
}

/// Checks the request: a valid base, one or two axes of distinct
/// parameters (a robot's: fields of [`ROBOT_FREE_FIELDS`]), each with
/// finite `min < max` at which the model is valid and
/// [`MIN_SAMPLES`]..=[`MAX_SAMPLES`] samples, at most [`MAX_MODELS`] grid
/// points, and a speed window an atlas can be computed over.
pub fn check(request: &MapRequest) -> Result<(), MapError> {
    match &request.base {
        Base::Model(params) => params.validate().map_err(|e| {
            refuse(
                format!("model.{}", e.field),
                format!("= {:?} is out of range: must be {}", e.value, e.allowed),
            )
        })?,
        Base::Robot(robot) => {
            robot.to_params().map_err(|e| {
                refuse(
                    format!("robot.{}", e.field),
                    format!("{} (must be {})", e.problem, e.allowed),
                )
            })?;
        }
    }
    let (lo, hi) = ATLAS_SPEED_RANGE;
    let options = AtlasOptions {
        max_speed: request.max_speed,
        ..AtlasOptions::default()
    };
    if options.validate().is_err() {
        return Err(refuse(
            "max_speed",
            format!(
                "= {:?} is out of range: must be finite and in ({lo}, {hi}]",
                request.max_speed
            ),
        ));
    }
    if request.axes.is_empty() || request.axes.len() > 2 {
        return Err(refuse(
            "axes",
            format!(
                "has {} axes: a map has one or two (each a parameter with [min, max, samples])",
                request.axes.len()
            ),
        ));
    }
    let mut models = 1usize;
    for (i, axis) in request.axes.iter().enumerate() {
        let field = format!("axes.{}", axis_name(&request.base, axis.parameter));
        if request.axes[..i].iter().any(|a| a.parameter == axis.parameter) {
            return Err(refuse(
                field,
                "is given twice: the two axes must be different parameters",
            ));
        }
        if let Base::Robot(_) = request.base {
            if robot_field(axis.parameter).is_none() {
                return Err(refuse(
                    field,
                    format!(
                        "is not a robot field a map can vary: must be one of {}",
                        ROBOT_FREE_FIELDS.map(|(f, _)| f).join(", ")
                    ),
                ));
            }
        }
        if !(axis.samples >= MIN_SAMPLES && axis.samples <= MAX_SAMPLES) {
            return Err(refuse(
                format!("{field}.samples"),
                format!(
                    "= {} is out of range: must be in [{MIN_SAMPLES}, {MAX_SAMPLES}]",
                    axis.samples
                ),
            ));
        }
        if !(axis.min.is_finite() && axis.max.is_finite() && axis.min < axis.max) {
            return Err(refuse(
                field,
                format!(
                    "= [{:?}, {:?}] must be finite bounds [min, max] with min < max",
                    axis.min, axis.max
                ),
            ));
        }
        models = models.saturating_mul(axis.samples);
    }
    // Each bound with the other axes at the base's values.
    let base: Vec<f64> = request
        .axes
        .iter()
        .map(|a| match &request.base {
            Base::Model(p) => a.parameter.get(p),
            Base::Robot(r) => robot_value(r, a.parameter),
        })
        .collect();
    for (i, axis) in request.axes.iter().enumerate() {
        for bound in [axis.min, axis.max] {
            let mut values = base.clone();
            values[i] = bound;
            if let Err(e) = point_model(request, &values) {
                return Err(refuse(
                    format!("axes.{}", axis_name(&request.base, axis.parameter)),
                    format!("has a bound {bound:?} that makes the model invalid: {e}"),
                ));
            }
        }
    }
    if models > MAX_MODELS {
        return Err(refuse(
            "axes",
            format!("ask for {models} models (the product of the samples): at most {MAX_MODELS}"),
        ));
    }
    Ok(())
}

/// A robot's value of the field that sets `parameter` (NaN for the leg
/// length, which no axis of a robot can be: [`check`] refuses it first).
fn robot_value(robot: &Robot, parameter: Parameter) -> f64 {
    match parameter {
        Parameter::LegStiffness => robot.leg_stiffness_n_per_m,
        Parameter::PitchInertia => robot.pitch_inertia_kg_m2,
        Parameter::ComFromHindHip => robot.com_from_hind_hip_m,
        Parameter::SwingStiffness => robot.swing_frequency_hz,
        Parameter::StiffnessRatio => robot.stiffness_ratio,
        Parameter::LegLength => f64::NAN,
    }
}

/// `[min, max, samples]` from a JSON value, or what is wrong with it.
fn axis_bounds(name: &str, value: &serde_json::Value) -> Result<(f64, f64, usize), MapError> {
    let triple = value.as_array().filter(|a| a.len() == 3).and_then(|a| {
        let samples = a[2].as_u64().and_then(|n| usize::try_from(n).ok())?;
        Some((a[0].as_f64()?, a[1].as_f64()?, samples))
    });
    triple.ok_or_else(|| {
        refuse(
            format!("axes.{name}"),
            format!("= {value} must be [min, max, samples]: two numbers and a whole number of samples"),
        )
    })
}

/// The axes of a map of a model, from JSON naming model parameters
/// (`{"pitch_inertia": [0.5, 2.0, 8]}`, or by symbol `{"J": ...}`), each
/// `[min, max, samples]`. A JSON object's keys come in name order: so do
/// the axes.
pub fn axes_for_model(over: &serde_json::Map<String, serde_json::Value>) -> Result<Vec<Axis>, MapError> {
    over.iter()
        .map(|(name, value)| {
            let parameter: Parameter = name
                .parse()
                .map_err(|e: String| refuse(format!("axes.{name}"), format!("is not a model parameter: {e}")))?;
            let (min, max, samples) = axis_bounds(name, value)?;
            Ok(Axis {
                parameter,
                min,
                max,
                samples,
            })
        })
        .collect()
}

/// The axes of a map of a robot, from JSON naming its SI fields
/// (`{"pitch_inertia_kg_m2": [0.5, 2.16, 8]}`, any of
/// [`ROBOT_FREE_FIELDS`]), each `[min, max, samples]` in the field's unit.
pub fn axes_for_robot(over: &serde_json::Map<String, serde_json::Value>) -> Result<Vec<Axis>, MapError> {
    over.iter()
        .map(|(name, value)| {
            let Some(&(_, parameter)) = ROBOT_FREE_FIELDS.iter().find(|(f, _)| f == name) else {
                return Err(refuse(
                    format!("axes.{name}"),
                    format!(
                        "is not a robot field a map can vary: must be one of {}",
                        ROBOT_FREE_FIELDS.map(|(f, _)| f).join(", ")
                    ),
                ));
            };
            let (min, max, samples) = axis_bounds(name, value)?;
            Ok(Axis {
                parameter,
                min,
                max,
                samples,
            })
        })
        .collect()
}

/// What ends a gait's speed interval on the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "detail")]
pub enum MapEndKind {
    /// A fold in speed of the branch, located ([`EndKind::Fold`]).
    Fold,
    /// A gait switch into the named gait ([`EndKind::GaitSwitch`]).
    GaitSwitch(Gait),
    /// The bifurcation point (its label) a daughter branch starts at.
    BifurcationPoint(String),
    /// The end of the branch, and why it ended.
    BranchEnd(StopReason),
    /// The edge of the atlas's speed window (0, or its highest speed):
    /// the window's end, not the gait's.
    SpeedWindow,
    /// An end [`crate::sensitivity::interval_ends`] does not classify
    /// (e.g. the first orbit of a root branch grown from a carried orbit,
    /// or a fold it could not locate).
    Unclassified,
}

impl From<&EndKind> for MapEndKind {
    fn from(kind: &EndKind) -> Self {
        match kind {
            EndKind::Fold => MapEndKind::Fold,
            EndKind::GaitSwitch(g) => MapEndKind::GaitSwitch(*g),
            EndKind::BifurcationPoint(l) => MapEndKind::BifurcationPoint(l.clone()),
            EndKind::BranchEnd(r) => MapEndKind::BranchEnd(r.clone()),
        }
    }
}

impl MapEndKind {
    /// One word (and its detail after a colon) for a CSV cell:
    /// `fold`, `gait_switch:BE`, `bifurcation_point:A`,
    /// `branch_end:inadmissible`, `speed_window`, `unclassified`.
    pub fn label(&self) -> String {
        match self {
            MapEndKind::Fold => "fold".into(),
            MapEndKind::GaitSwitch(g) => format!("gait_switch:{}", g.name()),
            MapEndKind::BifurcationPoint(l) => format!("bifurcation_point:{l}"),
            MapEndKind::BranchEnd(r) => {
                let why = serde_json::to_value(r)
                    .ok()
                    .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(str::to_string))
                    .unwrap_or_default();
                format!("branch_end:{why}")
            }
            MapEndKind::SpeedWindow => "speed_window".into(),
            MapEndKind::Unclassified => "unclassified".into(),
        }
    }
}

/// One end of one interval of a gait at one grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapEnd {
    /// The end's apex speed (a fold's, located), in the map's speed unit.
    pub speed: f64,
    /// The end as [`Atlas::intervals`] gives it (the slowest or fastest
    /// sampled orbit, for a fold), in the map's speed unit.
    pub interval_speed: f64,
    /// What the end is.
    pub kind: MapEndKind,
    /// `d speed / d axis value` for each axis by its name (the map's speed
    /// unit per the axis's unit), exact; `None` where the end is not
    /// differentiated ([`crate::sensitivity::IntervalEnd::derivatives`]).
    pub derivatives: BTreeMap<String, Option<f64>>,
}

/// One speed interval of a gait.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapInterval {
    /// Its lower end.
    pub lower: MapEnd,
    /// Its upper end.
    pub upper: MapEnd,
}

/// The intervals of one gait at one grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaitIntervals {
    /// The gait.
    pub gait: Gait,
    /// Its intervals, ascending.
    pub intervals: Vec<MapInterval>,
}

/// One grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapPoint {
    /// The value of each axis, in the axes' order and units.
    pub values: Vec<f64>,
    /// The model there (`None` if the values make no valid model).
    pub params: Option<ModelParams>,
    /// Each gait the atlas has there (in the order of [`Gait::ALL`]), with
    /// its intervals; empty when `error` is set.
    pub gaits: Vec<GaitIntervals>,
    /// Why the point has no gaits: an invalid model or a failed atlas.
    pub error: Option<String>,
}

/// One axis of a finished map, as the request named it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapAxis {
    /// The axis's name: the model parameter's, or the robot field's.
    pub name: String,
    /// The model parameter it sets.
    pub parameter: Parameter,
    /// Its sampled values.
    pub values: Vec<f64>,
}

/// The existence map: each gait's speed intervals at each grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExistenceMap {
    /// The axes.
    pub axes: Vec<MapAxis>,
    /// The unit of every speed: `sqrt(g L)` (model units) or `m/s` (robot).
    pub speed_unit: String,
    /// Each atlas's highest apex speed, in model units.
    pub max_speed: f64,
    /// The gait mapped alone, if one was asked for.
    pub gait: Option<Gait>,
    /// The grid points, the first axis varying slowest.
    pub points: Vec<MapPoint>,
}

/// The grid's points (each axis's values), the first axis slowest.
fn grid(axes: &[Axis]) -> Vec<Vec<f64>> {
    let mut points: Vec<Vec<f64>> = vec![Vec::new()];
    for axis in axes {
        let values = axis.values();
        points = points
            .into_iter()
            .flat_map(|p| {
                values.iter().map(move |&v| {
                    let mut q = p.clone();
                    q.push(v);
                    q
                })
            })
            .collect();
    }
    points
}

/// The map of the request (module doc). `observer` sees each atlas's
/// progress within the point's share (fraction = points done / points);
/// cancelling it ends the map with [`MapError::Cancelled`].
pub fn map(request: &MapRequest, observer: &dyn Observer) -> Result<ExistenceMap, MapError> {
    check(request)?;
    let points = grid(&request.axes);
    let total = points.len();
    let names: Vec<&'static str> = request
        .axes
        .iter()
        .map(|a| axis_name(&request.base, a.parameter))
        .collect();
    let mut out = Vec::with_capacity(total);
    for (k, values) in points.into_iter().enumerate() {
        if observer.cancelled() {
            return Err(MapError::Cancelled);
        }
        let stage = Stage {
            whole: observer,
            span: (k as f64 / total as f64, (k + 1) as f64 / total as f64),
            prefix: "map: ",
        };
        out.push(map_point(request, &names, values, &stage)?);
        observer.progress(&Progress {
            fraction: (k + 1) as f64 / total as f64,
            current: format!("map: {} of {total} models", k + 1),
            orbits: 0,
        });
    }
    Ok(ExistenceMap {
        axes: request
            .axes
            .iter()
            .zip(&names)
            .map(|(a, n)| MapAxis {
                name: n.to_string(),
                parameter: a.parameter,
                values: a.values(),
            })
            .collect(),
        speed_unit: match request.base {
            Base::Model(_) => "sqrt(g L)".into(),
            Base::Robot(_) => "m/s".into(),
        },
        max_speed: request.max_speed,
        gait: request.gait,
        points: out,
    })
}

/// One grid point: its model's atlas and every gait's intervals on it.
fn map_point(
    request: &MapRequest,
    names: &[&'static str],
    values: Vec<f64>,
    observer: &dyn Observer,
) -> Result<MapPoint, MapError> {
    let failed = |values: Vec<f64>, params: Option<ModelParams>, error: String| MapPoint {
        values,
        params,
        gaits: Vec::new(),
        error: Some(error),
    };
    let (params, robot) = match point_model(request, &values) {
        Ok(m) => m,
        Err(e) => return Ok(failed(values, None, e)),
    };
    let model = match params.build() {
        Ok(m) => m,
        Err(e) => return Ok(failed(values, Some(params), e.to_string())),
    };
    let options = AtlasOptions {
        max_speed: request.max_speed,
        scope: request.gait.and_then(crate::front::scope_of),
        ..AtlasOptions::default()
    };
    let atlas = match atlas::compute(&model, &options, observer) {
        Ok(a) => a,
        Err(atlas::AtlasError::Cancelled) => return Err(MapError::Cancelled),
        Err(e) => return Ok(failed(values, Some(params), format!("the atlas failed: {e}"))),
    };
    // Speeds and derivatives in the map's units: with a robot, m/s per
    // unit of each SI field (its d parameter / d field at this point).
    let speed_unit = robot.as_ref().map_or(1.0, |r| r.units(&params).speed);
    let rates: Vec<Option<f64>> = request
        .axes
        .iter()
        .map(|a| match &robot {
            Some(r) => crate::sensitivity::parameter_rate(r, a.parameter).map(|(_, rate)| rate * speed_unit),
            None => Some(1.0),
        })
        .collect();
    let gaits: Vec<Gait> = match request.gait {
        Some(g) => vec![g],
        None => Gait::ALL.to_vec(),
    };
    let mut found = Vec::new();
    for gait in gaits {
        if observer.cancelled() {
            return Err(MapError::Cancelled);
        }
        let intervals = gait_intervals(&atlas, gait, request, names, &rates, speed_unit);
        if !intervals.is_empty() {
            found.push(GaitIntervals { gait, intervals });
        }
    }
    Ok(MapPoint {
        values,
        params: Some(params),
        gaits: found,
        error: None,
    })
}

/// `gait`'s intervals on `atlas`, both ends of each classified and
/// differentiated in the axes (`rates`: the factor from d speed / d
/// parameter in model units to the map's units, per axis).
fn gait_intervals(
    atlas: &Atlas,
    gait: Gait,
    request: &MapRequest,
    names: &[&'static str],
    rates: &[Option<f64>],
    speed_unit: f64,
) -> Vec<MapInterval> {
    let intervals = atlas.intervals(gait);
    if intervals.is_empty() {
        return Vec::new();
    }
    let ends = interval_ends(atlas, gait);
    let (window_lo, window_hi) = (0.0, request.max_speed);
    let end = |speed: f64, lower: bool| -> MapEnd {
        let located = ends.iter().find(|e| e.lower == lower && e.interval_speed == speed);
        match located {
            Some(e) => MapEnd {
                speed: e.speed * speed_unit,
                interval_speed: speed * speed_unit,
                kind: MapEndKind::from(&e.kind),
                derivatives: request
                    .axes
                    .iter()
                    .zip(names)
                    .zip(rates)
                    .map(|((a, n), rate)| {
                        let d = e
                            .derivatives
                            .iter()
                            .find(|(p, _)| *p == a.parameter)
                            .and_then(|(_, d)| *d);
                        (n.to_string(), d.zip(*rate).map(|(d, r)| d * r))
                    })
                    .collect(),
            },
            None => {
                let at_edge = if lower {
                    speed <= window_lo
                } else {
                    speed >= window_hi - 1e-9 * window_hi.abs().max(1.0)
                };
                MapEnd {
                    speed: speed * speed_unit,
                    interval_speed: speed * speed_unit,
                    kind: if at_edge {
                        MapEndKind::SpeedWindow
                    } else {
                        MapEndKind::Unclassified
                    },
                    derivatives: names.iter().map(|n| (n.to_string(), None)).collect(),
                }
            }
        }
    };
    intervals
        .into_iter()
        .map(|(lo, hi)| MapInterval {
            lower: end(lo, true),
            upper: end(hi, false),
        })
        .collect()
}

/// A CSV cell: quoted where it holds a comma, a quote or a line break.
fn cell(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// A number for CSV: the shortest digits that read back to the same
/// `f64` (an exponent for the very small or large); empty for none.
fn number(x: Option<f64>) -> String {
    x.map_or(String::new(), |x| format!("{x:?}"))
}

impl ExistenceMap {
    /// The map as CSV, one row per (grid point, gait, interval): the axis
    /// values (one column each, named as the axes), `gait`,
    /// `lower_speed`, `lower_kind`, `upper_speed`, `upper_kind`
    /// ([`MapEndKind::label`]), then `d_lower_d_<axis>` and
    /// `d_upper_d_<axis>` for each axis (empty where not differentiated),
    /// and `error`. A grid point with an error has one row: its axis
    /// values and the error. Numbers have the digits that read back to
    /// the same `f64`.
    pub fn to_csv(&self) -> String {
        let mut header: Vec<String> = self.axes.iter().map(|a| cell(&a.name)).collect();
        header.extend(
            ["gait", "lower_speed", "lower_kind", "upper_speed", "upper_kind"]
                .iter()
                .map(|s| s.to_string()),
        );
        for side in ["lower", "upper"] {
            header.extend(self.axes.iter().map(|a| cell(&format!("d_{side}_d_{}", a.name))));
        }
        header.push("error".into());
        let mut out = header.join(",");
        out.push('\n');
        let width = header.len();
        for point in &self.points {
            let values: Vec<String> = point.values.iter().map(|&v| number(Some(v))).collect();
            if let Some(error) = &point.error {
                let mut row = values.clone();
                row.resize(width - 1, String::new());
                row.push(cell(error));
                out.push_str(&row.join(","));
                out.push('\n');
                continue;
            }
            for g in &point.gaits {
                for interval in &g.intervals {
                    let mut row = values.clone();
                    row.push(g.gait.name().to_string());
                    row.push(number(Some(interval.lower.speed)));
                    row.push(cell(&interval.lower.kind.label()));
                    row.push(number(Some(interval.upper.speed)));
                    row.push(cell(&interval.upper.kind.label()));
                    for end in [&interval.lower, &interval.upper] {
                        for a in &self.axes {
                            row.push(number(end.derivatives.get(&a.name).copied().flatten()));
                        }
                    }
                    row.push(String::new());
                    out.push_str(&row.join(","));
                    out.push('\n');
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_axis_samples_its_ends_exactly() {
        let axis = Axis {
            parameter: Parameter::PitchInertia,
            min: 0.1,
            max: 0.7,
            samples: 4,
        };
        let v = axis.values();
        assert_eq!(v.len(), 4);
        assert_eq!((v[0], v[3]), (0.1, 0.7));
        assert!((v[1] - 0.3).abs() < 1e-15 && (v[2] - 0.5).abs() < 1e-15);
        let g = grid(&[
            axis,
            Axis {
                parameter: Parameter::LegStiffness,
                min: 9.0,
                max: 11.0,
                samples: 2,
            },
        ]);
        assert_eq!(g.len(), 8);
        assert_eq!(g[0], [0.1, 9.0]);
        assert_eq!(g[1], [0.1, 11.0]);
        assert_eq!(g[7], [0.7, 11.0]);
    }

    #[test]
    fn a_point_of_no_valid_model_is_kept_with_its_error() {
        let request = MapRequest {
            base: Base::Model(ModelParams::default()),
            axes: vec![Axis {
                parameter: Parameter::PitchInertia,
                min: 1.0,
                max: 2.0,
                samples: 2,
            }],
            max_speed: 10.0,
            gait: None,
        };
        let point = map_point(&request, &["pitch_inertia"], vec![-1.0], &crate::observe::Silent).unwrap();
        assert!(point.gaits.is_empty() && point.params.is_none());
        let error = point.error.clone().unwrap();
        assert!(error.contains("`pitch_inertia`"), "{error}");
        let m = ExistenceMap {
            axes: vec![MapAxis {
                name: "pitch_inertia".into(),
                parameter: Parameter::PitchInertia,
                values: vec![-1.0],
            }],
            speed_unit: "sqrt(g L)".into(),
            max_speed: 10.0,
            gait: None,
            points: vec![point],
        };
        let csv = m.to_csv();
        let row = csv.lines().nth(1).unwrap();
        assert!(
            row.starts_with("-1.0,,,,,,,,") && row.contains("model parameter `pitch_inertia`"),
            "{row}"
        );
    }

    #[test]
    fn csv_cells_are_quoted_where_they_must_be() {
        assert_eq!(cell("fold"), "fold");
        assert_eq!(cell("a, b"), "\"a, b\"");
        assert_eq!(cell("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(number(Some(0.1 + 0.2)).parse::<f64>().unwrap(), 0.1 + 0.2);
        assert_eq!(number(None), "");
        assert_eq!(number(Some(-6.5e-11)), "-6.5e-11");
    }
}
