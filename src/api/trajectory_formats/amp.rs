//! `format=amp`: the trajectory as an AMP motion file (Adversarial Motion
//! Priors, as legged_gym / Isaac Gym's AMP loaders read them): a looping
//! JSON motion
//!
//! ```json
//! {"LoopMode": "Wrap", "FrameDuration": 0.002, "EnableCycleOffsetPosition": true,
//!  "EnableCycleOffsetRotation": true, "MotionWeight": 1.0, "Frames": [[...], ...],
//!  "gaitd": {...}}
//! ```
//!
//! of one stride sampled as a loop (`loop=true`, no duplicated endpoint),
//! `FrameDuration` the sample interval. Every frame is, in this order
//! (the AMP_for_hardware frame layout; the world is x forward, y left,
//! z up, the gait in the x-z plane):
//!
//! 1. root position (3): `x`, 0, `y` (height);
//! 2. root rotation (4), a quaternion `(x, y, z, w)`: the pitch about the
//!    lateral axis, `(0, sin(-phi/2), 0, cos(-phi/2))` (a positive `phi`,
//!    nose up, is a negative rotation about y);
//! 3. joint positions (2 a leg, legs LF, RF, LH, RH, each hip then knee,
//!    [`super::joints`]: the two-link hip and knee angles when the
//!    trajectory has them, else the SLIP leg angle to the torso `alpha`
//!    and the leg length `length`);
//! 4. toe positions (3 a leg) relative to the root in the body frame
//!    (lateral 0: the model is planar);
//! 5. root linear velocity (3) in the body frame;
//! 6. root angular velocity (3) in the body frame: `(0, -dphi, 0)`;
//! 7. joint velocities (as 3);
//! 8. toe velocities (3 a leg): the rates of the body-frame toe positions.
//!
//! The `gaitd` member (ignored by the loaders) names every frame entry
//! with its unit, and gives the leg order, the joints, the gait, the
//! orbit and the model.

use super::{joints, robot_leg_name, Joint, Provenance, Whole, ROBOT_LEG_ORDER};
use gaitd_core::model::Leg;

/// A leg's toe in the body frame: position and its rate, `(x, z)` each.
struct Toe {
    position: [f64; 2],
    velocity: [f64; 2],
}

/// The toe of `leg` at sample `s`, relative to the root, in the body frame
/// (rotated by `-phi`), and the rate of that position.
fn toe(whole: &Whole, row: &[f64], leg: Leg, c: &Columns) -> Toe {
    let name = leg.name();
    let get = |stem: &str| row[whole.index(&format!("{stem}_{name}")).expect("a leg column")];
    let (s, co) = row[c.phi].sin_cos();
    let dphi = row[c.dphi];
    let (rx, rz) = (get("foot_x") - row[c.x], get("foot_y") - row[c.y]);
    let (vx, vz) = (get("foot_dx") - row[c.dx], get("foot_dy") - row[c.dy]);
    let lx = co * rx + s * rz;
    let lz = -s * rx + co * rz;
    Toe {
        position: [lx, lz],
        velocity: [co * vx + s * vz + dphi * lz, -s * vx + co * vz - dphi * lx],
    }
}

/// Indices of the torso columns a frame uses.
struct Columns {
    x: usize,
    y: usize,
    phi: usize,
    dx: usize,
    dy: usize,
    dphi: usize,
}

/// The names and units of a frame's entries, in frame order.
pub fn frame_layout(whole: &Whole, joints: &[Joint]) -> Vec<(String, String)> {
    let unit = |name: &str| {
        whole.meta.columns[whole.index(name).expect("a torso column")]
            .unit
            .clone()
    };
    let (length, speed, rate) = (unit("x"), unit("dx"), unit("dphi"));
    let mut out: Vec<(String, String)> = Vec::new();
    for axis in ["x", "y", "z"] {
        out.push((format!("root_pos_{axis}"), length.clone()));
    }
    for axis in ["x", "y", "z", "w"] {
        out.push((format!("root_rot_{axis}"), "1".to_string()));
    }
    for j in joints {
        out.push((format!("{}_pos", j.name), j.unit.clone()));
    }
    for leg in ROBOT_LEG_ORDER {
        for axis in ["x", "y", "z"] {
            out.push((format!("{}_toe_pos_{axis}", robot_leg_name(leg)), length.clone()));
        }
    }
    for axis in ["x", "y", "z"] {
        out.push((format!("root_lin_vel_{axis}"), speed.clone()));
    }
    for axis in ["x", "y", "z"] {
        out.push((format!("root_ang_vel_{axis}"), rate.clone()));
    }
    for j in joints {
        out.push((format!("{}_vel", j.name), whole.meta.columns[j.velocity].unit.clone()));
    }
    for leg in ROBOT_LEG_ORDER {
        for axis in ["x", "y", "z"] {
            out.push((format!("{}_toe_vel_{axis}", robot_leg_name(leg)), speed.clone()));
        }
    }
    out
}

/// The frames, one per sample.
pub fn frames(whole: &Whole, joints: &[Joint]) -> Vec<Vec<f64>> {
    let at = |name: &str| whole.index(name).expect("a torso column");
    let c = Columns {
        x: at("x"),
        y: at("y"),
        phi: at("phi"),
        dx: at("dx"),
        dy: at("dy"),
        dphi: at("dphi"),
    };
    whole
        .values
        .iter()
        .map(|row| {
            let mut f = Vec::with_capacity(7 + 2 * joints.len() + 30);
            let (s, co) = (-row[c.phi] / 2.0).sin_cos();
            f.extend_from_slice(&[row[c.x], 0.0, row[c.y], 0.0, s, 0.0, co]);
            f.extend(joints.iter().map(|j| row[j.position]));
            let toes: Vec<Toe> = ROBOT_LEG_ORDER.iter().map(|&leg| toe(whole, row, leg, &c)).collect();
            for t in &toes {
                f.extend_from_slice(&[t.position[0], 0.0, t.position[1]]);
            }
            let (sp, cp) = row[c.phi].sin_cos();
            let (vx, vz) = (row[c.dx], row[c.dy]);
            f.extend_from_slice(&[cp * vx + sp * vz, 0.0, -sp * vx + cp * vz]);
            f.extend_from_slice(&[0.0, -row[c.dphi], 0.0]);
            f.extend(joints.iter().map(|j| row[j.velocity]));
            for t in &toes {
                f.extend_from_slice(&[t.velocity[0], 0.0, t.velocity[1]]);
            }
            f
        })
        .collect()
}

/// The motion file.
pub fn render(whole: &Whole, provenance: &Provenance) -> Vec<u8> {
    let joints = joints(&whole.meta, &ROBOT_LEG_ORDER);
    let layout = frame_layout(whole, &joints);
    let names: Vec<&str> = layout.iter().map(|(n, _)| n.as_str()).collect();
    let units: Vec<&str> = layout.iter().map(|(_, u)| u.as_str()).collect();
    let joint_names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
    let joint_kinds: Vec<&str> = joints.iter().map(|j| j.kind).collect();
    let joint_columns: Vec<&str> = joints
        .iter()
        .map(|j| whole.meta.columns[j.position].name.as_str())
        .collect();
    let m = &whole.meta;
    let body = serde_json::json!({
        "LoopMode": "Wrap",
        "FrameDuration": m.sample_interval,
        "EnableCycleOffsetPosition": true,
        "EnableCycleOffsetRotation": true,
        "MotionWeight": 1.0,
        "Frames": frames(whole, &joints),
        "gaitd": {
            "frame": names,
            "units": units,
            "legs": ROBOT_LEG_ORDER.map(robot_leg_name),
            "joints": joint_names,
            "joint_kinds": joint_kinds,
            "joint_columns": joint_columns,
            "time_unit": m.time_unit(),
            "scaled": m.scaled,
            "period": m.period,
            "wrap_interval": m.wrap_interval,
            "stride_displacement": m.stride_displacement,
            "grid": m.grid,
            "rate_hz": m.rate_hz,
            "gait": provenance.gait,
            "orbit_id": provenance.orbit_id,
            "model_id": provenance.model_id,
        },
    });
    serde_json::to_vec(&body).expect("numbers and strings")
}
