//! The openpi policy-server wire, on both sides.
//!
//! openpi's policy server (`websocket_policy_server.py`) and client
//! (`WebsocketClientPolicy`) speak a small protocol: a websocket with binary msgpack
//! frames, numpy arrays in msgpack-numpy form ([`codec`], [`value`]), one metadata map
//! on connect, then one request map in and one reply map out at a time; errors as a
//! text frame and close code 1011; `GET /healthz` on the same port. This crate is that
//! wire and nothing else:
//!
//! * [`Server`]: serves any [`Policy`] (its metadata, and a [`PolicySession`] per
//!   connection that answers each request map with a reply map), with the safety rules
//!   of a server on a robot's network: loopback unless an API key is set, a message
//!   size cap, handshake, idle and send timeouts, bounded connections and handshakes,
//!   pings answered and a leaving client noticed while a call computes.
//! * [`Client`]: timeouts, reconnection, zero-copy replies.
//! * [`bounds`]: the bounds of an action chunk.
//!
//! It knows nothing of skills: grasp's policy bank (`grasp-bank`) and `grasp serve`
//! (`grasp-serve`) are policies served by it, and the bank's `openpi` backend is a
//! client. Nothing is ever unpickled: there is no pickle on this wire.
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use std::sync::Arc;
//! use grasp_openpi::{Policy, PolicySession, Server, ServerConfig, Value};
//!
//! /// Answers every request with an empty chunk.
//! struct Still(Value);
//! struct StillSession;
//! impl Policy for Still {
//!     type Session = StillSession;
//!     fn metadata(&self) -> &Value { &self.0 }
//!     fn connect(self: &Arc<Self>) -> StillSession { StillSession }
//! }
//! impl PolicySession for StillSession {
//!     type Error = std::convert::Infallible;
//!     async fn call(&mut self, _request: Value) -> Result<Value, Self::Error> {
//!         Ok(Value::map([("actions", grasp_openpi::NdArray::filled_f32(0, 6, 0.0).into())]))
//!     }
//! }
//!
//! let policy = Arc::new(Still(Value::map([("server", Value::from("still"))])));
//! Server::bind(policy, ServerConfig::default()).await?.serve().await;
//! # Ok(()) }
//! ```

pub mod bounds;
pub mod client;
pub mod codec;
#[doc(hidden)]
pub mod fuzzing;
mod http;
pub mod server;
pub mod value;
pub mod value_de;

pub use bytes::Bytes;
pub use client::{Client, ClientConfig, ClientError, Reply};
pub use codec::{decode, decode_bytes, encode, encode_into, CodecError, EncodeBuf};
pub use server::{
    EventHook, Policy, PolicySession, Server, ServerConfig, ServerError, ServerEvent, ServerHandle,
};
pub use value::{DType, Element, NdArray, Value};
