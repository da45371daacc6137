//! Periodic orbits in the 22-number reference layout (MODEL.md §2): the
//! layout itself, the stride map and its residual, the exact Jacobian, the
//! Newton corrector, the Floquet multipliers of the apex return map, and
//! admissibility: whether a periodic orbit is a gait at all.

pub mod admissible;
pub mod corrector;
pub mod floquet;
pub mod jacobian;
pub mod layout;
pub mod stride;

pub use admissible::{Admissibility, Check, Condition, Inadmissible};
pub use corrector::{Constraint, CorrectError, Corrected, Corrector, EventOrderError};
pub use floquet::Floquet;
pub use layout::{OrbitInputError, OrbitVector, ORBIT_DIM};
pub use stride::{residual, simulate, StrideError, StrideRecord};
