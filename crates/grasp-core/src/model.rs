//! Plain data types of one frame of perception: the input of the multi-layer scene
//! graph (paper III-A, `v = (b, c, w)` for nodes, scored predicates for pairs).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// Interned class label (see [`crate::Vocab`]).
pub type ClassId = u32;
/// Interned relation predicate (see [`crate::Vocab`]).
pub type PredId = u32;
/// Persistent node id: the track id of an object (paper III-B, `v = (b, c, w, i)`).
pub type NodeId = u64;

/// An axis-aligned box in pixels, `[x1, y1, x2, y2]` with `x1 <= x2`, `y1 <= y2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 4]", into = "[f64; 4]")]
pub struct BBox {
    /// Left edge.
    pub x1: f64,
    /// Top edge (y grows downwards).
    pub y1: f64,
    /// Right edge.
    pub x2: f64,
    /// Bottom edge.
    pub y2: f64,
}

impl BBox {
    /// A box from its corners (not checked: the readers check `x1 <= x2`, `y1 <= y2`).
    pub const fn new(x1: f64, y1: f64, x2: f64, y2: f64) -> Self {
        Self { x1, y1, x2, y2 }
    }
    /// `x2 - x1` (negative for an inverted box).
    pub fn width(&self) -> f64 {
        self.x2 - self.x1
    }
    /// `y2 - y1` (negative for an inverted box).
    pub fn height(&self) -> f64 {
        self.y2 - self.y1
    }
    /// The area, 0 for an empty or inverted box.
    pub fn area(&self) -> f64 {
        self.width().max(0.0) * self.height().max(0.0)
    }
    /// The centre point, the anchor of the QSR directions.
    pub fn center(&self) -> (f64, f64) {
        ((self.x1 + self.x2) * 0.5, (self.y1 + self.y2) * 0.5)
    }
    /// The area the two boxes share (0 when they do not overlap).
    pub fn intersection(&self, other: &BBox) -> f64 {
        let iw = (self.x2.min(other.x2) - self.x1.max(other.x1)).max(0.0);
        let ih = (self.y2.min(other.y2) - self.y1.max(other.y1)).max(0.0);
        iw * ih
    }

    /// Intersection over union; 0 when both boxes are empty.
    pub fn iou(&self, other: &BBox) -> f64 {
        let iw = (self.x2.min(other.x2) - self.x1.max(other.x1)).max(0.0);
        let ih = (self.y2.min(other.y2) - self.y1.max(other.y1)).max(0.0);
        let inter = iw * ih;
        let union = self.area() + other.area() - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }
    /// `[x1, y1, x2, y2]`, the serialised form.
    pub fn to_array(self) -> [f64; 4] {
        [self.x1, self.y1, self.x2, self.y2]
    }
}

impl From<[f64; 4]> for BBox {
    fn from(a: [f64; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }
}

impl From<BBox> for [f64; 4] {
    fn from(b: BBox) -> Self {
        b.to_array()
    }
}

/// The four relation layers of the multi-layer scene graph (paper III-A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layer {
    /// Agent actions and affordances: holding, using, eating.
    Functional,
    /// Spatial relations: on, in, next to, left of, above.
    Topological,
    /// Part-whole: part of, has.
    PartWhole,
    /// Non-invariant attributes: wearing.
    Attributive,
}

impl Layer {
    /// The four layers of the multi-layer graph, in [`Layer::index`] order.
    pub const ALL: [Layer; 4] = [
        Layer::Functional,
        Layer::Topological,
        Layer::PartWhole,
        Layer::Attributive,
    ];

    /// Dense index, for per-layer arrays.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The layer's name in layer tables and reports (`part_whole`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Layer::Functional => "functional",
            Layer::Topological => "topological",
            Layer::PartWhole => "part_whole",
            Layer::Attributive => "attributive",
        }
    }

    /// Parses the snake_case name, also accepting `part-whole` and `partwhole`.
    /// Compares in place, without allocating: the readers call it per relation.
    pub fn parse(s: &str) -> Option<Layer> {
        // Lowercased, with `-` and ` ` read as `_` (each one byte, so lengths agree).
        let norm = |c: u8| match c {
            b'-' | b' ' => b'_',
            c => c.to_ascii_lowercase(),
        };
        let is = |name: &str| {
            s.len() == name.len() && s.bytes().zip(name.bytes()).all(|(a, b)| norm(a) == b)
        };
        if is("functional") {
            Some(Layer::Functional)
        } else if is("topological") {
            Some(Layer::Topological)
        } else if is("part_whole") || is("partwhole") {
            Some(Layer::PartWhole)
        } else if is("attributive") {
            Some(Layer::Attributive)
        } else {
            None
        }
    }
}

impl fmt::Display for Layer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One detected object in a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Track id when the input carries one; `None` until the tracker assigns it.
    pub id: Option<NodeId>,
    /// The detector's class label, interned in the stream's [`crate::Vocab`].
    pub class: ClassId,
    /// The detection box in pixels.
    pub bbox: BBox,
    /// Detector confidence in [0, 1].
    pub score: f64,
}

/// The scores of one ordered pair.
#[derive(Debug, Clone, PartialEq)]
pub enum RelScores {
    /// One predicate, as REACT's ONNX export or a hand-written stream gives. `layer`
    /// forces the layer; else the layer table decides.
    Single {
        /// The predicate.
        predicate: PredId,
        /// Its confidence in [0, 1].
        score: f64,
        /// The layer, when the input forces one.
        layer: Option<Layer>,
    },
    /// A full predicate distribution, from which the per-layer argmax picks one
    /// predicate per layer (paper III-A).
    Dist(Dist),
}

/// A full predicate distribution of one ordered pair, stored by columns: the scores
/// contiguous, the predicates given by position in a list that the relations of a
/// stream share.
///
/// Models score every pair over the same predicates in the same order, so the list is
/// one allocation for all of them (cloning the [`Arc`] does not allocate) and the
/// per-layer argmax of the frame graph can prepare its per-layer positions once per
/// list and run over plain `f64`s. The order is the distribution order: ties between
/// scores go to the earlier position. A predicate may appear more than once.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dist {
    /// The predicates, in distribution order.
    pub preds: Arc<[PredId]>,
    /// `scores[i]` is the score of `preds[i]`. The two have the same length
    /// ([`Dist::new`] checks it); positions past the shorter one are ignored.
    pub scores: Vec<f64>,
}

impl Dist {
    /// A distribution over `preds`, `scores[i]` the score of `preds[i]`.
    ///
    /// # Panics
    /// When the lengths differ.
    pub fn new(preds: Arc<[PredId]>, scores: Vec<f64>) -> Self {
        assert_eq!(
            preds.len(),
            scores.len(),
            "a distribution needs one score per predicate"
        );
        Self { preds, scores }
    }

    /// A distribution from `(predicate, score)` pairs, with a list of its own (for
    /// tests and one-off producers; a stream shares one list, see [`Dist`]).
    pub fn from_pairs(pairs: impl IntoIterator<Item = (PredId, f64)>) -> Self {
        let (preds, scores): (Vec<PredId>, Vec<f64>) = pairs.into_iter().unzip();
        Self {
            preds: preds.into(),
            scores,
        }
    }

    /// The `(predicate, score)` pairs in distribution order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (PredId, f64)> + '_ {
        self.preds.iter().copied().zip(self.scores.iter().copied())
    }

    /// The number of `(predicate, score)` pairs.
    pub fn len(&self) -> usize {
        self.preds.len().min(self.scores.len())
    }

    /// True for a distribution without predicates.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Scores of the relations from `subject` to `object`.
///
/// `subject` and `object` index into the frame's `objects` (positions, not ids):
/// the readers resolve ids to positions so that every later stage works the same
/// whether or not the input carried track ids.
#[derive(Debug, Clone, PartialEq)]
pub struct Relation {
    /// Position of the subject in the frame's `objects`.
    pub subject: usize,
    /// Position of the object in the frame's `objects`.
    pub object: usize,
    /// The predicate score(s) of the pair.
    pub scores: RelScores,
}

/// A relation instance `<subject, predicate, object>` between two persistent nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Triple {
    /// The subject node (for an action trigger: the agent).
    pub subject: NodeId,
    /// The predicate, interned in the stream's vocabulary.
    pub predicate: PredId,
    /// The object node.
    pub object: NodeId,
}

/// One frame of perception. The default is an empty frame 0 at time 0, for a reader
/// to fill ([`crate::input::FrameReader::next_into`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// Frame number, strictly increasing along a stream.
    pub index: u64,
    /// Time in seconds.
    pub t: f64,
    /// The detections of the frame; relations refer to them by position.
    pub objects: Vec<Object>,
    /// Relation scores between ordered pairs of `objects`.
    pub relations: Vec<Relation>,
}

impl Frame {
    /// Keeps the objects for which `keep` is true and drops the relations that touch
    /// the others, renumbering the positions the relations refer to.
    ///
    /// `keep` is called once per object, in order. Allocates only when an object goes
    /// (the learner calls it on every frame of a stream).
    pub fn retain_objects(&mut self, mut keep: impl FnMut(&Object) -> bool) {
        let Some(first) = self.objects.iter().position(|o| !keep(o)) else {
            return;
        };
        let mut map: Vec<Option<usize>> = Vec::with_capacity(self.objects.len());
        map.extend((0..first).map(Some));
        map.push(None);
        let mut n = first;
        for o in &self.objects[first + 1..] {
            if keep(o) {
                map.push(Some(n));
                n += 1;
            } else {
                map.push(None);
            }
        }
        let mut i = 0;
        self.objects.retain(|_| {
            i += 1;
            map[i - 1].is_some()
        });
        self.relations
            .retain_mut(|r| match (map[r.subject], map[r.object]) {
                (Some(s), Some(o)) => {
                    r.subject = s;
                    r.object = o;
                    true
                }
                _ => false,
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_half_overlap() {
        let a = BBox::new(0.0, 0.0, 2.0, 2.0);
        let b = BBox::new(1.0, 0.0, 3.0, 2.0);
        assert!((a.iou(&b) - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(a.iou(&BBox::new(5.0, 5.0, 6.0, 6.0)), 0.0);
    }

    #[test]
    fn retain_objects_renumbers_relations() {
        let obj = |c| Object {
            id: None,
            class: c,
            bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
            score: c as f64 / 10.0,
        };
        let rel = |s, o| Relation {
            subject: s,
            object: o,
            scores: RelScores::Dist(Dist::default()),
        };
        let mut f = Frame {
            index: 0,
            t: 0.0,
            objects: vec![obj(1), obj(5), obj(9)],
            relations: vec![rel(0, 1), rel(2, 0), rel(1, 2)],
        };
        f.retain_objects(|o| o.score > 0.2);
        assert_eq!(f.objects.len(), 2);
        // (1, 2) survives and becomes (0, 1); the two relations touching object 0 go.
        assert_eq!(f.relations, vec![rel(0, 1)]);
    }

    #[test]
    fn layer_names_round_trip() {
        for l in Layer::ALL {
            assert_eq!(Layer::parse(l.as_str()), Some(l));
        }
        assert_eq!(Layer::parse("part-whole"), Some(Layer::PartWhole));
        assert_eq!(Layer::parse("spatial"), None);
    }
}
