//! The browser viewer at `GET /`: one HTML page, its script and its style
//! sheet, compiled into the binary (no CDN, nothing fetched at run time).
//! The page draws the bifurcation diagram, the gait animation and the
//! footfall and force plots from the JSON API itself; it owns no data.

use axum::http::{header, HeaderValue, Method};
use axum::response::{IntoResponse, Response};

use super::Routes;

/// The assets, as the page links them.
const INDEX_HTML: &str = include_str!("../../assets/viewer/index.html");
const APP_JS: &str = include_str!("../../assets/viewer/app.js");
const STYLE_CSS: &str = include_str!("../../assets/viewer/style.css");

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::GET, "/", index)
        .route(Method::GET, "/viewer/app.js", app_js)
        .route(Method::GET, "/viewer/style.css", style_css)
}

/// An embedded asset. `no-cache`: a browser revalidates, so a new binary's
/// page is never mixed with an old script.
fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            (header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")),
        ],
        body,
    )
        .into_response()
}

async fn index() -> Response {
    asset("text/html; charset=utf-8", INDEX_HTML)
}

async fn app_js() -> Response {
    asset("text/javascript; charset=utf-8", APP_JS)
}

async fn style_css() -> Response {
    asset("text/css; charset=utf-8", STYLE_CSS)
}
