//! The continuous graph as it was before cells became sparse (commit d0a0e27), kept
//! verbatim as the reference the differential test runs the new one against. Only
//! `NodeState`, `Change` and `GraphConfig` are shared with it.

#![allow(dead_code)]

use super::super::{Change, GraphConfig, NodeState};
use crate::multilayer::FrameGraph;
use grasp_core::{ClassId, Layer, NodeId, PredId, Triple, Vote};
use rustc_hash::FxHashMap;
use std::collections::VecDeque;

enum Obs {
    Unseen,
    Seen(Option<PredId>, f64),
}

#[derive(Debug, Clone, Default)]
struct Cell {
    /// The current refined state: the state of the last entry of `hist` (none when
    /// empty), kept beside it so that a frame's step reads no heap memory.
    cur: Option<PredId>,
    /// Changes of the refined state: (first frame, state). The last entry is the
    /// current state; empty means none.
    hist: VecDeque<(u64, Option<PredId>)>,
    weight: f64,
    last_seen_t: f64,
    cand: Option<Option<PredId>>,
    run: u32,
    cand_score: f64,
}

impl Cell {
    #[inline]
    fn state(&self) -> Option<PredId> {
        self.cur
    }

    fn state_at(&self, frame: u64) -> Option<PredId> {
        self.hist
            .iter()
            .rev()
            .find(|h| h.0 <= frame)
            .and_then(|h| h.1)
    }

    fn set(&mut self, frame: u64, to: Option<PredId>) {
        self.hist.push_back((frame, to));
        self.cur = to;
    }

    /// One frame of state refinement and confidence; returns `(from, to, from_weight)`
    /// when the refined state changed.
    #[inline]
    fn step(
        &mut self,
        obs: Obs,
        frame: u64,
        t: f64,
        dt: f64,
        cfg: &GraphConfig,
    ) -> Option<(Option<PredId>, Option<PredId>, f64)> {
        let cur = self.state();
        let mut change = None;
        match obs {
            Obs::Unseen => {
                if cur.is_some() {
                    self.weight -= cfg.decay_per_s * dt;
                }
            }
            Obs::Seen(label, _) if label == cur => {
                self.cand = None;
                self.run = 0;
                if cur.is_some() {
                    self.weight = (self.weight + cfg.sigma * (t - self.last_seen_t)).min(1.0);
                    self.last_seen_t = t;
                }
            }
            Obs::Seen(label, score) => {
                if cur.is_some() {
                    self.weight -= cfg.decay_per_s * dt;
                }
                if self.cand == Some(label) {
                    self.run += 1;
                } else {
                    self.cand = Some(label);
                    self.run = 1;
                }
                self.cand_score = score;
                if self.run >= cfg.theta.max(1) {
                    let from_w = if cur.is_some() {
                        self.weight.max(0.0)
                    } else {
                        0.0
                    };
                    self.set(frame, label);
                    self.weight = if label.is_some() {
                        self.cand_score.clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    self.last_seen_t = t;
                    self.cand = None;
                    self.run = 0;
                    change = Some((cur, label, from_w));
                }
            }
        }
        if change.is_none() && cur.is_some() && self.weight < cfg.remove_below {
            self.set(frame, None);
            let w = self.weight.max(0.0);
            self.weight = 0.0;
            change = Some((cur, None, w));
        }
        self.weight = self.weight.clamp(0.0, 1.0);
        change
    }

    /// Forgets history older than `horizon`, keeping what answers queries from there.
    #[inline]
    fn trim(&mut self, horizon: u64) {
        // One entry holding a relation answers every query: nothing to forget (and no
        // heap read on the common path).
        if self.hist.is_empty() || (self.hist.len() == 1 && self.cur.is_some()) {
            return;
        }
        while self.hist.len() >= 2 && self.hist[1].0 <= horizon {
            self.hist.pop_front();
        }
        if self.hist.len() == 1 && self.hist[0].1.is_none() && self.hist[0].0 <= horizon {
            self.hist.pop_front();
        }
        debug_assert_eq!(self.cur, self.hist.back().and_then(|h| h.1));
    }

    fn is_dead(&self) -> bool {
        self.hist.is_empty() && self.cand.is_none()
    }
}

/// The four layer cells of one ordered pair of nodes.
#[derive(Debug, Clone)]
struct Pair {
    key: (NodeId, NodeId),
    cells: [Cell; 4],
}

impl Pair {
    fn new(key: (NodeId, NodeId)) -> Self {
        Self {
            key,
            cells: Default::default(),
        }
    }
}

/// The continuous scene graph.
///
/// The pair cells are one vector sorted by `(subject, object)`: a frame walks it once
/// beside the frame graph's edges (sorted the same way) and compacts it in place, and
/// a pair is looked up by binary search. New pairs are merged in only in the frames
/// that bring some; the nodes are hashed with Fx (ids are small integers, not input
/// an adversary picks to collide: the reader caps the detections per frame).
#[derive(Debug, Clone)]
pub struct ContinuousGraph {
    /// State refinement (theta), confidence update (sigma), decay and removal.
    pub config: GraphConfig,
    agent_classes: Vec<ClassId>,
    nodes: FxHashMap<NodeId, NodeState>,
    pairs: Vec<Pair>,
    /// Scratch for [`Self::insert_pairs`]: the new keys, and the vector merged into.
    new_keys: Vec<(NodeId, NodeId)>,
    spare: Vec<Pair>,
    /// Scratch for [`Self::update`]: every node's (id, expired, detected this frame),
    /// sorted by id, walked beside the pairs' objects instead of hashing each one.
    status: Vec<(NodeId, bool, bool)>,
    frame: Option<u64>,
    t: f64,
    changes: Vec<Change>,
}

impl ContinuousGraph {
    /// An empty graph.
    pub fn new(config: GraphConfig) -> Self {
        Self {
            config,
            agent_classes: Vec::new(),
            nodes: FxHashMap::default(),
            pairs: Vec::new(),
            new_keys: Vec::new(),
            spare: Vec::new(),
            status: Vec::new(),
            frame: None,
            t: 0.0,
            changes: Vec::new(),
        }
    }

    /// Classes whose nodes are agents (paper III-C: person; here also hand).
    pub fn set_agent_classes(&mut self, classes: Vec<ClassId>) {
        self.agent_classes = classes;
    }

    /// Whether node `id` is of an agent class (its functional relations trigger actions).
    pub fn is_agent(&self, id: NodeId) -> bool {
        self.nodes
            .get(&id)
            .is_some_and(|n| self.agent_classes.contains(&n.class))
    }

    /// The current frame (the last one given to [`update`](Self::update)).
    pub fn frame(&self) -> Option<u64> {
        self.frame
    }

    /// The time of the current frame, in seconds.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Node `id`, while it persists.
    pub fn node(&self, id: NodeId) -> Option<&NodeState> {
        self.nodes.get(&id)
    }

    /// Every persistent node, in no particular order.
    pub fn nodes(&self) -> impl Iterator<Item = &NodeState> {
        self.nodes.values()
    }

    /// Number of pair cells held: bounded by the live nodes, not the stream length.
    pub fn cell_count(&self) -> usize {
        self.pairs.len()
    }

    /// Adds an empty pair for every edge whose pair has none yet, keeping `pairs`
    /// sorted. Edges come sorted by pair (the frame graph's contract), so one walk
    /// finds the new keys; they are sorted again anyway, so that unsorted edges still
    /// give one pair per key.
    fn insert_pairs(&mut self, edges: &[crate::multilayer::Edge]) {
        self.new_keys.clear();
        let mut i = 0;
        let mut last = None;
        for e in edges {
            let k = (e.subject, e.object);
            if last == Some(k) {
                continue;
            }
            last = Some(k);
            while i < self.pairs.len() && self.pairs[i].key < k {
                i += 1;
            }
            if self.pairs.get(i).is_some_and(|p| p.key == k) {
                continue;
            }
            self.new_keys.push(k);
        }
        if self.new_keys.is_empty() {
            return;
        }
        self.new_keys.sort_unstable();
        self.new_keys.dedup();
        let mut merged = std::mem::take(&mut self.spare);
        merged.clear();
        merged.reserve(self.pairs.len() + self.new_keys.len());
        let mut new = self.new_keys.iter().copied().peekable();
        for p in self.pairs.drain(..) {
            while let Some(k) = new.next_if(|&k| k <= p.key) {
                if k != p.key {
                    merged.push(Pair::new(k));
                }
            }
            merged.push(p);
        }
        merged.extend(new.map(Pair::new));
        self.spare = std::mem::replace(&mut self.pairs, merged);
    }

    /// The pairs whose subject is `subject`.
    fn pairs_of(&self, subject: NodeId) -> &[Pair] {
        let lo = self.pairs.partition_point(|p| p.key.0 < subject);
        let hi = lo + self.pairs[lo..].partition_point(|p| p.key.0 == subject);
        &self.pairs[lo..hi]
    }

    /// Folds one frame's multi-layer graph into `G+` (the paper's update `h`) and
    /// returns the refined-state changes it caused, in `(subject, object, layer)`
    /// order.
    pub fn update(&mut self, g: &FrameGraph) -> &[Change] {
        let frame = g.index;
        let dt = if self.frame.is_some() {
            (g.t - self.t).max(0.0)
        } else {
            0.0
        };
        self.frame = Some(frame);
        self.t = g.t;
        self.changes.clear();
        let cfg = self.config;

        for n in &g.nodes {
            let st = self.nodes.entry(n.id).or_insert_with(|| NodeState {
                id: n.id,
                class: n.class,
                bbox: n.bbox,
                first_bbox: n.bbox,
                score: n.score,
                first_frame: frame,
                last_frame: frame,
                last_t: g.t,
                votes: Vote::new(),
            });
            st.bbox = n.bbox;
            st.score = n.score;
            st.last_frame = frame;
            st.last_t = g.t;
            st.vote(n.class);
        }
        self.insert_pairs(&g.edges);
        let ttl = cfg.node_ttl_s;
        // (expired, detected this frame) of every node, sorted by id; a node that is not
        // there is expired.
        self.status.clear();
        self.status.extend(
            self.nodes
                .values()
                .map(|n| (n.id, g.t - n.last_t > ttl, n.last_frame == frame)),
        );
        self.status.sort_unstable_by_key(|st| st.0);
        let status = &self.status[..];
        let horizon = frame.saturating_sub(cfg.history_frames);

        let changes = &mut self.changes;
        let mut edges = g.edges.iter().peekable();
        // The subject's status, looked up once per run of its pairs; the objects of a run
        // ascend, so theirs is found by walking `status` forward from `next`.
        let mut subject: Option<(NodeId, (bool, bool))> = None;
        let mut next = 0;
        self.pairs.retain_mut(|pair| {
            let (s, o) = pair.key;
            let cells = &mut pair.cells;
            let (s_expired, s_present) = match subject {
                Some((id, st)) if id == s => st,
                _ => {
                    let i = status.partition_point(|st| st.0 < s);
                    let st = match status.get(i) {
                        Some(&(id, e, p)) if id == s => (e, p),
                        _ => (true, false),
                    };
                    subject = Some((s, st));
                    next = 0;
                    st
                }
            };
            while status.get(next).is_some_and(|st| st.0 < o) {
                next += 1;
            }
            let (o_expired, o_present) = match status.get(next) {
                Some(&(id, e, p)) if id == o => (e, p),
                _ => (true, false),
            };
            if s_expired || o_expired {
                for l in Layer::ALL {
                    let c = &cells[l.index()];
                    if let Some(p) = c.state() {
                        changes.push(Change {
                            frame,
                            subject: s,
                            object: o,
                            layer: l,
                            from: Some(p),
                            to: None,
                            from_weight: c.weight,
                        });
                    }
                }
                return false;
            }
            let present = s_present && o_present;
            let mut seen: [Option<(PredId, f64)>; 4] = [None; 4];
            while let Some(e) = edges.next_if(|e| (e.subject, e.object) <= (s, o)) {
                if (e.subject, e.object) == (s, o) {
                    seen[e.layer.index()] = Some((e.predicate, e.score));
                }
            }
            for l in Layer::ALL {
                let obs = match seen[l.index()] {
                    Some((p, score)) => Obs::Seen(Some(p), score),
                    None if present => Obs::Seen(None, 0.0),
                    None => Obs::Unseen,
                };
                let c = &mut cells[l.index()];
                if let Some((from, to, from_weight)) = c.step(obs, frame, g.t, dt, &cfg) {
                    changes.push(Change {
                        frame,
                        subject: s,
                        object: o,
                        layer: l,
                        from,
                        to,
                        from_weight,
                    });
                }
                c.trim(horizon);
            }
            !cells.iter().all(Cell::is_dead)
        });
        self.nodes.retain(|_, n| g.t - n.last_t <= ttl);
        &self.changes
    }

    /// The refined relations of `layer` at `frame` (`Pi_(l,k)`), valid for frames
    /// within `history_frames` of the current one.
    pub fn relations(&self, layer: Layer, frame: u64) -> Vec<Triple> {
        Self::triples(&self.pairs, layer, frame)
    }

    fn triples(pairs: &[Pair], layer: Layer, frame: u64) -> Vec<Triple> {
        pairs
            .iter()
            .filter_map(|p| {
                p.cells[layer.index()]
                    .state_at(frame)
                    .map(|predicate| Triple {
                        subject: p.key.0,
                        predicate,
                        object: p.key.1,
                    })
            })
            .collect()
    }

    /// The refined relations of `layer` at `frame` whose subject is `subject`,
    /// sorted by object id.
    pub fn relations_of(&self, subject: NodeId, layer: Layer, frame: u64) -> Vec<Triple> {
        Self::triples(self.pairs_of(subject), layer, frame)
    }

    /// Whether [`relations_of`](Self::relations_of) would return any relation, without
    /// building the list.
    pub fn has_relations_of(&self, subject: NodeId, layer: Layer, frame: u64) -> bool {
        self.pairs_of(subject)
            .iter()
            .any(|p| p.cells[layer.index()].state_at(frame).is_some())
    }

    /// The current refined predicate and confidence of a pair in a layer.
    pub fn relation(&self, subject: NodeId, object: NodeId, layer: Layer) -> Option<(PredId, f64)> {
        let i = self
            .pairs
            .binary_search_by_key(&(subject, object), |p| p.key)
            .ok()?;
        let c = &self.pairs[i].cells[layer.index()];
        c.state().map(|p| (p, c.weight))
    }
}
