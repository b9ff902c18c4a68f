//! Phase I as one streaming stage: frames in, grounded actions out.
//!
//! Per frame: the detector threshold alpha, tracking when the input has no ids, the
//! relation source (the input's scores, or QSR for detection-only input), the
//! multi-layer graph (paper III-A), the continuous graph (III-B), then Algorithm 1
//! (III-C). Memory is bounded by the windows and the live objects, not by the number
//! of frames: the continuous graph keeps zeta + slack + 1 frames of history (41 with
//! the defaults; see [`Learner::new`] and [`ExtractConfig::slack`]).

use crate::extract::{ActionExtractor, ExtractConfig, GroundedAction};
use grasp_core::{BBox, ClassId, Frame, Layer, LayerTable, NodeId, PredId, Triple, Vocab};
use grasp_graph::qsr::{QsrConfig, QsrMemory, QsrRules, QsrSource};
use grasp_graph::{
    Change, ContinuousGraph, FrameGraph, GraphConfig, MultiLayerBuilder, MultiLayerConfig,
};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;

/// Where the relations of a frame come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RelationMode {
    /// The input's relations; QSR for detection-only input: frames get QSR relations
    /// until the stream carries a relation of its own, and never after.
    #[default]
    Auto,
    /// Only the input's relations.
    Input,
    /// Only QSR relations from the boxes (the input's are replaced).
    Qsr,
}

/// All Phase I parameters. The defaults are the paper's where it gives one (alpha,
/// theta, sigma, zeta); the others are this implementation's, among them the `hand`
/// agent class, episode mode and its slack of 30 frames ([`ExtractConfig::slack`]),
/// the confidence decay, the relation threshold and the tracking settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnConfig {
    /// Object detection score threshold alpha (paper: 0.194).
    pub alpha: f64,
    /// Where the relations come from: the input's, or QSR from the boxes (default
    /// [`RelationMode::Auto`]).
    pub relations: RelationMode,
    /// The QSR source (paper IV-C) for detection-only input; its agent classes are
    /// those of the learner ([`LearnConfig::agent_classes`], which also resolve its
    /// `rules = "auto"`: the paper's rules for a human's hand, the container rules
    /// for a robot's gripper).
    pub qsr: QsrConfig,
    /// Classes whose nodes are agents (paper: person; the dinner table's hand too).
    pub agent_classes: Vec<String>,
    /// The multi-layer frame graph (paper III-A): the score a layer's winning
    /// predicate needs to become an edge.
    pub frame_graph: MultiLayerConfig,
    /// The continuous scene graph (paper III-B): state refinement theta, confidence
    /// sigma, decay, node lifetime, history. Its `history_frames` is raised to
    /// zeta + slack + 1 by [`Learner::new`].
    pub graph: GraphConfig,
    /// Algorithm 1 (paper III-C): zeta, mode and slack.
    pub extract: ExtractConfig,
    /// Used only for streams without track ids.
    pub tracking: crate::tracking::TrackingConfig,
    /// How the grounded actions become schemas once the stream has ended: lifting
    /// over kinds, from-places, mutex deletes, negative preconditions
    /// ([`crate::generalize`]); not used while streaming.
    pub model: crate::generalize::ModelConfig,
}

impl Default for LearnConfig {
    fn default() -> Self {
        Self {
            alpha: 0.194,
            relations: RelationMode::Auto,
            qsr: QsrConfig::default(),
            agent_classes: vec!["person".into(), "hand".into()],
            frame_graph: MultiLayerConfig::default(),
            graph: GraphConfig::default(),
            extract: ExtractConfig::default(),
            tracking: crate::tracking::TrackingConfig::default(),
            model: crate::generalize::ModelConfig::default(),
        }
    }
}

/// Why [`Learner::push`] rejected a frame.
#[derive(Debug, Error, PartialEq)]
pub enum LearnError {
    /// The OC-SORT tracker could not be built from [`LearnConfig::tracking`] (the
    /// message says which parameter).
    #[error("tracker: {0}")]
    Tracker(String),
    /// Two objects of one frame carry the same id, so they would be one node of the
    /// scene graph.
    #[error("frame {frame}: two objects with id {id}")]
    DuplicateId {
        /// Index of the frame.
        frame: u64,
        /// The id given twice.
        id: NodeId,
    },
}

/// Assigns track ids to a frame's objects. Objects the tracker does not confirm
/// this frame are removed (with their relations).
pub trait Tracker: Send {
    /// Sets the id of each object of `frame` to its track, and removes the objects
    /// no confirmed track claims.
    fn assign(&mut self, frame: &mut Frame, vocab: &Vocab);
}

/// What Phase I learned from one stream.
#[derive(Debug, Clone, Default)]
pub struct Learned {
    /// The grounded actions, in order of emission.
    pub actions: Vec<GroundedAction>,
    /// The refined state (every layer) before the demonstration: zeta frames (no
    /// slack) before the onset of the first functional relation of an agent, not
    /// before the first frame; the last frame when no agent relation appeared.
    pub init: Vec<(Layer, Triple)>,
    /// The frame `init` was read at.
    pub init_frame: u64,
    /// The topological state at the last frame.
    pub last: Vec<Triple>,
    /// Class of every node named in `init`, `last`, an action or a functional
    /// relation, remembered while the node was alive.
    pub classes: BTreeMap<NodeId, ClassId>,
    /// The agents among them.
    pub agents: BTreeSet<NodeId>,
    /// Index of the first frame pushed (`None` before any).
    pub first_frame: Option<u64>,
    /// Index of the last frame pushed.
    pub last_frame: Option<u64>,
    /// Frames pushed.
    pub frames: u64,
    /// Detections under alpha, dropped before tracking.
    pub below_alpha: u64,
    /// For each object node, the topological predicates that a refined relation from
    /// a non-agent subject to it took at some point of the stream. Each pair has at
    /// most one topological relation at a time (the layer's argmax, paper III-A), so
    /// these predicates exclude each other: the mutex groups of the action model
    /// ([`crate::generalize`]). Bounded by objects times predicates.
    pub topological: BTreeMap<NodeId, BTreeSet<PredId>>,
    /// Where each node of `classes` was: its first box (the first frame it was
    /// seen in: before any action moved it, for an object seen from the start), and
    /// its latest box (the last frame it was seen in, at [`Learner::finish`]); the
    /// report's demonstrated boxes.
    pub boxes: BTreeMap<NodeId, (BBox, BBox)>,
    /// Some frame came without ids and the tracker gave them: the node ids are the
    /// tracker's, not the perception's own.
    pub tracked: bool,
}

/// The streaming learner: Phase I over one demonstration, frame by frame
/// ([`push`](Self::push)), ending with [`finish`](Self::finish). Phase II's
/// orchestrator runs one too, as the live scene graph of the robot's perception.
pub struct Learner {
    /// The parameters, with `graph.history_frames` already raised for the windows.
    pub config: LearnConfig,
    builder: MultiLayerBuilder,
    graph: ContinuousGraph,
    extractor: ActionExtractor,
    tracker: Option<Box<dyn Tracker>>,
    qsr: Option<QsrSource>,
    /// What the container rules remember from frame to frame.
    qsr_memory: QsrMemory,
    input_relations_seen: bool,
    /// The last frame's relations came from QSR.
    qsr_now: bool,
    fg: FrameGraph,
    changes: Vec<Change>,
    /// Scratch: the ids of the frame being pushed, to find a duplicate.
    ids: Vec<NodeId>,
    emitted: Vec<GroundedAction>,
    learned: Learned,
    agents_resolved: usize,
    init_taken: bool,
}

impl Learner {
    /// A learner with `table` assigning each triplet its layer (paper III-A). Raises
    /// the continuous graph's `history_frames` to at least zeta + slack + 1 frames,
    /// so that Algorithm 1's look-back (zeta, stretched by up to slack) can still be
    /// answered.
    pub fn new(mut config: LearnConfig, table: LayerTable) -> Self {
        // Algorithm 1 looks zeta (+ slack) frames back; the graph must remember that far.
        config.graph.history_frames = config
            .graph
            .history_frames
            .max(config.extract.zeta + config.extract.slack + 1);
        Self {
            builder: MultiLayerBuilder::new(config.frame_graph, table),
            graph: ContinuousGraph::new(config.graph),
            extractor: ActionExtractor::new(config.extract),
            tracker: None,
            qsr: None,
            qsr_memory: QsrMemory::default(),
            input_relations_seen: false,
            qsr_now: false,
            fg: FrameGraph::default(),
            changes: Vec::new(),
            ids: Vec::new(),
            emitted: Vec::new(),
            learned: Learned::default(),
            agents_resolved: usize::MAX,
            init_taken: false,
            config,
        }
    }

    /// Tracks streams that have no ids with `t` instead of OC-SORT with
    /// [`LearnConfig::tracking`].
    pub fn with_tracker(mut self, t: Box<dyn Tracker>) -> Self {
        self.tracker = Some(t);
        self
    }

    /// What was learned so far (actions, classes of the nodes they name).
    pub fn learned(&self) -> &Learned {
        &self.learned
    }

    /// The name `<class>_<id>` of a node named by an action, init or goal, as the
    /// PDDL outputs will call it.
    pub fn node_name(&self, id: NodeId, vocab: &Vocab) -> String {
        grasp_domain::object_name(
            self.learned.classes.get(&id).map(|&c| vocab.class_name(c)),
            id,
        )
    }

    /// The live continuous scene graph.
    pub fn graph(&self) -> &ContinuousGraph {
        &self.graph
    }

    /// The refined-state changes of the frame last pushed (what the timeline
    /// recorder writes).
    pub fn changes(&self) -> &[Change] {
        &self.changes
    }

    /// QSR's reference class (paper IV-C: the plate), when the last frame's
    /// relations came from QSR and it has one.
    /// Under the container rules, the reference class is only a container class known
    /// from the start: see [`qsr_containers`](Self::qsr_containers).
    pub fn qsr_reference(&self) -> Option<ClassId> {
        match (self.qsr_now, &self.qsr) {
            (true, Some(q)) if q.rules() == QsrRules::Paper => q.reference_class(),
            _ => None,
        }
    }

    /// The QSR rules in use, once a frame's relations came from QSR (never `Auto`).
    pub fn qsr_rules(&self) -> Option<QsrRules> {
        self.qsr.as_ref().map(QsrSource::rules)
    }

    /// Under the container rules, when the last frame's relations came from QSR: the
    /// container classes found so far, and the reference class (a container class
    /// from the start) when there is one.
    pub fn qsr_containers(&self) -> Option<(&[ClassId], Option<ClassId>)> {
        match (self.qsr_now, &self.qsr) {
            (true, Some(q)) if q.rules() == QsrRules::Containers => {
                Some((self.qsr_memory.container_classes(), q.reference_class()))
            }
            _ => None,
        }
    }

    /// Algorithm 1's windows so far that gave no action, by why.
    pub fn fruitless(&self) -> crate::extract::Fruitless {
        self.extractor.fruitless()
    }

    fn resolve_agents(&mut self, vocab: &Vocab) {
        // Re-resolve when the vocabulary grew: an agent class may appear late.
        if self.agents_resolved != vocab.classes.len() {
            let ids = self
                .config
                .agent_classes
                .iter()
                .filter_map(|c| vocab.classes.get(c))
                .collect();
            self.graph.set_agent_classes(ids);
            self.agents_resolved = vocab.classes.len();
        }
    }

    fn note_node(&mut self, id: NodeId) {
        if let Some(n) = self.graph.node(id) {
            self.learned.classes.entry(id).or_insert(n.class);
            let b = self
                .learned
                .boxes
                .entry(id)
                .or_insert((n.first_bbox, n.bbox));
            b.1 = n.bbox;
            if self.graph.is_agent(id) {
                self.learned.agents.insert(id);
            }
        }
    }

    /// Feeds one frame; returns the actions emitted at this frame.
    ///
    /// # Errors
    ///
    /// [`LearnError::Tracker`] when the first frame without ids needs the tracker and
    /// [`LearnConfig::tracking`] does not make one; [`LearnError::DuplicateId`] when two
    /// objects of the frame carry one id.
    pub fn push(
        &mut self,
        mut frame: Frame,
        vocab: &mut Vocab,
    ) -> Result<&[GroundedAction], LearnError> {
        self.push_mut(&mut frame, vocab)
    }

    /// [`Learner::push`] of a frame the caller keeps, to read the next one into
    /// ([`grasp_core::input::FrameReader::next_into`]): a stream then allocates no
    /// frame per frame. The frame is left filtered (and annotated, with QSR relations).
    ///
    /// # Errors
    ///
    /// Those of [`Learner::push`].
    pub fn push_mut(
        &mut self,
        frame: &mut Frame,
        vocab: &mut Vocab,
    ) -> Result<&[GroundedAction], LearnError> {
        let alpha = self.config.alpha;
        let before = frame.objects.len();
        frame.retain_objects(|o| o.score >= alpha);
        self.learned.below_alpha += (before - frame.objects.len()) as u64;
        if frame.objects.iter().any(|o| o.id.is_none()) {
            self.learned.tracked = true;
            if self.tracker.is_none() {
                let t = crate::tracking::OcSortTracker::new(
                    &self.config.tracking,
                    &self.config.agent_classes,
                )
                .map_err(|e| LearnError::Tracker(e.to_string()))?;
                self.tracker = Some(Box::new(t));
            }
            if let Some(t) = &mut self.tracker {
                t.assign(frame, vocab);
            }
        }
        // Scratch buffers kept from frame to frame: a stream allocates nothing per frame
        // here (small allocations that live one frame, between the few that live long,
        // grow glibc's heap over a long stream).
        let mut ids = std::mem::take(&mut self.ids);
        ids.clear();
        ids.extend(frame.objects.iter().filter_map(|o| o.id));
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(LearnError::DuplicateId {
                frame: frame.index,
                id: w[0],
            });
        }
        self.ids = ids;
        self.input_relations_seen |= !frame.relations.is_empty();
        let use_qsr = match self.config.relations {
            RelationMode::Input => false,
            RelationMode::Qsr => true,
            RelationMode::Auto => !self.input_relations_seen,
        };
        self.qsr_now = use_qsr;
        if use_qsr {
            let cfg = &self.config;
            let q = self.qsr.get_or_insert_with(|| {
                let qcfg = QsrConfig {
                    agent_classes: cfg.agent_classes.clone(),
                    ..cfg.qsr.clone()
                };
                QsrSource::new(qcfg, vocab)
            });
            frame.relations.clear();
            q.annotate_with(frame, &mut self.qsr_memory);
        }
        self.resolve_agents(vocab);
        self.builder.build(frame, vocab, &mut self.fg);
        let mut changes = std::mem::take(&mut self.changes);
        changes.clear();
        changes.extend_from_slice(self.graph.update(&self.fg));
        // Remember the classes of agents and the objects they act on while the nodes
        // are alive: the actions naming them are emitted zeta frames later.
        for c in changes.iter().filter(|c| c.layer == Layer::Functional) {
            self.note_node(c.subject);
            self.note_node(c.object);
        }
        for c in changes.iter().filter(|c| c.layer == Layer::Topological) {
            if let Some(p) = c.to {
                if !self.graph.is_agent(c.subject) {
                    self.learned
                        .topological
                        .entry(c.object)
                        .or_default()
                        .insert(p);
                }
            }
        }

        if !self.init_taken {
            let onset = changes.iter().find(|c| {
                c.layer == Layer::Functional && c.to.is_some() && self.graph.is_agent(c.subject)
            });
            if let Some(c) = onset {
                let at = c
                    .frame
                    .saturating_sub(self.config.extract.zeta)
                    .max(self.learned.first_frame.unwrap_or(frame.index));
                self.take_init(at, c.frame);
            }
        }
        self.emitted.clear();
        self.extractor
            .step(&self.graph, &changes, &mut self.emitted);
        self.record_emitted();
        self.learned.first_frame.get_or_insert(frame.index);
        self.learned.last_frame = Some(frame.index);
        self.learned.frames += 1;
        self.changes = changes;
        Ok(&self.emitted)
    }

    /// The initial state: the refined relations at `at`. When `at` is the stream's
    /// first frame (the first action starts within zeta frames of the start), a node
    /// with no refined relation there yet takes its first refined ones up to `until`,
    /// so that init always holds the state before the first action.
    fn take_init(&mut self, at: u64, until: u64) {
        let mut init = Vec::new();
        for l in Layer::ALL {
            init.extend(self.graph.relations(l, at).into_iter().map(|t| (l, t)));
        }
        if Some(at) == self.learned.first_frame {
            for f in at + 1..=until {
                for l in Layer::ALL {
                    for t in self.graph.relations(l, f) {
                        if !init.iter().any(|(m, u)| *m == l && u.subject == t.subject) {
                            init.push((l, t));
                        }
                    }
                }
            }
        }
        for (_, t) in &init {
            self.note_node(t.subject);
            self.note_node(t.object);
        }
        self.learned.init = init;
        self.learned.init_frame = at;
        self.init_taken = true;
    }

    fn record_emitted(&mut self) {
        let emitted = std::mem::take(&mut self.emitted);
        for a in &emitted {
            for t in std::iter::once(&a.trigger)
                .chain(&a.pre)
                .chain(&a.add)
                .chain(&a.del)
            {
                self.note_node(t.subject);
                self.note_node(t.object);
            }
        }
        self.learned.actions.extend(emitted.iter().cloned());
        self.emitted = emitted;
    }

    /// Ends the stream: flushes open episodes and returns what was learned.
    pub fn finish(mut self) -> Learned {
        self.emitted.clear();
        self.extractor.finish(&self.graph, &mut self.emitted);
        self.record_emitted();
        if let Some(now) = self.graph.frame() {
            if !self.init_taken {
                self.take_init(now, now);
            }
            self.learned.last = self.graph.relations(Layer::Topological, now);
            for t in self.learned.last.clone() {
                self.note_node(t.subject);
                self.note_node(t.object);
            }
            // Where each object was last seen (a node the graph has dropped keeps
            // the box it had when last noted).
            for (id, b) in &mut self.learned.boxes {
                if let Some(n) = self.graph.node(*id) {
                    b.1 = n.bbox;
                }
            }
        }
        self.learned
    }
}
