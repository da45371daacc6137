//! Robots in SI units: `POST /v1/gaits` with `robot` and `speed_m_per_s`,
//! answers and links that keep the scaling.

use crate::harness::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_a_robot_gets_its_orbit_and_trajectory_in_si_units() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let speed_m_per_s = 5.0 * speed_unit();
    let body = json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_m_per_s": speed_m_per_s});

    // A job, whose Location keeps the robot's scaling.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(
        location,
        format!(
            "/v1/jobs/{}?mass_kg=12&leg_length_m=0.3&gravity=9.81",
            job["id"].as_str().unwrap()
        )
    );
    assert_eq!(job["links"]["self"], location.as_str());
    assert_eq!(job["robot"], twelve_kg_robot());
    // The conversion is rounded to 12 digits: exactly the reference model,
    // at exactly apex speed 5.
    assert_eq!(job["parameters_used"], json!(gaitd_core::model::ModelParams::default()));
    assert_eq!(job["speed"], 5.0);
    assert_eq!(f(&job["si"]["requested_speed_m_per_s"]), speed_m_per_s);
    let job = server
        .wait_job(&location, Duration::from_secs(600), |j| {
            status_of(j) != "queued" && status_of(j) != "running"
        })
        .await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    let result = job["links"]["result"].as_str().unwrap();
    assert!(
        result.ends_with("?mass_kg=12&leg_length_m=0.3&gravity=9.81"),
        "{result}"
    );

    // The job's result in SI units.
    let details: Value = server.get(result).await.json().await.unwrap();
    assert_eq!(details["gait"], "BG");
    assert_si_figures(&details);
    assert_relative(f(&details["si"]["speed_m_per_s"]), speed_m_per_s, "apex speed");
    assert_eq!(
        details["parameters_used"],
        json!(gaitd_core::model::ModelParams::default())
    );
    assert_eq!(details["timing"]["scaled"], true);
    assert_relative(
        f(&details["timing"]["period"]),
        f(&details["si"]["period_s"]),
        "timing period",
    );

    // The same request now answers 200 from the cache, in SI units.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let orbit: Value = r.json().await.unwrap();
    assert_eq!(orbit["id"], details["id"]);
    assert_si_figures(&orbit);
    assert_eq!(orbit["robot"], twelve_kg_robot());
    assert_eq!(
        orbit["parameters_used"],
        json!(gaitd_core::model::ModelParams::default())
    );
    assert_eq!(f(&orbit["si"]["requested_speed_m_per_s"]), speed_m_per_s);
    assert_eq!(orbit["links"]["self"], result);

    // Its trajectory link gives SI units with no conversion by the client.
    let link = orbit["links"]["trajectory"].as_str().unwrap();
    assert!(
        link.ends_with("/trajectory?mass_kg=12&leg_length_m=0.3&gravity=9.81"),
        "{link}"
    );
    let t: Value = server.get(&format!("{link}&rate_hz=1000")).await.json().await.unwrap();
    assert_eq!(t["scaled"], true);
    let names: Vec<&str> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    let col = |name: &str| names.iter().position(|n| *n == name).unwrap();
    assert_eq!(t["columns"][col("t")]["unit"], "s");
    assert_eq!(t["columns"][col("y")]["unit"], "m");
    assert_eq!(t["columns"][col("dx")]["unit"], "m/s");
    let period_s = f(&orbit["si"]["period_s"]);
    assert_relative(f(&t["period"]), period_s, "trajectory period");
    let rows = t["rows"].as_array().unwrap();
    assert_relative(
        f(&rows[0][col("dx")]),
        f(&orbit["si"]["speed_m_per_s"]),
        "dx at the apex",
    );
    assert_relative(f(&rows[0][col("y")]), v0(&orbit, 1) * LEG, "apex height");
    assert_relative(f(&rows[rows.len() - 1][col("t")]), period_s, "last sample time");
    let mean = f(&t["stride_displacement"]) / period_s;
    assert!(
        (mean - f(&orbit["si"]["mean_speed_m_per_s"])).abs() < 1e-6,
        "x(T)/T is the mean speed: {mean}"
    );

    // The robot is the reference model: a request in the model's units
    // shares the cached orbit.
    let r = server.post("/v1/gaits", &json!({"gait": "BG", "speed": 5.0})).await;
    assert_eq!(r.status(), StatusCode::OK);
    let plain: Value = r.json().await.unwrap();
    assert_eq!(plain["id"], orbit["id"]);
    assert!(plain.get("si").is_none() && plain.get("robot").is_none(), "{plain}");
    assert_eq!(
        plain["links"]["trajectory"],
        format!("/v1/orbits/{}/trajectory", orbit["id"])
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_absent_gait_of_a_robot_is_reported_in_m_per_s() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    // The stand-in atlas has PF only at PF_ORBIT's apex speed.
    let body = json!({"robot": twelve_kg_robot(), "gait": "PF", "speed_m_per_s": 3.0 * speed_unit()});
    // (One orbit is a zero-width run, which intervals leave out: the
    // intervals are empty in both units.)
    let check = |p: &Value| {
        assert_eq!(p["type"], "/problems/gait-absent");
        assert_eq!(p["field"], "speed_m_per_s");
        assert_eq!(p["intervals"], json!([]));
        assert_eq!(p["intervals_m_per_s"], json!([]));
        let detail = p["detail"].as_str().unwrap();
        assert!(
            detail.contains(&format!("{:.4} m/s (apex speed 3)", 3.0 * speed_unit())),
            "{detail}"
        );
    };

    // Before the atlas is known: a job, which fails with the problem in m/s
    // when polled at its Location.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    check(&job["error"]);
    assert_relative(f(&job["si"]["speed_m_per_s"]), 3.0 * speed_unit(), "job speed");
    // Without the scaling the job is in the model's units.
    let plain: Value = server
        .get(location.split('?').next().unwrap())
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(plain["error"]["field"], "speed");
    assert!(plain["error"].get("intervals_m_per_s").is_none(), "{plain}");

    // With the atlas known, at once.
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
    check(&p);
    // In the model's units, as before.
    let p = problem(
        server.post("/v1/gaits", &json!({"gait": "PF", "speed": 3.0})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "speed");
    assert_eq!(p["intervals"], json!([]));
    assert!(p.get("intervals_m_per_s").is_none(), "{p}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_absent_gait_of_a_robot_gets_the_speeds_where_it_exists_in_m_per_s() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(PronkingRunEngine)).await;
    let (low, high) = (PF_ORBIT[0], PF_ORBIT[0] + 0.1);
    let body = json!({"robot": twelve_kg_robot(), "gait": "PF", "speed_m_per_s": 3.0 * speed_unit()});
    let r = server.post("/v1/gaits", &body).await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(p["type"], "/problems/gait-absent");
    let interval = |v: &Value| (f(&v[0][0]), f(&v[0][1]));
    assert_eq!(p["intervals"].as_array().unwrap().len(), 1, "{p}");
    let (a, b) = interval(&p["intervals"]);
    assert_relative(a, low, "interval start");
    assert_relative(b, high, "interval end");
    let (a_si, b_si) = interval(&p["intervals_m_per_s"]);
    assert_relative(a_si, a * speed_unit(), "interval start in m/s");
    assert_relative(b_si, b * speed_unit(), "interval end in m/s");
    let detail = p["detail"].as_str().unwrap();
    assert!(detail.contains("m/s"), "{detail}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_an_absent_bounding_of_a_robot_says_what_moves_it_there() {
    // The README robot bounds from 7.25 m/s; asked at 2 m/s, the 422 says
    // where BG starts (a fold) and which fields lower it, in m/s per unit
    // of the robot's own fields, with the exact numbers in model units.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let body = json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_m_per_s": 2.0});
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(120), |j| status_of(j) == "failed")
        .await;
    // Asked again: once the model's whole atlas is stored (computed in the
    // background after the targeted one), a 422 at once, from it.
    let mut again = None;
    for _ in 0..120 {
        let r = server.post("/v1/gaits", &body).await;
        if r.status() == StatusCode::UNPROCESSABLE_ENTITY {
            again = Some(r.json::<Value>().await.unwrap());
            break;
        }
        let location = r.headers()["location"].to_str().unwrap().to_string();
        server
            .wait_job(&location, Duration::from_secs(120), |j| status_of(j) == "failed")
            .await;
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    for p in [job["error"].clone(), again.expect("a 422")] {
        assert_eq!(p["type"], "/problems/gait-absent", "{p}");
        let advice = p["advice"].as_str().unwrap_or_else(|| panic!("no advice: {p}"));
        assert!(
            advice.starts_with("BG starts at 7.19"),
            "the located fold, just below the slowest sample at 7.20: {advice}"
        );
        assert!(advice.contains("m/s per"), "{advice}");
        let s = &p["sensitivities"];
        assert_eq!(s["kind"]["kind"], "fold", "{s}");
        assert_eq!(s["lower"], true);
        let derivatives = s["derivatives"].as_array().unwrap();
        let j = derivatives
            .iter()
            .find(|d| d[0] == "pitch_inertia")
            .expect("pitch inertia moves it");
        assert!(f(&j[1]) > 0.0, "a smaller pitch inertia lowers the fold: {s}");
    }
    server.stop().await;
}
