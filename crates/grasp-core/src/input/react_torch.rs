//! REACT / SGG-Benchmark PyTorch post-processor dumps: `boxes` (N,4) xyxy,
//! `pred_labels` (N,) 1-based, `pred_scores` (N,), `rel_pair_idxs` (R,2) and
//! `pred_rel_scores` (R,C+1) with background in column 0.

use super::check::{array, check_box, invalid, is_background, score01, uint};
use super::react::{box_corners, pair_ends, v};
use super::{FrameBuilder, InputError, Location};
use crate::model::{BBox, Dist, Frame, Object, RelScores, Relation};
use serde_json::{Map, Value};

impl FrameBuilder {
    pub(super) fn react_torch(
        &mut self,
        obj: &Map<String, Value>,
        mut at: Location,
    ) -> Result<Option<Frame>, InputError> {
        let Some((index, t, classes, predicates)) = self.react_prologue(obj, &mut at)? else {
            return Ok(None);
        };
        let boxes = self.rows(obj, "boxes", 4, &at)?;
        let labels = match obj.get("pred_labels") {
            Some(v) => array(v, &at, "pred_labels")?,
            None => return Err(invalid(&at, "pred_labels", "missing")),
        };
        // Scores default to 1 when the dump has none.
        let scores = match obj.get("pred_scores") {
            Some(v) => Some(array(v, &at, "pred_scores")?),
            None => None,
        };
        let n_scores = scores.map_or(labels.len(), |s| s.len());
        if labels.len() != boxes.len() || n_scores != boxes.len() {
            return Err(invalid(
                &at,
                "pred_labels",
                format!(
                    "{} boxes, {} labels, {} scores: they must be equal",
                    boxes.len(),
                    labels.len(),
                    n_scores
                ),
            ));
        }
        let mut objects = Vec::with_capacity(boxes.len());
        for (i, b) in boxes.iter().enumerate() {
            let c = box_corners(b, i, &at)?;
            let bbox = check_box(BBox::from(c), &at, &|| format!("boxes[{i}]"))?;
            let label = uint(v(&labels[i]), &at, &format!("pred_labels[{i}]"))?;
            let name =
                self.react_name(&classes, label, "class", &at, &format!("pred_labels[{i}]"))?;
            objects.push(Object {
                id: None,
                class: self.class_id(&name),
                bbox,
                score: match scores {
                    Some(sc) => score01(v(&sc[i]), &at, &format!("pred_scores[{i}]"))?,
                    None => 1.0,
                },
            });
        }
        let pairs = self.rows(obj, "rel_pair_idxs", 2, &at)?;
        let rel_scores = self.rows(obj, "pred_rel_scores", 0, &at)?;
        if pairs.len() != rel_scores.len() {
            return Err(invalid(
                &at,
                "pred_rel_scores",
                format!(
                    "{} rows for {} pairs in rel_pair_idxs",
                    rel_scores.len(),
                    pairs.len()
                ),
            ));
        }
        // Column 0 is background; columns 1..=C are the predicates. A predicate list
        // that starts with a background entry is indexed by column directly.
        let pred_ids: Vec<u32> = predicates
            .iter()
            .filter(|p| !is_background(p))
            .map(|p| self.pred_id(p))
            .collect();
        let pred_ids = self.lists.share(&pred_ids);
        let mut relations = Vec::with_capacity(pairs.len());
        for (i, (pair, row)) in pairs.iter().zip(&rel_scores).enumerate() {
            let (s, o) = pair_ends(pair, "rel_pair_idxs", i, objects.len(), &at)?;
            if row.len() != pred_ids.len() + 1 {
                return Err(invalid(
                    &at,
                    format!("pred_rel_scores[{i}]"),
                    format!(
                        "{} columns, expected {} (background + {} predicates)",
                        row.len(),
                        pred_ids.len() + 1,
                        pred_ids.len()
                    ),
                ));
            }
            let mut d = Vec::with_capacity(pred_ids.len());
            for (j, x) in row.iter().enumerate().skip(1) {
                d.push(score01(v(x), &at, &format!("pred_rel_scores[{i}][{j}]"))?);
            }
            if s != o {
                relations.push(Relation {
                    subject: s,
                    object: o,
                    scores: RelScores::Dist(Dist::new(pred_ids.clone(), d)),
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
