//! Existence maps: `POST /v1/maps` and `GET /v1/maps/{id}`: refusals that
//! name the field, a map job (progress, result as JSON and CSV, cache)
//! whose intervals are the core's own.

use crate::harness::*;

#[tokio::test]
async fn a_map_request_names_the_field_at_fault() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let cases = [
        (
            json!({"axes": {"colour": [1, 2, 3]}}),
            StatusCode::BAD_REQUEST,
            "axes.colour",
        ),
        (json!({"axes": [1, 2]}), StatusCode::BAD_REQUEST, "axes"),
        (
            json!({"axes": {"J": [2.0, 1.0, 3]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "axes.pitch_inertia",
        ),
        (
            json!({"axes": {"J": [1.0, 2.0, 65]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "axes.pitch_inertia.samples",
        ),
        (
            json!({"axes": {"J": [1.0, 2.0, 64], "k": [5, 15, 64]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "axes",
        ),
        (
            json!({"axes": {"J": [1.0, 2.0, 3]}, "gait": "XX"}),
            StatusCode::BAD_REQUEST,
            "gait",
        ),
        (
            json!({"robot": twelve_kg_robot(), "axes": {"pitch_inertia": [1.0, 2.0, 3]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "axes.pitch_inertia",
        ),
    ];
    for (body, status, field) in cases {
        let r = server.post("/v1/maps", &body).await;
        assert_eq!(r.status(), status, "{body}");
        let p = problem(r, status).await;
        assert!(p["field"].as_str().is_some_and(|f| f.starts_with(field)), "{body}: {p}");
    }
    // A member the spec types without null, given as null.
    let null_gait = json!({"axes": {"J": [1.9, 2.1, 3]}, "gait": null});
    problem(server.post("/v1/maps", &null_gait).await, StatusCode::BAD_REQUEST).await;
    let r = server.get("/v1/maps/1").await;
    assert_eq!(r.status(), StatusCode::NOT_FOUND);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_a_map_job_gives_each_gait_s_intervals_per_sample() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let body = json!({"model": {}, "axes": {"pitch_inertia": [1.9, 2.1, 3]}, "gait": "BG"});
    let r = server.post("/v1/maps", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(300), |j| {
            status_of(j) != "queued" && status_of(j) != "running"
        })
        .await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    assert_eq!(job["kind"], "map");
    assert_eq!(job["progress"]["fraction"], 1.0);
    let id = job["result_map"].as_i64().expect("result_map");
    let answer: Value = server.get(&format!("/v1/maps/{id}")).await.json().await.unwrap();
    let points = answer["map"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 3, "{answer}");
    // Each sample's BG interval is the one the core's own solve window
    // gives on that model: its lower end the located fold of its atlas.
    for point in points {
        let j = f(&point["values"][0]);
        let params = gaitd_core::model::ModelParams {
            pitch_inertia: j,
            ..Default::default()
        };
        let atlas = gaitd_core::atlas::compute(
            &params.build().unwrap(),
            &gaitd_core::AtlasOptions {
                scope: gaitd_core::scope_of(gaitd_core::Gait::BG),
                ..Default::default()
            },
            &gaitd_core::Silent,
        )
        .unwrap();
        let ends = gaitd_core::sensitivity::interval_ends(&atlas, gaitd_core::Gait::BG);
        let fold = ends.iter().find(|e| e.lower).expect("BG's lower end");
        let bg = point["gaits"]
            .as_array()
            .unwrap()
            .iter()
            .find(|g| g["gait"] == "BG")
            .unwrap_or_else(|| panic!("{point}"));
        let lower = f(&bg["intervals"][0]["lower"]["speed"]);
        assert!((lower - fold.speed).abs() < 1e-9, "J = {j}: {lower} vs {}", fold.speed);
    }
    // The CSV: a header and one row per sample (BG has one interval each).
    let r = server.get(&format!("/v1/maps/{id}?format=csv")).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.header("content-type").unwrap().starts_with("text/csv"));
    let csv = r.text().await.unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("pitch_inertia,gait,lower_speed"), "{csv}");
    assert_eq!(lines.len(), 4, "{csv}");
    // Cached.
    let r = server.post("/v1/maps", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let cached: Value = r.json().await.unwrap();
    assert_eq!(cached["id"], id);
    assert_eq!(cached["map"], answer["map"]);
    server.stop().await;
}
