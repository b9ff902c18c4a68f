//! Informative Selection (REACT++'s `informative` post-processing), as grasp runs it.
//!
//! A scene-graph model ranks relations by their triplet score, which favours frequent,
//! uninformative triplets (`cup on table` in every frame). Informative Selection
//! re-ranks each frame's relations by how informative their triplet is, from a table
//! the user supplies, and by how central the pair is in the frame's graph:
//!
//! `score = triplet_score × informativeness(subject class, predicate, object class) × (1 + betweenness(pair))`
//!
//! then keeps the best `top` relations with a positive score. `betweenness` is the edge
//! betweenness of the (subject, object) pair in the undirected graph whose edges are
//! the frame's related pairs (Brandes' algorithm, normalised by the number of node pairs
//! n(n-1)/2). It is keyed by the pair, so every relation of a pair gets its pair's
//! value wherever it sits in the list (the reference implementation pairs the scores
//! with relations by position, which misaligns them when relations sharing a subject
//! are not contiguous).
//!
//! The table is text, one triplet per line: `subject,predicate,object,informativeness`
//! with `*` matching any name; the first matching line wins; a triplet no line matches
//! has informativeness 0 (add `*,*,*,w` for a default). `#` starts a comment.

use crate::decode::{Detections, RelScoresOut};
use std::collections::HashMap;
use thiserror::Error;

/// A malformed line of the table.
#[derive(Debug, Error, PartialEq)]
#[error("line {line}: {what}")]
pub struct TableError {
    /// 1-based line.
    pub line: usize,
    /// What was wrong.
    pub what: String,
}

/// The triplet-to-informativeness table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InformativeTable {
    rows: Vec<([Option<String>; 3], f64)>,
}

/// Names compare lower-cased with `_` and `-` as spaces, as the layer table does.
fn norm(s: &str) -> String {
    s.trim().to_lowercase().replace(['_', '-'], " ")
}

impl InformativeTable {
    /// Parses the table's text.
    ///
    /// # Errors
    ///
    /// [`TableError`] naming the first malformed line and what was wrong with it.
    pub fn parse(text: &str) -> Result<Self, TableError> {
        let mut rows = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let err = |what: String| TableError { line: i + 1, what };
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != 4 {
                return Err(err(format!(
                    "expected subject,predicate,object,informativeness; found {} fields",
                    f.len()
                )));
            }
            let w: f64 = f[3]
                .parse()
                .map_err(|_| err(format!("informativeness {:?} is not a number", f[3])))?;
            if !(w.is_finite() && w >= 0.0) {
                return Err(err(format!(
                    "informativeness {w} must be finite and non-negative"
                )));
            }
            let name = |s: &str| -> Result<Option<String>, TableError> {
                match s {
                    "" => Err(err("empty name (use * for any)".into())),
                    "*" => Ok(None),
                    s => Ok(Some(norm(s))),
                }
            };
            rows.push(([name(f[0])?, name(f[1])?, name(f[2])?], w));
        }
        Ok(Self { rows })
    }

    /// The informativeness of a triplet (0 when no line matches).
    pub fn get(&self, subject: &str, predicate: &str, object: &str) -> f64 {
        let key = [norm(subject), norm(predicate), norm(object)];
        self.rows
            .iter()
            .find(|(pat, _)| {
                pat.iter()
                    .zip(&key)
                    .all(|(p, k)| p.as_ref().is_none_or(|p| p == k))
            })
            .map_or(0.0, |(_, w)| *w)
    }
}

/// Edge betweenness of an undirected graph on `n` nodes, keyed by the pair (smaller
/// index first), normalised by n(n-1)/2. Brandes' algorithm.
pub fn edge_betweenness(n: usize, edges: &[(usize, usize)]) -> HashMap<(usize, usize), f64> {
    let key = |a: usize, b: usize| (a.min(b), a.max(b));
    let mut adj = vec![Vec::new(); n];
    let mut out: HashMap<(usize, usize), f64> = HashMap::new();
    for &(a, b) in edges {
        if a != b && out.insert(key(a, b), 0.0).is_none() {
            adj[a].push(b);
            adj[b].push(a);
        }
    }
    for s in 0..n {
        let mut order = Vec::with_capacity(n);
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut sigma = vec![0f64; n];
        let mut dist = vec![usize::MAX; n];
        sigma[s] = 1.0;
        dist[s] = 0;
        let mut queue = std::collections::VecDeque::from([s]);
        while let Some(v) = queue.pop_front() {
            order.push(v);
            for &w in &adj[v] {
                if dist[w] == usize::MAX {
                    dist[w] = dist[v] + 1;
                    queue.push_back(w);
                }
                if dist[w] == dist[v] + 1 {
                    sigma[w] += sigma[v];
                    preds[w].push(v);
                }
            }
        }
        let mut delta = vec![0f64; n];
        for &w in order.iter().rev() {
            for &v in &preds[w] {
                let c = sigma[v] / sigma[w] * (1.0 + delta[w]);
                *out.get_mut(&key(v, w)).expect("an edge") += c;
                delta[v] += c;
            }
        }
    }
    // Each unordered pair of nodes was counted from both ends.
    let pairs = (n * n.saturating_sub(1)) as f64 / 2.0;
    for v in out.values_mut() {
        *v /= 2.0;
        if pairs > 0.0 {
            *v /= pairs;
        }
    }
    out
}

/// Re-ranks and trims `det.relations` in place (see the module's formula).
pub fn select(
    det: &mut Detections,
    table: &InformativeTable,
    classes: &[String],
    predicates: &[String],
    top: usize,
) {
    let pairs: Vec<(usize, usize)> = det
        .relations
        .iter()
        .map(|r| (r.subject, r.object))
        .collect();
    let eb = edge_betweenness(det.objects.len(), &pairs);
    let mut scored: Vec<(f64, usize)> = det
        .relations
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let p = match &r.scores {
                RelScoresOut::Single { predicate, .. } => *predicate,
                RelScoresOut::Dist(d) => d
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map_or(0, |(i, _)| i),
            };
            let info = table.get(
                &classes[det.objects[r.subject].class],
                predicates.get(p).map_or("", String::as_str),
                &classes[det.objects[r.object].class],
            );
            let b = eb[&(r.subject.min(r.object), r.subject.max(r.object))];
            (f64::from(r.triplet_score) * info * (1.0 + b), i)
        })
        .filter(|(s, _)| *s > 0.0)
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    scored.truncate(top);
    let mut old = std::mem::take(&mut det.relations)
        .into_iter()
        .map(Some)
        .collect::<Vec<_>>();
    det.relations = scored.iter().filter_map(|&(_, i)| old[i].take()).collect();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::{Detection, RelationOut};
    use grasp_core::BBox;

    #[test]
    fn betweenness_of_a_path() {
        // Path 0-1-2: each edge lies on 2 of the 3 shortest paths between node pairs.
        let eb = edge_betweenness(3, &[(0, 1), (2, 1)]);
        assert!((eb[&(0, 1)] - 2.0 / 3.0).abs() < 1e-12);
        assert!((eb[&(1, 2)] - 2.0 / 3.0).abs() < 1e-12);
        // Star with centre 0 and a separate edge 3-4: the star's edges carry 2 of the
        // 10 pairs each (their leaf to the centre and to the other leaf)...
        let eb = edge_betweenness(5, &[(0, 1), (0, 2), (3, 4), (4, 3)]);
        assert!((eb[&(0, 1)] - 2.0 / 10.0).abs() < 1e-12);
        // ...the lone edge 1 of 10; duplicates count once.
        assert!((eb[&(3, 4)] - 1.0 / 10.0).abs() < 1e-12);
        assert_eq!(eb.len(), 3);
    }

    #[test]
    fn table_lines_match_first_with_wildcards() {
        let t = InformativeTable::parse("# comment\nhand,holding,*,3\n*,on,table,0.1\n*,*,*,1\n")
            .unwrap();
        assert_eq!(t.get("hand", "holding", "cup"), 3.0);
        assert_eq!(t.get("Cup", "on", "table"), 0.1);
        assert_eq!(t.get("cup", "next_to", "plate"), 1.0);
        assert_eq!(
            InformativeTable::parse("a,b,c,1")
                .unwrap()
                .get("x", "b", "c"),
            0.0
        );
        assert_eq!(InformativeTable::parse("a,b,c").unwrap_err().line, 1);
        assert!(InformativeTable::parse("\na,b,c,x")
            .unwrap_err()
            .to_string()
            .starts_with("line 2"));
        assert!(InformativeTable::parse("a,,c,1").is_err());
        assert!(InformativeTable::parse("a,b,c,-1").is_err());
    }

    #[test]
    fn selection_is_keyed_by_pair_not_position() {
        // Objects: hand 0, cup 1, table 2, plate 3. Relations (not contiguous by
        // subject): cup on table, hand holding cup, plate on table, cup on table again.
        let obj = |class| Detection {
            bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
            class,
            score: 1.0,
        };
        let rel = |s, o, p, t| RelationOut {
            subject: s,
            object: o,
            scores: RelScoresOut::Single {
                predicate: p,
                score: t,
            },
            triplet_score: t,
        };
        let mut d = Detections {
            objects: vec![obj(0), obj(1), obj(2), obj(3)],
            relations: vec![
                rel(1, 2, 0, 0.9),
                rel(0, 1, 1, 0.5),
                rel(3, 2, 0, 0.8),
                rel(1, 2, 2, 0.1),
            ],
        };
        let classes: Vec<String> = ["hand", "cup", "table", "plate"].map(String::from).into();
        let preds: Vec<String> = ["on", "holding", "near"].map(String::from).into();
        let t = InformativeTable::parse("hand,holding,*,2\n*,on,*,0.5\n").unwrap();
        // Graph: hand-cup-table-plate, a path of 4 nodes, 6 node pairs.
        // eb(hand,cup) = 3/6 (pairs hand-cup, hand-table, hand-plate), eb(cup,table) =
        // 4/6, eb(plate,table) = 3/6.
        // Scores: cup on table 0.9*0.5*(1+4/6) = 0.75; hand holding cup 0.5*2*1.5 = 1.5;
        // plate on table 0.8*0.5*1.5 = 0.6; cup near table: informativeness 0, dropped.
        select(&mut d, &t, &classes, &preds, 10);
        let got: Vec<(usize, usize)> = d.relations.iter().map(|r| (r.subject, r.object)).collect();
        assert_eq!(got, vec![(0, 1), (1, 2), (3, 2)]);
        select(&mut d, &t, &classes, &preds, 1);
        assert_eq!(d.relations.len(), 1);
    }
}
