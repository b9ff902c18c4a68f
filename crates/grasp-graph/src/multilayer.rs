//! The per-frame multi-layer scene graph (paper III-A, `G' = {V, E, L}`).

use grasp_core::{BBox, ClassId, Frame, Layer, LayerTable, NodeId, PredId, RelScores, Vocab};
use serde::{Deserialize, Serialize};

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
    /// `cache[s][o][p]`: the layer of predicate `p` between classes `s` and `o`
    /// ([`NO_LAYER`] when the table drops it), filled for every predicate of the
    /// vocabulary the first time a pair is seen and again when the vocabulary grows.
    /// Plain indexing, no hashing: the argmax over a full distribution is the hot
    /// loop of the frame graph.
    cache: Vec<Vec<Vec<u8>>>,
}

/// The cache's code of a triplet the layer table drops (layers are 0 to 3).
const NO_LAYER: u8 = 4;

fn layer_from(code: u8) -> Option<Layer> {
    Layer::ALL.get(code as usize).copied()
}

impl MultiLayerBuilder {
    /// A builder that assigns layers with `table`.
    pub fn new(config: MultiLayerConfig, table: LayerTable) -> Self {
        Self {
            config,
            table,
            cache: Vec::new(),
        }
    }

    /// The layer codes of every predicate of the vocabulary for the class pair
    /// `(s, o)`.
    fn layers_for(&mut self, vocab: &Vocab, s: ClassId, o: ClassId) -> &[u8] {
        let (si, oi) = (s as usize, o as usize);
        if self.cache.len() <= si {
            self.cache.resize_with(si + 1, Vec::new);
        }
        if self.cache[si].len() <= oi {
            self.cache[si].resize_with(oi + 1, Vec::new);
        }
        let n = vocab.predicates.len();
        let table = &self.table;
        let row = &mut self.cache[si][oi];
        if row.len() < n {
            for p in row.len()..n {
                let code = table
                    .layer_of(
                        vocab.class_name(s),
                        vocab.predicate_name(p as PredId),
                        vocab.class_name(o),
                    )
                    .map_or(NO_LAYER, |l| l.index() as u8);
                row.push(code);
            }
        }
        row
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
        let thr = self.config.rel_threshold;
        for r in &frame.relations {
            let (s, o) = (&out.nodes[r.subject], &out.nodes[r.object]);
            let (sid, oid, sc, oc) = (s.id, o.id, s.class, o.class);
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
                            let row = self.layers_for(vocab, sc, oc);
                            layer_from(row[*predicate as usize])
                        }
                    };
                    if let Some(l) = l {
                        best[l.index()] = Some((*predicate, *score));
                    }
                }
                RelScores::Dist(d) => {
                    let row = self.layers_for(vocab, sc, oc);
                    // Codes 0-3 are layers and NO_LAYER is 4, so `& 7` indexes the
                    // arrays without a bounds check or a branch on the layer. Strict
                    // `>` from minus infinity keeps the first best score, as the exact
                    // loop below does; only a NaN or minus infinity score (which the
                    // readers reject) tells the two apart, and then the exact loop runs.
                    let mut top = [f64::NEG_INFINITY; 8];
                    let mut arg: [PredId; 8] = [0; 8];
                    let mut odd = false;
                    for &(p, score) in d {
                        let code = usize::from(row[p as usize] & 7);
                        // true for NaN and minus infinity alike
                        odd |= score.is_nan() | (score == f64::NEG_INFINITY);
                        if score > top[code] {
                            top[code] = score;
                            arg[code] = p;
                        }
                    }
                    if odd {
                        for &(p, score) in d {
                            let code = row[p as usize] as usize;
                            if code < 4 {
                                let b = &mut best[code];
                                if b.is_none_or(|(_, s)| score > s) {
                                    *b = Some((p, score));
                                }
                            }
                        }
                    } else {
                        for l in 0..4 {
                            if top[l] > f64::NEG_INFINITY {
                                best[l] = Some((arg[l], top[l]));
                            }
                        }
                    }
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
        // One edge per (subject, object, layer): the best-scored, ties to the first.
        out.edges.sort_by(|a, b| {
            (a.subject, a.object, a.layer)
                .cmp(&(b.subject, b.object, b.layer))
                .then(b.score.total_cmp(&a.score))
        });
        out.edges.dedup_by_key(|e| (e.subject, e.object, e.layer));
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
                scores: RelScores::Dist(vec![
                    (preds[0], 0.30),
                    (preds[1], 0.25),
                    (preds[2], 0.35),
                    (preds[3], 0.05),
                    (preds[4], 0.02),
                ]),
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
        f.relations[0].scores = RelScores::Dist(vec![
            (p("on"), f64::NAN),
            (p("next to"), 0.9),
            (p("holding"), 0.5),
        ]);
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
}
