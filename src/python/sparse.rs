//! `sphkit._native.Pattern`: a neighbour pattern kept in Rust, for assembling several operators
//! on one search without passing the pattern through numpy again (no copy, no second check).
//! numpy sees it as read-only int64 views.

use std::sync::{Arc, LazyLock};

use numpy::ndarray::ArrayView1;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use super::neighbours::POOL;
use crate::sparse::Pattern;

#[pyclass(name = "Pattern", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyPattern {
    pub(crate) inner: Arc<Pattern>,
    /// Whether the buffer goes back to the neighbour search's pool when this is dropped.
    pooled: bool,
}

impl PyPattern {
    /// A neighbour search's pattern, whose buffer the next search may reuse once it is dropped.
    pub fn pooled(inner: Pattern) -> PyPattern {
        PyPattern { inner: Arc::new(inner), pooled: true }
    }
}

impl Drop for PyPattern {
    fn drop(&mut self) {
        if !self.pooled {
            return;
        }
        // the placeholder is shared, so dropping costs no allocation
        static EMPTY: LazyLock<Arc<Pattern>> = LazyLock::new(|| Arc::new(Pattern::identity(0)));
        if let Ok(pattern) = Arc::try_unwrap(std::mem::replace(&mut self.inner, EMPTY.clone())) {
            POOL.give(pattern.into_parts().1);
        }
    }
}

/// A read-only int64 numpy view of `values`, which `owner` holds unchanged and in place.
fn index_view<'py>(values: &[usize], owner: Bound<'py, PyAny>) -> Bound<'py, PyArray1<i64>> {
    let as_i64: &[i64] = bytemuck::cast_slice(values);
    // SAFETY: `owner` (a frozen Pattern) holds the immutable Arc'd pattern these indices belong
    // to for as long as it lives, and the array keeps `owner` as its base. Indices are below
    // isize::MAX, so they read as the same int64 values.
    let view = unsafe { PyArray1::borrow_from_array(&ArrayView1::from(as_i64), owner) };
    let read_only = view.readwrite().make_nonwriteable();
    Bound::clone(&read_only)
}

#[pymethods]
impl PyPattern {
    #[getter]
    fn nrows(&self) -> usize {
        self.inner.nrows()
    }

    #[getter]
    fn ncols(&self) -> usize {
        self.inner.ncols()
    }

    #[getter]
    fn nnz(&self) -> usize {
        self.inner.nnz()
    }

    /// Row pointers (int64, read-only, no copy).
    #[getter]
    pub(crate) fn indptr<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<i64>> {
        index_view(slf.get().inner.indptr(), slf.clone().into_any())
    }

    /// Column indices (int64, read-only, no copy).
    #[getter]
    pub(crate) fn indices<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<i64>> {
        index_view(slf.get().inner.indices(), slf.clone().into_any())
    }
}
