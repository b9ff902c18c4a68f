//! grasp's own JSON Lines frames: objects with labels, boxes, scores and optional
//! track ids; relations with one predicate or a full predicate distribution.

use super::check::{array, bbox, invalid, kind, score01, uint};
use super::{Format, FrameReader, InputError, Location};
use crate::model::{Dist, Frame, Layer, NodeId, Object, RelScores, Relation};
use serde_json::{Map, Value};
use std::collections::HashMap;
use std::io::BufRead;

impl<R: BufRead> FrameReader<R> {
    pub(super) fn native(
        &mut self,
        obj: &Map<String, Value>,
        mut at: Location,
    ) -> Result<Option<Frame>, InputError> {
        let Some((index, t)) = self.frame_index(obj, &mut at, true)? else {
            return Ok(None);
        };
        let empty = Vec::new();
        let objs = match obj.get("objects") {
            Some(v) => array(v, &at, "objects")?,
            None => {
                if let Some(k) = Format::REACT_KEYS.iter().find(|k| obj.contains_key(**k)) {
                    return Err(invalid(
                        &at,
                        "objects",
                        format!("missing, and the line has the REACT key {k:?}: a REACT dump? (--format react-torch or react-onnx)"),
                    ));
                }
                &empty
            }
        };
        let with_id = objs
            .iter()
            .filter(|o| o.get("id").is_some_and(|v| !v.is_null()))
            .count();
        let has_ids = self.check_ids(with_id, objs.len() - with_id, &at)?;

        let mut objects = Vec::with_capacity(objs.len());
        // original position -> kept position; ids -> kept position
        let mut pos_map: Vec<Option<usize>> = Vec::with_capacity(objs.len());
        let mut id_map: HashMap<NodeId, usize> = HashMap::with_capacity(objs.len());
        for (i, o) in objs.iter().enumerate() {
            match self.native_object(o, i, has_ids, &id_map, &at) {
                Ok(ob) => {
                    if let Some(id) = ob.id {
                        id_map.insert(id, objects.len());
                    }
                    pos_map.push(Some(objects.len()));
                    objects.push(ob);
                }
                Err(e) if self.opts.lenient => {
                    self.dropped.add("objects", &e);
                    pos_map.push(None);
                }
                Err(e) => return Err(e),
            }
        }

        let mut relations = Vec::new();
        if let Some(v) = obj.get("relations") {
            for (i, r) in array(v, &at, "relations")?.iter().enumerate() {
                match self.native_relation(r, i, has_ids, &id_map, &pos_map, objs.len(), &at) {
                    Ok(rel) => relations.push(rel),
                    Err(e) if self.opts.lenient => self.dropped.add("relations", &e),
                    Err(e) => return Err(e),
                }
            }
        }
        Ok(Some(Frame {
            index,
            t,
            objects,
            relations,
        }))
    }

    fn native_object(
        &mut self,
        o: &Value,
        i: usize,
        has_ids: bool,
        id_map: &HashMap<NodeId, usize>,
        at: &Location,
    ) -> Result<Object, InputError> {
        let f = |name: &str| format!("objects[{i}].{name}");
        let o = o.as_object().ok_or_else(|| {
            invalid(
                at,
                format!("objects[{i}]"),
                format!("expected an object, found {}", kind(o)),
            )
        })?;
        let label = match o.get("label") {
            Some(Value::String(s)) if !s.trim().is_empty() => s.as_str(),
            Some(Value::String(_)) => return Err(invalid(at, f("label"), "empty label")),
            Some(v) => {
                return Err(invalid(
                    at,
                    f("label"),
                    format!("expected a string, found {}", kind(v)),
                ))
            }
            None => return Err(invalid(at, f("label"), "missing")),
        };
        let bbox = bbox(
            o.get("box")
                .ok_or_else(|| invalid(at, f("box"), "missing"))?,
            at,
            &f("box"),
        )?;
        let score = match o.get("score") {
            Some(v) => score01(v, at, &f("score"))?,
            None => 1.0,
        };
        let id = if has_ids {
            let id = uint(&o["id"], at, &f("id"))?;
            if id_map.contains_key(&id) {
                return Err(invalid(
                    at,
                    f("id"),
                    format!("duplicate id {id} in this frame"),
                ));
            }
            Some(id)
        } else {
            None
        };
        Ok(Object {
            id,
            class: self.vocab.classes.intern(label),
            bbox,
            score,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn native_relation(
        &mut self,
        r: &Value,
        i: usize,
        has_ids: bool,
        id_map: &HashMap<NodeId, usize>,
        pos_map: &[Option<usize>],
        n_objects: usize,
        at: &Location,
    ) -> Result<Relation, InputError> {
        let f = |name: &str| format!("relations[{i}].{name}");
        let r = r.as_object().ok_or_else(|| {
            invalid(
                at,
                format!("relations[{i}]"),
                format!("expected an object, found {}", kind(r)),
            )
        })?;
        let end = |name: &str| -> Result<usize, InputError> {
            let v = r.get(name).ok_or_else(|| invalid(at, f(name), "missing"))?;
            let k = uint(v, at, &f(name))?;
            if has_ids {
                id_map.get(&k).copied().ok_or_else(|| {
                    invalid(at, f(name), format!("no object with id {k} in this frame"))
                })
            } else {
                let p = k as usize;
                if p >= n_objects {
                    return Err(invalid(at, f(name), format!("object position {k} out of range: the frame has {n_objects} objects (no ids in this stream, so relations refer to positions)")));
                }
                pos_map[p]
                    .ok_or_else(|| invalid(at, f(name), format!("refers to dropped object {k}")))
            }
        };
        let subject = end("subject")?;
        let object = end("object")?;
        if subject == object {
            return Err(invalid(
                at,
                f("object"),
                "a relation from an object to itself",
            ));
        }
        let scores = if let Some(s) = r.get("scores") {
            self.distribution(s, at, &f("scores"))?
        } else {
            let p = match r.get("predicate") {
                Some(Value::String(s)) if !s.trim().is_empty() => s.as_str(),
                Some(v) => {
                    return Err(invalid(
                        at,
                        f("predicate"),
                        format!("expected a predicate name, found {}", kind(v)),
                    ))
                }
                None => {
                    return Err(invalid(
                        at,
                        f("predicate"),
                        "missing (give \"predicate\" and \"score\", or \"scores\")",
                    ))
                }
            };
            let score = match r.get("score") {
                Some(v) => score01(v, at, &f("score"))?,
                None => 1.0,
            };
            let layer = match r.get("layer") {
                None | Some(Value::Null) => None,
                Some(Value::String(s)) => Some(Layer::parse(s).ok_or_else(|| {
                    invalid(at, f("layer"), format!("unknown layer {s:?} (functional, topological, part_whole, attributive)"))
                })?),
                Some(v) => return Err(invalid(at, f("layer"), format!("expected a layer name, found {}", kind(v)))),
            };
            RelScores::Single {
                predicate: self.vocab.predicates.intern(p),
                score,
                layer,
            }
        };
        Ok(Relation {
            subject,
            object,
            scores,
        })
    }

    /// A predicate distribution: an object from name to score, or an array aligned
    /// with the header's predicates.
    fn distribution(
        &mut self,
        s: &Value,
        at: &Location,
        field: &str,
    ) -> Result<RelScores, InputError> {
        let mut preds = Vec::new();
        let mut d = Vec::new();
        match s {
            Value::Object(m) => {
                preds.reserve(m.len());
                d.reserve(m.len());
                for (name, v) in m {
                    let x = score01(v, at, &format!("{field}.{name}"))?;
                    preds.push(self.vocab.predicates.intern(name));
                    d.push(x);
                }
            }
            Value::Array(a) => {
                if self.header_preds.is_empty() {
                    return Err(invalid(
                        at,
                        field,
                        "an array of scores needs the header's \"predicates\" list",
                    ));
                }
                if a.len() != self.header_preds.len() {
                    return Err(invalid(
                        at,
                        field,
                        format!(
                            "{} scores for {} header predicates",
                            a.len(),
                            self.header_preds.len()
                        ),
                    ));
                }
                d.reserve(a.len());
                for (j, v) in a.iter().enumerate() {
                    d.push(score01(v, at, &format!("{field}[{j}]"))?);
                }
                return Ok(RelScores::Dist(Dist::new(self.header_preds.clone(), d)));
            }
            v => {
                return Err(invalid(
                    at,
                    field,
                    format!(
                        "expected an object or an array of scores, found {}",
                        kind(v)
                    ),
                ))
            }
        }
        Ok(RelScores::Dist(Dist::new(self.lists.share(&preds), d)))
    }
}
