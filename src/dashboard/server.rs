//! The dashboard's HTTP server: axum on a single-threaded tokio runtime in a thread of its
//! own. Every request needs the session's token (`?token=` or `Authorization: Bearer`);
//! without it, 401.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (embedded; no CDN) |
//! | `GET /api/state` | the [`State`] as JSON |
//! | `GET /api/events` | server-sent events: the state, whenever it changed, at most every 100 ms, its `signal` holding only the points since the last message |
//! | `POST /api/control` | `{"command": "pause"｜"resume"｜"mark"｜"rest"｜"end", "text": …}`: the session's answer, 200 when it acted, 409 when it refused |

use super::feed::{Feed, State};
use crate::session::control::Command;
use crate::session::steering::Steering;
use axum::extract::{Request as HttpRequest, State as Shared};
use axum::http::{StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use tokio::sync::{broadcast, oneshot};
use tokio_stream::StreamExt;
use tokio_stream::wrappers::BroadcastStream;

/// The page.
const PAGE: &str = include_str!("page.html");
/// How often the feed is drained and the stream updated.
const PUMP_EVERY: Duration = Duration::from_millis(100);

/// What the handlers share.
struct Inner {
    token: String,
    state: Mutex<State>,
    updates: broadcast::Sender<Arc<str>>,
    controls: Option<Steering>,
}

/// Why the dashboard could not start.
#[derive(Debug, thiserror::Error)]
pub enum DashboardError {
    /// A non-loopback address without `--dashboard-allow-remote`.
    #[error(
        "--dashboard {0} is not a loopback address: the session's data would be reachable from the network; add --dashboard-allow-remote to allow it"
    )]
    Remote(SocketAddr),
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// What the system said.
        source: std::io::Error,
    },
}

/// A running dashboard; stopped when dropped.
pub struct Dashboard {
    /// The page's address with its token.
    pub url: String,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A token no one can guess: 128 bits from the operating system's random source.
fn new_token() -> String {
    let bytes: [u8; 16] = rand::random();
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Starts the dashboard on `addr` (loopback unless `allow_remote`), serving what `feed`
/// brings; commands go to `controls` (none in a replay).
pub fn start(
    addr: SocketAddr,
    allow_remote: bool,
    feed: Feed,
    controls: Option<Steering>,
) -> Result<Dashboard, DashboardError> {
    if !addr.ip().is_loopback() && !allow_remote {
        return Err(DashboardError::Remote(addr));
    }
    let bind = |source| DashboardError::Bind { addr, source };
    let listener = std::net::TcpListener::bind(addr).map_err(bind)?;
    listener.set_nonblocking(true).map_err(bind)?;
    let local = listener.local_addr().map_err(bind)?;
    let inner = Arc::new(Inner {
        token: new_token(),
        state: Mutex::new(State::new()),
        updates: broadcast::channel(4).0,
        controls,
    });
    let url = format!("http://{local}/?token={}", inner.token);
    let (stop, stopped) = oneshot::channel();
    let thread = std::thread::Builder::new()
        .name("dashboard".into())
        .spawn(move || serve(listener, inner, feed, stopped))
        .map_err(bind)?;
    Ok(Dashboard {
        url,
        stop: Some(stop),
        thread: Some(thread),
    })
}

/// The server's thread: the routes and the pump, until `stopped`.
fn serve(
    listener: std::net::TcpListener,
    inner: Arc<Inner>,
    feed: Feed,
    stopped: oneshot::Receiver<()>,
) {
    let Ok(runtime) = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    else {
        tracing::error!("the dashboard's runtime did not start");
        return;
    };
    runtime.block_on(async move {
        let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
            return;
        };
        let app = Router::new()
            .route("/", get(page))
            .route("/api/state", get(state))
            .route("/api/events", get(events))
            .route("/api/control", post(control))
            .layer(middleware::from_fn_with_state(Arc::clone(&inner), auth))
            .with_state(Arc::clone(&inner));
        tokio::select! {
            _ = axum::serve(listener, app) => {}
            () = pump(inner, feed) => {}
            _ = stopped => {}
        }
    });
}

/// Drains the feed into the state every [`PUMP_EVERY`] and sends it to the streams.
async fn pump(inner: Arc<Inner>, mut feed: Feed) {
    let mut every = tokio::time::interval(PUMP_EVERY);
    let mut sent = 0;
    loop {
        every.tick().await;
        let json = {
            let Ok(mut state) = inner.state.lock() else {
                return;
            };
            let changed = feed.drain_into(&mut state);
            let update = (changed && inner.updates.receiver_count() > 0)
                .then(|| serde_json::to_string(&state.update(sent)).unwrap_or_default());
            sent = state.signal_total();
            update
        };
        if let Some(json) = json {
            let _ = inner.updates.send(json.into());
        }
    }
}

/// Lets through only requests with the token.
async fn auth(Shared(inner): Shared<Arc<Inner>>, request: HttpRequest, next: Next) -> Response {
    let in_query = request.uri().query().is_some_and(|q| {
        q.split('&')
            .any(|pair| pair.strip_prefix("token=") == Some(inner.token.as_str()))
    });
    let in_header = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .is_some_and(|t| t == inner.token);
    if in_query || in_header {
        next.run(request).await
    } else {
        (
            StatusCode::UNAUTHORIZED,
            "the dashboard's token is needed\n",
        )
            .into_response()
    }
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

async fn state(Shared(inner): Shared<Arc<Inner>>) -> Response {
    match inner.state.lock() {
        Ok(state) => Json(&*state).into_response(),
        Err(_) => StatusCode::INTERNAL_SERVER_ERROR.into_response(),
    }
}

async fn events(
    Shared(inner): Shared<Arc<Inner>>,
) -> Sse<impl tokio_stream::Stream<Item = Result<Event, Infallible>>> {
    // A browser that falls behind skips states (the channel keeps the newest few).
    let stream = BroadcastStream::new(inner.updates.subscribe())
        .filter_map(|json| json.ok().map(|j| Ok(Event::default().data(&*j))));
    Sse::new(stream).keep_alive(KeepAlive::default())
}

/// `POST /api/control`'s body.
#[derive(Debug, serde::Deserialize)]
struct ControlBody {
    command: String,
    #[serde(default)]
    text: Option<String>,
}

async fn control(Shared(inner): Shared<Arc<Inner>>, Json(body): Json<ControlBody>) -> Response {
    let line = match &body.text {
        Some(text) if body.command == "mark" => format!("mark {text}"),
        _ => body.command.clone(),
    };
    let command = match line.parse::<Command>() {
        Ok(command) => command,
        Err(e) => return (StatusCode::BAD_REQUEST, format!("error: {e}\n")).into_response(),
    };
    let Some(controls) = inner.controls.clone() else {
        let why = "error: a replay takes no commands\n";
        return (StatusCode::CONFLICT, why).into_response();
    };
    let asked = tokio::task::spawn_blocking(move || controls.ask(command)).await;
    match asked {
        Ok(Ok(done)) => (StatusCode::OK, format!("ok: {done}\n")).into_response(),
        Ok(Err(why)) => (StatusCode::CONFLICT, format!("error: {why}\n")).into_response(),
        Err(_) => StatusCode::INTERNAL_SERVER_ERROR.into_response(),
    }
}
