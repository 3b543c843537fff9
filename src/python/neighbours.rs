//! `sphkit._native.NeighbourSearch`: the Rust cell list behind `sphkit.neighbours`.
//!
//! The binding owns the search's [`BufferPool`]: the numpy arrays of a result's indices and
//! distances are views of buffers held by a [`PooledBuffer`], which gives them to the pool when
//! the arrays are freed, and the next search whose lists fit writes into them.

use numpy::ndarray::ArrayView1;
use numpy::PyArray1;
use pyo3::prelude::*;

use super::convert::{cost, indices_to_numpy, release_allocator_memory, run, run_cancellable};
use super::errors::to_py;
use super::particles::PyParticles;
use super::sparse::PyPattern;
use crate::neighbours::pool::Pooled;
use crate::neighbours::{BufferPool, NeighbourOptions, NeighbourSearch};
use crate::particles::Particles;
use crate::sparse::Pattern;

/// The buffers of dropped results, for the next search.
pub(crate) static POOL: BufferPool = BufferPool::new();

/// The owner of a numpy array's buffer that hands the buffer back to [`POOL`] when the array
/// is freed.
#[pyclass(module = "sphkit._native", frozen)]
struct PooledBuffer {
    indices: Vec<usize>,
    distances: Vec<f64>,
}

impl Drop for PooledBuffer {
    fn drop(&mut self) {
        POOL.give(std::mem::take(&mut self.indices));
        POOL.give(std::mem::take(&mut self.distances));
    }
}

/// Element types of the pooled output arrays, and how numpy sees them.
trait PooledElement: Pooled + Copy {
    type Numpy: numpy::Element;
    fn owner(v: Vec<Self>) -> PooledBuffer;
    fn held(owner: &PooledBuffer) -> &[Self::Numpy];
}

impl PooledElement for usize {
    type Numpy = i64;
    fn owner(v: Vec<usize>) -> PooledBuffer {
        PooledBuffer { indices: v, distances: Vec::new() }
    }
    fn held(owner: &PooledBuffer) -> &[i64] {
        bytemuck::cast_slice(&owner.indices)
    }
}

impl PooledElement for f64 {
    type Numpy = f64;
    fn owner(v: Vec<f64>) -> PooledBuffer {
        PooledBuffer { indices: Vec::new(), distances: v }
    }
    fn held(owner: &PooledBuffer) -> &[f64] {
        &owner.distances
    }
}

/// `v` as a numpy array without a copy, whose buffer returns to the pool when freed.
fn pooled_array<T: PooledElement>(py: Python<'_>, v: Vec<T>) -> PyResult<Bound<'_, PyArray1<T::Numpy>>> {
    let owner = Bound::new(py, T::owner(v))?;
    let values = T::held(owner.get());
    // SAFETY: `values` is the vector now owned by `owner` (moving a Vec does not move its
    // buffer), which is never resized and lives as long as the array that keeps `owner` as its
    // base.
    Ok(unsafe { PyArray1::borrow_from_array(&ArrayView1::from(values), owner.clone().into_any()) })
}

/// Free the buffers kept for reuse by the next neighbour search, and hand the memory the
/// allocator keeps for reuse back to the system; returns the bytes of buffers released.
#[pyfunction]
pub fn free_cached_memory(py: Python<'_>) -> usize {
    let released = POOL.release();
    py.detach(release_allocator_memory);
    released
}

#[pyclass(name = "NeighbourSearch", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyNeighbourSearch {
    pub(crate) inner: NeighbourSearch,
}

/// A pattern with distances as numpy `(indptr, indices, distances)`.
type NeighbourArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

impl PyNeighbourSearch {
    fn search(&self, py: Python<'_>, other: Option<&PyParticles>, distances: bool) -> PyResult<(Pattern, Vec<f64>)> {
        let other = other.map(PyParticles::view);
        let rows = other.as_ref().map_or(self.inner.len(), Particles::len);
        let (pattern, dist) = run_cancellable(py, rows as f64 * cost::SEARCH_ROW, |interrupt| {
            self.inner.search_pooled(other.as_ref(), distances, Some(&POOL), interrupt)
        })?;
        Ok((pattern, dist.unwrap_or_default()))
    }

    fn with_distances<'py>(&self, py: Python<'py>, other: Option<&PyParticles>) -> PyResult<NeighbourArrays<'py>> {
        let (pattern, distances) = self.search(py, other, true)?;
        let (indptr, indices) = pattern.into_parts();
        Ok((indices_to_numpy(py, indptr), pooled_array(py, indices)?, pooled_array(py, distances)?))
    }
}

#[pymethods]
impl PyNeighbourSearch {
    /// Build the cell list over `points` for searches within `radius`.
    #[new]
    #[pyo3(signature = (points, radius, *, include_self=true, periodic=None, max_bytes=None, cell_reach=None))]
    fn new(
        py: Python<'_>,
        points: &PyParticles,
        radius: f64,
        include_self: bool,
        periodic: Option<Vec<f64>>,
        max_bytes: Option<u128>,
        cell_reach: Option<usize>,
    ) -> PyResult<Self> {
        let opts = NeighbourOptions { include_self, periodic, max_bytes, cell_reach };
        let data = points.view();
        let inner = run(py, data.len() as f64 * cost::BIN_POINT, || NeighbourSearch::new(&data, radius, &opts))
            .map_err(to_py)?;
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
    fn neighbours<'py>(&self, py: Python<'py>) -> PyResult<NeighbourArrays<'py>> {
        self.with_distances(py, None)
    }

    /// The pattern of the data points among themselves (no distances computed), kept in Rust.
    fn pattern(&self, py: Python<'_>) -> PyResult<PyPattern> {
        Ok(PyPattern::pooled(self.search(py, None, false)?.0))
    }

    /// (indptr, indices, distances) of `other` among the data points.
    fn query<'py>(&self, py: Python<'py>, other: &PyParticles) -> PyResult<NeighbourArrays<'py>> {
        self.with_distances(py, Some(other))
    }

    /// The pattern of `other` among the data points (no distances computed), kept in Rust.
    fn query_pattern(&self, py: Python<'_>, other: &PyParticles) -> PyResult<PyPattern> {
        Ok(PyPattern::pooled(self.search(py, Some(other), false)?.0))
    }
}
