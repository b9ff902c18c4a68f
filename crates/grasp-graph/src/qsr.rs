//! Qualitative spatial relations (QSR) from boxes: the relation source for
//! detection-only input (paper IV-C).
//!
//! The paper's dinner-table experiment drops REACT's relation head and keeps only the
//! detector; relations come from the boxes in a reference system centred on the plate
//! (after Moratz and Ragni): `left_of`, `right_of`, `above`, `below`, `inside` in the
//! topological layer, and `<hand, holding, object>` in the functional layer from the
//! IoU of the hand's box with the objects' boxes, "removing duplicates if necessary".
//!
//! The rules, made explicit here because the paper only names them:
//!
//! * **Reference.** The objects of [`QsrConfig::reference_class`]; when several are in
//!   view the one with the highest detection score is the reference (ties: the first).
//!   Every other non-agent object gets exactly one topological relation to it (other
//!   objects of the reference class included). Agents get none.
//! * **Inside** wins over the directions: an object whose box centre lies in the
//!   reference box shrunk by [`InsideRule::margin`] (a fraction of the reference's
//!   width and height, on each side) is `inside`, and gets no directional relation.
//! * **Directions** come from the offset of the object's centre from the reference's
//!   centre, in image coordinates (y grows downwards, so `above` means a smaller y).
//!   See [`DirectionRule`]; the default is the dominant axis of the offset, measured in
//!   units of the reference's width and height (so that a wide table has
//!   proportionally wide `left_of`/`right_of` sectors).
//! * **Holding.** A pair (agent, object) is a candidate when the IoU of their boxes is
//!   at least [`QsrConfig::holding_iou`]; objects of the reference class are not
//!   holdable unless [`QsrConfig::hold_reference`] (the plate is static, and a hand
//!   placing a fork on it overlaps it). Candidates are taken greedily by decreasing IoU
//!   so that each agent holds at most one object (its best) and each object is held by
//!   at most one agent: the paper's duplicate removal.
//! * **Score** of a relation: the smaller of the two detection scores (a relation is
//!   no more certain than its least certain end). Relations scoring below
//!   [`QsrConfig::min_score`] are dropped.
//!
//! Those are the paper's rules ([`QsrRules::Paper`]), made for a human hand over a
//! dinner table. A robot scene breaks each of them: a gripper's box is several times
//! the held object's (their IoU stays under any useful threshold), there are several
//! containers of one class (one reference elected per frame by score flips between
//! them), and the gripper overlaps the container it hovers over. The container rules
//! ([`QsrRules::Containers`]) are for such a scene:
//!
//! * **Static objects.** The objects of the reference class and of every *container
//!   class*: a class one of whose objects was seen enclosing another object (the
//!   other's centre in its box shrunk by [`InsideRule::margin`], its area at least
//!   [`CONTAINER_AREA_RATIO`] times the other's). A class stays a container class for
//!   the rest of the stream ([`QsrMemory`]). Static objects get no topological relation
//!   and are never held.
//! * **Places.** Every other non-agent object is `inside` the smallest static object
//!   that encloses it; else it takes the directions towards the static object it was
//!   last related to (kept by track id; while that object is out of view, for up to
//!   [`KEEP_S`], no relation), else towards the nearest one. So `inside(can, bin_6)` and `inside(can, bin_10)` are relations to two
//!   instances, and no reference is re-elected per frame.
//! * **Holding** by the share of the object's own area the agent's box covers
//!   (intersection over the object's area) of at least [`QsrConfig::holding_cover`]: a
//!   big gripper box over a small object holds it. The duplicate removal is the paper's
//!   (greedy by decreasing cover, one object per agent, one agent per object; between
//!   objects covered alike, the one nearer the agent's centre).
//!
//! [`QsrRules::Auto`], the default, takes the paper's rules when an agent class is a
//! human's ([`HUMAN_AGENTS`]: the paper's demonstrator), the container rules otherwise
//! (a `gripper`, a `robot`).
//!
//! Where it runs: the streaming learner (`grasp_learn::Learner`) applies QSR to each
//! frame after the detector threshold and tracking, so every object it sees carries a
//! track id (the input's, or OC-SORT's) and the relations name tracks; the learner keeps
//! one [`QsrMemory`] per stream. Without ids (this module used on its own) the container
//! rules still work frame by frame, only without the kept reference.

use grasp_core::{BBox, ClassId, Frame, Layer, PredId, RelScores, Relation, Vocab};
use serde::{Deserialize, Serialize};

/// Predicate names produced by the QSR source (in the default layer table, `left_of`
/// normalises to `left of`, and so on).
pub const LEFT_OF: &str = "left_of";
/// `<o, right_of, reference>`.
pub const RIGHT_OF: &str = "right_of";
/// `<o, above, reference>`.
pub const ABOVE: &str = "above";
/// `<o, below, reference>`.
pub const BELOW: &str = "below";
/// `<o, inside, reference>`: the object's centre lies in the (shrunk) reference box.
pub const INSIDE: &str = "inside";
/// `<agent, holding, o>`: the functional relation that triggers an action.
pub const HOLDING: &str = "holding";

/// The agent classes of a human demonstrator: with one of them among the agents,
/// [`QsrRules::Auto`] takes the paper's rules.
pub const HUMAN_AGENTS: [&str; 2] = ["hand", "person"];

/// Under the container rules, an object encloses another only when its area is at
/// least this many times the other's (a box on a box is not a container).
pub const CONTAINER_AREA_RATIO: f64 = 2.0;

/// Under the container rules, how long (seconds) an object's place stays relative to
/// the static object it was last related to while that object is out of view (a
/// missed detection): meanwhile the object gets no relation, after it the nearest
/// static object in view.
pub const KEEP_S: f64 = 1.0;

/// The container rules' default [`QsrConfig::holding_cover`].
pub const DEFAULT_HOLDING_COVER: f64 = 0.5;

/// Which rules make the relations (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QsrRules {
    /// The paper's rules when an agent class is a human's ([`HUMAN_AGENTS`]), the
    /// container rules otherwise.
    #[default]
    Auto,
    /// The paper's (IV-C): one reference object of the reference class, the
    /// best-scored in each frame; holding by IoU.
    Paper,
    /// A robot scene's: every static object (the reference class, container classes)
    /// a place, kept by track id; holding by the cover of the object's own area;
    /// static objects never held.
    Containers,
}

impl QsrRules {
    /// Whether this is [`QsrRules::Auto`] (then it is left out of a written config).
    pub fn is_auto(&self) -> bool {
        *self == QsrRules::Auto
    }

    /// The name, as a config file and `grasp learn --qsr-rules` spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            QsrRules::Auto => "auto",
            QsrRules::Paper => "paper",
            QsrRules::Containers => "containers",
        }
    }
}

/// How the direction of an object from the reference is decided.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum DirectionRule {
    /// The axis with the larger (scaled) offset wins: `|dx| >= |dy|` gives
    /// `left_of`/`right_of` (ties go to the horizontal), else `above`/`below`. Exactly
    /// one relation per object (none only for an offset of zero). Equal to `Sectors`
    /// with a half angle of 45 degrees.
    DominantAxis,
    /// Four cones around the axes: the direction is given when the angle of the offset
    /// is within `half_angle_deg` of that axis. Below 45 degrees diagonal offsets get
    /// no directional relation; above 45 they get two (e.g. `left_of` and `below`).
    Sectors {
        /// Half the opening of each cone, in degrees.
        half_angle_deg: f64,
    },
}

/// When an object is `inside` the reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsideRule {
    /// The object's centre must lie in the reference box shrunk on each side by this
    /// fraction of its width (left, right) and height (top, bottom). 0 is the whole
    /// box; must be below 0.5.
    pub margin: f64,
}

impl InsideRule {
    /// Whether `object`'s centre lies in `container`'s box shrunk by the margin.
    pub fn encloses(&self, container: &BBox, object: &BBox) -> bool {
        let (cx, cy) = object.center();
        let c = container;
        let (mx, my) = (c.width() * self.margin, c.height() * self.margin);
        cx >= c.x1 + mx && cx <= c.x2 - mx && cy >= c.y1 + my && cy <= c.y2 - my
    }
}

impl Default for InsideRule {
    fn default() -> Self {
        Self { margin: 0.15 }
    }
}

/// Parameters of the QSR relation source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QsrConfig {
    /// Class of the reference object (paper: the plate). `None`: no topological
    /// relations, only holding.
    pub reference_class: Option<String>,
    /// Classes whose objects are agents (they hold, and get no topological relation).
    /// The learner replaces them with its own (`LearnConfig::agent_classes`: the header's
    /// or `--agent-classes`), so in a report's config the agents used are those, and this
    /// field keeps its default.
    pub agent_classes: Vec<String>,
    /// Minimum IoU of an agent's box and an object's box for `holding`.
    pub holding_iou: f64,
    /// Whether objects of the reference class can be held.
    pub hold_reference: bool,
    /// When an object is `inside` the reference.
    pub inside: InsideRule,
    /// How the direction from the reference is decided.
    pub direction: DirectionRule,
    /// Direction offsets are divided by the reference's width (x) and height (y).
    pub scale_by_reference: bool,
    /// Relations scoring below this are dropped.
    pub min_score: f64,
    /// Which rules apply (default [`QsrRules::Auto`], left out of a written config).
    #[serde(skip_serializing_if = "QsrRules::is_auto")]
    pub rules: QsrRules,
    /// Container rules: the least share of an object's own area an agent's box must
    /// cover for `holding` (default [`DEFAULT_HOLDING_COVER`]; left out of a written
    /// config when not set).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub holding_cover: Option<f64>,
}

impl Default for QsrConfig {
    fn default() -> Self {
        Self {
            reference_class: Some("plate".to_owned()),
            agent_classes: vec!["hand".to_owned(), "person".to_owned()],
            holding_iou: 0.1,
            hold_reference: false,
            inside: InsideRule::default(),
            direction: DirectionRule::DominantAxis,
            scale_by_reference: true,
            min_score: 0.0,
            rules: QsrRules::Auto,
            holding_cover: None,
        }
    }
}

/// An invalid [`QsrConfig`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("qsr config: {0}")]
pub struct QsrConfigError(pub String);

impl QsrConfig {
    /// What an offset from `reference`'s centre is divided by: its width and height
    /// when [`QsrConfig::scale_by_reference`], else 1.
    fn offset_scale(&self, reference: &BBox) -> (f64, f64) {
        if self.scale_by_reference {
            (reference.width().max(1e-9), reference.height().max(1e-9))
        } else {
            (1.0, 1.0)
        }
    }

    /// Checks the numeric parameters.
    ///
    /// # Errors
    ///
    /// [`QsrConfigError`] naming the first parameter out of its range: `holding_iou` outside
    /// (0, 1], `inside.margin` outside [0, 0.5), a sector `half_angle_deg` outside (0, 90],
    /// `min_score` outside [0, 1].
    pub fn validate(&self) -> Result<(), QsrConfigError> {
        let bad = |m: String| Err(QsrConfigError(m));
        if !(self.holding_iou > 0.0 && self.holding_iou <= 1.0) {
            return bad(format!("holding_iou {} not in (0, 1]", self.holding_iou));
        }
        if !(0.0..0.5).contains(&self.inside.margin) {
            return bad(format!(
                "inside.margin {} not in [0, 0.5)",
                self.inside.margin
            ));
        }
        if let DirectionRule::Sectors { half_angle_deg } = self.direction {
            if !(half_angle_deg > 0.0 && half_angle_deg <= 90.0) {
                return bad(format!(
                    "direction.half_angle_deg {half_angle_deg} not in (0, 90]"
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.min_score) {
            return bad(format!("min_score {} not in [0, 1]", self.min_score));
        }
        if let Some(c) = self.holding_cover {
            if !(c > 0.0 && c <= 1.0) {
                return bad(format!("holding_cover {c} not in (0, 1]"));
            }
        }
        Ok(())
    }

    /// The rules that apply: [`QsrConfig::rules`], with [`QsrRules::Auto`] resolved
    /// by [`QsrConfig::agent_classes`] (the paper's when one of them is a human's,
    /// [`HUMAN_AGENTS`]; the container rules otherwise). Never `Auto`.
    pub fn resolved_rules(&self) -> QsrRules {
        match self.rules {
            QsrRules::Auto => {
                let human = self
                    .agent_classes
                    .iter()
                    .any(|a| HUMAN_AGENTS.contains(&a.as_str()));
                if human || self.agent_classes.is_empty() {
                    QsrRules::Paper
                } else {
                    QsrRules::Containers
                }
            }
            r => r,
        }
    }

    /// The container rules' cover threshold: [`QsrConfig::holding_cover`], else
    /// [`DEFAULT_HOLDING_COVER`].
    pub fn cover(&self) -> f64 {
        self.holding_cover.unwrap_or(DEFAULT_HOLDING_COVER)
    }

    /// Writes into the config the rules that `agents` (the learner's agent classes,
    /// which replace [`QsrConfig::agent_classes`]) resolve it to, when they are the
    /// container rules: then the record says `rules = "containers"` with its cover
    /// threshold. The paper's rules by [`QsrRules::Auto`] stay as given, so a record of
    /// the paper's setting is what it always was (and reads back to the same rules).
    pub fn record_rules(&mut self, agents: &[String]) {
        let used = QsrConfig {
            agent_classes: agents.to_vec(),
            ..self.clone()
        };
        if used.resolved_rules() == QsrRules::Containers {
            self.rules = QsrRules::Containers;
            self.holding_cover = Some(used.cover());
        }
    }
}

/// What the container rules remember from frame to frame ([`QsrSource::annotate_with`]):
/// the container classes found so far, and the static object each object was last
/// placed relative to (by track id). Bounded by the classes and the live objects.
#[derive(Debug, Clone, Default)]
pub struct QsrMemory {
    containers: Vec<ClassId>,
    /// Object id -> the static object it was last placed relative to, and when that
    /// one was last in view.
    last: rustc_hash::FxHashMap<grasp_core::NodeId, (grasp_core::NodeId, f64)>,
}

impl QsrMemory {
    /// The container classes found so far (in the order found).
    pub fn container_classes(&self) -> &[ClassId] {
        &self.containers
    }
}

/// The interned ids of the QSR predicates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QsrPredicates {
    /// Id of `left_of`.
    pub left_of: PredId,
    /// Id of `right_of`.
    pub right_of: PredId,
    /// Id of `above`.
    pub above: PredId,
    /// Id of `below`.
    pub below: PredId,
    /// Id of `inside`.
    pub inside: PredId,
    /// Id of `holding`.
    pub holding: PredId,
}

impl QsrPredicates {
    /// Interns the six predicate names.
    pub fn intern(vocab: &mut Vocab) -> Self {
        let mut p = |n| vocab.predicates.intern(n);
        Self {
            left_of: p(LEFT_OF),
            right_of: p(RIGHT_OF),
            above: p(ABOVE),
            below: p(BELOW),
            inside: p(INSIDE),
            holding: p(HOLDING),
        }
    }
}

/// The QSR relation source with its classes and predicates interned once.
#[derive(Debug, Clone)]
pub struct QsrSource {
    cfg: QsrConfig,
    rules: QsrRules,
    reference: Option<ClassId>,
    agents: Vec<ClassId>,
    preds: QsrPredicates,
}

impl QsrSource {
    /// Interns the configured reference and agent classes and the six predicates
    /// into `vocab` (so it works before the stream has shown those classes).
    pub fn new(cfg: QsrConfig, vocab: &mut Vocab) -> Self {
        let reference = cfg
            .reference_class
            .as_deref()
            .map(|c| vocab.classes.intern(c));
        let agents = cfg
            .agent_classes
            .iter()
            .map(|c| vocab.classes.intern(c))
            .collect();
        Self::with_classes(cfg, reference, agents, vocab)
    }

    /// Like [`new`](Self::new), with the reference and agent classes given as ids
    /// (overriding the names in `cfg`).
    pub fn with_classes(
        cfg: QsrConfig,
        reference: Option<ClassId>,
        agents: Vec<ClassId>,
        vocab: &mut Vocab,
    ) -> Self {
        Self {
            rules: cfg.resolved_rules(),
            cfg,
            reference,
            agents,
            preds: QsrPredicates::intern(vocab),
        }
    }

    /// The parameters.
    pub fn config(&self) -> &QsrConfig {
        &self.cfg
    }

    /// The ids of the six predicates.
    pub fn predicates(&self) -> &QsrPredicates {
        &self.preds
    }

    /// The rules in use ([`QsrConfig::resolved_rules`]; never `Auto`).
    pub fn rules(&self) -> QsrRules {
        self.rules
    }

    /// The id of the reference class, when there is one.
    pub fn reference_class(&self) -> Option<ClassId> {
        self.reference
    }

    /// The ids of the agent classes.
    pub fn agent_classes(&self) -> &[ClassId] {
        &self.agents
    }

    /// The QSR relations of `frame`; positions index `frame.objects`.
    pub fn relations(&self, frame: &Frame) -> Vec<Relation> {
        let mut out = Vec::new();
        self.relations_into(frame, &mut out);
        out
    }

    /// Replaces `frame.relations` with its QSR relations.
    pub fn annotate(&self, frame: &mut Frame) {
        let mut out = std::mem::take(&mut frame.relations);
        self.relations_into(frame, &mut out);
        frame.relations = out;
    }

    /// Replaces `frame.relations` with its QSR relations, the container rules
    /// remembering in `memory` what they found in the frames before (the paper's rules
    /// remember nothing). One memory per stream.
    pub fn annotate_with(&self, frame: &mut Frame, memory: &mut QsrMemory) {
        let mut out = std::mem::take(&mut frame.relations);
        self.relations_with(frame, memory, &mut out);
        frame.relations = out;
    }

    /// Appends the QSR relations of `frame` to `out` (cleared first), the container
    /// rules remembering in `memory` (see [`annotate_with`](Self::annotate_with)).
    pub fn relations_with(&self, frame: &Frame, memory: &mut QsrMemory, out: &mut Vec<Relation>) {
        match self.rules {
            QsrRules::Containers => self.containers_into(frame, memory, out),
            _ => self.relations_into(frame, out),
        }
    }

    /// Appends the QSR relations of `frame` to `out` (cleared first): topological ones
    /// in object order, then holding ones by decreasing IoU (the container rules: by
    /// decreasing cover, with a memory of this frame alone).
    pub fn relations_into(&self, frame: &Frame, out: &mut Vec<Relation>) {
        if self.rules == QsrRules::Containers {
            return self.containers_into(frame, &mut QsrMemory::default(), out);
        }
        out.clear();
        let objs = &frame.objects;
        let is_agent = |c: ClassId| self.agents.contains(&c);
        let single = |s: usize, o: usize, predicate: PredId, layer: Layer| Relation {
            subject: s,
            object: o,
            scores: RelScores::Single {
                predicate,
                score: objs[s].score.min(objs[o].score),
                layer: Some(layer),
            },
        };

        // Topological: every non-agent object w.r.t. the best-scored reference.
        let reference = self.reference.and_then(|rc| {
            objs.iter()
                .enumerate()
                .filter(|(_, o)| o.class == rc)
                .fold(None::<(usize, f64)>, |best, (i, o)| match best {
                    Some((_, s)) if s >= o.score => best,
                    _ => Some((i, o.score)),
                })
                .map(|(i, _)| i)
        });
        if let Some(r) = reference {
            let rb = objs[r].bbox;
            let (rcx, rcy) = rb.center();
            let (sx, sy) = self.cfg.offset_scale(&rb);
            for (i, o) in objs.iter().enumerate() {
                if i == r || is_agent(o.class) {
                    continue;
                }
                let (cx, cy) = o.bbox.center();
                if self.cfg.inside.encloses(&rb, &o.bbox) {
                    out.push(single(i, r, self.preds.inside, Layer::Topological));
                    continue;
                }
                let (dx, dy) = ((cx - rcx) / sx, (cy - rcy) / sy);
                for p in self.directions(dx, dy).into_iter().flatten() {
                    out.push(single(i, r, p, Layer::Topological));
                }
            }
        }

        // Functional: holding by IoU, one object per agent and one agent per object.
        let mut cands: Vec<(f64, usize, usize)> = Vec::new();
        for (a, ao) in objs.iter().enumerate() {
            if !is_agent(ao.class) {
                continue;
            }
            for (o, oo) in objs.iter().enumerate() {
                if is_agent(oo.class)
                    || (!self.cfg.hold_reference && Some(oo.class) == self.reference)
                {
                    continue;
                }
                let iou = ao.bbox.iou(&oo.bbox);
                if iou >= self.cfg.holding_iou {
                    cands.push((iou, a, o));
                }
            }
        }
        cands.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        let held = one_each(cands.into_iter().map(|(_, a, o)| (a, o)), objs.len());
        out.extend(held.map(|(a, o)| single(a, o, self.preds.holding, Layer::Functional)));
        self.drop_below_min(out);
    }

    /// The container rules (see the module docs).
    fn containers_into(&self, frame: &Frame, mem: &mut QsrMemory, out: &mut Vec<Relation>) {
        out.clear();
        let objs = &frame.objects;
        let is_agent = |c: ClassId| self.agents.contains(&c);
        let encloses = |c: &BBox, o: &BBox| self.cfg.inside.encloses(c, o);
        // Container classes: an object enclosing a smaller non-agent object.
        for (i, c) in objs.iter().enumerate() {
            if is_agent(c.class) || mem.containers.contains(&c.class) {
                continue;
            }
            let found = objs.iter().enumerate().any(|(j, o)| {
                j != i
                    && !is_agent(o.class)
                    && c.bbox.area() >= CONTAINER_AREA_RATIO * o.bbox.area()
                    && encloses(&c.bbox, &o.bbox)
            });
            if found {
                mem.containers.push(c.class);
            }
        }
        let is_static =
            |c: ClassId| !is_agent(c) && (Some(c) == self.reference || mem.containers.contains(&c));
        let single = |s: usize, o: usize, predicate: PredId, layer: Layer| Relation {
            subject: s,
            object: o,
            scores: RelScores::Single {
                predicate,
                score: objs[s].score.min(objs[o].score),
                layer: Some(layer),
            },
        };

        // Places: inside the smallest enclosing static object, else the directions
        // towards the one last related to (by id), else the nearest.
        for (i, o) in objs.iter().enumerate() {
            if is_agent(o.class) || is_static(o.class) {
                continue;
            }
            let inside = objs
                .iter()
                .enumerate()
                .filter(|(j, c)| *j != i && is_static(c.class) && encloses(&c.bbox, &o.bbox))
                .min_by(|(a, x), (b, y)| x.bbox.area().total_cmp(&y.bbox.area()).then(a.cmp(b)))
                .map(|(j, _)| j);
            if let Some(r) = inside {
                out.push(single(i, r, self.preds.inside, Layer::Topological));
                if let (Some(oi), Some(ri)) = (o.id, objs[r].id) {
                    mem.last.insert(oi, (ri, frame.t));
                }
                continue;
            }
            // The static object last related to, while it is in view; while it is out of
            // view (a missed detection) for up to KEEP_S, no relation: no re-election.
            let mut kept = None;
            if let Some(&(ri, seen_t)) = o.id.and_then(|oi| mem.last.get(&oi)) {
                kept = objs
                    .iter()
                    .position(|c| c.id == Some(ri) && is_static(c.class));
                if kept.is_none() && frame.t - seen_t <= KEEP_S {
                    continue;
                }
            }
            let (ocx, ocy) = o.bbox.center();
            let dist = |c: &grasp_core::Object| {
                let (x, y) = c.bbox.center();
                (x - ocx).powi(2) + (y - ocy).powi(2)
            };
            let nearest = || {
                objs.iter()
                    .enumerate()
                    .filter(|(j, c)| *j != i && is_static(c.class))
                    .min_by(|(a, x), (b, y)| dist(x).total_cmp(&dist(y)).then(a.cmp(b)))
                    .map(|(j, _)| j)
            };
            let Some(r) = kept.or_else(nearest) else {
                continue;
            };
            if let (Some(oi), Some(ri)) = (o.id, objs[r].id) {
                mem.last.insert(oi, (ri, frame.t));
            }
            let rb = objs[r].bbox;
            let (rcx, rcy) = rb.center();
            let (sx, sy) = self.cfg.offset_scale(&rb);
            let (dx, dy) = ((ocx - rcx) / sx, (ocy - rcy) / sy);
            for p in self.directions(dx, dy).into_iter().flatten() {
                out.push(single(i, r, p, Layer::Topological));
            }
        }
        // Forget what is older than KEEP_S (objects long out of view).
        let now = frame.t;
        mem.last.retain(|_, (_, t)| now - *t <= KEEP_S);

        // Holding by the cover of the object's own area; static objects never held.
        let threshold = self.cfg.cover();
        let mut cands: Vec<(f64, f64, usize, usize)> = Vec::new();
        for (a, ao) in objs.iter().enumerate() {
            if !is_agent(ao.class) {
                continue;
            }
            for (o, oo) in objs.iter().enumerate() {
                if is_agent(oo.class)
                    || is_static(oo.class)
                    || (!self.cfg.hold_reference && Some(oo.class) == self.reference)
                {
                    continue;
                }
                let cover = ao.bbox.intersection(&oo.bbox) / oo.bbox.area().max(1e-9);
                if cover >= threshold {
                    let ((ax, ay), (ox, oy)) = (ao.bbox.center(), oo.bbox.center());
                    cands.push((cover, (ax - ox).powi(2) + (ay - oy).powi(2), a, o));
                }
            }
        }
        // Greedy by decreasing cover; between objects covered alike (a big gripper box
        // over two whole objects), the one nearer the agent's centre.
        cands.sort_by(|x, y| {
            y.0.total_cmp(&x.0)
                .then(x.1.total_cmp(&y.1))
                .then((x.2, x.3).cmp(&(y.2, y.3)))
        });
        let held = one_each(cands.into_iter().map(|(_, _, a, o)| (a, o)), objs.len());
        out.extend(held.map(|(a, o)| single(a, o, self.preds.holding, Layer::Functional)));
        self.drop_below_min(out);
    }

    /// Drops the relations scoring below [`QsrConfig::min_score`].
    fn drop_below_min(&self, out: &mut Vec<Relation>) {
        let min = self.cfg.min_score;
        if min > 0.0 {
            out.retain(|r| matches!(r.scores, RelScores::Single { score, .. } if score >= min));
        }
    }

    /// Directional predicates of a (scaled) centre offset; image y grows downwards.
    fn directions(&self, dx: f64, dy: f64) -> [Option<PredId>; 2] {
        let p = &self.preds;
        let horiz = if dx < 0.0 { p.left_of } else { p.right_of };
        let vert = if dy < 0.0 { p.above } else { p.below };
        if dx == 0.0 && dy == 0.0 {
            return [None, None];
        }
        match self.cfg.direction {
            DirectionRule::DominantAxis => {
                if dx.abs() >= dy.abs() {
                    [Some(horiz), None]
                } else {
                    [Some(vert), None]
                }
            }
            DirectionRule::Sectors { half_angle_deg } => {
                // Angle from the horizontal axis, in [0, 90] degrees.
                let a = dy.abs().atan2(dx.abs()).to_degrees();
                [
                    (a <= half_angle_deg).then_some(horiz),
                    (90.0 - a <= half_angle_deg).then_some(vert),
                ]
            }
        }
    }
}

/// The paper's duplicate removal: of the `(agent, object)` candidates, best first, each
/// taken unless its agent already holds or its object is already held (indexes below `n`).
fn one_each(
    cands: impl Iterator<Item = (usize, usize)>,
    n: usize,
) -> impl Iterator<Item = (usize, usize)> {
    let (mut agent_used, mut obj_used) = (vec![false; n], vec![false; n]);
    cands.filter(move |&(a, o)| {
        let free = !agent_used[a] && !obj_used[o];
        if free {
            agent_used[a] = true;
            obj_used[o] = true;
        }
        free
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::{BBox, Object};

    struct Scene {
        vocab: Vocab,
        src: QsrSource,
        frame: Frame,
    }

    fn scene(cfg: QsrConfig, objs: &[(&str, [f64; 4], f64)]) -> Scene {
        let mut vocab = Vocab::default();
        let src = QsrSource::new(cfg, &mut vocab);
        let objects = objs
            .iter()
            .map(|(c, b, s)| Object {
                id: None,
                class: vocab.classes.intern(c),
                bbox: BBox::from(*b),
                score: *s,
            })
            .collect();
        Scene {
            vocab,
            src,
            frame: Frame {
                index: 0,
                t: 0.0,
                objects,
                relations: vec![],
            },
        }
    }

    /// `(subject position, predicate, object position, layer, score)` of each relation.
    fn rels(s: &Scene) -> Vec<(usize, String, usize, Layer, f64)> {
        s.src
            .relations(&s.frame)
            .into_iter()
            .map(|r| match r.scores {
                RelScores::Single {
                    predicate,
                    score,
                    layer,
                } => (
                    r.subject,
                    s.vocab.predicate_name(predicate).to_owned(),
                    r.object,
                    layer.unwrap(),
                    score,
                ),
                RelScores::Dist(_) => unreachable!(),
            })
            .collect()
    }

    const PLATE: [f64; 4] = [240.0, 110.0, 400.0, 270.0]; // centre (320, 190)

    fn box_at(cx: f64, cy: f64, w: f64, h: f64) -> [f64; 4] {
        [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
    }

    #[test]
    fn each_direction_and_inside() {
        let s = scene(
            QsrConfig::default(),
            &[
                ("plate", PLATE, 0.9),
                ("fork", box_at(200.0, 190.0, 24.0, 96.0), 0.8), // left
                ("knife", box_at(450.0, 200.0, 24.0, 96.0), 0.7), // right
                ("spoon", box_at(330.0, 30.0, 24.0, 40.0), 0.95), // above (smaller y)
                ("cup", box_at(300.0, 400.0, 30.0, 30.0), 0.6),  // below
                ("bowl", box_at(350.0, 200.0, 40.0, 30.0), 0.85), // inside
            ],
        );
        let r = rels(&s);
        let t = Layer::Topological;
        assert_eq!(
            r,
            vec![
                (1, "left_of".into(), 0, t, 0.8),
                (2, "right_of".into(), 0, t, 0.7),
                (3, "above".into(), 0, t, 0.9),
                (4, "below".into(), 0, t, 0.6),
                (5, "inside".into(), 0, t, 0.85),
            ]
        );
    }

    #[test]
    fn inside_margin_shrinks_the_reference() {
        // Centre at x = 250: inside the plate box, but not in the box shrunk by 15%
        // (264..376), so it is left_of.
        let objs = [
            ("plate", PLATE, 0.9),
            ("fork", box_at(250.0, 190.0, 10.0, 10.0), 0.9),
        ];
        let r = rels(&scene(QsrConfig::default(), &objs));
        assert_eq!(r[0].1, "left_of");
        let cfg = QsrConfig {
            inside: InsideRule { margin: 0.0 },
            ..QsrConfig::default()
        };
        assert_eq!(rels(&scene(cfg, &objs))[0].1, "inside");
    }

    #[test]
    fn dominant_axis_and_sectors() {
        // Offset (-100, +60): mostly left, somewhat below.
        let objs = [
            ("plate", PLATE, 0.9),
            ("fork", box_at(220.0, 250.0, 10.0, 10.0), 0.9),
        ];
        let names = |cfg| {
            rels(&scene(cfg, &objs))
                .into_iter()
                .map(|r| r.1)
                .collect::<Vec<_>>()
        };
        assert_eq!(names(QsrConfig::default()), vec!["left_of"]);
        let sectors = |h| QsrConfig {
            direction: DirectionRule::Sectors { half_angle_deg: h },
            ..QsrConfig::default()
        };
        // atan(60/100) = 31 degrees from the horizontal.
        assert_eq!(names(sectors(45.0)), vec!["left_of"]);
        assert!(names(sectors(20.0)).is_empty());
        assert_eq!(names(sectors(60.0)), vec!["left_of", "below"]);
    }

    #[test]
    fn scaling_by_a_wide_reference() {
        // A 400 x 100 table; offset (+150, -60): in pixels mostly right, in units of
        // the table (0.375, -0.6) mostly above.
        let table = [100.0, 200.0, 500.0, 300.0];
        let objs = [
            ("table", table, 0.9),
            ("cup", box_at(450.0, 190.0, 10.0, 10.0), 0.9),
        ];
        let cfg = |scale| QsrConfig {
            reference_class: Some("table".into()),
            scale_by_reference: scale,
            ..QsrConfig::default()
        };
        assert_eq!(rels(&scene(cfg(true), &objs))[0].1, "above");
        assert_eq!(rels(&scene(cfg(false), &objs))[0].1, "right_of");
    }

    #[test]
    fn highest_scored_reference_wins() {
        let s = scene(
            QsrConfig::default(),
            &[
                ("plate", [270.0, 0.0, 370.0, 40.0], 0.5),
                ("fork", box_at(200.0, 190.0, 24.0, 96.0), 0.8),
                ("plate", PLATE, 0.9),
            ],
        );
        let r = rels(&s);
        // Both the fork and the weaker plate relate to plate #2.
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].0, r[0].1.as_str(), r[0].2), (0, "above", 2));
        assert_eq!((r[1].0, r[1].1.as_str(), r[1].2), (1, "left_of", 2));
    }

    #[test]
    fn holding_one_object_per_hand_one_hand_per_object() {
        let s = scene(
            QsrConfig {
                reference_class: None,
                ..QsrConfig::default()
            },
            &[
                ("hand", box_at(200.0, 190.0, 56.0, 56.0), 0.9),
                ("fork", box_at(200.0, 190.0, 24.0, 96.0), 0.8),
                ("knife", box_at(225.0, 190.0, 24.0, 96.0), 0.7),
                ("hand", box_at(205.0, 190.0, 56.0, 40.0), 0.6),
                ("spoon", box_at(500.0, 190.0, 24.0, 96.0), 0.9), // far from both
            ],
        );
        let iou = |a: usize, b: usize| s.frame.objects[a].bbox.iou(&s.frame.objects[b].bbox);
        // Both hands overlap both the fork and the knife; each hand's best is the fork,
        // and hand 0 overlaps it most.
        assert!(iou(0, 1) > iou(3, 1) && iou(3, 1) > iou(3, 2) && iou(3, 2) > iou(0, 2));
        assert!(iou(0, 2) > 0.1);
        let r = rels(&s);
        let f = Layer::Functional;
        // Hand 0 takes the fork; hand 3 then takes the knife, because the fork is
        // taken; nobody holds the spoon.
        assert_eq!(
            r,
            vec![
                (0, "holding".into(), 1, f, 0.8),
                (3, "holding".into(), 2, f, 0.6)
            ]
        );
        // With a single hand, it holds only its best object.
        let mut one = scene(
            QsrConfig {
                reference_class: None,
                ..QsrConfig::default()
            },
            &[],
        );
        one.frame = s.frame.clone();
        one.frame.objects.truncate(3);
        let r = rels(&one);
        assert_eq!(r, vec![(0, "holding".into(), 1, f, 0.8)]);
    }

    #[test]
    fn holding_threshold_agents_and_reference() {
        let s = scene(
            QsrConfig::default(),
            &[
                ("plate", PLATE, 0.9),
                ("hand", box_at(320.0, 190.0, 56.0, 56.0), 0.9), // on the plate
                ("fork", box_at(355.0, 190.0, 24.0, 96.0), 0.9), // touches the hand a bit
            ],
        );
        let r = rels(&s);
        // The hand gets no topological relation, does not hold the plate (static), and
        // the fork's IoU (about 0.05) is under the threshold.
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].0, r[0].1.as_str()), (2, "inside"));
        let cfg = QsrConfig {
            hold_reference: true,
            ..QsrConfig::default()
        };
        let mut s2 = scene(cfg, &[]);
        s2.frame = s.frame.clone();
        let r2 = rels(&s2);
        assert!(r2.iter().any(|x| x.1 == "holding" && x.2 == 0));
    }

    #[test]
    fn min_score_drops_weak_relations() {
        let cfg = QsrConfig {
            min_score: 0.5,
            ..QsrConfig::default()
        };
        let s = scene(
            cfg,
            &[
                ("plate", PLATE, 0.9),
                ("fork", box_at(200.0, 190.0, 24.0, 96.0), 0.4),
                ("knife", box_at(450.0, 190.0, 24.0, 96.0), 0.6),
            ],
        );
        let r = rels(&s);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].0, 2);
    }

    #[test]
    fn annotate_and_one_shot_agree() {
        let mut s = scene(
            QsrConfig::default(),
            &[
                ("plate", PLATE, 0.9),
                ("fork", box_at(200.0, 190.0, 24.0, 96.0), 0.8),
            ],
        );
        let one = QsrSource::new(QsrConfig::default(), &mut s.vocab).relations(&s.frame);
        let mut f = s.frame.clone();
        s.src.annotate(&mut f);
        assert_eq!(f.relations, one);
        assert_eq!(one.len(), 1);
    }

    /// A robot scene: `(class, box, id)`, scores 0.9.
    fn robot(objs: &[(&str, [f64; 4], u64)]) -> (Vocab, QsrSource, Frame) {
        let mut vocab = Vocab::default();
        let cfg = QsrConfig {
            agent_classes: vec!["gripper".into()],
            ..QsrConfig::default()
        };
        let src = QsrSource::new(cfg, &mut vocab);
        let objects = objs
            .iter()
            .map(|(c, b, id)| Object {
                id: Some(*id),
                class: vocab.classes.intern(c),
                bbox: BBox::from(*b),
                score: 0.9,
            })
            .collect();
        let frame = Frame {
            index: 0,
            t: 0.0,
            objects,
            relations: vec![],
        };
        (vocab, src, frame)
    }

    /// `(subject id, predicate, object id)` of each relation.
    fn named(v: &Vocab, f: &Frame, rels: &[Relation]) -> Vec<(u64, String, u64)> {
        rels.iter()
            .map(|r| match r.scores {
                RelScores::Single { predicate, .. } => (
                    f.objects[r.subject].id.unwrap(),
                    v.predicate_name(predicate).to_owned(),
                    f.objects[r.object].id.unwrap(),
                ),
                RelScores::Dist(_) => unreachable!(),
            })
            .collect()
    }

    const SOURCE: [f64; 4] = [20.0, 320.0, 330.0, 450.0];
    const BIN_A: [f64; 4] = [340.0, 320.0, 410.0, 450.0];
    const BIN_B: [f64; 4] = [415.0, 320.0, 485.0, 450.0];

    #[test]
    fn auto_rules_follow_the_agents() {
        let rules = |agents: &[&str]| {
            QsrConfig {
                agent_classes: agents.iter().map(|a| a.to_string()).collect(),
                ..QsrConfig::default()
            }
            .resolved_rules()
        };
        assert_eq!(rules(&["hand", "person"]), QsrRules::Paper);
        assert_eq!(rules(&["person"]), QsrRules::Paper);
        assert_eq!(rules(&["gripper"]), QsrRules::Containers);
        assert_eq!(rules(&["robot", "hand"]), QsrRules::Paper);
        let forced = QsrConfig {
            agent_classes: vec!["gripper".into()],
            rules: QsrRules::Paper,
            ..QsrConfig::default()
        };
        assert_eq!(forced.resolved_rules(), QsrRules::Paper);
        // The record of the paper's setting is what it always was; the container
        // rules are written out with their threshold.
        let mut paper = QsrConfig::default();
        paper.record_rules(&["hand".into()]);
        assert_eq!(paper, QsrConfig::default());
        let mut robot = QsrConfig::default();
        robot.record_rules(&["gripper".into()]);
        assert_eq!(robot.rules, QsrRules::Containers);
        assert_eq!(robot.holding_cover, Some(DEFAULT_HOLDING_COVER));
        assert!(QsrConfig {
            holding_cover: Some(0.0),
            ..QsrConfig::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn containers_are_instances_and_a_big_gripper_holds_a_small_object() {
        // A can in the source bin under a gripper box eight times its area.
        let can = box_at(100.0, 390.0, 26.0, 34.0);
        let gripper = box_at(100.0, 380.0, 72.0, 96.0);
        let (v, src, mut f) = robot(&[
            ("gripper", gripper, 1),
            ("bin", SOURCE, 2),
            ("bin", BIN_A, 3),
            ("bin", BIN_B, 4),
            ("can", can, 7),
        ]);
        assert!(BBox::from(gripper).iou(&BBox::from(can)) < 0.15);
        let mut mem = QsrMemory::default();
        let mut out = Vec::new();
        src.relations_with(&f, &mut mem, &mut out);
        assert_eq!(
            named(&v, &f, &out),
            vec![(7, "inside".into(), 2), (1, "holding".into(), 7)]
        );
        assert_eq!(mem.container_classes(), &[v.classes.get("bin").unwrap()]);
        // The can lifted out of the bin, nearer bin A than the source: it stays placed
        // relative to the source (kept by id) until a bin encloses it.
        f.objects[4].bbox = BBox::from(box_at(335.0, 250.0, 26.0, 34.0));
        f.objects[0].bbox = BBox::from(box_at(335.0, 240.0, 72.0, 96.0));
        src.relations_with(&f, &mut mem, &mut out);
        let r = named(&v, &f, &out);
        assert_eq!((r[0].0, r[0].2), (7, 2), "{r:?}");
        assert_eq!(r[1], (1, "holding".into(), 7));
        // Put in bin B: inside it, another instance of the class.
        f.objects[4].bbox = BBox::from(box_at(450.0, 390.0, 26.0, 34.0));
        f.objects[0].bbox = BBox::from(box_at(450.0, 300.0, 72.0, 96.0));
        src.relations_with(&f, &mut mem, &mut out);
        assert_eq!(named(&v, &f, &out), vec![(7, "inside".into(), 4)]);
    }

    #[test]
    fn a_big_gripper_over_two_whole_objects_holds_the_nearer() {
        let (v, src, f) = robot(&[
            ("bin", SOURCE, 2),
            ("can", box_at(100.0, 390.0, 26.0, 34.0), 7),
            ("milk", box_at(150.0, 390.0, 30.0, 50.0), 8),
            ("gripper", box_at(140.0, 380.0, 112.0, 128.0), 1),
        ]);
        let r = named(&v, &f, &src.relations(&f));
        assert_eq!(r.last(), Some(&(1, "holding".into(), 8)), "{r:?}");
    }

    #[test]
    fn a_gripper_never_holds_a_container() {
        // The gripper inside an empty bin's box, once the bins are known containers.
        let (v, src, mut f) = robot(&[
            ("bin", SOURCE, 2),
            ("can", box_at(100.0, 390.0, 26.0, 34.0), 7),
            ("bin", [340.0, 320.0, 400.0, 390.0], 3),
            ("gripper", box_at(370.0, 355.0, 56.0, 64.0), 1),
        ]);
        let mut mem = QsrMemory::default();
        let mut out = Vec::new();
        src.relations_with(&f, &mut mem, &mut out);
        assert_eq!(named(&v, &f, &out), vec![(7, "inside".into(), 2)]);
        // Without the memory of the bins, this frame's alone still finds them.
        f.objects.truncate(4);
        assert_eq!(src.relations(&f), out);
    }

    #[test]
    fn config_validation() {
        assert!(QsrConfig::default().validate().is_ok());
        let bad = |c: QsrConfig| assert!(c.validate().is_err());
        bad(QsrConfig {
            holding_iou: 0.0,
            ..QsrConfig::default()
        });
        bad(QsrConfig {
            inside: InsideRule { margin: 0.5 },
            ..QsrConfig::default()
        });
        bad(QsrConfig {
            direction: DirectionRule::Sectors {
                half_angle_deg: 95.0,
            },
            ..QsrConfig::default()
        });
    }
}
