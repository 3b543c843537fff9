//! Bindings for the boundary stage: systems put together from rows, and ghosts folded in.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::convert::{
    copy_of, cost, indices_from_i64, matrix_from_numpy, matrix_to_numpy, run, MatrixArrays, MatrixIn,
};
use super::errors::to_py;
use crate::boundary::{self, Ghosts};
use crate::memory::{try_filled, try_vec};
use crate::sparse::{stack_rows as stack, CsrMatrix, RowBlock, RowSource};
use crate::SphError;

/// The `nrows x ncols` matrix whose rows come from `blocks`, each `(rows, matrix)`: row
/// `rows[k]` is row `k` of `matrix` (CSR arrays), or the unit row `e_{rows[k]}` when `matrix`
/// is None. With `base` (CSR arrays, `nrows x ncols`), the rows no block lists are `base`'s.
/// Returns `(indptr, indices, data)`.
#[pyfunction]
#[pyo3(signature = (nrows, ncols, blocks, base=None))]
pub fn stack_rows<'py>(
    py: Python<'py>,
    nrows: usize,
    ncols: usize,
    blocks: Vec<(PyReadonlyArray1<'py, i64>, Option<MatrixIn<'py>>)>,
    base: Option<MatrixIn<'py>>,
) -> PyResult<MatrixArrays<'py>> {
    let mut rows: Vec<Vec<usize>> = Vec::with_capacity(blocks.len() + 1);
    let mut mats: Vec<Option<CsrMatrix>> = Vec::with_capacity(blocks.len());
    for (r, m) in &blocks {
        rows.push(indices_from_i64(r.as_slice()?, "rows").map_err(to_py)?);
        mats.push(match m {
            Some((p, i, d)) => Some(matrix_from_numpy(ncols, p, i, d)?),
            None => None,
        });
    }
    let base = match &base {
        Some((p, i, d)) => Some(matrix_from_numpy(ncols, p, i, d)?),
        None => None,
    };
    if let Some(b) = &base {
        let mut listed = try_filled(nrows, false, "the listed rows").map_err(to_py)?;
        for &r in rows.iter().flatten() {
            if let Some(slot) = listed.get_mut(r) {
                *slot = true;
            }
        }
        let mut unlisted = try_vec(listed.iter().filter(|&&l| !l).count(), "the rows of base").map_err(to_py)?;
        unlisted.extend((0..nrows).filter(|&r| !listed[r]));
        rows.push(unlisted);
        if b.nrows() != nrows {
            return Err(to_py(SphError::invalid("base", format!("has {} rows, expected {nrows}", b.nrows()))));
        }
    }
    let mut list: Vec<RowBlock<'_>> = rows
        .iter()
        .zip(&mats)
        .map(|(r, m)| RowBlock { rows: r, source: m.as_ref().map_or(RowSource::Identity, RowSource::Listed) })
        .collect();
    if let Some(b) = &base {
        list.push(RowBlock { rows: rows.last().unwrap(), source: RowSource::InPlace(b) });
    }
    let entries: usize = mats.iter().flatten().chain(&base).map(CsrMatrix::nnz).sum();
    let matrix = run(py, entries as f64 * cost::ROW_ENTRY, || stack(nrows, ncols, &list)).map_err(to_py)?;
    Ok(matrix_to_numpy(py, matrix))
}

/// The operator `matrix` (columns: `n` particles, then one per ghost) with its ghost columns
/// folded onto the real ones (ghost g's value is `sign[g] u[source[g]] + offset[g]`). Returns
/// `((indptr, indices, data), shift)`, the system being `A u = rhs - shift`.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn fold_ghosts<'py>(
    py: Python<'py>,
    matrix: MatrixIn<'py>,
    ncols: usize,
    n: usize,
    source: PyReadonlyArray1<'py, i64>,
    sign: PyReadonlyArray1<'py, f64>,
    offset: PyReadonlyArray1<'py, f64>,
) -> PyResult<(MatrixArrays<'py>, Bound<'py, PyArray1<f64>>)> {
    let (p, i, d) = &matrix;
    let l = matrix_from_numpy(ncols, p, i, d)?;
    let source = indices_from_i64(source.as_slice()?, "source").map_err(to_py)?;
    let sign = copy_of(sign.as_slice()?, "sign").map_err(to_py)?;
    let offset = copy_of(offset.as_slice()?, "offset").map_err(to_py)?;
    let ghosts = Ghosts { source: &source, sign: &sign, offset: &offset };
    let (a, shift) =
        run(py, l.nnz() as f64 * cost::ROW_ENTRY, || boundary::fold_ghosts(&l, n, &ghosts)).map_err(to_py)?;
    Ok((matrix_to_numpy(py, a), shift.into_pyarray(py)))
}
