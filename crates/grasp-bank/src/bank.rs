//! The bank: skills with their backends, all constructed and loaded before serving.

use std::collections::HashMap;
use std::sync::Arc;

use crate::backend::openpi::{OpenpiBackend, OpenpiConfig};
use crate::backend::scripted::{ScriptedBackend, ScriptedConfig};
use crate::backend::{Backend, BackendError, BackendFactory};
use crate::conn::Connection;
use crate::matching::{self, MatchError};
use crate::registry::{Registry, RegistryError, SkillSpec};
use grasp_openpi::codec;
use grasp_openpi::value::Value;
use grasp_openpi::Policy;

/// Why a bank could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BankError {
    /// A skill spec is invalid, or two share a name.
    #[error(transparent)]
    Registry(#[from] RegistryError),
    /// No factory for a skill's backend kind.
    #[error("skill {skill:?}: no backend of kind {kind:?} (known kinds: {})", known.join(", "))]
    UnknownKind {
        /// The skill.
        skill: String,
        /// Its backend kind.
        kind: String,
        /// The kinds with a factory.
        known: Vec<String>,
    },
    /// A backend could not be constructed (bad options...).
    #[error("skill {skill:?}: {source}")]
    Backend {
        /// The skill.
        skill: String,
        /// Why.
        #[source]
        source: BackendError,
    },
    /// A backend failed to load (remote down, weights missing...).
    #[error("skill {skill:?}: loading {backend} failed: {source}")]
    Load {
        /// The (first) skill of that backend.
        skill: String,
        /// [`Backend::describe`].
        backend: String,
        /// Why.
        #[source]
        source: BackendError,
    },
    /// No skill at all.
    #[error("the bank has no skill")]
    Empty,
    /// The metadata could not be encoded.
    #[error("bank metadata: {0}")]
    Metadata(#[from] codec::CodecError),
}

/// Bank-wide settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BankConfig {
    /// Minimum token overlap for matching a `prompt` to an instruction
    /// ([`crate::matching`]).
    pub prompt_min_score: f64,
}

impl Default for BankConfig {
    fn default() -> Self {
        BankConfig {
            prompt_min_score: matching::DEFAULT_MIN_SCORE,
        }
    }
}

/// A loaded policy bank, shared by all connections of a server.
pub struct Bank {
    skills: Vec<SkillSpec>,
    backends: Vec<Arc<dyn Backend>>,
    config: BankConfig,
    metadata: Value,
}

impl std::fmt::Debug for Bank {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bank")
            .field(
                "skills",
                &self.skills.iter().map(|s| &s.name).collect::<Vec<_>>(),
            )
            .finish()
    }
}

impl Bank {
    /// A builder with the built-in backend kinds `openpi` and `scripted`.
    pub fn builder() -> BankBuilder {
        BankBuilder::new()
    }

    /// The skills, in registration order.
    pub fn skills(&self) -> &[SkillSpec] {
        &self.skills
    }

    /// The backend of the skill at `index` (as in [`Bank::skills`]).
    pub fn backend(&self, index: usize) -> &Arc<dyn Backend> {
        &self.backends[index]
    }

    /// The metadata map sent on every connect: `server`, `version`, `protocol`,
    /// `skills` (each with `name`, `instruction`, `parameters`, `preconditions`,
    /// `effects`, `backend` kind, `limits`, `action_dim`) and any extra entries given
    /// to [`BankBuilder::metadata`].
    pub fn metadata(&self) -> &Value {
        &self.metadata
    }

    /// A fresh per-connection state (one running skill at most).
    pub fn connection(self: &Arc<Self>) -> Connection {
        Connection::new(self.clone())
    }

    /// Resolves a request to a skill index ([`crate::matching`] rules).
    pub fn resolve(&self, skill: Option<&str>, prompt: Option<&str>) -> Result<usize, MatchError> {
        match (skill, prompt) {
            (Some(name), _) => matching::by_name(name, &self.skills),
            (None, Some(p)) => matching::by_prompt(p, &self.skills, self.config.prompt_min_score),
            (None, None) => Err(MatchError::Missing {
                known: self.skills.iter().map(|s| s.name.clone()).collect(),
            }),
        }
    }
}

/// The bank on the wire: [`grasp_openpi::Server`] serves it, sending
/// [`Bank::metadata`] on connect and giving each connection a [`Connection`].
impl Policy for Bank {
    type Session = Connection;

    fn metadata(&self) -> &Value {
        &self.metadata
    }

    fn connect(self: &Arc<Self>) -> Connection {
        self.connection()
    }
}

/// Builds a [`Bank`]: skills from a registry (backends made by the factory of their
/// kind) or given with a ready backend, then [`BankBuilder::build`] constructs and
/// loads every backend.
pub struct BankBuilder {
    entries: Vec<(SkillSpec, Option<Arc<dyn Backend>>)>,
    factories: HashMap<String, BackendFactory>,
    config: BankConfig,
    extra: Vec<(String, Value)>,
}

impl Default for BankBuilder {
    fn default() -> Self {
        BankBuilder::new()
    }
}

impl BankBuilder {
    /// An empty builder with the `openpi` and `scripted` factories.
    pub fn new() -> BankBuilder {
        let b = BankBuilder {
            entries: Vec::new(),
            factories: HashMap::new(),
            config: BankConfig::default(),
            extra: Vec::new(),
        };
        b.factory("openpi", |s| {
            Ok(Arc::new(OpenpiBackend::new(OpenpiConfig::from_skill(s)?)) as Arc<dyn Backend>)
        })
        .factory("scripted", |s| {
            Ok(Arc::new(ScriptedBackend::new(ScriptedConfig::from_skill(s)?)) as Arc<dyn Backend>)
        })
    }

    /// Adds every skill of a registry; each backend comes from the factory of its
    /// `backend.kind`.
    pub fn registry(mut self, registry: Registry) -> BankBuilder {
        self.entries
            .extend(registry.into_skills().into_iter().map(|s| (s, None)));
        self
    }

    /// Adds one skill with a backend built by the caller (e.g. the simulator's).
    /// The metadata lists `spec.backend.kind` as the skill's backend, so set it
    /// (e.g. to `"sim"`).
    pub fn skill(mut self, spec: SkillSpec, backend: Arc<dyn Backend>) -> BankBuilder {
        self.entries.push((spec, Some(backend)));
        self
    }

    /// Registers (or replaces) the factory of a backend kind, e.g. `"sim"`.
    pub fn factory<F>(mut self, kind: &str, factory: F) -> BankBuilder
    where
        F: Fn(&SkillSpec) -> Result<Arc<dyn Backend>, BackendError> + Send + Sync + 'static,
    {
        self.factories.insert(kind.to_owned(), Box::new(factory));
        self
    }

    /// Bank-wide settings.
    pub fn config(mut self, config: BankConfig) -> BankBuilder {
        self.config = config;
        self
    }

    /// An extra entry of the metadata map (e.g. the robot type).
    pub fn metadata(mut self, key: &str, value: Value) -> BankBuilder {
        self.extra.push((key.to_owned(), value));
        self
    }

    /// Validates the skills, constructs the missing backends, then loads every
    /// distinct backend (concurrently) and fails if any does not load.
    pub async fn build(self) -> Result<Bank, BankError> {
        if self.entries.is_empty() {
            return Err(BankError::Empty);
        }
        let mut skills = Vec::with_capacity(self.entries.len());
        let mut backends: Vec<Arc<dyn Backend>> = Vec::with_capacity(self.entries.len());
        for (spec, backend) in self.entries {
            spec.validate()?;
            spec.check_distinct(&skills)?;
            let backend = match backend {
                Some(b) => b,
                None => {
                    let f = self.factories.get(&spec.backend.kind).ok_or_else(|| {
                        let mut known: Vec<String> = self.factories.keys().cloned().collect();
                        known.sort();
                        BankError::UnknownKind {
                            skill: spec.name.clone(),
                            kind: spec.backend.kind.clone(),
                            known,
                        }
                    })?;
                    f(&spec).map_err(|source| BankError::Backend {
                        skill: spec.name.clone(),
                        source,
                    })?
                }
            };
            skills.push(spec);
            backends.push(backend);
        }
        // Load each distinct backend once (a factory may share one among skills).
        let mut distinct: Vec<usize> = Vec::new();
        for (i, b) in backends.iter().enumerate() {
            if !distinct.iter().any(|&j| Arc::ptr_eq(&backends[j], b)) {
                distinct.push(i);
            }
        }
        let loads = distinct.iter().map(|&i| {
            let b = backends[i].clone();
            async move { (i, b.load().await) }
        });
        for (i, r) in futures_util::future::join_all(loads).await {
            r.map_err(|source| BankError::Load {
                skill: skills[i].name.clone(),
                backend: backends[i].describe(),
                source,
            })?;
        }
        let mut meta = vec![
            (Value::from("server"), Value::from("grasp-bank")),
            (
                Value::from("version"),
                Value::from(env!("CARGO_PKG_VERSION")),
            ),
            (Value::from("protocol"), Value::from("openpi")),
            (
                Value::from("skills"),
                Value::Array(skills.iter().map(SkillSpec::to_value).collect()),
            ),
        ];
        meta.extend(self.extra.into_iter().map(|(k, v)| (Value::Str(k), v)));
        let metadata = Value::Map(meta);
        // Encoded here too, so that a bank that builds can be served.
        codec::encode(&metadata)?;
        Ok(Bank {
            skills,
            backends,
            config: self.config,
            metadata,
        })
    }
}
