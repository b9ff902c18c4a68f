//! Action extraction: Algorithm 1 of the paper (section III-C).
//!
//! For a functional relation `r_f = <s, p, o>` whose subject is an agent, the
//! preconditions `P` are the topological relations of `o` zeta frames before, the
//! effects `E` those zeta frames after that are not in `P`, and the negative effects
//! `NE = not(r)` for the `r` in `P` that no longer hold after. An action is emitted
//! when `P` and `E` are non-empty and differ.
//!
//! The paper applies the algorithm at every frame, which emits the same action many
//! times while an object is held. Two modes:
//!
//! * [`ExtractMode::Episode`] (default): one action per functional-relation episode,
//!   from the frame the refined relation appears to the frame it ends; `P` is read
//!   zeta frames before the onset and `E` zeta frames after the end. With the default
//!   [`ExtractConfig::slack`] of 30 frames these windows stretch when the held object
//!   has no topological relation at their edge: `P` is then read at the latest frame
//!   up to `slack` earlier where it has one, `E` at the first frame up to `slack`
//!   later where it has one (the emission waits for it). This departs from the
//!   paper's fixed windows; `slack = 0` gives them.
//! * [`ExtractMode::Literal`]: the algorithm as written, at every frame `k` for every
//!   functional relation in `Pi_(F,k)`, `P` at `k - zeta` and `E` at `k + zeta`;
//!   `A` is a set, so an action equal to one already emitted (same trigger, `P` and
//!   `E`) is not emitted again.
//!
//! Actions are emitted online, in order of their trigger's end, as soon as their
//! look-ahead window has passed (plus any slack spent waiting for the object to
//! settle), so a caller can act before the stream ends. The continuous graph must
//! remember zeta + slack + 1 frames for the look-back; [`Learner::new`](crate::Learner::new)
//! raises [`GraphConfig::history_frames`](grasp_graph::GraphConfig::history_frames)
//! to that.
//!
//! One reading choice: the paper's line 6 takes `NE` from the `r` in `P` not in `E`;
//! since `E` excludes `P` by construction that would negate every precondition,
//! including those that still hold. Here `NE` negates the preconditions absent from
//! the state after, which is what the paper's running example shows
//! (`not on(glass_1, table_1)`).

use grasp_core::{Layer, NodeId, PredId, Triple};
use grasp_graph::{Change, ContinuousGraph};
use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};
use std::collections::{HashSet, VecDeque};

/// How Algorithm 1 is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExtractMode {
    /// One action per functional-relation episode (default).
    #[default]
    Episode,
    /// The algorithm at every frame, with set semantics for the actions.
    Literal,
}

/// Parameters of action extraction (Algorithm 1, paper III-C). Defaults: the paper's
/// zeta of 10 frames, episode mode (one action per episode where the paper applies
/// the algorithm at every frame) and a slack of 30 frames that the paper does not
/// have (see [`slack`](Self::slack)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExtractConfig {
    /// Look-back / look-ahead window zeta, in frames (paper: 10).
    pub zeta: u64,
    /// Whether the algorithm runs once per functional-relation episode (default) or
    /// at every frame as written.
    pub mode: ExtractMode,
    /// Episode mode only, in frames; default 30, which departs from the paper: when
    /// the held object has no topological relation at the window's edge (it left the
    /// table before the grasp was confirmed, or has not settled when the window
    /// ends), look up to this many frames further out for its last state before (and
    /// first state after); the emission waits for that too. 0 keeps the paper's fixed
    /// windows. The continuous graph keeps zeta + slack + 1 frames of history for it
    /// (see [`Learner::new`](crate::Learner::new)).
    pub slack: u64,
}

impl Default for ExtractConfig {
    fn default() -> Self {
        Self {
            zeta: 10,
            mode: ExtractMode::Episode,
            slack: 30,
        }
    }
}

/// A grounded action `<r_f, P, E>` as Algorithm 1 produces it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundedAction {
    /// The functional relation that triggered it, `<agent, predicate, object>`.
    pub trigger: Triple,
    /// First frame of the trigger (episode onset; in literal mode the frame `k`).
    pub start_frame: u64,
    /// Last frame of the trigger (in literal mode equal to `start_frame`).
    pub end_frame: u64,
    /// The frame at which the action was emitted: `end_frame + zeta`, later when the
    /// object had not settled yet (up to `slack` more frames) or an earlier action
    /// was still waiting, or the last frame of the stream.
    pub emitted_frame: u64,
    /// Confidence `w` of the trigger relation in the continuous graph when it ended
    /// (in literal mode, at frame `k`).
    pub confidence: f64,
    /// Preconditions `P`, sorted.
    pub pre: Vec<Triple>,
    /// Positive effects `E \ P`, sorted: the object's topological relations at
    /// `emitted_frame` that were not preconditions.
    pub add: Vec<Triple>,
    /// Negative effects `NE`, sorted.
    pub del: Vec<Triple>,
}

#[derive(Debug, Clone)]
struct Open {
    start: u64,
    pre: Vec<Triple>,
}

#[derive(Debug, Clone)]
struct Pending {
    trigger: Triple,
    start: u64,
    end: u64,
    due: u64,
    confidence: f64,
    pre: Vec<Triple>,
}

/// The windows that gave no action (line 7 of Algorithm 1: `P` and `E` must be
/// non-empty and differ), by why; what a stream with no action had instead.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Fruitless {
    /// The held object had no topological relation before (`P` empty).
    pub no_before: u64,
    /// It had none after that was not already a precondition (`E` empty).
    pub no_change: u64,
}

/// Runs Algorithm 1 online over the changes of a [`ContinuousGraph`].
#[derive(Debug, Clone, Default)]
pub struct ActionExtractor {
    /// The window zeta, the mode and the slack it runs with.
    pub config: ExtractConfig,
    first_frame: Option<u64>,
    /// The episodes open, by trigger: hashed with Fx (small ids, looked up on every
    /// functional change; `finish` sorts them, so the hash order shows nowhere).
    open: FxHashMap<(NodeId, PredId, NodeId), Open>,
    pending: VecDeque<Pending>,
    /// Literal mode: the actions already emitted (Algorithm 1's set `A`).
    emitted: HashSet<(Triple, Vec<Triple>, Vec<Triple>)>,
    fruitless: Fruitless,
}

impl ActionExtractor {
    /// An extractor with nothing open or pending. Its graph must keep at least
    /// `zeta + slack + 1` frames of history.
    pub fn new(config: ExtractConfig) -> Self {
        Self {
            config,
            ..Default::default()
        }
    }

    /// The frame `zeta` before `frame`, not before the stream's first frame.
    fn back(&self, frame: u64) -> u64 {
        frame
            .saturating_sub(self.config.zeta)
            .max(self.first_frame.unwrap_or(0))
    }

    /// `P` of an episode: the topological relations of `o` at `frame`, or, when it
    /// has none there, at the latest frame up to `slack` earlier where it has some.
    ///
    /// When the window reaches back to the stream's first frame (an action that
    /// starts within zeta frames of the start) and `o` has no refined relation there
    /// yet (state refinement needs theta frames), `P` is its first refined state
    /// before the `onset`: the window looks only as far back as the stream goes,
    /// and the action is kept rather than dropped for want of a `P`.
    fn before(&self, g: &ContinuousGraph, o: NodeId, frame: u64, onset: u64) -> Vec<Triple> {
        let first = self.first_frame.unwrap_or(0);
        if frame == first {
            return (first..=onset)
                .map(|f| Self::topo(g, o, f))
                .find(|r| !r.is_empty())
                .unwrap_or_default();
        }
        let slack = if self.config.mode == ExtractMode::Episode {
            self.config.slack
        } else {
            0
        };
        let mut f = frame;
        loop {
            let r = Self::topo(g, o, f);
            if !r.is_empty() || f == first || frame - f >= slack {
                return r;
            }
            f -= 1;
        }
    }

    /// Topological relations of `o` at `frame`.
    fn topo(g: &ContinuousGraph, o: NodeId, frame: u64) -> Vec<Triple> {
        g.relations_of(o, Layer::Topological, frame)
    }

    /// Call after each [`ContinuousGraph::update`] with the changes it returned;
    /// pushes the actions whose look-ahead window has passed onto `out`.
    pub fn step(&mut self, g: &ContinuousGraph, changes: &[Change], out: &mut Vec<GroundedAction>) {
        let Some(now) = g.frame() else { return };
        self.first_frame.get_or_insert(now);
        let zeta = self.config.zeta;
        match self.config.mode {
            ExtractMode::Episode => {
                for c in changes.iter().filter(|c| c.layer == Layer::Functional) {
                    if let Some(p) = c.from {
                        if let Some(open) = self.open.remove(&(c.subject, p, c.object)) {
                            self.pending.push_back(Pending {
                                trigger: Triple {
                                    subject: c.subject,
                                    predicate: p,
                                    object: c.object,
                                },
                                start: open.start,
                                end: c.frame,
                                due: c.frame + zeta,
                                confidence: c.from_weight,
                                pre: open.pre,
                            });
                        }
                    }
                    if let Some(p) = c.to {
                        if g.is_agent(c.subject) {
                            let pre = self.before(g, c.object, self.back(c.frame), c.frame);
                            self.open.insert(
                                (c.subject, p, c.object),
                                Open {
                                    start: c.frame,
                                    pre,
                                },
                            );
                        }
                    }
                }
            }
            ExtractMode::Literal => {
                let back = self.back(now);
                for rf in g.relations(Layer::Functional, now) {
                    if g.is_agent(rf.subject) {
                        let confidence = g
                            .relation(rf.subject, rf.object, Layer::Functional)
                            .map_or(0.0, |r| r.1);
                        self.pending.push_back(Pending {
                            trigger: rf,
                            start: now,
                            end: now,
                            due: now + zeta,
                            confidence,
                            pre: Self::topo(g, rf.object, back),
                        });
                    }
                }
            }
        }
        // Emit in order; an episode whose object has not settled yet (no
        // topological relation at the window's end) waits up to `slack` frames.
        let slack = if self.config.mode == ExtractMode::Episode {
            self.config.slack
        } else {
            0
        };
        while self.pending.front().is_some_and(|p| p.due <= now) {
            let p = self.pending.front().unwrap();
            let at = if now > p.due { now } else { p.due };
            // (asked without building the list: an episode can wait up to `slack` frames)
            if !g.has_relations_of(p.trigger.object, Layer::Topological, at)
                && now < p.due + slack
                && g.node(p.trigger.object).is_some()
            {
                break;
            }
            let after = Self::topo(g, p.trigger.object, at);
            let p = self.pending.pop_front().unwrap();
            self.emit(p, after, now, out);
        }
    }

    /// Lines 4-8 of Algorithm 1: effects from the state after, then the test.
    fn emit(&mut self, p: Pending, after: Vec<Triple>, now: u64, out: &mut Vec<GroundedAction>) {
        let add: Vec<Triple> = after
            .iter()
            .filter(|r| !p.pre.contains(r))
            .copied()
            .collect();
        if p.pre.is_empty() {
            self.fruitless.no_before += 1;
            return;
        }
        if add.is_empty() || add == p.pre {
            self.fruitless.no_change += 1;
            return;
        }
        let del: Vec<Triple> = p
            .pre
            .iter()
            .filter(|r| !after.contains(r))
            .copied()
            .collect();
        if self.config.mode == ExtractMode::Literal
            && !self.emitted.insert((p.trigger, p.pre.clone(), add.clone()))
        {
            return;
        }
        out.push(GroundedAction {
            trigger: p.trigger,
            start_frame: p.start,
            end_frame: p.end,
            emitted_frame: now,
            confidence: p.confidence,
            pre: p.pre,
            add,
            del,
        });
    }

    /// At the end of the stream: episodes still open end at the last frame, and
    /// pending windows are cut short; their effects are read at the last frame.
    pub fn finish(&mut self, g: &ContinuousGraph, out: &mut Vec<GroundedAction>) {
        let Some(now) = g.frame() else { return };
        let mut open: Vec<_> = self.open.drain().collect();
        open.sort_by_key(|((s, p, o), e)| (e.start, *s, *p, *o));
        for ((s, p, o), e) in open {
            let confidence = g.relation(s, o, Layer::Functional).map_or(0.0, |r| r.1);
            self.pending.push_back(Pending {
                trigger: Triple {
                    subject: s,
                    predicate: p,
                    object: o,
                },
                start: e.start,
                end: now,
                due: now,
                confidence,
                pre: e.pre,
            });
        }
        while let Some(p) = self.pending.pop_front() {
            let after = Self::topo(g, p.trigger.object, now);
            self.emit(p, after, now, out);
        }
    }

    /// The windows so far that gave no action, by why.
    pub fn fruitless(&self) -> Fruitless {
        self.fruitless
    }

    /// Episodes open and windows pending: bounded by the live functional relations.
    pub fn in_flight(&self) -> usize {
        self.open.len() + self.pending.len()
    }
}

#[cfg(test)]
mod tests;
