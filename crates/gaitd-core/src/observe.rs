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

/// Receives progress from continuation and atlas building. All methods
/// have defaults; `cancelled` returning true stops the work.
pub trait Observer: Sync {
    fn progress(&self, _progress: &Progress) {}
    fn cancelled(&self) -> bool {
        false
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}
