//! The per-frame multi-layer scene graph (paper III-A, `G' = {V, E, L}`).
//!
//! A relation's predicate distribution is columnar (`RelScores::Dist`: the scores
//! contiguous, the predicates implied by position in a shared list). The builder makes,
//! once per (class pair, list), a plan of each position's layer, and per pair one SIMD
//! pass (`simd.rs`) marks the scores that reach the threshold; only those can win a layer.
//! A test compares it with the plain per-layer argmax on ties, NaN, infinities,
//! duplicates and mixed lists.

mod simd;

use grasp_core::{BBox, ClassId, Dist, Frame, Layer, LayerTable, NodeId, PredId, RelScores, Vocab};
use serde::{Deserialize, Serialize};
use simd::Kernel;
use std::sync::Arc;

/// A node `v = (b, c, w, i)`: box, class, confidence and persistent id.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    /// The persistent id `i`.
    pub id: NodeId,
    /// The class `c`.
    pub class: ClassId,
    /// The box `b`.
    pub bbox: BBox,
    /// The confidence `w`.
    pub score: f64,
}

/// An edge `e = (u, v, l, c, w)`: subject, object, layer, predicate and confidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// The subject node `u`.
    pub subject: NodeId,
    /// The object node `v`.
    pub object: NodeId,
    /// The layer `l`.
    pub layer: Layer,
    /// The predicate `c`, the argmax inside the layer.
    pub predicate: PredId,
    /// The confidence `w` of the predicate.
    pub score: f64,
}

/// The multi-layer scene graph of one frame. Edges are sorted by
/// `(subject, object, layer)` with at most one edge per key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameGraph {
    /// The frame number.
    pub index: u64,
    /// The frame time in seconds.
    pub t: f64,
    /// The nodes, one per tracked detection.
    pub nodes: Vec<Node>,
    /// The edges, at most one per pair and layer.
    pub edges: Vec<Edge>,
}

impl FrameGraph {
    /// Whether the edges keep the contract: keys `(subject, object, layer)` strictly
    /// ascending (sorted, one edge per key). Compared field by field: the subject and
    /// object mostly decide, so the branches predict well.
    pub fn edges_sorted(&self) -> bool {
        let Some(first) = self.edges.first() else {
            return true;
        };
        let (mut s, mut o, mut l) = (first.subject, first.object, first.layer);
        for e in &self.edges[1..] {
            if e.subject != s {
                if e.subject < s {
                    return false;
                }
            } else if e.object != o {
                if e.object < o {
                    return false;
                }
            } else if e.layer <= l {
                return false;
            }
            (s, o, l) = (e.subject, e.object, e.layer);
        }
        true
    }
}

/// Parameters of the per-frame graph.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MultiLayerConfig {
    /// An edge is kept when the winning predicate of its layer scores at least this.
    pub rel_threshold: f64,
}

impl Default for MultiLayerConfig {
    fn default() -> Self {
        Self { rel_threshold: 0.1 }
    }
}

/// Builds [`FrameGraph`]s, caching the layer of each `(class, predicate, class)`.
#[derive(Debug, Clone)]
pub struct MultiLayerBuilder {
    /// The relation threshold.
    pub config: MultiLayerConfig,
    table: LayerTable,
    /// `cache[s][o]`: the layer codes and the argmax plans of the class pair `(s, o)`.
    /// Plain indexing, no hashing: the argmax over a full distribution is the hot
    /// loop of the frame graph.
    cache: Vec<Vec<Row>>,
    /// The threshold bits of a distribution of over 64 predicates, and'ed with its
    /// plan's `any` ([`simd::ge_word`] on each 64).
    bits: Vec<u64>,
    /// The variant of the threshold pass this CPU runs.
    kernel: Kernel,
}

/// The cache's code of a triplet the layer table drops (layers are 0 to 3).
const NO_LAYER: u8 = 4;

fn layer_from(code: u8) -> Option<Layer> {
    Layer::ALL.get(code as usize).copied()
}

/// What the builder knows of one class pair `(s, o)`.
#[derive(Debug, Clone, Default)]
struct Row {
    /// `codes[p]`: the layer of predicate `p` between the two classes ([`NO_LAYER`]
    /// when the table drops it), filled for every predicate of the vocabulary the
    /// first time the pair is seen and again when the vocabulary grows.
    codes: Vec<u8>,
    /// The plans of the predicate lists the pair's distributions came with, the most
    /// recently made first, at most [`Row::PLANS`].
    plans: Vec<Plan>,
}

/// The layers of one predicate list between one class pair, made once for the list
/// so that a distribution's argmax is a pass over its scores.
#[derive(Debug, Clone)]
struct Plan {
    /// The list (its allocation is the key: a stream shares one list).
    preds: Arc<[PredId]>,
    /// `codes[i]`: the layer code of position `i`.
    codes: Vec<u8>,
    /// Word `w` of the bit set of the positions that have a layer.
    any: Vec<u64>,
    /// The first position of each layer, `usize::MAX` for a layer without one.
    first: [usize; 4],
}

impl Row {
    /// Plans kept per class pair: one per list a stream uses, which is one or two.
    const PLANS: usize = 8;

    /// The plan of `preds`, made when new. The codes must cover `preds`.
    #[inline]
    fn plan(&mut self, preds: &Arc<[PredId]>) -> &Plan {
        if !self
            .plans
            .first()
            .is_some_and(|p| Arc::ptr_eq(&p.preds, preds))
        {
            self.find_plan(preds);
        }
        &self.plans[0]
    }

    /// Moves the plan of `preds` to the front, made when new.
    #[cold]
    fn find_plan(&mut self, preds: &Arc<[PredId]>) {
        if let Some(i) = self.plans.iter().position(|p| Arc::ptr_eq(&p.preds, preds)) {
            self.plans[..=i].rotate_right(1);
            return;
        }
        // The same list in another allocation: adopt it, so that the next look-up
        // by address finds it.
        if let Some(i) = self.plans.iter().position(|p| *p.preds == **preds) {
            self.plans[i].preds = preds.clone();
            self.plans[..=i].rotate_right(1);
            return;
        }
        let mut codes = Vec::with_capacity(preds.len());
        let mut any = vec![0u64; preds.len().div_ceil(64)];
        let mut first = [usize::MAX; 4];
        for (i, &p) in preds.iter().enumerate() {
            let code = self.codes[p as usize];
            codes.push(code);
            if code < NO_LAYER {
                any[i / 64] |= 1 << (i % 64);
                let f = &mut first[usize::from(code)];
                *f = (*f).min(i);
            }
        }
        if self.plans.len() == Self::PLANS {
            self.plans.pop();
        }
        self.plans.insert(
            0,
            Plan {
                preds: preds.clone(),
                codes,
                any,
                first,
            },
        );
    }
}

/// The row of the class pair `(s, o)`, its codes covering the vocabulary.
#[inline]
fn row_for<'c>(
    cache: &'c mut Vec<Vec<Row>>,
    table: &LayerTable,
    vocab: &Vocab,
    s: ClassId,
    o: ClassId,
) -> &'c mut Row {
    let (si, oi) = (s as usize, o as usize);
    let n = vocab.predicates.len();
    let ready = cache
        .get(si)
        .and_then(|r| r.get(oi))
        .is_some_and(|row| row.codes.len() >= n);
    if !ready {
        fill_row(cache, table, vocab, s, o);
    }
    &mut cache[si][oi]
}

/// Makes the row of `(s, o)` and fills its codes up to the vocabulary.
#[cold]
fn fill_row(cache: &mut Vec<Vec<Row>>, table: &LayerTable, vocab: &Vocab, s: ClassId, o: ClassId) {
    let (si, oi) = (s as usize, o as usize);
    if cache.len() <= si {
        cache.resize_with(si + 1, Vec::new);
    }
    if cache[si].len() <= oi {
        cache[si].resize_with(oi + 1, Row::default);
    }
    let row = &mut cache[si][oi];
    for p in row.codes.len()..vocab.predicates.len() {
        let code = table
            .layer_of(
                vocab.class_name(s),
                vocab.predicate_name(p as PredId),
                vocab.class_name(o),
            )
            .map_or(NO_LAYER, |l| l.index() as u8);
        row.codes.push(code);
    }
}

/// The exact per-layer argmax of a distribution, one pair at a time: per layer the
/// first score, replaced by each later one that is greater. So ties go to the first,
/// a NaN never wins but one that comes first in its layer stays (and then fails the
/// threshold), and minus infinity counts as a score.
fn argmax_exact(d: &Dist, codes: &[u8], best: &mut [Option<(PredId, f64)>; 4]) {
    for (p, score) in d.iter() {
        let code = usize::from(codes[p as usize]);
        if code < 4 {
            let b = &mut best[code];
            if b.is_none_or(|(_, s)| score > s) {
                *b = Some((p, score));
            }
        }
    }
}

/// Pushes the edges of the per-layer winners that reach the threshold, the same as
/// [`argmax_exact`] followed by the threshold test: a layer's winner reaches the
/// threshold only if one of the layer's scores does, and then it is the first of the
/// greatest among those (the positions `set` marks); a NaN first in its layer keeps
/// the layer empty, as there. `set` must be the threshold bits of `scores` and'ed
/// with `plan.any`, `scores` as long as `plan`'s list.
#[inline(always)]
fn push_planned(
    plan: &Plan,
    scores: &[f64],
    set: &[u64],
    (subject, object): (NodeId, NodeId),
    edges: &mut Vec<Edge>,
) {
    let mut top = [(0usize, 0.0f64); 4];
    let mut seen = 0u32;
    for (w, &set) in set.iter().enumerate() {
        let mut set = set;
        while set != 0 {
            let i = w * 64 + set.trailing_zeros() as usize;
            set &= set - 1;
            let l = usize::from(plan.codes[i] & 3);
            let s = scores[i];
            // The positions come in order: a later one wins only when greater.
            if seen & (1 << l) == 0 || s > top[l].1 {
                top[l] = (i, s);
                seen |= 1 << l;
            }
        }
    }
    // In layer order, as the edges of a relation go.
    while seen != 0 {
        let l = seen.trailing_zeros() as usize & 3;
        seen &= seen - 1;
        if !scores[plan.first[l]].is_nan() {
            let (i, score) = top[l];
            edges.push(Edge {
                subject,
                object,
                layer: Layer::ALL[l],
                predicate: plan.preds[i],
                score,
            });
        }
    }
}

impl MultiLayerBuilder {
    /// A builder that assigns layers with `table`.
    pub fn new(config: MultiLayerConfig, table: LayerTable) -> Self {
        Self {
            config,
            table,
            cache: Vec::new(),
            bits: Vec::new(),
            kernel: Kernel::detect(),
        }
    }

    /// The multi-layer graph of `frame`, whose objects must all carry ids.
    ///
    /// For a full distribution the argmax is taken inside each layer's subset of
    /// predicates (paper III-A); a single predicate goes to its given layer or the
    /// table's. Several relations on one pair and layer keep the best score.
    pub fn build(&mut self, frame: &Frame, vocab: &Vocab, out: &mut FrameGraph) {
        out.index = frame.index;
        out.t = frame.t;
        out.nodes.clear();
        out.edges.clear();
        for o in &frame.objects {
            out.nodes.push(Node {
                id: o.id.expect("FrameGraph::build needs tracked objects"),
                class: o.class,
                bbox: o.bbox,
                score: o.score,
            });
        }
        let kernel = self.kernel;
        kernel.relations(self, frame, vocab, out);
        // One edge per (subject, object, layer): the best-scored, ties to the first.
        // Relations in pair order with one per pair (the usual frame) give the edges
        // sorted already, each key once: then there is nothing to do.
        if out.edges_sorted() {
            return;
        }
        out.edges.sort_by(|a, b| {
            (a.subject, a.object, a.layer)
                .cmp(&(b.subject, b.object, b.layer))
                .then(b.score.total_cmp(&a.score))
        });
        out.edges.dedup_by_key(|e| (e.subject, e.object, e.layer));
    }

    /// The edges of the frame's relations, unsorted, `ge_word` the threshold pass of
    /// up to 64 scores ([`simd::ge_word`]); [`Kernel::relations`] runs it.
    #[inline(always)]
    fn relations(
        &mut self,
        frame: &Frame,
        vocab: &Vocab,
        out: &mut FrameGraph,
        ge_word: impl Fn(&[f64], f64) -> u64,
    ) {
        let thr = self.config.rel_threshold;
        let rels = &frame.relations[..];
        // Prefetching pays only when the frame's scores do not stay in the caches
        // (2,048 relations of 38 scores are 0.6 MB).
        let ahead = rels.len() >= 2048;
        for (k, r) in rels.iter().enumerate() {
            if ahead {
                if let Some(RelScores::Dist(d)) =
                    rels.get(k + simd::PREFETCH_AHEAD).map(|r| &r.scores)
                {
                    simd::prefetch(&d.scores);
                }
            }
            let (s, o) = (&out.nodes[r.subject], &out.nodes[r.object]);
            let (sid, oid, sc, oc) = (s.id, o.id, s.class, o.class);
            if let RelScores::Dist(d) = &r.scores {
                if d.scores.len() == d.preds.len() {
                    let row = row_for(&mut self.cache, &self.table, vocab, sc, oc);
                    let plan = row.plan(&d.preds);
                    if let [any] = plan.any[..] {
                        // Up to 64 predicates, the usual list: one word.
                        let set = any & ge_word(&d.scores, thr);
                        push_planned(plan, &d.scores, &[set], (sid, oid), &mut out.edges);
                    } else {
                        self.bits.clear();
                        self.bits.extend(
                            plan.any
                                .iter()
                                .zip(d.scores.chunks(64))
                                .map(|(a, c)| a & ge_word(c, thr)),
                        );
                        push_planned(plan, &d.scores, &self.bits, (sid, oid), &mut out.edges);
                    }
                    continue;
                }
            }
            let mut best: [Option<(PredId, f64)>; 4] = [None; 4];
            match &r.scores {
                RelScores::Single {
                    predicate,
                    score,
                    layer,
                } => {
                    let l = match layer {
                        Some(l) => Some(*l),
                        None => {
                            let row = row_for(&mut self.cache, &self.table, vocab, sc, oc);
                            layer_from(row.codes[*predicate as usize])
                        }
                    };
                    if let Some(l) = l {
                        best[l.index()] = Some((*predicate, *score));
                    }
                }
                RelScores::Dist(d) => {
                    // Lengths that disagree (the fields are public): the pairs the two
                    // have in common, as `Dist::iter` gives them.
                    let row = row_for(&mut self.cache, &self.table, vocab, sc, oc);
                    argmax_exact(d, &row.codes, &mut best);
                }
            }
            for l in Layer::ALL {
                if let Some((p, score)) = best[l.index()] {
                    if score >= thr {
                        out.edges.push(Edge {
                            subject: sid,
                            object: oid,
                            layer: l,
                            predicate: p,
                            score,
                        });
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::{Object, Relation};

    fn setup() -> (Vocab, Frame) {
        let mut v = Vocab::default();
        let person = v.classes.intern("person");
        let cup = v.classes.intern("cup");
        let preds: Vec<_> = ["on", "holding", "next to", "wearing", "has"]
            .iter()
            .map(|p| v.predicates.intern(p))
            .collect();
        let obj = |id, class| Object {
            id: Some(id),
            class,
            bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
            score: 0.9,
        };
        let f = Frame {
            index: 7,
            t: 0.25,
            objects: vec![obj(1, person), obj(2, cup)],
            relations: vec![Relation {
                subject: 0,
                object: 1,
                scores: RelScores::Dist(Dist::from_pairs([
                    (preds[0], 0.30),
                    (preds[1], 0.25),
                    (preds[2], 0.35),
                    (preds[3], 0.05),
                    (preds[4], 0.02),
                ])),
            }],
        };
        (v, f)
    }

    #[test]
    fn argmax_inside_each_layer() {
        let (v, f) = setup();
        let mut b = MultiLayerBuilder::new(
            MultiLayerConfig { rel_threshold: 0.0 },
            LayerTable::default_table(),
        );
        let mut g = FrameGraph::default();
        b.build(&f, &v, &mut g);
        let got: Vec<_> = g
            .edges
            .iter()
            .map(|e| (e.layer, v.predicate_name(e.predicate), e.score))
            .collect();
        // A plain argmax would keep only "next to"; per layer, "holding" survives too.
        assert_eq!(
            got,
            [
                (Layer::Functional, "holding", 0.25),
                (Layer::Topological, "next to", 0.35),
                (Layer::PartWhole, "has", 0.02),
                (Layer::Attributive, "wearing", 0.05)
            ]
        );
        assert_eq!((g.index, g.t, g.nodes.len()), (7, 0.25, 2));
    }

    #[test]
    fn a_nan_first_in_its_layer_wins_as_before() {
        // The exact rule keeps the first score of a layer unless a later one is
        // greater, so a NaN first stays (and fails the threshold); the branch-free
        // loop must hand such a distribution to the exact one.
        let (v, mut f) = setup();
        let p = |n| v.predicates.get(n).unwrap();
        f.relations[0].scores = RelScores::Dist(Dist::from_pairs([
            (p("on"), f64::NAN),
            (p("next to"), 0.9),
            (p("holding"), 0.5),
        ]));
        let mut b =
            MultiLayerBuilder::new(MultiLayerConfig::default(), LayerTable::default_table());
        let mut g = FrameGraph::default();
        b.build(&f, &v, &mut g);
        let layers: Vec<_> = g.edges.iter().map(|e| e.layer).collect();
        assert_eq!(layers, [Layer::Functional]);
    }

    #[test]
    fn threshold_drops_weak_layers() {
        let (v, f) = setup();
        let mut b = MultiLayerBuilder::new(
            MultiLayerConfig { rel_threshold: 0.1 },
            LayerTable::default_table(),
        );
        let mut g = FrameGraph::default();
        b.build(&f, &v, &mut g);
        assert_eq!(g.edges.len(), 2);
    }

    #[test]
    fn triplet_override_moves_on_to_functional() {
        let mut v = Vocab::default();
        let person = v.classes.intern("person");
        let computer = v.classes.intern("computer");
        let on = v.predicates.intern("on");
        let obj = |id, class| Object {
            id: Some(id),
            class,
            bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
            score: 0.9,
        };
        let f = Frame {
            index: 0,
            t: 0.0,
            objects: vec![obj(1, person), obj(2, computer)],
            relations: vec![Relation {
                subject: 0,
                object: 1,
                scores: RelScores::Single {
                    predicate: on,
                    score: 0.8,
                    layer: None,
                },
            }],
        };
        let mut b =
            MultiLayerBuilder::new(MultiLayerConfig::default(), LayerTable::default_table());
        let mut g = FrameGraph::default();
        b.build(&f, &v, &mut g);
        assert_eq!(g.edges[0].layer, Layer::Functional);
    }

    #[test]
    fn duplicate_relations_keep_the_best() {
        let mut v = Vocab::default();
        let a = v.classes.intern("cup");
        let on = v.predicates.intern("on");
        let near = v.predicates.intern("near");
        let obj = |id| Object {
            id: Some(id),
            class: a,
            bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
            score: 0.9,
        };
        let single = |p, s| Relation {
            subject: 0,
            object: 1,
            scores: RelScores::Single {
                predicate: p,
                score: s,
                layer: None,
            },
        };
        let f = Frame {
            index: 0,
            t: 0.0,
            objects: vec![obj(1), obj(2)],
            relations: vec![single(on, 0.4), single(near, 0.6)],
        };
        let mut b =
            MultiLayerBuilder::new(MultiLayerConfig::default(), LayerTable::default_table());
        let mut g = FrameGraph::default();
        b.build(&f, &v, &mut g);
        assert_eq!(g.edges.len(), 1);
        assert_eq!(g.edges[0].predicate, near);
    }

    /// A small deterministic generator for the randomised comparison.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            self.0 >> 33
        }
        fn below(&mut self, n: usize) -> usize {
            self.next() as usize % n
        }
    }

    /// The graph as the plain loop makes it: per relation and layer the first score,
    /// replaced by each greater later one, the layer looked up in the table each time.
    fn reference(
        frame: &Frame,
        vocab: &Vocab,
        table: &LayerTable,
        thr: f64,
    ) -> Vec<(NodeId, NodeId, Layer, PredId, u64)> {
        let mut edges = Vec::new();
        for r in &frame.relations {
            let (s, o) = (&frame.objects[r.subject], &frame.objects[r.object]);
            let layer = |p: PredId| {
                table.layer_of(
                    vocab.class_name(s.class),
                    vocab.predicate_name(p),
                    vocab.class_name(o.class),
                )
            };
            let mut best: [Option<(PredId, f64)>; 4] = [None; 4];
            match &r.scores {
                RelScores::Single {
                    predicate,
                    score,
                    layer: l,
                } => {
                    if let Some(l) = l.or_else(|| layer(*predicate)) {
                        best[l.index()] = Some((*predicate, *score));
                    }
                }
                RelScores::Dist(d) => {
                    for (p, score) in d.iter() {
                        if let Some(l) = layer(p) {
                            let b = &mut best[l.index()];
                            if b.is_none() || score > b.unwrap().1 {
                                *b = Some((p, score));
                            }
                        }
                    }
                }
            }
            for l in Layer::ALL {
                if let Some((p, score)) = best[l.index()] {
                    if score >= thr {
                        edges.push(Edge {
                            subject: s.id.unwrap(),
                            object: o.id.unwrap(),
                            layer: l,
                            predicate: p,
                            score,
                        });
                    }
                }
            }
        }
        edges.sort_by(|a, b| {
            (a.subject, a.object, a.layer)
                .cmp(&(b.subject, b.object, b.layer))
                .then(b.score.total_cmp(&a.score))
        });
        edges.dedup_by_key(|e| (e.subject, e.object, e.layer));
        edges.iter().map(key).collect()
    }

    fn key(e: &Edge) -> (NodeId, NodeId, Layer, PredId, u64) {
        (e.subject, e.object, e.layer, e.predicate, e.score.to_bits())
    }

    #[test]
    fn planned_argmax_matches_the_plain_loop() {
        let mut rng = Lcg(7);
        // Ties, NaN, infinities, signed zeros and scores on and around the thresholds.
        let pool = [
            f64::NAN,
            f64::NEG_INFINITY,
            f64::INFINITY,
            -0.0,
            0.0,
            0.05,
            0.1,
            0.1 - 1e-17,
            0.3,
            0.5,
            0.5,
            0.9,
            -1.0,
        ];
        let layers = ["functional", "topological", "part_whole", "attributive"];
        let mut edges_seen = 0;
        let mut kernels = vec![Kernel::detect(), Kernel::Scalar];
        #[cfg(target_arch = "x86_64")]
        kernels.push(Kernel::Sse2);
        for n_preds in [3usize, 38, 64, 65, 130] {
            // A table that drops some predicates (NO_LAYER) and moves some for one
            // subject class.
            let mut toml = String::from("unknown_layer = \"none\"\n[predicates]\n");
            for p in 0..n_preds {
                if rng.below(5) > 0 {
                    toml += &format!("p{p} = \"{}\"\n", layers[rng.below(4)]);
                }
            }
            for p in 0..n_preds {
                if rng.below(6) == 0 {
                    toml += &format!(
                        "[[override]]\nsubject = \"c1\"\npredicate = \"p{p}\"\nlayer = \"{}\"\n",
                        layers[rng.below(4)]
                    );
                }
            }
            let table = LayerTable::from_toml(&toml).unwrap();
            let mut v = Vocab::default();
            let classes: Vec<_> = (0..3).map(|c| v.classes.intern(&format!("c{c}"))).collect();
            let preds: Vec<_> = (0..n_preds)
                .map(|p| v.predicates.intern(&format!("p{p}")))
                .collect();
            let shared: Arc<[PredId]> = preds.clone().into();
            let mut b = MultiLayerBuilder::new(MultiLayerConfig::default(), table.clone());
            let mut g = FrameGraph::default();
            for frame in 0..60 {
                let thr = [0.1, 0.0, f64::NEG_INFINITY, f64::NAN, 0.3, 0.5][frame % 6];
                b.config.rel_threshold = thr;
                // Every variant of the threshold pass this CPU runs.
                b.kernel = kernels[(frame / 6) % kernels.len()];
                // A second list per frame: a shuffled subset with duplicates.
                let other: Arc<[PredId]> = (0..1 + rng.below(2 * n_preds))
                    .map(|_| preds[rng.below(n_preds)])
                    .collect::<Vec<_>>()
                    .into();
                let n_obj = 2 + rng.below(4);
                let objects: Vec<_> = (0..n_obj)
                    .map(|i| Object {
                        id: Some(i as NodeId + 10),
                        class: classes[rng.below(classes.len())],
                        bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
                        score: 0.9,
                    })
                    .collect();
                let mut relations = Vec::new();
                for _ in 0..3 * n_obj {
                    let subject = rng.below(n_obj);
                    let object = (subject + 1 + rng.below(n_obj - 1)) % n_obj;
                    let list = match rng.below(4) {
                        0 | 1 => shared.clone(),
                        // The same list in an allocation of its own.
                        2 => preds.clone().into(),
                        _ => other.clone(),
                    };
                    let scores = match rng.below(10) {
                        // Mostly low noise with a few strong scores, as models give.
                        0..=3 => list
                            .iter()
                            .map(|_| {
                                if rng.below(8) == 0 {
                                    pool[rng.below(pool.len())]
                                } else {
                                    0.01 * rng.below(10) as f64
                                }
                            })
                            .collect(),
                        4..=8 => list.iter().map(|_| pool[rng.below(pool.len())]).collect(),
                        // Fewer scores than predicates (the fields are public).
                        _ => vec![0.5; list.len() / 2],
                    };
                    let scores = if rng.below(12) == 0 {
                        let p = preds[rng.below(n_preds)];
                        RelScores::Single {
                            predicate: p,
                            score: pool[rng.below(pool.len())],
                            layer: None,
                        }
                    } else {
                        RelScores::Dist(Dist {
                            preds: list,
                            scores,
                        })
                    };
                    relations.push(Relation {
                        subject,
                        object,
                        scores,
                    });
                }
                let f = Frame {
                    index: frame as u64,
                    t: 0.0,
                    objects,
                    relations,
                };
                b.build(&f, &v, &mut g);
                let got: Vec<_> = g.edges.iter().map(key).collect();
                let want = reference(&f, &v, &table, thr);
                assert_eq!(got, want, "{n_preds} predicates, frame {frame}, thr {thr}");
                edges_seen += want.len();
            }
        }
        assert!(edges_seen > 1000, "the comparison saw {edges_seen} edges");
    }
}
