//! Symmetry-breaking bifurcation points on a branch: test functions,
//! location, and switching onto the daughter branches.
//!
//! A branch lives in a symmetry subspace P; a daughter lives in a larger
//! subspace C (MODEL.md §4). Two kinds of test function:
//! - **Group complements** (left/right swaps of a leg pair): the Jacobian is
//!   block-diagonal in P + W with W the swap's antisymmetric directions, so
//!   `det(W^T J W)` (no trivial kernel) changes sign exactly where a Floquet
//!   multiplier in W crosses +1. These are the pitchforks B-G; the two
//!   daughters are mirror images under the swap.
//! - **Pronking into bounding** (point A): hind = front is not a group
//!   fixed space, so the test is the bordered determinant
//!   `det [[J_C, w], [t^T, 0]]` of the Jacobian restricted to C, with `t`
//!   and `w` its right and left null vectors oriented by continuity; it
//!   changes sign where a second null vector appears in C.
//!
//! Restricting to C keeps each daughter at a simple branch point even where
//! the full Jacobian has several null vectors at once (A, Ding & Gan).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::continuation::{point, Point};
use crate::gait::{Permutation, Subspace};
use crate::integrate::Dop853;
use crate::model::Model;
use crate::orbit::jacobian::linearize_in;
use crate::orbit::layout::{OrbitVector, ORBIT_DIM};
use crate::orbit::{Constraint, Corrector};

/// A candidate symmetry breaking from a branch's subspace into a larger one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Breaking {
    /// The subspace of the branch the point lies on (the parent's).
    pub from: Subspace,
    /// The larger subspace the daughters live in (MODEL.md §4).
    pub into: Subspace,
}

impl Breaking {
    /// The breakings to scan for on a branch in `subspace`.
    pub(crate) fn candidates(subspace: Subspace) -> Vec<Breaking> {
        let into: &[Subspace] = match subspace {
            Subspace::Vertical => &[Subspace::Pronking],
            Subspace::Pronking => &[Subspace::Bounding],
            Subspace::Bounding => &[Subspace::FrontSync, Subspace::HindSync],
            Subspace::FrontSync | Subspace::HindSync => &[Subspace::Full],
            Subspace::Full => &[],
        };
        into.iter().map(|&into| Breaking { from: subspace, into }).collect()
    }

    /// The leg swap whose antisymmetric directions are the breaking ones
    /// (its two daughters are mirror images), if it is a group complement.
    pub fn mirror(self) -> Option<Permutation> {
        match (self.from, self.into) {
            (Subspace::Bounding, Subspace::FrontSync) | (Subspace::HindSync, Subspace::Full) => {
                Some(Permutation::SwapHind)
            }
            (Subspace::Bounding, Subspace::HindSync) | (Subspace::FrontSync, Subspace::Full) => {
                Some(Permutation::SwapFront)
            }
            _ => None,
        }
    }

    /// Columns the test needs the Jacobian along.
    fn directions(self) -> DMatrix<f64> {
        match self.mirror() {
            Some(_) => self.from.breaking_directions(self.into),
            None => self.into.basis(),
        }
    }
}

/// The value of a test function at one orbit, with the left null vector
/// used (bordered kind) so the next evaluation can keep its orientation.
#[derive(Clone, Debug)]
pub(crate) struct TestValue {
    /// The test function's value; a sign change between two points of a branch brackets a
    /// bifurcation point.
    pub value: f64,
    /// The left null vector the bordered test (pronking into bounding) used, to orient the
    /// next evaluation's; `None` for a group-complement test.
    pub left: Option<DVector<f64>>,
}

/// Evaluates the test function of `breaking` from `J D` (the Jacobian
/// along [`Breaking::directions`]) and the branch tangent, which borders
/// the test of a transcritical breaking (every caller gives it there) and
/// which a pitchfork's test, a determinant in the breaking's directions,
/// does without.
fn test_from(
    breaking: Breaking,
    jd: &DMatrix<f64>,
    tangent: Option<&DVector<f64>>,
    previous_left: Option<&DVector<f64>>,
) -> TestValue {
    let d = breaking.directions();
    let block = d.transpose() * jd;
    let (None, Some(tangent)) = (breaking.mirror(), tangent) else {
        return TestValue {
            value: block.determinant(),
            left: None,
        };
    };
    // Bordered determinant in C.
    let m = block.nrows();
    let svd = block.clone().svd(true, false);
    let u = svd.u.expect("computed");
    let mut w = u
        .column(crate::continuation::smallest(&svd.singular_values))
        .into_owned();
    if let Some(prev) = previous_left {
        if w.dot(prev) < 0.0 {
            w = -w;
        }
    }
    let t = d.transpose() * tangent;
    let mut bordered = DMatrix::zeros(m + 1, m + 1);
    bordered.view_mut((0, 0), (m, m)).copy_from(&block);
    for i in 0..m {
        bordered[(i, m)] = w[i];
        bordered[(m, i)] = t[i];
    }
    TestValue {
        value: bordered.determinant(),
        left: Some(w),
    }
}

/// Test function at a branch point that already has its full Jacobian.
pub(crate) fn test_at(breaking: Breaking, p: &Point, previous_left: Option<&DVector<f64>>) -> TestValue {
    let jd = &p.linearization.jacobian * breaking.directions();
    test_from(breaking, &jd, Some(&p.tangent), previous_left)
}

/// A located bifurcation point.
#[derive(Clone, Debug)]
pub struct Located {
    /// The symmetry breaking whose test function changes sign at the point.
    pub breaking: Breaking,
    /// The bifurcation orbit: on the branch, where the test function changes sign (to the
    /// speed tolerance of the scan).
    pub orbit: OrbitVector,
    /// Unit tangent of the branch at the point (22 numbers, in the branch's subspace).
    pub tangent: DVector<f64>,
    /// Index of the branch point just before it.
    pub after_point: usize,
    /// Width in speed of the final bracket.
    pub speed_bracket: f64,
}

/// Scans a branch for sign changes of each candidate test function and
/// locates each one by regula falsi (Illinois) on the arclength from the
/// point before it, until the bracket is narrower than `speed_tolerance`
/// in speed. Sign changes between the first two points are skipped: the
/// branch starts at a bifurcation point, where the tests vanish.
///
/// With `joined_at_end` (the branch ended by running into a more symmetric
/// subspace) the last pair is skipped too, for the same reason.
///
/// `stop` is asked before each test function and each location; once it
/// says yes the scan returns what it has found (a cancelled job).
pub fn scan(
    model: &Model,
    subspace: Subspace,
    points: &[Point],
    joined_at_end: bool,
    speed_tolerance: f64,
    stop: &dyn Fn() -> bool,
) -> Vec<Located> {
    scan_among(
        model,
        subspace,
        points,
        &Breaking::candidates(subspace),
        joined_at_end,
        speed_tolerance,
        stop,
    )
}

/// [`scan`] for the given `breakings` only (a subset of the candidates
/// of `subspace`; none: nothing is evaluated).
pub(crate) fn scan_among(
    model: &Model,
    subspace: Subspace,
    points: &[Point],
    breakings: &[Breaking],
    joined_at_end: bool,
    speed_tolerance: f64,
    stop: &dyn Fn() -> bool,
) -> Vec<Located> {
    if breakings.is_empty() {
        return Vec::new();
    }
    let end = points.len().saturating_sub(if joined_at_end { 2 } else { 1 });
    scan_for(model, subspace, points, breakings, 1..end, speed_tolerance, stop)
}

/// Two points of one breaking located on one branch this close (in the
/// 22-number layout) are one point the branch passed twice (points are
/// located to 1e-8 in speed; the test `no_branch_is_walked_twice` counts
/// points this close as one).
const SAME_POINT: f64 = 1e-6;

/// Scans the pairs `(k, k + 1)` for `k` in `pairs` of a branch for sign
/// changes of the test functions of `breakings`, and locates each one
/// (once, should the branch pass it twice).
pub(crate) fn scan_for(
    model: &Model,
    subspace: Subspace,
    points: &[Point],
    breakings: &[Breaking],
    pairs: std::ops::Range<usize>,
    speed_tolerance: f64,
    stop: &dyn Fn() -> bool,
) -> Vec<Located> {
    let values_of = |breaking: Breaking| -> Vec<f64> {
        let mut left: Option<DVector<f64>> = None;
        points
            .iter()
            .map(|p| {
                let v = test_at(breaking, p, left.as_ref());
                left = v.left.clone();
                v.value
            })
            .collect()
    };
    let flips = |values: &[f64], k: usize| values[k] != 0.0 && values[k].signum() != values[k + 1].signum();
    // The bordered test in the branch's own subspace: where it flips, the
    // branch crosses another branch of its own subspace (the pronking
    // branch through the in-place hop), and the bordered tests of larger
    // subspaces flip with it without any symmetry breaking.
    let own = values_of(Breaking {
        from: subspace,
        into: subspace,
    });
    let mut found: Vec<Located> = Vec::new();
    for &breaking in breakings {
        if stop() {
            break;
        }
        let values = values_of(breaking);
        for k in pairs.start..pairs.end.min(points.len().saturating_sub(1)) {
            if !flips(&values, k) || (breaking.mirror().is_none() && flips(&own, k)) {
                continue;
            }
            if stop() {
                break;
            }
            if let Some(located) = locate(
                model,
                subspace,
                breaking,
                &points[k],
                &points[k + 1],
                k,
                values[k],
                speed_tolerance,
            ) {
                // A walk that turns back through a point it passed (lb =
                // 0.47: a bounding branch through speed 0, by the in-place
                // hop) flips the test twice about it; the point is one.
                let again = found
                    .iter()
                    .any(|q| q.breaking == breaking && q.orbit.distance_to(&located.orbit) <= SAME_POINT);
                if !again {
                    found.push(located);
                }
            }
        }
    }
    found.sort_by_key(|located| located.after_point);
    found
}

#[allow(clippy::too_many_arguments)]
fn locate(
    model: &Model,
    subspace: Subspace,
    breaking: Breaking,
    a: &Point,
    b: &Point,
    index: usize,
    value_a: f64,
    speed_tolerance: f64,
) -> Option<Located> {
    let solver = Dop853::default();
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let d = breaking.directions();
    // Re-evaluate at the bracket's ends so that every value below shares
    // one orientation of the left null vector.
    let at_a = test_at(breaking, a, None);
    debug_assert!(at_a.value.signum() == value_a.signum() || breaking.mirror().is_none());
    let mut left = at_a.left;
    // The squares summed in order, not `norm()` (nalgebra's unrolled sum
    // can differ in the last bit): the length is the end of the secant
    // bracket below, so its bits are those of the located point.
    let length = (b.orbit.0 - a.orbit.0).map(|x| x * x).sum().sqrt();
    let (mut s_lo, mut f_lo, mut o_lo) = (0.0, at_a.value, a.orbit);
    let value_b = test_at(breaking, b, left.as_ref()).value;
    let (mut s_hi, mut f_hi, mut o_hi) = (length, value_b, b.orbit);
    let mut side = 0i8;
    for _ in 0..60 {
        if (o_hi.speed() - o_lo.speed()).abs() <= speed_tolerance && (s_hi - s_lo) < 1e-3 {
            break;
        }
        let mut s = s_hi - f_hi * (s_hi - s_lo) / (f_hi - f_lo);
        if !(s > s_lo && s < s_hi && s.is_finite()) {
            s = 0.5 * (s_lo + s_hi);
        }
        let (guess, constraint) = a.arclength_step(s);
        let out = corrector.correct(model, &guess, &constraint).ok()?;
        let lin = linearize_in(model, &solver, out.orbit.as_array(), &d).ok()?;
        // The branch's tangent there borders the test of a transcritical
        // breaking; a pitchfork's test (a determinant in the breaking's
        // directions) does without it, and so without the full Jacobian
        // it is taken from.
        let tangent = match breaking.mirror() {
            Some(_) => None,
            None => Some(
                crate::continuation::point(model, subspace, out.orbit, &a.tangent)
                    .ok()?
                    .tangent,
            ),
        };
        let v = test_from(breaking, &lin.jacobian, tangent.as_ref(), left.as_ref());
        left = v.left.clone().or(left);
        if v.value.signum() == f_lo.signum() {
            s_lo = s;
            f_lo = v.value;
            o_lo = out.orbit;
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        } else {
            s_hi = s;
            f_hi = v.value;
            o_hi = out.orbit;
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        }
    }
    let orbit = if f_lo.abs() < f_hi.abs() { o_lo } else { o_hi };
    let p = point(model, subspace, orbit, &a.tangent).ok()?;
    Some(Located {
        breaking,
        orbit,
        tangent: p.tangent,
        after_point: index,
        speed_bracket: (o_hi.speed() - o_lo.speed()).abs(),
    })
}

/// The direction (unit, 22 numbers) of the daughter branch at a located
/// point: the new null vector of the Jacobian in the daughter subspace.
pub(crate) fn branching_direction(model: &Model, located: &Located) -> Option<DVector<f64>> {
    let solver = Dop853::default();
    let breaking = located.breaking;
    let d = breaking.directions();
    let lin = linearize_in(model, &solver, located.orbit.as_array(), &d).ok()?;
    let block = d.transpose() * &lin.jacobian;
    let svd = block.svd(false, true);
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    let direction = if breaking.mirror().is_some() {
        &d * v_t.row(order[0]).transpose()
    } else {
        // Two null vectors in C: the parent's tangent and the new one.
        let t = &located.tangent;
        let mut best: Option<DVector<f64>> = None;
        for &k in order.iter().take(2) {
            let mut v = &d * v_t.row(k).transpose();
            v -= t * t.dot(&v);
            if best.as_ref().map_or(true, |b| v.norm() > b.norm()) {
                best = Some(v);
            }
        }
        best?
    };
    let n = direction.norm();
    (n > 1e-9).then(|| direction / n)
}

/// Steps off a branch point tried in turn by [`first_daughter_orbit`].
pub const DAUGHTER_STEPS: [f64; 4] = [0.02, 0.05, 0.01, 0.1];

/// The first orbit of a daughter branch: from the branch point `origin`
/// a step `epsilon` (each of `steps` in turn) along `direction`, corrected in the daughter subspace
/// under the condition `direction . (u - origin) = epsilon`. Returns it
/// only when it really left the parent subspace.
pub fn first_daughter_orbit(
    model: &Model,
    breaking: Breaking,
    origin: &OrbitVector,
    direction: &DVector<f64>,
    steps: &[f64],
) -> Option<OrbitVector> {
    let corrector = Corrector::default().with_basis(Some(breaking.into.basis()));
    for &epsilon in steps {
        let mut guess = *origin;
        for i in 0..ORBIT_DIM {
            guess.0[i] += epsilon * direction[i];
        }
        let constraint = Constraint::Arclength {
            tangent: direction.clone(),
            origin: *origin.as_array(),
            step: epsilon,
        };
        if let Ok(out) = corrector.correct(model, &guess, &constraint) {
            if crate::continuation::distance_to(breaking.from, out.orbit.as_array()) > 0.05 * epsilon {
                return Some(out.orbit);
            }
        }
    }
    None
}
