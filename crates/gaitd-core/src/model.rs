//! The planar quadrupedal SLIP of MODEL.md §1: its parameters, state, legs,
//! equations of motion, ground events and the leg-rate reset.
//!
//! Everything is dimensionless: torso mass 1, gravity 1, lengths in torso
//! lengths (the reference model's resting leg, `l = 1`, is as long as the
//! torso; MODEL.md §1 gives the units).

use serde::{Deserialize, Serialize};

use std::ops::{Add, Div, Mul};

use crate::integrate::VectorField;
use crate::scalar::Scalar;

/// The number of states: x, dx, y, dy, phi, dphi and (alpha, dalpha) of
/// each leg.
pub const STATE_DIM: usize = 14;

/// Indices into the 14-state vector.
pub mod state {
    /// Forward position x of the torso COM, in torso lengths l0; 0 at the apex a stride starts
    /// from (it is not an unknown of the orbit: x(T) is the distance a stride travels).
    pub const X: usize = 0;
    /// Forward velocity dx of the COM, in sqrt(g l0); its value at the apex is the orbit's
    /// speed.
    pub const DX: usize = 1;
    /// Height y of the COM above the ground, in l0.
    pub const Y: usize = 2;
    /// Vertical velocity dy of the COM, in sqrt(g l0), positive upward; 0 at the apex section.
    pub const DY: usize = 3;
    /// Torso pitch angle phi in rad, positive nose up: a hip at signed offset `d_i` is at
    /// height `y + d_i sin phi`, so phi > 0 raises the front hips (MODEL.md §1).
    pub const PHI: usize = 4;
    /// Pitch rate dphi, in rad per sqrt(l0/g); its sign at the apex tells a gathered gait
    /// (> 0) from an extended one (< 0) (MODEL.md §3).
    pub const DPHI: usize = 5;
    /// Leg angle relative to the torso of leg `leg`.
    pub const fn alpha(leg: usize) -> usize {
        6 + 2 * leg
    }
    /// Leg angular rate of leg `leg`.
    pub const fn dalpha(leg: usize) -> usize {
        7 + 2 * leg
    }
}

/// The four legs, in the order of the reference layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Leg {
    /// Left hind.
    BL = 0,
    /// Left front.
    FL = 1,
    /// Right hind.
    BR = 2,
    /// Right front.
    FR = 3,
}

impl Leg {
    /// The four legs in layout order (BL, FL, BR, FR), the order of [`Leg::index`].
    pub const ALL: [Leg; 4] = [Leg::BL, Leg::FL, Leg::BR, Leg::FR];

    /// The leg's number in the layout order, 0 to 3 (BL, FL, BR, FR): the `leg` argument of
    /// [`state::alpha`], of the model's methods and of the orbit layout's indices.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether this is a hind leg (BL or BR), whose hip sits `lb` behind the COM; a front
    /// leg's hip sits `1 - lb` ahead of it.
    pub fn is_hind(self) -> bool {
        matches!(self, Leg::BL | Leg::BR)
    }

    /// The leg's two-letter name, "BL", "FL", "BR" or "FR", as in the orbit layout's names
    /// (`alpha_BL`, `t_FR_TD`), in footfall lists and in messages.
    pub fn name(self) -> &'static str {
        match self {
            Leg::BL => "BL",
            Leg::FL => "FL",
            Leg::BR => "BR",
            Leg::FR => "FR",
        }
    }
}

/// A set of legs on the ground, as a bit mask over [`Leg::index`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Contact(pub u8);

impl Contact {
    /// Whether leg number `leg` ([`Leg::index`]) is on the ground.
    pub fn contains(self, leg: usize) -> bool {
        self.0 & (1 << leg) != 0
    }
    /// Flips leg `leg` between flight and stance: the contact set after that leg's touchdown
    /// or liftoff.
    pub fn toggle(&mut self, leg: usize) {
        self.0 ^= 1 << leg;
    }
}

/// A rejected model parameter: which field, its value, the allowed range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("model parameter `{field}` = {value:?} is out of range: must be {allowed}")]
pub struct ParameterError {
    /// The rejected parameter's field name in [`ModelParams`], e.g. `"leg_stiffness"`; with
    /// `derived`, the parameter the out-of-range derived quantity is charged to.
    pub field: &'static str,
    /// The rejected parameter's value as given (it may be NaN or infinite).
    pub value: f64,
    /// The accepted range in words, e.g. `"finite and > 0"`: what the message says the value
    /// "must be".
    pub allowed: &'static str,
    /// The value is within its own range, but a quantity derived from it
    /// and the other parameters (a leg pair's stiffness, 1/J) is not: a
    /// rule about the parameters together, not about this one alone.
    pub derived: bool,
}

/// The model's parameters. Serde names are readable; the paper's symbols
/// are accepted as aliases:
///
/// | field | paper | meaning | reference |
/// |---|---|---|---|
/// | `leg_stiffness` | `k` | linear stiffness of one leg | 10 |
/// | `swing_stiffness` | `ks` | torsional swing stiffness (swing frequency sqrt(ks)/l) | 20 |
/// | `pitch_inertia` | `J` | torso pitch inertia | 2 |
/// | `leg_length` | `l` | resting leg length / torso length | 1 |
/// | `com_from_hind_hip` | `lb` | hind hip to COM distance / torso length | 0.5 |
/// | `stiffness_ratio` | `kr` | hind/front leg stiffness ratio | 1 |
///
/// # Example
///
/// The reference model, and a model with the COM moved back and stiffer hind legs, given
/// in the paper's symbols (every field left out keeps its reference value):
///
/// ```
/// use gaitd_core::ModelParams;
///
/// let model = ModelParams::default().build()?;
/// assert_eq!(model.stiffness, [10.0; 4]); // k_i of BL, FL, BR, FR
/// assert_eq!(model.hip_offset, [-0.5, 0.5, -0.5, 0.5]); // d_i: -lb hind, 1 - lb front
///
/// let params: ModelParams = serde_json::from_str(r#"{"lb": 0.4, "kr": 1.5}"#)?;
/// assert_eq!(params.leg_stiffness, 10.0);
/// assert!(!params.is_fore_aft_symmetric());
/// let model = params.build()?;
/// assert_eq!(model.hip_offset, [-0.4, 0.6, -0.4, 0.6]);
/// let (k_hind, k_front) = (model.stiffness[0], model.stiffness[1]);
/// assert!((k_hind / k_front - 1.5).abs() < 1e-12); // kr = k_hind / k_front
/// assert!((k_hind + k_front - 20.0).abs() < 1e-12); // = 2k
///
/// // A parameter out of its range is refused, naming it and the range.
/// let bad = ModelParams { com_from_hind_hip: 1.0, ..ModelParams::default() };
/// let err = bad.build().unwrap_err();
/// assert_eq!((err.field, err.allowed), ("com_from_hind_hip", "finite and in (0, 1)"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// `k`: linear stiffness of one leg, in M g / l0 (reference 10, must be > 0): the mean of
    /// the hind and front leg stiffnesses, which `stiffness_ratio` splits as
    /// `k_hind = 2k/(1 + 1/kr)`, `k_front = 2k/(1 + kr)` (MODEL.md §1).
    #[serde(alias = "k")]
    pub leg_stiffness: f64,
    /// `ks`: stiffness of the torsional spring that swings a leg in flight about its hip
    /// (reference 20, must be >= 0; 0 lets the legs swing freely): a swinging leg's natural
    /// angular frequency is `sqrt(ks)/l` per sqrt(l0/g).
    #[serde(alias = "ks")]
    pub swing_stiffness: f64,
    /// `J`: pitch moment of inertia of the torso about the COM, in M l0^2 (reference 2,
    /// must be > 0).
    #[serde(alias = "J")]
    pub pitch_inertia: f64,
    /// `l`: resting (uncompressed) leg length, in torso lengths (reference 1, must be > 0). A
    /// stance leg compressed to `L_i` pushes with `k_i (l - L_i)`; a leg touches down where
    /// its hip is `l cos theta_i` above the ground.
    #[serde(alias = "l")]
    pub leg_length: f64,
    /// `lb`: distance from the hind hip to the COM along the torso, in torso lengths (reference
    /// 0.5, the COM centred; must be in (0, 1)); the front hip is `1 - lb` ahead of the COM.
    #[serde(alias = "lb")]
    pub com_from_hind_hip: f64,
    /// `kr`: ratio of hind to front leg stiffness, `k_hind / k_front` (reference 1, must
    /// be > 0). With `lb = 0.5` and `kr = 1` the model is fore-aft symmetric
    /// ([`ModelParams::is_fore_aft_symmetric`]); it has the in-place hop where a vertical
    /// stance is torque-free, `lb kr = 1 - lb` (MODEL.md §4, [`crate::seed`]).
    #[serde(alias = "kr")]
    pub stiffness_ratio: f64,
}

impl Default for ModelParams {
    /// The reference model of the paper.
    fn default() -> Self {
        ModelParams {
            leg_stiffness: 10.0,
            swing_stiffness: 20.0,
            pitch_inertia: 2.0,
            leg_length: 1.0,
            com_from_hind_hip: 0.5,
            stiffness_ratio: 1.0,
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

/// A parameter's name, value, allowed range in words and test.
type RangeCheck = (&'static str, f64, &'static str, fn(f64) -> bool);

/// Every parameter of [`ModelParams`] in its field order: the serde name
/// and the paper's symbol (an alias).
pub const PARAMETER_NAMES: [(&str, &str); 6] = [
    ("leg_stiffness", "k"),
    ("swing_stiffness", "ks"),
    ("pitch_inertia", "J"),
    ("leg_length", "l"),
    ("com_from_hind_hip", "lb"),
    ("stiffness_ratio", "kr"),
];

/// A problem with one member of a model's JSON object, named as the
/// client wrote it (`k` stays `k`, an unknown `K` is `K`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("model field `{field}` {problem}: must be {allowed}")]
pub struct ModelFieldError {
    /// The member's name as written in the request.
    pub field: String,
    /// What is wrong, e.g. `= -1.0 is out of range`, `is not a model parameter`.
    pub problem: String,
    /// What the member accepts.
    pub allowed: String,
    /// The value is in its own range but a quantity derived from the
    /// parameters together is not ([`ParameterError::derived`]).
    pub derived: bool,
}

impl ModelParams {
    /// Reads overrides of the reference parameters from a JSON object (by
    /// name or by the paper's symbol) and validates them, reporting every
    /// problem at once, each named as the client wrote it: unknown
    /// members, a parameter given twice (by name and symbol), values that
    /// are not numbers, values out of range; then, when each value is in
    /// its own range, the derived quantities ([`ModelParams::validate`]).
    ///
    /// ```
    /// use gaitd_core::ModelParams;
    /// let json = serde_json::json!({"k": -1, "K": 3, "lb": "half"});
    /// let errors = ModelParams::from_json(json.as_object().unwrap()).unwrap_err();
    /// let fields: Vec<&str> = errors.iter().map(|e| e.field.as_str()).collect();
    /// assert_eq!(fields, ["K", "lb", "k"]);
    /// ```
    pub fn from_json(object: &serde_json::Map<String, serde_json::Value>) -> Result<ModelParams, Vec<ModelFieldError>> {
        let names = || {
            PARAMETER_NAMES
                .iter()
                .map(|(name, symbol)| format!("{name} ({symbol})"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut errors = Vec::new();
        let mut written: [Option<&str>; 6] = [None; 6];
        let mut params = ModelParams::default();
        let mut type_errors = Vec::new();
        for (key, value) in object {
            let Some(i) = PARAMETER_NAMES.iter().position(|(n, s)| n == key || s == key) else {
                errors.push(ModelFieldError {
                    field: key.clone(),
                    problem: "is not a model parameter".into(),
                    allowed: format!("one of {} (by name or symbol)", names()),
                    derived: false,
                });
                continue;
            };
            let checks = params.range_checks();
            if let Some(before) = written[i] {
                errors.push(ModelFieldError {
                    field: key.clone(),
                    problem: format!("gives `{}` again (also given as `{before}`)", PARAMETER_NAMES[i].0),
                    allowed: "each parameter once, by its name or its symbol".into(),
                    derived: false,
                });
                continue;
            }
            written[i] = Some(key);
            match value.as_f64() {
                Some(v) => params.set(i, v),
                None => type_errors.push(ModelFieldError {
                    field: key.clone(),
                    problem: format!("is {}, not a number", json_kind(value)),
                    allowed: format!("a number, {}", checks[i].2),
                    derived: false,
                }),
            }
        }
        errors.append(&mut type_errors);
        let typed: Vec<String> = errors.iter().map(|e| e.field.clone()).collect();
        for (i, (_, value, allowed, ok)) in params.range_checks().into_iter().enumerate() {
            let Some(key) = written[i] else { continue };
            if typed.iter().any(|t| t == key) {
                continue;
            }
            if !value.is_finite() || !ok(value) {
                errors.push(ModelFieldError {
                    field: key.to_string(),
                    problem: format!("= {value:?} is out of range"),
                    allowed: allowed.to_string(),
                    derived: false,
                });
            }
        }
        if !errors.is_empty() {
            return Err(errors);
        }
        params.validate().map_err(|e| {
            let i = PARAMETER_NAMES.iter().position(|(n, _)| *n == e.field).unwrap_or(0);
            vec![ModelFieldError {
                field: written[i].unwrap_or(e.field).to_string(),
                problem: format!("= {:?} is out of range ({e})", e.value),
                allowed: e.allowed.to_string(),
                derived: e.derived,
            }]
        })?;
        Ok(params)
    }

    /// Sets the parameter of field index `i` ([`PARAMETER_NAMES`]).
    fn set(&mut self, i: usize, value: f64) {
        let slot = match i {
            0 => &mut self.leg_stiffness,
            1 => &mut self.swing_stiffness,
            2 => &mut self.pitch_inertia,
            3 => &mut self.leg_length,
            4 => &mut self.com_from_hind_hip,
            _ => &mut self.stiffness_ratio,
        };
        *slot = value;
    }

    /// Checks every parameter against its allowed range, then the
    /// quantities derived from them (finite, and nonzero where they divide).
    pub fn validate(&self) -> Result<(), ParameterError> {
        for (field, value, allowed, ok) in self.range_checks() {
            if !value.is_finite() || !ok(value) {
                return Err(ParameterError {
                    field,
                    value,
                    allowed,
                    derived: false,
                });
            }
        }
        self.validate_derived()
    }

    /// Each parameter's own range, in field order.
    fn range_checks(&self) -> [RangeCheck; 6] {
        [
            ("leg_stiffness", self.leg_stiffness, "finite and > 0", |v| v > 0.0),
            ("swing_stiffness", self.swing_stiffness, "finite and >= 0", |v| v >= 0.0),
            ("pitch_inertia", self.pitch_inertia, "finite and > 0", |v| v > 0.0),
            ("leg_length", self.leg_length, "finite and > 0", |v| v > 0.0),
            (
                "com_from_hind_hip",
                self.com_from_hind_hip,
                "finite and in (0, 1)",
                |v| v > 0.0 && v < 1.0,
            ),
            ("stiffness_ratio", self.stiffness_ratio, "finite and > 0", |v| v > 0.0),
        ]
    }

    /// Validates and builds the model.
    pub fn build(self) -> Result<Model, ParameterError> {
        self.validate()?;
        Ok(Model::new_unchecked(self))
    }

    /// The quantities derived from the parameters that the equations use
    /// (each leg's stiffness, the swing stiffness over l^2, 1/J, the apex
    /// heights the seed scans) must be finite, and nonzero where they
    /// divide, so that an extreme but valid input (1e308, 1e-300) is
    /// refused here, naming the parameter, rather than turning into inf or
    /// NaN inside a stride.
    fn validate_derived(&self) -> Result<(), ParameterError> {
        let normal = |v: f64| v.is_finite() && v >= f64::MIN_POSITIVE;
        let (k, kr, l) = (self.leg_stiffness, self.stiffness_ratio, self.leg_length);
        let stiffnesses = [2.0 * k / (1.0 + 1.0 / kr), 2.0 * k / (1.0 + kr)];
        let checks: [(bool, &'static str, f64, &'static str); 5] = [
            (
                (2.0 * k).is_finite(),
                "leg_stiffness",
                k,
                "finite and > 0, with twice it (a pair of legs) finite",
            ),
            (
                stiffnesses.iter().all(|&k| normal(k)),
                "stiffness_ratio",
                kr,
                "finite and > 0, with the hind and front leg stiffnesses 2k/(1 + 1/kr) and 2k/(1 + kr) finite and > 0",
            ),
            (
                (self.swing_stiffness / (l * l)).is_finite() && (2.0 * l).is_finite() && normal(l * l),
                "leg_length",
                l,
                "finite and > 0, with l^2 > 0 and 2 l and the swing stiffness over l^2 finite",
            ),
            (
                normal(self.pitch_inertia) && (1.0 / self.pitch_inertia).is_finite(),
                "pitch_inertia",
                self.pitch_inertia,
                "finite and > 0, with 1/J finite",
            ),
            (
                self.swing_stiffness == 0.0 || normal(self.swing_stiffness),
                "swing_stiffness",
                self.swing_stiffness,
                "finite and >= 0, not subnormal",
            ),
        ];
        for (ok, field, value, allowed) in checks {
            if !ok {
                return Err(ParameterError {
                    field,
                    value,
                    allowed,
                    derived: true,
                });
            }
        }
        Ok(())
    }

    /// The reference model (lb = 0.5, kr = 1) is symmetric front to back.
    pub fn is_fore_aft_symmetric(&self) -> bool {
        (self.com_from_hind_hip - 0.5).abs() < 1e-12 && (self.stiffness_ratio - 1.0).abs() < 1e-12
    }
}

/// A validated model with the per-leg constants derived from its
/// parameters. It is the vector field of the stride map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model {
    /// The validated parameters the model was built from.
    pub params: ModelParams,
    /// Signed hip offset along the torso, `d_i`: `-lb` hind, `1 - lb` front.
    pub hip_offset: [f64; 4],
    /// Leg stiffness `k_i`: `2k/(1+1/kr)` hind, `2k/(1+kr)` front.
    pub stiffness: [f64; 4],
    /// With [`Model::differentiated`]: the derivative of each coefficient
    /// along a direction in parameter space, carried by the first
    /// derivative part of a dual number through the stride.
    slope: Option<Coefficients<f64>>,
}

/// The coefficients the equations of motion and the events read (MODEL.md
/// §1), as numbers of type `C`: `f64` on the model's own path, or the
/// scalar `S` of the stride when a coefficient carries its derivative with
/// respect to a model parameter ([`Model::differentiated`]). Either way
/// the equations below are written once, and on `f64` coefficients they
/// run the operations they always did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Coefficients<C> {
    /// `d_i`.
    hip_offset: [C; 4],
    /// `k_i`.
    stiffness: [C; 4],
    /// `l`.
    leg_length: C,
    /// `1 / l`.
    inverse_leg_length: C,
    /// `J`.
    pitch_inertia: C,
    /// `ks`.
    swing_stiffness: C,
}

impl<C: Scalar> Coefficients<C> {
    /// Each coefficient of `value` with the derivative part `slope` (the
    /// derivative of `1/l` from that of `l`).
    fn with_slope(value: &Coefficients<f64>, slope: &Coefficients<f64>) -> Self {
        let at = |v: f64, d: f64| C::with_slope(v, d);
        let l = value.leg_length;
        Coefficients {
            hip_offset: std::array::from_fn(|i| at(value.hip_offset[i], slope.hip_offset[i])),
            stiffness: std::array::from_fn(|i| at(value.stiffness[i], slope.stiffness[i])),
            leg_length: at(l, slope.leg_length),
            inverse_leg_length: at(1.0 / l, -slope.leg_length / (l * l)),
            pitch_inertia: at(value.pitch_inertia, slope.pitch_inertia),
            swing_stiffness: at(value.swing_stiffness, slope.swing_stiffness),
        }
    }
}

impl Default for Model {
    fn default() -> Self {
        Model::new_unchecked(ModelParams::default())
    }
}

impl Model {
    fn new_unchecked(params: ModelParams) -> Self {
        let lb = params.com_from_hind_hip;
        let k = params.leg_stiffness;
        let kr = params.stiffness_ratio;
        let k_hind = 2.0 * k / (1.0 + 1.0 / kr);
        let k_front = 2.0 * k / (1.0 + kr);
        let mut hip_offset = [0.0; 4];
        let mut stiffness = [0.0; 4];
        for leg in Leg::ALL {
            let i = leg.index();
            if leg.is_hind() {
                hip_offset[i] = -lb;
                stiffness[i] = k_hind;
            } else {
                hip_offset[i] = 1.0 - lb;
                stiffness[i] = k_front;
            }
        }
        Model {
            params,
            hip_offset,
            stiffness,
            slope: None,
        }
    }

    /// The model's coefficients as plain numbers.
    #[inline(always)]
    fn coefficients(&self) -> Coefficients<f64> {
        let p = &self.params;
        Coefficients {
            hip_offset: self.hip_offset,
            stiffness: self.stiffness,
            leg_length: p.leg_length,
            inverse_leg_length: 1.0 / p.leg_length,
            pitch_inertia: p.pitch_inertia,
            swing_stiffness: p.swing_stiffness,
        }
    }

    /// This model, whose stride on dual numbers carries in its first
    /// derivative part the derivative along `direction` in parameter space
    /// (`direction.leg_stiffness` is dk per unit of the direction, and so
    /// on; the derived per-leg constants by the chain rule). The stride's
    /// other derivative parts (those of the orbit's numbers) are unchanged,
    /// and on `f64` it is the model itself. It gives the exact derivative
    /// of the residual with respect to a parameter
    /// ([`crate::orbit::jacobian::parameter_derivative`]).
    pub(crate) fn differentiated(&self, direction: &ModelParams) -> Model {
        let p = &self.params;
        let (k, kr) = (p.leg_stiffness, p.stiffness_ratio);
        let (dk, dkr) = (direction.leg_stiffness, direction.stiffness_ratio);
        // k_hind = 2k/(1 + 1/kr) = 2k kr/(1 + kr), k_front = 2k/(1 + kr).
        let dk_hind = 2.0 * dk / (1.0 + 1.0 / kr) + 2.0 * k * dkr / ((1.0 + kr) * (1.0 + kr));
        let dk_front = 2.0 * dk / (1.0 + kr) - 2.0 * k * dkr / ((1.0 + kr) * (1.0 + kr));
        let mut slope = Coefficients {
            hip_offset: [-direction.com_from_hind_hip; 4],
            stiffness: [0.0; 4],
            leg_length: direction.leg_length,
            inverse_leg_length: 0.0,
            pitch_inertia: direction.pitch_inertia,
            swing_stiffness: direction.swing_stiffness,
        };
        for leg in Leg::ALL {
            slope.stiffness[leg.index()] = if leg.is_hind() { dk_hind } else { dk_front };
        }
        Model {
            slope: Some(slope),
            ..*self
        }
    }

    /// The vector field in a fixed contact set.
    pub fn phase(&self, contact: Contact) -> Phase<'_> {
        Phase { model: self, contact }
    }

    /// Height of leg `leg`'s hip: `y_h = y + d_i sin phi`.
    #[inline(always)]
    pub fn hip_height<S: Scalar>(&self, leg: usize, y: &[S; STATE_DIM]) -> S {
        match &self.slope {
            None => hip_height(&self.coefficients(), leg, y),
            Some(slope) => hip_height(&Coefficients::<S>::with_slope(&self.coefficients(), slope), leg, y),
        }
    }

    /// The ground event function of leg `leg`: `y_h - l cos(theta_i)`,
    /// zero where the unloaded leg just reaches the ground (TD and LO).
    #[inline(always)]
    pub fn ground_clearance<S: Scalar>(&self, leg: usize, y: &[S; STATE_DIM]) -> S {
        match &self.slope {
            None => ground_clearance(&self.coefficients(), leg, y),
            Some(slope) => ground_clearance(&Coefficients::<S>::with_slope(&self.coefficients(), slope), leg, y),
        }
    }

    /// The leg angle rate that keeps the foot fixed on the ground,
    /// `dalpha = dtheta - dphi` with
    /// `dtheta = -(dx_h + dy_h tan theta) cos^2 theta / y_h`.
    #[inline(always)]
    pub fn fixed_foot_rate<S: Scalar>(&self, leg: usize, y: &[S; STATE_DIM]) -> S {
        match &self.slope {
            None => fixed_foot_rate(&self.coefficients(), leg, y),
            Some(slope) => fixed_foot_rate(&Coefficients::<S>::with_slope(&self.coefficients(), slope), leg, y),
        }
    }

    /// The reset at a touchdown or liftoff of leg `leg`: the leg rate jumps
    /// to the fixed-foot rate (massless foot, no energy lost).
    #[inline(always)]
    pub fn reset<S: Scalar>(&self, leg: usize, y: &mut [S; STATE_DIM]) {
        y[state::dalpha(leg)] = self.fixed_foot_rate(leg, y);
    }

    /// Rate of the ground event function, `d/dt (y_h - l cos theta_i) =
    /// dy_h + l sin theta_i dtheta_i` with `dy_h = dy + d_i cos phi dphi`
    /// and `dtheta_i = dalpha_i + dphi`, at the state's own leg rate (the
    /// swing rate just before a touchdown). Negative: the foot comes down
    /// (MODEL.md §2, admissible touchdown).
    pub fn ground_clearance_rate<S: Scalar>(&self, leg: usize, y: &[S; STATE_DIM]) -> S {
        match &self.slope {
            None => ground_clearance_rate(&self.coefficients(), leg, y),
            Some(slope) => ground_clearance_rate(&Coefficients::<S>::with_slope(&self.coefficients(), slope), leg, y),
        }
    }

    /// Rate of a stance leg's length, `d/dt (y_h / cos theta_i) =
    /// (dy_h cos theta_i + y_h sin theta_i dtheta_i) / cos^2 theta_i`.
    /// Positive at liftoff: the leg lengthens off the ground (MODEL.md §2,
    /// admissible liftoff).
    pub fn stance_leg_length_rate<S: Scalar>(&self, leg: usize, y: &[S; STATE_DIM]) -> S {
        match &self.slope {
            None => stance_leg_length_rate(&self.coefficients(), leg, y),
            Some(slope) => stance_leg_length_rate(&Coefficients::<S>::with_slope(&self.coefficients(), slope), leg, y),
        }
    }

    /// Compressed leg length of a stance leg: `L_i = y_h / cos theta_i`.
    pub fn stance_leg_length<S: Scalar>(&self, leg: usize, y: &[S; STATE_DIM]) -> S {
        let theta = y[state::alpha(leg)] + y[state::PHI];
        self.hip_height(leg, y) / theta.cos()
    }

    /// The rest length `l` as a number of the stride's type: with
    /// [`Model::differentiated`] it carries its derivative.
    pub(crate) fn leg_length_as<S: Scalar>(&self) -> S {
        let l = self.params.leg_length;
        match &self.slope {
            None => S::cst(l),
            Some(slope) => S::with_slope(l, slope.leg_length),
        }
    }

    /// Total mechanical energy (kinetic + gravitational + leg springs in
    /// stance + swing springs of legs in flight). Conserved along a stride.
    pub fn energy(&self, contact: Contact, y: &[f64; STATE_DIM]) -> f64 {
        let p = &self.params;
        let mut e = 0.5 * (y[state::DX].powi(2) + y[state::DY].powi(2))
            + 0.5 * p.pitch_inertia * y[state::DPHI].powi(2)
            + y[state::Y];
        for leg in 0..4 {
            if contact.contains(leg) {
                let compression = p.leg_length - self.stance_leg_length(leg, y);
                e += 0.5 * self.stiffness[leg] * compression * compression;
            }
        }
        e
    }
}

/// The bounds the equations put on a scalar `S` and a coefficient type
/// `C` (`f64`, or `S` itself): `S` meets `C` in sums, differences,
/// products and quotients, and coefficients combine among themselves.
pub(crate) trait Coefficient<S>: Copy + Mul<Output = Self> + Div<Output = Self> {}
impl<S, C: Copy + Mul<Output = C> + Div<Output = C>> Coefficient<S> for C {}

/// `y_h = y + d_i sin phi` ([`Model::hip_height`]).
#[inline(always)]
fn hip_height<S, C>(c: &Coefficients<C>, leg: usize, y: &[S; STATE_DIM]) -> S
where
    S: Scalar + Mul<C, Output = S>,
    C: Coefficient<S>,
{
    y[state::Y] + y[state::PHI].sin() * c.hip_offset[leg]
}

/// `y_h - l cos(theta_i)` ([`Model::ground_clearance`]).
#[inline(always)]
fn ground_clearance<S, C>(c: &Coefficients<C>, leg: usize, y: &[S; STATE_DIM]) -> S
where
    S: Scalar + Mul<C, Output = S>,
    C: Coefficient<S>,
{
    let theta = y[state::alpha(leg)] + y[state::PHI];
    hip_height(c, leg, y) - theta.cos() * c.leg_length
}

/// `dy_h + l sin theta_i dtheta_i` ([`Model::ground_clearance_rate`]).
#[inline(always)]
fn ground_clearance_rate<S, C>(c: &Coefficients<C>, leg: usize, y: &[S; STATE_DIM]) -> S
where
    S: Scalar + Mul<C, Output = S>,
    C: Coefficient<S>,
{
    let cos_phi = y[state::PHI].cos();
    let d = c.hip_offset[leg];
    let theta = y[state::alpha(leg)] + y[state::PHI];
    let hip_dy = y[state::DY] + cos_phi * y[state::DPHI] * d;
    hip_dy + theta.sin() * c.leg_length * (y[state::dalpha(leg)] + y[state::DPHI])
}

/// `(dy_h cos theta_i + y_h sin theta_i dtheta_i) / cos^2 theta_i`
/// ([`Model::stance_leg_length_rate`]).
#[inline(always)]
fn stance_leg_length_rate<S, C>(c: &Coefficients<C>, leg: usize, y: &[S; STATE_DIM]) -> S
where
    S: Scalar + Mul<C, Output = S>,
    C: Coefficient<S>,
{
    let (sin_phi, cos_phi) = y[state::PHI].sin_cos();
    let d = c.hip_offset[leg];
    let (sin_theta, cos_theta) = (y[state::alpha(leg)] + y[state::PHI]).sin_cos();
    let hip_y = y[state::Y] + sin_phi * d;
    let hip_dy = y[state::DY] + cos_phi * y[state::DPHI] * d;
    let dtheta = y[state::dalpha(leg)] + y[state::DPHI];
    (hip_dy * cos_theta + hip_y * sin_theta * dtheta) / (cos_theta * cos_theta)
}

/// `dtheta - dphi` with `dtheta = -(dx_h + dy_h tan theta) cos^2 theta /
/// y_h` ([`Model::fixed_foot_rate`]).
#[inline(always)]
fn fixed_foot_rate<S, C>(c: &Coefficients<C>, leg: usize, y: &[S; STATE_DIM]) -> S
where
    S: Scalar + Mul<C, Output = S>,
    C: Coefficient<S>,
{
    let (sin_phi, cos_phi) = y[state::PHI].sin_cos();
    let d = c.hip_offset[leg];
    let dphi = y[state::DPHI];
    let (sin_theta, cos_theta) = (y[state::alpha(leg)] + y[state::PHI]).sin_cos();
    let hip_y = y[state::Y] + sin_phi * d;
    let hip_dx = y[state::DX] - sin_phi * dphi * d;
    let hip_dy = y[state::DY] + cos_phi * dphi * d;
    let dtheta = -(hip_dx * cos_theta + hip_dy * sin_theta) * cos_theta / hip_y;
    dtheta - dphi
}

/// The model's vector field with a fixed set of legs on the ground.
#[derive(Clone, Copy, Debug)]
pub struct Phase<'a> {
    /// The model whose equations of motion this phase evaluates.
    pub model: &'a Model,
    /// The legs on the ground throughout the phase: each pushes with its spring, feet fixed;
    /// the others swing (MODEL.md §1, stance and flight).
    pub contact: Contact,
}

impl VectorField<STATE_DIM> for Phase<'_> {
    /// MODEL.md §1. Stance leg `i` (foot fixed): `L_i = y_h / cos theta_i`,
    /// `F_i = k_i (l - L_i)` along the leg;
    /// `ddx = sum -F_i sin theta_i`, `ddy = sum F_i cos theta_i - 1`,
    /// `ddphi = sum F_i d_i cos alpha_i / J`; the leg angle follows the
    /// fixed foot (`dtheta`, `ddtheta` of MODEL.md).
    /// Swing leg `i`: `ddalpha_i = -(ddphi + d_i ddphi sin alpha_i / l
    /// + (Fx cos theta_i + Fy sin theta_i) / l + ks alpha_i / l^2
    /// - d_i dphi^2 cos alpha_i / l)`.
    #[inline(always)]
    fn eval<S: Scalar>(&self, y: &[S; STATE_DIM], dydt: &mut [S; STATE_DIM]) {
        let m = self.model;
        match &m.slope {
            None => equations_of_motion(&m.coefficients(), self.contact, y, dydt),
            Some(slope) => equations_of_motion(
                &Coefficients::<S>::with_slope(&m.coefficients(), slope),
                self.contact,
                y,
                dydt,
            ),
        }
    }
}

/// The equations of motion of [`Phase`] (MODEL.md §1) on coefficients `c`.
#[inline(always)]
fn equations_of_motion<S, C>(c: &Coefficients<C>, contact: Contact, y: &[S; STATE_DIM], dydt: &mut [S; STATE_DIM])
where
    S: Scalar + Add<C, Output = S> + Mul<C, Output = S> + Div<C, Output = S>,
    C: Coefficient<S>,
{
    let l = c.leg_length;
    let (sin_phi, cos_phi) = y[state::PHI].sin_cos();
    let dphi = y[state::DPHI];
    let zero = S::cst(0.0);

    let mut sin_theta = [zero; 4];
    let mut cos_theta = [zero; 4];
    let mut hip_y = [zero; 4];
    let mut fx = zero;
    let mut fy = zero;
    let mut torque = zero;
    for leg in 0..4 {
        let (s, co) = (y[state::alpha(leg)] + y[state::PHI]).sin_cos();
        sin_theta[leg] = s;
        cos_theta[leg] = co;
        if contact.contains(leg) {
            let d = c.hip_offset[leg];
            let yh = y[state::Y] + sin_phi * d;
            hip_y[leg] = yh;
            let force = (-(yh / co) + l) * c.stiffness[leg];
            fx -= force * s;
            fy += force * co;
            // cos(alpha) = cos(theta - phi)
            let cos_alpha = co * cos_phi + s * sin_phi;
            torque += force * cos_alpha * d;
        }
    }
    let ddx = fx;
    let ddy = fy - 1.0;
    let ddphi = torque / c.pitch_inertia;

    dydt[state::X] = y[state::DX];
    dydt[state::DX] = ddx;
    dydt[state::Y] = y[state::DY];
    dydt[state::DY] = ddy;
    dydt[state::PHI] = dphi;
    dydt[state::DPHI] = ddphi;

    let dphi2 = dphi * dphi;
    for leg in 0..4 {
        let d = c.hip_offset[leg];
        let (s, co) = (sin_theta[leg], cos_theta[leg]);
        if contact.contains(leg) {
            let yh = hip_y[leg];
            let hip_dx = y[state::DX] - sin_phi * dphi * d;
            let hip_dy = y[state::DY] + cos_phi * dphi * d;
            let hip_ddx = ddx - (cos_phi * dphi2 + sin_phi * ddphi) * d;
            let hip_ddy = ddy - (sin_phi * dphi2 - cos_phi * ddphi) * d;
            let inv_yh = yh.recip();
            // dtheta = -(dx_h + dy_h tan) cos^2 / y_h
            let dtheta = -(hip_dx * co + hip_dy * s) * co * inv_yh;
            // ddtheta = -((ddx_h + ddy_h tan) cos^2 + 2 dy_h dtheta
            //            + 2 y_h tan dtheta^2) / y_h
            let ddtheta =
                -((hip_ddx * co + hip_ddy * s) * co + hip_dy * dtheta * 2.0 + yh * (s / co) * dtheta * dtheta * 2.0)
                    * inv_yh;
            dydt[state::alpha(leg)] = dtheta - dphi;
            dydt[state::dalpha(leg)] = ddtheta - ddphi;
        } else {
            let alpha = y[state::alpha(leg)];
            let sin_alpha = s * cos_phi - co * sin_phi;
            let cos_alpha = co * cos_phi + s * sin_phi;
            let dd = ddphi
                + ddphi * sin_alpha * (d / l)
                + (fx * co + fy * s) * c.inverse_leg_length
                + alpha * (c.swing_stiffness / (l * l))
                - dphi2 * cos_alpha * (d / l);
            dydt[state::alpha(leg)] = y[state::dalpha(leg)];
            dydt[state::dalpha(leg)] = -dd;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_parameters_are_valid_and_symmetric() {
        let p = ModelParams::default();
        assert!(p.validate().is_ok());
        assert!(p.is_fore_aft_symmetric());
        let m = p.build().unwrap();
        assert_eq!(m.stiffness, [10.0; 4]);
        assert_eq!(m.hip_offset, [-0.5, 0.5, -0.5, 0.5]);
    }

    #[test]
    fn stiffness_ratio_splits_hind_and_front() {
        let m = ModelParams {
            stiffness_ratio: 3.0,
            ..Default::default()
        }
        .build()
        .unwrap();
        assert!((m.stiffness[0] - 2.0 * 10.0 / (1.0 + 1.0 / 3.0)).abs() < 1e-12);
        assert!((m.stiffness[1] - 2.0 * 10.0 / 4.0).abs() < 1e-12);
    }

    #[test]
    fn each_bad_parameter_is_named_with_its_range() {
        let cases = [
            (
                ModelParams {
                    leg_stiffness: 0.0,
                    ..Default::default()
                },
                "leg_stiffness",
            ),
            (
                ModelParams {
                    leg_stiffness: f64::NAN,
                    ..Default::default()
                },
                "leg_stiffness",
            ),
            (
                ModelParams {
                    swing_stiffness: -1e-9,
                    ..Default::default()
                },
                "swing_stiffness",
            ),
            (
                ModelParams {
                    pitch_inertia: 0.0,
                    ..Default::default()
                },
                "pitch_inertia",
            ),
            (
                ModelParams {
                    leg_length: -1.0,
                    ..Default::default()
                },
                "leg_length",
            ),
            (
                ModelParams {
                    com_from_hind_hip: 0.0,
                    ..Default::default()
                },
                "com_from_hind_hip",
            ),
            (
                ModelParams {
                    com_from_hind_hip: 1.0,
                    ..Default::default()
                },
                "com_from_hind_hip",
            ),
            (
                ModelParams {
                    stiffness_ratio: f64::INFINITY,
                    ..Default::default()
                },
                "stiffness_ratio",
            ),
        ];
        for (params, field) in cases {
            let err = params.validate().unwrap_err();
            assert_eq!(err.field, field);
            assert!(err.to_string().contains(field) && err.to_string().contains("must be"));
        }
        // Edges of the accepted ranges.
        assert!(ModelParams {
            swing_stiffness: 0.0,
            ..Default::default()
        }
        .validate()
        .is_ok());
        assert!(ModelParams {
            com_from_hind_hip: 1e-9,
            ..Default::default()
        }
        .validate()
        .is_ok());
    }

    #[test]
    fn paper_symbols_are_aliases() {
        let p: ModelParams =
            serde_json::from_str(r#"{"k": 12, "ks": 18, "J": 1.5, "l": 0.9, "lb": 0.4, "kr": 2}"#).unwrap();
        assert_eq!(p.leg_stiffness, 12.0);
        assert_eq!(p.swing_stiffness, 18.0);
        assert_eq!(p.pitch_inertia, 1.5);
        assert_eq!(p.leg_length, 0.9);
        assert_eq!(p.com_from_hind_hip, 0.4);
        assert_eq!(p.stiffness_ratio, 2.0);
        assert!(serde_json::from_str::<ModelParams>(r#"{"kk": 1}"#).is_err());
    }
}
