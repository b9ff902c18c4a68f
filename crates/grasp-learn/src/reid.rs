//! Re-identification of lost nodes by class: when the tracker starts a new track
//! while a node of the same class was lost a moment ago, the new track continues
//! that node.
//!
//! Why: an object carried by a hand is often hidden for a few frames and comes back
//! far from where it was lost (the hand kept moving), so the tracker cannot
//! associate it and starts a new id. For the continuous scene graph that is a new
//! node without history: the held object's relations before the grasp and after
//! the release then belong to two nodes and Algorithm 1 finds no action. Tracking
//! appearance-free, the class is the one cue left; in scenes where one instance of
//! a class is lost at a time it is exact, and among several lost candidates the one
//! last seen nearest wins.

use grasp_core::{BBox, ClassId, NodeId, Object};
use std::collections::HashMap;

#[derive(Debug, Clone)]
struct NodeMem {
    votes: grasp_core::Vote<ClassId>,
    last_frame: u64,
    last_box: BBox,
}

/// Maps track ids to node ids, continuing lost nodes (see the module doc).
#[derive(Debug, Clone, Default)]
pub struct ReId {
    /// Frames a lost node can be continued for; 0 turns re-identification off.
    pub window: u64,
    live: HashMap<u64, NodeId>,
    nodes: HashMap<NodeId, NodeMem>,
    next_spare: u64,
}

/// Node ids given when a track's own id is taken (far above any tracker id).
const SPARE_IDS: NodeId = 1 << 40;

impl ReId {
    /// Re-identification over `window` frames (`grasp learn`'s default is 60, see
    /// [`TrackingConfig::reid_window`](crate::TrackingConfig::reid_window)); 0 turns
    /// it off.
    pub fn new(window: u64) -> Self {
        Self {
            window,
            ..Default::default()
        }
    }

    /// Rewrites the track ids of `objects` (all `Some`) into node ids, unique within
    /// the frame.
    pub fn map(&mut self, frame: u64, objects: &mut [Object]) {
        if self.window == 0 {
            return;
        }
        // First the tracks that already have a node, so that a new track can only
        // continue a node nobody continues this frame.
        let mut fresh = Vec::new();
        for (i, o) in objects.iter_mut().enumerate() {
            let Some(tid) = o.id else { continue };
            match self
                .live
                .get(&tid)
                .copied()
                .filter(|n| self.nodes.contains_key(n))
            {
                Some(n) => {
                    self.seen(n, frame, o);
                    o.id = Some(n);
                }
                None => fresh.push(i),
            }
        }
        for i in fresh {
            let o = &mut objects[i];
            let tid = o.id.expect("tracked");
            let n = match self.candidate(frame, o) {
                Some(n) => n,
                // The track's own id, unless an older node already has it.
                None if !self.nodes.contains_key(&tid) => tid,
                None => {
                    self.next_spare += 1;
                    SPARE_IDS + self.next_spare
                }
            };
            // A node is continued by one track only.
            self.live.retain(|_, v| *v != n);
            self.live.insert(tid, n);
            self.seen(n, frame, o);
            o.id = Some(n);
        }
        let window = self.window;
        self.nodes.retain(|_, m| frame - m.last_frame <= window);
        let nodes = &self.nodes;
        self.live.retain(|_, n| nodes.contains_key(n));
    }

    fn seen(&mut self, node: NodeId, frame: u64, o: &Object) {
        let mem = self.nodes.entry(node).or_insert_with(|| NodeMem {
            votes: grasp_core::Vote::new(),
            last_frame: frame,
            last_box: o.bbox,
        });
        mem.votes.add(o.class);
        mem.last_frame = frame;
        mem.last_box = o.bbox;
    }

    /// The lost node of the object's class, not seen this frame, last seen nearest.
    fn candidate(&self, frame: u64, o: &Object) -> Option<NodeId> {
        let (cx, cy) = o.bbox.center();
        self.nodes
            .iter()
            .filter(|(_, m)| {
                m.last_frame < frame
                    && frame - m.last_frame <= self.window
                    && m.votes.majority() == Some(o.class)
            })
            .map(|(&n, m)| {
                let (x, y) = m.last_box.center();
                (n, (x - cx).powi(2) + (y - cy).powi(2))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|(n, _)| n)
    }

    /// Nodes remembered: bounded by the objects seen in the last `window` frames.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// No node is remembered.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(id: u64, class: ClassId, x: f64) -> Object {
        Object {
            id: Some(id),
            class,
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0),
            score: 0.9,
        }
    }

    #[test]
    fn a_new_track_continues_the_lost_node_of_its_class() {
        let mut r = ReId::new(30);
        let mut f = [obj(1, 0, 0.0), obj(2, 1, 100.0)];
        r.map(0, &mut f);
        assert_eq!(f.map(|o| o.id.unwrap()), [1, 2]);
        // track 2 is lost for 10 frames, then the object comes back as track 3
        for k in 1..10 {
            let mut f = [obj(1, 0, 0.0)];
            r.map(k, &mut f);
        }
        let mut f = [obj(1, 0, 0.0), obj(3, 1, 160.0)];
        r.map(10, &mut f);
        assert_eq!(f.map(|o| o.id.unwrap()), [1, 2]);
        // and keeps it
        let mut f = [obj(3, 1, 165.0)];
        r.map(11, &mut f);
        assert_eq!(f[0].id, Some(2));
    }

    #[test]
    fn other_classes_and_old_nodes_are_not_continued() {
        let mut r = ReId::new(5);
        r.map(0, &mut [obj(1, 0, 0.0), obj(2, 1, 50.0)]);
        let mut f = [obj(3, 2, 50.0)]; // another class
        r.map(1, &mut f);
        assert_eq!(f[0].id, Some(3));
        let mut f = [obj(4, 1, 50.0)]; // right class, but lost 9 frames > window
        r.map(10, &mut f);
        assert_eq!(f[0].id, Some(4));
    }

    #[test]
    fn two_new_tracks_never_share_a_node_and_the_nearest_wins() {
        let mut r = ReId::new(30);
        r.map(0, &mut [obj(1, 0, 0.0), obj(2, 0, 100.0)]);
        let mut f = [obj(5, 0, 95.0), obj(6, 0, 3.0)];
        r.map(3, &mut f);
        assert_eq!(f.map(|o| o.id.unwrap()), [2, 1]);
        let mut f = [obj(5, 0, 95.0), obj(6, 0, 3.0), obj(7, 0, 50.0)];
        r.map(4, &mut f);
        assert_eq!(f.map(|o| o.id.unwrap()), [2, 1, 7]);
    }

    #[test]
    fn a_track_that_comes_back_after_its_node_was_continued_gets_a_new_node() {
        let mut r = ReId::new(30);
        r.map(0, &mut [obj(1, 0, 0.0)]);
        // track 1 lost, track 2 continues node 1
        let mut f = [obj(2, 0, 40.0)];
        r.map(5, &mut f);
        assert_eq!(f[0].id, Some(1));
        // track 1 comes back while track 2 is live: ids must stay unique
        let mut f = [obj(1, 0, 0.0), obj(2, 0, 40.0)];
        r.map(6, &mut f);
        let ids = f.map(|o| o.id.unwrap());
        assert_eq!(ids[1], 1);
        assert_ne!(ids[0], ids[1]);
        // and in the other order too
        let mut f = [obj(2, 0, 40.0), obj(1, 0, 0.0)];
        r.map(7, &mut f);
        assert_eq!(f[0].id, Some(1));
        assert_ne!(f[1].id, Some(1));
    }

    #[test]
    fn memory_is_bounded_by_the_window() {
        let mut r = ReId::new(10);
        for k in 0..10_000u64 {
            r.map(k, &mut [obj(k + 1, (k % 3) as u32, 0.0)]);
            assert!(r.len() <= 11);
        }
    }
}
