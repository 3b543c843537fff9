//! [`Pattern`]: the structure of a compressed-sparse-row matrix, in canonical form.

use std::ops::Range;

use rayon::prelude::*;

use crate::error::SphError;
use crate::memory::try_vec;

/// Which columns each row of an `nrows x ncols` matrix stores: row `i` holds the columns
/// `indices[indptr[i]..indptr[i + 1]]`, strictly ascending (no duplicates), each `< ncols`.
///
/// This is scipy's canonical CSR form. A neighbour search returns one (row `i` lists the
/// neighbours of particle `i`), every operator assembled on it shares it (see
/// [`super::CsrMatrix`]), and the row operations of the boundary stage keep the form.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pattern {
    ncols: usize,
    indptr: Vec<usize>,
    indices: Vec<usize>,
}

impl Pattern {
    /// Checks that `indptr`/`indices` are a canonical pattern with `ncols` columns and wraps
    /// them (no copy).
    ///
    /// Errors (`InvalidArgument`): an empty `indptr` or one not starting at 0, decreasing, or not
    /// ending at `indices.len()` (argument `indptr`); a column `>= ncols` or a row whose columns
    /// are not strictly ascending (argument `indices`, naming the row).
    pub fn try_new(ncols: usize, indptr: Vec<usize>, indices: Vec<usize>) -> Result<Pattern, SphError> {
        check_indptr(&indptr, indices.len())?;
        let nrows = indptr.len() - 1;
        let bad_row = (0..nrows).into_par_iter().with_min_len(4096).find_first(|&i| {
            let row = &indices[indptr[i]..indptr[i + 1]];
            row.windows(2).any(|w| w[0] >= w[1]) || row.last().is_some_and(|&j| j >= ncols)
        });
        if let Some(i) = bad_row {
            let row = &indices[indptr[i]..indptr[i + 1]];
            let message = match row.iter().find(|&&j| j >= ncols) {
                Some(j) => format!("row {i} has column {j}, out of range for {ncols} columns"),
                None => format!("the columns of row {i} are not strictly ascending: {row:?}"),
            };
            return Err(SphError::invalid("indices", message));
        }
        Ok(Pattern { ncols, indptr, indices })
    }

    /// A pattern its producer built canonical (checked in debug builds only).
    pub(crate) fn from_canonical(ncols: usize, indptr: Vec<usize>, indices: Vec<usize>) -> Pattern {
        debug_assert!(Pattern::try_new(ncols, indptr.clone(), indices.clone()).is_ok());
        Pattern { ncols, indptr, indices }
    }

    /// The `n x n` identity's pattern.
    pub fn identity(n: usize) -> Pattern {
        Pattern { ncols: n, indptr: (0..=n).collect(), indices: (0..n).collect() }
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.indptr.len() - 1
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// Row pointers (`nrows + 1` entries, from 0 to `nnz`).
    pub fn indptr(&self) -> &[usize] {
        &self.indptr
    }

    /// The column of every stored entry, row after row.
    pub fn indices(&self) -> &[usize] {
        &self.indices
    }

    /// The positions of row `i`'s entries.
    #[inline]
    pub fn span(&self, i: usize) -> Range<usize> {
        self.indptr[i]..self.indptr[i + 1]
    }

    /// The columns of row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[usize] {
        &self.indices[self.span(i)]
    }

    /// Entries in the longest row.
    pub fn max_row_len(&self) -> usize {
        self.indptr.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0)
    }

    /// The row pointer and the columns, for callers that take the buffers over.
    pub fn into_parts(self) -> (Vec<usize>, Vec<usize>) {
        (self.indptr, self.indices)
    }

    /// The pattern of the rows `rows` (in that order, repeats allowed).
    ///
    /// Errors: `InvalidArgument` (argument `rows`) for a row out of range; `OutOfMemory`.
    pub fn select_rows(&self, rows: &[usize]) -> Result<Pattern, SphError> {
        let nrows = self.nrows();
        if let Some(&r) = rows.iter().find(|&&r| r >= nrows) {
            return Err(SphError::invalid("rows", format!("row {r} is out of range for {nrows} rows")));
        }
        let mut indptr = try_vec(rows.len() + 1, "a row pointer")?;
        indptr.push(0);
        let mut total = 0;
        indptr.extend(rows.iter().map(|&r| {
            total += self.indptr[r + 1] - self.indptr[r];
            total
        }));
        let mut indices = try_vec(total, "the selected rows' columns")?;
        for &r in rows {
            indices.extend_from_slice(self.row(r));
        }
        Ok(Pattern { ncols: self.ncols, indptr, indices })
    }
}

/// `indptr` starts at 0, never decreases and ends at `nnz`.
pub(crate) fn check_indptr(indptr: &[usize], nnz: usize) -> Result<(), SphError> {
    let Some(&last) = indptr.last() else {
        return Err(SphError::invalid("indptr", "must have at least one entry (nrows + 1)"));
    };
    if indptr[0] != 0 {
        return Err(SphError::invalid("indptr", format!("must start at 0, got {}", indptr[0])));
    }
    if let Some(i) = indptr.windows(2).position(|w| w[1] < w[0]) {
        return Err(SphError::invalid(
            "indptr",
            format!("must be non-decreasing, but indptr[{i}] > indptr[{}]", i + 1),
        ));
    }
    if last != nnz {
        return Err(SphError::invalid("indptr", format!("ends at {last}, but there are {nnz} stored entries")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_form_is_checked_and_rows_selected() {
        let p = Pattern::try_new(3, vec![0, 2, 3], vec![0, 2, 1]).unwrap();
        assert_eq!((p.nrows(), p.ncols(), p.nnz(), p.max_row_len()), (2, 3, 3, 2));
        assert_eq!(p.row(0), &[0, 2]);
        let s = p.select_rows(&[1, 1, 0]).unwrap();
        assert_eq!(s.into_parts(), (vec![0, 1, 2, 4], vec![1, 1, 0, 2]));
        assert!(p.select_rows(&[2]).is_err());
        for (indptr, indices) in [
            (vec![0, 2, 3], vec![2, 0, 1]), // unsorted row
            (vec![0, 2, 3], vec![0, 0, 1]), // duplicate
            (vec![0, 2, 3], vec![0, 3, 1]), // out of range
            (vec![1, 2, 3], vec![0, 1, 1]), // bad start
            (vec![0, 2, 1], vec![0, 1]),    // decreasing
            (vec![0, 1, 2], vec![0, 1, 2]), // wrong end
            (vec![], vec![]),
        ] {
            assert!(Pattern::try_new(3, indptr.clone(), indices.clone()).is_err(), "{indptr:?} {indices:?}");
        }
        assert_eq!(Pattern::identity(2).row(1), &[1]);
    }
}
