//! How the ends of a gait's speed interval move with the model's
//! parameters: d(speed of the end)/d(parameter), exact, from the implicit
//! function theorem on the orbit's defining equations (issue #16).
//!
//! A branch in a symmetry subspace with basis `E` (22 x m) is the curve
//! `F(E z; p) = 0` of the 22 residuals; `J E` has rank m - 1 on it and its
//! null vector is the tangent `t`. Changing a parameter by `dp` moves the
//! curve by `dz` with `J E dz = -F_p dp` (`F_p` exact, by a dual number
//! through the stride: [`parameter_derivative`]), up to a multiple of `t`.
//! The ends this module differentiates:
//! - **a fold in speed** (the tangent's speed component `t_v` is zero, the
//!   slowest or fastest orbit of a stretch of branch): the fold's speed is
//!   stationary along the curve, so to first order it moves with the curve,
//!   `dv/dp = (E dz)_v` for the least-norm `dz`, whatever multiple of `t` is
//!   added (MODEL.md §3 gives the speed as the layout's first number);
//! - **a gait switch** (apex pitch rate `dphi = 0`, where gathered turns
//!   extended, MODEL.md §3): `dz` solves `[J E; e_dphi^T E] dz = [-F_p; 0]`,
//!   so the orbit stays a switch, and `dv/dp = (E dz)_v`. Not where the
//!   branch crosses a family of orbits with dphi = 0 throughout (the
//!   reference gallop loop crosses the pacing family, left legs together
//!   and right legs together with phi = dphi = 0, at its GG/GE switch):
//!   that family's tangent keeps dphi = 0, so the bordered system is
//!   singular, and the switch moves as a bifurcation point of that family,
//!   which is not differentiated here (`None`; a least-norm solution gave
//!   +0.029 per unit of leg stiffness where atlases either side move the
//!   switch by -0.063).
//!
//! - **a symmetry-breaking bifurcation point** by a leg swap (B-G: a
//!   branch in `P` whose daughters live in `C`, `W` the breaking
//!   directions): the block `W^T J W` is singular there, with left and
//!   right null vectors `l`, `r` (lifted to the layout by `W`). Along the
//!   mother branch at speed `v`, `u(v, p)` with `[J E; e_v^T E] du =
//!   [-F_p dp; dv]`, the test `g(v, p) = l^T J(u(v, p); p) r` vanishes at
//!   the point, so `dv/dp = -g_p / g_v`, where `g_p = l^T (D²F[du_p, r] +
//!   D_p DF[r])` and `g_v = l^T D²F[du_v, r]`: mixed second derivatives of
//!   the residual, exact, from one stride on hyper-dual numbers
//!   ([`mixed_second_derivative`]).
//!
//! - **point A** (pronking into bounding, `C` the bounding basis): hind =
//!   front is not the fixed space of a leg swap, so there is no block
//!   structure; instead `J_C = C^T J C` has a second null vector there
//!   besides the tangent. `r` is the null vector orthogonal to the
//!   tangent; the left null vector `w` that persists along the branch
//!   drops out (`w^T dJ_C r = -dw^T J_C r = 0`), so `l` is any other left
//!   null vector, and `dv/dp = -g_p / g_v` as above.
//!
//! A branch that ran back into a smaller subspace next to a located point
//! (the gallop loop from F returns at G; the half-bound loops of the
//! reference model return into bounding at A) ends at that point, and
//! moves with it.
//!
//! Folds and switches need only first derivatives. A parameter that breaks
//! the subspace's symmetry (`lb` or `kr` on a pronking branch) leaves `F_p`
//! outside the range of `J E`: the gait does not persist as such, and no
//! derivative is reported for it.
//!
//! - **an admissibility boundary** (the branch's last orbit, located where
//!   a condition of MODEL.md §2 reaches zero margin): the margin `m` of
//!   that condition, at the same leg and event or time
//!   ([`margin_of`]), is differentiated on dual numbers through the
//!   stride; `[J E; (dm/du)^T E] dz = [-F_p; -m_p]` keeps it a boundary
//!   orbit, and `dv/dp = (E dz)_v`, as at a gait switch.
//!
//! Not differentiated (named, with `None`): a branch that returns into a
//! subspace away from any located point, or that ends for another reason
//! (a step below the minimum, the event order).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::atlas::{Atlas, BranchOrbit, JOINED_NEAR_POINT};
use crate::bifurcation::Breaking;
use crate::continuation::{point, Point, StopReason};
use crate::gait::{counts_as, Gait, Subspace, GAIT_SWITCH_PITCH_RATE};
use crate::integrate::Dop853;
use crate::locus::Parameter;
use crate::model::{Model, ModelParams};
use crate::orbit::admissible::margin_of;
use crate::orbit::jacobian::{mixed_second_derivative, parameter_derivative};
use crate::orbit::layout::{self, ORBIT_DIM};
use crate::orbit::{Check, Constraint, Corrector, OrbitVector};
use crate::scalar::Dual;

pub use crate::continuation::FOLD_TANGENT_SPEED;

/// A parameter breaks a subspace's symmetry when the part of `F_p` outside
/// the range of `J E` is more than this fraction of it.
const SYMMETRY_BROKEN: f64 = 1e-6;

/// The accuracy of a residual's derivative under the integrator's default
/// tolerance: parts of `F_p` below it are noise.
const RESIDUAL_ACCURACY: f64 = 1e-9;

/// An orbit this close to a subspace lies in it.
const IN_SUBSPACE: f64 = 1e-9;

/// At point A the second smallest singular value of the Jacobian in the
/// bounding subspace is below this fraction of the largest (it is located
/// to 1e-8 in speed); else it is not taken for a branch point.
const BRANCH_POINT_SINGULAR: f64 = 1e-6;

/// A branch's last orbit is a located admissibility boundary where the
/// condition's margin is within this of zero.
const BOUNDARY_MARGIN: f64 = 1e-6;

/// What ends a gait's speed interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "detail")]
pub enum EndKind {
    /// A fold in speed of the branch (located, `|t_v| <=` [`FOLD_TANGENT_SPEED`]).
    Fold,
    /// A gait switch (`|dphi| <=` [`GAIT_SWITCH_PITCH_RATE`]) into the named gait.
    GaitSwitch(Gait),
    /// The bifurcation point (its label) a daughter branch starts at.
    BifurcationPoint(String),
    /// The end of the branch, and why it ended.
    BranchEnd(StopReason),
}

/// One end of one of a gait's speed intervals, and how it moves.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct IntervalEnd {
    /// The gait whose interval it ends.
    pub gait: Gait,
    /// The lower end of its interval (else the upper).
    pub lower: bool,
    /// The end's apex speed (the located fold's, for a fold).
    pub speed: f64,
    /// The end as [`Atlas::intervals`] gives it (the slowest or fastest
    /// sampled orbit, for a fold).
    pub interval_speed: f64,
    /// What the end is.
    pub kind: EndKind,
    /// The orbit at the end.
    pub orbit: OrbitVector,
    /// The subspace of the branch it is on.
    pub subspace: Subspace,
    /// `d speed / d parameter` for each of [`Parameter::ALL`], in model
    /// units; `None` where this kind of end is not differentiated or the
    /// parameter breaks the branch's symmetry.
    pub derivatives: Vec<(Parameter, Option<f64>)>,
}

/// The unit direction of `parameter` in parameter space.
pub fn direction(parameter: Parameter) -> ModelParams {
    let zero = ModelParams {
        leg_stiffness: 0.0,
        swing_stiffness: 0.0,
        pitch_inertia: 0.0,
        leg_length: 0.0,
        com_from_hind_hip: 0.0,
        stiffness_ratio: 0.0,
    };
    parameter.set(&zero, 1.0)
}

/// The linear system at `orbit`: the full Jacobian `J`, `J E`, `-F_p` and
/// the basis `E`, or `None` if its stride fails.
struct LinearSystem {
    jacobian: DMatrix<f64>,
    je: DMatrix<f64>,
    rhs: DVector<f64>,
    basis: DMatrix<f64>,
}

fn linear_system(model: &Model, subspace: Subspace, orbit: &OrbitVector, parameter: Parameter) -> Option<LinearSystem> {
    let solver = Dop853::default();
    let basis = subspace.basis();
    let lin = crate::orbit::jacobian::linearize(model, &solver, orbit.as_array()).ok()?;
    let fp = parameter_derivative(model, &solver, orbit.as_array(), &direction(parameter)).ok()?;
    Some(LinearSystem {
        je: &lin.jacobian * &basis,
        jacobian: lin.jacobian,
        rhs: -fp,
        basis,
    })
}

/// `[J E; row^T]`: `J E` with one more row, `row(j)` in column `j`.
fn bordered(je: &DMatrix<f64>, row: impl Fn(usize) -> f64) -> DMatrix<f64> {
    let m = je.ncols();
    let mut a = DMatrix::zeros(ORBIT_DIM + 1, m);
    a.view_mut((0, 0), (ORBIT_DIM, m)).copy_from(je);
    for j in 0..m {
        a[(ORBIT_DIM, j)] = row(j);
    }
    a
}

/// `[rhs; last]`.
fn with_last(rhs: &DVector<f64>, last: f64) -> DVector<f64> {
    let mut b = DVector::zeros(ORBIT_DIM + 1);
    b.rows_mut(0, ORBIT_DIM).copy_from(rhs);
    b[ORBIT_DIM] = last;
    b
}

/// Least-squares `a x = b` by SVD, keeping the singular values above
/// `1e-10` of the largest; with `drop_smallest` the smallest is dropped
/// too (the branch's tangent). `None` if `b` is not in the range to
/// [`SYMMETRY_BROKEN`].
fn solve(a: DMatrix<f64>, b: &DVector<f64>, drop_smallest: bool) -> Option<DVector<f64>> {
    let svd = a.clone().svd(true, true);
    let (u, v_t) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
    let sigma = &svd.singular_values;
    let max = sigma.max();
    let least = crate::continuation::smallest(sigma);
    let mut x = DVector::zeros(a.ncols());
    for k in 0..sigma.len() {
        if (drop_smallest && k == least) || !(sigma[k] > 1e-10 * max) {
            continue;
        }
        let coefficient = u.column(k).dot(b) / sigma[k];
        x += v_t.row(k).transpose() * coefficient;
    }
    let off = (&a * &x - b).norm();
    // Relative to `b`, and to the residual's own accuracy where `b` is
    // that small (a parameter the orbit does not feel: J on an orbit
    // without pitching).
    (off <= SYMMETRY_BROKEN * b.norm() + RESIDUAL_ACCURACY).then_some(x)
}

/// Below this smallest singular value relative to the largest, the
/// bordered system of a gait switch is singular: the switch is a crossing
/// (module doc). About 2e-15 at the reference gallop loop's; 5e-6 to 4e-4
/// at the 18 switches of the models with lb = 0.4, 0.45, 0.55 and 0.6.
const CROSSING: f64 = 1e-8;

/// `d v / d parameter` at a fold of a branch in `subspace` (module doc).
pub fn fold_speed_derivative(
    model: &Model,
    subspace: Subspace,
    fold: &OrbitVector,
    parameter: Parameter,
) -> Option<f64> {
    let LinearSystem { je, rhs, basis, .. } = linear_system(model, subspace, fold, parameter)?;
    let dz = solve(je, &rhs, true)?;
    Some((basis * dz)[layout::DX])
}

/// `d v / d parameter` at a gait switch of a branch in `subspace` (module
/// doc); `None` at a switch where the branch crosses a family of orbits
/// with dphi = 0 throughout (module doc).
pub fn switch_speed_derivative(
    model: &Model,
    subspace: Subspace,
    switch: &OrbitVector,
    parameter: Parameter,
) -> Option<f64> {
    let LinearSystem { je, rhs, basis, .. } = linear_system(model, subspace, switch, parameter)?;
    let a = bordered(&je, |j| basis[(layout::DPHI, j)]);
    let sigma = a.singular_values();
    if !(sigma.min() > CROSSING * sigma.max()) {
        return None;
    }
    let dz = solve(a, &with_last(&rhs, 0.0), false)?;
    Some((basis * dz)[layout::DX])
}

/// `d v / d parameter` at a symmetry-breaking bifurcation point on a branch
/// in `from` whose daughters live in `into` (module doc): a breaking by a
/// leg swap (points B-G and their kin, [`Breaking::mirror`]) or pronking
/// into bounding (point A); `None` at a fold of the mother branch, or
/// where the parameter breaks `from`'s symmetry.
pub fn bifurcation_speed_derivative(
    model: &Model,
    from: Subspace,
    into: Subspace,
    point: &OrbitVector,
    parameter: Parameter,
) -> Option<f64> {
    let breaking = Breaking { from, into };
    if breaking.mirror().is_none() && (from, into) != (Subspace::Pronking, Subspace::Bounding) {
        return None;
    }
    let solver = Dop853::default();
    let LinearSystem {
        jacobian,
        je,
        rhs,
        basis,
    } = linear_system(model, from, point, parameter)?;
    // The mother branch through the point at fixed speed: how it moves
    // with the parameter (`du_p`) and along the speed (`du_v`).
    let a = bordered(&je, |j| basis[(layout::DX, j)]);
    let du_p = &basis * solve(a.clone(), &with_last(&rhs, 0.0), false)?;
    let du_v = &basis * solve(a, &with_last(&DVector::zeros(ORBIT_DIM), 1.0), false)?;
    let array = |v: &DVector<f64>| -> [f64; ORBIT_DIM] { std::array::from_fn(|i| v[i]) };
    let second = |du: &DVector<f64>, dp: Option<&ModelParams>, right: &DVector<f64>| {
        mixed_second_derivative(model, &solver, point.as_array(), &array(du), dp, &array(right)).ok()
    };
    let (left, right) = if breaking.mirror().is_some() {
        // The breaking block W^T J W is singular at the point: its left
        // and right null vectors, in the 22-number layout.
        let w = from.breaking_directions(into);
        let block = w.transpose() * &jacobian * &w;
        let svd = block.svd(true, true);
        let k = crate::continuation::smallest(&svd.singular_values);
        (
            &w * svd.u.as_ref()?.column(k),
            &w * svd.v_t.as_ref()?.row(k).transpose(),
        )
    } else {
        // Point A: J restricted to C (basis `c`) has a second null vector
        // there besides the branch's tangent. `right`: the null vector
        // orthogonal to the tangent. `left`: a left null vector; the one
        // that persists along the branch (`w`, with `w^T J_C = 0` on it)
        // contributes nothing, since `w^T dJ_C right = -dw^T J_C right =
        // 0`, so any other gives the same ratio; the combination that
        // sees the most of `g_v` is taken.
        let c = into.basis();
        let block = c.transpose() * &jacobian * &c;
        let svd = block.svd(true, true);
        let sigma = &svd.singular_values;
        let mut order: Vec<usize> = (0..sigma.len()).collect();
        order.sort_by(|a, b| sigma[*a].total_cmp(&sigma[*b]));
        let (i, j) = (order[0], order[1]);
        if !(sigma[j] <= BRANCH_POINT_SINGULAR * sigma.max()) {
            return None;
        }
        let (u, v_t) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
        let tangent = c.transpose() * &du_v;
        let (ki, kj) = (v_t.row(i).transpose(), v_t.row(j).transpose());
        let (qi, qj) = (ki.dot(&tangent), kj.dot(&tangent));
        let right = &c * (&ki * -qj + &kj * qi);
        let right = &right / right.norm();
        let d_v = c.transpose() * second(&du_v, None, &right)?;
        let (li, lj) = (u.column(i).into_owned(), u.column(j).into_owned());
        let left = &c * (&li * li.dot(&d_v) + &lj * lj.dot(&d_v));
        (&left / left.norm(), right)
    };
    // g(v, p) = left^T J(u(v, p); p) right vanishes at the point, and on
    // the mother branch it vanishes where the point moves to:
    // dv/dp = -g_p / g_v.
    let g_p = left.dot(&second(&du_p, Some(&direction(parameter)), &right)?);
    let g_v = left.dot(&second(&du_v, None, &right)?);
    let d = -g_p / g_v;
    d.is_finite().then_some(d)
}

/// `d v / d parameter` where a branch in `subspace` leaves the admissible
/// set (module doc): its located boundary orbit, where `check`'s margin
/// `m` is zero ([`margin_of`]), stays one, `[J E; (dm/du)^T E] dz =
/// [-F_p; -m_p]`, and `dv/dp = (E dz)_v`.
pub fn boundary_speed_derivative(
    model: &Model,
    subspace: Subspace,
    boundary: &OrbitVector,
    check: &Check,
    parameter: Parameter,
) -> Option<f64> {
    let LinearSystem { je, rhs, basis, .. } = linear_system(model, subspace, boundary, parameter)?;
    let solver = Dop853::default();
    // The condition's worst case on the boundary orbit itself (the stop
    // reason's is that of the step that failed past it), at zero margin.
    let (_, admissibility) = crate::orbit::admissible::evaluate(model, boundary.as_array()).ok()?;
    let check = admissibility.check(check.condition);
    if !(check.margin.abs() <= BOUNDARY_MARGIN) {
        return None;
    }
    let check = &check;
    let m = je.ncols();
    // dm/du along the basis columns (one dual direction each), and dm/dp.
    let seeded: [Dual<ORBIT_DIM>; ORBIT_DIM] = std::array::from_fn(|i| {
        let mut eps = [0.0; ORBIT_DIM];
        for j in 0..m {
            eps[j] = basis[(i, j)];
        }
        Dual::new(boundary.0[i], eps)
    });
    let along = margin_of(model, &solver, &seeded, check)?.ok()?;
    let differentiated = model.differentiated(&direction(parameter));
    let fixed: [Dual<1>; ORBIT_DIM] = std::array::from_fn(|i| Dual::new(boundary.0[i], [0.0]));
    let m_p = margin_of(&differentiated, &solver, &fixed, check)?.ok()?.eps[0];
    let a = bordered(&je, |j| along.eps[j]);
    let dz = solve(a, &with_last(&rhs, -m_p), false)?;
    Some((basis * dz)[layout::DX])
}

/// The fold of the branch in `subspace` between the orbits `a` and `c`,
/// next to `b` (three consecutive orbits, `b` the slowest or fastest):
/// the orbit where the tangent's speed component vanishes, by regula falsi
/// (Illinois) on the pseudo-arclength from `b`, each trial a correction.
pub fn locate_fold(
    model: &Model,
    subspace: Subspace,
    a: &OrbitVector,
    b: &OrbitVector,
    c: &OrbitVector,
) -> Option<OrbitVector> {
    let along = DVector::from_iterator(ORBIT_DIM, (0..ORBIT_DIM).map(|i| c.0[i] - a.0[i]));
    let mid = point(model, subspace, *b, &along).ok()?;
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let offset = |o: &OrbitVector| (0..ORBIT_DIM).map(|i| mid.tangent[i] * (o.0[i] - b.0[i])).sum::<f64>();
    let at = |s: f64| -> Option<Point> {
        let (guess, constraint) = step_from(&mid, s);
        let c = corrector.correct(model, &guess, &constraint).ok()?;
        point(model, subspace, c.orbit, &mid.tangent).ok()
    };
    let g = |p: &Point| p.tangent[layout::DX];
    let g0 = g(&mid);
    if g0.abs() <= FOLD_TANGENT_SPEED {
        return Some(*b);
    }
    // The side of b the fold is on: where t_v has the other sign.
    let (sa, sc) = (offset(a), offset(c));
    let pa = point(model, subspace, *a, &mid.tangent).ok()?;
    let pc = point(model, subspace, *c, &mid.tangent).ok()?;
    let (mut lo, mut hi) = if (g(&pa) >= 0.0) != (g0 >= 0.0) {
        ((sa, g(&pa)), (0.0, g0))
    } else if (g(&pc) >= 0.0) != (g0 >= 0.0) {
        ((0.0, g0), (sc, g(&pc)))
    } else {
        return None;
    };
    let width = (hi.0 - lo.0).abs();
    let mut side = 0;
    for _ in 0..60 {
        let s = (lo.0 * hi.1 - hi.0 * lo.1) / (hi.1 - lo.1);
        let s = if s.is_finite() && (s - lo.0) * (s - hi.0) < 0.0 {
            s
        } else {
            0.5 * (lo.0 + hi.0)
        };
        let p = at(s)?;
        let f = g(&p);
        if f.abs() <= FOLD_TANGENT_SPEED {
            return Some(p.orbit);
        }
        if (f >= 0.0) == (lo.1 >= 0.0) {
            lo = (s, f);
            if side == -1 {
                hi.1 *= 0.5;
            }
            side = -1;
        } else {
            hi = (s, f);
            if side == 1 {
                lo.1 *= 0.5;
            }
            side = 1;
        }
        if (hi.0 - lo.0).abs() <= 1e-15 * width {
            return Some(p.orbit);
        }
    }
    None
}

/// The pseudo-arclength guess and constraint at `s` from `p`.
fn step_from(p: &Point, s: f64) -> (OrbitVector, Constraint) {
    let mut guess = p.orbit;
    for i in 0..ORBIT_DIM {
        guess.0[i] += s * p.tangent[i];
    }
    let constraint = Constraint::Arclength {
        tangent: p.tangent.clone(),
        origin: *p.orbit.as_array(),
        step: s,
    };
    (guess, constraint)
}

/// The ends of each of `gait`'s speed intervals on the atlas
/// ([`Atlas::intervals`]), what each is, and how its speed moves with each
/// parameter. An end at the edge of the atlas's speed window is left out
/// (it is the window's, not the gait's).
pub fn interval_ends(atlas: &Atlas, gait: Gait) -> Vec<IntervalEnd> {
    let mut out = Vec::new();
    for (lo, hi) in atlas.intervals(gait) {
        for (speed, lower) in [(lo, true), (hi, false)] {
            if let Some(end) = find_end(atlas, gait, speed, lower) {
                out.push(end);
            }
        }
    }
    for end in &mut out {
        end.derivatives = Parameter::ALL
            .iter()
            .map(|&p| (p, end_speed_derivative(atlas, end, p)))
            .collect();
    }
    out
}

/// `d speed / d parameter` of an end of the atlas, by its kind; `None`
/// where the kind is not differentiated (a branch's own end) or the
/// parameter breaks the symmetry that defines it.
fn end_speed_derivative(atlas: &Atlas, end: &IntervalEnd, parameter: Parameter) -> Option<f64> {
    let model = &atlas.model;
    match &end.kind {
        EndKind::Fold => fold_speed_derivative(model, end.subspace, &end.orbit, parameter),
        EndKind::GaitSwitch(_) => switch_speed_derivative(model, end.subspace, &end.orbit, parameter),
        EndKind::BifurcationPoint(label) => {
            let b = atlas.bifurcations.iter().find(|b| &b.label == label)?;
            let from = atlas.branches.get(b.on_branch)?.subspace;
            bifurcation_speed_derivative(model, from, b.into, &b.orbit, parameter)
        }
        EndKind::BranchEnd(StopReason::Inadmissible(check)) => {
            boundary_speed_derivative(model, end.subspace, &end.orbit, check, parameter)
        }
        EndKind::BranchEnd(_) => None,
    }
}

/// The orbit of `gait` at `speed` that ends an interval, classified (and
/// a fold located).
fn find_end(atlas: &Atlas, gait: Gait, speed: f64, lower: bool) -> Option<IntervalEnd> {
    let model = &atlas.model;
    for branch in &atlas.branches {
        let orbits = &branch.orbits;
        let of = |o: &BranchOrbit| counts_as(o.gait, o.orbit.pitch_rate(), gait);
        // The orbit at the end: of the gait, or a junction beside a run of
        // it (where `Atlas::intervals` ends the run).
        let Some(i) = (0..orbits.len()).find(|&i| {
            let o = &orbits[i];
            o.speed == speed
                && (of(o)
                    || (branch.is_junction(o)
                        && [orbits.get(i.wrapping_sub(1)), orbits.get(i + 1)]
                            .into_iter()
                            .flatten()
                            .any(of)))
        }) else {
            continue;
        };
        let o = &orbits[i];
        let end = |kind: EndKind, orbit: OrbitVector, located: f64| IntervalEnd {
            gait,
            lower,
            speed: located,
            interval_speed: speed,
            kind,
            orbit,
            subspace: branch.subspace,
            derivatives: Vec::new(),
        };
        // A daughter's first orbit is its bifurcation point (a junction,
        // where `Atlas::intervals` starts its runs).
        if i == 0 {
            if let Some(b) = branch
                .from_bifurcation
                .and_then(|id| atlas.bifurcations.iter().find(|b| b.id == id))
            {
                return Some(end(EndKind::BifurcationPoint(b.label.clone()), o.orbit, b.speed));
            }
        }
        // A junction elsewhere (where the branch returns into its parent, at
        // a speed extremum of the daughter, or crosses another subspace):
        // the bifurcation point the atlas located there from the other
        // side, if any.
        if branch.is_junction(o) {
            let at = o.gait.subspace();
            let point = atlas
                .bifurcations
                .iter()
                .filter(|b| crate::continuation::distance_to(at, b.orbit.as_array()) <= IN_SUBSPACE)
                .map(|b| ((b.orbit.0 - o.orbit.0).norm(), b))
                .filter(|(d, _)| *d <= JOINED_NEAR_POINT)
                .min_by(|x, y| x.0.total_cmp(&y.0));
            return Some(match point {
                Some((_, b)) => end(EndKind::BifurcationPoint(b.label.clone()), o.orbit, b.speed),
                None => end(EndKind::BranchEnd(branch.stop_reason.clone()), o.orbit, o.speed),
            });
        }
        // (A junction is never a switch of the branch's own gaits, though
        // a pronking one has dphi = 0: the reference half-bounding
        // branches end at A.)
        if o.dphi.abs() <= GAIT_SWITCH_PITCH_RATE && branch.subspace != Subspace::Pronking {
            let other = [orbits.get(i.wrapping_sub(1)), orbits.get(i + 1)]
                .into_iter()
                .flatten()
                .map(|n| n.gait)
                .find(|&g| g != gait)
                .unwrap_or(gait);
            return Some(end(EndKind::GaitSwitch(other), o.orbit, o.speed));
        }
        if i > 0 && i + 1 < orbits.len() {
            let (a, c) = (&orbits[i - 1], &orbits[i + 1]);
            let beyond = |n: f64| if lower { n > speed } else { n < speed };
            if beyond(a.speed) && beyond(c.speed) {
                match locate_fold(model, branch.subspace, &a.orbit, &o.orbit, &c.orbit) {
                    Some(fold) => return Some(end(EndKind::Fold, fold, fold.speed())),
                    None => continue,
                }
            }
        }
        if i + 1 == orbits.len() {
            if matches!(branch.stop_reason, StopReason::SpeedLimit) {
                continue;
            }
            // A branch that ran back into a more symmetric subspace at a
            // bifurcation point the atlas located from that side (the
            // gallop loop from F returns at G; on the reference model the
            // half-bound loops return into bounding at A) ends at that point.
            if matches!(branch.stop_reason, StopReason::JoinedParent(_)) {
                let distance = |s: Subspace| crate::continuation::distance_to(s, o.orbit.as_array());
                let returned = crate::continuation::smaller_subspaces(branch.subspace)
                    .iter()
                    .copied()
                    .min_by(|x, y| distance(*x).total_cmp(&distance(*y)));
                let point = returned.and_then(|s| {
                    atlas
                        .bifurcations
                        .iter()
                        .filter(|b| crate::continuation::distance_to(s, b.orbit.as_array()) <= IN_SUBSPACE)
                        .map(|b| ((b.orbit.0 - o.orbit.0).norm(), b))
                        .filter(|(d, _)| *d <= JOINED_NEAR_POINT)
                        .min_by(|x, y| x.0.total_cmp(&y.0))
                });
                if let Some((_, b)) = point {
                    return Some(end(EndKind::BifurcationPoint(b.label.clone()), o.orbit, b.speed));
                }
            }
            return Some(end(EndKind::BranchEnd(branch.stop_reason.clone()), o.orbit, o.speed));
        }
        // Otherwise the branch's first orbit with no bifurcation point (a
        // root branch's start, pronking behind the in-place hop, or a
        // branch grown from a carried orbit): another branch may say more.
    }
    None
}

/// Plain advice for a gait absent at a speed: the end of its nearest
/// interval that the speed lies beyond, and how that end moves with each
/// parameter that moves it (model units: d apex speed / d parameter).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Advice {
    /// The model it is about.
    pub params: ModelParams,
    /// The gait.
    pub gait: Gait,
    /// The speed asked for.
    pub speed: f64,
    /// The end's speed (located, for a fold).
    pub end: f64,
    /// The lower end of its interval (the speed is below it), else the upper.
    pub lower: bool,
    /// What the end is.
    pub kind: EndKind,
    /// `d end / d parameter`, for the parameters that move it.
    pub derivatives: Vec<(Parameter, f64)>,
}

/// The advice for `gait` at `speed` on the atlas (`None` when the gait
/// exists there, has no interval, or its nearest end is not one this
/// module differentiates).
pub fn advice(atlas: &Atlas, gait: Gait, speed: f64) -> Option<Advice> {
    let intervals = atlas.intervals(gait);
    if intervals.iter().any(|&(a, b)| a <= speed && speed <= b) {
        return None;
    }
    let (end, lower) = intervals
        .iter()
        .map(|&(a, b)| {
            if speed < a {
                (a - speed, a, true)
            } else {
                (speed - b, b, false)
            }
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, e, l)| (e, l))?;
    let found = find_end(atlas, gait, end, lower)?;
    let derivatives: Vec<(Parameter, f64)> = Parameter::ALL
        .iter()
        .filter_map(|&p| {
            let d = end_speed_derivative(atlas, &found, p)?;
            (d.abs() > 0.0).then_some((p, d))
        })
        .collect();
    (!derivatives.is_empty()).then_some(Advice {
        params: atlas.model.params,
        gait,
        speed,
        end: found.speed,
        lower,
        kind: found.kind,
        derivatives,
    })
}

impl Advice {
    /// The advice in words: in the model's units, or with `robot` (the
    /// robot the model is made of) in m/s per unit of each of its fields.
    /// The parameters are listed by how much a change of 10 % of each
    /// moves the end, most first.
    pub fn text(&self, robot: Option<&crate::robot::Robot>) -> String {
        let params = &self.params;
        let speed_unit = robot.map_or(1.0, |r| r.units(params).speed);
        let what = match &self.kind {
            EndKind::Fold if self.lower => "the slowest orbit of its branch, a fold".to_string(),
            EndKind::Fold => "the fastest orbit of its branch, a fold".to_string(),
            EndKind::GaitSwitch(g) => format!("where it turns into {}", g.name()),
            EndKind::BifurcationPoint(l) => format!("bifurcation point {l}"),
            EndKind::BranchEnd(_) => "the end of its branch".to_string(),
        };
        let unit = if robot.is_some() { " m/s" } else { "" };
        // The effect of each parameter, per unit of what the user sets.
        let mut effects: Vec<(String, f64, f64, String)> = self
            .derivatives
            .iter()
            .filter_map(|&(p, d)| match robot {
                Some(r) => {
                    let (field, rate) = parameter_rate(r, p)?;
                    let value = robot_field(r, field);
                    let per = d * rate * speed_unit;
                    Some((
                        field.to_string(),
                        per,
                        (per * value * 0.1).abs(),
                        robot_unit(field).to_string(),
                    ))
                }
                None => Some((
                    format!("{} ({})", p.name(), p.symbol()),
                    d,
                    (d * p.get(params) * 0.1).abs(),
                    String::new(),
                )),
            })
            .collect();
        effects.sort_by(|a, b| b.2.total_cmp(&a.2));
        let moves: Vec<String> = effects
            .iter()
            .take(3)
            .map(|(name, per, _, per_unit)| {
                // The end has to move toward the speed asked: down for a
                // lower end, up for an upper end.
                let toward = if self.lower { -1.0 } else { 1.0 };
                let direction = if per * toward > 0.0 { "a larger" } else { "a smaller" };
                let per_unit = if per_unit.is_empty() {
                    String::new()
                } else {
                    format!(" per {per_unit}")
                };
                format!("{direction} {name} (about {per:+.3}{unit}{per_unit})")
            })
            .collect();
        let at = self.end * speed_unit;
        let starts = if self.lower { "starts" } else { "ends" };
        let further = if self.lower { "lower" } else { "higher" };
        format!(
            "{} {starts} at {at:.4}{unit} here ({what}); it {starts} {further} with {}",
            self.gait.name(),
            moves.join(", or ")
        )
    }
}

/// The value of a robot's field named `field` (one of its SI fields).
fn robot_field(r: &crate::robot::Robot, field: &str) -> f64 {
    match field {
        "leg_stiffness_n_per_m" => r.leg_stiffness_n_per_m,
        "pitch_inertia_kg_m2" => r.pitch_inertia_kg_m2,
        "com_from_hind_hip_m" => r.com_from_hind_hip_m,
        "swing_frequency_hz" => r.swing_frequency_hz,
        _ => r.stiffness_ratio,
    }
}

/// The unit of a robot's field, as the advice words it.
fn robot_unit(field: &str) -> &'static str {
    match field {
        "leg_stiffness_n_per_m" => "N/m",
        "pitch_inertia_kg_m2" => "kg m^2",
        "com_from_hind_hip_m" => "m",
        "swing_frequency_hz" => "Hz",
        _ => "unit of the ratio",
    }
}

/// The derivatives of an end (model units, as [`IntervalEnd::derivatives`])
/// in the terms of `robot`, the robot the model `params` is made of: for
/// each parameter one of its fields sets, the field, `d speed / d field`
/// in m/s per the field's SI unit, and that unit.
pub fn derivatives_si(
    derivatives: &[(Parameter, Option<f64>)],
    params: &ModelParams,
    robot: &crate::robot::Robot,
) -> Vec<(&'static str, Option<f64>, &'static str)> {
    let speed_unit = robot.units(params).speed;
    derivatives
        .iter()
        .filter_map(|&(p, d)| {
            let (field, rate) = parameter_rate(robot, p)?;
            Some((field, d.map(|d| d * rate * speed_unit), robot_unit(field)))
        })
        .collect()
}

/// The field of `robot` that sets the model parameter `parameter`
/// (its mass, lengths and gravity held), and d parameter / d field
/// there, from the conversions of [`crate::robot::Robot::to_params`]; `None` for the
/// leg length, which also sets the unit of length.
pub fn parameter_rate(robot: &crate::robot::Robot, parameter: Parameter) -> Option<(&'static str, f64)> {
    let (m, g, torso) = (robot.mass_kg, robot.gravity, robot.torso_length());
    let l = robot.leg_length_m / torso;
    match parameter {
        // k = K L / (M g)
        Parameter::LegStiffness => Some(("leg_stiffness_n_per_m", torso / (m * g))),
        // J = I / (M L^2)
        Parameter::PitchInertia => Some(("pitch_inertia_kg_m2", 1.0 / (m * torso * torso))),
        // lb = c / L
        Parameter::ComFromHindHip => Some(("com_from_hind_hip_m", 1.0 / torso)),
        // ks = (2 pi f sqrt(L/g) l)^2
        Parameter::SwingStiffness => {
            let a = 2.0 * std::f64::consts::PI * (torso / g).sqrt() * l;
            Some(("swing_frequency_hz", 2.0 * a * a * robot.swing_frequency_hz))
        }
        Parameter::StiffnessRatio => Some(("stiffness_ratio", 1.0)),
        Parameter::LegLength => None,
    }
}
