//! Model outputs to detections and relations in the original image's pixels.
//!
//! * REACT / REACT++ exports (Scene-Graph-Benchmark): `boxes` (N, 6)
//!   `[x1, y1, x2, y2, label, score]` and `rels` (M, 5)
//!   `[subject, object, label, triplet_score, rel_score]`, in the letterboxed frame,
//!   labels 1-based. The stock export keeps one predicate per pair (its argmax); a model
//!   may add an output with the full predicate distribution (M, C + 1), background in
//!   column 0, so that the multi-layer graph can take the best predicate of each layer
//!   (paper III-A) instead of the single argmax.
//! * Ultralytics YOLO exports: one output (1, 4 + nc, anchors), per anchor the box
//!   centre, width and height and the nc class scores; no NMS inside ([`crate::nms`]).

use crate::letterbox::Letterbox;
use crate::meta::Labels;
use crate::nms::{nms, Candidate};
use grasp_core::{BBox, ClassId, Dist, Frame, Object, PredId, RelScores, Relation};
use std::sync::Arc;
use thiserror::Error;

/// An output that does not have the layout its model kind promises.
#[derive(Debug, Error, PartialEq)]
#[error("output {output:?}: {what}")]
pub struct DecodeError {
    /// The output's name.
    pub output: String,
    /// What was wrong (with the row and column when one value was).
    pub what: String,
}

fn derr(output: &str, what: impl Into<String>) -> DecodeError {
    DecodeError {
        output: output.to_owned(),
        what: what.into(),
    }
}

/// One detected object.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The box in the original image's pixels.
    pub bbox: BBox,
    /// Index of the class in the model's class names.
    pub class: usize,
    /// Detection score.
    pub score: f32,
}

impl Detection {
    /// A detection whose box `c` (corners in the letterboxed frame, checked by
    /// [`corners`]) goes back to the original image's pixels: the one mapping of
    /// REACT's and YOLO's boxes.
    fn mapped(lb: &Letterbox, c: [f32; 4], class: usize, score: f32) -> Detection {
        Detection {
            bbox: lb.to_original(c),
            class,
            score,
        }
    }
}

/// The corners `[x1, y1, x2, y2]` of a box of `output` when they are finite and
/// ordered; `at` names the row in the error.
fn corners(output: &str, at: &str, c: [f32; 4]) -> Result<[f32; 4], DecodeError> {
    if let Some(k) = c.iter().position(|v| !v.is_finite()) {
        return Err(derr(
            output,
            format!("{at}[{k}] = {}: not a finite number", c[k]),
        ));
    }
    if c[2] < c[0] || c[3] < c[1] {
        return Err(derr(output, format!("{at}: x2 < x1 or y2 < y1 ({c:?})")));
    }
    Ok(c)
}

/// The scores of one relation.
#[derive(Debug, Clone, PartialEq)]
pub enum RelScoresOut {
    /// One predicate (index in the model's predicate names) and its score.
    Single {
        /// Predicate index.
        predicate: usize,
        /// The predicate's score (REACT's `rel_score`).
        score: f32,
    },
    /// A score per predicate, aligned with the model's predicate names (background
    /// left out).
    Dist(Vec<f32>),
}

/// One relation between two detections of the same frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RelationOut {
    /// Index of the subject in [`Detections::objects`].
    pub subject: usize,
    /// Index of the object.
    pub object: usize,
    /// Its predicate scores.
    pub scores: RelScoresOut,
    /// The triplet's score (predicate score times both detection scores): the order
    /// of the relations, best first.
    pub triplet_score: f32,
}

/// What a model saw in one image.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Detections {
    /// Objects, best first.
    pub objects: Vec<Detection>,
    /// Relations, best triplet first.
    pub relations: Vec<RelationOut>,
}

impl Detections {
    /// Keeps the `cap` highest-scoring objects (the earlier of equal scores), in their
    /// order; the relations naming a dropped object go. Returns how many objects were
    /// dropped.
    pub fn keep_best(&mut self, cap: usize) -> usize {
        let n = self.objects.len();
        if n <= cap {
            return 0;
        }
        let mut order: Vec<usize> = (0..n).collect();
        // Stable: among equal scores the earlier objects stay.
        order.sort_by(|&a, &b| self.objects[b].score.total_cmp(&self.objects[a].score));
        let mut new_index = vec![None; n];
        let mut keep = vec![false; n];
        for &i in &order[..cap] {
            keep[i] = true;
        }
        let mut next = 0;
        for (i, k) in keep.iter().enumerate() {
            if *k {
                new_index[i] = Some(next);
                next += 1;
            }
        }
        let mut i = 0;
        self.objects.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        self.relations
            .retain_mut(|r| match (new_index[r.subject], new_index[r.object]) {
                (Some(s), Some(o)) => {
                    r.subject = s;
                    r.object = o;
                    true
                }
                _ => false,
            });
        n - cap
    }

    /// The frame of grasp's data model: classes and predicates mapped through the ids
    /// the model's names were interned to (`class_ids[i]` for class name `i`).
    pub fn to_frame(
        &self,
        index: u64,
        t: f64,
        class_ids: &[ClassId],
        pred_ids: &[PredId],
    ) -> Frame {
        let objects = self
            .objects
            .iter()
            .map(|d| Object {
                id: None,
                class: class_ids[d.class],
                bbox: d.bbox,
                score: widen(d.score),
            })
            .collect();
        // The predicate list the frame's distributions share (a model gives them all
        // the same length).
        let mut list: Option<Arc<[PredId]>> = None;
        let relations = self
            .relations
            .iter()
            .map(|r| Relation {
                subject: r.subject,
                object: r.object,
                scores: match &r.scores {
                    RelScoresOut::Single { predicate, score } => RelScores::Single {
                        predicate: pred_ids[*predicate],
                        score: widen(*score),
                        layer: None,
                    },
                    RelScoresOut::Dist(d) => {
                        let preds = match &list {
                            Some(l) if l.len() == d.len() => l.clone(),
                            _ => list.insert(pred_ids[..d.len()].into()).clone(),
                        };
                        RelScores::Dist(Dist::new(preds, d.iter().map(|&s| widen(s)).collect()))
                    }
                },
            })
            .collect();
        Frame {
            index,
            t,
            objects,
            relations,
        }
    }
}

/// An f32 as the f64 of its shortest decimal form (0.9f32 becomes 0.9, not
/// 0.8999999761581421), so that the JSON carries the model's value as written.
pub fn widen(x: f32) -> f64 {
    if x.is_finite() {
        x.to_string().parse().unwrap_or(f64::from(x))
    } else {
        f64::from(x)
    }
}

/// A tensor as the runtime hands it out: its shape and its values, row-major.
#[derive(Debug, Clone, Copy)]
pub struct TensorView<'a> {
    /// Dimensions.
    pub shape: &'a [i64],
    /// Values.
    pub data: &'a [f32],
}

/// Rows of a 2-D output (a leading batch dimension of 1 is accepted) with `cols` columns
/// (None: any).
fn rows<'a>(
    name: &str,
    t: TensorView<'a>,
    cols: Option<usize>,
) -> Result<(usize, usize, &'a [f32]), DecodeError> {
    let dims: Vec<i64> = match t.shape {
        [1, r, c] => vec![*r, *c],
        [r, c] => vec![*r, *c],
        s => {
            return Err(derr(
                name,
                format!("expected a 2-D tensor (rows, columns), found shape {s:?}"),
            ))
        }
    };
    let (r, c) = (dims[0].max(0) as usize, dims[1].max(0) as usize);
    if let Some(want) = cols {
        if c != want && r > 0 {
            return Err(derr(
                name,
                format!("expected {want} columns, found shape {:?}", t.shape),
            ));
        }
    }
    if t.data.len() != r * c {
        return Err(derr(
            name,
            format!("shape {:?} but {} values", t.shape, t.data.len()),
        ));
    }
    Ok((r, c, t.data))
}

fn finite(name: &str, row: usize, col: usize, v: f32) -> Result<f32, DecodeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(derr(
            name,
            format!("[{row}][{col}] = {v}: not a finite number"),
        ))
    }
}

fn index(name: &str, row: usize, col: usize, v: f32) -> Result<usize, DecodeError> {
    let v = finite(name, row, col, v)?;
    if v < 0.0 || v.fract() != 0.0 || v > u32::MAX as f32 {
        return Err(derr(
            name,
            format!("[{row}][{col}] = {v}: expected a non-negative integer"),
        ));
    }
    Ok(v as usize)
}

/// The decoder of REACT exports.
#[derive(Debug, Clone)]
pub struct ReactDecoder {
    /// Object classes (`obj_classes`), by 1-based label.
    pub obj: Labels,
    /// Predicates (`rel_classes`), by 1-based label, background at 0.
    pub rel: Labels,
    /// Boxes scoring below are dropped (REACT's demo: 0.4).
    pub box_threshold: f32,
    /// Relations whose triplet score is below are dropped (REACT's demo: 0.05).
    pub rel_threshold: f32,
}

impl ReactDecoder {
    /// Class names, in the order [`Detection::class`] indexes them.
    pub fn class_names(&self) -> Vec<String> {
        self.obj.names().map(str::to_owned).collect()
    }

    /// Predicate names, in the order predicate indices use them.
    pub fn predicate_names(&self) -> Vec<String> {
        self.rel.names().map(str::to_owned).collect()
    }

    /// Decodes one image's outputs. `dist`, when the model has it, is the (M, C + 1)
    /// predicate distribution aligned with `rels`.
    ///
    /// # Errors
    ///
    /// [`DecodeError`] naming the output when a tensor does not have the REACT layout:
    /// its shape, a value that is not finite, a score outside [0, 1], a box not ordered,
    /// a label or an object index out of range.
    pub fn decode(
        &self,
        boxes: TensorView,
        rels: TensorView,
        dist: Option<TensorView>,
        lb: &Letterbox,
    ) -> Result<Detections, DecodeError> {
        let (n, _, b) = rows("boxes", boxes, Some(6))?;
        let n_obj = self.obj.names().count();
        let mut kept = vec![None; n];
        let mut out = Detections::default();
        for i in 0..n {
            let r = &b[i * 6..i * 6 + 6];
            let label = index("boxes", i, 4, r[4])?;
            let score = finite("boxes", i, 5, r[5])?;
            if !(0.0..=1.0).contains(&score) {
                return Err(derr(
                    "boxes",
                    format!("[{i}][5] = {score}: a score must be in [0, 1]"),
                ));
            }
            if score < self.box_threshold {
                continue;
            }
            let class = self.obj.index(label).ok_or_else(|| {
                derr(
                    "boxes",
                    format!("[{i}][4] = {label}: no such class in obj_classes ({n_obj} names, labels 1-based)"),
                )
            })?;
            // Boxes below the threshold are not checked: exports fill absent
            // classes with anything (the tiny test models: an inverted box).
            let c = corners("boxes", &format!("[{i}]"), [r[0], r[1], r[2], r[3]])?;
            kept[i] = Some(out.objects.len());
            out.objects.push(Detection::mapped(lb, c, class, score));
        }
        let (m, _, rl) = rows("rels", rels, Some(5))?;
        let n_pred = self.rel.with_background();
        let dist = match dist {
            None => None,
            Some(d) => {
                let (dm, _, dv) = rows("rel_dists", d, Some(n_pred))?;
                if dm != m {
                    return Err(derr("rel_dists", format!("{dm} rows for {m} relations")));
                }
                Some(dv)
            }
        };
        for j in 0..m {
            let r = &rl[j * 5..j * 5 + 5];
            let s = index("rels", j, 0, r[0])?;
            let o = index("rels", j, 1, r[1])?;
            if s >= n || o >= n {
                return Err(derr(
                    "rels",
                    format!("[{j}]: pair ({s}, {o}) but only {n} boxes"),
                ));
            }
            let label = index("rels", j, 2, r[2])?;
            let triplet = finite("rels", j, 3, r[3])?;
            let score = finite("rels", j, 4, r[4])?;
            let (Some(si), Some(oi)) = (kept[s], kept[o]) else {
                continue;
            };
            if si == oi || triplet < self.rel_threshold || label == 0 {
                continue;
            }
            let scores = match dist {
                Some(dv) => {
                    let row = &dv[j * n_pred..(j + 1) * n_pred];
                    for (k, v) in row.iter().enumerate() {
                        finite("rel_dists", j, k, *v)?;
                    }
                    RelScoresOut::Dist(row[1..].to_vec())
                }
                None => {
                    let Some(predicate) = self.rel.index(label) else {
                        return Err(derr(
                            "rels",
                            format!("[{j}][2] = {label}: no such predicate in rel_classes ({} with background)", n_pred),
                        ));
                    };
                    RelScoresOut::Single { predicate, score }
                }
            };
            out.relations.push(RelationOut {
                subject: si,
                object: oi,
                scores,
                triplet_score: triplet,
            });
        }
        out.relations
            .sort_by(|a, b| b.triplet_score.total_cmp(&a.triplet_score));
        Ok(out)
    }
}

/// The decoder of Ultralytics YOLO detection exports.
#[derive(Debug, Clone)]
pub struct YoloDecoder {
    /// Class names (`names` metadata), by 0-based index.
    pub names: Vec<String>,
    /// Boxes whose best class scores below are dropped (Ultralytics' `conf`: 0.25).
    pub box_threshold: f32,
    /// NMS IoU threshold (Ultralytics' `iou`: 0.7).
    pub nms_iou: f32,
    /// Boxes kept per image at most (Ultralytics' `max_det`: 300).
    pub max_det: usize,
}

impl YoloDecoder {
    /// Decodes the (1, 4 + nc, anchors) output (the transposed (1, anchors, 4 + nc)
    /// layout is accepted too).
    ///
    /// # Errors
    ///
    /// [`DecodeError`] naming the output when it does not have a YOLO detection head's
    /// layout for the model's classes (its shape, its number of values), or a kept box is
    /// not finite and ordered.
    pub fn decode(&self, out: TensorView, lb: &Letterbox) -> Result<Detections, DecodeError> {
        let nc = self.names.len();
        let (rows_, cols) = match out.shape {
            [1, a, b] | [a, b] => (*a as usize, *b as usize),
            s => {
                return Err(derr(
                    "output0",
                    format!("expected (1, 4 + {nc}, anchors), found shape {s:?}"),
                ))
            }
        };
        if out.data.len() != rows_ * cols {
            return Err(derr(
                "output0",
                format!("shape {:?} but {} values", out.shape, out.data.len()),
            ));
        }
        // Channels first (Ultralytics) unless only the transposed layout fits.
        let (anchors, at): (usize, Box<dyn Fn(usize, usize) -> f32>) = if rows_ == 4 + nc {
            let d = out.data;
            (cols, Box::new(move |a, ch| d[ch * cols + a]))
        } else if cols == 4 + nc {
            let d = out.data;
            (rows_, Box::new(move |a, ch| d[a * cols + ch]))
        } else {
            return Err(derr(
                "output0",
                format!(
                    "shape {:?} does not fit 4 + {nc} channels (the metadata's names)",
                    out.shape
                ),
            ));
        };
        let mut cands = Vec::new();
        for a in 0..anchors {
            let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
            for c in 0..nc {
                let s = at(a, 4 + c);
                if s > best {
                    best = s;
                    cls = c;
                }
            }
            if best.is_nan() || best < self.box_threshold {
                continue;
            }
            let (cx, cy, w, h) = (at(a, 0), at(a, 1), at(a, 2), at(a, 3));
            let bbox = corners(
                "output0",
                &format!("anchor {a} (from cx, cy, w, h = {cx}, {cy}, {w}, {h}), corner"),
                [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
            )?;
            cands.push(Candidate {
                bbox,
                score: best.min(1.0),
                class: cls,
            });
        }
        let keep = nms(&cands, self.nms_iou, self.max_det);
        Ok(Detections {
            objects: keep
                .into_iter()
                .map(|i| Detection::mapped(lb, cands[i].bbox, cands[i].class, cands[i].score))
                .collect(),
            relations: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::meta::json_names;

    fn react() -> ReactDecoder {
        ReactDecoder {
            obj: Labels::one_based(
                "obj_classes",
                json_names("obj_classes", r#"["hand", "cup", "mat"]"#).unwrap(),
            )
            .unwrap(),
            rel: Labels::one_based(
                "rel_classes",
                json_names("rel_classes", r#"["__background__", "on", "holding"]"#).unwrap(),
            )
            .unwrap(),
            box_threshold: 0.4,
            rel_threshold: 0.05,
        }
    }

    #[test]
    fn react_outputs_become_original_pixels_and_skip_low_scores() {
        // 1280x720 letterboxed to 640: scale 0.5, 140 rows of border on top.
        let lb = Letterbox::new(1280, 720, 640);
        let boxes = [
            10.0, 150.0, 50.0, 190.0, 1.0, 0.9, // hand
            60.0, 150.0, 90.0, 190.0, 2.0, 0.3, // cup below the box threshold
            100.0, 200.0, 300.0, 400.0, 3.0, 0.8, // mat
        ];
        let rels = [
            0.0, 1.0, 2.0, 0.5, 0.7, // hand holding cup: the cup is dropped
            2.0, 0.0, 1.0, 0.02, 0.9, // below the relation threshold
            0.0, 2.0, 1.0, 0.3, 0.6, // hand on mat
        ];
        let d = react()
            .decode(
                TensorView {
                    shape: &[3, 6],
                    data: &boxes,
                },
                TensorView {
                    shape: &[3, 5],
                    data: &rels,
                },
                None,
                &lb,
            )
            .unwrap();
        assert_eq!(d.objects.len(), 2);
        assert_eq!(d.objects[0].bbox.to_array(), [20.0, 20.0, 100.0, 100.0]);
        assert_eq!((d.objects[1].class, d.objects[1].score), (2, 0.8));
        assert_eq!(
            d.relations,
            vec![RelationOut {
                subject: 0,
                object: 1,
                scores: RelScoresOut::Single {
                    predicate: 0,
                    score: 0.6
                },
                triplet_score: 0.3
            }]
        );
    }

    #[test]
    fn react_distribution_output_is_kept_whole() {
        let lb = Letterbox::new(640, 640, 640);
        let boxes = [
            0.0, 0.0, 10.0, 10.0, 1.0, 0.9, 20.0, 0.0, 30.0, 10.0, 2.0, 0.9,
        ];
        let rels = [0.0, 1.0, 2.0, 0.5, 0.6];
        let dist = [0.1, 0.3, 0.6];
        let d = react()
            .decode(
                TensorView {
                    shape: &[2, 6],
                    data: &boxes,
                },
                TensorView {
                    shape: &[1, 5],
                    data: &rels,
                },
                Some(TensorView {
                    shape: &[1, 3],
                    data: &dist,
                }),
                &lb,
            )
            .unwrap();
        assert_eq!(d.relations[0].scores, RelScoresOut::Dist(vec![0.3, 0.6]));
        // A distribution of the wrong width is refused.
        let e = react()
            .decode(
                TensorView {
                    shape: &[2, 6],
                    data: &boxes,
                },
                TensorView {
                    shape: &[1, 5],
                    data: &rels,
                },
                Some(TensorView {
                    shape: &[1, 2],
                    data: &dist[..2],
                }),
                &lb,
            )
            .unwrap_err();
        assert!(e.to_string().contains("3 columns"), "{e}");
    }

    #[test]
    fn react_bad_values_are_named() {
        let lb = Letterbox::new(640, 640, 640);
        let dec = react();
        let run = |boxes: &[f32], rels: &[f32]| {
            dec.decode(
                TensorView {
                    shape: &[(boxes.len() / 6) as i64, 6],
                    data: boxes,
                },
                TensorView {
                    shape: &[(rels.len() / 5) as i64, 5],
                    data: rels,
                },
                None,
                &lb,
            )
            .unwrap_err()
            .to_string()
        };
        let ok_box = [0.0, 0.0, 10.0, 10.0, 1.0, 0.9];
        assert!(run(&[0.0, 0.0, 10.0, 10.0, 9.0, 0.9], &[]).contains("[0][4] = 9: no such class"));
        assert!(run(&[0.0, 0.0, f32::NAN, 10.0, 1.0, 0.9], &[]).contains("[0][2] = NaN"));
        assert!(run(&[0.0, 0.0, 10.0, 10.0, 1.5, 0.9], &[]).contains("non-negative integer"));
        assert!(run(&ok_box, &[0.0, 3.0, 1.0, 0.5, 0.5]).contains("pair (0, 3) but only 1 boxes"));
        let e = dec
            .decode(
                TensorView {
                    shape: &[6],
                    data: &ok_box,
                },
                TensorView {
                    shape: &[0, 5],
                    data: &[],
                },
                None,
                &lb,
            )
            .unwrap_err();
        assert_eq!(e.output, "boxes");
        assert!(e.what.contains("2-D"), "{e}");
    }

    #[test]
    fn keep_best_keeps_the_highest_scores_and_their_relations() {
        let det = |score: f32| Detection {
            bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
            class: 0,
            score,
        };
        let rel = |subject, object| RelationOut {
            subject,
            object,
            scores: RelScoresOut::Single {
                predicate: 0,
                score: 0.5,
            },
            triplet_score: 0.5,
        };
        let mut d = Detections {
            objects: [0.5, 0.9, 0.5, 0.1, 0.7].map(det).to_vec(),
            relations: vec![rel(1, 4), rel(3, 1), rel(4, 0), rel(2, 1)],
        };
        assert_eq!(d.keep_best(3), 2);
        // 0.9, 0.7 and the first 0.5 stay, in their order.
        let scores: Vec<f32> = d.objects.iter().map(|o| o.score).collect();
        assert_eq!(scores, [0.5, 0.9, 0.7]);
        let pairs: Vec<(usize, usize)> =
            d.relations.iter().map(|r| (r.subject, r.object)).collect();
        assert_eq!(pairs, [(1, 2), (2, 0)]);
        assert_eq!(d.keep_best(3), 0);
    }

    #[test]
    fn yolo_output_is_decoded_with_nms() {
        let dec = YoloDecoder {
            names: vec!["hand".into(), "cup".into()],
            box_threshold: 0.25,
            nms_iou: 0.7,
            max_det: 300,
        };
        // Three anchors, channels first: cx, cy, w, h, score(hand), score(cup).
        // Anchors 0 and 1 are the same hand (IoU 0.82); anchor 2 is a weak cup.
        let a = [
            [100.0, 101.0, 300.0],
            [100.0, 100.0, 300.0],
            [20.0, 20.0, 10.0],
            [20.0, 20.0, 10.0],
            [0.9, 0.8, 0.0],
            [0.1, 0.0, 0.2],
        ];
        let data: Vec<f32> = a.iter().flatten().copied().collect();
        let lb = Letterbox::new(640, 640, 640);
        let d = dec
            .decode(
                TensorView {
                    shape: &[1, 6, 3],
                    data: &data,
                },
                &lb,
            )
            .unwrap();
        assert_eq!(d.objects.len(), 1);
        assert_eq!(d.objects[0].bbox.to_array(), [90.0, 90.0, 110.0, 110.0]);
        assert_eq!(d.objects[0].class, 0);
        let e = dec
            .decode(
                TensorView {
                    shape: &[1, 7, 3],
                    data: &[0.0; 21],
                },
                &lb,
            )
            .unwrap_err();
        assert!(e.to_string().contains("4 + 2 channels"), "{e}");
    }
}
