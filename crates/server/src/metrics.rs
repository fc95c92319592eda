//! `GET /metrics`: counters and histograms in the Prometheus text exposition format (0.0.4),
//! written by hand: the format is a few lines per metric and a client crate would add a
//! registry, global state and dependencies for no gain here.
//!
//! Every label takes a bounded set of values, whatever clients send: `method` is one of the
//! nine standard methods or `other`, `route` a route template or `unmatched`, `status` a
//! number.
//!
//! - `relight_http_requests_total{method, route, status}` and
//!   `relight_http_response_bytes_total{route}` (bodies of known length; SSE streams are not
//!   counted), `relight_http_request_duration_seconds` (histogram),
//! - `relight_changes_total{changed}`, `relight_recomposite_seconds` and
//!   `relight_dirty_tiles` (histograms per change that changed the state),
//! - `relight_atlas_encodes_total` (whole-atlas EXR and PNG encodings made),
//! - gauges `relight_version`, `relight_tiles`, `relight_terms`.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::HttpBody;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::AppState;
use relight_core::live::{Applied, Session};

/// A cumulative histogram with fixed upper bounds.
#[derive(Debug)]
struct Histogram {
    bounds: &'static [f64],
    counts: Vec<u64>,
    sum: f64,
    count: u64,
}

impl Histogram {
    fn new(bounds: &'static [f64]) -> Histogram {
        Histogram {
            bounds,
            counts: vec![0; bounds.len()],
            sum: 0.0,
            count: 0,
        }
    }

    fn observe(&mut self, value: f64) {
        for (bound, count) in self.bounds.iter().zip(&mut self.counts) {
            if value <= *bound {
                *count += 1;
            }
        }
        self.sum += value;
        self.count += 1;
    }

    fn write(&self, out: &mut String, name: &str, help: &str) {
        let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} histogram");
        for (bound, count) in self.bounds.iter().zip(&self.counts) {
            let _ = writeln!(out, "{name}_bucket{{le=\"{bound}\"}} {count}");
        }
        let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {}", self.count);
        let _ = writeln!(out, "{name}_sum {}\n{name}_count {}", self.sum, self.count);
    }
}

const SECONDS_BOUNDS: &[f64] = &[
    0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5,
];
const TILE_BOUNDS: &[f64] = &[
    0.0, 1.0, 4.0, 16.0, 64.0, 128.0, 256.0, 512.0, 1024.0, 4096.0,
];

#[derive(Debug)]
struct Counters {
    requests: BTreeMap<(String, String, u16), u64>,
    bytes: BTreeMap<String, u64>,
    request_seconds: Histogram,
    changes: [u64; 2],
    recomposite_seconds: Histogram,
    dirty_tiles: Histogram,
}

/// The server's counters and histograms, shared by every handler; `render` writes them out
/// for `GET /metrics`.
#[derive(Debug)]
pub struct Metrics {
    counters: Mutex<Counters>,
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics {
            counters: Mutex::new(Counters {
                requests: BTreeMap::new(),
                bytes: BTreeMap::new(),
                request_seconds: Histogram::new(SECONDS_BOUNDS),
                changes: [0; 2],
                recomposite_seconds: Histogram::new(SECONDS_BOUNDS),
                dirty_tiles: Histogram::new(TILE_BOUNDS),
            }),
        }
    }
}

impl Metrics {
    fn lock(&self) -> std::sync::MutexGuard<'_, Counters> {
        // Counters are plain numbers: a poisoned lock still holds usable ones.
        self.counters
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Counts one answered request by method (a standard one or `other`), route template
    /// and status, adds its body's length when known, and observes how long it took.
    pub fn record_request(
        &self,
        method: &Method,
        route: &str,
        status: StatusCode,
        bytes: Option<u64>,
        took: Duration,
    ) {
        let mut counters = self.lock();
        *counters
            .requests
            .entry((
                method_label(method).to_string(),
                route.to_string(),
                status.as_u16(),
            ))
            .or_default() += 1;
        if let Some(bytes) = bytes {
            *counters.bytes.entry(route.to_string()).or_default() += bytes;
        }
        counters.request_seconds.observe(took.as_secs_f64());
    }

    /// Counts one accepted change by whether it changed the state, and for one that did,
    /// observes its recomposite time and dirty tile count.
    pub fn record_change(&self, applied: &Applied) {
        let mut counters = self.lock();
        counters.changes[applied.changed as usize] += 1;
        if applied.changed {
            counters
                .recomposite_seconds
                .observe(applied.recomposite_ms / 1e3);
            counters
                .dirty_tiles
                .observe(applied.dirty_tiles.len() as f64);
        }
    }

    /// The exposition text, with the session's gauges.
    pub fn render(&self, session: &Session) -> String {
        let counters = self.lock();
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# HELP relight_http_requests_total HTTP requests answered.\n# TYPE relight_http_requests_total counter"
        );
        for ((method, route, status), count) in &counters.requests {
            let _ = writeln!(
                out,
                "relight_http_requests_total{{method=\"{}\",route=\"{}\",status=\"{status}\"}} {count}",
                escape(method),
                escape(route)
            );
        }
        let _ = writeln!(
            out,
            "# HELP relight_http_response_bytes_total Response body bytes served (bodies of known length).\n# TYPE relight_http_response_bytes_total counter"
        );
        for (route, bytes) in &counters.bytes {
            let _ = writeln!(
                out,
                "relight_http_response_bytes_total{{route=\"{}\"}} {bytes}",
                escape(route)
            );
        }
        counters.request_seconds.write(
            &mut out,
            "relight_http_request_duration_seconds",
            "Time to answer a request (to the response head).",
        );
        let _ = writeln!(
            out,
            "# HELP relight_changes_total Change requests applied (changed=false: the state was already so).\n# TYPE relight_changes_total counter"
        );
        let _ = writeln!(
            out,
            "relight_changes_total{{changed=\"false\"}} {}",
            counters.changes[0]
        );
        let _ = writeln!(
            out,
            "relight_changes_total{{changed=\"true\"}} {}",
            counters.changes[1]
        );
        counters.recomposite_seconds.write(
            &mut out,
            "relight_recomposite_seconds",
            "Recomposite, encode and commit time per change.",
        );
        counters.dirty_tiles.write(
            &mut out,
            "relight_dirty_tiles",
            "Tiles recomposited per change.",
        );
        let _ = writeln!(
            out,
            "# HELP relight_atlas_encodes_total Whole-atlas images encoded (requests that come together share one).\n# TYPE relight_atlas_encodes_total counter\nrelight_atlas_encodes_total {}",
            session.atlas_encodes()
        );
        let gauges = [
            (
                "relight_version",
                "The current state version.",
                session.tiles().version(),
            ),
            (
                "relight_tiles",
                "Tiles in the atlas.",
                session.tiles().tile_count() as u64,
            ),
            (
                "relight_terms",
                "Terms in the bake.",
                session.bake().terms.len() as u64,
            ),
        ];
        for (name, help, value) in gauges {
            let _ = writeln!(
                out,
                "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}"
            );
        }
        out
    }
}

/// The `method` label: a standard method's name, or `other` for any extension method (a
/// client may send any token as a method; storing it would let it grow the metrics at will).
fn method_label(method: &Method) -> &'static str {
    match *method {
        Method::GET => "GET",
        Method::HEAD => "HEAD",
        Method::POST => "POST",
        Method::PUT => "PUT",
        Method::PATCH => "PATCH",
        Method::DELETE => "DELETE",
        Method::OPTIONS => "OPTIONS",
        Method::CONNECT => "CONNECT",
        Method::TRACE => "TRACE",
        _ => "other",
    }
}

/// Label values escape backslash, double quote and newline.
fn escape(value: &str) -> String {
    value
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Middleware: counts every request by its route pattern (not its path, so tile requests
/// share one label), status and body size.
pub async fn track_requests(
    State(app): State<Arc<AppState>>,
    request: Request,
    next: Next,
) -> Response {
    let started = Instant::now();
    let method = request.method().clone();
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_owned());
    let response = next.run(request).await;
    let bytes = response.body().size_hint().exact();
    let route = route.as_deref().unwrap_or("unmatched");
    app.metrics
        .record_request(&method, route, response.status(), bytes, started.elapsed());
    response
}

pub async fn render(State(app): State<Arc<AppState>>) -> Response {
    let text = app.metrics.render(&app.session);
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        text,
    )
        .into_response()
}
