//! The reference layout of an orbit's 22 unknowns (MODEL.md §2):
//!
//! ```text
//! dx, y, dy, phi, dphi,
//! alpha_BL, dalpha_BL, alpha_FL, dalpha_FL, alpha_BR, dalpha_BR, alpha_FR, dalpha_FR,
//! t_BL_TD, t_BL_LO, t_FL_TD, t_FL_LO, t_BR_TD, t_BR_LO, t_FR_TD, t_FR_LO,
//! T
//! ```
//!
//! The residual uses the same indices: 13 periodicity residuals (every
//! state but x), 8 ground residuals at the event times, and `dy(T)`.

use serde::{Deserialize, Serialize};

/// Number of unknowns of an orbit, and of its residuals: 22.
pub const ORBIT_DIM: usize = 22;
/// Number of periodic states (everything but x).
pub const PERIODIC_DIM: usize = 13;

/// Index of `dx`, the apex forward speed: the orbit's speed.
pub const DX: usize = 0;
/// Index of `y`, the COM height at the apex.
pub const Y: usize = 1;
/// Index of `dy` at the apex (0 on an orbit: the section).
pub const DY: usize = 2;
/// Index of `phi`, the torso pitch at the apex.
pub const PHI: usize = 3;
/// Index of `dphi`, the pitch rate at the apex (its sign: gathered or extended).
pub const DPHI: usize = 4;
/// Index of the period `T`, the last number.
pub const PERIOD: usize = 21;

/// Index of leg `leg`'s angle.
pub const fn alpha(leg: usize) -> usize {
    5 + 2 * leg
}
/// Index of leg `leg`'s angular rate.
pub const fn dalpha(leg: usize) -> usize {
    6 + 2 * leg
}
/// Index of leg `leg`'s touchdown time.
pub const fn touchdown(leg: usize) -> usize {
    13 + 2 * leg
}
/// Index of leg `leg`'s liftoff time.
pub const fn liftoff(leg: usize) -> usize {
    14 + 2 * leg
}

/// The names of the 22 numbers, in order.
pub const NAMES: [&str; ORBIT_DIM] = [
    "dx",
    "y",
    "dy",
    "phi",
    "dphi",
    "alpha_BL",
    "dalpha_BL",
    "alpha_FL",
    "dalpha_FL",
    "alpha_BR",
    "dalpha_BR",
    "alpha_FR",
    "dalpha_FR",
    "t_BL_TD",
    "t_BL_LO",
    "t_FL_TD",
    "t_FL_LO",
    "t_BR_TD",
    "t_BR_LO",
    "t_FR_TD",
    "t_FR_LO",
    "T",
];

/// An orbit's 22 numbers in the reference layout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct OrbitVector(pub [f64; ORBIT_DIM]);

impl OrbitVector {
    /// Apex forward speed (the paper's speed axis).
    pub fn speed(&self) -> f64 {
        self.0[DX]
    }
    /// The stride period T, in sqrt(l0/g).
    pub fn period(&self) -> f64 {
        self.0[PERIOD]
    }
    /// The pitch rate dphi at the apex, in rad per sqrt(l0/g): > 0 labels the gait gathered,
    /// < 0 extended ([`crate::gait::classify`]).
    pub fn pitch_rate(&self) -> f64 {
        self.0[DPHI]
    }
    /// Leg `leg`'s (touchdown, liftoff) times, wrapped into [0, T].
    pub fn stance_times(&self, leg: usize) -> (f64, f64) {
        let t = self.period();
        (wrap_time(self.0[touchdown(leg)], t), wrap_time(self.0[liftoff(leg)], t))
    }
    /// Parses a slice of exactly 22 finite numbers.
    pub fn from_slice(values: &[f64]) -> Result<Self, OrbitInputError> {
        if values.len() != ORBIT_DIM {
            return Err(OrbitInputError::Length { got: values.len() });
        }
        let mut out = [0.0; ORBIT_DIM];
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                return Err(OrbitInputError::NonFinite {
                    index: i,
                    name: NAMES[i],
                    value: *v,
                });
            }
            out[i] = *v;
        }
        Ok(OrbitVector(out))
    }
}

/// Why a list of numbers is not an orbit ([`OrbitVector::from_slice`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OrbitInputError {
    /// Not [`ORBIT_DIM`] numbers.
    #[error("orbit must have {ORBIT_DIM} numbers, got {got}")]
    Length {
        /// How many there were.
        got: usize,
    },
    /// A number that is not finite.
    #[error("orbit[{index}] ({name}) must be finite")]
    NonFinite {
        /// Its position in the layout.
        index: usize,
        /// Its name in the layout ([`NAMES`]).
        name: &'static str,
        /// The value.
        value: f64,
    },
}

/// Takes an event time modulo the period: a time below 0 or above `period`
/// is shifted by one period (once).
pub fn wrap_time(t: f64, period: f64) -> f64 {
    if t < 0.0 {
        t + period
    } else if t > period {
        t - period
    } else {
        t
    }
}
