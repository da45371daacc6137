//! The exact Jacobian of the 22 residuals, by forward-mode dual numbers
//! through the whole stride (integrator, events, resets).
//!
//! The Jacobian is taken along the columns of a basis matrix `E` (22 x m):
//! the result is `J E`. With `E = I` that is the full 22 x 22 Jacobian; with
//! `E` a basis of a symmetry subspace it is the Jacobian of the restricted
//! problem at a fraction of the cost, since the work grows with `m`.

use nalgebra::{DMatrix, DVector};

use crate::integrate::{Dop853, Stats};
use crate::model::Model;
use crate::scalar::Dual;

use super::layout::ORBIT_DIM;
use super::stride::{residual_with, StrideError};

/// Residual and Jacobian of an orbit: `residual` (22), `jacobian` = J E
/// (22 x m), the mean forward displacement `x(T)`, and integrator counts.
#[derive(Clone, Debug)]
pub struct Linearization {
    pub residual: DVector<f64>,
    pub jacobian: DMatrix<f64>,
    pub final_x: f64,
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
    Ok(Linearization { residual, jacobian, final_x: y[0].re, stats })
}

/// Residual and `J E` for the basis `E` (22 x m, m <= 22).
pub fn linearize_in(
    model: &Model,
    solver: &Dop853,
    u: &[f64; ORBIT_DIM],
    basis: &DMatrix<f64>,
) -> Result<Linearization, StrideError> {
    assert_eq!(basis.nrows(), ORBIT_DIM, "basis must have 22 rows");
    // Monomorphised sizes: the symmetry subspaces have 3, 8, 14, 18 or 22
    // directions; anything else rounds up to the next size.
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
