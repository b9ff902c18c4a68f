//! OC-SORT as the learner's [`Tracker`]: persistent node ids for streams that come
//! without them (paper III-B: "a Multi-Object Tracking algorithm is used to
//! associate a tracking ID to each object").
//!
//! Settings suited to scene graphs (the defaults of [`TrackingConfig`]): one tracker
//! per class ([`Grouping::PerClass`]), so a hand never takes over the detection of
//! the object it holds (a mislabeled detection is a miss for its own track, which
//! coasts); `max_age` 60 frames so an object occluded by the hand for two seconds
//! keeps its id; `det_thresh` 0.5 so that a true object seen at a modest score still
//! starts a track; BYTE on, so low-score detections of a known object keep it alive;
//! and re-identification ([`crate::reid`]) over 60 frames, so an object that comes
//! back from the hand far from where it was lost continues its node. Everything else
//! is the reference default. [`Grouping::All`] is OC-SORT's class-agnostic mode,
//! where a detector's label flicker (fork / spoon) cannot split an object into two
//! nodes (the continuous graph keeps each node's majority label).

use crate::learner::Tracker;
use grasp_core::{Frame, NodeId, Vocab};
use grasp_track::{
    ClassAwareOcSort, ConfigError, Detection, MultiObjectTracker, OcSort, OcSortConfig, Track,
};
use serde::{Deserialize, Serialize};

/// Which detections share one OC-SORT tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Grouping {
    /// One tracker for everything (OC-SORT's class-agnostic mode).
    All,
    /// One tracker for the agents and one for the objects: a hand never takes over
    /// the detection of the object it holds, and an object's label flicker (fork /
    /// spoon) still keeps one node.
    AgentsApart,
    /// One tracker per class (boxmot's per-class mode).
    #[default]
    PerClass,
}

/// Tracker parameters for `grasp learn`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingConfig {
    /// Which detections share one tracker (default [`Grouping::PerClass`]).
    pub grouping: Grouping,
    /// Frames a lost node can be continued by a new track of its class (see
    /// [`crate::reid`]); 0 turns re-identification off.
    pub reid_window: u64,
    /// OC-SORT's own parameters: the reference defaults except `det_thresh` 0.5,
    /// `max_age` 60 frames and BYTE on.
    pub ocsort: OcSortConfig,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            grouping: Grouping::PerClass,
            reid_window: 60,
            ocsort: OcSortConfig {
                det_thresh: 0.5,
                max_age: 60,
                use_byte: true,
                ..OcSortConfig::default()
            },
        }
    }
}

/// OC-SORT over the frames' detections.
pub struct OcSortTracker {
    inner: Box<dyn MultiObjectTracker + Send>,
    grouping: Grouping,
    /// Agent class names, for [`Grouping::AgentsApart`], and their ids once the
    /// vocabulary has them.
    agent_names: Vec<String>,
    agents: Vec<u32>,
    resolved: usize,
    dets: Vec<Detection>,
    tracks: Vec<Track>,
    reid: crate::reid::ReId,
}

impl OcSortTracker {
    /// `agent_classes`: the classes [`Grouping::AgentsApart`] tracks apart.
    ///
    /// # Errors
    ///
    /// The OC-SORT configuration's [`ConfigError`] when a parameter is out of its range.
    pub fn new(cfg: &TrackingConfig, agent_classes: &[String]) -> Result<Self, ConfigError> {
        let inner: Box<dyn MultiObjectTracker + Send> = match cfg.grouping {
            Grouping::All => Box::new(OcSort::new(cfg.ocsort.clone())?),
            Grouping::AgentsApart | Grouping::PerClass => {
                Box::new(ClassAwareOcSort::new(cfg.ocsort.clone())?)
            }
        };
        Ok(Self {
            inner,
            grouping: cfg.grouping,
            agent_names: agent_classes.to_vec(),
            agents: Vec::new(),
            resolved: usize::MAX,
            dets: Vec::new(),
            tracks: Vec::new(),
            reid: crate::reid::ReId::new(cfg.reid_window),
        })
    }
}

impl Tracker for OcSortTracker {
    /// Gives each detection the id of the track it was matched to; detections that
    /// no output track claims this frame (unconfirmed new tracks) are dropped.
    fn assign(&mut self, frame: &mut Frame, vocab: &Vocab) {
        if self.resolved != vocab.classes.len() {
            self.agents = self
                .agent_names
                .iter()
                .filter_map(|n| vocab.classes.get(n))
                .collect();
            self.resolved = vocab.classes.len();
        }
        self.dets.clear();
        let (grouping, agents) = (self.grouping, &self.agents);
        self.dets.extend(frame.objects.iter().map(|o| Detection {
            bbox: o.bbox.to_array(),
            score: o.score,
            class: match grouping {
                Grouping::All => Some(o.class),
                Grouping::AgentsApart => Some(u32::from(agents.contains(&o.class))),
                Grouping::PerClass => Some(o.class),
            },
        }));
        self.inner.update_into(&self.dets, &mut self.tracks);
        let mut ids: Vec<Option<NodeId>> = vec![None; frame.objects.len()];
        for t in &self.tracks {
            if let Some(i) = t.det_index {
                ids[i] = Some(t.id);
            }
        }
        for (o, id) in frame.objects.iter_mut().zip(&ids) {
            o.id = *id;
        }
        frame.retain_objects(|o| o.id.is_some());
        self.reid.map(frame.index, &mut frame.objects);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::{BBox, Object};

    fn frame(k: u64, boxes: &[[f64; 4]]) -> Frame {
        Frame {
            index: k,
            t: k as f64 / 30.0,
            objects: boxes
                .iter()
                .enumerate()
                .map(|(i, b)| Object {
                    id: None,
                    class: i as u32 % 2,
                    bbox: BBox::from(*b),
                    score: 0.9,
                })
                .collect(),
            relations: vec![],
        }
    }

    #[test]
    fn class_agnostic_ids_persist_while_objects_move_and_labels_flicker() {
        for grouping in [Grouping::All, Grouping::AgentsApart] {
            flicker(grouping);
        }
    }

    #[test]
    fn per_class_ids_persist_through_occasional_label_errors() {
        // Per class, a mislabeled detection is a miss for the object's own track
        // (which coasts; OC-SORT outputs it again after min_hits new matches) and a
        // one-frame track of the other class that min_hits keeps from being output.
        let mut t = OcSortTracker::new(&TrackingConfig::default(), &[]).unwrap();
        let vocab = Vocab::default();
        let mut ids_of_0 = std::collections::BTreeSet::new();
        let mut outputs = 0;
        for k in 0..60u64 {
            let mut f = frame(
                k,
                &[
                    [10.0 + k as f64, 10.0, 50.0 + k as f64, 50.0],
                    [200.0, 200.0, 260.0, 260.0],
                ],
            );
            if k % 10 == 5 {
                f.objects[0].class = 7;
            }
            t.assign(&mut f, &vocab);
            for o in &f.objects {
                if o.bbox.x1 < 150.0 {
                    assert_ne!(
                        o.class, 7,
                        "frame {k}: a mislabeled one-frame track was output"
                    );
                    ids_of_0.insert(o.id.unwrap());
                    outputs += 1;
                }
            }
        }
        assert_eq!(ids_of_0.len(), 1, "{ids_of_0:?}");
        assert!(outputs >= 40, "{outputs}");
    }

    fn flicker(grouping: Grouping) {
        let mut t = OcSortTracker::new(
            &TrackingConfig {
                grouping,
                ..Default::default()
            },
            &[],
        )
        .unwrap();
        let vocab = Vocab::default();
        let mut first = None;
        for k in 0..40u64 {
            let dx = k as f64 * 2.0;
            let mut f = frame(
                k,
                &[
                    [10.0 + dx, 10.0, 50.0 + dx, 50.0],
                    [200.0, 200.0, 260.0, 260.0],
                ],
            );
            // the label of object 0 flickers every third frame
            if k % 3 == 0 {
                f.objects[0].class = 7;
            }
            t.assign(&mut f, &vocab);
            let ids: Vec<_> = f.objects.iter().map(|o| o.id.unwrap()).collect();
            assert_eq!(ids.len(), 2, "frame {k}");
            assert_ne!(ids[0], ids[1]);
            match &first {
                None => first = Some(ids),
                Some(f0) => assert_eq!(&ids, f0, "frame {k}"),
            }
        }
    }
}
