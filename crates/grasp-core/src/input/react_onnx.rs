//! REACT ONNX dumps: `boxes` (N,6) `[x1,y1,x2,y2,label,score]` in the letterboxed
//! 640 frame, `rels` (M,5) `[subj, obj, label, triplet_score, rel_score]`.

use super::check::{check_box, score01, uint};
use super::react::{box_corners, pair_ends, v};
use super::{FrameBuilder, InputError, Location};
use crate::letterbox::Unletterbox;
use crate::model::{BBox, Frame, Object, RelScores, Relation};
use serde_json::{Map, Value};

impl FrameBuilder {
    pub(super) fn react_onnx(
        &mut self,
        obj: &Map<String, Value>,
        mut at: Location,
    ) -> Result<Option<Frame>, InputError> {
        let Some((index, t, classes, predicates)) = self.react_prologue(obj, &mut at)? else {
            return Ok(None);
        };
        // Undo the 640x640 letterbox when the original size is known: the inverse
        // grasp perceive uses for a model's boxes (crate::letterbox).
        let unletterbox = self
            .header
            .image_size
            .map(|[w, h]| Unletterbox::new(w, h, 640.0));
        let boxes = self.rows(obj, "boxes", 6, &at)?;
        let mut objects = Vec::with_capacity(boxes.len());
        for (i, b) in boxes.iter().enumerate() {
            let mut c = box_corners(b, i, &at)?;
            if let Some(u) = &unletterbox {
                c = u.to_original(c);
            }
            let bbox = check_box(BBox::from(c), &at, &|| format!("boxes[{i}]"))?;
            let label = uint(v(&b[4]), &at, &format!("boxes[{i}][4]"))?;
            let name = self.react_name(&classes, label, "class", &at, &format!("boxes[{i}][4]"))?;
            objects.push(Object {
                id: None,
                class: self.class_id(&name),
                bbox,
                score: score01(v(&b[5]), &at, &format!("boxes[{i}][5]"))?,
            });
        }
        let rels = self.rows(obj, "rels", 5, &at)?;
        let mut relations = Vec::with_capacity(rels.len());
        for (i, r) in rels.iter().enumerate() {
            let (s, o) = pair_ends(r, "rels", i, objects.len(), &at)?;
            let label = uint(v(&r[2]), &at, &format!("rels[{i}][2]"))?;
            let name = self.react_name(
                &predicates,
                label,
                "predicate",
                &at,
                &format!("rels[{i}][2]"),
            )?;
            let predicate = self.pred_id(&name);
            let score = score01(v(&r[4]), &at, &format!("rels[{i}][4]"))?;
            score01(v(&r[3]), &at, &format!("rels[{i}][3]"))?;
            if s != o {
                relations.push(Relation {
                    subject: s,
                    object: o,
                    scores: RelScores::Single {
                        predicate,
                        score,
                        layer: None,
                    },
                });
            }
        }
        Ok(Some(Frame {
            index,
            t,
            objects,
            relations,
        }))
    }
}
