//! The Newton corrector: turns a guess into a true periodic orbit.
//!
//! Energy conservation makes one of the 22 residuals redundant, so orbits
//! form 1-parameter families and the 22 x 22 Jacobian has rank 21 on them.
//! The corrector is Gauss-Newton with an SVD least-squares step on the
//! residual plus an optional scalar constraint (a speed, or the
//! pseudo-arclength condition of a continuation step):
//! - without a constraint the step is the minimum-norm step (the smallest
//!   singular value, the family direction, is dropped) and the corrector
//!   lands on the nearest orbit of the family;
//! - with one the augmented 23 x m system has full column rank and the
//!   solution is unique.
//!
//! The search can be restricted to a linear symmetry subspace (an
//! orthonormal basis `E`, unknowns `u = E v`), which keeps symmetric orbits
//! exactly symmetric and makes every Jacobian cheaper.

use nalgebra::{DMatrix, DVector};

use crate::integrate::Dop853;
use crate::model::Model;

use super::admissible::{assess, Admissibility, Check};
use super::jacobian::{linearize_in, Linearization};
use super::layout::{self, OrbitVector, ORBIT_DIM};
use super::stride::{max_abs, residual_with, simulate, StrideError, StrideRecord};
use crate::step::{secant, StepControl};

/// An extra scalar equation for the corrector.
// One constraint lives per correction and none is stored in bulk, so the
// size of the arclength variant costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Constraint {
    /// None: land on the nearest orbit of the family.
    None,
    /// Apex forward speed equal to the value.
    Speed(f64),
    /// Apex pitch rate equal to the value.
    PitchRate(f64),
    /// A linear equation `gradient . u = value` (e.g. an event time at the
    /// apex section, in proportion to the period).
    Linear {
        /// Its coefficients (22 numbers).
        gradient: DVector<f64>,
        /// Its right-hand side.
        value: f64,
    },
    /// Pseudo-arclength: `tangent . (u - origin) = step`.
    Arclength {
        /// Unit tangent of the branch at `origin` (22 numbers).
        tangent: DVector<f64>,
        /// The orbit the step is taken from.
        origin: [f64; ORBIT_DIM],
        /// Step length along the tangent (Euclidean, in the 22-number layout).
        step: f64,
    },
}

impl Constraint {
    fn value_and_gradient(&self, u: &[f64; ORBIT_DIM]) -> Option<(f64, DVector<f64>)> {
        match self {
            Constraint::None => None,
            Constraint::Speed(v) => {
                let mut g = DVector::zeros(ORBIT_DIM);
                g[layout::DX] = 1.0;
                Some((u[layout::DX] - v, g))
            }
            Constraint::PitchRate(w) => {
                let mut g = DVector::zeros(ORBIT_DIM);
                g[layout::DPHI] = 1.0;
                Some((u[layout::DPHI] - w, g))
            }
            Constraint::Linear { gradient, value } => {
                let mut c = -value;
                for i in 0..ORBIT_DIM {
                    c += gradient[i] * u[i];
                }
                Some((c, gradient.clone()))
            }
            Constraint::Arclength { tangent, origin, step } => {
                let mut c = -step;
                for i in 0..ORBIT_DIM {
                    c += tangent[i] * (u[i] - origin[i]);
                }
                Some((c, tangent.clone()))
            }
        }
    }
}

/// Why a correction failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CorrectError {
    /// No damped step (the Newton step halved up to 5 times) lowered the merit
    /// max |residual, constraint| at step `iterations`; `residual` is the merit before it.
    #[error("diverged after {iterations} iterations (max |residual| {residual:.3e})")]
    Diverged {
        /// Newton steps taken, the failed one included.
        iterations: usize,
        /// The merit max |residual, constraint| before the failed step.
        residual: f64,
    },
    /// [`Corrector::max_iterations`] steps (`iterations`) did not reach the tolerance;
    /// `residual` is the merit after the last.
    #[error("did not converge in {iterations} iterations (max |residual| {residual:.3e})")]
    NotConverged {
        /// Newton steps taken.
        iterations: usize,
        /// The merit max |residual, constraint| after the last step.
        residual: f64,
    },
    /// The least-squares system was numerically singular at step `iterations` (0-based):
    /// `ratio`, its smallest kept singular value relative to the largest, was below 1e-14.
    #[error("singular Jacobian after {iterations} iterations (smallest relative singular value {ratio:.3e})")]
    Singular {
        /// Newton steps completed before the singular one.
        iterations: usize,
        /// Smallest kept singular value relative to the largest (below 1e-14).
        ratio: f64,
    },
    /// The event pattern broke: a step moved a leg's stance across the section t = 0 (with
    /// [`Corrector::hold_pattern`]), the period became <= 0, or an event time left (-T, 2T).
    #[error("event order broken: {0}")]
    EventOrder(EventOrderError),
    /// The stride reached a stance state without meaning: a hip at or below the ground, or a
    /// stance leg nearly horizontal.
    #[error("leg length non-physical: {0}")]
    NonPhysical(String),
    /// The corrector converged on a periodic orbit that is not a gait
    /// (MODEL.md §2); the orbit and the worst failing condition.
    #[error("the periodic orbit it converged on is not an admissible gait: {check}")]
    Inadmissible {
        /// The periodic orbit the corrector converged on.
        orbit: Box<OrbitVector>,
        /// The condition that fails worst on it.
        check: Check,
    },
    /// The stride could not be evaluated otherwise (the integration failed, a non-finite
    /// number).
    #[error("stride failed: {0}")]
    Stride(StrideError),
}

/// How an iterate broke the event order of its guess.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EventOrderError {
    /// The guess's period is not positive.
    #[error("period must be > 0")]
    PeriodNotPositive,
    /// A Newton step moved a leg's stance across t = 0 (with
    /// [`Corrector::hold_pattern`]).
    #[error("a leg's stance moved across the apex section (t = 0)")]
    StanceCrossedApex,
    /// A Newton step made the period non-positive.
    #[error("period became <= 0")]
    PeriodBecameNonPositive,
    /// The stride refused the event times (out of range, or a bad period).
    #[error("{0}")]
    Stride(StrideError),
}

impl From<StrideError> for CorrectError {
    fn from(e: StrideError) -> Self {
        match e {
            StrideError::EventOutOfRange { .. } | StrideError::BadPeriod(_) => {
                CorrectError::EventOrder(EventOrderError::Stride(e))
            }
            StrideError::NonPhysicalStance { .. } => CorrectError::NonPhysical(e.to_string()),
            other => CorrectError::Stride(other),
        }
    }
}

/// A corrected orbit.
#[derive(Clone, Debug)]
pub struct Corrected {
    /// The periodic orbit the correction converged on; it meets the constraint.
    pub orbit: OrbitVector,
    /// Its largest |residual| over the 22: at most [`Corrector::tolerance`] when the
    /// correction converged on it.
    pub max_abs_residual: f64,
    /// Newton steps taken.
    pub iterations: usize,
    /// Length (Euclidean, 22 numbers) of the first full Newton step: how
    /// far the guess was from the orbit, to first order (0 when the guess
    /// needed no step).
    pub first_step: f64,
    /// Newton's observed contraction: the length of the second full step
    /// over that of the first (0 when one step sufficed). Near 0 in
    /// Newton's quadratic phase; near 1 the guess was at the edge of its
    /// convergence region.
    pub contraction: f64,
    /// Its admissibility (MODEL.md §2), from the stride simulated at the
    /// end of the correction.
    pub admissibility: Admissibility,
}

/// Settings of the corrector.
#[derive(Clone, Debug)]
pub struct Corrector {
    /// The integrator the stride and its Jacobian are computed with (default: DOP853 at
    /// 1e-12).
    pub solver: Dop853,
    /// Target max |residual| (default 1e-10).
    pub tolerance: f64,
    /// Most Newton steps (default 12).
    pub max_iterations: usize,
    /// Orthonormal basis of the subspace to search in (22 x m), or `None`
    /// for the full space.
    pub basis: Option<DMatrix<f64>>,
    /// Refuse a result that is not an admissible gait (MODEL.md §2;
    /// default true). Either way the result's admissibility is assessed;
    /// `false` is for locating where a branch leaves the admissible set.
    pub require_admissible: bool,
    /// Refuse a Newton step that moves a leg's stance across the section
    /// t = 0 (default true: the guess's event pattern is kept). `false`
    /// lets the iterates cross, for locating the orbit where a stance
    /// interval reaches t = 0.
    pub hold_pattern: bool,
}

impl Default for Corrector {
    fn default() -> Self {
        Corrector {
            solver: Dop853::default(),
            tolerance: 1e-10,
            max_iterations: 12,
            basis: None,
            require_admissible: true,
            hold_pattern: true,
        }
    }
}

/// For each leg: is it in stance across t = 0? The corrector keeps this
/// pattern; a change means the Poincare section left the flight phase.
fn stance_across_zero(u: &[f64; ORBIT_DIM]) -> Option<[bool; 4]> {
    let period = u[layout::PERIOD];
    if !(period > 0.0) {
        return None;
    }
    let o = OrbitVector::from(*u);
    let mut out = [false; 4];
    for (leg, flag) in out.iter_mut().enumerate() {
        let (td, lo) = o.stance_times(leg);
        *flag = td > lo;
    }
    Some(out)
}

impl Corrector {
    /// This corrector searching in the span of `basis` (orthonormal columns, 22 x m, e.g.
    /// [`Subspace::basis`](crate::gait::Subspace::basis)), or in the full space with `None`.
    pub fn with_basis(mut self, basis: Option<DMatrix<f64>>) -> Self {
        self.basis = basis;
        self
    }

    fn basis(&self) -> DMatrix<f64> {
        self.basis
            .clone()
            .unwrap_or_else(|| DMatrix::identity(ORBIT_DIM, ORBIT_DIM))
    }

    /// Residual and `J E` at `u`.
    pub fn linearize(&self, model: &Model, u: &[f64; ORBIT_DIM]) -> Result<Linearization, StrideError> {
        linearize_in(model, &self.solver, u, &self.basis())
    }

    /// Corrects `guess` under `constraint`.
    pub fn correct(
        &self,
        model: &Model,
        guess: &OrbitVector,
        constraint: &Constraint,
    ) -> Result<Corrected, CorrectError> {
        let basis = self.basis();
        // Project the guess onto the subspace.
        let mut u = *guess.as_array();
        if self.basis.is_some() {
            let g = DVector::from_row_slice(guess.as_array());
            let p = &basis * (basis.transpose() * g);
            u.copy_from_slice(p.as_slice());
        }
        let pattern = stance_across_zero(&u).ok_or(CorrectError::EventOrder(EventOrderError::PeriodNotPositive))?;
        let m = basis.ncols();
        let has_constraint = !matches!(constraint, Constraint::None);
        let rows = ORBIT_DIM + has_constraint as usize;
        // The system matrix [J E; g^T E] of the last linearization; reused
        // (a chord step) while it keeps contracting the residual quickly.
        let mut system: Option<DMatrix<f64>> = None;
        let mut residual = DVector::zeros(rows);
        let mut merit = f64::INFINITY;
        // Lengths of the first two full Newton steps.
        let mut steps = [0.0_f64; 2];
        // The merit's ratio over the last step (none before the first).
        let mut last_rate: Option<f64> = None;
        for iteration in 0..self.max_iterations {
            let a = match system.take() {
                Some(a) => a,
                None => {
                    let lin = linearize_in(model, &self.solver, &u, &basis)?;
                    let mut a = DMatrix::zeros(rows, m);
                    a.view_mut((0, 0), (ORBIT_DIM, m)).copy_from(&lin.jacobian);
                    if let Some((_, g)) = constraint.value_and_gradient(&u) {
                        let ge = basis.transpose() * g;
                        for j in 0..m {
                            a[(ORBIT_DIM, j)] = ge[j];
                        }
                    }
                    residual.rows_mut(0, ORBIT_DIM).copy_from(&lin.residual);
                    a
                }
            };
            if let Some((c, _)) = constraint.value_and_gradient(&u) {
                residual[ORBIT_DIM] = c;
            }
            if iteration == 0 {
                merit = max_abs(residual.as_slice());
            }
            let dv = least_squares_step(&a, &residual, !has_constraint).map_err(|ratio| CorrectError::Singular {
                iterations: iteration,
                ratio,
            })?;
            let du = &basis * dv;
            if iteration < 2 {
                steps[iteration] = du.norm();
            }

            // The full step is expected to converge: simulate it with dense
            // output, which `conclude` then assesses instead of simulating
            // the orbit again (the same steps, so the same residual bit for
            // bit; a quarter more work when the guess is wrong).
            let expect_converged = expects_convergence(merit, last_rate, self.tolerance);
            // Damped step: halve until the merit (max |residual, constraint|) drops.
            let mut lambda = 1.0;
            let mut accepted = None;
            for _ in 0..6 {
                let mut trial = u;
                for i in 0..ORBIT_DIM {
                    trial[i] += lambda * du[i];
                }
                match stance_across_zero(&trial) {
                    Some(p) if p == pattern || !self.hold_pattern => {}
                    Some(_) => return Err(CorrectError::EventOrder(EventOrderError::StanceCrossedApex)),
                    None => return Err(CorrectError::EventOrder(EventOrderError::PeriodBecameNonPositive)),
                }
                let evaluated = if lambda == 1.0 && expect_converged {
                    simulate(model, &self.solver, &trial).map(|record| (record.residual, Some(record)))
                } else {
                    residual_with(model, &self.solver, &trial, &mut Default::default()).map(|(rt, _)| (rt, None))
                };
                match evaluated {
                    Ok((rt, record)) => {
                        let rmax = max_abs(&rt);
                        let mut trial_merit = rmax;
                        if let Some((c, _)) = constraint.value_and_gradient(&trial) {
                            trial_merit = trial_merit.max(c.abs());
                        }
                        if trial_merit < merit || trial_merit <= self.tolerance {
                            accepted = Some((trial, rt, record, trial_merit, rmax, lambda));
                            break;
                        }
                    }
                    Err(e @ StrideError::Integration(_)) => return Err(CorrectError::Stride(e)),
                    Err(_) => {}
                }
                lambda *= 0.5;
            }
            let Some((trial, rt, record, trial_merit, rmax, lambda)) = accepted else {
                return Err(CorrectError::Diverged {
                    iterations: iteration + 1,
                    residual: merit,
                });
            };
            // Keep the matrix for a chord step only after a full step that
            // cut the merit by 20x or more: Newton's quadratic phase.
            let contraction = trial_merit / merit;
            u = trial;
            merit = trial_merit;
            residual.rows_mut(0, ORBIT_DIM).copy_from_slice(&rt);
            let constraint_ok = constraint
                .value_and_gradient(&u)
                .map_or(true, |(c, _)| c.abs() <= 1e-12_f64.max(self.tolerance * 1e-2));
            if rmax <= self.tolerance && constraint_ok {
                let contraction = if steps[0] > 0.0 { steps[1] / steps[0] } else { 0.0 };
                return self
                    .conclude(model, OrbitVector::from(u), Some(rmax), iteration + 1, record)
                    .map(|c| Corrected {
                        first_step: steps[0],
                        contraction,
                        ..c
                    });
            }
            if lambda == 1.0 && contraction < 0.05 {
                system = Some(a);
            }
            last_rate = Some(contraction);
        }
        Err(CorrectError::NotConverged {
            iterations: self.max_iterations,
            residual: merit,
        })
    }
}

impl Corrector {
    /// The end of a correction: `orbit` assessed from its simulated stride
    /// (MODEL.md §2) and refused if it is not a gait and one is required.
    /// `max_abs_residual` is the one the correction measured, if it did;
    /// `record` the orbit's simulated stride, if the correction kept it.
    fn conclude(
        &self,
        model: &Model,
        orbit: OrbitVector,
        max_abs_residual: Option<f64>,
        iterations: usize,
        record: Option<StrideRecord>,
    ) -> Result<Corrected, CorrectError> {
        let record = match record {
            Some(record) => record,
            None => simulate(model, &self.solver, orbit.as_array())?,
        };
        let admissibility = assess(model, orbit.as_array(), &record);
        if self.require_admissible {
            if let Some(check) = admissibility.violation() {
                return Err(CorrectError::Inadmissible {
                    orbit: Box::new(orbit),
                    check,
                });
            }
        }
        Ok(Corrected {
            orbit,
            max_abs_residual: max_abs_residual.unwrap_or_else(|| max_abs(&record.residual)),
            iterations,
            first_step: 0.0,
            contraction: 0.0,
            admissibility,
        })
    }
}

/// Whether the next full step from an iterate of merit `merit` is expected
/// to reach `tolerance`. After a step that cut the merit by `last_rate`
/// the next cuts it by about as much again (a chord step contracts at a
/// steady rate; a Newton step's rate falls with the merit, so this errs on
/// the side of a plain evaluation). The first step, without a rate, is
/// expected to converge from 1e-6 (Newton from there lands below 1e-10 in
/// the atlases' corrections).
fn expects_convergence(merit: f64, last_rate: Option<f64>, tolerance: f64) -> bool {
    match last_rate {
        Some(rate) => merit * rate <= tolerance,
        None => merit <= 1e-6,
    }
}

/// The Gauss-Newton step `-A^+ b` by SVD. With `drop_smallest` the
/// smallest singular value (the family direction) is dropped. Returns the
/// smallest kept relative singular value as the error when the system is
/// numerically singular.
fn least_squares_step(a: &DMatrix<f64>, b: &DVector<f64>, drop_smallest: bool) -> Result<DVector<f64>, f64> {
    let svd = a.clone().svd(true, true);
    let u = svd.u.as_ref().expect("computed");
    let v_t = svd.v_t.as_ref().expect("computed");
    let sigma = &svd.singular_values;
    let n = sigma.len();
    let sigma_max = sigma.max();
    if !(sigma_max > 0.0) || !sigma_max.is_finite() {
        return Err(0.0);
    }
    // Order the singular values (nalgebra does not promise an order).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| sigma[j].total_cmp(&sigma[i]));
    let keep = if drop_smallest { n - 1 } else { n };
    let smallest_kept = sigma[order[keep - 1]] / sigma_max;
    if smallest_kept < 1e-14 {
        return Err(smallest_kept);
    }
    let mut step = DVector::zeros(a.ncols());
    for &k in order.iter().take(keep) {
        let coeff = u.column(k).dot(b) / sigma[k];
        step -= v_t.row(k).transpose() * coeff;
    }
    Ok(step)
}

impl Corrector {
    /// Moves along the branch of `start` (already an orbit) to apex speed
    /// `target`: speed-constrained corrections with a secant predictor and
    /// a step that halves on failure and grows on success.
    pub fn correct_to_speed(&self, model: &Model, start: &OrbitVector, target: f64) -> Result<Corrected, CorrectError> {
        let mut current = *start;
        let mut previous: Option<OrbitVector> = None;
        // A speed step: grows by 1.5 (no cap) after a correction within 4
        // Newton iterations, halves on a failure; below 1e-6 the walk gives up.
        // It starts at no less than that minimum: a target closer than it is
        // reached in one step (each step is cut to the distance left).
        let mut control = StepControl {
            step: (target - start.speed()).abs().clamp(1e-6, 0.25),
            min: 1e-6,
            max: f64::INFINITY,
            grow: 1.5,
            shrink: 0.5,
        };
        let mut total_iterations = 0;
        // The last correction: already assessed, so it is the answer once
        // it sits at the target speed.
        let mut last: Option<Corrected> = None;
        loop {
            let remaining = target - current.speed();
            if remaining.abs() <= 1e-12 {
                return match last {
                    Some(out) => Ok(Corrected {
                        iterations: total_iterations,
                        ..out
                    }),
                    None => self.conclude(model, current, None, total_iterations, None),
                };
            }
            // A failure that halves the step below the minimum has returned
            // already; this guards the control's invariant.
            if control.check().is_err() {
                return Err(CorrectError::NotConverged {
                    iterations: total_iterations,
                    residual: f64::NAN,
                });
            }
            let ds = remaining.signum() * control.step.min(remaining.abs());
            let speed = current.speed() + ds;
            // Secant predictor along the branch, scaled to the speed step.
            let mut guess = current;
            if let Some(prev) = previous {
                let dv = current.speed() - prev.speed();
                if dv.abs() > 1e-12 {
                    guess = OrbitVector(secant(&prev.0, &current.0, ds, dv));
                }
            }
            guess.0[layout::DX] = speed;
            match self.correct(model, &guess, &Constraint::Speed(speed)) {
                Ok(out) => {
                    total_iterations += out.iterations;
                    previous = Some(current);
                    current = out.orbit;
                    control.accept(out.iterations <= 4);
                    last = Some(out);
                }
                Err(e) => {
                    if control.reject().is_err() {
                        return Err(e);
                    }
                }
            }
        }
    }
}
