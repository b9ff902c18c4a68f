//! The `openpi` backend: forwards a skill's observations to a remote
//! openpi-compatible policy server (openpi's `serve_policy.py`, a LeRobot worker, or
//! another bank), one server per skill, as users run their fine-tuned policies.
//!
//! Options of `backend = { kind = "openpi", ... }`:
//!
//! | option | default | meaning |
//! |---|---|---|
//! | `url` | required | `ws://host:port` of the remote |
//! | `api_key` | none | sent as `Authorization: Api-Key <key>` |
//! | `connect_timeout_s` | 5 | bound on connect + metadata |
//! | `call_timeout_s` | none | bound on one remote call (the bank's time limit bounds it anyway) |
//! | `pool` | 2 | idle connections kept warm |
//! | `restart` | true | send `restart: true` with the first request of each run |
//! | `policy` | none | the policy to run at a remote that serves several (`grasp-lerobot serve` with several `--policy`, another bank), sent as the `skill` key of every request |
//!
//! Loading connects once and keeps that connection in a small pool, so the first
//! call pays no handshake and a remote that is down stops the bank at start with a
//! clear error. Each run of the skill takes a pooled connection (or opens one) and
//! gives it back when the run ends cleanly. openpi servers keep per-connection state
//! only in their transport, and the protocol has no reset message: a new run on a
//! warm connection (an orchestrator's retry of the same skill, paper III-D) would
//! look to the remote like more of the old one. So the first request of each run
//! carries `restart: true` (the bank's own key for "start over", which
//! `grasp-lerobot serve` and a chained bank honour by resetting the policy; other
//! servers ignore an unknown key; `restart = false` leaves it out). A connection that
//! drops is reopened and the request resent once (see [`grasp_openpi::Client`]); when
//! that fails too the call fails with [`BackendError::Dropped`] or
//! [`BackendError::Unreachable`], naming the URL.
//!
//! What is forwarded: the observation as the bank got it (`target` and every other
//! entry unchanged), without the bank's own keys, with `prompt` set to the skill's
//! instruction when the client sent none (the orchestrator sends it), and `skill` set
//! to the `policy` option when there is one. So several skills may share one `url`:
//! one multi-task policy (pi0.5, SmolVLA trained on many tasks) told each skill's
//! instruction as its `prompt`, or one worker of several policies told which by
//! `policy`.
//! What comes back: the remote's `actions` (converted to f32), its other keys as
//! extras, its `server_timing` renamed `remote_server_timing`, and a `done: true`
//! (with `done_reason`) if the remote says so (e.g. a chained bank).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::{check_keys, count, opt, seconds, Backend, BackendError, BoxFuture, Session, Step};
use crate::bounds::check_chunk;
use crate::registry::SkillSpec;
use grasp_openpi::client::{Client, ClientConfig, ClientError};
use grasp_openpi::value::{shape_text, NdArray, Value};

/// Largest reply taken from a remote (64 MiB): a chunk at the bank's bounds is at
/// most 8 MiB even in f64, so this leaves room for any extras.
pub const MAX_REMOTE_REPLY_BYTES: usize = 64 << 20;

/// Settings of one remote.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenpiConfig {
    /// `ws://host:port`.
    pub url: String,
    /// Optional API key.
    pub api_key: Option<String>,
    /// Bound on connect + metadata.
    pub connect_timeout: Duration,
    /// Bound on one call.
    pub call_timeout: Option<Duration>,
    /// Idle connections kept.
    pub pool: usize,
    /// Whether the first request of each run carries `restart: true`.
    pub restart: bool,
    /// The remote's policy to run, sent as every request's `skill` key.
    pub policy: Option<String>,
}

impl OpenpiConfig {
    /// Defaults for this URL.
    pub fn new(url: &str) -> OpenpiConfig {
        OpenpiConfig {
            url: url.to_owned(),
            api_key: None,
            connect_timeout: Duration::from_secs(5),
            call_timeout: None,
            pool: 2,
            restart: true,
            policy: None,
        }
    }

    /// Reads the options of a skill's `backend` table (module docs).
    ///
    /// # Errors
    ///
    /// [`BackendError::Config`] naming the option that is unknown, missing (`url`), of the wrong
    /// type, not a `ws://` URL, out of range or blank (`policy`).
    pub fn from_skill(skill: &SkillSpec) -> Result<OpenpiConfig, BackendError> {
        check_keys(
            skill,
            &[
                "url",
                "api_key",
                "connect_timeout_s",
                "call_timeout_s",
                "pool",
                "restart",
                "policy",
            ],
        )?;
        let url = match opt(skill, "url") {
            Some(toml::Value::String(u)) if u.starts_with("ws://") => u.clone(),
            Some(toml::Value::String(u)) => {
                return Err(BackendError::Config {
                    field: "url".into(),
                    message: format!("{u:?} must start with ws:// (wss is not supported)"),
                })
            }
            Some(v) => {
                return Err(BackendError::Config {
                    field: "url".into(),
                    message: format!("must be a string, got {v}"),
                })
            }
            None => {
                return Err(BackendError::Config {
                    field: "url".into(),
                    message: "missing (the remote policy server, e.g. ws://127.0.0.1:8001)".into(),
                })
            }
        };
        let mut c = OpenpiConfig::new(&url);
        if let Some(v) = opt(skill, "api_key") {
            c.api_key = Some(
                v.as_str()
                    .ok_or_else(|| BackendError::Config {
                        field: "api_key".into(),
                        message: "must be a string".into(),
                    })?
                    .to_owned(),
            );
        }
        if let Some(s) = seconds(skill, "connect_timeout_s")? {
            c.connect_timeout = Duration::from_secs_f64(s);
        }
        c.call_timeout = seconds(skill, "call_timeout_s")?.map(Duration::from_secs_f64);
        if let Some(n) = count(skill, "pool")? {
            c.pool = n as usize;
        }
        match opt(skill, "restart") {
            None => {}
            Some(toml::Value::Boolean(b)) => c.restart = *b,
            Some(v) => {
                return Err(BackendError::Config {
                    field: "restart".into(),
                    message: format!("must be true or false, got {v}"),
                })
            }
        }
        match opt(skill, "policy") {
            None => {}
            Some(toml::Value::String(p)) if !p.trim().is_empty() => c.policy = Some(p.clone()),
            Some(toml::Value::String(_)) => {
                return Err(BackendError::Config {
                    field: "policy".into(),
                    message: "must not be blank (the name of a policy at the remote)".into(),
                })
            }
            Some(v) => {
                return Err(BackendError::Config {
                    field: "policy".into(),
                    message: format!("must be a string, got {v}"),
                })
            }
        }
        Ok(c)
    }

    fn client_config(&self) -> ClientConfig {
        ClientConfig {
            connect_timeout: self.connect_timeout,
            call_timeout: self.call_timeout,
            api_key: self.api_key.clone(),
            max_message_bytes: Some(MAX_REMOTE_REPLY_BYTES),
            auto_reconnect: true,
        }
    }
}

/// The openpi forwarding backend (module docs).
#[derive(Debug)]
pub struct OpenpiBackend {
    config: OpenpiConfig,
    idle: Arc<Mutex<Vec<Client>>>,
}

impl OpenpiBackend {
    /// A backend for this remote (not connected until [`Backend::load`]).
    pub fn new(config: OpenpiConfig) -> OpenpiBackend {
        OpenpiBackend {
            config,
            idle: Arc::default(),
        }
    }

    async fn connect(&self) -> Result<Client, BackendError> {
        Client::connect(&self.config.url, self.config.client_config())
            .await
            .map_err(|e| unreachable(&self.config.url, e))
    }
}

fn unreachable(url: &str, e: ClientError) -> BackendError {
    BackendError::Unreachable {
        url: url.to_owned(),
        reason: match e {
            ClientError::Connect { reason, .. } => reason,
            other => other.to_string(),
        },
    }
}

impl Backend for OpenpiBackend {
    fn load(&self) -> BoxFuture<'_, Result<(), BackendError>> {
        Box::pin(async move {
            let c = self.connect().await?;
            self.idle.lock().unwrap_or_else(|p| p.into_inner()).push(c);
            Ok(())
        })
    }

    fn start<'a>(
        &'a self,
        _skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        Box::pin(async move {
            let pooled = self.idle.lock().unwrap_or_else(|p| p.into_inner()).pop();
            let client = match pooled {
                Some(c) => c,
                None => self.connect().await?,
            };
            Ok(Box::new(OpenpiSession {
                client: Some(client),
                in_flight: false,
                url: self.config.url.clone(),
                idle: self.idle.clone(),
                pool: self.config.pool,
                restart: self.config.restart,
                policy: self.config.policy.clone(),
            }) as Box<dyn Session>)
        })
    }

    fn describe(&self) -> String {
        match &self.config.policy {
            None => format!("openpi {}", self.config.url),
            Some(p) => format!("openpi {} policy {p:?}", self.config.url),
        }
    }
}

struct OpenpiSession {
    client: Option<Client>,
    /// Set while a request is out: if the bank drops the call (time limit), the
    /// connection may still deliver the stale reply, so it must not be reused.
    in_flight: bool,
    url: String,
    idle: Arc<Mutex<Vec<Client>>>,
    pool: usize,
    /// Set until the run's first request, which then carries `restart: true`.
    restart: bool,
    /// Sent as every request's `skill` key.
    policy: Option<String>,
}

impl Session for OpenpiSession {
    fn infer<'a>(&'a mut self, obs: &'a Value) -> BoxFuture<'a, Result<Step, BackendError>> {
        Box::pin(async move {
            let url = self.url.clone();
            let client = self.client.as_mut().ok_or_else(|| BackendError::Dropped {
                url: url.clone(),
                reason: "the connection of this run was abandoned".into(),
            })?;
            self.in_flight = true;
            let restart = std::mem::take(&mut self.restart);
            let r = if restart || self.policy.is_some() {
                // A clone shares the arrays' bytes: only the map is copied.
                let mut request = obs.clone();
                if let Some(p) = &self.policy {
                    request.insert("skill", Value::from(p.as_str()));
                }
                if restart {
                    request.insert("restart", Value::Bool(true));
                }
                client.infer_value(&request).await
            } else {
                client.infer_value(obs).await
            };
            self.in_flight = false;
            let reply = r.map_err(|e| match e {
                ClientError::Server(message) => BackendError::Remote {
                    url: url.clone(),
                    message,
                },
                ClientError::Connect { reason, .. } => BackendError::Dropped {
                    url: url.clone(),
                    reason,
                },
                e if e.is_disconnect() => BackendError::Dropped {
                    url: url.clone(),
                    reason: e.to_string(),
                },
                e => BackendError::Remote {
                    url: url.clone(),
                    message: e.to_string(),
                },
            })?;
            step_from_reply(reply).map_err(|message| BackendError::Remote { url, message })
        })
    }

    fn cancel(&mut self) -> BoxFuture<'_, ()> {
        if self.in_flight {
            self.client = None;
        }
        Box::pin(async {})
    }
}

impl Drop for OpenpiSession {
    fn drop(&mut self) {
        if self.in_flight {
            return;
        }
        if let Some(c) = self.client.take().filter(Client::is_connected) {
            let mut idle = self.idle.lock().unwrap_or_else(|p| p.into_inner());
            if idle.len() < self.pool {
                idle.push(c);
            }
        }
    }
}

fn step_from_reply(reply: Value) -> Result<Step, String> {
    let Value::Map(entries) = reply else {
        return Err(format!("reply is {}, not a map", reply.kind()));
    };
    let mut actions: Option<NdArray> = None;
    let mut done = false;
    let mut reason = None;
    let mut extra = Vec::new();
    for (k, v) in entries {
        let Value::Str(key) = k else { continue };
        match key.as_str() {
            "actions" => match v {
                Value::NdArray(a) => {
                    let [h, d] = *a.shape() else {
                        return Err(format!(
                            "actions have shape {}, not [horizon, dim]",
                            shape_text(a.shape())
                        ));
                    };
                    // Before converting: the remote cannot make the bank allocate more.
                    check_chunk(h, d).map_err(|e| e.to_string())?;
                    actions = Some(
                        a.to_f32_array()
                            .ok_or("actions are float16, which the bank does not convert")?,
                    );
                }
                other => return Err(format!("actions are {}, not an array", other.kind())),
            },
            "done" => done = v.as_bool().unwrap_or(false),
            "done_reason" => reason = v.as_str().map(str::to_owned),
            "server_timing" => extra.push(("remote_server_timing".to_owned(), v)),
            "skill" | "step" => {}
            _ => extra.push((key, v)),
        }
    }
    Ok(Step {
        actions: actions.ok_or("reply has no `actions`")?,
        done: done.then(|| reason.unwrap_or_else(|| "remote_done".into())),
        extra,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_openpi::value::DType;

    #[test]
    fn reply_of_a_remote() {
        let actions = NdArray::from_slice(vec![2, 3], &[0.5f64, 1.0, 1.5, 2.0, 2.5, 3.0]).unwrap();
        let reply = Value::map([
            ("actions", actions.into()),
            (
                "server_timing",
                Value::map([("infer_ms", Value::Float(3.0))]),
            ),
            (
                "policy_timing",
                Value::map([("infer_ms", Value::Float(2.0))]),
            ),
            ("skill", "other".into()),
        ]);
        let step = step_from_reply(reply).unwrap();
        assert_eq!(step.actions.dtype(), DType::F32);
        assert_eq!(
            step.actions.to_vec::<f32>().unwrap(),
            vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
        );
        assert_eq!(step.done, None);
        let keys: Vec<&str> = step.extra.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["remote_server_timing", "policy_timing"]);

        let chained = Value::map([
            ("actions", NdArray::filled_f32(1, 6, 0.0).into()),
            ("done", Value::Bool(true)),
            ("done_reason", "effects_seen".into()),
        ]);
        assert_eq!(
            step_from_reply(chained).unwrap().done.as_deref(),
            Some("effects_seen")
        );
        let flat = Value::map([(
            "actions",
            NdArray::from_slice(vec![3], &[1.0f32, 2.0, 3.0])
                .unwrap()
                .into(),
        )]);
        assert!(step_from_reply(flat)
            .unwrap_err()
            .contains("[horizon, dim]"));
        assert!(step_from_reply(Value::map([("x", Value::Nil)]))
            .unwrap_err()
            .contains("no `actions`"));
    }

    #[test]
    fn options() {
        let mut s = SkillSpec::new("a", "b");
        s.backend = crate::BackendSpec::kind("openpi").with("url", "http://x");
        assert!(OpenpiConfig::from_skill(&s)
            .unwrap_err()
            .to_string()
            .contains("ws://"));
        s.backend = crate::BackendSpec::kind("openpi")
            .with("url", "ws://127.0.0.1:1")
            .with("pool", 4);
        assert_eq!(OpenpiConfig::from_skill(&s).unwrap().pool, 4);
        assert!(OpenpiConfig::from_skill(&s).unwrap().restart);
        s.backend = crate::BackendSpec::kind("openpi")
            .with("url", "ws://127.0.0.1:1")
            .with("restart", false);
        assert!(!OpenpiConfig::from_skill(&s).unwrap().restart);
        s.backend = crate::BackendSpec::kind("openpi")
            .with("url", "ws://127.0.0.1:1")
            .with("restart", "yes");
        let e = OpenpiConfig::from_skill(&s).unwrap_err().to_string();
        assert!(e.contains("restart") && e.contains("true or false"), "{e}");
        s.backend = crate::BackendSpec::kind("openpi").with("url", "ws://127.0.0.1:1");
        assert_eq!(OpenpiConfig::from_skill(&s).unwrap().policy, None);
        s.backend = crate::BackendSpec::kind("openpi")
            .with("url", "ws://127.0.0.1:1")
            .with("policy", "pick_knife");
        assert_eq!(
            OpenpiConfig::from_skill(&s).unwrap().policy.as_deref(),
            Some("pick_knife")
        );
        for (bad, says) in [
            (toml::Value::from(" "), "must not be blank"),
            (toml::Value::from(3), "must be a string, got 3"),
        ] {
            s.backend = crate::BackendSpec::kind("openpi")
                .with("url", "ws://127.0.0.1:1")
                .with("policy", bad);
            let e = OpenpiConfig::from_skill(&s).unwrap_err().to_string();
            assert!(e.starts_with("backend.policy: ") && e.contains(says), "{e}");
        }
        s.backend = crate::BackendSpec::kind("openpi").with("uri", "ws://x");
        let e = OpenpiConfig::from_skill(&s).unwrap_err().to_string();
        assert!(e.starts_with("backend.uri: unknown option"), "{e}");
    }
}
