//! Several `gaitd serve` replicas on one PostgreSQL database (issue #17):
//! the real binary, three processes, the real numerical core, and the
//! table read behind their backs to see who ran what.
//!
//! Needs a PostgreSQL server: its URL in `GAITD_TEST_POSTGRES` (`.ci/run`
//! starts one with `.ci/postgres`); each test makes a database of its own
//! on it. Without it the tests say so and pass, but under `CI=true` they
//! fail.

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use sqlx::PgPool;

#[path = "common/postgres.rs"]
mod postgres;

/// The test server's URL, or `None` (then the test is skipped, outside CI).
fn postgres_server() -> Option<String> {
    match std::env::var("GAITD_TEST_POSTGRES") {
        Ok(url) => Some(url),
        Err(_) if std::env::var("CI").as_deref() == Ok("true") => {
            panic!("GAITD_TEST_POSTGRES is not set: the replica tests need a PostgreSQL server under CI")
        }
        Err(_) => {
            eprintln!("skipped: GAITD_TEST_POSTGRES is not set (`.ci/postgres start DIR` starts a server)");
            None
        }
    }
}

/// Three replicas (`r1`, `r2`, `r3`) on a new database of the server, a
/// client for them, a pool on the database, and their logs.
struct Cluster {
    replicas: Vec<Replica>,
    client: reqwest::Client,
    pool: PgPool,
    logs: tempfile::TempDir,
}

impl Cluster {
    /// Starts the three with a lease of `lease_secs`.
    async fn start(server: &str, lease_secs: u64) -> Cluster {
        let name = format!("gaitd_r_{}", uuid::Uuid::new_v4().simple());
        let database = postgres::database_on(server, &name).await;
        let logs = tempfile::tempdir().unwrap();
        let mut replicas = Vec::new();
        for name in ["r1", "r2", "r3"] {
            replicas.push(Replica::start(name, &database, lease_secs, logs.path()).await);
        }
        Cluster {
            replicas,
            client: reqwest::Client::new(),
            pool: PgPool::connect(&database).await.unwrap(),
            logs,
        }
    }

    /// Asks the first replica for a whole off-centre atlas (lb = 0.4:
    /// seconds of work); the job's id.
    async fn slow_atlas_job(&self) -> String {
        let r = self
            .client
            .post(self.replicas[0].url("/v1/models"))
            .json(&json!({"model": {"lb": 0.4}}))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 202);
        r.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_string()
    }
}

/// One `gaitd serve` process.
struct Replica {
    name: String,
    base: String,
    child: Child,
}

impl Replica {
    /// Starts replica `name` on `database` with a lease of `lease_secs`,
    /// one worker, and waits until it answers; its log goes to `logs`.
    async fn start(name: &str, database: &str, lease_secs: u64, logs: &Path) -> Replica {
        let port = {
            let listener = TcpListener::bind("127.0.0.1:0").unwrap();
            listener.local_addr().unwrap().port()
        };
        let log = std::fs::File::create(logs.join(format!("{name}.log"))).unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_gaitd"))
            .args(["serve", "--addr", &format!("127.0.0.1:{port}")])
            .env("GAITD_DB", database)
            .env("GAITD_REPLICA_ID", name)
            .env("GAITD_LEASE_SECS", lease_secs.to_string())
            .env("GAITD_JOBS", "1")
            .env("RUST_LOG", "gaitd=info")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap();
        let replica = Replica {
            name: name.to_string(),
            base: format!("http://127.0.0.1:{port}"),
            child,
        };
        let client = reqwest::Client::new();
        let deadline = Instant::now() + Duration::from_secs(30);
        while client
            .get(format!("{}/healthz", replica.base))
            .send()
            .await
            .map_or(true, |r| !r.status().is_success())
        {
            assert!(Instant::now() < deadline, "replica {name} did not start");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        replica
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }
}

impl Drop for Replica {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Polls `GET /v1/jobs/{id}` on `replica` until the job has ended; the
/// job.
async fn ended(client: &reqwest::Client, replica: &Replica, id: &str, limit: Duration) -> Value {
    let deadline = Instant::now() + limit;
    loop {
        let job: Value = client
            .get(replica.url(&format!("/v1/jobs/{id}")))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if !matches!(job["status"].as_str(), Some("queued" | "running")) {
            return job;
        }
        assert!(Instant::now() < deadline, "job {id} has not ended: {job}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The jobs that match `filter` (SQL) in the table: how many, their
/// least and most attempts, and how many replicas ran them.
async fn job_runs(pool: &PgPool, filter: &str) -> (i64, i64, i64, i64) {
    sqlx::query_as(&format!(
        "SELECT COUNT(*), MIN(attempts), MAX(attempts), COUNT(DISTINCT lease_owner) FROM jobs WHERE {filter}"
    ))
    .fetch_one(pool)
    .await
    .unwrap()
}

/// 30 distinct models POSTed round-robin to three replicas: each is
/// computed exactly once (one job per request, one attempt each, in the
/// table), all three replicas take part, an identical request sent to
/// all three at once is one job, and a cached orbit is served the same by
/// every replica.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_replicas_share_one_queue_and_compute_each_request_once() {
    let Some(server) = postgres_server() else { return };
    let cluster = Cluster::start(&server, 30).await;
    let (replicas, client, pool) = (&cluster.replicas, &cluster.client, &cluster.pool);

    let mut jobs = Vec::new();
    for i in 0..30 {
        let replica = &replicas[i % 3];
        let body = json!({"model": {"k": 10.0 + 0.05 * i as f64}, "gait": "PF", "speed": 1.0});
        let r = client.post(replica.url("/v1/gaits")).json(&body).send().await.unwrap();
        assert_eq!(r.status(), 202, "request {i} to {}", replica.name);
        let job: Value = r.json().await.unwrap();
        jobs.push(job["id"].as_str().unwrap().to_string());
    }
    // The same new request to all three at once: one job.
    let same = json!({"model": {"k": 9.5}, "gait": "PF", "speed": 1.0});
    let posts = replicas
        .iter()
        .map(|r| client.post(r.url("/v1/gaits")).json(&same).send());
    let mut same_ids = Vec::new();
    for r in futures_util::future::join_all(posts).await {
        let job: Value = r.unwrap().json().await.unwrap();
        same_ids.push(job["id"].as_str().unwrap().to_string());
    }
    assert!(same_ids.iter().all(|id| *id == same_ids[0]), "{same_ids:?}");
    jobs.push(same_ids[0].clone());

    let mut orbits = Vec::new();
    for (i, id) in jobs.iter().enumerate() {
        let job = ended(client, &replicas[(i + 1) % 3], id, Duration::from_secs(120)).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        orbits.push(job["result_orbit"].as_i64().unwrap());
    }

    let (count, min_attempts, max_attempts, owners) = job_runs(pool, "kind = 'gait'").await;
    assert_eq!(count, 31, "one job per request");
    assert_eq!((min_attempts, max_attempts), (1, 1), "no job ran twice");
    assert_eq!(owners, 3, "every replica took part");
    let distinct: i64 = sqlx::query_scalar("SELECT COUNT(DISTINCT model_id) FROM jobs")
        .fetch_one(pool)
        .await
        .unwrap();
    assert_eq!(distinct, 31);

    // A cached orbit reads the same from every replica, and the request
    // that made it is answered from the cache by each.
    let first = &orbits[0];
    let mut bodies = Vec::new();
    for replica in replicas {
        let r = client
            .get(replica.url(&format!("/v1/orbits/{first}")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        bodies.push(r.bytes().await.unwrap());
        let body = json!({"model": {"k": 10.0}, "gait": "PF", "speed": 1.0});
        let r = client.post(replica.url("/v1/gaits")).json(&body).send().await.unwrap();
        assert_eq!(r.status(), 200, "{} answers from the cache", replica.name);
        let answer: Value = r.json().await.unwrap();
        assert_eq!(answer["id"].as_i64(), Some(*first), "{answer}");
    }
    assert!(bodies.iter().all(|b| *b == bodies[0]));
}

/// The replica running `id`, once the job computes.
async fn running_owner(pool: &PgPool, id: &str) -> String {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let row: Option<(String, Option<String>)> =
            sqlx::query_as("SELECT status, lease_owner FROM jobs WHERE id = $1")
                .bind(id)
                .fetch_optional(pool)
                .await
                .unwrap();
        if let Some((status, Some(owner))) = row {
            if status == "running" {
                return owner;
            }
        }
        assert!(Instant::now() < deadline, "nobody claimed job {id}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A cancel sent to a replica that does not run the job stops it on the
/// one that does, at that one's next lease renewal.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancel_sent_to_any_replica_stops_the_job_where_it_runs() {
    let Some(server) = postgres_server() else { return };
    let lease = 3;
    let cluster = Cluster::start(&server, lease).await;
    let (replicas, client, pool) = (&cluster.replicas, &cluster.client, &cluster.pool);
    let id = cluster.slow_atlas_job().await;
    let owner = running_owner(pool, &id).await;
    let other = replicas.iter().find(|r| r.name != owner).unwrap();
    let asked = Instant::now();
    let r = client
        .post(other.url(&format!("/v1/jobs/{id}/cancel")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202, "a running job is asked to stop");
    // The owner sees it within a renewal (a third of the lease) and stops;
    // its end is recorded as cancelled, with no atlas stored.
    let deadline = asked + Duration::from_secs(lease);
    loop {
        let (status, lease_until): (String, Option<String>) =
            sqlx::query_as("SELECT status, lease_until::text FROM jobs WHERE id = $1")
                .bind(&id)
                .fetch_one(pool)
                .await
                .unwrap();
        assert_eq!(status, "cancelled");
        if lease_until.is_none() {
            break;
        }
        assert!(Instant::now() < deadline, "the owner {owner} did not stop");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let stopped_after = asked.elapsed();
    let log = std::fs::read_to_string(cluster.logs.path().join(format!("{owner}.log"))).unwrap();
    assert!(
        log.lines()
            .any(|l| l.contains("job finished") && l.contains("cancelled")),
        "{log}"
    );
    let atlas: String =
        sqlx::query_scalar("SELECT atlas_status FROM models WHERE id = (SELECT model_id FROM jobs WHERE id = $1)")
            .bind(&id)
            .fetch_one(pool)
            .await
            .unwrap();
    assert_eq!(atlas, "none");
    eprintln!(
        "{owner} stopped the job {stopped_after:?} after {} was asked",
        other.name
    );
}

/// kill -9 of the replica running a job: another replica claims it once
/// the lease has run out, runs it again, and the answer arrives.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_of_a_killed_replica_is_taken_over_after_its_lease() {
    let Some(server) = postgres_server() else { return };
    let lease = 2;
    let mut cluster = Cluster::start(&server, lease).await;
    let id = cluster.slow_atlas_job().await;

    // Who runs it, once it computes.
    let owner = running_owner(&cluster.pool, &id).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let victim = cluster.replicas.iter().position(|r| r.name == owner).unwrap();
    cluster.replicas[victim].child.kill().unwrap();
    cluster.replicas[victim].child.wait().unwrap();
    let killed = Instant::now();
    let (replicas, client, pool) = (&cluster.replicas, &cluster.client, &cluster.pool);

    // Another replica takes it within the lease (and a poll).
    let deadline = killed + Duration::from_secs(lease + 5);
    let taker = loop {
        let (owner_now, attempts): (Option<String>, i64) =
            sqlx::query_as("SELECT lease_owner, attempts FROM jobs WHERE id = $1")
                .bind(&id)
                .fetch_one(pool)
                .await
                .unwrap();
        if attempts == 2 {
            break owner_now.unwrap();
        }
        assert!(Instant::now() < deadline, "the job was not taken over");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let taken_after = killed.elapsed();
    assert_ne!(taker, owner);
    assert!(
        taken_after <= Duration::from_secs(lease + 2),
        "taken over after {taken_after:?}"
    );
    let survivor = &replicas[(victim + 1) % 3];
    let job = ended(client, survivor, &id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let model: Value = client
        .get(survivor.url(job["links"]["model"].as_str().unwrap()))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "ready", "{model}");
    eprintln!("job taken over by {taker} {taken_after:?} after {owner} was killed");
}

/// A sweep of 50 models posted to one replica: every point an atlas job
/// computed once, by all three replicas, and the same table from each.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_of_fifty_models_is_shared_by_all_three_replicas() {
    let Some(server) = postgres_server() else { return };
    let cluster = Cluster::start(&server, 30).await;
    let (replicas, client, pool) = (&cluster.replicas, &cluster.client, &cluster.pool);
    let body = json!({"grid": {"k": [9.0, 11.0, 50]}});
    let r = client
        .post(replicas[0].url("/v1/sweeps"))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(600);
    let sweep = loop {
        let sweep: Value = client
            .get(replicas[1].url(&location))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if sweep["status"] != "running" {
            break sweep;
        }
        assert!(
            Instant::now() < deadline,
            "the sweep did not finish: {}",
            sweep["progress"]
        );
        tokio::time::sleep(Duration::from_millis(250)).await;
    };
    assert_eq!(sweep["status"], "succeeded", "{}", sweep["progress"]);
    assert_eq!(sweep["progress"]["succeeded"], 50, "{}", sweep["progress"]);

    let (count, min_attempts, max_attempts, owners) = job_runs(pool, "sweep_id IS NOT NULL").await;
    assert_eq!(count, 50, "one job per point");
    assert_eq!((min_attempts, max_attempts), (1, 1), "no point ran twice");
    assert_eq!(owners, 3, "every replica took part");

    // The same table from every replica.
    let mut tables = Vec::new();
    for replica in replicas {
        let r = client
            .get(replica.url(&format!("{location}?format=csv")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        tables.push(r.text().await.unwrap());
    }
    assert!(tables.iter().all(|t| *t == tables[0]));
    assert!(tables[0].lines().count() > 50, "{}", tables[0]);
}

/// How many atlases `replica` computed (its `gaitd_atlas_seconds` count).
async fn atlases_computed(client: &reqwest::Client, replica: &Replica) -> u64 {
    let text = client
        .get(replica.url("/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    text.lines()
        .find(|l| l.starts_with("gaitd_atlas_seconds_count"))
        .and_then(|l| l.split_whitespace().last())
        .map_or(0, |n| n.parse().unwrap())
}

/// Two different jobs on one new model (its atlas, and a sweep through
/// it) sent to two replicas at once: each replica claims one, and the
/// model's atlas is computed once, the other job taking it from the table.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_jobs_on_one_new_model_on_two_replicas_compute_its_atlas_once() {
    let Some(server) = postgres_server() else { return };
    let cluster = Cluster::start(&server, 30).await;
    let (replicas, client, pool) = (&cluster.replicas, &cluster.client, &cluster.pool);
    let model = json!({"lb": 0.45});
    let (atlas, sweep) = futures_util::future::join(
        client
            .post(replicas[0].url("/v1/models"))
            .json(&json!({ "model": model }))
            .send(),
        client
            .post(replicas[1].url("/v1/sweeps"))
            .json(&json!({ "model": model, "points": [{}] }))
            .send(),
    )
    .await;
    let atlas: Value = atlas.unwrap().json().await.unwrap();
    let sweep: Value = sweep.unwrap().json().await.unwrap();
    let sweep_job = sweep["table"][0]["job_id"].as_str().unwrap().to_string();
    let atlas_job = atlas["id"].as_str().unwrap().to_string();
    assert_ne!(atlas_job, sweep_job);
    for id in [&atlas_job, &sweep_job] {
        let job = ended(client, &replicas[2], id, Duration::from_secs(120)).await;
        assert_eq!(job["status"], "succeeded", "{job}");
    }
    let owners: i64 = sqlx::query_scalar("SELECT COUNT(DISTINCT lease_owner) FROM jobs")
        .fetch_one(pool)
        .await
        .unwrap();
    assert_eq!(owners, 2, "each job ran on the replica it was sent to");
    let mut computed = 0;
    for replica in replicas {
        computed += atlases_computed(client, replica).await;
    }
    assert_eq!(computed, 1, "the atlas was computed once");
}
