//! Delete-relaxation heuristics: h_max and h_FF over one relaxed planning graph.
//!
//! **Negative preconditions and goals** are compiled into positive "not-" facts rather than
//! ignored: every fact `f` that occurs negated somewhere gets a complement fact `¬f`, true
//! in a state exactly when `f` is false, added by every action that deletes `f`. The
//! compiled task has the same plans as the original, so its delete relaxation is still a
//! relaxation: h_max stays admissible, a goal unreachable in it proves a dead end, and h_FF
//! sees the work needed to make a fact false (ignoring negations would make every state
//! whose only unmet goals are negative look like a goal state).
//!
//! The graph is built by a breadth-first sweep with per-action counters of unreached
//! preconditions (unit costs make the FIFO order the level order), which gives each fact its
//! level (h_max) and its first achiever; h_FF counts the distinct achievers met when tracing
//! the goals back through first achievers (Hoffmann & Nebel's relaxed plan extraction).
//! The relaxed plan's actions applicable in the state are the *preferred operators*.

use crate::ground::Task;

const INF: u32 = u32::MAX;

/// A compressed list of lists (CSR layout): faster to scan than `Vec<Vec<u32>>`.
#[derive(Debug, Clone, Default)]
struct Csr {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Csr {
    fn from_lists(lists: impl Iterator<Item = Vec<u32>>) -> Self {
        let mut c = Csr {
            start: vec![0],
            items: Vec::new(),
        };
        for l in lists {
            c.items.extend(l);
            c.start.push(c.items.len() as u32);
        }
        c
    }

    #[inline]
    fn get(&self, i: usize) -> &[u32] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// Heuristic values of one state (`None` from [`Relaxation::evaluate`] is a dead end).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// The number of actions in the extracted relaxed plan (inadmissible, informative).
    pub h_ff: u32,
    /// The relaxed-graph level of the deepest goal (admissible and consistent).
    pub h_max: u32,
}

/// The relaxed task and scratch space for evaluating states quickly.
#[derive(Debug, Clone)]
pub struct Relaxation {
    n_facts: usize,
    /// (fact, its complement's relaxed id) for every fact that occurs negated.
    complements: Vec<(u32, u32)>,
    pre: Csr,
    add: Csr,
    pre_of: Csr,
    pre_count: Vec<u32>,
    no_pre: Vec<u32>,
    goal: Vec<u32>,
    is_goal: Vec<bool>,
    // Scratch, reused across evaluations.
    level: Vec<u32>,
    supporter: Vec<u32>,
    counter: Vec<u32>,
    action_level: Vec<u32>,
    queue: Vec<u32>,
    fact_mark: Vec<u32>,
    action_mark: Vec<u32>,
    epoch: u32,
    stack: Vec<u32>,
}

#[inline]
pub(crate) fn bit(state: &[u64], f: u32) -> bool {
    state[(f >> 6) as usize] >> (f & 63) & 1 == 1
}

impl Relaxation {
    /// Prepares the relaxation of a task (its actions indexed by precondition).
    pub fn new(task: &Task) -> Self {
        let n = task.facts.len();
        let mut comp = vec![INF; n];
        let mut complements = Vec::new();
        let mut next = n as u32;
        let negated = task
            .actions
            .iter()
            .flat_map(|a| a.pre_neg.iter())
            .chain(&task.goal_neg);
        for &f in negated {
            if comp[f as usize] == INF {
                comp[f as usize] = next;
                complements.push((f, next));
                next += 1;
            }
        }
        complements.sort_unstable();
        let nr = next as usize;
        let pre = Csr::from_lists(task.actions.iter().map(|a| {
            let mut p = a.pre_pos.clone();
            p.extend(a.pre_neg.iter().map(|&f| comp[f as usize]));
            p
        }));
        let add = Csr::from_lists(task.actions.iter().map(|a| {
            let mut e = a.add.clone();
            e.extend(
                a.del
                    .iter()
                    .map(|&f| comp[f as usize])
                    .filter(|&c| c != INF),
            );
            e
        }));
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nr];
        let mut no_pre = Vec::new();
        let mut pre_count = Vec::with_capacity(task.actions.len());
        for a in 0..task.actions.len() {
            let p = pre.get(a);
            pre_count.push(p.len() as u32);
            if p.is_empty() {
                no_pre.push(a as u32);
            }
            for &f in p {
                lists[f as usize].push(a as u32);
            }
        }
        let pre_of = Csr::from_lists(lists.into_iter());
        let mut goal = task.goal_pos.clone();
        goal.extend(task.goal_neg.iter().map(|&f| comp[f as usize]));
        let mut is_goal = vec![false; nr];
        for &g in &goal {
            is_goal[g as usize] = true;
        }
        let na = task.actions.len();
        Relaxation {
            n_facts: n,
            complements,
            pre,
            add,
            pre_of,
            pre_count,
            no_pre,
            goal,
            is_goal,
            level: vec![INF; nr],
            supporter: vec![INF; nr],
            counter: vec![0; na],
            action_level: vec![INF; na],
            queue: Vec::with_capacity(nr),
            fact_mark: vec![0; nr],
            action_mark: vec![0; na],
            epoch: 0,
            stack: Vec::new(),
        }
    }

    #[inline]
    fn reach(&mut self, g: u32, lvl: u32, by: u32, goals_left: &mut usize) {
        if self.level[g as usize] == INF {
            self.level[g as usize] = lvl;
            self.supporter[g as usize] = by;
            self.queue.push(g);
            if self.is_goal[g as usize] {
                *goals_left -= 1;
            }
        }
    }

    fn enable(&mut self, a: u32, lvl: u32, goals_left: &mut usize) {
        self.action_level[a as usize] = lvl;
        let (s, e) = (
            self.add.start[a as usize] as usize,
            self.add.start[a as usize + 1] as usize,
        );
        for i in s..e {
            let g = self.add.items[i];
            self.reach(g, lvl + 1, a, goals_left);
        }
    }

    /// Evaluates `state` (a bit set over the task's facts). With `ff` false only h_max is
    /// computed (`h_ff` is then 0) and `preferred` is left empty; otherwise `preferred`
    /// receives the relaxed plan's actions applicable in `state`, sorted.
    pub fn evaluate(
        &mut self,
        state: &[u64],
        ff: bool,
        preferred: &mut Vec<u32>,
    ) -> Option<Estimate> {
        preferred.clear();
        self.level.fill(INF);
        self.counter.copy_from_slice(&self.pre_count);
        self.queue.clear();
        let mut goals_left = self.goal.len();
        for (w, &word) in state.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let f = (w * 64) as u32 + bits.trailing_zeros();
                bits &= bits - 1;
                if (f as usize) < self.n_facts {
                    self.reach(f, 0, INF, &mut goals_left);
                }
            }
        }
        for i in 0..self.complements.len() {
            let (f, c) = self.complements[i];
            if !bit(state, f) {
                self.reach(c, 0, INF, &mut goals_left);
            }
        }
        for i in 0..self.no_pre.len() {
            let a = self.no_pre[i];
            self.enable(a, 0, &mut goals_left);
        }
        let mut head = 0;
        while goals_left > 0 && head < self.queue.len() {
            let f = self.queue[head] as usize;
            head += 1;
            let lf = self.level[f];
            let (s, e) = (
                self.pre_of.start[f] as usize,
                self.pre_of.start[f + 1] as usize,
            );
            for i in s..e {
                let a = self.pre_of.items[i];
                let c = &mut self.counter[a as usize];
                *c -= 1;
                if *c == 0 {
                    self.enable(a, lf, &mut goals_left);
                }
            }
        }
        if goals_left > 0 {
            return None;
        }
        let h_max = self
            .goal
            .iter()
            .map(|&g| self.level[g as usize])
            .max()
            .unwrap_or(0);
        if !ff {
            return Some(Estimate { h_ff: 0, h_max });
        }

        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.fact_mark.fill(0);
            self.action_mark.fill(0);
            self.epoch = 1;
        }
        let epoch = self.epoch;
        self.stack.clear();
        self.stack.extend_from_slice(&self.goal);
        let mut h_ff = 0;
        while let Some(g) = self.stack.pop() {
            let g = g as usize;
            if self.fact_mark[g] == epoch {
                continue;
            }
            self.fact_mark[g] = epoch;
            if self.level[g] == 0 {
                continue;
            }
            let a = self.supporter[g] as usize;
            if self.action_mark[a] == epoch {
                continue;
            }
            self.action_mark[a] = epoch;
            h_ff += 1;
            if self.action_level[a] == 0 {
                preferred.push(a as u32);
            }
            for &p in self.pre.get(a) {
                if self.level[p as usize] > 0 && self.fact_mark[p as usize] != epoch {
                    self.stack.push(p);
                }
            }
        }
        preferred.sort_unstable();
        Some(Estimate { h_ff, h_max })
    }
}
