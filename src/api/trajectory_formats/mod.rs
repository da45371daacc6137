//! The trajectory formats that robotics and learning pipelines read
//! (`GET /v1/orbits/{id}/trajectory?format=...`), next to the JSON and CSV
//! of [`super::trajectory_render`]:
//!
//! - `npz` ([`npz`]): a numpy archive, one `float64` array per column
//!   (named by the column) and `metadata`, a JSON string (units, rate,
//!   period, gait, model, events);
//! - `amp` ([`amp`]): the AMP motion file of legged_gym / Isaac Gym
//!   (`LoopMode: "Wrap"`, `FrameDuration`, `Frames`);
//! - `mcap` ([`ros2`]): an MCAP file of ROS 2 messages (CDR):
//!   `trajectory_msgs/msg/JointTrajectory` on `/joint_trajectory` and
//!   `gaitd_msgs/msg/Contacts` on `/contacts`;
//! - `ocs2` ([`ocs2`]): the OCS2 mode schedule (`modeSequence`,
//!   `switchingTimes`) and every leg's event times.
//!
//! These bodies are rendered whole (never streamed): a binary container
//! has its index at the end. `ocs2` needs only the events table; the
//! others take every sample.
//!
//! # Joints
//!
//! The joint-space formats (`amp`, `mcap`) take their joints from the
//! trajectory's columns through [`joints`]: every leg's two-link `hip` and
//! `knee` columns when the trajectory has them, else the SLIP leg's own
//! coordinates: its angle to the torso (`alpha`, a revolute "hip") and its
//! length (`length`, a prismatic "knee"). Each joint is a position, a
//! velocity and an acceleration column.

pub mod amp;
pub mod npz;
pub mod ocs2;
pub mod ros2;

use gaitd_core::gait::Gait;
use gaitd_core::joints::LegGeometry;
use gaitd_core::model::{Leg, Model};
use gaitd_core::orbit::layout::OrbitVector;
use gaitd_core::robot::Scaling;
use gaitd_core::trajectory::{self, Sample, Sampler, Sampling, Trajectory, TrajectoryError};

use super::trajectory_render::Format;

/// What a format records about where the trajectory comes from, besides
/// the samples.
#[derive(Clone, Debug)]
pub struct Provenance {
    /// The orbit's id in the store (`None`: computed by the command line
    /// without a cache).
    pub orbit_id: Option<i64>,
    pub model_id: String,
    pub gait: Gait,
}

/// A sampled trajectory held whole: its metadata and every sample, with
/// the values of every sample in column order.
pub struct Whole {
    pub meta: Trajectory,
    pub samples: Vec<Sample>,
    pub values: Vec<Vec<f64>>,
}

impl Whole {
    /// Every sample of `sampler`, with its joint columns if it has a
    /// joint space (every column of the metadata).
    pub fn of(sampler: &Sampler) -> Self {
        let samples = sampler.samples(0..sampler.len());
        let values = samples.iter().map(|s| s.all_values().collect()).collect();
        Whole {
            meta: sampler.metadata(),
            samples,
            values,
        }
    }

    /// The index of the column called `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.meta.column_index(name)
    }

    /// The values of column `index` (one per sample).
    pub fn column(&self, index: usize) -> impl Iterator<Item = f64> + '_ {
        self.values.iter().map(move |row| row[index])
    }
}

/// One joint of a leg: its name and the indices of its position, velocity
/// and acceleration columns.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub leg: Leg,
    /// `{leg}_hip` or `{leg}_knee` (e.g. `FL_hip`).
    pub name: String,
    /// `revolute` (rad) or `prismatic` (length unit).
    pub kind: &'static str,
    pub position: usize,
    pub velocity: usize,
    pub acceleration: usize,
    /// The unit of the position column.
    pub unit: String,
}

/// The joint sources [`joints`] tries, in order: `(joint, kind, position,
/// velocity, acceleration)` column name stems (the leg's name is
/// appended as `_FL`).
const JOINT_SOURCES: [[(&str, &str, [&str; 3]); 2]; 2] = [
    // Two-link legs (hip and knee angles), when the trajectory has them.
    [
        ("hip", "revolute", ["hip_angle", "dhip_angle", "ddhip_angle"]),
        ("knee", "revolute", ["knee_angle", "dknee_angle", "ddknee_angle"]),
    ],
    // The SLIP leg: its angle to the torso and its length.
    [
        ("hip", "revolute", ["alpha", "dalpha", "ddalpha"]),
        ("knee", "prismatic", ["length", "dlength", "ddlength"]),
    ],
];

/// The joints of a trajectory, legs in `legs` order, two a leg (hip, knee):
/// the first of `JOINT_SOURCES` whose columns are all there.
pub fn joints(meta: &Trajectory, legs: &[Leg]) -> Vec<Joint> {
    let find = |stem: &str, leg: Leg| meta.column_index(&format!("{stem}_{}", leg.name()));
    for source in JOINT_SOURCES {
        let mut out = Vec::new();
        for &leg in legs {
            for (joint, kind, [p, v, a]) in source {
                if let (Some(position), Some(velocity), Some(acceleration)) = (find(p, leg), find(v, leg), find(a, leg))
                {
                    out.push(Joint {
                        leg,
                        name: format!("{}_{joint}", leg.name()),
                        kind,
                        position,
                        velocity,
                        acceleration,
                        unit: meta.columns[position].unit.clone(),
                    });
                }
            }
        }
        if out.len() == 2 * legs.len() {
            return out;
        }
    }
    Vec::new()
}

/// The legs in the order of legged_gym, ROS quadruped descriptions and
/// OCS2: left front, right front, left hind, right hind.
pub const ROBOT_LEG_ORDER: [Leg; 4] = [Leg::FL, Leg::FR, Leg::BL, Leg::BR];

/// A leg's name in [`ROBOT_LEG_ORDER`] conventions: LF, RF, LH, RH.
pub fn robot_leg_name(leg: Leg) -> &'static str {
    match leg {
        Leg::FL => "LF",
        Leg::FR => "RF",
        Leg::BL => "LH",
        Leg::BR => "RH",
    }
}

/// Why a format could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The container could not be written (never for a body in memory).
    #[error("cannot write the {format} body: {detail}")]
    Write { format: &'static str, detail: String },
}

/// The sampler of a trajectory, with its joint space if asked for (every
/// sample checked: a leg that cannot follow is an error before rendering).
pub fn sampler(
    model: &Model,
    orbit: &OrbitVector,
    sampling: &Sampling,
    scaling: Option<&Scaling>,
    geometry: Option<LegGeometry>,
) -> Result<Sampler, TrajectoryError> {
    let sampler = Sampler::new(model, orbit, sampling, scaling)?;
    match geometry {
        Some(g) => sampler.with_joints(g),
        None => Ok(sampler),
    }
}

/// The whole body of a trajectory in any `format`: the events for `ocs2`
/// and `events.csv`, else the stride simulated once and every sample
/// (with the joint space of `geometry` when given). The service streams
/// large JSON and CSV bodies instead (the same bytes); the command line
/// writes them whole.
pub fn render(
    format: Format,
    model: &Model,
    orbit: &OrbitVector,
    sampling: &Sampling,
    scaling: Option<&Scaling>,
    geometry: Option<LegGeometry>,
    provenance: &Provenance,
) -> Result<Vec<u8>, FormatError> {
    match format {
        Format::EventsCsv => {
            let events = trajectory::events(model, orbit, sampling, scaling)?;
            return Ok(super::trajectory_render::events_csv(&events, scaling.is_some()));
        }
        Format::Ocs2 => {
            let events = trajectory::events(model, orbit, sampling, scaling)?;
            let time = scaling.map(|s| s.units(model).time).unwrap_or(1.0);
            let time_unit = if scaling.is_some() { "s" } else { "sqrt(l0/g)" };
            return Ok(ocs2::render(
                &events,
                sampling.strides,
                orbit.period() * time,
                time_unit,
                provenance,
            ));
        }
        Format::Json | Format::Csv | Format::Npz | Format::Amp | Format::Mcap => {}
    }
    // With a leg geometry, the two-link joints (hip, knee) replace the
    // SLIP leg as the joints of every format (`JOINT_SOURCES`).
    let sampler = sampler(model, orbit, sampling, scaling, geometry)?;
    if matches!(format, Format::Json | Format::Csv) {
        return Ok(super::trajectory_render::render(&sampler, format));
    }
    let whole = Whole::of(&sampler);
    Ok(match format {
        Format::Npz => npz::render(&whole, provenance),
        Format::Amp => amp::render(&whole, provenance),
        // mcap (the others were answered above).
        _ => ros2::render(&whole, provenance).map_err(|e| FormatError::Write {
            format: "mcap",
            detail: e.to_string(),
        })?,
    })
}
