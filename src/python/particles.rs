//! `sphkit._native.Particles`: positions (and volumes) copied from numpy and checked once; every
//! later core call on them trusts them, and no other thread's writes to the caller's arrays
//! can reach a search or an assembly.

use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::convert::copy_of;
use super::errors::to_py;
use crate::particles::Particles;
use crate::SphError;

#[pyclass(name = "Particles", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyParticles {
    points: Vec<f64>,
    volumes: Vec<f64>,
    dim: usize,
    period: [f64; 3],
}

impl PyParticles {
    /// The validated particles.
    pub fn view(&self) -> Particles<'_> {
        Particles::trusted(&self.points, &self.volumes, self.dim, self.period)
    }
}

/// The error about the points, naming the caller's argument.
fn named(e: SphError, name: &str) -> PyErr {
    match e {
        SphError::InvalidArgument { argument: "points", message } => {
            PyValueError::new_err(format!("{name}: {message}"))
        }
        other => to_py(other),
    }
}

#[pymethods]
impl PyParticles {
    /// Copy and check `points` (N, d), C-contiguous float64, and optional `volumes` (N,);
    /// errors about the points name them `name`. `periodic` (box length per axis, inf for an
    /// open axis) makes the operators measure minimum-image displacements.
    #[new]
    #[pyo3(signature = (points, volumes=None, *, name="points", periodic=None))]
    fn new(
        points: PyReadonlyArray2<'_, f64>,
        volumes: Option<PyReadonlyArray1<'_, f64>>,
        name: &str,
        periodic: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let dim = points.shape()[1];
        let copy = copy_of(points.as_slice()?, name).map_err(to_py)?;
        let vols = match &volumes {
            Some(v) => copy_of(v.as_slice()?, "volumes").map_err(to_py)?,
            None => Vec::new(),
        };
        let checked = Particles::new(&copy, dim).map_err(|e| named(e, name))?;
        if volumes.is_some() {
            checked.with_volumes(&vols).map_err(to_py)?;
        }
        let mut period = crate::particles::OPEN;
        if let Some(p) = periodic {
            if p.len() != dim {
                return Err(to_py(SphError::invalid("periodic", format!("needs {dim} box lengths, got {}", p.len()))));
            }
            period[..dim].copy_from_slice(&p);
            checked.periodic(period).map_err(to_py)?;
        }
        Ok(PyParticles { points: copy, volumes: vols, dim, period })
    }

    fn __len__(&self) -> usize {
        self.view().len()
    }

    #[getter]
    fn dim(&self) -> usize {
        self.dim
    }

    /// Whether volumes were given.
    #[getter]
    fn has_volumes(&self) -> bool {
        self.view().has_volumes()
    }

    /// A copy of the checked positions, row-major.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.points.clone().into_pyarray(py)
    }

    /// For pickle: the constructor's arguments, `(points (N, d), volumes or None)` and the
    /// keyword `periodic` when an axis is periodic.
    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let n = self.points.len() / self.dim.max(1);
        let points = self.points.clone().into_pyarray(py).reshape([n, self.dim])?.into_any();
        let volumes = if self.view().has_volumes() {
            self.volumes.clone().into_pyarray(py).into_any()
        } else {
            py.None().into_bound(py)
        };
        let kwargs = PyDict::new(py);
        let period = &self.period[..self.dim];
        if period.iter().any(|p| p.is_finite()) {
            kwargs.set_item("periodic", period.to_vec())?;
        }
        Ok((PyTuple::new(py, [points, volumes])?, kwargs))
    }
}
