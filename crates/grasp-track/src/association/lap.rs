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
#[derive(Debug, Clone, Default)]
pub struct LapWorkspace {
    transposed: Vec<f64>,
    u: Vec<f64>,
    cols: Vec<Col>,
    col4row: Vec<usize>,
    /// The rows and the columns the current search reached (the reference's `SR` and `SC`
    /// as lists: each is reached once, and usually only one of each is).
    rows_seen: Vec<usize>,
    cols_seen: Vec<usize>,
    remaining: Vec<usize>,
    order: Vec<usize>,
}

/// What the search keeps per column, side by side, so that the inner loop touches one
/// record (one bounds check) per column instead of four vectors.
#[derive(Debug, Clone, Copy)]
struct Col {
    /// The column's dual variable (`v`).
    v: f64,
    /// `shortestPathCosts`.
    shortest: f64,
    /// The row before this column on the current path (`path`).
    path: usize,
    /// The row assigned to this column (`row4col`), or [`NONE`].
    row: usize,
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
    ws.cols.clear();
    ws.cols.resize(
        nc,
        Col {
            v: 0.0,
            shortest: f64::INFINITY,
            path: NONE,
            row: NONE,
        },
    );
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
                ws.u[i] += min_val - ws.cols[ws.col4row[i]].shortest;
            }
        }
        for &j in &ws.cols_seen {
            let c = &mut ws.cols[j];
            c.v -= min_val - c.shortest;
        }
        // Augment the previous solution along the path.
        let mut j = sink;
        loop {
            let i = ws.cols[j].path;
            ws.cols[j].row = i;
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

/// One column of a scan from row `i`: its path cost lowered to `r` when that is lower, then
/// whether it is the scan's new minimum (among equal minima, a column that ends the path, a
/// new sink, is preferred).
#[inline(always)]
fn relax(c: &mut Col, r: f64, i: usize, lowest: f64) -> bool {
    if r < c.shortest {
        c.path = i;
        c.shortest = r;
    }
    c.shortest < lowest || (c.shortest == lowest && c.row == NONE)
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
    for c in &mut ws.cols {
        c.shortest = f64::INFINITY;
    }
    let (u, cols) = (&ws.u[..], &mut ws.cols[..nc]);

    // The first scan: `remaining` would be every column, filled in reverse so that a
    // constant matrix is solved by the identity (scipy #11602), so the columns are walked
    // last to first directly. Most rows find their sink here.
    ws.rows_seen.push(i);
    let (min_val, first) = {
        let (mut lowest, mut index) = (f64::INFINITY, NONE);
        let row = &cost[i * nc..(i + 1) * nc];
        let ui = u[i];
        for (j, (c, &cij)) in cols.iter_mut().zip(row).enumerate().rev() {
            if relax(c, 0.0 + cij - ui - c.v, i, lowest) {
                lowest = c.shortest;
                index = j;
            }
        }
        (lowest, index)
    };
    if min_val.is_infinite() {
        return None;
    }
    ws.cols_seen.push(first);
    if cols[first].row == NONE {
        return Some((first, min_val));
    }
    i = cols[first].row;
    // The general search, over the columns not yet reached, in the reference's order: the
    // reversed list with the reached column swapped out for the last one.
    let mut min_val = min_val;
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
            let c = &mut cols[j];
            if relax(c, min_val + row[j] - ui - c.v, i, lowest) {
                lowest = c.shortest;
                index = it;
            }
        }
        min_val = lowest;
        if min_val.is_infinite() {
            return None;
        }
        let j = ws.remaining[index];
        ws.cols_seen.push(j);
        if cols[j].row == NONE {
            return Some((j, min_val));
        }
        i = cols[j].row;
        num_remaining -= 1;
        ws.remaining[index] = ws.remaining[num_remaining];
    }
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
