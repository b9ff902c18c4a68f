//! State-space search over a grounded [`Task`].
//!
//! * [`Strategy::Greedy`] (default): lazy greedy best-first search with h_FF and preferred
//!   operators in a second open list, alternated with the regular one and boosted after
//!   progress, as Fast Downward's `lama-first` does. Lazy evaluation (a successor inherits its
//!   parent's value and is evaluated only when popped) saves most heuristic calls in the
//!   wide, shallow state spaces of learned pick-and-place domains.
//! * [`Strategy::Optimal`]: A* with h_max (admissible and consistent), so the first goal
//!   popped is a shortest plan.
//! * [`Strategy::BreadthFirst`]: blind breadth-first search, also optimal for unit costs;
//!   an independent check of the other two in tests.
//!
//! All three detect duplicates over the whole search (a state is expanded at most once) and
//! break ties first-in-first-out, so results are deterministic. States whose relaxation
//! cannot reach the goal are pruned as dead ends, which is sound; hence when the open lists
//! run dry every reachable state has been covered and the task is reported
//! [`PlanError::Unsolvable`].

use crate::error::{Limit, PlanError};
use crate::ground::Task;
use crate::heuristic::{bit, Relaxation};
use crate::PlanOptions;
use rustc_hash::FxHasher;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::hash::Hasher;
use std::time::{Duration, Instant};

/// Which search algorithm [`crate::plan`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Strategy {
    /// Lazy greedy best-first search with h_FF and preferred operators: fast, plans usually
    /// but not always shortest.
    #[default]
    Greedy,
    /// A* with h_max: shortest plans, slower.
    Optimal,
    /// Blind breadth-first search: shortest plans, for small problems.
    BreadthFirst,
}

/// Counters of one planner run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SearchStats {
    /// Ground fluent facts after pruning.
    pub facts: usize,
    /// Ground actions after pruning.
    pub actions: usize,
    /// States expanded (successors generated).
    pub expanded: u64,
    /// Distinct states registered.
    pub generated: u64,
    /// Heuristic evaluations.
    pub evaluated: u64,
    /// States pruned because the relaxation cannot reach the goal from them.
    pub dead_ends: u64,
    /// Time spent in parsing checks and grounding (set by [`crate::plan`]).
    pub ground_time: Duration,
    /// Time spent searching.
    pub search_time: Duration,
}

/// Stores each distinct state once (an arena of bit sets) with an open-addressing index.
struct Registry {
    words: usize,
    data: Vec<u64>,
    /// Slot -> state id + 1 (0: empty).
    table: Vec<u32>,
}

impl Registry {
    fn new(words: usize) -> Self {
        Registry {
            words,
            data: Vec::new(),
            table: vec![0; 1024],
        }
    }

    fn len(&self) -> usize {
        self.data.len() / self.words.max(1)
    }

    fn state(&self, id: u32) -> &[u64] {
        let s = id as usize * self.words;
        &self.data[s..s + self.words]
    }

    fn hash(s: &[u64]) -> u64 {
        let mut h = FxHasher::default();
        for &w in s {
            h.write_u64(w);
        }
        // Mix the high bits down: the table index uses the low bits.
        let x = h.finish();
        x ^ (x >> 29) ^ (x >> 47)
    }

    /// Returns the id of `s` and whether it was new.
    fn insert(&mut self, s: &[u64]) -> (u32, bool) {
        if (self.len() + 1) * 2 > self.table.len() {
            self.grow();
        }
        let mask = self.table.len() - 1;
        let mut i = Self::hash(s) as usize & mask;
        loop {
            match self.table[i] {
                0 => {
                    let id = self.len() as u32;
                    self.data.extend_from_slice(s);
                    self.table[i] = id + 1;
                    return (id, true);
                }
                slot => {
                    if self.state(slot - 1) == s {
                        return (slot - 1, false);
                    }
                    i = (i + 1) & mask;
                }
            }
        }
    }

    fn grow(&mut self) {
        let size = self.table.len() * 2;
        let mut table = vec![0u32; size];
        let mask = size - 1;
        for id in 0..self.len() as u32 {
            let mut i = Self::hash(self.state(id)) as usize & mask;
            while table[i] != 0 {
                i = (i + 1) & mask;
            }
            table[i] = id + 1;
        }
        self.table = table;
    }
}

/// Finds applicable actions quickly: actions are indexed by their first positive
/// precondition, so only actions whose first precondition holds are tested.
struct Successors {
    by_first: Vec<Vec<u32>>,
    no_pre: Vec<u32>,
}

impl Successors {
    fn new(task: &Task) -> Self {
        let mut by_first = vec![Vec::new(); task.facts.len()];
        let mut no_pre = Vec::new();
        for (i, a) in task.actions.iter().enumerate() {
            match a.pre_pos.first() {
                Some(&f) => by_first[f as usize].push(i as u32),
                None => no_pre.push(i as u32),
            }
        }
        Successors { by_first, no_pre }
    }

    fn applicable(&self, task: &Task, s: &[u64], out: &mut Vec<u32>) {
        out.clear();
        let ok = |a: u32| {
            let act = &task.actions[a as usize];
            act.pre_pos[1.min(act.pre_pos.len())..]
                .iter()
                .all(|&f| bit(s, f))
                && act.pre_neg.iter().all(|&f| !bit(s, f))
        };
        for (w, &word) in s.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let f = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                out.extend(self.by_first[f].iter().copied().filter(|&a| ok(a)));
            }
        }
        out.extend(self.no_pre.iter().copied().filter(|&a| ok(a)));
        out.sort_unstable();
    }
}

fn apply(task: &Task, parent: &[u64], a: u32, out: &mut Vec<u64>) {
    out.clear();
    out.extend_from_slice(parent);
    let act = &task.actions[a as usize];
    for &f in &act.del {
        out[(f >> 6) as usize] &= !(1u64 << (f & 63));
    }
    for &f in &act.add {
        out[(f >> 6) as usize] |= 1u64 << (f & 63);
    }
}

fn is_goal(task: &Task, s: &[u64]) -> bool {
    task.goal_pos.iter().all(|&f| bit(s, f)) && task.goal_neg.iter().all(|&f| !bit(s, f))
}

#[derive(Clone, Copy)]
struct Node {
    parent: u32,
    action: u32,
    g: u32,
}

const NONE: u32 = u32::MAX;

/// Shared bookkeeping: states, their back pointers, limits and counters.
struct Space<'a> {
    task: &'a Task,
    reg: Registry,
    nodes: Vec<Node>,
    stats: SearchStats,
    start: Instant,
    max_expansions: Option<u64>,
    time_limit: Option<Duration>,
    cancel: Option<&'a crate::Cancel>,
}

impl<'a> Space<'a> {
    fn new(task: &'a Task, options: &'a PlanOptions) -> (Self, u32) {
        let words = task.facts.len().div_ceil(64).max(1);
        let mut init = vec![0u64; words];
        for &f in &task.init {
            init[(f >> 6) as usize] |= 1u64 << (f & 63);
        }
        let mut sp = Space {
            task,
            reg: Registry::new(words),
            nodes: Vec::new(),
            stats: SearchStats {
                facts: task.facts.len(),
                actions: task.actions.len(),
                ..SearchStats::default()
            },
            start: Instant::now(),
            max_expansions: options.max_expansions,
            time_limit: options.time_limit,
            cancel: options.cancel.as_ref(),
        };
        let (root, _) = sp.register(&init, NONE, NONE, 0);
        (sp, root)
    }

    fn register(&mut self, s: &[u64], parent: u32, action: u32, g: u32) -> (u32, bool) {
        let (id, new) = self.reg.insert(s);
        if new {
            self.nodes.push(Node { parent, action, g });
            self.stats.generated += 1;
        }
        (id, new)
    }

    /// Counts an expansion and enforces the limits and the cancel flag.
    fn expand_check(&mut self) -> Result<(), PlanError> {
        self.stats.expanded += 1;
        if self.cancel.is_some_and(crate::Cancel::is_cancelled) {
            return Err(PlanError::Cancelled {
                stats: self.finish(),
            });
        }
        if let Some(max) = self.max_expansions {
            if self.stats.expanded > max {
                return Err(self.limit(Limit::Expansions(max)));
            }
        }
        if let Some(t) = self.time_limit {
            if self.start.elapsed() > t {
                return Err(self.limit(Limit::Time(t)));
            }
        }
        Ok(())
    }

    fn finish(&mut self) -> SearchStats {
        self.stats.search_time = self.start.elapsed();
        self.stats
    }

    fn limit(&mut self, limit: Limit) -> PlanError {
        PlanError::LimitReached {
            limit,
            stats: self.finish(),
        }
    }

    fn unsolvable(&mut self) -> PlanError {
        PlanError::Unsolvable {
            stats: self.finish(),
        }
    }

    fn plan_to(&mut self, mut id: u32) -> (Vec<u32>, SearchStats) {
        let mut plan = Vec::new();
        while self.nodes[id as usize].parent != NONE {
            plan.push(self.nodes[id as usize].action);
            id = self.nodes[id as usize].parent;
        }
        plan.reverse();
        (plan, self.finish())
    }
}

/// Searches `task` for a plan; returns the ground action ids in order and the counters.
pub fn search(task: &Task, options: &PlanOptions) -> Result<(Vec<u32>, SearchStats), PlanError> {
    let (mut sp, root) = Space::new(task, options);
    if task.goal_unreachable {
        return Err(sp.unsolvable());
    }
    if is_goal(task, sp.reg.state(root)) {
        return Ok(sp.plan_to(root));
    }
    match options.strategy {
        Strategy::Greedy => greedy(sp, root, options.preferred_operators),
        Strategy::Optimal => astar(sp, root),
        Strategy::BreadthFirst => breadth_first(sp, root),
    }
}

type Entry = Reverse<(u32, u64, u32, u32)>;

fn greedy(
    mut sp: Space<'_>,
    root: u32,
    use_preferred: bool,
) -> Result<(Vec<u32>, SearchStats), PlanError> {
    let task = sp.task;
    let mut h = Relaxation::new(task);
    let succ = Successors::new(task);
    let mut preferred = Vec::new();
    let mut is_pref = vec![false; task.actions.len()];
    let mut applicable = Vec::new();
    let mut regular: BinaryHeap<Entry> = BinaryHeap::new();
    let mut pref_open: BinaryHeap<Entry> = BinaryHeap::new();
    let mut seq = 0u64;
    let mut buf = Vec::new();
    let mut best = u32::MAX;
    let mut boost = 0u32;
    let mut turn = false;
    let mut node = root;

    loop {
        // `node` is new and not a goal: evaluate, then expand it.
        let state = sp.reg.state(node).to_vec();
        sp.stats.evaluated += 1;
        match h.evaluate(&state, true, &mut preferred) {
            None => sp.stats.dead_ends += 1,
            Some(est) => {
                sp.expand_check()?;
                if est.h_ff < best {
                    best = est.h_ff;
                    // Progress: trust the preferred operators for a while (Fast Downward's
                    // boost of 1000).
                    if use_preferred {
                        boost += 1000;
                    }
                }
                for &a in &preferred {
                    is_pref[a as usize] = true;
                }
                succ.applicable(task, &state, &mut applicable);
                for &a in &applicable {
                    seq += 1;
                    regular.push(Reverse((est.h_ff, seq, node, a)));
                    if use_preferred && is_pref[a as usize] {
                        pref_open.push(Reverse((est.h_ff, seq, node, a)));
                    }
                }
                for &a in &preferred {
                    is_pref[a as usize] = false;
                }
            }
        }
        // Pop the next new state.
        loop {
            let entry = if boost > 0 && !pref_open.is_empty() {
                boost -= 1;
                pref_open.pop()
            } else {
                turn = !turn;
                if turn && !pref_open.is_empty() {
                    pref_open.pop()
                } else {
                    regular.pop().or_else(|| pref_open.pop())
                }
            };
            let Some(Reverse((_, _, parent, a))) = entry else {
                return Err(sp.unsolvable());
            };
            apply(task, sp.reg.state(parent), a, &mut buf);
            let g = sp.nodes[parent as usize].g + 1;
            let (id, new) = sp.register(&buf, parent, a, g);
            if !new {
                continue;
            }
            if is_goal(task, &buf) {
                return Ok(sp.plan_to(id));
            }
            node = id;
            break;
        }
    }
}

fn astar(mut sp: Space<'_>, root: u32) -> Result<(Vec<u32>, SearchStats), PlanError> {
    let task = sp.task;
    let mut h = Relaxation::new(task);
    let succ = Successors::new(task);
    let mut scratch = Vec::new();
    let mut applicable = Vec::new();
    let mut buf = Vec::new();
    // Per state id: cached h_max (u32::MAX: dead end) and whether it was expanded.
    let mut hval: Vec<u32> = Vec::new();
    let mut closed: Vec<bool> = Vec::new();
    let mut open: BinaryHeap<Reverse<(u32, u32, u64, u32)>> = BinaryHeap::new();
    let mut seq = 0u64;

    sp.stats.evaluated += 1;
    let Some(e) = h.evaluate(sp.reg.state(root), false, &mut scratch) else {
        return Err(sp.unsolvable());
    };
    hval.push(e.h_max);
    closed.push(false);
    open.push(Reverse((e.h_max, e.h_max, 0, root)));
    while let Some(Reverse((f, hv, _, id))) = open.pop() {
        let g = sp.nodes[id as usize].g;
        if closed[id as usize] || g + hv != f {
            continue; // Expanded already, or a stale entry superseded by a cheaper path.
        }
        closed[id as usize] = true;
        let state = sp.reg.state(id).to_vec();
        if is_goal(task, &state) {
            return Ok(sp.plan_to(id));
        }
        sp.expand_check()?;
        succ.applicable(task, &state, &mut applicable);
        for &a in &applicable {
            apply(task, &state, a, &mut buf);
            let (cid, new) = sp.register(&buf, id, a, g + 1);
            let c = cid as usize;
            if new {
                sp.stats.evaluated += 1;
                let hv = match h.evaluate(&buf, false, &mut scratch) {
                    Some(e) => e.h_max,
                    None => {
                        sp.stats.dead_ends += 1;
                        u32::MAX
                    }
                };
                hval.push(hv);
                closed.push(false);
            } else if closed[c] || sp.nodes[c].g <= g + 1 {
                continue;
            } else {
                sp.nodes[c] = Node {
                    parent: id,
                    action: a,
                    g: g + 1,
                };
            }
            if hval[c] != u32::MAX {
                seq += 1;
                open.push(Reverse((g + 1 + hval[c], hval[c], seq, cid)));
            }
        }
    }
    Err(sp.unsolvable())
}

fn breadth_first(mut sp: Space<'_>, root: u32) -> Result<(Vec<u32>, SearchStats), PlanError> {
    let task = sp.task;
    let mut scratch = Vec::new();
    let mut h = Relaxation::new(task);
    sp.stats.evaluated += 1;
    if h.evaluate(sp.reg.state(root), false, &mut scratch)
        .is_none()
    {
        return Err(sp.unsolvable());
    }
    let succ = Successors::new(task);
    let mut applicable = Vec::new();
    let mut buf = Vec::new();
    let mut queue = VecDeque::from([root]);
    while let Some(id) = queue.pop_front() {
        sp.expand_check()?;
        let state = sp.reg.state(id).to_vec();
        let g = sp.nodes[id as usize].g;
        succ.applicable(task, &state, &mut applicable);
        for &a in &applicable {
            apply(task, &state, a, &mut buf);
            let (cid, new) = sp.register(&buf, id, a, g + 1);
            if new {
                if is_goal(task, &buf) {
                    return Ok(sp.plan_to(cid));
                }
                queue.push_back(cid);
            }
        }
    }
    Err(sp.unsolvable())
}
