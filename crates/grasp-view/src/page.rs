//! The page `grasp view` writes: one HTML file with its data, script and styles
//! inline (no network), built from a run's `report.json`, `domain.pddl`,
//! `problem.pddl`, the optional timeline file and the optional Phase II results.
//!
//! The data goes in as one JSON object the script reads (`<script
//! type="application/json">`, with `<` escaped so no text can close the element);
//! lanes are flat arrays of segments, `[first, end, predicate, confidence x 100]`,
//! and tracks flat arrays of `[frame, x1, y1, x2, y2]` samples, so that a 41-minute
//! stream parses in milliseconds.

use crate::pddl::{escape, highlight};
use crate::timeline::{LaneEvent, Timeline};
use grasp_domain::results::RunResults;
use grasp_domain::timeline::LAYERS;
use grasp_domain::Report;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Write;

const SCRIPT: &str = include_str!("../assets/view.js");
const STYLE: &str = include_str!("../assets/view.css");

/// Why a page cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum PageError {
    /// The timeline and the report are not of one run.
    #[error("the timeline and the report are not of the same run: {0}")]
    Mismatch(String),
    /// Writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// What a page shows.
pub struct PageInput<'a> {
    /// The title (the run's folder).
    pub title: &'a str,
    /// The learned actions, schemas and objects.
    pub report: &'a Report,
    /// The learned domain's text.
    pub domain: Option<&'a str>,
    /// The learned problem's text.
    pub problem: Option<&'a str>,
    /// The scene graph's history, when `grasp learn --timeline` wrote one.
    pub timeline: Option<&'a Timeline>,
    /// A Phase II run of the actions.
    pub results: Option<&'a RunResults>,
}

fn lanes(t: &Timeline) -> Vec<Value> {
    let end = t.end.last_frame.saturating_add(1);
    let mut out: Vec<(u8, String, String, Value)> = Vec::new();
    for (&(s, o, l), events) in &t.lanes {
        let mut seg: Vec<Value> = Vec::new();
        let mut cur: Option<(u64, u32, f64)> = None;
        let close = |cur: Option<(u64, u32, f64)>, at: u64, seg: &mut Vec<Value>| {
            if let Some((f0, p, w)) = cur {
                if at > f0 {
                    seg.extend([
                        json!(f0),
                        json!(at),
                        json!(p),
                        json!((w * 100.0).round() as i64),
                    ]);
                }
            }
        };
        for &(f, e) in events {
            match e {
                LaneEvent::State(p, w) => {
                    close(cur, f, &mut seg);
                    cur = p.map(|p| (f, p, w));
                }
                LaneEvent::Weight(w) => {
                    if let Some((_, p, _)) = cur {
                        close(cur, f, &mut seg);
                        cur = Some((f, p, w));
                    }
                }
            }
        }
        close(cur, end, &mut seg);
        if !seg.is_empty() {
            let (sn, on) = (t.node_name(s), t.node_name(o));
            out.push((l, sn.clone(), on.clone(), json!([s, o, l, seg])));
        }
    }
    out.sort_by(|a, b| (a.0, &a.1, &a.2).cmp(&(b.0, &b.1, &b.2)));
    out.into_iter().map(|x| x.3).collect()
}

fn tracks(t: &Timeline) -> (Vec<Value>, [i64; 4]) {
    let (mut x0, mut y0, mut x1, mut y1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    let mut out = Vec::new();
    for (&id, samples) in &t.tracks {
        let mut flat: Vec<Value> = Vec::with_capacity(samples.len() * 5);
        for &(f, b) in samples {
            flat.push(json!(f));
            match b {
                Some([a, b, c, d]) => {
                    (x0, y0, x1, y1) = (x0.min(a), y0.min(b), x1.max(c), y1.max(d));
                    flat.extend([json!(a), json!(b), json!(c), json!(d)]);
                }
                None => flat.extend([Value::Null, Value::Null, Value::Null, Value::Null]),
            }
        }
        out.push(json!([id, flat]));
    }
    // Saturating: boxes far out (a coordinate of 1e300 is i64::MAX in the timeline)
    // must not wrap the extent's width and height negative.
    let extent = if x0 > x1 {
        [0, 0, 640, 480]
    } else {
        [
            x0.min(0),
            y0.min(0),
            x1.saturating_sub(x0.min(0)),
            y1.saturating_sub(y0.min(0)),
        ]
    };
    (out, extent)
}

/// The page's data object: the report's actions (with their windows from the
/// timeline), schemas, objects, and the timeline's lanes and tracks.
///
/// # Errors
///
/// [`PageError::Mismatch`] when the timeline's actions are not the report's: another count,
/// or an action whose frames differ.
pub fn page_data(p: &PageInput) -> Result<Value, PageError> {
    let r = p.report;
    if let Some(t) = p.timeline {
        if t.actions.len() != r.actions.len() {
            return Err(PageError::Mismatch(format!(
                "the timeline has {} actions, the report {}",
                t.actions.len(),
                r.actions.len()
            )));
        }
        for (i, (ta, ra)) in t.actions.iter().zip(&r.actions).enumerate() {
            if (ta.start, ta.end) != (ra.action.start_frame, ra.action.end_frame) {
                return Err(PageError::Mismatch(format!(
                    "action {}: frames {}-{} in the timeline, {}-{} in the report",
                    i + 1,
                    ta.start,
                    ta.end,
                    ra.action.start_frame,
                    ra.action.end_frame
                )));
            }
        }
    }
    let zeta = p.timeline.map(|t| t.header.zeta).or_else(|| {
        r.extra
            .pointer("/config/extract/zeta")
            .and_then(Value::as_u64)
    });
    let atoms = |v: &[grasp_domain::Atom]| v.iter().map(|a| a.to_string()).collect::<Vec<_>>();
    let actions: Vec<Value> = r
        .actions
        .iter()
        .enumerate()
        .map(|(i, ra)| {
            let a = &ra.action;
            let (pw, ew) = match p.timeline {
                Some(t) => (t.actions[i].p_window, t.actions[i].e_window),
                None => (
                    (
                        a.start_frame.saturating_sub(zeta.unwrap_or(0)),
                        a.start_frame,
                    ),
                    (a.end_frame, a.emitted_frame),
                ),
            };
            json!({
                "index": ra.index,
                "schema": ra.schema,
                "binding": ra.binding,
                "trigger": a.trigger.to_string(),
                "start": a.start_frame,
                "end": a.end_frame,
                "emitted": a.emitted_frame,
                "confidence": a.confidence,
                "pre": atoms(&a.pre),
                "add": atoms(&a.add),
                "del": atoms(&a.del),
                "pw": [pw.0, pw.1],
                "ew": [ew.0, ew.1],
            })
        })
        .collect();
    let mut schemas: BTreeMap<&str, Vec<usize>> =
        r.schemas.iter().map(|s| (s.as_str(), Vec::new())).collect();
    for (i, a) in r.actions.iter().enumerate() {
        schemas.entry(a.schema.as_str()).or_default().push(i);
    }
    let schemas: Vec<Value> = r
        .schemas
        .iter()
        .map(|s| json!({"name": s, "actions": schemas.get(s.as_str())}))
        .collect();
    let objects: Vec<Value> = r
        .objects
        .iter()
        .map(|(name, o)| json!([name, o.id, o.class, o.kind]))
        .collect();
    let mut d = json!({
        "title": p.title,
        "domain": r.domain,
        "demonstrations": r.demonstrations,
        "zeta": zeta,
        "actions": actions,
        "schemas": schemas,
        "objects": objects,
        "conflicts": r.conflicts,
        "layers": LAYERS,
        "phase2": p.results,
    });
    let (first, last) = match p.timeline {
        Some(t) => (t.end.first_frame, t.end.last_frame),
        None => (
            r.actions
                .iter()
                .map(|a| a.action.start_frame.saturating_sub(zeta.unwrap_or(0)))
                .min()
                .unwrap_or(0),
            r.actions
                .iter()
                .map(|a| a.action.emitted_frame)
                .max()
                .unwrap_or(0),
        ),
    };
    d["first"] = json!(first);
    d["last"] = json!(last.max(first));
    if let Some(t) = p.timeline {
        let max_pred = t
            .predicates
            .keys()
            .next_back()
            .map_or(0, |&k| k as usize + 1);
        let mut preds = vec![String::new(); max_pred];
        for (&k, v) in &t.predicates {
            preds[k as usize] = v.clone();
        }
        let nodes: Vec<Value> = t
            .nodes
            .iter()
            .map(|(&id, n)| {
                json!([
                    id,
                    t.node_name(id),
                    t.classes.get(&n.class).cloned().unwrap_or_default(),
                    n.agent
                ])
            })
            .collect();
        let (tr, extent) = tracks(t);
        d["timeline"] = json!({
            "preds": preds,
            "nodes": nodes,
            "lanes": lanes(t),
            "tracks": tr,
            "extent": extent,
            "box_every": t.header.box_every,
            "frames": t.end.frames,
        });
    }
    Ok(d)
}

/// Writes the page.
///
/// # Errors
///
/// As [`page_data`]; [`PageError::Io`] when `w` fails.
pub fn write_page(p: &PageInput, w: &mut dyn Write) -> Result<(), PageError> {
    let data = page_data(p)?;
    // `<` never appears raw inside the data element, so no text closes it.
    let data = data.to_string().replace('<', "\\u003c");
    let title = escape(p.title);
    let pre = |name: &str, text: Option<&str>| match text {
        Some(t) => format!(
            "<div class=\"pddl-file\"><h3>{name}</h3><pre class=\"pddl\" id=\"{}\">{}</pre></div>",
            name.replace('.', "-"),
            highlight(t)
        ),
        None => format!(
            "<div class=\"pddl-file\"><h3>{name}</h3><p class=\"note\">not in the folder</p></div>"
        ),
    };
    write!(
        w,
        r#"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>grasp view: {title}</title>
<link rel="icon" href="data:,">
<style>{STYLE}</style>
</head>
<body>
<header><h1>grasp view <span class="dim">{title}</span></h1><div id="summary"></div></header>
<main>
<section id="timeline-section">
<h2>Continuous scene graph and actions</h2>
<div class="toolbar"><button id="zoom-fit" type="button">fit</button><button id="zoom-in" type="button">zoom in</button><button id="zoom-out" type="button">zoom out</button>
<input id="lane-filter" type="search" placeholder="filter lanes (object, predicate, layer)"><span id="lane-count" class="dim"></span><span id="legend"></span></div>
<div id="timeline"></div>
</section>
<aside id="details"><p class="note">Click an action mark (or a Phase II call) for its P, E and NE; hover the lanes for states and confidence; wheel to zoom, drag to pan.</p></aside>
<section id="objects-section">
<h2>Objects</h2>
<div class="toolbar"><input id="scrub" type="range" min="0" max="0" value="0"><span id="scrub-frame"></span></div>
<div class="objects"><svg id="scene" xmlns="http://www.w3.org/2000/svg"></svg><div id="relations-at"></div></div>
<table id="object-table"></table>
</section>
<section id="phase2-section">
<h2>Phase II</h2>
<div id="phase2"></div>
</section>
<section id="pddl-section">
<h2>Learned domain and problem</h2>
<div class="pddl-files">{}{}</div>
</section>
</main>
<div id="tooltip" hidden></div>
<script type="application/json" id="grasp-data">{data}</script>
<script>{SCRIPT}</script>
</body>
</html>
"#,
        pre("domain.pddl", p.domain),
        pre("problem.pddl", p.problem),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 25 row 13: boxes of ±1e300 (accepted by `grasp learn`) are i64::MIN and
    /// i64::MAX in the timeline; the extent's width wrapped to -1.
    #[test]
    fn boxes_far_out_saturate_the_extent() {
        let (min, max) = (i64::MIN, i64::MAX);
        let text = format!(
            r#"{{"timeline":{{"version":1,"zeta":10,"slack":30,"theta":3,"box_every":5,"box_move":2.0,"weight_step":0.05}}}}
{{"vocab":{{"classes":[[0,"crate"]],"predicates":[]}}}}
{{"node":[0,1,0,false]}}
{{"b":[0,[[1,{min},{min},{min},{min}]],[]]}}
{{"b":[5,[[1,{max},{max},{max},{max}]],[]]}}
{{"end":{{"first_frame":0,"last_frame":9,"frames":10,"actions":0}}}}
"#
        );
        let t = Timeline::read(text.as_bytes()).unwrap();
        let (_, extent) = tracks(&t);
        assert_eq!(extent, [min, min, max, max]);
    }
}
