//! Recall@K and mean Recall@K of a scene-graph model, with graph constraint, by the
//! rules of Scene-Graph-Benchmark's `sgg_eval` (Tang et al.'s Scene-Graph-Benchmark.pytorch,
//! Maelic/SGG-Benchmark):
//!
//! * Per image, the predicted triplets are ranked by triplet score (predicate score
//!   times both detection scores). Graph constraint: one predicate per ordered pair of
//!   boxes, the argmax of its distribution (background left out); when a frame lists a
//!   pair twice, its best triplet counts.
//! * A predicted triplet hits a ground-truth triplet when subject class, predicate and
//!   object class are equal and both boxes overlap the ground truth's with IoU ≥ 0.5
//!   (boxes in pixels with the reference's inclusive `+ 1` convention).
//! * Recall@K of an image: ground-truth triplets hit by the top K predictions over
//!   all its ground-truth triplets. R@K is the mean over the images that have ground-truth
//!   relations (an image with no prediction scores 0).
//! * Mean Recall@K: per predicate, the mean over the images that have it of the
//!   fraction of its triplets hit; mR@K is the sum over all predicates of the ground
//!   truth's vocabulary divided by their number (a predicate no image has counts 0, as
//!   in the reference).
//!
//! Ground truth is COCO-style scene-graph JSON (Maelic/SGG-Benchmark's `RelationDataset`
//! layout, as the IndoorVG COCO-format release): `images` (`id`, `file_name`),
//! `annotations` (`id`, `image_id`, `category_id`, `bbox` `[x, y, w, h]`), `categories`
//! (`id`, `name`), `rel_categories` (`id`, `name`) and `rel_annotations` (`image_id`,
//! `subject_id`, `object_id` naming annotation ids, `predicate_id`); `relations` and
//! `predicate_categories` are accepted as other names of the last two.

use grasp_core::vocab::is_background;
use grasp_core::BBox;
use serde::Deserialize;
use std::collections::HashMap;
use thiserror::Error;

/// The K of Recall@K reported by default.
pub const DEFAULT_KS: [usize; 3] = [20, 50, 100];

/// A ground-truth file that is not the expected layout.
#[derive(Debug, Error)]
pub enum EvalError {
    /// Not JSON of the layout.
    #[error("ground truth: {0}")]
    Json(String),
    /// A reference to something that does not exist.
    #[error("ground truth: {0}")]
    Invalid(String),
}

#[derive(Deserialize)]
struct RawImage {
    id: i64,
    #[serde(default)]
    file_name: Option<String>,
}

#[derive(Deserialize)]
struct RawAnn {
    id: i64,
    image_id: i64,
    category_id: i64,
    bbox: [f64; 4],
}

#[derive(Deserialize)]
struct RawCat {
    id: i64,
    name: String,
}

#[derive(Deserialize)]
struct RawRel {
    image_id: i64,
    subject_id: i64,
    object_id: i64,
    predicate_id: i64,
}

#[derive(Deserialize)]
struct RawGt {
    images: Vec<RawImage>,
    annotations: Vec<RawAnn>,
    categories: Vec<RawCat>,
    #[serde(alias = "predicate_categories")]
    rel_categories: Vec<RawCat>,
    #[serde(alias = "relations")]
    rel_annotations: Vec<RawRel>,
}

/// One triplet with its boxes; classes and predicate as normalised names.
#[derive(Debug, Clone, PartialEq)]
pub struct Triplet {
    /// Subject class.
    pub subject: String,
    /// Subject box.
    pub subject_box: BBox,
    /// Predicate.
    pub predicate: String,
    /// Object class.
    pub object: String,
    /// Object box.
    pub object_box: BBox,
}

/// The ground truth of one image.
#[derive(Debug, Clone)]
pub struct GtImage {
    /// The image's file name (when given).
    pub file_name: Option<String>,
    /// Its triplets.
    pub triplets: Vec<Triplet>,
}

/// A ground-truth set.
#[derive(Debug, Clone)]
pub struct GroundTruth {
    /// Images in file order.
    pub images: Vec<GtImage>,
    /// The predicate vocabulary (background left out), normalised.
    pub predicates: Vec<String>,
}

/// Names compare lower-cased, with `_` and `-` as spaces.
pub fn norm(s: &str) -> String {
    s.trim().to_lowercase().replace(['_', '-'], " ")
}

impl GroundTruth {
    /// Parses the COCO-style JSON.
    ///
    /// # Errors
    ///
    /// [`EvalError::Json`] when the text is not JSON of the layout (the path to the
    /// field in the message); [`EvalError::Invalid`] when it refers to an image,
    /// category or box that does not exist.
    pub fn from_json(text: &str) -> Result<Self, EvalError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let raw: RawGt = serde_path_to_error_lite(de)?;
        let cats: HashMap<i64, String> = raw
            .categories
            .iter()
            .map(|c| (c.id, norm(&c.name)))
            .collect();
        let preds: HashMap<i64, String> = raw
            .rel_categories
            .iter()
            .map(|c| (c.id, norm(&c.name)))
            .collect();
        let mut index: HashMap<i64, usize> = HashMap::new();
        let mut images = Vec::with_capacity(raw.images.len());
        for (i, im) in raw.images.iter().enumerate() {
            if index.insert(im.id, i).is_some() {
                return Err(EvalError::Invalid(format!(
                    "images[{i}]: duplicate id {}",
                    im.id
                )));
            }
            images.push(GtImage {
                file_name: im.file_name.clone(),
                triplets: Vec::new(),
            });
        }
        let mut anns: HashMap<i64, (i64, String, BBox)> = HashMap::new();
        for (i, a) in raw.annotations.iter().enumerate() {
            let [x, y, w, h] = a.bbox;
            if !(x.is_finite()
                && y.is_finite()
                && w.is_finite()
                && h.is_finite()
                && w >= 0.0
                && h >= 0.0)
            {
                return Err(EvalError::Invalid(format!(
                    "annotations[{i}].bbox: {:?} is not [x, y, w, h] with w, h >= 0",
                    a.bbox
                )));
            }
            let cat = cats.get(&a.category_id).ok_or_else(|| {
                EvalError::Invalid(format!(
                    "annotations[{i}].category_id: no category {}",
                    a.category_id
                ))
            })?;
            if !index.contains_key(&a.image_id) {
                return Err(EvalError::Invalid(format!(
                    "annotations[{i}].image_id: no image {}",
                    a.image_id
                )));
            }
            if anns
                .insert(
                    a.id,
                    (a.image_id, cat.clone(), BBox::new(x, y, x + w, y + h)),
                )
                .is_some()
            {
                return Err(EvalError::Invalid(format!(
                    "annotations[{i}]: duplicate id {}",
                    a.id
                )));
            }
        }
        for (i, r) in raw.rel_annotations.iter().enumerate() {
            let end = |id: i64, field: &str| {
                anns.get(&id)
                    .filter(|(img, _, _)| *img == r.image_id)
                    .ok_or_else(|| {
                        EvalError::Invalid(format!(
                            "rel_annotations[{i}].{field}: no annotation {id} in image {}",
                            r.image_id
                        ))
                    })
            };
            let (_, sc, sb) = end(r.subject_id, "subject_id")?;
            let (_, oc, ob) = end(r.object_id, "object_id")?;
            let p = preds.get(&r.predicate_id).ok_or_else(|| {
                EvalError::Invalid(format!(
                    "rel_annotations[{i}].predicate_id: no predicate {}",
                    r.predicate_id
                ))
            })?;
            images[index[&r.image_id]].triplets.push(Triplet {
                subject: sc.clone(),
                subject_box: *sb,
                predicate: p.clone(),
                object: oc.clone(),
                object_box: *ob,
            });
        }
        let predicates = raw
            .rel_categories
            .iter()
            .map(|c| norm(&c.name))
            .filter(|n| !is_background(n))
            .collect();
        Ok(GroundTruth { images, predicates })
    }
}

fn serde_path_to_error_lite(
    de: &mut serde_json::Deserializer<serde_json::de::StrRead>,
) -> Result<RawGt, EvalError> {
    RawGt::deserialize(de).map_err(|e| EvalError::Json(e.to_string()))
}

/// One scored predicted triplet.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// The triplet.
    pub triplet: Triplet,
    /// Its triplet score.
    pub score: f64,
}

/// IoU with the reference's inclusive pixel convention (`x2 - x1 + 1`).
pub fn iou_inclusive(a: &BBox, b: &BBox) -> f64 {
    let iw = (a.x2.min(b.x2) - a.x1.max(b.x1) + 1.0).max(0.0);
    let ih = (a.y2.min(b.y2) - a.y1.max(b.y1) + 1.0).max(0.0);
    let inter = iw * ih;
    let area = |r: &BBox| (r.x2 - r.x1 + 1.0) * (r.y2 - r.y1 + 1.0);
    inter / (area(a) + area(b) - inter)
}

/// Applies the graph constraint (best triplet per ordered pair of boxes, identified
/// by `pair`) and ranks by score.
pub fn rank(mut preds: Vec<(usize, usize, Scored)>) -> Vec<Scored> {
    preds.sort_by(|a, b| b.2.score.total_cmp(&a.2.score));
    let mut seen = std::collections::HashSet::new();
    preds
        .into_iter()
        .filter(|(s, o, _)| seen.insert((*s, *o)))
        .map(|(_, _, t)| t)
        .collect()
}

/// The scores of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SggScores {
    /// The Ks.
    pub ks: Vec<usize>,
    /// R@K, aligned with `ks`.
    pub recall: Vec<f64>,
    /// mR@K, aligned with `ks`.
    pub mean_recall: Vec<f64>,
    /// Per predicate, R@K of its triplets (None when no image has it).
    pub per_predicate: Vec<(String, Vec<Option<f64>>)>,
    /// Images with ground-truth relations (those R@K averages over).
    pub images: usize,
    /// Of those, images with no prediction.
    pub images_unpredicted: usize,
    /// Ground-truth triplets.
    pub gt_triplets: usize,
}

fn hits(gt: &Triplet, p: &Triplet) -> bool {
    gt.predicate == p.predicate
        && gt.subject == p.subject
        && gt.object == p.object
        && iou_inclusive(&gt.subject_box, &p.subject_box) >= 0.5
        && iou_inclusive(&gt.object_box, &p.object_box) >= 0.5
}

/// Scores `preds[i]`, the ranked predictions of ground-truth image `i` (None: no
/// prediction for it).
pub fn evaluate(gt: &GroundTruth, preds: &[Option<Vec<Scored>>], ks: &[usize]) -> SggScores {
    let np = gt.predicates.len();
    let mut recall_sum = vec![0.0; ks.len()];
    // Per predicate and K: sum over images of the fraction hit, and the images.
    let mut pred_sum = vec![vec![0.0; ks.len()]; np];
    let mut pred_images = vec![0usize; np];
    let (mut images, mut unpredicted, mut n_gt) = (0, 0, 0);
    for (i, im) in gt.images.iter().enumerate() {
        if im.triplets.is_empty() {
            continue;
        }
        images += 1;
        n_gt += im.triplets.len();
        let p = preds.get(i).and_then(|p| p.as_ref());
        if p.is_none() {
            unpredicted += 1;
        }
        let p: &[Scored] = p.map_or(&[], |v| v.as_slice());
        // For each ground-truth triplet, the rank of its first hit.
        let first_hit: Vec<Option<usize>> = im
            .triplets
            .iter()
            .map(|g| p.iter().position(|s| hits(g, &s.triplet)))
            .collect();
        let mut counts = vec![0usize; np];
        for g in &im.triplets {
            if let Some(j) = gt.predicates.iter().position(|q| *q == g.predicate) {
                counts[j] += 1;
            }
        }
        for (ki, &k) in ks.iter().enumerate() {
            let hit = first_hit
                .iter()
                .filter(|h| h.is_some_and(|r| r < k))
                .count();
            recall_sum[ki] += hit as f64 / im.triplets.len() as f64;
            for j in 0..np {
                if counts[j] == 0 {
                    continue;
                }
                let h = im
                    .triplets
                    .iter()
                    .zip(&first_hit)
                    .filter(|(g, h)| g.predicate == gt.predicates[j] && h.is_some_and(|r| r < k))
                    .count();
                pred_sum[j][ki] += h as f64 / counts[j] as f64;
            }
        }
        for j in 0..np {
            if counts[j] > 0 {
                pred_images[j] += 1;
            }
        }
    }
    let per_predicate: Vec<(String, Vec<Option<f64>>)> = (0..np)
        .map(|j| {
            let v = (0..ks.len())
                .map(|ki| (pred_images[j] > 0).then(|| pred_sum[j][ki] / pred_images[j] as f64))
                .collect();
            (gt.predicates[j].clone(), v)
        })
        .collect();
    let mean_recall = (0..ks.len())
        .map(|ki| {
            if np == 0 {
                0.0
            } else {
                per_predicate
                    .iter()
                    .map(|(_, v)| v[ki].unwrap_or(0.0))
                    .sum::<f64>()
                    / np as f64
            }
        })
        .collect();
    SggScores {
        ks: ks.to_vec(),
        recall: recall_sum
            .iter()
            .map(|s| if images == 0 { 0.0 } else { s / images as f64 })
            .collect(),
        mean_recall,
        per_predicate,
        images,
        images_unpredicted: unpredicted,
        gt_triplets: n_gt,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-built case, scored by hand with the reference rules.
    ///
    /// Vocabulary: predicates `on`, `holding`, `near` (ids 1..3, background 0).
    /// Image 1: GT `cup on table`, `hand holding cup`, `book on table`.
    /// Image 2: GT `cup on table`, `plate near cup`.
    /// Image 3: no relations (not counted).
    ///
    /// Predictions for image 1, ranked by triplet score:
    ///  1. `hand holding cup`, boxes exact: hits GT 2.
    ///  2. `cup on table` with the cup box shifted so that IoU = 0.4: no hit.
    ///  3. `cup on table` exact: hits GT 1 (rank 3).
    ///  4. `book near table`: wrong predicate.
    ///
    /// With K = 2: image 1 hits 1 of 3 -> 1/3; with K = 3 or more: 2 of 3.
    /// Image 2 has no prediction: 0 for every K.
    /// R@2 = (1/3 + 0) / 2 = 1/6; R@3 = (2/3) / 2 = 1/3.
    /// mR@2: on = mean(image 1: 0 of 2 on-triplets, image 2: 0 of 1) = 0;
    ///        holding = image 1: 1/1 = 1; near = image 2: 0/1 = 0; mR = 1/3.
    /// mR@3: on = mean(1/2, 0) = 1/4; holding 1; near 0; mR = 1.25 / 3.
    #[test]
    fn golden_recall_and_mean_recall() {
        let gt = r#"{
          "images": [{"id": 1, "file_name": "a.png"}, {"id": 2, "file_name": "b.png"}, {"id": 3, "file_name": "c.png"}],
          "categories": [{"id": 1, "name": "hand"}, {"id": 2, "name": "cup"}, {"id": 3, "name": "table"}, {"id": 4, "name": "book"}, {"id": 5, "name": "plate"}],
          "rel_categories": [{"id": 0, "name": "__background__"}, {"id": 1, "name": "on"}, {"id": 2, "name": "holding"}, {"id": 3, "name": "near"}],
          "annotations": [
            {"id": 10, "image_id": 1, "category_id": 1, "bbox": [0, 0, 9, 9]},
            {"id": 11, "image_id": 1, "category_id": 2, "bbox": [20, 0, 9, 9]},
            {"id": 12, "image_id": 1, "category_id": 3, "bbox": [0, 50, 99, 49]},
            {"id": 13, "image_id": 1, "category_id": 4, "bbox": [60, 20, 9, 9]},
            {"id": 20, "image_id": 2, "category_id": 2, "bbox": [0, 0, 9, 9]},
            {"id": 21, "image_id": 2, "category_id": 3, "bbox": [0, 20, 9, 9]},
            {"id": 22, "image_id": 2, "category_id": 5, "bbox": [40, 0, 9, 9]}
          ],
          "rel_annotations": [
            {"image_id": 1, "subject_id": 11, "object_id": 12, "predicate_id": 1},
            {"image_id": 1, "subject_id": 10, "object_id": 11, "predicate_id": 2},
            {"image_id": 1, "subject_id": 13, "object_id": 12, "predicate_id": 1},
            {"image_id": 2, "subject_id": 20, "object_id": 21, "predicate_id": 1},
            {"image_id": 2, "subject_id": 22, "object_id": 20, "predicate_id": 3}
          ]
        }"#;
        let gt = GroundTruth::from_json(gt).unwrap();
        assert_eq!(gt.predicates, ["on", "holding", "near"]);
        let b = BBox::new;
        let t = |s: &str, sb: BBox, p: &str, o: &str, ob: BBox| Triplet {
            subject: s.into(),
            subject_box: sb,
            predicate: p.into(),
            object: o.into(),
            object_box: ob,
        };
        let hand = b(0.0, 0.0, 9.0, 9.0);
        let cup = b(20.0, 0.0, 29.0, 9.0);
        let table = b(0.0, 50.0, 99.0, 99.0);
        // The cup's GT box is 10x10 pixels (inclusive). Shifted right by 6, the overlap
        // is 4x10 = 40 of a union of 160: IoU 0.25.
        let cup_off = b(26.0, 0.0, 35.0, 9.0);
        assert!((iou_inclusive(&cup, &cup_off) - 0.25).abs() < 1e-12);
        let book = b(60.0, 20.0, 69.0, 29.0);
        let scored = |tr, score| Scored { triplet: tr, score };
        let p1 = rank(vec![
            (3, 2, scored(t("book", book, "near", "table", table), 0.1)),
            (1, 2, scored(t("cup", cup, "on", "table", table), 0.5)),
            (0, 1, scored(t("hand", hand, "holding", "cup", cup), 0.9)),
            (4, 2, scored(t("cup", cup_off, "on", "table", table), 0.7)),
            // A second predicate for the pair (hand, cup): the graph constraint keeps
            // only the best.
            (0, 1, scored(t("hand", hand, "near", "cup", cup), 0.05)),
        ]);
        assert_eq!(p1.len(), 4);
        let s = evaluate(&gt, &[Some(p1), None, Some(vec![])], &[2, 3, 20]);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(s.recall[0], 1.0 / 6.0), "{:?}", s.recall);
        assert!(close(s.recall[1], 1.0 / 3.0));
        assert!(close(s.recall[2], 1.0 / 3.0));
        assert!(close(s.mean_recall[0], 1.0 / 3.0), "{:?}", s.mean_recall);
        assert!(close(s.mean_recall[1], 1.25 / 3.0));
        assert_eq!((s.images, s.images_unpredicted, s.gt_triplets), (2, 1, 5));
        assert_eq!(
            s.per_predicate[1],
            ("holding".to_owned(), vec![Some(1.0), Some(1.0), Some(1.0)])
        );
    }

    #[test]
    fn bad_references_are_named() {
        let base = |rel: &str| {
            format!(
                r#"{{"images": [{{"id": 1}}], "categories": [{{"id": 1, "name": "cup"}}], "rel_categories": [{{"id": 1, "name": "on"}}],
                 "annotations": [{{"id": 5, "image_id": 1, "category_id": 1, "bbox": [0, 0, 1, 1]}}], "rel_annotations": [{rel}]}}"#
            )
        };
        let e = GroundTruth::from_json(&base(
            r#"{"image_id": 1, "subject_id": 5, "object_id": 6, "predicate_id": 1}"#,
        ))
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("rel_annotations[0].object_id: no annotation 6"),
            "{e}"
        );
        let e = GroundTruth::from_json(&base(
            r#"{"image_id": 1, "subject_id": 5, "object_id": 5, "predicate_id": 9}"#,
        ))
        .unwrap_err();
        assert!(
            e.to_string().contains("predicate_id: no predicate 9"),
            "{e}"
        );
        assert!(GroundTruth::from_json("{}").is_err());
        let ok = GroundTruth::from_json(&base("")).unwrap();
        assert_eq!(ok.images.len(), 1);
    }
}
