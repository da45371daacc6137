//! Where a branch crosses a smaller symmetry subspace transversally: the
//! last orbit of the branch there, so that the branch (and its gaits'
//! speed intervals) ends next to where it meets the more symmetric branch,
//! and never on another orbit of the smaller subspace.
//!
//! A curve of a subspace `S` meets a smaller subspace `s` away from its
//! own start only at a bifurcation point of a branch of `s` (breaking
//! into `S`), where the residual's Jacobian restricted to `S` has a
//! two-dimensional null space: the branch of `s` and the crossing curve.
//! The hyperplanes of pseudo-arclength steps near there cut the branch of
//! `s` too, and a correction can land on it: exactly in `s` (to
//! rounding), anywhere along that branch. A correction of the crossing
//! curve itself lies in `s` only at the bifurcation point, so an orbit in
//! `s` is kept as the branch's end only where the Jacobian has the second
//! null direction; otherwise it is an orbit of the other branch.
//!
//! The end on the crossing is one correction at the distance left (the
//! distance to `s` extrapolated linearly to 0 along the tangent), or a
//! little short of it. It is not refined further: next to the bifurcation
//! point the pseudo-arclength system is itself nearly singular, Newton can
//! diverge, and the corrections that converge scatter by ~1e-5 in speed
//! (secant steps on the reference model's gallop from F stall at 2e-9
//! from the half-bound subspace at 6.136237, where G is located on its
//! branch at 6.136223). Where that correction fails (or lands on the
//! other branch) from farther than `JOINED_WITHIN`, the branch goes
//! on towards the crossing in steps of the distance left and tries again.
//! The same check applies to an ordinary step that lands in `s`
//! (`continue_branch`), which is then retried shorter.

use super::{distance_to, point, Point};
use crate::gait::Subspace;
use crate::model::Model;
use crate::orbit::{Corrector, OrbitVector};

/// An orbit this near a subspace lies in it (the corrector's orbits are
/// accurate to ~1e-10; a sample of a crossing curve next to its crossing
/// is typically 1e-3 from it).
const CORRECTED_IN_SUBSPACE: f64 = 1e-6;

/// The second smallest singular value of the Jacobian restricted to the
/// branch's subspace, relative to the largest, below which an orbit of the
/// smaller subspace has the two null directions of a bifurcation point
/// (4e-10 and 1.4e-9 at the two crossings of nine models that a step
/// landed on; 4.4e-5 at an orbit of the other branch 0.2 from its
/// bifurcation point, on lb = 0.58, and 5.2e-6 at one on the bounding
/// loop of lb = 0.53, which a half-bound branch reached in a retried
/// step; the threshold is the geometric middle of 1.4e-9 and 5.2e-6).
const SECOND_NULL_DIRECTION: f64 = 1e-7;

/// A correction that lands in the smaller subspace farther than this
/// fraction of its step from its predictor found the other branch there
/// (0.02 and 0.12 at the two crossings above, 0.9 for the orbit of the
/// other branch).
const REACH: f64 = 0.25;

/// The fractions of the distance left tried in turn for the end on the
/// crossing: the whole (the crossing), then a little short of it, where
/// the pseudo-arclength system is regular enough for Newton (on lb = 0.4
/// two crossings diverge at the whole distance and converge at 0.95).
const SHORT_OF_CROSSING: [f64; 4] = [1.0, 0.95, 0.9, 0.8];

/// The orbit one correction beyond `end` (the last point of a branch of
/// `subspace`, approaching `smaller` along its tangent from the point
/// `before`) where the distance to `smaller`, extrapolated linearly, is 0;
/// a little short of it where that correction fails ([`SHORT_OF_CROSSING`]);
/// `None` when the extrapolation is not ahead within `reach_max`, every
/// correction fails or comes no nearer to `smaller`, or the orbit found is
/// an orbit of `smaller` other than the crossing ([`is_crossing`]).
pub(super) fn end_on_crossing(
    model: &Model,
    subspace: Subspace,
    smaller: Subspace,
    corrector: &Corrector,
    before: &Point,
    end: &Point,
    reach_max: f64,
) -> Option<Point> {
    let d = distance_to(smaller, end.orbit.as_array());
    let d_before = distance_to(smaller, before.orbit.as_array());
    let step = (end.orbit.0 - before.orbit.0).norm();
    if !(d_before > d && d > CORRECTED_IN_SUBSPACE) {
        return None;
    }
    let extra = d / (d_before - d) * step;
    if !(extra > 0.0 && extra <= reach_max) {
        return None;
    }
    // Next to the bifurcation point Newton can diverge (the system is
    // nearly singular there): then a little short of it.
    let (guess, corrected) = SHORT_OF_CROSSING.iter().find_map(|f| {
        let (guess, constraint) = end.arclength_step(f * extra);
        let corrected = corrector.correct(model, &guess, &constraint).ok()?;
        (distance_to(smaller, corrected.orbit.as_array()) < d).then_some((guess, corrected))
    })?;
    let q = point(model, subspace, corrected.orbit, &end.tangent).ok()?;
    is_crossing(&q, &guess, extra, subspace, smaller).then_some(q)
}

/// Whether `q`, the step of a branch of `subspace` from `from` (outside
/// `smaller`) corrected from `guess` at a step of length `step`, landed in
/// `smaller` on an orbit other than the crossing ([`is_crossing`]): on the
/// other branch there, so the step is retried shorter.
pub(super) fn lands_beside_crossing(
    q: &Point,
    from: &Point,
    guess: &OrbitVector,
    step: f64,
    subspace: Subspace,
    smaller: Subspace,
) -> bool {
    distance_to(smaller, q.orbit.as_array()) <= CORRECTED_IN_SUBSPACE
        && distance_to(smaller, from.orbit.as_array()) > CORRECTED_IN_SUBSPACE
        && !is_crossing(q, guess, step, subspace, smaller)
}

/// Whether `q`, a point of a branch of `subspace` corrected from `guess`
/// at a step of length `step`, may end it as a crossing of `smaller`: it
/// lies outside `smaller`, or in it near its predictor ([`REACH`]) at a
/// bifurcation point (the Jacobian restricted to `subspace` has a second
/// null direction, [`SECOND_NULL_DIRECTION`]).
fn is_crossing(q: &Point, guess: &OrbitVector, step: f64, subspace: Subspace, smaller: Subspace) -> bool {
    if distance_to(smaller, q.orbit.as_array()) > CORRECTED_IN_SUBSPACE {
        return true;
    }
    if (q.orbit.0 - guess.0).norm() > REACH * step {
        return false;
    }
    let je = &q.linearization.jacobian * subspace.basis();
    let mut sigma: Vec<f64> = je.singular_values().iter().copied().collect();
    sigma.sort_by(f64::total_cmp);
    sigma.len() >= 2 && sigma[1] <= SECOND_NULL_DIRECTION * sigma[sigma.len() - 1]
}
