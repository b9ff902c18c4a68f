//! The report records where each object was in the demonstration (its box when first
//! noted, a moved object's last box) and whether its id is the perception's own.

use grasp_core::input::{FrameReader, ReaderOptions};
use grasp_core::LayerTable;
use grasp_learn::{ActionModel, LearnConfig, Learner};

/// A hand takes the cup off the table at frame 20 and puts it on the shelf, where
/// the cup's box ends; with `ids` the frames carry ids, else the tracker gives them.
fn stream(ids: bool) -> String {
    let mut out = String::from(r#"{"header": {"fps": 30, "agent_classes": ["hand"]}}"#);
    out.push('\n');
    for k in 0..80u64 {
        let (rel, cup) = if k < 20 {
            ((2, 3, "on"), [20, 40, 30, 50])
        } else if k < 47 {
            ((1, 2, "holding"), [40, 30, 50, 40])
        } else {
            ((2, 4, "on"), [70, 10, 80, 20])
        };
        let obj = |id: u64, label: &str, b: [i32; 4]| {
            let mut o = serde_json::json!({"label": label, "box": b, "score": 0.9});
            if ids {
                o["id"] = id.into();
            }
            o
        };
        let line = serde_json::json!({
            "frame": k,
            "objects": [
                obj(1, "hand", [cup[0] - 5, cup[1] - 15, cup[2] + 5, cup[1]]),
                obj(2, "cup", cup),
                obj(3, "table", [0, 50, 100, 60]),
                obj(4, "shelf", [60, 0, 100, 10])
            ],
            // without ids, relations name objects by position
            "relations": [{"subject": rel.0 - u64::from(!ids), "object": rel.1 - u64::from(!ids),
                "predicate": rel.2, "score": 0.9}]
        });
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out
}

fn report(text: &str) -> grasp_domain::Report {
    let mut reader = FrameReader::new(text.as_bytes(), ReaderOptions::default());
    let config = LearnConfig {
        agent_classes: vec!["hand".into()],
        ..LearnConfig::default()
    };
    let mut l = Learner::new(config, LayerTable::default_table());
    while let Some(f) = reader.next() {
        l.push(f.unwrap(), reader.vocab_mut()).unwrap();
    }
    ActionModel::build(&l.finish(), reader.vocab(), "boxes")
        .report(reader.vocab(), serde_json::Value::Null)
}

#[test]
fn objects_carry_their_demonstrated_boxes_and_whether_their_ids_are_the_inputs() {
    let r = report(&stream(true));
    assert_eq!(r.actions.len(), 1);
    let o = &r.objects;
    assert_eq!(o["cup_2"].bbox, Some([20.0, 40.0, 30.0, 50.0]));
    assert_eq!(o["cup_2"].last_box, Some([70.0, 10.0, 80.0, 20.0]));
    assert_eq!(o["table_3"].bbox, Some([0.0, 50.0, 100.0, 60.0]));
    assert_eq!(o["shelf_4"].bbox, Some([60.0, 0.0, 100.0, 10.0]));
    // one box is enough for what does not move, and for the agent
    assert_eq!(o["table_3"].last_box, None);
    assert_eq!(o["hand_1"].last_box, None);
    assert!(o.values().all(|x| x.id_given));
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(
        json["objects"]["table_3"],
        serde_json::json!({"id": 3, "class": "table", "kind": "static",
            "box": [0.0, 50.0, 100.0, 60.0], "id_given": true})
    );
    // without ids the tracker's are no perception's: not written as given
    let r = report(&stream(false));
    assert!(!r.objects.is_empty());
    assert!(r.objects.values().all(|x| !x.id_given && x.bbox.is_some()));
    let json = serde_json::to_string(&r).unwrap();
    assert!(!json.contains("id_given"), "{json}");
}
