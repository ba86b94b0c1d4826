//! The web side: the face page, the per-support page, the live push (SSE) and the JSON API.
//!
//! | route | what |
//! |---|---|
//! | `/` | live face profile (`web/index.html`, `web/face.js`) |
//! | `/support/<pc>/<id>` | one support: current values live, history plots (`web/support.html`, `web/support.js`) |
//! | `/static/<file>` | the embedded CSS and scripts (no build step, no CDN: the mine network has no internet) |
//! | `/api/events` | SSE: event `snapshot` with a full [`FaceDocument`] on connect, then at most every 200 ms while something changes and at least every 2 s |
//! | `/api/face` | [`FaceDocument`]: everything the page shows |
//! | `/api/alarms` | active alarms and the most recent stored transitions |
//! | `/api/pcs` | the PCs ([`crate::state::PcView`] array) |
//! | `/api/supports/<pc>/<id>` | one support ([`crate::state::SupportView`]) |
//! | `/api/supports/<pc>/<id>/history?minutes=N` | its history, at most [`MAX_HISTORY_POINTS`] points |
//! | `/api/metrics` | link metrics per PC and the store's counters |
//!
//! Live push never touches the ingest path: one publisher task ([`publish_snapshots`]) renders
//! the snapshot JSON once per change (rate-limited) into a [`tokio::sync::watch`] channel, and
//! each SSE client reads the latest value at its own pace; a slow client skips intermediate
//! snapshots instead of holding anything up.
//!
//! # DOM contract (the browser test `tests/face/browser/check.mjs` relies on it)
//!
//! On `/`: every support is an element with `data-support-id`, `data-pc`, `data-height-mm`
//! (1 decimal; empty without geometry), `data-pitch-deg` (2 decimals; empty without geometry)
//! and `data-state` (`ok|alarm|stale|offline`); each PC has an element `data-pc-status="<pc>"`
//! with `data-online="true|false"`; `document.body.dataset.ready` becomes `"true"` once the first
//! snapshot is rendered; the alarm list is the element `#alarms`, whose rows carry
//! `data-alarm-rule`, `data-support-id` and `data-pc` (and nothing else on the page outside
//! `#alarms` carries `data-support-id`). On `/support/<pc>/<id>`: `#height-mm` and `#pitch-deg`
//! hold the current values as text with the same decimals.

use std::convert::Infallible;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::Router;
use axum::extract::{Path, Query, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::sse::{Event, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use futures_util::StreamExt;
use futures_util::stream::{self, Stream};
use serde::Serialize;
use tokio::sync::watch;
use tokio_stream::wrappers::WatchStream;

use crate::state::{AlarmView, FaceSnapshot, LinkView};
use crate::store::{MAX_HISTORY_POINTS, StoreReader, StoreStats, StoreStatsView, StoredAlarm};
use crate::{SharedState, lock, wall_clock_ns};

/// Shortest time between two pushed snapshots.
pub const PUSH_MIN_INTERVAL: Duration = Duration::from_millis(200);
/// Longest time between two pushed snapshots (heartbeat: ages and stale states move on).
pub const PUSH_MAX_INTERVAL: Duration = Duration::from_secs(2);

/// Most stored alarm transitions `/api/alarms` returns.
const RECENT_ALARMS: usize = 200;

const INDEX_HTML: &str = include_str!("../web/index.html");
const SUPPORT_HTML: &str = include_str!("../web/support.html");
const FACE_CSS: &str = include_str!("../web/face.css");
const COMMON_JS: &str = include_str!("../web/common.js");
const FACE_JS: &str = include_str!("../web/face.js");
const SUPPORT_JS: &str = include_str!("../web/support.js");

/// Everything the face page shows: the state's snapshot plus the store's counters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaceDocument {
    /// The face state.
    #[serde(flatten)]
    pub snapshot: FaceSnapshot,
    /// The history store's counters (`null` without a store).
    pub store: Option<StoreStatsView>,
}

/// What the web handlers share.
#[derive(Clone)]
pub struct WebContext {
    state: SharedState,
    store: Option<StoreReader>,
    store_stats: Option<Arc<StoreStats>>,
    retention: Duration,
    snapshots: watch::Receiver<Arc<str>>,
    shutdown: watch::Receiver<bool>,
}

impl std::fmt::Debug for WebContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WebContext").field("retention", &self.retention).finish_non_exhaustive()
    }
}

impl WebContext {
    /// A context over `state`, with the history `store` (reader and counters; `None`: no
    /// history), pushing what [`publish_snapshots`] sends on `snapshots`; SSE streams end when
    /// `shutdown` becomes `true` (so that a graceful shutdown does not wait for browsers).
    pub fn new(
        state: SharedState,
        store: Option<(StoreReader, Arc<StoreStats>)>,
        retention: Duration,
        snapshots: watch::Receiver<Arc<str>>,
        shutdown: watch::Receiver<bool>,
    ) -> Self {
        let (store, store_stats) = store.map_or((None, None), |(r, s)| (Some(r), Some(s)));
        Self { state, store, store_stats, retention, snapshots, shutdown }
    }

    fn document(&self, now_ns: u64) -> FaceDocument {
        let snapshot = lock(&self.state).snapshot(now_ns);
        FaceDocument { snapshot, store: self.store_stats.as_ref().map(|s| s.view()) }
    }
}

/// Renders the snapshot JSON of `state` into `tx`: every [`PUSH_MIN_INTERVAL`] when the state
/// changed (including a PC turning stale), and every [`PUSH_MAX_INTERVAL`] regardless; ends
/// when `shutdown` becomes `true` or its sender is dropped.
pub async fn publish_snapshots(
    state: SharedState,
    store_stats: Option<Arc<StoreStats>>,
    tx: watch::Sender<Arc<str>>,
    mut shutdown: watch::Receiver<bool>,
) {
    let mut tick = tokio::time::interval(PUSH_MIN_INTERVAL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last_version = None;
    let mut last_push = Instant::now();
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    break;
                }
            }
        }
        let now = wall_clock_ns();
        let snapshot = {
            let mut face = lock(&state);
            face.tick(now);
            let version = face.version();
            if last_version == Some(version) && last_push.elapsed() < PUSH_MAX_INTERVAL {
                continue;
            }
            last_version = Some(version);
            face.snapshot(now)
        };
        last_push = Instant::now();
        let document = FaceDocument { snapshot, store: store_stats.as_ref().map(|s| s.view()) };
        match serde_json::to_string(&document) {
            Ok(json) => {
                tx.send_replace(Arc::from(json));
            }
            Err(e) => tracing::warn!("face snapshot not serialisable: {e}"),
        }
    }
}

/// The router with every route of the module documentation.
pub fn router(ctx: WebContext) -> Router {
    Router::new()
        .route("/", get(|| async { html(INDEX_HTML) }))
        .route("/support/{pc}/{id}", get(support_page))
        .route("/static/{file}", get(static_file))
        .route("/api/events", get(events))
        .route("/api/face", get(api_face))
        .route("/api/alarms", get(api_alarms))
        .route("/api/pcs", get(api_pcs))
        .route("/api/metrics", get(api_metrics))
        .route("/api/supports/{pc}/{id}", get(api_support))
        .route("/api/supports/{pc}/{id}/history", get(api_history))
        .fallback(not_found)
        .with_state(ctx)
}

fn html(body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

/// A JSON response that browsers and proxies do not cache.
fn json<T: Serialize>(status: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (
            status,
            [
                (header::CONTENT_TYPE, HeaderValue::from_static("application/json")),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
            ],
            body,
        )
            .into_response(),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, &format!("not serialisable: {e}")),
    }
}

#[derive(Serialize)]
struct ErrorBody<'a> {
    error: &'a str,
}

fn error(status: StatusCode, message: &str) -> Response {
    let body = serde_json::to_vec(&ErrorBody { error: message }).unwrap_or_default();
    (status, [(header::CONTENT_TYPE, "application/json"), (header::CACHE_CONTROL, "no-store")], body).into_response()
}

async fn not_found(uri: axum::http::Uri) -> Response {
    if uri.path().starts_with("/api/") {
        error(StatusCode::NOT_FOUND, &format!("no such API: {}", uri.path()))
    } else {
        (StatusCode::NOT_FOUND, [(header::CONTENT_TYPE, "text/plain; charset=utf-8")], "not found\n").into_response()
    }
}

fn parse_support_id(text: &str) -> Option<u16> {
    text.parse::<u16>().ok().filter(|&id| id != 0)
}

async fn support_page(Path((_pc, id)): Path<(String, String)>) -> Response {
    if parse_support_id(&id).is_none() {
        return (StatusCode::NOT_FOUND, [(header::CONTENT_TYPE, "text/plain; charset=utf-8")], "no such support\n")
            .into_response();
    }
    html(SUPPORT_HTML)
}

async fn static_file(Path(file): Path<String>) -> Response {
    let (body, kind) = match file.as_str() {
        "face.css" => (FACE_CSS, "text/css; charset=utf-8"),
        "common.js" => (COMMON_JS, "text/javascript; charset=utf-8"),
        "face.js" => (FACE_JS, "text/javascript; charset=utf-8"),
        "support.js" => (SUPPORT_JS, "text/javascript; charset=utf-8"),
        _ => return not_found(axum::http::Uri::from_static("/static")).await,
    };
    ([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

async fn events(State(ctx): State<WebContext>) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    // A fresh snapshot first (not the last pushed one, which may be up to 2 s old), then every
    // pushed one from now on.
    let mut updates = ctx.snapshots.clone();
    updates.mark_unchanged();
    let first = serde_json::to_string(&ctx.document(wall_clock_ns())).unwrap_or_else(|_| "{}".into());
    let first = Event::default().event("snapshot").retry(Duration::from_millis(1000)).data(first);
    let updates = WatchStream::from_changes(updates).map(|json| Event::default().event("snapshot").data(&*json));
    let mut shutdown = ctx.shutdown.clone();
    let stop = async move {
        let _ = shutdown.wait_for(|stop| *stop).await;
    };
    Sse::new(stream::once(async move { first }).chain(updates).take_until(stop).map(Ok))
}

async fn api_face(State(ctx): State<WebContext>) -> Response {
    json(StatusCode::OK, &ctx.document(wall_clock_ns()))
}

async fn api_pcs(State(ctx): State<WebContext>) -> Response {
    let pcs = lock(&ctx.state).snapshot(wall_clock_ns()).pcs;
    json(StatusCode::OK, &pcs)
}

#[derive(Serialize)]
struct Metrics {
    now_ns: u64,
    pcs: Vec<LinkView>,
    store: Option<StoreStatsView>,
}

async fn api_metrics(State(ctx): State<WebContext>) -> Response {
    let now = wall_clock_ns();
    let pcs = lock(&ctx.state).metrics(now);
    json(StatusCode::OK, &Metrics { now_ns: now, pcs, store: ctx.store_stats.as_ref().map(|s| s.view()) })
}

#[derive(Serialize)]
struct Alarms {
    active: Vec<AlarmView>,
    recent: Vec<StoredAlarm>,
    recent_error: Option<String>,
}

async fn api_alarms(State(ctx): State<WebContext>) -> Response {
    let active = lock(&ctx.state).active_alarms();
    let (recent, recent_error) = match ctx.store.clone() {
        None => (Vec::new(), None),
        Some(reader) => {
            let since = wall_clock_ns().saturating_sub(duration_ns(ctx.retention));
            match tokio::task::spawn_blocking(move || reader.recent_alarms(since, RECENT_ALARMS)).await {
                Ok(Ok(rows)) => (rows, None),
                Ok(Err(e)) => (Vec::new(), Some(e.to_string())),
                Err(e) => (Vec::new(), Some(format!("query task failed: {e}"))),
            }
        }
    };
    json(StatusCode::OK, &Alarms { active, recent, recent_error })
}

async fn api_support(State(ctx): State<WebContext>, Path((pc, id)): Path<(String, String)>) -> Response {
    let Some(id) = parse_support_id(&id) else {
        return error(StatusCode::BAD_REQUEST, &format!("`{id}` is not a support id (1..=65535)"));
    };
    match lock(&ctx.state).support(&pc, id, wall_clock_ns()) {
        Some(view) => json(StatusCode::OK, &view),
        None => error(StatusCode::NOT_FOUND, &format!("PC `{pc}` reports no support {id}")),
    }
}

fn duration_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

#[derive(Serialize)]
struct History {
    pc: String,
    support_id: u16,
    minutes: f64,
    from_ns: u64,
    to_ns: u64,
    points: Vec<crate::store::HistoryPoint>,
}

async fn api_history(
    State(ctx): State<WebContext>,
    Path((pc, id)): Path<(String, String)>,
    Query(query): Query<Vec<(String, String)>>,
) -> Response {
    let Some(id) = parse_support_id(&id) else {
        return error(StatusCode::BAD_REQUEST, &format!("`{id}` is not a support id (1..=65535)"));
    };
    let max_minutes = (ctx.retention.as_secs_f64() / 60.0).max(1.0);
    let minutes = match query.iter().rev().find(|(k, _)| k == "minutes") {
        None => 60.0_f64.min(max_minutes),
        Some((_, text)) => match text.parse::<f64>() {
            Ok(m) if m.is_finite() && m > 0.0 => m.min(max_minutes),
            _ => {
                return error(
                    StatusCode::BAD_REQUEST,
                    &format!("minutes=`{text}`: expected a positive number (at most {max_minutes} for the retention)"),
                );
            }
        },
    };
    let Some(reader) = ctx.store.clone() else {
        return error(StatusCode::SERVICE_UNAVAILABLE, "no history store");
    };
    let to_ns = wall_clock_ns();
    let from_ns = to_ns.saturating_sub((minutes * 60e9) as u64);
    let query_pc = pc.clone();
    let result =
        tokio::task::spawn_blocking(move || reader.history(&query_pc, id, from_ns, to_ns, MAX_HISTORY_POINTS)).await;
    match result {
        Ok(Ok(points)) => json(StatusCode::OK, &History { pc, support_id: id, minutes, from_ns, to_ns, points }),
        Ok(Err(e)) => error(StatusCode::INTERNAL_SERVER_ERROR, &e.to_string()),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, &format!("query task failed: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::FaceState;
    use crate::store::{Store, StoreOptions};
    use shieldpose_bridge::wire::{Kind, WireHeader};
    use shieldpose_shm_types::{
        AlarmRecord, AlarmRule, AlarmTransition, FaceAttitude, NO_CYCLE, SupportAttitude, SupportStatus,
    };
    use std::sync::Mutex;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    use tokio::net::TcpStream;

    fn header(sequence: u64) -> WireHeader {
        WireHeader { kind: Kind::Attitude, sequence, session_id: 1, sent_wall_ns: 0 }
    }

    fn sample(ids: &[u16]) -> Box<FaceAttitude> {
        let mut face = Box::new(FaceAttitude::ZEROED);
        for (slot, &id) in ids.iter().enumerate() {
            let mut s = SupportAttitude::unsolved(id);
            s.status = SupportStatus::HELD;
            s.height_mm = 2000.0 + f64::from(id) + 0.04;
            s.pitch_deg = 0.123;
            face.supports[slot] = s;
        }
        face.supports_in_use = ids.len() as u32;
        face.wall_clock_ns = wall_clock_ns();
        face
    }

    struct Server {
        addr: std::net::SocketAddr,
        state: SharedState,
        snapshots: watch::Sender<Arc<str>>,
        shutdown: watch::Sender<bool>,
        store: Store,
    }

    async fn server(name: &str) -> Server {
        let state: SharedState = Arc::new(Mutex::new(FaceState::new("f1", 3000)));
        {
            let mut s = lock(&state);
            s.set_online("pc1", true, wall_clock_ns());
            s.apply_attitude("pc1", &header(0), &sample(&[1, 2, 3]), wall_clock_ns());
            let record = AlarmRecord {
                sequence: 0,
                wall_clock_ns: wall_clock_ns(),
                cycle: NO_CYCLE,
                value: 9.0,
                limit: 5.0,
                rule: AlarmRule::Twist.code(),
                support_id: 2,
                transition: AlarmTransition::Raise.code(),
                reserved0: 0,
                reserved1: 0,
                active_alarms: 1,
                layout_version: 1,
            };
            s.apply_alarm("pc1", &header(0), &record, wall_clock_ns());
        }
        let path = crate::store::tests::temp_db(name);
        let store = Store::open(&StoreOptions::new(&path, Duration::ZERO, Duration::from_secs(3600))).unwrap();
        let writer = store.writer();
        writer.offer_attitude("pc1", &sample(&[1, 2, 3]), wall_clock_ns() - 1_000_000_000);
        writer.offer_attitude("pc1", &sample(&[1, 2, 3]), wall_clock_ns());
        writer.sync().unwrap();
        let (snapshots, snapshots_rx) = watch::channel(Arc::<str>::from("{}"));
        let (shutdown, shutdown_rx) = watch::channel(false);
        let ctx = WebContext::new(
            Arc::clone(&state),
            Some((store.reader(), Arc::clone(store.writer().stats()))),
            Duration::from_secs(3600),
            snapshots_rx,
            shutdown_rx,
        );
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let mut stop = shutdown.subscribe();
        tokio::spawn(async move {
            axum::serve(listener, router(ctx))
                .with_graceful_shutdown(async move {
                    let _ = stop.wait_for(|s| *s).await;
                })
                .await
                .unwrap();
        });
        Server { addr, state, snapshots, shutdown, store }
    }

    /// A minimal HTTP/1.1 GET: status, headers, body.
    async fn get(addr: std::net::SocketAddr, path: &str) -> (u16, String, String) {
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes()).await.unwrap();
        let mut raw = Vec::new();
        s.read_to_end(&mut raw).await.unwrap();
        let text = String::from_utf8(raw).unwrap();
        let (head, body) = text.split_once("\r\n\r\n").unwrap();
        let status = head.split(' ').nth(1).unwrap().parse().unwrap();
        let body =
            if head.to_ascii_lowercase().contains("transfer-encoding: chunked") { dechunk(body) } else { body.into() };
        (status, head.to_string(), body)
    }

    fn dechunk(mut body: &str) -> String {
        let mut out = String::new();
        while let Some((size, rest)) = body.split_once("\r\n") {
            let n = usize::from_str_radix(size.trim(), 16).unwrap();
            if n == 0 {
                break;
            }
            out.push_str(&rest[..n]);
            body = &rest[n + 2..];
        }
        out
    }

    fn json_of(body: &str) -> serde_json::Value {
        serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {body}"))
    }

    #[tokio::test]
    async fn json_api_shapes() {
        let srv = server("api").await;
        let (status, head, body) = get(srv.addr, "/api/face").await;
        assert_eq!(status, 200);
        assert!(head.to_ascii_lowercase().contains("application/json"));
        let face = json_of(&body);
        assert_eq!(face["face"], "f1");
        assert_eq!(face["supports"].as_array().unwrap().len(), 3);
        let s2 = &face["supports"][1];
        assert_eq!(
            (s2["support_id"].as_u64(), s2["pc"].as_str(), s2["state"].as_str()),
            (Some(2), Some("pc1"), Some("alarm"))
        );
        assert_eq!(s2["height_mm"].as_f64(), Some(2002.04));
        assert_eq!(s2["status"], serde_json::json!(["HELD"]));
        assert_eq!(face["pcs"][0]["pc"], "pc1");
        assert_eq!(face["pcs"][0]["online"], true);
        assert_eq!(face["alarms"][0]["rule"], "twist");
        assert_eq!(face["counts"]["alarm"], 1);
        assert_eq!(face["store"]["attitude_rows"], 6);

        let (status, _, body) = get(srv.addr, "/api/pcs").await;
        assert_eq!(status, 200);
        let pcs = json_of(&body);
        assert_eq!(pcs.as_array().unwrap().len(), 1);
        assert_eq!(pcs[0]["support_ids"], serde_json::json!([1, 2, 3]));

        let (status, _, body) = get(srv.addr, "/api/metrics").await;
        assert_eq!(status, 200);
        let m = json_of(&body);
        let pc = &m["pcs"][0];
        assert_eq!((pc["pc"].as_str(), pc["received"].as_u64(), pc["lost"].as_u64()), (Some("pc1"), Some(2), Some(0)));
        for key in ["p50_us", "p99_us", "max_us", "samples"] {
            assert!(pc["latency_us"][key].is_number(), "{key}: {pc}");
        }
        assert_eq!(pc["streams"]["attitude"]["received"], 1);

        let (status, _, body) = get(srv.addr, "/api/alarms").await;
        assert_eq!(status, 200);
        let a = json_of(&body);
        assert_eq!(a["active"][0]["support_id"], 2);
        assert!(a["recent"].is_array());

        let (status, _, body) = get(srv.addr, "/api/supports/pc1/3").await;
        assert_eq!(status, 200);
        assert_eq!(json_of(&body)["pitch_deg"].as_f64(), Some(0.123));
        assert_eq!(get(srv.addr, "/api/supports/pc1/9").await.0, 404);
        assert_eq!(get(srv.addr, "/api/supports/pcX/1").await.0, 404);
        let (status, _, body) = get(srv.addr, "/api/supports/pc1/abc").await;
        assert_eq!(status, 400);
        assert!(json_of(&body)["error"].as_str().unwrap().contains("abc"));

        let (status, _, body) = get(srv.addr, "/api/supports/pc1/2/history?minutes=5").await;
        assert_eq!(status, 200);
        let h = json_of(&body);
        assert_eq!((h["support_id"].as_u64(), h["minutes"].as_f64()), (Some(2), Some(5.0)));
        assert_eq!(h["points"].as_array().unwrap().len(), 2);
        assert_eq!(h["points"][0]["height_mm"].as_f64(), Some(2002.04));
        assert_eq!(get(srv.addr, "/api/supports/pc1/2/history").await.0, 200);
        assert_eq!(get(srv.addr, "/api/supports/pc1/2/history?minutes=-1").await.0, 400);
        assert_eq!(get(srv.addr, "/api/supports/pc1/2/history?minutes=x").await.0, 400);
        let (status, _, body) = get(srv.addr, "/api/supports/pc1/2/history?minutes=1e9").await;
        assert_eq!((status, json_of(&body)["minutes"].as_f64()), (200, Some(60.0)), "clamped to the retention");
        assert_eq!(get(srv.addr, "/api/nothing").await.0, 404);
        assert_eq!(get(srv.addr, "/nothing").await.0, 404);
        srv.shutdown.send_replace(true);
        srv.store.close();
    }

    #[tokio::test]
    async fn pages_carry_the_dom_contract() {
        let srv = server("pages").await;
        let (status, head, index) = get(srv.addr, "/").await;
        assert_eq!(status, 200);
        assert!(head.to_ascii_lowercase().contains("text/html"));
        assert!(index.contains("id=\"alarms\""));
        assert!(index.contains("/static/face.js") && index.contains("/static/common.js"));
        assert!(!index.contains("http://") && !index.contains("https://"), "no external resources");
        let (_, _, face_js) = get(srv.addr, "/static/face.js").await;
        for attr in [
            "data-support-id",
            "data-pc",
            "data-height-mm",
            "data-pitch-deg",
            "data-state",
            "data-pc-status",
            "data-online",
            "data-alarm-rule",
            "dataset.ready = \"true\"",
            "toFixed(1)",
            "toFixed(2)",
            "/api/events",
        ] {
            assert!(face_js.contains(attr) || COMMON_JS.contains(attr), "face.js lacks {attr}");
        }
        let (status, _, support) = get(srv.addr, "/support/pc1/2").await;
        assert_eq!(status, 200);
        assert!(support.contains("id=\"height-mm\"") && support.contains("id=\"pitch-deg\""));
        assert!(support.contains("/static/support.js"));
        let (_, _, support_js) = get(srv.addr, "/static/support.js").await;
        assert!(support_js.contains("/history?minutes="));
        assert_eq!(get(srv.addr, "/support/pc1/zero").await.0, 404);
        let (status, head, css) = get(srv.addr, "/static/face.css").await;
        assert_eq!(status, 200);
        assert!(head.to_ascii_lowercase().contains("text/css"));
        assert!(css.contains("[data-state=\"alarm\"]"));
        assert_eq!(get(srv.addr, "/static/other.js").await.0, 404);
        for text in [INDEX_HTML, SUPPORT_HTML, FACE_CSS, COMMON_JS, FACE_JS, SUPPORT_JS] {
            assert!(!text.contains("//cdn") && !text.contains("https://"), "no CDN");
        }
        srv.shutdown.send_replace(true);
        srv.store.close();
    }

    /// An SSE client over a raw connection: undoes the chunked transfer encoding, splits events.
    struct SseReader {
        stream: TcpStream,
        raw: Vec<u8>,
        body: String,
        in_body: bool,
    }

    impl SseReader {
        async fn open(addr: std::net::SocketAddr) -> Self {
            let mut stream = TcpStream::connect(addr).await.unwrap();
            stream
                .write_all(b"GET /api/events HTTP/1.1\r\nHost: x\r\nAccept: text/event-stream\r\n\r\n")
                .await
                .unwrap();
            Self { stream, raw: Vec::new(), body: String::new(), in_body: false }
        }

        /// Moves complete chunks from `raw` to `body`.
        fn dechunk(&mut self) {
            if !self.in_body {
                let Some(end) = self.raw.windows(4).position(|w| w == b"\r\n\r\n") else { return };
                let head = String::from_utf8_lossy(&self.raw[..end]).to_ascii_lowercase();
                assert!(head.starts_with("http/1.1 200"), "{head}");
                assert!(head.contains("text/event-stream"), "{head}");
                assert!(head.contains("transfer-encoding: chunked"), "{head}");
                self.raw.drain(..end + 4);
                self.in_body = true;
            }
            while let Some(line_end) = self.raw.windows(2).position(|w| w == b"\r\n") {
                let size =
                    usize::from_str_radix(std::str::from_utf8(&self.raw[..line_end]).unwrap().trim(), 16).unwrap();
                if self.raw.len() < line_end + 2 + size + 2 {
                    return;
                }
                let data = self.raw[line_end + 2..line_end + 2 + size].to_vec();
                self.body.push_str(std::str::from_utf8(&data).unwrap());
                self.raw.drain(..line_end + 2 + size + 2);
            }
        }

        /// The next `n` events (name, data); comments are skipped.
        async fn events(&mut self, n: usize) -> Vec<(String, String)> {
            let mut events = Vec::new();
            let mut chunk = [0_u8; 65536];
            loop {
                while let Some(end) = self.body.find("\n\n") {
                    let block: String = self.body.drain(..end + 2).collect();
                    let mut name = String::new();
                    let mut data = String::new();
                    for line in block.lines() {
                        if let Some(v) = line.strip_prefix("event:") {
                            name = v.trim().into();
                        } else if let Some(v) = line.strip_prefix("data:") {
                            data.push_str(v.strip_prefix(' ').unwrap_or(v));
                        }
                    }
                    if !name.is_empty() {
                        events.push((name, data));
                    }
                    if events.len() == n {
                        return events;
                    }
                }
                let read =
                    tokio::time::timeout(Duration::from_secs(10), self.stream.read(&mut chunk)).await.unwrap().unwrap();
                assert!(read > 0, "stream ended");
                self.raw.extend_from_slice(&chunk[..read]);
                self.dechunk();
            }
        }
    }

    #[tokio::test]
    async fn sse_starts_with_a_snapshot_then_pushes_changes() {
        let srv = server("sse").await;
        let publisher = tokio::spawn(publish_snapshots(
            Arc::clone(&srv.state),
            None,
            srv.snapshots.clone(),
            srv.shutdown.subscribe(),
        ));
        let mut sse = SseReader::open(srv.addr).await;
        let first = sse.events(1).await;
        assert_eq!(first[0].0, "snapshot");
        let doc = json_of(&first[0].1);
        assert_eq!(doc["supports"].as_array().unwrap().len(), 3);
        assert_eq!(doc["supports"][0]["height_mm"].as_f64(), Some(2001.04));
        // A change is pushed within a few hundred ms.
        let changed_at = Instant::now();
        lock(&srv.state).apply_attitude("pc1", &header(1), &sample(&[1, 2, 3, 4]), wall_clock_ns());
        loop {
            let ev = sse.events(1).await;
            let doc = json_of(&ev[0].1);
            if doc["supports"].as_array().unwrap().len() == 4 {
                break;
            }
            assert!(changed_at.elapsed() < Duration::from_secs(3), "change not pushed");
        }
        assert!(changed_at.elapsed() < Duration::from_millis(1500));
        // Without changes, heartbeats still come, no more often than every 200 ms.
        let start = Instant::now();
        let beats = sse.events(2).await;
        assert_eq!(beats.len(), 2);
        let elapsed = start.elapsed();
        assert!(elapsed >= Duration::from_millis(190) && elapsed < Duration::from_secs(6), "{elapsed:?}");
        // Shutdown ends the stream (so a graceful shutdown does not hang on browsers).
        srv.shutdown.send_replace(true);
        let mut rest = Vec::new();
        let ended = tokio::time::timeout(Duration::from_secs(5), sse.stream.read_to_end(&mut rest)).await;
        assert!(ended.is_ok(), "SSE stream still open after shutdown");
        publisher.await.unwrap();
        srv.store.close();
    }
}
