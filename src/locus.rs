//! Two-parameter view: one bifurcation point of the atlas followed as a
//! model parameter varies (its locus), giving the curve of its speed.
//!
//! The locus is swept in the parameter: at each new parameter value the
//! last point's orbit is corrected onto the parent family of the new model
//! (in the parent's symmetry subspace, minimum-norm Gauss-Newton), the
//! family is continued a short way in both directions, and the point is
//! located again by the sign change of its test function
//! ([`crate::bifurcation::scan_for`]); the located point nearest the last
//! one continues the locus. Steps that fail are halved; where they cannot
//! be made smaller the locus ends and says why (the point has left the
//! family, typically at a fold of the family).
//!
//! Point A (pronking into bounding) needs care: pronking, and so A as a
//! branch point of pronking, exists only on fore-aft symmetric models
//! (`lb = 0.5`, `kr = 1`); elsewhere the crossing of PF and the bounding
//! branch unfolds. What persists is what else happens at A: the left/right
//! symmetry of each leg pair breaks there (MODEL.md §4: the half-bounding
//! branches join PF at A), and left/right symmetry is exact on every
//! model. So A is followed as the two pitchforks of the bounding family at
//! which the hind pair (HG/HE join) and the front pair (FG/FE join) split;
//! at `lb = 0.5` both are A itself.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::atlas::Atlas;
use crate::bifurcation::{scan_for, Breaking, Located};
use crate::continuation::{continue_branch, point, Observer, Progress, Settings};
use crate::gait::Subspace;
use crate::model::{Model, ModelParams};
use crate::orbit::layout::ORBIT_DIM;
use crate::orbit::stride::{max_abs, residual};
use crate::orbit::{Constraint, Corrector, OrbitVector};

/// A model parameter a locus can be followed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    #[serde(alias = "k")]
    LegStiffness,
    #[serde(alias = "ks")]
    SwingStiffness,
    #[serde(alias = "J")]
    PitchInertia,
    #[serde(alias = "l")]
    LegLength,
    #[serde(alias = "lb")]
    ComFromHindHip,
    #[serde(alias = "kr")]
    StiffnessRatio,
}

impl Parameter {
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
                    Parameter::ALL.iter().map(|p| format!("{} ({})", p.name(), p.symbol())).collect::<Vec<_>>().join(", ")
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
    pub parameter: Parameter,
    /// The interval of the parameter; it must contain the model's value.
    pub from: f64,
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
    pub period: f64,
    pub orbit: OrbitVector,
    pub max_abs_residual: f64,
}

/// The curve of one bifurcation point over the parameter.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Locus {
    pub label: String,
    /// The symmetry breaking followed (for A, one of the two pitchforks).
    pub breaking: Breaking,
    pub parameter: Parameter,
    /// Points in increasing parameter value.
    pub points: Vec<LocusPoint>,
    /// Why the locus stops short of either end of the interval, if it does.
    pub ends: Vec<String>,
}

/// Why a locus could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LocusError {
    #[error("the atlas of this model has no bifurcation point labelled `{label}`; it has {available}")]
    UnknownLabel { label: String, available: String },
    #[error("{0}")]
    Interval(String),
    #[error("cancelled")]
    Cancelled,
}

/// Smallest parameter step, as a fraction of the requested spacing.
const MIN_STEP_FRACTION: f64 = 1.0 / 512.0;
/// First parameter step, as a fraction of the requested spacing.
const FIRST_STEP_FRACTION: f64 = 1.0 / 64.0;
/// Atlas orbits within this distance of a point are its neighbours.
const NEIGHBOURHOOD: f64 = 0.3;
/// Largest distance (22-number layout) between consecutive locus points.
const MAX_JUMP: f64 = 0.5;
/// Most points of one local continuation of the parent family.
const LOCAL_POINTS: usize = 14;

/// Checks a request against the model: a finite interval inside the
/// parameter's valid range, containing the model's value.
pub fn check_request(model: &Model, request: &LocusRequest) -> Result<f64, LocusError> {
    let (from, to) = (request.from, request.to);
    let name = request.parameter.name();
    if !from.is_finite() || !to.is_finite() || from >= to {
        return Err(LocusError::Interval(format!("`from` ({from}) must be finite and below `to` ({to})")));
    }
    for end in [from, to] {
        request.parameter.set(&model.params, end).validate().map_err(|e| LocusError::Interval(format!("interval end: {e}")))?;
    }
    let value = request.parameter.get(&model.params);
    if value < from || value > to {
        return Err(LocusError::Interval(format!(
            "the interval [{from}, {to}] must contain the model's {name} = {value}, where the point is known"
        )));
    }
    let step = request.step.unwrap_or((to - from) / 20.0);
    if !step.is_finite() || step <= 0.0 || (to - from) / step > 400.0 {
        return Err(LocusError::Interval(format!("`step` ({step}) must be > 0 and give at most 400 points over the interval")));
    }
    Ok(step)
}

/// Follows the bifurcation point `request.label` of `atlas` (the atlas of
/// `model`) over the parameter interval.
pub fn follow(model: &Model, atlas: &Atlas, request: &LocusRequest, observer: &dyn Observer) -> Result<Vec<Locus>, LocusError> {
    let step = check_request(model, request)?;
    let bif = atlas.bifurcations.iter().find(|b| b.label == request.label).ok_or_else(|| LocusError::UnknownLabel {
        label: request.label.clone(),
        available: atlas.bifurcations.iter().map(|b| b.label.as_str()).collect::<Vec<_>>().join(", "),
    })?;
    let parent = &atlas.branches[bif.on_branch];
    let breakings: Vec<Breaking> = if parent.subspace == Subspace::Pronking {
        // A: the two left/right pitchforks of the bounding family.
        vec![
            Breaking { from: Subspace::Bounding, into: Subspace::FrontSync },
            Breaking { from: Subspace::Bounding, into: Subspace::HindSync },
        ]
    } else {
        vec![Breaking { from: parent.subspace, into: bif.into }]
    };
    let start_value = request.parameter.get(&model.params);
    // Orbits of the atlas close to the point on the branches through it:
    // other starts for the first step, where the point itself is a
    // singular orbit of the family (A, where PF and bounding cross).
    let distance = |o: &OrbitVector| (0..ORBIT_DIM).map(|i| (o.0[i] - bif.orbit.0[i]).powi(2)).sum::<f64>().sqrt();
    let mut neighbours: Vec<OrbitVector> = std::iter::once(bif.on_branch)
        .chain(bif.daughters.iter().copied())
        .flat_map(|b| atlas.branches[b].orbits.iter().map(|o| o.orbit))
        .filter(|o| (1e-3..NEIGHBOURHOOD).contains(&distance(o)))
        .collect();
    neighbours.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
    // Every (breaking, direction) sweep is independent: run them on
    // threads of their own, with progress as the mean of their fractions.
    let sweeps: Vec<(Breaking, f64, f64)> =
        breakings.iter().flat_map(|&b| [(b, request.to, 1.0), (b, request.from, -1.0)]).collect();
    let fractions: Vec<std::sync::Mutex<f64>> = sweeps.iter().map(|_| std::sync::Mutex::new(0.0)).collect();
    let start = Start { orbit: bif.orbit, value: start_value, neighbours: &neighbours };
    let results: Vec<Result<(Vec<LocusPoint>, Option<String>), LocusError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = sweeps
            .iter()
            .enumerate()
            .map(|(i, &(breaking, target, sign))| {
                let (fractions, start) = (&fractions, &start);
                scope.spawn(move || {
                    let progress = |reached: f64| {
                        let own = ((reached - start_value) / (target - start_value)).clamp(0.0, 1.0);
                        *fractions[i].lock().unwrap_or_else(|e| e.into_inner()) = own;
                        let total: f64 = fractions.iter().map(|f| *f.lock().unwrap_or_else(|e| e.into_inner())).sum();
                        observer.progress(&Progress {
                            fraction: total / fractions.len() as f64,
                            current: format!("{} ({}) at {} = {reached:.4}", request.label, breaking.into.name(), request.parameter.symbol()),
                            orbits: 0,
                        });
                    };
                    sweep(model, request.parameter, breaking, start, target, sign * step, &progress, observer)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or(Err(LocusError::Cancelled))).collect()
    });
    let mut results = results.into_iter();
    let mut loci = Vec::new();
    for &breaking in &breakings {
        let (up, up_end) = results.next().expect("one result per sweep")?;
        let (mut down, down_end) = results.next().expect("one result per sweep")?;
        down.reverse();
        let mut points = down;
        points.push(locus_point(model, start_value, bif.orbit));
        points.extend(up);
        let ends = [down_end, up_end].into_iter().flatten().collect();
        loci.push(Locus { label: request.label.clone(), breaking, parameter: request.parameter, points, ends });
    }
    Ok(loci)
}

fn locus_point(model: &Model, value: f64, orbit: OrbitVector) -> LocusPoint {
    let max_abs_residual = residual(model, &orbit.0).map(|r| max_abs(&r)).unwrap_or(f64::INFINITY);
    LocusPoint { value, speed: orbit.speed(), period: orbit.period(), orbit, max_abs_residual }
}

/// Where a sweep starts: the point on the model, and orbits near it to
/// start the first step from if the point itself does not do.
struct Start<'a> {
    orbit: OrbitVector,
    value: f64,
    neighbours: &'a [OrbitVector],
}

/// Sweeps from the start to `target` in steps of `step` (signed); returns
/// the points past the start and, if it stops short, why.
#[allow(clippy::too_many_arguments)]
fn sweep(
    model: &Model,
    parameter: Parameter,
    breaking: Breaking,
    start: &Start<'_>,
    target: f64,
    step: f64,
    progress: &dyn Fn(f64),
    observer: &dyn Observer,
) -> Result<(Vec<LocusPoint>, Option<String>), LocusError> {
    let mut out = Vec::new();
    let (mut value, mut orbit) = (start.value, start.orbit);
    let mut previous: Option<(f64, OrbitVector)> = None;
    // The first step is short: the point may be a singular orbit of its
    // family (at A the unfolded family passes at a distance of order the
    // square root of the step); later steps grow back to `step`.
    let mut h = step * FIRST_STEP_FRACTION;
    while (target - value) * step.signum() > 1e-12 {
        if observer.cancelled() {
            return Err(LocusError::Cancelled);
        }
        let next = if (target - (value + h)) * step.signum() < 0.0 { target } else { value + h };
        let params = parameter.set(&model.params, next);
        let Ok(next_model) = params.build() else {
            return Ok((out, Some(format!("{} = {next} is not a valid model", parameter.name()))));
        };
        // Secant predictor in the parameter.
        let mut guess = orbit;
        if let Some((v_prev, o_prev)) = previous {
            let scale = (next - value) / (value - v_prev);
            for i in 0..ORBIT_DIM {
                guess.0[i] += (orbit.0[i] - o_prev.0[i]) * scale;
            }
        }
        let mut found = relocate(&next_model, breaking, &guess, &orbit);
        if found.is_none() && out.is_empty() {
            found = start.neighbours.iter().find_map(|n| relocate(&next_model, breaking, n, &orbit));
        }
        match found {
            Some(found) => {
                let p = locus_point(&next_model, next, found.orbit);
                if p.max_abs_residual > 1e-9 {
                    return Ok((out, Some(format!("the point at {} = {next} did not converge", parameter.name()))));
                }
                previous = Some((value, orbit));
                value = next;
                orbit = found.orbit;
                out.push(p);
                progress(value);
                h = (h * 2.0).abs().min(step.abs()) * step.signum();
            }
            None => {
                h *= 0.5;
                if h.abs() < step.abs() * MIN_STEP_FRACTION {
                    // Speed racing while the parameter stalls: the locus
                    // turns back in the parameter (two such points meet
                    // and vanish); past it there is no such point nearby.
                    let turning = previous.is_some_and(|(v_prev, o_prev)| {
                        (orbit.speed() - o_prev.speed()).abs() > 50.0 * (value - v_prev).abs()
                    });
                    let what = if turning { "the locus turns back in the parameter (a fold)" } else { "the point was not found again past it" };
                    let reason = format!(
                        "ends at {} = {value:.5}, speed {:.4}: {what}",
                        parameter.name(),
                        orbit.speed()
                    );
                    return Ok((out, Some(reason)));
                }
            }
        }
    }
    Ok((out, None))
}

/// The bifurcation point of `breaking` on the family of `model` nearest
/// `last` (the point on the previous model), starting from `guess`.
fn relocate(model: &Model, breaking: Breaking, guess: &OrbitVector, last: &OrbitVector) -> Option<Located> {
    let subspace = breaking.from;
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let landed = corrector.correct(model, guess, &Constraint::None).ok()?.orbit;
    // The family through the landed orbit, a short way each side.
    let speed = landed.speed();
    let settings = Settings {
        initial_step: 0.01,
        max_step: 0.05,
        min_speed: (speed - 0.5).max(-0.1),
        max_speed: speed + 0.5,
        max_points: LOCAL_POINTS,
        ..Settings::default()
    };
    let first = point(model, subspace, landed, &DVector::from_element(ORBIT_DIM, 0.0)).ok()?;
    let silent = crate::continuation::Silent;
    let forward = continue_branch(model, subspace, landed, &first.tangent, None, &settings, &silent);
    let backward = continue_branch(model, subspace, landed, &(-&first.tangent), None, &settings, &silent);
    // One polyline through the landed orbit, backward part reversed.
    let mut points: Vec<_> = backward.points.into_iter().skip(1).rev().collect();
    for p in &mut points {
        p.tangent = -&p.tangent;
    }
    points.extend(forward.points);
    if points.len() < 2 {
        return None;
    }
    let distance = |o: &OrbitVector| (0..ORBIT_DIM).map(|i| (o.0[i] - last.0[i]).powi(2)).sum::<f64>().sqrt();
    let found = scan_for(model, subspace, &points, &[breaking], 0..points.len(), 1e-6);
    // A point far from the last one is another point of the same kind:
    // the step was too long to tell.
    found.into_iter().filter(|l| distance(&l.orbit) < MAX_JUMP).min_by(|a, b| distance(&a.orbit).total_cmp(&distance(&b.orbit)))
}
