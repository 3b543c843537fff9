//! SPH particle operators assembled as sparse matrices.
//!
//! Every operator maps values at *source* particles to values at *target* particles; the
//! sparsity pattern is the neighbour list of the targets among the sources (support radius
//! `kernel.support() * h`). Sources are usually the targets themselves, plus ghosts.
//!
//! - [`pairwise`]: sums of kernel values or derivatives, one weight per pair: interpolation,
//!   the plain gradient, the paper's direct Laplacian sum_j V_j f_j lap W_ij, Brookshaw's form.
//! - [`bonet_lok`]: the gradient with the Bonet & Lok (1999) correction matrix, exact for
//!   linear fields.
//! - [`reproducing`]: weights exact for every polynomial up to a chosen degree, for any linear
//!   differential functional (a lap u + b . grad u + c u, a normal derivative, ...): a
//!   kernel-weighted moment correction of the FPM / MSPH / RKPM family (generalised moving least
//!   squares). Degree 3 gives a second-order Laplacian on any layout, 5 fourth, 7 sixth.

pub mod bonet_lok;
mod moments;
mod monomials;
pub mod pairwise;
mod qr;
pub mod reproducing;

pub use reproducing::{Functional, ReproducingOptions};

use crate::error::SphError;
use crate::kernels::{check_h, Kernel};

/// Particle positions (row-major, `dim` per particle) and volumes V = m / rho.
#[derive(Clone, Copy, Debug)]
pub struct Particles<'a> {
    pub points: &'a [f64],
    pub volumes: &'a [f64],
    pub dim: usize,
}

impl<'a> Particles<'a> {
    /// Check shapes and values once, at the boundary.
    pub fn new(points: &'a [f64], volumes: &'a [f64], dim: usize) -> Result<Particles<'a>, SphError> {
        let targets = Particles::points_only(points, dim)?;
        let n = targets.len();
        if volumes.len() != n {
            return Err(SphError::invalid("volumes", format!("has {} entries for {n} particles", volumes.len())));
        }
        let valid = |v: &f64| v.is_finite() && *v > 0.0;
        if !all(volumes, valid) {
            let i = volumes.iter().position(|v| !valid(v)).unwrap();
            return Err(SphError::invalid("volumes", format!("volumes[{i}] = {} must be finite and > 0", volumes[i])));
        }
        Ok(Particles { points, volumes, dim })
    }
    /// Positions only, for targets (whose volumes no operator reads).
    pub fn points_only(points: &'a [f64], dim: usize) -> Result<Particles<'a>, SphError> {
        if !(1..=3).contains(&dim) || !points.len().is_multiple_of(dim) {
            return Err(SphError::invalid("points", format!("must have shape (N, d) with d in 1..=3, got dim {dim}")));
        }
        if !all(points, |x| x.is_finite()) {
            let i = points.iter().position(|x| !x.is_finite()).unwrap();
            return Err(SphError::invalid("points", format!("particle {} has a non-finite coordinate", i / dim)));
        }
        Ok(Particles { points, volumes: &[], dim })
    }
    pub fn len(&self) -> usize {
        self.points.len() / self.dim
    }
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    #[inline]
    pub fn point(&self, i: usize) -> &'a [f64] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }
}

/// Neighbour lists of targets among sources in CSR form (`indices` point into the sources).
#[derive(Clone, Copy, Debug)]
pub struct Neighbourhood<'a> {
    pub indptr: &'a [usize],
    pub indices: &'a [usize],
}

impl<'a> Neighbourhood<'a> {
    pub fn new(indptr: &'a [usize], indices: &'a [usize], n_sources: usize) -> Result<Self, SphError> {
        let ok = !indptr.is_empty()
            && indptr[0] == 0
            && indptr.windows(2).fold(true, |ok, w| ok & (w[0] <= w[1]))
            && *indptr.last().unwrap() == indices.len();
        if !ok {
            return Err(SphError::invalid("indptr", "is not a valid CSR row pointer"));
        }
        // one vectorised max (the error names the largest index)
        if let Some(&j) = indices.iter().max().filter(|&&j| j >= n_sources) {
            return Err(SphError::invalid("indices", format!("neighbour {j} is out of range for {n_sources} sources")));
        }
        Ok(Neighbourhood { indptr, indices })
    }
    pub fn n_targets(&self) -> usize {
        self.indptr.len() - 1
    }
    pub fn row(&self, i: usize) -> &'a [usize] {
        &self.indices[self.indptr[i]..self.indptr[i + 1]]
    }
}

/// Whether `ok` holds for every element: a fold without early exit, which vectorises (these
/// checks run over every input of an assembly; the failing position is found only on failure).
#[inline]
pub(crate) fn all<T>(values: &[T], ok: impl Fn(&T) -> bool) -> bool {
    values.iter().fold(true, |acc, v| acc & ok(v))
}

/// The checks every assembly shares: a valid h, one dimension for the kernel and the particles,
/// one neighbour row per target and, for forms that weight the diagonal, targets that are the
/// first sources.
pub(crate) fn check_assembly(
    targets: &Particles,
    sources: &Particles,
    neighbours: &Neighbourhood,
    kernel: &Kernel,
    h: f64,
    diagonal: bool,
) -> Result<(), SphError> {
    check_h(h)?;
    if kernel.dim() != targets.dim || sources.dim != targets.dim {
        return Err(SphError::invalid(
            "kernel",
            format!("is {}D but the particles are {}D", kernel.dim(), targets.dim),
        ));
    }
    if neighbours.n_targets() != targets.len() {
        return Err(SphError::invalid("neighbours", "must have one row per target"));
    }
    if diagonal && sources.len() < targets.len() {
        return Err(SphError::invalid("sources", "must start with the targets for a form that weights the diagonal"));
    }
    Ok(())
}

/// Displacement x_i - x_j and its length.
#[inline]
pub(crate) fn displacement<const D: usize>(xi: &[f64], xj: &[f64]) -> ([f64; D], f64) {
    let mut d = [0.0; D];
    for a in 0..D {
        d[a] = xi[a] - xj[a];
    }
    let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    (d, r)
}

/// Keep the error of the lowest-numbered failing row, so errors do not depend on scheduling.
pub(crate) fn first_error(errors: impl Iterator<Item = SphError>) -> Option<SphError> {
    errors.min_by_key(|e| match e {
        SphError::InsufficientNeighbours { particle, .. } => *particle,
        _ => usize::MAX,
    })
}
