use super::*;
use grasp_core::BBox;
use grasp_graph::{Edge, FrameGraph, GraphConfig, Node};

// The paper's running example (section III-C): a person picks glass_1 from
// table_1 and places it on shelf_1.
const PERSON: NodeId = 1;
const GLASS: NodeId = 2;
const TABLE: NodeId = 3;
const SHELF: NodeId = 4;
const ON: PredId = 0;
const HOLDING: PredId = 1;
const AGENT_CLASS: u32 = 0;

fn node(id: NodeId) -> Node {
    Node {
        id,
        class: if id == PERSON { AGENT_CLASS } else { id as u32 },
        bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
        score: 0.9,
    }
}

fn edge(s: NodeId, p: PredId, o: NodeId) -> Edge {
    let layer = if p == HOLDING {
        Layer::Functional
    } else {
        Layer::Topological
    };
    Edge {
        subject: s,
        object: o,
        layer,
        predicate: p,
        score: 0.8,
    }
}

/// glass on table for frames [0, pick), held in [pick, place), on shelf after.
fn scene(k: u64, pick: u64, place: u64) -> FrameGraph {
    let mut edges = vec![edge(TABLE, ON, 5)];
    if k < pick {
        edges.push(edge(GLASS, ON, TABLE));
    } else if k < place {
        edges.push(edge(PERSON, HOLDING, GLASS));
    } else {
        edges.push(edge(GLASS, ON, SHELF));
    }
    edges.sort_by_key(|e| (e.subject, e.object, e.layer));
    FrameGraph {
        index: k,
        t: k as f64 / 30.0,
        nodes: [PERSON, GLASS, TABLE, SHELF, 5].map(node).to_vec(),
        edges,
    }
}

fn run(mode: ExtractMode, frames: u64, pick: u64, place: u64) -> (Vec<GroundedAction>, Vec<u64>) {
    let mut g = ContinuousGraph::new(GraphConfig::default());
    g.set_agent_classes(vec![AGENT_CLASS]);
    let mut x = ActionExtractor::new(ExtractConfig {
        zeta: 10,
        mode,
        slack: 0,
    });
    let mut out = Vec::new();
    let mut emitted_at = Vec::new();
    for k in 0..frames {
        let changes = g.update(&scene(k, pick, place)).to_vec();
        let before = out.len();
        x.step(&g, &changes, &mut out);
        emitted_at.extend(std::iter::repeat_n(k, out.len() - before));
    }
    x.finish(&g, &mut out);
    (out, emitted_at)
}

fn t(s: NodeId, p: PredId, o: NodeId) -> Triple {
    Triple {
        subject: s,
        predicate: p,
        object: o,
    }
}

#[test]
fn running_example_gives_exactly_one_action() {
    let (actions, emitted_at) = run(ExtractMode::Episode, 150, 40, 80);
    assert_eq!(actions.len(), 1, "{actions:#?}");
    let a = &actions[0];
    assert_eq!(a.trigger, t(PERSON, HOLDING, GLASS));
    assert_eq!(a.pre, [t(GLASS, ON, TABLE)]);
    assert_eq!(a.add, [t(GLASS, ON, SHELF)]);
    assert_eq!(a.del, [t(GLASS, ON, TABLE)]);
    // holding is confirmed at 42 (theta = 3) and ends at 82; emitted zeta = 10 after.
    assert_eq!((a.start_frame, a.end_frame, a.emitted_frame), (42, 82, 92));
    assert_eq!(
        emitted_at,
        [92],
        "emitted online, not at the end of the stream"
    );
    assert!(
        a.confidence > 0.8 && a.confidence <= 1.0,
        "{}",
        a.confidence
    );
}

#[test]
fn an_episode_open_at_the_end_of_the_stream_is_flushed() {
    // The stream stops 5 frames after the placement: the window is cut short.
    let (actions, emitted_at) = run(ExtractMode::Episode, 88, 40, 80);
    assert_eq!(actions.len(), 1);
    assert!(emitted_at.is_empty());
    assert_eq!(actions[0].add, [t(GLASS, ON, SHELF)]);
}

#[test]
fn no_action_when_nothing_changes() {
    // Held and put back where it was: E is empty.
    let mut g = ContinuousGraph::new(GraphConfig::default());
    g.set_agent_classes(vec![AGENT_CLASS]);
    let mut x = ActionExtractor::new(ExtractConfig::default());
    let mut out = Vec::new();
    for k in 0..150 {
        let mut f = scene(k, 40, 80);
        if k >= 80 {
            f = scene(0, 40, 80);
            f.index = k;
            f.t = k as f64 / 30.0;
        }
        let changes = g.update(&f).to_vec();
        x.step(&g, &changes, &mut out);
    }
    x.finish(&g, &mut out);
    assert!(out.is_empty(), "{out:?}");
}

#[test]
fn literal_mode_emits_the_set_of_per_frame_actions() {
    // Held for 40 frames: at no k are both k - zeta (on the table) and k + zeta (on
    // the shelf) outside the holding span, so the literal algorithm finds nothing.
    let (actions, _) = run(ExtractMode::Literal, 150, 40, 80);
    assert!(actions.is_empty(), "{actions:?}");
    // Held for 15 frames: frames 47..=51 each give the same action; A is a set.
    let (actions, _) = run(ExtractMode::Literal, 150, 40, 55);
    assert_eq!(actions.len(), 1, "{actions:#?}");
    assert_eq!(actions[0].pre, [t(GLASS, ON, TABLE)]);
    assert_eq!(actions[0].add, [t(GLASS, ON, SHELF)]);
    assert_eq!(actions[0].start_frame, 47);
}

#[test]
fn non_agents_trigger_nothing() {
    let mut g = ContinuousGraph::new(GraphConfig::default());
    g.set_agent_classes(vec![99]); // the person is not an agent here
    let mut x = ActionExtractor::new(ExtractConfig::default());
    let mut out = Vec::new();
    for k in 0..150 {
        let changes = g.update(&scene(k, 40, 80)).to_vec();
        x.step(&g, &changes, &mut out);
    }
    x.finish(&g, &mut out);
    assert!(out.is_empty());
}

#[test]
fn in_flight_state_is_bounded() {
    let mut g = ContinuousGraph::new(GraphConfig::default());
    g.set_agent_classes(vec![AGENT_CLASS]);
    let mut x = ActionExtractor::new(ExtractConfig::default());
    let mut out = Vec::new();
    for k in 0..30_000u64 {
        let c = k % 150; // the pick-and-place repeated, alternating direction
        let f = scene(c, 40, 80);
        let f = FrameGraph {
            index: k,
            t: k as f64 / 30.0,
            ..f
        };
        let changes = g.update(&f).to_vec();
        x.step(&g, &changes, &mut out);
        assert!(x.in_flight() <= 2);
    }
    assert!(out.len() >= 199, "{}", out.len());
}

/// glass on table until `leave`, nothing (hand occluded) until `pick`, held until
/// `place`, nothing until `settle`, then on the shelf.
fn gappy(k: u64, leave: u64, pick: u64, place: u64, settle: u64) -> FrameGraph {
    let mut f = scene(k, pick, place);
    let hidden = (leave..pick).contains(&k) || (place..settle).contains(&k);
    f.edges.retain(|e| !(hidden && e.subject == GLASS));
    f
}

fn run_gappy(slack: u64) -> Vec<GroundedAction> {
    let mut g = ContinuousGraph::new(GraphConfig {
        history_frames: 10 + slack + 1,
        ..GraphConfig::default()
    });
    g.set_agent_classes(vec![AGENT_CLASS]);
    let mut x = ActionExtractor::new(ExtractConfig {
        zeta: 10,
        mode: ExtractMode::Episode,
        slack,
    });
    let mut out = Vec::new();
    for k in 0..200 {
        let changes = g.update(&gappy(k, 40, 60, 100, 115)).to_vec();
        x.step(&g, &changes, &mut out);
    }
    x.finish(&g, &mut out);
    out
}

#[test]
fn slack_finds_the_state_beyond_a_gap_the_fixed_window_misses() {
    // The glass leaves the table 20 frames before the grasp is seen and settles on
    // the shelf 15 frames after the release: both beyond zeta = 10.
    assert!(
        run_gappy(0).is_empty(),
        "the paper's fixed windows see nothing"
    );
    let a = run_gappy(30);
    assert_eq!(a.len(), 1, "{a:#?}");
    assert_eq!(a[0].pre, [t(GLASS, ON, TABLE)]);
    assert_eq!(a[0].add, [t(GLASS, ON, SHELF)]);
    assert_eq!(a[0].del, [t(GLASS, ON, TABLE)]);
}
