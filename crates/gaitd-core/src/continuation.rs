//! Pseudo-arclength continuation of a branch of orbits (Keller 1977;
//! Allgower & Georg, *Numerical Continuation Methods*, ch. 2).
//!
//! The step length adapts to the branch ([`Settings::adaptation`],
//! [`crate::step::Adaptation`]): after each accepted step the next is
//! `h * clamp(min(alpha*/alpha, sqrt(delta*/delta), sqrt(theta*/theta)),
//! 1/4, 2)` from the turn `alpha` of the tangent over the step, the first
//! Newton correction `delta` and Newton's contraction `theta`, so a branch
//! costs orbits where it bends and few where it is straight; a step that
//! overshot a target by more than a factor 2 (factor below 1/2) is refused
//! and retried shorter. A correction that fails halves the step, as does a
//! turn of the tangent beyond [`Settings::min_tangent_cosine`].

use serde::{Deserialize, Serialize};

use crate::integrate::Dop853;
use crate::model::Model;
use crate::observe::Observer;
use nalgebra::{DMatrix, DVector};

use crate::gait::Subspace;
use crate::orbit::admissible::assess;
use crate::orbit::admissible::Condition;
use crate::orbit::jacobian::{linearize, Linearization};
use crate::orbit::layout::{self, ORBIT_DIM};
use crate::orbit::stride::simulate;
use crate::orbit::stride::StrideError;
use crate::orbit::{Check, Constraint, CorrectError, Corrected, Corrector, OrbitVector};
use crate::step::{Adaptation, Observed, StepControl};

mod crossing;
mod fold;

/// Why a branch ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "detail")]
pub enum StopReason {
    /// The apex speed left the window.
    SpeedLimit,
    /// The branch closed on itself.
    FoldBackToStart,
    /// A leg's stance crossed the apex section or the event pattern broke.
    EventOrderChanged(String),
    /// A stance leg became longer than its rest length.
    NonPhysical(String),
    /// The branch leaves the admissible set (MODEL.md §2): its last orbit
    /// is the boundary point, located to the condition's tolerance, where
    /// this condition's margin reaches zero.
    Inadmissible(Check),
    /// The step size fell below the minimum.
    StepBelowMinimum(String),
    /// The branch returned into a more symmetric subspace (joined its
    /// parent gait).
    JoinedParent(String),
    /// The point budget of a branch was used up.
    MaxPoints,
    /// The observer asked to stop ([`Observer::cancelled`]).
    Cancelled,
}

/// Settings of a branch continuation.
#[derive(Clone, Debug)]
pub struct Settings {
    /// First step (Euclidean norm in the 22-number layout).
    pub initial_step: f64,
    /// Smallest step: a step that would have to shrink below it ends the branch
    /// ([`StopReason::StepBelowMinimum`]).
    pub min_step: f64,
    /// Largest step. With [`Settings::adaptation`] the step follows the
    /// branch's geometry up to this; without, a step corrected in at most
    /// 3 iterations makes the next grow by half, up to this.
    pub max_step: f64,
    /// Speed window; the branch stops when its apex speed leaves it.
    pub min_speed: f64,
    /// Upper end of the speed window, in sqrt(g l0) ([`StopReason::SpeedLimit`] above it).
    pub max_speed: f64,
    /// Most points on one branch.
    pub max_points: usize,
    /// Smallest cosine between consecutive tangents (larger turns are
    /// retried with a smaller step, to avoid jumping between branches).
    pub min_tangent_cosine: f64,
    /// Step-length adaptation from the turn of the tangent, the first
    /// Newton correction and Newton's contraction ([`crate::step`]);
    /// `None`: grow by half after an easy correction, halve on a failure.
    pub adaptation: Option<Adaptation>,
}

/// The default step-length adaptation of a branch: a turn of the tangent
/// of 0.2 rad per step, a first Newton correction of 0.03 and a Newton
/// contraction of 0.3 (norms in the 22-number layout); at most doubling,
/// at least quartering a step; a step that overshot by more than a factor
/// 2 is refused.
pub const ADAPTATION: Adaptation = Adaptation {
    angle: 0.2,
    correction: 0.03,
    contraction: 0.3,
    max_factor: 2.0,
    min_factor: 0.25,
    reject_below: 0.5,
};

impl Default for Settings {
    fn default() -> Self {
        Settings {
            initial_step: 0.05,
            min_step: 1e-4,
            max_step: 1.0,
            min_speed: 0.0,
            max_speed: 10.0,
            max_points: 1500,
            min_tangent_cosine: 0.95,
            adaptation: Some(ADAPTATION),
        }
    }
}

/// A converged point of a branch with its full Jacobian and unit tangent.
#[derive(Clone, Debug)]
pub struct Point {
    /// The branch's orbit at this point (22 numbers, reference layout).
    pub orbit: OrbitVector,
    /// Its residual and full 22 x 22 residual Jacobian, from which the tangent and the
    /// bifurcation test functions are computed.
    pub linearization: Linearization,
    /// Unit tangent of the branch (22 numbers, inside the subspace),
    /// oriented in the direction of continuation.
    pub tangent: DVector<f64>,
}

impl Point {
    /// The pseudo-arclength step of length `s` from this point: the
    /// tangent predictor and the constraint `tangent . (u - orbit) = s`.
    pub(crate) fn arclength_step(&self, s: f64) -> (OrbitVector, Constraint) {
        let mut guess = self.orbit;
        for i in 0..ORBIT_DIM {
            guess.0[i] += s * self.tangent[i];
        }
        let constraint = Constraint::Arclength {
            tangent: self.tangent.clone(),
            origin: *self.orbit.as_array(),
            step: s,
        };
        (guess, constraint)
    }
}

/// A continued branch.
#[derive(Clone, Debug)]
pub struct Trace {
    /// The subspace the branch was continued in.
    pub subspace: Subspace,
    /// The branch's points in continuation order, from the start orbit.
    pub points: Vec<Point>,
    /// Why the continuation stopped.
    pub stop: StopReason,
}

/// Index of the smallest singular value (nalgebra does not sort them).
pub fn smallest(singular_values: &DVector<f64>) -> usize {
    singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

/// The unit tangent of the branch through a point: the null vector of
/// `J E`, oriented along `previous`.
pub(crate) fn tangent(jacobian: &DMatrix<f64>, basis: &DMatrix<f64>, previous: &DVector<f64>) -> DVector<f64> {
    let je = jacobian * basis;
    let svd = je.svd(false, true);
    let v_t = svd.v_t.expect("computed");
    let k = smallest(&svd.singular_values);
    let mut t = basis * v_t.row(k).transpose();
    t /= t.norm();
    if t.dot(previous) < 0.0 {
        t = -t;
    }
    t
}

/// A converged orbit as a branch point: full Jacobian and tangent.
pub fn point(
    model: &Model,
    subspace: Subspace,
    orbit: OrbitVector,
    previous: &DVector<f64>,
) -> Result<Point, StrideError> {
    let linearization = linearize(model, &Dop853::default(), orbit.as_array())?;
    let tangent = tangent(&linearization.jacobian, &subspace.basis(), previous);
    Ok(Point {
        orbit,
        linearization,
        tangent,
    })
}

/// Distance of `u` from the linear subspace `s`.
pub(crate) fn distance_to(s: Subspace, u: &[f64; ORBIT_DIM]) -> f64 {
    let b = s.basis();
    let v = DVector::from_row_slice(u);
    (&v - &b * (b.transpose() * &v)).norm()
}

/// The proper symmetry subspaces inside `s` that a branch of `s` can run
/// into (and end at, having joined a more symmetric branch there).
pub(crate) fn smaller_subspaces(s: Subspace) -> &'static [Subspace] {
    match s {
        Subspace::Full => &[Subspace::FrontSync, Subspace::HindSync],
        Subspace::FrontSync | Subspace::HindSync => &[Subspace::Bounding],
        Subspace::Bounding => &[Subspace::Pronking],
        Subspace::Pronking | Subspace::Vertical => &[],
    }
}

/// Continues the branch through `start` inside `subspace`, first along
/// `direction`. Coming back into a more symmetric subspace (the one it grew
/// out of, `parent`, or another) ends the branch: it has joined a branch
/// there.
pub fn continue_branch(
    model: &Model,
    subspace: Subspace,
    start: OrbitVector,
    direction: &DVector<f64>,
    parent: Option<Subspace>,
    settings: &Settings,
    observer: &dyn Observer,
) -> Trace {
    let smaller = smaller_subspaces(subspace);
    let basis = subspace.basis();
    let corrector = Corrector::default().with_basis(Some(basis.clone()));
    let mut points = Vec::new();
    let first = match point(model, subspace, start, direction) {
        Ok(p) => p,
        Err(e) => {
            return Trace {
                subspace,
                points,
                stop: StopReason::StepBelowMinimum(e.to_string()),
            }
        }
    };
    points.push(first);
    // Without adaptation: grows by 1.5 after a correction within 3 Newton
    // iterations. Halves on every failure.
    let mut control = StepControl {
        step: settings.initial_step,
        min: settings.min_step,
        max: settings.max_step,
        grow: 1.5,
        shrink: 0.5,
    };
    let mut max_distance: Vec<f64> = smaller.iter().map(|&s| distance_to(s, start.as_array())).collect();
    // A point past which the corrections jump off the branch instead of
    // leaving the admissible set continuously ([`Exit::Jump`]): a step
    // across it is not searched for an exit again.
    let mut obstacle: Option<OrbitVector> = None;
    // Distance of the last point from the nearest smaller subspace.
    let mut last_distance = max_distance.iter().copied().fold(f64::INFINITY, f64::min);
    let walk = Walk {
        model,
        subspace,
        corrector: &corrector,
        min_step: settings.min_step,
    };
    let stop = loop {
        if observer.cancelled() {
            break StopReason::Cancelled;
        }
        if points.len() >= settings.max_points {
            break StopReason::MaxPoints;
        }
        let last = points.last().expect("non-empty");
        let ds = control.step;
        let (guess, constraint) = last.arclength_step(ds);
        let outcome = corrector.correct(model, &guess, &constraint).and_then(|c| {
            point(model, subspace, c.orbit, &last.tangent)
                .map(|p| (p, c))
                .map_err(CorrectError::from)
        });
        let smallest = ds.abs() <= settings.min_step * 1.01;
        // The adaptation's factor for the next step (or for a retry).
        let factor = match (&outcome, settings.adaptation) {
            (Ok((p, c)), Some(adaptation)) => Some((
                adaptation,
                adaptation.factor(&Observed {
                    angle: p.tangent.dot(&last.tangent).clamp(-1.0, 1.0).acos(),
                    correction: c.first_step,
                    contraction: c.contraction,
                }),
            )),
            _ => None,
        };
        let crosses_obstacle = |ds: f64| {
            obstacle.is_some_and(|o| {
                let along: f64 = (0..ORBIT_DIM)
                    .map(|i| last.tangent[i] * (o.0[i] - last.orbit.0[i]))
                    .sum();
                along > 0.0 && along <= ds * (1.0 + 1e-9)
            })
        };
        match outcome {
            Ok(_) if !smallest && factor.is_some_and(|(a, f)| a.rejects(f)) => {
                // Too long a step for the branch: retry shorter.
                let f = factor.map_or(0.5, |(_, f)| f);
                if control.scale(f).is_err() {
                    control.step = settings.min_step * ds.signum();
                }
            }
            Ok((p, c)) if p.tangent.dot(&last.tangent) >= settings.min_tangent_cosine || smallest => {
                let iterations = c.iterations;
                let speed = p.orbit.speed();
                let back_home = points.len() > 5 && passes_by(&start, &last.orbit, &p.orbit, ds.abs());
                let distances: Vec<f64> = smaller.iter().map(|&s| distance_to(s, p.orbit.as_array())).collect();
                // A step that landed in a smaller subspace from outside it
                // away from a bifurcation point found the other branch
                // there, not this one (crossing.rs): retried shorter, as
                // the crossing is still ahead; at the minimum step the
                // branch ends before it.
                let false_landing = smaller
                    .iter()
                    .zip(&distances)
                    .zip(&max_distance)
                    .find_map(|((&s, &d), &max)| {
                        let landed = points.len() >= 3
                            && d < 0.2 * max
                            && crossing::lands_beside_crossing(&p, last, &guess, ds.abs(), subspace, s);
                        landed.then_some(s)
                    });
                if let Some(s) = false_landing {
                    if control.reject().is_ok() {
                        continue;
                    }
                    break returned_into(s, last.orbit.speed());
                }
                points.push(p);
                // A branch may start a little below the window (pronking
                // starts just behind the in-place hop).
                let below = speed < settings.min_speed && (speed < settings.min_speed - 0.05 || points.len() > 3);
                if speed > settings.max_speed || below {
                    break StopReason::SpeedLimit;
                }
                if back_home {
                    break StopReason::FoldBackToStart;
                }
                let joined = smaller
                    .iter()
                    .zip(distances.iter())
                    .zip(max_distance.iter_mut())
                    .find_map(|((s, &d), max)| {
                        *max = max.max(d);
                        // A branch returns to its parent subspace tangentially
                        // (the daughters of a pitchfork meet it like a
                        // parabola), so that needs to come close; another
                        // subspace it crosses transversally, where the distance
                        // falls linearly with arclength: within half a step
                        // means the crossing is on this step (0.6: a branch
                        // that crosses at right angles, as a pitchfork's
                        // daughter does at the other end of a loop, has its
                        // two points next to a mid-step crossing at exactly
                        // half a step from it).
                        let near = if Some(*s) == parent {
                            JOINED_WITHIN
                        } else {
                            JOINED_WITHIN.max(0.6 * ds.abs())
                        };
                        (points.len() > 3 && d < 0.2 * *max && d < near).then_some((*s, d))
                    });
                if let Some((s, d)) = joined {
                    let mut speed = speed;
                    // Crossing another subspace transversally: end on a
                    // correction at the crossing (crossing.rs), so that the curve
                    // reaches the point where it meets the branch there,
                    // as short steps would have come close to it.
                    let n = points.len();
                    if settings.adaptation.is_some() && Some(s) != parent && n >= 2 {
                        match crossing::end_on_crossing(
                            model,
                            subspace,
                            s,
                            &corrector,
                            &points[n - 2],
                            &points[n - 1],
                            ds.abs(),
                        ) {
                            Some(q) => {
                                speed = q.orbit.speed();
                                points.push(q);
                            }
                            None => {
                                // No end on the crossing from this far:
                                // closer in steps of the distance left,
                                // as short steps would have come.
                                if d > JOINED_WITHIN && d < control.step.abs() {
                                    control.step = d.max(settings.min_step) * control.step.signum();
                                    last_distance = d;
                                    continue;
                                }
                            }
                        }
                    }
                    break returned_into(s, speed);
                }
                match factor {
                    Some((_, f)) => {
                        if control.scale(f).is_err() {
                            control.step = settings.min_step * ds.signum();
                        }
                        // Closing in on a smaller subspace: no step longer
                        // than the distance left (at least 0.05), so the
                        // branch ends next to where it joins it, as with
                        // short steps.
                        let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
                        if nearest < last_distance {
                            let cap = nearest.max(0.05);
                            if control.step.abs() > cap {
                                control.step = cap * control.step.signum();
                            }
                        }
                        last_distance = nearest;
                        // Heading out of the speed window: no step past
                        // a quarter beyond its edge (the speed is the
                        // first number of the layout, so a step of s
                        // changes it by at most s), so the branch ends
                        // next to the edge, as with short steps.
                        let last = points.last().expect("pushed");
                        let rate = last.tangent[crate::orbit::layout::DX] * control.step.signum();
                        let left = if rate > 0.0 {
                            settings.max_speed + 0.25 - speed
                        } else {
                            speed - (settings.min_speed - 0.25)
                        };
                        let cap = left.max(0.05);
                        if control.step.abs() > cap {
                            control.step = cap * control.step.signum();
                        }
                    }
                    None => control.accept(iterations <= 3),
                }
            }
            Ok(_) => {
                if control.reject().is_err() {
                    break StopReason::StepBelowMinimum("the branch turned too sharply".into());
                }
            }
            Err(CorrectError::Inadmissible { check, orbit }) => {
                // The step converged outside the admissible set: the branch
                // leaves it within this step, unless the corrector jumped.
                let exit = if crosses_obstacle(ds) {
                    Exit::NotFound
                } else {
                    locate_exit(model, subspace, &corrector, last, ds, (*orbit, check))
                };
                let stuck = || jumps_past_the_last(&check);
                if let Some(stop) = walk.after_exit(exit, &mut points, &mut control, &mut obstacle, Some(&check), stuck)
                {
                    break stop;
                }
            }
            Err(CorrectError::EventOrder(message)) => {
                // Newton was stopped from moving a stance across t = 0: the
                // branch may leave the admissible set within this step.
                // Let the iterates cross to see where it goes.
                let crossed = if crosses_obstacle(ds) {
                    None
                } else {
                    relaxed_step(model, &corrector, last, ds).and_then(|c| {
                        let check = c.admissibility.violation()?;
                        Some((c.orbit, check))
                    })
                };
                let exit = crossed.map_or(Exit::NotFound, |failed| {
                    locate_exit(model, subspace, &corrector, last, ds, failed)
                });
                let stuck = || StopReason::EventOrderChanged(message.to_string());
                if let Some(stop) = walk.after_exit(exit, &mut points, &mut control, &mut obstacle, None, stuck) {
                    break stop;
                }
            }
            Err(e) => {
                if control.reject().is_err() {
                    break match e {
                        CorrectError::EventOrder(m) => StopReason::EventOrderChanged(m.to_string()),
                        CorrectError::NonPhysical(m) => StopReason::NonPhysical(m),
                        other => StopReason::StepBelowMinimum(other.to_string()),
                    };
                }
            }
        }
    };
    if !matches!(stop, StopReason::Cancelled) {
        // Switches first: a switch is located from the two samples about
        // it, and a fold beside it (the reference gallop loop turns in
        // speed at dphi = 2.8e-4, just before its switch) would bring the
        // pitch-rate nodes too near the crossing family there.
        insert_gait_switches(model, subspace, &corrector, &mut points, observer);
        fold::insert_speed_folds(model, subspace, &corrector, &mut points, observer);
    }
    Trace { subspace, points, stop }
}

pub use crate::gait::GAIT_SWITCH_PITCH_RATE;

/// A speed fold is located where the branch tangent's speed component is
/// below this (continuation/fold.rs, where parabolas do not settle, and
/// `sensitivity::locate_fold`).
pub const FOLD_TANGENT_SPEED: f64 = 1e-12;

/// Locates each place where the branch changes gait between two of its
/// points (the apex pitch rate changes sign: gathered to extended, MODEL.md
/// §3) and inserts the orbit there, with `|dphi| <= ` [`GAIT_SWITCH_PITCH_RATE`],
/// so that a gait's speed interval ends at the switch, not at the last
/// sample before it, however long the steps were ([`locate_gait_switch`]);
/// a pair whose switch is not located keeps no point between.
fn insert_gait_switches(
    model: &Model,
    subspace: Subspace,
    corrector: &Corrector,
    points: &mut Vec<Point>,
    observer: &dyn Observer,
) {
    if subspace == Subspace::Pronking || points.len() < 2 {
        return;
    }
    let gathered = |p: &Point| p.orbit.pitch_rate() >= 0.0;
    let mut out: Vec<Point> = Vec::with_capacity(points.len() + 4);
    for p in points.drain(..) {
        if let Some(last) = out.last() {
            if gathered(last) != gathered(&p)
                && last.orbit.pitch_rate().abs() > GAIT_SWITCH_PITCH_RATE
                && p.orbit.pitch_rate().abs() > GAIT_SWITCH_PITCH_RATE
                && !observer.cancelled()
            {
                if let Some(q) = locate_gait_switch(model, corrector, last, &p) {
                    out.push(q);
                }
            }
        }
        out.push(p);
    }
    *points = out;
}

/// The orbit between `a` and `b` (apex pitch rates of opposite signs) where
/// their branch's pitch rate is zero.
///
/// Not as the orbit with dphi = 0 on a pseudo-arclength hyperplane between
/// them: where a branch changes gait it can cross a family of orbits with
/// dphi = 0 throughout (the reference model's galloping loop does, at
/// v = 4.93974), where the Jacobian inside the subspace has a second null
/// direction, and a correction near the crossing can converge onto that
/// family instead (a regula falsi on dphi took an orbit 6.7e-4 off the
/// loop). The pitch rate is the parameter instead, which no orbit of such a
/// family meets: the branch's orbits at dphi = +-c and +-c/10
/// ([`SWITCH_NODE_FRACTION`]), each corrected from the cubic Hermite
/// predictor in dphi through `a` and `b` (their tangents give du/d(dphi)),
/// and the switch is the cubic through the four at dphi = 0. It is kept
/// only if it is periodic to the corrector's tolerance, |dphi| <=
/// [`GAIT_SWITCH_PITCH_RATE`], and admissible when the corrector requires
/// it; `None` otherwise.
fn locate_gait_switch(model: &Model, corrector: &Corrector, a: &Point, b: &Point) -> Option<Point> {
    use crate::orbit::layout::DPHI;
    let (fa, fb) = (a.orbit.pitch_rate(), b.orbit.pitch_rate());
    if !(fa * fb < 0.0 && a.tangent[DPHI].abs() > 0.0 && b.tangent[DPHI].abs() > 0.0) {
        return None;
    }
    // du/d(dphi) at both ends, and the cubic Hermite predictor in dphi.
    let slope = |p: &Point| -> [f64; ORBIT_DIM] { std::array::from_fn(|i| p.tangent[i] / p.tangent[DPHI]) };
    let (ma, mb) = (slope(a), slope(b));
    let span = fb - fa;
    let predict = |c: f64| hermite(&a.orbit, &ma, &b.orbit, &mb, span, (c - fa) / span);
    let step_length = (0..ORBIT_DIM)
        .map(|i| (b.orbit.0[i] - a.orbit.0[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let outer = SWITCH_NODE_FRACTION * fa.abs().min(fb.abs());
    let nodes = [-outer, -0.1 * outer, 0.1 * outer, outer];
    let mut orbits = [OrbitVector::from([0.0; ORBIT_DIM]); 4];
    for (orbit, &c) in orbits.iter_mut().zip(&nodes) {
        *orbit = correct_near(
            model,
            corrector,
            &predict(c),
            &Constraint::PitchRate(c),
            0.25 * step_length,
        )?
        .orbit;
    }
    // The cubic through the four orbits, at dphi = 0.
    let weights = lagrange_weights(&nodes, 0.0);
    let switch = OrbitVector::from(std::array::from_fn(|k| {
        (0..4).map(|i| weights[i] * orbits[i].0[k]).sum()
    }));
    if !(switch.pitch_rate().abs() <= GAIT_SWITCH_PITCH_RATE) || !passes(model, corrector, &switch) {
        return None;
    }
    // At a crossing the Jacobian's null space is two-dimensional, so the
    // tangent is the branch's chord through the inner nodes.
    let (near_a, near_b) = if fa > 0.0 {
        (orbits[2], orbits[1])
    } else {
        (orbits[1], orbits[2])
    };
    let mut tangent = DVector::from_fn(ORBIT_DIM, |i, _| near_b.0[i] - near_a.0[i]);
    let norm = tangent.norm();
    if !(norm > 0.0) {
        return None;
    }
    tangent /= norm;
    let linearization = linearize(model, &Dop853::default(), switch.as_array()).ok()?;
    Some(Point {
        orbit: switch,
        linearization,
        tangent,
    })
}

/// The cubic Hermite interpolant at `t` in [0, 1] between orbits `a` and
/// `b`, whose derivatives in the interpolation parameter (which runs over
/// `span` from `a` to `b`) are `ma` and `mb`: the predictor that locating
/// a gait switch and a speed fold start from.
fn hermite(a: &OrbitVector, ma: &[f64], b: &OrbitVector, mb: &[f64], span: f64, t: f64) -> OrbitVector {
    let (t2, t3) = (t * t, t * t * t);
    let (h00, h10, h01, h11) = (
        2.0 * t3 - 3.0 * t2 + 1.0,
        t3 - 2.0 * t2 + t,
        3.0 * t2 - 2.0 * t3,
        t3 - t2,
    );
    OrbitVector::from(std::array::from_fn(|i| {
        h00 * a.0[i] + h10 * span * ma[i] + h01 * b.0[i] + h11 * span * mb[i]
    }))
}

/// The Lagrange weights at `x` of the polynomial through `nodes`.
fn lagrange_weights<const N: usize>(nodes: &[f64; N], x: f64) -> [f64; N] {
    std::array::from_fn(|i| {
        (0..N)
            .filter(|&j| j != i)
            .map(|j| (x - nodes[j]) / (nodes[i] - nodes[j]))
            .product()
    })
}

/// A branch this near a smaller subspace (in the 22-number layout) has
/// joined it: a return into the parent subspace, tangential, ends on the
/// sample this near; a transversal crossing whose end on the crossing
/// (crossing.rs) failed from farther goes on towards it in steps of the
/// distance left.
const JOINED_WITHIN: f64 = 0.02;

/// The stop of a branch that ran into the subspace `s` at `speed`.
fn returned_into(s: Subspace, speed: f64) -> StopReason {
    StopReason::JoinedParent(format!("returned into the {} subspace at speed {speed:.4}", s.name()))
}

/// Whether a step of length `ds` from `from` to `to` passed by `start`: a
/// closed branch (the bounding loops, the reference gallop loop) is back
/// where it began. `start` within a quarter step of the step's chord, or
/// within half a step of `to`. The chord test matters where the loop
/// passes `start` in mid-step, both ends a little more than half a step
/// away: lb = 0.53's bounding loop was walked round four times (189
/// orbits) before a step ended within half a step of its start.
fn passes_by(start: &OrbitVector, from: &OrbitVector, to: &OrbitVector, ds: f64) -> bool {
    if (to.0 - start.0).norm() < 0.5 * ds {
        return true;
    }
    let chord = to.0 - from.0;
    let along = (start.0 - from.0).dot(&chord) / chord.norm_squared().max(f64::MIN_POSITIVE);
    (0.0..=1.0).contains(&along) && (from.0 + chord * along - start.0).norm() < 0.25 * ds
}

/// The correction from `guess` under `constraint`, kept only if it moved by
/// at most `reach` (farther from its predictor, it found another curve of
/// orbits).
fn correct_near(
    model: &Model,
    corrector: &Corrector,
    guess: &OrbitVector,
    constraint: &Constraint,
    reach: f64,
) -> Option<Corrected> {
    let corrected = corrector.correct(model, guess, constraint).ok()?;
    let moved = (0..ORBIT_DIM)
        .map(|i| (corrected.orbit.0[i] - guess.0[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    (moved <= reach).then_some(corrected)
}

/// Whether an interpolated or located orbit is periodic to the corrector's
/// tolerance and, when the corrector requires it, admissible.
fn passes(model: &Model, corrector: &Corrector, orbit: &OrbitVector) -> bool {
    let Ok(record) = simulate(model, &corrector.solver, orbit.as_array()) else {
        return false;
    };
    record.residual.iter().all(|r| r.abs() <= corrector.tolerance)
        && (!corrector.require_admissible || assess(model, orbit.as_array(), &record).is_admissible())
}

/// The outer pitch-rate nodes of a gait switch's location, as a fraction
/// of the smaller |dphi| of the two orbits around it (the inner nodes are a
/// tenth of that): near enough for the cubic through the four to be exact
/// to rounding, far enough from a crossing family (whose second null
/// direction closes like |dphi|) for each correction to be regular.
const SWITCH_NODE_FRACTION: f64 = 1e-2;

/// The corrector that reports admissibility instead of refusing and lets
/// Newton's iterates carry a stance across t = 0: for finding and
/// locating where a branch leaves the admissible set.
fn relaxed(corrector: &Corrector) -> Corrector {
    Corrector {
        require_admissible: false,
        hold_pattern: false,
        ..corrector.clone()
    }
}

/// The pseudo-arclength correction at arclength `s` from `last`, by the
/// [`relaxed`] corrector.
fn relaxed_step(model: &Model, corrector: &Corrector, last: &Point, s: f64) -> Option<Corrected> {
    let (guess, constraint) = last.arclength_step(s);
    relaxed(corrector).correct(model, &guess, &constraint).ok()
}

/// The end of a branch whose every correction past its last orbit, down to
/// the minimum step, converged outside the admissible set (`check`) with
/// no boundary between: the last orbit is a gait, but not a located
/// boundary point, so the branch does not claim
/// [`StopReason::Inadmissible`].
fn jumps_past_the_last(check: &Check) -> StopReason {
    StopReason::StepBelowMinimum(format!(
        "every correction past the last orbit converged outside the admissible set ({check}), \
         with no boundary located in between"
    ))
}

/// Largest apex section margin (fraction of T) of a branch's last orbit
/// at which a branch stuck at the minimum step is ended on the section
/// boundary itself ([`end_at_section`]). Stuck ends seen: 1.9e-7 to
/// 5.5e-6 T.
const NEAR_SECTION: f64 = 1e-4;

/// Where a section boundary orbit is put: a touchdown this fraction of T
/// after the apex section, or a liftoff this fraction before it (well
/// below the condition's tolerance, above rounding).
const SECTION_OFFSET: f64 = 1e-11;

/// The end of a branch stuck at the minimum step beside the apex section
/// (MODEL.md §2, flight apex): a leg's stance about to reach t = 0, and
/// every correction past the last orbit converging elsewhere or moving
/// the stance across the section, so that the exit search never brackets
/// the boundary. The boundary orbit is the one correction from the last
/// orbit that puts that leg's touchdown (or liftoff, whichever is nearer)
/// at the section, a linear equation in the orbit's numbers. Returns it
/// as a point with the check that fails past it (`past`, if it is the
/// same leg's flight apex, else the boundary's own), or `None` where the
/// last orbit is not beside the section or the correction does not land,
/// admissible, next to it (within [`SECTION_REACH`]).
fn end_at_section(
    model: &Model,
    subspace: Subspace,
    corrector: &Corrector,
    last: &Point,
    past: Option<&Check>,
) -> Option<(Point, Check)> {
    let record = simulate(model, &corrector.solver, last.orbit.as_array()).ok()?;
    let apex = assess(model, last.orbit.as_array(), &record).check(Condition::FlightApex);
    let leg = apex.leg?.index();
    if !(apex.margin > 0.0 && apex.margin <= NEAR_SECTION) {
        return None;
    }
    let o = &last.orbit;
    let period = o.period();
    let (td, lo) = o.stance_times(leg);
    // The event time's layout index and where it goes, in periods: the
    // wrapped time plus the whole periods the layout's number carries.
    let (index, at) = if td <= period - lo {
        let index = layout::touchdown(leg);
        (index, ((o.0[index] - td) / period).round() + SECTION_OFFSET)
    } else {
        let index = layout::liftoff(leg);
        (index, ((o.0[index] - lo) / period).round() + 1.0 - SECTION_OFFSET)
    };
    let mut gradient = DVector::zeros(ORBIT_DIM);
    gradient[index] = 1.0;
    gradient[layout::PERIOD] = -at;
    let corrected = correct_near(
        model,
        corrector,
        o,
        &Constraint::Linear { gradient, value: 0.0 },
        SECTION_REACH,
    )?;
    let check = corrected.admissibility.check(Condition::FlightApex);
    if !(check.leg == apex.leg && check.margin <= located_within(Condition::FlightApex)) {
        return None;
    }
    let p = point(model, subspace, corrected.orbit, &last.tangent).ok()?;
    let failing = past
        .filter(|c| c.condition == Condition::FlightApex && c.leg == apex.leg)
        .copied()
        .unwrap_or(check);
    Some((p, failing))
}

/// How far from a stuck branch's last orbit its section boundary may lie
/// ([`end_at_section`]; the stuck ends seen were 4e-7 to 5e-5 short in
/// speed).
const SECTION_REACH: f64 = 0.01;

/// What a branch's walk needs to act on the outcome of an exit search.
struct Walk<'a> {
    model: &'a Model,
    subspace: Subspace,
    corrector: &'a Corrector,
    min_step: f64,
}

impl Walk<'_> {
    /// Acts on `exit`, the search for where the branch leaves the admissible
    /// set within the step just tried: `Some(stop)` ends the branch (on the
    /// located boundary, appended to `points`), `None` goes on, from the
    /// nearer orbit ([`Exit::Nearer`], appended, the step halved) or with a
    /// shorter step (a jump is remembered in `obstacle`). At the minimum
    /// step the branch is stuck and ends on the apex section boundary beside
    /// its last orbit where there is one ([`end_at_section`], the condition
    /// that fails past it `past`), else with `stuck()`.
    fn after_exit(
        &self,
        exit: Exit,
        points: &mut Vec<Point>,
        control: &mut StepControl,
        obstacle: &mut Option<OrbitVector>,
        past: Option<&Check>,
        stuck: impl FnOnce() -> StopReason,
    ) -> Option<StopReason> {
        match exit {
            Exit::Located(p, check) => {
                points.push(*p);
                return Some(StopReason::Inadmissible(check));
            }
            Exit::AtLast(check) => return Some(StopReason::Inadmissible(check)),
            Exit::Nearer(p) => {
                points.push(*p);
                if control.reject().is_err() {
                    control.step = self.min_step * control.step.signum();
                }
                return None;
            }
            Exit::Jump(at) => *obstacle = Some(at),
            Exit::NotFound => {}
        }
        if control.reject().is_ok() {
            return None;
        }
        let end = points
            .last()
            .and_then(|last| end_at_section(self.model, self.subspace, self.corrector, last, past));
        Some(match end {
            Some((p, check)) => {
                points.push(p);
                StopReason::Inadmissible(check)
            }
            None => stuck(),
        })
    }
}

/// Where a branch leaves the admissible set within one step.
enum Exit {
    /// The boundary point (admissible, its margin of the failing condition
    /// at zero within tolerance) and the condition that fails past it.
    Located(Box<Point>, Check),
    /// The last point already is the boundary.
    AtLast(Check),
    /// No boundary within the step: the inadmissible orbit was a jump of
    /// the corrector, not the continuation of the branch.
    NotFound,
    /// The search closed in on the arclength past which the corrections
    /// jump off the branch (the orbit there, admissible, is given) instead
    /// of crossing the boundary continuously: no exit either, and a later
    /// step across that orbit finds the same.
    Jump(OrbitVector),
    /// The search closed in, short of the boundary (the margin there still
    /// positive), on the arclength past which the corrections from the last
    /// point stop converging: their predictor, a whole step long, is too
    /// far off where the section nears a stance. The orbit there
    /// (admissible, on the branch) is its next point, and the walk goes on
    /// from it in shorter steps, whose predictor is good.
    Nearer(Box<Point>),
}

/// How close to zero a boundary orbit's margin of `condition` is located:
/// a tenth of the condition's tolerance (at least 1e-12).
fn located_within(condition: Condition) -> f64 {
    (0.1 * condition.tolerance()).max(1e-12)
}

/// Most corrections spent locating a boundary point.
const MAX_EXIT_ITERATIONS: usize = 40;

/// Locates the orbit where the branch through `last` (tangent
/// `last.tangent`) stops being admissible within the arclength step `ds`:
/// where the margin of `failing.condition` reaches zero. Each trial is a
/// pseudo-arclength correction at arclength `s` that reports admissibility
/// instead of refusing. The bracket `[lo, hi]` keeps an admissible orbit
/// with a non-negative margin at `lo`, so no orbit past the boundary is
/// returned.
///
/// The margin is smooth on the admissible side but not across the
/// boundary (past it the orbit is recorded in another event pattern, or
/// the correction fails), so the next trial is a secant step through the
/// two latest admissible trials (superlinear), kept inside the bracket,
/// and a bisection where that is not possible or the last trial failed.
/// Where the bracket closes on trials that fail to converge, short of the
/// margin's zero, the admissible orbit there is handed back as the next
/// point ([`Exit::Nearer`]): the boundary lies further on.
fn locate_exit(
    model: &Model,
    subspace: Subspace,
    corrector: &Corrector,
    last: &Point,
    ds: f64,
    (failed, failing): (OrbitVector, Check),
) -> Exit {
    let condition = failing.condition;
    let at = |s: f64| relaxed_step(model, corrector, last, s);
    let Ok(record) = simulate(model, &corrector.solver, last.orbit.as_array()) else {
        return Exit::NotFound;
    };
    let start = assess(model, last.orbit.as_array(), &record);
    if !start.is_admissible() {
        return Exit::NotFound;
    }
    let target = located_within(condition);
    let mut lo = (0.0, start.check(condition).margin);
    if lo.1 <= target {
        return Exit::AtLast(failing);
    }
    let mut previous: Option<(f64, f64)> = None;
    let mut hi = ds;
    // The nearest converged trial past the boundary, for the jump test.
    let mut beyond: Option<(f64, OrbitVector)> = Some((ds, failed));
    let mut best: Option<Corrected> = None;
    let mut bisect = false;
    // Whether the trial at `hi` failed to converge (rather than converging
    // outside the admissible set).
    let mut hi_failed = false;
    for _ in 0..MAX_EXIT_ITERATIONS {
        let width = hi - lo.0;
        // Closed in, on the margin's zero or on a jump of the corrections.
        if lo.1 <= target || width <= 1e-9 * ds {
            break;
        }
        let secant = previous.and_then(|(s0, g0)| {
            let s = lo.0 - lo.1 * (lo.0 - s0) / (lo.1 - g0);
            (s.is_finite() && s > lo.0 && s < hi).then_some(s)
        });
        let s = match secant {
            // Aim a hair past the root so the bracket closes from above too.
            Some(s) if !bisect => (s + 1e-3 * (s - lo.0)).min(lo.0 + 0.99 * width),
            _ => lo.0 + 0.5 * width,
        };
        let trial = at(s);
        match trial {
            Some(c) if c.admissibility.is_admissible() && c.admissibility.check(condition).margin >= 0.0 => {
                previous = Some(lo);
                lo = (s, c.admissibility.check(condition).margin);
                best = Some(c);
                bisect = false;
            }
            Some(c) => {
                hi = s;
                beyond = Some((s, c.orbit));
                bisect = false;
                hi_failed = false;
            }
            None => {
                hi = s;
                bisect = true;
                hi_failed = true;
            }
        }
    }
    let past = beyond
        .as_ref()
        .and_then(|(s, _)| at(*s))
        .and_then(|c| c.admissibility.violation())
        .unwrap_or(failing);
    let Some(best) = best else {
        return Exit::NotFound;
    };
    if !(lo.1 <= target || hi - lo.0 <= 1e-9 * ds) {
        return Exit::NotFound;
    }
    if lo.1 > target && hi_failed {
        // lb = 0.47's GG branch: closed at an FL apex margin of 6.1e-6 T
        // with every correction from the last point just past it failing;
        // the margin reaches zero 1.7e-4 further on, by shorter steps.
        return match point(model, subspace, best.orbit, &last.tangent) {
            Ok(p) => Exit::Nearer(Box::new(p)),
            Err(_) => Exit::NotFound,
        };
    }
    // A boundary, not a jump: the nearest orbit past it lies next to the
    // boundary orbit (|du| is about the arclength along the branch).
    let continuous = beyond.is_some_and(|(s, h)| (h.0 - best.orbit.0).norm() <= 4.0 * (s - lo.0) + 1e-6);
    if !continuous {
        return if lo.1 > target {
            Exit::Jump(best.orbit)
        } else {
            Exit::NotFound
        };
    }
    match point(model, subspace, best.orbit, &last.tangent) {
        Ok(p) => Exit::Located(Box::new(p), past),
        Err(_) => Exit::NotFound,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smallest_is_the_index_of_the_least_singular_value_in_any_order() {
        assert_eq!(smallest(&DVector::from_vec(vec![3.0, 0.5, 2.0, 1e-9, 4.0])), 3);
        assert_eq!(smallest(&DVector::from_vec(vec![1e-12])), 0);
        assert_eq!(smallest(&DVector::from_vec(Vec::new())), 0);
    }

    #[test]
    fn distance_to_a_subspace_is_zero_inside_it_and_grows_off_it() {
        let model_free = |s: Subspace| {
            // A vector of the subspace: its basis times any coefficients.
            let b = s.basis();
            let v = &b * DVector::from_fn(b.ncols(), |i, _| 0.1 * (i as f64 + 1.0));
            let mut u = [0.0; ORBIT_DIM];
            u.copy_from_slice(v.as_slice());
            u
        };
        for s in [
            Subspace::Pronking,
            Subspace::Bounding,
            Subspace::FrontSync,
            Subspace::Full,
        ] {
            let u = model_free(s);
            assert!(distance_to(s, &u) < 1e-12, "{}", s.name());
        }
        // A bounding orbit with its hind legs' angles moved 0.15 apart
        // each way lies 0.15 sqrt(2) off the bounding subspace.
        let mut u = model_free(Subspace::Bounding);
        u[crate::orbit::layout::alpha(0)] += 0.15;
        u[crate::orbit::layout::alpha(2)] -= 0.15;
        let off = distance_to(Subspace::Bounding, &u);
        assert!((off - 0.15 * 2f64.sqrt()).abs() < 1e-12, "{off}");
        assert!(distance_to(Subspace::Full, &u) < 1e-12);
    }

    #[test]
    fn smaller_subspaces_are_the_next_more_symmetric_ones() {
        assert_eq!(
            smaller_subspaces(Subspace::Full),
            &[Subspace::FrontSync, Subspace::HindSync]
        );
        assert_eq!(smaller_subspaces(Subspace::FrontSync), &[Subspace::Bounding]);
        assert_eq!(smaller_subspaces(Subspace::HindSync), &[Subspace::Bounding]);
        assert_eq!(smaller_subspaces(Subspace::Bounding), &[Subspace::Pronking]);
        assert!(smaller_subspaces(Subspace::Pronking).is_empty());
        assert!(smaller_subspaces(Subspace::Vertical).is_empty());
    }
}
