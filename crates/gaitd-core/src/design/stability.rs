//! The stability objectives of a design request ([`Objective::Stable`],
//! [`Objective::SmallestSpectralRadius`]): among the designs within the
//! bounds on which G exists at V, the nearest one whose orbit of G at V is
//! stable, or the one whose orbit has the smallest spectral radius.
//!
//! Method. The search starts from the nearest design with G at V (the
//! user's own model, or the existence design of [`super::design`]).
//! Each trial is the targeted atlas of G at V on a design and the most
//! stable orbit of G at V there ([`crate::atlas::Atlas::solve`]), with its
//! Floquet multipliers; a design counts only where V is inside G's
//! interval by the request's margin. The spectral radius is not smooth
//! (the largest modulus of the multipliers, which collide and split), so
//! it is searched without derivatives:
//! - **stable only**: along each free parameter alone, both ways from the
//!   start, in steps of [`super::MAX_RELATIVE_STEP`] of its scale up to its
//!   bounds; the first stable trial of a line and the trial before it
//!   bracket the stability boundary, which is closed by bisection to
//!   [`BOUNDARY_TOLERANCE`] of the step. The design is the stable one of
//!   least relative change from the user's. A stable window narrower than
//!   a step can be missed; then the answer says none was found.
//! - **smallest spectral radius**: compass search (Kolda, Lewis & Torczon,
//!   SIAM Review 2003): poll each free parameter a step either way, move
//!   to the best trial that lowers the spectral radius, halve the step
//!   when none does, until it is below [`BOUNDARY_TOLERANCE`] of the
//!   first. A local minimum, from the start.
//!
//! Both share the design's budget of [`super::MAX_EVALUATIONS`] atlases;
//! the answer is verified by a plain solve, as every design is.

use serde::{Deserialize, Serialize};

use crate::model::ModelParams;
use crate::observe::{Observer, Progress, Stage};

use super::{
    scale, standing, targeted_atlas, verify, DesignError, DesignOutcome, DesignRequest, NoDesign, Standing,
    MAX_EVALUATIONS, MAX_RELATIVE_STEP,
};

/// What the design optimises besides G existing at V.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The nearest design (least relative change) with G at V.
    #[default]
    Nearest,
    /// The nearest design whose orbit of G at V is stable (every
    /// non-trivial Floquet multiplier on or inside the unit circle).
    Stable,
    /// The design whose orbit of G at V has the smallest spectral radius
    /// (a local minimum from the nearest design with G at V).
    SmallestSpectralRadius,
}

impl Objective {
    /// Its name in requests.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Nearest => "nearest",
            Objective::Stable => "stable",
            Objective::SmallestSpectralRadius => "smallest_spectral_radius",
        }
    }
}

/// The stability boundary (and the compass search's last step) is
/// closed to this fraction of the first step.
pub const BOUNDARY_TOLERANCE: f64 = 1.0 / 128.0;

/// One trial design.
#[derive(Clone, Copy, Debug)]
struct Trial {
    /// The design.
    params: ModelParams,
    /// The spectral radius of its most stable orbit of G at V, where G is
    /// there (with the margin asked); `None` otherwise.
    spectral_radius: Option<f64>,
    /// Whether that orbit is stable.
    stable: bool,
}

/// The trials of one search, in the request's scaled coordinates.
struct Trials<'a> {
    request: &'a DesignRequest,
    scales: Vec<f64>,
    observer: &'a dyn Observer,
    evaluations: usize,
}

impl Trials<'_> {
    fn exhausted(&self) -> bool {
        self.evaluations >= MAX_EVALUATIONS
    }

    /// The design at scaled coordinates `x` (relative changes from the
    /// user's model), each free parameter rounded as a robot's is and
    /// clamped to its bounds; and the clamped coordinates.
    fn at(&self, x: &[f64]) -> (ModelParams, Vec<f64>) {
        let p0 = self.request.params;
        let mut p = p0;
        let mut clamped = Vec::with_capacity(x.len());
        for ((f, s), xi) in self.request.free.iter().zip(&self.scales).zip(x) {
            let value = crate::robot::round_significant(f.parameter.get(&p0) + xi * s).clamp(f.min, f.max);
            clamped.push((value - f.parameter.get(&p0)) / s);
            p = f.parameter.set(&p, value);
        }
        (p, clamped)
    }

    /// The scaled coordinates of `params`.
    fn coordinates(&self, params: &ModelParams) -> Vec<f64> {
        let p0 = self.request.params;
        self.request
            .free
            .iter()
            .zip(&self.scales)
            .map(|(f, s)| (f.parameter.get(params) - f.parameter.get(&p0)) / s)
            .collect()
    }

    fn trial(&mut self, params: ModelParams) -> Result<Trial, DesignError> {
        if self.observer.cancelled() {
            return Err(DesignError::Atlas(crate::atlas::AtlasError::Cancelled));
        }
        let k = self.evaluations.min(MAX_EVALUATIONS - 1);
        let stage = Stage {
            whole: self.observer,
            span: (
                k as f64 / MAX_EVALUATIONS as f64,
                (k + 1) as f64 / MAX_EVALUATIONS as f64,
            ),
            prefix: "design (stability): ",
        };
        self.evaluations += 1;
        let (gait, v) = (self.request.gait, self.request.speed);
        let none = Trial {
            params,
            spectral_radius: None,
            stable: false,
        };
        let atlas = match targeted_atlas(&params, gait, v, &stage) {
            Ok(a) => a,
            Err(DesignError::Atlas(crate::atlas::AtlasError::Cancelled)) => {
                return Err(DesignError::Atlas(crate::atlas::AtlasError::Cancelled))
            }
            // A design whose atlas fails has no G at V for this search.
            Err(_) => return Ok(none),
        };
        let inside = matches!(standing(&atlas, gait, v),
            Standing::Inside((lo, hi)) if (v - lo).min(hi - v) >= self.request.min_margin);
        if !inside {
            return Ok(none);
        }
        Ok(match atlas.solve(gait, v) {
            Ok(s) => Trial {
                params,
                spectral_radius: s.orbit.spectral_radius,
                stable: s.orbit.stable && s.orbit.spectral_radius.is_some(),
            },
            Err(_) => none,
        })
    }
}

/// What a search found.
struct Searched {
    /// The design it ends at (`None`: none meets the objective).
    best: Option<Trial>,
    /// How it went, in words.
    summary: String,
    /// The smallest spectral radius of the designs tried.
    least: Option<f64>,
}

/// The relative change of `x` (scaled coordinates) from the user's model.
fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The stability objective of `request` (module doc), from `existence`,
/// the answer of the nearest-design search.
pub(super) fn optimise(
    request: &DesignRequest,
    existence: DesignOutcome,
    observer: &dyn Observer,
) -> Result<DesignOutcome, DesignError> {
    let (start, used) = match &existence {
        DesignOutcome::AlreadyThere(d) => ((**d).clone(), 1),
        DesignOutcome::Found {
            design, evaluations, ..
        } => ((**design).clone(), *evaluations),
        // No design with G at V at all: none is stable either.
        DesignOutcome::None { .. } | DesignOutcome::Stabilised { .. } => return Ok(existence),
    };
    if request.objective == Objective::Stable && start.orbit.stable {
        return Ok(existence);
    }
    let scales: Vec<f64> = request
        .free
        .iter()
        .map(|f| scale(f, f.parameter.get(&request.params)))
        .collect();
    let mut trials = Trials {
        request,
        scales,
        observer,
        evaluations: used,
    };
    let first = Trial {
        params: start.params,
        spectral_radius: start.orbit.spectral_radius,
        stable: start.orbit.stable,
    };
    let Searched {
        best,
        summary: search,
        least,
    } = match request.objective {
        Objective::Stable => nearest_stable(&mut trials, first)?,
        _ => smallest_spectral_radius(&mut trials, first)?,
    };
    let evaluations = trials.evaluations;
    let start_spectral_radius = start.orbit.spectral_radius;
    let verified = match best {
        Some(best) => Some(verify(request, best.params, evaluations, observer)?),
        None => None,
    };
    // The verifying solve is the same computation as the trial's: a
    // stable trial that does not verify as stable is not answered.
    let verified = verified.filter(|d| request.objective != Objective::Stable || d.orbit.stable);
    match verified {
        Some(design) => {
            observer.progress(&Progress {
                fraction: 1.0,
                current: "design: verified".into(),
                orbits: 0,
            });
            Ok(DesignOutcome::Stabilised {
                design: Box::new(design),
                objective: request.objective,
                start: start.params,
                start_spectral_radius,
                search,
                evaluations: evaluations + 2,
            })
        }
        None => Ok(DesignOutcome::None {
            none: Box::new(NoDesign {
                reason: format!(
                    "no design within these bounds has a stable {} at speed {}: the smallest spectral radius of the designs tried is {} ({search}); the search stopped after {evaluations} atlases",
                    request.gait.name(),
                    request.speed,
                    least.map_or("unknown".to_string(), |r| format!("{r:.4}")),
                ),
                bounds_reached: Vec::new(),
                best: start.params,
                best_end_speed: None,
                best_spectral_radius: least,
            }),
            moved: None,
            evaluations,
        }),
    }
}

/// [`Objective::Stable`]: the stable design of least relative change
/// found on the lines of each free parameter (module doc), and a summary.
fn nearest_stable(trials: &mut Trials<'_>, first: Trial) -> Result<Searched, DesignError> {
    let n = trials.request.free.len();
    let x0 = trials.coordinates(&first.params);
    let mut found: Option<(f64, Trial)> = None;
    let mut least = first.spectral_radius;
    let mut lines = 0;
    'lines: for i in 0..n {
        for sign in [1.0, -1.0] {
            lines += 1;
            let mut previous = x0.clone();
            let mut k = 1.0;
            loop {
                if trials.exhausted() {
                    break 'lines;
                }
                let mut x = x0.clone();
                x[i] += sign * k * MAX_RELATIVE_STEP;
                let (params, x) = trials.at(&x);
                if x == previous {
                    break; // at the bound
                }
                let t = trials.trial(params)?;
                if let Some(r) = t.spectral_radius {
                    least = Some(least.map_or(r, |l: f64| l.min(r)));
                }
                if t.stable {
                    let boundary = bisect(trials, &previous, &x, t)?;
                    let change = norm(&trials.coordinates(&boundary.params));
                    if !found.as_ref().is_some_and(|(c, _)| *c <= change) {
                        found = Some((change, boundary));
                    }
                    break;
                }
                previous = x;
                k += 1.0;
            }
        }
    }
    let summary = format!(
        "along each free parameter alone from the nearest design with the gait: {lines} lines, steps of {MAX_RELATIVE_STEP} of its scale, the stability boundary bisected to {BOUNDARY_TOLERANCE} of a step"
    );
    Ok(Searched {
        best: found.map(|(_, t)| t),
        summary,
        least,
    })
}

/// The stable trial nearest `outside` on the segment from `outside` (not
/// stable) to `inside` (the stable trial there), by bisection.
fn bisect(trials: &mut Trials<'_>, outside: &[f64], inside: &[f64], stable: Trial) -> Result<Trial, DesignError> {
    let (mut lo, mut hi) = (outside.to_vec(), inside.to_vec());
    let mut best = stable;
    let width = norm(&lo.iter().zip(&hi).map(|(a, b)| a - b).collect::<Vec<_>>());
    while norm(&lo.iter().zip(&hi).map(|(a, b)| a - b).collect::<Vec<_>>())
        > BOUNDARY_TOLERANCE * width.max(MAX_RELATIVE_STEP)
        && !trials.exhausted()
    {
        let mid: Vec<f64> = lo.iter().zip(&hi).map(|(a, b)| 0.5 * (a + b)).collect();
        let (params, mid) = trials.at(&mid);
        if mid == lo || mid == hi {
            break; // the rounding of the parameters
        }
        let t = trials.trial(params)?;
        if t.stable {
            best = t;
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(best)
}

/// [`Objective::SmallestSpectralRadius`]: compass search from `first`
/// (module doc), and a summary.
fn smallest_spectral_radius(trials: &mut Trials<'_>, first: Trial) -> Result<Searched, DesignError> {
    let n = trials.request.free.len();
    let mut best = first;
    let mut x = trials.coordinates(&first.params);
    let mut step = MAX_RELATIVE_STEP;
    let mut moves = 0;
    let radius = |t: &Trial| t.spectral_radius.unwrap_or(f64::INFINITY);
    while step >= BOUNDARY_TOLERANCE * MAX_RELATIVE_STEP && !trials.exhausted() {
        let mut improved: Option<(Trial, Vec<f64>)> = None;
        for i in 0..n {
            for sign in [1.0, -1.0] {
                if trials.exhausted() {
                    break;
                }
                let mut y = x.clone();
                y[i] += sign * step;
                let (params, y) = trials.at(&y);
                if y == x {
                    continue;
                }
                let t = trials.trial(params)?;
                let against = improved.as_ref().map_or(radius(&best), |(b, _)| radius(b));
                if radius(&t) < against - 1e-9 {
                    improved = Some((t, y));
                }
            }
        }
        match improved {
            Some((t, y)) => {
                best = t;
                x = y;
                moves += 1;
            }
            None => step *= 0.5,
        }
    }
    let summary = format!(
        "compass search from the nearest design with the gait: {moves} moves, last step {step} of each scale; spectral radius {} there, {} at the start",
        radius(&best),
        radius(&first)
    );
    Ok(Searched {
        best: best.spectral_radius.map(|_| best),
        summary,
        least: best.spectral_radius,
    })
}
