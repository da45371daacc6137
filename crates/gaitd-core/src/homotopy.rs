//! Parameter homotopy: an orbit of one model carried to another model by
//! continuation in the model parameters at fixed gait subspace and fixed
//! apex speed.
//!
//! The parameters move along the straight line `p(s) = p0 + s (p1 - p0)`,
//! `s` from 0 to 1, by natural-parameter continuation: a secant predictor,
//! a speed-constrained Newton correction in the branch's subspace, and a
//! step in `s` that grows on easy steps and halves on failures. Where the
//! step falls below its minimum the orbit has met a fold in the parameters
//! (the orbit at that speed vanishes), which is reported with the `s`
//! reached.

use crate::gait::Subspace;
use crate::model::{Model, ModelParams, ParameterError};
use crate::orbit::{Constraint, Corrector, OrbitVector};
use crate::step::{secant, StepControl};

/// Why a homotopy stopped short of the target model.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HomotopyError {
    /// The step in `s` fell below its minimum (1e-2) at `s = reached`: the orbit folds back
    /// or vanishes there (a fold in the parameters); `reason` is the last correction's failure.
    #[error("the orbit folds back or vanishes at homotopy parameter s = {reached:.4} (0 = start model, 1 = target): {reason}")]
    Vanished {
        /// The homotopy parameter `s` reached, 0 (start model) to 1 (target).
        reached: f64,
        /// The last correction's failure.
        reason: String,
    },
    /// A model on the way, or the target, has invalid parameters.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// The observer asked to stop ([`Observer::cancelled`](crate::Observer::cancelled)).
    #[error("cancelled")]
    Cancelled,
}

/// The parameters a fraction `s` of the way from `from` to `to`.
pub(crate) fn interpolate(from: &ModelParams, to: &ModelParams, s: f64) -> ModelParams {
    let lerp = |a: f64, b: f64| a + s * (b - a);
    ModelParams {
        leg_stiffness: lerp(from.leg_stiffness, to.leg_stiffness),
        swing_stiffness: lerp(from.swing_stiffness, to.swing_stiffness),
        pitch_inertia: lerp(from.pitch_inertia, to.pitch_inertia),
        leg_length: lerp(from.leg_length, to.leg_length),
        com_from_hind_hip: lerp(from.com_from_hind_hip, to.com_from_hind_hip),
        stiffness_ratio: lerp(from.stiffness_ratio, to.stiffness_ratio),
    }
}

/// What a homotopy holds fixed while the parameters move.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// The apex speed: the orbit arrives at the speed it left with.
    Speed,
    /// Nothing: each step lands on the nearest orbit of the family
    /// (minimum-norm correction), so the orbit drifts along its family
    /// where the orbit of its speed folds away. For seeding an atlas,
    /// where any orbit of the family will do.
    Nothing,
}

/// Carries `orbit` (an orbit of `from`) to the model `to` at its apex
/// speed, inside `subspace`.
pub fn carry(
    from: &ModelParams,
    to: &ModelParams,
    orbit: &OrbitVector,
    subspace: Subspace,
) -> Result<OrbitVector, HomotopyError> {
    carry_holding(from, to, orbit, subspace, Hold::Speed, &crate::observe::Silent)
}

/// Carries `orbit` from `from` to `to` inside `subspace`, holding `hold`;
/// stops with [`HomotopyError::Cancelled`] within one correction once
/// `observer.cancelled()`.
pub fn carry_holding(
    from: &ModelParams,
    to: &ModelParams,
    orbit: &OrbitVector,
    subspace: Subspace,
    hold: Hold,
    observer: &dyn crate::observe::Observer,
) -> Result<OrbitVector, HomotopyError> {
    to.validate()?;
    let constraint = match hold {
        Hold::Speed => Constraint::Speed(orbit.speed()),
        Hold::Nothing => Constraint::None,
    };
    let corrector = Corrector::default().with_basis(Some(subspace.basis()));
    let mut s = 0.0_f64;
    // A step in s: grows by 1.5 (to at most 0.5) after a correction within
    // 4 Newton iterations, halves on a failure, and below 1e-2 the orbit
    // has met a fold in the parameters. (It was 1e-4: the seven halvings
    // more only delayed the verdict on samples that do not arrive. The
    // atlases of lb = 0.4 and 0.6 keep the same 1557 and 860 orbits in 52
    // and 38 branches, and the first answers on the ten unseen models of
    // `benches/first_answer.rs` are the same; BENCHMARKS.md.)
    let mut control = StepControl {
        step: 0.25,
        min: 1e-2,
        max: 0.5,
        grow: 1.5,
        shrink: 0.5,
    };
    let mut current = *orbit;
    let mut previous: Option<(f64, OrbitVector)> = None;
    while s < 1.0 {
        if observer.cancelled() {
            return Err(HomotopyError::Cancelled);
        }
        let step = control.step.min(1.0 - s);
        let target = s + step;
        let model: Model = interpolate(from, to, target).build()?;
        // The secant through the last two orbits, scaled to the step (the
        // ratio first: `scale` is the rise, 1 the run).
        let guess = match previous {
            Some((s_prev, prev)) => {
                let scale = step / (s - s_prev);
                OrbitVector(secant(&prev.0, &current.0, scale, 1.0))
            }
            None => current,
        };
        match corrector.correct(&model, &guess, &constraint) {
            Ok(out) => {
                previous = Some((s, current));
                current = out.orbit;
                s = target;
                control.accept(out.iterations <= 4);
            }
            Err(e) => {
                if control.reject().is_err() {
                    return Err(HomotopyError::Vanished {
                        reached: s,
                        reason: e.to_string(),
                    });
                }
            }
        }
    }
    Ok(current)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bifurcation::{first_daughter_orbit, Breaking, DAUGHTER_STEPS};
    use crate::orbit::stride::{max_abs, residual};

    /// A slow forward pronk of `params`, from its vertical hops.
    fn slow_pronk(params: &ModelParams) -> OrbitVector {
        let model = params.build().unwrap();
        let seed = crate::seed::find_seeds(&model).unwrap().remove(0);
        let breaking = Breaking {
            from: Subspace::Vertical,
            into: Subspace::Pronking,
        };
        first_daughter_orbit(&model, breaking, &seed.hop, &seed.direction, &DAUGHTER_STEPS).unwrap()
    }

    #[test]
    fn interpolate_is_the_straight_line_between_the_models() {
        let from = ModelParams::default();
        let to = ModelParams {
            leg_stiffness: 14.0,
            com_from_hind_hip: 0.6,
            ..from
        };
        assert_eq!(interpolate(&from, &to, 0.0), from);
        let end = interpolate(&from, &to, 1.0);
        assert!((end.leg_stiffness - 14.0).abs() < 1e-15 && (end.com_from_hind_hip - 0.6).abs() < 1e-15);
        let half = interpolate(&from, &to, 0.5);
        assert!((half.leg_stiffness - 0.5 * (from.leg_stiffness + 14.0)).abs() < 1e-14);
        assert!((half.com_from_hind_hip - 0.5 * (from.com_from_hind_hip + 0.6)).abs() < 1e-15);
        assert_eq!(half.pitch_inertia, from.pitch_inertia);
        assert_eq!(half.stiffness_ratio, from.stiffness_ratio);
    }

    #[test]
    fn identity_homotopy_keeps_the_orbit() {
        let p = ModelParams::default();
        let pronk = slow_pronk(&p);
        let out = carry(&p, &p, &pronk, Subspace::Pronking).unwrap();
        assert!((out.0 - pronk.0).amax() < 1e-8);
    }

    #[test]
    fn a_pronk_carried_to_stiffer_legs_is_an_orbit_of_the_stiffer_model_at_the_same_speed() {
        let from = ModelParams::default();
        let to = ModelParams {
            leg_stiffness: 14.0,
            pitch_inertia: 1.5,
            ..from
        };
        let pronk = slow_pronk(&from);
        let out = carry(&from, &to, &pronk, Subspace::Pronking).unwrap();
        let r = residual(&to.build().unwrap(), out.as_array()).unwrap();
        assert!(max_abs(&r) <= 1e-10);
        assert!((out.speed() - pronk.speed()).abs() < 1e-9);
    }

    #[test]
    fn holding_nothing_still_lands_on_an_orbit_of_the_target_model() {
        let from = ModelParams::default();
        let to = ModelParams {
            com_from_hind_hip: 0.6,
            ..from
        };
        let pronk = slow_pronk(&from);
        let out = carry_holding(
            &from,
            &to,
            &pronk,
            Subspace::Bounding,
            Hold::Nothing,
            &crate::observe::Silent,
        )
        .unwrap();
        let r = residual(&to.build().unwrap(), out.as_array()).unwrap();
        assert!(max_abs(&r) <= 1e-10);
    }
}
