//! Demonstrations whose first action starts right at the beginning of the stream.

use grasp_core::input::{FrameReader, ReaderOptions};
use grasp_core::LayerTable;
use grasp_learn::{ActionModel, LearnConfig, Learner};

/// A hand picks the cup off the table at `start` and puts it on the shelf.
fn stream(start: u64) -> String {
    labelled(start, "cup", "table")
}

/// [`stream`] with other labels for the cup and the table.
fn labelled(start: u64, cup: &str, table: &str) -> String {
    let mut out = String::from(r#"{"header": {"fps": 30, "agent_classes": ["hand"]}}"#);
    out.push('\n');
    for k in 0..80u64 {
        let rel = if k < start {
            r#"{"subject": 2, "object": 3, "predicate": "on", "score": 0.9}"#
        } else if k < start + 27 {
            r#"{"subject": 1, "object": 2, "predicate": "holding", "score": 0.9}"#
        } else {
            r#"{"subject": 2, "object": 4, "predicate": "on", "score": 0.9}"#
        };
        let line = serde_json::json!({
            "frame": k,
            "objects": [
                {"id": 1, "label": "hand", "box": [0, 0, 10, 10]},
                {"id": 2, "label": cup, "box": [20, 20, 30, 30]},
                {"id": 3, "label": table, "box": [0, 50, 100, 60]},
                {"id": 4, "label": "shelf", "box": [0, 0, 100, 5]}
            ],
            "relations": [serde_json::from_str::<serde_json::Value>(rel).unwrap()]
        });
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out
}

fn model(text: &str) -> ActionModel {
    let mut reader = FrameReader::new(text.as_bytes(), ReaderOptions::default());
    let config = LearnConfig {
        agent_classes: vec!["hand".into()],
        ..LearnConfig::default()
    };
    let mut l = Learner::new(config, LayerTable::default_table());
    while let Some(f) = reader.next() {
        l.push(f.unwrap(), reader.vocab_mut()).unwrap();
    }
    ActionModel::build(&l.finish(), reader.vocab(), "edge")
}

#[test]
fn an_action_within_zeta_of_the_start_is_kept_and_its_problem_solvable() {
    // The hand takes the cup at frame 3: zeta (10) frames before it is before the
    // stream, and state refinement has not confirmed `on(cup, table)` at frame 0.
    for start in [3, 6, 12, 30] {
        let m = model(&stream(start));
        assert_eq!(m.actions.len(), 1, "start {start}");
        assert!(
            m.problem
                .init
                .iter()
                .any(|t| t.to_string() == "on(cup_2, table_3)"),
            "start {start}: init {:?}",
            m.problem.init
        );
        let plan = grasp_plan::plan(&m.domain, &m.problem, &Default::default())
            .unwrap_or_else(|e| panic!("start {start}: {e}"));
        assert_eq!(plan.plan.len(), 1, "start {start}");
    }
}

#[test]
fn labels_that_name_alike_get_distinct_types() {
    // `wine glass` and `wine_glass` are both `wine_glass` by the identifier rule.
    let m = model(&labelled(20, "wine glass", "wine_glass"));
    let text = m.domain.to_string();
    let back = grasp_plan::parse_domain(&text).unwrap();
    let diags = grasp_plan::check_problem(&back, &m.problem);
    assert!(!diags.has_errors(), "{diags}\n{text}");
    let types: Vec<&str> = m.domain.types.iter().map(|t| t.name.as_str()).collect();
    assert!(
        types.contains(&"wine_glass") && types.contains(&"wine_glass_v2"),
        "{types:?}"
    );
    grasp_plan::plan(&m.domain, &m.problem, &Default::default()).unwrap();
}
