//! Two-parameter view: one bifurcation point of the atlas followed as a
//! model parameter varies (its locus), giving the curve of its speed.
//!
//! The locus is swept in the parameter: at each new parameter value the
//! last point's orbit is corrected onto the parent family of the new model
//! (in the parent's symmetry subspace, minimum-norm Gauss-Newton), the
//! family is continued a short way in both directions, and the point is
//! located again by the sign change of its test function
//! (`bifurcation::scan_for`); the located point nearest the last
//! one continues the locus. Where the curve stands nearly upright in the
//! parameter (its speed moving much faster than the parameter, as at a
//! fold of the locus) the sweep steps in speed instead: at a fixed apex
//! speed, the parameter value where the test function vanishes is found by
//! secant iteration. That way the curve is followed through its folds in
//! the parameter. Steps that fail are halved; where they cannot be made
//! smaller the locus ends and says why. It also ends where it leaves the
//! parameter interval or the speed window [0, 10].
//!
//! Point A (pronking into bounding) needs care: pronking, and so A as a
//! branch point of pronking, exists only on fore-aft symmetric models
//! (`lb = 0.5`, `kr = 1`); elsewhere the crossing of PF and the bounding
//! branch unfolds. What persists is what else happens at A: the left/right
//! symmetry of each leg pair breaks there (MODEL.md §4: the half-bounding
//! branches join PF at A), and left/right symmetry is exact on every
//! model. So over `lb` or `kr`, A is followed as the two pitchforks of the
//! bounding family at which the hind pair (HG/HE join) and the front pair
//! (FG/FE join) split; at `lb = 0.5` both are A itself. Over a parameter
//! that keeps the model fore-aft symmetric (k, ks, J, l), A stays a branch
//! point of pronking and is followed as one.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::atlas::Atlas;
use crate::bifurcation::{scan_for, test_at, Breaking, Located};
use crate::continuation::{continue_branch, point, Settings};
use crate::gait::Subspace;
use crate::model::{Model, ModelParams, ParameterError};
use crate::observe::{Observer, Progress};
use crate::orbit::layout::ORBIT_DIM;
use crate::orbit::stride::{max_abs, residual};
use crate::orbit::{Constraint, Corrector, OrbitVector};
use crate::step::{secant, StepControl};

/// A model parameter a locus can be followed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// `leg_stiffness` (`k`), [`ModelParams::leg_stiffness`].
    #[serde(alias = "k")]
    LegStiffness,
    /// `swing_stiffness` (`ks`), [`ModelParams::swing_stiffness`].
    #[serde(alias = "ks")]
    SwingStiffness,
    /// `pitch_inertia` (`J`), [`ModelParams::pitch_inertia`].
    #[serde(alias = "J")]
    PitchInertia,
    /// `leg_length` (`l`), [`ModelParams::leg_length`].
    #[serde(alias = "l")]
    LegLength,
    /// `com_from_hind_hip` (`lb`), [`ModelParams::com_from_hind_hip`]: moving it breaks the
    /// fore-aft symmetry, so A is followed as the two bounding pitchforks (module doc).
    #[serde(alias = "lb")]
    ComFromHindHip,
    /// `stiffness_ratio` (`kr`), [`ModelParams::stiffness_ratio`]: like `lb`, it breaks the
    /// fore-aft symmetry.
    #[serde(alias = "kr")]
    StiffnessRatio,
}

impl Parameter {
    /// The six parameters, in the order of the fields of [`ModelParams`].
    pub const ALL: [Parameter; 6] = [
        Parameter::LegStiffness,
        Parameter::SwingStiffness,
        Parameter::PitchInertia,
        Parameter::LegLength,
        Parameter::ComFromHindHip,
        Parameter::StiffnessRatio,
    ];

    /// The field name in [`ModelParams`].
    pub fn name(self) -> &'static str {
        match self {
            Parameter::LegStiffness => "leg_stiffness",
            Parameter::SwingStiffness => "swing_stiffness",
            Parameter::PitchInertia => "pitch_inertia",
            Parameter::LegLength => "leg_length",
            Parameter::ComFromHindHip => "com_from_hind_hip",
            Parameter::StiffnessRatio => "stiffness_ratio",
        }
    }

    /// The paper's symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Parameter::LegStiffness => "k",
            Parameter::SwingStiffness => "ks",
            Parameter::PitchInertia => "J",
            Parameter::LegLength => "l",
            Parameter::ComFromHindHip => "lb",
            Parameter::StiffnessRatio => "kr",
        }
    }

    /// This parameter's value in `p`.
    pub fn get(self, p: &ModelParams) -> f64 {
        match self {
            Parameter::LegStiffness => p.leg_stiffness,
            Parameter::SwingStiffness => p.swing_stiffness,
            Parameter::PitchInertia => p.pitch_inertia,
            Parameter::LegLength => p.leg_length,
            Parameter::ComFromHindHip => p.com_from_hind_hip,
            Parameter::StiffnessRatio => p.stiffness_ratio,
        }
    }

    /// A copy of `p` with this parameter set to `value` (not validated).
    pub fn set(self, p: &ModelParams, value: f64) -> ModelParams {
        let mut out = *p;
        match self {
            Parameter::LegStiffness => out.leg_stiffness = value,
            Parameter::SwingStiffness => out.swing_stiffness = value,
            Parameter::PitchInertia => out.pitch_inertia = value,
            Parameter::LegLength => out.leg_length = value,
            Parameter::ComFromHindHip => out.com_from_hind_hip = value,
            Parameter::StiffnessRatio => out.stiffness_ratio = value,
        }
        out
    }
}

impl std::str::FromStr for Parameter {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Parameter::ALL
            .iter()
            .copied()
            .find(|p| p.name() == s || p.symbol() == s)
            .ok_or_else(|| {
                format!(
                    "unknown parameter `{s}`: must be one of {}",
                    Parameter::ALL
                        .iter()
                        .map(|p| format!("{} ({})", p.name(), p.symbol()))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
    }
}

/// What to follow and where.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LocusRequest {
    /// Label of a bifurcation point of the model's atlas (A-G, or the
    /// atlas's own labels such as `D2`).
    pub label: String,
    /// The model parameter to vary.
    pub parameter: Parameter,
    /// The interval of the parameter; it must contain the model's value.
    pub from: f64,
    /// Upper end of the interval, above `from`.
    pub to: f64,
    /// Spacing of the returned points in the parameter (default: 1/20 of
    /// the interval).
    pub step: Option<f64>,
}

/// One point of a locus.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LocusPoint {
    /// The parameter's value.
    pub value: f64,
    /// Apex speed of the bifurcation point.
    pub speed: f64,
    /// Stride period T of the bifurcation orbit, in sqrt(l0/g).
    pub period: f64,
    /// The bifurcation orbit on the model with the parameter at `value`.
    pub orbit: OrbitVector,
    /// Its largest |residual| on that model (infinite if its stride could not be simulated).
    pub max_abs_residual: f64,
}

/// The curve of one bifurcation point over the parameter.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Locus {
    /// The label of the point followed, as requested.
    pub label: String,
    /// The symmetry breaking followed (for A, one of the two pitchforks).
    pub breaking: Breaking,
    /// The parameter varied.
    pub parameter: Parameter,
    /// Points in order along the curve, through the starting model's
    /// point; the curve can turn back in the parameter (a fold of the
    /// locus), so the values need not be monotone.
    pub points: Vec<LocusPoint>,
    /// Why the locus stops short of either end of the interval, if it does.
    pub ends: Vec<String>,
}

/// Why a locus could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LocusError {
    /// The atlas has no bifurcation point labelled `label`; `available` lists the labels it
    /// has, comma separated.
    #[error("the atlas of this model has no bifurcation point labelled `{label}`; it has {available}")]
    UnknownLabel {
        /// The label asked for.
        label: String,
        /// The labels the atlas has, comma separated.
        available: String,
    },
    /// The request breaks a rule of [`check_request`].
    #[error(transparent)]
    Interval(#[from] RequestError),
    /// The observer asked to stop ([`Observer::cancelled`]).
    #[error("cancelled")]
    Cancelled,
}

/// An end of a locus's parameter interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// `from`, the lower end.
    From,
    /// `to`, the upper end.
    To,
}

impl End {
    /// The request field: `from` or `to`.
    pub fn field(self) -> &'static str {
        match self {
            End::From => "from",
            End::To => "to",
        }
    }
}

/// A locus request that [`check_request`] refuses, with the fields at
/// fault and their values.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// The interval is not `from < to` (or an end is not finite).
    #[error("`from` ({from}) must be finite and below `to` ({to})")]
    Order {
        /// The requested lower end.
        from: f64,
        /// The requested upper end.
        to: f64,
    },
    /// An end of the interval is not a valid value of the parameter.
    #[error("interval end: {error}")]
    End {
        /// Which end.
        end: End,
        /// The parameter.
        parameter: Parameter,
        /// Its value at that end.
        value: f64,
        /// Why the model with the parameter at that end is invalid.
        error: ParameterError,
    },
    /// The interval does not contain the model's value of the parameter
    /// (where the point is known): `end` is the end to move.
    #[error(
        "the interval [{from}, {to}] must contain the model's {} = {value}, where the point is known",
        parameter.name()
    )]
    Excludes {
        /// The end to move so that the interval contains the model's value.
        end: End,
        /// The requested lower end.
        from: f64,
        /// The requested upper end.
        to: f64,
        /// The parameter followed.
        parameter: Parameter,
        /// The model's value of the parameter.
        value: f64,
    },
    /// `step` is not a positive spacing.
    #[error("`step` ({step}) must be > 0 and give at most {MAX_POINTS} points over the interval")]
    Step {
        /// The requested spacing.
        step: f64,
        /// The requested lower end.
        from: f64,
        /// The requested upper end.
        to: f64,
    },
    /// `step` gives more than [`MAX_POINTS`] points over the interval.
    #[error("`step` ({step}) must be > 0 and give at most {MAX_POINTS} points over the interval")]
    TooManyPoints {
        /// The requested spacing.
        step: f64,
        /// The requested lower end.
        from: f64,
        /// The requested upper end.
        to: f64,
    },
}

impl RequestError {
    /// The smallest `step` that gives at most [`MAX_POINTS`] points over
    /// `[from, to]`.
    pub fn smallest_step(from: f64, to: f64) -> f64 {
        (to - from) / MAX_POINTS
    }
}

/// Most points a request may ask for over its interval (`(to - from) /
/// step`).
pub const MAX_POINTS: f64 = 400.0;
/// Points over the interval when a request gives no `step`.
pub const DEFAULT_POINTS: f64 = 20.0;

/// Smallest parameter step, as a fraction of the requested spacing.
const MIN_STEP_FRACTION: f64 = 1.0 / 512.0;
/// First parameter step, as a fraction of the requested spacing.
const FIRST_STEP_FRACTION: f64 = 1.0 / 64.0;
/// Apex speeds a locus is followed over (the atlas's default window).
const SPEED_WINDOW: (f64, f64) = (crate::atlas::ATLAS_SPEED_RANGE.0, crate::atlas::DEFAULT_MAX_SPEED);
/// Largest step in apex speed where the locus is followed in speed.
const SPEED_STEP: f64 = 0.05;
/// Most points on one side of a locus.
const MAX_LOCUS_POINTS: usize = 400;
/// Atlas orbits within this distance of a point are its neighbours.
const NEIGHBOURHOOD: f64 = 0.3;
/// Largest distance (22-number layout) between consecutive locus points.
const MAX_JUMP: f64 = 0.5;
/// Most points of one local continuation of the parent family.
const LOCAL_POINTS: usize = 14;

/// Checks a request against the model: a finite interval whose ends are
/// valid values of the parameter, `from < to`, containing the model's
/// value, and a positive `step` (default `(to - from) /`
/// [`DEFAULT_POINTS`]) giving at most [`MAX_POINTS`] points. Returns the
/// step. The rules are checked in this order.
pub fn check_request(model: &Model, request: &LocusRequest) -> Result<f64, RequestError> {
    let (from, to) = (request.from, request.to);
    if !from.is_finite() || !to.is_finite() {
        return Err(RequestError::Order { from, to });
    }
    for (end, value) in [(End::From, from), (End::To, to)] {
        request
            .parameter
            .set(&model.params, value)
            .validate()
            .map_err(|error| RequestError::End {
                end,
                parameter: request.parameter,
                value,
                error,
            })?;
    }
    if from >= to {
        return Err(RequestError::Order { from, to });
    }
    let value = request.parameter.get(&model.params);
    if value < from || value > to {
        return Err(RequestError::Excludes {
            end: if value < from { End::From } else { End::To },
            from,
            to,
            parameter: request.parameter,
            value,
        });
    }
    let step = request.step.unwrap_or((to - from) / DEFAULT_POINTS);
    if !step.is_finite() || step <= 0.0 {
        return Err(RequestError::Step { step, from, to });
    }
    if (to - from) / step > MAX_POINTS {
        return Err(RequestError::TooManyPoints { step, from, to });
    }
    Ok(step)
}

/// Follows the bifurcation point `request.label` of `atlas` (the atlas of
/// `model`) over the parameter interval.
pub fn follow(
    model: &Model,
    atlas: &Atlas,
    request: &LocusRequest,
    observer: &dyn Observer,
) -> Result<Vec<Locus>, LocusError> {
    let step = check_request(model, request)?;
    let bif = atlas
        .bifurcations
        .iter()
        .find(|b| b.label == request.label)
        .ok_or_else(|| LocusError::UnknownLabel {
            label: request.label.clone(),
            available: atlas
                .bifurcations
                .iter()
                .map(|b| b.label.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    let parent = &atlas.branches[bif.on_branch];
    // A over a parameter that keeps the model fore-aft symmetric stays a
    // branch point of pronking, and is followed as one; otherwise pronking
    // is gone and A is followed as the two left/right pitchforks.
    let keeps_pronking = model.params.is_fore_aft_symmetric()
        && !matches!(request.parameter, Parameter::ComFromHindHip | Parameter::StiffnessRatio);
    let breakings: Vec<Breaking> = if parent.subspace == Subspace::Pronking && !keeps_pronking {
        // A: the two left/right pitchforks of the bounding family.
        vec![
            Breaking {
                from: Subspace::Bounding,
                into: Subspace::FrontSync,
            },
            Breaking {
                from: Subspace::Bounding,
                into: Subspace::HindSync,
            },
        ]
    } else {
        vec![Breaking {
            from: parent.subspace,
            into: bif.into,
        }]
    };
    let start_value = request.parameter.get(&model.params);
    // Orbits of the atlas close to the point on the branches through it
    // (the two nearest on each): other starts for the first step. Where the
    // point is a singular orbit of its family (A, where PF and bounding
    // cross) the family of a nearby model comes in separate pieces, and
    // the point's continuations can lie on different ones.
    let distance = |o: &OrbitVector| (o.0 - bif.orbit.0).norm();
    let mut guesses = vec![bif.orbit];
    for b in std::iter::once(bif.on_branch).chain(bif.daughters.iter().copied()) {
        let mut near: Vec<OrbitVector> = atlas.branches[b]
            .orbits
            .iter()
            .map(|o| o.orbit)
            .filter(|o| (1e-3..NEIGHBOURHOOD).contains(&distance(o)))
            .collect();
        near.sort_by(|x, y| distance(x).total_cmp(&distance(y)));
        guesses.extend(near.into_iter().take(2));
    }
    // The first step each way, for each breaking: every continuation of
    // the point found there starts an arm of the curve.
    let first_steps: Vec<(Breaking, f64)> = breakings.iter().flat_map(|&b| [(b, 1.0), (b, -1.0)]).collect();
    let firsts: Vec<(f64, Vec<OrbitVector>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = first_steps
            .iter()
            .map(|&(breaking, sign)| {
                let guesses = &guesses;
                scope.spawn(move || {
                    let value = (start_value + sign * step * FIRST_STEP_FRACTION).clamp(request.from, request.to);
                    let found = parameter_model(model, request.parameter, value)
                        .map(|m| relocate_all(&m, breaking, guesses, &bif.orbit))
                        .unwrap_or_default();
                    (value, found)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or((start_value, Vec::new())))
            .collect()
    });
    observer.progress(&Progress {
        fraction: 0.05,
        current: format!("{}: first steps", request.label),
        orbits: 0,
    });
    // Arms: (index of the breaking, direction, first value and orbit).
    let mut arms: Vec<(usize, f64, f64, OrbitVector)> = Vec::new();
    for (k, ((_, sign), (value, found))) in first_steps.iter().zip(&firsts).enumerate() {
        for orbit in found {
            arms.push((k / 2, *sign, *value, *orbit));
        }
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let arm_count = arms.len().max(1);
    let results: Vec<Result<Arm, LocusError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = arms
            .iter()
            .map(|&(b, sign, value, orbit)| {
                let done = &done;
                let breaking = breakings[b];
                scope.spawn(move || {
                    let progress = |reached: f64| {
                        observer.progress(&Progress {
                            fraction: 0.05
                                + 0.95 * done.load(std::sync::atomic::Ordering::Relaxed) as f64 / arm_count as f64,
                            current: format!(
                                "{} ({}) at {} = {reached:.4}",
                                request.label,
                                breaking.into.name(),
                                request.parameter.symbol()
                            ),
                            orbits: 0,
                        });
                    };
                    let first = (value, orbit);
                    let before = (start_value, bif.orbit);
                    let out = sweep(
                        model,
                        request.parameter,
                        breaking,
                        first,
                        before,
                        (request.from, request.to),
                        sign * step,
                        &progress,
                        observer,
                    );
                    done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    out.map(|(mut points, end)| {
                        // The first step's model was built to find `orbit`.
                        if let Some(first_model) = parameter_model(model, request.parameter, value) {
                            points.insert(0, locus_point(&first_model, value, orbit));
                        }
                        (points, end)
                    })
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or(Err(LocusError::Cancelled)))
            .collect()
    });
    let mut per_breaking: Vec<Vec<Arm>> = breakings.iter().map(|_| Vec::new()).collect();
    for (&(b, ..), result) in arms.iter().zip(results) {
        per_breaking[b].push(result?);
    }
    let mut loci = Vec::new();
    for (b, mut arms) in per_breaking.into_iter().enumerate() {
        let breaking = breakings[b];
        let here = locus_point(model, start_value, bif.orbit);
        if arms.is_empty() {
            let ends = vec![format!(
                "no continuation of the point found next to {} = {start_value}",
                request.parameter.name()
            )];
            loci.push(Locus {
                label: request.label.clone(),
                breaking,
                parameter: request.parameter,
                points: vec![here],
                ends,
            });
            continue;
        }
        // Arms in pairs, each pair one curve through the point.
        while !arms.is_empty() {
            let (mut first, first_end) = arms.remove(0);
            let second = if arms.is_empty() { None } else { Some(arms.remove(0)) };
            first.reverse();
            let mut points = first;
            points.push(here.clone());
            let mut ends: Vec<String> = first_end.into_iter().collect();
            if let Some((rest, end)) = second {
                points.extend(rest);
                ends.extend(end);
            } else {
                // The one arm leaves on one side; nothing was found on the other.
                let other_side = if points.first().is_some_and(|p| p.value < start_value) {
                    "above"
                } else {
                    "below"
                };
                ends.push(format!(
                    "no continuation of the point {other_side} {} = {start_value}",
                    request.parameter.name()
                ));
            }
            // Start from the lower parameter value where the arms allow.
            if points.first().map(|p| p.value) > points.last().map(|p| p.value) {
                points.reverse();
                ends.reverse();
            }
            loci.push(Locus {
                label: request.label.clone(),
                breaking,
                parameter: request.parameter,
                points,
                ends,
            });
        }
    }
    Ok(loci)
}

fn parameter_model(model: &Model, parameter: Parameter, value: f64) -> Option<Model> {
    parameter.set(&model.params, value).build().ok()
}

fn locus_point(model: &Model, value: f64, orbit: OrbitVector) -> LocusPoint {
    let max_abs_residual = residual(model, orbit.as_array())
        .map(|r| max_abs(&r))
        .unwrap_or(f64::INFINITY);
    LocusPoint {
        value,
        speed: orbit.speed(),
        period: orbit.period(),
        orbit,
        max_abs_residual,
    }
}

/// One arm of a locus: its points after the starting point, in order,
/// and why it ends.
type Arm = (Vec<LocusPoint>, Option<String>);

/// How a sweep steps: in the parameter (the point is found again on the
/// family of each new model), or, where the locus stands nearly upright
/// in the parameter, in speed (the parameter value is found at which the
/// family's orbit of that speed is the point).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Parameter,
    Speed,
}

/// Sweeps from the start towards `target` (first in steps of `step`,
/// signed) and on along the curve while it stays inside the interval
/// `[from, to]`; returns the points past the start in order along the
/// curve and, if it stops, why.
#[allow(clippy::too_many_arguments)]
fn sweep(
    model: &Model,
    parameter: Parameter,
    breaking: Breaking,
    first: (f64, OrbitVector),
    before: (f64, OrbitVector),
    (from, to): (f64, f64),
    step: f64,
    progress: &dyn Fn(f64),
    observer: &dyn Observer,
) -> Result<Arm, LocusError> {
    let mut out: Vec<LocusPoint> = Vec::new();
    let (mut value, mut orbit) = first;
    let mut previous: Option<(f64, OrbitVector)> = Some(before);
    let mut mode = Mode::Parameter;
    // Signed step in the parameter: the first step was short (the point
    // may be a singular orbit of its family: at A the unfolded family
    // passes at a distance of order the square root of the step); steps
    // double back to `|step|` on every success and halve on a failure.
    let mut h = StepControl {
        step: 2.0 * step * FIRST_STEP_FRACTION,
        min: step.abs() * MIN_STEP_FRACTION,
        max: step.abs(),
        grow: 2.0,
        shrink: 0.5,
    };
    // Signed step in speed (speed mode, which sets its first step): grows
    // by 1.5 to SPEED_STEP, halves on a failure.
    let mut hv = StepControl {
        step: 0.0,
        min: SPEED_STEP * MIN_STEP_FRACTION,
        max: SPEED_STEP,
        grow: 1.5,
        shrink: 0.5,
    };
    let inside = |v: f64| v >= from - 1e-12 && v <= to + 1e-12;
    while out.len() < MAX_LOCUS_POINTS {
        if observer.cancelled() {
            return Err(LocusError::Cancelled);
        }
        let found = match mode {
            Mode::Parameter => {
                let h = h.step;
                let bound = if h > 0.0 { to } else { from };
                if (bound - value) * h.signum() <= 1e-12 {
                    return Ok((
                        out,
                        Some(format!(
                            "reaches the end of the interval, {} = {bound}",
                            parameter.name()
                        )),
                    ));
                }
                let next = if (bound - (value + h)) * h.signum() < 0.0 {
                    bound
                } else {
                    value + h
                };
                let Ok(next_model) = parameter.set(&model.params, next).build() else {
                    return Ok((out, Some(format!("{} = {next} is not a valid model", parameter.name()))));
                };
                // Secant predictor along the curve (the ratio first: `scale`
                // is the rise, 1 the run).
                let mut guess = orbit;
                if let Some((v_prev, o_prev)) = previous {
                    let scale = (next - value) / (value - v_prev);
                    if scale.is_finite() && scale.abs() < 4.0 {
                        guess = OrbitVector(secant(&o_prev.0, &orbit.0, scale, 1.0));
                    }
                }
                relocate_all(&next_model, breaking, &[guess], &orbit)
                    .first()
                    .map(|&o| (next, o))
            }
            Mode::Speed => {
                let target_speed = orbit.speed() + hv.step;
                at_speed(
                    model,
                    parameter,
                    breaking,
                    &orbit,
                    value,
                    previous.map(|p| p.0),
                    target_speed,
                )
                .filter(|&(v, _)| inside(v))
            }
        };
        match found {
            Some((next, next_orbit)) => {
                let Some(next_model) = parameter_model(model, parameter, next) else {
                    return Ok((out, Some(format!("{} = {next} is not a valid model", parameter.name()))));
                };
                let p = locus_point(&next_model, next, next_orbit);
                if p.max_abs_residual > 1e-9 {
                    return Ok((
                        out,
                        Some(format!("the point at {} = {next} did not converge", parameter.name())),
                    ));
                }
                if !(SPEED_WINDOW.0..=SPEED_WINDOW.1).contains(&next_orbit.speed()) {
                    let reason = format!(
                        "leaves the speed window [{}, {}] near {} = {next:.5}",
                        SPEED_WINDOW.0,
                        SPEED_WINDOW.1,
                        parameter.name()
                    );
                    return Ok((out, Some(reason)));
                }
                let (dv, ds) = (next - value, next_orbit.speed() - orbit.speed());
                previous = Some((value, orbit));
                value = next;
                orbit = next_orbit;
                out.push(p);
                progress(value);
                // The slope decides the mode: speed steps where the speed
                // moves much faster than the parameter (scaled to `step`
                // against SPEED_STEP), parameter steps otherwise.
                let upright = ds.abs() * step.abs() > 2.0 * dv.abs() * SPEED_STEP;
                match mode {
                    Mode::Parameter => {
                        h.accept(true);
                        if upright {
                            mode = Mode::Speed;
                            hv.restart(SPEED_STEP * ds.signum());
                        }
                    }
                    Mode::Speed => {
                        hv.accept(true);
                        if !upright {
                            mode = Mode::Parameter;
                            h.restart(step.abs() * FIRST_STEP_FRACTION * dv.signum());
                        }
                    }
                }
            }
            None => {
                let shrunk = match mode {
                    Mode::Parameter => h.reject(),
                    Mode::Speed => hv.reject(),
                };
                if shrunk.is_err() {
                    if mode == Mode::Speed && !inside(value + (value - previous.map_or(value, |p| p.0)) * 2.0) {
                        return Ok((
                            out,
                            Some(format!("leaves the interval near {} = {value:.5}", parameter.name())),
                        ));
                    }
                    // In speed mode the orbit of the next speed could not be
                    // found on models near this one: the family itself turns
                    // in speed here, and the point with it.
                    let why = match mode {
                        Mode::Parameter => "the point was not found again past it",
                        Mode::Speed => {
                            "the point meets a turning point in speed of its family and was not followed past it"
                        }
                    };
                    let reason = format!(
                        "ends at {} = {value:.5}, speed {:.4}: {why}",
                        parameter.name(),
                        orbit.speed()
                    );
                    return Ok((out, Some(reason)));
                }
            }
        }
    }
    Ok((out, Some(format!("stopped after {MAX_LOCUS_POINTS} points"))))
}

/// The point on the curve at apex speed `speed`: the parameter value at
/// which the family's orbit of that speed has the test function of
/// `breaking` zero, by secant iteration from `value` (the last point,
/// `orbit`) and the one before it.
#[allow(clippy::too_many_arguments)]
fn at_speed(
    model: &Model,
    parameter: Parameter,
    breaking: Breaking,
    orbit: &OrbitVector,
    value: f64,
    previous_value: Option<f64>,
    speed: f64,
) -> Option<(f64, OrbitVector)> {
    let subspace = breaking.from;
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let mut guess = *orbit;
    // A bordered test (pronking into bounding) has a sign only up to the
    // orientation of the tangent and the left null vector: keep both
    // oriented by continuity over the evaluations, so that the secant
    // compares like with like.
    let mut tangent = DVector::from_element(ORBIT_DIM, 0.0);
    let mut left: Option<DVector<f64>> = None;
    let mut evaluate = |v: f64, guess: &mut OrbitVector| -> Option<f64> {
        let m = parameter.set(&model.params, v).build().ok()?;
        let c = corrector.correct(&m, guess, &Constraint::Speed(speed)).ok()?;
        *guess = c.orbit;
        let p = point(&m, subspace, c.orbit, &tangent).ok()?;
        let test = test_at(breaking, &p, left.as_ref());
        tangent = p.tangent;
        left = test.left.or(left.take());
        Some(test.value)
    };
    let delta = previous_value.map_or(1e-4, |p| (value - p).abs().clamp(1e-7, 1e-3));
    let (mut v0, mut v1) = (value, value + delta);
    let mut g0 = evaluate(v0, &mut guess)?;
    let mut g1 = evaluate(v1, &mut guess)?;
    for _ in 0..30 {
        if (v1 - v0).abs() < 1e-11 || g1 == 0.0 {
            return Some((v1, guess));
        }
        let v2 = v1 - g1 * (v1 - v0) / (g1 - g0);
        if !v2.is_finite() || (v2 - value).abs() > 50.0 * delta.max(1e-3) {
            return None;
        }
        let g2 = evaluate(v2, &mut guess)?;
        (v0, g0, v1, g1) = (v1, g1, v2, g2);
    }
    None
}

/// The bifurcation points of `breaking` on the family of `model` near
/// `last` (the point on the previous model), nearest first: from each
/// guess the orbit is corrected onto the family, the family continued a
/// short way each side and scanned.
fn relocate_all(model: &Model, breaking: Breaking, guesses: &[OrbitVector], last: &OrbitVector) -> Vec<OrbitVector> {
    let distance = |o: &OrbitVector| (o.0 - last.0).norm();
    let mut found: Vec<OrbitVector> = Vec::new();
    for guess in guesses {
        for located in relocate(model, breaking, guess) {
            // A point far from the last one is another point of the same
            // kind: the step was too long to tell.
            let o = located.orbit;
            let new = found.iter().all(|f| (f.0 - o.0).norm() > 1e-3);
            if distance(&o) < MAX_JUMP && new {
                found.push(o);
            }
        }
    }
    found.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
    found
}

/// The bifurcation points of `breaking` on the family of `model` through
/// the orbit that `guess` corrects to, a short way each side.
fn relocate(model: &Model, breaking: Breaking, guess: &OrbitVector) -> Vec<Located> {
    let subspace = breaking.from;
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let Ok(landed) = corrector.correct(model, guess, &Constraint::None) else {
        return Vec::new();
    };
    let landed = landed.orbit;
    // The family through the landed orbit, a short way each side.
    let speed = landed.speed();
    let settings = Settings {
        initial_step: 0.01,
        max_step: 0.05,
        min_speed: (speed - 0.5).max(-0.1),
        max_speed: speed + 0.5,
        max_points: LOCAL_POINTS,
        adaptation: None,
        ..Settings::default()
    };
    let Ok(first) = point(model, subspace, landed, &DVector::from_element(ORBIT_DIM, 0.0)) else {
        return Vec::new();
    };
    let silent = crate::observe::Silent;
    let forward = continue_branch(model, subspace, landed, &first.tangent, None, &settings, &silent);
    let backward = continue_branch(model, subspace, landed, &(-&first.tangent), None, &settings, &silent);
    // One polyline through the landed orbit, backward part reversed.
    let mut points: Vec<_> = backward.points.into_iter().skip(1).rev().collect();
    for p in &mut points {
        p.tangent = -&p.tangent;
    }
    points.extend(forward.points);
    if points.len() < 2 {
        return Vec::new();
    }
    // A short family (LOCAL_POINTS each side): not worth a stop check;
    // the locus checks its observer between parameter steps.
    scan_for(model, subspace, &points, &[breaking], 0..points.len(), 1e-6, &|| false)
}
