//! Step-size control and the secant predictor, shared by every path
//! follower of the core: branch continuation, parameter homotopy, the
//! corrector's walk to a speed and the locus sweep.
//!
//! This module owns how a step grows after an easy success and shrinks
//! after a failure ([`StepControl`]), and the linear extrapolation through
//! the two latest points of a path ([`secant`]). It knows nothing of
//! orbits or models; each follower keeps its own constants (first step,
//! bounds, factors) and decides what makes a step easy.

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
