//! Minimum-cost assignment of a rectangular cost matrix: scipy's `linear_sum_assignment`
//! (Crouse's shortest augmenting path, `scipy/optimize/rectangular_lsap`), which the
//! reference tracker calls through `linear_assignment`.
//!
//! The `lsap` crate ports the same algorithm, and this module matched it output for output
//! before replacing it (the differential test below still runs both). It is hand-written
//! because the tracker solves up to three assignments per frame and `lsap::solve` allocates
//! nine vectors per call and checks every index of its inner loop: at 50 objects that was a
//! fifth of `grasp track`'s instructions. Here the buffers live in a [`LapWorkspace`] reused
//! from frame to frame, and the inner loop walks row slices. Every floating-point operation is
//! the reference's, in the reference's order, so the assignment is the same, ties included.

/// Reusable buffers of the assignment solver ([`linear_assignment`](super::linear_assignment)).
///
/// The per-column state is kept as separate arrays (`v`, `shortestPathCosts`, `path`,
/// `row4col`) so that the first scan of each row, which visits every column in order and
/// ends most searches, vectorizes.
#[derive(Debug, Clone, Default)]
pub struct LapWorkspace {
    transposed: Vec<f64>,
    u: Vec<f64>,
    /// The columns' dual variables (`v`).
    v: Vec<f64>,
    /// `shortestPathCosts`.
    shortest: Vec<f64>,
    /// The row before each column on the current path (`path`).
    path: Vec<usize>,
    /// The row assigned to each column (`row4col`), or [`NONE`].
    row4col: Vec<usize>,
    col4row: Vec<usize>,
    /// The rows and the columns the current search reached (the reference's `SR` and `SC`
    /// as lists: each is reached once, and usually only one of each is).
    rows_seen: Vec<usize>,
    cols_seen: Vec<usize>,
    remaining: Vec<usize>,
    order: Vec<usize>,
}

/// The marker for "none" (the reference's `-1`).
const NONE: usize = usize::MAX;

/// Assigns rows to columns of the row-major `nr x nc` `cost` at minimum total cost, writing
/// `(row, col)` pairs in increasing row order to `out` (cleared first); `min(nr, nc)` pairs.
///
/// Returns false, with `out` empty, for a matrix with a NaN or infinite entry (scipy raises on
/// those) or an infeasible one.
pub fn solve(
    nr: usize,
    nc: usize,
    cost: &[f64],
    ws: &mut LapWorkspace,
    out: &mut Vec<(usize, usize)>,
) -> bool {
    out.clear();
    if nr == 0 || nc == 0 {
        return true;
    }
    let cost = &cost[..nr * nc];
    if !all_finite(cost) {
        return false;
    }
    // A tall matrix is solved transposed, as the reference does.
    if nc < nr {
        let mut t = std::mem::take(&mut ws.transposed);
        t.clear();
        t.resize(nr * nc, 0.0);
        for i in 0..nr {
            for j in 0..nc {
                t[j * nr + i] = cost[i * nc + j];
            }
        }
        let ok = solve_wide(nc, nr, &t, true, ws, out);
        ws.transposed = t;
        ok
    } else {
        solve_wide(nr, nc, cost, false, ws, out)
    }
}

/// Whether no entry is NaN or infinite: `x * 0` is 0 for a finite `x` and NaN otherwise,
/// summed in four independent lanes so that the check vectorises (the early-exit scan was a
/// tenth of the solver's time).
fn all_finite(cost: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = cost.chunks_exact(4);
    let rest = chunks.remainder();
    for ch in chunks {
        for k in 0..4 {
            acc[k] += ch[k] * 0.0;
        }
    }
    acc.iter().all(|&a| a == 0.0) && rest.iter().all(|c| c.is_finite())
}

/// [`solve`] for `nr <= nc`; `transposed` says the rows are the caller's columns.
fn solve_wide(
    nr: usize,
    nc: usize,
    cost: &[f64],
    transposed: bool,
    ws: &mut LapWorkspace,
    out: &mut Vec<(usize, usize)>,
) -> bool {
    ws.u.clear();
    ws.u.resize(nr, 0.0);
    ws.v.clear();
    ws.v.resize(nc, 0.0);
    ws.shortest.clear();
    ws.shortest.resize(nc, f64::INFINITY);
    ws.path.clear();
    ws.path.resize(nc, NONE);
    ws.row4col.clear();
    ws.row4col.resize(nc, NONE);
    ws.col4row.clear();
    ws.col4row.resize(nr, NONE);
    ws.remaining.resize(nc, NONE);

    for cur_row in 0..nr {
        let Some((sink, min_val)) = augmenting_path(nc, cost, ws, cur_row) else {
            return false;
        };
        // Dual variables (each reached row and column once, so their order is free).
        ws.u[cur_row] += min_val;
        for &i in &ws.rows_seen {
            if i != cur_row {
                ws.u[i] += min_val - ws.shortest[ws.col4row[i]];
            }
        }
        for &j in &ws.cols_seen {
            ws.v[j] -= min_val - ws.shortest[j];
        }
        // Augment the previous solution along the path.
        let mut j = sink;
        loop {
            let i = ws.path[j];
            ws.row4col[j] = i;
            std::mem::swap(&mut ws.col4row[i], &mut j);
            if i == cur_row {
                break;
            }
        }
    }

    if transposed {
        // Rows of the solved matrix are the caller's columns: order the pairs by the
        // caller's row (a stable sort, as the reference's argsort).
        ws.order.clear();
        ws.order.extend(0..nr);
        let col4row = &ws.col4row;
        ws.order.sort_by_key(|&c| col4row[c]);
        out.extend(ws.order.iter().map(|&c| (col4row[c], c)));
    } else {
        out.extend(ws.col4row.iter().enumerate().map(|(r, &c)| (r, c)));
    }
    true
}

/// One shortest augmenting path from `i`: the sink column and the path's cost, or `None` when
/// the matrix is infeasible.
fn augmenting_path(
    nc: usize,
    cost: &[f64],
    ws: &mut LapWorkspace,
    mut i: usize,
) -> Option<(usize, f64)> {
    ws.rows_seen.clear();
    ws.cols_seen.clear();
    let u = &ws.u[..];
    let (v, shortest, path, row4col) = (
        &ws.v[..nc],
        &mut ws.shortest[..nc],
        &mut ws.path[..nc],
        &ws.row4col[..nc],
    );

    // The first scan: every column is unreached, with `shortestPathCosts` at infinity, so
    // each takes `r` when `r < inf` and `i` as its path (a column left at infinity is never
    // a path's end, so its path does not matter). The reference visits `remaining`, every
    // column in reverse (so that a constant matrix is solved by the identity, scipy
    // #11602), keeping the first strict minimum and then any later equal one that is
    // unassigned. That is: among the columns at the minimum, the lowest unassigned one, or
    // else the highest one. The three passes below (costs, minimum, column) compute that
    // and vectorize; most rows find their sink here.
    ws.rows_seen.push(i);
    let lowest = super::simd::first_scan(&cost[i * nc..(i + 1) * nc], u[i], v, shortest);
    path.fill(i);
    if lowest.is_infinite() {
        return None;
    }
    let mut first = NONE;
    for (j, (&s, &r)) in shortest.iter().zip(row4col).enumerate() {
        if s == lowest {
            first = j;
            if r == NONE {
                break;
            }
        }
    }
    // The reference's minimum is that column's value (the same number, up to the sign of
    // a zero).
    let mut min_val = shortest[first];
    ws.cols_seen.push(first);
    if row4col[first] == NONE {
        return Some((first, min_val));
    }
    i = row4col[first];
    // The general search, over the columns not yet reached, in the reference's order: the
    // reversed list with the reached column swapped out for the last one.
    ws.remaining.clear();
    ws.remaining.extend((0..nc).rev());
    let mut num_remaining = nc - 1;
    ws.remaining[nc - 1 - first] = ws.remaining[num_remaining];

    loop {
        let mut index = NONE;
        let mut lowest = f64::INFINITY;
        ws.rows_seen.push(i);
        let row = &cost[i * nc..(i + 1) * nc];
        let ui = u[i];
        for (it, &j) in ws.remaining[..num_remaining].iter().enumerate() {
            let r = min_val + row[j] - ui - v[j];
            if r < shortest[j] {
                path[j] = i;
                shortest[j] = r;
            }
            // Among equal minima, a column that ends the path (a new sink) is preferred.
            if shortest[j] < lowest || (shortest[j] == lowest && row4col[j] == NONE) {
                lowest = shortest[j];
                index = it;
            }
        }
        min_val = lowest;
        if min_val.is_infinite() {
            return None;
        }
        let j = ws.remaining[index];
        ws.cols_seen.push(j);
        if row4col[j] == NONE {
            return Some((j, min_val));
        }
        i = row4col[j];
        num_remaining -= 1;
        ws.remaining[index] = ws.remaining[num_remaining];
    }
}

/// The first scan's path costs `0 + c_ij - u_i - v_j` (left at infinity unless lower, as
/// the reference's `if r < shortestPathCosts[j]`), written to `shortest`, and their minimum.
/// In four lanes, so that it vectorizes (with AVX2, four columns per step); the solver calls
/// it through [`super::simd::first_scan`].
#[inline(always)]
pub(super) fn first_scan(row: &[f64], ui: f64, v: &[f64], shortest: &mut [f64]) -> f64 {
    let n = shortest.len();
    let (row, v) = (&row[..n], &v[..n]);
    #[inline(always)]
    fn cost(cij: f64, ui: f64, vj: f64) -> f64 {
        let r = 0.0 + cij - ui - vj;
        if r < f64::INFINITY {
            r
        } else {
            f64::INFINITY
        }
    }
    let min = |m: f64, x: f64| if x < m { x } else { m };
    let mut acc = [f64::INFINITY; 4];
    let mut s4 = shortest.chunks_exact_mut(4);
    let mut r4 = row.chunks_exact(4);
    let mut v4 = v.chunks_exact(4);
    for ((s, r), vv) in (&mut s4).zip(&mut r4).zip(&mut v4) {
        for k in 0..4 {
            s[k] = cost(r[k], ui, vv[k]);
            acc[k] = min(acc[k], s[k]);
        }
    }
    let mut m = acc.into_iter().fold(f64::INFINITY, min);
    for ((s, &r), &vj) in s4
        .into_remainder()
        .iter_mut()
        .zip(r4.remainder())
        .zip(v4.remainder())
    {
        *s = cost(r, ui, vj);
        m = min(m, *s);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same assignment as the `lsap` crate (a port of the same scipy code) on random
    /// matrices of every shape, with real-valued costs and with small integer costs full of
    /// ties, through one reused workspace.
    #[test]
    fn same_assignment_as_lsap() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut ws = LapWorkspace::default();
        let mut out = Vec::new();
        let mut checked = 0;
        for round in 0..3000 {
            let nr = (rnd() % 12) as usize + 1;
            let nc = (rnd() % 12) as usize + 1;
            let cost: Vec<f64> = (0..nr * nc)
                .map(|_| match round % 3 {
                    0 => -((rnd() % 1_000_000) as f64) / 1e6,
                    1 => (rnd() % 3) as f64,
                    _ => 1.0,
                })
                .collect();
            let (rows, cols) = lsap::solve(nr, nc, &cost, false).unwrap();
            let want: Vec<(usize, usize)> = rows.into_iter().zip(cols).collect();
            assert!(solve(nr, nc, &cost, &mut ws, &mut out));
            assert_eq!(out, want, "round {round}: {nr}x{nc} {cost:?}");
            checked += 1;
        }
        assert_eq!(checked, 3000);
    }

    #[test]
    fn all_finite_finds_any_non_finite_entry() {
        for n in 0..13 {
            let mut v = vec![1.5; n];
            assert!(all_finite(&v));
            for k in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    v[k] = bad;
                    assert!(!all_finite(&v), "{n} {k} {bad}");
                    v[k] = -1e308;
                }
            }
            assert!(all_finite(&v));
        }
    }

    #[test]
    fn non_finite_costs_give_no_pairs() {
        let mut ws = LapWorkspace::default();
        let mut out = vec![(9, 9)];
        assert!(!solve(1, 2, &[0.0, f64::NAN], &mut ws, &mut out));
        assert!(out.is_empty());
        assert!(!solve(2, 1, &[f64::NEG_INFINITY, 0.0], &mut ws, &mut out));
        assert!(solve(0, 3, &[], &mut ws, &mut out));
        assert!(out.is_empty());
    }

    /// The hand-checkable case: the diagonal is cheapest, and a constant matrix gives the
    /// identity (the reason `remaining` is filled in reverse).
    #[test]
    fn small_cases() {
        let mut ws = LapWorkspace::default();
        let mut out = Vec::new();
        assert!(solve(
            2,
            3,
            &[5.0, 1.0, 9.0, 1.0, 7.0, 8.0],
            &mut ws,
            &mut out
        ));
        assert_eq!(out, vec![(0, 1), (1, 0)]);
        assert!(solve(3, 3, &[1.0; 9], &mut ws, &mut out));
        assert_eq!(out, vec![(0, 0), (1, 1), (2, 2)]);
        // Tall: three rows, two columns; row 2 is left out.
        assert!(solve(
            3,
            2,
            &[0.0, 5.0, 5.0, 0.0, 1.0, 1.0],
            &mut ws,
            &mut out
        ));
        assert_eq!(out, vec![(0, 0), (1, 1)]);
    }
}
