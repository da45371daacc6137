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

use nalgebra::SVector;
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

/// An orbit's 22 numbers in the reference layout, as a nalgebra vector
/// (so differences, norms and max-abs distances come with it).
///
/// In JSON (the API, stored atlases) it is a plain array of 22 numbers:
/// it serializes through `[f64; 22]`, not nalgebra's own serde form.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; ORBIT_DIM]", into = "[f64; ORBIT_DIM]")]
pub struct OrbitVector(pub SVector<f64, ORBIT_DIM>);

impl From<[f64; ORBIT_DIM]> for OrbitVector {
    fn from(values: [f64; ORBIT_DIM]) -> Self {
        OrbitVector(SVector::from(values))
    }
}

impl From<OrbitVector> for [f64; ORBIT_DIM] {
    fn from(orbit: OrbitVector) -> Self {
        *orbit.as_array()
    }
}

impl OrbitVector {
    /// The 22 numbers as an array (what the stride map, Jacobian and
    /// admissibility checks take).
    pub fn as_array(&self) -> &[f64; ORBIT_DIM] {
        &self.0.data.0[0]
    }
    /// Euclidean distance to `other` in the 22-number layout (the norm
    /// every tolerance on orbits is given in).
    pub fn distance_to(&self, other: &OrbitVector) -> f64 {
        (self.0 - other.0).norm()
    }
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
        Ok(OrbitVector::from(out))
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
pub fn wrap_time<S: crate::scalar::Scalar>(t: S, period: S) -> S {
    if t.re() < 0.0 {
        t + period
    } else if t.re() > period.re() {
        t - period
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 22 numbers that stress the JSON round trip: shortest forms, long
    /// mantissas, a negative zero, a subnormal, huge and tiny magnitudes.
    fn awkward() -> [f64; ORBIT_DIM] {
        let mut a = [0.0; ORBIT_DIM];
        for (i, v) in a.iter_mut().enumerate() {
            *v = (i as f64 + 0.1) / 3.0 * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        a[3] = -0.0;
        a[4] = 0.1 + 0.2;
        a[5] = f64::MIN_POSITIVE / 8.0;
        a[6] = 1.7976931348623157e308;
        a[7] = 5e-324;
        a
    }

    #[test]
    fn json_is_the_plain_array_of_22_numbers() {
        let a = awkward();
        let o = OrbitVector::from(a);
        let json = serde_json::to_string(&o).unwrap();
        assert_eq!(json, serde_json::to_string(&a).unwrap());
        assert!(json.starts_with('[') && !json.starts_with("[["));
        assert_eq!(serde_json::to_value(o).unwrap().as_array().unwrap().len(), ORBIT_DIM);
    }

    #[test]
    fn json_reads_back_bit_for_bit() {
        let a = awkward();
        let back: OrbitVector = serde_json::from_str(&serde_json::to_string(&OrbitVector::from(a)).unwrap()).unwrap();
        for (x, y) in back.as_array().iter().zip(a.iter()) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        // And the array's own JSON reads as an orbit.
        let from_array: OrbitVector = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        assert_eq!(from_array, back);
    }

    #[test]
    fn json_of_the_wrong_length_or_shape_is_refused() {
        assert!(serde_json::from_str::<OrbitVector>(&serde_json::to_string(&[1.0; 21]).unwrap()).is_err());
        assert!(serde_json::from_str::<OrbitVector>(&serde_json::to_string(&vec![1.0; 23]).unwrap()).is_err());
        assert!(serde_json::from_str::<OrbitVector>("[[1.0]]").is_err());
        assert!(serde_json::from_str::<OrbitVector>(r#"{"0": 1.0}"#).is_err());
    }

    #[test]
    fn the_array_the_vector_and_the_accessors_agree() {
        let a = awkward();
        let o = OrbitVector::from(a);
        assert_eq!(o.as_array(), &a);
        assert_eq!(<[f64; ORBIT_DIM]>::from(o), a);
        for (i, v) in a.iter().enumerate() {
            assert_eq!(o.0[i].to_bits(), v.to_bits());
        }
        assert_eq!(o.speed(), a[DX]);
        assert_eq!(o.period(), a[PERIOD]);
        assert_eq!(o.pitch_rate(), a[DPHI]);
    }

    #[test]
    fn from_slice_takes_22_finite_numbers() {
        let a = awkward();
        assert_eq!(OrbitVector::from_slice(&a).unwrap(), OrbitVector::from(a));
        assert!(OrbitVector::from_slice(&a[..21])
            .unwrap_err()
            .to_string()
            .contains("22 numbers, got 21"));
        let mut bad = a;
        bad[PERIOD] = f64::NAN;
        assert!(OrbitVector::from_slice(&bad)
            .unwrap_err()
            .to_string()
            .contains("orbit[21] (T)"));
    }

    #[test]
    fn wrap_time_shifts_by_one_period_at_most() {
        assert_eq!(wrap_time(0.3, 1.0), 0.3);
        assert_eq!(wrap_time(-0.25, 1.0), 0.75);
        assert_eq!(wrap_time(1.25, 1.0), 0.25);
        assert_eq!(wrap_time(0.0, 1.0), 0.0);
        assert_eq!(wrap_time(1.0, 1.0), 1.0);
        // Once only.
        assert_eq!(wrap_time(2.5, 1.0), 1.5);
    }

    #[test]
    fn stance_times_are_wrapped_into_the_period() {
        let mut a = [0.0; ORBIT_DIM];
        a[PERIOD] = 2.0;
        a[touchdown(1)] = -0.5;
        a[liftoff(1)] = 2.5;
        let o = OrbitVector::from(a);
        assert_eq!(o.stance_times(1), (1.5, 0.5));
    }
}
