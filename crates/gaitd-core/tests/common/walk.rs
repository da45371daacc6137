//! A walk along a branch in short fixed pseudo-arclength steps, the
//! referee's way of reaching a point of a branch (a gait switch, a speed
//! fold) independently of how the atlas located it: no step control, no
//! predictor beyond the tangent, every orbit corrected and linearized.

use gaitd_core::continuation::point;
use gaitd_core::gait::Subspace;
use gaitd_core::model::Model;
use gaitd_core::orbit::{Constraint, Corrector, OrbitVector};

/// Walk step (Euclidean, 22 numbers). At 0.004 the speed of the reference
/// gallop loop's switch came out 1.2e-7 off from the walk that started at
/// its fold (the loop is strongly curved there in speed against dphi); at
/// 0.001 the walks from the fold and from the sample before it agree with
/// finer ones to 3e-9.
pub const STEP: f64 = 0.001;

/// Most steps of one walk.
const MAX_STEPS: usize = 20_000;

/// Walks along the branch of `subspace` through `from`, heading towards
/// `toward`, and calls `done` with each newest three orbits (oldest first)
/// until it returns a value; `None` if it never does within
/// [`MAX_STEPS`]. Panics if a step does not correct.
pub fn walk_until(
    model: &Model,
    subspace: Subspace,
    from: &OrbitVector,
    toward: &OrbitVector,
    mut done: impl FnMut(&[OrbitVector; 3]) -> Option<f64>,
) -> Option<f64> {
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let heading = nalgebra::DVector::from_fn(22, |i, _| toward.0[i] - from.0[i]);
    let mut last = point(model, subspace, *from, &heading).expect("linearized");
    let mut earlier: Option<OrbitVector> = None;
    for _ in 0..MAX_STEPS {
        let mut guess = last.orbit;
        for i in 0..22 {
            guess.0[i] += STEP * last.tangent[i];
        }
        let constraint = Constraint::Arclength {
            tangent: last.tangent.clone(),
            origin: *last.orbit.as_array(),
            step: STEP,
        };
        let next = corrector.correct(model, &guess, &constraint).expect("walk step").orbit;
        if let Some(before) = earlier {
            if let Some(v) = done(&[before, last.orbit, next]) {
                return Some(v);
            }
        }
        earlier = Some(last.orbit);
        last = point(model, subspace, next, &last.tangent).expect("linearized");
    }
    None
}
