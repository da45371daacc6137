//! A referee for located gait switches (where a branch's apex pitch rate
//! changes sign, MODEL.md §3): a walk along the branch in short fixed
//! pseudo-arclength steps from the orbit before each switch, stopped where
//! dphi changes sign, gives the speed there independently of how the atlas
//! located it.
//!
//! The corner it is for: the reference gallop loop changes gait where it
//! crosses a family of orbits with dphi = 0 throughout, where the Jacobian
//! inside the full space has a second null direction and a correction on
//! a pseudo-arclength hyperplane near the crossing can converge onto that
//! family instead of the loop (one did: the switch was located 6.7e-4 off
//! the loop and 5.5e-4 low in speed, with |dphi| ~ 1e-10 on the wrong
//! family).

use gaitd_core::atlas::Atlas;
use gaitd_core::continuation::GAIT_SWITCH_PITCH_RATE;
use gaitd_core::gait::Subspace;
use gaitd_core::integrate::Dop853;
use gaitd_core::model::Model;
use gaitd_core::orbit::jacobian::linearize;

use super::walk::walk_until;

/// What [`assert_on_their_branches`] looked at.
pub struct Seen {
    /// Switches walked to.
    pub checked: usize,
    /// Of those, switches where the Jacobian inside the branch's subspace
    /// has a second singular value below 1e-8 (a crossing).
    pub crossings: usize,
}

/// Asserts that every located switch on a continued (not mirrored) branch
/// of `atlas` is, to 1e-7 in speed, where the walk along the branch from
/// the orbit before it crosses dphi = 0.
pub fn assert_on_their_branches(model: &Model, atlas: &Atlas) -> Seen {
    let mut seen = Seen {
        checked: 0,
        crossings: 0,
    };
    for b in atlas
        .branches
        .iter()
        .filter(|b| b.mirror_of.is_none() && b.subspace != Subspace::Pronking)
    {
        for k in 1..b.orbits.len() {
            let (before, switch) = (&b.orbits[k - 1], &b.orbits[k]);
            if switch.dphi.abs() > GAIT_SWITCH_PITCH_RATE || before.dphi.abs() <= GAIT_SWITCH_PITCH_RATE {
                continue;
            }
            let walked = walk_until(model, b.subspace, &before.orbit, &switch.orbit, |nodes| {
                assert!(
                    nodes[2].pitch_rate().abs() > 1e-12,
                    "branch {}: the walk itself landed on a dphi = 0 family",
                    b.id
                );
                if (nodes[1].pitch_rate() > 0.0) == (nodes[2].pitch_rate() > 0.0) {
                    return None;
                }
                // The speed at dphi = 0 by the parabola in dphi through
                // the last three orbits (a chord is off by ~1e-6 on the
                // reference gallop loop).
                let weight = |i: usize| -> f64 {
                    (0..3)
                        .filter(|&j| j != i)
                        .map(|j| nodes[j].pitch_rate() / (nodes[j].pitch_rate() - nodes[i].pitch_rate()))
                        .product()
                };
                Some((0..3).map(|i| weight(i) * nodes[i].speed()).sum::<f64>())
            });
            let walked = walked.unwrap_or_else(|| panic!("branch {}: the walk did not reach the switch", b.id));
            assert!(
                (walked - switch.speed).abs() <= 1e-7,
                "branch {}: switch located at v = {}, the walk along the branch crosses dphi = 0 at {walked}",
                b.id,
                switch.speed
            );
            let lin = linearize(model, &Dop853::default(), switch.orbit.as_array()).expect("linearized");
            let mut sv: Vec<f64> = (&lin.jacobian * b.subspace.basis())
                .singular_values()
                .iter()
                .copied()
                .collect();
            sv.sort_by(f64::total_cmp);
            seen.crossings += usize::from(sv[1] < 1e-8);
            seen.checked += 1;
        }
    }
    seen
}
