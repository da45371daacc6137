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
}

impl Work {
    pub fn kind(&self) -> &'static str {
        match self {
            Work::Gait { .. } => "gait",
            Work::Locus { .. } => "locus",
            Work::Atlas => "atlas",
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
    GaitAbsent { detail: String, intervals: Vec<(f64, f64)> },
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
