//! A client of the openpi policy-server wire: for grasp's orchestrator (against the
//! policy bank) and for the bank's `openpi` backend (against any openpi-compatible
//! server).
//!
//! The exchange is openpi's `WebsocketClientPolicy`: open `ws://host:port` (no
//! compression), read one binary frame with the metadata map, then one binary
//! request (msgpack observation) and one binary reply (msgpack result) at a time. A
//! text frame instead of the reply is the server's error text (the server then closes
//! with 1011). Extra keys in replies and metadata are kept, never required, so the
//! client works against plain openpi servers as well as grasp's bank, whose replies add
//! `done`, `done_reason`, `skill` and `step` and whose metadata lists its `skills`
//! (read by `grasp_bank::ClientSkills`).
//!
//! Unlike openpi's client this one has timeouts (connect, per call) and reconnects:
//! with [`ClientConfig::auto_reconnect`], a call that finds the connection gone
//! (server restarted, network blip) connects again and sends the request once more.
//! Resending is safe for this protocol because a request that got no reply had no
//! effect the client could rely on; a run of a skill on a restarted bank starts over.

use std::time::Duration;

use bytes::{Bytes, BytesMut};
use futures_util::{SinkExt, StreamExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

use crate::codec::{self, CodecError};
use crate::value::{NdArray, Value};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// Client settings.
#[derive(Debug, Clone)]
pub struct ClientConfig {
    /// Bound on TCP connect + websocket handshake + metadata.
    pub connect_timeout: Duration,
    /// Bound on one request/reply; `None`: wait as long as the server takes. The
    /// default exceeds the bank's 60 s skill limit.
    pub call_timeout: Option<Duration>,
    /// Sent as `Authorization: Api-Key <key>` (openpi's header; [`crate::Server`] also
    /// accepts `Bearer` and `x-api-key`).
    pub api_key: Option<String>,
    /// Largest reply accepted; `None`: no limit (openpi's client has none).
    pub max_message_bytes: Option<usize>,
    /// Reconnect and resend once when a call finds the connection gone.
    pub auto_reconnect: bool,
}

impl Default for ClientConfig {
    fn default() -> Self {
        ClientConfig {
            connect_timeout: Duration::from_secs(5),
            call_timeout: Some(Duration::from_secs(90)),
            api_key: None,
            max_message_bytes: Some(256 << 20),
            auto_reconnect: true,
        }
    }
}

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The server could not be reached or refused the handshake.
    #[error("cannot connect to policy server {url}: {reason}")]
    Connect {
        /// The URL.
        url: String,
        /// Why.
        reason: String,
    },
    /// The server did not answer in time.
    #[error("policy server {url} did not answer within {seconds:.1} s ({what})")]
    Timeout {
        /// The URL.
        url: String,
        /// What was awaited.
        what: &'static str,
        /// The bound.
        seconds: f64,
    },
    /// The server answered with its error text (a text frame).
    #[error("policy server error:\n{0}")]
    Server(String),
    /// The connection closed where a reply was due.
    #[error("policy server {url} closed the connection ({detail})")]
    Closed {
        /// The URL.
        url: String,
        /// Close code and reason, or how it ended.
        detail: String,
    },
    /// A websocket or I/O error on an open connection.
    #[error("connection to policy server {url} failed: {reason}")]
    Io {
        /// The URL.
        url: String,
        /// Why.
        reason: String,
    },
    /// A message could not be encoded or decoded.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// The server sent something the protocol does not allow.
    #[error("policy server {url}: {message}")]
    Protocol {
        /// The URL.
        url: String,
        /// What was wrong.
        message: String,
    },
}

impl ClientError {
    /// True when the connection is gone (closed, reset, timed out or unreachable), as
    /// opposed to an answer the server gave.
    pub fn is_disconnect(&self) -> bool {
        matches!(
            self,
            ClientError::Connect { .. }
                | ClientError::Closed { .. }
                | ClientError::Io { .. }
                | ClientError::Timeout { .. }
        )
    }
}

/// One reply of the policy server.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    /// The action chunk (`[horizon, dim]`, f32 from the bank, f32 or f64 from openpi).
    pub actions: NdArray,
    /// The bank says the skill's run is over (false for plain openpi servers).
    pub done: bool,
    /// Why: `effects_seen`, `step_limit`, `time_limit`...
    pub done_reason: Option<String>,
    /// The skill that answered (bank only).
    pub skill: Option<String>,
    /// The whole reply map except `actions` (`server_timing`, `policy_timing`...).
    pub rest: Value,
}

impl Reply {
    /// Splits a reply map; fails when it has no `actions` array.
    pub fn from_value(mut v: Value) -> Result<Reply, String> {
        if !matches!(v, Value::Map(_)) {
            return Err(format!("a reply must be a map, got {}", v.kind()));
        }
        let actions = match v.remove("actions") {
            Some(Value::NdArray(a)) => a,
            Some(other) => {
                return Err(format!("reply `actions` is {}, not an array", other.kind()))
            }
            None => return Err("reply has no `actions`".into()),
        };
        Ok(Reply {
            actions,
            done: v.get("done").and_then(Value::as_bool).unwrap_or(false),
            done_reason: v
                .get("done_reason")
                .and_then(Value::as_str)
                .map(str::to_owned),
            skill: v.get("skill").and_then(Value::as_str).map(str::to_owned),
            rest: v,
        })
    }

    /// A number of the reply's `server_timing` map (`infer_ms`, `prev_total_ms`).
    pub fn server_timing(&self, key: &str) -> Option<f64> {
        self.rest.get("server_timing")?.get(key)?.as_f64()
    }
}

/// A connection to one policy server (module docs).
pub struct Client {
    url: String,
    config: ClientConfig,
    ws: Option<Ws>,
    metadata: Value,
    /// Encode buffer, reused across calls once the previous message was sent.
    buf: BytesMut,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("url", &self.url)
            .field("connected", &self.ws.is_some())
            .finish()
    }
}

impl Client {
    /// Connects and reads the metadata. `url` is `ws://host:port` or `host:port`.
    pub async fn connect(url: &str, config: ClientConfig) -> Result<Client, ClientError> {
        let url = if url.contains("://") {
            url.to_owned()
        } else {
            format!("ws://{url}")
        };
        let mut c = Client {
            url,
            config,
            ws: None,
            metadata: Value::Map(Vec::new()),
            buf: BytesMut::new(),
        };
        c.reconnect().await?;
        Ok(c)
    }

    /// The server's URL.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The metadata map the server sent on the last connect.
    pub fn metadata(&self) -> &Value {
        &self.metadata
    }

    /// True while a connection is open (as far as the client knows).
    pub fn is_connected(&self) -> bool {
        self.ws.is_some()
    }

    /// Drops the current connection, if any, and opens a new one (reading the
    /// metadata again).
    pub async fn reconnect(&mut self) -> Result<(), ClientError> {
        self.ws = None;
        let t = self.config.connect_timeout;
        let (ws, metadata) =
            tokio::time::timeout(t, self.open())
                .await
                .map_err(|_| ClientError::Timeout {
                    url: self.url.clone(),
                    what: "connect and metadata",
                    seconds: t.as_secs_f64(),
                })??;
        self.ws = Some(ws);
        self.metadata = metadata;
        Ok(())
    }

    async fn open(&self) -> Result<(Ws, Value), ClientError> {
        let connect_err = |reason: String| ClientError::Connect {
            url: self.url.clone(),
            reason,
        };
        let mut req = self
            .url
            .as_str()
            .into_client_request()
            .map_err(|e| connect_err(e.to_string()))?;
        if let Some(key) = &self.config.api_key {
            let v = HeaderValue::from_str(&format!("Api-Key {key}"))
                .map_err(|_| connect_err("the API key is not a valid header value".into()))?;
            req.headers_mut().insert("authorization", v);
        }
        let ws_config = WebSocketConfig::default()
            .max_message_size(self.config.max_message_bytes)
            .max_frame_size(self.config.max_message_bytes);
        let (mut ws, _) = tokio_tungstenite::connect_async_with_config(req, Some(ws_config), true)
            .await
            .map_err(|e| connect_err(e.to_string()))?;
        let metadata = loop {
            match ws.next().await {
                Some(Ok(Message::Binary(b))) => break codec::decode_bytes(&b)?,
                Some(Ok(Message::Text(t))) => return Err(ClientError::Server(t.to_string())),
                Some(Ok(Message::Close(f))) => {
                    return Err(connect_err(format!(
                        "closed before the metadata: {}",
                        close_detail(f)
                    )))
                }
                Some(Ok(_)) => continue,
                Some(Err(e)) => return Err(connect_err(e.to_string())),
                None => return Err(connect_err("closed before the metadata".into())),
            }
        };
        if !matches!(metadata, Value::Map(_)) {
            return Err(ClientError::Protocol {
                url: self.url.clone(),
                message: format!("metadata must be a map, got {}", metadata.kind()),
            });
        }
        Ok((ws, metadata))
    }

    /// Sends an observation map and returns the reply (see [`Reply`]).
    pub async fn infer(&mut self, observation: &Value) -> Result<Reply, ClientError> {
        let v = self.infer_value(observation).await?;
        Reply::from_value(v).map_err(|message| ClientError::Protocol {
            url: self.url.clone(),
            message,
        })
    }

    /// Sends an observation map and returns the raw reply map.
    pub async fn infer_value(&mut self, observation: &Value) -> Result<Value, ClientError> {
        // tungstenite copies the payload into its own write buffer, so by the next
        // call this buffer is unshared again and `reserve` reuses its allocation.
        self.buf.clear();
        codec::encode_into(observation, &mut self.buf)?;
        let bytes = self.buf.split().freeze();
        self.infer_bytes(bytes).await
    }

    /// Sends an already encoded observation and returns the decoded reply.
    pub async fn infer_bytes(&mut self, bytes: Bytes) -> Result<Value, ClientError> {
        let mut fresh = false;
        if self.ws.is_none() {
            if !self.config.auto_reconnect {
                return Err(ClientError::Closed {
                    url: self.url.clone(),
                    detail: "not connected".into(),
                });
            }
            self.reconnect().await?;
            fresh = true;
        }
        // Keep a handle (not a copy) when a resend may be needed.
        let retry = (self.config.auto_reconnect && !fresh).then(|| bytes.clone());
        match self.exchange(bytes).await {
            Err(e) if e.is_disconnect() && !matches!(e, ClientError::Timeout { .. }) => match retry
            {
                Some(b) => {
                    self.reconnect().await?;
                    self.exchange(b).await
                }
                None => Err(e),
            },
            r => r,
        }
    }

    async fn exchange(&mut self, bytes: Bytes) -> Result<Value, ClientError> {
        let call = async {
            let ws = self.ws.as_mut().ok_or_else(|| ClientError::Closed {
                url: self.url.clone(),
                detail: "not connected".into(),
            })?;
            let io = |e: tokio_tungstenite::tungstenite::Error| ClientError::Io {
                url: self.url.clone(),
                reason: e.to_string(),
            };
            ws.send(Message::Binary(bytes)).await.map_err(io)?;
            loop {
                match ws.next().await {
                    Some(Ok(Message::Binary(b))) => return Ok(codec::decode_bytes(&b)?),
                    Some(Ok(Message::Text(t))) => return Err(ClientError::Server(t.to_string())),
                    Some(Ok(Message::Close(f))) => {
                        return Err(ClientError::Closed {
                            url: self.url.clone(),
                            detail: close_detail(f),
                        })
                    }
                    Some(Ok(_)) => continue,
                    Some(Err(e)) => return Err(io(e)),
                    None => {
                        return Err(ClientError::Closed {
                            url: self.url.clone(),
                            detail: "connection ended without a close frame".into(),
                        })
                    }
                }
            }
        };
        let r = match self.config.call_timeout {
            Some(t) => tokio::time::timeout(t, call).await.unwrap_or_else(|_| {
                Err(ClientError::Timeout {
                    url: self.url.clone(),
                    what: "reply",
                    seconds: t.as_secs_f64(),
                })
            }),
            None => call.await,
        };
        // A decoded reply or a reply that failed to decode leaves the connection in
        // step; anything else (error text, close, timeout) ends it.
        if matches!(&r, Err(e) if !matches!(e, ClientError::Codec(_))) {
            self.ws = None;
        }
        r
    }

    /// Closes the connection politely (close frame, bounded wait).
    pub async fn close(mut self) {
        if let Some(mut ws) = self.ws.take() {
            let _ = tokio::time::timeout(Duration::from_secs(1), ws.close(None)).await;
        }
    }
}

fn close_detail(f: Option<tokio_tungstenite::tungstenite::protocol::CloseFrame>) -> String {
    match f {
        Some(f) => format!("close code {}: {}", u16::from(f.code), f.reason),
        None => "close frame without a code".into(),
    }
}
