//! `sphkit._native.NeighbourSearch`: the Rust cell list behind `sphkit.neighbours`.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::errors::to_py;
use crate::neighbours::{Csr, NeighbourOptions, NeighbourSearch};

/// CSR arrays as returned to Python: (indptr, indices, distances), int64, int64, float64.
type CsrArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

fn to_arrays(py: Python<'_>, csr: Csr) -> CsrArrays<'_> {
    (csr.indptr.into_pyarray(py), csr.indices.into_pyarray(py), csr.distances.into_pyarray(py))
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
        Ok(to_arrays(py, csr))
    }

    /// (indptr, indices, distances) of `other`, shape (M, dim), among the data points.
    fn query<'py>(&self, py: Python<'py>, other: PyReadonlyArray2<'py, f64>) -> PyResult<CsrArrays<'py>> {
        let data = other.as_slice()?;
        let csr = py.detach(|| self.inner.query(data)).map_err(to_py)?;
        Ok(to_arrays(py, csr))
    }
}
