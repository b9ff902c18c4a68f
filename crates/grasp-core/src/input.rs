//! Readers for the frame streams grasp learns from.
//!
//! * the native JSON Lines format (DESIGN.md, "The native frame format"): an optional
//!   header line, then one frame per line;
//! * REACT / SGG-Benchmark PyTorch post-processor dumps, one JSON object per line:
//!   `boxes` (N,4) xyxy, `pred_labels` (N,) 1-based, `pred_scores` (N,),
//!   `rel_pair_idxs` (R,2), `pred_rel_scores` (R,C+1) with background in column 0;
//! * REACT ONNX dumps, one JSON object per line: `boxes` (N,6)
//!   `[x1,y1,x2,y2,label,score]` in the letterboxed 640 frame, `rels` (M,5)
//!   `[subj, obj, label, triplet_score, rel_score]`.
//!
//! The reader streams: it holds one line at a time, so memory does not grow with the
//! length of the input. Every error names the line, the frame when known, and the
//! field (`line 13 (frame 12), objects[3].box: x2 < x1`).

use crate::model::{BBox, Frame, Layer, NodeId, Object, RelScores, Relation};
use crate::vocab::Vocab;
use serde_json::{Map, Value};
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::io::BufRead;
use thiserror::Error;

/// Default frame rate when neither the header nor the caller gives one.
pub const DEFAULT_FPS: f64 = 30.0;

/// The input formats grasp reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// grasp's own JSON Lines (DESIGN.md).
    Native,
    /// REACT / SGG-Benchmark PyTorch post-processor output, one JSON dump per line.
    ReactTorch,
    /// REACT ONNX output, one JSON dump per line.
    ReactOnnx,
}

impl Format {
    pub fn as_str(self) -> &'static str {
        match self {
            Format::Native => "native",
            Format::ReactTorch => "react-torch",
            Format::ReactOnnx => "react-onnx",
        }
    }

    /// Recognizes the format from the keys of the first frame line.
    fn detect(obj: &Map<String, Value>) -> Option<Format> {
        if obj.contains_key("frame") || obj.contains_key("objects") {
            Some(Format::Native)
        } else if obj.contains_key("pred_labels") || obj.contains_key("pred_rel_scores") {
            Some(Format::ReactTorch)
        } else if obj.contains_key("rels") || obj.contains_key("boxes") {
            Some(Format::ReactOnnx)
        } else {
            None
        }
    }
}

/// Where an input error is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// 1-based line number in the input.
    pub line: usize,
    /// The frame number, when the line got far enough to have one.
    pub frame: Option<u64>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.frame {
            Some(k) => write!(f, "line {} (frame {})", self.line, k),
            None => write!(f, "line {}", self.line),
        }
    }
}

#[derive(Debug, Error)]
pub enum InputError {
    #[error("reading input: {0}")]
    Io(#[from] std::io::Error),
    #[error("{at}: not valid JSON: {message}")]
    Json { at: Location, message: String },
    #[error("{at}, {field}: {message}")]
    Invalid {
        at: Location,
        field: String,
        message: String,
    },
}

impl InputError {
    /// The location of the error, when it has one.
    pub fn location(&self) -> Option<&Location> {
        match self {
            InputError::Io(_) => None,
            InputError::Json { at, .. } | InputError::Invalid { at, .. } => Some(at),
        }
    }
}

/// The optional first line of a native stream (`{"header": {...}}`). REACT dumps may
/// carry the same header line to give class and predicate names once.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Header {
    pub source: Option<String>,
    pub fps: Option<f64>,
    pub classes: Vec<String>,
    pub predicates: Vec<String>,
    pub agent_classes: Option<Vec<String>>,
    /// REACT dumps: the index of the first real class in `classes` order (1 when
    /// labels are 1-based with background at 0 omitted from `classes`). Default 1.
    pub label_base: Option<u32>,
    /// REACT ONNX dumps: the original image `[width, height]`, to undo the 640
    /// letterbox. Without it boxes stay in the letterboxed frame.
    pub image_size: Option<[f64; 2]>,
}

/// How to read a stream.
#[derive(Debug, Clone, Default)]
pub struct ReaderOptions {
    /// `None`: recognize the format from the first frame line.
    pub format: Option<Format>,
    /// Overrides the header's fps.
    pub fps: Option<f64>,
    /// Drop bad objects, relations and out-of-order frames with a count instead of
    /// failing (DESIGN.md: "where a flag says so, dropped with a warning").
    pub lenient: bool,
}

/// What a lenient reader dropped, by kind of fault.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Dropped {
    pub counts: BTreeMap<String, usize>,
    /// The first dropped item of each kind, for the warning message.
    pub first: BTreeMap<String, String>,
}

impl Dropped {
    fn add(&mut self, kind: &str, err: &InputError) {
        *self.counts.entry(kind.to_owned()).or_default() += 1;
        self.first
            .entry(kind.to_owned())
            .or_insert_with(|| err.to_string());
    }
    pub fn total(&self) -> usize {
        self.counts.values().sum()
    }
}

/// A streaming reader of frames. Iterate it to get frames in order.
pub struct FrameReader<R> {
    input: R,
    buf: String,
    line: usize,
    opts: ReaderOptions,
    format: Option<Format>,
    header: Header,
    vocab: Vocab,
    /// Whether the stream's objects carry ids; fixed by the first frame with objects.
    has_ids: Option<bool>,
    last_frame: Option<u64>,
    /// Frame counter for REACT dumps that carry no frame number.
    next_auto_frame: u64,
    dropped: Dropped,
    /// Header predicate ids, for distributions given as arrays.
    header_preds: Vec<u32>,
    done: bool,
}

/// Builds an `Invalid` error.
fn invalid(at: &Location, field: impl Into<String>, message: impl Into<String>) -> InputError {
    InputError::Invalid {
        at: at.clone(),
        field: field.into(),
        message: message.into(),
    }
}

fn finite(v: &Value, at: &Location, field: &str) -> Result<f64, InputError> {
    match v {
        Value::Number(n) => {
            let x = n
                .as_f64()
                .ok_or_else(|| invalid(at, field, "not a number"))?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(invalid(at, field, "not a finite number"))
            }
        }
        // serde_json rejects NaN and Infinity literals; writers that emit them as
        // strings ("NaN") get a precise message here.
        Value::String(s) if s.parse::<f64>().is_ok() => {
            Err(invalid(at, field, format!("{s:?} is not a finite number")))
        }
        Value::Null => Err(invalid(at, field, "null (a NaN or missing value?)")),
        other => Err(invalid(
            at,
            field,
            format!("expected a number, found {}", kind(other)),
        )),
    }
}

fn score01(v: &Value, at: &Location, field: &str) -> Result<f64, InputError> {
    let x = finite(v, at, field)?;
    if !(0.0..=1.0).contains(&x) {
        return Err(invalid(at, field, format!("score {x} outside [0, 1]")));
    }
    Ok(x)
}

fn uint(v: &Value, at: &Location, field: &str) -> Result<u64, InputError> {
    match v {
        Value::Number(n) => {
            if let Some(x) = n.as_u64() {
                Ok(x)
            } else if let Some(f) = n
                .as_f64()
                .filter(|f| f.fract() == 0.0 && *f >= 0.0 && *f < 9.0e15)
            {
                Ok(f as u64)
            } else {
                Err(invalid(
                    at,
                    field,
                    format!("expected a non-negative integer, found {n}"),
                ))
            }
        }
        other => Err(invalid(
            at,
            field,
            format!("expected a non-negative integer, found {}", kind(other)),
        )),
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn array<'v>(v: &'v Value, at: &Location, field: &str) -> Result<&'v Vec<Value>, InputError> {
    v.as_array()
        .ok_or_else(|| invalid(at, field, format!("expected an array, found {}", kind(v))))
}

fn bbox(v: &Value, at: &Location, field: &str) -> Result<BBox, InputError> {
    let a = array(v, at, field)?;
    if a.len() != 4 {
        return Err(invalid(
            at,
            field,
            format!("expected [x1, y1, x2, y2], found {} numbers", a.len()),
        ));
    }
    let mut c = [0.0; 4];
    for (i, x) in a.iter().enumerate() {
        c[i] = finite(x, at, &format!("{field}[{i}]"))?;
    }
    check_box(BBox::from(c), at, field)
}

fn check_box(b: BBox, at: &Location, field: &str) -> Result<BBox, InputError> {
    if b.x2 < b.x1 {
        return Err(invalid(at, field, "x2 < x1"));
    }
    if b.y2 < b.y1 {
        return Err(invalid(at, field, "y2 < y1"));
    }
    Ok(b)
}

fn string_list(v: &Value, at: &Location, field: &str) -> Result<Vec<String>, InputError> {
    array(v, at, field)?
        .iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_str()
                .map(str::to_owned)
                .ok_or_else(|| invalid(at, format!("{field}[{i}]"), "expected a string"))
        })
        .collect()
}

fn is_background(name: &str) -> bool {
    matches!(name, "__background__" | "background" | "__bg__")
}

impl<R: BufRead> FrameReader<R> {
    pub fn new(input: R, opts: ReaderOptions) -> Self {
        Self {
            input,
            buf: String::new(),
            line: 0,
            format: opts.format,
            opts,
            header: Header::default(),
            vocab: Vocab::default(),
            has_ids: None,
            last_frame: None,
            next_auto_frame: 0,
            dropped: Dropped::default(),
            header_preds: Vec::new(),
            done: false,
        }
    }

    /// A reader that continues `vocab` (so that class and predicate ids agree across
    /// several streams).
    pub fn with_vocab(input: R, opts: ReaderOptions, vocab: Vocab) -> Self {
        let mut r = Self::new(input, opts);
        r.vocab = vocab;
        r
    }

    /// The vocabulary, for the next stream.
    pub fn into_vocab(self) -> Vocab {
        self.vocab
    }

    /// The header, once read (empty before the first frame or when there is none).
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The class and predicate names seen so far.
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// Mutable access, so a caller can pre-intern names (the agent classes, say).
    pub fn vocab_mut(&mut self) -> &mut Vocab {
        &mut self.vocab
    }

    /// The format in use (known after the first frame line).
    pub fn format(&self) -> Option<Format> {
        self.format
    }

    /// Whether the stream carries track ids (known after the first frame with objects).
    pub fn has_ids(&self) -> Option<bool> {
        self.has_ids
    }

    /// What a lenient reader dropped so far.
    pub fn dropped(&self) -> &Dropped {
        &self.dropped
    }

    /// Frames per second: the caller's, else the header's, else 30.
    pub fn fps(&self) -> f64 {
        self.opts.fps.or(self.header.fps).unwrap_or(DEFAULT_FPS)
    }

    fn read_header(&mut self, h: &Value, at: &Location) -> Result<(), InputError> {
        let h = h.as_object().ok_or_else(|| {
            invalid(
                at,
                "header",
                format!("expected an object, found {}", kind(h)),
            )
        })?;
        let mut header = Header::default();
        if let Some(v) = h.get("source") {
            header.source = Some(
                v.as_str()
                    .ok_or_else(|| invalid(at, "header.source", "expected a string"))?
                    .to_owned(),
            );
        }
        if let Some(v) = h.get("fps") {
            let fps = finite(v, at, "header.fps")?;
            if fps <= 0.0 {
                return Err(invalid(
                    at,
                    "header.fps",
                    format!("{fps} is not a positive rate"),
                ));
            }
            header.fps = Some(fps);
        }
        if let Some(v) = h.get("classes") {
            header.classes = string_list(v, at, "header.classes")?;
        }
        if let Some(v) = h.get("predicates") {
            header.predicates = string_list(v, at, "header.predicates")?;
        }
        if let Some(v) = h.get("agent_classes") {
            header.agent_classes = Some(string_list(v, at, "header.agent_classes")?);
        }
        if let Some(v) = h.get("label_base") {
            let b = uint(v, at, "header.label_base")?;
            if b > 1 {
                return Err(invalid(at, "header.label_base", "expected 0 or 1"));
            }
            header.label_base = Some(b as u32);
        }
        if let Some(v) = h.get("image_size") {
            let a = array(v, at, "header.image_size")?;
            if a.len() != 2 {
                return Err(invalid(at, "header.image_size", "expected [width, height]"));
            }
            let w = finite(&a[0], at, "header.image_size[0]")?;
            let hh = finite(&a[1], at, "header.image_size[1]")?;
            if w <= 0.0 || hh <= 0.0 {
                return Err(invalid(
                    at,
                    "header.image_size",
                    "width and height must be positive",
                ));
            }
            header.image_size = Some([w, hh]);
        }
        self.header_preds = header
            .predicates
            .iter()
            .map(|p| self.vocab.predicates.intern(p))
            .collect();
        self.header = header;
        Ok(())
    }

    /// Reads the next line; `Ok(None)` at the end.
    fn next_frame(&mut self) -> Result<Option<Frame>, InputError> {
        loop {
            self.buf.clear();
            if self.input.read_line(&mut self.buf)? == 0 {
                return Ok(None);
            }
            self.line += 1;
            let text = self.buf.trim();
            if text.is_empty() {
                continue;
            }
            let at = Location {
                line: self.line,
                frame: None,
            };
            let value: Value = serde_json::from_str(text).map_err(|e| InputError::Json {
                at: at.clone(),
                message: e.to_string(),
            })?;
            let Value::Object(obj) = value else {
                return Err(invalid(
                    &at,
                    "line",
                    format!("expected a JSON object, found {}", kind(&value)),
                ));
            };
            if let Some(h) = obj.get("header") {
                if self.last_frame.is_some() || self.next_auto_frame > 0 {
                    return Err(invalid(&at, "header", "a header must be the first line"));
                }
                self.read_header(h, &at)?;
                continue;
            }
            let format = match self.format {
                Some(f) => f,
                None => {
                    let f = Format::detect(&obj).ok_or_else(|| {
                        invalid(&at, "line", "unknown format: expected a native frame (\"frame\", \"objects\") or a REACT dump (\"boxes\", \"pred_labels\" or \"rels\")")
                    })?;
                    self.format = Some(f);
                    f
                }
            };
            let parsed = match format {
                Format::Native => self.native(&obj, at),
                Format::ReactTorch => self.react_torch(&obj, at),
                Format::ReactOnnx => self.react_onnx(&obj, at),
            };
            match parsed {
                Ok(Some(f)) => return Ok(Some(f)),
                Ok(None) => continue, // a dropped frame
                Err(e) => return Err(e),
            }
        }
    }

    /// Frame number and time; checks the order. `Ok(None)` when a lenient reader
    /// drops an out-of-order frame.
    fn frame_index(
        &mut self,
        obj: &Map<String, Value>,
        at: &mut Location,
        required: bool,
    ) -> Result<Option<(u64, f64)>, InputError> {
        let index =
            match obj
                .get("frame")
                .or_else(|| if required { None } else { obj.get("image_id") })
            {
                Some(v) => uint(v, at, "frame")?,
                None if required => return Err(invalid(at, "frame", "missing")),
                None => self.next_auto_frame,
            };
        at.frame = Some(index);
        if let Some(last) = self.last_frame {
            if index <= last {
                let e = invalid(
                    at,
                    "frame",
                    format!("frame {index} comes after frame {last}: frames must increase"),
                );
                if self.opts.lenient {
                    self.dropped.add("out-of-order frames", &e);
                    return Ok(None);
                }
                return Err(e);
            }
        }
        let t = match obj.get("t") {
            Some(v) => finite(v, at, "t")?,
            None => index as f64 / self.fps(),
        };
        self.last_frame = Some(index);
        self.next_auto_frame = index + 1;
        Ok(Some((index, t)))
    }

    /// Records whether this stream has ids; errors when a frame disagrees.
    fn check_ids(
        &mut self,
        with: usize,
        without: usize,
        at: &Location,
    ) -> Result<bool, InputError> {
        if with > 0 && without > 0 {
            return Err(invalid(at, "objects[].id", format!("{with} objects have an id and {without} have none: give every object an id, or none")));
        }
        if with + without == 0 {
            return Ok(self.has_ids.unwrap_or(false));
        }
        let this = with > 0;
        match self.has_ids {
            None => self.has_ids = Some(this),
            Some(prev) if prev != this => {
                return Err(invalid(
                    at,
                    "objects[].id",
                    if prev {
                        "objects have no id, but earlier frames have ids"
                    } else {
                        "objects have ids, but earlier frames have none"
                    },
                ))
            }
            _ => {}
        }
        Ok(this)
    }

    fn native(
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
            None => &empty,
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
        let mut d = Vec::new();
        match s {
            Value::Object(m) => {
                d.reserve(m.len());
                for (name, v) in m {
                    let x = score01(v, at, &format!("{field}.{name}"))?;
                    d.push((self.vocab.predicates.intern(name), x));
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
                    d.push((
                        self.header_preds[j],
                        score01(v, at, &format!("{field}[{j}]"))?,
                    ));
                }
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
        Ok(RelScores::Dist(d))
    }

    fn class_list(
        &self,
        obj: &Map<String, Value>,
        at: &Location,
    ) -> Result<Vec<String>, InputError> {
        for key in ["classes", "ind_to_classes", "labels"] {
            if let Some(v) = obj.get(key) {
                return string_list(v, at, key);
            }
        }
        Ok(self.header.classes.clone())
    }

    fn predicate_list(
        &self,
        obj: &Map<String, Value>,
        at: &Location,
    ) -> Result<Vec<String>, InputError> {
        for key in ["predicates", "ind_to_predicates", "rel_labels"] {
            if let Some(v) = obj.get(key) {
                return string_list(v, at, key);
            }
        }
        Ok(self.header.predicates.clone())
    }

    /// The class name of a REACT label. Labels are 1-based (background is 0) unless
    /// the header says `label_base: 0`; a class list that starts with a background
    /// entry is indexed directly.
    /// The name a REACT label gives in `names` (`what`: "class" or "predicate").
    /// Labels are 1-based (background is 0) unless the header says `label_base: 0`;
    /// a list that starts with a background entry is indexed directly.
    fn react_name(
        &self,
        names: &[String],
        label: u64,
        what: &str,
        at: &Location,
        field: &str,
    ) -> Result<String, InputError> {
        let idx = if names.first().is_some_and(|c| is_background(c)) {
            label as i64
        } else {
            label as i64 - self.header.label_base.unwrap_or(1) as i64
        };
        if idx < 0 || idx as usize >= names.len() || is_background(&names[idx as usize]) {
            return Err(invalid(
                at,
                field,
                format!(
                    "label {label} names no {what} (the {what} list has {} names)",
                    names.len()
                ),
            ));
        }
        Ok(names[idx as usize].clone())
    }

    /// What both REACT dumps start with: frame number and time, no ids, and the
    /// class and predicate names. `Ok(None)` for a dropped out-of-order frame.
    #[allow(clippy::type_complexity)]
    fn react_prologue(
        &mut self,
        obj: &Map<String, Value>,
        at: &mut Location,
    ) -> Result<Option<(u64, f64, Vec<String>, Vec<String>)>, InputError> {
        let Some((index, t)) = self.frame_index(obj, at, false)? else {
            return Ok(None);
        };
        self.check_ids(0, 1, at)?;
        let classes = self.class_list(obj, at)?;
        let predicates = self.predicate_list(obj, at)?;
        if classes.is_empty() {
            return Err(invalid(
                at,
                "classes",
                "no class names: give \"classes\" in the dump or in a header line",
            ));
        }
        Ok(Some((index, t, classes, predicates)))
    }

    fn rows<'v>(
        &self,
        obj: &'v Map<String, Value>,
        key: &str,
        width: usize,
        at: &Location,
    ) -> Result<Vec<&'v Vec<Value>>, InputError> {
        let Some(v) = obj.get(key) else {
            return Ok(Vec::new());
        };
        array(v, at, key)?
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let r = array(row, at, &format!("{key}[{i}]"))?;
                if width > 0 && r.len() != width {
                    return Err(invalid(
                        at,
                        format!("{key}[{i}]"),
                        format!("expected {width} values, found {}", r.len()),
                    ));
                }
                Ok(r)
            })
            .collect()
    }

    fn react_torch(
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
            let mut c = [0.0; 4];
            for (j, x) in b.iter().enumerate() {
                c[j] = finite(x, &at, &format!("boxes[{i}][{j}]"))?;
            }
            let bbox = check_box(BBox::from(c), &at, &format!("boxes[{i}]"))?;
            let label = uint(&labels[i], &at, &format!("pred_labels[{i}]"))?;
            let name =
                self.react_name(&classes, label, "class", &at, &format!("pred_labels[{i}]"))?;
            objects.push(Object {
                id: None,
                class: self.vocab.classes.intern(&name),
                bbox,
                score: match scores {
                    Some(sc) => score01(&sc[i], &at, &format!("pred_scores[{i}]"))?,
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
            .map(|p| self.vocab.predicates.intern(p))
            .collect();
        let mut relations = Vec::with_capacity(pairs.len());
        for (i, (pair, row)) in pairs.iter().zip(&rel_scores).enumerate() {
            let s = uint(&pair[0], &at, &format!("rel_pair_idxs[{i}][0]"))? as usize;
            let o = uint(&pair[1], &at, &format!("rel_pair_idxs[{i}][1]"))? as usize;
            for (k, v) in [(0, s), (1, o)] {
                if v >= objects.len() {
                    return Err(invalid(
                        &at,
                        format!("rel_pair_idxs[{i}][{k}]"),
                        format!("box {v} out of range ({} boxes)", objects.len()),
                    ));
                }
            }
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
            for (j, v) in row.iter().enumerate().skip(1) {
                d.push((
                    pred_ids[j - 1],
                    score01(v, &at, &format!("pred_rel_scores[{i}][{j}]"))?,
                ));
            }
            if s != o {
                relations.push(Relation {
                    subject: s,
                    object: o,
                    scores: RelScores::Dist(d),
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

    fn react_onnx(
        &mut self,
        obj: &Map<String, Value>,
        mut at: Location,
    ) -> Result<Option<Frame>, InputError> {
        let Some((index, t, classes, predicates)) = self.react_prologue(obj, &mut at)? else {
            return Ok(None);
        };
        // Undo the 640x640 letterbox when the original size is known.
        let unletterbox = self.header.image_size.map(|[w, h]| {
            let scale = (640.0 / w).min(640.0 / h);
            (scale, (640.0 - w * scale) / 2.0, (640.0 - h * scale) / 2.0)
        });
        let boxes = self.rows(obj, "boxes", 6, &at)?;
        let mut objects = Vec::with_capacity(boxes.len());
        for (i, b) in boxes.iter().enumerate() {
            let mut c = [0.0; 4];
            for (j, x) in b.iter().take(4).enumerate() {
                c[j] = finite(x, &at, &format!("boxes[{i}][{j}]"))?;
            }
            if let Some((s, px, py)) = unletterbox {
                c = [
                    (c[0] - px) / s,
                    (c[1] - py) / s,
                    (c[2] - px) / s,
                    (c[3] - py) / s,
                ];
            }
            let bbox = check_box(BBox::from(c), &at, &format!("boxes[{i}]"))?;
            let label = uint(&b[4], &at, &format!("boxes[{i}][4]"))?;
            let name = self.react_name(&classes, label, "class", &at, &format!("boxes[{i}][4]"))?;
            objects.push(Object {
                id: None,
                class: self.vocab.classes.intern(&name),
                bbox,
                score: score01(&b[5], &at, &format!("boxes[{i}][5]"))?,
            });
        }
        let rels = self.rows(obj, "rels", 5, &at)?;
        let mut relations = Vec::with_capacity(rels.len());
        for (i, r) in rels.iter().enumerate() {
            let s = uint(&r[0], &at, &format!("rels[{i}][0]"))? as usize;
            let o = uint(&r[1], &at, &format!("rels[{i}][1]"))? as usize;
            for (k, v) in [(0, s), (1, o)] {
                if v >= objects.len() {
                    return Err(invalid(
                        &at,
                        format!("rels[{i}][{k}]"),
                        format!("box {v} out of range ({} boxes)", objects.len()),
                    ));
                }
            }
            let label = uint(&r[2], &at, &format!("rels[{i}][2]"))?;
            let name = self.react_name(
                &predicates,
                label,
                "predicate",
                &at,
                &format!("rels[{i}][2]"),
            )?;
            let predicate = self.vocab.predicates.intern(&name);
            let score = score01(&r[4], &at, &format!("rels[{i}][4]"))?;
            score01(&r[3], &at, &format!("rels[{i}][3]"))?;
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

impl<R: BufRead> Iterator for FrameReader<R> {
    type Item = Result<Frame, InputError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_frame() {
            Ok(Some(f)) => Some(Ok(f)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests;
