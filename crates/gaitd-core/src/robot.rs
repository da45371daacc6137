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
//!
//! and results come back with time in `sqrt(L/g)` s, speed in `sqrt(g L)`
//! m/s and length in `L` m ([`Robot::units`]).
//!
//! Every field has a physical range ([`FIELDS`]); [`Robot::from_json`]
//! reads a robot from a JSON object and names the field at fault. The
//! converted parameters and speeds are rounded to [`SIGNIFICANT_DIGITS`]
//! digits: the conversion is not exact in binary (`12 * 9.81 / 0.3` is
//! not), and unrounded, the robot made from the reference model would be a
//! model of its own, one ulp away, with an atlas of its own.

use serde::{Deserialize, Serialize};

use crate::gait::Gait;
use crate::model::{Model, ModelParams};

/// Significant digits kept of a converted parameter or speed.
pub const SIGNIFICANT_DIGITS: usize = 12;

/// `value` rounded to [`SIGNIFICANT_DIGITS`] significant decimal digits
/// (non-finite values and zero unchanged).
pub fn round_significant(value: f64) -> f64 {
    if !value.is_finite() || value == 0.0 {
        return value;
    }
    format!("{:.*e}", SIGNIFICANT_DIGITS - 1, value)
        .parse()
        .unwrap_or(value)
}

/// A robot in SI units.
///
/// Its model ([`Robot::to_params`]) takes the robot's mass, gravity and torso length as
/// the units (module doc); results come back to SI with [`Robot::units`].
///
/// # Example
///
/// A 12 kg robot with 0.3 m legs, as long as its torso, sized like the paper's reference
/// model:
///
/// ```
/// use gaitd_core::{ModelParams, Robot};
///
/// let robot = Robot {
///     mass_kg: 12.0,
///     leg_length_m: 0.3,
///     torso_length_m: None, // as long as a leg: L = 0.3 m
///     gravity: 9.81,
///     leg_stiffness_n_per_m: 3924.0, // k = 3924 * 0.3 / (12 * 9.81) = 10
///     pitch_inertia_kg_m2: 2.16,     // J = 2.16 / (12 * 0.3^2) = 2
///     com_from_hind_hip_m: 0.15,     // lb = 0.15 / 0.3 = 0.5
///     swing_frequency_hz: 4.07,      // ks = (2 pi 4.07 sqrt(0.3 / 9.81))^2, about 20
///     stiffness_ratio: 1.0,
/// };
/// let params = robot.to_params()?;
/// assert_eq!((params.leg_stiffness, params.pitch_inertia), (10.0, 2.0));
/// assert_eq!((params.leg_length, params.com_from_hind_hip), (1.0, 0.5));
/// assert!((params.swing_stiffness - 20.0).abs() < 0.01);
///
/// // Model results in SI: a time unit is sqrt(L/g) s, a speed unit sqrt(g L) m/s.
/// let units = robot.units(&params);
/// assert!((units.time - (0.3_f64 / 9.81).sqrt()).abs() < 1e-12);
/// let speed = gaitd_core::robot::model_speed(2.0, &units); // 2 m/s as an apex speed
/// assert!((speed * units.speed - 2.0).abs() < 1e-9);
///
/// // The robot of exactly the reference model at this size, and back.
/// let exact = Robot::from_params(&ModelParams::default(), 12.0, 0.3, 9.81);
/// assert_eq!(exact.to_params()?, ModelParams::default());
/// # Ok::<(), gaitd_core::robot::RobotError>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Total mass (feet massless) \[kg\].
    pub mass_kg: f64,
    /// Resting leg length \[m\].
    pub leg_length_m: f64,
    /// Hip-to-shoulder distance \[m\]; defaults to the leg length.
    #[serde(default)]
    pub torso_length_m: Option<f64>,
    /// Gravity [m/s^2]; default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// Linear stiffness of one leg \[N/m\] (the mean of hind and front).
    pub leg_stiffness_n_per_m: f64,
    /// Torso pitch inertia about the COM \[kg m^2\].
    pub pitch_inertia_kg_m2: f64,
    /// Distance from the hind hip to the COM along the torso \[m\].
    pub com_from_hind_hip_m: f64,
    /// Natural frequency of a swinging leg \[Hz\].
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

/// What a field accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Bounds {
    /// Finite and in `[min, max]`.
    Closed(f64, f64),
    /// Finite and strictly between 0 and the torso length.
    InsideTorso,
}

/// A field of a robot's JSON: its name, whether it must be given, and the
/// range it accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Field {
    /// The field's name in JSON and in [`Robot`], e.g. `"mass_kg"`.
    pub name: &'static str,
    /// Whether the field must be given (the others have defaults).
    pub required: bool,
    /// The accepted values in words, with their unit.
    pub allowed: &'static str,
    bounds: Bounds,
}

impl Field {
    /// Whether `value` is in a closed range of the field (a field bounded
    /// by the torso length is checked with the robot, [`Robot::check`]).
    pub(crate) fn admits(&self, value: f64) -> bool {
        match self.bounds {
            Bounds::Closed(min, max) => value.is_finite() && (min..=max).contains(&value),
            Bounds::InsideTorso => value.is_finite() && value > 0.0,
        }
    }
}

/// Every field of [`Robot`], in order, with its physical range: from a
/// 10 mg insect-sized robot with 0.1 mm legs to a 100 t machine with
/// 100 m legs, on anything from a small asteroid to ten times Earth's
/// gravity. The ranges also keep every converted parameter finite and
/// positive.
pub const FIELDS: [Field; 9] = [
    Field {
        name: "mass_kg",
        required: true,
        allowed: "finite and in [1e-5, 1e5] kg",
        bounds: Bounds::Closed(1e-5, 1e5),
    },
    Field {
        name: "leg_length_m",
        required: true,
        allowed: "finite and in [1e-4, 100] m",
        bounds: Bounds::Closed(1e-4, 100.0),
    },
    Field {
        name: "torso_length_m",
        required: false,
        allowed: "finite and in [1e-4, 100] m (default: leg_length_m)",
        bounds: Bounds::Closed(1e-4, 100.0),
    },
    Field {
        name: "gravity",
        required: false,
        allowed: "finite and in [0.1, 100] m/s^2 (default 9.81)",
        bounds: Bounds::Closed(0.1, 100.0),
    },
    Field {
        name: "leg_stiffness_n_per_m",
        required: true,
        allowed: "finite and in [1e-3, 1e9] N/m",
        bounds: Bounds::Closed(1e-3, 1e9),
    },
    Field {
        name: "pitch_inertia_kg_m2",
        required: true,
        allowed: "finite and in [1e-15, 1e9] kg m^2",
        bounds: Bounds::Closed(1e-15, 1e9),
    },
    Field {
        name: "com_from_hind_hip_m",
        required: true,
        allowed: "finite and strictly between 0 and the torso length (torso_length_m, default leg_length_m) in m",
        bounds: Bounds::InsideTorso,
    },
    Field {
        name: "swing_frequency_hz",
        required: true,
        allowed: "finite and in [0, 1000] Hz",
        bounds: Bounds::Closed(0.0, 1000.0),
    },
    Field {
        name: "stiffness_ratio",
        required: false,
        allowed: "finite and in [1e-3, 1e3] (default 1)",
        bounds: Bounds::Closed(1e-3, 1e3),
    },
];

/// The field named `name`.
pub fn field(name: &str) -> Option<&'static Field> {
    FIELDS.iter().find(|f| f.name == name)
}

/// A rejected robot: the field at fault, what is wrong with it and what
/// it accepts.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("robot field `{field}` {problem}: must be {allowed}")]
pub struct RobotError {
    /// The field's name (as in JSON), or an unknown name that was given.
    pub field: String,
    /// What is wrong, e.g. `= -1 is out of range`, `is missing`.
    pub problem: String,
    /// What the field accepts.
    pub allowed: String,
    /// The value is in its own range but wrong given another field (a COM
    /// outside the given torso length), or the fields together give no
    /// valid model: a rule a per-field schema cannot state.
    pub relational: bool,
}

impl RobotError {
    fn new(field: &str, problem: impl Into<String>, allowed: impl Into<String>) -> Self {
        RobotError {
            field: field.to_string(),
            problem: problem.into(),
            allowed: allowed.into(),
            relational: false,
        }
    }

    fn relational(self) -> Self {
        RobotError {
            relational: true,
            ..self
        }
    }
}

/// The JSON type of a value, for messages.
fn json_kind(value: &serde_json::Value) -> &'static str {
    match value {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

/// Every given value (in [`FIELDS`] order) checked against its range:
/// every error, in field order. A COM is checked against the torso
/// length only when the torso length is given and in range (or, without
/// one, the leg length).
fn check_values(values: &[Option<f64>; FIELDS.len()]) -> Vec<RobotError> {
    let mut errors = Vec::new();
    let torso = values[2].or(values[1]).unwrap_or(f64::NAN);
    for (f, value) in FIELDS.iter().zip(values) {
        let Some(value) = *value else { continue };
        let inside = match f.bounds {
            Bounds::Closed(min, max) => (min..=max).contains(&value),
            // With a bad torso length the check of the torso reports first.
            Bounds::InsideTorso => value > 0.0 && !(value >= torso),
        };
        if !value.is_finite() || !inside {
            let allowed = match f.bounds {
                Bounds::InsideTorso if torso.is_finite() => {
                    format!("finite and in (0, {torso}) m, strictly inside the torso")
                }
                _ => f.allowed.to_string(),
            };
            let error = RobotError::new(f.name, format!("= {value:?} is out of range"), allowed);
            // A COM that is a positive length but not inside this
            // torso is wrong given the torso length.
            let relational = matches!(f.bounds, Bounds::InsideTorso) && value.is_finite() && value > 0.0;
            errors.push(if relational { error.relational() } else { error });
        }
    }
    errors
}

impl Robot {
    /// Reads a robot from a JSON object of its fields. Unlike serde's
    /// derived `Deserialize` (kept for the Rust API), every failure names
    /// the field and the range it accepts: a missing field, an unknown
    /// one, a value that is not a number (`"NaN"`), one out of range.
    pub fn from_json(object: &serde_json::Map<String, serde_json::Value>) -> Result<Robot, RobotError> {
        Robot::from_json_all(object).map_err(|mut errors| errors.swap_remove(0))
    }

    /// [`Robot::from_json`] reporting every problem at once (never an
    /// empty list): unknown fields, values that are not numbers, missing
    /// fields, then every given value out of its range, in that order.
    pub fn from_json_all(object: &serde_json::Map<String, serde_json::Value>) -> Result<Robot, Vec<RobotError>> {
        let mut errors = Vec::new();
        let names: Vec<&str> = FIELDS.iter().map(|f| f.name).collect();
        for unknown in object.keys().filter(|k| field(k).is_none()) {
            errors.push(RobotError::new(
                unknown,
                "is not a field of a robot",
                format!("one of {}", names.join(", ")),
            ));
        }
        let number = |f: &Field| -> Result<Option<f64>, RobotError> {
            match object.get(f.name) {
                // An explicit null leaves an optional field at its default.
                None => Ok(None),
                Some(serde_json::Value::Null) if !f.required => Ok(None),
                Some(value) => match value.as_f64() {
                    Some(v) => Ok(Some(v)),
                    None => Err(RobotError::new(
                        f.name,
                        format!("is {}, not a number", json_kind(value)),
                        format!("a number, {}", f.allowed),
                    )),
                },
            }
        };
        let mut values = [None; FIELDS.len()];
        let mut bad = [false; FIELDS.len()];
        for ((value, f), bad) in values.iter_mut().zip(&FIELDS).zip(&mut bad) {
            match number(f) {
                Ok(v) => *value = v,
                Err(e) => {
                    errors.push(e);
                    *bad = true;
                }
            }
            if value.is_none() && f.required && !*bad {
                errors.push(RobotError::new(f.name, "is missing", f.allowed));
            }
        }
        errors.extend(check_values(&values));
        if !errors.is_empty() {
            return Err(errors);
        }
        let [mass_kg, leg_length_m, torso_length_m, gravity, leg_stiffness_n_per_m, pitch_inertia_kg_m2, com_from_hind_hip_m, swing_frequency_hz, stiffness_ratio] =
            values;
        let robot = Robot {
            mass_kg: mass_kg.unwrap_or_default(),
            leg_length_m: leg_length_m.unwrap_or_default(),
            torso_length_m,
            gravity: gravity.unwrap_or_else(default_gravity),
            leg_stiffness_n_per_m: leg_stiffness_n_per_m.unwrap_or_default(),
            pitch_inertia_kg_m2: pitch_inertia_kg_m2.unwrap_or_default(),
            com_from_hind_hip_m: com_from_hind_hip_m.unwrap_or_default(),
            swing_frequency_hz: swing_frequency_hz.unwrap_or_default(),
            stiffness_ratio: stiffness_ratio.unwrap_or_else(default_ratio),
        };
        robot.check().map_err(|e| vec![e])?;
        Ok(robot)
    }

    /// The length unit `L` of the model: the torso length, by default the
    /// leg length \[m\].
    pub fn torso_length(&self) -> f64 {
        self.torso_length_m.unwrap_or(self.leg_length_m)
    }

    /// Checks every field against its range ([`FIELDS`]).
    pub fn check(&self) -> Result<(), RobotError> {
        let values = [
            Some(self.mass_kg),
            Some(self.leg_length_m),
            self.torso_length_m,
            Some(self.gravity),
            Some(self.leg_stiffness_n_per_m),
            Some(self.pitch_inertia_kg_m2),
            Some(self.com_from_hind_hip_m),
            Some(self.swing_frequency_hz),
            Some(self.stiffness_ratio),
        ];
        match check_values(&values).into_iter().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// The dimensionless model parameters of this robot (validated, each
    /// rounded to [`SIGNIFICANT_DIGITS`] digits).
    pub fn to_params(&self) -> Result<ModelParams, RobotError> {
        self.check()?;
        let (m, g, torso) = (self.mass_kg, self.gravity, self.torso_length());
        let l = self.leg_length_m / torso;
        let omega = 2.0 * std::f64::consts::PI * self.swing_frequency_hz * (torso / g).sqrt();
        let params = ModelParams {
            leg_stiffness: round_significant(self.leg_stiffness_n_per_m * torso / (m * g)),
            swing_stiffness: round_significant((omega * l).powi(2)),
            pitch_inertia: round_significant(self.pitch_inertia_kg_m2 / (m * torso * torso)),
            leg_length: round_significant(l),
            com_from_hind_hip: round_significant(self.com_from_hind_hip_m / torso),
            stiffness_ratio: self.stiffness_ratio,
        };
        // The ranges keep every parameter finite and positive; only a COM
        // within rounding of the shoulder can still fail.
        params
            .validate()
            .map_err(|e| match e.field {
                "com_from_hind_hip" => RobotError::new(
                    "com_from_hind_hip_m",
                    format!("= {:?} is out of range", self.com_from_hind_hip_m),
                    "strictly between 0 and the torso length",
                ),
                _ => RobotError::new(
                    "robot",
                    format!("gives the model parameter {e}"),
                    "a robot inside the ranges of every field",
                ),
            })
            .map_err(RobotError::relational)?;
        Ok(params)
    }

    /// The scaling that turns the model's trajectories into this robot's
    /// SI units ([`Scaling`]).
    pub fn scaling(&self) -> Scaling {
        Scaling {
            mass_kg: self.mass_kg,
            leg_length_m: self.leg_length_m,
            gravity: self.gravity,
        }
    }

    /// The SI value of each unit of the model `params` made of this robot
    /// (`params` = [`Robot::to_params`]): time `sqrt(L/g)` s, speed
    /// `sqrt(g L)` m/s, length `L` m, where `L = leg_length_m /
    /// params.leg_length` is the torso length (up to the rounding of the
    /// parameters). The same factors scale its trajectories.
    pub fn units(&self, params: &ModelParams) -> Units {
        self.scaling().units_of(params)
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

/// The model's apex speed for a speed in m/s of a robot whose units are
/// `units` ([`Robot::units`]), rounded to [`SIGNIFICANT_DIGITS`] digits so
/// that `v * sqrt(g L)` asks for `v` exactly.
pub fn model_speed(speed_m_per_s: f64, units: &Units) -> f64 {
    round_significant(speed_m_per_s / units.speed)
}

/// Speed intervals of the model (apex speeds) in m/s.
pub fn intervals_m_per_s(intervals: &[(f64, f64)], units: &Units) -> Vec<(f64, f64)> {
    intervals
        .iter()
        .map(|&(a, b)| (a * units.speed, b * units.speed))
        .collect()
}

/// Why a robot has no `gait` at apex speed `speed` (the model's units):
/// the speeds in m/s, with the model's in brackets.
pub fn absent_message(gait: Gait, speed: f64, intervals: &[(f64, f64)], units: &Units) -> String {
    let exists = if intervals.is_empty() {
        crate::atlas::NOWHERE.to_string()
    } else {
        let intervals = intervals_m_per_s(intervals, units)
            .iter()
            .zip(intervals)
            .map(|((a, b), (p, q))| format!("[{a:.4}, {b:.4}] m/s (apex speed [{p:.4}, {q:.4}])"))
            .collect::<Vec<_>>()
            .join(", ");
        format!("it exists for {intervals}")
    };
    format!(
        "gait {gait} does not exist at {:.4} m/s (apex speed {speed}) for this robot; {exists}",
        speed * units.speed
    )
}

/// A rejected [`Scaling`] field: which one, its value and the allowed range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("scaling field `{field}` = {value} is out of range: must be {allowed}")]
pub struct ScalingError {
    /// The field's serde name (`mass_kg`, `leg_length_m` or `gravity`).
    pub field: &'static str,
    /// The rejected value.
    pub value: f64,
    /// The allowed range, in words.
    pub allowed: &'static str,
}

/// The physical size of a robot, used to convert the dimensionless model to
/// SI units.
///
/// The model is dimensionless with torso mass `M = 1`, gravity `g = 1` and
/// the model's unit length `l0` (MODEL.md §1). A robot of mass `m`
/// (`mass_kg`), resting leg length `l` (`leg_length_m`) and gravity `g`
/// (`gravity`, m/s²) has `l0 = l / l_model` metres, where `l_model` is the
/// model's `leg_length` parameter (1 on the reference model, so `l0 = l`).
/// Then (see [`Units`]):
/// - time scales by `sqrt(l0/g)` (s),
/// - length by `l0` (m),
/// - speed by `sqrt(g l0)` (m/s),
/// - angular rate by `sqrt(g/l0)` (rad/s),
/// - force by `m g` (N),
/// - angles are unchanged (rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scaling {
    /// Robot mass in kg: finite, in (0, 1e5].
    pub mass_kg: f64,
    /// Resting leg length in m: finite, in (0, 100].
    pub leg_length_m: f64,
    /// Gravitational acceleration in m/s²: finite, in (0, 100].
    pub gravity: f64,
}

impl Scaling {
    /// A validated scaling.
    pub fn new(mass_kg: f64, leg_length_m: f64, gravity: f64) -> Result<Self, ScalingError> {
        let scaling = Scaling {
            mass_kg,
            leg_length_m,
            gravity,
        };
        scaling.validate()?;
        Ok(scaling)
    }

    /// Checks every field against the range of the robot field of the same
    /// name ([`FIELDS`]: `mass_kg` in [1e-5, 1e5],
    /// `leg_length_m` in [1e-4, 100], `gravity` in [0.1, 100]), so that
    /// every scaled number is finite (a gravity of 5e-324 would make times
    /// infinite). The error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), ScalingError> {
        for (field, value) in [
            ("mass_kg", self.mass_kg),
            ("leg_length_m", self.leg_length_m),
            ("gravity", self.gravity),
        ] {
            let spec = FIELDS
                .iter()
                .find(|f| f.name == field)
                .expect("a robot field of each scaling field");
            if !spec.admits(value) {
                return Err(ScalingError {
                    field,
                    value,
                    allowed: spec.allowed,
                });
            }
        }
        Ok(())
    }

    /// The conversion factors from `model`'s dimensionless units to SI.
    pub fn units(&self, model: &Model) -> Units {
        self.units_of(&model.params)
    }

    /// The conversion factors from the dimensionless units of a model with
    /// parameters `params` to SI.
    pub fn units_of(&self, params: &ModelParams) -> Units {
        let length = self.leg_length_m / params.leg_length;
        let time = (length / self.gravity).sqrt();
        Units {
            time,
            length,
            speed: (self.gravity * length).sqrt(),
            angular_rate: 1.0 / time,
            force: self.mass_kg * self.gravity,
        }
    }
}

/// Multiplicative factors from dimensionless model units to output units
/// (all 1 when unscaled). Angles are never scaled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Units {
    /// Seconds per `sqrt(l0/g)`.
    pub time: f64,
    /// Metres per `l0`.
    pub length: f64,
    /// m/s per `sqrt(g*l0)`.
    pub speed: f64,
    /// rad/s per `rad/sqrt(l0/g)`, i.e. `sqrt(g/l0)`.
    pub angular_rate: f64,
    /// Newtons per `M*g`.
    pub force: f64,
}

impl Units {
    /// The identity conversion (dimensionless output).
    pub const DIMENSIONLESS: Units = Units {
        time: 1.0,
        length: 1.0,
        speed: 1.0,
        angular_rate: 1.0,
        force: 1.0,
    };

    pub(crate) fn resolve(model: &Model, scaling: Option<&Scaling>) -> Result<Units, ScalingError> {
        match scaling {
            Some(s) => {
                s.validate()?;
                Ok(s.units(model))
            }
            None => Ok(Units::DIMENSIONLESS),
        }
    }
}

/// The orbit as `gaitd solve` prints it and the Python package's
/// `Orbit.to_dict()` returns it: every field, its symmetries on
/// `model` (`null` without one), and with `units` (a robot's) its
/// period and speeds in SI under `si` (`null` without).
pub fn orbit_report(
    orbit: &crate::atlas::BranchOrbit,
    model: Option<&crate::model::Model>,
    units: Option<Units>,
) -> serde_json::Value {
    let si = units.map(|units| {
        serde_json::json!({
            "period_s": orbit.period * units.time,
            "speed_m_per_s": orbit.speed * units.speed,
            "mean_speed_m_per_s": orbit.mean_speed * units.speed,
            "units": units,
        })
    });
    serde_json::json!({
        "si": si,
        "gait": orbit.gait,
        "orbit": orbit.orbit,
        "speed": orbit.speed,
        "mean_speed": orbit.mean_speed,
        "period": orbit.period,
        "dphi": orbit.dphi,
        "max_abs_residual": orbit.max_abs_residual,
        "multipliers": orbit.multipliers,
        "stable": orbit.stable,
        "spectral_radius": orbit.spectral_radius,
        "footfalls": orbit.footfalls,
        "suspension": orbit.suspension,
        "symmetries": model.map(|m| crate::gait::symmetries(m, &orbit.orbit)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn twelve_kg() -> Robot {
        Robot::from_params(&ModelParams::default(), 12.0, 0.3, 9.81)
    }

    #[test]
    fn the_reference_model_as_a_robot_is_exactly_the_reference_model() {
        // Unrounded, 10 * 12 * 9.81 / 0.3 * 0.3 / (12 * 9.81) is not 10.
        assert_eq!(twelve_kg().to_params().unwrap(), ModelParams::default());
        let units = twelve_kg().units(&ModelParams::default());
        assert_eq!(model_speed(5.0 * (9.81f64 * 0.3).sqrt(), &units), 5.0);
        assert_eq!(round_significant(0.1 + 0.2), 0.3);
        assert_eq!(round_significant(-0.0), 0.0);
        assert!(round_significant(f64::INFINITY).is_infinite());
    }

    #[test]
    fn json_errors_name_the_field_and_its_range() {
        let good = serde_json::to_value(twelve_kg()).unwrap();
        let good = good.as_object().unwrap().clone();
        assert_eq!(Robot::from_json(&good).unwrap(), twelve_kg());
        let with = |name: &str, value: serde_json::Value| {
            let mut object = good.clone();
            object.insert(name.into(), value);
            Robot::from_json(&object).unwrap_err()
        };
        let e = with("mass_kg", serde_json::json!("NaN"));
        assert_eq!(
            (e.field.as_str(), e.problem.as_str()),
            ("mass_kg", "is a string, not a number")
        );
        assert!(e.allowed.contains("[1e-5, 1e5] kg"), "{e}");
        let e = with("mass_kg", serde_json::json!(-1.0));
        assert_eq!(
            e.to_string(),
            "robot field `mass_kg` = -1.0 is out of range: must be finite and in [1e-5, 1e5] kg"
        );
        assert_eq!(with("colour", serde_json::json!(1)).field, "colour");
        assert_eq!(
            with("leg_length_m", serde_json::Value::Null).problem,
            "is null, not a number"
        );
        let mut missing = good.clone();
        missing.remove("leg_stiffness_n_per_m");
        assert_eq!(Robot::from_json(&missing).unwrap_err().problem, "is missing");
        // An optional field may be null or left out.
        let mut defaults = good.clone();
        defaults.insert("torso_length_m".into(), serde_json::Value::Null);
        defaults.remove("gravity");
        let robot = Robot::from_json(&defaults).unwrap();
        assert_eq!((robot.torso_length(), robot.gravity), (0.3, 9.81));
    }

    #[test]
    fn each_range_is_closed_at_its_ends() {
        let good = twelve_kg();
        assert!(Robot { mass_kg: 1e5, ..good }.check().is_ok());
        assert!(Robot {
            mass_kg: 1e5 * (1.0 + f64::EPSILON),
            ..good
        }
        .check()
        .is_err());
        assert!(Robot {
            swing_frequency_hz: 0.0,
            ..good
        }
        .to_params()
        .is_ok());
        assert!(Robot { gravity: 0.1, ..good }.to_params().is_ok());
        assert!(Robot { gravity: 0.099, ..good }.check().is_err());
        let e = Robot {
            com_from_hind_hip_m: 0.3,
            ..good
        }
        .check()
        .unwrap_err();
        assert_eq!(e.allowed, "finite and in (0, 0.3) m, strictly inside the torso");
        // The extreme corners still convert to a valid model.
        for (m, l, g) in [(1e-5, 100.0, 0.1), (1e5, 1e-4, 100.0)] {
            let robot = Robot {
                mass_kg: m,
                leg_length_m: l,
                torso_length_m: None,
                gravity: g,
                leg_stiffness_n_per_m: 1e9,
                pitch_inertia_kg_m2: 1e-15,
                com_from_hind_hip_m: l / 2.0,
                swing_frequency_hz: 1000.0,
                stiffness_ratio: 1e3,
            };
            robot.to_params().unwrap();
        }
    }

    #[test]
    fn an_absent_gait_is_described_in_m_per_s() {
        let units = twelve_kg().units(&ModelParams::default());
        let message = absent_message(Gait::HG, 8.0, &[(4.6, 6.2)], &units);
        let unit = (9.81f64 * 0.3).sqrt();
        assert!(
            message.contains(&format!("{:.4} m/s (apex speed 8)", 8.0 * unit)),
            "{message}"
        );
        assert!(
            message.contains(&format!(
                "[{:.4}, {:.4}] m/s (apex speed [4.6000, 6.2000])",
                4.6 * unit,
                6.2 * unit
            )),
            "{message}"
        );
        assert!(
            absent_message(Gait::HG, 8.0, &[], &units).ends_with("; the atlas has it at no speed in its speed window")
        );
    }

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
        let e = Robot {
            com_from_hind_hip_m: 0.5,
            ..good
        }
        .to_params()
        .unwrap_err();
        assert_eq!(e.field, "com_from_hind_hip_m");
        let e = Robot {
            swing_frequency_hz: f64::NAN,
            ..good
        }
        .to_params()
        .unwrap_err();
        assert_eq!(e.field, "swing_frequency_hz");
    }
}
