//! How a long computation reports to whoever drives it (the CLI's
//! progress bar, the service's job progress) and learns that it should
//! stop: the [`Observer`] every long computation of the core takes. The
//! bottom layer of the core: it imports nothing from it.

use serde::{Deserialize, Serialize};

/// Progress of a long computation.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Progress {
    /// Estimated fraction done, 0..=1.
    pub fraction: f64,
    /// What is being computed now (e.g. "branch 3 (HG)").
    pub current: String,
    /// Orbits computed so far.
    pub orbits: usize,
}

impl Progress {
    /// This progress of one stage as the whole sees it: the stage's
    /// fraction (clamped to 0..=1, 0 if not finite) mapped into `span`,
    /// the message after `prefix`.
    pub fn within(&self, span: (f64, f64), prefix: &str) -> Progress {
        let (lo, hi) = span;
        let own = if self.fraction.is_finite() {
            self.fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        Progress {
            fraction: lo + (hi - lo) * own,
            current: format!("{prefix}{}", self.current),
            orbits: self.orbits,
        }
    }
}

/// Receives progress from continuation and atlas building. All methods
/// have defaults; `cancelled` returning true stops the work.
pub trait Observer: Sync {
    /// Receives a progress report. Long computations call it from their worker threads,
    /// possibly several at once. The default ignores it.
    fn progress(&self, _progress: &Progress) {}
    /// Whether the computation should stop, asked between units of work (continuation
    /// steps, test-function evaluations, corrections); once `true`, it ends soon with its
    /// cancelled error. The default never cancels.
    fn cancelled(&self) -> bool {
        false
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// One stage of a longer computation: the stage reports its own fraction
/// (0 to 1) and the whole sees it mapped into `span`, with `prefix` before
/// each message; cancellation is the whole's. Stages laid end to end keep
/// the whole's progress from running backwards (an atlas seeded by
/// homotopy computes another model's atlas first).
pub struct Stage<'a> {
    /// The observer of the whole computation: it receives the mapped progress and answers
    /// [`Observer::cancelled`] for the stage.
    pub whole: &'a dyn Observer,
    /// The part `(start, end)` of the whole's fraction, in 0..=1, this stage covers.
    pub span: (f64, f64),
    /// Put before each of the stage's messages, e.g. `"centred model: "`.
    pub prefix: &'static str,
}

impl Observer for Stage<'_> {
    fn progress(&self, progress: &Progress) {
        self.whole.progress(&progress.within(self.span, self.prefix));
    }
    fn cancelled(&self) -> bool {
        self.whole.cancelled()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[derive(Default)]
    struct Record(Mutex<Vec<(f64, String)>>);
    impl Observer for Record {
        fn progress(&self, p: &Progress) {
            self.0.lock().unwrap().push((p.fraction, p.current.clone()));
        }
    }

    #[test]
    fn a_stage_maps_its_fraction_into_its_span() {
        let whole = Record::default();
        let stage = Stage {
            whole: &whole,
            span: (0.5, 1.0),
            prefix: "target: ",
        };
        for fraction in [0.0, 0.5, 1.0, 7.0, f64::NAN] {
            stage.progress(&Progress {
                fraction,
                current: "x".into(),
                orbits: 0,
            });
        }
        let seen: Vec<f64> = whole.0.lock().unwrap().iter().map(|r| r.0).collect();
        assert_eq!(seen, [0.5, 0.75, 1.0, 1.0, 0.5]);
        assert_eq!(whole.0.lock().unwrap()[0].1, "target: x");
    }
}
