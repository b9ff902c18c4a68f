//! The websocket server of the openpi policy-server protocol, serving any [`Policy`].
//!
//! Per connection (openpi `websocket_policy_server.py`):
//! 1. HTTP, read by the server itself (openpi does this with websockets'
//!    `process_request`): `GET /healthz` answers `200 OK` (no key needed, for
//!    probes); anything else must be a websocket upgrade (`426` otherwise), carrying
//!    the API key when one is configured (`401` otherwise) as `Authorization: Bearer
//!    <key>`, `Authorization: Api-Key <key>` (what openpi's
//!    `WebsocketClientPolicy(api_key=...)` sends) or `x-api-key: <key>`. No
//!    extension is negotiated (no compression, as openpi);
//! 2. the server sends one binary frame, `msgpack(metadata)` ([`Policy::metadata`]);
//! 3. then request/response: a binary `msgpack(observation map)` in, a binary
//!    `msgpack(reply map)` out, answered by the connection's [`PolicySession`];
//! 4. on an error the server sends the error text as a text frame and closes with
//!    1011, as openpi does with its traceback; other connections are unaffected.
//!
//! The server stays responsive while a policy computes: it keeps reading the
//! connection, so websocket pings are answered (Python's `websockets` client pings
//! every 20 s and drops a silent server) and a client that leaves mid-call has its
//! call dropped and its session ended ([`PolicySession::end`]) at once.
//!
//! Safety limits: it binds loopback unless told otherwise, and refuses to bind a
//! non-loopback address without a non-blank API key (an empty or blank key is no
//! key); messages over `max_message_bytes` are refused (text frame, close 1009)
//! without being buffered whole; the request head must arrive within
//! `handshake_timeout`, a request within `idle_timeout` of the previous reply, and
//! every send must complete within `send_timeout`, so slow or dead peers cost a
//! connection slot for a bounded time only.
//!
//! Capacity is split so that sockets which never send a request cannot keep anyone
//! out: at most `max_handshakes` connections may be waiting for their request head,
//! and when another arrives the oldest waiting one is dropped (an idle socket holds
//! its place only until that many newer connections arrive, a real client sends its
//! head within a round trip); websocket sessions take one of `max_connections`
//! slots only once their upgrade is accepted, beyond which the upgrade is answered
//! `503` naming the bound. `GET /healthz` needs no session slot, so it is answered
//! however many sessions run.

use std::collections::VecDeque;
use std::future::Future;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytes::Bytes;
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{oneshot, watch, Semaphore};
use tokio_tungstenite::tungstenite::error::{CapacityError, Error as WsError, ProtocolError};
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::protocol::{CloseFrame, Role, WebSocketConfig};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::WebSocketStream;

use crate::codec::{self, CodecError};
use crate::http::{self, Outcome};
use crate::value::Value;

/// What a [`Server`] serves: the metadata every client gets on connect, and a
/// session per websocket connection.
///
/// grasp's policy bank (a skill per request, `grasp-bank`) and `grasp serve` (the
/// whole task as one policy, `grasp-serve`) implement it.
pub trait Policy: Send + Sync + 'static {
    /// The state of one connection.
    type Session: PolicySession;

    /// The metadata map sent as the first frame of every connection (what openpi's
    /// `WebsocketClientPolicy.get_server_metadata()` returns). Encoded once, when
    /// the server binds.
    fn metadata(&self) -> &Value;

    /// A fresh session for a websocket connection whose upgrade was accepted.
    fn connect(self: &Arc<Self>) -> Self::Session;
}

/// One connection's side of a [`Policy`]: its requests, one at a time, in order.
///
/// The server decodes each request (refusing what is not a msgpack map, with the
/// error texts `cannot decode the observation: ...` and `the observation must be a
/// msgpack map, got ...`), calls [`PolicySession::call`], and encodes the reply.
/// While a call computes, the server keeps reading the connection; when the client
/// leaves (or the server stops) it drops the call's future and calls
/// [`PolicySession::end`], so a call must leave the session usable when it is
/// dropped at an await.
pub trait PolicySession: Send + 'static {
    /// Why a request failed. Its text reaches the client as a text frame, then the
    /// server closes with 1011 (openpi sends its traceback so).
    type Error: std::fmt::Display + Send;

    /// Answers one request (a msgpack map) with the reply map.
    fn call(&mut self, request: Value) -> impl Future<Output = Result<Value, Self::Error>> + Send;

    /// The previous request's total time in the server, received to reply sent
    /// (openpi reports it as `server_timing.prev_total_ms`); called after each
    /// reply was sent. Default: ignored.
    fn record_total(&mut self, total: Duration) {
        let _ = total;
    }

    /// The connection is over (the client left or closed, a call failed, idle
    /// timeout, shutdown): end whatever the session runs. Called once, last. The
    /// server waits for it, so it should be bounded in time. Default: nothing.
    fn end(&mut self) -> impl Future<Output = ()> + Send {
        async {}
    }
}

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
    /// Bound on sending one frame to a client (and the HTTP answer to a head).
    pub send_timeout: Duration,
    /// Concurrent websocket sessions; a further upgrade is answered `503` (`/healthz`
    /// is answered regardless).
    pub max_connections: usize,
    /// Connections still sending their request head; when one more arrives, the
    /// oldest of them is dropped, so sockets that never send a request cannot keep
    /// `/healthz` or real clients out. Default 64 (0 counts as 1).
    pub max_handshakes: usize,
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
            max_handshakes: 64,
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
    /// A non-loopback address without an API key (or with an empty or blank one).
    #[error("listening on {addr} (not loopback) requires a non-blank API key")]
    ApiKeyRequired {
        /// The address.
        addr: SocketAddr,
    },
    /// The policy's metadata cannot be encoded.
    #[error("the policy's metadata cannot be encoded: {0}")]
    Metadata(#[from] CodecError),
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

/// One line for a log: `127.0.0.1:5000: HTTP 200 (/healthz)`.
impl std::fmt::Display for ServerEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ServerEvent::Connected { peer } => write!(f, "{peer}: connected"),
            ServerEvent::Http {
                peer,
                status: 0,
                detail,
            } => write!(f, "{peer}: no HTTP answer ({detail})"),
            ServerEvent::Http {
                peer,
                status,
                detail,
            } => write!(f, "{peer}: HTTP {status} ({detail})"),
            ServerEvent::CallFailed { peer, message } => {
                write!(f, "{peer}: call failed: {message}")
            }
            ServerEvent::Disconnected { peer, reason } => {
                write!(f, "{peer}: disconnected ({reason})")
            }
        }
    }
}

/// A callback receiving [`ServerEvent`]s.
pub type EventHook = Arc<dyn Fn(&ServerEvent) + Send + Sync>;

/// A bound, not yet running server of a [`Policy`].
pub struct Server<P: Policy> {
    listener: TcpListener,
    policy: Arc<P>,
    metadata: Bytes,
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
    ///
    /// # Errors
    ///
    /// [`ServerError::Task`] when the server task panicked or was aborted.
    pub async fn shutdown(self) -> Result<(), ServerError> {
        let _ = self.stop.send(true);
        self.task
            .await
            .map_err(|e| ServerError::Task(e.to_string()))
    }
}

impl<P: Policy> Server<P> {
    /// Binds the listener and encodes the policy's metadata. A policy is ready when
    /// it is bound (grasp's bank loads every backend before it exists), so the first
    /// connection is served at full speed.
    ///
    /// The API key is trimmed, and an empty or blank one counts as none: on a
    /// non-loopback address that is [`ServerError::ApiKeyRequired`], on loopback
    /// clients need no key.
    ///
    /// # Errors
    ///
    /// [`ServerError::ApiKeyRequired`], [`ServerError::Metadata`] when the metadata
    /// cannot be encoded, [`ServerError::Bind`] when the address cannot be bound.
    pub async fn bind(policy: Arc<P>, mut config: ServerConfig) -> Result<Server<P>, ServerError> {
        config.api_key = config
            .api_key
            .map(|k| k.trim().to_owned())
            .filter(|k| !k.is_empty());
        if !config.addr.ip().is_loopback() && config.api_key.is_none() {
            return Err(ServerError::ApiKeyRequired { addr: config.addr });
        }
        let metadata = Bytes::from(codec::encode(policy.metadata())?);
        let listener =
            TcpListener::bind(config.addr)
                .await
                .map_err(|source| ServerError::Bind {
                    addr: config.addr,
                    source,
                })?;
        Ok(Server {
            listener,
            policy,
            metadata,
            config: Arc::new(config),
            hook: None,
        })
    }

    /// Sets the event callback.
    pub fn on_event(mut self, hook: EventHook) -> Server<P> {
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
        let sessions = Arc::new(Semaphore::new(self.config.max_connections));
        let waiting = Arc::new(Waiting::new(self.config.max_handshakes));
        let mut tasks = tokio::task::JoinSet::new();
        loop {
            let accepted = tokio::select! {
                a = self.listener.accept() => a,
                _ = stopped(&mut stop) => break,
            };
            // Reap finished connection tasks so the set stays small.
            while tasks.try_join_next().is_some() {}
            let (stream, peer) = match accepted {
                Ok(a) => a,
                // Out of file descriptors and the like: back off, keep serving.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            };
            let ctx = ConnCtx {
                policy: self.policy.clone(),
                metadata: self.metadata.clone(),
                config: self.config.clone(),
                hook: self.hook.clone(),
                stop: stop.clone(),
                peer,
            };
            // Taken here, in accept order, so that the oldest waiting one is dropped.
            let ticket = waiting.admit();
            tasks.spawn(serve_connection(stream, ctx, ticket, sessions.clone()));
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

struct ConnCtx<P> {
    policy: Arc<P>,
    metadata: Bytes,
    config: Arc<ServerConfig>,
    hook: Option<EventHook>,
    stop: watch::Receiver<bool>,
    peer: SocketAddr,
}

impl<P> ConnCtx<P> {
    fn emit(&self, e: ServerEvent) {
        if let Some(h) = &self.hook {
            h(&e);
        }
    }
}

type Tx = SplitSink<WebSocketStream<TcpStream>, Message>;
type Rx = SplitStream<WebSocketStream<TcpStream>>;

/// The connections waiting for their request head, oldest first: one more than
/// `cap` drops the oldest ([`ServerConfig::max_handshakes`]).
struct Waiting {
    cap: usize,
    inner: Mutex<WaitList>,
}

/// The next ticket id, and each waiting connection's id and drop signal.
type WaitList = (u64, VecDeque<(u64, oneshot::Sender<()>)>);

/// One connection's place in [`Waiting`]; it leaves when dropped. `dropped`
/// completes when a newer connection took the place.
struct Ticket {
    id: u64,
    waiting: Arc<Waiting>,
    dropped: oneshot::Receiver<()>,
}

impl Waiting {
    fn new(cap: usize) -> Waiting {
        Waiting {
            cap: cap.max(1),
            inner: Mutex::new((0, VecDeque::new())),
        }
    }

    fn admit(self: &Arc<Self>) -> Ticket {
        let (tx, rx) = oneshot::channel();
        let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        while g.1.len() >= self.cap {
            match g.1.pop_front() {
                Some((_, oldest)) => {
                    let _ = oldest.send(());
                }
                None => break,
            }
        }
        let id = g.0;
        g.0 += 1;
        g.1.push_back((id, tx));
        Ticket {
            id,
            waiting: self.clone(),
            dropped: rx,
        }
    }
}

impl Drop for Ticket {
    fn drop(&mut self) {
        let mut g = self.waiting.inner.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(i) = g.1.iter().position(|(id, _)| *id == self.id) {
            g.1.remove(i);
        }
    }
}

async fn serve_connection<P: Policy>(
    mut stream: TcpStream,
    ctx: ConnCtx<P>,
    mut ticket: Ticket,
    sessions: Arc<Semaphore>,
) {
    let _ = stream.set_nodelay(true);
    let peer = ctx.peer;
    let http_event = |status: u16, detail: String| {
        ctx.emit(ServerEvent::Http {
            peer,
            status,
            detail,
        })
    };
    let mut stop = ctx.stop.clone();
    let head = tokio::select! {
        h = tokio::time::timeout(
            ctx.config.handshake_timeout,
            http::read_head(&mut stream, ctx.config.api_key.as_deref()),
        ) => h,
        _ = &mut ticket.dropped => {
            http_event(0, format!(
                "dropped before its request head: {} newer connections were waiting for theirs (max_handshakes)",
                ticket.waiting.cap
            ));
            return;
        }
        _ = stopped(&mut stop) => return,
    };
    drop(ticket);
    let mut head = match head {
        Ok(Ok(Some(head))) => head,
        Ok(Ok(None)) => {
            if let Outcome::Rejected(status, detail) = http::closed_early() {
                http_event(status, detail);
            }
            return;
        }
        Ok(Err(e)) => {
            http_event(0, format!("I/O error during the handshake: {e}"));
            return;
        }
        Err(_) => {
            http_event(
                0,
                format!(
                    "handshake timed out: no request head within {:.1} s (handshake_timeout)",
                    ctx.config.handshake_timeout.as_secs_f64()
                ),
            );
            return;
        }
    };
    // A session slot only for an accepted upgrade: /healthz and refusals need none.
    let mut permit = None;
    if matches!(head.decision, http::Decision::Accept(_)) {
        match sessions.try_acquire_owned() {
            Ok(p) => permit = Some(p),
            Err(_) => {
                head.decision = http::Decision::Refuse(
                    503,
                    format!(
                        "too many connections: the bank serves at most {} websocket sessions at once (max_connections)",
                        ctx.config.max_connections
                    ),
                )
            }
        }
    }
    let answered =
        tokio::time::timeout(ctx.config.send_timeout, http::respond(&mut stream, head)).await;
    let leftover = match answered {
        Ok(Ok(Outcome::Upgrade(rest))) => rest,
        Ok(Ok(Outcome::Health)) => {
            http_event(200, "/healthz".into());
            return;
        }
        Ok(Ok(Outcome::Rejected(status, detail))) => {
            http_event(status, detail);
            return;
        }
        Ok(Err(e)) => {
            http_event(0, format!("I/O error during the handshake: {e}"));
            return;
        }
        Err(_) => {
            http_event(
                0,
                "the HTTP answer could not be sent in time (send_timeout)".into(),
            );
            return;
        }
    };
    let _permit = permit;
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
async fn send<P>(tx: &mut Tx, msg: Message, ctx: &ConnCtx<P>) -> Result<(), String> {
    match tokio::time::timeout(ctx.config.send_timeout, tx.send(msg)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(format!("send failed: {e}")),
        Err(_) => Err(format!(
            "send timed out: the client read nothing for {:.1} s (send_timeout)",
            ctx.config.send_timeout.as_secs_f64()
        )),
    }
}

/// Sends the error text and a close frame, then waits briefly for the peer's close
/// so that the text is not lost to a TCP reset.
async fn fail<P>(
    tx: &mut Tx,
    rx: &mut Rx,
    ctx: &ConnCtx<P>,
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

async fn close<P>(tx: &mut Tx, ctx: &ConnCtx<P>, code: CloseCode, reason: &str) {
    let frame = CloseFrame {
        code,
        reason: reason.into(),
    };
    let _ = send(tx, Message::Close(Some(frame)), ctx).await;
}

/// Decodes a request, has the session answer it, and encodes the reply; the error
/// text for the client otherwise.
async fn answer<S: PolicySession>(session: &mut S, request: &Bytes) -> Result<Vec<u8>, String> {
    // The texts grasp's bank has always sent (an unencodable reply included).
    let codec_err = |e: CodecError| format!("cannot decode the observation: {e}");
    let obs = codec::decode_bytes(request).map_err(codec_err)?;
    if !matches!(obs, Value::Map(_)) {
        return Err(format!(
            "the observation must be a msgpack map, got {}",
            obs.kind()
        ));
    }
    let reply = session.call(obs).await.map_err(|e| e.to_string())?;
    codec::encode(&reply).map_err(codec_err)
}

/// Why reading a connection failed, for [`ServerEvent::Disconnected`]: a peer that
/// went away without a websocket close (its process ended, the network dropped) is a
/// disconnect, not a protocol error; what the peer sent wrong stays a websocket error.
fn read_error(e: &WsError) -> String {
    use std::io::ErrorKind;
    match e {
        WsError::Protocol(ProtocolError::ResetWithoutClosingHandshake) => {
            "the client left without a websocket close".to_owned()
        }
        WsError::Io(io)
            if matches!(
                io.kind(),
                ErrorKind::ConnectionReset
                    | ErrorKind::ConnectionAborted
                    | ErrorKind::BrokenPipe
                    | ErrorKind::UnexpectedEof
            ) =>
        {
            format!("the connection was reset by the client: {io}")
        }
        WsError::ConnectionClosed | WsError::AlreadyClosed => "connection ended".to_owned(),
        e => format!("websocket error: {e}"),
    }
}

async fn run_session<P: Policy>(tx: &mut Tx, rx: &mut Rx, ctx: &ConnCtx<P>) -> String {
    let mut stop = ctx.stop.clone();
    if let Err(e) = send(tx, Message::Binary(ctx.metadata.clone()), ctx).await {
        return e;
    }
    let mut conn = ctx.policy.connect();
    let mut pending: Option<Message> = None;
    // Whether the session was ended already (a client that left mid-call).
    let mut ended = false;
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
                            break format!(
                                "idle timeout: no frame within {:.1} s (idle_timeout)",
                                ctx.config.idle_timeout.unwrap_or_default().as_secs_f64()
                            );
                        }
                        Some(None) => break "connection ended".to_owned(),
                        Some(Some(Err(WsError::Capacity(CapacityError::MessageTooLong { size, max_size })))) => {
                            let text = format!(
                                "message of {size} bytes refused: the bank accepts at most {max_size} bytes per message"
                            );
                            break fail(tx, rx, ctx, text, CloseCode::Size, "message too big").await;
                        }
                        Some(Some(Err(e))) => break read_error(&e),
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
            let call = answer(&mut conn, &request);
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
                ended = true;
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
                    e,
                    CloseCode::Error,
                    "Internal server error. Error text in previous frame.",
                )
                .await;
            }
        }
    };
    if !ended {
        conn.end().await;
    }
    reason
}
