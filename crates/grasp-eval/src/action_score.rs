//! The action score: learned actions against a demonstration's ground truth
//! ([`crate::truth`]).
//!
//! The paper reports, per number of skills, the share of demonstrations whose action
//! descriptions were all right ("Action Acc.", Table IV), and on DAHLIA true and false
//! positives (Table II). Both need a way to call a learned action equal to a true
//! one. [`ActionKey`] is that neutral form: the trigger predicate, the class of the
//! moved object, and the preconditions and add / delete effects as sets of
//! `(predicate, class of the other end)` of the moved object's relations. It is at the
//! class level because every class has one instance in these scenarios, and the
//! tracker's ids are not the simulator's. Predicate names are compared after
//! [`grasp_core::layers::normalize`], so `left_of` equals `left of`.
//!
//! Per demonstration the learned sequence is aligned with the true one in order by a
//! longest common subsequence of equal keys: TP = aligned pairs, FP = learned actions
//! left out, FN = true actions left out. A demonstration is *all right* when the two
//! sequences are equal. [`ReportScores`] scores the reports of `grasp learn` so, as
//! `grasp eval` prints them.

use crate::truth::GroundTruth;
use grasp_core::layers::normalize;
use grasp_domain::Report;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt;

/// A `(predicate, class of the other end)` pair of the moved object's relations.
pub type RelKey = (String, String);

/// The comparable form of one action.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct ActionKey {
    /// The functional predicate of the action (`holding`).
    pub trigger: String,
    /// Class of the moved object.
    pub object_class: String,
    /// Preconditions `P`: the moved object's relations before, each as
    /// `(predicate, class of the other end)`.
    pub pre: BTreeSet<RelKey>,
    /// Positive effects `E`: its relations after that were not preconditions.
    pub add: BTreeSet<RelKey>,
    /// Negative effects `NE`: the preconditions that no longer hold after.
    pub del: BTreeSet<RelKey>,
}

impl ActionKey {
    /// Builds a key, normalising predicate names (`left_of` = `left of`) and class
    /// names (lower case, trimmed).
    pub fn new<P, C>(
        trigger: &str,
        object_class: &str,
        pre: impl IntoIterator<Item = (P, C)>,
        add: impl IntoIterator<Item = (P, C)>,
        del: impl IntoIterator<Item = (P, C)>,
    ) -> Self
    where
        P: AsRef<str>,
        C: AsRef<str>,
    {
        let set = |it: &mut dyn Iterator<Item = (P, C)>| {
            it.map(|(p, c)| (normalize(p.as_ref()), class_name(c.as_ref())))
                .collect::<BTreeSet<_>>()
        };
        Self {
            trigger: normalize(trigger),
            object_class: class_name(object_class),
            pre: set(&mut pre.into_iter()),
            add: set(&mut add.into_iter()),
            del: set(&mut del.into_iter()),
        }
    }
}

fn class_name(c: &str) -> String {
    c.trim().to_lowercase()
}

impl fmt::Display for ActionKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list = |s: &BTreeSet<RelKey>| {
            s.iter()
                .map(|(p, c)| format!("{p} {c}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        write!(
            f,
            "{}({}) pre [{}] add [{}] del [{}]",
            self.trigger,
            self.object_class,
            list(&self.pre),
            list(&self.add),
            list(&self.del)
        )
    }
}

/// The score of one demonstration.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DemoScore {
    /// True positives: learned actions aligned with an equal true one.
    pub tp: usize,
    /// False positives: learned actions left out of the alignment.
    pub fp: usize,
    /// False negatives: true actions left out of the alignment (`fn` in JSON).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// The learned sequence equals the true one.
    pub all_right: bool,
    /// Aligned `(learned index, true index)` pairs, increasing in both.
    pub matched: Vec<(usize, usize)>,
    /// Learned actions with no true counterpart.
    pub unmatched_learned: Vec<usize>,
    /// True actions the learner missed.
    pub unmatched_true: Vec<usize>,
    /// Of the unmatched, pairs that sit in the same gap of the alignment and concern
    /// the same trigger and object class: the action was found, with a wrong
    /// precondition or effect (each such pair is one FP and one FN).
    pub wrong_relations: usize,
}

/// Aligns a learned action sequence with the true one (longest common subsequence of
/// equal keys) and counts TP / FP / FN.
pub fn score_demo(learned: &[ActionKey], truth: &[ActionKey]) -> DemoScore {
    let (n, m) = (learned.len(), truth.len());
    // lcs[i][j] = LCS length of learned[i..] and truth[j..].
    let mut lcs = vec![vec![0usize; m + 1]; n + 1];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            lcs[i][j] = if learned[i] == truth[j] {
                lcs[i + 1][j + 1] + 1
            } else {
                lcs[i + 1][j].max(lcs[i][j + 1])
            };
        }
    }
    let (mut i, mut j) = (0, 0);
    let mut s = DemoScore::default();
    // Unmatched of the current gap, to pair up as wrong relations.
    let (mut gap_l, mut gap_t) = (Vec::new(), Vec::new());
    let close_gap = |gl: &mut Vec<usize>, gt: &mut Vec<usize>, s: &mut DemoScore| {
        let mut used = vec![false; gt.len()];
        for &a in gl.iter() {
            if let Some(k) = (0..gt.len()).find(|&k| {
                !used[k]
                    && learned[a].trigger == truth[gt[k]].trigger
                    && learned[a].object_class == truth[gt[k]].object_class
            }) {
                used[k] = true;
                s.wrong_relations += 1;
            }
        }
        gl.clear();
        gt.clear();
    };
    while i < n || j < m {
        if i < n && j < m && learned[i] == truth[j] && lcs[i][j] == lcs[i + 1][j + 1] + 1 {
            close_gap(&mut gap_l, &mut gap_t, &mut s);
            s.matched.push((i, j));
            i += 1;
            j += 1;
        } else if j == m || (i < n && lcs[i + 1][j] >= lcs[i][j + 1]) {
            s.unmatched_learned.push(i);
            gap_l.push(i);
            i += 1;
        } else {
            s.unmatched_true.push(j);
            gap_t.push(j);
            j += 1;
        }
    }
    close_gap(&mut gap_l, &mut gap_t, &mut s);
    s.tp = s.matched.len();
    s.fp = s.unmatched_learned.len();
    s.fn_ = s.unmatched_true.len();
    s.all_right = learned == truth;
    s
}

/// Totals over many demonstrations.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tally {
    /// Demonstrations scored.
    pub demos: usize,
    /// True positives over all demonstrations.
    pub tp: usize,
    /// False positives over all demonstrations.
    pub fp: usize,
    /// False negatives over all demonstrations (`fn` in JSON).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// Demonstrations whose whole sequence was right.
    pub all_right: usize,
    /// FP / FN pairs that are one action found with a wrong precondition or effect
    /// (see [`DemoScore::wrong_relations`]).
    pub wrong_relations: usize,
}

impl Tally {
    /// Adds one demonstration's score.
    pub fn add(&mut self, s: &DemoScore) {
        self.demos += 1;
        self.tp += s.tp;
        self.fp += s.fp;
        self.fn_ += s.fn_;
        self.all_right += usize::from(s.all_right);
        self.wrong_relations += s.wrong_relations;
    }

    /// TP / (TP + FP); 1 when nothing was learned (no false claim was made).
    pub fn precision(&self) -> f64 {
        ratio(self.tp, self.tp + self.fp)
    }

    /// TP / (TP + FN); 1 when there was nothing to find.
    pub fn recall(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }

    /// The harmonic mean of precision and recall; 0 when both are 0.
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }

    /// Share of demonstrations whose whole sequence was right (paper Table IV,
    /// "Action Acc."); 0 with no demonstration.
    pub fn action_accuracy(&self) -> f64 {
        if self.demos == 0 {
            0.0
        } else {
            self.all_right as f64 / self.demos as f64
        }
    }

    /// The tally with the derived rates, for a JSON report.
    pub fn summary(&self) -> TallySummary {
        TallySummary {
            tally: self.clone(),
            precision: self.precision(),
            recall: self.recall(),
            f1: self.f1(),
            action_accuracy: self.action_accuracy(),
        }
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        1.0
    } else {
        a as f64 / b as f64
    }
}

/// [`Tally`] with its rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TallySummary {
    /// The counts (flattened into the same JSON object).
    #[serde(flatten)]
    pub tally: Tally,
    /// [`Tally::precision`].
    pub precision: f64,
    /// [`Tally::recall`].
    pub recall: f64,
    /// [`Tally::f1`].
    pub f1: f64,
    /// [`Tally::action_accuracy`] (the paper's "Action Acc.").
    pub action_accuracy: f64,
}

/// Scores many `(learned, truth)` demonstrations.
pub fn score_demos<'a>(
    demos: impl IntoIterator<Item = (&'a [ActionKey], &'a [ActionKey])>,
) -> (Vec<DemoScore>, Tally) {
    let mut t = Tally::default();
    let scores = demos
        .into_iter()
        .map(|(l, g)| {
            let s = score_demo(l, g);
            t.add(&s);
            s
        })
        .collect();
    (scores, t)
}

/// The actions of a report written by `grasp learn`, at class level.
pub fn report_keys(report: &Report) -> Vec<ActionKey> {
    // Report::from_json checked that every object named is in the table.
    let class = |name: &str| {
        report
            .objects
            .get(name)
            .map_or("unknown", |o| o.class.as_str())
    };
    let rel = |v: &[grasp_domain::Atom]| {
        v.iter()
            .map(|t| (t.predicate.clone(), class(t.object().unwrap_or_default())))
            .collect::<Vec<_>>()
    };
    report
        .actions
        .iter()
        .map(|r| {
            let a = &r.action;
            ActionKey::new(
                &a.trigger.predicate,
                class(a.trigger.object().unwrap_or_default()),
                rel(&a.pre),
                rel(&a.add),
                rel(&a.del),
            )
        })
        .collect()
}

/// One scored report of [`ReportScores`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ReportRow {
    /// The report's label (its path, for `grasp eval`).
    pub report: String,
    /// [`DemoScore::tp`].
    pub tp: usize,
    /// [`DemoScore::fp`].
    pub fp: usize,
    /// [`DemoScore::fn_`] (`fn` in JSON).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// [`DemoScore::all_right`].
    pub all_right: bool,
}

/// Reports of `grasp learn` scored against their demonstrations' ground truth: one row
/// per report, and the totals (`grasp eval --truth --report --json`, and the Python
/// package's `eval_actions`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportScores {
    /// One row per report, in the order added.
    pub demos: Vec<ReportRow>,
    /// The totals over the rows, with their rates.
    pub total: TallySummary,
}

impl Default for ReportScores {
    fn default() -> Self {
        Self {
            demos: Vec::new(),
            total: Tally::default().summary(),
        }
    }
}

impl ReportScores {
    /// Scores the actions of `learned` against `truth` ([`score_demo`]) and adds the row
    /// `report`.
    pub fn add(&mut self, report: impl Into<String>, learned: &Report, truth: &GroundTruth) {
        let s = score_demo(&report_keys(learned), &truth.action_keys());
        let mut tally = self.total.tally.clone();
        tally.add(&s);
        self.total = tally.summary();
        self.demos.push(ReportRow {
            report: report.into(),
            tp: s.tp,
            fp: s.fp,
            fn_: s.fn_,
            all_right: s.all_right,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn act(obj: &str, from: &str, to: &str) -> ActionKey {
        ActionKey::new(
            "holding",
            obj,
            [(from, "plate")],
            [(to, "plate")],
            [(from, "plate")],
        )
    }

    fn truth() -> Vec<ActionKey> {
        vec![
            act("fork", "below", "left_of"),
            act("knife", "below", "right_of"),
            act("fork", "left_of", "inside"),
        ]
    }

    #[test]
    fn identical_sequences_are_all_right() {
        let s = score_demo(&truth(), &truth());
        assert_eq!((s.tp, s.fp, s.fn_, s.all_right), (3, 0, 0, true));
        assert_eq!(s.matched, vec![(0, 0), (1, 1), (2, 2)]);
    }

    #[test]
    fn names_are_normalised() {
        let a = ActionKey::new(
            "Holding",
            "Fork ",
            [("below", "plate")],
            [("left of", "plate")],
            [("below", "plate")],
        );
        assert_eq!(a, act("fork", "below", "left_of"));
        assert_eq!(
            a.to_string(),
            "holding(fork) pre [below plate] add [left of plate] del [below plate]"
        );
    }

    #[test]
    fn an_extra_action_is_a_false_positive() {
        let mut l = truth();
        l.insert(1, act("spoon", "below", "inside"));
        let s = score_demo(&l, &truth());
        assert_eq!((s.tp, s.fp, s.fn_, s.all_right), (3, 1, 0, false));
        assert_eq!(s.unmatched_learned, vec![1]);
        assert_eq!(s.wrong_relations, 0);
    }

    #[test]
    fn a_missed_action_is_a_false_negative() {
        let mut l = truth();
        l.remove(0);
        let s = score_demo(&l, &truth());
        assert_eq!((s.tp, s.fp, s.fn_, s.all_right), (2, 0, 1, false));
        assert_eq!(s.unmatched_true, vec![0]);
        assert_eq!(s.matched, vec![(0, 1), (1, 2)]);
    }

    #[test]
    fn a_wrong_relation_is_one_fp_and_one_fn() {
        let mut l = truth();
        // The knife was seen going right_of, but the "below" precondition was missed.
        l[1] = ActionKey::new(
            "holding",
            "knife",
            Vec::<(&str, &str)>::new(),
            [("right_of", "plate")],
            Vec::<(&str, &str)>::new(),
        );
        let s = score_demo(&l, &truth());
        assert_eq!((s.tp, s.fp, s.fn_, s.all_right), (2, 1, 1, false));
        assert_eq!(s.wrong_relations, 1);
    }

    #[test]
    fn an_order_swap_keeps_one_of_the_two() {
        let t = truth();
        let l = vec![t[1].clone(), t[0].clone(), t[2].clone()];
        let s = score_demo(&l, &t);
        assert_eq!((s.tp, s.fp, s.fn_, s.all_right), (2, 1, 1, false));
        assert_eq!(s.wrong_relations, 0);
    }

    #[test]
    fn empty_cases() {
        let s = score_demo(&[], &truth());
        assert_eq!((s.tp, s.fp, s.fn_, s.all_right), (0, 0, 3, false));
        let s = score_demo(&truth(), &[]);
        assert_eq!((s.tp, s.fp, s.fn_), (0, 3, 0));
        let s = score_demo(&[], &[]);
        assert!(s.all_right);
    }

    #[test]
    fn tally_over_demos() {
        let t = truth();
        let mut missing = t.clone();
        missing.pop();
        let mut extra = t.clone();
        extra.push(act("spoon", "below", "inside"));
        let demos: Vec<(&[ActionKey], &[ActionKey])> = vec![
            (&t[..], &t[..]),
            (&missing[..], &t[..]),
            (&extra[..], &t[..]),
            (&t[..], &t[..]),
        ];
        let (scores, tally) = score_demos(demos);
        assert_eq!(scores.len(), 4);
        assert_eq!((tally.tp, tally.fp, tally.fn_), (11, 1, 1));
        assert_eq!(tally.all_right, 2);
        assert!((tally.precision() - 11.0 / 12.0).abs() < 1e-12);
        assert!((tally.recall() - 11.0 / 12.0).abs() < 1e-12);
        assert!((tally.action_accuracy() - 0.5).abs() < 1e-12);
        let json = serde_json::to_value(tally.summary()).unwrap();
        assert_eq!(json["fn"], 1);
        assert_eq!(json["action_accuracy"], 0.5);
        assert_eq!(Tally::default().precision(), 1.0);
    }
}
