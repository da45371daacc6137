//! Design sweeps (issue #17, item 3): the atlases of many models around a
//! base model, a grid over any of its parameters or an explicit list of
//! points, summarised as one table: per model, each gait's apex speed
//! intervals, the speeds where its orbits are stable, its least spectral
//! radius, and the speeds of the atlas's bifurcation points.
//!
//! One atlas per point, computed in order, each with the sweep's progress
//! and cancellation; a point whose model is invalid or whose atlas fails
//! keeps its error and the sweep goes on. [`Sweep::to_csv`] gives one row
//! per (point, gait, interval). `gaitd sweep` runs it locally.

use serde::{Deserialize, Serialize};

use crate::atlas::{self, Atlas, AtlasOptions};
use crate::gait::{counts_as, Gait};
use crate::locus::Parameter;
use crate::map::{axes_for_model, MapError};
use crate::model::ModelParams;
use crate::observe::{Observer, Stage};

/// Most points one sweep computes.
pub const MAX_POINTS: usize = 4096;

/// What to sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRequest {
    /// The models, each a full set of parameters ([`grid`] or [`list`]
    /// builds them around a base model).
    pub points: Vec<ModelParams>,
    /// The highest apex speed of each atlas (model units, as
    /// [`AtlasOptions::max_speed`]).
    pub max_speed: f64,
}

/// Why a sweep could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// The request is refused: the field at fault and what is allowed.
    #[error("`{field}` {problem}")]
    Request {
        /// The field at fault (`grid.pitch_inertia`, `points[3].k`, `max_speed`, ...).
        field: String,
        /// What is wrong with it, and what is allowed.
        problem: String,
    },
    /// The observer asked to stop.
    #[error("the sweep was cancelled")]
    Cancelled,
}

fn refuse(field: impl Into<String>, problem: impl Into<String>) -> SweepError {
    SweepError::Request {
        field: field.into(),
        problem: problem.into(),
    }
}

/// The models of a grid around `base`: each named parameter (by name or
/// symbol) `[min, max, samples]`, `1 <= samples`, `min <= max` (one sample:
/// `min`), every combination, at most [`MAX_POINTS`]; the first parameter
/// (in name order) varies slowest.
pub fn grid(
    base: &ModelParams,
    over: &serde_json::Map<String, serde_json::Value>,
) -> Result<Vec<ModelParams>, SweepError> {
    let axes = axes_for_model(over).map_err(|e| match e {
        MapError::Request { field, problem } => refuse(field.replacen("axes", "grid", 1), problem),
        other => refuse("grid", other.to_string()),
    })?;
    if axes.is_empty() {
        return Err(refuse(
            "grid",
            "names no parameter: give {\"name\": [min, max, samples], ...}",
        ));
    }
    let mut total: usize = 1;
    for (i, (a, name)) in axes.iter().zip(over.keys()).enumerate() {
        let field = format!("grid.{name}");
        if axes[..i].iter().any(|b| b.parameter == a.parameter) {
            return Err(refuse(field, format!("names {} a second time", a.parameter.name())));
        }
        if !(a.min.is_finite() && a.max.is_finite() && a.min <= a.max) {
            return Err(refuse(
                field,
                format!("= [{}, {}, ..] must have finite min <= max", a.min, a.max),
            ));
        }
        if a.samples == 0 || (a.samples > 1 && a.min == a.max) {
            return Err(refuse(
                field,
                format!("has {} samples: at least 1, and 1 where min = max", a.samples),
            ));
        }
        total = total.saturating_mul(a.samples);
        if total > MAX_POINTS {
            return Err(refuse(
                "grid",
                format!("has more than {MAX_POINTS} points (the product of the samples)"),
            ));
        }
    }
    let mut points = vec![*base];
    for a in &axes {
        let values = if a.samples == 1 { vec![a.min] } else { a.values() };
        points = points
            .iter()
            .flat_map(|p| values.iter().map(move |&v| a.parameter.set(p, v)))
            .collect();
    }
    check_points(&points, |i| format!("grid (point {i})"))?;
    Ok(points)
}

/// The models of an explicit list around `base`: each point an object of
/// parameters (by name or symbol) that replace the base's, at most
/// [`MAX_POINTS`].
pub fn list(base: &ModelParams, points: &[serde_json::Value]) -> Result<Vec<ModelParams>, SweepError> {
    if points.is_empty() || points.len() > MAX_POINTS {
        return Err(refuse(
            "points",
            format!("has {} points: 1 to {MAX_POINTS}", points.len()),
        ));
    }
    let mut out = Vec::with_capacity(points.len());
    for (i, point) in points.iter().enumerate() {
        let Some(fields) = point.as_object() else {
            return Err(refuse(format!("points[{i}]"), "is not an object of model parameters"));
        };
        let mut p = *base;
        for (name, value) in fields {
            let field = format!("points[{i}].{name}");
            let parameter: Parameter = name
                .parse()
                .map_err(|e: String| refuse(&field, format!("is not a model parameter: {e}")))?;
            let Some(v) = value.as_f64() else {
                return Err(refuse(field, format!("= {value} is not a number")));
            };
            p = parameter.set(&p, v);
        }
        out.push(p);
    }
    check_points(&out, |i| format!("points[{i}]"))?;
    Ok(out)
}

/// Every point is a valid model.
fn check_points(points: &[ModelParams], name: impl Fn(usize) -> String) -> Result<(), SweepError> {
    for (i, p) in points.iter().enumerate() {
        if let Err(e) = p.build() {
            return Err(refuse(format!("{}.{}", name(i), e.field), e.to_string()));
        }
    }
    Ok(())
}

/// One gait on one point's model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaitSummary {
    /// The gait.
    pub gait: Gait,
    /// Its apex speed intervals ([`Atlas::intervals`]).
    pub intervals: Vec<(f64, f64)>,
    /// The apex speeds where its orbits are stable: each run of
    /// consecutive stable orbits of a branch inside the atlas's window,
    /// from its slowest to its fastest, overlapping runs merged.
    pub stable: Vec<(f64, f64)>,
    /// The smallest spectral radius of its orbits.
    pub least_spectral_radius: Option<f64>,
}

/// One point of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// The point's model.
    pub params: ModelParams,
    /// Every gait the atlas has, in [`Gait::ALL`] order.
    pub gaits: Vec<GaitSummary>,
    /// Each bifurcation point of the atlas: its label and apex speed.
    pub bifurcations: Vec<(String, f64)>,
    /// Why this point has no atlas.
    pub error: Option<String>,
}

impl SweepRow {
    /// The row of `params` from its model's atlas.
    pub fn of(params: &ModelParams, atlas: &Atlas) -> SweepRow {
        SweepRow {
            params: *params,
            gaits: Gait::ALL.iter().filter_map(|&g| summary(atlas, g)).collect(),
            bifurcations: atlas.bifurcations.iter().map(|b| (b.label.clone(), b.speed)).collect(),
            error: None,
        }
    }

    /// The row of a point with no atlas, and why.
    pub fn failed(params: &ModelParams, error: impl Into<String>) -> SweepRow {
        SweepRow {
            params: *params,
            gaits: Vec::new(),
            bifurcations: Vec::new(),
            error: Some(error.into()),
        }
    }
}

/// A sweep's table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The speed window of every atlas, `(0, max_speed)`.
    pub max_speed: f64,
    /// One row per point, in the request's order.
    pub rows: Vec<SweepRow>,
}

/// Merges overlapping intervals (sorted by their start).
fn merged(mut runs: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    runs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (a, b) in runs {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

/// The summary of `gait` on `atlas` (`None` where it has no interval).
pub fn summary(atlas: &Atlas, gait: Gait) -> Option<GaitSummary> {
    let intervals = atlas.intervals(gait);
    if intervals.is_empty() {
        return None;
    }
    let mut runs = Vec::new();
    let mut least: Option<f64> = None;
    for branch in &atlas.branches {
        let mut run: Option<(f64, f64)> = None;
        // A daughter's first orbit is its bifurcation point, on the
        // mother branch (as in [`Atlas::intervals`]).
        let own = usize::from(branch.from_bifurcation.is_some());
        for o in &branch.orbits[own.min(branch.orbits.len())..] {
            let inside = atlas.window.0 <= o.speed && o.speed <= atlas.window.1;
            if !inside || !counts_as(o.gait, o.orbit.pitch_rate(), gait) {
                runs.extend(run.take());
                continue;
            }
            if let Some(r) = o.spectral_radius {
                least = Some(least.map_or(r, |l: f64| l.min(r)));
            }
            if o.stable {
                run = Some(run.map_or((o.speed, o.speed), |(a, b)| (a.min(o.speed), b.max(o.speed))));
            } else {
                runs.extend(run.take());
            }
        }
        runs.extend(run);
    }
    Some(GaitSummary {
        gait,
        intervals,
        stable: merged(runs),
        least_spectral_radius: least,
    })
}

/// The sweep (module doc).
pub fn sweep(request: &SweepRequest, observer: &dyn Observer) -> Result<Sweep, SweepError> {
    let n = request.points.len();
    if n == 0 || n > MAX_POINTS {
        return Err(refuse("points", format!("has {n} points: 1 to {MAX_POINTS}")));
    }
    let max_speed = atlas::speed_within(request.max_speed, atlas::ATLAS_SPEED_RANGE).ok_or_else(|| {
        refuse(
            "max_speed",
            format!(
                "= {} must be in [{}, {}]",
                request.max_speed,
                atlas::ATLAS_SPEED_RANGE.0,
                atlas::ATLAS_SPEED_RANGE.1
            ),
        )
    })?;
    let mut rows = Vec::with_capacity(n);
    for (i, params) in request.points.iter().enumerate() {
        if observer.cancelled() {
            return Err(SweepError::Cancelled);
        }
        let stage = Stage {
            whole: observer,
            span: (i as f64 / n as f64, (i + 1) as f64 / n as f64),
            prefix: "sweep: ",
        };
        let failed = |error: String| SweepRow::failed(params, error);
        let row = match params.build() {
            Err(e) => failed(e.to_string()),
            Ok(model) => {
                let options = AtlasOptions {
                    max_speed,
                    ..AtlasOptions::default()
                };
                match atlas::compute(&model, &options, &stage) {
                    Err(atlas::AtlasError::Cancelled) => return Err(SweepError::Cancelled),
                    Err(e) => failed(format!("the atlas failed: {e}")),
                    Ok(a) => SweepRow::of(params, &a),
                }
            }
        };
        rows.push(row);
    }
    Ok(Sweep { max_speed, rows })
}

impl Sweep {
    /// The table as CSV: one row per (point, gait, interval), with the
    /// point's index and its six parameters, the interval, the stable
    /// speeds inside it (`lo-hi` runs joined by `;`), the gait's least
    /// spectral radius and the atlas's bifurcation points (`label:speed`
    /// joined by `;`); a point with no gait has one row with the gait
    /// empty, and its error if it failed.
    pub fn to_csv(&self) -> String {
        csv_of(self.rows.iter().enumerate())
    }
}

/// [`Sweep::to_csv`] of some of a sweep's rows, each with its point's
/// position in the sweep (a table of the points finished so far).
pub fn csv_of<'a>(rows: impl IntoIterator<Item = (usize, &'a SweepRow)>) -> String {
    let mut out = String::from(
        "point,k,ks,J,l,lb,kr,gait,speed_lo,speed_hi,stable_speeds,least_spectral_radius,bifurcations,error\n",
    );
    for (i, row) in rows {
        let p = &row.params;
        let head = format!(
            "{i},{},{},{},{},{},{}",
            p.leg_stiffness, p.swing_stiffness, p.pitch_inertia, p.leg_length, p.com_from_hind_hip, p.stiffness_ratio
        );
        let bifurcations: Vec<String> = row.bifurcations.iter().map(|(l, v)| format!("{l}:{v}")).collect();
        let bifurcations = bifurcations.join(";");
        let error = row.error.as_deref().map(csv_text).unwrap_or_default();
        if row.gaits.is_empty() {
            out.push_str(&format!("{head},,,,,,{bifurcations},{error}\n"));
        }
        for g in &row.gaits {
            for &(lo, hi) in &g.intervals {
                let stable: Vec<String> = g
                    .stable
                    .iter()
                    .filter(|(a, b)| *b >= lo && *a <= hi)
                    .map(|(a, b)| format!("{}-{}", a.max(lo), b.min(hi)))
                    .collect();
                let least = g.least_spectral_radius.map(|r| r.to_string()).unwrap_or_default();
                out.push_str(&format!(
                    "{head},{},{lo},{hi},{},{least},{bifurcations},{error}\n",
                    g.gait.name(),
                    stable.join(";")
                ));
            }
        }
    }
    out
}

/// A text field of a CSV row, quoted.
fn csv_text(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_is_every_combination_and_refusals_name_the_field() {
        let base = ModelParams::default();
        let over = serde_json::json!({"k": [5.0, 15.0, 3], "J": [1.0, 3.0, 2]});
        let points = grid(&base, over.as_object().unwrap()).unwrap();
        assert_eq!(points.len(), 6);
        // Name order: "J" before "k"; J varies slowest.
        assert_eq!(points[0].pitch_inertia, 1.0);
        assert_eq!(points[0].leg_stiffness, 5.0);
        assert_eq!(points[2].leg_stiffness, 15.0);
        assert_eq!(points[3].pitch_inertia, 3.0);
        assert!(points.iter().all(|p| p.swing_stiffness == base.swing_stiffness));
        let one = serde_json::json!({"ks": [12.0, 12.0, 1]});
        assert_eq!(grid(&base, one.as_object().unwrap()).unwrap()[0].swing_stiffness, 12.0);
        for (bad, field) in [
            (serde_json::json!({"colour": [1, 2, 2]}), "grid.colour"),
            (serde_json::json!({"k": [5, 15]}), "grid.k"),
            (serde_json::json!({"k": [15, 5, 3]}), "grid.k"),
            (serde_json::json!({"k": [5, 15, 0]}), "grid.k"),
            (
                serde_json::json!({"k": [5, 15, 2], "leg_stiffness": [5, 15, 2]}),
                "grid.leg_stiffness",
            ),
            (serde_json::json!({"k": [-5, 15, 3]}), "grid (point 0).leg_stiffness"),
            (serde_json::json!({"k": [5, 15, 100], "J": [1, 2, 100]}), "grid"),
            (serde_json::json!({}), "grid"),
        ] {
            match grid(&base, bad.as_object().unwrap()) {
                Err(SweepError::Request { field: f, .. }) => assert_eq!(f, field, "{bad}"),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_list_replaces_the_base_s_parameters_and_refusals_name_the_point() {
        let base = ModelParams::default();
        let points = list(
            &base,
            &[serde_json::json!({"k": 7}), serde_json::json!({"lb": 0.45, "J": 1.5})],
        )
        .unwrap();
        assert_eq!(points[0].leg_stiffness, 7.0);
        assert_eq!(points[1].com_from_hind_hip, 0.45);
        assert_eq!(points[1].pitch_inertia, 1.5);
        assert_eq!(points[1].leg_stiffness, base.leg_stiffness);
        for (bad, field) in [
            (vec![serde_json::json!(3)], "points[0]"),
            (
                vec![serde_json::json!({}), serde_json::json!({"zz": 1})],
                "points[1].zz",
            ),
            (vec![serde_json::json!({"k": "a"})], "points[0].k"),
            (vec![serde_json::json!({"k": -1})], "points[0].leg_stiffness"),
            (vec![], "points"),
        ] {
            match list(&base, &bad) {
                Err(SweepError::Request { field: f, .. }) => assert_eq!(f, field, "{bad:?}"),
                other => panic!("{bad:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn stable_runs_merge_where_they_overlap() {
        assert_eq!(
            merged(vec![(2.0, 3.0), (0.5, 1.0), (0.8, 1.5)]),
            vec![(0.5, 1.5), (2.0, 3.0)]
        );
    }
}
