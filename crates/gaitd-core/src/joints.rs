//! Joint space for a real leg: a SLIP leg (an angle and a length) mapped to
//! the hip and knee of a two-link leg (thigh and shank), with a swing-foot
//! clearance profile.
//!
//! This module owns:
//! - [`LegGeometry`]: thigh and shank lengths, the knee direction
//!   ([`KneeDirection`]) and the swing-foot clearance `h`, with their
//!   limits ([`LegGeometry::validate`], [`GeometryError`]);
//! - [`inverse_kinematics`]: hip and knee angles, velocities and
//!   accelerations of a leg of given length and angle (and their first and
//!   second derivatives), in closed form ([`JointAngles`]); and
//!   [`forward_kinematics`], its inverse, for checks;
//! - [`swing_retraction`]: the clearance profile, how much a swing leg is
//!   shortened so that its foot stays above the ground ([`Retraction`]);
//! - [`map_leg`]: both together for one sampled SLIP leg ([`SlipLeg`] to
//!   [`JointSample`]), and the error of a leg that cannot reach
//!   ([`JointError`], naming the time and the leg).
//!
//! It knows nothing of orbits or sampling: [`crate::trajectory`] feeds it
//! the sampled legs (`joint` columns of a trajectory). Every function works
//! in any consistent units; the trajectory calls them in model units
//! (lengths in `l0`, time in `sqrt(l0/g)`) and scales the results.
//!
//! # Conventions
//!
//! Angles are counter-clockwise, seen with the robot moving to the right
//! (`x` forward, `y` up): the leg angle `alpha` (relative to the torso)
//! and `theta = alpha + phi` (from the vertical) are 0 for a leg pointing
//! straight down and positive with the foot ahead of the hip. The unit
//! vector at angle `q` is `u(q) = (sin q, -cos q)`.
//! - The **hip angle** `q_h` is the thigh's angle relative to the torso,
//!   measured like `alpha` (0: thigh straight down in the torso frame).
//! - The **knee angle** `q_k` is the shank's angle relative to the thigh,
//!   counter-clockwise (0: straight leg).
//!
//! So, in the torso frame, the knee is at `thigh u(q_h)` from the hip and
//! the foot at `thigh u(q_h) + shank u(q_h + q_k)`; in the world frame both
//! are rotated by the pitch `phi` ([`forward_kinematics`]).
//!
//! # Two-link inverse kinematics
//!
//! With thigh `a`, shank `b` and the hip-foot distance `L` (the leg length),
//! the triangle hip-knee-foot has sides `a`, `b`, `L`. By the law of cosines
//! at the knee (interior angle `pi - gamma`, where `gamma = |q_k|` is the
//! bend): `L^2 = a^2 + b^2 - 2ab cos(pi - gamma) = a^2 + b^2 + 2ab cos gamma`,
//! so `cos gamma = (L^2 - a^2 - b^2) / (2ab)`. At the hip, the angle `beta`
//! between the thigh and the hip-foot line has
//! `cos beta = (a^2 + L^2 - b^2) / (2aL)`, and by the law of sines
//! `sin beta = b sin gamma / L`. With
//! `(1 - cos gamma)(1 + cos gamma) = ((a+b)^2 - L^2)(L^2 - (a-b)^2) / (2ab)^2`
//! the sine is computed without cancellation,
//! `sin gamma = sqrt(((a+b)^2 - L^2)(L^2 - (a-b)^2)) / (2ab)`, and both
//! angles by `atan2`. The triangle exists for `|a - b| <= L <= a + b`;
//! at either end the leg is singular (straight or folded: `sin gamma = 0`,
//! the joint rates below are infinite), so a leg is *reachable* only
//! strictly inside, `|a - b| < L < a + b`.
//!
//! The thigh is turned away from the hip-foot line by `beta`, to the side
//! the knee points to, and the shank comes back by `gamma`:
//! - knee **backward** (the knee behind the hip-foot line, as on most
//!   quadrupeds): `q_h = alpha - beta`, `q_k = +gamma`;
//! - knee **forward** (the knee ahead of it): `q_h = alpha + beta`,
//!   `q_k = -gamma`.
//!
//! Writing `s = +1` (backward) or `-1` (forward): `q_h = alpha - s beta(L)`,
//! `q_k = s gamma(L)`. Their rates follow by the chain rule from those of
//! `alpha` and `L`:
//! - `gamma_L = d gamma / dL = -L / (ab sin gamma)` (from
//!   `-sin gamma dgamma = L dL / (ab)`), and
//!   `gamma_LL = -1 / (ab sin gamma) - L^2 cos gamma / (ab sin gamma)^2 / sin gamma`;
//! - with `D(L) = cos beta`, `D_L = (L^2 - a^2 + b^2) / (2aL^2)`,
//!   `D_LL = (a^2 - b^2) / (aL^3)`: `beta_L = -D_L / sin beta` and
//!   `beta_LL = -D_LL / sin beta - D_L^2 cos beta / sin^3 beta`;
//! - `dq_k = s gamma_L dL`, `ddq_k = s (gamma_LL dL^2 + gamma_L ddL)`;
//! - `dq_h = dalpha - s beta_L dL`,
//!   `ddq_h = ddalpha - s (beta_LL dL^2 + beta_L ddL)`.
//!
//! # Swing-foot clearance
//!
//! A SLIP swing leg keeps its rest length `l`, so its foot, at height
//! `f = y_h - l cos theta` (hip height `y_h`), goes below the ground where
//! the hip is low (MODEL.md §2: the published orbits reach `-0.25 l`). A
//! real leg must not: in swing the joint-space leg keeps the SLIP leg's
//! angle and is shortened by a retraction `r >= 0` to the length
//! `L = l - r`, which lifts the foot by `r cos theta`. Stance legs are never
//! changed, so the contact schedule, the stance feet and the forces stay
//! those of the orbit.
//!
//! Over a swing (liftoff at swing phase `sigma = 0`, the next touchdown at
//! `sigma = 1`, `sigma` linear in time) the foot is kept at or above the
//! target height `H(sigma) = h ramp(sigma)` ([`target_height`]), where `h`
//! is the clearance ([`LegGeometry::clearance`]) and `ramp` rises from 0
//! at liftoff to 1 over the first [`RAMP_FRACTION`] `rho` of the swing and
//! falls back to 0 at touchdown over the last, with the quintic smoothstep
//! `S(u) = 10u^3 - 15u^4 + 6u^5`:
//! `ramp(sigma) = S(min(1, sigma / rho, (1 - sigma) / rho))`.
//! So the foot is at least `h` above the ground over the middle of the
//! swing (`rho <= sigma <= 1 - rho`) and above it everywhere in swing
//! (for `h > 0`).
//!
//! The retraction has the same shape, with one amplitude `R >= 0` per leg
//! (the same in every stride: the orbit is periodic):
//!
//! `r(t) = R ramp(sigma(t))`, `dr = R ramp'(sigma) dsigma`,
//! `ddr = R ramp''(sigma) dsigma^2`.
//!
//! `R` is the least amplitude that keeps the foot at or above the target:
//! the foot height is `f + R ramp cos theta >= h ramp`, so
//! `R = max(0, sup over the swing of (h ramp - f) / (ramp cos theta))`
//! ([`retraction_amplitude`]: a search over 2048 swing phases, each local
//! maximum refined by golden sections to `1e-12` in `sigma`). Since `ramp`
//! vanishes at both ends with its first two derivatives, the joint-space
//! leg is the SLIP leg at liftoff and touchdown with the same first and
//! second derivatives: touchdown and liftoff happen at the orbit's times
//! and places, and the joint trajectories are as smooth as the orbit's (C2
//! in swing). A swing leg at or above the horizontal (`cos theta <= 0`)
//! cannot lift its foot by shortening: if its foot is below the target
//! there, the swing is an error ([`JointErrorKind::CannotClear`]).
//!
//! A leg whose length (retracted or in stance) leaves `(|a - b|, a + b)` is
//! an error naming the first such sample's time and leg
//! ([`JointErrorKind::Unreachable`]).

use serde::Serialize;

use crate::model::Leg;

/// The default clearance, as a fraction of the rest leg length.
pub const DEFAULT_CLEARANCE_FRACTION: f64 = 0.05;
/// The largest clearance, as a fraction of the rest leg length.
pub const MAX_CLEARANCE_FRACTION: f64 = 0.5;
/// The longest thigh or shank, as a multiple of the rest leg length.
pub const MAX_SEGMENT_FRACTION: f64 = 10.0;
/// The fraction of the swing, at each end, over which the target foot
/// height and the retraction ramp between 0 and their full value (`rho`).
pub const RAMP_FRACTION: f64 = 0.25;
/// The swing phases searched for the retraction amplitude.
const SEARCH_POINTS: usize = 2048;

/// Which way the knee points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KneeDirection {
    /// The knee ahead of the hip-foot line (in the direction of travel):
    /// `q_h = alpha + beta`, `q_k = -gamma <= 0`.
    Forward,
    /// The knee behind the hip-foot line, as on most quadrupeds:
    /// `q_h = alpha - beta`, `q_k = +gamma >= 0`. The default.
    #[default]
    Backward,
}

impl KneeDirection {
    /// Both directions, for messages and parsers.
    pub const ALL: [KneeDirection; 2] = [KneeDirection::Forward, KneeDirection::Backward];

    /// Its name: `forward` or `backward`.
    pub fn name(self) -> &'static str {
        match self {
            KneeDirection::Forward => "forward",
            KneeDirection::Backward => "backward",
        }
    }

    /// The direction called `name`.
    pub fn from_name(name: &str) -> Option<KneeDirection> {
        KneeDirection::ALL.into_iter().find(|k| k.name() == name)
    }

    /// `s` of the module documentation: +1 backward, -1 forward.
    fn sign(self) -> f64 {
        match self {
            KneeDirection::Forward => -1.0,
            KneeDirection::Backward => 1.0,
        }
    }
}

/// The two links of a real leg and its swing clearance, in the units of
/// the legs they are applied to (model units `l0` in a trajectory).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LegGeometry {
    /// Hip to knee.
    pub thigh: f64,
    /// Knee to foot.
    pub shank: f64,
    /// Which way the knee points.
    pub knee: KneeDirection,
    /// The swing foot's height above the ground over the middle of a
    /// swing, `h` (module documentation).
    pub clearance: f64,
}

/// A [`LegGeometry`] field (or rule) that a [`GeometryError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GeometryField {
    /// [`LegGeometry::thigh`].
    Thigh,
    /// [`LegGeometry::shank`].
    Shank,
    /// [`LegGeometry::clearance`].
    Clearance,
    /// `thigh + shank`, which must exceed the rest leg length (every swing
    /// leg has it at liftoff and touchdown).
    Reach,
}

impl GeometryField {
    /// Its name: `thigh`, `shank`, `clearance` or `thigh + shank`.
    pub fn name(self) -> &'static str {
        match self {
            GeometryField::Thigh => "thigh",
            GeometryField::Shank => "shank",
            GeometryField::Clearance => "clearance",
            GeometryField::Reach => "thigh + shank",
        }
    }

    /// The input an error about it is charged to: `thigh`, `shank` or
    /// `clearance`; the reach rule (`thigh + shank` too short) is charged
    /// to the shank.
    pub fn input(self) -> &'static str {
        match self {
            GeometryField::Thigh => "thigh",
            GeometryField::Shank | GeometryField::Reach => "shank",
            GeometryField::Clearance => "clearance",
        }
    }
}

/// A rejected [`LegGeometry`]: the field, its value and the allowed
/// interval (in the geometry's units; `min`/`max` open or closed as the
/// flags say).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("leg geometry `{}` = {value} is out of range: must be {}", field.name(), self.allowed(1.0))]
pub struct GeometryError {
    /// The field.
    pub field: GeometryField,
    /// The rejected value.
    pub value: f64,
    /// The lower bound.
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    /// The upper bound (infinite: none).
    pub max: f64,
    /// Whether `max` itself is allowed.
    pub max_inclusive: bool,
}

impl GeometryError {
    /// The allowed interval in words, its bounds multiplied by `scale`
    /// (e.g. metres per model unit): `finite and in (0, 10]`,
    /// `finite and above 1`.
    pub fn allowed(&self, scale: f64) -> String {
        let (min, max) = (self.min * scale, self.max * scale);
        if self.max.is_infinite() {
            let word = if self.min_inclusive { "at least" } else { "above" };
            format!("finite and {word} {min}")
        } else {
            let open = if self.min_inclusive { '[' } else { '(' };
            let close = if self.max_inclusive { ']' } else { ')' };
            format!("finite and in {open}{min}, {max}{close}")
        }
    }
}

impl LegGeometry {
    /// A geometry with the default clearance, [`DEFAULT_CLEARANCE_FRACTION`]
    /// of `rest_length` (not validated: see [`validate`](Self::validate)).
    pub fn new(thigh: f64, shank: f64, knee: KneeDirection, rest_length: f64) -> Self {
        LegGeometry {
            thigh,
            shank,
            knee,
            clearance: DEFAULT_CLEARANCE_FRACTION * rest_length,
        }
    }

    /// The geometry from lengths given in units of `unit` model lengths
    /// (metres per l0 for a robot, 1 in model units), the clearance
    /// defaulting to [`DEFAULT_CLEARANCE_FRACTION`] of `rest_length`,
    /// validated ([`validate`](Self::validate)); the error's value and
    /// bounds are in model units (times `unit` in the caller's).
    pub fn from_lengths(
        thigh: f64,
        shank: f64,
        knee: KneeDirection,
        clearance: Option<f64>,
        unit: f64,
        rest_length: f64,
    ) -> Result<Self, GeometryError> {
        let geometry = LegGeometry {
            thigh: thigh / unit,
            shank: shank / unit,
            knee,
            clearance: clearance
                .map(|c| c / unit)
                .unwrap_or(DEFAULT_CLEARANCE_FRACTION * rest_length),
        };
        geometry.validate(rest_length)?;
        Ok(geometry)
    }

    /// Checks the geometry for legs of rest length `rest_length` (> 0):
    /// `thigh` and `shank` finite and in `(0, MAX_SEGMENT_FRACTION l]`,
    /// `clearance` finite and in `[0, MAX_CLEARANCE_FRACTION l]`, and
    /// `thigh + shank > l` (a swing leg is `l` long at liftoff and
    /// touchdown, and a straight knee is singular). Whether `|thigh -
    /// shank|` stays below every leg length is known only along a
    /// trajectory ([`JointErrorKind::Unreachable`]).
    pub fn validate(&self, rest_length: f64) -> Result<(), GeometryError> {
        let segment = |field, value: f64| {
            let max = MAX_SEGMENT_FRACTION * rest_length;
            if value.is_finite() && value > 0.0 && value <= max {
                Ok(())
            } else {
                Err(GeometryError {
                    field,
                    value,
                    min: 0.0,
                    min_inclusive: false,
                    max,
                    max_inclusive: true,
                })
            }
        };
        segment(GeometryField::Thigh, self.thigh)?;
        segment(GeometryField::Shank, self.shank)?;
        let max = MAX_CLEARANCE_FRACTION * rest_length;
        if !(self.clearance.is_finite() && (0.0..=max).contains(&self.clearance)) {
            return Err(GeometryError {
                field: GeometryField::Clearance,
                value: self.clearance,
                min: 0.0,
                min_inclusive: true,
                max,
                max_inclusive: true,
            });
        }
        let reach = self.thigh + self.shank;
        if reach <= rest_length {
            return Err(GeometryError {
                field: GeometryField::Reach,
                value: reach,
                min: rest_length,
                min_inclusive: false,
                max: f64::INFINITY,
                max_inclusive: false,
            });
        }
        Ok(())
    }

    /// The open interval of reachable leg lengths, `(|thigh - shank|,
    /// thigh + shank)`.
    pub fn reach(&self) -> (f64, f64) {
        ((self.thigh - self.shank).abs(), self.thigh + self.shank)
    }
}

/// Hip and knee angles of a two-link leg with their rates
/// ([`inverse_kinematics`]; conventions in the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct JointAngles {
    /// Hip angle `q_h` (rad), the thigh relative to the torso.
    pub hip: f64,
    /// Knee angle `q_k` (rad), the shank relative to the thigh.
    pub knee: f64,
    /// Hip angular velocity.
    pub dhip: f64,
    /// Knee angular velocity.
    pub dknee: f64,
    /// Hip angular acceleration.
    pub ddhip: f64,
    /// Knee angular acceleration.
    pub ddknee: f64,
}

/// Two-link inverse kinematics: the joint angles, velocities and
/// accelerations of a leg at angle `alpha` (relative to the torso) with
/// length `length`, from their first and second time derivatives
/// (derivation in the module documentation). `None` when the length is not
/// strictly inside [`LegGeometry::reach`].
pub fn inverse_kinematics(
    geometry: &LegGeometry,
    (alpha, dalpha, ddalpha): (f64, f64, f64),
    (length, dlength, ddlength): (f64, f64, f64),
) -> Option<JointAngles> {
    let (a, b, l) = (geometry.thigh, geometry.shank, length);
    let (shortest, longest) = geometry.reach();
    if !(l > shortest && l < longest) {
        return None;
    }
    let ab = a * b;
    // The bend gamma: cos from the law of cosines, sin without cancellation.
    let cos_g = (l * l - a * a - b * b) / (2.0 * ab);
    let sin_g = ((longest * longest - l * l) * (l * l - shortest * shortest)).sqrt() / (2.0 * ab);
    if !(sin_g > 0.0) {
        return None;
    }
    let gamma = sin_g.atan2(cos_g);
    // The hip's angle beta between thigh and hip-foot line.
    let cos_b = (a * a + l * l - b * b) / (2.0 * a * l);
    let sin_b = b * sin_g / l;
    let beta = sin_b.atan2(cos_b);
    // Derivatives with respect to the length.
    let gamma_l = -l / (ab * sin_g);
    let gamma_ll = -1.0 / (ab * sin_g) - l * l * cos_g / (ab * ab * sin_g * sin_g * sin_g);
    let d_l = (l * l - a * a + b * b) / (2.0 * a * l * l);
    let d_ll = (a * a - b * b) / (a * l * l * l);
    let beta_l = -d_l / sin_b;
    let beta_ll = -d_ll / sin_b - d_l * d_l * cos_b / (sin_b * sin_b * sin_b);
    let s = geometry.knee.sign();
    Some(JointAngles {
        hip: alpha - s * beta,
        knee: s * gamma,
        dhip: dalpha - s * beta_l * dlength,
        dknee: s * gamma_l * dlength,
        ddhip: ddalpha - s * (beta_ll * dlength * dlength + beta_l * ddlength),
        ddknee: s * (gamma_ll * dlength * dlength + gamma_l * ddlength),
    })
}

/// Forward kinematics: the knee and the foot relative to the hip, in the
/// world frame, of a leg with hip angle `hip` and knee angle `knee` on a
/// torso pitched by `phi`: knee `= thigh u(phi + hip)`, foot `= knee +
/// shank u(phi + hip + knee)`, `u(q) = (sin q, -cos q)`.
pub fn forward_kinematics(geometry: &LegGeometry, phi: f64, hip: f64, knee: f64) -> ([f64; 2], [f64; 2]) {
    let thigh = phi + hip;
    let shank = thigh + knee;
    let k = [geometry.thigh * thigh.sin(), -geometry.thigh * thigh.cos()];
    let f = [k[0] + geometry.shank * shank.sin(), k[1] - geometry.shank * shank.cos()];
    (k, f)
}

/// How much a swing leg is shortened ([`swing_retraction`]), with its
/// first and second time derivatives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Retraction {
    /// `r >= 0`.
    pub r: f64,
    /// `dr/dt`.
    pub dr: f64,
    /// `d^2r/dt^2`.
    pub ddr: f64,
}

/// The quintic smoothstep and its first two derivatives on `[0, 1]`
/// (constant 0 or 1 outside).
fn smoothstep(u: f64) -> (f64, f64, f64) {
    if u <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0, 0.0)
    } else {
        let u2 = u * u;
        (
            u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
            30.0 * u2 * (1.0 - u) * (1.0 - u),
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
        )
    }
}

/// `ramp(sigma)` of the module documentation and its derivatives with
/// respect to `sigma`.
fn ramp(sigma: f64) -> (f64, f64, f64) {
    let rho = RAMP_FRACTION;
    if sigma <= 0.5 {
        let (v, d, dd) = smoothstep(sigma / rho);
        (v, d / rho, dd / (rho * rho))
    } else {
        let (v, d, dd) = smoothstep((1.0 - sigma) / rho);
        (v, -d / rho, dd / (rho * rho))
    }
}

/// The target foot height `H(sigma) = h ramp(sigma)` of a swing at phase
/// `sigma` in `[0, 1]` (module documentation).
pub fn target_height(geometry: &LegGeometry, sigma: f64) -> f64 {
    geometry.clearance * ramp(sigma.clamp(0.0, 1.0)).0
}

/// A swing whose foot cannot be kept at the target height by shortening
/// the leg: where, and the leg's angle there.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ClearanceFailure {
    /// The swing phase.
    pub sigma: f64,
    /// The leg's angle from the vertical there.
    pub theta: f64,
}

/// The retraction amplitude `R` of one swing (module documentation), from
/// `slip(sigma)`, the SLIP foot's height `f` and the leg's angle from the
/// vertical `theta` at swing phase `sigma` in `(0, 1)`.
///
/// Errors: a phase where the leg is at or above the horizontal with its
/// foot below the target, or where the amplitude the rest of the swing
/// needs would push such a foot below it.
pub fn retraction_amplitude(
    geometry: &LegGeometry,
    mut slip: impl FnMut(f64) -> (f64, f64),
) -> Result<f64, ClearanceFailure> {
    let h = geometry.clearance;
    // The amplitude needed at sigma, or the failure there.
    let mut need = |sigma: f64| -> Result<(f64, f64, f64, f64), ClearanceFailure> {
        let (f, theta) = slip(sigma);
        let w = ramp(sigma).0;
        let c = theta.cos();
        let deficit = h * w - f;
        if c > 0.0 && w > 0.0 {
            Ok(((deficit / (w * c)), f, w, c))
        } else if deficit <= 0.0 {
            Ok((f64::NEG_INFINITY, f, w, c))
        } else {
            Err(ClearanceFailure { sigma, theta })
        }
    };
    let n = SEARCH_POINTS;
    let mut grid = Vec::with_capacity(n - 1);
    for k in 1..n {
        let sigma = k as f64 / n as f64;
        grid.push((sigma, need(sigma)?));
    }
    let mut best = 0.0f64;
    for k in 0..grid.len() {
        let value = grid[k].1 .0;
        best = best.max(value);
        let left = if k > 0 { grid[k - 1].1 .0 } else { f64::NEG_INFINITY };
        let right = grid.get(k + 1).map(|g| g.1 .0).unwrap_or(f64::NEG_INFINITY);
        if value.is_finite() && value >= left && value >= right {
            // A local maximum: golden sections on its neighbourhood.
            let (mut lo, mut hi) = (grid[k].0 - 1.0 / n as f64, grid[k].0 + 1.0 / n as f64);
            let ratio = 0.5 * (5f64.sqrt() - 1.0);
            while hi - lo > 1e-12 {
                let (x1, x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
                let (v1, v2) = (need(x1)?.0, need(x2)?.0);
                best = best.max(v1).max(v2);
                if v1 > v2 {
                    hi = x2;
                } else {
                    lo = x1;
                }
            }
        }
    }
    // A leg pointing up is lowered by retraction: it must stay clear.
    for &(sigma, (_, f, w, c)) in &grid {
        if c <= 0.0 && f + best * w * c < h * w {
            let (_, theta) = slip(sigma);
            return Err(ClearanceFailure { sigma, theta });
        }
    }
    Ok(best)
}

/// The retraction of a swing leg (module documentation) from its amplitude
/// [`SlipLeg::swing_amplitude`], with its rates; zero in stance.
pub fn swing_retraction(leg: &SlipLeg) -> Retraction {
    if leg.contact || leg.swing_amplitude == 0.0 {
        return Retraction::default();
    }
    let (w, dw, ddw) = ramp(leg.swing_phase.clamp(0.0, 1.0));
    let (amplitude, rate) = (leg.swing_amplitude, leg.swing_rate);
    Retraction {
        r: amplitude * w,
        dr: amplitude * dw * rate,
        ddr: amplitude * ddw * rate * rate,
    }
}

/// One sampled SLIP leg, as [`map_leg`] needs it: the hip's position and
/// rates in the world frame, the leg's angles, length and their rates, its
/// contact and, in swing, where in the swing it is. Any consistent units
/// (angles in rad).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SlipLeg {
    /// Hip position, forward.
    pub hip_x: f64,
    /// Hip height.
    pub hip_y: f64,
    /// Hip velocity, forward.
    pub hip_dx: f64,
    /// Hip velocity, upward.
    pub hip_dy: f64,
    /// Hip acceleration, upward.
    pub hip_ddy: f64,
    /// Leg angle relative to the torso, `alpha`.
    pub alpha: f64,
    /// Its rate.
    pub dalpha: f64,
    /// Its acceleration.
    pub ddalpha: f64,
    /// Leg angle from the vertical, `theta = alpha + phi`.
    pub theta: f64,
    /// Its rate.
    pub dtheta: f64,
    /// Its acceleration.
    pub ddtheta: f64,
    /// Leg length (the rest length in swing).
    pub length: f64,
    /// Its rate (0 in swing).
    pub dlength: f64,
    /// Its acceleration (0 in swing).
    pub ddlength: f64,
    /// Whether the foot is on the ground.
    pub contact: bool,
    /// In swing, the swing phase `sigma` in `[0, 1]`: 0 at liftoff, 1 at
    /// the next touchdown, linear in time.
    pub swing_phase: f64,
    /// `d sigma / dt`, one over the swing's duration.
    pub swing_rate: f64,
    /// The swing's retraction amplitude `R` ([`retraction_amplitude`]).
    pub swing_amplitude: f64,
}

/// The joint-space reference of one leg at one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct JointSample {
    /// Hip and knee angles and their rates.
    pub angles: JointAngles,
    /// The joint-space leg length, hip to foot: the SLIP leg's in stance,
    /// retracted in swing.
    pub length: f64,
    /// Joint-space foot position, forward: `hip + length u(theta)`.
    pub foot_x: f64,
    /// Joint-space foot height.
    pub foot_y: f64,
    /// Joint-space foot velocity, forward:
    /// `dx_h + dL sin theta + L cos theta dtheta`.
    pub foot_dx: f64,
    /// Joint-space foot velocity, upward:
    /// `dy_h - dL cos theta + L sin theta dtheta`.
    pub foot_dy: f64,
}

/// Why a leg has no joint-space reference at a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum JointErrorKind {
    /// The (retracted) leg length is outside the open interval the two
    /// links reach.
    Unreachable {
        /// The leg length needed.
        length: f64,
        /// `|thigh - shank|`.
        shortest: f64,
        /// `thigh + shank`.
        longest: f64,
    },
    /// A swing leg at or above the horizontal whose foot is below the
    /// target height: shortening it cannot lift the foot.
    CannotClear {
        /// The leg's angle from the vertical, `theta`.
        theta: f64,
    },
}

/// A leg that cannot follow the orbit: which leg, when, and why.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, thiserror::Error)]
#[error("{}", self.describe())]
pub struct JointError {
    /// The leg.
    pub leg: Leg,
    /// The sample's time (the output time unit of the trajectory).
    pub time: f64,
    /// In swing (else stance).
    pub swing: bool,
    /// What fails.
    pub kind: JointErrorKind,
    /// The unit of the lengths in `kind` (`m`, `l0`, or empty: the units
    /// the legs were given in).
    pub length_unit: &'static str,
    /// The unit of `time` (`s`, `sqrt(l0/g)`, or empty).
    pub time_unit: &'static str,
}

impl JointError {
    /// The error with its lengths multiplied by `length_scale` (e.g. metres
    /// per model unit), now in `length_unit`, and its time in `time_unit`.
    pub fn in_units(mut self, length_scale: f64, length_unit: &'static str, time_unit: &'static str) -> Self {
        if let JointErrorKind::Unreachable {
            length,
            shortest,
            longest,
        } = &mut self.kind
        {
            *length *= length_scale;
            *shortest *= length_scale;
            *longest *= length_scale;
        }
        self.length_unit = length_unit;
        self.time_unit = time_unit;
        self
    }

    /// The message: the leg, the time, and what fails.
    pub fn describe(&self) -> String {
        let leg = self.leg.name();
        let time = self.time;
        let phase = if self.swing { "swing" } else { "stance" };
        let spaced = |unit: &str| {
            if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            }
        };
        let unit = spaced(self.length_unit);
        let time = format!("{time}{}", spaced(self.time_unit));
        match self.kind {
            JointErrorKind::Unreachable {
                length,
                shortest,
                longest,
            } => format!(
                "leg {leg} cannot reach at t = {time} ({phase}): its length {length}{unit} is outside \
                 the reachable ({shortest}{unit}, {longest}{unit}) = (|thigh - shank|, thigh + shank)"
            ),
            JointErrorKind::CannotClear { theta } => format!(
                "leg {leg} cannot keep the swing clearance at t = {time}: its angle from the vertical \
                 {theta} rad is at or above the horizontal, so shortening it cannot lift the foot"
            ),
        }
    }
}

/// The joint-space reference of one sampled SLIP leg `slip` (leg `leg`, at
/// output time `time`, used in the error only): the stance leg as it is,
/// the swing leg retracted ([`swing_retraction`]), then
/// [`inverse_kinematics`].
///
/// Errors: the leg cannot reach at this sample ([`JointError`], naming
/// `leg` and `time`).
pub fn map_leg(geometry: &LegGeometry, leg: Leg, time: f64, slip: &SlipLeg) -> Result<JointSample, JointError> {
    let error = |kind| JointError {
        leg,
        time,
        swing: !slip.contact,
        kind,
        length_unit: "",
        time_unit: "",
    };
    let retraction = swing_retraction(slip);
    let length = slip.length - retraction.r;
    let dlength = slip.dlength - retraction.dr;
    let ddlength = slip.ddlength - retraction.ddr;
    let angles = inverse_kinematics(
        geometry,
        (slip.alpha, slip.dalpha, slip.ddalpha),
        (length, dlength, ddlength),
    )
    .ok_or_else(|| {
        let (shortest, longest) = geometry.reach();
        error(JointErrorKind::Unreachable {
            length,
            shortest,
            longest,
        })
    })?;
    let (sin_t, cos_t) = slip.theta.sin_cos();
    Ok(JointSample {
        angles,
        length,
        foot_x: slip.hip_x + length * sin_t,
        foot_y: slip.hip_y - length * cos_t,
        foot_dx: slip.hip_dx + dlength * sin_t + length * cos_t * slip.dtheta,
        foot_dy: slip.hip_dy - dlength * cos_t + length * sin_t * slip.dtheta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry(knee: KneeDirection) -> LegGeometry {
        LegGeometry {
            thigh: 0.55,
            shank: 0.6,
            knee,
            clearance: 0.05,
        }
    }

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics() {
        for knee in KneeDirection::ALL {
            let g = geometry(knee);
            for &(alpha, length) in &[(0.0, 1.0), (0.3, 0.8), (-0.7, 0.2), (1.2, 1.14)] {
                let q = inverse_kinematics(&g, (alpha, 0.0, 0.0), (length, 0.0, 0.0)).unwrap();
                for phi in [0.0, 0.4] {
                    let (k, f) = forward_kinematics(&g, phi, q.hip, q.knee);
                    let theta = alpha + phi;
                    assert!((f[0] - length * theta.sin()).abs() < 1e-14, "{knee:?} {alpha} {length}");
                    assert!((f[1] + length * theta.cos()).abs() < 1e-14);
                    // The knee is on its side of the hip-foot line (the
                    // cross product leg x knee, positive for a knee ahead
                    // of a downward leg).
                    let (lx, ly) = (theta.sin(), -theta.cos());
                    let cross = lx * k[1] - ly * k[0];
                    match knee {
                        KneeDirection::Backward => assert!(cross < 0.0 && q.knee > 0.0),
                        KneeDirection::Forward => assert!(cross > 0.0 && q.knee < 0.0),
                    }
                }
            }
            // At or beyond the ends of the reach: none.
            for length in [0.6 - 0.55, 0.04, 0.6 + 0.55, 1.2, 0.0, f64::NAN] {
                assert!(inverse_kinematics(&g, (0.0, 0.0, 0.0), (length, 0.0, 0.0)).is_none());
            }
        }
    }

    #[test]
    fn joint_rates_follow_the_chain_rule() {
        // alpha(t), L(t) polynomials: compare with central differences.
        for knee in KneeDirection::ALL {
            let g = geometry(knee);
            let path = |t: f64| {
                (
                    (0.2 + 0.5 * t - 0.3 * t * t, 0.5 - 0.6 * t, -0.6),
                    (0.9 - 0.2 * t + 0.4 * t * t, -0.2 + 0.8 * t, 0.8),
                )
            };
            let at = |t: f64| {
                let (a, l) = path(t);
                inverse_kinematics(&g, a, l).unwrap()
            };
            let h = 1e-4;
            for t in [0.0, 0.3, 0.7] {
                let (m2, m1, p1, p2) = (at(t - 2.0 * h), at(t - h), at(t + h), at(t + 2.0 * h));
                let d = |f: fn(&JointAngles) -> f64| (f(&m2) - 8.0 * f(&m1) + 8.0 * f(&p1) - f(&p2)) / (12.0 * h);
                let q = at(t);
                assert!((d(|q| q.hip) - q.dhip).abs() < 1e-9, "{knee:?} dhip at {t}");
                assert!((d(|q| q.knee) - q.dknee).abs() < 1e-9, "dknee");
                assert!((d(|q| q.dhip) - q.ddhip).abs() < 1e-8, "ddhip");
                assert!((d(|q| q.dknee) - q.ddknee).abs() < 1e-8, "ddknee");
            }
        }
    }

    #[test]
    fn the_profile_pieces_are_c2() {
        let h = 1e-6;
        for u in [0.0, 0.1, 0.5, 0.77, 0.999, 1.0, 1.3] {
            let (v, d, dd) = smoothstep(u);
            let (vm, dm, _) = smoothstep(u - h);
            let (vp, dp, _) = smoothstep(u + h);
            // Central differences across a join are first order: 60 h there.
            assert!(((vp - vm) / (2.0 * h) - d).abs() < 1e-6 && ((dp - dm) / (2.0 * h) - dd).abs() < 1e-4);
            assert!((0.0..=1.0).contains(&v));
        }
        assert_eq!(ramp(0.5), (1.0, 0.0, 0.0));
        assert_eq!(ramp(0.0).0, 0.0);
        assert_eq!(ramp(1.0).0, 0.0);
    }

    #[test]
    fn validation_names_the_field_and_range() {
        let ok = LegGeometry::new(0.5, 0.55, KneeDirection::Backward, 1.0);
        assert_eq!(ok.clearance, 0.05);
        assert!(ok.validate(1.0).is_ok());
        for (g, field) in [
            (LegGeometry { thigh: 0.0, ..ok }, GeometryField::Thigh),
            (LegGeometry { thigh: f64::NAN, ..ok }, GeometryField::Thigh),
            (LegGeometry { shank: 11.0, ..ok }, GeometryField::Shank),
            (LegGeometry { clearance: -0.1, ..ok }, GeometryField::Clearance),
            (LegGeometry { clearance: 0.6, ..ok }, GeometryField::Clearance),
            (LegGeometry { shank: 0.5, ..ok }, GeometryField::Reach),
        ] {
            let e = g.validate(1.0).unwrap_err();
            assert_eq!(e.field, field, "{g:?}");
            let text = e.to_string();
            assert!(text.contains(field.name()) && text.contains("must be"), "{text}");
        }
        let e = LegGeometry { shank: 0.5, ..ok }.validate(1.0).unwrap_err();
        assert_eq!(e.allowed(0.3), "finite and above 0.3");
        let e = LegGeometry { thigh: -1.0, ..ok }.validate(1.0).unwrap_err();
        assert_eq!(e.allowed(1.0), "finite and in (0, 10]");
        assert_eq!(KneeDirection::from_name("forward"), Some(KneeDirection::Forward));
        assert_eq!(KneeDirection::from_name("Forward"), None);
    }
}
