//! The timeline recorder: the continuous scene graph's history (paper III-B) and the
//! actions of Algorithm 1 (III-C), written while the stream is learned, for
//! `grasp view`.
//!
//! Memory stays flat: the recorder keeps, per live node, its class and last box
//! written, and per live relation its last confidence written; everything else goes
//! to the writer at once. What it writes grows with what changed, not with the
//! frames: a refined state only when it changes (its run lasts until the next
//! record of the pair and layer), a confidence when it moved by
//! [`TimelineOptions::weight_step`], boxes every [`TimelineOptions::box_every`]
//! frames and only those that moved by [`TimelineOptions::box_move`] pixels. The
//! layout is `grasp_domain::timeline`.

use crate::extract::GroundedAction;
use crate::learner::{Learned, Learner};
use grasp_core::{ClassId, NodeId, Triple, Vocab};
use grasp_domain::timeline::{
    ActionRec, BoxRec, EndRec, Header, NodeRec, Record, StateRec, TripleRec, VocabDelta, WeightRec,
    TIMELINE_VERSION,
};
use std::collections::BTreeMap;
use std::io::{self, Write};

/// How much of the history is written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimelineOptions {
    /// Boxes are sampled every this many frames (default 5: 6 per second at 30 fps).
    pub box_every: u64,
    /// A sampled box is written when a coordinate moved by at least this many pixels
    /// since it was last written (default 3: a detector's jitter stays under it).
    pub box_move: f64,
    /// A confidence is written when it moved by at least this much since it was last
    /// written (default 0.05).
    pub weight_step: f64,
}

impl Default for TimelineOptions {
    fn default() -> Self {
        Self {
            box_every: 5,
            box_move: 3.0,
            weight_step: 0.05,
        }
    }
}

struct NodeSeen {
    class: ClassId,
    agent: bool,
    /// The box last written; `None` before the first sample.
    shown: Option<[i64; 4]>,
}

/// Writes the timeline of one stream as the [`Learner`] learns it: call
/// [`record`](Self::record) after every [`Learner::push`], then
/// [`finish`](Self::finish) with what [`Learner::finish`] returned.
pub struct TimelineRecorder<W: Write> {
    w: W,
    opts: TimelineOptions,
    zeta: u64,
    classes_sent: usize,
    predicates_sent: usize,
    nodes: BTreeMap<NodeId, NodeSeen>,
    weights: BTreeMap<(NodeId, NodeId, u8), f64>,
    actions: usize,
    first_frame: Option<u64>,
    last_frame: u64,
    frames: u64,
}

/// Two decimals are all a page shows; they keep the file small.
fn round2(w: f64) -> f64 {
    if w.is_finite() {
        (w * 100.0).round() / 100.0
    } else {
        0.0
    }
}

fn triple(t: &Triple) -> TripleRec {
    (t.subject, t.predicate, t.object)
}

impl<W: Write> TimelineRecorder<W> {
    /// A recorder writing to `w`, with the header line for `learner`'s parameters.
    ///
    /// # Errors
    ///
    /// The writer's error when the header line cannot be written.
    pub fn new(mut w: W, opts: TimelineOptions, learner: &Learner) -> io::Result<Self> {
        let c = &learner.config;
        let header = Record::Timeline(Header {
            version: TIMELINE_VERSION,
            zeta: c.extract.zeta,
            slack: c.extract.slack,
            theta: c.graph.theta,
            box_every: opts.box_every.max(1),
            box_move: opts.box_move,
            weight_step: opts.weight_step,
        });
        writeln!(w, "{}", header.to_line())?;
        Ok(Self {
            w,
            opts,
            zeta: c.extract.zeta,
            classes_sent: 0,
            predicates_sent: 0,
            nodes: BTreeMap::new(),
            weights: BTreeMap::new(),
            actions: 0,
            first_frame: None,
            last_frame: 0,
            frames: 0,
        })
    }

    fn put(&mut self, r: &Record) -> io::Result<()> {
        writeln!(self.w, "{}", r.to_line())
    }

    /// Records the frame `learner` was last pushed: names new to `vocab`, nodes that
    /// appeared or changed class, the refined-state changes, confidences that moved,
    /// the boxes on a sample frame, and the actions emitted.
    ///
    /// # Errors
    ///
    /// The writer's error when a line cannot be written.
    pub fn record(&mut self, learner: &Learner, vocab: &Vocab) -> io::Result<()> {
        let g = learner.graph();
        let Some(frame) = g.frame() else {
            return Ok(());
        };
        let first = *self.first_frame.get_or_insert(frame);
        self.last_frame = frame;
        self.frames += 1;

        if vocab.classes.len() > self.classes_sent || vocab.predicates.len() > self.predicates_sent
        {
            let names = |i: &grasp_core::vocab::Interner, from: usize| {
                (from..i.len())
                    .map(|k| (k as u32, i.name(k as u32).to_owned()))
                    .collect::<Vec<_>>()
            };
            let d = VocabDelta {
                classes: names(&vocab.classes, self.classes_sent),
                predicates: names(&vocab.predicates, self.predicates_sent),
            };
            self.classes_sent = vocab.classes.len();
            self.predicates_sent = vocab.predicates.len();
            self.put(&Record::Vocab(d))?;
        }

        let mut live: Vec<_> = g.nodes().collect();
        live.sort_unstable_by_key(|n| n.id);
        for n in &live {
            let agent = g.is_agent(n.id);
            let changed = match self.nodes.get_mut(&n.id) {
                Some(s) if s.class == n.class && s.agent == agent => false,
                Some(s) => {
                    s.class = n.class;
                    s.agent = agent;
                    true
                }
                None => {
                    self.nodes.insert(
                        n.id,
                        NodeSeen {
                            class: n.class,
                            agent,
                            shown: None,
                        },
                    );
                    true
                }
            };
            if changed {
                self.put(&Record::Node(NodeRec(frame, n.id, n.class, agent)))?;
            }
        }

        for c in learner.changes() {
            let layer = c.layer.index() as u8;
            let key = (c.subject, c.object, layer);
            let w = match c.to {
                Some(_) => {
                    let w = round2(
                        g.relation(c.subject, c.object, c.layer)
                            .map_or(0.0, |r| r.1),
                    );
                    self.weights.insert(key, w);
                    w
                }
                None => {
                    self.weights.remove(&key);
                    0.0
                }
            };
            let r = Record::S(StateRec(c.frame, c.subject, c.object, layer, c.to, w));
            self.put(&r)?;
        }
        let step = self.opts.weight_step;
        let mut moved = Vec::new();
        for (&(s, o, l), last) in self.weights.iter_mut() {
            let layer = grasp_core::Layer::ALL[usize::from(l)];
            if let Some((_, w)) = g.relation(s, o, layer) {
                let w = round2(w);
                if (w - *last).abs() >= step - 1e-9 {
                    *last = w;
                    moved.push(Record::W(WeightRec(frame, s, o, l, w)));
                }
            }
        }
        for r in &moved {
            self.put(r)?;
        }

        let every = self.opts.box_every.max(1);
        if (frame - first).is_multiple_of(every) {
            let mut boxes = Vec::new();
            let mut gone = Vec::new();
            let min_move = self.opts.box_move;
            for (&id, seen) in self.nodes.iter_mut() {
                // A node is in sight while the graph holds it (up to node_ttl_s
                // undetected), at its last detection's box.
                match g.node(id) {
                    Some(n) => {
                        let b = [n.bbox.x1, n.bbox.y1, n.bbox.x2, n.bbox.y2].map(|v| {
                            if v.is_finite() {
                                v.round() as i64
                            } else {
                                0
                            }
                        });
                        let far = seen.shown.is_none_or(|s| {
                            s.iter()
                                .zip(&b)
                                // abs_diff: a box far out (1e300 saturates to
                                // i64::MAX) must not overflow the difference.
                                .any(|(a, b)| (a.abs_diff(*b) as f64) >= min_move)
                        });
                        if far {
                            seen.shown = Some(b);
                            boxes.push((id, b[0], b[1], b[2], b[3]));
                        }
                    }
                    None => {
                        if seen.shown.take().is_some() {
                            gone.push(id);
                        }
                    }
                }
            }
            // Nodes the graph forgot: their boxes are gone already.
            self.nodes.retain(|id, _| g.node(*id).is_some());
            if !boxes.is_empty() || !gone.is_empty() {
                self.put(&Record::B(BoxRec(frame, boxes, gone)))?;
            }
        }
        self.actions_from(&learner.learned().actions)
    }

    fn actions_from(&mut self, all: &[GroundedAction]) -> io::Result<()> {
        let first = self.first_frame.unwrap_or(0);
        for a in &all[self.actions.min(all.len())..] {
            let r = Record::A(ActionRec {
                trigger: triple(&a.trigger),
                start: a.start_frame,
                end: a.end_frame,
                emitted: a.emitted_frame,
                confidence: round2(a.confidence),
                p_window: (
                    a.start_frame.saturating_sub(self.zeta).max(first),
                    a.start_frame,
                ),
                e_window: (a.end_frame, a.emitted_frame),
                pre: a.pre.iter().map(triple).collect(),
                add: a.add.iter().map(triple).collect(),
                del: a.del.iter().map(triple).collect(),
            });
            self.put(&r)?;
        }
        self.actions = all.len();
        Ok(())
    }

    /// Writes the actions the end of the stream flushed and the closing line, and
    /// returns the writer, flushed.
    ///
    /// # Errors
    ///
    /// The writer's error when a line cannot be written or flushed.
    pub fn finish(mut self, learned: &Learned) -> io::Result<W> {
        self.actions_from(&learned.actions)?;
        let end = Record::End(EndRec {
            first_frame: self.first_frame.unwrap_or(0),
            last_frame: self.last_frame,
            frames: self.frames,
            actions: self.actions as u64,
        });
        self.put(&end)?;
        self.w.flush()?;
        Ok(self.w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LearnConfig;
    use grasp_core::{BBox, Frame, LayerTable, Object, RelScores, Relation};
    use grasp_domain::timeline::Record;

    /// A hand holds a cup over a table for frames 20..40, moving it from the table
    /// to a shelf; 120 frames in all.
    fn frames(vocab: &mut Vocab) -> Vec<Frame> {
        let hand = vocab.classes.intern("hand");
        let cup = vocab.classes.intern("cup");
        let table = vocab.classes.intern("table");
        let shelf = vocab.classes.intern("shelf");
        let on = vocab.predicates.intern("on");
        let holding = vocab.predicates.intern("holding");
        (0..120u64)
            .map(|k| {
                let held = (20..40).contains(&k);
                let cup_y = if k < 30 { 300.0 } else { 50.0 };
                let ob = |id, class, x: f64, y: f64| Object {
                    id: Some(id),
                    class,
                    bbox: BBox {
                        x1: x,
                        y1: y,
                        x2: x + 20.0,
                        y2: y + 20.0,
                    },
                    score: 0.9,
                };
                let objects = vec![
                    ob(1, hand, 10.0 + k as f64, 100.0),
                    ob(2, cup, 100.0, cup_y),
                    ob(3, table, 80.0, 320.0),
                    ob(4, shelf, 80.0, 70.0),
                ];
                // Relations name objects by position: hand 0, cup 1, table 2, shelf 3.
                let rel = |subject, predicate, object| Relation {
                    subject,
                    object,
                    scores: RelScores::Single {
                        predicate,
                        score: 0.8,
                        layer: None,
                    },
                };
                let relations = if held {
                    vec![rel(0, holding, 1)]
                } else {
                    vec![rel(1, on, if k < 30 { 2 } else { 3 })]
                };
                Frame {
                    index: k,
                    t: k as f64 / 30.0,
                    objects,
                    relations,
                }
            })
            .collect()
    }

    fn record_all() -> (Vec<Record>, Learned) {
        let mut vocab = Vocab::default();
        let fs = frames(&mut vocab);
        let mut l = Learner::new(LearnConfig::default(), LayerTable::default_table());
        let mut rec = TimelineRecorder::new(Vec::new(), TimelineOptions::default(), &l).unwrap();
        for f in fs {
            l.push(f, &mut vocab).unwrap();
            rec.record(&l, &vocab).unwrap();
        }
        let learned = l.finish();
        let out = rec.finish(&learned).unwrap();
        let text = String::from_utf8(out).unwrap();
        let recs = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (recs, learned)
    }

    #[test]
    fn writes_header_states_actions_and_end() {
        let (recs, learned) = record_all();
        assert!(matches!(recs[0], Record::Timeline(_)));
        let Some(Record::End(end)) = recs.last() else {
            panic!("no end record");
        };
        assert_eq!(end.frames, 120);
        assert_eq!((end.first_frame, end.last_frame), (0, 119));
        let acts: Vec<_> = recs
            .iter()
            .filter_map(|r| match r {
                Record::A(a) => Some(a),
                _ => None,
            })
            .collect();
        assert!(!learned.actions.is_empty());
        assert_eq!(acts.len(), learned.actions.len());
        for (r, a) in acts.iter().zip(&learned.actions) {
            assert_eq!(r.start, a.start_frame);
            assert_eq!(r.end, a.end_frame);
            assert_eq!(r.pre, a.pre.iter().map(triple).collect::<Vec<_>>());
            assert_eq!(r.add, a.add.iter().map(triple).collect::<Vec<_>>());
            assert!(r.p_window.0 <= r.p_window.1 && r.p_window.1 == r.start);
            assert_eq!(r.e_window, (a.end_frame, a.emitted_frame));
        }
        // The holding episode is one run: a state record at its onset and one at its end.
        let holding: Vec<_> = recs
            .iter()
            .filter_map(|r| match r {
                Record::S(s) if s.1 == 1 && s.2 == 2 && s.3 == 0 => Some(s),
                _ => None,
            })
            .collect();
        assert_eq!(holding.len(), 2, "{holding:?}");
        assert!(holding[0].4.is_some() && holding[1].4.is_none());
        assert_eq!(holding[0].0, learned.actions[0].start_frame);
    }

    #[test]
    fn boxes_are_sampled_and_only_when_they_move() {
        let (recs, _) = record_all();
        let boxes: Vec<_> = recs
            .iter()
            .filter_map(|r| match r {
                Record::B(b) => Some(b),
                _ => None,
            })
            .collect();
        assert!(boxes.iter().all(|b| b.0 % 5 == 0));
        // The hand moves 1 px a frame, so 5 px per sample: written at every sample.
        let hand = boxes
            .iter()
            .filter(|b| b.1.iter().any(|x| x.0 == 1))
            .count();
        assert_eq!(hand, 24);
        // The table never moves: written once.
        let table = boxes
            .iter()
            .filter(|b| b.1.iter().any(|x| x.0 == 3))
            .count();
        assert_eq!(table, 1);
    }
}
