//! The recomposite service: HTTP over a live `Session`.
//!
//! The work (validate, dirty tiles, recomposite in parallel, commit atomically) is done by
//! `crate::live::Session`; this module only puts it on the wire. `routes` declares every
//! route; `handlers`, `events` (server-sent change feed) and `metrics` (Prometheus text)
//! answer them; `api` is the JSON on the wire; `error` is the `{"error": "..."}` refusal;
//! `preview` serves the preview page (embedded from `web/`) and the scene geometry it draws,
//! written by `glb`.
//! All handlers share one `Arc<AppState>`. Where a bake comes from is the command line's
//! business (`src/cli/`).

pub mod api;
pub mod error;
pub mod events;
pub mod glb;
pub mod handlers;
pub mod metrics;
pub mod preview;
pub mod routes;

use std::future::Future;
use std::sync::Arc;

use tokio::net::TcpListener;
use tokio::sync::watch;

pub use error::ApiError;
pub use metrics::Metrics;
pub use routes::router;

use crate::live::Session;

/// What every handler shares.
pub struct AppState {
    pub session: Session,
    pub metrics: Metrics,
    /// The scene geometry `GET /api/scene.glb` answers, built once at start-up.
    pub scene_glb: preview::SceneGlb,
    /// Flips to true when the server begins shutting down (ends the event streams).
    shutdown: watch::Sender<bool>,
}

impl AppState {
    pub fn new(session: Session) -> Arc<AppState> {
        AppState::with_scene_glb(
            session,
            preview::SceneGlb::unavailable("the server was started without the scene geometry"),
        )
    }

    /// `new`, with the geometry for the preview page's 3D view.
    pub fn with_scene_glb(session: Session, scene_glb: preview::SceneGlb) -> Arc<AppState> {
        Arc::new(AppState {
            session,
            metrics: Metrics::default(),
            scene_glb,
            shutdown: watch::Sender::new(false),
        })
    }

    /// Ends every open event stream, so graceful shutdown is not held up by them.
    pub fn begin_shutdown(&self) {
        self.shutdown.send_replace(true);
    }
}

/// Serves `app` on `listener` until `shutdown` completes, then finishes the requests in
/// flight and returns.
pub async fn serve(
    listener: TcpListener,
    app: Arc<AppState>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let router = routes::router(app.clone());
    axum::serve(listener, router)
        .with_graceful_shutdown(async move {
            shutdown.await;
            app.begin_shutdown();
        })
        .await
}

/// Completes on Ctrl-C (or never, if the signal cannot be listened for).
pub async fn ctrl_c() {
    match tokio::signal::ctrl_c().await {
        Ok(()) => tracing::info!("Ctrl-C: shutting down"),
        Err(error) => {
            tracing::warn!("cannot listen for Ctrl-C ({error}); stop the server another way");
            std::future::pending::<()>().await
        }
    }
}
