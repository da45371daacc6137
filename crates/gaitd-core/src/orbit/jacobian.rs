//! The exact Jacobian of the 22 residuals, by forward-mode dual numbers
//! through the stride (integrator, events, resets).
//!
//! The Jacobian is taken along the columns of a basis matrix `E` (22 x m):
//! the result is `J E`. With `E = I` that is the full 22 x 22 Jacobian; with
//! `E` a basis of a symmetry subspace it is the Jacobian of the restricted
//! problem at a fraction of the cost, since the work grows with `m`.
//!
//! Two ways, the same derivatives:
//! - **through the stride**: every unknown is a dual direction (m of them)
//!   carried through the whole stride;
//! - **composed per piece**: each piece between events is integrated with
//!   15 directions (its 14 initial states and its duration), and the
//!   piece sensitivities are chained with the derivatives of the events,
//!   ground conditions and resets. Cheaper beyond 15 directions (the half-
//!   bounding and full subspaces).
//!
//! Both differentiate the discrete map the integrator computes (step sizes
//! are taken from real parts), not an approximation of it.

use nalgebra::{DMatrix, DVector, SMatrix};

use crate::integrate::{Dop853, Stats, StepMemory};
use crate::model::{state, Model, ModelParams, STATE_DIM};
use crate::scalar::{Dual, HyperDual};

use super::layout::{self, ORBIT_DIM, PERIODIC_DIM};
use super::stride::{check_stance, event_schedule, initial_state, residual_with, EventKind, StrideError};

/// Residual and Jacobian of an orbit: `residual` (22), `jacobian` = J E
/// (22 x m), the mean forward displacement `x(T)`, and integrator counts.
#[derive(Clone, Debug)]
pub struct Linearization {
    /// The 22 residuals at the orbit, in the layout's order.
    pub residual: DVector<f64>,
    /// `J E`: the exact Jacobian of the residuals along the basis columns (22 x m; the full
    /// 22 x 22 with `E = I`).
    pub jacobian: DMatrix<f64>,
    /// `x(T)`: the forward distance the stride travels, in l0 (`x(T) / T` is the mean forward
    /// speed).
    pub final_x: f64,
    /// The integrator's work for this evaluation.
    pub stats: Stats,
}

fn evaluate<const N: usize>(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    basis: &DMatrix<f64>,
) -> Result<Linearization, StrideError> {
    let m = basis.ncols();
    debug_assert!(m <= N);
    let mut seeded = [Dual::<N>::new(0.0, [0.0; N]); ORBIT_DIM];
    for i in 0..ORBIT_DIM {
        let mut eps = [0.0; N];
        for j in 0..m {
            eps[j] = basis[(i, j)];
        }
        seeded[i] = Dual::new(u[i], eps);
    }
    let mut stats = Stats::default();
    let (r, y) = residual_with(model, solver, &seeded, &mut stats)?;
    let residual = DVector::from_iterator(ORBIT_DIM, r.iter().map(|v| v.re));
    let jacobian = DMatrix::from_fn(ORBIT_DIM, m, |i, j| r[i].eps[j]);
    Ok(Linearization {
        residual,
        jacobian,
        final_x: y[0].re,
        stats,
    })
}

/// Sensitivities of the state along the stride: d y / d u (14 x 22).
type StateSensitivity = SMatrix<f64, STATE_DIM, ORBIT_DIM>;

/// The derivative (1 x 22) of an event time: its own unknown, shifted by
/// the period where it was wrapped into [0, T].
fn event_time_derivative(u: &[f64; ORBIT_DIM], index: usize) -> SMatrix<f64, 1, ORBIT_DIM> {
    let mut d = SMatrix::<f64, 1, ORBIT_DIM>::zeros();
    d[index] = 1.0;
    let (raw, period) = (u[index], u[layout::PERIOD]);
    if raw < 0.0 {
        d[layout::PERIOD] += 1.0;
    } else if raw > period {
        d[layout::PERIOD] -= 1.0;
    }
    d
}

/// Gradient (1 x 14) of a scalar function of the state.
fn state_gradient(
    y: &[f64; STATE_DIM],
    f: impl Fn(&[Dual<STATE_DIM>; STATE_DIM]) -> Dual<STATE_DIM>,
) -> SMatrix<f64, 1, STATE_DIM> {
    let seeded: [Dual<STATE_DIM>; STATE_DIM] = std::array::from_fn(|i| Dual::variable(y[i], i));
    SMatrix::<f64, 1, STATE_DIM>::from_row_slice(&f(&seeded).eps)
}

/// Residual and full 22 x 22 Jacobian, composed per piece (see the module
/// documentation). Follows [`super::stride::run_stride`] step by step.
fn evaluate_composed(model: &Model, solver: &Dop853, u: &[f64; ORBIT_DIM]) -> Result<Linearization, StrideError> {
    const PIECE: usize = STATE_DIM + 1;
    let (mut contact, events) = event_schedule(u)?;
    let mut stats = Stats::default();
    let mut memory = StepMemory::default();
    let mut residual = DVector::zeros(ORBIT_DIM);
    let mut jacobian = DMatrix::zeros(ORBIT_DIM, ORBIT_DIM);
    let mut y = initial_state(u);
    let mut dy = StateSensitivity::zeros();
    for i in 0..PERIODIC_DIM {
        dy[(i + 1, i)] = 1.0;
    }
    let mut t_prev = 0.0;
    let mut dt_prev = SMatrix::<f64, 1, ORBIT_DIM>::zeros();
    // One piece: y and dy carried over `duration` (with derivative
    // `d_duration`) in the current contact set.
    let mut piece = |contact,
                     y: &mut [f64; STATE_DIM],
                     dy: &mut StateSensitivity,
                     duration: f64,
                     d_duration: SMatrix<f64, 1, ORBIT_DIM>|
     -> Result<(), StrideError> {
        let y0: [Dual<PIECE>; STATE_DIM] = std::array::from_fn(|i| Dual::variable(y[i], i));
        let end = solver.integrate(
            &model.phase(contact),
            y0,
            Dual::variable(duration, STATE_DIM),
            &mut memory,
            &mut stats,
        )?;
        let mut phi = SMatrix::<f64, STATE_DIM, STATE_DIM>::zeros();
        let mut by_duration = SMatrix::<f64, STATE_DIM, 1>::zeros();
        for i in 0..STATE_DIM {
            y[i] = end[i].re;
            for j in 0..STATE_DIM {
                phi[(i, j)] = end[i].eps[j];
            }
            by_duration[i] = end[i].eps[STATE_DIM];
        }
        *dy = phi * *dy + by_duration * d_duration;
        Ok(())
    };
    for event in events.iter() {
        check_stance(model, contact, &y)?;
        let index = match event.kind {
            EventKind::Touchdown => layout::touchdown(event.leg),
            EventKind::Liftoff => layout::liftoff(event.leg),
        };
        let dt = event_time_derivative(u, index);
        piece(contact, &mut y, &mut dy, event.time - t_prev, dt - dt_prev)?;
        // Ground condition at the event.
        let leg = event.leg;
        residual[index] = model.ground_clearance(leg, &y);
        let row = state_gradient(&y, |z| model.ground_clearance(leg, z)) * dy;
        jacobian.row_mut(index).copy_from(&row);
        // Reset: dalpha of the leg becomes the fixed-foot rate.
        let rate = state_gradient(&y, |z| model.fixed_foot_rate(leg, z)) * dy;
        model.reset(leg, &mut y);
        dy.row_mut(state::dalpha(leg)).copy_from(&rate);
        contact.toggle(leg);
        t_prev = event.time;
        dt_prev = dt;
    }
    check_stance(model, contact, &y)?;
    let mut d_period = SMatrix::<f64, 1, ORBIT_DIM>::zeros();
    d_period[layout::PERIOD] = 1.0;
    piece(contact, &mut y, &mut dy, u[layout::PERIOD] - t_prev, d_period - dt_prev)?;
    for i in 0..PERIODIC_DIM {
        residual[i] = y[i + 1] - u[i];
        let mut row = dy.row(i + 1).into_owned();
        row[i] -= 1.0;
        jacobian.row_mut(i).copy_from(&row);
    }
    residual[layout::PERIOD] = y[state::DY];
    jacobian.row_mut(layout::PERIOD).copy_from(&dy.row(state::DY));
    Ok(Linearization {
        residual,
        jacobian,
        final_x: y[state::X],
        stats,
    })
}

/// Residual and `J E` for the basis `E` (22 x m, m <= 22).
pub fn linearize_in(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    basis: &DMatrix<f64>,
) -> Result<Linearization, StrideError> {
    // Beyond 15 directions (the 18- and 22-direction subspaces) the
    // per-piece composition is cheaper.
    if basis.ncols() <= STATE_DIM || basis.ncols() > ORBIT_DIM {
        return linearize_through_stride(model, solver, u, basis);
    }
    assert_eq!(basis.nrows(), ORBIT_DIM, "basis must have 22 rows");
    let full = evaluate_composed(model, solver, u)?;
    let jacobian = if basis.ncols() == ORBIT_DIM && basis.is_identity(0.0) {
        full.jacobian
    } else {
        &full.jacobian * basis
    };
    Ok(Linearization { jacobian, ..full })
}

/// Residual and `J E` by dual numbers through the whole stride, for any
/// basis (tests compare it with the per-piece composition). Monomorphised
/// sizes: the symmetry subspaces have 5, 8, 14, 18 or 22 directions;
/// anything else rounds up to the next size.
pub fn linearize_through_stride(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    basis: &DMatrix<f64>,
) -> Result<Linearization, StrideError> {
    assert_eq!(basis.nrows(), ORBIT_DIM, "basis must have 22 rows");
    match basis.ncols() {
        0..=4 => evaluate::<4>(model, solver, u, basis),
        5..=8 => evaluate::<8>(model, solver, u, basis),
        9..=14 => evaluate::<14>(model, solver, u, basis),
        15..=18 => evaluate::<18>(model, solver, u, basis),
        19..=22 => evaluate::<22>(model, solver, u, basis),
        m => panic!("basis with {m} columns exceeds the 22 unknowns"),
    }
}

/// Residual and the full 22 x 22 Jacobian.
pub fn linearize(model: &Model, solver: &Dop853, u: &[f64; ORBIT_DIM]) -> Result<Linearization, StrideError> {
    linearize_in(model, solver, u, &DMatrix::identity(ORBIT_DIM, ORBIT_DIM))
}

/// The exact derivative of the 22 residuals at the orbit `u` (held fixed)
/// along `direction` in parameter space (`direction.pitch_inertia = 1`:
/// d residual / dJ), by a dual number whose one derivative part the
/// model's coefficients carry (`Model::differentiated`) through the same
/// stride, events and resets as the residual.
pub fn parameter_derivative(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    direction: &ModelParams,
) -> Result<DVector<f64>, StrideError> {
    let differentiated = model.differentiated(direction);
    let seeded = u.map(|v| Dual::<1>::new(v, [0.0]));
    let (r, _) = residual_with(&differentiated, solver, &seeded, &mut Stats::default())?;
    Ok(DVector::from_iterator(ORBIT_DIM, r.iter().map(|v| v.eps[0])))
}

/// The exact mixed second derivative of the 22 residuals at the orbit `u`:
/// `d/de1 d/de2 F(u + e1 a + e2 b; p + e1 dp)`, that is
/// `D²F[a, b] + D_p D F[dp, b]` (`dp` = `direction` in parameter space, or
/// none): how the Jacobian along `b` changes when the orbit moves along
/// `a` and the model along `direction`. One stride on hyper-dual numbers
/// ([`HyperDual`]), the parameter carried by the model's coefficients as
/// in [`parameter_derivative`]. A bifurcation point's sensitivity needs it
/// ([`crate::sensitivity`]); the solvers do not.
pub fn mixed_second_derivative(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    a: &[f64; ORBIT_DIM],
    direction: Option<&ModelParams>,
    b: &[f64; ORBIT_DIM],
) -> Result<DVector<f64>, StrideError> {
    let differentiated = direction.map(|d| model.differentiated(d));
    let model = differentiated.as_ref().unwrap_or(model);
    let seeded: [HyperDual; ORBIT_DIM] = std::array::from_fn(|i| HyperDual::new(u[i], a[i], b[i]));
    let (r, _) = residual_with(model, solver, &seeded, &mut Stats::default())?;
    Ok(DVector::from_iterator(ORBIT_DIM, r.iter().map(|v| v.e12)))
}

/// Central finite differences of the residual (tests and checks only; the
/// solvers use [`linearize`]).
pub fn finite_difference_jacobian(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    step: f64,
) -> Result<DMatrix<f64>, StrideError> {
    let mut jac = DMatrix::zeros(ORBIT_DIM, ORBIT_DIM);
    for j in 0..ORBIT_DIM {
        let h = step * u[j].abs().max(1.0);
        let mut plus = *u;
        let mut minus = *u;
        plus[j] += h;
        minus[j] -= h;
        let rp = residual_with(model, solver, &plus, &mut Stats::default())?.0;
        let rm = residual_with(model, solver, &minus, &mut Stats::default())?.0;
        for i in 0..ORBIT_DIM {
            jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
    Ok(jac)
}
