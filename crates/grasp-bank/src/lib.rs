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
//! The wire is the openpi policy-server protocol, in its own crate
//! ([`grasp_openpi`]): the bank is a [`grasp_openpi::Policy`] (its metadata lists the
//! skills, each connection is a [`Connection`]), so openpi's `WebsocketClientPolicy`
//! can call it, and it can forward a skill to any openpi-compatible policy server
//! ([`backend::openpi`], a [`grasp_openpi::Client`]). Nothing is ever unpickled:
//! there is no pickle on this wire.
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use std::sync::Arc;
//! use grasp_bank::{Bank, Registry};
//! use grasp_openpi::{Server, ServerConfig};
//! let registry = Registry::load("crates/grasp-bank/data/dinner_skills.toml".as_ref())?;
//! let bank = Arc::new(Bank::builder().registry(registry).build().await?);
//! Server::bind(bank, ServerConfig::default()).await?.serve().await;
//! # Ok(()) }
//! ```

/// The skill registry of the simulated dinner table (`data/dinner_skills.toml`):
/// pick knife, fork or spoon; place left of, right of or inside the plate.
pub const DINNER_SKILLS: &str = include_str!("../data/dinner_skills.toml");

pub mod backend;
pub mod bank;
pub mod bounds;
pub mod conn;
#[doc(hidden)]
pub mod fuzzing;
pub mod matching;
pub mod registry;

pub use backend::openpi::{OpenpiBackend, OpenpiConfig};
pub use backend::scripted::{ScriptedBackend, ScriptedConfig, ScriptedStats};
pub use backend::{Backend, BackendError, BackendFactory, BoxFuture, Session, Step};
pub use bank::{Bank, BankBuilder, BankConfig, BankError};
pub use conn::{take_restart, take_skill, BadKey, CallError, Connection};
pub use grasp_domain::{Atom, Literal, TypedName};
/// The wire's types that the bank's own API names (steps, metadata, errors); the
/// server, the client and the codec are [`grasp_openpi`]'s.
pub use grasp_openpi::{Bytes, CodecError, DType, Element, NdArray, Value};
pub use matching::MatchError;
pub use registry::{
    skills_in, BackendSpec, ClientSkills, Limits, Registry, RegistryError, SkillSpec, Until,
};
