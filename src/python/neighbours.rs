//! `sphkit._native.NeighbourSearch`: the Rust cell list behind `sphkit.neighbours`.

use numpy::ndarray::ArrayView1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::errors::to_py;
use crate::neighbours::{pool, Csr, NeighbourOptions, NeighbourSearch};

/// CSR arrays as returned to Python: (indptr, indices, distances), int64, int64, float64.
type CsrArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

fn to_arrays(py: Python<'_>, csr: Csr) -> PyResult<CsrArrays<'_>> {
    Ok((csr.indptr.into_pyarray(py), pooled_array(py, csr.indices)?, pooled_array(py, csr.distances)?))
}

/// The owner of a numpy array's buffer that hands the buffer back to the pool
/// (`sphkit::neighbours::pool`) when the array is freed, for the next search to reuse.
#[pyclass(module = "sphkit._native", frozen)]
struct PooledBuffer {
    i64s: Vec<i64>,
    f64s: Vec<f64>,
}

impl Drop for PooledBuffer {
    fn drop(&mut self) {
        pool::give(std::mem::take(&mut self.i64s));
        pool::give(std::mem::take(&mut self.f64s));
    }
}

/// Element types of the pooled output arrays.
trait PooledElement: numpy::Element + pool::Pooled {
    fn owner(v: Vec<Self>) -> PooledBuffer;
}

impl PooledElement for i64 {
    fn owner(v: Vec<i64>) -> PooledBuffer {
        PooledBuffer { i64s: v, f64s: Vec::new() }
    }
}

impl PooledElement for f64 {
    fn owner(v: Vec<f64>) -> PooledBuffer {
        PooledBuffer { i64s: Vec::new(), f64s: v }
    }
}

/// `v` as a numpy array without a copy, whose buffer returns to the pool when freed.
fn pooled_array<T: PooledElement>(py: Python<'_>, v: Vec<T>) -> PyResult<Bound<'_, PyArray1<T>>> {
    let (ptr, len) = (v.as_ptr(), v.len());
    let owner = Bound::new(py, T::owner(v))?;
    // SAFETY: `ptr` points at `len` initialised elements of the vector now owned by `owner`
    // (moving a Vec does not move its buffer), which is never resized and lives as long as
    // the array that keeps `owner` as its base.
    unsafe {
        let view = ArrayView1::from_shape_ptr(len, ptr);
        Ok(PyArray1::borrow_from_array(&view, owner.into_any()))
    }
}

/// Free the buffers kept for reuse by the next neighbour search; returns the bytes released.
#[pyfunction]
pub fn free_cached_memory() -> usize {
    pool::release()
}

#[pyclass(name = "NeighbourSearch", module = "sphkit._native", frozen)]
pub struct PyNeighbourSearch {
    inner: NeighbourSearch,
}

#[pymethods]
impl PyNeighbourSearch {
    /// Build the cell list over `points`, a C-contiguous float64 array of shape (N, dim).
    #[new]
    #[pyo3(signature = (points, radius, *, include_self=true, periodic=None, max_bytes=None, reach=None))]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        radius: f64,
        include_self: bool,
        periodic: Option<Vec<f64>>,
        max_bytes: Option<u128>,
        reach: Option<usize>,
    ) -> PyResult<Self> {
        let dim = points.shape()[1];
        let data = points.as_slice()?;
        let opts = NeighbourOptions { include_self, periodic, max_bytes, reach };
        let inner = py.detach(|| NeighbourSearch::new(data, dim, radius, &opts)).map_err(to_py)?;
        Ok(PyNeighbourSearch { inner })
    }

    /// Number of data points.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn radius(&self) -> f64 {
        self.inner.radius()
    }

    /// (indptr, indices, distances) of the data points among themselves.
    fn neighbours<'py>(&self, py: Python<'py>) -> PyResult<CsrArrays<'py>> {
        let csr = py.detach(|| self.inner.neighbours()).map_err(to_py)?;
        to_arrays(py, csr)
    }

    /// (indptr, indices, distances) of `other`, shape (M, dim), among the data points.
    fn query<'py>(&self, py: Python<'py>, other: PyReadonlyArray2<'py, f64>) -> PyResult<CsrArrays<'py>> {
        let data = other.as_slice()?;
        let csr = py.detach(|| self.inner.query(data)).map_err(to_py)?;
        to_arrays(py, csr)
    }
}
