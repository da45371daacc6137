//! What a job is, as every layer of the shell sees it: the [`Work`] it
//! computes, its [`JobStatus`], and why it failed ([`JobFailure`]). The
//! store keeps these, the runner (`jobs`) produces them, and the HTTP
//! layer renders them (a failure as an RFC 9457 problem). This module
//! imports nothing from the shell.

use serde::{Deserialize, Serialize};

use gaitd_core::gait::Gait;
use gaitd_core::locus::{LocusRequest, Parameter};

/// The life of a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }
    /// The status named `text` ([`JobStatus::as_str`]).
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "queued" => Some(JobStatus::Queued),
            "running" => Some(JobStatus::Running),
            "succeeded" => Some(JobStatus::Succeeded),
            "failed" => Some(JobStatus::Failed),
            "cancelled" => Some(JobStatus::Cancelled),
            _ => None,
        }
    }
    pub fn is_finished(self) -> bool {
        matches!(self, JobStatus::Succeeded | JobStatus::Failed | JobStatus::Cancelled)
    }
}

/// A locus request as it is cached and run: the point's label in upper
/// case, the parameter, the interval and the spacing of the points (the
/// default made explicit), each `-0` written as `0`. Equal requests give
/// equal specs, whatever the parameter's spelling or an omitted step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocusSpec {
    pub point: String,
    pub parameter: Parameter,
    pub from: f64,
    pub to: f64,
    pub step: f64,
}

impl LocusSpec {
    /// The request of the numerical core.
    pub fn request(&self) -> LocusRequest {
        LocusRequest {
            label: self.point.clone(),
            parameter: self.parameter,
            from: self.from,
            to: self.to,
            step: Some(self.step),
        }
    }
}

/// A design request as it is cached and run
/// ([`gaitd_core::design::DesignRequest`] in the terms the client gave):
/// the gait, the apex speed in model units, the robot if the request
/// gave one (its free fields are then its SI fields), the free
/// parameters with their bounds as named in the request (in key order),
/// and the least margin in model units. The model is the job's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignSpec {
    pub gait: Gait,
    pub speed: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<gaitd_core::robot::Robot>,
    pub free: serde_json::Map<String, serde_json::Value>,
    pub min_margin: f64,
    /// The speeds `[lo, hi]` (model units) the request asked G's interval
    /// to cover, if it did: `speed` is then their middle and `min_margin`
    /// at least half their width ([`gaitd_core::design::covering`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covering: Option<(f64, f64)>,
    /// What the design optimises besides existing; the default (the
    /// nearest design) is left out of the JSON, so that requests cached
    /// before the objective existed keep their key.
    #[serde(default, skip_serializing_if = "is_nearest")]
    pub objective: gaitd_core::design::Objective,
}

fn is_nearest(objective: &gaitd_core::design::Objective) -> bool {
    *objective == gaitd_core::design::Objective::Nearest
}

impl DesignSpec {
    /// The request of the numerical core, on the model `params`, and the
    /// free parameters in model terms; an error names the field.
    pub fn request(
        &self,
        params: &gaitd_core::model::ModelParams,
    ) -> Result<gaitd_core::design::DesignRequest, gaitd_core::design::DesignRequestError> {
        let free = match &self.robot {
            Some(robot) => gaitd_core::design::free_for_robot(robot, &self.free)?,
            None => gaitd_core::design::free_for_model(&self.free)?,
        };
        Ok(gaitd_core::design::DesignRequest {
            params: *params,
            gait: self.gait,
            speed: self.speed,
            free,
            min_margin: self.min_margin,
            objective: self.objective,
        })
    }

    /// The canonical JSON text of the request: the cache key beside the
    /// model.
    pub fn key(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// What a job computes. As JSON (in a job's view) the kind is the `kind`
/// member, next to the request's own members.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Work {
    /// The orbit of a gait at an apex speed.
    Gait { gait: Gait, speed: f64 },
    /// The locus of a bifurcation point over a model parameter.
    Locus { locus: LocusSpec },
    /// The model's whole atlas, computed and stored (or found stored):
    /// the job has no result of its own, the model is its result.
    Atlas,
    /// The design nearest to the job's model on which a gait exists at a
    /// speed ([`gaitd_core::design::design`]).
    Design { design: DesignSpec },
    /// Each gait's speed intervals over a grid of one or two parameters
    /// around the job's model ([`gaitd_core::map::map`]).
    Map { map: gaitd_core::map::MapRequest },
}

/// The canonical JSON text of a map request: the cache key beside the
/// model.
pub fn map_key(map: &gaitd_core::map::MapRequest) -> String {
    serde_json::to_string(map).unwrap_or_default()
}

impl Work {
    /// A design or a map: a study of many models, each an atlas, that
    /// takes seconds to minutes. Studies have their own bound and run
    /// one at a time (`jobs`), so that they never hold up gait answers.
    pub fn is_study(&self) -> bool {
        matches!(self, Work::Design { .. } | Work::Map { .. })
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Work::Gait { .. } => "gait",
            Work::Locus { .. } => "locus",
            Work::Atlas => "atlas",
            Work::Design { .. } => "design",
            Work::Map { .. } => "map",
        }
    }
}

impl std::fmt::Display for Work {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Work::Gait { gait, speed } => write!(f, "{gait} at speed {speed}"),
            Work::Locus { locus } => write!(
                f,
                "locus of {} over {} in [{}, {}] step {}",
                locus.point,
                locus.parameter.name(),
                locus.from,
                locus.to,
                locus.step
            ),
            Work::Atlas => write!(f, "the whole atlas"),
            Work::Map { map } => write!(
                f,
                "a map over {}",
                map.axes
                    .iter()
                    .map(|a| format!(
                        "{} in [{}, {}] ({} values)",
                        a.parameter.name(),
                        a.min,
                        a.max,
                        a.samples
                    ))
                    .collect::<Vec<_>>()
                    .join(" and ")
            ),
            Work::Design { design } => write!(
                f,
                "a design with {} at speed {} (free: {})",
                design.gait,
                design.speed,
                design.free.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        }
    }
}

/// Why a job failed. Stored in the job's row and rendered by the HTTP
/// layer; what the client sees of [`JobFailure::Internal`] is a generic
/// text (the cause is logged).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "failure", rename_all = "snake_case")]
pub enum JobFailure {
    /// The gait does not exist at the requested speed: the apex speed
    /// intervals where it does.
    /// With `advice`: the end of the nearest interval and how it moves
    /// with each parameter (`gaitd_core::sensitivity::advice`).
    GaitAbsent {
        detail: String,
        intervals: Vec<(f64, f64)>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        advice: Option<gaitd_core::sensitivity::Advice>,
    },
    /// The model's atlas has no bifurcation point `label`; it has
    /// `labels`.
    UnknownPoint { label: String, labels: Vec<String> },
    /// The job's model is not a valid model (by the validation of this
    /// version: a parameter, or a quantity derived from them).
    InvalidModel {
        field: String,
        value: f64,
        allowed: String,
        derived: bool,
    },
    /// The computation ran and failed for a reason about the request (an
    /// atlas that could not be computed, a correction that did not
    /// converge, the job time limit).
    Failed { detail: String },
    /// The server crashed or was killed this many times while the job ran;
    /// it is not run again.
    Interrupted { attempts: i64 },
    /// A failure of the server (logged where it happened).
    Internal,
}
