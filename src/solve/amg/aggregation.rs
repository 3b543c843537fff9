//! Standard aggregation (Vaněk, Mandel & Brezina 1996; the three passes of pyamg's
//! `standard_aggregation`): particles are grouped with their strong neighbours into aggregates,
//! each of which becomes one unknown of the next coarser level.
//!
//! A connection `i - j` is strong when `|a_ij| >= theta max_(k != i) |a_ik|`: the classical
//! (Ruge-Stüben) measure on absolute values, pyamg's `classical_strength_of_connection` with
//! `norm="abs"`. It was chosen over pyamg's smoothed-aggregation default ("symmetric",
//! `|a_ij| >= theta sqrt(|a_ii a_jj|)`) on the corrected particle Laplacians, whose weights
//! spread over 20 to 300 neighbours: there the symmetric measure either keeps every entry
//! (theta = 0: aggregates of a whole stencil, 20-30 GMRES iterations) or none (theta >= 0.1
//! in 3D: no coarsening at all), while the classical one with its textbook theta = 0.25 keeps
//! the nearest ring and took 11-21 iterations on every case tried (docs/solve.md). A row with
//! no strong connection (a Dirichlet row) is isolated: it joins no aggregate and no aggregate
//! takes it, and the smoother alone treats it.

use rayon::prelude::*;

use crate::sparse::CsrRef;

/// An aggregate index per row, `None` for isolated rows, and the number of aggregates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Aggregates {
    pub of_row: Vec<Option<usize>>,
    pub count: usize,
}

/// The aggregates of `a`'s strength graph (`diag`: `a`'s diagonal).
pub(crate) fn aggregate(a: CsrRef<'_>, theta: f64) -> Aggregates {
    let n = a.nrows();
    let off_diagonal_max: Vec<f64> = (0..n)
        .into_par_iter()
        .with_min_len(4096)
        .map(|i| {
            let row = a.indptr[i]..a.indptr[i + 1];
            row.filter(|&p| a.indices[p] != i).map(|p| a.data[p].abs()).fold(0.0, f64::max)
        })
        .collect();
    let strong = |i: usize, p: usize| {
        let v = a.data[p].abs();
        a.indices[p] != i && v > 0.0 && v >= theta * off_diagonal_max[i]
    };
    let isolated: Vec<bool> = (0..n).map(|i| !(a.indptr[i]..a.indptr[i + 1]).any(|p| strong(i, p))).collect();
    let isolated = &isolated;
    let neighbours = |i: usize| {
        (a.indptr[i]..a.indptr[i + 1]).filter(move |&p| strong(i, p) && !isolated[a.indices[p]]).map(|p| a.indices[p])
    };
    const FREE: usize = usize::MAX;
    const ISOLATED: usize = usize::MAX - 1;
    // pass 1: a free row whose neighbours are all free seeds an aggregate with them
    let mut agg = vec![FREE; n];
    let mut count = 0;
    for i in 0..n {
        if agg[i] != FREE {
            continue;
        }
        if isolated[i] {
            agg[i] = ISOLATED;
            continue;
        }
        if neighbours(i).all(|j| agg[j] == FREE) {
            agg[i] = count;
            for j in neighbours(i) {
                agg[j] = count;
            }
            count += 1;
        }
    }
    // pass 2: a free row joins an aggregate of pass 1 among its neighbours (marked `tentative`
    // so that rows joined here do not pull in further rows)
    let first_pass = count;
    let mut joined = vec![FREE; n];
    for i in 0..n {
        if agg[i] == FREE {
            if let Some(j) = neighbours(i).find(|&j| agg[j] < first_pass) {
                joined[i] = agg[j];
            }
        }
    }
    for i in 0..n {
        if joined[i] != FREE {
            agg[i] = joined[i];
        }
    }
    // pass 3: what is left (a row whose neighbours were all taken by pass 2, or with only
    // isolated neighbours) seeds an aggregate with its free neighbours
    for i in 0..n {
        if agg[i] != FREE {
            continue;
        }
        agg[i] = count;
        for j in neighbours(i).collect::<Vec<_>>() {
            if agg[j] == FREE {
                agg[j] = count;
            }
        }
        count += 1;
    }
    let of_row = agg.into_iter().map(|g| (g != ISOLATED).then_some(g)).collect();
    Aggregates { of_row, count }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 1D Laplacian of order n with identity rows at both ends.
    fn laplacian_1d(n: usize) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
        for i in 0..n {
            if i == 0 || i == n - 1 {
                indices.push(i);
                data.push(1.0);
            } else {
                indices.extend([i - 1, i, i + 1]);
                data.extend([-1.0, 2.0, -1.0]);
            }
            indptr.push(indices.len());
        }
        (indptr, indices, data)
    }

    #[test]
    fn the_1d_laplacian_aggregates_in_threes_and_leaves_dirichlet_rows_out() {
        let (indptr, indices, data) = laplacian_1d(11);
        let a = CsrRef { ncols: 11, indptr: &indptr, indices: &indices, data: &data };
        let g = aggregate(a, 0.25);
        assert_eq!(g.of_row[0], None);
        assert_eq!(g.of_row[10], None);
        // rows 1..=9: seeds at 1 (takes 2), 3 (2..4? no: 2 is taken), ... every row has one
        assert!(g.of_row[1..10].iter().all(|a| a.is_some()));
        assert!(g.count >= 3 && g.count <= 5, "{}", g.count);
        for k in 0..g.count {
            let members: Vec<usize> = (0..11).filter(|&i| g.of_row[i] == Some(k)).collect();
            assert!(!members.is_empty());
            // an aggregate is a contiguous run in 1D
            assert_eq!(members.last().unwrap() - members[0] + 1, members.len());
        }
    }
}
