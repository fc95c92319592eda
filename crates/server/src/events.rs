//! `GET /api/events`: the change feed as server-sent events.
//!
//! The stream opens with one `hello` event `{"version": V}` (the version at subscription:
//! every later change comes as an event, so a client holding V misses nothing), then sends
//! one `change` event per new version, `id:` the version and data `{"version", "tiles",
//! "complete_reload"}` as `/api/changes` answers. A subscriber that falls behind the
//! broadcast buffer gets one `change` event covering everything since the last version it
//! saw. The stream ends when the server shuts down.
//!
//! At most half the connection limit may be event streams (`stream_limit`); past it a new
//! subscriber gets 503 naming the limit and the polling routes to use instead, so idle
//! subscribers can never take the connections health checks and changes need.

use std::convert::Infallible;
use std::sync::Arc;

use axum::extract::State;
use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::stream::{self, Stream};
use tokio::sync::{broadcast, watch};

use std::sync::atomic::Ordering;

use super::api::ChangesView;
use super::error::ApiError;
use super::AppState;
use relight_core::live::ChangeEvent;

struct Feed {
    app: Arc<AppState>,
    receiver: broadcast::Receiver<ChangeEvent>,
    shutdown: watch::Receiver<bool>,
    /// The newest version this subscriber has been told about.
    last_version: u64,
    greeted: bool,
    /// Held while the stream is open.
    _slot: StreamSlot,
}

/// The share of the connection limit event streams may take.
pub const MAX_SHARE: f64 = 0.5;

/// The most event streams open at once under a limit of `max_connections` connections.
pub fn stream_limit(max_connections: usize) -> usize {
    ((max_connections as f64 * MAX_SHARE) as usize).max(1)
}

/// An open stream's place among `AppState::event_streams`, given back when it ends.
struct StreamSlot(Arc<AppState>);

impl Drop for StreamSlot {
    fn drop(&mut self) {
        self.0.event_streams.fetch_sub(1, Ordering::AcqRel);
    }
}

pub async fn stream(
    State(app): State<Arc<AppState>>,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, ApiError> {
    let limit = app.max_event_streams.load(Ordering::Relaxed);
    let open = app.event_streams.fetch_add(1, Ordering::AcqRel);
    let slot = StreamSlot(app.clone());
    if open >= limit {
        drop(slot);
        return Err(ApiError::unavailable(format!(
            "{limit} event streams are open, the most this server keeps (half its connection limit); poll GET /api/changes?since=V or /api/bundle?since=V instead, or retry later"
        )));
    }
    // Subscribe before reading the version, so no change falls between the two.
    let receiver = app.session.subscribe();
    let last_version = app.session.tiles().version();
    let shutdown = app.shutdown.subscribe();
    let feed = Feed {
        app,
        receiver,
        shutdown,
        last_version,
        greeted: false,
        _slot: slot,
    };
    Ok(Sse::new(stream::unfold(feed, next_event)).keep_alive(KeepAlive::default()))
}

async fn next_event(mut feed: Feed) -> Option<(Result<Event, Infallible>, Feed)> {
    if !feed.greeted {
        feed.greeted = true;
        let hello = Event::default()
            .event("hello")
            .data(format!("{{\"version\":{}}}", feed.last_version));
        return Some((Ok(hello), feed));
    }
    loop {
        let view = tokio::select! {
            _ = feed.shutdown.wait_for(|stopping| *stopping) => return None,
            received = feed.receiver.recv() => match received {
                Ok(event) if event.version <= feed.last_version => continue,
                Ok(event) => ChangesView::new(&feed.app.session, event.version, &event.tiles, &event.png_tiles, false),
                Err(broadcast::error::RecvError::Lagged(missed)) => {
                    tracing::debug!(missed, "an event subscriber fell behind; sending what changed since");
                    let changes = feed.app.session.changes_since(feed.last_version);
                    if changes.version <= feed.last_version {
                        continue;
                    }
                    ChangesView::new(&feed.app.session, changes.version, &changes.tiles, &changes.png_tiles, changes.complete_reload)
                }
                Err(broadcast::error::RecvError::Closed) => return None,
            },
        };
        feed.last_version = view.version;
        let data = serde_json::to_string(&view)
            .unwrap_or_else(|_| format!("{{\"version\":{}}}", view.version));
        let event = Event::default()
            .event("change")
            .id(view.version.to_string())
            .data(data);
        return Some((Ok(event), feed));
    }
}
