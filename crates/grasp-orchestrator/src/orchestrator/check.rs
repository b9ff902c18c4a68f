//! Condition checks (paper III-D): whether an action's or a skill's preconditions
//! and effects hold on the live continuous scene graph, refined (paper III-B: a
//! change of state counts once perception has seen it theta frames in a row), with
//! the action's objects resolved to live nodes by [`super::binding`].

use grasp_core::{Layer, NodeId, Vocab};
use grasp_domain::{object_name, pred_name, Atom};
use grasp_graph::ContinuousGraph;

/// Predicates compare by their PDDL names (`next to` = `next_to`).
pub(crate) fn same_pred(a: &str, b: &str) -> bool {
    a == b || pred_name(a) == pred_name(b)
}

/// The live continuous scene graph as the orchestrator reads it: its nodes and
/// relations now, with a node live while it was seen in the last second.
#[derive(Clone, Copy)]
pub(crate) struct Scene<'a> {
    graph: &'a ContinuousGraph,
    vocab: &'a Vocab,
    /// One second, in control steps (frames).
    recent: u64,
}

/// The live scene as the stall check sees it ([`Scene::fingerprint`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fingerprint {
    state: Vec<Atom>,
    /// The box centres of the live agents (else of every live node), by id.
    centres: Vec<(NodeId, (f64, f64))>,
}

impl Fingerprint {
    /// Whether `now` differs from this: another refined relation, or a node in both
    /// whose centre moved more than `pixels` (a node that comes or goes, such as a
    /// false detection, is no change).
    pub(crate) fn changed(&self, now: &Fingerprint, pixels: f64) -> bool {
        self.state != now.state
            || self.centres.iter().any(|(id, a)| {
                now.centres
                    .binary_search_by_key(id, |c| c.0)
                    .is_ok_and(|i| {
                        let b = now.centres[i].1;
                        (a.0 - b.0).hypot(a.1 - b.1) > pixels
                    })
            })
    }
}

impl<'a> Scene<'a> {
    /// The graph of the robot's perception, its names in `vocab`, at `fps` frames a
    /// second.
    pub(crate) fn new(graph: &'a ContinuousGraph, vocab: &'a Vocab, fps: f64) -> Self {
        Scene {
            graph,
            vocab,
            recent: fps.round() as u64,
        }
    }

    /// The graph.
    pub(crate) fn graph(&self) -> &'a ContinuousGraph {
        self.graph
    }

    /// One second, in frames.
    pub(crate) fn recent(&self) -> u64 {
        self.recent
    }

    /// Whether node `id` was seen in the last second.
    pub(crate) fn is_live(&self, id: NodeId) -> bool {
        let (Some(now), Some(n)) = (self.graph.frame(), self.graph.node(id)) else {
            return false;
        };
        now - n.last_frame <= self.recent
    }

    /// Whether `id` is a node of `class`.
    pub(crate) fn is_of(&self, id: NodeId, class: &str) -> bool {
        self.graph
            .node(id)
            .is_some_and(|x| self.vocab.class_name(x.class) == class)
    }

    /// The live nodes of `class` (none for a class perception never saw), seen in
    /// the last second: `(first frame, id)`, longest-lived first.
    pub(crate) fn candidates(&self, class: Option<&str>) -> Vec<(u64, NodeId)> {
        let Some(cid) = class.and_then(|c| self.vocab.classes.get(c)) else {
            return Vec::new();
        };
        let Some(now) = self.graph.frame() else {
            return Vec::new();
        };
        let mut v: Vec<(u64, NodeId)> = self
            .graph
            .nodes()
            .filter(|n| n.class == cid && now - n.last_frame <= self.recent)
            .map(|n| (n.first_frame, n.id))
            .collect();
        v.sort_unstable();
        v
    }

    /// The centre of node `id`'s latest box.
    pub(crate) fn centre(&self, id: NodeId) -> Option<(f64, f64)> {
        let b = self.graph.node(id)?.bbox;
        Some(((b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0))
    }

    /// Whether the refined graph relates `s` to `o` by `predicate` in some layer.
    pub(crate) fn related(&self, s: NodeId, o: NodeId, predicate: &str) -> bool {
        Layer::ALL.iter().any(|&l| {
            self.graph
                .relation(s, o, l)
                .is_some_and(|(p, _)| same_pred(self.vocab.predicate_name(p), predicate))
        })
    }

    /// Whether `atom` holds now, its objects standing for the live nodes `node`
    /// gives (false when one stands for none).
    pub(crate) fn holds(&self, atom: &Atom, node: impl Fn(&str) -> Option<NodeId>) -> bool {
        let (Some(s), Some(o)) = (
            atom.subject().and_then(&node),
            atom.object().and_then(&node),
        ) else {
            return false;
        };
        self.related(s, o, &atom.predicate)
    }

    /// The literals `(atom, positive)` that do not hold now, as atoms, a negative
    /// one as `not <atom>` (a negative literal fails when its atom holds).
    pub(crate) fn unmet(
        &self,
        lits: &[(Atom, bool)],
        node: impl Fn(&str) -> Option<NodeId>,
    ) -> Vec<String> {
        lits.iter()
            .filter(|(a, positive)| self.holds(a, &node) != *positive)
            .map(|(a, positive)| {
                if *positive {
                    a.to_string()
                } else {
                    format!("not {a}")
                }
            })
            .collect()
    }

    /// The objects seen in the last second, named `<class>_<id>` as the learned
    /// PDDL names objects: `(name, class, node id)`, sorted.
    pub(crate) fn objects(&self) -> Vec<(String, String, u64)> {
        let Some(now) = self.graph.frame() else {
            return Vec::new();
        };
        let mut v: Vec<(String, String, u64)> = self
            .graph
            .nodes()
            .filter(|n| now - n.last_frame <= self.recent)
            .map(|n| {
                let c = self.vocab.class_name(n.class).to_owned();
                (object_name(Some(&c), n.id), c, n.id)
            })
            .collect();
        v.sort();
        v
    }

    /// What the stall check compares ([`Fingerprint`]): the refined relations among
    /// the live objects and where each live agent is (every live object when no agent
    /// is in view).
    pub(crate) fn fingerprint(&self) -> Fingerprint {
        let live: Vec<&grasp_graph::NodeState> = match self.graph.frame() {
            Some(now) => self
                .graph
                .nodes()
                .filter(|n| now - n.last_frame <= self.recent)
                .collect(),
            None => Vec::new(),
        };
        let agents = live.iter().any(|n| self.graph.is_agent(n.id));
        let mut centres: Vec<(NodeId, (f64, f64))> = live
            .iter()
            .filter(|n| !agents || self.graph.is_agent(n.id))
            .map(|n| {
                let b = n.bbox;
                (n.id, ((b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0))
            })
            .collect();
        centres.sort_by_key(|c| c.0);
        Fingerprint {
            state: self.state(),
            centres,
        }
    }

    /// The refined topological relations among the objects seen in the last second.
    pub(crate) fn state(&self) -> Vec<Atom> {
        let g = self.graph;
        let Some(now) = g.frame() else {
            return Vec::new();
        };
        let live: std::collections::BTreeSet<String> =
            self.objects().into_iter().map(|o| o.0).collect();
        let name = |id| {
            g.node(id)
                .map(|n| object_name(Some(self.vocab.class_name(n.class)), id))
        };
        g.relations(Layer::Topological, now)
            .into_iter()
            .filter_map(|t| {
                let (s, o) = (name(t.subject)?, name(t.object)?);
                (live.contains(&s) && live.contains(&o))
                    .then(|| Atom::binary(pred_name(self.vocab.predicate_name(t.predicate)), s, o))
            })
            .collect()
    }
}

/// Perception frames for the unit tests of the orchestrator's parts: objects with
/// track ids, relations given by the frame (no QSR), fed to a live graph as the
/// orchestrator feeds it.
#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use grasp_core::{BBox, Frame, Object, RelScores, Relation};
    use grasp_learn::{LearnConfig, Learner};

    /// A live graph: the orchestrator's perception stack with the default
    /// parameters (theta = 3), and its vocabulary.
    pub(crate) struct Live {
        pub(crate) learner: Learner,
        pub(crate) vocab: Vocab,
        next: u64,
    }

    /// Frames per second of the test robot.
    pub(crate) const FPS: f64 = 10.0;

    impl Live {
        pub(crate) fn new() -> Self {
            Live {
                learner: Learner::new(
                    LearnConfig::default(),
                    grasp_core::LayerTable::default_table(),
                ),
                vocab: Vocab::default(),
                next: 0,
            }
        }

        /// Pushes `n` frames of the objects `(id, class, x)` (boxes 20 px wide at
        /// `x`) with the relations `(subject id, predicate, object id)`.
        pub(crate) fn see(
            &mut self,
            n: usize,
            objects: &[(u64, &str, f64)],
            relations: &[(u64, &str, u64)],
        ) {
            for _ in 0..n {
                let pos = |id: u64| objects.iter().position(|o| o.0 == id).unwrap();
                let f = Frame {
                    index: self.next,
                    t: self.next as f64 / FPS,
                    objects: objects
                        .iter()
                        .map(|&(id, class, x)| Object {
                            id: Some(id),
                            class: self.vocab.classes.intern(class),
                            bbox: BBox::new(x, 100.0, x + 20.0, 140.0),
                            score: 0.9,
                        })
                        .collect(),
                    relations: relations
                        .iter()
                        .map(|&(s, p, o)| Relation {
                            subject: pos(s),
                            object: pos(o),
                            scores: RelScores::Single {
                                predicate: self.vocab.predicates.intern(p),
                                score: 0.9,
                                layer: None,
                            },
                        })
                        .collect(),
                };
                self.next += 1;
                self.learner.push(f, &mut self.vocab).unwrap();
            }
        }

        pub(crate) fn scene(&self) -> Scene<'_> {
            Scene::new(self.learner.graph(), &self.vocab, FPS)
        }
    }

    /// Object names `<class>_<id>` stand for node `id`.
    fn by_name(n: &str) -> Option<NodeId> {
        n.rsplit_once('_')?.1.parse().ok()
    }

    const TABLE: [(u64, &str, f64); 3] =
        [(1, "hand", 0.0), (4, "knife", 100.0), (2, "plate", 200.0)];

    #[test]
    fn a_precondition_holds_once_perception_saw_it_theta_frames() {
        let mut live = Live::new();
        live.see(10, &TABLE, &[(4, "right_of", 2)]);
        let pre = [(Atom::binary("below", "knife_4", "plate_2"), true)];
        let rel = [(4, "below", 2)];
        assert_eq!(
            live.scene().unmet(&pre, by_name),
            ["below(knife_4, plate_2)"]
        );
        // theta = 3: two frames of it are not a state yet, the third is
        live.see(2, &TABLE, &rel);
        assert!(!live.scene().holds(&pre[0].0, by_name));
        live.see(1, &TABLE, &rel);
        assert!(live.scene().holds(&pre[0].0, by_name));
        assert!(live.scene().unmet(&pre, by_name).is_empty());
        // the predicate by its PDDL name or as the perception says it
        assert!(live
            .scene()
            .holds(&Atom::binary("Below", "knife_4", "plate_2"), by_name));
        // an object standing for no live node holds nothing
        assert!(!live
            .scene()
            .holds(&pre[0].0, |n| by_name(n).map(|id| id + 100)));
    }

    #[test]
    fn a_negative_precondition_fails_while_its_atom_holds() {
        let mut live = Live::new();
        let not_holding = [(Atom::binary("holding", "hand_1", "knife_4"), false)];
        live.see(5, &TABLE, &[(4, "below", 2)]);
        assert!(live.scene().unmet(&not_holding, by_name).is_empty());
        live.see(5, &TABLE, &[(4, "below", 2), (1, "holding", 4)]);
        assert_eq!(
            live.scene().unmet(&not_holding, by_name),
            ["not holding(hand_1, knife_4)"]
        );
        // a positive and a negative literal of one list, each judged by its sign
        let both = [
            (Atom::binary("below", "knife_4", "plate_2"), true),
            not_holding[0].clone(),
        ];
        assert_eq!(
            live.scene().unmet(&both, by_name),
            ["not holding(hand_1, knife_4)"]
        );
    }

    #[test]
    fn nodes_are_live_for_a_second_and_candidates_go_longest_lived_first() {
        let mut live = Live::new();
        live.see(3, &[(7, "knife", 50.0)], &[]);
        live.see(3, &TABLE, &[]);
        let s = live.scene();
        assert_eq!(s.candidates(Some("knife")), [(0, 7), (3, 4)]);
        assert!(s.candidates(Some("cup")).is_empty());
        assert!(s.candidates(None).is_empty());
        // ten more frames without knife 7: it is no longer live (FPS = 10)
        live.see(10, &TABLE, &[]);
        let s = live.scene();
        assert!(!s.is_live(7));
        assert!(s.is_live(4));
        assert_eq!(s.candidates(Some("knife")), [(3, 4)]);
        assert_eq!(s.centre(4), Some((110.0, 120.0)));
        assert!(s.objects().iter().all(|o| o.2 != 7));
    }

    #[test]
    fn a_fingerprint_changes_with_a_relation_or_a_move_past_the_pixels_not_a_new_node() {
        let at = |centres: &[(NodeId, (f64, f64))], state: &[Atom]| Fingerprint {
            state: state.to_vec(),
            centres: centres.to_vec(),
        };
        let a = at(&[(1, (10.0, 10.0)), (5, (50.0, 50.0))], &[]);
        // Jitter below the pixels, a node that came or went: no change.
        assert!(!a.changed(&at(&[(1, (13.0, 14.0)), (5, (50.0, 50.0))], &[]), 8.0));
        assert!(!a.changed(&at(&[(1, (10.0, 10.0))], &[]), 8.0));
        assert!(!a.changed(
            &at(
                &[(1, (10.0, 10.0)), (5, (50.0, 50.0)), (9, (0.0, 0.0))],
                &[]
            ),
            8.0
        ));
        // A move past them, a relation that changed: a change.
        assert!(a.changed(&at(&[(1, (19.0, 10.0)), (5, (50.0, 50.0))], &[]), 8.0));
        let on = Atom::new("right_of", vec!["knife_4".into(), "plate_2".into()]);
        assert!(a.changed(&at(&[(1, (10.0, 10.0)), (5, (50.0, 50.0))], &[on]), 8.0));
    }
}
