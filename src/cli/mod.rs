//! The command line: `gaitd residual`, `gaitd correct` (JSON on stdin and
//! stdout), `gaitd atlas`, `gaitd solve`, `gaitd trajectory`
//! ([`trajectory`]), `gaitd locus`, `gaitd design`, `gaitd map` and `gaitd serve`, so that other tools
//! and scripts can drive the core. `atlas`, `solve` and `trajectory` keep
//! what they compute in a cache ([`cache`]); `solve` and `trajectory`
//! answer from it ([`answer`]).
//!
//! Every failure is one line on stderr (`error: ...`) and a non-zero exit
//! code: 1 for bad input or a failed computation, 2 for bad usage.

use std::io::Read;

use clap::{Parser, Subcommand};
use serde::{Deserialize, Serialize};

use gaitd_core::atlas::AtlasOptions;
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::{Observer, Progress};
use gaitd_core::orbit::stride::{max_abs, residual_with};
use gaitd_core::orbit::{Constraint, Corrector, OrbitVector};
use gaitd_core::robot::Robot;

pub mod answer;
pub mod cache;
pub mod trajectory;

use answer::RequestArgs;
use cache::{Cache, CacheArgs, Source};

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
        #[arg(long, allow_hyphen_values = true)]
        speed: Option<f64>,
    },
    /// Compute the gait atlas of a model (JSON on stdout, progress on stderr).
    Atlas {
        /// Model parameters as JSON (overrides of the reference model), or
        /// @FILE to read them from a file.
        #[arg(long)]
        model: Option<String>,
        /// Highest apex speed to continue branches to.
        #[arg(long, default_value_t = gaitd_core::atlas::DEFAULT_MAX_SPEED, allow_hyphen_values = true)]
        max_speed: f64,
        #[command(flatten)]
        cache: CacheArgs,
    },
    /// The orbit of a gait at an exact apex speed (from the cache, or
    /// computed: the atlas first).
    Solve {
        #[command(flatten)]
        request: RequestArgs,
        #[command(flatten)]
        cache: CacheArgs,
    },
    /// The sampled reference trajectory of a gait at an exact apex speed,
    /// in any format of the service (json, csv, events.csv, npz, amp,
    /// mcap, ocs2), with two-link joints if --thigh and --shank are given.
    Trajectory(trajectory::TrajectoryArgs),
    /// Follow one bifurcation point of the atlas (e.g. A) as a model
    /// parameter varies: the curve of its speed (JSON on stdout).
    Locus {
        /// Label of the bifurcation point in the model's atlas (A-G, ...).
        #[arg(long)]
        point: String,
        /// The parameter: leg_stiffness (k), swing_stiffness (ks),
        /// pitch_inertia (J), leg_length (l), com_from_hind_hip (lb),
        /// stiffness_ratio (kr).
        #[arg(long)]
        parameter: String,
        /// Interval of the parameter; it must contain the model's value.
        #[arg(long, allow_hyphen_values = true)]
        from: f64,
        #[arg(long, allow_hyphen_values = true)]
        to: f64,
        /// Spacing of the points (default: 1/20 of the interval).
        #[arg(long)]
        step: Option<f64>,
        /// Model parameters as JSON, or @FILE.
        #[arg(long)]
        model: Option<String>,
    },
    /// The model (or robot) nearest to the given one on which a gait
    /// exists at a speed, changing only the parameters set free, within
    /// their bounds; verified by a plain solve on it (JSON on stdout,
    /// progress on stderr). "None within these bounds" is an answer too:
    /// `outcome` is `none` and `reason` names the bound that stopped it.
    Design {
        #[command(flatten)]
        request: RequestArgs,
        /// The parameters the design may change, with their bounds, as
        /// JSON or @FILE: the robot's SI fields with --robot
        /// ({"pitch_inertia_kg_m2": [0.05, 2.16]}; leg_stiffness_n_per_m,
        /// pitch_inertia_kg_m2, com_from_hind_hip_m, swing_frequency_hz,
        /// stiffness_ratio), else model parameters ({"pitch_inertia": [0.5, 2]}).
        #[arg(long)]
        free: String,
        /// How far inside the gait's speed interval the speed must be on
        /// the design (m/s with --robot; default 0: the nearest design).
        #[arg(long)]
        min_margin: Option<f64>,
        /// The gait must exist over the whole speed interval [--speed,
        /// --speed-to] (m/s with --robot), not at one speed.
        #[arg(long, allow_hyphen_values = true)]
        speed_to: Option<f64>,
        /// What to optimise besides the gait existing: the nearest design,
        /// the nearest whose orbit is stable, or the one whose orbit has
        /// the smallest spectral radius.
        #[arg(long, value_enum, default_value_t = ObjectiveArg::Nearest)]
        objective: ObjectiveArg,
    },
    /// Where each gait exists over one or two model parameters: on a grid
    /// of models sampled in them, each gait's apex speed intervals at each
    /// sample, with what ends each interval and how it moves (JSON or CSV
    /// on stdout, progress on stderr; one atlas per sample).
    Map {
        /// The parameters to vary, each [min, max, samples], as JSON or
        /// @FILE: the robot's SI fields with --robot
        /// ({"pitch_inertia_kg_m2": [0.5, 2.16, 8]}; leg_stiffness_n_per_m,
        /// pitch_inertia_kg_m2, com_from_hind_hip_m, swing_frequency_hz,
        /// stiffness_ratio), else model parameters ({"pitch_inertia": [0.5, 2, 8]}).
        /// One or two of them, 2-64 samples each, at most 256 models.
        #[arg(long)]
        over: String,
        /// Model parameters as JSON, or @FILE.
        #[arg(long, conflicts_with = "robot")]
        model: Option<String>,
        /// The robot in SI units as JSON, or @FILE: the axes are its
        /// fields and the speeds in m/s.
        #[arg(long)]
        robot: Option<String>,
        /// Only this gait (PF, BG, ...): its targeted atlas, much quicker.
        #[arg(long)]
        gait: Option<String>,
        /// Highest apex speed of each atlas (m/s with --robot; default the
        /// atlas's default window, 10 in sqrt(g L)).
        #[arg(long, allow_hyphen_values = true)]
        max_speed: Option<f64>,
        /// Output: json (default) or csv (one row per sample, gait and interval).
        #[arg(long, default_value = "json")]
        format: MapFormat,
    },
    /// The atlases of many models around one: a grid over any of its
    /// parameters or a list of points, as one table (JSON or CSV on
    /// stdout, progress on stderr): per model, each gait's apex speed
    /// intervals, the speeds where it is stable, its least spectral radius,
    /// and the bifurcation points' speeds. One atlas per point, at most
    /// 4096 points.
    Sweep {
        /// The base model's parameters as JSON, or @FILE (default: the
        /// reference model).
        #[arg(long)]
        model: Option<String>,
        /// A grid: parameters (by name or symbol) each [min, max, samples],
        /// as JSON or @FILE ({"k": [5, 15, 3], "J": [1, 3, 2]}); every
        /// combination.
        #[arg(long, conflicts_with = "points", required_unless_present = "points")]
        grid: Option<String>,
        /// An explicit list of points, each an object of parameters that
        /// replace the base model's, as JSON or @FILE ([{"k": 7}, {"lb": 0.45}]).
        #[arg(long)]
        points: Option<String>,
        /// Highest apex speed of each atlas (default the atlas's default
        /// window, 10 in sqrt(g L)).
        #[arg(long, allow_hyphen_values = true)]
        max_speed: Option<f64>,
        /// Output: json (default) or csv (one row per point, gait and interval).
        #[arg(long, default_value = "json")]
        format: MapFormat,
    },
    /// Run the HTTP service: the JSON API described in openapi.yaml.
    Serve(crate::api::ServeConfig),
}

/// The output of `gaitd map`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum MapFormat {
    Json,
    Csv,
}

/// The arguments of `gaitd map`.
struct MapArgs<'a> {
    over: &'a str,
    model: Option<&'a str>,
    robot: Option<&'a str>,
    gait: Option<&'a str>,
    max_speed: Option<f64>,
    format: MapFormat,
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
    /// Whether it is a gait of the model (MODEL.md §2), and if not why.
    admissible: bool,
    violation: Option<String>,
    admissibility: gaitd_core::orbit::Admissibility,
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
    let orbit = OrbitVector::from_slice(&input.orbit).map_err(|e| CliError::Input(e.to_string()))?;
    Ok((model, orbit))
}

fn print_json<T: Serialize>(value: &T) -> Result<(), CliError> {
    let text = serde_json::to_string(value).map_err(|e| CliError::Compute(e.to_string()))?;
    println!("{text}");
    Ok(())
}

/// The JSON of a flag given as text or as @FILE; an error names the flag.
fn json_arg(flag: &str, text: &str) -> Result<serde_json::Value, CliError> {
    let text = match text.strip_prefix('@') {
        Some(path) => {
            std::fs::read_to_string(path).map_err(|e| CliError::Input(format!("{flag}: cannot read {path}: {e}")))?
        }
        None => text.to_string(),
    };
    serde_json::from_str(&text).map_err(|e| CliError::Input(format!("{flag}: invalid JSON: {e}")))
}

/// Parses `--model` (JSON, or @FILE) into a validated model.
fn parse_model(arg: Option<&str>) -> Result<Model, CliError> {
    let params = match arg {
        None => ModelParams::default(),
        Some(text) => {
            let value = json_arg("--model", text)?;
            // serde would also take a positional array; only a named object is clear.
            if !value.is_object() {
                return Err(CliError::Input(
                    "--model must be a JSON object of named parameters".into(),
                ));
            }
            serde_json::from_value(value).map_err(|e| CliError::Input(format!("--model: {e}")))?
        }
    };
    params.build().map_err(|e| CliError::Input(e.to_string()))
}

/// Parses `--robot` (JSON, or @FILE); an error names the robot field.
/// `gaitd design`: the request checked, the design computed with a
/// progress bar, and the answer as JSON.
fn design(
    request: &RequestArgs,
    free: &str,
    min_margin: Option<f64>,
    speed_to: Option<f64>,
    objective: gaitd_core::design::Objective,
) -> Result<(), CliError> {
    use gaitd_core::design::{self, DesignRequest};
    let request = request.resolve()?;
    let value = json_arg("--free", free)?;
    let Some(free) = value.as_object() else {
        return Err(CliError::Input("--free must be a JSON object".into()));
    };
    let bounds = match &request.robot {
        Some(robot) => design::free_for_robot(robot, free),
        None => design::free_for_model(free),
    }
    .map_err(|e| CliError::Input(format!("--free: {e}")))?;
    let speed_unit = request.units.map_or(1.0, |u| u.speed);
    let margin = min_margin.unwrap_or(0.0) / speed_unit;
    // A speed interval to cover: its middle, at least half its width inside.
    let (speed, margin) = match speed_to {
        None => (request.speed, margin),
        Some(to) => {
            let to_model = gaitd_core::robot::round_significant(to / speed_unit);
            if !(to_model >= request.speed && to_model <= gaitd_core::atlas::SOLVE_SPEED_RANGE.1) {
                return Err(CliError::Input(format!(
                    "--speed-to {to} must be at least --speed and at most apex speed {} ({:.4} m/s with --robot)",
                    gaitd_core::atlas::SOLVE_SPEED_RANGE.1,
                    gaitd_core::atlas::SOLVE_SPEED_RANGE.1 * speed_unit
                )));
            }
            let (mid, half) = design::covering(request.speed, to_model);
            (mid, margin.max(half))
        }
    };
    let asked = DesignRequest {
        params: request.model.params,
        gait: request.gait,
        speed,
        free: bounds,
        min_margin: margin,
        objective,
    };
    let observer = Bar(progress_bar());
    let outcome = design::design(&asked, &observer).map_err(|e| match e {
        design::DesignError::Request(e) => CliError::Input(e.to_string()),
        other => CliError::Compute(other.to_string()),
    });
    observer.0.finish_and_clear();
    let outcome = outcome?;
    let output = design::report(&outcome, &asked, request.robot.as_ref(), free).map_err(CliError::Compute)?;
    print_json(&output)
}

/// `--objective` of `gaitd design` ([`gaitd_core::design::Objective`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ObjectiveArg {
    /// The nearest design with the gait at the speed.
    Nearest,
    /// The nearest design whose orbit of the gait at the speed is stable.
    Stable,
    /// The design whose orbit has the smallest spectral radius.
    SmallestSpectralRadius,
}

impl From<ObjectiveArg> for gaitd_core::design::Objective {
    fn from(o: ObjectiveArg) -> Self {
        match o {
            ObjectiveArg::Nearest => gaitd_core::design::Objective::Nearest,
            ObjectiveArg::Stable => gaitd_core::design::Objective::Stable,
            ObjectiveArg::SmallestSpectralRadius => gaitd_core::design::Objective::SmallestSpectralRadius,
        }
    }
}

/// `gaitd map`: the request checked, the map computed with a progress
/// bar, and the map as JSON or CSV.
fn map(args: &MapArgs) -> Result<(), CliError> {
    use gaitd_core::map::{self, Base, MapError, MapRequest};
    let value = json_arg("--over", args.over)?;
    let Some(over) = value.as_object() else {
        return Err(CliError::Input("--over must be a JSON object".into()));
    };
    let gait = args
        .gait
        .map(|g| g.parse::<gaitd_core::Gait>())
        .transpose()
        .map_err(|e| CliError::Input(format!("--gait: {e}")))?;
    let (base, axes, speed_unit) = match args.robot {
        Some(text) => {
            let robot = parse_robot(text)?;
            let params = robot
                .to_params()
                .map_err(|e| CliError::Input(format!("--robot: {e}")))?;
            let axes = map::axes_for_robot(over);
            (Base::Robot(robot), axes, robot.units(&params).speed)
        }
        None => {
            let model = parse_model(args.model)?;
            (Base::Model(model.params), map::axes_for_model(over), 1.0)
        }
    };
    let axes = axes.map_err(|e| CliError::Input(format!("--over: {e}")))?;
    let max_speed = args
        .max_speed
        .map_or(gaitd_core::atlas::DEFAULT_MAX_SPEED, |v| v / speed_unit);
    let request = MapRequest {
        base,
        axes,
        max_speed,
        gait,
    };
    // The request's fields as the command line names them.
    let refused = |e: MapError| match &e {
        MapError::Request { field, .. } if field.starts_with("axes") => CliError::Input(format!("--over: {e}")),
        MapError::Request { field, problem } if field == "max_speed" => CliError::Input(match args.robot {
            Some(_) => {
                let (lo, hi) = gaitd_core::atlas::ATLAS_SPEED_RANGE;
                format!(
                    "--max-speed {} m/s is out of range for this robot: must be finite and in ({:.4}, {:.4}] m/s \
                     (apex speed ({lo}, {hi}] in units of sqrt(g L) = {speed_unit:.4} m/s)",
                    args.max_speed.unwrap_or(f64::NAN),
                    lo * speed_unit,
                    hi * speed_unit,
                )
            }
            None => format!("--max-speed: {problem}"),
        }),
        MapError::Request { .. } => CliError::Input(e.to_string()),
        MapError::Cancelled => CliError::Compute(e.to_string()),
    };
    map::check(&request).map_err(refused)?;
    let observer = Bar(progress_bar());
    let computed = map::map(&request, &observer);
    observer.0.finish_and_clear();
    let computed = computed.map_err(refused)?;
    match args.format {
        MapFormat::Json => print_json(&computed),
        MapFormat::Csv => {
            print!("{}", computed.to_csv());
            Ok(())
        }
    }
}

/// `gaitd sweep`: the points built and checked, the atlases computed with
/// a progress bar, and the table as JSON or CSV.
fn sweep(
    model: Option<&str>,
    grid: Option<&str>,
    points: Option<&str>,
    max_speed: Option<f64>,
    format: MapFormat,
) -> Result<(), CliError> {
    use gaitd_core::sweep::{self, SweepError, SweepRequest};
    let base = parse_model(model)?.params;
    let refused = |flag: &'static str| move |e: SweepError| CliError::Input(format!("{flag}: {e}"));
    let models = match (grid, points) {
        (Some(g), _) => {
            let value = json_arg("--grid", g)?;
            let Some(over) = value.as_object() else {
                return Err(CliError::Input(
                    "--grid must be a JSON object of [min, max, samples]".into(),
                ));
            };
            sweep::grid(&base, over).map_err(refused("--grid"))?
        }
        (None, Some(p)) => {
            let value = json_arg("--points", p)?;
            let Some(list) = value.as_array() else {
                return Err(CliError::Input("--points must be a JSON array of objects".into()));
            };
            sweep::list(&base, list).map_err(refused("--points"))?
        }
        (None, None) => return Err(CliError::Input("give --grid or --points".into())),
    };
    let request = SweepRequest {
        points: models,
        max_speed: max_speed.unwrap_or(gaitd_core::atlas::DEFAULT_MAX_SPEED),
    };
    let observer = Bar(progress_bar());
    let computed = sweep::sweep(&request, &observer);
    observer.0.finish_and_clear();
    let computed = computed.map_err(|e| match e {
        SweepError::Request { ref field, .. } if field == "max_speed" => CliError::Input(format!("--max-speed: {e}")),
        SweepError::Request { .. } => CliError::Input(e.to_string()),
        SweepError::Cancelled => CliError::Compute(e.to_string()),
    })?;
    match format {
        MapFormat::Json => print_json(&computed),
        MapFormat::Csv => {
            print!("{}", computed.to_csv());
            Ok(())
        }
    }
}

fn parse_robot(text: &str) -> Result<Robot, CliError> {
    let value = json_arg("--robot", text)?;
    let Some(object) = value.as_object() else {
        return Err(CliError::Input("--robot must be a JSON object".into()));
    };
    Robot::from_json(object).map_err(|e| CliError::Input(format!("--robot: {e}")))
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
struct Bar(indicatif::ProgressBar);

impl Observer for Bar {
    fn progress(&self, progress: &Progress) {
        self.0.set_position((progress.fraction * 1000.0) as u64);
        self.0
            .set_message(format!("{} ({} orbits)", progress.current, progress.orbits));
    }
}

fn progress_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {percent:>3}% {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

fn compute_with_progress(model: &Model, options: &AtlasOptions) -> Result<gaitd_core::atlas::Atlas, CliError> {
    let observer = Bar(progress_bar());
    let atlas = gaitd_core::atlas::compute(model, options, &observer).map_err(|e| CliError::Compute(e.to_string()));
    observer.0.finish_and_clear();
    atlas
}

use gaitd_core::atlas::{speed_within, SOLVE_SPEED_RANGE};

/// Apex speeds `correct` may move an orbit to: any direction, as a
/// backward orbit (psi of a forward one) is as good a guess as any.
const CORRECT_SPEED_RANGE: (f64, f64) = (-20.0, 20.0);

fn check_speed(speed: f64, range: (f64, f64)) -> Result<f64, CliError> {
    let (lo, hi) = range;
    speed_within(speed, range).ok_or_else(|| {
        CliError::Input(format!(
            "--speed {speed} is out of range: must be finite and in [{lo}, {hi}]"
        ))
    })
}

/// Converts `--speed` in m/s into the model's apex speed for a robot
/// whose units are `units`, and checks it.
fn check_speed_m_per_s(speed: f64, units: &gaitd_core::robot::Units) -> Result<f64, CliError> {
    let model_speed = gaitd_core::robot::model_speed(speed, units);
    let (lo, hi) = SOLVE_SPEED_RANGE;
    speed_within(model_speed, SOLVE_SPEED_RANGE).ok_or_else(|| {
        CliError::Input(format!(
            "--speed {speed} m/s is out of range for this robot: must be finite and in [{:.4}, {:.4}] m/s \
             (apex speed [{lo}, {hi}] in units of sqrt(g L) = {:.4} m/s)",
            lo * units.speed,
            hi * units.speed,
            units.speed
        ))
    })
}

/// Says on stderr where an answer came from (`solve`, `trajectory`,
/// `atlas`): nothing computed when it is the cache.
fn report_source(source: Source, cache: Option<&Cache>) {
    if let Some(cache) = cache {
        match source {
            Source::CachedAnswer => eprintln!("answered from the cache {} (nothing computed)", cache.path().display()),
            Source::CachedAtlas => eprintln!("solved on the atlas cached in {}", cache.path().display()),
            Source::Computed => {}
        }
    }
}

/// Runs a parsed command.
pub fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Residual => {
            let (model, orbit) = read_input()?;
            let (record, admissibility) = gaitd_core::orbit::admissible::evaluate(&model, orbit.as_array())
                .map_err(|e| CliError::Compute(e.to_string()))?;
            print_json(&ResidualOutput {
                max_abs_residual: max_abs(&record.residual),
                residual: record.residual.to_vec(),
                admissible: admissibility.is_admissible(),
                violation: admissibility.violation().map(|c| c.to_string()),
                admissibility,
            })
        }
        Command::Atlas {
            model,
            max_speed,
            cache,
        } => {
            let model = parse_model(model.as_deref())?;
            let options = AtlasOptions {
                max_speed,
                ..AtlasOptions::default()
            };
            options
                .validate()
                .map_err(|e| CliError::Input(format!("--max-speed: {e}")))?;
            let cache = Cache::open(&cache)?;
            let model_id = cache.as_ref().map(|c| c.model(&model.params)).transpose()?;
            let cached = match (&cache, &model_id) {
                (Some(c), Some(id)) => c.atlas(id)?.filter(|a| a.covers(max_speed)),
                _ => None,
            };
            let atlas = match cached {
                Some(atlas) => {
                    report_source(Source::CachedAtlas, cache.as_ref());
                    atlas
                }
                None => {
                    let atlas = compute_with_progress(&model, &options)?;
                    if let (Some(c), Some(id)) = (&cache, &model_id) {
                        c.keep_atlas(id, &atlas)?;
                    }
                    atlas
                }
            };
            // Every orbit with the symmetries it has (leg permutations, and
            // whether its time-reversed image is an orbit of the model).
            let mut value = serde_json::to_value(&atlas).map_err(|e| CliError::Compute(e.to_string()))?;
            // Which gait at which speeds, over all branches.
            value["gaits"] = serde_json::json!(atlas.gait_intervals());
            for (branch, json) in atlas
                .branches
                .iter()
                .zip(value["branches"].as_array_mut().into_iter().flatten())
            {
                // Where the branch turns back in speed (a gait "ends" there).
                json["speed_folds"] = serde_json::json!(branch.speed_folds());
                for (orbit, json) in branch
                    .orbits
                    .iter()
                    .zip(json["orbits"].as_array_mut().into_iter().flatten())
                {
                    json["symmetries"] = serde_json::json!(gaitd_core::gait::symmetries(&model, &orbit.orbit));
                }
            }
            print_json(&value)
        }
        Command::Solve { request, cache } => {
            let request = request.resolve()?;
            let cache = Cache::open(&cache)?;
            let answer = answer::answer(&request, cache.as_ref())?;
            report_source(answer.source, cache.as_ref());
            let (model, units, gait) = (&request.model, request.units, request.gait);
            // Every orbit of the gait at the speed, most stable first; the
            // first one's fields also at the top level.
            let one = |solution: &answer::Answered| {
                let mut json = gaitd_core::robot::orbit_report(&solution.orbit, Some(model), units);
                // The gait asked for (a located gait switch counts as both
                // gaits it separates).
                json["gait"] = serde_json::json!(gait);
                json["branch"] = serde_json::json!(solution.branch);
                json["orbit_id"] = serde_json::json!(solution.id);
                json
            };
            let all: Vec<serde_json::Value> = answer.orbits.iter().map(one).collect();
            let Some(first) = all.first() else {
                return Err(CliError::Compute("the answer has no orbit".into()));
            };
            let mut output = first.clone();
            output["source"] = serde_json::json!(answer.source);
            output["cache"] = serde_json::json!(cache.as_ref().map(|c| c.path()));
            output["robot"] = serde_json::json!(request.robot);
            output["parameters_used"] = serde_json::json!(model.params);
            output["orbits"] = serde_json::Value::Array(all);
            print_json(&output)
        }
        Command::Design {
            request,
            free,
            min_margin,
            speed_to,
            objective,
        } => design(&request, &free, min_margin, speed_to, objective.into()),
        Command::Map {
            over,
            model,
            robot,
            gait,
            max_speed,
            format,
        } => map(&MapArgs {
            over: &over,
            model: model.as_deref(),
            robot: robot.as_deref(),
            gait: gait.as_deref(),
            max_speed,
            format,
        }),
        Command::Sweep {
            model,
            grid,
            points,
            max_speed,
            format,
        } => sweep(model.as_deref(), grid.as_deref(), points.as_deref(), max_speed, format),
        Command::Locus {
            point,
            parameter,
            from,
            to,
            step,
            model,
        } => {
            let parameter: gaitd_core::locus::Parameter = parameter
                .parse()
                .map_err(|e| CliError::Input(format!("--parameter: {e}")))?;
            let model = parse_model(model.as_deref())?;
            let request = gaitd_core::locus::LocusRequest {
                label: point,
                parameter,
                from,
                to,
                step,
            };
            gaitd_core::locus::check_request(&model, &request).map_err(|e| CliError::Input(e.to_string()))?;
            let atlas = compute_with_progress(&model, &AtlasOptions::default())?;
            let observer = Bar(progress_bar());
            let loci = gaitd_core::locus::follow(&model, &atlas, &request, &observer);
            observer.0.finish_and_clear();
            let loci = loci.map_err(|e| match e {
                gaitd_core::locus::LocusError::Cancelled => CliError::Compute(e.to_string()),
                other => CliError::Input(other.to_string()),
            })?;
            print_json(&serde_json::json!({ "parameters_used": model.params, "loci": loci }))
        }
        Command::Trajectory(args) => trajectory::run(&args),
        Command::Serve(config) => {
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()
                .map_err(|e| CliError::Compute(format!("cannot start the async runtime: {e}")))?;
            let served = runtime.block_on(crate::api::serve(config));
            // A computation that ignores cancellation must not keep the
            // process alive; its job stays in the table and is re-run at
            // the next start.
            runtime.shutdown_timeout(std::time::Duration::from_secs(1));
            served.map_err(|e| CliError::Compute(format!("{e:#}")))
        }
        Command::Correct { speed } => {
            let speed = speed.map(|v| check_speed(v, CORRECT_SPEED_RANGE)).transpose()?;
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
            let (_, end) = residual_with(&model, &corrector.solver, out.orbit.as_array(), &mut Default::default())
                .map_err(|e| CliError::Compute(e.to_string()))?;
            print_json(&CorrectOutput {
                orbit: out.orbit.as_array().to_vec(),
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
