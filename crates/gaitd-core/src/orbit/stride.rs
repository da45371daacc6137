//! The stride map and the 22 residuals of an orbit (MODEL.md §2).
//!
//! A stride starts at an apex (x = 0) and lasts T. The eight event times are
//! unknowns, wrapped into [0, T]; between consecutive events the contact set
//! is fixed and each piece is integrated exactly to its end time; at each
//! event the leg's rate is reset ([`Model::reset`]) and the leg enters or
//! leaves the contact set. A leg whose touchdown comes after its liftoff is
//! in stance across t = 0.

use crate::integrate::{DenseStep, Dop853, IntegrateError, Stats, StepMemory};
use crate::model::{state, Contact, Model, STATE_DIM};
use crate::scalar::Scalar;

use super::layout::{self, ORBIT_DIM, PERIODIC_DIM};

/// Why a stride could not be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StrideError {
    /// The period T (the number carried) is not > 0.
    #[error("period T = {0} must be finite and > 0")]
    BadPeriod(f64),
    /// An event time (`name`, e.g. `"t_BL_TD"`, = `value`) lies outside (-T, 2T): one shift
    /// by T cannot wrap it into [0, T].
    #[error("event time {name} = {value} is outside (-T, 2T) and cannot be wrapped into the stride")]
    EventOutOfRange {
        /// The event time's layout name, e.g. `"t_BL_TD"`.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The orbit number `name` (its layout name) is NaN or infinite (`value`).
    #[error("orbit value {name} = {value} is not finite")]
    NonFinite {
        /// The number's layout name, e.g. `"dphi"`.
        name: &'static str,
        /// Its value (NaN or infinite).
        value: f64,
    },
    /// A stance leg reached a state where its geometry has no meaning: its hip at or below
    /// the ground, or the leg nearly horizontal (`cos theta <= 0.05`).
    #[error(
        "leg {leg} became non-physical in stance (hip height {hip_height:.3e}, leg angle {theta:.3} rad from vertical)"
    )]
    NonPhysicalStance {
        /// The leg's name, e.g. `"BL"`.
        leg: &'static str,
        /// Its hip height `y_h` there, in l0.
        hip_height: f64,
        /// Its angle from the vertical `theta = alpha + phi` there, in rad.
        theta: f64,
    },
    /// The integrator failed on a piece of the stride.
    #[error("integration failed: {0}")]
    Integration(#[from] IntegrateError),
}

/// Touchdown or liftoff.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// The foot reaches the ground: the leg enters stance.
    Touchdown,
    /// The foot leaves the ground: the leg enters flight.
    Liftoff,
}

/// One event of a stride, in time order.
#[derive(Clone, Copy, Debug)]
pub struct Event<S> {
    /// The leg's number ([`Leg::index`](crate::model::Leg::index)).
    pub leg: usize,
    /// Whether the leg touches down or lifts off.
    pub kind: EventKind,
    /// Wrapped time in [0, T].
    pub time: S,
}

/// The events of an orbit in the order they happen, and the contact set
/// at t = 0.
pub(crate) fn event_schedule<S: Scalar>(u: &[S; ORBIT_DIM]) -> Result<(Contact, [Event<S>; 8]), StrideError> {
    for (i, v) in u.iter().enumerate() {
        if !v.re().is_finite() {
            return Err(StrideError::NonFinite {
                name: layout::NAMES[i],
                value: v.re(),
            });
        }
    }
    let period = u[layout::PERIOD];
    if !(period.re() > 0.0) {
        return Err(StrideError::BadPeriod(period.re()));
    }
    let mut events = [Event {
        leg: 0,
        kind: EventKind::Touchdown,
        time: S::cst(0.0),
    }; 8];
    let mut initial = Contact::default();
    for leg in 0..4 {
        let mut times = [S::cst(0.0); 2];
        for (k, index) in [layout::touchdown(leg), layout::liftoff(leg)].into_iter().enumerate() {
            let raw = u[index];
            let t = if raw.re() < 0.0 {
                raw + period
            } else if raw.re() > period.re() {
                raw - period
            } else {
                raw
            };
            if t.re() < 0.0 || t.re() > period.re() {
                return Err(StrideError::EventOutOfRange {
                    name: layout::NAMES[index],
                    value: raw.re(),
                });
            }
            times[k] = t;
        }
        if times[0].re() > times[1].re() {
            initial.toggle(leg);
        }
        events[2 * leg] = Event {
            leg,
            kind: EventKind::Touchdown,
            time: times[0],
        };
        events[2 * leg + 1] = Event {
            leg,
            kind: EventKind::Liftoff,
            time: times[1],
        };
    }
    // Stable: simultaneous events keep layout order. The map is C^1 across
    // such ties because a leg's force vanishes at its own events.
    events.sort_by(|a, b| a.time.re().total_cmp(&b.time.re()));
    Ok((initial, events))
}

/// The state at t = 0 of an orbit vector (x = 0).
pub(crate) fn initial_state<S: Scalar>(u: &[S; ORBIT_DIM]) -> [S; STATE_DIM] {
    let mut y = [S::cst(0.0); STATE_DIM];
    y[state::X] = S::cst(0.0);
    y[1..STATE_DIM].copy_from_slice(&u[0..PERIODIC_DIM]);
    y
}

/// Rejects stance states where the leg geometry has no meaning (hip at or
/// below the ground, leg horizontal).
pub(crate) fn check_stance<S: Scalar>(model: &Model, contact: Contact, y: &[S; STATE_DIM]) -> Result<(), StrideError> {
    for leg in 0..4 {
        if contact.contains(leg) {
            let hip = model.hip_height(leg, y).re();
            let theta = y[state::alpha(leg)].re() + y[state::PHI].re();
            if !(hip > 0.0) || !(theta.cos() > 0.05) {
                return Err(StrideError::NonPhysicalStance {
                    leg: crate::model::Leg::ALL[leg].name(),
                    hip_height: hip,
                    theta,
                });
            }
        }
    }
    Ok(())
}

/// Runs one stride with a caller-supplied integrator for each piece
/// (`contact, start time, duration, state -> end state`), and returns the
/// residual and the final state.
pub fn run_stride<S, I>(
    model: &Model,
    u: &[S; ORBIT_DIM],
    mut piece: I,
) -> Result<([S; ORBIT_DIM], [S; STATE_DIM]), StrideError>
where
    S: Scalar,
    I: FnMut(Contact, S, S, [S; STATE_DIM]) -> Result<[S; STATE_DIM], StrideError>,
{
    let (mut contact, events) = event_schedule(u)?;
    let mut residual = [S::cst(0.0); ORBIT_DIM];
    let mut y = initial_state(u);
    let mut t_prev = S::cst(0.0);
    for event in events.iter() {
        check_stance(model, contact, &y)?;
        y = piece(contact, t_prev, event.time - t_prev, y)?;
        let index = match event.kind {
            EventKind::Touchdown => layout::touchdown(event.leg),
            EventKind::Liftoff => layout::liftoff(event.leg),
        };
        residual[index] = model.ground_clearance(event.leg, &y);
        model.reset(event.leg, &mut y);
        contact.toggle(event.leg);
        t_prev = event.time;
    }
    check_stance(model, contact, &y)?;
    let period = u[layout::PERIOD];
    y = piece(contact, t_prev, period - t_prev, y)?;
    for i in 0..PERIODIC_DIM {
        residual[i] = y[i + 1] - u[i];
    }
    residual[layout::PERIOD] = y[state::DY];
    Ok((residual, y))
}

/// The 22 residuals of an orbit (generic: on dual numbers this also gives
/// derivatives).
pub fn residual_with<S: Scalar>(
    model: &Model,
    solver: &Dop853,
    u: &[S; ORBIT_DIM],
    stats: &mut Stats,
) -> Result<([S; ORBIT_DIM], [S; STATE_DIM]), StrideError> {
    let mut memory = StepMemory::default();
    run_stride(model, u, |contact, _t0, duration, y0| {
        Ok(solver.integrate(&model.phase(contact), y0, duration, &mut memory, stats)?)
    })
}

/// The 22 residuals of an orbit at the default tolerances.
pub fn residual(model: &Model, u: &[f64; ORBIT_DIM]) -> Result<[f64; ORBIT_DIM], StrideError> {
    Ok(residual_with(model, &Dop853::default(), u, &mut Stats::default())?.0)
}

/// Largest absolute entry.
pub fn max_abs(values: &[f64]) -> f64 {
    values.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// One piece of a simulated stride with its dense output.
#[derive(Clone, Debug)]
pub struct Piece {
    /// The legs on the ground throughout the piece.
    pub contact: Contact,
    /// Stride time at the start of the piece, in sqrt(l0/g): 0 or an event's time.
    pub t0: f64,
    /// Stride time at its end: the next event's time, or T.
    pub t1: f64,
    /// Its accepted integration steps with their dense output, in time order (none for a
    /// zero-length piece between simultaneous events).
    pub steps: Vec<DenseStep<STATE_DIM>>,
    /// The state at `t1`, before the resets of the event there (the
    /// pieces of a stride end at its events, in time order, then at T).
    pub end_state: [f64; STATE_DIM],
}

/// A stride simulated on `f64` with dense output of every piece.
#[derive(Clone, Debug)]
pub struct StrideRecord {
    /// The 22 residuals of the orbit (MODEL.md §2).
    pub residual: [f64; ORBIT_DIM],
    /// The 14 states at t = T, after the last piece (`x` is the distance the stride travels).
    pub final_state: [f64; STATE_DIM],
    /// The pieces, in time order, from 0 to T.
    pub pieces: Vec<Piece>,
}

impl StrideRecord {
    /// The state at time `t` in [0, T] (the piece containing `t`, after the
    /// resets of any event at exactly `t`).
    pub fn state_at(&self, t: f64) -> ([f64; STATE_DIM], Contact) {
        let piece = self
            .pieces
            .iter()
            .rev()
            .find(|p| p.t0 <= t && !p.steps.is_empty())
            .or_else(|| self.pieces.iter().find(|p| !p.steps.is_empty()))
            .expect("a stride of positive period has a piece with steps");
        let step = piece
            .steps
            .iter()
            .find(|s| t <= s.t1())
            .unwrap_or_else(|| piece.steps.last().unwrap());
        (step.eval(t), piece.contact)
    }
}

/// Simulates a stride on `f64` and keeps the dense output.
pub fn simulate(model: &Model, solver: &Dop853, u: &[f64; ORBIT_DIM]) -> Result<StrideRecord, StrideError> {
    let mut memory = StepMemory::default();
    let mut stats = Stats::default();
    let mut pieces = Vec::new();
    let (residual, final_state) = run_stride(model, u, |contact, t0, duration, y0| {
        let mut steps = Vec::new();
        let y1 = solver.integrate_dense(
            &model.phase(contact),
            y0,
            t0,
            duration,
            &mut memory,
            &mut stats,
            &mut |s| steps.push(s),
        )?;
        pieces.push(Piece {
            contact,
            t0,
            t1: t0 + duration,
            steps,
            end_state: y1,
        });
        Ok(y1)
    })?;
    Ok(StrideRecord {
        residual,
        final_state,
        pieces,
    })
}
