//! `gaitd trajectory`: the sampled reference of a gait at a speed, in any
//! format of the service's trajectory route (json, csv, events.csv, npz,
//! amp, mcap, ocs2; the same bytes as `GET /v1/orbits/{id}/trajectory`),
//! written to a file or stdout.
//!
//! With `--robot` everything is in SI (times in s, lengths in m, the leg's
//! `--thigh`, `--shank` and `--clearance` in m); with `--model` in the
//! model's units. The orbit is the answer of `gaitd solve` (the most stable
//! orbit of the gait at the speed, or the `--rank`-th), cached alike.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use gaitd_core::joints::{GeometryField, KneeDirection, LegGeometry};
use gaitd_core::trajectory::{self, Grid, Sampling, TrajectoryError};

use super::answer::{answer, RequestArgs};
use super::cache::{Cache, CacheArgs};
use super::CliError;
use crate::api::trajectory_formats::{self as formats, FormatError, Provenance};
use crate::api::trajectory_render::Format;

/// The options of `gaitd trajectory`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrajectoryArgs {
    #[command(flatten)]
    pub request: RequestArgs,
    /// json, csv, events.csv, npz, amp, mcap or ocs2.
    #[arg(long, default_value = "json")]
    pub format: String,
    /// Samples per second with --robot (per sqrt(l0/g) otherwise).
    #[arg(long, default_value_t = 500.0, allow_hyphen_values = true)]
    pub rate_hz: f64,
    /// Consecutive strides (1 with --loop).
    #[arg(long, default_value_t = 1)]
    pub strides: u64,
    /// uniform (both ends, evenly spaced) or exact (t = k / rate from the
    /// apex).
    #[arg(long, default_value = "uniform")]
    pub grid: String,
    /// One stride without its endpoint, to be repeated (always with
    /// --format amp).
    #[arg(long = "loop")]
    pub looped: bool,
    /// Two-link legs: hip to knee (m with --robot, else in leg lengths).
    #[arg(long, requires = "shank", allow_hyphen_values = true)]
    pub thigh: Option<f64>,
    /// Two-link legs: knee to foot.
    #[arg(long, requires = "thigh", allow_hyphen_values = true)]
    pub shank: Option<f64>,
    /// Which way the knees point: backward (default) or forward.
    #[arg(long, requires = "thigh")]
    pub knee: Option<String>,
    /// Swing-foot clearance [default: 5% of the leg length].
    #[arg(long, requires = "thigh", allow_hyphen_values = true)]
    pub clearance: Option<f64>,
    /// Which orbit of the answer, most stable first.
    #[arg(long, default_value_t = 0)]
    pub rank: usize,
    /// Write to this file instead of stdout.
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub cache: CacheArgs,
}

/// Runs `gaitd trajectory`.
pub fn run(args: &TrajectoryArgs) -> Result<(), CliError> {
    let format = Format::from_name(&args.format).ok_or_else(|| {
        let names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
        CliError::Input(format!(
            "--format: `{}` is not a format: must be one of {}",
            args.format,
            names.join(", ")
        ))
    })?;
    let grid = Grid::from_name(&args.grid).ok_or_else(|| {
        CliError::Input(format!(
            "--grid: `{}` is not a grid: must be uniform or exact",
            args.grid
        ))
    })?;
    let knee = match args.knee.as_deref() {
        None => KneeDirection::default(),
        Some(name) => KneeDirection::from_name(name).ok_or_else(|| {
            CliError::Input(format!(
                "--knee: `{name}` is not a knee direction: must be forward or backward"
            ))
        })?,
    };
    let text = matches!(format, Format::Json | Format::Csv | Format::EventsCsv | Format::Ocs2);
    if args.output.is_none() && !text && std::io::stdout().is_terminal() {
        return Err(CliError::Input(format!(
            "--format {} is binary: give --output FILE or redirect stdout",
            format.name()
        )));
    }
    let strides = trajectory::check_strides(args.strides).map_err(option_error)?;
    let sampling = Sampling {
        rate_hz: args.rate_hz,
        strides,
        grid,
        // An AMP motion loops (`LoopMode: "Wrap"`).
        looped: args.looped || format == Format::Amp,
    };
    sampling.check().map_err(option_error)?;
    let request = args.request.resolve()?;
    let scaling = request.robot.as_ref().map(|r| r.scaling());
    let metres = scaling.map(|s| s.units(&request.model).length).unwrap_or(1.0);
    let rest = request.model.params.leg_length;
    let geometry = match (args.thigh, args.shank) {
        (Some(thigh), Some(shank)) => {
            let geometry =
                LegGeometry::from_lengths(thigh, shank, knee, args.clearance, metres, rest).map_err(|e| {
                    let option = format!("--{}", e.field.input());
                    let unit = if scaling.is_some() { " m" } else { " leg lengths" };
                    match e.field {
                        GeometryField::Reach => CliError::Input(format!(
                            "--shank: thigh + shank = {} is too short: must reach {} (a straight knee is singular)",
                            e.value * metres,
                            e.allowed(metres)
                        )),
                        _ => CliError::Input(format!(
                            "{option} {} is out of range: must be {}{unit}",
                            e.value * metres,
                            e.allowed(metres)
                        )),
                    }
                })?;
            Some(geometry)
        }
        _ => None,
    };

    let cache = Cache::open(&args.cache)?;
    let answer = answer(&request, cache.as_ref())?;
    super::report_source(answer.source, cache.as_ref());
    let count = answer.orbits.len();
    let chosen = answer.orbits.get(args.rank).ok_or_else(|| {
        CliError::Input(format!(
            "--rank {} is out of range: the answer has {count} orbit(s), ranks 0 to {}",
            args.rank,
            count.saturating_sub(1)
        ))
    })?;
    let provenance = Provenance {
        orbit_id: chosen.id,
        model_id: crate::store::model_id(&request.model.params),
        gait: chosen.orbit.gait,
    };
    let body = formats::render(
        format,
        &request.model,
        &chosen.orbit.orbit,
        &sampling,
        scaling.as_ref(),
        geometry,
        &provenance,
    )
    .map_err(|e| match e {
        FormatError::Trajectory(e) => option_error(e),
        e @ FormatError::Write { .. } => CliError::Compute(e.to_string()),
    })?;
    match &args.output {
        Some(path) => {
            std::fs::write(path, &body).map_err(|e| CliError::Compute(format!("--output {}: {e}", path.display())))?
        }
        None => {
            let mut out = std::io::stdout().lock();
            out.write_all(&body)
                .and_then(|_| out.flush())
                .map_err(|e| CliError::Compute(format!("cannot write stdout: {e}")))?;
        }
    }
    Ok(())
}

/// A trajectory error, with the option it is about named as the command
/// line spells it (`rate_hz` is `--rate-hz`).
fn option_error(e: TrajectoryError) -> CliError {
    match e {
        TrajectoryError::OutOfRange {
            parameter,
            value,
            allowed,
        } => CliError::Input(format!(
            "--{} {value} is out of range: must be {allowed}",
            parameter.replace('_', "-")
        )),
        e @ (TrajectoryError::LoopOfOneStride { .. }
        | TrajectoryError::TooManySamples { .. }
        | TrajectoryError::TooFewSamples { .. }) => CliError::Input(e.to_string()),
        e => CliError::Compute(e.to_string()),
    }
}
