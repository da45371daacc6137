//! Step-size control and the secant predictor, shared by every path
//! follower of the core: branch continuation, parameter homotopy, the
//! corrector's walk to a speed and the locus sweep.
//!
//! This module owns how a step grows after an easy success and shrinks
//! after a failure ([`StepControl`]), the step-length adaptation from the
//! geometry of the path and the contraction of Newton's method that
//! branch continuation uses on top of it ([`Adaptation`]), and the linear
//! extrapolation through the two latest points of a path ([`secant`]).
//! It knows nothing of orbits or models; each follower keeps its own
//! constants (first step, bounds, factors) and decides what makes a step
//! easy.
//!
//! # Step-length adaptation
//!
//! A pseudo-arclength step of length `h` from a point `u` of a curve with
//! unit tangent `t` predicts `u + h t`; Newton's method corrects the
//! prediction onto the curve at `u'`, whose tangent is `t'`. Expanding the
//! curve in its arclength about `u` (curvature `kappa`, and `omega` a
//! bound on the change of the Jacobian, i.e. the nonlinearity Newton sees)
//! gives three quantities observed on every accepted step and their
//! leading order in `h`:
//!
//! - the turn of the tangent, `alpha = angle(t, t') = kappa h + O(h^2)`;
//! - the first Newton correction, `delta = |first Newton step| = kappa
//!   h^2 / 2 + O(h^3)` (the distance of the prediction from the curve);
//! - Newton's contraction, `theta = |second step| / |first step| ~ omega
//!   delta / 2`, so `theta = O(h^2)` too.
//!
//! Each has a target (`alpha*`, `delta*`, `theta*`): the step length that
//! would have met it exactly, to leading order, is `h alpha* / alpha`,
//! `h sqrt(delta* / delta)` and `h sqrt(theta* / theta)`. The next step is
//! the most cautious of the three,
//!
//! ```text
//! h_next = h * clamp(min(alpha*/alpha, sqrt(delta*/delta), sqrt(theta*/theta)), f_min, f_max)
//! ```
//!
//! (a quantity that is 0 sets no limit). Where the curve is straight and
//! Newton contracts fast the step grows by up to `f_max` a step; where it
//! bends it shrinks in proportion to the curvature. If the step just taken
//! was too long by more than a factor `1 / f_reject` on any measure
//! (the factor is below `f_reject`), it is refused and retried with
//! `h * factor`, so an accepted step never turned much more than
//! `alpha* / f_reject` or moved Newton much further than
//! `delta* / f_reject^2`. This is the asymptotic step-length adaptation of
//! Allgower & Georg (*Numerical Continuation Methods*, sect. 6.1) and of
//! Deuflhard's contraction-based step control, derived here for the
//! three measures above.

use nalgebra::SVector;

/// The step fell below its minimum: the path cannot be followed further
/// with smaller steps.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("the step {step:e} fell below its minimum {min:e}")]
pub struct TooSmall {
    /// The step (signed) that was refused.
    pub step: f64,
    /// The smallest step magnitude allowed.
    pub min: f64,
}

/// A step size along a path: it grows by `grow` (to at most `max`) after
/// an easy success and shrinks by `shrink` after a failure, which fails
/// with [`TooSmall`] once the step is below `min`.
///
/// The step may be signed (its sign a direction along the path): growth,
/// the cap and the minimum apply to its magnitude, and the sign is kept.
/// For a positive step the arithmetic is exactly `(step * grow).min(max)`
/// and `step * shrink`, so every caller keeps its sequence of trial steps
/// to the bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// The next step to try (signed).
    pub step: f64,
    /// Smallest step magnitude: a failure that halves the step below it
    /// ends the path.
    pub min: f64,
    /// Largest step magnitude growth may reach (`f64::INFINITY`: no cap).
    pub max: f64,
    /// Factor of growth after an easy success (e.g. 1.5 or 2).
    pub grow: f64,
    /// Factor of shrinking after a failure (e.g. 0.5).
    pub shrink: f64,
}

impl StepControl {
    /// A step succeeded; the next one grows (by `grow`, magnitude capped
    /// at `max`, sign kept) if it was `easy` (the caller's criterion, such
    /// as a correction within a few Newton iterations), else it stays.
    pub fn accept(&mut self, easy: bool) {
        if easy {
            self.step = (self.step * self.grow).abs().min(self.max) * self.step.signum();
        }
    }

    /// A step failed: the next one shrinks by `shrink`; [`TooSmall`] if
    /// its magnitude is then below `min`.
    pub fn reject(&mut self) -> Result<(), TooSmall> {
        self.step *= self.shrink;
        self.check()
    }

    /// [`TooSmall`] if the step's magnitude is below `min` (as a first
    /// step can be), `Ok` otherwise.
    pub fn check(&self) -> Result<(), TooSmall> {
        if self.step.abs() < self.min {
            Err(TooSmall {
                step: self.step,
                min: self.min,
            })
        } else {
            Ok(())
        }
    }

    /// Starts again from `step` (for a follower that changes what it steps
    /// in), keeping the bounds and factors.
    pub fn restart(&mut self, step: f64) {
        self.step = step;
    }
}

/// What a path follower observed on one accepted step, for
/// [`Adaptation::factor`] (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// Angle (radians) between the unit tangents at the two ends of the step.
    pub angle: f64,
    /// Length of the first Newton step of the correction: the distance of
    /// the prediction from the path, to first order.
    pub correction: f64,
    /// Newton's contraction: the second step's length over the first's
    /// (0 when one step sufficed).
    pub contraction: f64,
}

/// Step-length adaptation from the observed geometry and Newton
/// contraction (module documentation: the formula and its derivation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptation {
    /// Target turn of the tangent per step, `alpha*` (radians).
    pub angle: f64,
    /// Target first Newton correction, `delta*` (the follower's norm).
    pub correction: f64,
    /// Target Newton contraction, `theta*`.
    pub contraction: f64,
    /// Largest factor of growth in one step, `f_max` (e.g. 2).
    pub max_factor: f64,
    /// Smallest factor of shrinking in one step, `f_min` (e.g. 0.25).
    pub min_factor: f64,
    /// A step whose factor falls below this, `f_reject` (e.g. 0.5), was
    /// too long: it is refused and retried with the shorter step.
    pub reject_below: f64,
}

impl Adaptation {
    /// The factor `clamp(min(alpha*/alpha, sqrt(delta*/delta),
    /// sqrt(theta*/theta)), f_min, f_max)` the step just taken should be
    /// multiplied by; an observed 0 sets no limit.
    pub fn factor(&self, observed: &Observed) -> f64 {
        let ratio = |target: f64, seen: f64, power: f64| {
            if seen > 0.0 && seen.is_finite() {
                (target / seen).powf(power)
            } else if seen == 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        };
        let f = ratio(self.angle, observed.angle, 1.0)
            .min(ratio(self.correction, observed.correction, 0.5))
            .min(ratio(self.contraction, observed.contraction, 0.5));
        f.clamp(self.min_factor, self.max_factor)
    }

    /// Whether a step with this factor ([`Adaptation::factor`]) is refused.
    pub fn rejects(&self, factor: f64) -> bool {
        factor < self.reject_below
    }
}

impl StepControl {
    /// Scales the next step by `factor` (from [`Adaptation::factor`]),
    /// magnitude capped at `max`, sign kept; [`TooSmall`] if it falls
    /// below `min`.
    pub fn scale(&mut self, factor: f64) -> Result<(), TooSmall> {
        self.step = (self.step * factor).abs().min(self.max) * self.step.signum();
        self.check()
    }
}

/// The secant (linear) predictor through the two latest points of a path,
/// `previous` then `current`: component by component
/// `current + (current - previous) * rise / run` (the difference times
/// `rise`, then divided by `run`), the point `rise / run` of the last
/// secant beyond `current`. A ratio computed beforehand is passed as
/// `rise` with `run = 1` (dividing by 1 is exact).
pub fn secant<const N: usize>(
    previous: &SVector<f64, N>,
    current: &SVector<f64, N>,
    rise: f64,
    run: f64,
) -> SVector<f64, N> {
    current + (current - previous) * rise / run
}

#[cfg(test)]
mod tests {
    use super::*;

    fn control(step: f64, min: f64, max: f64, grow: f64) -> StepControl {
        StepControl {
            step,
            min,
            max,
            grow,
            shrink: 0.5,
        }
    }

    #[test]
    fn grows_on_easy_successes_up_to_the_cap_and_stays_on_hard_ones() {
        let mut c = control(0.25, 1e-4, 0.5, 1.5);
        c.accept(true);
        assert_eq!(c.step, 0.375);
        c.accept(false);
        assert_eq!(c.step, 0.375);
        c.accept(true);
        assert_eq!(c.step, 0.5);
        c.accept(true);
        assert_eq!(c.step, 0.5);
    }

    #[test]
    fn halves_on_failures_until_below_the_minimum() {
        let mut c = control(0.05, 1e-4, 0.35, 1.5);
        let mut halvings = 0;
        let err = loop {
            match c.reject() {
                Ok(()) => halvings += 1,
                Err(e) => break e,
            }
        };
        // 0.05 / 2^9 = 9.8e-5 < 1e-4: the ninth halving fails.
        assert_eq!(halvings, 8);
        assert_eq!(err.step, 0.05 / 512.0);
        assert_eq!(err.min, 1e-4);
        assert!(err.to_string().contains("below its minimum"));
    }

    #[test]
    fn a_step_exactly_at_the_minimum_is_allowed() {
        let mut c = control(2e-4, 1e-4, 1.0, 1.5);
        assert_eq!(c.reject(), Ok(()));
        assert_eq!(c.step, 1e-4);
        assert!(c.reject().is_err());
    }

    #[test]
    fn check_refuses_a_first_step_below_the_minimum() {
        assert!(control(1e-7, 1e-6, f64::INFINITY, 1.5).check().is_err());
        assert!(control(1e-6, 1e-6, f64::INFINITY, 1.5).check().is_ok());
    }

    #[test]
    fn without_a_cap_growth_is_the_plain_product() {
        let mut c = control(0.1, 1e-6, f64::INFINITY, 1.5);
        let mut expected = 0.1_f64;
        for _ in 0..40 {
            c.accept(true);
            expected *= 1.5;
            assert_eq!(c.step.to_bits(), expected.to_bits());
        }
    }

    #[test]
    fn a_signed_step_keeps_its_sign_and_its_bounds_apply_to_the_magnitude() {
        let mut c = control(-0.01, 0.001, 0.05, 2.0);
        c.accept(true);
        assert_eq!(c.step, -0.02);
        c.accept(true);
        c.accept(true);
        assert_eq!(c.step, -0.05);
        assert_eq!(c.reject(), Ok(()));
        assert_eq!(c.step, -0.025);
        c.restart(0.0015);
        assert_eq!(c.reject().unwrap_err().step, 0.00075);
    }

    /// The arithmetic of the controller against the formulas the followers
    /// used before it, bit for bit, over awkward values.
    #[test]
    fn matches_the_hand_written_updates_to_the_bit() {
        let starts = [0.05, 0.25, 0.1 + 0.2, 1.0 / 3.0, 7.3e-3, 0.35 - 1e-17, 2.0 / 64.0 * 0.3];
        for &start in &starts {
            for &(grow, max) in &[(1.5, 0.35), (1.5, 0.5), (2.0, 0.3), (1.5, f64::INFINITY)] {
                for sign in [1.0, -1.0] {
                    let mut c = control(sign * start, 1e-9, max, grow);
                    let mut h = sign * start;
                    for k in 0..30 {
                        if k % 3 == 2 {
                            let _ = c.reject();
                            h *= 0.5;
                        } else if sign > 0.0 {
                            c.accept(true);
                            h = (h * grow).min(max);
                        } else {
                            c.accept(true);
                            h = (h * grow).abs().min(max) * h.signum();
                        }
                        assert_eq!(c.step.to_bits(), h.to_bits());
                    }
                }
            }
        }
    }

    fn adaptation() -> Adaptation {
        Adaptation {
            angle: 0.1,
            correction: 0.01,
            contraction: 0.25,
            max_factor: 2.0,
            min_factor: 0.25,
            reject_below: 0.5,
        }
    }

    #[test]
    fn adaptation_meets_the_most_demanding_target_to_leading_order() {
        let a = adaptation();
        // The angle is linear in h: twice the target angle halves the step.
        let f = a.factor(&Observed {
            angle: 0.2,
            correction: 1e-4,
            contraction: 1e-3,
        });
        assert!((f - 0.5).abs() < 1e-15, "{f}");
        // The correction is quadratic in h: four times its target halves it.
        let f = a.factor(&Observed {
            angle: 0.01,
            correction: 0.04,
            contraction: 1e-3,
        });
        assert!((f - 0.5).abs() < 1e-15, "{f}");
        // So is the contraction.
        let f = a.factor(&Observed {
            angle: 0.01,
            correction: 1e-4,
            contraction: 0.5625,
        });
        assert!((f - 2.0 / 3.0).abs() < 1e-15, "{f}");
        // Along a straight path with one Newton step the step doubles.
        let f = a.factor(&Observed {
            angle: 0.0,
            correction: 0.0,
            contraction: 0.0,
        });
        assert_eq!(f, 2.0);
        // Far off target it is clamped, and below 1/2 the step is refused.
        let f = a.factor(&Observed {
            angle: 3.0,
            correction: 0.0,
            contraction: 0.0,
        });
        assert_eq!(f, 0.25);
        assert!(a.rejects(f) && a.rejects(0.49) && !a.rejects(0.5));
        // A non-finite observation is the most cautious one.
        let f = a.factor(&Observed {
            angle: f64::NAN,
            correction: 0.0,
            contraction: 0.0,
        });
        assert_eq!(f, 0.25);
    }

    #[test]
    fn scale_keeps_the_sign_caps_the_magnitude_and_refuses_below_the_minimum() {
        let mut c = control(-0.1, 1e-3, 0.3, 1.5);
        assert_eq!(c.scale(2.0), Ok(()));
        assert_eq!(c.step, -0.2);
        assert_eq!(c.scale(2.0), Ok(()));
        assert_eq!(c.step, -0.3);
        assert!(c.scale(1e-3).is_err());
    }

    #[test]
    fn secant_extrapolates_along_the_last_chord() {
        let previous = SVector::<f64, 3>::new(1.0, 2.0, 3.0);
        let current = SVector::<f64, 3>::new(2.0, 2.0, 1.0);
        assert_eq!(
            secant(&previous, &current, 0.5, 1.0),
            SVector::<f64, 3>::new(2.5, 2.0, 0.0)
        );
        assert_eq!(
            secant(&previous, &current, 1.0, 2.0),
            SVector::<f64, 3>::new(2.5, 2.0, 0.0)
        );
        assert_eq!(secant(&previous, &current, 0.0, 1.0), current);
        assert_eq!(secant(&previous, &current, -1.0, 1.0), previous);
    }

    /// Component by component it is the loop the followers wrote by hand:
    /// `current[i] + (current[i] - previous[i]) * rise / run`.
    #[test]
    fn secant_matches_the_hand_written_loop_to_the_bit() {
        let previous = SVector::<f64, 22>::from_fn(|i, _| (i as f64 * 0.37).sin() / 3.0);
        let current = SVector::<f64, 22>::from_fn(|i, _| (i as f64 * 0.41 + 0.1).cos() / 7.0);
        for &(rise, run) in &[(0.1, 0.3), (-0.05, 0.0123), (1.0 / 3.0, 1.0), (0.7, -1e-3)] {
            let out = secant(&previous, &current, rise, run);
            for i in 0..22 {
                let mut by_hand = current[i];
                by_hand += (current[i] - previous[i]) * rise / run;
                assert_eq!(out[i].to_bits(), by_hand.to_bits());
            }
        }
    }
}
