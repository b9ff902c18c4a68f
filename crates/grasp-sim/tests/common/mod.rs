//! Helpers shared by the scenario tests.

#![allow(dead_code)]

use grasp_core::input::{FrameReader, ReaderOptions};
use grasp_core::{Frame, RelScores, Vocab};
use grasp_sim::{Demo, GroundTruth};

/// Algorithm 1's window (paper: 10 frames) and the refinement window (3).
pub const ZETA: u64 = 10;
pub const THETA: u64 = 3;

/// A relation by positions with its scores by predicate name.
pub type NamedRelation = (usize, usize, Vec<(String, f64)>);

/// A frame by names, so frames from different vocabularies compare equal.
#[derive(Debug, PartialEq)]
pub struct Named {
    pub index: u64,
    pub t: f64,
    pub objects: Vec<(Option<u64>, String, [f64; 4], f64)>,
    pub relations: Vec<NamedRelation>,
}

pub fn named(f: &Frame, v: &Vocab) -> Named {
    Named {
        index: f.index,
        t: f.t,
        objects: f
            .objects
            .iter()
            .map(|o| {
                (
                    o.id,
                    v.class_name(o.class).to_owned(),
                    o.bbox.to_array(),
                    o.score,
                )
            })
            .collect(),
        relations: f
            .relations
            .iter()
            .map(|r| {
                let mut d: Vec<(String, f64)> = match &r.scores {
                    RelScores::Single {
                        predicate, score, ..
                    } => vec![(v.predicate_name(*predicate).to_owned(), *score)],
                    RelScores::Dist(d) => d
                        .iter()
                        .map(|(p, s)| (v.predicate_name(p).to_owned(), s))
                        .collect(),
                };
                d.sort_by(|a, b| a.0.cmp(&b.0));
                (r.subject, r.object, d)
            })
            .collect(),
    }
}

/// Writes the demo as native JSONL and reads it back with the standard reader.
pub fn round_trip(demo: &Demo) {
    let mut buf = Vec::new();
    demo.write_frames(&mut buf).unwrap();
    let mut r = FrameReader::new(&buf[..], ReaderOptions::default());
    let back: Vec<Frame> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(back.len(), demo.frames.len());
    assert_eq!(
        r.has_ids(),
        Some(false),
        "simulated detections carry no ids"
    );
    assert_eq!(r.header().agent_classes, demo.header.agent_classes);
    assert_eq!(r.fps(), demo.truth.fps);
    for (a, b) in demo.frames.iter().zip(&back) {
        assert_eq!(named(a, &demo.vocab), named(b, r.vocab()));
    }
    // The truth survives JSON too.
    let mut tb = Vec::new();
    demo.write_truth(&mut tb).unwrap();
    let truth: GroundTruth = serde_json::from_slice(&tb).unwrap();
    assert_eq!(truth, demo.truth);
}

/// The topological relations of `subject` at `frame`, as `(predicate, object class)`.
pub fn topo_of(t: &GroundTruth, subject: u64, frame: u64) -> Vec<(String, String)> {
    let mut v: Vec<_> = t
        .relations_of(subject, frame as usize)
        .into_iter()
        .map(|(p, o)| (p, t.object(o).unwrap().class.clone()))
        .collect();
    v.sort();
    v
}

/// Checks the true actions against the per-frame truth: each action's holding
/// episode is one run that covers grasp..release, is the only functional relation of
/// its agent then, the object is in its `pre` relations from zeta + theta frames
/// before the episode and in `pre - del + add` until zeta frames after it, and every
/// functional relation of the demonstration belongs to an action.
pub fn check_truth(t: &GroundTruth) {
    let n = t.frames.len() as u64;
    assert!(!t.actions.is_empty());
    for (k, a) in t.actions.iter().enumerate() {
        let [h0, h1] = a.holding;
        assert!(h0 <= a.grasp_frame && a.release_frame <= h1, "{a:?}");
        assert!(h0 >= ZETA + THETA, "room to read P before action {k}");
        assert!(h1 + ZETA < n, "room to read E after action {k}");
        // The carry lasts at least about a second.
        assert!(
            (h1 - h0) as f64 >= t.fps,
            "holding of action {k} lasts {} frames",
            h1 - h0
        );
        let pre: Vec<(String, String)> = a
            .pre
            .iter()
            .map(|r| (r.predicate.clone(), r.other_class.clone()))
            .collect();
        let mut after: Vec<(String, String)> = a
            .pre
            .iter()
            .filter(|r| !a.del.contains(r))
            .chain(&a.add)
            .map(|r| (r.predicate.clone(), r.other_class.clone()))
            .collect();
        after.sort();
        for f in h0 - ZETA - THETA..h0.min(a.grasp_frame) {
            assert_eq!(topo_of(t, a.object, f), pre, "action {k}, frame {f}");
        }
        for f in a.release_frame..=h1 + ZETA {
            assert_eq!(topo_of(t, a.object, f), after, "action {k}, frame {f}");
        }
        assert_ne!(pre, after);
        if k + 1 < t.actions.len() {
            let next = &t.actions[k + 1];
            assert!(
                next.holding[0] > h1 + THETA,
                "holding episodes {k} and {} are apart",
                k + 1
            );
        }
    }
    // Every functional relation is the holding of an action, within its episode.
    for ft in &t.frames {
        for r in ft
            .relations
            .iter()
            .filter(|r| r.layer == grasp_core::Layer::Functional)
        {
            let ok = t.actions.iter().any(|a| {
                a.agent == r.subject
                    && a.object == r.object
                    && r.predicate == a.trigger
                    && (a.holding[0]..=a.holding[1]).contains(&ft.frame)
            });
            assert!(ok, "stray functional relation {r:?} at frame {}", ft.frame);
        }
    }
    // The keys describe the same before / after.
    for a in &t.actions {
        let key = a.key();
        assert_eq!(key.trigger, "holding");
        assert_eq!(key.object_class, a.object_class);
        assert_eq!(key.pre.len(), a.pre.len());
    }
}
