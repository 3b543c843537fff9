//! Bindings for particle generation: the advancing-front fill and thinning, in 2D and 3D.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use super::convert::{copy_of, indices_to_numpy, run, run_cancellable, run_interruptible};
use super::errors::to_py;
use crate::geometry::{self, points_from_flat, Front, NodeField};
use crate::SphError;

/// A fixed-size coordinate array from a list of `D` numbers, naming `argument`.
fn fixed<const D: usize>(v: &[f64], argument: &'static str) -> Result<[f64; D], SphError> {
    <[f64; D]>::try_from(v).map_err(|_| SphError::invalid(argument, format!("needs {D} entries, got {}", v.len())))
}

/// How the front grows: candidates more than `margin` outside the domain are dropped,
/// `candidates` per point, random rotations from `seed`, at most `max_points` points.
#[pyclass(name = "FrontOptions", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyFrontOptions {
    margin: f64,
    candidates: usize,
    seed: u64,
    max_points: usize,
}

#[pymethods]
impl PyFrontOptions {
    #[new]
    #[pyo3(signature = (*, margin, candidates, seed, max_points))]
    fn new(margin: f64, candidates: usize, seed: u64, max_points: usize) -> Self {
        PyFrontOptions { margin, candidates, seed, max_points }
    }
}

/// The grid of the node fields from Python: `(lo, cell, shape)`, the origin, the cell's side
/// and the nodes per axis.
type GridIn = (Vec<f64>, f64, Vec<usize>);

/// The points that fill a domain outward from `seeds` (N, d), d = 2 or 3, which are kept and
/// not returned. The domain is known through two fields at the nodes of one `grid` (values last
/// axis fastest): the `spacing` (positive lengths) and the signed `distance` to its boundary
/// (negative inside); candidates that leave the box `bounds` = `(lo, hi)` are dropped, and the
/// front grows as `options` says. Returns (M, d).
#[pyfunction]
pub fn advancing_front<'py>(
    py: Python<'py>,
    seeds: PyReadonlyArray2<'py, f64>,
    bounds: (Vec<f64>, Vec<f64>),
    grid: GridIn,
    spacing: PyReadonlyArray1<'py, f64>,
    distance: PyReadonlyArray1<'py, f64>,
    options: PyRef<'py, PyFrontOptions>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let dim = seeds.shape()[1];
    let flat = seeds.as_slice()?;
    let fields = (
        copy_of(spacing.as_slice()?, "spacing").map_err(to_py)?,
        copy_of(distance.as_slice()?, "distance").map_err(to_py)?,
    );
    /// The front in `D` dimensions on the grid's fields.
    fn fill<const D: usize>(
        flat: &[f64],
        (lo, hi): (&[f64], &[f64]),
        (grid_lo, cell, shape): (&[f64], f64, &[usize]),
        (spacing, distance): (Vec<f64>, Vec<f64>),
        options: &PyFrontOptions,
        interrupt: &crate::interrupt::Interrupt,
    ) -> Result<Vec<f64>, SphError> {
        let grid_lo = fixed::<D>(grid_lo, "grid_lo")?;
        let shape: [usize; D] =
            <[usize; D]>::try_from(shape).map_err(|_| SphError::invalid("shape", format!("needs {D} entries")))?;
        let spacing = NodeField::new(grid_lo, cell, shape, spacing, "spacing")?;
        let distance = NodeField::new(grid_lo, cell, shape, distance, "distance")?;
        let front = Front {
            lo: fixed::<D>(lo, "lo")?,
            hi: fixed::<D>(hi, "hi")?,
            spacing: &spacing,
            distance: &distance,
            margin: options.margin,
            candidates: options.candidates,
            seed: options.seed,
            max_points: options.max_points,
        };
        let seeds = points_from_flat::<D>(flat);
        let points = geometry::advancing_front(&front, &seeds, interrupt)?;
        Ok(geometry::points_into_flat(points))
    }
    let bounds = (bounds.0.as_slice(), bounds.1.as_slice());
    let grid = (grid.0.as_slice(), grid.1, grid.2.as_slice());
    let options = &*options;
    let out = run_interruptible(py, 0.0, |interrupt| match dim {
        2 => fill::<2>(flat, bounds, grid, fields, options, interrupt),
        3 => fill::<3>(flat, bounds, grid, fields, options, interrupt),
        _ => Err(SphError::invalid("seeds", format!("must be 2D or 3D points, got {dim}D"))),
    })?;
    let n = out.len() / dim;
    out.into_pyarray(py).reshape([n, dim])
}

/// The signed distance (negative inside) from each of `points` (N, 2) to the polygon whose
/// edges run from `starts[e]` to `ends[e]` (E, 2): outline and holes together, even-odd rule.
#[pyfunction]
pub fn polygon_distance<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    starts: PyReadonlyArray2<'py, f64>,
    ends: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    for (name, a) in [("points", &points), ("starts", &starts), ("ends", &ends)] {
        if a.shape()[1] != 2 {
            return Err(to_py(SphError::invalid("points", format!("{name} must be 2D points, got {}D", a.shape()[1]))));
        }
    }
    let (p, s, e) = (points_from_flat::<2>(points.as_slice()?), starts.as_slice()?, ends.as_slice()?);
    let (s, e) = (points_from_flat::<2>(s), points_from_flat::<2>(e));
    let work = (p.len() * s.len()) as f64 * 2.0;
    // Ctrl-C ends a long one between blocks of points
    let d = run_cancellable(py, work, |interrupt| geometry::polygon_distance(&p, &s, &e, interrupt))?;
    Ok(d.into_pyarray(py))
}

/// The indices of `points` (N, d) kept when each, in order, is kept exactly when no point kept
/// before it lies closer than its `spacing` (N,).
#[pyfunction]
pub fn thin<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    spacing: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let dim = points.shape()[1];
    let (flat, spacing) = (points.as_slice()?, spacing.as_slice()?);
    let kept = run(py, 0.0, || match dim {
        1 => geometry::thin(&points_from_flat::<1>(flat), spacing),
        2 => geometry::thin(&points_from_flat::<2>(flat), spacing),
        3 => geometry::thin(&points_from_flat::<3>(flat), spacing),
        _ => Err(SphError::invalid("points", format!("must be 1D, 2D or 3D, got {dim}D"))),
    })
    .map_err(to_py)?;
    Ok(indices_to_numpy(py, kept))
}
