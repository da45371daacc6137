//! A trajectory response rendered once: the whole body as bytes (JSON or
//! CSV, [`render`]), its strong ETag, known from the inputs before anything
//! is rendered ([`TrajectoryRequest::etag`]), conditional requests
//! (`If-None-Match`, [`matching_tag`]) and the headers every trajectory
//! response carries (`ETag`, `Cache-Control`).
//!
//! An orbit is immutable, so a trajectory is a function of the orbit's
//! numbers, its model, the rate, the strides, the grid, the loop flag, the
//! scaling, the format, the joint space (if asked for) and
//! [`RENDER_VERSION`]; the ETag is a hash of
//! exactly those. With a
//! content coding (gzip, br: tower-http's compression layer on the route)
//! the body differs, so its strong ETag does too: [`tag_encoding`]
//! appends the coding (`"…-gzip"`), and [`matching_tag`] recognises the
//! coded variants a client sends back.
//!
//! CSV numbers are written as `{}` (`Display`) writes them, the shortest
//! digits that read back to the same `f64`, without an exponent, but from
//! `ryu`'s digits instead of the formatting machinery per cell (five times
//! slower: CSV then cost five JSONs).

use axum::body::{Body, Bytes};
use axum::http::{header, HeaderMap, HeaderValue, Response, StatusCode};
use sha2::{Digest, Sha256};

use gaitd_core::joints::KneeDirection;
use gaitd_core::orbit::layout::ORBIT_DIM;
use gaitd_core::robot::Scaling;
use gaitd_core::trajectory::{self, Grid, Sample, Sampler, Sampling, TrajectoryEvent};

/// Version of the rendered bytes, hashed into every ETag: bump it when the
/// body for the same inputs changes (columns, number format, members), so
/// that clients and caches holding the old body see a new tag.
pub const RENDER_VERSION: u32 = 2;

/// `Cache-Control` of a trajectory: the same URL always gives the same
/// bytes.
pub const CACHE_CONTROL: &str = "public, max-age=31536000, immutable";

/// Samples rendered per piece (of a whole body, or of one chunk of a
/// streamed one).
pub const SAMPLES_PER_CHUNK: usize = 256;

/// The content codings the trajectory route may apply, as they appear in
/// `Content-Encoding` and in the suffix of a coded variant's ETag.
const CODINGS: [&str; 2] = ["gzip", "br"];

/// The body's format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    Json,
    Csv,
    /// The events table alone, as CSV (`format=events.csv`).
    EventsCsv,
    /// A numpy archive ([`super::trajectory_formats::npz`]).
    Npz,
    /// An AMP motion file ([`super::trajectory_formats::amp`]).
    Amp,
    /// An MCAP file of ROS 2 messages ([`super::trajectory_formats::ros2`]).
    Mcap,
    /// The OCS2 mode schedule ([`super::trajectory_formats::ocs2`]).
    Ocs2,
}

impl Format {
    /// Every format, in the order the spec lists them.
    pub const ALL: [Format; 7] = [
        Format::Json,
        Format::Csv,
        Format::EventsCsv,
        Format::Npz,
        Format::Amp,
        Format::Mcap,
        Format::Ocs2,
    ];

    pub fn content_type(self) -> &'static str {
        match self {
            Format::Json | Format::Amp | Format::Ocs2 => "application/json",
            Format::Csv | Format::EventsCsv => "text/csv; charset=utf-8",
            Format::Npz => "application/zip",
            Format::Mcap => "application/octet-stream",
        }
    }

    /// Whether the body is rendered whole by
    /// [`super::trajectory_formats`] (never streamed).
    pub fn is_whole(self) -> bool {
        matches!(self, Format::Npz | Format::Amp | Format::Mcap | Format::Ocs2)
    }

    /// Its name in the query, `format=...`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Json => "json",
            Format::Csv => "csv",
            Format::EventsCsv => "events.csv",
            Format::Npz => "npz",
            Format::Amp => "amp",
            Format::Mcap => "mcap",
            Format::Ocs2 => "ocs2",
        }
    }

    /// The format called `name`.
    pub fn from_name(name: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// A checked trajectory request: everything but the orbit's numbers that
/// its body is a function of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectoryRequest {
    pub orbit_id: i64,
    pub rate_hz: f64,
    pub strides: usize,
    pub grid: Grid,
    pub looped: bool,
    pub scaling: Option<Scaling>,
    pub format: Format,
    /// The joint space asked for, as the query gave it (`thigh`, ...).
    pub joints: Option<JointQuery>,
}

/// The joint space of a trajectory request, as the query gave it: thigh
/// and shank in m (`si`: `thigh_m`, `shank_m`, `clearance_m`) or in model
/// units, the knee, the clearance if given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointQuery {
    pub thigh: f64,
    pub shank: f64,
    pub si: bool,
    pub knee: KneeDirection,
    pub clearance: Option<f64>,
}

impl JointQuery {
    fn key(&self) -> (u64, u64, bool, KneeDirection, Option<u64>) {
        (
            self.thigh.to_bits(),
            self.shank.to_bits(),
            self.si,
            self.knee,
            self.clearance.map(f64::to_bits),
        )
    }
}

/// [`TrajectoryRequest`] as a map key: numbers by their bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TrajectoryKey {
    orbit_id: i64,
    rate_hz: u64,
    strides: usize,
    grid: Grid,
    looped: bool,
    scaling: Option<[u64; 3]>,
    format: Format,
    joints: Option<(u64, u64, bool, KneeDirection, Option<u64>)>,
}

impl TrajectoryRequest {
    /// The cache key: the orbit by its id (orbits are immutable), the rest
    /// by value.
    pub fn key(&self) -> TrajectoryKey {
        TrajectoryKey {
            orbit_id: self.orbit_id,
            rate_hz: self.rate_hz.to_bits(),
            strides: self.strides,
            grid: self.grid,
            looped: self.looped,
            scaling: self
                .scaling
                .map(|s| [s.mass_kg.to_bits(), s.leg_length_m.to_bits(), s.gravity.to_bits()]),
            format: self.format,
            joints: self.joints.as_ref().map(JointQuery::key),
        }
    }

    /// What to sample.
    pub fn sampling(&self) -> Sampling {
        Sampling {
            rate_hz: self.rate_hz,
            strides: self.strides,
            grid: self.grid,
            looped: self.looped,
        }
    }

    /// The strong ETag of the body for the orbit `orbit` of the model
    /// `model_id`: a hash of the renderer's version and every input, so
    /// known before rendering and the same in every process.
    pub fn etag(&self, model_id: &str, orbit: &[f64; ORBIT_DIM]) -> HeaderValue {
        let mut hash = Sha256::new();
        hash.update(b"gaitd trajectory\0");
        hash.update(RENDER_VERSION.to_le_bytes());
        hash.update(model_id.as_bytes());
        hash.update(b"\0");
        hash.update(self.orbit_id.to_le_bytes());
        for v in orbit {
            hash.update(v.to_bits().to_le_bytes());
        }
        hash.update(self.rate_hz.to_bits().to_le_bytes());
        hash.update((self.strides as u64).to_le_bytes());
        hash.update(self.grid.name().as_bytes());
        hash.update([b'\0', u8::from(self.looped)]);
        match &self.scaling {
            None => hash.update([0u8]),
            Some(s) => {
                hash.update([1u8]);
                for v in [s.mass_kg, s.leg_length_m, s.gravity] {
                    hash.update(v.to_bits().to_le_bytes());
                }
            }
        }
        hash.update(self.format.name().as_bytes());
        // Hashed only when asked for: the tags of other requests stay.
        if let Some(j) = &self.joints {
            hash.update(b"\0joints\0");
            for v in [j.thigh, j.shank] {
                hash.update(v.to_bits().to_le_bytes());
            }
            hash.update([u8::from(j.si)]);
            hash.update(j.knee.name().as_bytes());
            match j.clearance {
                None => hash.update([0u8]),
                Some(c) => {
                    hash.update([1u8]);
                    hash.update(c.to_bits().to_le_bytes());
                }
            }
        }
        let digest = hash.finalize();
        let hex: String = digest[..16].iter().map(|b| format!("{b:02x}")).collect();
        HeaderValue::from_str(&format!("\"{hex}\"")).expect("hex digits in quotes")
    }
}

/// A rendered trajectory body and what its response needs, with its gzip
/// coding made once, the first time a client asks for it (most HTTP
/// clients do): compressing 1-3 MB for every response would cost more
/// than the render it saves.
#[derive(Debug)]
pub struct Rendered {
    pub etag: HeaderValue,
    pub format: Format,
    pub body: Bytes,
    /// The gzip coding of `body`, once made; `None` inside when it is
    /// larger than [`Rendered::gzip_reserve`] (then it is made for each
    /// response by the compression layer instead).
    gzip: tokio::sync::OnceCell<Option<Bytes>>,
}

impl Rendered {
    /// A rendered body (its gzip coding is made on first use).
    pub fn new(etag: HeaderValue, format: Format, body: Bytes) -> Self {
        Rendered {
            etag,
            format,
            body,
            gzip: tokio::sync::OnceCell::new(),
        }
    }

    /// Room kept in the cache's budget for the gzip coding: half the body
    /// (the numbers of a trajectory compress to 35-45 %).
    fn gzip_reserve(&self) -> usize {
        self.body.len() / 2
    }

    /// Bytes this entry holds or may hold (the body, the room for its gzip
    /// coding, its tag, and the entry itself), fixed when it is made.
    pub fn weight(&self) -> usize {
        self.body.len()
            + self.gzip_reserve()
            + self.etag.len()
            + std::mem::size_of::<Self>()
            + std::mem::size_of::<TrajectoryKey>()
    }

    /// The 200 response, sharing the bytes (no copy).
    pub fn response(&self) -> Response<Body> {
        let mut response = Response::new(Body::from(self.body.clone()));
        headers(response.headers_mut(), &self.etag, self.format);
        response
    }

    /// The 200 response for a request with these headers: the gzip coding
    /// (made once, on the blocking pool, and kept) when the client accepts
    /// gzip, else the body as it is (which the compression layer may still
    /// code, e.g. as br). The coded response's tag gets its `-gzip` suffix
    /// from [`tag_encoding`].
    pub async fn response_for(&self, request: &HeaderMap) -> Response<Body> {
        if !accepts_gzip(request) {
            return self.response();
        }
        let body = self.body.clone();
        let reserve = self.gzip_reserve();
        let coded = self
            .gzip
            .get_or_init(|| async move {
                tokio::task::spawn_blocking(move || gzip(&body).filter(|z| z.len() <= reserve))
                    .await
                    .ok()
                    .flatten()
            })
            .await;
        let Some(coded) = coded else {
            return self.response();
        };
        let mut response = Response::new(Body::from(coded.clone()));
        let h = response.headers_mut();
        headers(h, &self.etag, self.format);
        h.insert(header::CONTENT_ENCODING, HeaderValue::from_static("gzip"));
        h.insert(header::VARY, HeaderValue::from_static("accept-encoding"));
        response
    }
}

/// The gzip coding of `body` (default level), or `None` if writing failed.
fn gzip(body: &[u8]) -> Option<Bytes> {
    use std::io::Write;
    let mut encoder = flate2::write::GzEncoder::new(Vec::with_capacity(body.len() / 3), flate2::Compression::default());
    encoder.write_all(body).ok()?;
    encoder.finish().ok().map(Bytes::from)
}

/// Whether `Accept-Encoding` allows gzip (RFC 9110 §12.5.3): `gzip` (or
/// `x-gzip`) with a non-zero q, or `*` with a non-zero q and no `gzip` of
/// q = 0. Written here because the compression layer's own negotiation is
/// not public; the layer still codes every response this one does not.
pub fn accepts_gzip(request: &HeaderMap) -> bool {
    let mut star = false;
    for value in request.get_all(header::ACCEPT_ENCODING) {
        let Ok(value) = value.to_str() else { continue };
        for item in value.split(',') {
            let mut parts = item.split(';').map(str::trim);
            let coding = parts.next().unwrap_or("").to_ascii_lowercase();
            let q = parts
                .find_map(|p| p.strip_prefix("q=").or_else(|| p.strip_prefix("Q=")))
                .map_or(Some(1.0), |q| q.trim().parse::<f64>().ok())
                .unwrap_or(0.0);
            match coding.as_str() {
                "gzip" | "x-gzip" => return q > 0.0,
                "*" => star = q > 0.0,
                _ => {}
            }
        }
    }
    star
}

/// The headers of a 200 trajectory response.
pub fn headers(headers: &mut HeaderMap, etag: &HeaderValue, format: Format) {
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(format.content_type()));
    headers.insert(header::ETAG, etag.clone());
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static(CACHE_CONTROL));
}

/// The tag of `If-None-Match` that matches `etag` (weak comparison, as
/// RFC 9110 §13.1.2 asks, of `etag` and its content-coded variants), or
/// `etag` itself for `*`; `None` when none matches.
pub fn matching_tag(request: &HeaderMap, etag: &HeaderValue) -> Option<HeaderValue> {
    let ours = etag.to_str().ok()?.trim_matches('"');
    for value in request.get_all(header::IF_NONE_MATCH) {
        let Ok(value) = value.to_str() else { continue };
        for tag in value.split(',').map(str::trim) {
            if tag == "*" {
                return Some(etag.clone());
            }
            let opaque = tag.strip_prefix("W/").unwrap_or(tag);
            let Some(inner) = opaque.strip_prefix('"').and_then(|t| t.strip_suffix('"')) else {
                continue;
            };
            let coded = inner
                .strip_prefix(ours)
                .and_then(|rest| rest.strip_prefix('-'))
                .is_some_and(|coding| CODINGS.contains(&coding));
            if inner == ours || coded {
                return HeaderValue::from_str(opaque).ok();
            }
        }
    }
    None
}

/// The 304 for a client that holds the representation tagged `tag`.
pub fn not_modified(tag: HeaderValue) -> Response<Body> {
    let mut response = Response::new(Body::empty());
    *response.status_mut() = StatusCode::NOT_MODIFIED;
    let headers = response.headers_mut();
    headers.insert(header::ETAG, tag);
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static(CACHE_CONTROL));
    headers.insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    response
}

/// Gives a content-coded response its own strong ETag: `"tag"` becomes
/// `"tag-gzip"` (or `-br`). Runs outside the compression layer.
pub fn tag_encoding<B>(mut response: Response<B>) -> Response<B> {
    let headers = response.headers_mut();
    let coding = headers
        .get(header::CONTENT_ENCODING)
        .and_then(|v| v.to_str().ok())
        .filter(|c| CODINGS.contains(c))
        .map(str::to_string);
    if let (Some(coding), Some(tag)) = (coding, headers.get(header::ETAG).and_then(|t| t.to_str().ok())) {
        if let Some(inner) = tag.strip_prefix('"').and_then(|t| t.strip_suffix('"')) {
            if let Ok(coded) = HeaderValue::from_str(&format!("\"{inner}-{coding}\"")) {
                headers.insert(header::ETAG, coded);
            }
        }
    }
    response
}

/// The whole body of a trajectory: the same bytes as the streamed body
/// (the CSV header line or the JSON members before `rows`, the rows, the
/// JSON tail; the events table is all head).
pub fn render(sampler: &Sampler, format: Format) -> Vec<u8> {
    let total = sampler.len();
    let mut out = head(sampler, format);
    out.reserve(total * trajectory::COLUMN_COUNT * 20);
    let mut numbers = ryu::Buffer::new();
    for start in (0..total).step_by(SAMPLES_PER_CHUNK) {
        write_rows(sampler, start, format, &mut numbers, &mut out);
    }
    if format == Format::Json {
        out.extend_from_slice(b"]}");
    }
    out
}

/// What a body starts with: the CSV header line, or the JSON members
/// before `rows` and `"rows":[`, or the whole events table.
pub fn head(sampler: &Sampler, format: Format) -> Vec<u8> {
    let meta = sampler.metadata();
    match format {
        Format::Csv => {
            let mut out = Vec::new();
            // Writing to a Vec cannot fail.
            let _ = meta.write_csv_header(&mut out);
            out
        }
        Format::Json => meta.json_head(),
        Format::EventsCsv => events_csv(&meta.events, meta.scaled),
        // Rendered whole by trajectory_formats.
        Format::Npz | Format::Amp | Format::Mcap | Format::Ocs2 => Vec::new(),
    }
}

/// The body of `format=events.csv`
/// ([`gaitd_core::trajectory::write_events_csv`]).
pub fn events_csv(events: &[TrajectoryEvent], scaled: bool) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + events.len() * 48);
    // Writing to a Vec cannot fail.
    let _ = trajectory::write_events_csv(events, scaled, &mut out);
    out
}

/// The rows of samples `start..start + SAMPLES_PER_CHUNK` (clipped),
/// appended to `out`; JSON rows after the first are comma separated.
/// The events table has no rows (it is all [`head`]).
pub fn write_rows(sampler: &Sampler, start: usize, format: Format, numbers: &mut ryu::Buffer, out: &mut Vec<u8>) {
    if format == Format::EventsCsv || format.is_whole() {
        return;
    }
    for (i, sample) in sampler.samples(start..start + SAMPLES_PER_CHUNK).iter().enumerate() {
        match format {
            Format::Csv => write_csv_row(sample, numbers, out),
            Format::EventsCsv | Format::Npz | Format::Amp | Format::Mcap | Format::Ocs2 => {}
            Format::Json => {
                if start + i > 0 {
                    out.push(b',');
                }
                // Writing to a Vec cannot fail.
                let _ = trajectory::write_json_row(sample, &mut *out);
            }
        }
    }
}

/// One sample as a CSV line, byte for byte what
/// [`gaitd_core::trajectory::write_csv_row`] writes.
pub fn write_csv_row(sample: &Sample, numbers: &mut ryu::Buffer, out: &mut Vec<u8>) {
    for (i, v) in sample.all_values().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        write_display(v, numbers, out);
    }
    out.push(b'\n');
}

/// `v` as `format!("{v}")` writes it: the shortest digits that read back
/// to `v`, in positional notation (`1`, `0.00012`, `1500000`, `-0`,
/// `NaN`, `inf`), from `ryu`'s shortest digits.
pub fn write_display(v: f64, numbers: &mut ryu::Buffer, out: &mut Vec<u8>) {
    if v.is_nan() {
        out.extend_from_slice(b"NaN");
        return;
    }
    if v.is_infinite() {
        out.extend_from_slice(if v > 0.0 { b"inf" } else { b"-inf" });
        return;
    }
    if v == 0.0 {
        out.extend_from_slice(if v.is_sign_negative() { b"-0" } else { b"0" });
        return;
    }
    if may_tie(v) {
        // Writing to a Vec cannot fail.
        let _ = std::io::Write::write_fmt(out, format_args!("{v}"));
        return;
    }
    let text = numbers.format_finite(v).as_bytes();
    let (negative, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    let (mantissa, exponent) = match text.iter().position(|&c| c == b'e') {
        Some(at) => (&text[..at], parse_exponent(&text[at + 1..])),
        None => (text, 0),
    };
    // The digits without the point, and where the point goes: after
    // `point` digits (negative: that many zeros before them).
    let mut digits = [0u8; 24];
    let mut count = 0;
    let mut integer_digits = mantissa.len();
    for (i, &c) in mantissa.iter().enumerate() {
        if c == b'.' {
            integer_digits = i;
        } else {
            digits[count] = c;
            count += 1;
        }
    }
    let mut point = integer_digits as i32 + exponent;
    let mut first = 0;
    while first < count && digits[first] == b'0' {
        first += 1;
        point -= 1;
    }
    while count > first && digits[count - 1] == b'0' {
        count -= 1;
    }
    let digits = &digits[first..count];
    if negative {
        out.push(b'-');
    }
    if point <= 0 {
        out.extend_from_slice(b"0.");
        out.resize(out.len() + (-point) as usize, b'0');
        out.extend_from_slice(digits);
    } else if point as usize >= digits.len() {
        out.extend_from_slice(digits);
        out.resize(out.len() + point as usize - digits.len(), b'0');
    } else {
        let (int, frac) = digits.split_at(point as usize);
        out.extend_from_slice(int);
        out.push(b'.');
        out.extend_from_slice(frac);
    }
}

/// Whether the shortest digits of `v` could be a tie between two
/// candidates, which `ryu` breaks to even and `Display` away from zero:
/// only when the exact decimal expansion of `v` has at most 18
/// significant digits (a tie at k digits is an exact value of k + 1
/// digits ending in 5, and the shortest digits are at most 17). With
/// `v = m 2^e` (m odd), that is an integer of 2^53 or more (smaller ones
/// are written exactly), or `m 5^-e < 10^18`. Rare: trajectories never
/// reach 2^53, and a fraction needs at most 25 binary digits for it.
fn may_tie(v: f64) -> bool {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1u64 << 52) - 1);
    let (mut m, mut e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), biased - 1075)
    };
    if m == 0 {
        return false;
    }
    let zeros = m.trailing_zeros();
    m >>= zeros;
    e += zeros as i32;
    if e >= 0 {
        return v.abs() >= 9_007_199_254_740_992.0;
    }
    if e < -25 {
        return false;
    }
    u128::from(m) * 5u128.pow((-e) as u32) < 1_000_000_000_000_000_000
}

fn parse_exponent(text: &[u8]) -> i32 {
    let (sign, digits) = match text.split_first() {
        Some((b'-', rest)) => (-1, rest),
        _ => (1, text),
    };
    sign * digits.iter().fold(0i32, |acc, d| acc * 10 + i32::from(d - b'0'))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accept(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT_ENCODING, HeaderValue::from_str(value).unwrap());
        h
    }

    #[test]
    fn gzip_is_accepted_as_rfc_9110_says() {
        for yes in [
            "gzip",
            "GZIP",
            "x-gzip",
            "br, gzip;q=0.5",
            "gzip, deflate, br",
            "*",
            "br;q=1, *;q=0.1",
        ] {
            assert!(accepts_gzip(&accept(yes)), "{yes}");
        }
        for no in [
            "br",
            "identity",
            "gzip;q=0",
            "gzip; q=0.0, br",
            "*;q=0",
            "*, gzip;q=0",
            "gzip;q=x",
        ] {
            assert!(!accepts_gzip(&accept(no)), "{no}");
        }
        assert!(!accepts_gzip(&HeaderMap::new()));
    }

    /// The gzip coding is made once and shared by every response: the same
    /// bytes (not a copy) twice, decoding to the body, within the room the
    /// entry's weight kept for it.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn the_gzip_coding_is_made_once_and_shared() {
        let body: Vec<u8> = (0..20_000)
            .flat_map(|i| format!("{},{}\n", i, f64::from(i).sqrt()).into_bytes())
            .collect();
        let rendered = Rendered::new(HeaderValue::from_static("\"t\""), Format::Csv, body.clone().into());
        let weight = rendered.weight();
        let first = rendered.response_for(&accept("gzip")).await;
        let second = rendered.response_for(&accept("gzip, br")).await;
        for r in [&first, &second] {
            assert_eq!(r.headers()[header::CONTENT_ENCODING], "gzip");
            assert_eq!(r.headers()[header::VARY], "accept-encoding");
        }
        let a = axum::body::to_bytes(first.into_body(), usize::MAX).await.unwrap();
        let b = axum::body::to_bytes(second.into_body(), usize::MAX).await.unwrap();
        assert_eq!(
            a.as_ptr(),
            b.as_ptr(),
            "the second response copied or re-coded the body"
        );
        assert!(a.len() <= body.len() / 2);
        assert_eq!(rendered.weight(), weight, "the weight changed after coding");
        let mut decoded = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(&a[..]), &mut decoded).unwrap();
        assert!(decoded == body);
        // Without gzip: the body itself, uncoded.
        let plain = rendered.response_for(&accept("br")).await;
        assert!(!plain.headers().contains_key(header::CONTENT_ENCODING));
        let p = axum::body::to_bytes(plain.into_body(), usize::MAX).await.unwrap();
        assert_eq!(p.as_ptr(), rendered.body.as_ptr());
    }

    fn display(v: f64) -> String {
        let mut out = Vec::new();
        write_display(v, &mut ryu::Buffer::new(), &mut out);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn numbers_are_written_as_display_writes_them() {
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1.5e-7,
            1e-5,
            1e-4,
            123456.789,
            1e15,
            1e16,
            1e17,
            1.2345e21,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -2.2250738585072014e-308,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            std::f64::consts::PI,
            0.29 * 100.0,
            1.0 + 2f64.powi(-17),
            1690060720831323.3,
            -(2f64.powi(60) + 2f64.powi(8)),
            0.1 + 0.2,
        ];
        for v in special {
            assert_eq!(display(v), format!("{v}"), "{v:?}");
        }
        // Random bit patterns (every exponent), and random values of the
        // sizes a trajectory has.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..200_000 {
            let bits = f64::from_bits(next());
            let small = (next() >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0;
            // Few binary digits: the values whose digits may tie.
            let dyadic = (next() >> (10 + next() % 50)) as f64 / 2f64.powi((next() % 40) as i32);
            for v in [bits, small, small * 1e-9, dyadic, -dyadic * 1e12] {
                assert_eq!(display(v), format!("{v}"), "{v:?}");
            }
        }
    }

    #[test]
    fn the_etag_follows_every_input_and_if_none_match_finds_it() {
        let request = TrajectoryRequest {
            orbit_id: 7,
            rate_hz: 500.0,
            strides: 2,
            grid: Grid::Uniform,
            looped: false,
            scaling: None,
            format: Format::Json,
            joints: None,
        };
        let orbit = [0.5; ORBIT_DIM];
        let tag = request.etag("m", &orbit);
        assert_eq!(tag, request.etag("m", &orbit));
        let mut other_orbit = orbit;
        other_orbit[3] = 0.25;
        let variants = [
            request.etag("n", &orbit),
            request.etag("m", &other_orbit),
            TrajectoryRequest {
                rate_hz: 400.0,
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest { strides: 3, ..request }.etag("m", &orbit),
            TrajectoryRequest {
                scaling: Some(Scaling {
                    mass_kg: 12.0,
                    leg_length_m: 0.3,
                    gravity: 9.81,
                }),
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                format: Format::Csv,
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                format: Format::EventsCsv,
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                grid: Grid::Exact,
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                looped: true,
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                joints: Some(JointQuery {
                    thigh: 0.5,
                    shank: 0.55,
                    si: false,
                    knee: KneeDirection::Backward,
                    clearance: None,
                }),
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                joints: Some(JointQuery {
                    thigh: 0.5,
                    shank: 0.55,
                    si: false,
                    knee: KneeDirection::Forward,
                    clearance: None,
                }),
                ..request
            }
            .etag("m", &orbit),
            TrajectoryRequest {
                joints: Some(JointQuery {
                    thigh: 0.5,
                    shank: 0.55,
                    si: false,
                    knee: KneeDirection::Backward,
                    clearance: Some(0.05),
                }),
                ..request
            }
            .etag("m", &orbit),
        ];
        for (i, v) in variants.iter().enumerate() {
            assert_ne!(v, &tag);
            assert!(variants[..i].iter().all(|u| u != v), "variant {i} repeats a tag");
        }
        let keys = [
            TrajectoryRequest {
                grid: Grid::Exact,
                ..request
            }
            .key(),
            TrajectoryRequest {
                looped: true,
                ..request
            }
            .key(),
        ];
        assert!(keys.iter().all(|k| *k != request.key()) && keys[0] != keys[1]);
        let text = tag.to_str().unwrap();
        assert!(
            text.starts_with('"') && text.ends_with('"') && text.len() == 34,
            "{text}"
        );
        let inner = text.trim_matches('"');
        let ask = |value: &str| {
            let mut h = HeaderMap::new();
            h.insert(header::IF_NONE_MATCH, HeaderValue::from_str(value).unwrap());
            matching_tag(&h, &tag).map(|t| t.to_str().unwrap().to_string())
        };
        assert_eq!(ask(text).as_deref(), Some(text));
        assert_eq!(ask(&format!("W/{text}")).as_deref(), Some(text));
        assert_eq!(ask("*").as_deref(), Some(text));
        let gzip = format!("\"{inner}-gzip\"");
        assert_eq!(ask(&format!("\"x\", {gzip}")).as_deref(), Some(gzip.as_str()));
        assert_eq!(ask(&format!("\"{inner}-zstd\"")), None);
        assert_eq!(ask("\"x\""), None);
        assert_eq!(ask(variants[0].to_str().unwrap()), None);
        assert_eq!(matching_tag(&HeaderMap::new(), &tag), None);
    }

    #[test]
    fn a_coded_body_gets_its_own_tag() {
        let tagged = |coding: Option<&'static str>| {
            let mut response = Response::new(());
            let headers = response.headers_mut();
            headers.insert(header::ETAG, HeaderValue::from_static("\"abc\""));
            if let Some(coding) = coding {
                headers.insert(header::CONTENT_ENCODING, HeaderValue::from_static(coding));
            }
            tag_encoding(response).headers()[header::ETAG].clone()
        };
        assert_eq!(tagged(None), "\"abc\"");
        assert_eq!(tagged(Some("br")), "\"abc-br\"");
        assert_eq!(tagged(Some("gzip")), "\"abc-gzip\"");
    }
}
