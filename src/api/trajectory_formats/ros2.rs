//! `format=mcap`: the trajectory as an MCAP file (the `mcap` crate) of
//! ROS 2 messages, schema encoding `ros2msg` (the message definitions'
//! text), message encoding `cdr` (XCDR1, little endian):
//!
//! - `/joint_trajectory`, one `trajectory_msgs/msg/JointTrajectory` at
//!   time 0 holding every sample as a point: `joint_names` (2 a leg, legs
//!   LF, RF, LH, RH, hip then knee: [`super::joints`]), each point's
//!   `positions`, `velocities`, `accelerations` (`effort` empty) and
//!   `time_from_start`;
//! - `/contacts`, one `gaitd_msgs/msg/Contacts` per sample at its time:
//!   `stamp`, `legs` (LF, RF, LH, RH), `contact`, the ground reaction
//!   forces `force_x`, `force_z`, the feet `foot_x`, `foot_z` (world
//!   frame, x forward, z up), `phase` and `stride`.
//!
//! The channels' metadata give the units, the gait, the orbit and the
//! model. Times are in the trajectory's time unit (s with a scaling).
//! The CDR encoder is here: the two messages are a handful of fixed
//! types (the ROS 2 serializers are C++ or Python libraries).

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::MessageHeader;
use mcap::WriteOptions;

use super::{joints, robot_leg_name, Provenance, Whole, ROBOT_LEG_ORDER};

/// The separator of dependent definitions in `ros2msg` schema text.
const SEPARATOR: &str = "================================================================================\n";

/// `builtin_interfaces/msg/Time` and `Duration`.
fn time_definition(name: &str) -> String {
    format!("{SEPARATOR}MSG: builtin_interfaces/{name}\nint32 sec\nuint32 nanosec\n")
}

/// The schema text of `trajectory_msgs/msg/JointTrajectory`.
pub fn joint_trajectory_schema() -> String {
    let mut text = String::from("std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points\n");
    text.push_str(&format!(
        "{SEPARATOR}MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    ));
    text.push_str(&time_definition("Time"));
    text.push_str(&format!(
        "{SEPARATOR}MSG: trajectory_msgs/JointTrajectoryPoint\nfloat64[] positions\nfloat64[] velocities\n\
         float64[] accelerations\nfloat64[] effort\nbuiltin_interfaces/Duration time_from_start\n"
    ));
    text.push_str(&time_definition("Duration"));
    text
}

/// The schema text of `gaitd_msgs/msg/Contacts`.
pub fn contacts_schema() -> String {
    let mut text = String::from(
        "# Contacts of a quadruped's feet at one sample of a gaitd trajectory.\n\
         builtin_interfaces/Time stamp\n\
         string[] legs\n\
         bool[] contact\n\
         float64[] force_x\n\
         float64[] force_z\n\
         float64[] foot_x\n\
         float64[] foot_z\n\
         float64 phase\n\
         uint32 stride\n",
    );
    text.push_str(&time_definition("Time"));
    text
}

/// A CDR (XCDR1, little endian) message body: the encapsulation header,
/// then each field aligned to its size from the end of the header.
pub struct Cdr {
    out: Vec<u8>,
}

impl Default for Cdr {
    fn default() -> Self {
        Self::new()
    }
}

impl Cdr {
    pub fn new() -> Self {
        // CDR_LE, no options.
        Cdr {
            out: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    fn align(&mut self, size: usize) {
        let offset = self.out.len() - 4;
        self.out.resize(self.out.len() + (size - offset % size) % size, 0);
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    pub fn bool(&mut self, v: bool) {
        self.out.push(u8::from(v));
    }

    /// A string: its length with the terminating NUL, the bytes, the NUL.
    pub fn string(&mut self, v: &str) {
        self.u32(v.len() as u32 + 1);
        self.out.extend_from_slice(v.as_bytes());
        self.out.push(0);
    }

    pub fn strings<S: AsRef<str>>(&mut self, v: &[S]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s.as_ref());
        }
    }

    pub fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }

    pub fn bools(&mut self, v: &[bool]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.bool(x);
        }
    }

    /// A `builtin_interfaces` Time or Duration of `t` seconds (rounded to
    /// the nanosecond; `sec` the floor, `nanosec` in `[0, 1e9)`).
    pub fn time(&mut self, t: f64) {
        let total = (t * 1e9).round() as i64;
        self.i32(total.div_euclid(1_000_000_000) as i32);
        self.u32(total.rem_euclid(1_000_000_000) as u32);
    }

    pub fn finish(self) -> Vec<u8> {
        self.out
    }
}

/// Nanoseconds of `t` (clamped at 0), for MCAP log times.
fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// The file.
pub fn render(whole: &Whole, provenance: &Provenance) -> mcap::McapResult<Vec<u8>> {
    let m = &whole.meta;
    let joints = joints(m, &ROBOT_LEG_ORDER);
    let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
    let t_index = m.column_index("t").expect("a t column");

    // The joint trajectory: every sample a point.
    let mut cdr = Cdr::new();
    cdr.time(0.0);
    cdr.string("base");
    cdr.strings(&names);
    cdr.u32(whole.values.len() as u32);
    for row in &whole.values {
        let pick = |index: fn(&super::Joint) -> usize| -> Vec<f64> { joints.iter().map(|j| row[index(j)]).collect() };
        cdr.f64s(&pick(|j| j.position));
        cdr.f64s(&pick(|j| j.velocity));
        cdr.f64s(&pick(|j| j.acceleration));
        cdr.f64s(&[]);
        cdr.time(row[t_index]);
    }
    let trajectory = cdr.finish();

    let mut writer = WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .library("gaitd")
        .create(Cursor::new(Vec::with_capacity(trajectory.len() * 2 + 4096)))?;
    let mut common = BTreeMap::new();
    common.insert("gait".to_string(), provenance.gait.to_string());
    if let Some(id) = provenance.orbit_id {
        common.insert("orbit_id".to_string(), id.to_string());
    }
    common.insert("model_id".to_string(), provenance.model_id.clone());
    common.insert("time_unit".to_string(), m.time_unit().to_string());
    common.insert("period".to_string(), m.period.to_string());
    common.insert("rate_hz".to_string(), m.rate_hz.to_string());
    common.insert("grid".to_string(), m.grid.name().to_string());
    common.insert("loop".to_string(), m.looped.to_string());

    let schema = writer.add_schema(
        "trajectory_msgs/msg/JointTrajectory",
        "ros2msg",
        joint_trajectory_schema().as_bytes(),
    )?;
    let mut metadata = common.clone();
    let units: Vec<String> = joints.iter().map(|j| format!("{}={}", j.name, j.unit)).collect();
    metadata.insert("joint_units".to_string(), units.join(","));
    let columns: Vec<String> = joints
        .iter()
        .map(|j| format!("{}={}", j.name, m.columns[j.position].name))
        .collect();
    metadata.insert("joint_columns".to_string(), columns.join(","));
    let channel = writer.add_channel(schema, "/joint_trajectory", "cdr", &metadata)?;
    writer.write_to_known_channel(
        &MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        &trajectory,
    )?;

    let schema = writer.add_schema("gaitd_msgs/msg/Contacts", "ros2msg", contacts_schema().as_bytes())?;
    let mut metadata = common;
    let unit_of = |name: &str| m.columns[m.column_index(name).expect("a column")].unit.clone();
    metadata.insert("force_unit".to_string(), unit_of("grf_x_FL"));
    metadata.insert("length_unit".to_string(), unit_of("foot_x_FL"));
    let channel = writer.add_channel(schema, "/contacts", "cdr", &metadata)?;
    let legs = ROBOT_LEG_ORDER.map(robot_leg_name);
    let at = |stem: &str| -> Vec<usize> {
        ROBOT_LEG_ORDER
            .iter()
            .map(|leg| m.column_index(&format!("{stem}_{}", leg.name())).expect("a leg column"))
            .collect()
    };
    let (contact, fx, fz, px, pz) = (at("contact"), at("grf_x"), at("grf_y"), at("foot_x"), at("foot_y"));
    let (phase, stride) = (
        m.column_index("phase").expect("a phase column"),
        m.column_index("stride").expect("a stride column"),
    );
    for (i, row) in whole.values.iter().enumerate() {
        let values = |columns: &[usize]| -> Vec<f64> { columns.iter().map(|&c| row[c]).collect() };
        let mut cdr = Cdr::new();
        cdr.time(row[t_index]);
        cdr.strings(&legs);
        cdr.bools(&contact.iter().map(|&c| row[c] != 0.0).collect::<Vec<_>>());
        cdr.f64s(&values(&fx));
        cdr.f64s(&values(&fz));
        cdr.f64s(&values(&px));
        cdr.f64s(&values(&pz));
        cdr.f64(row[phase]);
        cdr.u32(row[stride] as u32);
        let time = nanos(row[t_index]);
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: time,
                publish_time: time,
            },
            &cdr.finish(),
        )?;
    }
    writer.finish()?;
    Ok(writer.into_inner().into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_aligns_from_the_end_of_the_header() {
        let mut cdr = Cdr::new();
        cdr.bool(true);
        cdr.f64(1.0);
        cdr.string("ab");
        cdr.time(-0.5);
        let out = cdr.finish();
        assert_eq!(&out[..4], &[0, 1, 0, 0]);
        assert_eq!(out[4], 1);
        assert_eq!(&out[12..20], &1.0f64.to_le_bytes());
        assert_eq!(&out[20..24], &3u32.to_le_bytes());
        assert_eq!(&out[24..27], b"ab\0");
        assert_eq!(&out[28..32], &(-1i32).to_le_bytes());
        assert_eq!(&out[32..36], &500_000_000u32.to_le_bytes());
    }
}
