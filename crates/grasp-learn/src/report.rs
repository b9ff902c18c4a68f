//! The records of Phase I, built from the model: the report, the ontology, and one
//! action-stream line per action as soon as it is emitted.
//!
//! The record types are `grasp_domain`'s (one definition, versioned); this module
//! only fills them from the learner's ids and the vocabulary.

use crate::extract::GroundedAction;
use crate::learner::Learner;
use crate::model::ActionModel;
use grasp_core::{NodeId, Triple, Vocab};
use grasp_domain::{
    object_name, pred_name, ActionRecord, Atom, ObjectKind, ObjectRecord, Ontology, OntologyEntry,
    Report, ReportAction, StreamAction, REPORT_VERSION,
};
use std::collections::BTreeMap;

/// A grounded action with objects named by `name`.
fn record(a: &GroundedAction, name: &dyn Fn(NodeId) -> String, vocab: &Vocab) -> ActionRecord {
    let atom = |t: &Triple| {
        Atom::binary(
            pred_name(vocab.predicate_name(t.predicate)),
            name(t.subject),
            name(t.object),
        )
    };
    let atoms = |ts: &[Triple]| ts.iter().map(atom).collect();
    ActionRecord {
        trigger: atom(&a.trigger),
        start_frame: a.start_frame,
        end_frame: a.end_frame,
        emitted_frame: a.emitted_frame,
        confidence: a.confidence,
        pre: atoms(&a.pre),
        add: atoms(&a.add),
        del: atoms(&a.del),
    }
}

impl ActionModel {
    /// The PDDL name of a node (`node_<id>` for a node the model does not know).
    pub fn object_name(&self, id: NodeId) -> String {
        match self.objects.get(&id) {
            Some(o) => o.name.clone(),
            None => object_name(None, id),
        }
    }

    /// The report action of the `index`-th action: schema, binding, the grounded
    /// action with objects by name.
    pub fn report_action(&self, index: usize, vocab: &Vocab) -> ReportAction {
        let name = |id: NodeId| self.object_name(id);
        let b = &self.actions[index];
        let s = &self.schemas[b.schema];
        ReportAction {
            index,
            schema: s.name.clone(),
            binding: s
                .parameters
                .iter()
                .zip(&b.binding)
                .map(|(p, &id)| (p.name.clone(), name(id)))
                .collect(),
            action: record(&b.action, &name, vocab),
        }
    }

    /// The report: ordered grounded actions (trigger, frame span, confidence, P, E,
    /// NE, schema and binding), the objects, and the caller's `extra`.
    pub fn report(&self, vocab: &Vocab, extra: serde_json::Value) -> Report {
        let actions = (0..self.actions.len())
            .map(|i| self.report_action(i, vocab))
            .collect();
        self.report_with(actions, extra)
    }

    /// [`ActionModel::report`] whose actions are made one at a time as it is
    /// serialized: what `grasp learn` writes, in memory that does not grow with the
    /// number of actions.
    pub fn report_lazy<'a>(
        &'a self,
        vocab: &'a Vocab,
        extra: serde_json::Value,
    ) -> Report<LazyActions<'a>> {
        self.report_with(LazyActions { model: self, vocab }, extra)
    }

    fn report_with<A>(&self, actions: A, extra: serde_json::Value) -> Report<A> {
        Report {
            version: REPORT_VERSION,
            domain: self.domain.name.clone(),
            actions,
            schemas: self.schemas.iter().map(|s| s.name.clone()).collect(),
            schema_support: self.support.clone(),
            demonstrations: self.demos,
            conflicts: self.conflicts.clone(),
            evidence: self.evidence.clone(),
            mutex_groups: self.mutex_groups.clone(),
            objects: self
                .objects
                .values()
                .map(|o| {
                    (
                        o.name.clone(),
                        ObjectRecord {
                            bbox: o.boxes.map(|b| b.0.to_array()),
                            last_box: o
                                .boxes
                                .filter(|_| o.kind == ObjectKind::Movable)
                                .map(|b| b.1.to_array()),
                            id_given: o.id_given,
                            ..ObjectRecord::new(o.id, o.class.clone(), o.kind)
                        },
                    )
                })
                .collect(),
            extra,
        }
    }

    /// The ontology (paper V, Discussion): agents, movable and static objects, each
    /// class's kind.
    pub fn ontology(&self) -> Ontology {
        let of = |k: ObjectKind| -> Vec<OntologyEntry> {
            self.objects
                .values()
                .filter(|o| o.kind == k)
                .map(|o| OntologyEntry {
                    name: o.name.clone(),
                    class: o.class.clone(),
                })
                .collect()
        };
        Ontology {
            agents: of(ObjectKind::Agent),
            movable: of(ObjectKind::Movable),
            static_: of(ObjectKind::Static),
            classes: self.class_kinds.clone(),
        }
    }
}

/// The actions of a report, made one at a time as they are serialized.
pub struct LazyActions<'a> {
    model: &'a ActionModel,
    vocab: &'a Vocab,
}

impl serde::Serialize for LazyActions<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(
            (0..self.model.actions.len()).map(|i| self.model.report_action(i, self.vocab)),
        )
    }
}

impl Learner {
    /// One action as a line of the action stream, for consumers that act while the
    /// demonstration is still being read (`grasp learn --actions-jsonl`, open-ended
    /// imitation). Its objects are typed with what is known when it is emitted: the
    /// agents, the objects this action moves, the others static.
    pub fn stream_action(&self, a: &GroundedAction, vocab: &Vocab) -> StreamAction {
        let name = |id: NodeId| self.node_name(id, vocab);
        let action = record(a, &name, vocab);
        let moved: Vec<NodeId> = a.add.iter().chain(&a.del).map(|t| t.subject).collect();
        let mut objects = BTreeMap::new();
        for t in std::iter::once(&a.trigger)
            .chain(&a.pre)
            .chain(&a.add)
            .chain(&a.del)
        {
            for id in [t.subject, t.object] {
                let kind = if self.learned().agents.contains(&id) {
                    ObjectKind::Agent
                } else if moved.contains(&id) {
                    ObjectKind::Movable
                } else {
                    ObjectKind::Static
                };
                let class = self
                    .learned()
                    .classes
                    .get(&id)
                    .map_or("unknown", |&c| vocab.class_name(c));
                let boxes = self.learned().boxes.get(&id);
                let now = self.graph().node(id).map(|n| n.bbox);
                objects.insert(
                    name(id),
                    ObjectRecord {
                        bbox: boxes.map(|b| b.0.to_array()),
                        last_box: now
                            .or(boxes.map(|b| b.1))
                            .filter(|_| kind == ObjectKind::Movable)
                            .map(|b| b.to_array()),
                        id_given: !self.learned().tracked,
                        ..ObjectRecord::new(id, class, kind)
                    },
                );
            }
        }
        StreamAction {
            version: REPORT_VERSION,
            action,
            objects,
        }
    }
}
