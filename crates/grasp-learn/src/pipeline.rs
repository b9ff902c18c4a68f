//! Phase I from the first frame to what was learned: the one loop every front end
//! drives, whatever its frames come from (a file or standard input through
//! `grasp_core`'s reader, a model through `grasp learn VIDEO --model`, the Python
//! package's `Learner`, the simulator's frames in memory).
//!
//! A [`Pipeline`] owns the streaming [`Learner`] (paper III: the multi-layer and
//! continuous scene graphs, Algorithm 1), the optional [`TimelineRecorder`] and an
//! optional [`ActionSink`] that gets each action as it is emitted. It applies the
//! input's header rules (its agent classes, when none were given), takes frames one at
//! a time ([`Pipeline::push`], or [`Pipeline::read`] for a whole reader) and finishes
//! into [`Finished`]: what was learned, the parameters it was learned with, and, when
//! nothing came of the demonstration, [`Hint`] saying why from what it saw.

use crate::extract::GroundedAction;
use crate::learner::{LearnConfig, LearnError, Learned, Learner};
use crate::timeline::{TimelineOptions, TimelineRecorder};
use grasp_core::input::{FrameReader, Header, InputError};
use grasp_core::{Frame, Layer, LayerTable, NodeId, Vocab};
use grasp_domain::StreamAction;
use grasp_graph::qsr::QsrRules;
use std::fmt;
use std::io::{self, BufRead, Write};
use thiserror::Error;

/// Where the actions go as they are emitted (`grasp learn --actions-jsonl`): each
/// action the moment Algorithm 1 emits it, then a flush once the frame's actions are
/// all out, so a consumer can act while the demonstration is still read.
pub trait ActionSink: Send {
    /// One action, as the action stream's record.
    ///
    /// # Errors
    /// When the action cannot be written out.
    fn action(&mut self, action: &StreamAction) -> io::Result<()>;

    /// The actions of one frame are all given.
    ///
    /// # Errors
    /// When what was written cannot be pushed out.
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl<S: ActionSink + ?Sized> ActionSink for &mut S {
    fn action(&mut self, action: &StreamAction) -> io::Result<()> {
        (**self).action(action)
    }

    fn flush(&mut self) -> io::Result<()> {
        (**self).flush()
    }
}

/// The action stream as JSON Lines (one [`StreamAction`] per line) on a writer,
/// flushed after every frame that emitted.
pub struct JsonLines<W>(pub W);

impl<W: Write + Send> ActionSink for JsonLines<W> {
    fn action(&mut self, action: &StreamAction) -> io::Result<()> {
        // One write per line: a reader of a pipe never sees half a line from us.
        let mut line = serde_json::to_string(action).map_err(io::Error::other)?;
        line.push('\n');
        self.0.write_all(line.as_bytes())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}

/// Why the pipeline stopped.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// The learner rejected a frame.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The reader could not read a frame ([`Pipeline::read`]).
    #[error(transparent)]
    Read(#[from] InputError),
    /// The timeline could not be written.
    #[error(transparent)]
    Timeline(io::Error),
    /// The action sink failed.
    #[error(transparent)]
    Sink(io::Error),
}

/// How far a stream has got: given to [`Pipeline::read`]'s callback after each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Frames learned from so far.
    pub frames: u64,
    /// Actions emitted so far.
    pub actions: usize,
    /// Actions emitted at this frame.
    pub emitted: usize,
}

/// What the pipeline saw, for a [`Hint`] when nothing came of the demonstration.
#[derive(Debug, Clone, Default)]
struct Seen {
    /// The classes in view, by id (`classes[c]`: class `c` was seen).
    classes: Vec<bool>,
    /// A node of an agent class was in view.
    agent: bool,
    /// A functional relation from an agent was refined (an agent held something).
    held: bool,
    /// An object of QSR's reference class was in view while QSR made the relations.
    reference: bool,
    /// The container rules made the relations, and no static object was found
    /// (`Some(false)`), or one was (`Some(true)`).
    containers: Option<bool>,
}

/// Why a demonstration gave no action, or a problem with an empty goal, from what
/// the pipeline saw: the first of these causes that holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Hint {
    /// No node of an agent class was ever in view: only an agent's functional
    /// relation triggers an action (paper III-C).
    NoAgent {
        /// The agent classes in use.
        agent_classes: Vec<String>,
        /// The classes that were in view, by name.
        seen: Vec<String>,
    },
    /// Agents were in view but never held anything: no functional relation from an
    /// agent was refined.
    NeverHeld {
        /// When QSR made the relations: its holding rule, in words.
        qsr_holding: Option<String>,
    },
    /// The relations came from QSR (paper IV-C) and no object of its reference class
    /// was in view, so no object had a place.
    NoReference {
        /// QSR's reference class.
        class: String,
        /// The classes that were in view, by name.
        seen: Vec<String>,
    },
    /// The relations came from QSR's container rules and no static object was found:
    /// no object of the reference class was in view, and no object's box ever enclosed
    /// another's, so no object had a place.
    NoContainer {
        /// QSR's reference class, when there is one.
        class: Option<String>,
        /// The classes that were in view, by name.
        seen: Vec<String>,
    },
    /// Objects were held, but no topological relation between objects was ever
    /// refined: an action needs the held object's place before and after.
    NoPlaces,
    /// Objects were held, but no episode gave an action (Algorithm 1 needs `P` and
    /// an `E` that differs from it).
    Unchanged {
        /// Times the held object had no topological relation before the grasp.
        no_before: u64,
        /// Times it had none after the release that was not already a precondition.
        no_change: u64,
    },
    /// Actions were found, but the moved objects have no topological relation at
    /// the last frame, so the problem's goal (their final places) is empty.
    EmptyGoal {
        /// The moved objects' names.
        moved: Vec<String>,
        /// The last frame.
        last_frame: u64,
    },
    /// Actions were found, but no relation was refined at the frame the initial state
    /// is read at, so the problem's init is empty.
    EmptyInit {
        /// The frame init was read at.
        init_frame: u64,
    },
}

impl fmt::Display for Hint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Hint::NoAgent {
                agent_classes,
                seen,
            } => write!(
                f,
                "no action: no object of an agent class ({}) was in view; only an agent's functional relation (such as holding) triggers an action (agent_classes names them; classes seen: {})",
                agent_classes.join(", "),
                names(seen)
            ),
            Hint::NeverHeld { qsr_holding } => {
                f.write_str(
                    "no action: agents were in view but never held anything (no functional relation from an agent, such as holding, was refined)",
                )?;
                match qsr_holding {
                    Some(rule) => write!(f, "; QSR holds by {rule}"),
                    None => Ok(()),
                }
            }
            Hint::NoReference { class, seen } => write!(
                f,
                "no action: no reference object ({class}) was in view; the QSR relations place objects relative to it, so no held object had a place before or after (reference class `{class}` not in the stream; classes seen: {}; --reference-class names another, --qsr-rules containers places objects in the containers found)",
                names(seen)
            ),
            Hint::NoContainer { class, seen } => write!(
                f,
                "no action: QSR's container rules found no static object ({}no object's box ever enclosed another's centre), so no held object had a place before or after (classes seen: {}; --reference-class names the class of the places)",
                match class {
                    Some(c) => format!("reference class `{c}` not in the stream, and "),
                    None => String::new(),
                },
                names(seen)
            ),
            Hint::NoPlaces => f.write_str(
                "no action: objects were held, but no topological relation between objects (on, left of, ...) was ever refined; an action needs the held object's place before and after",
            ),
            Hint::Unchanged {
                no_before,
                no_change,
            } => write!(
                f,
                "no action: objects were held {} times, but none gave an action: {no_before} times the held object had no topological relation before the grasp, {no_change} times none after the release that was new",
                no_before + no_change
            ),
            Hint::EmptyGoal { moved, last_frame } => write!(
                f,
                "the problem's goal is empty: the moved objects ({}) have no topological relation at the last frame ({last_frame}); were they still held, or out of view?",
                moved.join(", ")
            ),
            Hint::EmptyInit { init_frame } => write!(
                f,
                "the problem's init is empty: no relation was refined at frame {init_frame}, where the state before the first action is read (zeta frames before its onset); did the stream start with the action, or were the objects out of view?"
            ),
        }
    }
}

/// `a, b, c`, or `none`.
fn names(v: &[String]) -> String {
    if v.is_empty() {
        "none".to_owned()
    } else {
        v.join(", ")
    }
}

/// What a pipeline learned from one stream.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The actions, the initial and last states, the classes of the nodes.
    pub learned: Learned,
    /// The parameters, with the header's rules applied (what the report records).
    pub config: LearnConfig,
    /// Why nothing came of the demonstration, when nothing did: no action, or a
    /// problem whose goal is empty.
    pub hint: Option<Hint>,
}

/// Phase I over one stream: the learner, the timeline and the action sink, fed one
/// frame at a time (see the module docs).
pub struct Pipeline<'s> {
    config: LearnConfig,
    table: LayerTable,
    header_agents: bool,
    timeline: Option<(Box<dyn Write + Send + 's>, TimelineOptions)>,
    recorder: Option<TimelineRecorder<Box<dyn Write + Send + 's>>>,
    sink: Option<Box<dyn ActionSink + 's>>,
    learner: Option<Learner>,
    seen: Seen,
}

impl<'s> Pipeline<'s> {
    /// A pipeline learning with `config`, `table` assigning each triplet its layer
    /// (paper III-A). The input header's agent classes apply (see
    /// [`agent_classes_given`](Self::agent_classes_given)).
    pub fn new(config: LearnConfig, table: LayerTable) -> Self {
        Self {
            config,
            table,
            header_agents: true,
            timeline: None,
            recorder: None,
            sink: None,
            learner: None,
            seen: Seen::default(),
        }
    }

    /// Whether the user named the agent classes (a flag, an option or a config
    /// file): then a header's `agent_classes` does not replace them.
    pub fn agent_classes_given(mut self, given: bool) -> Self {
        self.header_agents = !given;
        self
    }

    /// Also writes the timeline of the stream (`grasp learn --timeline`) to `w`.
    pub fn timeline(mut self, w: impl Write + Send + 's, opts: TimelineOptions) -> Self {
        self.timeline = Some((Box::new(w), opts));
        self
    }

    /// Also gives each action to `sink` as it is emitted.
    pub fn sink(mut self, sink: impl ActionSink + 's) -> Self {
        self.sink = Some(Box::new(sink));
        self
    }

    /// The input's header, before its first frame: its agent classes replace the
    /// configuration's unless they were given.
    pub fn header(&mut self, header: &Header) {
        if self.header_agents && self.learner.is_none() {
            if let Some(ac) = &header.agent_classes {
                self.config.agent_classes = ac.clone();
            }
        }
    }

    /// The learner, from the first frame on.
    pub fn learner(&self) -> Option<&Learner> {
        self.learner.as_ref()
    }

    /// Frames learned from so far.
    pub fn frames(&self) -> u64 {
        self.learner.as_ref().map_or(0, |l| l.learned().frames)
    }

    /// Actions emitted so far.
    pub fn actions(&self) -> usize {
        self.learner
            .as_ref()
            .map_or(0, |l| l.learned().actions.len())
    }

    /// Feeds one frame (left filtered and annotated, as [`Learner::push_mut`] leaves
    /// it); returns the actions emitted at this frame, which the sink has been given.
    ///
    /// # Errors
    /// When the learner rejects the frame, or the timeline or the sink cannot be
    /// written.
    pub fn push(
        &mut self,
        frame: &mut Frame,
        vocab: &mut Vocab,
    ) -> Result<&[GroundedAction], PipelineError> {
        if self.learner.is_none() {
            let l = Learner::new(self.config.clone(), self.table.clone());
            if let Some((w, opts)) = self.timeline.take() {
                self.recorder =
                    Some(TimelineRecorder::new(w, opts, &l).map_err(PipelineError::Timeline)?);
            }
            self.learner = Some(l);
        }
        let Some(l) = &mut self.learner else {
            unreachable!("the learner was made above")
        };
        let emitted = l.push_mut(frame, vocab)?.len();
        note(&mut self.seen, l, frame, vocab);
        if let Some(r) = &mut self.recorder {
            r.record(l, vocab).map_err(PipelineError::Timeline)?;
        }
        if let (Some(s), true) = (&mut self.sink, emitted > 0) {
            let acts = &l.learned().actions;
            for a in &acts[acts.len() - emitted..] {
                s.action(&l.stream_action(a, vocab))
                    .map_err(PipelineError::Sink)?;
            }
            s.flush().map_err(PipelineError::Sink)?;
        }
        let acts = &l.learned().actions;
        Ok(&acts[acts.len() - emitted..])
    }

    /// The actions emitted at the last frame, as action-stream records.
    pub fn emitted_stream(&self, emitted: usize, vocab: &Vocab) -> Vec<StreamAction> {
        let Some(l) = &self.learner else {
            return Vec::new();
        };
        let acts = &l.learned().actions;
        acts[acts.len() - emitted.min(acts.len())..]
            .iter()
            .map(|a| l.stream_action(a, vocab))
            .collect()
    }

    /// Learns every frame `reader` gives, its header's rules applied at the first;
    /// `progress` hears after each frame how far the stream has got.
    ///
    /// # Errors
    /// A frame that does not read, one the learner rejects, or a timeline or sink
    /// that cannot be written.
    pub fn read<R: BufRead>(
        &mut self,
        reader: &mut FrameReader<R>,
        mut progress: impl FnMut(Progress),
    ) -> Result<(), PipelineError> {
        // One frame read into and pushed again and again: the reader reuses its buffers.
        let mut frame = Frame::default();
        while reader.next_into(&mut frame)? {
            if self.learner.is_none() {
                self.header(reader.header());
            }
            let emitted = self.push(&mut frame, reader.vocab_mut())?.len();
            progress(Progress {
                frames: self.frames(),
                actions: self.actions(),
                emitted,
            });
        }
        Ok(())
    }

    /// Ends the stream: flushes Algorithm 1's open episodes, writes the timeline's
    /// last lines, and says why when nothing came of the demonstration. A stream of
    /// no frame learns nothing (and writes no timeline).
    ///
    /// # Errors
    /// When the timeline's last lines cannot be written.
    pub fn finish(self, vocab: &Vocab) -> Result<Finished, PipelineError> {
        let Some(l) = self.learner else {
            return Ok(Finished {
                learned: Learner::new(self.config.clone(), self.table).finish(),
                config: self.config,
                hint: None,
            });
        };
        let qsr_reference = l.qsr_reference();
        let qsr_rules = l.qsr_rules();
        let fruitless = l.fruitless();
        let learned = l.finish();
        if let Some(r) = self.recorder {
            r.finish(&learned).map_err(PipelineError::Timeline)?;
        }
        let mut config = self.config;
        // The report records the QSR rules used, when QSR made relations.
        if qsr_rules.is_some() {
            let agents = config.agent_classes.clone();
            config.qsr.record_rules(&agents);
        }
        let hint = hint(
            &config,
            &self.seen,
            qsr_reference.map(|c| vocab.class_name(c).to_owned()),
            qsr_rules,
            fruitless,
            &learned,
            vocab,
        );
        Ok(Finished {
            learned,
            config,
            hint,
        })
    }
}

/// Notes what the frame just pushed showed, each fact until it is seen once.
fn note(seen: &mut Seen, l: &Learner, frame: &Frame, vocab: &Vocab) {
    let g = l.graph();
    for o in &frame.objects {
        let c = o.class as usize;
        if c >= seen.classes.len() {
            seen.classes.resize(c + 1, false);
        }
        seen.classes[c] = true;
    }
    if let Some((found, reference)) = l.qsr_containers() {
        if seen.containers != Some(true) {
            let any = !found.is_empty()
                || reference.is_some_and(|r| frame.objects.iter().any(|o| o.class == r));
            seen.containers = Some(any);
        }
    }
    if !seen.agent {
        let agents = &l.config.agent_classes;
        seen.agent = frame
            .objects
            .iter()
            .any(|o| agents.iter().any(|a| a == vocab.class_name(o.class)));
    }
    if !seen.held {
        seen.held = l
            .changes()
            .iter()
            .any(|c| c.layer == Layer::Functional && c.to.is_some() && g.is_agent(c.subject));
    }
    if let (Some(r), false) = (l.qsr_reference(), seen.reference) {
        seen.reference = frame.objects.iter().any(|o| o.class == r);
    }
}

/// The first cause that holds, when the stream gave no action or an empty goal.
fn hint(
    config: &LearnConfig,
    seen: &Seen,
    qsr_reference: Option<String>,
    qsr_rules: Option<QsrRules>,
    fruitless: crate::extract::Fruitless,
    learned: &Learned,
    vocab: &Vocab,
) -> Option<Hint> {
    if !learned.actions.is_empty() {
        let moved = crate::model::moved_objects(learned);
        let goal = crate::model::goal_triples(learned, &moved).next().is_some();
        if goal {
            return learned.init.is_empty().then_some(Hint::EmptyInit {
                init_frame: learned.init_frame,
            });
        }
        let name = |id: NodeId| {
            grasp_domain::object_name(learned.classes.get(&id).map(|&c| vocab.class_name(c)), id)
        };
        return Some(Hint::EmptyGoal {
            moved: moved.into_iter().map(name).collect(),
            last_frame: learned.last_frame.unwrap_or(0),
        });
    }
    let seen_names = || {
        let mut v: Vec<String> = (0..seen.classes.len())
            .filter(|&c| seen.classes[c] && c < vocab.classes.len())
            .map(|c| vocab.class_name(c as grasp_core::ClassId).to_owned())
            .collect();
        v.sort();
        v
    };
    Some(if !seen.agent {
        Hint::NoAgent {
            agent_classes: config.agent_classes.clone(),
            seen: seen_names(),
        }
    } else if !seen.held {
        Hint::NeverHeld {
            qsr_holding: qsr_rules.map(|r| match r {
                QsrRules::Containers => format!(
                    "the share of the object's own area the agent's box covers, at least {} (--holding-cover)",
                    config.qsr.cover()
                ),
                _ => format!(
                    "the IoU of the agent's and the object's boxes, at least {} (--holding-iou; --qsr-rules containers holds by the share of the object's area covered)",
                    config.qsr.holding_iou
                ),
            }),
        }
    } else if let (false, Some(class)) = (seen.reference, qsr_reference) {
        Hint::NoReference {
            class,
            seen: seen_names(),
        }
    } else if seen.containers == Some(false) {
        Hint::NoContainer {
            class: config.qsr.reference_class.clone(),
            seen: seen_names(),
        }
    } else if learned.topological.is_empty() {
        Hint::NoPlaces
    } else {
        Hint::Unchanged {
            no_before: fruitless.no_before,
            no_change: fruitless.no_change,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extract::{Fruitless, GroundedAction};
    use grasp_core::Triple;

    fn triple(vocab: &mut Vocab, s: NodeId, p: &str, o: NodeId) -> Triple {
        Triple {
            subject: s,
            predicate: vocab.predicates.intern(p),
            object: o,
        }
    }

    /// A stream with an action and a goal but no relation at the init frame says the
    /// init is empty; with init it says nothing.
    #[test]
    fn an_empty_init_gets_a_hint() {
        let mut vocab = Vocab::default();
        let (g, can, bin) = (
            vocab.classes.intern("gripper"),
            vocab.classes.intern("can"),
            vocab.classes.intern("bin"),
        );
        let mut learned = Learned::default();
        learned.classes.extend([(1, g), (7, can), (3, bin)]);
        let inside = triple(&mut vocab, 7, "inside", 3);
        learned.actions.push(GroundedAction {
            trigger: triple(&mut vocab, 1, "holding", 7),
            start_frame: 40,
            end_frame: 80,
            emitted_frame: 90,
            confidence: 1.0,
            pre: vec![],
            add: vec![inside],
            del: vec![],
        });
        learned.last = vec![inside];
        learned.init_frame = 30;
        let config = LearnConfig::default();
        let seen = Seen::default();
        let h = hint(
            &config,
            &seen,
            None,
            None,
            Fruitless::default(),
            &learned,
            &vocab,
        );
        assert_eq!(h, Some(Hint::EmptyInit { init_frame: 30 }));
        assert!(h.unwrap().to_string().contains("init is empty"));
        learned.init = vec![(Layer::Topological, triple(&mut vocab, 7, "inside", 2))];
        let h = hint(
            &config,
            &seen,
            None,
            None,
            Fruitless::default(),
            &learned,
            &vocab,
        );
        assert_eq!(h, None);
    }

    /// No action, QSR's container rules, and no container: the hint says so and names
    /// the classes in view.
    #[test]
    fn no_container_names_the_classes_seen() {
        let mut vocab = Vocab::default();
        let seen = Seen {
            classes: vec![true, false, true],
            agent: true,
            held: true,
            reference: false,
            containers: Some(false),
        };
        vocab.classes.intern("gripper");
        vocab.classes.intern("plate");
        vocab.classes.intern("can");
        let learned = Learned::default();
        let h = hint(
            &LearnConfig::default(),
            &seen,
            None,
            Some(QsrRules::Containers),
            Fruitless::default(),
            &learned,
            &vocab,
        )
        .unwrap();
        assert_eq!(
            h,
            Hint::NoContainer {
                class: Some("plate".into()),
                seen: vec!["can".into(), "gripper".into()]
            }
        );
        let text = h.to_string();
        assert!(
            text.contains("reference class `plate` not in the stream")
                && text.contains("classes seen: can, gripper"),
            "{text}"
        );
    }
}
