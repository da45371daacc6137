//! The browser viewer at `GET /`, end to end, as a user meets it: the real
//! `gaitd serve` binary on loopback with a fresh database, headless
//! Chromium driven through chromedriver (WebDriver, `fantoccini`). The
//! page computes the reference model's atlas on load; the test checks the
//! bifurcation diagram's gaits and labelled points, selects a BG orbit,
//! plays and pauses its animation, reads the footfall plot, downloads the
//! trajectory CSV, then computes a second model from the form. A second
//! test posts a small existence map (`POST /v1/maps`), opens `/?map=ID`
//! and checks its chart (one BG region, labelled axes), then the map id
//! input (an unknown id refused, the map shown again).
//!
//! The page is read only through its stable hooks (`data-state`,
//! `data-model-id`, `#status`, `#problem`, the `data-*` attributes of the
//! diagram and the ids of the controls), never through its layout.
//!
//! Chromium and chromedriver come from `GAITD_TEST_CHROMIUM` and
//! `GAITD_TEST_CHROMEDRIVER`, else `/usr/bin/chromium` and
//! `/usr/bin/chromedriver` (Debian's `chromium` and `chromium-driver`, which
//! `.ci/run` installs). Where they are missing the test prints "skipped"
//! and passes, except under `CI=true`, where it fails.
//!
//! Any browser console error fails the test: chromedriver's browser log
//! (`goog:loggingPrefs`, level SEVERE), and the page's own
//! `window.gaitdErrors` (every `error` event, `unhandledrejection` and
//! `console.error`), checked after each step.
//!
//! Artefacts, kept after the run, under `<target>/test-artifacts/viewer/`:
//! `page.png`, `diagram.png`, `animation.png` (an orbit of the second model, at the end),
//! `selected-orbit.png` (the paused BG orbit), `failure.png` (the page when
//! a check failed), `server.log`, `chromedriver.log`, `console.log`; the
//! map test's in `map/` under it: `map.png` (the map panel), `failure.png`,
//! `server.log`, `chromedriver.log`, `console.log`.

use std::fs::File;
use std::future::Future;
use std::net::TcpListener;
use std::os::unix::process::CommandExt;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use base64::Engine as _;
use fantoccini::elements::Element;
use fantoccini::error::CmdError;
use fantoccini::key::Key;
use fantoccini::wd::{Capabilities, WebDriverCompatibleCommand};
use fantoccini::{Client, ClientBuilder, Locator};
use futures_util::FutureExt as _;
use serde_json::{json, Value};

/// Every gait the reference atlas has, and its labelled bifurcation points.
const GAITS: [&str; 9] = ["PF", "BG", "BE", "HG", "HE", "FG", "FE", "GG", "GE"];
const POINTS: [&str; 7] = ["A", "B", "C", "D", "E", "F", "G"];
const LEGS: [&str; 4] = ["BL", "FL", "BR", "FR"];
/// The page's stable hooks that the steps below do not otherwise use.
const HOOKS: [&str; 11] = [
    "#status",
    "progress#progress",
    "form#model-form",
    "select#quantity",
    "input#scrubber",
    "select#playback-rate",
    "button#prev-key",
    "button#next-key",
    "svg#footfall",
    "svg#forces",
    "a#download-json",
];

/// The longest wait for an atlas (the page computes one on load, and one
/// for the changed model): seconds on an idle machine, much more on two
/// cores shared with a build.
const ATLAS: Duration = Duration::from_secs(180);
/// The longest wait for anything else the page does.
const STEP: Duration = Duration::from_secs(60);
/// The longest a single WebDriver command may take.
const COMMAND: Duration = Duration::from_secs(60);
/// The whole test, a last guard against a hang nothing else caught.
const WHOLE: Duration = Duration::from_secs(15 * 60);

/// Chromium's flags: headless, as root, and silent on this closed network
/// (without the background-networking flags it keeps trying Google's
/// hosts and the machine refuses them).
const CHROMIUM_ARGS: [&str; 9] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1280,800",
];

const INSTALL: &str = "install them with `apt-get update && apt-get install -y \
     --no-install-recommends chromium chromium-driver` (as .ci/run does), or point \
     GAITD_TEST_CHROMIUM and GAITD_TEST_CHROMEDRIVER at them";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn viewer_end_to_end_in_headless_chromium() {
    let Some((chromedriver, chromium)) = browser_tools() else {
        return;
    };
    let started = Instant::now();
    match tokio::time::timeout(WHOLE, run(&chromedriver, &chromium)).await {
        Ok(()) => eprintln!("viewer: passed in {:.1} s", started.elapsed().as_secs_f64()),
        Err(_) => panic!(
            "the viewer test did not end within {WHOLE:?} (a WebDriver call or a wait \
             without its own timeout hung); see {}",
            artifacts_dir().display()
        ),
    }
}

/// The existence map at `/?map=ID`: a one-axis BG map of the reference
/// model over the pitch inertia (three atlases of one gait, about 2 s).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn viewer_draws_an_existence_map() {
    let Some((chromedriver, chromium)) = browser_tools() else {
        return;
    };
    let started = Instant::now();
    match tokio::time::timeout(WHOLE, run_map(&chromedriver, &chromium)).await {
        Ok(()) => eprintln!("viewer map: passed in {:.1} s", started.elapsed().as_secs_f64()),
        Err(_) => panic!(
            "the viewer's map test did not end within {WHOLE:?}; see {}",
            artifacts_dir().join("map").display()
        ),
    }
}

/// chromedriver and Chromium, or `None` (with a "skipped" line) where one
/// is missing outside CI.
fn browser_tools() -> Option<(PathBuf, PathBuf)> {
    let find = |var: &str, default: &str| {
        let path = PathBuf::from(std::env::var(var).unwrap_or_else(|_| default.to_string()));
        if path.is_file() {
            Ok(path)
        } else {
            Err(format!(
                "{} not found (from {var}, or the default {default})",
                path.display()
            ))
        }
    };
    let found = (
        find("GAITD_TEST_CHROMEDRIVER", "/usr/bin/chromedriver"),
        find("GAITD_TEST_CHROMIUM", "/usr/bin/chromium"),
    );
    match found {
        (Ok(driver), Ok(chromium)) => Some((driver, chromium)),
        (driver, chromium) => {
            let missing: Vec<String> = [driver.err(), chromium.err()].into_iter().flatten().collect();
            let message = format!(
                "the viewer's browser test needs chromedriver and Chromium: {}; {INSTALL}",
                missing.join("; ")
            );
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("{message}");
            }
            eprintln!("skipped: {message}");
            println!("skipped: {message}");
            None
        }
    }
}

/// `<target>/test-artifacts/viewer`: `CARGO_TARGET_DIR` where set, else
/// the package's `target`.
fn artifacts_dir() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => manifest.join(dir),
        None => manifest.join("target"),
    };
    target.join("test-artifacts").join("viewer")
}

async fn run(chromedriver: &Path, chromium: &Path) {
    let artifacts = artifacts_dir();
    std::fs::create_dir_all(&artifacts).unwrap();
    // A failed run must not leave an earlier run's pictures looking current.
    for stale in [
        "page.png",
        "diagram.png",
        "animation.png",
        "selected-orbit.png",
        "failure.png",
        "console.log",
    ] {
        let _ = std::fs::remove_file(artifacts.join(stale));
    }

    let mut harness = Harness::start(chromedriver, &artifacts).await;
    let page = Page::connect(&mut harness, chromium, &artifacts).await;
    // On a failure too the session is closed first (chromedriver quits
    // Chromium cleanly); the harness then kills whatever is left.
    let outcome = AssertUnwindSafe(steps(&page)).catch_unwind().await;
    page.close().await;
    drop(harness);
    if let Err(panic) = outcome {
        std::panic::resume_unwind(panic);
    }
}

/// The map test's own server and browser (its artefacts in `map/`, apart
/// from the other test's, which runs at the same time).
async fn run_map(chromedriver: &Path, chromium: &Path) {
    let artifacts = artifacts_dir().join("map");
    std::fs::create_dir_all(&artifacts).unwrap();
    for stale in ["map.png", "failure.png", "console.log"] {
        let _ = std::fs::remove_file(artifacts.join(stale));
    }
    let mut harness = Harness::start(chromedriver, &artifacts).await;
    let map = post_map(&harness.base, &artifacts).await;
    let page = Page::connect(&mut harness, chromium, &artifacts).await;
    let outcome = AssertUnwindSafe(map_steps(&page, map)).catch_unwind().await;
    page.close().await;
    drop(harness);
    if let Err(panic) = outcome {
        std::panic::resume_unwind(panic);
    }
}

/// The map the page is to show: `POST /v1/maps`, then its job followed
/// to the end; its id.
async fn post_map(base: &str, artifacts: &Path) -> i64 {
    let client = reqwest::Client::builder().timeout(COMMAND).no_proxy().build().unwrap();
    let request = json!({"model": {}, "axes": {"pitch_inertia": [1.9, 2.1, 3]}, "gait": "BG"});
    let answer = client
        .post(format!("{base}/v1/maps"))
        .json(&request)
        .send()
        .await
        .expect("POST /v1/maps");
    let status = answer.status().as_u16();
    let location = answer
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let body: Value = answer.json().await.expect("POST /v1/maps: a JSON answer");
    match (status, location) {
        (200, _) => body["id"]
            .as_i64()
            .unwrap_or_else(|| panic!("a map without an id: {body}")),
        (202, Some(job)) => {
            let deadline = Instant::now() + ATLAS;
            loop {
                let body: Value = client
                    .get(format!("{base}{job}"))
                    .send()
                    .await
                    .and_then(|r| r.error_for_status())
                    .unwrap_or_else(|e| panic!("GET {job}: {e}"))
                    .json()
                    .await
                    .unwrap_or_else(|e| panic!("GET {job}: {e}"));
                match body["status"].as_str() {
                    Some("succeeded") => {
                        let id = body["result_map"].as_i64();
                        break id.unwrap_or_else(|| panic!("{job} succeeded without a result_map: {body}"));
                    }
                    Some("failed" | "cancelled") => panic!(
                        "the map job {job} ended: {body}; server log ({}):\n{}",
                        artifacts.join("server.log").display(),
                        tail(&artifacts.join("server.log"))
                    ),
                    _ if Instant::now() > deadline => {
                        panic!("the map job {job} did not end within {ATLAS:?} (last: {body})")
                    }
                    _ => tokio::time::sleep(Duration::from_millis(200)).await,
                }
            }
        }
        (status, location) => panic!("POST /v1/maps: status {status}, Location {location:?}: {body}"),
    }
}

/// What the map panel shows, for the checks below (a function body).
const MAP_SHOWN: &str = "const panel = document.querySelector('#map-panel');
     const charts = [...document.querySelectorAll('#map-charts svg.map-chart')];
     const text = (e) => e ? e.textContent : null;
     return {
         state: panel.dataset.mapState, mapId: panel.dataset.mapId || null,
         problem: document.querySelector('#map-problem').hidden ? null
             : document.querySelector('#map-problem').textContent,
         search: location.search, bodyState: document.body.dataset.state,
         charts: charts.length,
         gaits: charts.map(c => [...c.querySelectorAll('g.map-gait[data-gait]')]
             .map(g => g.getAttribute('data-gait'))),
         shapes: charts.map(c => [...c.querySelectorAll('g.map-gait[data-gait=\"BG\"]')]
             .map(g => g.querySelectorAll('polygon, rect').length)),
         x: charts.map(c => text(c.querySelector('text[data-axis=\"x\"]'))),
         y: charts.map(c => text(c.querySelector('text[data-axis=\"y\"]'))),
         legend: [...document.querySelectorAll('#map-legend [data-gait]')]
             .map(e => e.getAttribute('data-gait')),
     };";

/// The map test's steps: the map from the address, then from the input.
async fn map_steps(page: &Page, map: i64) {
    // 1. `/?map=ID`: the chart of a one-axis map, and no atlas computed.
    page.goto(&format!("/?map={map}")).await;
    let shown = page
        .wait_for(
            "#map-panel data-map-state == ready (or failed)",
            STEP,
            &format!(
                "const r = (function () {{ {MAP_SHOWN} }})();
                 return r.state === 'ready' || r.state === 'failed' ? r : {{pending: true, r}};"
            ),
        )
        .await;
    eprintln!("viewer map: map {map} shown: {shown}");
    let expected = json!({
        "state": "ready",
        "mapId": map.to_string(),
        "problem": null,
        "charts": 1,
        "gaits": [["BG"]],
        "shapes": [[1]],
        "legend": ["BG"],
    });
    let differs: Vec<&String> = expected
        .as_object()
        .unwrap()
        .iter()
        .filter(|(k, v)| shown[k.as_str()] != **v)
        .map(|(k, _)| k)
        .collect();
    if !differs.is_empty() {
        page.fail(&format!(
            "map {map}: expected {expected} (one chart, one BG region, a BG legend), got {shown} \
             (differs in {differs:?})"
        ))
        .await;
    }
    let x = shown["x"][0].as_str().unwrap_or_default();
    let y = shown["y"][0].as_str().unwrap_or_default();
    if !x.contains("pitch_inertia") || !y.contains("apex speed") {
        page.fail(&format!(
            "the map's axis labels: x `{x}` should name pitch_inertia, y `{y}` the apex speed"
        ))
        .await;
    }
    if shown["bodyState"] == json!("computing") || shown["bodyState"] == json!("ready") {
        page.fail("with ?map= alone the page should not compute the reference atlas")
            .await;
    }
    page.element_screenshot("#map-panel", "map.png").await;
    page.check_errors("showing the map from ?map=").await;

    // 2. The map id input: an unknown map is refused (the panel says so;
    // the browser logs the 404, the one error expected), then the map is
    // shown again and the address follows.
    for (id, state) in [(map + 1000, "failed"), (map, "ready")] {
        let input = page.find("form#map-form input#map-id").await;
        page.cmd("clear #map-id", input.clear()).await;
        page.cmd("type into #map-id", input.send_keys(&id.to_string())).await;
        let show = page.find("form#map-form button#map-show").await;
        page.click("#map-show", &show).await;
        let shown = page
            .wait_for(
                &format!("#map-panel data-map-state == {state} for map {id}"),
                STEP,
                &format!(
                    "const r = (function () {{ {MAP_SHOWN} }})();
                     return r.state === {state:?} && r.search === '?map={id}'
                         && (r.state === 'failed' ? r.problem !== null : r.mapId === '{id}')
                         ? r : {{pending: true, r}};"
                ),
            )
            .await;
        eprintln!("viewer map: map {id} from the input: {}", shown["state"]);
    }
    let unexpected: Vec<String> = page
        .console_errors()
        .await
        .into_iter()
        .filter(|e| !(e.contains(&format!("/v1/maps/{}", map + 1000)) && e.contains("404")))
        .collect();
    if !unexpected.is_empty() {
        page.fail(&format!(
            "console errors while using the map id input:\n  {}",
            unexpected.join("\n  ")
        ))
        .await;
    }
}

/// The test proper, steps 1 to 8 of the page's contract.
async fn steps(page: &Page) {
    // 1. The page loads and computes the reference model's atlas.
    page.goto("/").await;
    let first = page
        .wait_for(
            "the reference atlas (body data-state == ready with a data-model-id)",
            ATLAS,
            "const b = document.body.dataset;
             return b.state === 'ready' && b.modelId ? b.modelId : null;",
        )
        .await;
    let first = first.as_str().unwrap().to_string();
    eprintln!(
        "viewer: reference atlas ready (model {first}) after {:.1} s",
        page.since_load()
    );
    // The contract's other hooks are there (a rename would break users'
    // scripts as well as this test).
    let missing = page
        .js(&format!(
            "return {}.filter(s => !document.querySelector(s));",
            json!(HOOKS)
        ))
        .await;
    if missing != json!([]) {
        page.fail(&format!("the page lacks the hooks {missing}")).await;
    }
    page.check_errors("loading the reference atlas").await;

    // 2. Every gait and every labelled point of the reference atlas.
    let found = page
        .wait_for(
            "the diagram to show all nine gaits and the points A to G",
            STEP,
            &format!(
                "const gaits = {}, points = {};
                 const g = [...new Set([...document.querySelectorAll('#diagram [data-gait]')]
                     .map(e => e.getAttribute('data-gait')))].sort();
                 const p = [...new Set([...document.querySelectorAll('#diagram g[data-point]')]
                     .map(e => e.getAttribute('data-point')))].sort();
                 const ok = gaits.every(x => g.includes(x)) && points.every(x => p.includes(x));
                 return ok ? {{gaits: g, points: p}} : {{pending: true, gaits: g, points: p}};",
                json!(GAITS),
                json!(POINTS)
            ),
        )
        .await;
    eprintln!("viewer: diagram gaits {} points {}", found["gaits"], found["points"]);
    let branches = page
        .js("return document.querySelectorAll('#diagram g[data-branch]').length;")
        .await;
    if branches.as_u64().unwrap_or(0) == 0 {
        page.fail("the diagram has no g[data-branch]").await;
    }
    page.check_errors("drawing the diagram").await;

    // 3. Select a BG orbit (the middle one of the branch's dots).
    let circles = page
        .cmd(
            "find the BG orbits",
            page.client
                .find_all(Locator::Css("#diagram circle[data-orbit-id][data-gait=\"BG\"]")),
        )
        .await;
    if circles.is_empty() {
        page.fail("no circle[data-orbit-id][data-gait=BG] in #diagram").await;
    }
    // The dots are focusable and Enter selects one: the first BG orbit by
    // keyboard, then the middle one by pointer.
    let keyed = &circles[0];
    let keyed_orbit = page
        .cmd("read the orbit's data-orbit-id", keyed.attr("data-orbit-id"))
        .await
        .unwrap_or_default();
    page.scroll_into_view("the first BG orbit's circle", keyed).await;
    page.cmd("press Enter on the first BG orbit", keyed.send_keys(&Key::Enter))
        .await;
    page.wait_for_shown_orbit(&keyed_orbit, "after Enter on the orbit's circle")
        .await;
    let circle = &circles[circles.len() / 2];
    let orbit = page
        .cmd("read the orbit's data-orbit-id", circle.attr("data-orbit-id"))
        .await
        .unwrap_or_default();
    eprintln!("viewer: selecting BG orbit {orbit} ({} BG dots)", circles.len());
    page.click("the BG orbit's circle", circle).await;
    page.wait_for_shown_orbit(&orbit, "after clicking the orbit").await;
    page.check_errors("selecting an orbit").await;

    // 4. The animation plays (the canvas changes), and stops when paused.
    const PRESSED: &str = "const b = document.querySelector('button#play');
         return b ? b.getAttribute('aria-pressed') : 'no button#play';";
    if page.js(PRESSED).await != json!("true") {
        let play = page.find("button#play").await;
        page.click("#play", &play).await;
    }
    page.wait_for(
        "#play aria-pressed == true (playing)",
        STEP,
        "return document.querySelector('button#play').getAttribute('aria-pressed') === 'true' \
         ? true : null;",
    )
    .await;
    let deadline = Instant::now() + STEP;
    loop {
        let a = page.canvas().await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        let b = page.canvas().await;
        if a != b {
            break;
        }
        if Instant::now() > deadline {
            page.fail(&format!(
                "the animation does not advance while playing: canvas.toDataURL() \
                 unchanged over 500 ms ({a}) for {STEP:?}"
            ))
            .await;
        }
    }
    let play = page.find("button#play").await;
    page.click("#play (pause)", &play).await;
    page.wait_for(
        "#play aria-pressed != true (paused)",
        STEP,
        "return document.querySelector('button#play').getAttribute('aria-pressed') !== 'true' \
         ? true : null;",
    )
    .await;
    // A frame already requested may still land after the pause.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let a = page.canvas().await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let b = page.canvas().await;
    if a != b {
        page.fail(&format!(
            "the animation still changes when paused: canvas.toDataURL() {a} then {b}"
        ))
        .await;
    }
    page.element_screenshot("canvas#animation", "selected-orbit.png").await;
    page.check_errors("playing and pausing the animation").await;

    // 5. The footfall plot has a stance bar for every leg.
    page.wait_for(
        "#footfall rect[data-leg] for BL, FL, BR and FR",
        STEP,
        &format!(
            "const legs = new Set([...document.querySelectorAll('#footfall rect[data-leg]')]
                 .map(r => r.getAttribute('data-leg')));
             return {}.every(l => legs.has(l)) ? true : {{pending: true, legs: [...legs]}};",
            json!(LEGS)
        ),
    )
    .await;
    page.check_errors("the footfall plot").await;

    // 6. The selected orbit's trajectory CSV, fetched as the page would.
    let links = page
        .wait_for(
            "a#download-csv, a#download-json and a#permalink with an href",
            STEP,
            "const h = id => { const a = document.querySelector('a#' + id);
                               return a && a.getAttribute('href') ? a.href : null; };
             const r = {csv: h('download-csv'), json: h('download-json'),
                        permalink: h('permalink')};
             return r.csv && r.json && r.permalink ? r : {pending: true, links: r};",
        )
        .await;
    let csv = links["csv"].as_str().unwrap().to_string();
    if !csv.contains(&format!("/orbits/{orbit}/")) {
        page.fail(&format!(
            "a#download-csv {csv} is not a trajectory of the selected orbit {orbit}"
        ))
        .await;
    }
    let fetched = page
        .cmd(
            "fetch the trajectory CSV from the page",
            page.client.execute_async(
                "const done = arguments[arguments.length - 1];
                 fetch(arguments[0])
                     .then(async r => done({status: r.status,
                                            type: r.headers.get('content-type'),
                                            head: (await r.text()).split('\\n', 1)[0]}))
                     .catch(e => done({error: String(e)}));",
                vec![json!(csv)],
            ),
        )
        .await;
    // The header is `name [unit],...` (openapi.yaml): the names are
    // t, then x, y, phi side by side.
    let head = fetched["head"].as_str().unwrap_or_default();
    let names: Vec<&str> = head
        .split(',')
        .map(|c| c.split(" [").next().unwrap_or_default())
        .collect();
    let xyphi = names.windows(3).any(|w| w == ["x", "y", "phi"]);
    if fetched["status"] != json!(200) || names.first() != Some(&"t") || !xyphi {
        let short: String = head.chars().take(200).collect();
        page.fail(&format!(
            "GET {csv}: expected 200 and a header line `t [..],...,x [..],y [..],phi [..],...`; \
             got status {} ({}), header `{short}`",
            fetched["status"],
            fetched.get("error").unwrap_or(&fetched["type"])
        ))
        .await;
    }
    eprintln!(
        "viewer: {csv}: {}, {} columns: {} ...",
        fetched["status"],
        names.len(),
        names[..names.len().min(4)].join(",")
    );
    page.check_errors("downloading the CSV").await;

    // 7. A bad parameter first: the page shows the API's problem, which
    // names the field, and says it failed. The browser logs the refused
    // POST (a 400) as a failed resource load: that one message is expected.
    let stiffness = page.find("form#model-form input[name=leg_stiffness]").await;
    page.cmd("clear leg_stiffness", stiffness.clear()).await;
    page.cmd("type into leg_stiffness", stiffness.send_keys("-1")).await;
    let compute = page.find("form#model-form button#compute").await;
    page.click("#compute", &compute).await;
    let deadline = Instant::now() + STEP;
    let problem = loop {
        let shown = page
            .js("const p = document.querySelector('#problem');
                 return document.body.dataset.state === 'failed' && p && !p.hidden ? p.textContent : null;")
            .await;
        if let Value::String(text) = shown {
            break text;
        }
        if Instant::now() > deadline {
            page.fail("data-state == failed and #problem shown after leg_stiffness = -1")
                .await;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    if !problem.contains("leg_stiffness") {
        page.fail(&format!("#problem does not name leg_stiffness: {problem}"))
            .await;
    }
    let unexpected: Vec<String> = page
        .console_errors()
        .await
        .into_iter()
        .filter(|e| !(e.contains("/v1/models") && (e.contains("status of 400") || e.contains("status of 422"))))
        .collect();
    if !unexpected.is_empty() {
        page.fail(&format!(
            "console errors after a refused model:\n  {}",
            unexpected.join("\n  ")
        ))
        .await;
    }
    eprintln!("viewer: a bad parameter is refused: {problem}");

    // 7b. Another model from the form: leg stiffness 12.
    let stiffness = page.find("form#model-form input[name=leg_stiffness]").await;
    page.cmd("clear leg_stiffness", stiffness.clear()).await;
    page.cmd("type into leg_stiffness", stiffness.send_keys("12")).await;
    let value = page.cmd("read leg_stiffness", stiffness.prop("value")).await;
    if value.as_deref() != Some("12") {
        page.fail(&format!("input[name=leg_stiffness] reads {value:?} after typing 12"))
            .await;
    }
    let compute = page.find("form#model-form button#compute").await;
    page.click("#compute", &compute).await;
    let second = page
        .wait_for(
            "the new model's atlas (data-state == ready with another data-model-id)",
            ATLAS,
            &format!(
                "const b = document.body.dataset;
                 return b.state === 'ready' && b.modelId && b.modelId !== {}
                     ? b.modelId : null;",
                json!(first)
            ),
        )
        .await;
    eprintln!("viewer: model {} ready", second.as_str().unwrap_or_default());
    page.wait_for(
        "the new model's diagram: g[data-branch] and a PF gait",
        STEP,
        "const d = document.querySelector('#diagram');
         return d && d.querySelector('g[data-branch]') && d.querySelector('[data-gait=\"PF\"]')
             ? true : null;",
    )
    .await;
    page.check_errors("computing the changed model").await;
    // The old model's orbit is no longer shown; an orbit of the new one is.
    let stale = page
        .js("const c = document.querySelector('canvas#animation'); return c ? c.getAttribute('data-orbit') : 'no canvas';")
        .await;
    if stale != Value::Null {
        page.fail(&format!("#animation still shows orbit {stale} of the previous model"))
            .await;
    }
    let circles = page
        .cmd(
            "find the new model's BG orbits",
            page.client
                .find_all(Locator::Css("#diagram circle[data-orbit-id][data-gait=\"BG\"]")),
        )
        .await;
    let Some(circle) = circles.get(circles.len() / 2) else {
        page.fail("no BG orbit in the new model's diagram").await
    };
    let orbit = page
        .cmd("read the orbit's data-orbit-id", circle.attr("data-orbit-id"))
        .await
        .unwrap_or_default();
    page.click("the new model's BG orbit", circle).await;
    page.wait_for_shown_orbit(&orbit, "on the new model").await;

    // 8. Pictures, and no console error at all.
    page.element_screenshot("svg#diagram", "diagram.png").await;
    page.element_screenshot("canvas#animation", "animation.png").await;
    page.page_screenshot("page.png").await;
    page.check_errors("the end").await;
}

/// A free loopback port (another process could take it before it is used:
/// then the server or chromedriver fails to start, and says so).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The server and chromedriver, each in a process group of its own; both
/// groups (chromedriver's holds Chromium) are killed when this is dropped,
/// on every way out of the test, panics included. The temporary
/// directories go after the processes.
struct Harness {
    children: Vec<(&'static str, Child)>,
    base: String,
    webdriver: String,
    dir: tempfile::TempDir,
}

impl Harness {
    async fn start(chromedriver: &Path, artifacts: &Path) -> Harness {
        let dir = tempfile::tempdir().unwrap();
        let mut harness = Harness {
            children: Vec::new(),
            base: String::new(),
            webdriver: String::new(),
            dir,
        };

        let port = free_port();
        let db = harness.dir.path().join("v.db");
        let log = artifacts.join("server.log");
        let mut server = Command::new(env!("CARGO_BIN_EXE_gaitd"));
        server
            .arg("serve")
            .arg("--addr")
            .arg(format!("127.0.0.1:{port}"))
            .arg("--db")
            .arg(&db);
        // The server's settings are its flags' defaults, not the caller's
        // environment (a GAITD_API_TOKEN there would refuse the page's POST).
        for (key, _) in std::env::vars_os() {
            if key.to_string_lossy().starts_with("GAITD_") {
                server.env_remove(key);
            }
        }
        harness.spawn("gaitd serve", &mut server, &log);
        harness.base = format!("http://127.0.0.1:{port}");
        let healthz = format!("{}/healthz", harness.base);
        harness.wait_http("gaitd serve", &healthz, &log).await;

        let port = free_port();
        let log = artifacts.join("chromedriver.log");
        let mut driver = Command::new(chromedriver);
        driver.arg(format!("--port={port}"));
        harness.spawn("chromedriver", &mut driver, &log);
        harness.webdriver = format!("http://127.0.0.1:{port}");
        let status = format!("{}/status", harness.webdriver);
        harness.wait_http("chromedriver", &status, &log).await;
        harness
    }

    fn spawn(&mut self, name: &'static str, command: &mut Command, log: &Path) {
        let out = File::create(log).unwrap();
        let err = out.try_clone().unwrap();
        let child = command
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name} ({:?}): {e}", command.get_program()));
        self.children.push((name, child));
    }

    /// Polls `url` until it answers 200; fails if the process `name` (the
    /// last started) exits or the wait times out, with its log.
    async fn wait_http(&mut self, name: &str, url: &str, log: &Path) {
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs(5))
            .no_proxy()
            .build()
            .unwrap();
        let deadline = Instant::now() + STEP;
        let mut last;
        loop {
            let (_, child) = self.children.last_mut().unwrap();
            if let Some(status) = child.try_wait().unwrap() {
                panic!(
                    "{name} exited ({status}) before {url} answered; its log ({}):\n{}",
                    log.display(),
                    tail(log)
                );
            }
            match client.get(url).send().await {
                Ok(r) if r.status().is_success() => return,
                Ok(r) => last = format!("status {}", r.status()),
                Err(e) => last = e.to_string(),
            }
            if Instant::now() > deadline {
                panic!(
                    "{name}: {url} did not answer 200 within {STEP:?} (last: {last}); its \
                     log ({}):\n{}",
                    log.display(),
                    tail(log)
                );
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        for (_, child) in self.children.iter_mut().rev() {
            // The whole group: chromedriver's children (Chromium and its
            // helpers) would outlive chromedriver alone.
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", child.id())])
                .stderr(Stdio::null())
                .status();
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The last lines of a log file.
fn tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(40)..].join("\n")
}

/// chromedriver's browser log (`POST /session/{id}/se/log`, type
/// `browser`): the console messages and failed loads since the last read.
#[derive(Debug)]
struct BrowserLog;

impl WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(&self, base: &url::Url, session: Option<&str>) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/se/log", session.unwrap_or_default()))
    }

    // reqwest's `Method` is the `http` crate's, as fantoccini's.
    fn method_and_body(&self, _: &url::Url) -> (reqwest::Method, Option<String>) {
        (reqwest::Method::POST, Some(json!({"type": "browser"}).to_string()))
    }
}

/// A Chrome DevTools command through chromedriver
/// (`POST /session/{id}/goog/cdp/execute`, `{"cmd", "params"}`).
#[derive(Debug)]
struct Cdp(Value);

impl WebDriverCompatibleCommand for Cdp {
    fn endpoint(&self, base: &url::Url, session: Option<&str>) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/goog/cdp/execute", session.unwrap_or_default()))
    }

    fn method_and_body(&self, _: &url::Url) -> (reqwest::Method, Option<String>) {
        (reqwest::Method::POST, Some(self.0.to_string()))
    }
}

/// The WebDriver session on the viewer, with what it has logged.
struct Page {
    client: Client,
    base: String,
    artifacts: PathBuf,
    loaded: Mutex<Instant>,
    /// Console errors seen so far, and whether chromedriver's log answers.
    errors: Mutex<Vec<String>>,
    reported: Mutex<usize>,
    browser_log: Mutex<bool>,
}

impl Page {
    async fn connect(harness: &mut Harness, chromium: &Path, artifacts: &Path) -> Page {
        let profile = harness.dir.path().join("chromium-profile");
        std::fs::create_dir_all(&profile).unwrap();
        let mut args: Vec<String> = CHROMIUM_ARGS.iter().map(|a| a.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.display()));
        let capabilities: Capabilities = json!({
            "browserName": "chrome",
            "goog:chromeOptions": { "binary": chromium, "args": args },
            "goog:loggingPrefs": { "browser": "ALL" },
            "timeouts": { "script": COMMAND.as_millis() as u64, "pageLoad": COMMAND.as_millis() as u64 },
        })
        .as_object()
        .unwrap()
        .clone();
        let mut builder = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new());
        builder.capabilities(capabilities);
        let client = match tokio::time::timeout(COMMAND, builder.connect(&harness.webdriver)).await {
            Ok(Ok(client)) => client,
            Ok(Err(e)) => panic!(
                "no WebDriver session with Chromium {}: {e}; chromedriver's log:\n{}",
                chromium.display(),
                tail(&artifacts.join("chromedriver.log"))
            ),
            Err(_) => panic!("no WebDriver session within {COMMAND:?}"),
        };
        let page = Page {
            client,
            base: harness.base.clone(),
            artifacts: artifacts.to_path_buf(),
            loaded: Mutex::new(Instant::now()),
            errors: Mutex::new(Vec::new()),
            reported: Mutex::new(0),
            browser_log: Mutex::new(true),
        };
        page.cmd("set the window size", page.client.set_window_size(1280, 800))
            .await;
        page
    }

    async fn close(self) {
        let _ = tokio::time::timeout(COMMAND, self.client.close()).await;
    }

    fn since_load(&self) -> f64 {
        self.loaded.lock().unwrap().elapsed().as_secs_f64()
    }

    async fn goto(&self, path: &str) {
        let url = format!("{}{path}", self.base);
        *self.loaded.lock().unwrap() = Instant::now();
        self.cmd(&format!("load {url}"), self.client.goto(&url)).await;
    }

    /// A WebDriver command, or the test's failure, within [`COMMAND`].
    async fn cmd<T>(&self, what: &str, command: impl Future<Output = Result<T, CmdError>>) -> T {
        match tokio::time::timeout(COMMAND, command).await {
            Ok(Ok(value)) => value,
            Ok(Err(e)) => self.fail(&format!("WebDriver: {what}: {e}")).await,
            Err(_) => {
                self.fail(&format!("WebDriver: {what}: no answer within {COMMAND:?}"))
                    .await
            }
        }
    }

    async fn js(&self, script: &str) -> Value {
        self.cmd(&format!("run {script}"), self.client.execute(script, vec![]))
            .await
    }

    async fn find(&self, css: &str) -> Element {
        self.cmd(&format!("find {css}"), self.client.find(Locator::Css(css)))
            .await
    }

    /// Clicks `element`, scrolled to the middle of the view; where the
    /// pointer click is refused (another element on top, an SVG shape
    /// WebDriver finds not interactable), a click event dispatched on it.
    async fn click(&self, what: &str, element: &Element) {
        self.scroll_into_view(what, element).await;
        if let Ok(Ok(())) = tokio::time::timeout(COMMAND, element.click()).await {
            return;
        }
        eprintln!("viewer: the pointer click on {what} was refused; dispatching a click event");
        self.cmd(
            &format!("dispatch a click on {what}"),
            self.client.execute(
                "arguments[0].dispatchEvent(new MouseEvent('click',
                     {bubbles: true, cancelable: true, view: window}));",
                vec![serde_json::to_value(element).unwrap()],
            ),
        )
        .await;
    }

    async fn scroll_into_view(&self, what: &str, element: &Element) {
        self.cmd(
            &format!("scroll {what} into view"),
            self.client.execute(
                "arguments[0].scrollIntoView({block: 'center', inline: 'center'});",
                vec![serde_json::to_value(element).unwrap()],
            ),
        )
        .await;
    }

    /// Polls `script` (a function body) until it returns something other
    /// than null, false or an object with `pending`; fails at `timeout`
    /// with `what`, the last value and the page's state, or as soon as the
    /// page reports `data-state == failed`.
    /// Waits until the animation shows `orbit` (`#animation[data-orbit]`),
    /// `after` saying what should have selected it.
    async fn wait_for_shown_orbit(&self, orbit: &str, after: &str) {
        self.wait_for(
            &format!("#animation data-orbit == {orbit} {after}"),
            STEP,
            &format!(
                "const c = document.querySelector('canvas#animation');
                 return c && c.getAttribute('data-orbit') === {} ? true : null;",
                json!(orbit)
            ),
        )
        .await;
    }

    async fn wait_for(&self, what: &str, timeout: Duration, script: &str) -> Value {
        let script = format!(
            "if (document.body && document.body.dataset.state === 'failed')
                 return {{__failed: true}};
             return (function () {{ {script} }})();"
        );
        let deadline = Instant::now() + timeout;
        loop {
            let value = self.js(&script).await;
            if value.get("__failed").is_some() {
                self.fail(&format!(
                    "while waiting for {what}: the page reports data-state == failed"
                ))
                .await;
            }
            let pending = value.is_null() || value == json!(false) || value.get("pending").is_some();
            if !pending {
                return value;
            }
            if Instant::now() > deadline {
                self.fail(&format!(
                    "timed out after {timeout:?} waiting for {what} (last: {value})"
                ))
                .await;
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
    }

    /// The animation canvas's picture, as its data URL's length and hash.
    async fn canvas(&self) -> String {
        let value = self
            .js("const c = document.querySelector('canvas#animation');
                 if (!c) return 'no canvas#animation';
                 const d = c.toDataURL();
                 let h = 0;
                 for (let i = 0; i < d.length; i++) h = (Math.imul(h, 31) + d.charCodeAt(i)) | 0;
                 return d.length + ' chars, hash ' + (h >>> 0).toString(16);")
            .await;
        value.as_str().unwrap_or_default().to_string()
    }

    /// A picture of the whole page, beyond the window (Chromium's
    /// `Page.captureScreenshot`), else of the window.
    async fn page_screenshot(&self, name: &str) {
        let size = self
            .js("const d = document.documentElement;
                 return [Math.max(d.scrollWidth, 1), Math.max(d.scrollHeight, 1)];")
            .await;
        let full = tokio::time::timeout(
            COMMAND,
            self.client.issue_cmd(Cdp(json!({
                "cmd": "Page.captureScreenshot",
                "params": {
                    "format": "png",
                    "captureBeyondViewport": true,
                    "clip": {"x": 0, "y": 0, "width": size[0], "height": size[1], "scale": 1},
                },
            }))),
        )
        .await;
        let png = match &full {
            Ok(Ok(v)) => base64::engine::general_purpose::STANDARD
                .decode(v["data"].as_str().unwrap_or_default())
                .ok(),
            _ => None,
        };
        match png {
            Some(png) if !png.is_empty() => self.save(name, &png),
            _ => {
                eprintln!("viewer: no full-page screenshot ({full:?}); taking the window");
                let png = self.cmd("take a screenshot", self.client.screenshot()).await;
                self.save(name, &png);
            }
        }
    }

    /// A picture of the element `css`, else of the whole page.
    async fn element_screenshot(&self, css: &str, name: &str) {
        let shot = match self.client.find(Locator::Css(css)).await {
            Ok(element) => tokio::time::timeout(COMMAND, element.screenshot()).await,
            Err(e) => Ok(Err(e)),
        };
        match shot {
            Ok(Ok(png)) => self.save(name, &png),
            other => {
                eprintln!("viewer: no screenshot of {css} ({other:?}); taking the page");
                self.page_screenshot(name).await;
            }
        }
    }

    fn save(&self, name: &str, png: &[u8]) {
        let path = self.artifacts.join(name);
        std::fs::write(&path, png).unwrap();
        eprintln!("viewer: screenshot {}", path.display());
    }

    /// New console errors: chromedriver's browser log (SEVERE entries;
    /// every entry is appended to console.log), and `window.gaitdErrors`.
    async fn console_errors(&self) -> Vec<String> {
        if *self.browser_log.lock().unwrap() {
            match tokio::time::timeout(COMMAND, self.client.issue_cmd(BrowserLog)).await {
                Ok(Ok(Value::Array(entries))) => {
                    let mut text = String::new();
                    for e in &entries {
                        let line = format!(
                            "{} {}",
                            e["level"].as_str().unwrap_or("?"),
                            e["message"].as_str().unwrap_or_default()
                        );
                        text.push_str(&line);
                        text.push('\n');
                        // The page declares its icon (an empty data URL), so
                        // even Chromium's own /favicon.ico request must not fail.
                        if e["level"] == "SEVERE" {
                            self.errors.lock().unwrap().push(format!("console: {line}"));
                        }
                    }
                    use std::io::Write;
                    let mut log = std::fs::OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(self.artifacts.join("console.log"))
                        .unwrap();
                    log.write_all(text.as_bytes()).unwrap();
                }
                other => {
                    eprintln!(
                        "viewer: chromedriver's browser log is not readable ({other:?}); \
                         relying on window.gaitdErrors"
                    );
                    *self.browser_log.lock().unwrap() = false;
                }
            }
        }
        let page = tokio::time::timeout(
            COMMAND,
            self.client.execute(
                "const e = window.gaitdErrors;
                 return Array.isArray(e) ? e.map(x => typeof x === 'string' ? x
                     : (x && x.message) ? String(x.message) : JSON.stringify(x)) : null;",
                vec![],
            ),
        )
        .await;
        let mut errors = self.errors.lock().unwrap();
        if let Ok(Ok(Value::Array(list))) = page {
            for e in list {
                let e = format!("window.gaitdErrors: {}", e.as_str().unwrap_or_default());
                if !errors.contains(&e) {
                    errors.push(e);
                }
            }
        }
        let mut reported = self.reported.lock().unwrap();
        let new = errors[*reported..].to_vec();
        *reported = errors.len();
        new
    }

    async fn check_errors(&self, step: &str) {
        let errors = self.console_errors().await;
        if !errors.is_empty() {
            self.fail(&format!(
                "browser console errors during {step}:\n  {}",
                errors.join("\n  ")
            ))
            .await;
        }
    }

    /// Fails the test with `what`, the page's state and console errors;
    /// saves `failure.png`.
    async fn fail(&self, what: &str) -> ! {
        let short = Duration::from_secs(10);
        let state = tokio::time::timeout(
            short,
            self.client.execute(
                "const q = s => { const e = document.querySelector(s);
                                  return e ? e.textContent.trim() : '(none)'; };
                 return {url: location.href, state: document.body && document.body.dataset.state,
                         modelId: document.body && document.body.dataset.modelId,
                         status: q('#status'), problem: q('#problem')};",
                vec![],
            ),
        )
        .await;
        let state = match state {
            Ok(Ok(v)) => format!(
                "page {} data-state {} data-model-id {}\n#status: {}\n#problem: {}",
                v["url"], v["state"], v["modelId"], v["status"], v["problem"]
            ),
            other => format!("(the page's state is unreadable: {other:?})"),
        };
        let console = match tokio::time::timeout(short, self.console_errors()).await {
            Ok(_) => {
                let errors = self.errors.lock().unwrap();
                if errors.is_empty() {
                    "no console errors".to_string()
                } else {
                    format!("console errors:\n  {}", errors.join("\n  "))
                }
            }
            Err(_) => "(the console is unreadable)".to_string(),
        };
        let failure = self.artifacts.join("failure.png");
        if let Ok(Ok(png)) = tokio::time::timeout(short, self.client.screenshot()).await {
            let _ = std::fs::write(&failure, png);
        }
        panic!(
            "viewer: {what}\n{state}\n{console}\nafter {:.1} s on the page; artefacts (failure.png, \
             server.log, chromedriver.log, console.log) in {}",
            self.since_load(),
            self.artifacts.display()
        );
    }
}
