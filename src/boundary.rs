//! Ghost particles folded into the operator: the boundary stage for mirror images.
//!
//! An operator assembled on real particles plus ghosts (mirror images across walls) has one
//! column per ghost. Each ghost's value is an affine function of a real particle's value,
//! `u_g = sign_g u_source(g) + offset_g` (odd images `2 g - u` for a Dirichlet wall, even ones
//! `u + 2 s g` for a Neumann wall), so the ghost columns fold onto the real ones:
//! `A = L_real + L_ghost F` with `F[g, source(g)] = sign_g`, and the offsets move to the
//! right-hand side as `shift = L_ghost offset` (`A u = rhs - shift`). Boundary rows, the other
//! treatment, are row operations: [`crate::sparse::stack_rows`].

use std::sync::Arc;

use rayon::prelude::*;

use crate::error::SphError;
use crate::memory::{try_filled, try_vec};
use crate::sparse::{split_rows_mut, CsrMatrix, Pattern};

/// Ghost `g` (column `n + g` of the operator) has the value `sign[g] u[source[g]] + offset[g]`.
#[derive(Clone, Copy, Debug)]
pub struct Ghosts<'a> {
    pub source: &'a [usize],
    pub sign: &'a [f64],
    pub offset: &'a [f64],
}

/// The operator `l` (columns: `n` real particles, then one per ghost) with its ghost columns
/// folded onto the real ones, and the right-hand side shift.
///
/// Errors (`InvalidArgument`): `l` without exactly `n + ghosts` columns (argument `l`), ghost
/// arrays of different lengths, a source `>= n` or a non-finite sign or offset (argument
/// `ghosts`); `OutOfMemory`.
pub fn fold_ghosts(l: &CsrMatrix, n: usize, ghosts: &Ghosts) -> Result<(CsrMatrix, Vec<f64>), SphError> {
    let g = ghosts.source.len();
    if ghosts.sign.len() != g || ghosts.offset.len() != g {
        return Err(SphError::invalid("ghosts", "source, sign and offset must have one entry per ghost"));
    }
    if l.ncols() != n + g {
        return Err(SphError::invalid("l", format!("has {} columns for {n} particles and {g} ghosts", l.ncols())));
    }
    if let Some(k) = ghosts.source.iter().position(|&s| s >= n) {
        return Err(SphError::invalid("ghosts", format!("ghost {k} has source {}, out of range", ghosts.source[k])));
    }
    if !ghosts.sign.iter().chain(ghosts.offset).all(|v| v.is_finite()) {
        return Err(SphError::invalid("ghosts", "signs and offsets must be finite"));
    }
    let rows = l.nrows();
    let indptr = l.pattern().indptr();
    // Each row folded and merged into its own slots of `cols`/`vals` (at most its length), then
    // the rows compacted.
    let mut cols = try_filled(l.nnz(), 0usize, "folded columns")?;
    let mut vals = try_filled(l.nnz(), 0.0, "folded values")?;
    let mut shift = try_filled(rows, 0.0, "the right-hand side shift")?;
    let mut lens = try_filled(rows, 0usize, "row lengths")?;
    let col_rows = split_rows_mut(&mut cols, indptr, 1);
    split_rows_mut(&mut vals, indptr, 1)
        .into_par_iter()
        .zip(col_rows)
        .zip(shift.par_iter_mut().zip(lens.par_iter_mut()))
        .enumerate()
        .with_min_len(512)
        .for_each_init(Vec::new, |entries: &mut Vec<(usize, f64)>, (i, ((out_v, out_c), (shift_i, len)))| {
            let (c, v) = l.row(i);
            entries.clear();
            for (&j, &a) in c.iter().zip(v) {
                if j < n {
                    entries.push((j, a));
                } else {
                    let k = j - n;
                    entries.push((ghosts.source[k], a * ghosts.sign[k]));
                    *shift_i += a * ghosts.offset[k];
                }
            }
            entries.sort_by_key(|&(j, _)| j);
            let mut m = 0;
            for &(j, a) in entries.iter() {
                if m > 0 && out_c[m - 1] == j {
                    out_v[m - 1] += a;
                } else {
                    (out_c[m], out_v[m]) = (j, a);
                    m += 1;
                }
            }
            *len = m;
        });
    let mut new_ptr = try_vec(rows + 1, "a row pointer")?;
    new_ptr.push(0);
    let total: usize = lens.iter().sum();
    let mut new_idx = try_vec(total, "folded columns")?;
    let mut new_val = try_vec(total, "folded values")?;
    for i in 0..rows {
        let start = indptr[i];
        new_idx.extend_from_slice(&cols[start..start + lens[i]]);
        new_val.extend_from_slice(&vals[start..start + lens[i]]);
        new_ptr.push(new_idx.len());
    }
    let folded = CsrMatrix::new(Arc::new(Pattern::from_canonical(n, new_ptr, new_idx)), new_val)?;
    Ok((folded, shift))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ghost_columns_fold_onto_their_sources() {
        // 2 real particles, 2 ghosts: ghost 0 = -u0 + 1 (odd image), ghost 1 = u1 (even image)
        let l =
            CsrMatrix::from_unsorted(4, vec![0, 3, 6], vec![0, 1, 2, 0, 1, 3], vec![-2.0, 1.0, 1.0, 1.0, -2.0, 1.0])
                .unwrap();
        let ghosts = Ghosts { source: &[0, 1], sign: &[-1.0, 1.0], offset: &[1.0, 0.0] };
        let (a, shift) = fold_ghosts(&l, 2, &ghosts).unwrap();
        assert_eq!(a.row(0), (&[0usize, 1][..], &[-3.0, 1.0][..]));
        assert_eq!(a.row(1), (&[0usize, 1][..], &[1.0, -1.0][..]));
        assert_eq!(shift, vec![1.0, 0.0]);
        assert!(fold_ghosts(&l, 3, &ghosts).is_err());
        let bad = Ghosts { source: &[0, 2], ..ghosts };
        assert!(fold_ghosts(&l, 2, &bad).is_err());
    }
}
