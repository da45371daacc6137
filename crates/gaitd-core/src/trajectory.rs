//! Sampling an orbit into a reference trajectory, SI scaling, the events
//! table and the gait timing summary.
//!
//! This module owns:
//! - [`sample`] and [`sample_with`]: one stride of an orbit is simulated
//!   once with the DOP853 integrator and its 7th-order dense output is
//!   sampled on a time grid ([`Sampling`], [`Grid`]) covering any number of
//!   consecutive strides, giving clock, torso, leg, foot and
//!   ground-reaction-force columns, with velocities and accelerations from
//!   the equations of motion ([`Trajectory`], exported as CSV or JSON);
//! - the sampling rules: the uniform grid (both ends included), the exact
//!   clock `t_k = k / rate_hz` and loops (one stride without its endpoint),
//!   and their limits ([`check_rate`], [`check_strides`], [`MAX_SAMPLES`]);
//! - [`events`]: the touchdown and liftoff times of every sampled stride
//!   ([`TrajectoryEvent`], [`write_events_csv`]);
//! - [`Scaling`]: conversion of the dimensionless model (MODEL.md §1: torso
//!   mass 1, gravity 1, unit length) to a robot's SI units;
//! - [`timing_summary`]: per-leg touchdown/liftoff phases and duty factors,
//!   stride period and frequency, speeds and Froude number ([`GaitTiming`]).
//!
//! # Sampling rules
//!
//! With `D = strides * T` (output time unit) and `r = rate_hz`:
//! - [`Grid::Uniform`] (the default): `n = floor(D r)` intervals of `D / n`
//!   (the shortest spacing of at least `1 / r` that divides `D` evenly);
//!   `n + 1` samples at `t_j = j D / n`, both ends included. With `loop`,
//!   one stride without its endpoint: `n` samples `j = 0..n-1`, so that
//!   repeating them keeps the spacing `D / n` across the seam.
//! - [`Grid::Exact`]: samples at exactly `t_k = k / r` from the apex, for
//!   every `k >= 0` with `t_k < D` (the last one strictly before the end of
//!   the last stride, so the next stride's apex is never duplicated). With
//!   `loop`, one stride of them; the gap from the last sample to the repeat
//!   of the first is `T - t_last`, in `(0, 1 / r]`
//!   ([`Trajectory::wrap_interval`]).
//!
//! Every sample carries its `stride` index `floor(t / T)` and `phase`
//! `t / T - stride` in `[0, 1)`; the uniform grid's endpoint `t = D` is
//! stride `strides` at phase 0 (the apex the next stride starts from).
//!
//! # Columns
//!
//! In this order (the order is stable: later columns are only ever
//! appended), legs in the order BL, FL, BR, FR:
//! 1. `t`;
//! 2. torso: `x, y, phi, dx, dy, dphi`;
//! 3. per leg: `alpha, dalpha, theta, length, foot_x, foot_y, grf_x,
//!    grf_y, contact` (as `alpha_BL`, ...);
//! 4. clock: `phase, stride`;
//! 5. torso accelerations: `ddx, ddy, ddphi`;
//! 6. per leg: `dtheta, ddalpha, ddtheta, dlength, ddlength, foot_dx,
//!    foot_dy`;
//! 7. only with a joint space ([`Sampler::with_joints`],
//!    [`sample_joint_space`]), per leg: `hip_angle, knee_angle,
//!    dhip_angle, dknee_angle, ddhip_angle, ddknee_angle, joint_length,
//!    joint_foot_x, joint_foot_y, joint_foot_dx, joint_foot_dy`: the
//!    two-link leg's joints and its foot, which in swing is lifted by the
//!    clearance profile of [`crate::joints`] (`joint_foot_*` differ from
//!    `foot_*` only there).
//!
//! Rates and accelerations are exact, not finite differences: the
//! accelerations are the vector field of the model (MODEL.md §1) at the
//! sampled state, the leg length and foot rates its kinematics.
//!
//! # Units
//!
//! Without a [`Scaling`] every number is dimensionless: lengths in `l0` (the
//! model's unit length, the resting leg length on the reference model),
//! time in `sqrt(l0/g)`, speed in `sqrt(g*l0)`, acceleration in `g`,
//! angular rate in `rad/sqrt(l0/g)`, angular acceleration in `rad/(l0/g)`,
//! force in `M*g`. With a scaling, times are in s, lengths in m, speeds in
//! m/s, accelerations in m/s^2, angular rates in rad/s, angular
//! accelerations in rad/s^2 and forces in N; angles are in rad either way.
//! See [`Units`] for the factors.
//!
//! # Example
//!
//! Two strides of an in-place hop of the reference model (an exact orbit, in closed
//! form: [`crate::seed::vertical_hop`]), dimensionless, then one stride in SI units for a
//! 12 kg robot with 0.3 m legs on a 500 Hz clock, as a loop:
//!
//! ```
//! use gaitd_core::{seed, trajectory, ModelParams, Scaling};
//! use gaitd_core::trajectory::{Grid, Sampling};
//!
//! let model = ModelParams::default().build()?;
//! let hop = seed::vertical_hop(&model, 1.2); // apex height 1.2 l0
//! let t = trajectory::sample(&model, &hop, 100.0, 2, None)?;
//! let count = (2.0 * hop.period() * 100.0).floor() as usize + 1;
//! assert_eq!(t.samples.len(), count);
//! let apex = &t.samples[0];
//! assert!(apex.time == 0.0 && (apex.torso.y - 1.2).abs() < 1e-12);
//! assert!(apex.legs.iter().all(|leg| !leg.contact && leg.grf_y == 0.0)); // in flight
//! assert!(t.column("grf_y_BL").unwrap().iter().any(|&f| f > 1.0)); // stance, in M g
//! assert_eq!(t.events.len(), 2 * 8); // a touchdown and a liftoff per leg and stride
//!
//! let clock = Sampling { grid: Grid::Exact, looped: true, ..Sampling::uniform(500.0, 1) };
//! let si = trajectory::sample_with(&model, &hop, &clock, Some(&Scaling::new(12.0, 0.3, 9.81)?))?;
//! assert_eq!((si.columns[0].name.as_str(), si.columns[0].unit.as_str()), ("t", "s"));
//! assert!((si.period - hop.period() * (0.3_f64 / 9.81).sqrt()).abs() < 1e-12);
//! assert!(si.samples.iter().enumerate().all(|(k, s)| s.time == k as f64 / 500.0));
//! assert!(si.samples.last().unwrap().time < si.period);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::ser::{SerializeSeq, SerializeStruct};
use serde::{Serialize, Serializer};

use crate::integrate::{Dop853, VectorField};
use crate::joints::{self, GeometryError, JointError, JointSample, LegGeometry, SlipLeg};
use crate::model::{state, Leg, Model, STATE_DIM};
use crate::orbit::layout::OrbitVector;
use crate::orbit::stride::{simulate, EventKind, Piece, StrideError, StrideRecord};
use crate::robot::{Scaling, ScalingError, Units};

/// Largest accepted sampling rate (samples per output time unit).
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Largest accepted number of strides in one trajectory.
pub const MAX_STRIDES: usize = 100;
/// Largest accepted number of samples in one trajectory.
pub const MAX_SAMPLES: usize = 1_000_000;

/// The kind of a column's quantity, which fixes its unit label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Quantity {
    Time,
    Length,
    Speed,
    Acceleration,
    Angle,
    AngularRate,
    AngularAcceleration,
    Force,
    /// A pure number: contact flags, the phase, the stride index.
    Number,
}

impl Quantity {
    fn label(self, scaled: bool) -> &'static str {
        match (self, scaled) {
            (Quantity::Time, true) => "s",
            (Quantity::Time, false) => "sqrt(l0/g)",
            (Quantity::Length, true) => "m",
            (Quantity::Length, false) => "l0",
            (Quantity::Speed, true) => "m/s",
            (Quantity::Speed, false) => "sqrt(g*l0)",
            (Quantity::Acceleration, true) => "m/s^2",
            (Quantity::Acceleration, false) => "g",
            (Quantity::Angle, _) => "rad",
            (Quantity::AngularRate, true) => "rad/s",
            (Quantity::AngularRate, false) => "rad/sqrt(l0/g)",
            (Quantity::AngularAcceleration, true) => "rad/s^2",
            (Quantity::AngularAcceleration, false) => "rad/(l0/g)",
            (Quantity::Force, true) => "N",
            (Quantity::Force, false) => "M*g",
            (Quantity::Number, _) => "1",
        }
    }
}

/// One column of a trajectory: its name and unit label.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Column {
    /// Name, e.g. `x`, `theta_BL`, `grf_y_FR`.
    pub name: String,
    /// Unit label, e.g. `m`, `rad/s`, `m/s^2`, `N`, or dimensionless `l0`,
    /// `sqrt(l0/g)`, `sqrt(g*l0)`, `g`, `rad/sqrt(l0/g)`, `rad/(l0/g)`,
    /// `M*g`; `1` for the 0/1 contact flags, the phase and the stride index.
    pub unit: String,
}

/// The torso columns of a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TorsoSample {
    /// COM forward position.
    pub x: f64,
    /// COM height.
    pub y: f64,
    /// Pitch angle (rad).
    pub phi: f64,
    /// Forward speed.
    pub dx: f64,
    /// Vertical speed.
    pub dy: f64,
    /// Pitch rate.
    pub dphi: f64,
    /// Forward acceleration, `sum -F_i sin theta_i` (MODEL.md §1).
    pub ddx: f64,
    /// Vertical acceleration, `sum F_i cos theta_i - 1` (gravity included:
    /// `-1` in flight, dimensionless).
    pub ddy: f64,
    /// Pitch acceleration, `sum F_i d_i cos alpha_i / J`.
    pub ddphi: f64,
}

/// The columns of one leg in a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LegSample {
    /// Leg angle relative to the torso (rad).
    pub alpha: f64,
    /// Its rate.
    pub dalpha: f64,
    /// Absolute leg angle from the vertical, `alpha + phi` (rad).
    pub theta: f64,
    /// Leg length: `y_h / cos theta` in stance, the rest length in flight.
    pub length: f64,
    /// Foot position `hip + length (sin theta, -cos theta)`, forward.
    pub foot_x: f64,
    /// Foot height (0 in stance).
    pub foot_y: f64,
    /// Ground reaction force on the foot, `-F sin theta` in stance
    /// (`F = k_i (l - L_i)`), 0 in flight.
    pub grf_x: f64,
    /// Vertical ground reaction force, `F cos theta` in stance, 0 in flight.
    pub grf_y: f64,
    /// Whether the foot is on the ground.
    pub contact: bool,
    /// Absolute leg angular rate, `dalpha + dphi`.
    pub dtheta: f64,
    /// Leg angular acceleration relative to the torso: the stance
    /// (fixed-foot) or swing equation of MODEL.md §1 at the sampled state.
    pub ddalpha: f64,
    /// Absolute leg angular acceleration, `ddalpha + ddphi`.
    pub ddtheta: f64,
    /// Rate of the leg length: `d/dt (y_h / cos theta)` in stance, 0 in
    /// flight.
    pub dlength: f64,
    /// Its rate (0 in flight).
    pub ddlength: f64,
    /// Foot velocity, forward: 0 in stance (the foot is fixed), else
    /// `dx_h + l cos theta dtheta`.
    pub foot_dx: f64,
    /// Foot velocity, upward: 0 in stance, else `dy_h + l sin theta dtheta`.
    pub foot_dy: f64,
}

/// One sample of a trajectory, in output units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Sample {
    /// Time since the first apex.
    pub time: f64,
    /// Torso position, pitch, rates and accelerations.
    pub torso: TorsoSample,
    /// Legs in the order BL, FL, BR, FR.
    pub legs: [LegSample; 4],
    /// Time since the start of the sample's stride over the period, in
    /// `[0, 1)`.
    pub phase: f64,
    /// Index of the sample's stride, from 0 (the uniform grid's endpoint
    /// is the start of stride `strides`).
    pub stride: usize,
    /// The joint-space reference of each leg (output units), with a joint
    /// space only ([`Sampler::with_joints`]).
    pub joints: Option<[JointSample; 4]>,
}

/// Number of columns of a sample: time, 6 torso columns, 9 per leg, 2
/// clock columns, 3 torso accelerations, 7 rates per leg.
pub const COLUMN_COUNT: usize = 1
    + TORSO_COLUMNS.len()
    + 4 * LEG_COLUMNS.len()
    + CLOCK_COLUMNS.len()
    + TORSO_ACCELERATIONS.len()
    + 4 * LEG_RATES.len();

const TORSO_COLUMNS: [(&str, Quantity); 6] = [
    ("x", Quantity::Length),
    ("y", Quantity::Length),
    ("phi", Quantity::Angle),
    ("dx", Quantity::Speed),
    ("dy", Quantity::Speed),
    ("dphi", Quantity::AngularRate),
];

const LEG_COLUMNS: [(&str, Quantity); 9] = [
    ("alpha", Quantity::Angle),
    ("dalpha", Quantity::AngularRate),
    ("theta", Quantity::Angle),
    ("length", Quantity::Length),
    ("foot_x", Quantity::Length),
    ("foot_y", Quantity::Length),
    ("grf_x", Quantity::Force),
    ("grf_y", Quantity::Force),
    ("contact", Quantity::Number),
];

const CLOCK_COLUMNS: [(&str, Quantity); 2] = [("phase", Quantity::Number), ("stride", Quantity::Number)];

const TORSO_ACCELERATIONS: [(&str, Quantity); 3] = [
    ("ddx", Quantity::Acceleration),
    ("ddy", Quantity::Acceleration),
    ("ddphi", Quantity::AngularAcceleration),
];

const LEG_RATES: [(&str, Quantity); 7] = [
    ("dtheta", Quantity::AngularRate),
    ("ddalpha", Quantity::AngularAcceleration),
    ("ddtheta", Quantity::AngularAcceleration),
    ("dlength", Quantity::Speed),
    ("ddlength", Quantity::Acceleration),
    ("foot_dx", Quantity::Speed),
    ("foot_dy", Quantity::Speed),
];

/// The joint-space columns of each leg, after the [`COLUMN_COUNT`] others
/// (only with a joint space).
const JOINT_COLUMNS: [(&str, Quantity); 11] = [
    ("hip_angle", Quantity::Angle),
    ("knee_angle", Quantity::Angle),
    ("dhip_angle", Quantity::AngularRate),
    ("dknee_angle", Quantity::AngularRate),
    ("ddhip_angle", Quantity::AngularAcceleration),
    ("ddknee_angle", Quantity::AngularAcceleration),
    ("joint_length", Quantity::Length),
    ("joint_foot_x", Quantity::Length),
    ("joint_foot_y", Quantity::Length),
    ("joint_foot_dx", Quantity::Speed),
    ("joint_foot_dy", Quantity::Speed),
];

/// Number of joint-space columns (11 per leg), after the [`COLUMN_COUNT`]
/// others when a trajectory has a joint space.
pub const JOINT_COLUMN_COUNT: usize = 4 * JOINT_COLUMNS.len();

/// Index of the first clock column (`phase`) in [`Sample::values`].
const CLOCK_START: usize = 1 + TORSO_COLUMNS.len() + 4 * LEG_COLUMNS.len();
/// Index of the first per-leg rate column (`dtheta_BL`).
const LEG_RATES_START: usize = CLOCK_START + CLOCK_COLUMNS.len() + TORSO_ACCELERATIONS.len();

impl Sample {
    /// The sample's values in column order ([`Trajectory::columns`]), with
    /// the contact flags as 0 or 1 and the stride index as a number.
    pub fn values(&self) -> [f64; COLUMN_COUNT] {
        let mut out = [0.0; COLUMN_COUNT];
        let t = &self.torso;
        out[..7].copy_from_slice(&[self.time, t.x, t.y, t.phi, t.dx, t.dy, t.dphi]);
        for (i, leg) in self.legs.iter().enumerate() {
            let base = 7 + i * LEG_COLUMNS.len();
            out[base..base + LEG_COLUMNS.len()].copy_from_slice(&[
                leg.alpha,
                leg.dalpha,
                leg.theta,
                leg.length,
                leg.foot_x,
                leg.foot_y,
                leg.grf_x,
                leg.grf_y,
                if leg.contact { 1.0 } else { 0.0 },
            ]);
        }
        out[CLOCK_START..LEG_RATES_START].copy_from_slice(&[self.phase, self.stride as f64, t.ddx, t.ddy, t.ddphi]);
        for (i, leg) in self.legs.iter().enumerate() {
            let base = LEG_RATES_START + i * LEG_RATES.len();
            out[base..base + LEG_RATES.len()].copy_from_slice(&[
                leg.dtheta,
                leg.ddalpha,
                leg.ddtheta,
                leg.dlength,
                leg.ddlength,
                leg.foot_dx,
                leg.foot_dy,
            ]);
        }
        out
    }

    /// The joint-space values in column order (module documentation), if
    /// the sample has a joint space.
    pub fn joint_values(&self) -> Option<[f64; JOINT_COLUMN_COUNT]> {
        let joints = self.joints.as_ref()?;
        let mut out = [0.0; JOINT_COLUMN_COUNT];
        for (i, j) in joints.iter().enumerate() {
            let q = &j.angles;
            out[i * JOINT_COLUMNS.len()..(i + 1) * JOINT_COLUMNS.len()].copy_from_slice(&[
                q.hip, q.knee, q.dhip, q.dknee, q.ddhip, q.ddknee, j.length, j.foot_x, j.foot_y, j.foot_dx, j.foot_dy,
            ]);
        }
        Some(out)
    }

    /// Every value of the sample in column order: [`values`](Self::values),
    /// then the [`joint_values`](Self::joint_values) if any.
    pub fn all_values(&self) -> impl Iterator<Item = f64> {
        self.values()
            .into_iter()
            .chain(self.joint_values().into_iter().flatten())
    }
}

/// The joint-space columns (module documentation), appended to
/// [`columns`] when a trajectory has a joint space.
pub fn joint_columns(scaled: bool) -> Vec<Column> {
    Leg::ALL
        .into_iter()
        .flat_map(|leg| {
            JOINT_COLUMNS.into_iter().map(move |(name, q)| Column {
                name: format!("{name}_{}", leg.name()),
                unit: q.label(scaled).to_string(),
            })
        })
        .collect()
}

/// The columns of a trajectory, with unit labels for scaled (SI) or
/// dimensionless output, in the order of the module documentation.
pub fn columns(scaled: bool) -> Vec<Column> {
    let mut out = Vec::with_capacity(COLUMN_COUNT);
    let mut push = |name: String, q: Quantity| {
        out.push(Column {
            name,
            unit: q.label(scaled).to_string(),
        })
    };
    push("t".to_string(), Quantity::Time);
    for (name, q) in TORSO_COLUMNS {
        push(name.to_string(), q);
    }
    for leg in Leg::ALL {
        for (name, q) in LEG_COLUMNS {
            push(format!("{name}_{}", leg.name()), q);
        }
    }
    for (name, q) in CLOCK_COLUMNS.into_iter().chain(TORSO_ACCELERATIONS) {
        push(name.to_string(), q);
    }
    for leg in Leg::ALL {
        for (name, q) in LEG_RATES {
            push(format!("{name}_{}", leg.name()), q);
        }
    }
    out
}

/// Where the samples of a trajectory lie in time (the rules are in the
/// module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// Evenly spaced over the strides, at least `1 / rate_hz` apart, both
    /// ends included (without `loop`).
    #[default]
    Uniform,
    /// At exactly `k / rate_hz` from the apex, the last one strictly
    /// before the end of the strides.
    Exact,
}

impl Grid {
    /// Every grid, for messages and parsers.
    pub const ALL: [Grid; 2] = [Grid::Uniform, Grid::Exact];

    /// Its name: `uniform` or `exact`.
    pub fn name(self) -> &'static str {
        match self {
            Grid::Uniform => "uniform",
            Grid::Exact => "exact",
        }
    }

    /// The grid called `name`.
    pub fn from_name(name: &str) -> Option<Grid> {
        Grid::ALL.into_iter().find(|g| g.name() == name)
    }
}

/// What to sample: the rate, the strides and where the samples lie.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampling {
    /// Samples per output time unit: Hz with a scaling, else per
    /// `sqrt(l0/g)`; finite and in `(0, MAX_RATE_HZ]`.
    pub rate_hz: f64,
    /// Consecutive strides, `1..=MAX_STRIDES`; 1 with `looped`.
    pub strides: usize,
    /// The grid.
    pub grid: Grid,
    /// One stride without its endpoint, to be repeated (`loop=true`).
    pub looped: bool,
}

impl Sampling {
    /// Today's default: the uniform grid, both ends included.
    pub fn uniform(rate_hz: f64, strides: usize) -> Self {
        Sampling {
            rate_hz,
            strides,
            grid: Grid::Uniform,
            looped: false,
        }
    }

    /// Checks the rate ([`check_rate`]), the strides ([`check_strides`])
    /// and that a loop is one stride.
    pub fn check(&self) -> Result<(), TrajectoryError> {
        check_rate(self.rate_hz)?;
        check_strides(self.strides as u64)?;
        if self.looped && self.strides != 1 {
            return Err(TrajectoryError::LoopOfOneStride { strides: self.strides });
        }
        Ok(())
    }

    /// The number of samples over `duration = strides * period` (output
    /// time unit), by the rules of the module documentation; at least two
    /// and at most [`MAX_SAMPLES`].
    pub fn count(&self, duration: f64) -> Result<usize, TrajectoryError> {
        let rate_hz = self.rate_hz;
        let too_many = |count: f64| TrajectoryError::TooManySamples {
            rate_hz,
            strides: self.strides,
            duration,
            count,
        };
        let too_few = |minimum: f64| TrajectoryError::TooFewSamples {
            rate_hz,
            duration,
            minimum,
        };
        match self.grid {
            Grid::Uniform => {
                // A product within a few ulps below an integer counts as it.
                let intervals = (duration * rate_hz * (1.0 + 4.0 * f64::EPSILON)).floor();
                let count = if self.looped { intervals } else { intervals + 1.0 };
                if !count.is_finite() || count > MAX_SAMPLES as f64 {
                    return Err(too_many(count));
                }
                if count < 2.0 {
                    let intervals_needed = if self.looped { 2.0 } else { 1.0 };
                    return Err(too_few(intervals_needed / duration));
                }
                // In [2, MAX_SAMPLES]: the cast is exact.
                Ok(count as usize)
            }
            Grid::Exact => {
                // The number of k >= 0 with k / rate < duration.
                let estimate = (duration * rate_hz).ceil();
                if !estimate.is_finite() || estimate > MAX_SAMPLES as f64 + 1.0 {
                    return Err(too_many(estimate));
                }
                let mut count = estimate.max(0.0) as usize;
                while count > 0 && (count - 1) as f64 / rate_hz >= duration {
                    count -= 1;
                }
                while (count as f64) / rate_hz < duration {
                    count += 1;
                }
                if count > MAX_SAMPLES {
                    return Err(too_many(count as f64));
                }
                if count < 2 {
                    return Err(too_few(1.0 / duration * (1.0 + 4.0 * f64::EPSILON)));
                }
                Ok(count)
            }
        }
    }
}

/// Why a trajectory or timing summary could not be produced.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A request parameter outside its allowed range ([`check_rate`],
    /// [`check_strides`]).
    #[error("parameter `{parameter}` = {value} is out of range: must be {allowed}")]
    OutOfRange {
        /// The parameter's name (`rate_hz` or `strides`).
        parameter: &'static str,
        /// The rejected value.
        value: f64,
        /// The allowed range, in words (from [`MAX_RATE_HZ`],
        /// [`MAX_STRIDES`]).
        allowed: String,
    },
    /// A loop of more than one stride.
    #[error("a loop is one stride: strides = {strides} must be 1 with loop = true")]
    LoopOfOneStride {
        /// The requested number of strides.
        strides: usize,
    },
    /// The request would produce more than [`MAX_SAMPLES`] samples.
    #[error(
        "rate_hz = {rate_hz} over strides = {strides} (duration {duration}) gives {count} samples; \
         at most {MAX_SAMPLES} are allowed (lower rate_hz or strides)"
    )]
    TooManySamples {
        /// The requested rate, per output time unit.
        rate_hz: f64,
        /// The requested number of strides.
        strides: usize,
        /// `strides * period`, in the output time unit.
        duration: f64,
        /// The number of samples that would give ([`Sampling::count`]).
        count: f64,
    },
    /// The request would give fewer than two samples.
    #[error(
        "rate_hz = {rate_hz} is too low: strides * period = {duration} gives fewer than two samples \
         on this grid; rate_hz must be at least {minimum}"
    )]
    TooFewSamples {
        /// The requested rate, per output time unit.
        rate_hz: f64,
        /// `strides * period`, in the output time unit.
        duration: f64,
        /// The lowest rate that gives two samples: `1 / duration` on the
        /// uniform grid, `2 / duration` for its loop, just above
        /// `1 / duration` on the exact grid.
        minimum: f64,
    },
    /// A bad [`Scaling`].
    #[error(transparent)]
    Scaling(#[from] ScalingError),
    /// A bad [`LegGeometry`] (in model units).
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// A leg that cannot follow the orbit in joint space (the first sample
    /// where it fails).
    #[error(transparent)]
    Joint(#[from] JointError),
    /// The orbit's stride could not be simulated.
    #[error("cannot simulate the orbit's stride: {0}")]
    Stride(#[from] StrideError),
}

/// One touchdown or liftoff of a sampled stride.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrajectoryEvent {
    /// Which leg.
    pub leg: Leg,
    /// `touchdown` or `liftoff`.
    pub kind: EventKind,
    /// The stride it happens in, from 0.
    pub stride: usize,
    /// Its time since the first apex, `(stride + phase) T` (output time
    /// unit: s when scaled).
    pub time: f64,
    /// Its time within the stride over the period, in `[0, 1)`: the
    /// orbit's event time wrapped into the stride.
    pub phase: f64,
}

/// A sampled reference trajectory.
///
/// The samples lie on the grid of its [`Sampling`] (module documentation):
/// by default uniformly spaced over `[0, strides * period]`, both ends
/// included: with `D = strides * period` (output time unit) there are
/// `N = floor(D * rate_hz) + 1` samples at `t_j = j * D / (N - 1)`, so the
/// actual spacing [`sample_interval`](Self::sample_interval) `= D / (N - 1)`
/// is the shortest interval that is at least `1 / rate_hz` and divides the
/// trajectory evenly. The last sample is then the integrated state at the
/// end of the stride, which equals the first sample shifted forward by
/// `strides * stride_displacement` up to the orbit's periodicity residual.
/// On the exact grid the samples are at `k / rate_hz`; a loop is one
/// stride without its endpoint.
///
/// Serialized (JSON) as an object with `columns`, `rows` (each row the
/// sample's values in column order, contact flags as 0/1), `events` and
/// the metadata fields below.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The columns, in the order of [`Sample::values`].
    pub columns: Vec<Column>,
    /// The samples, in time order.
    pub samples: Vec<Sample>,
    /// The requested rate (per output time unit: Hz when scaled).
    pub rate_hz: f64,
    /// The time between consecutive samples (output time unit): `D / n`
    /// on the uniform grid, `1 / rate_hz` on the exact one.
    pub sample_interval: f64,
    /// Number of strides covered.
    pub strides: usize,
    /// The grid.
    pub grid: Grid,
    /// Whether this is a loop (one stride without its endpoint).
    pub looped: bool,
    /// For a loop, the time from the last sample to the repeat of the
    /// first (the next stride's apex): `sample_interval` on the uniform
    /// grid, `period - t_last` in `(0, 1 / rate_hz]` on the exact one.
    pub wrap_interval: Option<f64>,
    /// Stride period (output time unit).
    pub period: f64,
    /// Forward distance travelled in one stride, `x(T)` (output length unit).
    pub stride_displacement: f64,
    /// Whether the output is in SI units (else dimensionless).
    pub scaled: bool,
    /// The touchdowns and liftoffs of the sampled strides, in time order
    /// ([`events`]).
    pub events: Vec<TrajectoryEvent>,
}

/// One sample as a sequence of its values (a JSON row).
struct Row<'a>(&'a Sample);

impl Serialize for Row<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let count = COLUMN_COUNT + if self.0.joints.is_some() { JOINT_COLUMN_COUNT } else { 0 };
        let mut seq = serializer.serialize_seq(Some(count))?;
        for v in self.0.all_values() {
            seq.serialize_element(&v)?;
        }
        seq.end()
    }
}

struct Rows<'a>(&'a [Sample]);

impl Serialize for Rows<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.0.iter().map(Row))
    }
}

impl Serialize for Trajectory {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut s = serializer.serialize_struct("Trajectory", 13)?;
        s.serialize_field("columns", &self.columns)?;
        s.serialize_field("rows", &Rows(&self.samples))?;
        s.serialize_field("rate_hz", &self.rate_hz)?;
        s.serialize_field("sample_interval", &self.sample_interval)?;
        s.serialize_field("strides", &self.strides)?;
        s.serialize_field("grid", &self.grid)?;
        s.serialize_field("loop", &self.looped)?;
        s.serialize_field("wrap_interval", &self.wrap_interval)?;
        s.serialize_field("period", &self.period)?;
        s.serialize_field("stride_displacement", &self.stride_displacement)?;
        s.serialize_field("scaled", &self.scaled)?;
        s.serialize_field("time_unit", self.time_unit())?;
        s.serialize_field("events", &self.events)?;
        s.end()
    }
}

impl Trajectory {
    /// The CSV text: a header line of `name [unit]` per column, then one
    /// line per sample (numbers in shortest round-trip form, contact flags
    /// as 0/1). For large trajectories prefer [`write_csv`](Self::write_csv).
    pub fn to_csv(&self) -> String {
        let mut out = Vec::with_capacity((self.samples.len() + 1) * COLUMN_COUNT * 20);
        // Writing to a Vec cannot fail, and the text is ASCII.
        let _ = self.write_csv(&mut out);
        String::from_utf8_lossy(&out).into_owned()
    }

    /// Streams the CSV text of [`to_csv`](Self::to_csv) to `out` (wrap files
    /// and sockets in a `BufWriter`).
    pub fn write_csv<W: std::io::Write>(&self, mut out: W) -> std::io::Result<()> {
        self.write_csv_header(&mut out)?;
        for sample in &self.samples {
            write_csv_row(sample, &mut out)?;
        }
        Ok(())
    }

    /// The CSV header line: `name [unit]` per column.
    pub fn write_csv_header<W: std::io::Write>(&self, mut out: W) -> std::io::Result<()> {
        for (i, c) in self.columns.iter().enumerate() {
            let sep = if i > 0 { "," } else { "" };
            write!(out, "{sep}{} [{}]", c.name, c.unit)?;
        }
        out.write_all(b"\n")
    }

    /// The JSON text of this trajectory up to its rows: every member but
    /// `rows`, then `"rows":[`. The rows ([`write_json_row`], comma
    /// separated) and `]}` complete it: the same document as serializing
    /// the trajectory, with `rows` last.
    pub fn json_head(&self) -> Vec<u8> {
        let head = serde_json::json!({
            "columns": self.columns,
            "rate_hz": self.rate_hz,
            "sample_interval": self.sample_interval,
            "strides": self.strides,
            "grid": self.grid,
            "loop": self.looped,
            "wrap_interval": self.wrap_interval,
            "period": self.period,
            "stride_displacement": self.stride_displacement,
            "scaled": self.scaled,
            "time_unit": self.time_unit(),
            "events": self.events,
        });
        let mut out = serde_json::to_vec(&head).unwrap_or_else(|_| b"{}".to_vec());
        out.pop(); // the closing brace
        out.extend_from_slice(b",\"rows\":[");
        out
    }

    /// The unit of `t`, of the periods and intervals and of the events'
    /// times: `s` or `sqrt(l0/g)`.
    pub fn time_unit(&self) -> &'static str {
        Quantity::Time.label(self.scaled)
    }

    /// The events table as CSV ([`write_events_csv`]).
    pub fn events_csv(&self) -> String {
        let mut out = Vec::new();
        // Writing to a Vec cannot fail, and the text is ASCII.
        let _ = write_events_csv(&self.events, self.scaled, &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }

    /// The index of the column called `name`.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// The values of the column called `name`, one per sample.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let index = self.column_index(name)?;
        self.samples.iter().map(|s| s.all_values().nth(index)).collect()
    }
}

/// One sample as a CSV line (numbers in shortest round-trip form, contact
/// flags as 0/1).
pub fn write_csv_row<W: std::io::Write>(sample: &Sample, mut out: W) -> std::io::Result<()> {
    for (i, v) in sample.all_values().enumerate() {
        let sep = if i > 0 { "," } else { "" };
        write!(out, "{sep}{v}")?;
    }
    out.write_all(b"\n")
}

/// One sample as a JSON row (its values in column order), as in the
/// trajectory's `rows`.
pub fn write_json_row<W: std::io::Write>(sample: &Sample, out: W) -> std::io::Result<()> {
    serde_json::to_writer(out, &Row(sample)).map_err(std::io::Error::other)
}

/// Checks a sampling rate: finite and in `(0, MAX_RATE_HZ]`.
pub fn check_rate(rate_hz: f64) -> Result<(), TrajectoryError> {
    if !rate_hz.is_finite() || rate_hz <= 0.0 || rate_hz > MAX_RATE_HZ {
        return Err(TrajectoryError::OutOfRange {
            parameter: "rate_hz",
            value: rate_hz,
            allowed: format!("finite and in (0, {MAX_RATE_HZ}]"),
        });
    }
    Ok(())
}

/// Checks a number of strides: an integer in `1..=MAX_STRIDES` (a `u64`,
/// as a query gives it).
pub fn check_strides(strides: u64) -> Result<usize, TrajectoryError> {
    match usize::try_from(strides) {
        Ok(n) if (1..=MAX_STRIDES).contains(&n) => Ok(n),
        _ => Err(TrajectoryError::OutOfRange {
            parameter: "strides",
            value: strides as f64,
            allowed: format!("an integer in 1..={MAX_STRIDES}"),
        }),
    }
}

/// Writes an events table as CSV: a header line `leg,kind,stride,time
/// [unit],phase [1]` (`unit` `s` when `scaled`, else `sqrt(l0/g)`), then
/// one line per event (`BL,touchdown,0,0.0812,0.2961`; numbers in shortest
/// round-trip form).
pub fn write_events_csv<W: std::io::Write>(
    events: &[TrajectoryEvent],
    scaled: bool,
    mut out: W,
) -> std::io::Result<()> {
    writeln!(out, "leg,kind,stride,time [{}],phase [1]", Quantity::Time.label(scaled))?;
    for e in events {
        let kind = match e.kind {
            EventKind::Touchdown => "touchdown",
            EventKind::Liftoff => "liftoff",
        };
        writeln!(out, "{},{kind},{},{},{}", e.leg.name(), e.stride, e.time, e.phase)?;
    }
    Ok(())
}

/// The touchdowns and liftoffs of the strides `sampling` covers (one for a
/// loop), in time order (ties in layout order): each leg's orbit event
/// times wrapped into `[0, T)`, as phases and as times `(stride + phase) T`
/// in the output time unit (s with a scaling). Nothing is integrated: the
/// stride map integrates each piece to exactly these times (MODEL.md §2).
///
/// Errors: a bad sampling ([`Sampling::check`]) or scaling, or a period
/// that is not finite and positive.
pub fn events(
    model: &Model,
    orbit: &OrbitVector,
    sampling: &Sampling,
    scaling: Option<&Scaling>,
) -> Result<Vec<TrajectoryEvent>, TrajectoryError> {
    sampling.check()?;
    let units = Units::resolve(model, scaling)?;
    let period = orbit.period();
    if !(period.is_finite() && period > 0.0) {
        return Err(StrideError::BadPeriod(period).into());
    }
    Ok(events_of(orbit, sampling.strides, &units))
}

fn events_of(orbit: &OrbitVector, strides: usize, units: &Units) -> Vec<TrajectoryEvent> {
    let period = orbit.period();
    let mut one = Vec::with_capacity(8);
    for leg in Leg::ALL {
        let (td, lo) = orbit.stance_times(leg.index());
        for (kind, t) in [(EventKind::Touchdown, td), (EventKind::Liftoff, lo)] {
            // In [0, T]: an event at T is the next stride's at 0.
            let t = if t >= period { 0.0 } else { t };
            one.push((leg, kind, t));
        }
    }
    one.sort_by(|a, b| a.2.total_cmp(&b.2));
    (0..strides)
        .flat_map(|stride| {
            one.iter().map(move |&(leg, kind, t)| TrajectoryEvent {
                leg,
                kind,
                stride,
                time: (stride as f64 * period + t) * units.time,
                phase: t / period,
            })
        })
        .collect()
}

/// Looks up dense output in a simulated stride. Pieces without steps
/// (zero-length, between simultaneous events) are skipped; at an event time
/// the later piece (after the reset) is used.
struct DenseLookup<'a> {
    pieces: Vec<&'a Piece>,
}

impl<'a> DenseLookup<'a> {
    fn new(record: &'a StrideRecord) -> Option<Self> {
        let pieces: Vec<&Piece> = record.pieces.iter().filter(|p| !p.steps.is_empty()).collect();
        if pieces.is_empty() {
            None
        } else {
            Some(DenseLookup { pieces })
        }
    }

    /// The state and contact set at stride time `tau` in `[0, T]`.
    fn eval(&self, tau: f64) -> ([f64; STATE_DIM], crate::model::Contact) {
        let index = self.pieces.partition_point(|p| p.t0 <= tau).saturating_sub(1);
        let piece = self.pieces[index];
        let steps = &piece.steps;
        let step = steps.partition_point(|s| s.t1() < tau).min(steps.len() - 1);
        (steps[step].eval(tau), piece.contact)
    }
}

/// The sample of state `y` (dimensionless, contact set `contact`) at output
/// time `time`, with x shifted by `x_shift` (dimensionless); its clock
/// columns (`phase`, `stride`) and joint space are left for the caller,
/// with the legs' kinematics in model units for the latter (their swing
/// phases left at 0).
fn make_sample(
    model: &Model,
    units: &Units,
    time: f64,
    y: &[f64; STATE_DIM],
    contact: crate::model::Contact,
    x_shift: f64,
) -> (Sample, [SlipLeg; 4]) {
    // The equations of motion at the sampled state: the accelerations.
    let mut dydt = [0.0; STATE_DIM];
    model.phase(contact).eval(y, &mut dydt);
    let acceleration = units.speed / units.time;
    let angular_acceleration = units.angular_rate / units.time;
    let x = y[state::X] + x_shift;
    let phi = y[state::PHI];
    let (dphi, ddphi) = (y[state::DPHI], dydt[state::DPHI]);
    let (sin_phi, cos_phi) = phi.sin_cos();
    let rest = model.params.leg_length;
    let mut legs = [LegSample::default(); 4];
    let mut slip = [SlipLeg::default(); 4];
    for (leg, out) in legs.iter_mut().enumerate() {
        let d = model.hip_offset[leg];
        let alpha = y[state::alpha(leg)];
        let theta = alpha + phi;
        let (sin_theta, cos_theta) = theta.sin_cos();
        let hip_x = x + d * cos_phi;
        let hip_y = y[state::Y] + d * sin_phi;
        let hip_dx = y[state::DX] - d * sin_phi * dphi;
        let hip_dy = y[state::DY] + d * cos_phi * dphi;
        let on_ground = contact.contains(leg);
        let dtheta = y[state::dalpha(leg)] + dphi;
        let ddtheta = dydt[state::dalpha(leg)] + ddphi;
        let hip_ddy = dydt[state::DY] - d * sin_phi * dphi * dphi + d * cos_phi * ddphi;
        let (length, dlength, ddlength, foot_dx, foot_dy) = if on_ground {
            // L = y_h sec(theta), differentiated along the flow (theta' is
            // the fixed-foot rate the equations integrate).
            let rate = dydt[state::alpha(leg)] + dphi;
            let (sec, tan) = (1.0 / cos_theta, sin_theta / cos_theta);
            let dlength = hip_dy * sec + hip_y * sec * tan * rate;
            let ddlength = hip_ddy * sec
                + 2.0 * hip_dy * sec * tan * rate
                + hip_y * sec * (tan * tan + sec * sec) * rate * rate
                + hip_y * sec * tan * ddtheta;
            (model.stance_leg_length(leg, y), dlength, ddlength, 0.0, 0.0)
        } else {
            let foot_dx = hip_dx + rest * cos_theta * dtheta;
            let foot_dy = hip_dy + rest * sin_theta * dtheta;
            (rest, 0.0, 0.0, foot_dx, foot_dy)
        };
        let force = if on_ground {
            model.stiffness[leg] * (rest - length)
        } else {
            0.0
        };
        slip[leg] = SlipLeg {
            hip_x,
            hip_y,
            hip_dx,
            hip_dy,
            hip_ddy,
            alpha,
            // The rate of the sampled angle: the fixed-foot rate in stance
            // (which the integrated dalpha tracks to integrator accuracy).
            dalpha: dydt[state::alpha(leg)],
            ddalpha: dydt[state::dalpha(leg)],
            theta,
            dtheta: dydt[state::alpha(leg)] + dphi,
            ddtheta,
            length,
            dlength,
            ddlength,
            contact: on_ground,
            swing_phase: 0.0,
            swing_rate: 0.0,
            swing_amplitude: 0.0,
        };
        *out = LegSample {
            alpha,
            dalpha: y[state::dalpha(leg)] * units.angular_rate,
            theta,
            length: length * units.length,
            foot_x: (hip_x + length * sin_theta) * units.length,
            foot_y: (hip_y - length * cos_theta) * units.length,
            grf_x: -force * sin_theta * units.force,
            grf_y: force * cos_theta * units.force,
            contact: on_ground,
            dtheta: dtheta * units.angular_rate,
            ddalpha: dydt[state::dalpha(leg)] * angular_acceleration,
            ddtheta: ddtheta * angular_acceleration,
            dlength: dlength * units.speed,
            ddlength: ddlength * acceleration,
            foot_dx: foot_dx * units.speed,
            foot_dy: foot_dy * units.speed,
        };
    }
    let sample = Sample {
        time,
        torso: TorsoSample {
            x: x * units.length,
            y: y[state::Y] * units.length,
            phi,
            dx: y[state::DX] * units.speed,
            dy: y[state::DY] * units.speed,
            dphi: dphi * units.angular_rate,
            ddx: dydt[state::DX] * acceleration,
            ddy: dydt[state::DY] * acceleration,
            ddphi: ddphi * angular_acceleration,
        },
        legs,
        phase: 0.0,
        stride: 0,
        joints: None,
    };
    (sample, slip)
}

/// Samples `strides` consecutive strides of `orbit` at `rate_hz` into a
/// reference trajectory on the uniform grid (today's default):
/// [`sample_with`] of [`Sampling::uniform`].
///
/// `floor(strides * T * rate_hz) + 1` samples from `t = 0` to
/// `t = strides * T` inclusive. `rate_hz` is per output time unit: Hz (per
/// second) when `scaling` is given, else per dimensionless time unit
/// `sqrt(l0/g)`.
///
/// Errors: `rate_hz` not finite or outside (0, 10000]; `strides` outside
/// 1..=100; more than [`MAX_SAMPLES`] samples or fewer than two; a bad
/// scaling; an orbit whose stride cannot be simulated.
pub fn sample(
    model: &Model,
    orbit: &OrbitVector,
    rate_hz: f64,
    strides: usize,
    scaling: Option<&Scaling>,
) -> Result<Trajectory, TrajectoryError> {
    sample_with(model, orbit, &Sampling::uniform(rate_hz, strides), scaling)
}

/// Samples `orbit` on the grid of `sampling` into a reference trajectory.
///
/// One stride is simulated with [`simulate`] (default [`Dop853`],
/// tolerances 1e-12) and every sample is evaluated from the 7th-order dense
/// output of the integration step that contains it. Later strides reuse it:
/// the state at `k T + tau` is the state at `tau` with x shifted by
/// `k x(T)`. The grids are described in the module documentation.
///
/// Errors: as [`sample`], and a loop of more than one stride.
pub fn sample_with(
    model: &Model,
    orbit: &OrbitVector,
    sampling: &Sampling,
    scaling: Option<&Scaling>,
) -> Result<Trajectory, TrajectoryError> {
    let sampler = Sampler::new(model, orbit, sampling, scaling)?;
    let mut trajectory = sampler.metadata();
    trajectory.samples = sampler.samples(0..sampler.len());
    Ok(trajectory)
}

/// Samples `orbit` as [`sample_with`] does, with the joint space of a
/// two-link leg of geometry `geometry` (model units): [`Sampler::with_joints`].
///
/// Errors: as [`sample_with`], a bad geometry, and a leg that cannot reach
/// or keep its clearance (naming the first such sample's time and leg).
pub fn sample_joint_space(
    model: &Model,
    orbit: &OrbitVector,
    sampling: &Sampling,
    scaling: Option<&Scaling>,
    geometry: LegGeometry,
) -> Result<Trajectory, TrajectoryError> {
    let sampler = Sampler::new(model, orbit, sampling, scaling)?.with_joints(geometry)?;
    let mut trajectory = sampler.metadata();
    trajectory.samples = sampler.samples(0..sampler.len());
    Ok(trajectory)
}

/// The samples of a trajectory computed on demand, a range at a time, from
/// one simulated stride: for rendering a large trajectory in chunks
/// without holding all of it (the HTTP service streams its bodies so).
/// [`sample_with`] collects them all.
#[derive(Clone, Debug)]
pub struct Sampler {
    model: Model,
    record: crate::orbit::StrideRecord,
    units: Units,
    scaled: bool,
    sampling: Sampling,
    period: f64,
    count: usize,
    displacement: f64,
    duration: f64,
    events: Vec<TrajectoryEvent>,
    /// Each leg's liftoff time and swing duration (dimensionless).
    swings: [(f64, f64); 4],
    /// The joint space, in model units ([`Sampler::with_joints`]).
    joints: Option<LegGeometry>,
    /// Each leg's swing retraction amplitude (model units).
    amplitudes: [f64; 4],
}

impl Sampler {
    /// Checks the request (as [`sample_with`]) and simulates the stride.
    pub fn new(
        model: &Model,
        orbit: &OrbitVector,
        sampling: &Sampling,
        scaling: Option<&Scaling>,
    ) -> Result<Self, TrajectoryError> {
        sampling.check()?;
        let units = Units::resolve(model, scaling)?;
        let period = orbit.period();
        if !(period.is_finite() && period > 0.0) {
            return Err(StrideError::BadPeriod(period).into());
        }
        let duration = sampling.strides as f64 * period * units.time;
        let count = sampling.count(duration)?;
        let record = simulate(model, &Dop853::default(), orbit.as_array())?;
        DenseLookup::new(&record).ok_or(StrideError::BadPeriod(period))?;
        Ok(Sampler {
            model: *model,
            displacement: record.final_state[state::X],
            record,
            units,
            scaled: scaling.is_some(),
            sampling: *sampling,
            period,
            count,
            duration,
            events: events_of(orbit, sampling.strides, &units),
            swings: Leg::ALL.map(|leg| {
                let (td, lo) = orbit.stance_times(leg.index());
                (lo, (td - lo).rem_euclid(period))
            }),
            joints: None,
            amplitudes: [0.0; 4],
        })
    }

    /// Adds the joint space of a two-link leg of geometry `geometry` (in
    /// model units, `l0`: thigh, shank and clearance) to every sample
    /// (columns `hip_angle_BL`, ... of the module documentation; the
    /// mapping and the clearance profile are those of [`crate::joints`]).
    ///
    /// Every sample is mapped once here, so that a leg that cannot follow
    /// the orbit is an error before anything is rendered.
    ///
    /// Errors: a bad geometry ([`LegGeometry::validate`] against the
    /// model's rest leg length), or the first sample (in time, then leg
    /// order) where a leg cannot reach or keep its clearance
    /// ([`TrajectoryError::Joint`]: its time in the output time unit and
    /// lengths in the output length unit).
    pub fn with_joints(mut self, geometry: LegGeometry) -> Result<Self, TrajectoryError> {
        geometry.validate(self.model.params.leg_length)?;
        let lookup = DenseLookup::new(&self.record).expect("checked in new");
        let rest = self.model.params.leg_length;
        for leg in Leg::ALL {
            let (liftoff, swing) = self.swings[leg.index()];
            let tau = |sigma: f64| (liftoff + sigma * swing).rem_euclid(self.period);
            let amplitude = joints::retraction_amplitude(&geometry, |sigma| {
                let (y, contact) = lookup.eval(tau(sigma));
                let (_, slip) = make_sample(&self.model, &Units::DIMENSIONLESS, 0.0, &y, contact, 0.0);
                let l = &slip[leg.index()];
                (l.hip_y - rest * l.theta.cos(), l.theta)
            })
            .map_err(|failure| JointError {
                leg,
                time: tau(failure.sigma) * self.units.time,
                swing: true,
                kind: joints::JointErrorKind::CannotClear { theta: failure.theta },
                length_unit: Quantity::Length.label(self.scaled),
                time_unit: Quantity::Time.label(self.scaled),
            })?;
            self.amplitudes[leg.index()] = amplitude;
        }
        self.joints = Some(geometry);
        for start in (0..self.count).step_by(1024) {
            self.joint_samples(start..start + 1024)?;
        }
        Ok(self)
    }

    /// The joint space, if any (model units).
    pub fn joints(&self) -> Option<&LegGeometry> {
        self.joints.as_ref()
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are none (never: a trajectory has at least two).
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The number of intervals of the uniform grid over the strides.
    fn uniform_intervals(&self) -> usize {
        if self.sampling.looped {
            self.count
        } else {
            self.count - 1
        }
    }

    /// The output time of sample `j`.
    fn time_of(&self, j: usize) -> f64 {
        match self.sampling.grid {
            Grid::Uniform => {
                let end = self.sampling.strides as f64 * self.period;
                end * (j as f64 / self.uniform_intervals() as f64) * self.units.time
            }
            Grid::Exact => j as f64 / self.sampling.rate_hz,
        }
    }

    /// The trajectory without its samples: columns (with the joint-space
    /// ones if any) and metadata.
    pub fn metadata(&self) -> Trajectory {
        let sample_interval = match self.sampling.grid {
            Grid::Uniform => self.duration / self.uniform_intervals() as f64,
            Grid::Exact => 1.0 / self.sampling.rate_hz,
        };
        let wrap_interval = self.sampling.looped.then(|| match self.sampling.grid {
            Grid::Uniform => sample_interval,
            Grid::Exact => self.duration - self.time_of(self.count - 1),
        });
        let mut columns = columns(self.scaled);
        if self.joints.is_some() {
            columns.extend(joint_columns(self.scaled));
        }
        Trajectory {
            columns,
            samples: Vec::new(),
            rate_hz: self.sampling.rate_hz,
            sample_interval,
            strides: self.sampling.strides,
            grid: self.sampling.grid,
            looped: self.sampling.looped,
            wrap_interval,
            period: self.period * self.units.time,
            stride_displacement: self.displacement * self.units.length,
            scaled: self.scaled,
            events: self.events.clone(),
        }
    }

    /// The samples with indices in `range` (clipped to the trajectory).
    /// With a joint space, a sample where a leg cannot follow (never, after
    /// [`with_joints`](Self::with_joints) checked them all) has NaN joint
    /// values.
    pub fn samples(&self, range: std::ops::Range<usize>) -> Vec<Sample> {
        self.joint_samples(range.clone()).unwrap_or_else(|_| {
            self.sample_range(range, true)
                .into_iter()
                .map(|(sample, _)| sample)
                .collect()
        })
    }

    /// The samples of `range` with their joint space, if any; the first
    /// sample where a leg cannot follow is an error.
    fn joint_samples(&self, range: std::ops::Range<usize>) -> Result<Vec<Sample>, JointError> {
        let Some(geometry) = &self.joints else {
            return Ok(self.sample_range(range, false).into_iter().map(|(s, _)| s).collect());
        };
        let u = &self.units;
        let angular_acceleration = u.angular_rate / u.time;
        self.sample_range(range, false)
            .into_iter()
            .map(|(mut sample, slip)| {
                let mut out = [JointSample::default(); 4];
                for (leg, (o, s)) in Leg::ALL.into_iter().zip(out.iter_mut().zip(slip.iter())) {
                    let j = joints::map_leg(geometry, leg, sample.time, s).map_err(|e| {
                        let length = Quantity::Length.label(self.scaled);
                        e.in_units(u.length, length, Quantity::Time.label(self.scaled))
                    })?;
                    let q = j.angles;
                    *o = JointSample {
                        angles: joints::JointAngles {
                            dhip: q.dhip * u.angular_rate,
                            dknee: q.dknee * u.angular_rate,
                            ddhip: q.ddhip * angular_acceleration,
                            ddknee: q.ddknee * angular_acceleration,
                            ..q
                        },
                        length: j.length * u.length,
                        foot_x: j.foot_x * u.length,
                        foot_y: j.foot_y * u.length,
                        foot_dx: j.foot_dx * u.speed,
                        foot_dy: j.foot_dy * u.speed,
                    };
                }
                sample.joints = Some(out);
                Ok(sample)
            })
            .collect()
    }

    /// The samples of `range` (clipped) with their legs' kinematics (model
    /// units, swing phases filled in); with `nan_joints`, joint values of
    /// NaN.
    fn sample_range(&self, range: std::ops::Range<usize>, nan_joints: bool) -> Vec<(Sample, [SlipLeg; 4])> {
        let lookup = DenseLookup::new(&self.record).expect("checked in new");
        let (period, strides) = (self.period, self.sampling.strides);
        let end = strides as f64 * period;
        let uniform = self.sampling.grid == Grid::Uniform;
        let intervals = self.uniform_intervals() as f64;
        let endpoint = (uniform && !self.sampling.looped).then_some(self.count - 1);
        (range.start.min(self.count)..range.end.min(self.count))
            .map(|j| {
                // Dimensionless time (exactly `end` at the uniform grid's
                // endpoint) and output time.
                let (t, time) = if uniform {
                    let t = end * (j as f64 / intervals);
                    (t, t * self.units.time)
                } else {
                    let time = j as f64 / self.sampling.rate_hz;
                    (time / self.units.time, time)
                };
                // Stride index k in 0..strides, so that the very end is the
                // end of the last stride (tau = T), not the start of one more.
                // A time within rounding of a stride's start is that start
                // (`j D / n` for `j = n / strides` is a few ulps off `T`).
                let cycles = t / period;
                let start = cycles.round();
                let at_start = (cycles - start).abs() <= 8.0 * f64::EPSILON * start.max(1.0);
                let k = ((if at_start { start } else { cycles }).floor().max(0.0) as usize).min(strides - 1);
                let tau = if at_start {
                    (start - k as f64) * period
                } else {
                    (t - k as f64 * period).clamp(0.0, period)
                };
                let (y, contact) = lookup.eval(tau);
                let (mut sample, mut slip) = make_sample(
                    &self.model,
                    &self.units,
                    time,
                    &y,
                    contact,
                    k as f64 * self.displacement,
                );
                let phase = tau / period;
                (sample.stride, sample.phase) = if phase < 1.0 {
                    (k, phase)
                } else if Some(j) == endpoint {
                    // The end state of the last stride is the apex the
                    // next one starts from.
                    (k + 1, 0.0)
                } else {
                    // Rounding within an ulp of the end of a stride.
                    (k, 1.0 - f64::EPSILON / 2.0)
                };
                for ((leg, &(liftoff, swing)), &amplitude) in
                    slip.iter_mut().zip(self.swings.iter()).zip(self.amplitudes.iter())
                {
                    if !leg.contact && swing > 0.0 {
                        leg.swing_phase = ((tau - liftoff).rem_euclid(period) / swing).clamp(0.0, 1.0);
                        leg.swing_rate = 1.0 / swing;
                        leg.swing_amplitude = amplitude;
                    }
                }
                if nan_joints {
                    sample.joints = Some(
                        [JointSample {
                            angles: joints::JointAngles {
                                hip: f64::NAN,
                                knee: f64::NAN,
                                dhip: f64::NAN,
                                dknee: f64::NAN,
                                ddhip: f64::NAN,
                                ddknee: f64::NAN,
                            },
                            length: f64::NAN,
                            foot_x: f64::NAN,
                            foot_y: f64::NAN,
                            foot_dx: f64::NAN,
                            foot_dy: f64::NAN,
                        }; 4],
                    );
                }
                (sample, slip)
            })
            .collect()
    }
}

/// The timing of one leg within a stride.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LegTiming {
    /// Which leg.
    pub leg: Leg,
    /// Touchdown time over the period, wrapped into [0, 1).
    pub touchdown_phase: f64,
    /// Liftoff time over the period, wrapped into [0, 1).
    pub liftoff_phase: f64,
    /// Stance duration over the period, in [0, 1]; a stance across t = 0
    /// (touchdown after liftoff) is measured across the wrap.
    pub duty_factor: f64,
}

impl LegTiming {
    /// The timing of `leg` from its touchdown and liftoff times and the
    /// period `period` (times are wrapped by one period if outside [0, T]).
    pub(crate) fn from_times(leg: Leg, touchdown: f64, liftoff: f64, period: f64) -> Self {
        let phase = |t: f64| {
            let p = (t / period).rem_euclid(1.0);
            // rem_euclid can round up to exactly 1.0 for tiny negatives.
            if p >= 1.0 {
                0.0
            } else {
                p
            }
        };
        let touchdown_phase = phase(touchdown);
        let liftoff_phase = phase(liftoff);
        let mut duty = liftoff_phase - touchdown_phase;
        if duty < 0.0 {
            duty += 1.0;
        }
        LegTiming {
            leg,
            touchdown_phase,
            liftoff_phase,
            duty_factor: duty,
        }
    }
}

/// Unit labels of a [`GaitTiming`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct TimingUnits {
    /// Unit of `period`: `s` or `sqrt(l0/g)`.
    pub time: &'static str,
    /// Unit of `frequency`: `Hz` or `1/sqrt(l0/g)`.
    pub frequency: &'static str,
    /// Unit of the speeds: `m/s` or `sqrt(g*l0)`.
    pub speed: &'static str,
    /// Unit of `stride_length`: `m` or `l0`.
    pub length: &'static str,
}

/// The timing summary of a gait: what a controller or a gait diagram
/// needs. In SI units when a [`Scaling`] is given (period in s, frequency
/// in Hz, speeds in m/s, stride length in m), else dimensionless; phases,
/// duty factors and the Froude number are dimensionless either way.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GaitTiming {
    /// Legs in the order BL, FL, BR, FR.
    pub legs: [LegTiming; 4],
    /// Stride period T.
    pub period: f64,
    /// Stride frequency 1/T.
    pub frequency: f64,
    /// Forward speed at the apex (the orbit's `dx`, the paper's speed axis).
    pub apex_speed: f64,
    /// Mean forward speed over a stride, `x(T) / T`.
    pub mean_speed: f64,
    /// Forward distance per stride, `x(T)`.
    pub stride_length: f64,
    /// Froude number of the mean speed, `Fr = v^2 / (g l)` with `l` the
    /// resting leg length (on the reference model, where `g = l = 1`, it is
    /// the dimensionless mean speed squared). Dimensionless.
    pub froude: f64,
    /// Whether the dimensional fields are in SI units.
    pub scaled: bool,
    /// Unit labels of the dimensional fields.
    pub units: TimingUnits,
}

/// The timing summary of `orbit` on `model` (one stride is simulated for
/// the mean speed `x(T)/T`); see [`GaitTiming`] for the fields and units.
///
/// Errors: a bad scaling, or an orbit whose stride cannot be simulated.
pub fn timing_summary(
    model: &Model,
    orbit: &OrbitVector,
    scaling: Option<&Scaling>,
) -> Result<GaitTiming, TrajectoryError> {
    let units = Units::resolve(model, scaling)?;
    let record = simulate(model, &Dop853::default(), orbit.as_array())?;
    let period = orbit.period();
    let legs = Leg::ALL.map(|leg| {
        let (td, lo) = orbit.stance_times(leg.index());
        LegTiming::from_times(leg, td, lo, period)
    });
    let displacement = record.final_state[state::X];
    let mean_speed = displacement / period;
    let scaled = scaling.is_some();
    Ok(GaitTiming {
        legs,
        period: period * units.time,
        frequency: 1.0 / (period * units.time),
        apex_speed: orbit.speed() * units.speed,
        mean_speed: mean_speed * units.speed,
        stride_length: displacement * units.length,
        froude: mean_speed * mean_speed / model.params.leg_length,
        scaled,
        units: if scaled {
            TimingUnits {
                time: "s",
                frequency: "Hz",
                speed: "m/s",
                length: "m",
            }
        } else {
            TimingUnits {
                time: "sqrt(l0/g)",
                frequency: "1/sqrt(l0/g)",
                speed: "sqrt(g*l0)",
                length: "l0",
            }
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_match_sample_values() {
        let cols = columns(true);
        assert_eq!(cols.len(), COLUMN_COUNT);
        assert_eq!(COLUMN_COUNT, 76);
        assert_eq!(cols[0].name, "t");
        assert_eq!(cols[0].unit, "s");
        assert_eq!(cols[7].name, "alpha_BL");
        // The first 43 columns are those of every earlier version.
        assert_eq!(cols[42].name, "contact_FR");
        assert_eq!(cols[42].unit, "1");
        let names: Vec<&str> = cols[43..51].iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "phase",
                "stride",
                "ddx",
                "ddy",
                "ddphi",
                "dtheta_BL",
                "ddalpha_BL",
                "ddtheta_BL"
            ]
        );
        assert_eq!(cols[COLUMN_COUNT - 1].name, "foot_dy_FR");
        let mut s = Sample::default();
        s.legs[3].contact = true;
        s.legs[1].grf_y = 2.5;
        s.legs[2].ddlength = -3.0;
        s.legs[3].foot_dy = 0.75;
        s.torso.ddphi = 4.0;
        s.stride = 7;
        s.phase = 0.5;
        let v = s.values();
        assert_eq!(v[42], 1.0);
        for (name, value) in [
            ("grf_y_FL", 2.5),
            ("ddlength_BR", -3.0),
            ("foot_dy_FR", 0.75),
            ("ddphi", 4.0),
            ("stride", 7.0),
            ("phase", 0.5),
        ] {
            let idx = cols.iter().position(|c| c.name == name).unwrap();
            assert_eq!(v[idx], value, "{name}");
        }
        let unit = |name: &str| cols.iter().find(|c| c.name == name).unwrap().unit.as_str();
        assert_eq!(
            [unit("ddx"), unit("ddphi"), unit("ddalpha_FL"), unit("dlength_BL")],
            ["m/s^2", "rad/s^2", "rad/s^2", "m/s"]
        );
        let unscaled = columns(false);
        assert_eq!(unscaled[0].unit, "sqrt(l0/g)");
        assert_eq!(unscaled[4].unit, "sqrt(g*l0)");
        assert_eq!(unscaled[45].unit, "g");
        assert_eq!(unscaled[47].unit, "rad/(l0/g)");
    }

    #[test]
    fn leg_timing_wraps_stance_across_zero() {
        let t = LegTiming::from_times(Leg::BL, 0.3, 0.7, 1.0);
        assert!((t.duty_factor - 0.4).abs() < 1e-15);
        let t = LegTiming::from_times(Leg::FL, 0.8, 0.2, 1.0);
        assert!((t.duty_factor - 0.4).abs() < 1e-15);
        assert!((t.touchdown_phase - 0.8).abs() < 1e-15);
        let t = LegTiming::from_times(Leg::BR, 2.0, 1.0, 2.0);
        assert_eq!(t.touchdown_phase, 0.0);
        assert!((t.liftoff_phase - 0.5).abs() < 1e-15);
        let t = LegTiming::from_times(Leg::FR, -1e-300, 0.5, 1.0);
        assert!(t.touchdown_phase >= 0.0 && t.touchdown_phase < 1.0);
    }

    #[test]
    fn sample_count_convention() {
        let count = |rate: f64, strides: usize, duration: f64| Sampling::uniform(rate, strides).count(duration);
        assert_eq!(count(10.0, 1, 1.55).unwrap(), 16);
        // A product just below an integer through rounding counts as it.
        assert_eq!(0.29 * 100.0, 28.999999999999996);
        assert_eq!(count(100.0, 1, 0.29).unwrap(), 30);
        assert!(matches!(count(0.5, 1, 1.0), Err(TrajectoryError::TooFewSamples { .. })));
        assert!(matches!(
            count(1e4, 100, 200.0),
            Err(TrajectoryError::TooManySamples { .. })
        ));
        assert!(matches!(
            count(1e4, 1, f64::INFINITY),
            Err(TrajectoryError::TooManySamples { .. })
        ));
        // A loop drops the endpoint, and needs two samples.
        let looped = |rate: f64, duration: f64| {
            Sampling {
                looped: true,
                ..Sampling::uniform(rate, 1)
            }
            .count(duration)
        };
        assert_eq!(looped(10.0, 1.55).unwrap(), 15);
        assert_eq!(looped(100.0, 0.29).unwrap(), 29);
        assert!(matches!(looped(1.5, 1.0), Err(TrajectoryError::TooFewSamples { .. })));
        // The exact grid: every k with k / rate < duration.
        let exact = |rate: f64, strides: usize, duration: f64| {
            Sampling {
                grid: Grid::Exact,
                ..Sampling::uniform(rate, strides)
            }
            .count(duration)
        };
        assert_eq!(exact(10.0, 1, 1.55).unwrap(), 16);
        assert_eq!(exact(10.0, 1, 1.5).unwrap(), 15); // 1.5 itself is the next stride's
        assert_eq!(exact(100.0, 1, 0.29).unwrap(), 29);
        assert_eq!(exact(500.0, 1, 0.2694).unwrap(), 135);
        for (rate, duration) in [(500.0, 0.2694), (333.3, 1.0), (7.0, 3.0), (1e4, 0.123456)] {
            let n = exact(rate, 1, duration).unwrap();
            assert!(((n - 1) as f64 / rate) < duration && (n as f64 / rate) >= duration);
        }
        assert!(matches!(exact(1.0, 1, 1.0), Err(TrajectoryError::TooFewSamples { .. })));
        let minimum = match exact(1.0, 1, 1.0) {
            Err(TrajectoryError::TooFewSamples { minimum, .. }) => minimum,
            other => panic!("{other:?}"),
        };
        assert_eq!(exact(minimum, 1, 1.0).unwrap(), 2);
        assert!(matches!(
            exact(1e4, 100, 200.0),
            Err(TrajectoryError::TooManySamples { .. })
        ));
        // A loop is one stride.
        let two = Sampling {
            looped: true,
            ..Sampling::uniform(100.0, 2)
        };
        assert_eq!(two.check(), Err(TrajectoryError::LoopOfOneStride { strides: 2 }));
        assert!(Sampling { strides: 1, ..two }.check().is_ok());
        assert_eq!(Grid::from_name("exact"), Some(Grid::Exact));
        assert_eq!(Grid::from_name("Exact"), None);
        assert_eq!(Grid::default(), Grid::Uniform);
    }

    #[test]
    fn scaling_limits_name_the_field() {
        assert!(Scaling::new(12.0, 0.3, 9.81).is_ok());
        assert!(Scaling::new(1e5, 100.0, 100.0).is_ok());
        for (s, field) in [
            (
                Scaling {
                    mass_kg: 0.0,
                    leg_length_m: 0.3,
                    gravity: 9.81,
                },
                "mass_kg",
            ),
            (
                Scaling {
                    mass_kg: 1.1e5,
                    leg_length_m: 0.3,
                    gravity: 9.81,
                },
                "mass_kg",
            ),
            (
                Scaling {
                    mass_kg: 12.0,
                    leg_length_m: f64::NAN,
                    gravity: 9.81,
                },
                "leg_length_m",
            ),
            (
                Scaling {
                    mass_kg: 12.0,
                    leg_length_m: 101.0,
                    gravity: 9.81,
                },
                "leg_length_m",
            ),
            (
                Scaling {
                    mass_kg: 12.0,
                    leg_length_m: 0.3,
                    gravity: -9.81,
                },
                "gravity",
            ),
            (
                Scaling {
                    mass_kg: 12.0,
                    leg_length_m: 0.3,
                    gravity: f64::INFINITY,
                },
                "gravity",
            ),
        ] {
            let err = s.validate().unwrap_err();
            assert_eq!(err.field, field);
            let text = err.to_string();
            assert!(text.contains(field) && text.contains("must be"), "{text}");
        }
    }

    #[test]
    fn units_follow_the_model_length() {
        let s = Scaling::new(12.0, 0.3, 9.81).unwrap();
        let u = s.units(&Model::default());
        assert!((u.time - (0.3f64 / 9.81).sqrt()).abs() < 1e-15);
        assert!((u.speed - (9.81f64 * 0.3).sqrt()).abs() < 1e-15);
        assert!((u.angular_rate * u.time - 1.0).abs() < 1e-15);
        assert!((u.force - 12.0 * 9.81).abs() < 1e-12);
        let long = crate::model::ModelParams {
            leg_length: 1.5,
            ..Default::default()
        }
        .build()
        .unwrap();
        assert!((s.units(&long).length - 0.2).abs() < 1e-15);
    }

    #[test]
    fn scaling_deserializes_strictly() {
        let s: Scaling = serde_json::from_str(r#"{"mass_kg": 12, "leg_length_m": 0.3, "gravity": 9.81}"#).unwrap();
        assert_eq!(
            s,
            Scaling {
                mass_kg: 12.0,
                leg_length_m: 0.3,
                gravity: 9.81
            }
        );
        assert!(serde_json::from_str::<Scaling>(r#"{"mass": 12, "leg_length_m": 0.3, "gravity": 9.81}"#).is_err());
    }
}
