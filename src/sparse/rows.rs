//! Matrices put together row by row from other matrices: how the boundary stage turns an
//! operator into a system (equation rows, boundary-condition rows, identity rows).

use std::sync::Arc;

use rayon::prelude::*;

use super::matrix::split_rows_mut;
use super::{CsrMatrix, Pattern};
use crate::error::SphError;
use crate::memory::{try_filled, try_vec};

/// Where the rows of a [`RowBlock`] come from.
#[derive(Clone, Copy, Debug)]
pub enum RowSource<'a> {
    /// Row `rows[k]` is the unit row `e_{rows[k]}` (a row `u_i = g_i`).
    Identity,
    /// Row `rows[k]` is row `k` of the matrix, which has one row per listed row.
    Listed(&'a CsrMatrix),
    /// Row `rows[k]` is row `rows[k]` of the matrix (kept where it is).
    InPlace(&'a CsrMatrix),
}

/// Output rows `rows` and where they come from.
#[derive(Clone, Copy, Debug)]
pub struct RowBlock<'a> {
    pub rows: &'a [usize],
    pub source: RowSource<'a>,
}

/// The `nrows x ncols` matrix whose every row comes from exactly one of `blocks`.
///
/// ```
/// use sphkit::sparse::{stack_rows, CsrMatrix, RowBlock, RowSource};
/// // A 3x3 operator whose first and last rows become Dirichlet rows u_i = g_i.
/// let l = CsrMatrix::from_unsorted(3, vec![0, 2, 5, 7], vec![0, 1, 0, 1, 2, 1, 2], vec![-2.0, 1.0, 1.0, -2.0, 1.0, 1.0, -2.0]).unwrap();
/// let a = stack_rows(3, 3, &[
///     RowBlock { rows: &[1], source: RowSource::InPlace(&l) },
///     RowBlock { rows: &[0, 2], source: RowSource::Identity },
/// ]).unwrap();
/// assert_eq!(a.row(0), (&[0usize][..], &[1.0][..]));
/// assert_eq!(a.row(1), l.row(1));
/// ```
///
/// Errors (`InvalidArgument`, argument `rows`): a row out of range, a row given by two blocks
/// or by none, an identity row outside the columns; (argument `source`) a block matrix with
/// the wrong number of rows or columns; `OutOfMemory`.
pub fn stack_rows(nrows: usize, ncols: usize, blocks: &[RowBlock<'_>]) -> Result<CsrMatrix, SphError> {
    const UNSET: (u32, usize) = (u32::MAX, usize::MAX);
    let mut origin = try_filled(nrows, UNSET, "the row map")?;
    for (b, block) in blocks.iter().enumerate() {
        match block.source {
            RowSource::Identity => {}
            RowSource::Listed(m) | RowSource::InPlace(m) => {
                let want = if matches!(block.source, RowSource::Listed(_)) { block.rows.len() } else { nrows };
                if m.nrows() != want || m.ncols() != ncols {
                    return Err(SphError::invalid(
                        "source",
                        format!("block {b} is {} x {}, expected {want} x {ncols}", m.nrows(), m.ncols()),
                    ));
                }
            }
        }
        for (k, &r) in block.rows.iter().enumerate() {
            if r >= nrows {
                return Err(SphError::invalid("rows", format!("row {r} is out of range for {nrows} rows")));
            }
            if matches!(block.source, RowSource::Identity) && r >= ncols {
                return Err(SphError::invalid("rows", format!("identity row {r} is outside the {ncols} columns")));
            }
            if origin[r] != UNSET {
                return Err(SphError::invalid("rows", format!("row {r} is given twice")));
            }
            origin[r] = (b as u32, k);
        }
    }
    if let Some(r) = origin.iter().position(|&o| o == UNSET) {
        return Err(SphError::invalid("rows", format!("row {r} is given by no block")));
    }
    // The source row of each output row: (matrix, row) or None for an identity row.
    let source = |r: usize| -> Option<(&CsrMatrix, usize)> {
        let (b, k) = origin[r];
        let block = &blocks[b as usize];
        match block.source {
            RowSource::Identity => None,
            RowSource::Listed(m) => Some((m, k)),
            RowSource::InPlace(m) => Some((m, r)),
        }
    };
    let mut indptr = try_vec(nrows + 1, "a row pointer")?;
    indptr.push(0);
    let mut total = 0;
    for r in 0..nrows {
        total += source(r).map_or(1, |(m, i)| m.pattern().span(i).len());
        indptr.push(total);
    }
    let mut indices = try_filled(total, 0usize, "column indices")?;
    let mut data = try_filled(total, 0.0, "matrix values")?;
    let index_rows = split_rows_mut(&mut indices, &indptr, 1);
    split_rows_mut(&mut data, &indptr, 1).into_par_iter().zip(index_rows).enumerate().with_min_len(1024).for_each(
        |(r, (vals, cols))| match source(r) {
            None => {
                cols[0] = r;
                vals[0] = 1.0;
            }
            Some((m, i)) => {
                let (c, v) = m.row(i);
                cols.copy_from_slice(c);
                vals.copy_from_slice(v);
            }
        },
    );
    CsrMatrix::new(Arc::new(Pattern::from_canonical(ncols, indptr, indices)), data)
}

impl CsrMatrix {
    /// This (square) matrix with the rows `rows` replaced as `source` says ([`RowSource::Identity`]
    /// for Dirichlet rows, [`RowSource::Listed`] for rows of another operator).
    ///
    /// Errors as [`stack_rows`].
    pub fn with_rows(&self, rows: &[usize], source: RowSource<'_>) -> Result<CsrMatrix, SphError> {
        let mut replaced = try_filled(self.nrows(), false, "a row mask")?;
        for &r in rows {
            if let Some(slot) = replaced.get_mut(r) {
                *slot = true;
            }
        }
        let kept: Vec<usize> = (0..self.nrows()).filter(|&r| !replaced[r]).collect();
        stack_rows(
            self.nrows(),
            self.ncols(),
            &[RowBlock { rows: &kept, source: RowSource::InPlace(self) }, RowBlock { rows, source }],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tridiagonal(n: usize) -> CsrMatrix {
        let (mut ptr, mut idx, mut val) = (vec![0], vec![], vec![]);
        for i in 0..n {
            for j in i.saturating_sub(1)..(i + 2).min(n) {
                idx.push(j);
                val.push(if i == j { -2.0 } else { 1.0 });
            }
            ptr.push(idx.len());
        }
        CsrMatrix::from_unsorted(n, ptr, idx, val).unwrap()
    }

    #[test]
    fn rows_come_from_their_blocks() {
        let l = tridiagonal(4);
        let neumann = CsrMatrix::from_unsorted(4, vec![0, 2], vec![2, 3], vec![-1.0, 1.0]).unwrap();
        let a = stack_rows(
            4,
            4,
            &[
                RowBlock { rows: &[1, 2], source: RowSource::InPlace(&l) },
                RowBlock { rows: &[3], source: RowSource::Listed(&neumann) },
                RowBlock { rows: &[0], source: RowSource::Identity },
            ],
        )
        .unwrap();
        assert_eq!(a.row(0), (&[0usize][..], &[1.0][..]));
        assert_eq!(a.row(2), l.row(2));
        assert_eq!(a.row(3), neumann.row(0));
        assert_eq!(l.with_rows(&[0, 3], RowSource::Identity).unwrap().row(3), (&[3usize][..], &[1.0][..]));
    }

    #[test]
    fn every_row_exactly_once() {
        let l = tridiagonal(3);
        let twice = [
            RowBlock { rows: &[0, 1, 2], source: RowSource::InPlace(&l) },
            RowBlock { rows: &[1], source: RowSource::Identity },
        ];
        assert!(stack_rows(3, 3, &twice).unwrap_err().to_string().contains("row 1 is given twice"));
        let missing = [RowBlock { rows: &[0, 2], source: RowSource::InPlace(&l) }];
        assert!(stack_rows(3, 3, &missing).unwrap_err().to_string().contains("row 1 is given by no block"));
        let wrong = [RowBlock { rows: &[0, 1, 2], source: RowSource::Listed(&CsrMatrix::identity(2)) }];
        assert!(stack_rows(3, 3, &wrong).is_err());
        assert!(stack_rows(3, 3, &[RowBlock { rows: &[3], source: RowSource::Identity }]).is_err());
    }
}
