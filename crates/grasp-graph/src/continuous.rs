//! The continuous scene graph `G+` (paper III-B).
//!
//! Nodes persist through time by their track id. Each ordered pair of nodes owns, for
//! each of the four layers, a cell holding the *refined* state of the relation (one
//! predicate, or none) with a short history of its changes: the paper's `n x m`
//! matrix per pair, cut to the last [`GraphConfig::history_frames`] frames so that
//! memory is bounded by the window, not by the length of the stream.
//!
//! Per frame and cell the observation is one of: a predicate (the frame graph has an
//! edge in that layer), *absent* (both nodes were detected but no edge), or *unseen*
//! (a node was not detected). Then:
//!
//! * **State refinement** (theta): a state change is accepted only once the same new
//!   label (a predicate, or absent) has been observed theta times in a row. Unseen
//!   frames neither confirm nor break a run. The change takes effect at the frame
//!   that confirms it, so every query is causal.
//! * **Confidence** (paper eq. for `w_r`): the refined relation starts with the
//!   detector's score of the confirming observation; on each re-detection
//!   `w_r = w_(r-1) + sigma (tau_c - tau_r)`, with tau in seconds (the paper gives no
//!   unit; in frames a single re-detection at sigma = 0.5 would saturate w). The
//!   paper gives no rule for a relation that is not seen again yet removes relations
//!   of low confidence: here w decays by `decay_per_s` per second while the relation
//!   is not observed, is clamped to [0, 1], and the relation is removed when w drops
//!   below `remove_below`.
//! * **Nodes** not detected for `node_ttl_s` seconds are removed with their relations.
//!
//! The stored cells are a vector sorted by (subject, object, layer), walked beside the
//! frame's sorted edges, and a re-detection of a cell's relation takes an inline fast
//! path.
//!
//! A cell with no state, no candidate and no history stays so until an edge brings
//! a predicate, so only the other cells are stored: at 20 objects three of a pair's
//! four cells are such, and a frame's cost follows the relations, not `4 n (n - 1)`.

use crate::multilayer::{Edge, FrameGraph};
use grasp_core::{BBox, ClassId, Layer, NodeId, PredId, Triple, Vote};
use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};
use thin_vec::ThinVec;

/// Parameters of the continuous scene graph, with the paper's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraphConfig {
    /// State refinement window theta (paper: 3): observations in a row needed to
    /// accept a change of state.
    pub theta: u32,
    /// Confidence gain sigma on re-detection (paper: 0.5), per second since last seen.
    pub sigma: f64,
    /// Confidence lost per second while a relation is not observed (not in the paper).
    pub decay_per_s: f64,
    /// A relation whose confidence falls below this is removed (not in the paper).
    pub remove_below: f64,
    /// A node not detected for this many seconds is removed with its relations.
    pub node_ttl_s: f64,
    /// How many frames back [`ContinuousGraph::relations_of`] can look. Algorithm 1
    /// needs zeta + slack + 1 (41 with the defaults); the learner raises this to that,
    /// so the default of 11 (zeta + 1) is the paper's fixed windows alone.
    pub history_frames: u64,
}

impl Default for GraphConfig {
    fn default() -> Self {
        Self {
            theta: 3,
            sigma: 0.5,
            decay_per_s: 0.5,
            remove_below: 0.1,
            node_ttl_s: 2.0,
            history_frames: 11,
        }
    }
}

/// A persistent node of `G+`.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeState {
    /// The persistent id (the track id, or the node a re-identified track continues).
    pub id: NodeId,
    /// The majority class over the node's detections (ties: the one seen first), so
    /// that a detector's label flicker does not change the node.
    pub class: ClassId,
    /// The box of the latest detection.
    pub bbox: BBox,
    /// The box of the first detection (where the object was before anything moved
    /// it, for an object seen from the start).
    pub first_bbox: BBox,
    /// The confidence of the latest detection.
    pub score: f64,
    /// The first frame the node was seen in.
    pub first_frame: u64,
    /// The latest frame the node was seen in.
    pub last_frame: u64,
    /// The time of `last_frame`, to age the node out after `node_ttl_s`.
    pub last_t: f64,
    votes: Vote<ClassId>,
}

impl NodeState {
    fn vote(&mut self, class: ClassId) {
        self.class = self.votes.add_and_pick(class);
    }
}

/// A change of a refined relation, reported by [`ContinuousGraph::update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change {
    /// The frame at which the change was accepted (after theta frames of evidence).
    pub frame: u64,
    /// The subject of the pair.
    pub subject: NodeId,
    /// The object of the pair.
    pub object: NodeId,
    /// The layer whose state changed.
    pub layer: Layer,
    /// The refined state before, `None` when the pair had no relation in this layer.
    pub from: Option<PredId>,
    /// The refined state after, `None` when the relation ended.
    pub to: Option<PredId>,
    /// Confidence of `from` when it ended (0 when `from` is none).
    pub from_weight: f64,
}

enum Obs {
    Unseen,
    Seen(Option<PredId>, f64),
}

/// The refined state of one pair of nodes in one layer.
///
/// Only cells that can still change or answer a query are stored: a cell with no
/// state, no candidate and no history (the default one) stays so under every
/// observation but a predicate, so it is dropped, and created again from the
/// default by the edge that brings a predicate.
#[derive(Debug, Clone)]
struct Cell {
    subject: NodeId,
    object: NodeId,
    layer: Layer,
    /// The current refined state: the state of the last entry of `hist` (none when
    /// empty), kept beside it so that a frame's step reads no heap memory.
    cur: Option<PredId>,
    /// The label being counted towards a change, and how many times in a row.
    cand: Option<Option<PredId>>,
    run: u32,
    /// The confidence `w`; zero while `cur` is none.
    weight: f64,
    last_seen_t: f64,
    /// Changes of the refined state: (first frame, state). The last entry is the
    /// current state; empty means none. A `ThinVec` (one pointer, its length and
    /// capacity on the heap) rather than a `VecDeque` (four words): the frame's walk
    /// streams every cell through the cache, and the history is read only on a
    /// change, a trim or a query, so keeping its header out of the cell cuts the
    /// cell from 104 to 72 bytes.
    hist: ThinVec<(u64, Option<PredId>)>,
    /// The least horizon at which [`Cell::trim`] has something to forget (`u64::MAX`:
    /// none), so that a frame's trim is one comparison.
    trim_at: u64,
}

type Key = (NodeId, NodeId, Layer);

#[inline]
fn edge_key(e: &Edge) -> Key {
    (e.subject, e.object, e.layer)
}

impl Cell {
    fn new((subject, object, layer): Key) -> Self {
        Self {
            subject,
            object,
            layer,
            cur: None,
            cand: None,
            run: 0,
            weight: 0.0,
            last_seen_t: 0.0,
            hist: ThinVec::new(),
            trim_at: u64::MAX,
        }
    }

    #[inline]
    fn key(&self) -> Key {
        (self.subject, self.object, self.layer)
    }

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
        self.hist.push((frame, to));
        self.cur = to;
        self.trim_at = self.next_trim();
    }

    /// What `trim_at` is for the present history: the frame of the second entry (the
    /// first is forgotten once the horizon reaches it), or of a lone entry without a
    /// relation (forgotten then); never for a lone relation or no history.
    fn next_trim(&self) -> u64 {
        match self.hist.len() {
            0 => u64::MAX,
            1 if self.cur.is_some() => u64::MAX,
            1 => self.hist[0].0,
            _ => self.hist[1].0,
        }
    }

    /// Ends the current relation for low confidence (the tail of [`Cell::step`]).
    #[cold]
    fn remove(&mut self, frame: u64) -> (Option<PredId>, Option<PredId>, f64) {
        let cur = self.cur;
        self.set(frame, None);
        let w = self.weight.max(0.0);
        self.weight = 0.0;
        (cur, None, w)
    }

    /// An observation of the current state: the candidate is dropped and a relation's
    /// confidence grows with the time since it was last seen (the step's case that
    /// [`ContinuousGraph::update`] also runs inline).
    #[inline(always)]
    fn confirm(&mut self, t: f64, sigma: f64) {
        self.cand = None;
        self.run = 0;
        if self.cur.is_some() {
            self.weight = (self.weight + sigma * (t - self.last_seen_t)).min(1.0);
            self.last_seen_t = t;
        }
    }

    /// One frame of state refinement and confidence; returns `(from, to, from_weight)`
    /// when the refined state changed.
    #[inline(never)]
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
            Obs::Seen(label, _) if label == cur => self.confirm(t, cfg.sigma),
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
                if self.run >= cfg.theta.max(1) {
                    let from_w = if cur.is_some() {
                        self.weight.max(0.0)
                    } else {
                        0.0
                    };
                    self.set(frame, label);
                    self.weight = if label.is_some() {
                        score.clamp(0.0, 1.0)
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
            change = Some(self.remove(frame));
        }
        self.weight = self.weight.clamp(0.0, 1.0);
        change
    }

    /// Forgets history older than `horizon`, keeping what answers queries from there.
    #[inline(always)]
    fn trim(&mut self, horizon: u64) {
        // Nothing to forget before `trim_at` (and no heap read on the common path).
        if horizon >= self.trim_at {
            self.trim_slow(horizon);
        }
    }

    #[inline(never)]
    fn trim_slow(&mut self, horizon: u64) {
        let h = &self.hist;
        let mut k = 0;
        while h.len() - k >= 2 && h[k + 1].0 <= horizon {
            k += 1;
        }
        if h.len() - k == 1 && h[k].1.is_none() && h[k].0 <= horizon {
            k += 1;
        }
        self.hist.drain(..k);
        self.trim_at = self.next_trim();
        debug_assert_eq!(self.cur, self.hist.last().and_then(|h| h.1));
    }

    /// Whether the cell is back to the default one (no state, candidate or history;
    /// its weight is then 0 and `last_seen_t` is read only after it is set again).
    fn is_dead(&self) -> bool {
        self.hist.is_empty() && self.cand.is_none()
    }

    fn change(&self, frame: u64, from: Option<PredId>, to: Option<PredId>, w: f64) -> Change {
        Change {
            frame,
            subject: self.subject,
            object: self.object,
            layer: self.layer,
            from,
            to,
            from_weight: w,
        }
    }
}

/// The edge on the cell with key `k` when `edges[*ei]` is not (the walk's slow
/// path): the edges before `k` have no cell and go to `fresh`.
#[inline(never)]
fn edge_for(
    edges: &[Edge],
    ei: &mut usize,
    k: Key,
    fresh: &mut Vec<Edge>,
) -> Option<(PredId, f64)> {
    while let Some(e) = edges.get(*ei) {
        let ek = edge_key(e);
        if ek >= k {
            if ek == k {
                *ei += 1;
                return Some((e.predicate, e.score));
            }
            return None;
        }
        fresh.push(*e);
        *ei += 1;
    }
    None
}

/// One frame's walk over the cells: what [`ContinuousGraph::update`] steps a cell
/// with, outside its inlined common case.
struct Walk<'a> {
    frame: u64,
    t: f64,
    dt: f64,
    horizon: u64,
    cfg: GraphConfig,
    all_live: bool,
    status: StatusWalk,
    /// The frame's edges, one per key in key order, and the next one to match.
    edges: &'a [Edge],
    ei: usize,
    /// The edges met that have no cell yet.
    fresh_edges: &'a mut Vec<Edge>,
    changes: &'a mut Vec<Change>,
}

impl Walk<'_> {
    /// One frame of cell `c` (the general case): whether it stays.
    #[inline(never)]
    fn cell(&mut self, c: &mut Cell, status: &[(NodeId, bool, bool)]) -> bool {
        let frame = self.frame;
        let seen = match self.edges.get(self.ei) {
            Some(e) if (e.subject, e.object, e.layer) == (c.subject, c.object, c.layer) => {
                self.ei += 1;
                Some((e.predicate, e.score))
            }
            _ => edge_for(self.edges, &mut self.ei, c.key(), self.fresh_edges),
        };
        let (expired, present) = if self.all_live {
            (false, true)
        } else {
            self.status.pair(status, c.subject, c.object)
        };
        if expired {
            if let Some(p) = c.state() {
                self.changes.push(c.change(frame, Some(p), None, c.weight));
            }
            return false;
        }
        match seen {
            // A cell without a relation or a candidate that sees none stays as it is
            // (its weight is 0 and its run 0): only its history ages.
            None if c.cur.is_none() && c.cand.is_none() => {
                debug_assert!(c.weight == 0.0 && c.run == 0);
                c.trim(self.horizon);
            }
            _ => {
                let obs = match seen {
                    Some((p, score)) => Obs::Seen(Some(p), score),
                    None if present => Obs::Seen(None, 0.0),
                    None => Obs::Unseen,
                };
                if let Some((from, to, w)) = c.step(obs, frame, self.t, self.dt, &self.cfg) {
                    self.changes.push(c.change(frame, from, to, w));
                }
                c.trim(self.horizon);
            }
        }
        !c.is_dead()
    }

    /// The end of the common case when the confidence fell below `remove_below`: the
    /// relation ends (as in [`Cell::step`]); whether the cell stays.
    #[cold]
    fn removed(&mut self, c: &mut Cell) -> bool {
        let (from, to, w) = c.remove(self.frame);
        c.weight = c.weight.clamp(0.0, 1.0);
        self.changes.push(c.change(self.frame, from, to, w));
        c.trim(self.horizon);
        !c.is_dead()
    }
}

/// Finds the status of the pairs of the cells, in their order, in `status` (every
/// node's (id, expired, detected this frame), sorted by id).
#[derive(Default)]
struct StatusWalk {
    /// The status of the pair of the last cell: cells of one pair are adjacent.
    pair: Option<((NodeId, NodeId), (bool, bool))>,
    /// The subject's status, looked up once per run of its cells; the objects of a
    /// run ascend, so theirs is found by walking `status` forward from `next`.
    subject: Option<(NodeId, (bool, bool))>,
    next: usize,
}

impl StatusWalk {
    /// `(expired, present)` of the pair `(s, o)`: expired when either node is (a node
    /// not in `status` is), present when both were detected this frame.
    #[inline(never)]
    fn pair(&mut self, status: &[(NodeId, bool, bool)], s: NodeId, o: NodeId) -> (bool, bool) {
        if let Some((p, st)) = self.pair {
            if p == (s, o) {
                return st;
            }
        }
        let (s_expired, s_present) = match self.subject {
            Some((id, st)) if id == s => st,
            _ => {
                let i = status.partition_point(|st| st.0 < s);
                let st = match status.get(i) {
                    Some(&(id, e, p)) if id == s => (e, p),
                    _ => (true, false),
                };
                self.subject = Some((s, st));
                self.next = 0;
                st
            }
        };
        while status.get(self.next).is_some_and(|st| st.0 < o) {
            self.next += 1;
        }
        let (o_expired, o_present) = match status.get(self.next) {
            Some(&(id, e, p)) if id == o => (e, p),
            _ => (true, false),
        };
        let st = (s_expired || o_expired, s_present && o_present);
        self.pair = Some(((s, o), st));
        st
    }
}

/// `(expired, detected this frame)` of node `id` in `status` (sorted by id); a node
/// that is not there is expired.
fn status_of(status: &[(NodeId, bool, bool)], id: NodeId) -> (bool, bool) {
    match status.binary_search_by_key(&id, |st| st.0) {
        Ok(i) => (status[i].1, status[i].2),
        Err(_) => (true, false),
    }
}

/// The continuous scene graph.
///
/// The cells are one vector sorted by `(subject, object, layer)`, holding only the
/// cells that differ from the default (see `Cell`): a frame walks it once beside the
/// frame graph's edges (sorted the same way) and compacts it in place, and a cell is
/// looked up by binary search. Cells new in a frame are merged in only in the frames
/// that bring some. The nodes are hashed with Fx (ids are small integers, not input
/// an adversary picks to collide: the reader caps the detections per frame).
#[derive(Debug, Clone)]
pub struct ContinuousGraph {
    /// State refinement (theta), confidence update (sigma), decay and removal.
    pub config: GraphConfig,
    agent_classes: Vec<ClassId>,
    nodes: FxHashMap<NodeId, NodeState>,
    cells: Vec<Cell>,
    /// Scratch for [`Self::update`]: the edges with no cell yet, the cells they give,
    /// the vector merged into, and the edges sorted when a frame graph's are not.
    fresh_edges: Vec<Edge>,
    fresh: Vec<Cell>,
    spare: Vec<Cell>,
    sorted_edges: Vec<Edge>,
    /// Scratch for [`Self::update`]: every node's (id, expired, detected this frame),
    /// sorted by id, walked beside the cells' objects instead of hashing each one.
    status: Vec<(NodeId, bool, bool)>,
    frame: Option<u64>,
    t: f64,
    changes: Vec<Change>,
    /// Whether every node of every cell is in `nodes`: the last frame removed only
    /// nodes it found expired (whose cells went with them). Not so only when the
    /// ttl test is undecided (a NaN time or ttl): then no node counts as expired and
    /// yet none is kept.
    cells_have_nodes: bool,
}

impl ContinuousGraph {
    /// An empty graph.
    pub fn new(config: GraphConfig) -> Self {
        Self {
            config,
            agent_classes: Vec::new(),
            nodes: FxHashMap::default(),
            cells: Vec::new(),
            fresh_edges: Vec::new(),
            fresh: Vec::new(),
            spare: Vec::new(),
            sorted_edges: Vec::new(),
            status: Vec::new(),
            frame: None,
            t: 0.0,
            changes: Vec::new(),
            cells_have_nodes: true,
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

    /// Number of pairs of nodes whose cells are held (a pair with a relation, a
    /// candidate or history in some layer): bounded by the live nodes, not the
    /// stream length.
    pub fn cell_count(&self) -> usize {
        let mut pairs = 0;
        let mut last = None;
        for c in &self.cells {
            if last != Some((c.subject, c.object)) {
                last = Some((c.subject, c.object));
                pairs += 1;
            }
        }
        pairs
    }

    /// The cells whose subject is `subject`, sorted by object and layer.
    fn cells_of(&self, subject: NodeId) -> &[Cell] {
        let lo = self.cells.partition_point(|c| c.subject < subject);
        let hi = lo + self.cells[lo..].partition_point(|c| c.subject == subject);
        &self.cells[lo..hi]
    }

    /// Folds one frame's multi-layer graph into `G+` (the paper's update `h`) and
    /// returns the refined-state changes it caused, in `(subject, object, layer)`
    /// order.
    ///
    /// The edges should come sorted by `(subject, object, layer)` (the
    /// [`FrameGraph`] contract); when they do not, they are sorted here first
    /// (stably: of several edges on one pair and layer the last one counts).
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
        let t = g.t;

        for n in &g.nodes {
            let st = self.nodes.entry(n.id).or_insert_with(|| NodeState {
                id: n.id,
                class: n.class,
                bbox: n.bbox,
                first_bbox: n.bbox,
                score: n.score,
                first_frame: frame,
                last_frame: frame,
                last_t: t,
                votes: Vote::new(),
            });
            st.bbox = n.bbox;
            st.score = n.score;
            st.last_frame = frame;
            st.last_t = t;
            st.vote(n.class);
        }
        let ttl = cfg.node_ttl_s;
        // (expired, detected this frame) of every node, sorted by id; a node that is not
        // there is expired.
        self.status.clear();
        self.status.extend(
            self.nodes
                .values()
                .map(|n| (n.id, t - n.last_t > ttl, n.last_frame == frame)),
        );
        self.status.sort_unstable_by_key(|st| st.0);
        let horizon = frame.saturating_sub(cfg.history_frames);

        // The walk below takes one edge per key, in key order: the frame graph's
        // contract. Otherwise they are sorted (stably) and of several edges with one key
        // the last is kept.
        let edges: &[Edge] = if g.edges_sorted() {
            &g.edges
        } else {
            let sorted = &mut self.sorted_edges;
            sorted.clear();
            sorted.extend_from_slice(&g.edges);
            sorted.sort_by_key(edge_key);
            let mut n = 0;
            for i in 0..sorted.len() {
                if n > 0 && edge_key(&sorted[n - 1]) == edge_key(&sorted[i]) {
                    sorted[n - 1] = sorted[i];
                } else {
                    sorted[n] = sorted[i];
                    n += 1;
                }
            }
            sorted.truncate(n);
            sorted
        };
        let status = &self.status[..];
        self.fresh_edges.clear();
        let mut walk = Walk {
            frame,
            t,
            dt,
            horizon,
            cfg,
            // Every node detected and none expired (the common frame): then so is every
            // node of every cell, since the cells of a node go with it when it expires.
            all_live: self.cells_have_nodes && status.iter().all(|st| !st.1 && st.2),
            status: StatusWalk::default(),
            edges,
            ei: 0,
            fresh_edges: &mut self.fresh_edges,
            changes: &mut self.changes,
        };
        let (sigma, remove_below) = (cfg.sigma, cfg.remove_below);
        let all_live = walk.all_live;
        let cells = &mut self.cells[..];
        let mut ei = 0;
        // Compaction in place: the cells kept move down to `kept`, in order.
        let mut kept = 0;
        for r in 0..cells.len() {
            let c = &mut cells[r];
            // The common case, inlined: both nodes live and the edge on this cell
            // re-detects its relation. The operations of `Cell::step` and `Cell::trim`
            // on that case, in their order.
            let fast = all_live
                && match edges.get(ei) {
                    Some(e) => {
                        (e.subject, e.object, e.layer) == (c.subject, c.object, c.layer)
                            && c.cur == Some(e.predicate)
                    }
                    None => false,
                };
            let keep = if fast {
                ei += 1;
                c.confirm(t, sigma);
                if c.weight < remove_below {
                    walk.removed(c)
                } else {
                    c.weight = c.weight.clamp(0.0, 1.0);
                    c.trim(horizon);
                    true
                }
            } else if all_live
                && c.cur.is_none()
                && c.cand.is_none()
                && edges.get(ei).is_none_or(|e| edge_key(e) > c.key())
            {
                // No relation, no candidate and no edge (nor any edge before it without
                // a cell): `Walk::cell` would only age its history.
                c.trim(horizon);
                !c.is_dead()
            } else {
                walk.ei = ei;
                let keep = walk.cell(c, status);
                ei = walk.ei;
                keep
            };
            if keep {
                if kept != r {
                    cells.swap(kept, r);
                }
                kept += 1;
            }
        }
        self.cells.truncate(kept);
        let fresh_edges = walk.fresh_edges;
        fresh_edges.extend_from_slice(&edges[ei..]);

        if !fresh_edges.is_empty() {
            self.add_fresh(frame, t, dt, horizon);
        }
        let mut clean = true;
        self.nodes.retain(|_, n| {
            let keep = t - n.last_t <= ttl;
            // Removed without being expired (so its cells stay): only with a NaN.
            clean &= keep || t - n.last_t > ttl;
            keep
        });
        self.cells_have_nodes = clean;
        &self.changes
    }

    /// Cells for the edges of this frame that had none (in `fresh_edges`, sorted, one
    /// per key): each starts as the default cell and takes its first step; those that
    /// are not default after it are merged into `cells`.
    #[cold]
    fn add_fresh(&mut self, frame: u64, t: f64, dt: f64, horizon: u64) {
        let cfg = self.config;
        let status = &self.status[..];
        self.fresh.clear();
        let mut fresh_changes = false;
        for e in &self.fresh_edges {
            let (s_expired, _) = status_of(status, e.subject);
            let (o_expired, _) = status_of(status, e.object);
            if s_expired || o_expired {
                continue;
            }
            let mut c = Cell::new(edge_key(e));
            if let Some((from, to, w)) =
                c.step(Obs::Seen(Some(e.predicate), e.score), frame, t, dt, &cfg)
            {
                self.changes.push(c.change(frame, from, to, w));
                fresh_changes = true;
            }
            c.trim(horizon);
            if !c.is_dead() {
                self.fresh.push(c);
            }
        }
        if fresh_changes {
            // One change per cell at most: the keys are distinct.
            self.changes
                .sort_unstable_by_key(|c| (c.subject, c.object, c.layer));
        }
        if !self.fresh.is_empty() {
            let mut merged = std::mem::take(&mut self.spare);
            merged.clear();
            merged.reserve(self.cells.len() + self.fresh.len());
            let mut fresh = self.fresh.drain(..).peekable();
            for c in self.cells.drain(..) {
                let k = c.key();
                while let Some(f) = fresh.next_if(|f| f.key() < k) {
                    merged.push(f);
                }
                merged.push(c);
            }
            merged.extend(fresh);
            self.spare = std::mem::replace(&mut self.cells, merged);
        }
    }

    /// The refined relations of `layer` at `frame` (`Pi_(l,k)`), valid for frames
    /// within `history_frames` of the current one.
    pub fn relations(&self, layer: Layer, frame: u64) -> Vec<Triple> {
        Self::triples(&self.cells, layer, frame)
    }

    fn triples(cells: &[Cell], layer: Layer, frame: u64) -> Vec<Triple> {
        cells
            .iter()
            .filter(|c| c.layer == layer)
            .filter_map(|c| {
                c.state_at(frame).map(|predicate| Triple {
                    subject: c.subject,
                    predicate,
                    object: c.object,
                })
            })
            .collect()
    }

    /// The refined relations of `layer` at `frame` whose subject is `subject`,
    /// sorted by object id.
    pub fn relations_of(&self, subject: NodeId, layer: Layer, frame: u64) -> Vec<Triple> {
        Self::triples(self.cells_of(subject), layer, frame)
    }

    /// Whether [`relations_of`](Self::relations_of) would return any relation, without
    /// building the list.
    pub fn has_relations_of(&self, subject: NodeId, layer: Layer, frame: u64) -> bool {
        self.cells_of(subject)
            .iter()
            .any(|c| c.layer == layer && c.state_at(frame).is_some())
    }

    /// The current refined predicate and confidence of a pair in a layer.
    pub fn relation(&self, subject: NodeId, object: NodeId, layer: Layer) -> Option<(PredId, f64)> {
        let i = self
            .cells
            .binary_search_by_key(&(subject, object, layer), Cell::key)
            .ok()?;
        let c = &self.cells[i];
        c.state().map(|p| (p, c.weight))
    }
}

#[cfg(test)]
mod tests;
