//! Admissibility: whether a periodic orbit is a gait of its model
//! (MODEL.md §2, "admissible"; the paper's C^TD, C^LO and section P).
//!
//! The 22 residuals cannot see any of this: an orbit can zero them all and
//! still be recorded from inside a stance, or touch down with the foot
//! coming up through the ground. The conditions, each with a signed
//! margin (positive: holds; a condition fails where its margin is below
//! minus its tolerance):
//!
//! - [`Condition::FlightApex`]: no leg is in stance at t = 0, so the section
//!   is a flight apex (dy = 0 is a residual; in flight ddy = -1 < 0). For a
//!   leg with wrapped times `td < lo` the margin is `min(td, T - lo) / T`,
//!   the time to the nearer end of the stride; for a leg in stance across
//!   t = 0 it is `-min(T - td, lo) / T`. The margin is continuous where a
//!   stance interval crosses t = 0, so a continuation can locate that point.
//! - [`Condition::DownwardTouchdown`]: at each touchdown the swing foot
//!   moves down, `d/dt (y_h - l cos theta) < 0`; margin `-rate`.
//! - [`Condition::UpwardLiftoff`]: at each liftoff the stance leg
//!   lengthens, `dl/dt > 0`; margin `rate`.
//! - [`Condition::CompressedStance`]: every stance leg at most its rest
//!   length, `l_i <= l`; margin `(l - max l_i) / l` over the stride.
//! - [`Condition::TorsoAboveGround`]: both hips (the torso's ends) above
//!   the ground; margin the lowest hip height over the stride.
//!
//! Everything comes from the stride the corrector already simulates (the
//! event rates from the states at the events, before their resets; lengths
//! and heights at every integration step's start, middle and end).

use serde::{Deserialize, Serialize};

use crate::model::{Leg, Model};
use crate::scalar::Scalar;

use super::layout::{wrap_time, OrbitVector, ORBIT_DIM};
use super::stride::{event_schedule, EventKind, StrideError, StrideRecord};

/// One condition of MODEL.md §2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// No leg is in stance at t = 0, so the section is a flight apex; margin a fraction of T.
    FlightApex,
    /// Every touchdown with the foot moving down onto the ground,
    /// `d/dt (y_h - l cos theta_i) < 0`; margin minus that rate, in sqrt(g l0).
    DownwardTouchdown,
    /// Every liftoff with the leg lengthening, `dl_i/dt > 0`; margin that rate, in sqrt(g l0).
    UpwardLiftoff,
    /// Every stance leg at most its rest length, `l_i <= l` (its spring pushes, never pulls);
    /// margin `(l - max l_i) / l`.
    CompressedStance,
    /// Both hips (the torso's ends) above the ground throughout the stride; margin the
    /// lowest hip height, in l0.
    TorsoAboveGround,
}

impl Condition {
    /// The five conditions, in the order of [`Admissibility::checks`].
    pub const ALL: [Condition; 5] = [
        Condition::FlightApex,
        Condition::DownwardTouchdown,
        Condition::UpwardLiftoff,
        Condition::CompressedStance,
        Condition::TorsoAboveGround,
    ];

    /// How far below zero the margin may be and the condition still hold
    /// (numerical noise at a boundary point, where the margin is zero).
    pub fn tolerance(self) -> f64 {
        match self {
            // Fraction of the period.
            Condition::FlightApex => 1e-9,
            // Rates in units of sqrt(g l0).
            Condition::DownwardTouchdown | Condition::UpwardLiftoff => 1e-7,
            // Fraction of the rest length.
            Condition::CompressedStance => 1e-7,
            // Hip height.
            Condition::TorsoAboveGround => 0.0,
        }
    }

    /// The condition's serde name, e.g. `"flight_apex"`.
    pub fn name(self) -> &'static str {
        match self {
            Condition::FlightApex => "flight_apex",
            Condition::DownwardTouchdown => "downward_touchdown",
            Condition::UpwardLiftoff => "upward_liftoff",
            Condition::CompressedStance => "compressed_stance",
            Condition::TorsoAboveGround => "torso_above_ground",
        }
    }

    /// What the condition asks, in words.
    pub fn requirement(self) -> &'static str {
        match self {
            Condition::FlightApex => "the section is a flight apex (no leg in stance at t = 0)",
            Condition::DownwardTouchdown => "every touchdown with the foot moving down",
            Condition::UpwardLiftoff => "every liftoff with the leg lengthening",
            Condition::CompressedStance => "every stance leg at most its rest length",
            Condition::TorsoAboveGround => "the torso above the ground",
        }
    }
}

/// The worst case of one condition over the stride.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// The condition this is the worst case of.
    pub condition: Condition,
    /// The leg where the margin is smallest (none for a stride without
    /// legs involved, which cannot happen for a 4-leg stride).
    pub leg: Option<Leg>,
    /// Time in the stride where it is smallest.
    pub time: f64,
    /// Signed margin (see the module doc); the condition holds where
    /// `margin >= -tolerance`.
    pub margin: f64,
}

impl Check {
    /// Whether the condition holds here: `margin >= -tolerance` ([`Condition::tolerance`]).
    pub fn holds(&self) -> bool {
        self.margin >= -self.condition.tolerance()
    }
}

impl std::fmt::Display for Check {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let leg = self.leg.map(Leg::name).unwrap_or("-");
        let (t, m) = (self.time, self.margin);
        match self.condition {
            Condition::FlightApex => write!(
                f,
                "leg {leg} is in stance at the section t = 0 (the apex is not a flight apex; margin {m:.3e} T)"
            ),
            Condition::DownwardTouchdown => write!(
                f,
                "leg {leg} touches down with its foot moving up (d/dt (y_h - l cos theta) = {:+.3e} at t = {t:.6})",
                -m
            ),
            Condition::UpwardLiftoff => write!(
                f,
                "leg {leg} lifts off while shortening (dl/dt = {m:+.3e} at t = {t:.6})"
            ),
            Condition::CompressedStance => write!(
                f,
                "stance leg {leg} is longer than its rest length (by {:.3e} of it at t = {t:.6})",
                -m
            ),
            Condition::TorsoAboveGround => {
                write!(f, "hip of leg {leg} is below the ground (height {m:.3e} at t = {t:.6})")
            }
        }
    }
}

/// An orbit that is not a gait: the condition that fails worst.
#[derive(Clone, Debug, PartialEq, thiserror::Error, Serialize, Deserialize)]
#[error("not an admissible gait: {0}")]
pub struct Inadmissible(pub Check);

/// The margins of every condition for one orbit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Admissibility {
    /// One check per condition, in the order of [`Condition::ALL`].
    pub checks: Vec<Check>,
}

impl Admissibility {
    /// Whether every condition holds: the orbit is a gait (MODEL.md §2).
    pub fn is_admissible(&self) -> bool {
        self.checks.iter().all(Check::holds)
    }

    /// The failing condition with the largest violation relative to its
    /// tolerance scale, if any.
    pub fn violation(&self) -> Option<Check> {
        self.checks
            .iter()
            .filter(|c| !c.holds())
            .min_by(|a, b| a.margin.total_cmp(&b.margin))
            .copied()
    }

    /// The check of one condition.
    pub fn check(&self, condition: Condition) -> Check {
        *self
            .checks
            .iter()
            .find(|c| c.condition == condition)
            .expect("every condition is checked")
    }

    /// `Ok` if admissible, else the worst failure.
    pub fn require(&self) -> Result<(), Inadmissible> {
        self.violation().map_or(Ok(()), |c| Err(Inadmissible(c)))
    }
}

/// Keeps the smallest margin seen.
fn worst(slot: &mut Check, leg: usize, time: f64, margin: f64) {
    if margin < slot.margin || slot.leg.is_none() {
        *slot = Check {
            leg: Some(Leg::ALL[leg]),
            time,
            margin,
            ..*slot
        };
    }
}

/// The signed section margin of one leg (module doc), as a fraction of T,
/// from its wrapped stance times.
fn section_margin<S: Scalar>(td: S, lo: S, period: S) -> S {
    // `f64::min`, on the real parts: the other where one is NaN.
    let min = |a: S, b: S| if a.re() <= b.re() || b.re().is_nan() { a } else { b };
    if td.re() <= lo.re() {
        min(td, period - lo) / period
    } else {
        -min(period - td, lo) / period
    }
}

/// The compressed-stance margin of a stance leg of length `length`
/// (module doc); a length that is not positive fails.
fn compressed_margin<S: Scalar>(rest: S, length: S) -> S {
    if length.re() > 0.0 {
        (rest - length) / rest
    } else {
        S::cst(-1.0)
    }
}

/// Decides whether `orbit`, whose stride is `record`, is an admissible
/// gait of `model`. `record` must be the simulation of `orbit`
/// ([`super::stride::simulate`]).
pub fn assess(model: &Model, orbit: &[f64; ORBIT_DIM], record: &StrideRecord) -> Admissibility {
    let mut checks: Vec<Check> = Condition::ALL
        .iter()
        .map(|&condition| Check {
            condition,
            leg: None,
            time: 0.0,
            margin: f64::INFINITY,
        })
        .collect();
    let [apex, touchdown, liftoff, compressed, above] = &mut checks[..] else {
        unreachable!("five conditions")
    };
    let o = OrbitVector::from(*orbit);
    let period = o.period();
    for leg in 0..4 {
        let (td, lo) = o.stance_times(leg);
        worst(apex, leg, 0.0, section_margin(td, lo, period));
    }
    // The pieces end at the events in time order (then at T).
    if let Ok((_, events)) = event_schedule(orbit) {
        for (event, piece) in events.iter().zip(&record.pieces) {
            let y = &piece.end_state;
            match event.kind {
                EventKind::Touchdown => worst(
                    touchdown,
                    event.leg,
                    event.time,
                    -model.ground_clearance_rate(event.leg, y),
                ),
                EventKind::Liftoff => worst(
                    liftoff,
                    event.leg,
                    event.time,
                    model.stance_leg_length_rate(event.leg, y),
                ),
            }
        }
    }
    let l = model.params.leg_length;
    for piece in &record.pieces {
        for step in &piece.steps {
            for frac in [0.0, 0.5, 1.0] {
                let t = step.t0 + frac * step.h;
                let y = step.eval(t);
                for leg in 0..4 {
                    // Both hips of a side are the torso's ends.
                    worst(above, leg, t, model.hip_height(leg, &y));
                    if piece.contact.contains(leg) {
                        worst(
                            compressed,
                            leg,
                            t,
                            compressed_margin(l, model.stance_leg_length(leg, &y)),
                        );
                    }
                }
            }
        }
    }
    for c in checks.iter_mut() {
        if c.margin == f64::INFINITY {
            // Nothing to check (no stance samples): it holds.
            c.margin = 1.0;
        } else if !c.margin.is_finite() {
            // A NaN or -inf margin fails, and stays a JSON number.
            c.margin = f64::MIN;
        }
    }
    Admissibility { checks }
}

/// The margin of `check`'s condition at its leg and place, as a function
/// of the orbit `u` on any scalar (on dual numbers, with its derivatives
/// in the orbit's numbers and, on a model differentiated in a parameter, in that
/// parameter): the same formula [`assess`] takes the worst case of, at
/// the same leg, and at the same event (touchdown, liftoff) or at the
/// same absolute time (a stance length, a hip height: where the margin is
/// least its rate in time vanishes, so to first order it moves as its
/// value at that fixed time does), or from the orbit's own stance times
/// (the section). A located boundary of the admissible set is where this
/// is zero ([`crate::sensitivity`] differentiates it). `None` where the
/// check has no leg.
pub fn margin_of<S: Scalar>(
    model: &Model,
    solver: &crate::integrate::Dop853,
    u: &[S; ORBIT_DIM],
    check: &Check,
) -> Option<Result<S, StrideError>> {
    let leg = check.leg?.index();
    let period = u[super::layout::PERIOD];
    if check.condition == Condition::FlightApex {
        let td = wrap_time(u[super::layout::touchdown(leg)], period);
        let lo = wrap_time(u[super::layout::liftoff(leg)], period);
        return Some(Ok(section_margin(td, lo, period)));
    }
    let mut memory = crate::integrate::StepMemory::default();
    let mut stats = crate::integrate::Stats::default();
    let (_, events) = match event_schedule(u) {
        Ok(e) => e,
        Err(e) => return Some(Err(e)),
    };
    let mut ends: Vec<[S; crate::model::STATE_DIM]> = Vec::new();
    let mut at_time: Option<[S; crate::model::STATE_DIM]> = None;
    let t_star = check.time;
    let run = super::stride::run_stride(model, u, |contact, t0, duration, y0| {
        let field = model.phase(contact);
        if at_time.is_none() && t0.re() <= t_star && t_star <= t0.re() + duration.re() {
            let part = S::cst(t_star) - t0;
            at_time = Some(solver.integrate(&field, y0, part, &mut memory, &mut stats)?);
        }
        let y = solver.integrate(&field, y0, duration, &mut memory, &mut stats)?;
        ends.push(y);
        Ok(y)
    });
    if let Err(e) = run {
        return Some(Err(e));
    }
    let wanted = match check.condition {
        Condition::DownwardTouchdown => Some(EventKind::Touchdown),
        Condition::UpwardLiftoff => Some(EventKind::Liftoff),
        _ => None,
    };
    let m = match wanted {
        Some(kind) => {
            let at = events.iter().position(|e| e.leg == leg && e.kind == kind)?;
            let y = ends.get(at)?;
            match kind {
                EventKind::Touchdown => -model.ground_clearance_rate(leg, y),
                EventKind::Liftoff => model.stance_leg_length_rate(leg, y),
            }
        }
        None => {
            let y = at_time?;
            match check.condition {
                Condition::CompressedStance => {
                    compressed_margin(model.leg_length_as(), model.stance_leg_length(leg, &y))
                }
                _ => model.hip_height(leg, &y),
            }
        }
    };
    Some(Ok(m))
}

/// Simulates `orbit` at the default tolerances and assesses it: its
/// residuals (the record's) and its admissibility.
pub fn evaluate(model: &Model, orbit: &[f64; ORBIT_DIM]) -> Result<(StrideRecord, Admissibility), StrideError> {
    let record = super::stride::simulate(model, &crate::integrate::Dop853::default(), orbit)?;
    let admissibility = assess(model, orbit, &record);
    Ok((record, admissibility))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_margin_is_continuous_across_t0() {
        let t = 2.0;
        // Touchdown moving back across the apex: from just after 0 to
        // just before T (stance across t = 0).
        let inside = section_margin(1e-6, 1.0, t);
        let across = section_margin(t - 1e-6, 1.0, t);
        assert!(inside > 0.0 && across < 0.0);
        assert!((inside + across).abs() < 1e-15);
        // Liftoff moving forward across T: from just before T to just after 0.
        let inside = section_margin(0.5, t - 1e-6, t);
        let across = section_margin(0.5, 1e-6, t);
        assert!(inside > 0.0 && across < 0.0);
        assert!((inside + across).abs() < 1e-15);
    }
}
