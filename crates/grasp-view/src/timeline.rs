//! Reading a timeline file back: the records of [`crate::record`] checked line by
//! line and gathered per lane (pair and layer) and per track.
//!
//! A bad file stops with the line and what was wrong; a file cut before its
//! [`Record::End`] is refused, since its last actions would be missing.

use grasp_domain::timeline::{ActionRec, EndRec, Header, Record, LAYERS, TIMELINE_VERSION};
use std::collections::BTreeMap;
use std::io::BufRead;

/// The longest line read, in bytes: a box sample of 4,096 tracks (the detector cap
/// of `grasp learn`) is far below it.
pub const MAX_LINE: usize = 16 << 20;

/// Why a timeline file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TimelineError {
    /// The file could not be read. (The I/O error's text is in the message, so it is
    /// not also the `source`: a printer of the chain would say it twice.)
    #[error("line {line}: {error}")]
    Io {
        /// The line being read.
        line: u64,
        /// The error.
        error: std::io::Error,
    },
    /// A line is not one record.
    #[error("line {line}: {message}")]
    Bad {
        /// The line.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The file has no end record.
    #[error("no end record after line {lines}: the file was cut (did grasp learn stop early?)")]
    Cut {
        /// Lines read.
        lines: u64,
    },
    /// The file is empty.
    #[error("empty: not a timeline written by grasp learn --timeline")]
    Empty,
}

/// One change of a lane: a new refined state (`Some(predicate)` or none) or a new
/// confidence of the current one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneEvent {
    /// The refined state from this frame on, with its confidence.
    State(Option<u32>, f64),
    /// The confidence from this frame on.
    Weight(f64),
}

/// The box samples of one node, in frame order: a box from that frame on, or `None`
/// from the frame the scene graph forgot the node.
pub type TrackSamples = Vec<(u64, Option<[i64; 4]>)>;

/// A node as the timeline knows it.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeInfo {
    /// Its majority class (the latest record's).
    pub class: u32,
    /// Whether it is an agent.
    pub agent: bool,
}

/// A timeline file, gathered.
#[derive(Debug, Clone)]
pub struct Timeline {
    /// The parameters it was written with.
    pub header: Header,
    /// Class names by id.
    pub classes: BTreeMap<u32, String>,
    /// Predicate names by id.
    pub predicates: BTreeMap<u32, String>,
    /// Nodes by id.
    pub nodes: BTreeMap<u64, NodeInfo>,
    /// Events of each `(subject, object, layer)`, in frame order.
    pub lanes: BTreeMap<(u64, u64, u8), Vec<(u64, LaneEvent)>>,
    /// Box samples of each node.
    pub tracks: BTreeMap<u64, TrackSamples>,
    /// The actions, in order of emission.
    pub actions: Vec<ActionRec>,
    /// The frames of the stream.
    pub end: EndRec,
}

fn bad(line: u64, message: impl Into<String>) -> TimelineError {
    TimelineError::Bad {
        line,
        message: message.into(),
    }
}

impl Timeline {
    /// Reads a whole timeline file.
    ///
    /// # Errors
    ///
    /// [`TimelineError::Io`] when `r` fails; [`TimelineError::Bad`] naming the first line that is
    /// over the cap, not UTF-8, not a record, out of order (no header first, another version, a
    /// second header, a decreasing frame, an id out of sequence, a record after the end) or
    /// inconsistent (a class, predicate, node or lane no earlier record named, a box with
    /// x2 < x1 or y2 < y1, a relation of a node to itself); [`TimelineError::Empty`] for an
    /// input without records; [`TimelineError::Cut`] when the end record is missing.
    pub fn read(mut r: impl BufRead) -> Result<Timeline, TimelineError> {
        let mut buf = Vec::new();
        let mut line = 0u64;
        let mut header: Option<Header> = None;
        let mut t = Timeline {
            header: Header {
                version: TIMELINE_VERSION,
                zeta: 0,
                slack: 0,
                theta: 0,
                box_every: 1,
                box_move: 0.0,
                weight_step: 0.0,
            },
            classes: BTreeMap::new(),
            predicates: BTreeMap::new(),
            nodes: BTreeMap::new(),
            lanes: BTreeMap::new(),
            tracks: BTreeMap::new(),
            actions: Vec::new(),
            end: EndRec {
                first_frame: 0,
                last_frame: 0,
                frames: 0,
                actions: 0,
            },
        };
        let mut end: Option<EndRec> = None;
        let mut last_frame = 0u64;
        loop {
            buf.clear();
            let n = std::io::Read::take(&mut r, MAX_LINE as u64 + 1)
                .read_until(b'\n', &mut buf)
                .map_err(|error| TimelineError::Io {
                    line: line + 1,
                    error,
                })?;
            if n == 0 {
                break;
            }
            line += 1;
            if buf.len() > MAX_LINE && buf.last() != Some(&b'\n') {
                return Err(bad(
                    line,
                    format!("longer than the cap of {MAX_LINE} bytes per line"),
                ));
            }
            let text = std::str::from_utf8(&buf)
                .map_err(|e| bad(line, format!("not valid UTF-8: {e}")))?
                .trim();
            if text.is_empty() {
                continue;
            }
            if end.is_some() {
                return Err(bad(line, "a record after the end record"));
            }
            let rec: Record = serde_json::from_str(text)
                .map_err(|e| bad(line, format!("not a timeline record: {e}")))?;
            let Some(h) = &header else {
                match rec {
                    Record::Timeline(h) if h.version == TIMELINE_VERSION => {
                        t.header = h.clone();
                        header = Some(h);
                        continue;
                    }
                    Record::Timeline(h) => {
                        return Err(bad(
                            line,
                            format!(
                                "version {} is not supported (this grasp reads version {TIMELINE_VERSION})",
                                h.version
                            ),
                        ))
                    }
                    _ => return Err(bad(line, "the first record must be the \"timeline\" header")),
                }
            };
            let _ = h;
            let mut at = |frame: u64| {
                if frame < last_frame {
                    Err(bad(
                        line,
                        format!("frame {frame} comes after frame {last_frame}: frames must not decrease"),
                    ))
                } else {
                    last_frame = frame;
                    Ok(())
                }
            };
            match rec {
                Record::Timeline(_) => return Err(bad(line, "a second \"timeline\" header")),
                Record::Vocab(d) => {
                    // Ids in the order grasp learn interns them (0, 1, 2, ...): the page
                    // lays the predicates out by id, so an id must not stand for a gap.
                    for (what, names, map) in [
                        ("class", d.classes, &mut t.classes),
                        ("predicate", d.predicates, &mut t.predicates),
                    ] {
                        for (id, name) in names {
                            if id as usize != map.len() {
                                return Err(bad(
                                    line,
                                    format!(
                                        "{what} id {id} out of order: expected {} (ids are numbered 0, 1, 2, ... as names are first seen)",
                                        map.len()
                                    ),
                                ));
                            }
                            map.insert(id, name);
                        }
                    }
                }
                Record::Node(n) => {
                    at(n.0)?;
                    if !t.classes.contains_key(&n.2) {
                        return Err(bad(
                            line,
                            format!(
                                "node {}: class {} is not named by an earlier vocab record",
                                n.1, n.2
                            ),
                        ));
                    }
                    t.nodes.insert(
                        n.1,
                        NodeInfo {
                            class: n.2,
                            agent: n.3,
                        },
                    );
                }
                Record::S(s) => {
                    at(s.0)?;
                    check_pair(&t, line, s.1, s.2, s.3)?;
                    if let Some(p) = s.4 {
                        if !t.predicates.contains_key(&p) {
                            return Err(bad(
                                line,
                                format!("predicate {p} is not named by an earlier vocab record"),
                            ));
                        }
                    }
                    t.lanes
                        .entry((s.1, s.2, s.3))
                        .or_default()
                        .push((s.0, LaneEvent::State(s.4, unit(line, s.5)?)));
                }
                Record::W(w) => {
                    at(w.0)?;
                    check_pair(&t, line, w.1, w.2, w.3)?;
                    let Some(lane) = t.lanes.get_mut(&(w.1, w.2, w.3)) else {
                        return Err(bad(
                            line,
                            format!(
                                "a confidence for {} -> {} in layer {} before any state",
                                w.1, w.2, w.3
                            ),
                        ));
                    };
                    lane.push((w.0, LaneEvent::Weight(unit(line, w.4)?)));
                }
                Record::B(b) => {
                    at(b.0)?;
                    for &(id, x1, y1, x2, y2) in &b.1 {
                        if !t.nodes.contains_key(&id) {
                            return Err(bad(
                                line,
                                format!("a box of node {id}, which no earlier node record names"),
                            ));
                        }
                        if x2 < x1 || y2 < y1 {
                            return Err(bad(line, format!("node {id}: box [{x1}, {y1}, {x2}, {y2}] has x2 < x1 or y2 < y1")));
                        }
                        t.tracks
                            .entry(id)
                            .or_default()
                            .push((b.0, Some([x1, y1, x2, y2])));
                    }
                    for &id in &b.2 {
                        t.tracks.entry(id).or_default().push((b.0, None));
                    }
                }
                Record::A(a) => {
                    if a.start > a.end || a.end > a.emitted {
                        return Err(bad(
                            line,
                            format!(
                                "action frames out of order: start {}, end {}, emitted {}",
                                a.start, a.end, a.emitted
                            ),
                        ));
                    }
                    for &(s, p, o) in std::iter::once(&a.trigger)
                        .chain(&a.pre)
                        .chain(&a.add)
                        .chain(&a.del)
                    {
                        if !t.predicates.contains_key(&p) {
                            return Err(bad(
                                line,
                                format!("predicate {p} is not named by an earlier vocab record"),
                            ));
                        }
                        for id in [s, o] {
                            if !t.nodes.contains_key(&id) {
                                return Err(bad(
                                    line,
                                    format!("node {id} is not named by an earlier node record"),
                                ));
                            }
                        }
                    }
                    t.actions.push(a);
                }
                Record::End(e) => {
                    if e.actions != t.actions.len() as u64 {
                        return Err(bad(
                            line,
                            format!(
                                "the end record counts {} actions, the file has {}",
                                e.actions,
                                t.actions.len()
                            ),
                        ));
                    }
                    end = Some(e);
                }
            }
        }
        if header.is_none() {
            return Err(TimelineError::Empty);
        }
        t.end = end.ok_or(TimelineError::Cut { lines: line })?;
        Ok(t)
    }

    /// The name `<class>_<id>` of a node, as the learned problem calls it.
    pub fn node_name(&self, id: u64) -> String {
        grasp_domain::object_name(
            self.nodes
                .get(&id)
                .and_then(|n| self.classes.get(&n.class))
                .map(String::as_str),
            id,
        )
    }
}

fn check_pair(t: &Timeline, line: u64, s: u64, o: u64, layer: u8) -> Result<(), TimelineError> {
    if usize::from(layer) >= LAYERS.len() {
        return Err(bad(
            line,
            format!("layer {layer}: expected 0 to 3 ({})", LAYERS.join(", ")),
        ));
    }
    if s == o {
        return Err(bad(line, format!("a relation of node {s} to itself")));
    }
    for id in [s, o] {
        if !t.nodes.contains_key(&id) {
            return Err(bad(
                line,
                format!("a relation of node {id}, which no earlier node record names"),
            ));
        }
    }
    Ok(())
}

fn unit(line: u64, w: f64) -> Result<f64, TimelineError> {
    if (0.0..=1.0).contains(&w) {
        Ok(w)
    } else {
        Err(bad(
            line,
            format!("confidence {w}: expected a value in [0, 1]"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"timeline":{"version":1,"zeta":10,"slack":30,"theta":3,"box_every":5,"box_move":2.0,"weight_step":0.05}}
{"vocab":{"classes":[[0,"hand"],[1,"cup"],[2,"table"]],"predicates":[[0,"on"],[1,"holding"]]}}
{"node":[0,1,0,true]}
{"node":[0,2,1,false]}
{"node":[0,3,2,false]}
{"b":[0,[[1,0,0,10,10],[2,20,20,30,30]],[]]}
{"s":[2,2,3,1,0,0.8]}
{"s":[20,1,2,0,1,0.7]}
{"s":[20,2,3,1,null,0.0]}
{"w":[25,1,2,0,0.9]}
{"b":[25,[],[2]]}
{"s":[40,1,2,0,null,0.0]}
{"a":{"trigger":[1,1,2],"start":20,"end":40,"emitted":50,"confidence":0.9,"p_window":[10,20],"e_window":[40,50],"pre":[[2,0,3]],"add":[[2,0,3]],"del":[]}}
{"end":{"first_frame":0,"last_frame":99,"frames":100,"actions":1}}
"#;

    #[test]
    fn gathers_lanes_tracks_and_actions() {
        let t = Timeline::read(GOOD.as_bytes()).unwrap();
        assert_eq!(t.lanes.len(), 2);
        assert_eq!(
            t.lanes[&(1, 2, 0)],
            vec![
                (20, LaneEvent::State(Some(1), 0.7)),
                (25, LaneEvent::Weight(0.9)),
                (40, LaneEvent::State(None, 0.0))
            ]
        );
        assert_eq!(t.tracks[&2], vec![(0, Some([20, 20, 30, 30])), (25, None)]);
        assert_eq!(t.actions.len(), 1);
        assert_eq!(t.node_name(1), "hand_1");
        assert_eq!(t.end.frames, 100);
    }

    fn err(text: &str) -> String {
        Timeline::read(text.as_bytes()).unwrap_err().to_string()
    }

    #[test]
    fn bad_files_name_the_line() {
        let cut: String = GOOD.lines().take(13).map(|l| format!("{l}\n")).collect();
        assert_eq!(
            err(&cut),
            "no end record after line 13: the file was cut (did grasp learn stop early?)"
        );
        let e = err(&GOOD.replace(r#"{"s":[2,2,3,1,0,0.8]}"#, r#"{"s":[2,2,3,7,0,0.8]}"#));
        assert!(e.starts_with("line 7: layer 7"), "{e}");
        let e = err(&GOOD.replace(r#""version":1"#, r#""version":9"#));
        assert!(e.starts_with("line 1: version 9 is not supported"), "{e}");
        let e = err(&GOOD.replace(r#"{"s":[40,"#, r#"{"s":[4,"#));
        assert!(
            e.starts_with("line 12: frame 4 comes after frame 25"),
            "{e}"
        );
        let e = err(&GOOD.replace(r#"[1,1,2],"start""#, r#"[1,5,2],"start""#));
        assert!(e.starts_with("line 13: predicate 5"), "{e}");
        let e = err(&GOOD.replace(r#""actions":1}"#, r#""actions":2}"#));
        assert!(
            e.starts_with("line 14: the end record counts 2 actions"),
            "{e}"
        );
        let e = err(&GOOD.replace(r#"{"w":[25,1,2,0,0.9]}"#, r#"{"w":[25,1,2,0,1.9]}"#));
        assert!(e.starts_with("line 10: confidence 1.9"), "{e}");
        assert!(err("").starts_with("empty"));
        // Found by the fuzzer: lanes of undeclared nodes, and vocabulary ids that leave
        // gaps (the page lays predicates out by id: an id of 4e9 took 100 GB).
        let e = err(&GOOD.replace(
            r#"{"s":[20,2,3,1,null,0.0]}"#,
            r#"{"s":[20,2,6,1,null,0.0]}"#,
        ));
        assert!(
            e.starts_with("line 9: a relation of node 6, which no earlier node record names"),
            "{e}"
        );
        let e = err(&GOOD.replace(r#"[1,"holding"]"#, r#"[4000000000,"holding"]"#));
        assert!(
            e.starts_with("line 2: predicate id 4000000000 out of order: expected 1"),
            "{e}"
        );
        let e = err("{\"s\":[1,2,3,0,null,0.0]}\n");
        assert!(e.starts_with("line 1: the first record"), "{e}");
    }
}
