//! Design for a gait: the model nearest to the user's on which gait G
//! exists at apex speed V, changing only the parameters the user frees,
//! within their bounds (issue #16).
//!
//! Method. If G exists at V on the user's model, that model is the answer.
//! Otherwise the end of G's speed interval that V lies beyond (the nearest
//! interval's lower end if V is below it, its upper end if above) has to
//! move past V. Its exact sensitivities ([`crate::sensitivity`]) give the
//! first-order nearest change: with each free parameter scaled by its
//! value (relative change; by its bound interval where the value is 0),
//! the least-norm step that moves the end by `V - v_end` lies along the
//! end's gradient. The design is searched on that line, clamped to the
//! bounds (a parameter that reaches its bound stays there while the
//! others go on): a bracket is found by doubling the step (each trial a
//! targeted atlas, as [`crate::solve`] computes it), and the crossing
//! where the end passes V is located by regula falsi (Illinois) on the
//! end's speed, to [`CROSSING_TOLERANCE`] in the line's parameter. The end
//! may change kind on the way (a fold that runs into the admissibility
//! boundary): the search only needs its speed. The answer is the design on
//! the side where G exists, verified by a plain [`crate::solve`] at V on
//! it. With one free parameter it is the nearest design exactly (the
//! crossing on that parameter's line); with several, the nearest to first
//! order at the user's model.
//!
//! If the end cannot be differentiated there (a branch that ends for
//! another reason than a fold, a switch, a bifurcation point or an
//! admissibility boundary), the line is the one toward the bound of each free
//! parameter that the user's design is farthest from, relative to its
//! interval, and said so. Where G does not exist at V even at the end of
//! the line, the answer is that no design within the bounds has it, with
//! the best reached (the end's speed there) and the bounds that stopped
//! the line.
//!
//! With a stability objective ([`Objective::Stable`], [`Objective::SmallestSpectralRadius`])
//! the search goes on from that nearest design with G at V over the
//! designs that keep it (the private module `stability`, whose doc
//! gives the method; [`Objective`]).

use serde::{Deserialize, Serialize};

use crate::atlas::{self, Atlas, AtlasOptions, BranchOrbit};
use crate::front::{scope_of, speed_window};
use crate::gait::Gait;
use crate::locus::Parameter;
use crate::model::ModelParams;
use crate::observe::{Observer, Progress, Silent, Stage};
use crate::sensitivity::interval_ends;

mod stability;
pub use stability::{Objective, BOUNDARY_TOLERANCE};

/// The crossing is located to this width of the line's parameter
/// (relative to the line's length).
pub const CROSSING_TOLERANCE: f64 = 1e-6;

/// Most atlases one design computes (bracket and crossing).
pub const MAX_EVALUATIONS: usize = 64;

/// The largest change of a free parameter between two atlases of the
/// search, relative to its scale.
pub const MAX_RELATIVE_STEP: f64 = 0.2;

/// One point of the search line.
struct Evaluation {
    /// How far V is past the end (negative: inside G's interval).
    gap: f64,
    /// The end's speed, where V is outside.
    end: Option<f64>,
    /// d gap / d tau, where the end can be differentiated.
    rate: Option<f64>,
}

/// A parameter the design may change, and its bounds (model units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Free {
    /// The parameter.
    pub parameter: Parameter,
    /// Lowest value allowed.
    pub min: f64,
    /// Highest value allowed.
    pub max: f64,
}

/// What to design for.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DesignRequest {
    /// The user's model.
    pub params: ModelParams,
    /// The gait wanted.
    pub gait: Gait,
    /// At this apex speed (model units).
    pub speed: f64,
    /// The parameters that may change, with their bounds.
    pub free: Vec<Free>,
    /// How far inside G's interval V must be on the design (model speed
    /// units; 0: the nearest design, at the interval's end where that
    /// end moves continuously).
    #[serde(default)]
    pub min_margin: f64,
    /// What to optimise besides existing: the nearest design (default),
    /// the nearest stable one, or the smallest spectral radius.
    #[serde(default)]
    pub objective: Objective,
}

/// A request the design refuses, naming the field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{field}` {problem}")]
pub struct DesignRequestError {
    /// The field at fault (`free`, `free.pitch_inertia`, `speed`, ...).
    pub field: String,
    /// What is wrong with it, and what is allowed.
    pub problem: String,
}

/// Why a design could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The request is refused.
    #[error(transparent)]
    Request(#[from] DesignRequestError),
    /// An atlas failed or was cancelled.
    #[error(transparent)]
    Atlas(#[from] crate::atlas::AtlasError),
    /// The verifying solve failed.
    #[error(transparent)]
    Solve(#[from] crate::front::Error),
}

/// The change of one free parameter.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Change {
    /// The parameter.
    pub parameter: Parameter,
    /// The user's value.
    pub from: f64,
    /// The design's value.
    pub to: f64,
    /// Whether it ended at one of its bounds.
    pub at_bound: bool,
}

/// The end of G's interval the design moved, as it was on the user's model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MovedEnd {
    /// The lower end of its interval (else the upper).
    pub lower: bool,
    /// Its speed on the user's model.
    pub speed: f64,
    /// What it was ([`crate::sensitivity::EndKind`], as JSON).
    pub kind: serde_json::Value,
    /// `d speed / d parameter` for the free parameters there, where known.
    pub derivatives: Vec<(Parameter, Option<f64>)>,
}

/// A design on which G exists at V.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Design {
    /// The design's parameters.
    pub params: ModelParams,
    /// Each free parameter's change.
    pub changes: Vec<Change>,
    /// The orbit of G at V on the design, from a plain solve.
    pub orbit: BranchOrbit,
    /// G's speed interval on the design that contains V.
    pub interval: (f64, f64),
    /// How far V is from the interval's nearer end.
    pub margin: f64,
    /// The relative change (the norm the design is nearest in): the
    /// Euclidean norm of each free parameter's change over its scale.
    pub relative_change: f64,
}

/// No design within the bounds has G at V.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NoDesign {
    /// Why, in words, naming the bound(s) that stopped the search.
    pub reason: String,
    /// The bounds reached: each free parameter at its bound at the end of the line.
    pub bounds_reached: Vec<(Parameter, f64)>,
    /// The best design reached (the end of the line).
    pub best: ModelParams,
    /// The speed of the end that had to pass V, there (`None`: G has no
    /// interval there at all, or the search was for stability).
    pub best_end_speed: Option<f64>,
    /// With [`Objective::Stable`]: the smallest spectral radius of the
    /// designs tried.
    #[serde(default)]
    pub best_spectral_radius: Option<f64>,
}

/// The answer to a design request.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "outcome")]
pub enum DesignOutcome {
    /// G exists at V on the user's model already: no change.
    AlreadyThere(Box<Design>),
    /// The design found.
    Found {
        /// The design.
        design: Box<Design>,
        /// The end that was moved past V.
        moved: MovedEnd,
        /// How the search line was chosen.
        direction: String,
        /// Atlases computed.
        evaluations: usize,
    },
    /// The design found for a stability objective.
    Stabilised {
        /// The design.
        design: Box<Design>,
        /// The objective it meets.
        objective: Objective,
        /// The nearest design with G at V, where the search started.
        start: ModelParams,
        /// The spectral radius of G's orbit at V there.
        start_spectral_radius: Option<f64>,
        /// How the search went.
        search: String,
        /// Atlases computed.
        evaluations: usize,
    },
    /// None within the bounds.
    None {
        /// What was reached.
        none: Box<NoDesign>,
        /// The end that had to move, on the user's model.
        moved: Option<MovedEnd>,
        /// Atlases computed.
        evaluations: usize,
    },
}

/// The speed and least margin of a request that G's interval must cover
/// the speeds `[lo, hi]`: their middle, and half their width. An interval
/// holds the middle at least half the width inside from both its ends
/// exactly when it covers `[lo, hi]`, so such a request is a
/// [`DesignRequest`] with this `speed` and `min_margin` (or a larger one).
pub fn covering(lo: f64, hi: f64) -> (f64, f64) {
    (0.5 * (lo + hi), 0.5 * (hi - lo))
}

/// Checks the request: a valid model, a speed in range, at least one free
/// parameter, each named once, with `min <= value <= max` and valid models
/// at both bounds.
pub fn check(request: &DesignRequest) -> Result<(), DesignError> {
    request.params.validate().map_err(|e| DesignRequestError {
        field: format!("model.{}", e.field),
        problem: format!("= {:?} is out of range: must be {}", e.value, e.allowed),
    })?;
    let (lo, hi) = atlas::SOLVE_SPEED_RANGE;
    if !(request.speed >= lo && request.speed <= hi) {
        return Err(DesignRequestError {
            field: "speed".into(),
            problem: format!(
                "= {:?} is out of range: must be finite and in [{lo}, {hi}]",
                request.speed
            ),
        }
        .into());
    }
    if !(request.min_margin >= 0.0 && request.min_margin.is_finite()) {
        return Err(DesignRequestError {
            field: "min_margin".into(),
            problem: format!("= {:?} is out of range: must be finite and >= 0", request.min_margin),
        }
        .into());
    }
    if request.free.is_empty() {
        return Err(DesignRequestError {
            field: "free".into(),
            problem: "is empty: name at least one parameter the design may change, with its bounds".into(),
        }
        .into());
    }
    for (i, f) in request.free.iter().enumerate() {
        let field = format!("free.{}", f.parameter.name());
        if request.free[..i].iter().any(|g| g.parameter == f.parameter) {
            return Err(DesignRequestError {
                field,
                problem: "is given twice".into(),
            }
            .into());
        }
        let value = f.parameter.get(&request.params);
        if !(f.min.is_finite() && f.max.is_finite() && f.min <= value && value <= f.max) {
            return Err(DesignRequestError {
                field,
                problem: format!(
                    "= [{:?}, {:?}] must be finite bounds [min, max] around the model's value {value:?}",
                    f.min, f.max
                ),
            }
            .into());
        }
        for bound in [f.min, f.max] {
            if let Err(e) = f.parameter.set(&request.params, bound).validate() {
                return Err(DesignRequestError {
                    field,
                    problem: format!(
                        "has a bound {bound:?} that makes the model invalid: `{}` must be {}",
                        e.field, e.allowed
                    ),
                }
                .into());
            }
        }
    }
    Ok(())
}

/// The scale a free parameter's change is measured in: its value, or its
/// bound interval where the value is 0.
fn scale(f: &Free, value: f64) -> f64 {
    if value.abs() > 0.0 {
        value.abs()
    } else {
        (f.max - f.min).max(f64::MIN_POSITIVE)
    }
}

/// The targeted atlas [`crate::solve`] computes for G at V.
fn targeted_atlas(params: &ModelParams, gait: Gait, speed: f64, observer: &dyn Observer) -> Result<Atlas, DesignError> {
    let model = params.build().map_err(|e| DesignRequestError {
        field: format!("model.{}", e.field),
        problem: e.to_string(),
    })?;
    let options = AtlasOptions {
        max_speed: speed_window(speed),
        scope: scope_of(gait),
        ..AtlasOptions::default()
    };
    Ok(atlas::compute(&model, &options, observer)?)
}

/// Where V stands against G's intervals on an atlas.
enum Standing {
    /// Inside this interval.
    Inside((f64, f64)),
    /// Beyond the end at this speed of the nearest interval (`lower`: V is
    /// below that interval).
    Beyond { end: f64, lower: bool },
    /// G has no interval.
    Absent,
}

fn standing(atlas: &Atlas, gait: Gait, speed: f64) -> Standing {
    let intervals = atlas.intervals(gait);
    if let Some(&i) = intervals.iter().find(|(a, b)| *a <= speed && speed <= *b) {
        return Standing::Inside(i);
    }
    let nearest = intervals
        .iter()
        .map(|&(a, b)| {
            if speed < a {
                (a - speed, a, true)
            } else {
                (speed - b, b, false)
            }
        })
        .min_by(|x, y| x.0.total_cmp(&y.0));
    match nearest {
        Some((_, end, lower)) => Standing::Beyond { end, lower },
        None => Standing::Absent,
    }
}

/// The search: the request, the end that has to pass V, and the count
/// of atlases computed.
struct Search<'a> {
    request: &'a DesignRequest,
    /// V is below the end's interval (its lower end has to pass below V).
    lower: bool,
    /// Each free parameter's scale ([`scale`]).
    scales: Vec<f64>,
    observer: &'a dyn Observer,
    evaluations: std::cell::Cell<usize>,
}

/// How one search line ended.
enum Line {
    /// G exists at V at `params`, the nearest to the user's on the line (to
    /// [`CROSSING_TOLERANCE`]).
    Found(ModelParams),
    /// G does not exist at V anywhere on the line that was searched.
    Missed {
        best: ModelParams,
        bounds_reached: Vec<(Parameter, f64)>,
        last_end: Option<f64>,
    },
}

impl Search<'_> {
    fn stage(&self) -> Stage<'_> {
        let k = self.evaluations.get().min(MAX_EVALUATIONS - 1);
        Stage {
            whole: self.observer,
            span: (
                k as f64 / MAX_EVALUATIONS as f64,
                (k + 1) as f64 / MAX_EVALUATIONS as f64,
            ),
            prefix: "design: ",
        }
    }

    fn exhausted(&self) -> bool {
        self.evaluations.get() >= MAX_EVALUATIONS
    }

    /// The user's model moved by `tau * step`, each free parameter clamped
    /// to its bounds.
    fn at(&self, step: &[f64], tau: f64) -> (ModelParams, Vec<bool>) {
        let p0 = self.request.params;
        let mut p = p0;
        let mut clamped = Vec::new();
        for (f, s) in self.request.free.iter().zip(step) {
            let x = f.parameter.get(&p0) + tau * s;
            // Rounded as a robot's parameters are (`robot::round_significant`),
            // so that the design a robot is given back is this one.
            let c = crate::robot::round_significant(x).clamp(f.min, f.max);
            clamped.push(c != x || (tau > 0.0 && *s != 0.0 && (c == f.min || c == f.max)));
            p = f.parameter.set(&p, c);
        }
        (p, clamped)
    }

    /// The gap at `tau` on the line `step` ([`Evaluation`]).
    fn evaluate(&self, step: &[f64], tau: f64) -> Result<Evaluation, DesignError> {
        if self.observer.cancelled() {
            return Err(DesignError::Atlas(crate::atlas::AtlasError::Cancelled));
        }
        let (gait, v, lower) = (self.request.gait, self.request.speed, self.lower);
        let (p, clamped) = self.at(step, tau);
        let a = targeted_atlas(&p, gait, v, &self.stage())?;
        self.evaluations.set(self.evaluations.get() + 1);
        let margin = self.request.min_margin;
        let mut e = match standing(&a, gait, v) {
            Standing::Inside((lo, hi)) => Evaluation {
                gap: -(if lower { v - lo } else { hi - v }).max(f64::MIN_POSITIVE),
                end: None,
                rate: None,
            },
            Standing::Beyond { end, lower: l } if l == lower => {
                let rate = interval_ends(&a, gait)
                    .into_iter()
                    .find(|e| e.lower == lower && e.interval_speed == end)
                    .and_then(|e| {
                        self.request
                            .free
                            .iter()
                            .zip(step)
                            .zip(&clamped)
                            .filter(|(_, c)| !**c)
                            .map(|((f, s), _)| {
                                e.derivatives
                                    .iter()
                                    .find(|(p, _)| *p == f.parameter)
                                    .and_then(|(_, d)| *d)
                                    .map(|d| d * s)
                            })
                            .sum::<Option<f64>>()
                    })
                    .map(|r| if lower { r } else { -r });
                Evaluation {
                    gap: if lower { end - v } else { v - end },
                    end: Some(end),
                    rate,
                }
            }
            // The nearest interval is now on V's other side, or there is none.
            Standing::Beyond { end, .. } => Evaluation {
                gap: f64::INFINITY,
                end: Some(end),
                rate: None,
            },
            Standing::Absent => Evaluation {
                gap: f64::INFINITY,
                end: None,
                rate: None,
            },
        };
        // V must be `margin` inside: the gap counts from there.
        e.gap += margin;
        Ok(e)
    }

    /// Searches the line `step` from the user's model, whose gap is `gap0`
    /// and its rate along the line `rate0` (module doc).
    fn line(&self, step: &[f64], gap0: f64, rate0: Option<f64>) -> Result<Line, DesignError> {
        let free = &self.request.free;
        let p0 = self.request.params;
        // The line's end: where every free parameter is at a bound.
        let tau_max = free
            .iter()
            .zip(step)
            .map(|(f, s)| {
                let value = f.parameter.get(&p0);
                if *s > 0.0 {
                    (f.max - value) / s
                } else if *s < 0.0 {
                    (f.min - value) / s
                } else {
                    0.0
                }
            })
            .fold(0.0_f64, f64::max);
        // The largest step: no free parameter changes by more than
        // MAX_RELATIVE_STEP of its scale at once, so the end is followed.
        let max_step = step
            .iter()
            .zip(&self.scales)
            .map(|(s, sc)| {
                if s.abs() > 0.0 {
                    MAX_RELATIVE_STEP * sc / s.abs()
                } else {
                    f64::INFINITY
                }
            })
            .fold(f64::INFINITY, f64::min);
        // Bracket: walk the line by Newton steps on the gap (overshooting
        // by a twentieth), at most `max_step` each, until G exists at V.
        let mut outside = (0.0, gap0);
        let mut rate = rate0;
        let mut inside: Option<(f64, f64)> = None;
        let mut last_end = None;
        while outside.0 < tau_max && !self.exhausted() {
            let newton = rate
                .filter(|r| *r < 0.0)
                .map(|r| -outside.1 / r * 1.05)
                .unwrap_or(max_step);
            let tau = (outside.0 + newton.min(max_step)).min(tau_max);
            let e = self.evaluate(step, tau)?;
            if e.gap < 0.0 {
                inside = Some((tau, e.gap));
                break;
            }
            last_end = e.end.or(last_end);
            outside = (tau, e.gap);
            if !e.gap.is_finite() {
                // The end cannot be followed past here.
                break;
            }
            rate = e.rate;
        }
        let Some(mut inside) = inside else {
            let (best, clamped) = self.at(step, outside.0);
            let bounds_reached = free
                .iter()
                .zip(&clamped)
                .filter(|(_, c)| **c)
                .map(|(f, _)| (f.parameter, f.parameter.get(&best)))
                .collect();
            return Ok(Line::Missed {
                best,
                bounds_reached,
                last_end,
            });
        };
        // The crossing, by regula falsi (Illinois) between `outside` (gap >
        // 0) and `inside` (gap < 0); the end's speed may jump where the
        // branch's shape changes, so a step that does not halve the
        // bracket in two is followed by a bisection.
        let width = (inside.0 - outside.0).abs();
        let mut widths = [width, width];
        let mut side = 0;
        while (inside.0 - outside.0).abs() > CROSSING_TOLERANCE * width && !self.exhausted() {
            let now = (inside.0 - outside.0).abs();
            let secant = (outside.0 * inside.1 - inside.0 * outside.1) / (inside.1 - outside.1);
            let t = if outside.1.is_finite()
                && secant.is_finite()
                && (secant - outside.0) * (secant - inside.0) < 0.0
                && now <= 0.5 * widths[0]
            {
                secant
            } else {
                0.5 * (outside.0 + inside.0)
            };
            widths = [widths[1], now];
            let d = self.evaluate(step, t)?.gap;
            if d < 0.0 {
                inside = (t, d);
                if side == -1 {
                    outside.1 *= 0.5;
                }
                side = -1;
            } else {
                outside = (t, d);
                if side == 1 {
                    inside.1 *= 0.5;
                }
                side = 1;
            }
        }
        Ok(Line::Found(self.at(step, inside.0).0))
    }
}

/// The design for the request (module doc).
pub fn design(request: &DesignRequest, observer: &dyn Observer) -> Result<DesignOutcome, DesignError> {
    check(request)?;
    let existence = nearest(request, observer)?;
    match request.objective {
        Objective::Nearest => Ok(existence),
        _ => stability::optimise(request, existence, observer),
    }
}

/// The nearest design with G at V (module doc).
fn nearest(request: &DesignRequest, observer: &dyn Observer) -> Result<DesignOutcome, DesignError> {
    let (p0, gait, v) = (request.params, request.gait, request.speed);
    let first = Stage {
        whole: observer,
        span: (0.0, 1.0 / MAX_EVALUATIONS as f64),
        prefix: "design: ",
    };
    let base = targeted_atlas(&p0, gait, v, &first)?;
    let (end_speed, lower) = match standing(&base, gait, v) {
        Standing::Inside((lo, hi)) if (v - lo).min(hi - v) >= request.min_margin => {
            let design = verify(request, p0, 1, observer)?;
            return Ok(DesignOutcome::AlreadyThere(Box::new(design)));
        }
        // Inside, but nearer an end than the margin asked: that end moves.
        Standing::Inside((lo, hi)) => {
            if v - lo <= hi - v {
                (lo, true)
            } else {
                (hi, false)
            }
        }
        Standing::Beyond { end, lower } => (end, lower),
        Standing::Absent => {
            return Ok(DesignOutcome::None {
                none: Box::new(NoDesign {
                    reason: format!(
                        "{} does not exist at any speed on this model, so there is no end of its speed interval to move; free other parameters or start from a model that has it",
                        gait.name()
                    ),
                    bounds_reached: Vec::new(),
                    best: p0,
                    best_end_speed: None,
                    best_spectral_radius: None,
                }),
                moved: None,
                evaluations: 1,
            })
        }
    };
    let moved_end = interval_ends(&base, gait)
        .into_iter()
        .find(|e| e.lower == lower && e.interval_speed == end_speed);
    let moved = moved_end.as_ref().map(|e| MovedEnd {
        lower,
        speed: e.speed,
        kind: serde_json::to_value(&e.kind).unwrap_or_default(),
        derivatives: e
            .derivatives
            .iter()
            .filter(|(p, _)| request.free.iter().any(|f| f.parameter == *p))
            .copied()
            .collect(),
    });
    let search = Search {
        request,
        lower,
        scales: request.free.iter().map(|f| scale(f, f.parameter.get(&p0))).collect(),
        observer,
        evaluations: std::cell::Cell::new(1),
    };
    let gap0 = if lower { end_speed - v } else { v - end_speed } + request.min_margin;
    let wanted = if lower {
        v - request.min_margin
    } else {
        v + request.min_margin
    } - end_speed;
    let derivative = |p: Parameter| {
        moved_end
            .as_ref()
            .and_then(|e| e.derivatives.iter().find(|(q, _)| *q == p).and_then(|(_, d)| *d))
    };
    // The lines searched: the gradient's, then each free parameter's own
    // (toward the end's move, or both ways without a derivative); the
    // design is the found one of least relative change.
    let mut lines: Vec<(Vec<f64>, Option<f64>, String)> = Vec::new();
    let gradient: Option<Vec<f64>> = request
        .free
        .iter()
        .zip(&search.scales)
        .map(|(f, s)| derivative(f.parameter).map(|d| d * s))
        .collect();
    if let Some(g) = gradient.filter(|g| g.iter().any(|x| x.abs() > 0.0)) {
        let norm2: f64 = g.iter().map(|x| x * x).sum();
        let step: Vec<f64> = g
            .iter()
            .zip(&search.scales)
            .map(|(gi, s)| wanted * gi / norm2 * s)
            .collect();
        // Along the step the end moves by `wanted` per unit of tau.
        let rate = if lower { wanted } else { -wanted };
        if request.free.len() > 1 {
            lines.push((
                step,
                Some(rate),
                "the gradient of the end's speed in relative parameter changes".into(),
            ));
        }
    }
    let n = request.free.len();
    for (i, f) in request.free.iter().enumerate() {
        let value = f.parameter.get(&p0);
        let mut toward: Vec<f64> = Vec::new();
        match derivative(f.parameter).filter(|d| d.abs() > 0.0) {
            Some(d) => toward.push(if wanted / d > 0.0 { f.max - value } else { f.min - value }),
            None => {
                toward.push(f.max - value);
                toward.push(f.min - value);
            }
        }
        for t in toward.into_iter().filter(|t| t.abs() > 0.0) {
            let mut step = vec![0.0; n];
            step[i] = t;
            let rate = derivative(f.parameter)
                .map(|d| d * t)
                .map(|r| if lower { r } else { -r });
            lines.push((step, rate, format!("{} alone", f.parameter.name())));
        }
    }
    let mut found: Option<(f64, ModelParams, String)> = None;
    let mut missed: Option<Line> = None;
    for (step, rate, name) in &lines {
        if search.exhausted() {
            break;
        }
        match search.line(step, gap0, *rate)? {
            Line::Found(p) => {
                let change = relative_change(request, &p);
                if !found.as_ref().is_some_and(|(c, _, _)| change >= *c) {
                    found = Some((change, p, name.clone()));
                }
            }
            m @ Line::Missed { .. } => {
                if missed.is_none() {
                    missed = Some(m);
                }
            }
        }
    }
    let evaluations = search.evaluations.get();
    match (found, missed) {
        (Some((_, params, name)), _) => {
            let design = verify(request, params, evaluations, observer)?;
            observer.progress(&Progress {
                fraction: 1.0,
                current: "design: verified".into(),
                orbits: 0,
            });
            Ok(DesignOutcome::Found {
                design: Box::new(design),
                moved: moved.unwrap_or(MovedEnd {
                    lower,
                    speed: end_speed,
                    kind: serde_json::Value::Null,
                    derivatives: Vec::new(),
                }),
                direction: format!(
                    "the least relative change of the lines searched ({}): found along {name}",
                    lines.iter().map(|l| l.2.as_str()).collect::<Vec<_>>().join(", ")
                ),
                evaluations: evaluations + 2,
            })
        }
        (None, missed) => {
            let (best, bounds_reached, last_end) = match missed {
                Some(Line::Missed {
                    best,
                    bounds_reached,
                    last_end,
                }) => (best, bounds_reached, last_end),
                _ => (p0, Vec::new(), None),
            };
            let reason = match last_end {
                Some(e) => format!(
                    "no design within these bounds has {} at speed {v}: at the end of the search its interval's {} end is at {e} (it was at {end_speed})",
                    gait.name(),
                    if lower { "lower" } else { "upper" },
                ),
                None => format!(
                    "no design within these bounds has {} at speed {v}: its interval could not be followed to V",
                    gait.name()
                ),
            };
            let names: Vec<String> = bounds_reached
                .iter()
                .map(|(p, x)| format!("{} = {x}", p.name()))
                .collect();
            let reason = format!("{reason}; {}", stopped_by(&names, evaluations));
            Ok(DesignOutcome::None {
                none: Box::new(NoDesign {
                    reason,
                    bounds_reached,
                    best,
                    best_end_speed: last_end,
                    best_spectral_radius: None,
                }),
                moved,
                evaluations,
            })
        }
    }
}

/// How the search ended, for [`NoDesign::reason`]: the bounds (`names`,
/// each `name = value` in the caller's terms) that stopped it, or the
/// atlas budget. A shell that took the bounds in other units (a robot's)
/// words the reason with its own names.
pub fn stopped_by(names: &[String], evaluations: usize) -> String {
    if names.is_empty() {
        format!("the search stopped after {evaluations} atlases")
    } else {
        format!(
            "stopped by the bound{} {}",
            if names.len() == 1 { "" } else { "s" },
            names.join(", ")
        )
    }
}

/// The relative change of `params` from the request's model: the
/// Euclidean norm of each free parameter's change over its scale.
fn relative_change(request: &DesignRequest, params: &ModelParams) -> f64 {
    request
        .free
        .iter()
        .map(|f| {
            let from = f.parameter.get(&request.params);
            ((f.parameter.get(params) - from) / scale(f, from)).powi(2)
        })
        .sum::<f64>()
        .sqrt()
}

/// The design `params` checked by a plain solve of G at V on it.
fn verify(
    request: &DesignRequest,
    params: ModelParams,
    k: usize,
    observer: &dyn Observer,
) -> Result<Design, DesignError> {
    let stage = Stage {
        whole: observer,
        span: (k as f64 / MAX_EVALUATIONS as f64, 1.0),
        prefix: "design: verifying: ",
    };
    let solution = crate::front::solve(&params, request.gait, request.speed, &stage)?;
    let atlas = targeted_atlas(&params, request.gait, request.speed, &Silent)?;
    let interval = match standing(&atlas, request.gait, request.speed) {
        Standing::Inside(i) => i,
        _ => (request.speed, request.speed),
    };
    let changes: Vec<Change> = request
        .free
        .iter()
        .map(|f| {
            let to = f.parameter.get(&params);
            Change {
                parameter: f.parameter,
                from: f.parameter.get(&request.params),
                to,
                at_bound: to == f.min || to == f.max,
            }
        })
        .collect();
    let relative_change = relative_change(request, &params);
    Ok(Design {
        params,
        changes,
        orbit: solution.orbit,
        interval,
        margin: (request.speed - interval.0).min(interval.1 - request.speed),
        relative_change,
    })
}

/// The fields of a robot a design may change, and the model parameter each
/// sets (its mass, lengths and gravity set the units, so they stay).
pub const ROBOT_FREE_FIELDS: [(&str, Parameter); 5] = [
    ("leg_stiffness_n_per_m", Parameter::LegStiffness),
    ("pitch_inertia_kg_m2", Parameter::PitchInertia),
    ("com_from_hind_hip_m", Parameter::ComFromHindHip),
    ("swing_frequency_hz", Parameter::SwingStiffness),
    ("stiffness_ratio", Parameter::StiffnessRatio),
];

/// `[min, max]` from a JSON value, or what is wrong with it.
fn bounds(field: &str, value: &serde_json::Value) -> Result<(f64, f64), DesignRequestError> {
    let pair = value
        .as_array()
        .filter(|a| a.len() == 2)
        .and_then(|a| Some((a[0].as_f64()?, a[1].as_f64()?)));
    match pair {
        Some((min, max)) if min.is_finite() && max.is_finite() && min <= max => Ok((min, max)),
        _ => Err(DesignRequestError {
            field: format!("free.{field}"),
            problem: format!("= {value} must be [min, max]: two finite numbers, min <= max"),
        }),
    }
}

/// The free parameters of a design on a model, from JSON naming model
/// parameters (`{"pitch_inertia": [0.5, 2]}`, or by symbol `{"J": ...}`).
pub fn free_for_model(free: &serde_json::Map<String, serde_json::Value>) -> Result<Vec<Free>, DesignRequestError> {
    free.iter()
        .map(|(name, value)| {
            let parameter: Parameter = name.parse().map_err(|e: String| DesignRequestError {
                field: format!("free.{name}"),
                problem: format!("is not a model parameter: {e}"),
            })?;
            let (min, max) = bounds(name, value)?;
            Ok(Free { parameter, min, max })
        })
        .collect()
}

/// The robot with its field `name` set to `value`.
fn robot_with(robot: &crate::robot::Robot, name: &str, value: f64) -> crate::robot::Robot {
    let mut r = *robot;
    match name {
        "leg_stiffness_n_per_m" => r.leg_stiffness_n_per_m = value,
        "pitch_inertia_kg_m2" => r.pitch_inertia_kg_m2 = value,
        "com_from_hind_hip_m" => r.com_from_hind_hip_m = value,
        "swing_frequency_hz" => r.swing_frequency_hz = value,
        _ => r.stiffness_ratio = value,
    }
    r
}

/// The free parameters of a design on a robot, from JSON naming the
/// robot's fields in SI (`{"pitch_inertia_kg_m2": [0.05, 2.16]}`, any of
/// [`ROBOT_FREE_FIELDS`]), as bounds of the model parameters they set
/// (each is increasing in its field, through [`crate::robot::Robot::to_params`]).
pub fn free_for_robot(
    robot: &crate::robot::Robot,
    free: &serde_json::Map<String, serde_json::Value>,
) -> Result<Vec<Free>, DesignRequestError> {
    free.iter()
        .map(|(name, value)| {
            let Some(&(field, parameter)) = ROBOT_FREE_FIELDS.iter().find(|(f, _)| f == name) else {
                return Err(DesignRequestError {
                    field: format!("free.{name}"),
                    problem: format!(
                        "is not a robot field a design can change: must be one of {}",
                        ROBOT_FREE_FIELDS.map(|(f, _)| f).join(", ")
                    ),
                });
            };
            let (min, max) = bounds(name, value)?;
            let model = |v: f64| {
                robot_with(robot, field, v)
                    .to_params()
                    .map(|p| parameter.get(&p))
                    .map_err(|e| DesignRequestError {
                        field: format!("free.{name}"),
                        problem: format!("has a bound {v:?} that makes the robot invalid: {e}"),
                    })
            };
            Ok(Free {
                parameter,
                min: model(min)?,
                max: model(max)?,
            })
        })
        .collect()
}

/// The user's robot with each free field set to the design's value
/// (through [`crate::robot::Robot::from_params`]), its other fields as given.
pub fn robot_of_design(
    robot: &crate::robot::Robot,
    free: &serde_json::Map<String, serde_json::Value>,
    params: &ModelParams,
) -> crate::robot::Robot {
    let designed = crate::robot::Robot::from_params(params, robot.mass_kg, robot.torso_length(), robot.gravity);
    let mut out = *robot;
    for name in free.keys() {
        let value = match name.as_str() {
            "leg_stiffness_n_per_m" => designed.leg_stiffness_n_per_m,
            "pitch_inertia_kg_m2" => designed.pitch_inertia_kg_m2,
            "com_from_hind_hip_m" => designed.com_from_hind_hip_m,
            "swing_frequency_hz" => designed.swing_frequency_hz,
            "stiffness_ratio" => designed.stiffness_ratio,
            _ => continue,
        };
        // Not rounded: the robot's own conversion rounds the parameter it
        // gives back to the design's (which the search rounded). A
        // parameter at a bound is that bound as the user gave it.
        let parameter = ROBOT_FREE_FIELDS.iter().find(|(f, _)| f == name).map(|(_, p)| *p);
        let at_bound = free
            .get(name)
            .and_then(|b| bounds(name, b).ok())
            .and_then(|(min, max)| {
                let p = parameter?;
                [min, max].into_iter().find(|&v| {
                    robot_with(robot, name, v)
                        .to_params()
                        .is_ok_and(|q| p.get(&q) == p.get(params))
                })
            });
        // A parameter the design left as it was keeps the user's value.
        let unchanged = parameter.is_some_and(|p| robot.to_params().is_ok_and(|q| p.get(&q) == p.get(params)));
        if !unchanged {
            out = robot_with(&out, name, at_bound.unwrap_or(value));
        }
    }
    out
}

/// The answer to a design request as JSON, in the terms of the request
/// (what `gaitd design` prints and `GET /v1/designs/{id}` serves):
/// `outcome` (`already_there`, `found`, `none`); for a design, the design
/// as the user gave theirs (`robot` with the free fields changed, or
/// `model`), its `parameters_used`, the `orbit` (22 numbers), `stable`,
/// `spectral_radius`, the `solution` report, G's `interval` and the
/// `margin` there (m/s with a robot), the `changes`, and how the search
/// went; for none, the best design reached, the `reason` naming the bound
/// that stopped it (as the user gave it), `bounds_reached` and
/// `best_end_speed`. `robot` and `free` are the request's own (SI fields
/// with a robot, model parameters without); `asked` is the request in
/// model terms ([`free_for_robot`] / [`free_for_model`]).
pub fn report(
    outcome: &DesignOutcome,
    asked: &DesignRequest,
    robot: Option<&crate::robot::Robot>,
    free: &serde_json::Map<String, serde_json::Value>,
) -> Result<serde_json::Value, String> {
    use serde_json::json;
    let units = robot.map(|r| r.units(&asked.params));
    let speed_unit = units.map_or(1.0, |u| u.speed);
    // The design as the user gave their own: a robot (free fields
    // changed) or a model.
    let as_given = |params: &ModelParams| match robot {
        Some(robot) => json!({ "robot": robot_of_design(robot, free, params) }),
        None => json!({ "model": params }),
    };
    let found = |d: &Design| -> Result<serde_json::Value, String> {
        let mut out = as_given(&d.params);
        // With a robot the model is the robot's own conversion, which the
        // design's rounding makes the design's parameters.
        let model = match robot {
            Some(robot) => robot_of_design(robot, free, &d.params)
                .to_params()
                .map_err(|e| format!("the designed robot: {e}"))?,
            None => d.params,
        };
        out["parameters_used"] = json!(model);
        out["orbit"] = json!(d.orbit.orbit.as_array().to_vec());
        out["stable"] = json!(d.orbit.stable);
        out["spectral_radius"] = json!(d.orbit.spectral_radius);
        out["solution"] = crate::robot::orbit_report(&d.orbit, model.build().ok().as_ref(), units);
        out["interval"] = json!([d.interval.0 * speed_unit, d.interval.1 * speed_unit]);
        out["margin"] = json!(d.margin * speed_unit);
        out["changes"] = json!(d.changes);
        out["relative_change"] = json!(d.relative_change);
        Ok(out)
    };
    Ok(match outcome {
        DesignOutcome::AlreadyThere(d) => {
            let mut out = found(d)?;
            out["outcome"] = json!("already_there");
            out
        }
        DesignOutcome::Found {
            design,
            moved,
            direction,
            evaluations,
        } => {
            let mut out = found(design)?;
            out["outcome"] = json!("found");
            out["moved_end"] = json!(moved);
            out["search"] = json!(direction);
            out["atlases"] = json!(evaluations);
            out
        }
        DesignOutcome::Stabilised {
            design,
            objective,
            start,
            start_spectral_radius,
            search,
            evaluations,
        } => {
            let mut out = found(design)?;
            out["outcome"] = json!("found");
            out["objective"] = json!(objective);
            out["start"] = as_given(start);
            out["start_spectral_radius"] = json!(start_spectral_radius);
            out["search"] = json!(search);
            out["atlases"] = json!(evaluations);
            out
        }
        DesignOutcome::None {
            none,
            moved,
            evaluations,
        } => {
            let mut out = as_given(&none.best);
            out["outcome"] = json!("none");
            // The bounds reached, named and valued as the user gave them.
            let reached: Vec<(String, f64)> = none
                .bounds_reached
                .iter()
                .filter_map(|(parameter, value)| {
                    let (name, bounds) = free.iter().find(|(name, _)| match robot {
                        Some(_) => ROBOT_FREE_FIELDS.iter().any(|(f, p)| f == name && p == parameter),
                        None => name.parse::<Parameter>().ok() == Some(*parameter),
                    })?;
                    let pair = bounds.as_array()?;
                    let model_min = asked.free.iter().find(|f| f.parameter == *parameter)?.min;
                    let user = if *value == model_min {
                        pair[0].as_f64()?
                    } else {
                        pair[1].as_f64()?
                    };
                    Some((name.clone(), user))
                })
                .collect();
            let names: Vec<String> = reached.iter().map(|(n, v)| format!("{n} = {v}")).collect();
            let reason = none.reason.split("; stopped").next().unwrap_or(&none.reason);
            let reason = reason.split("; the search stopped").next().unwrap_or(reason);
            let speeds = match units {
                Some(_) => format!("{reason} (speeds in the model's units; in m/s multiply by {speed_unit})"),
                None => reason.to_string(),
            };
            out["reason"] = json!(format!("{speeds}; {}", stopped_by(&names, *evaluations)));
            out["bounds_reached"] = json!(reached);
            out["best_end_speed"] = json!(none.best_end_speed.map(|v| v * speed_unit));
            out["best_spectral_radius"] = json!(none.best_spectral_radius);
            out["objective"] = json!(asked.objective);
            out["moved_end"] = json!(moved);
            out["atlases"] = json!(evaluations);
            out
        }
    })
}
