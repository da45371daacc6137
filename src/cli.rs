//! The command line: `gaitd residual`, `gaitd correct` (JSON on stdin and
//! stdout), so that other tools and scripts can drive the core.
//!
//! Every failure is one line on stderr (`error: ...`) and a non-zero exit
//! code: 1 for bad input or a failed computation, 2 for bad usage.

use std::io::Read;

use clap::{Parser, Subcommand};
use serde::{Deserialize, Serialize};

use crate::model::{Model, ModelParams};
use crate::orbit::stride::{max_abs, residual_with};
use crate::orbit::{Constraint, Corrector, OrbitVector};

/// gaitd: natural gaits of a spring-mass quadruped.
#[derive(Debug, Parser)]
#[command(name = "gaitd", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Residual of an orbit. Stdin: {"model": {...}, "orbit": [22 numbers]}.
    Residual,
    /// Correct an orbit guess to a periodic orbit. Stdin as for `residual`.
    Correct {
        /// Move along the orbit's branch to this apex speed.
        #[arg(long)]
        speed: Option<f64>,
    },
}

/// The JSON input of `residual` and `correct`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitInput {
    /// Model overrides of the reference parameters.
    #[serde(default)]
    pub model: ModelParams,
    pub orbit: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct ResidualOutput {
    max_abs_residual: f64,
    residual: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct CorrectOutput {
    orbit: Vec<f64>,
    max_abs_residual: f64,
    iterations: usize,
    /// Apex forward speed.
    speed: f64,
    /// Mean forward speed x(T) / T.
    mean_speed: f64,
    period: f64,
}

/// A failure of a command, shown as one line.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Compute(String),
}

fn read_input() -> Result<(Model, OrbitVector), CliError> {
    let mut text = String::new();
    std::io::stdin()
        .read_to_string(&mut text)
        .map_err(|e| CliError::Input(format!("cannot read stdin: {e}")))?;
    let input: OrbitInput =
        serde_json::from_str(&text).map_err(|e| CliError::Input(format!("invalid input JSON: {e}")))?;
    let model = input.model.build().map_err(|e| CliError::Input(e.to_string()))?;
    let orbit = OrbitVector::from_slice(&input.orbit).map_err(CliError::Input)?;
    Ok((model, orbit))
}

fn print_json<T: Serialize>(value: &T) -> Result<(), CliError> {
    let text = serde_json::to_string(value).map_err(|e| CliError::Compute(e.to_string()))?;
    println!("{text}");
    Ok(())
}

fn check_speed(speed: f64) -> Result<f64, CliError> {
    if !speed.is_finite() || !(-20.0..=20.0).contains(&speed) {
        return Err(CliError::Input(format!("--speed {speed} is out of range: must be finite and in [-20, 20]")));
    }
    Ok(speed)
}

/// Runs a parsed command.
pub fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Residual => {
            let (model, orbit) = read_input()?;
            let corrector = Corrector::default();
            let (r, _) = residual_with(&model, &corrector.solver, &orbit.0, &mut Default::default())
                .map_err(|e| CliError::Compute(e.to_string()))?;
            print_json(&ResidualOutput { max_abs_residual: max_abs(&r), residual: r.to_vec() })
        }
        Command::Correct { speed } => {
            let speed = speed.map(check_speed).transpose()?;
            let (model, guess) = read_input()?;
            let corrector = Corrector::default();
            let corrected = corrector
                .correct(&model, &guess, &Constraint::None)
                .map_err(|e| CliError::Compute(format!("correction failed: {e}")))?;
            let out = match speed {
                None => corrected,
                Some(v) => corrector
                    .correct_to_speed(&model, &corrected.orbit, v)
                    .map_err(|e| CliError::Compute(format!("could not reach speed {v} on this branch: {e}")))?,
            };
            let (_, end) = residual_with(&model, &corrector.solver, &out.orbit.0, &mut Default::default())
                .map_err(|e| CliError::Compute(e.to_string()))?;
            print_json(&CorrectOutput {
                orbit: out.orbit.0.to_vec(),
                max_abs_residual: out.max_abs_residual,
                iterations: out.iterations,
                speed: out.orbit.speed(),
                mean_speed: end[0] / out.orbit.period(),
                period: out.orbit.period(),
            })
        }
    }
}

/// Parses the command line, runs it and returns the process exit code.
pub fn run() -> i32 {
    std::panic::set_hook(Box::new(|info| {
        eprintln!("error: internal error: {info}");
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match execute(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
