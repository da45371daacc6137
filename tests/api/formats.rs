//! The trajectory formats pipelines read (`format=npz`, `amp`, `mcap`,
//! `ocs2`), each read back by its users' reader: numpy for npz, the Python
//! `mcap` reader with `mcap_ros2`'s CDR decoder for mcap, JSON for amp and
//! ocs2; columns, lengths, units and values checked against the JSON
//! format of the same trajectory.
//!
//! The Python readers come from `GAITD_TEST_PYTHON` (the venv `.ci/run`
//! makes with numpy, mcap and mcap-ros2-support) or `python3`; where the
//! modules are missing these tests print a warning and pass, except under
//! `CI=true`, where they fail.

use std::process::Command;

use crate::harness::*;

/// The Python interpreter that has `modules`, or `None` (with a warning)
/// when there is none outside CI.
fn python_with(modules: &str) -> Option<String> {
    let python = std::env::var("GAITD_TEST_PYTHON").unwrap_or_else(|_| "python3".to_string());
    let ok = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if ok {
        return Some(python);
    }
    let message = format!(
        "`{python}` cannot import {modules}: set GAITD_TEST_PYTHON to a Python with \
         `pip install numpy mcap mcap-ros2-support` (as .ci/run does)"
    );
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{message}");
    }
    eprintln!("warning: SKIPPED, {message}");
    println!("warning: SKIPPED, {message}");
    None
}

/// Runs `script` with the file `bytes` as `sys.argv[1]`; its stdout as
/// JSON.
fn run_python(python: &str, script: &str, bytes: &[u8], suffix: &str) -> Value {
    let file = tempfile::Builder::new().suffix(suffix).tempfile().unwrap();
    std::fs::write(file.path(), bytes).unwrap();
    let out = Command::new(python)
        .args(["-c", script])
        .arg(file.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Column `name` of a JSON trajectory.
fn column(t: &Value, name: &str) -> Vec<f64> {
    let index = column_index(t, name);
    t["rows"].as_array().unwrap().iter().map(|r| f(&r[index])).collect()
}

fn column_index(t: &Value, name: &str) -> usize {
    t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .position(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// Legs as the formats order them (LF, RF, LH, RH), by the trajectory's
/// names.
const LEGS: [&str; 4] = ["FL", "FR", "BL", "BR"];

struct Fixture {
    _dir: tempfile::TempDir,
    server: Server,
    id: i64,
}

async fn fixture() -> Fixture {
    let (dir, db) = temp_db();
    let id = store_the_reference_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    Fixture { _dir: dir, server, id }
}

impl Fixture {
    async fn get(&self, query: &str) -> Response {
        let r = self
            .server
            .get(&format!(
                "/v1/orbits/{}/trajectory?mass_kg=12&leg_length_m={LEG}&{query}",
                self.id
            ))
            .await;
        assert_eq!(r.status(), StatusCode::OK, "{query}");
        r
    }

    async fn json(&self, query: &str) -> Value {
        self.get(query).await.json().await.unwrap()
    }
}

const NPZ_READER: &str = r#"
import json, sys
import numpy as np
z = np.load(sys.argv[1])  # allow_pickle=False: plain arrays only
out = {"files": list(z.files), "dtypes": {}, "shapes": {}, "arrays": {}}
for k in z.files:
    a = z[k]
    out["dtypes"][k] = a.dtype.str
    out["shapes"][k] = list(a.shape)
    if k != "metadata":
        out["arrays"][k] = a.tolist()
out["metadata"] = json.loads(str(z["metadata"]))
print(json.dumps(out))
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn npz_reads_back_in_numpy_with_every_column_and_its_unit() {
    let Some(python) = python_with("numpy") else { return };
    let fx = fixture().await;
    let query = "rate_hz=500&strides=2&grid=exact";
    let t = fx.json(query).await;
    let r = fx.get(&format!("{query}&format=npz")).await;
    assert_eq!(r.header("content-type"), Some("application/zip"));
    let tag = r.header("etag").unwrap().to_string();
    let body = r.bytes().await;
    // The same bytes again (the strong ETag), another tag than the JSON's.
    let again = fx.get(&format!("{query}&format=npz")).await;
    assert_eq!(again.header("etag"), Some(tag.as_str()));
    assert_eq!(again.bytes().await, body);
    let z = run_python(&python, NPZ_READER, &body, ".npz");
    let columns = t["columns"].as_array().unwrap();
    let rows = t["rows"].as_array().unwrap().len();
    let meta = &z["metadata"];
    assert_eq!(meta["columns"].as_array().unwrap().len(), columns.len());
    assert_eq!(z["files"].as_array().unwrap().len(), columns.len() + 1);
    for (i, c) in columns.iter().enumerate() {
        let name = c["name"].as_str().unwrap();
        let m = &meta["columns"][i];
        assert_eq!((&m["name"], &m["unit"]), (&c["name"], &c["unit"]));
        // The names are identifiers already: the key is the name.
        assert_eq!(m["key"], c["name"]);
        assert_eq!(z["dtypes"][name], "<f8");
        assert_eq!(z["shapes"][name], json!([rows]));
        let values: Vec<f64> = z["arrays"][name].as_array().unwrap().iter().map(f).collect();
        // Bit for bit: the JSON numbers round-trip, and so do numpy's.
        assert_eq!(values, column(&t, name), "{name}");
    }
    assert_eq!(z["dtypes"]["metadata"].as_str().unwrap().get(..2), Some("<U"));
    assert_eq!(z["shapes"]["metadata"], json!([]));
    for key in [
        "rate_hz",
        "sample_interval",
        "period",
        "strides",
        "grid",
        "loop",
        "wrap_interval",
        "stride_displacement",
        "scaled",
        "time_unit",
        "events",
    ] {
        assert_eq!(meta[key], t[key], "{key}");
    }
    assert_eq!(
        (meta["gait"].as_str(), meta["orbit_id"].as_i64()),
        (Some("PF"), Some(fx.id))
    );
    assert!(meta["model_id"].as_str().is_some_and(|m| !m.is_empty()));
    assert_eq!(meta["samples"], json!(rows));
    let t_unit = &meta["columns"][0];
    assert_eq!(
        (t_unit["name"].as_str(), t_unit["unit"].as_str()),
        (Some("t"), Some("s"))
    );
    fx.server.stop().await;
}

const JSON_READER: &str = r#"
import json, sys
d = json.load(open(sys.argv[1]))
print(json.dumps({"keys": sorted(d), "frames": len(d["Frames"]),
                  "widths": sorted({len(f) for f in d["Frames"]}), "doc": d}))
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn amp_is_a_looping_motion_of_root_pose_joints_and_toes() {
    let fx = fixture().await;
    let query = "rate_hz=500";
    // A loop: one stride, no duplicated endpoint (loop defaults to true).
    let t = fx.json(&format!("{query}&loop=true")).await;
    let r = fx.get(&format!("{query}&format=amp")).await;
    assert_eq!(r.header("content-type"), Some("application/json"));
    let body = r.bytes().await;
    assert_eq!(
        fx.get(&format!("{query}&format=amp&loop=true")).await.bytes().await,
        body
    );
    let a: Value = match python_with("json") {
        Some(python) => {
            let read = run_python(&python, JSON_READER, &body, ".json");
            assert_eq!(read["widths"].as_array().unwrap().len(), 1, "frames of one width");
            read["doc"].clone()
        }
        None => serde_json::from_slice(&body).unwrap(),
    };
    assert_eq!(a["LoopMode"], "Wrap");
    assert_eq!(f(&a["FrameDuration"]), f(&t["sample_interval"]));
    assert_eq!(a["EnableCycleOffsetPosition"], true);
    assert_eq!(a["EnableCycleOffsetRotation"], true);
    assert_eq!(f(&a["MotionWeight"]), 1.0);
    let frames = a["Frames"].as_array().unwrap();
    let rows = t["rows"].as_array().unwrap().len();
    assert_eq!(frames.len(), rows);
    let g = &a["gaitd"];
    let names: Vec<&str> = g["frame"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    let units: Vec<&str> = g["units"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    // 3 + 4 + 8 joints + 12 toes + 3 + 3 + 8 joint rates + 12 toe rates.
    assert_eq!(names.len(), 53);
    assert_eq!(units.len(), 53);
    assert_eq!(g["legs"], json!(["LF", "RF", "LH", "RH"]));
    assert_eq!(
        g["joints"],
        json!(["FL_hip", "FL_knee", "FR_hip", "FR_knee", "BL_hip", "BL_knee", "BR_hip", "BR_knee"])
    );
    // Until two-link columns exist: the SLIP angle and length.
    assert_eq!(g["joint_columns"][0], "alpha_FL");
    assert_eq!(g["joint_columns"][1], "length_FL");
    assert_eq!(g["joint_kinds"][1], "prismatic");
    let at = |name: &str| {
        names
            .iter()
            .position(|n| *n == name)
            .unwrap_or_else(|| panic!("{name}"))
    };
    assert_eq!(
        names[..7],
        [
            "root_pos_x",
            "root_pos_y",
            "root_pos_z",
            "root_rot_x",
            "root_rot_y",
            "root_rot_z",
            "root_rot_w"
        ]
    );
    assert_eq!(names[7], "FL_hip_pos");
    assert_eq!(names[15], "LF_toe_pos_x");
    assert_eq!(names[27], "root_lin_vel_x");
    assert_eq!(names[30], "root_ang_vel_x");
    assert_eq!(names[33], "FL_hip_vel");
    assert_eq!(names[41], "LF_toe_vel_x");
    assert_eq!(units[at("root_pos_z")], "m");
    assert_eq!(units[at("FL_knee_pos")], "m");
    assert_eq!(units[at("FL_hip_pos")], "rad");
    assert_eq!(units[at("RH_toe_vel_z")], "m/s");
    assert_eq!(units[at("root_ang_vel_y")], "rad/s");
    let (x, y, phi) = (column(&t, "x"), column(&t, "y"), column(&t, "phi"));
    let (dx, dy, dphi) = (column(&t, "dx"), column(&t, "dy"), column(&t, "dphi"));
    let dt = f(&a["FrameDuration"]);
    for (k, frame) in frames.iter().enumerate() {
        let v = |name: &str| f(&frame[at(name)]);
        assert_eq!((v("root_pos_x"), v("root_pos_y"), v("root_pos_z")), (x[k], 0.0, y[k]));
        let q = [v("root_rot_x"), v("root_rot_y"), v("root_rot_z"), v("root_rot_w")];
        assert!((q.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12);
        // Pitch about y: nose up (phi > 0) is a negative rotation.
        assert!((2.0 * q[1].atan2(q[3]) + phi[k]).abs() < 1e-12);
        assert_eq!(v("root_ang_vel_y"), -dphi[k]);
        let (s, c) = phi[k].sin_cos();
        assert!((v("root_lin_vel_x") - (c * dx[k] + s * dy[k])).abs() < 1e-12);
        assert!((v("root_lin_vel_z") - (-s * dx[k] + c * dy[k])).abs() < 1e-12);
        for (leg, robot) in LEGS.iter().zip(["LF", "RF", "LH", "RH"]) {
            let row = &t["rows"][k];
            let col = |stem: &str| f(&row[column_index(&t, &format!("{stem}_{leg}"))]);
            assert_eq!(v(&format!("{leg}_hip_pos")), col("alpha"));
            assert_eq!(v(&format!("{leg}_knee_pos")), col("length"));
            assert_eq!(v(&format!("{leg}_hip_vel")), col("dalpha"));
            assert_eq!(v(&format!("{leg}_knee_vel")), col("dlength"));
            // The toe, back in the world frame, is the foot.
            let (lx, lz) = (v(&format!("{robot}_toe_pos_x")), v(&format!("{robot}_toe_pos_z")));
            assert_eq!(v(&format!("{robot}_toe_pos_y")), 0.0);
            assert!((x[k] + c * lx - s * lz - col("foot_x")).abs() < 1e-12);
            assert!((y[k] + s * lx + c * lz - col("foot_y")).abs() < 1e-12);
            // Toe rates: the rates of the body-frame toe positions (central
            // differences of the frames, inside one contact phase).
            if k > 0 && k + 1 < frames.len() {
                let name = format!("{robot}_toe_pos_x");
                let contact = column(&t, &format!("contact_{leg}"));
                if contact[k - 1] == contact[k] && contact[k] == contact[k + 1] {
                    let difference = (f(&frames[k + 1][at(&name)]) - f(&frames[k - 1][at(&name)])) / (2.0 * dt);
                    let rate = v(&format!("{robot}_toe_vel_x"));
                    assert!(
                        (difference - rate).abs() < 1e-3 * (1.0 + rate.abs()),
                        "{name} at {k}: {difference} vs {rate}"
                    );
                }
            }
        }
    }
    // A motion that does not loop is refused, naming the field.
    let r = fx
        .server
        .get(&format!(
            "/v1/orbits/{}/trajectory?mass_kg=12&leg_length_m={LEG}&format=amp&loop=false",
            fx.id
        ))
        .await;
    let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(p.to_string().contains("loop"), "{p}");
    fx.server.stop().await;
}

const MCAP_READER: &str = r#"
import json, sys
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
out = {"schemas": {}, "channels": {}, "trajectory": None, "contacts": []}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    header = reader.get_header()
    out["profile"] = header.profile
    for schema, channel, message, msg in reader.iter_decoded_messages():
        out["schemas"][channel.topic] = [schema.name, schema.encoding]
        out["channels"][channel.topic] = [channel.message_encoding, dict(channel.metadata)]
        if channel.topic == "/joint_trajectory":
            out["trajectory"] = {
                "log_time": message.log_time,
                "frame_id": msg.header.frame_id,
                "joint_names": list(msg.joint_names),
                "points": [{"positions": list(p.positions), "velocities": list(p.velocities),
                            "accelerations": list(p.accelerations), "effort": list(p.effort),
                            "sec": p.time_from_start.sec, "nanosec": p.time_from_start.nanosec}
                           for p in msg.points],
            }
        else:
            out["contacts"].append({
                "log_time": message.log_time, "sec": msg.stamp.sec, "nanosec": msg.stamp.nanosec,
                "legs": list(msg.legs), "contact": [bool(c) for c in msg.contact],
                "force_x": list(msg.force_x), "force_z": list(msg.force_z),
                "foot_x": list(msg.foot_x), "foot_z": list(msg.foot_z),
                "phase": msg.phase, "stride": msg.stride})
print(json.dumps(out))
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mcap_reads_back_as_ros2_joint_trajectory_and_contacts() {
    let Some(python) = python_with("mcap.reader, mcap_ros2.decoder") else {
        return;
    };
    let fx = fixture().await;
    let query = "rate_hz=500&strides=2&grid=exact";
    let t = fx.json(query).await;
    let r = fx.get(&format!("{query}&format=mcap")).await;
    assert_eq!(r.header("content-type"), Some("application/octet-stream"));
    let body = r.bytes().await;
    assert_eq!(&body[..8], b"\x89MCAP0\r\n");
    let m = run_python(&python, MCAP_READER, &body, ".mcap");
    assert_eq!(m["profile"], "ros2");
    assert_eq!(
        m["schemas"]["/joint_trajectory"],
        json!(["trajectory_msgs/msg/JointTrajectory", "ros2msg"])
    );
    assert_eq!(m["schemas"]["/contacts"], json!(["gaitd_msgs/msg/Contacts", "ros2msg"]));
    assert_eq!(m["channels"]["/contacts"][0], "cdr");
    let meta = &m["channels"]["/joint_trajectory"][1];
    assert_eq!(
        (meta["gait"].as_str(), meta["time_unit"].as_str()),
        (Some("PF"), Some("s"))
    );
    assert!(meta["joint_units"]
        .as_str()
        .unwrap()
        .starts_with("FL_hip=rad,FL_knee=m,"));
    assert_eq!(m["channels"]["/contacts"][1]["force_unit"], "N");
    let rows = t["rows"].as_array().unwrap().len();
    let time = column(&t, "t");
    let jt = &m["trajectory"];
    assert_eq!(
        jt["joint_names"],
        json!(["FL_hip", "FL_knee", "FR_hip", "FR_knee", "BL_hip", "BL_knee", "BR_hip", "BR_knee"])
    );
    let points = jt["points"].as_array().unwrap();
    assert_eq!(points.len(), rows);
    for (k, p) in points.iter().enumerate() {
        let from_start = p["sec"].as_f64().unwrap() + p["nanosec"].as_f64().unwrap() * 1e-9;
        assert!((from_start - time[k]).abs() < 1e-9, "{from_start} vs {}", time[k]);
        assert_eq!(p["effort"], json!([]));
        for (j, leg) in LEGS.iter().enumerate() {
            let row = &t["rows"][k];
            let col = |stem: &str| f(&row[column_index(&t, &format!("{stem}_{leg}"))]);
            assert_eq!(f(&p["positions"][2 * j]), col("alpha"));
            assert_eq!(f(&p["positions"][2 * j + 1]), col("length"));
            assert_eq!(f(&p["velocities"][2 * j]), col("dalpha"));
            assert_eq!(f(&p["velocities"][2 * j + 1]), col("dlength"));
            assert_eq!(f(&p["accelerations"][2 * j]), col("ddalpha"));
            assert_eq!(f(&p["accelerations"][2 * j + 1]), col("ddlength"));
        }
    }
    let contacts = m["contacts"].as_array().unwrap();
    assert_eq!(contacts.len(), rows);
    for (k, c) in contacts.iter().enumerate() {
        assert_eq!(c["legs"], json!(["LF", "RF", "LH", "RH"]));
        assert_eq!(c["log_time"].as_u64().unwrap(), (time[k] * 1e9).round() as u64);
        let stamp = c["sec"].as_f64().unwrap() + c["nanosec"].as_f64().unwrap() * 1e-9;
        assert!((stamp - time[k]).abs() < 1e-9);
        assert_eq!(f(&c["phase"]), column(&t, "phase")[k]);
        assert_eq!(f(&c["stride"]), column(&t, "stride")[k]);
        for (j, leg) in LEGS.iter().enumerate() {
            let row = &t["rows"][k];
            let col = |stem: &str| f(&row[column_index(&t, &format!("{stem}_{leg}"))]);
            assert_eq!(c["contact"][j].as_bool().unwrap(), col("contact") == 1.0);
            assert_eq!(f(&c["force_x"][j]), col("grf_x"));
            assert_eq!(f(&c["force_z"][j]), col("grf_y"));
            assert_eq!(f(&c["foot_x"][j]), col("foot_x"));
            assert_eq!(f(&c["foot_z"][j]), col("foot_y"));
        }
    }
    assert!(contacts.iter().any(|c| c["contact"][0] == true) && contacts.iter().any(|c| c["contact"][0] == false));
    fx.server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ocs2_mode_schedule_matches_the_contact_columns() {
    let fx = fixture().await;
    let query = "rate_hz=500&strides=2&grid=exact";
    let t = fx.json(query).await;
    let r = fx.get(&format!("{query}&format=ocs2")).await;
    assert_eq!(r.header("content-type"), Some("application/json"));
    let o: Value = r.json().await.unwrap();
    assert_eq!(o["legOrder"], json!(["LF", "RF", "LH", "RH"]));
    assert_eq!(o["time_unit"], "s");
    let modes: Vec<u64> = o["modeSequence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_u64().unwrap())
        .collect();
    let switching: Vec<f64> = o["switchingTimes"].as_array().unwrap().iter().map(f).collect();
    let inner: Vec<f64> = o["eventTimes"].as_array().unwrap().iter().map(f).collect();
    assert_eq!(switching.len(), modes.len() + 1);
    assert_eq!(inner, switching[1..switching.len() - 1]);
    assert_eq!(switching[0], 0.0);
    assert!((switching.last().unwrap() - 2.0 * f(&t["period"])).abs() < 1e-15);
    assert!(switching.windows(2).all(|w| w[0] < w[1]));
    assert!(modes.windows(2).all(|w| w[0] != w[1]));
    for (m, name) in modes.iter().zip(o["modeNames"].as_array().unwrap()) {
        let expected = match m {
            15 => "STANCE".to_string(),
            0 => "FLY".to_string(),
            _ => ["LF", "RF", "LH", "RH"]
                .iter()
                .enumerate()
                .filter(|(i, _)| m & (8 >> i) != 0)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("_"),
        };
        assert_eq!(name, &expected);
    }
    // At every sample away from a switch, the mode is the contact flags
    // (bit 3 LF ... bit 0 RH).
    let time = column(&t, "t");
    let contact: Vec<Vec<f64>> = LEGS.iter().map(|l| column(&t, &format!("contact_{l}"))).collect();
    let mut checked = 0;
    for (k, &tk) in time.iter().enumerate() {
        if switching.iter().any(|s| (s - tk).abs() < 1e-9) {
            continue;
        }
        let phase = switching.windows(2).position(|w| w[0] <= tk && tk < w[1]).unwrap();
        let flags: u64 = (0..4).map(|j| if contact[j][k] == 1.0 { 8 >> j } else { 0 }).sum();
        assert_eq!(modes[phase], flags, "at t = {tk}");
        checked += 1;
    }
    assert!(checked > time.len() / 2);
    // Every leg's events, as in the trajectory's table.
    let events = t["events"].as_array().unwrap();
    for (leg, robot) in LEGS.iter().zip(["LF", "RF", "LH", "RH"]) {
        for kind in ["touchdown", "liftoff"] {
            let expected: Vec<f64> = events
                .iter()
                .filter(|e| e["leg"] == *leg && e["kind"] == kind)
                .map(|e| f(&e["time"]))
                .collect();
            let got: Vec<f64> = o["legEvents"][robot][kind].as_array().unwrap().iter().map(f).collect();
            assert_eq!(got, expected, "{robot} {kind}");
        }
    }
    fx.server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn joint_space_columns_feed_every_format_and_bad_legs_are_named() {
    let fx = fixture().await;
    let legs = "thigh_m=0.16&shank_m=0.16";
    let plain = fx.json("rate_hz=500&grid=exact&loop=true").await;
    let t = fx.json(&format!("rate_hz=500&grid=exact&loop=true&{legs}")).await;
    let columns = t["columns"].as_array().unwrap();
    // 11 joint columns a leg after the 76 of the SLIP trajectory.
    assert_eq!(columns.len(), plain["columns"].as_array().unwrap().len() + 44);
    assert_eq!(
        t["rows"].as_array().unwrap().len(),
        plain["rows"].as_array().unwrap().len()
    );
    for leg in LEGS {
        for name in ["hip_angle", "knee_angle", "dhip_angle", "ddknee_angle", "joint_foot_y"] {
            column_index(&t, &format!("{name}_{leg}"));
        }
    }
    let hip = column(&t, "hip_angle_FL");
    let csv = fx
        .get(&format!("rate_hz=500&grid=exact&loop=true&format=csv&{legs}"))
        .await
        .text()
        .await
        .unwrap();
    assert_eq!(csv.lines().next().unwrap().split(',').count(), columns.len());

    // The joint formats take the two-link joints.
    let amp: Value = fx
        .get(&format!("rate_hz=500&grid=exact&{legs}&format=amp"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(amp["gaitd"]["joint_columns"][0], "hip_angle_FL");
    assert_eq!(amp["gaitd"]["joint_columns"][1], "knee_angle_FL");
    assert_eq!(amp["gaitd"]["joint_kinds"][1], "revolute");
    let npz = fx
        .get(&format!("rate_hz=500&grid=exact&loop=true&{legs}&format=npz"))
        .await
        .bytes()
        .await;
    let mcap = fx
        .get(&format!("rate_hz=500&grid=exact&loop=true&{legs}&format=mcap"))
        .await
        .bytes()
        .await;
    assert!(npz.starts_with(b"PK") && mcap.starts_with(b"\x89MCAP"));
    if let Some(python) = python_with("numpy") {
        let z = run_python(&python, NPZ_READER, &npz, ".npz");
        let read: Vec<f64> = z["arrays"]["hip_angle_FL"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(read, hip, "numpy reads the JSON's hip angles bit for bit");
    }

    // Bad legs: a problem naming the field as the query wrote it, with its
    // range in m: 400 for a value out of its range, 422 for fields that
    // do not go together.
    let path = |q: &str| format!("/v1/orbits/{}/trajectory?{q}", fx.id);
    let (bad, together) = (StatusCode::BAD_REQUEST, StatusCode::UNPROCESSABLE_ENTITY);
    for (query, status, field, allowed) in [
        (
            "mass_kg=12&leg_length_m=0.3&thigh_m=-1&shank_m=0.2",
            bad,
            "thigh_m",
            " m",
        ),
        (
            "mass_kg=12&leg_length_m=0.3&thigh_m=0.2",
            together,
            "shank_m",
            "thigh_m",
        ),
        (
            "mass_kg=12&leg_length_m=0.3&thigh_m=0.1&shank_m=0.1",
            bad,
            "shank_m",
            "0.3",
        ),
        (
            "mass_kg=12&leg_length_m=0.3&thigh_m=0.2&shank_m=0.2&clearance_m=1",
            bad,
            "clearance_m",
            " m",
        ),
        (
            "mass_kg=12&leg_length_m=0.3&thigh_m=0.2&shank_m=0.2&knee=sideways",
            bad,
            "knee",
            "forward or backward",
        ),
        (
            "mass_kg=12&leg_length_m=0.3&thigh=0.6&shank_m=0.2",
            together,
            "thigh",
            "thigh_m",
        ),
        ("thigh_m=0.2&shank_m=0.2", together, "thigh_m", "mass_kg"),
        ("clearance=0.1", together, "clearance", "thigh"),
    ] {
        let r = fx.server.get(&path(query)).await;
        assert_eq!(r.status(), status, "{query}");
        let p = problem(r, status).await;
        assert_eq!(p["field"], field, "{query}: {p}");
        assert!(p["allowed"].as_str().unwrap().contains(allowed), "{query}: {p}");
    }
    // A leg that cannot follow the orbit: a 422 with the leg and the time.
    // Swing feet held 0.15 m up shorten the swing legs below |thigh -
    // shank| = 0.24 m.
    let p = problem(
        fx.server
            .get(&path(
                "mass_kg=12&leg_length_m=0.3&thigh_m=0.28&shank_m=0.04&clearance_m=0.15",
            ))
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    let detail = p["detail"].as_str().unwrap();
    assert!(LEGS.iter().any(|leg| detail.contains(leg)), "{detail}");
    assert!(detail.contains(" s"), "the time in s: {detail}");
    fx.server.stop().await;
}
