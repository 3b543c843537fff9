//! [`Assembly`]: the inputs every operator form shares, checked once, with one method per form.
//!
//! An assembly is the targets, the sources (with volumes), the neighbour pattern of the targets
//! among the sources, the kernel and its smoothing length. [`Assembly::new`] checks them against
//! each other once; each form's method then takes only what is its own (the pairwise form, the
//! reproducing functional and degree) and options that carry the interrupt. As faer splits a
//! factorisation's symbolic work from its numeric work, the context holds what every form
//! shares and the methods do the numeric work, as often as needed, on the same pattern. The
//! particles' dimension is matched once, in the context, and each form's rows run in code
//! compiled for that dimension.
//!
//! | method | operator |
//! | --- | --- |
//! | [`Assembly::pairwise`] | a kernel sum ([`PairwiseForm`]): interpolation, plain gradient, direct or Brookshaw Laplacian |
//! | [`Assembly::bonet_lok_gradient`] | the gradient with the Bonet & Lok correction, exact for linear fields |
//! | [`Assembly::reproducing`] | a functional's rows exact for polynomials up to a degree, at every target |
//! | [`Assembly::reproducing_rows`] | the same at chosen targets, one functional or one per row |
//!
//! Every result shares the assembly's pattern (the rows' own for [`Assembly::reproducing_rows`]).
//!
//! The Laplacian of degree 3 and the Shepard interpolation on a 1D lattice, from one search:
//!
//! ```
//! use std::sync::Arc;
//! use sphkit::kernels::{Kernel, KernelName, KernelSpec};
//! use sphkit::neighbours::{NeighbourOptions, NeighbourSearch};
//! use sphkit::operators::pairwise::PairwiseForm;
//! use sphkit::operators::{Assembly, AssemblyOptions, Functional, ReproducingOptions};
//! use sphkit::Particles;
//!
//! let n = 41;
//! let dx = 1.0 / (n - 1) as f64;
//! let x: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
//! let volumes = vec![dx; n];
//! let particles = Particles::new(&x, 1).unwrap().with_volumes(&volumes).unwrap();
//! let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
//! let h = 2.0 * dx;
//! let search = NeighbourSearch::new(&particles, kernel.support() * h, &NeighbourOptions::default()).unwrap();
//! let pattern = Arc::new(search.pattern().unwrap());
//! let assembly = Assembly::new(&particles, &particles, &pattern, &kernel, h).unwrap();
//!
//! // u = x^3: the degree-3 Laplacian gives u'' = 6x at every particle, walls included
//! let lap = Functional::laplacian(1, 1.0, 0.0);
//! let l = assembly.reproducing(lap, &ReproducingOptions { degree: 3, ..Default::default() }).unwrap();
//! let u: Vec<f64> = x.iter().map(|x| x.powi(3)).collect();
//! for (i, &xi) in x.iter().enumerate() {
//!     let (cols, vals) = l.row(i);
//!     let lap_u: f64 = cols.iter().zip(vals).map(|(&j, v)| v * u[j]).sum();
//!     assert!((lap_u - 6.0 * xi).abs() < 1e-8, "row {i}: {lap_u}");
//! }
//!
//! // the Shepard interpolation's rows sum to one; the same pattern, no new search
//! let shepard = PairwiseForm::Interpolation { shepard: true };
//! let w = assembly.pairwise(shepard, &AssemblyOptions::default()).unwrap();
//! assert!((0..n).all(|i| (w[0].row(i).1.iter().sum::<f64>() - 1.0).abs() < 1e-14));
//! assert!(Arc::ptr_eq(w[0].pattern(), l.pattern()));
//! ```
//!
//! Options carry an [`Interrupt`]: a raised one ends the assembly at its next row with
//! `Interrupted`. [`NEVER`], the options' default, is one nobody raises.

use std::sync::Arc;

use super::pairwise::{self, PairwiseForm};
use super::reproducing::{self, ReproducingOptions, RowFunctionals, Smoothing};
use super::{bonet_lok, check_finite};
use crate::error::SphError;
use crate::interrupt::{Interrupt, NEVER};
use crate::kernels::{check_h, Kernel};
use crate::memory::try_zeros;
use crate::particles::Particles;
use crate::sparse::{CsrMatrix, Pattern};

/// What the kernel-sum and Bonet-Lok methods take besides their form.
#[derive(Clone, Copy, Debug)]
pub struct AssemblyOptions<'i> {
    /// Checked before every row: once raised, the assembly ends with `Interrupted`.
    pub interrupt: &'i Interrupt,
}

impl Default for AssemblyOptions<'_> {
    fn default() -> Self {
        AssemblyOptions { interrupt: &NEVER }
    }
}

/// The targets, sources, pattern, kernel and smoothing length of an operator assembly,
/// checked against each other (see [`Assembly::new`]); the methods assemble the forms.
#[derive(Clone, Copy, Debug)]
pub struct Assembly<'a> {
    targets: &'a Particles<'a>,
    sources: &'a Particles<'a>,
    pattern: &'a Arc<Pattern>,
    kernel: &'a Kernel,
    h: Smoothing<'a>,
}

/// Work compiled once per dimension, run by [`Assembly::dispatch`] for the particles' own.
pub(super) trait PerDimension {
    type Output;
    fn run<const D: usize>(self) -> Self::Output;
}

impl<'a> Assembly<'a> {
    /// The assembly of operators from `sources` to `targets` on `pattern` (the neighbours of
    /// each target among the sources: one row per target, one column per source), weighted by
    /// `kernel` at smoothing length `h` (one for every row, or one per target).
    ///
    /// Errors (`InvalidArgument`): an h that is not finite and > 0 (or not one per target), a
    /// kernel or sources of another dimension than the targets, sources without volumes, a
    /// pattern of another shape, sources periodic in another box than the targets.
    pub fn new(
        targets: &'a Particles<'a>,
        sources: &'a Particles<'a>,
        pattern: &'a Arc<Pattern>,
        kernel: &'a Kernel,
        h: impl Into<Smoothing<'a>>,
    ) -> Result<Assembly<'a>, SphError> {
        let h = h.into();
        if let Smoothing::PerTarget(hs) = h {
            if hs.len() != targets.len() {
                return Err(SphError::invalid("h", format!("has {} values for {} targets", hs.len(), targets.len())));
            }
            if let Some(i) = hs.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(SphError::invalid("h", format!("must be finite and > 0, got {} at target {i}", hs[i])));
            }
        }
        check_h(h.largest())?;
        if kernel.dim() != targets.dim() || sources.dim() != targets.dim() {
            return Err(SphError::invalid(
                "kernel",
                format!("is {}D but the particles are {}D", kernel.dim(), targets.dim()),
            ));
        }
        if !sources.has_volumes() {
            return Err(SphError::invalid("sources", "need volumes (Particles::with_volumes)"));
        }
        if pattern.nrows() != targets.len() || pattern.ncols() != sources.len() {
            return Err(SphError::invalid(
                "pattern",
                format!(
                    "is {} x {}, but there are {} targets and {} sources",
                    pattern.nrows(),
                    pattern.ncols(),
                    targets.len(),
                    sources.len()
                ),
            ));
        }
        if targets.period() != sources.period() {
            return Err(SphError::invalid("sources", "are periodic in another box than the targets"));
        }
        Ok(Assembly { targets, sources, pattern, kernel, h })
    }

    /// The particles the rows belong to.
    pub fn targets(&self) -> &'a Particles<'a> {
        self.targets
    }

    /// The particles the columns belong to.
    pub fn sources(&self) -> &'a Particles<'a> {
        self.sources
    }

    /// The neighbours of each target among the sources: the results' pattern.
    pub fn pattern(&self) -> &'a Arc<Pattern> {
        self.pattern
    }

    /// The kernel.
    pub fn kernel(&self) -> &'a Kernel {
        self.kernel
    }

    /// The smoothing length of each row.
    pub fn h(&self) -> Smoothing<'a> {
        self.h
    }

    /// The kernel sums of `form`: one matrix, or one per axis for the gradient.
    ///
    /// Errors: `InvalidArgument` for an h per target (these forms take one h), for the
    /// Brookshaw form sources that do not start with the targets (its diagonal is column i) or
    /// an `eta` that is not finite and > 0, or for non-finite entries (the kernel's
    /// normalisation overflowing at extreme h); `OutOfMemory`; `Interrupted`.
    pub fn pairwise(&self, form: PairwiseForm, options: &AssemblyOptions<'_>) -> Result<Vec<CsrMatrix>, SphError> {
        let h = self.uniform_h("the kernel-sum forms")?;
        if let PairwiseForm::Brookshaw { eta } = form {
            self.check_diagonal()?;
            if !(eta.is_finite() && eta > 0.0) {
                return Err(SphError::invalid("eta", format!("must be finite and > 0, got {eta}")));
            }
        }
        let values = self.dispatch(pairwise::Values { assembly: self, form, h, interrupt: options.interrupt })?;
        values.into_iter().map(|v| CsrMatrix::new(self.pattern.clone(), v)).collect()
    }

    /// The gradient with the Bonet & Lok (1999) correction: one matrix per axis. The sources
    /// must start with the targets (the diagonal is column i).
    ///
    /// Errors: `InvalidArgument` as [`Assembly::pairwise`]; `InsufficientNeighbours` (the
    /// lowest such target) where the correction matrix is singular; `OutOfMemory`;
    /// `Interrupted`.
    pub fn bonet_lok_gradient(&self, options: &AssemblyOptions<'_>) -> Result<Vec<CsrMatrix>, SphError> {
        let h = self.uniform_h("the Bonet-Lok gradient")?;
        self.check_diagonal()?;
        let mats = self.dispatch(bonet_lok::Gradient { assembly: self, h, interrupt: options.interrupt })?;
        for m in &mats {
            check_finite(m.data(), h)?;
        }
        Ok(mats)
    }

    /// The rows of `functionals` (one for every row, or one per target) at every target,
    /// exact for every polynomial up to `options.degree`, on the assembly's pattern.
    ///
    /// Errors: `InvalidArgument` for a degree outside `order..=MAX_DEGREE` (`order` the
    /// functionals' highest derivative), a non-finite coefficient or a per-row list of the
    /// wrong length; `InsufficientNeighbours` naming the lowest target whose neighbours cannot
    /// carry the correction; `OutOfMemory`; `Interrupted`.
    pub fn reproducing<'f>(
        &self,
        functionals: impl Into<RowFunctionals<'f>>,
        options: &ReproducingOptions<'_>,
    ) -> Result<CsrMatrix, SphError> {
        let mut values = try_zeros(self.pattern.nnz(), "operator values")?;
        reproducing::fill(self, None, functionals.into(), options, true, &mut values)?;
        CsrMatrix::new(self.pattern.clone(), values)
    }

    /// As [`Assembly::reproducing`], at the targets `rows` only: row `k` of the result belongs
    /// to target `rows[k]`, on the neighbours of the pattern's row `rows[k]` (a pattern of the
    /// result's own), with the functional of row `k` when there is one per row.
    ///
    /// Errors as [`Assembly::reproducing`]; also `InvalidArgument` for a row out of range. A
    /// particle named in an error is a target index (`rows[k]`).
    pub fn reproducing_rows<'f>(
        &self,
        rows: &[usize],
        functionals: impl Into<RowFunctionals<'f>>,
        options: &ReproducingOptions<'_>,
    ) -> Result<CsrMatrix, SphError> {
        let selected = Arc::new(self.pattern.select_rows(rows)?);
        let mut values = try_zeros(selected.nnz(), "operator values")?;
        reproducing::fill(self, Some(rows), functionals.into(), options, true, &mut values)?;
        CsrMatrix::new(selected, values)
    }

    /// `work` compiled for the particles' dimension (1, 2 or 3, checked by `Particles`): the
    /// assembly's one match on it.
    pub(super) fn dispatch<W: PerDimension>(&self, work: W) -> W::Output {
        match self.targets.dim() {
            1 => work.run::<1>(),
            2 => work.run::<2>(),
            _ => work.run::<3>(),
        }
    }

    /// The one h of every row, or an error naming the forms that need one.
    fn uniform_h(&self, forms: &str) -> Result<f64, SphError> {
        match self.h {
            Smoothing::Uniform(h) => Ok(h),
            Smoothing::PerTarget(_) => Err(SphError::invalid("h", format!("{forms} take one h for every row"))),
        }
    }

    /// For the forms that weight the diagonal: the targets must be the first sources.
    fn check_diagonal(&self) -> Result<(), SphError> {
        if self.sources.len() < self.targets.len() {
            return Err(SphError::invalid(
                "sources",
                "must start with the targets for a form that weights the diagonal",
            ));
        }
        Ok(())
    }
}
