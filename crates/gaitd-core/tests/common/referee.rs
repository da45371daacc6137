//! An independent referee for orbits: re-simulates a stride with a
//! classical fixed-step RK4 (not the project's DOP853), applies the resets
//! at the orbit's own event times, and judges the admissibility conditions
//! of MODEL.md §2 from finite differences of the simulated motion (not the
//! project's analytic event rates):
//! - no leg in stance at t = 0 (wrapped touchdown before liftoff);
//! - each touchdown with the swing foot coming down:
//!   a negative second-order one-sided difference quotient;
//! - each liftoff with the stance leg lengthening;
//! - every stance leg at most its rest length, both hips above ground;
//! - periodicity of the RK4 stride to 1e-7 (RK4's own accuracy).

#![allow(dead_code)]
// NaN must fail a tolerance test: `!(error <= tolerance)` on purpose.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use gaitd_core::atlas::Atlas;
use gaitd_core::integrate::{Dop853, VectorField};
use gaitd_core::model::{state, Contact, Model, STATE_DIM};
use gaitd_core::orbit::admissible::assess;
use gaitd_core::orbit::layout::{OrbitVector, PERIODIC_DIM};
use gaitd_core::orbit::stride::{max_abs, simulate};

/// RK4 steps per unit of time: a first pass, and a pass four times finer
/// (RK4's error 256 times smaller) for an orbit the first does not accept,
/// so that a stiff model's truncation error is not taken for the orbit's.
const STEPS_PER_TIME: [f64; 2] = [4000.0, 16000.0];

fn rk4(
    steps_per_time: f64,
    model: &Model,
    contact: Contact,
    y: &mut [f64; STATE_DIM],
    duration: f64,
    mut visit: impl FnMut(&[f64; STATE_DIM]),
) {
    // A negative duration integrates backward (the approach to an event
    // at the section t = 0).
    if !(duration != 0.0) {
        return;
    }
    let n = (duration.abs() * steps_per_time).ceil().max(1.0) as usize;
    let h = duration / n as f64;
    let f = model.phase(contact);
    let add = |a: &[f64; STATE_DIM], k: &[f64; STATE_DIM], s: f64| {
        let mut out = *a;
        for i in 0..STATE_DIM {
            out[i] += s * k[i];
        }
        out
    };
    for _ in 0..n {
        let (mut k1, mut k2, mut k3, mut k4) = ([0.0; STATE_DIM], [0.0; STATE_DIM], [0.0; STATE_DIM], [0.0; STATE_DIM]);
        f.eval(y, &mut k1);
        f.eval(&add(y, &k1, 0.5 * h), &mut k2);
        f.eval(&add(y, &k2, 0.5 * h), &mut k3);
        f.eval(&add(y, &k3, h), &mut k4);
        for i in 0..STATE_DIM {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        visit(y);
    }
}

fn clearance(model: &Model, leg: usize, y: &[f64; STATE_DIM]) -> f64 {
    let theta = y[state::alpha(leg)] + y[state::PHI];
    y[state::Y] + model.hip_offset[leg] * y[state::PHI].sin() - model.params.leg_length * theta.cos()
}

fn hip(model: &Model, leg: usize, y: &[f64; STATE_DIM]) -> f64 {
    y[state::Y] + model.hip_offset[leg] * y[state::PHI].sin()
}

fn stance_length(model: &Model, leg: usize, y: &[f64; STATE_DIM]) -> f64 {
    hip(model, leg, y) / (y[state::alpha(leg)] + y[state::PHI]).cos()
}

/// Judges `orbit`; `Err` names the first failure (of the finer pass).
pub fn referee(model: &Model, orbit: &OrbitVector) -> Result<(), String> {
    match judge(STEPS_PER_TIME[0], model, orbit) {
        Ok(()) => Ok(()),
        Err(_) => judge(STEPS_PER_TIME[1], model, orbit),
    }
}

fn judge(steps_per_time: f64, model: &Model, orbit: &OrbitVector) -> Result<(), String> {
    let u = orbit.as_array();
    let period = orbit.period();
    let mut events: Vec<(f64, usize, bool)> = Vec::new();
    let mut contact = Contact::default();
    for leg in 0..4 {
        let (td, lo) = orbit.stance_times(leg);
        if td > lo {
            return Err(format!("leg {leg} is in stance at t = 0 (td {td}, lo {lo})"));
        }
        events.push((td, leg, true));
        events.push((lo, leg, false));
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut y = [0.0; STATE_DIM];
    y[1..STATE_DIM].copy_from_slice(&u[..PERIODIC_DIM]);
    let l = model.params.leg_length;
    let mut t = 0.0;
    let mut failure: Option<String> = None;
    // The approach to an event at t = 0 (a stance that starts on the
    // section, a boundary orbit): the motion just before the section, in
    // flight, integrated backward from it.
    let mut approach = {
        let h = 1e-4 * period;
        let mut early = y;
        rk4(steps_per_time, model, contact, &mut early, -h, |_| {});
        let mut earlier = early;
        rk4(steps_per_time, model, contact, &mut earlier, -h, |_| {});
        (earlier, early, h)
    };
    for &(time, leg, touchdown) in events.iter().chain(std::iter::once(&(period, usize::MAX, false))) {
        // Stop two small steps short of the event for a second-order
        // one-sided difference quotient (error O(h^2)).
        let h = 1e-4 * period;
        let before_end = (time - t - 2.0 * h).max(0.0);
        let c = contact;
        rk4(steps_per_time, model, c, &mut y, before_end, |s| {
            for k in 0..4 {
                if hip(model, k, s) <= 0.0 && failure.is_none() {
                    failure = Some(format!("hip {k} below ground"));
                }
                if c.contains(k) && stance_length(model, k, s) > l * (1.0 + 1e-6) && failure.is_none() {
                    failure = Some(format!(
                        "stance leg {k} longer than rest length: {}",
                        stance_length(model, k, s)
                    ));
                }
            }
        });
        let gap = 0.5 * (time - t - before_end);
        if gap > 1e-9 * period {
            approach = (y, [0.0; STATE_DIM], gap);
            rk4(steps_per_time, model, c, &mut y, gap, |_| {});
            approach.1 = y;
            rk4(steps_per_time, model, c, &mut y, gap, |_| {});
        } else {
            // Events a hair apart (a nearly synchronised pair) keep the
            // approach of the first, but the time between them is still
            // integrated: skipping it leaves the stride 1e-7 off periodic.
            rk4(steps_per_time, model, c, &mut y, 2.0 * gap, |_| {});
        }
        // Events at the same instant (a synchronised pair) share the
        // approach to it: the other leg's reset does not move this leg.
        let (earlier, early, h) = approach;
        let quotient = |f: &dyn Fn(&[f64; STATE_DIM]) -> f64| (3.0 * f(&y) - 4.0 * f(&early) + f(&earlier)) / (2.0 * h);
        t = time;
        if let Some(f) = failure.take() {
            return Err(f);
        }
        if leg == usize::MAX {
            break;
        }
        if touchdown {
            let rate = quotient(&|s| clearance(model, leg, s));
            if !(rate < 1e-6) {
                return Err(format!(
                    "leg {leg} touches down moving up (rate {rate:+.4e}) at t = {time:.6}"
                ));
            }
        } else {
            let rate = quotient(&|s| stance_length(model, leg, s));
            if !(rate > -1e-6) {
                return Err(format!(
                    "leg {leg} lifts off shortening (rate {rate:+.4e}) at t = {time:.6}"
                ));
            }
        }
        // The reset at the event: the fixed-foot leg rate.
        y[state::dalpha(leg)] = model.fixed_foot_rate(leg, &y);
        contact.toggle(leg);
    }
    let mut worst: f64 = 0.0;
    for i in 0..PERIODIC_DIM {
        worst = worst.max((y[i + 1] - u[i]).abs());
    }
    worst = worst.max(y[state::DY].abs());
    if !(worst <= 1e-7) {
        return Err(format!("RK4 stride is not periodic: max |difference| {worst:.3e}"));
    }
    Ok(())
}

/// Asserts every orbit of `atlas` is periodic and admissible; referees
/// every `stride`-th orbit independently. Returns the orbit count.
pub fn assert_admissible(model: &Model, atlas: &Atlas, stride: usize) -> usize {
    let mut count = 0;
    let mut refereed = 0;
    for branch in &atlas.branches {
        for (i, o) in branch.orbits.iter().enumerate() {
            let record = simulate(model, &Dop853::default(), o.orbit.as_array()).unwrap();
            assert!(
                max_abs(&record.residual) <= 1e-9,
                "branch {} orbit {i}: residual",
                branch.id
            );
            let a = assess(model, o.orbit.as_array(), &record);
            assert!(
                a.is_admissible(),
                "branch {} ({}) orbit {i} at speed {}: {}",
                branch.id,
                branch.gait,
                o.speed,
                a.violation().unwrap()
            );
            if count % stride == 0 {
                referee(model, &o.orbit)
                    .unwrap_or_else(|e| panic!("branch {} orbit {i} at speed {}: referee: {e}", branch.id, o.speed));
                refereed += 1;
            }
            count += 1;
        }
    }
    eprintln!("{count} orbits admissible, {refereed} refereed independently");
    count
}
