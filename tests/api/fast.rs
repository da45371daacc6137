//! Fast answers (issue #12): trajectories rendered once and answered from
//! memory (ETag and 304, `Cache-Control`, gzip and br, the same bytes as
//! an uncached render, served while every evaluation slot is busy), and
//! `POST /v1/gaits` with `Prefer: wait=N` (RFC 7240). All in-process: the
//! bodies read are the router's own bytes, compressed when asked.

use std::io::Read as _;

use crate::harness::*;

/// The trajectory of [`PF_ORBIT`] as the core renders it, uncached.
fn uncached(
    rate_hz: f64,
    strides: usize,
    scaling: Option<&gaitd_core::robot::Scaling>,
) -> gaitd_core::trajectory::Trajectory {
    let model = gaitd_core::model::ModelParams::default().build().unwrap();
    gaitd_core::trajectory::sample(
        &model,
        &gaitd_core::orbit::OrbitVector::from(PF_ORBIT),
        rate_hz,
        strides,
        scaling,
    )
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_trajectory_has_an_etag_answers_if_none_match_with_304_and_is_immutable() {
    let (_dir, db) = temp_db();
    let id = store_the_reference_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let path = format!("/v1/orbits/{id}/trajectory?rate_hz=200&strides=2&format=csv");
    let first = server.get(&path).await;
    assert_eq!(first.status(), StatusCode::OK);
    let etag = first.header("etag").unwrap().to_string();
    assert!(etag.starts_with('"') && etag.ends_with('"'), "a strong tag: {etag}");
    assert_eq!(
        first.header("cache-control"),
        Some("public, max-age=31536000, immutable")
    );
    assert_eq!(first.header("content-type"), Some("text/csv; charset=utf-8"));
    let body = first.text().await.unwrap();
    // From the cache: the same bytes and tag.
    let again = server.get(&path).await;
    assert_eq!(again.header("etag"), Some(etag.as_str()));
    assert_eq!(again.text().await.unwrap(), body);
    // The tag back: 304, no body, the same tag and caching.
    for tags in [
        etag.clone(),
        format!("W/{etag}"),
        format!("\"other\", {etag}"),
        "*".into(),
    ] {
        let r = server.get_with(&path, &[("if-none-match", &tags)]).await;
        assert_eq!(r.status(), StatusCode::NOT_MODIFIED, "{tags}");
        assert_eq!(r.header("etag"), Some(etag.as_str()));
        assert_eq!(r.header("cache-control"), Some("public, max-age=31536000, immutable"));
        assert!(r.bytes().await.is_empty());
    }
    let other = server.get_with(&path, &[("if-none-match", "\"other\"")]).await;
    assert_eq!(other.status(), StatusCode::OK);
    // Another input, another tag; the tag is the same after a restart
    // (a function of the inputs, not of the process).
    let json = server
        .get(&format!("/v1/orbits/{id}/trajectory?rate_hz=200&strides=2"))
        .await;
    let json_tag = json.header("etag").unwrap().to_string();
    assert_ne!(json_tag, etag);
    server.stop().await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.get_with(&path, &[("if-none-match", &etag)]).await;
    assert_eq!(r.status(), StatusCode::NOT_MODIFIED);
    // Errors are not cached as immutable.
    let bad = server.get(&format!("/v1/orbits/{id}/trajectory?rate_hz=-1")).await;
    assert_eq!(bad.status(), StatusCode::BAD_REQUEST);
    assert_eq!(bad.header("cache-control"), None);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bodies_are_the_bytes_of_an_uncached_render_and_gzip_or_br_when_asked() {
    let (_dir, db) = temp_db();
    let id = store_the_reference_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let robot = gaitd_core::robot::Scaling::new(12.0, 0.3, 9.81).unwrap();
    for (query, rate, strides, scaling) in [
        ("rate_hz=500&strides=2", 500.0, 2, None),
        (
            "rate_hz=300&strides=1&mass_kg=12&leg_length_m=0.3",
            300.0,
            1,
            Some(&robot),
        ),
        // Over the cached size: streamed, the same bytes.
        ("rate_hz=10000&strides=1", 10_000.0, 1, None),
    ] {
        let expected = uncached(rate, strides, scaling);
        let csv_path = format!("/v1/orbits/{id}/trajectory?{query}&format=csv");
        let json_path = format!("/v1/orbits/{id}/trajectory?{query}");
        for _ in 0..2 {
            let csv = server.get(&csv_path).await.text().await.unwrap();
            assert!(csv == expected.to_csv(), "{query}: CSV differs from the core's");
            let json: Value = server.get(&json_path).await.json().await.unwrap();
            assert!(
                json == serde_json::to_value(&expected).unwrap(),
                "{query}: JSON differs from the core's"
            );
        }
        // gzip: decompressed, the same bytes; its own strong tag.
        let plain = server.get(&csv_path).await;
        let plain_tag = plain.header("etag").unwrap().to_string();
        let plain = plain.bytes().await;
        let zipped = server.get_with(&csv_path, &[("accept-encoding", "gzip")]).await;
        assert_eq!(zipped.status(), StatusCode::OK);
        assert_eq!(zipped.header("content-encoding"), Some("gzip"));
        assert!(zipped
            .header("vary")
            .unwrap()
            .to_ascii_lowercase()
            .contains("accept-encoding"));
        let zipped_tag = zipped.header("etag").unwrap().to_string();
        assert_eq!(zipped_tag, format!("{}-gzip\"", plain_tag.trim_end_matches('"')));
        let compressed = zipped.bytes().await;
        assert!(
            compressed.len() < plain.len() / 2,
            "{} of {}",
            compressed.len(),
            plain.len()
        );
        let mut unzipped = Vec::new();
        flate2::read::GzDecoder::new(&compressed[..])
            .read_to_end(&mut unzipped)
            .unwrap();
        assert!(unzipped == plain, "{query}: gzip decompresses to another body");
        // Its tag back is a 304 too.
        let r = server
            .get_with(
                &csv_path,
                &[("accept-encoding", "gzip"), ("if-none-match", &zipped_tag)],
            )
            .await;
        assert_eq!(r.status(), StatusCode::NOT_MODIFIED);
        assert_eq!(r.header("etag"), Some(zipped_tag.as_str()));
        let br = server.get_with(&json_path, &[("accept-encoding", "br")]).await;
        assert_eq!(br.header("content-encoding"), Some("br"));
        assert!(br.header("etag").unwrap().ends_with("-br\""));
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cached_trajectory_and_a_304_are_served_while_every_evaluation_slot_is_busy() {
    let (_dir, db) = temp_db();
    let id = store_the_reference_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let cached = format!("/v1/orbits/{id}/trajectory?rate_hz=500&strides=2&format=csv");
    let first = server.get(&cached).await;
    assert_eq!(first.status(), StatusCode::OK);
    assert!(first.headers().contains_key("etag"));
    let body = first.bytes().await;
    let other = format!("/v1/orbits/{id}/trajectory?rate_hz=400&strides=2&format=csv");
    let other_tag = server.get(&other).await.header("etag").unwrap().to_string();
    // Every slot taken: what is cached is still answered, and so is a
    // 304 for a trajectory rendered elsewhere (its tag needs no render):
    // here, by a second server on the same store whose cache is empty and
    // whose slots are held too.
    let held = server.hold_evaluations().await;
    let started = Instant::now();
    let hit = tokio::time::timeout(Duration::from_secs(5), server.get(&cached))
        .await
        .expect("a cached trajectory does not wait for a slot");
    assert_eq!(hit.status(), StatusCode::OK);
    assert_eq!(hit.bytes().await, body);
    let fresh = Server::start(&db, Arc::new(GateEngine::default())).await;
    let fresh_held = fresh.hold_evaluations().await;
    let not_modified = tokio::time::timeout(
        Duration::from_secs(5),
        fresh.get_with(&other, &[("if-none-match", &other_tag)]),
    )
    .await
    .expect("a 304 does not render");
    assert_eq!(not_modified.status(), StatusCode::NOT_MODIFIED);
    assert!(started.elapsed() < Duration::from_secs(5));
    drop(fresh_held);
    fresh.stop().await;
    // What is not cached waits for a slot, and gets it when one is free.
    let uncached = format!("/v1/orbits/{id}/trajectory?rate_hz=250&strides=2");
    {
        let waiting = server.get(&uncached);
        tokio::pin!(waiting);
        assert!(
            tokio::time::timeout(Duration::from_millis(300), &mut waiting)
                .await
                .is_err(),
            "an uncached trajectory took no slot"
        );
        drop(held);
        assert_eq!(waiting.await.status(), StatusCode::OK);
    }
    server.stop().await;
}

async fn post_gait(server: &Server, prefer: Option<&str>) -> (Response, Duration) {
    let headers: Vec<(&str, &str)> = prefer.map(|p| ("prefer", p)).into_iter().collect();
    let started = Instant::now();
    let response = server
        .post_with("/v1/gaits", &headers, &json!({"gait": "PF", "speed": PF_ORBIT[0]}))
        .await;
    (response, started.elapsed())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn prefer_wait_answers_a_quick_job_with_its_orbit() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    let (r, elapsed) = post_gait(&server, Some("wait=5")).await;
    assert_eq!(r.status(), StatusCode::OK, "{elapsed:?}");
    assert_eq!(r.header("preference-applied"), Some("wait=5"));
    assert!(r.header("location").is_none());
    let answer: Value = r.json().await.unwrap();
    // The same body as the same POST answered from the store afterwards,
    // and the orbit of the job's result link.
    let (again, _) = post_gait(&server, None).await;
    assert_eq!(again.status(), StatusCode::OK);
    assert!(again.headers().get("preference-applied").is_none());
    assert_eq!(again.json::<Value>().await.unwrap(), answer);
    let orbit: Value = server
        .get(answer["links"]["self"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    for (key, value) in answer.as_object().unwrap() {
        if key != "orbits" {
            assert_eq!(&orbit[key], value, "{key}");
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn prefer_wait_gives_a_slow_job_202_after_the_wait_and_never_waits_past_the_cap() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    // Not a valid wait: ignored, 202 at once.
    for prefer in ["wait=soon", "wait=-1", "respond-async"] {
        let (r, elapsed) = post_gait(&server, Some(prefer)).await;
        assert_eq!(r.status(), StatusCode::ACCEPTED, "{prefer}");
        assert!(r.header("preference-applied").is_none(), "{prefer}");
        assert!(elapsed < Duration::from_secs(1), "{prefer}: {elapsed:?}");
    }
    let (r, elapsed) = post_gait(&server, Some("wait=1")).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    assert_eq!(r.header("preference-applied"), Some("wait=1"));
    let location = r.header("location").unwrap().to_string();
    assert!(location.starts_with("/v1/jobs/"), "{location}");
    assert!(
        elapsed >= Duration::from_secs(1) && elapsed < Duration::from_secs(3),
        "{elapsed:?}"
    );
    // Past the cap: waits the cap, no more.
    let (r, elapsed) = post_gait(&server, Some("wait=600")).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    assert_eq!(r.header("preference-applied"), Some("wait=10"));
    assert_eq!(r.header("location"), Some(location.as_str()));
    assert!(
        elapsed >= Duration::from_secs(10) && elapsed < Duration::from_secs(12),
        "{elapsed:?}"
    );
    server.stop().await;
}

/// The stand-in atlas as the atlas of the bounding subspace; the whole
/// atlas is held until the server stops.
#[derive(Default)]
struct TargetedOnly(ReferenceEngine);

impl Engine for TargetedOnly {
    fn atlas(&self, _model: &Model, _max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        while !observer.cancelled() {
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(AtlasError::Cancelled)
    }

    fn targeted(
        &self,
        model: &Model,
        max_speed: f64,
        scope: gaitd_core::gait::Subspace,
        observer: &dyn Observer,
    ) -> Result<Option<Atlas>, AtlasError> {
        let mut atlas = self.0.atlas(model, max_speed, observer)?;
        atlas.scope = Some(scope);
        Ok(Some(atlas))
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn prefer_wait_answers_an_absent_gait_of_the_targeted_atlas_with_its_422() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(TargetedOnly::default())).await;
    // Bounding where the (targeted) atlas has only pronking: the job
    // fails at once; the whole atlas is not stored, so the answer is the
    // job's own failure.
    let body = json!({"gait": "BG", "speed": PF_ORBIT[0]});
    let r = server.post_with("/v1/gaits", &[("prefer", "wait=5")], &body).await;
    assert_eq!(r.header("preference-applied"), Some("wait=5"));
    let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(p["type"], "/problems/gait-absent", "{p}");
    assert!(p["intervals"].is_array(), "{p}");
    assert!(p["detail"].as_str().unwrap().contains("BG"), "{p}");
    // A robot's request gets the intervals in m/s too.
    let robot = json!({
        "robot": {"mass_kg": 12.0, "leg_length_m": 0.3, "leg_stiffness_n_per_m": 3924.0,
                  "pitch_inertia_kg_m2": 2.16, "com_from_hind_hip_m": 0.15, "swing_frequency_hz": 4.07},
        "gait": "BG", "speed_m_per_s": 1.0
    });
    let r = server.post_with("/v1/gaits", &[("prefer", "wait=5")], &robot).await;
    let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(p["intervals_m_per_s"].is_array(), "{p}");
    server.stop().await;
}
