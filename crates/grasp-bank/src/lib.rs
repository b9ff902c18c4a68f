//! grasp's policy bank (GraSP-VLA, section III-D "Scheduling of VLA policies").
//!
//! The orchestrator reproduces a learned task skill by skill, calling each policy
//! "through the skill execution server": the bank. It holds named skills, each with
//! a natural-language instruction and a symbolic signature in the learned PDDL
//! domain ([`registry`]; written in `grasp-domain`'s [`TypedName`] and [`Literal`],
//! re-exported here with [`Atom`]), loads every policy before the first call
//! ([`BankBuilder`]), runs one skill at a time per client with step and time limits,
//! a new call preempting the running one ([`conn`]), and tells the client when a
//! skill is done.
//!
//! The wire is the openpi policy-server protocol ([`server`], [`client`], [`codec`]):
//! a websocket with binary msgpack frames, arrays in msgpack-numpy form, metadata on
//! connect, errors as a text frame and close code 1011, `GET /healthz`. So openpi's
//! `WebsocketClientPolicy` can call the bank, and the bank can forward a skill to
//! any openpi-compatible policy server ([`backend::openpi`]). Nothing is ever
//! unpickled: there is no pickle on this wire.
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use std::sync::Arc;
//! use grasp_bank::{Bank, Registry, Server, ServerConfig};
//! let registry = Registry::load("crates/grasp-bank/data/dinner_skills.toml".as_ref())?;
//! let bank = Arc::new(Bank::builder().registry(registry).build().await?);
//! Server::bind(bank, ServerConfig::default()).await?.serve().await;
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

/// The skill registry of the simulated dinner table (`data/dinner_skills.toml`):
/// pick knife, fork or spoon; place left of, right of or inside the plate.
pub const DINNER_SKILLS: &str = include_str!("../data/dinner_skills.toml");

pub mod backend;
pub mod bank;
pub mod bounds;
pub mod client;
pub mod codec;
pub mod conn;
#[doc(hidden)]
pub mod fuzzing;
mod http;
pub mod matching;
pub mod registry;
pub mod server;
pub mod value;
pub mod value_de;

pub use backend::openpi::{OpenpiBackend, OpenpiConfig};
pub use backend::scripted::{ScriptedBackend, ScriptedConfig, ScriptedStats};
pub use backend::{Backend, BackendError, BackendFactory, BoxFuture, Session, Step};
pub use bank::{Bank, BankBuilder, BankConfig, BankError};
pub use bytes::Bytes;
pub use client::{Client, ClientConfig, ClientError, Reply};
pub use codec::{decode, decode_bytes, encode, encode_into, CodecError, EncodeBuf};
pub use conn::{CallError, Connection};
pub use grasp_domain::{Atom, Literal, TypedName};
pub use matching::MatchError;
pub use registry::{BackendSpec, Limits, Registry, RegistryError, SkillSpec};
pub use server::{EventHook, Server, ServerConfig, ServerError, ServerEvent, ServerHandle};
pub use value::{DType, Element, NdArray, Value};
