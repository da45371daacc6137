//! A robot described in physical (SI) terms, and its conversion to and
//! from the dimensionless model parameters.
//!
//! The model's units (MODEL.md §1) are the torso mass `m`, gravity `g` and
//! the torso length `L` (the robot's hip-to-shoulder distance; when it is
//! not given the torso is taken as long as a resting leg). Then:
//!
//! | parameter | dimensionless | from SI |
//! |---|---|---|
//! | `leg_length` (l) | leg / torso | `leg_length_m / L` |
//! | `leg_stiffness` (k) | per leg, in m g / L | `k_SI L / (m g)` |
//! | `pitch_inertia` (J) | in m L^2 | `J_SI / (m L^2)` |
//! | `com_from_hind_hip` (lb) | in L | `com_from_hind_hip_m / L` |
//! | `swing_stiffness` (ks) | swing frequency sqrt(ks)/l in sqrt(g/L) | `(2 pi f l sqrt(L/g))^2` |
//! | `stiffness_ratio` (kr) | hind/front | unchanged |

use serde::{Deserialize, Serialize};

use crate::model::{ModelParams, ParameterError};

/// A robot in SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Total mass (feet massless) [kg].
    pub mass_kg: f64,
    /// Resting leg length [m].
    pub leg_length_m: f64,
    /// Hip-to-shoulder distance [m]; defaults to the leg length.
    #[serde(default)]
    pub torso_length_m: Option<f64>,
    /// Gravity [m/s^2]; default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// Linear stiffness of one leg [N/m] (the mean of hind and front).
    pub leg_stiffness_n_per_m: f64,
    /// Torso pitch inertia about the COM [kg m^2].
    pub pitch_inertia_kg_m2: f64,
    /// Distance from the hind hip to the COM along the torso [m].
    pub com_from_hind_hip_m: f64,
    /// Natural frequency of a swinging leg [Hz].
    pub swing_frequency_hz: f64,
    /// Hind/front stiffness ratio; default 1.
    #[serde(default = "default_ratio")]
    pub stiffness_ratio: f64,
}

fn default_gravity() -> f64 {
    9.81
}

fn default_ratio() -> f64 {
    1.0
}

impl Robot {
    fn torso_length(&self) -> f64 {
        self.torso_length_m.unwrap_or(self.leg_length_m)
    }

    fn check(&self) -> Result<(), ParameterError> {
        let positive: [(&'static str, f64); 7] = [
            ("mass_kg", self.mass_kg),
            ("leg_length_m", self.leg_length_m),
            ("torso_length_m", self.torso_length()),
            ("gravity", self.gravity),
            ("leg_stiffness_n_per_m", self.leg_stiffness_n_per_m),
            ("pitch_inertia_kg_m2", self.pitch_inertia_kg_m2),
            ("stiffness_ratio", self.stiffness_ratio),
        ];
        for (field, value) in positive {
            if !value.is_finite() || value <= 0.0 {
                return Err(ParameterError { field, value, allowed: "finite and > 0" });
            }
        }
        for (field, value) in [("swing_frequency_hz", self.swing_frequency_hz), ("com_from_hind_hip_m", self.com_from_hind_hip_m)] {
            if !value.is_finite() || value < 0.0 {
                return Err(ParameterError { field, value, allowed: "finite and >= 0" });
            }
        }
        Ok(())
    }

    /// The dimensionless model parameters of this robot (validated).
    pub fn to_params(&self) -> Result<ModelParams, ParameterError> {
        self.check()?;
        let (m, g, torso) = (self.mass_kg, self.gravity, self.torso_length());
        let l = self.leg_length_m / torso;
        let omega = 2.0 * std::f64::consts::PI * self.swing_frequency_hz * (torso / g).sqrt();
        let params = ModelParams {
            leg_stiffness: self.leg_stiffness_n_per_m * torso / (m * g),
            swing_stiffness: (omega * l).powi(2),
            pitch_inertia: self.pitch_inertia_kg_m2 / (m * torso * torso),
            leg_length: l,
            com_from_hind_hip: self.com_from_hind_hip_m / torso,
            stiffness_ratio: self.stiffness_ratio,
        };
        params.validate().map_err(|e| match e.field {
            "com_from_hind_hip" => ParameterError {
                field: "com_from_hind_hip_m",
                value: self.com_from_hind_hip_m,
                allowed: "strictly between 0 and the torso length",
            },
            _ => e,
        })?;
        Ok(params)
    }

    /// The robot of mass `mass_kg`, torso length `torso_length_m` and
    /// gravity `gravity` whose dimensionless parameters are `params`.
    pub fn from_params(params: &ModelParams, mass_kg: f64, torso_length_m: f64, gravity: f64) -> Robot {
        let (m, g, torso) = (mass_kg, gravity, torso_length_m);
        let l = params.leg_length;
        let omega = params.swing_stiffness.sqrt() / l; // in sqrt(g / L)
        Robot {
            mass_kg,
            leg_length_m: l * torso,
            torso_length_m: Some(torso),
            gravity,
            leg_stiffness_n_per_m: params.leg_stiffness * m * g / torso,
            pitch_inertia_kg_m2: params.pitch_inertia * m * torso * torso,
            com_from_hind_hip_m: params.com_from_hind_hip * torso,
            swing_frequency_hz: omega * (g / torso).sqrt() / (2.0 * std::f64::consts::PI),
            stiffness_ratio: params.stiffness_ratio,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_model_round_trips_through_a_12_kg_robot() {
        let reference = ModelParams::default();
        let robot = Robot::from_params(&reference, 12.0, 0.3, 9.81);
        assert!((robot.leg_stiffness_n_per_m - 10.0 * 12.0 * 9.81 / 0.3).abs() < 1e-9);
        assert!((robot.pitch_inertia_kg_m2 - 2.0 * 12.0 * 0.09).abs() < 1e-12);
        let back = robot.to_params().unwrap();
        for (a, b) in [
            (back.leg_stiffness, reference.leg_stiffness),
            (back.swing_stiffness, reference.swing_stiffness),
            (back.pitch_inertia, reference.pitch_inertia),
            (back.leg_length, reference.leg_length),
            (back.com_from_hind_hip, reference.com_from_hind_hip),
            (back.stiffness_ratio, reference.stiffness_ratio),
        ] {
            assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn bad_robot_fields_are_named() {
        let good = Robot::from_params(&ModelParams::default(), 12.0, 0.3, 9.81);
        assert!(good.to_params().is_ok());
        let e = Robot { mass_kg: -1.0, ..good }.to_params().unwrap_err();
        assert_eq!(e.field, "mass_kg");
        let e = Robot { com_from_hind_hip_m: 0.5, ..good }.to_params().unwrap_err();
        assert_eq!(e.field, "com_from_hind_hip_m");
        let e = Robot { swing_frequency_hz: f64::NAN, ..good }.to_params().unwrap_err();
        assert_eq!(e.field, "swing_frequency_hz");
    }
}
