//! The bank's websocket server, speaking the openpi policy-server protocol.
//!
//! Per connection (openpi `websocket_policy_server.py`):
//! 1. HTTP, read by the bank itself (openpi does this with websockets'
//!    `process_request`): `GET /healthz` answers `200 OK` (no key needed, for
//!    probes); anything else must be a websocket upgrade (`426` otherwise), carrying
//!    the API key when one is configured (`401` otherwise) as `Authorization: Bearer
//!    <key>`, `Authorization: Api-Key <key>` (what openpi's
//!    `WebsocketClientPolicy(api_key=...)` sends) or `x-api-key: <key>`. No
//!    extension is negotiated (no compression, as openpi);
//! 2. the server sends one binary frame, `msgpack(metadata)` ([`Bank::metadata`]);
//! 3. then request/response: a binary `msgpack(observation map)` in, a binary
//!    `msgpack(reply map)` out (see [`crate::conn`] for the reply);
//! 4. on an error the server sends the error text as a text frame and closes with
//!    1011, as openpi does with its traceback; other connections are unaffected.
//!
//! The server stays responsive while a backend computes: it keeps reading the
//! connection, so websocket pings are answered (Python's `websockets` client pings
//! every 20 s and drops a silent server) and a client that leaves mid-call has its
//! run cancelled at once.
//!
//! Safety limits: it binds loopback unless told otherwise, and refuses to bind a
//! non-loopback address without an API key; messages over `max_message_bytes` are
//! refused (text frame, close 1009) without being buffered whole; the request head
//! must arrive within `handshake_timeout`, a request within `idle_timeout` of the
//! previous reply, and every send must complete within `send_timeout`, so slow or
//! dead peers cost a connection slot for a bounded time only.

use std::future::Future;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Semaphore};
use tokio_tungstenite::tungstenite::error::{CapacityError, Error as WsError};
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::protocol::{CloseFrame, Role, WebSocketConfig};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::WebSocketStream;

use crate::bank::Bank;
use crate::http::{self, Outcome};

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Where to listen. Default `127.0.0.1:8000` (openpi's port, loopback only).
    pub addr: SocketAddr,
    /// Required from clients when set; must be set for a non-loopback `addr`.
    pub api_key: Option<String>,
    /// Largest request accepted. Default 2 MiB: a 224x224x3 u8 image is 147 KiB,
    /// so a dozen camera images and the state fit.
    pub max_message_bytes: usize,
    /// Bound on receiving the HTTP request head.
    pub handshake_timeout: Duration,
    /// A connection that sends no frame for this long (requests and websocket pings
    /// both count: a live client that pings stays connected) is closed with 1000
    /// "idle timeout"; `None`: never. A request must also arrive whole within it.
    pub idle_timeout: Option<Duration>,
    /// Bound on sending one frame to a client.
    pub send_timeout: Duration,
    /// Concurrent connections; more are answered `503`.
    pub max_connections: usize,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            addr: SocketAddr::from((Ipv4Addr::LOCALHOST, 8000)),
            api_key: None,
            max_message_bytes: 2 << 20,
            handshake_timeout: Duration::from_secs(10),
            idle_timeout: Some(Duration::from_secs(300)),
            send_timeout: Duration::from_secs(30),
            max_connections: 64,
        }
    }
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// Binding failed (address in use...).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// A non-loopback address without an API key.
    #[error("listening on {addr} (not loopback) requires an API key")]
    ApiKeyRequired {
        /// The address.
        addr: SocketAddr,
    },
    /// The server task panicked or was aborted.
    #[error("the server task ended abnormally: {0}")]
    Task(String),
}

/// Things that happened, for a caller that wants to log them (the library itself
/// prints nothing).
#[derive(Debug, Clone, PartialEq)]
pub enum ServerEvent {
    /// A websocket connection opened.
    Connected {
        /// The peer.
        peer: SocketAddr,
    },
    /// An HTTP request was answered without upgrade (`/healthz`, 401, 426...).
    Http {
        /// The peer.
        peer: SocketAddr,
        /// Status sent (0 when the peer left first).
        status: u16,
        /// Why.
        detail: String,
    },
    /// A request failed; the client got this text and close 1011 (or 1009).
    CallFailed {
        /// The peer.
        peer: SocketAddr,
        /// The error text.
        message: String,
    },
    /// A connection ended.
    Disconnected {
        /// The peer.
        peer: SocketAddr,
        /// How.
        reason: String,
    },
}

/// A callback receiving [`ServerEvent`]s.
pub type EventHook = Arc<dyn Fn(&ServerEvent) + Send + Sync>;

/// A bound, not yet running server.
pub struct Server {
    listener: TcpListener,
    bank: Arc<Bank>,
    config: Arc<ServerConfig>,
    hook: Option<EventHook>,
}

/// A server running on a tokio task.
#[derive(Debug)]
pub struct ServerHandle {
    addr: SocketAddr,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<()>,
}

impl ServerHandle {
    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops accepting, closes every connection (close 1001) and waits for them.
    pub async fn shutdown(self) -> Result<(), ServerError> {
        let _ = self.stop.send(true);
        self.task
            .await
            .map_err(|e| ServerError::Task(e.to_string()))
    }
}

impl Server {
    /// Binds the listener. Every backend is already loaded (a [`Bank`] only exists
    /// loaded), so the first connection is served at full speed.
    pub async fn bind(bank: Arc<Bank>, config: ServerConfig) -> Result<Server, ServerError> {
        if !config.addr.ip().is_loopback() && config.api_key.is_none() {
            return Err(ServerError::ApiKeyRequired { addr: config.addr });
        }
        let listener =
            TcpListener::bind(config.addr)
                .await
                .map_err(|source| ServerError::Bind {
                    addr: config.addr,
                    source,
                })?;
        Ok(Server {
            listener,
            bank,
            config: Arc::new(config),
            hook: None,
        })
    }

    /// Sets the event callback.
    pub fn on_event(mut self, hook: EventHook) -> Server {
        self.hook = Some(hook);
        self
    }

    /// The bound address (useful with port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound TCP listener has an address")
    }

    /// Runs on a new tokio task.
    pub fn spawn(self) -> ServerHandle {
        let addr = self.local_addr();
        let (stop, rx) = watch::channel(false);
        let task = tokio::spawn(self.run(rx));
        ServerHandle { addr, stop, task }
    }

    /// Serves until `shutdown` completes, then closes every connection.
    pub async fn serve_with_shutdown<F: Future<Output = ()>>(self, shutdown: F) {
        let (stop, rx) = watch::channel(false);
        let run = self.run(rx);
        tokio::pin!(run);
        tokio::select! {
            _ = &mut run => return,
            _ = shutdown => {}
        }
        let _ = stop.send(true);
        run.await;
    }

    /// Serves forever.
    pub async fn serve(self) {
        self.serve_with_shutdown(std::future::pending()).await;
    }

    async fn run(self, mut stop: watch::Receiver<bool>) {
        let slots = Arc::new(Semaphore::new(self.config.max_connections));
        let mut tasks = tokio::task::JoinSet::new();
        loop {
            let accepted = tokio::select! {
                a = self.listener.accept() => a,
                _ = stopped(&mut stop) => break,
            };
            // Reap finished connection tasks so the set stays small.
            while tasks.try_join_next().is_some() {}
            let (mut stream, peer) = match accepted {
                Ok(a) => a,
                // Out of file descriptors and the like: back off, keep serving.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            };
            let Ok(permit) = slots.clone().try_acquire_owned() else {
                tasks.spawn(async move {
                    let _ =
                        tokio::time::timeout(Duration::from_secs(1), http::busy(&mut stream)).await;
                });
                continue;
            };
            let ctx = ConnCtx {
                bank: self.bank.clone(),
                config: self.config.clone(),
                hook: self.hook.clone(),
                stop: stop.clone(),
                peer,
            };
            tasks.spawn(async move {
                serve_connection(stream, ctx).await;
                drop(permit);
            });
        }
        drop(self.listener);
        // Connections see the stop signal and close themselves; bound the wait.
        let _ = tokio::time::timeout(Duration::from_secs(10), async {
            while tasks.join_next().await.is_some() {}
        })
        .await;
        tasks.abort_all();
    }
}

struct ConnCtx {
    bank: Arc<Bank>,
    config: Arc<ServerConfig>,
    hook: Option<EventHook>,
    stop: watch::Receiver<bool>,
    peer: SocketAddr,
}

impl ConnCtx {
    fn emit(&self, e: ServerEvent) {
        if let Some(h) = &self.hook {
            h(&e);
        }
    }
}

type Tx = SplitSink<WebSocketStream<TcpStream>, Message>;
type Rx = SplitStream<WebSocketStream<TcpStream>>;

async fn serve_connection(mut stream: TcpStream, ctx: ConnCtx) {
    let _ = stream.set_nodelay(true);
    let peer = ctx.peer;
    let head = tokio::time::timeout(
        ctx.config.handshake_timeout,
        http::handshake(&mut stream, ctx.config.api_key.as_deref()),
    )
    .await;
    let leftover = match head {
        Ok(Ok(Outcome::Upgrade(rest))) => rest,
        Ok(Ok(Outcome::Health)) => {
            ctx.emit(ServerEvent::Http {
                peer,
                status: 200,
                detail: "/healthz".into(),
            });
            return;
        }
        Ok(Ok(Outcome::Rejected(status, detail))) => {
            ctx.emit(ServerEvent::Http {
                peer,
                status,
                detail,
            });
            return;
        }
        Ok(Err(e)) => {
            ctx.emit(ServerEvent::Http {
                peer,
                status: 0,
                detail: format!("I/O error during the handshake: {e}"),
            });
            return;
        }
        Err(_) => {
            ctx.emit(ServerEvent::Http {
                peer,
                status: 0,
                detail: "handshake timed out".into(),
            });
            return;
        }
    };
    let max = Some(ctx.config.max_message_bytes);
    // A read buffer that takes a 224x224x3 image in one read.
    let ws_config = WebSocketConfig::default()
        .read_buffer_size(256 * 1024)
        .max_message_size(max)
        .max_frame_size(max);
    let ws =
        WebSocketStream::from_partially_read(stream, leftover, Role::Server, Some(ws_config)).await;
    ctx.emit(ServerEvent::Connected { peer });
    let (mut tx, mut rx) = ws.split();
    let reason = run_session(&mut tx, &mut rx, &ctx).await;
    ctx.emit(ServerEvent::Disconnected { peer, reason });
}

/// Sends one frame within the send timeout.
async fn send(tx: &mut Tx, msg: Message, ctx: &ConnCtx) -> Result<(), String> {
    match tokio::time::timeout(ctx.config.send_timeout, tx.send(msg)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(format!("send failed: {e}")),
        Err(_) => Err("send timed out (client not reading)".into()),
    }
}

/// Sends the error text and a close frame, then waits briefly for the peer's close
/// so that the text is not lost to a TCP reset.
async fn fail(
    tx: &mut Tx,
    rx: &mut Rx,
    ctx: &ConnCtx,
    text: String,
    code: CloseCode,
    reason: &str,
) -> String {
    ctx.emit(ServerEvent::CallFailed {
        peer: ctx.peer,
        message: text.clone(),
    });
    if send(tx, Message::text(text), ctx).await.is_ok() {
        let frame = CloseFrame {
            code,
            reason: reason.into(),
        };
        if send(tx, Message::Close(Some(frame)), ctx).await.is_ok() {
            let _ = tokio::time::timeout(Duration::from_secs(1), async {
                while let Some(Ok(m)) = rx.next().await {
                    if m.is_close() {
                        break;
                    }
                }
            })
            .await;
        }
    }
    format!("closed with {}: {reason}", u16::from(code))
}

/// Completes when the server is told to stop (or its stop signal is gone).
async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

async fn close(tx: &mut Tx, ctx: &ConnCtx, code: CloseCode, reason: &str) {
    let frame = CloseFrame {
        code,
        reason: reason.into(),
    };
    let _ = send(tx, Message::Close(Some(frame)), ctx).await;
}

async fn run_session(tx: &mut Tx, rx: &mut Rx, ctx: &ConnCtx) -> String {
    let mut stop = ctx.stop.clone();
    if let Err(e) = send(tx, Message::binary(ctx.bank.metadata_bytes().to_vec()), ctx).await {
        return e;
    }
    let mut conn = ctx.bank.connection();
    let mut pending: Option<Message> = None;
    let reason = loop {
        let msg = match pending.take() {
            Some(m) => m,
            None => {
                let next = async {
                    match ctx.config.idle_timeout {
                        Some(t) => tokio::time::timeout(t, rx.next()).await.ok(),
                        None => Some(rx.next().await),
                    }
                };
                tokio::select! {
                    n = next => match n {
                        None => {
                            close(tx, ctx, CloseCode::Normal, "idle timeout").await;
                            break "idle timeout".to_owned();
                        }
                        Some(None) => break "connection ended".to_owned(),
                        Some(Some(Err(WsError::Capacity(CapacityError::MessageTooLong { size, max_size })))) => {
                            let text = format!(
                                "message of {size} bytes refused: the bank accepts at most {max_size} bytes per message"
                            );
                            break fail(tx, rx, ctx, text, CloseCode::Size, "message too big").await;
                        }
                        Some(Some(Err(e))) => break format!("websocket error: {e}"),
                        Some(Some(Ok(m))) => m,
                    },
                    _ = stopped(&mut stop) => {
                        close(tx, ctx, CloseCode::Away, "server shutting down").await;
                        break "server shutdown".to_owned();
                    }
                }
            }
        };
        let request = match msg {
            Message::Binary(b) => b,
            Message::Text(_) => {
                let text = "expected a binary frame holding a msgpack observation map (openpi protocol), got a text frame"
                    .to_owned();
                break fail(
                    tx,
                    rx,
                    ctx,
                    text,
                    CloseCode::Error,
                    "Internal server error.",
                )
                .await;
            }
            Message::Close(_) => break "client closed".to_owned(),
            Message::Ping(_) | Message::Pong(_) | Message::Frame(_) => continue,
        };
        let received = Instant::now();
        // Run the call while still reading: pings get answered and a peer that
        // leaves is noticed (the call is then dropped and the run cancelled).
        let outcome = {
            let call = conn.call_bytes(&request);
            tokio::pin!(call);
            loop {
                tokio::select! {
                    r = &mut call => break Some(r),
                    m = rx.next(), if pending.is_none() => match m {
                        Some(Ok(Message::Ping(_) | Message::Pong(_) | Message::Frame(_))) => continue,
                        Some(Ok(Message::Close(_))) | Some(Err(_)) | None => break None,
                        // A pipelined request: answer it after this one.
                        Some(Ok(other)) => pending = Some(other),
                    },
                    _ = stopped(&mut stop) => break None,
                }
            }
        };
        match outcome {
            None => {
                conn.end().await;
                if *stop.borrow() {
                    close(tx, ctx, CloseCode::Away, "server shutting down").await;
                    break "server shutdown during a call".to_owned();
                }
                break "client left during a call".to_owned();
            }
            Some(Ok(reply)) => {
                if let Err(e) = send(tx, Message::binary(reply), ctx).await {
                    break e;
                }
                conn.record_total(received.elapsed());
            }
            Some(Err(e)) => {
                break fail(
                    tx,
                    rx,
                    ctx,
                    e.to_string(),
                    CloseCode::Error,
                    "Internal server error. Error text in previous frame.",
                )
                .await;
            }
        }
    };
    conn.end().await;
    reason
}
