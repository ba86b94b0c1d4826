//! `shieldpose face`: the surface (control-room) service of a longwall face.
//!
//! It is the face's Zenoh router: every support PC's bridge connects to it and publishes its
//! attitudes, alarms and daemon statistics under `shieldpose/<face>/<pc>/...`. The service keeps
//! the latest state of every support of every PC ([`state`]), marks a PC offline when its
//! liveliness token goes, stores the history in SQLite with a retention ([`store`]), and serves
//! a live web page and a JSON API ([`web`]). [`ingest`] is the Zenoh side.
//!
//! ```text
//! bridges --Zenoh--> ingest --(lock, short)--> FaceState <--(lock, short)-- snapshot publisher --watch--> SSE clients
//!                      \--try_send--> store thread (SQLite, WAL) <--read-only connection-- JSON API
//! ```
//!
//! Entry points for the command line: [`run`] (blocking, ends on SIGINT/SIGTERM) or [`serve`]
//! (async, ends when a given future completes).
#![deny(missing_docs)]

pub mod ingest;
pub mod state;
pub mod store;
pub mod web;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use shieldpose_config::surface::SurfaceConfig;
use tokio::sync::watch;

use crate::ingest::{Ingest, IngestError};
use crate::state::FaceState;
use crate::store::{Store, StoreError, StoreOptions};

/// The face state shared by the ingest (writer) and the web side (readers).
pub type SharedState = Arc<Mutex<FaceState>>;

/// Locks the shared state; a panic elsewhere while it was held does not make it unusable (every
/// update leaves it consistent).
pub fn lock(state: &SharedState) -> MutexGuard<'_, FaceState> {
    state.lock().unwrap_or_else(PoisonError::into_inner)
}

/// `CLOCK_REALTIME` now, nanoseconds since the unix epoch (0 before 1970).
pub fn wall_clock_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// How long a graceful shutdown waits for the web server before dropping it.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

/// The service could not start or failed while running.
#[derive(Debug, thiserror::Error)]
pub enum FaceError {
    /// The history database.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The web listener could not be opened.
    #[error("web server: cannot listen on {addr}: {source}")]
    Listen {
        /// The configured `[web] listen`.
        addr: SocketAddr,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// Zenoh's configuration was refused.
    #[error("{0}")]
    ZenohConfig(String),
    /// The Zenoh side.
    #[error(transparent)]
    Ingest(#[from] IngestError),
    /// The web server stopped with an error.
    #[error("web server: {0}")]
    Serve(std::io::Error),
    /// The async runtime could not be built, or a signal handler installed.
    #[error("runtime: {0}")]
    Runtime(std::io::Error),
}

/// Runs the service until `shutdown` completes: opens the store (first, so that an unusable
/// database path fails before anything listens), binds the web listener, opens the Zenoh
/// router and subscribes, serves. On shutdown, SSE streams are ended, the web server drains
/// (at most 5 s), the Zenoh session is closed and the store writes what is queued.
///
/// # Errors
/// [`FaceError`] naming what failed.
pub async fn serve(config: &SurfaceConfig, shutdown: impl Future<Output = ()> + Send) -> Result<(), FaceError> {
    let store = Store::open(&StoreOptions::new(&config.store_path, config.history_interval, config.retention))?;
    let listener = tokio::net::TcpListener::bind(config.listen)
        .await
        .map_err(|source| FaceError::Listen { addr: config.listen, source })?;
    let zenoh_config =
        shieldpose_bridge::zconf::zenoh_config(&config.zenoh, &config.face).map_err(FaceError::ZenohConfig)?;
    let stale_ms = u64::try_from(config.stale.as_millis()).unwrap_or(u64::MAX);
    let state: SharedState = Arc::new(Mutex::new(FaceState::new(&config.face, stale_ms)));
    let ingest = Ingest::start(zenoh_config, &config.face, Arc::clone(&state), Some(store.writer())).await?;

    let (stop_tx, stop_rx) = watch::channel(false);
    let (snapshot_tx, snapshot_rx) = watch::channel(Arc::<str>::from("{}"));
    let store_stats = Arc::clone(store.writer().stats());
    let publisher = tokio::spawn(web::publish_snapshots(
        Arc::clone(&state),
        Some(Arc::clone(&store_stats)),
        snapshot_tx,
        stop_rx.clone(),
    ));
    let ctx = web::WebContext::new(
        Arc::clone(&state),
        Some((store.reader(), store_stats)),
        config.retention,
        snapshot_rx,
        stop_rx.clone(),
    );
    let mut server_stop = stop_rx;
    let server = tokio::spawn(
        axum::serve(listener, web::router(ctx))
            .with_graceful_shutdown(async move {
                let _ = server_stop.wait_for(|stop| *stop).await;
            })
            .into_future(),
    );
    tracing::info!(face = config.face, web = %config.listen, "face service running");

    let mut server = server;
    let result = tokio::select! {
        () = shutdown => {
            tracing::info!("shutting down");
            Ok(())
        }
        finished = &mut server => match finished {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(FaceError::Serve(e)),
            Err(e) => Err(FaceError::Serve(std::io::Error::other(e))),
        },
    };
    stop_tx.send_replace(true);
    if !server.is_finished() && tokio::time::timeout(SHUTDOWN_GRACE, &mut server).await.is_err() {
        tracing::warn!("web server did not drain within {SHUTDOWN_GRACE:?}; dropping its connections");
        server.abort();
    }
    let _ = publisher.await;
    ingest.close().await;
    let closing = tokio::task::spawn_blocking(move || store.close());
    if closing.await.is_err() {
        tracing::warn!("closing the history database failed");
    }
    result
}

/// Blocking entry point of `shieldpose face`: builds the async runtime and [`serve`]s until
/// SIGINT or SIGTERM.
///
/// # Errors
/// As [`serve`], and [`FaceError::Runtime`].
pub fn run(config: &SurfaceConfig) -> Result<(), FaceError> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("face")
        .enable_all()
        .build()
        .map_err(FaceError::Runtime)?;
    runtime.block_on(async {
        let mut term =
            tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).map_err(FaceError::Runtime)?;
        let shutdown = async move {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        };
        serve(config, shutdown).await
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn serve_starts_answers_and_stops() {
        let db = store::tests::temp_db("serve");
        let zenoh_port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let web_port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let text = format!(
            "[face]\nname = \"f1\"\n[web]\nlisten = \"127.0.0.1:{web_port}\"\n[store]\npath = \"{}\"\n\
             [zenoh]\nlisten = [\"tcp/127.0.0.1:{zenoh_port}\"]\ninsecure = true\n",
            db.display()
        );
        let config = SurfaceConfig::from_toml_str(&text, "test", None).unwrap();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let service = tokio::spawn(async move {
            serve(&config, async move {
                let _ = stopped.await;
            })
            .await
        });
        let url = format!("127.0.0.1:{web_port}");
        let mut body = String::new();
        for _ in 0..100 {
            if let Ok(mut s) = tokio::net::TcpStream::connect(&url).await {
                use tokio::io::{AsyncReadExt, AsyncWriteExt};
                s.write_all(b"GET /api/face HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").await.unwrap();
                s.read_to_string(&mut body).await.unwrap();
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert!(body.starts_with("HTTP/1.1 200"), "{body}");
        assert!(body.contains("\"face\":\"f1\""), "{body}");
        // An open SSE stream must not hold up the shutdown.
        let mut sse = tokio::net::TcpStream::connect(&url).await.unwrap();
        tokio::io::AsyncWriteExt::write_all(&mut sse, b"GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n").await.unwrap();
        tokio::time::sleep(Duration::from_millis(200)).await;
        let started = std::time::Instant::now();
        stop.send(()).unwrap();
        tokio::time::timeout(Duration::from_secs(10), service).await.unwrap().unwrap().unwrap();
        assert!(started.elapsed() < SHUTDOWN_GRACE, "{:?}", started.elapsed());
        assert!(Path::new(&db).exists());
    }

    #[tokio::test]
    async fn an_unopenable_database_fails_before_anything_listens() {
        let text = "[face]\nname = \"f1\"\n[web]\nlisten = \"127.0.0.1:0\"\n[store]\npath = \"/nonexistent-dir/h.sqlite\"\n\
                    [zenoh]\nlisten = [\"tcp/127.0.0.1:1\"]\ninsecure = true\n";
        let config = SurfaceConfig::from_toml_str(text, "test", None).unwrap();
        let err = serve(&config, std::future::pending()).await.unwrap_err().to_string();
        assert!(err.contains("/nonexistent-dir/h.sqlite") && err.contains("directory"), "{err}");
    }
}
