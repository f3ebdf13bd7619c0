//! The web server: the page and its scripts, and `/ws`, one WebSocket per try (axum on tokio).
//!
//! Loopback only, and only for pages of its own: a request whose `Host` is not the server's
//! loopback address (a DNS-rebinding page) is refused, and so is a WebSocket whose `Origin` is
//! another site's. At most [`MAX_SESSIONS`] tries run at once.

use super::protocol::{MAX_FRAME_BYTES, MAX_SESSIONS, STATE_INTERVAL};
use super::session::{error_reply, Connection};
use crate::output::report::SCRIPT as REPORT_SCRIPT;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::future::Future;
use std::future::IntoFuture;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::TcpListener;
use tokio::sync::{watch, Semaphore};

const PAGE: &str = include_str!("../../assets/live.html");
const SCRIPT: &str = include_str!("../../assets/live.js");
const STYLE: &str = include_str!("../../assets/live.css");

#[derive(Clone)]
struct App {
    port: u16,
    preset: Arc<str>,
    sessions: Arc<Semaphore>,
    shutdown: watch::Receiver<bool>,
}

/// Whether `Host` names this server on the loopback interface.
fn local_host(headers: &HeaderMap, port: u16) -> bool {
    let Some(host) = headers.get(header::HOST).and_then(|h| h.to_str().ok()) else {
        return false;
    };
    [format!("127.0.0.1:{port}"), format!("localhost:{port}")]
        .iter()
        .any(|h| h.eq_ignore_ascii_case(host))
}

/// Whether a WebSocket's `Origin` (when there is one: a browser always sends it) is this server.
fn own_origin(headers: &HeaderMap, port: u16) -> bool {
    match headers.get(header::ORIGIN).map(|o| o.to_str()) {
        None => true,
        Some(Ok(origin)) => [
            format!("http://127.0.0.1:{port}"),
            format!("http://localhost:{port}"),
        ]
        .iter()
        .any(|o| o.eq_ignore_ascii_case(origin)),
        Some(Err(_)) => false,
    }
}

fn forbidden() -> Response {
    (
        StatusCode::FORBIDDEN,
        "handover live answers only pages of its own on 127.0.0.1\n",
    )
        .into_response()
}

fn asset(headers: &HeaderMap, port: u16, kind: &'static str, body: &'static str) -> Response {
    if !local_host(headers, port) {
        return forbidden();
    }
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

async fn page(State(app): State<App>, headers: HeaderMap) -> Response {
    asset(&headers, app.port, "text/html; charset=utf-8", PAGE)
}

async fn live_js(State(app): State<App>, headers: HeaderMap) -> Response {
    asset(&headers, app.port, "text/javascript; charset=utf-8", SCRIPT)
}

async fn report_js(State(app): State<App>, headers: HeaderMap) -> Response {
    asset(
        &headers,
        app.port,
        "text/javascript; charset=utf-8",
        REPORT_SCRIPT,
    )
}

async fn live_css(State(app): State<App>, headers: HeaderMap) -> Response {
    asset(&headers, app.port, "text/css; charset=utf-8", STYLE)
}

async fn ws(State(app): State<App>, headers: HeaderMap, upgrade: WebSocketUpgrade) -> Response {
    if !local_host(&headers, app.port) || !own_origin(&headers, app.port) {
        return forbidden();
    }
    let Ok(permit) = Arc::clone(&app.sessions).try_acquire_owned() else {
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            format!("{MAX_SESSIONS} tries are running: close one first\n"),
        )
            .into_response();
    };
    upgrade
        .max_message_size(MAX_FRAME_BYTES)
        .max_frame_size(MAX_FRAME_BYTES)
        .on_upgrade(move |socket| async move {
            session(socket, &app.preset, app.shutdown.clone()).await;
            drop(permit);
        })
}

/// Sends `replies`; false when the connection is gone.
async fn send_all(socket: &mut WebSocket, replies: Vec<String>) -> bool {
    for r in replies {
        if socket.send(Message::Text(r.into())).await.is_err() {
            return false;
        }
    }
    true
}

/// One connection: the try paced by a timer, the page's messages between the chunks.
async fn session(mut socket: WebSocket, preset: &str, mut shutdown: watch::Receiver<bool>) {
    let mut conn = Connection::new(preset, Instant::now());
    if !send_all(&mut socket, vec![conn.hello()]).await {
        return;
    }
    let mut timer = tokio::time::interval(Duration::from_secs_f64(STATE_INTERVAL));
    timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        let replies = tokio::select! {
            incoming = socket.recv() => match incoming {
                Some(Ok(Message::Text(text))) => conn.handle(text.as_str(), Instant::now()),
                Some(Ok(Message::Binary(_))) => {
                    vec![error_reply("a binary message: expected JSON text")]
                }
                Some(Ok(Message::Ping(_) | Message::Pong(_))) => Vec::new(),
                Some(Ok(Message::Close(_))) | Some(Err(_)) | None => return,
            },
            _ = timer.tick() => conn.tick(Instant::now()),
            stop = shutdown.wait_for(|stop| *stop) => {
                drop(stop);
                break;
            }
        };
        if !send_all(&mut socket, replies).await {
            return;
        }
    }
    let close = CloseFrame {
        code: 1001,
        reason: "the server is stopping".into(),
    };
    let _ = socket.send(Message::Close(Some(close))).await;
}

/// Serves `listener` (bound to a loopback address) until `shutdown` completes: open tries are
/// told that the server is stopping and closed, then it returns. `preset` is the try a new
/// page starts with.
pub async fn serve(
    listener: TcpListener,
    preset: &str,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let port = listener.local_addr()?.port();
    let (stop, stopped) = watch::channel(false);
    let app = App {
        port,
        preset: preset.into(),
        sessions: Arc::new(Semaphore::new(MAX_SESSIONS)),
        shutdown: stopped.clone(),
    };
    let router = Router::new()
        .route("/", get(page))
        .route("/live.js", get(live_js))
        .route("/live.css", get(live_css))
        .route("/report.js", get(report_js))
        .route("/ws", get(ws))
        .with_state(app);
    tokio::spawn(async move {
        shutdown.await;
        let _ = stop.send(true);
    });
    let mut done = stopped.clone();
    let served = axum::serve(listener, router)
        .with_graceful_shutdown(async move {
            let _ = done.wait_for(|stop| *stop).await;
        })
        .into_future();
    // A connection that does not close by itself (a request whose headers never end, a page that
    // never answers the close frame) is dropped SHUTDOWN_GRACE after the stop.
    let mut late = stopped;
    tokio::select! {
        result = served => result,
        _ = async move {
            let _ = late.wait_for(|stop| *stop).await;
            tokio::time::sleep(SHUTDOWN_GRACE).await;
        } => Ok(()),
    }
}

/// How long open connections are given to close after the server is told to stop.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);
