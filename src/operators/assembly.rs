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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;
    use crate::kernels::{KernelName, KernelSpec};
    use crate::operators::Functional;

    /// A jittered lattice of `side^dim` points in [0, 1) with random volumes, periodic with
    /// box length 1 or open, and the pattern of the points among themselves (minimum images)
    /// within `radius`, by brute force.
    struct Layout {
        points: Vec<f64>,
        volumes: Vec<f64>,
        dim: usize,
        periodic: bool,
        pattern: Arc<Pattern>,
    }

    impl Layout {
        fn new(dim: usize, side: usize, radius: f64, periodic: bool) -> Layout {
            let mut rng = rand::rngs::StdRng::seed_from_u64(dim as u64 + 10 * periodic as u64);
            let dx = 1.0 / side as f64;
            let n = side.pow(dim as u32);
            let points: Vec<f64> = (0..n * dim)
                .map(|k| {
                    let lattice = ((k / dim) / side.pow((k % dim) as u32) % side) as f64 * dx;
                    (lattice + 0.4 * dx * rng.random_range(-0.5..0.5)).rem_euclid(1.0)
                })
                .collect();
            let volumes = (0..n).map(|_| rng.random_range(0.7..1.3) * dx.powi(dim as i32)).collect();
            let mut layout = Layout {
                points,
                volumes,
                dim,
                periodic,
                pattern: Arc::new(Pattern::try_new(0, vec![0], vec![]).unwrap()),
            };
            let (mut indptr, mut indices) = (vec![0], Vec::new());
            for i in 0..n {
                indices.extend(
                    (0..n).filter(|&j| layout.offset(i, j).iter().map(|d| d * d).sum::<f64>() <= radius * radius),
                );
                indptr.push(indices.len());
            }
            layout.pattern = Arc::new(Pattern::try_new(n, indptr, indices).unwrap());
            layout
        }

        fn particles(&self) -> Particles<'_> {
            let p = Particles::new(&self.points, self.dim).unwrap().with_volumes(&self.volumes).unwrap();
            if self.periodic {
                p.periodic([1.0; 3]).unwrap()
            } else {
                p
            }
        }

        /// x_i - x_j, folded to the minimum image when periodic.
        fn offset(&self, i: usize, j: usize) -> Vec<f64> {
            (0..self.dim)
                .map(|a| {
                    let d = self.points[i * self.dim + a] - self.points[j * self.dim + a];
                    if self.periodic {
                        d - d.round()
                    } else {
                        d
                    }
                })
                .collect()
        }
    }

    #[test]
    fn the_kernel_sums_have_the_same_bits_on_the_baseline_and_avx2_paths() {
        use std::sync::atomic::Ordering;
        for (dim, side) in [(1, 40), (2, 12), (3, 6)] {
            for periodic in [false, true] {
                let kernel = Kernel::new(&KernelSpec::new(KernelName::CubicBSpline), dim).unwrap();
                let h = 1.3 / side as f64;
                let l = Layout::new(dim, side, kernel.support() * h, periodic);
                let p = l.particles();
                let assembly = Assembly::new(&p, &p, &l.pattern, &kernel, h).unwrap();
                for form in [
                    PairwiseForm::Interpolation { shepard: true },
                    PairwiseForm::Gradient,
                    PairwiseForm::DirectLaplacian,
                    PairwiseForm::Brookshaw { eta: 0.1 },
                ] {
                    let fast = assembly.pairwise(form, &AssemblyOptions::default()).unwrap();
                    crate::simd::FORCE_BASELINE.store(true, Ordering::Relaxed);
                    let baseline = assembly.pairwise(form, &AssemblyOptions::default());
                    crate::simd::FORCE_BASELINE.store(false, Ordering::Relaxed);
                    let bits = |ms: &[CsrMatrix]| -> Vec<u64> {
                        ms.iter().flat_map(|m| m.data().iter().map(|v| v.to_bits())).collect()
                    };
                    assert_eq!(bits(&fast), bits(&baseline.unwrap()), "{dim}D periodic {periodic} {form:?}");
                }
            }
        }
    }

    #[test]
    fn the_kernel_sums_are_their_formulas() {
        for (dim, side) in [(1, 40), (2, 12), (3, 6)] {
            for periodic in [false, true] {
                let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), dim).unwrap();
                let h = 1.5 / side as f64;
                let l = Layout::new(dim, side, kernel.support() * h, periodic);
                let p = l.particles();
                let assembly = Assembly::new(&p, &p, &l.pattern, &kernel, h).unwrap();
                let on = |form| assembly.pairwise(form, &AssemblyOptions::default()).unwrap();
                let interpolation = on(PairwiseForm::Interpolation { shepard: false });
                let shepard = on(PairwiseForm::Interpolation { shepard: true });
                let gradient = on(PairwiseForm::Gradient);
                let direct = on(PairwiseForm::DirectLaplacian);
                let eta = 0.1;
                let brookshaw = on(PairwiseForm::Brookshaw { eta });
                assert_eq!(gradient.len(), dim);
                let close = |got: f64, want: f64, size: f64, what: &str| {
                    assert!((got - want).abs() <= 1e-12 * size, "{dim}D periodic {periodic} {what}: {got} vs {want}");
                };
                for i in 0..p.len() {
                    let cols = l.pattern.row(i);
                    let r = |j: usize| l.offset(i, j).iter().map(|d| d * d).sum::<f64>().sqrt();
                    let w = |order: usize, j: usize| kernel.eval(r(j), h, order);
                    let sum: f64 = cols.iter().map(|&j| l.volumes[j] * w(0, j)).sum();
                    let mut off = 0.0;
                    for (e, &j) in cols.iter().enumerate() {
                        let v = l.volumes[j];
                        let size = v * kernel.eval(0.0, h, 0) / (h * h);
                        close(interpolation[0].row(i).1[e], v * w(0, j), size, "interpolation");
                        close(shepard[0].row(i).1[e], v * w(0, j) / sum, 1.0, "shepard");
                        for (a, g) in gradient.iter().enumerate() {
                            let want = if r(j) > 0.0 { v * w(1, j) * l.offset(i, j)[a] / r(j) } else { 0.0 };
                            close(g.row(i).1[e], want, size * h, "gradient");
                        }
                        let lap = match (dim, r(j) > 0.0) {
                            (1, _) => w(2, j),
                            (_, true) => w(2, j) + (dim as f64 - 1.0) * w(1, j) / r(j),
                            (_, false) => dim as f64 * w(2, j),
                        };
                        close(direct[0].row(i).1[e], v * lap, size, "direct Laplacian");
                        let b = -2.0 * v * r(j) * w(1, j) / (r(j) * r(j) + (eta * h).powi(2));
                        if j != i {
                            close(brookshaw[0].row(i).1[e], b, size, "Brookshaw");
                            off += b;
                        }
                    }
                    let diagonal = cols.iter().position(|&j| j == i).unwrap();
                    close(
                        brookshaw[0].row(i).1[diagonal],
                        -off,
                        10.0 * l.volumes[i] * kernel.eval(0.0, h, 0) / (h * h),
                        "Brookshaw's diagonal",
                    );
                }
            }
        }
    }

    #[test]
    fn the_bonet_lok_gradient_is_exact_for_linear_fields() {
        for (dim, side) in [(1, 30), (2, 10), (3, 5)] {
            let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), dim).unwrap();
            let h = 1.5 / side as f64;
            let l = Layout::new(dim, side, kernel.support() * h, false);
            let p = l.particles();
            let assembly = Assembly::new(&p, &p, &l.pattern, &kernel, h).unwrap();
            let gradient = assembly.bonet_lok_gradient(&AssemblyOptions::default()).unwrap();
            let slope = [0.7, -1.3, 2.1];
            let u: Vec<f64> =
                (0..p.len()).map(|i| 0.4 + (0..dim).map(|a| slope[a] * l.points[i * dim + a]).sum::<f64>()).collect();
            for (a, g) in gradient.iter().enumerate() {
                for i in 0..p.len() {
                    let (cols, vals) = g.row(i);
                    let got: f64 = cols.iter().zip(vals).map(|(&j, v)| v * u[j]).sum();
                    assert!((got - slope[a]).abs() < 1e-9, "{dim}D axis {a} row {i}: {got}");
                }
            }
        }
    }

    #[test]
    fn inconsistent_inputs_are_refused_once_and_by_name() {
        let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 2).unwrap();
        let h = 0.2;
        let l = Layout::new(2, 8, kernel.support() * h, false);
        let p = l.particles();
        let argument = |e: SphError| match e {
            SphError::InvalidArgument { argument, .. } => argument,
            other => panic!("{other:?}"),
        };
        let kernel_1d = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
        assert_eq!(argument(Assembly::new(&p, &p, &l.pattern, &kernel_1d, h).unwrap_err()), "kernel");
        assert_eq!(argument(Assembly::new(&p, &p, &l.pattern, &kernel, f64::NAN).unwrap_err()), "h");
        let bare = Particles::new(&l.points, 2).unwrap();
        assert_eq!(argument(Assembly::new(&p, &bare, &l.pattern, &kernel, h).unwrap_err()), "sources");
        let fewer = Particles::new(&l.points[..20], 2).unwrap();
        assert_eq!(argument(Assembly::new(&fewer, &p, &l.pattern, &kernel, h).unwrap_err()), "pattern");
        let short = vec![h; 3];
        assert_eq!(
            argument(Assembly::new(&p, &p, &l.pattern, &kernel, Smoothing::PerTarget(&short)).unwrap_err()),
            "h"
        );
        // one h per target: the kernel sums refuse it, the reproducing rows take it
        let hs = vec![h; p.len()];
        let varying = Assembly::new(&p, &p, &l.pattern, &kernel, Smoothing::PerTarget(&hs)).unwrap();
        let options = AssemblyOptions::default();
        assert_eq!(argument(varying.pairwise(PairwiseForm::Gradient, &options).unwrap_err()), "h");
        assert_eq!(argument(varying.bonet_lok_gradient(&options).unwrap_err()), "h");
        let lap = Functional::laplacian(2, 1.0, 0.0);
        varying.reproducing(lap, &ReproducingOptions::default()).unwrap();
        let assembly = Assembly::new(&p, &p, &l.pattern, &kernel, h).unwrap();
        assert_eq!(argument(assembly.pairwise(PairwiseForm::Brookshaw { eta: 0.0 }, &options).unwrap_err()), "eta");
        let degree = ReproducingOptions { degree: 1, ..Default::default() };
        assert_eq!(argument(assembly.reproducing(lap, &degree).unwrap_err()), "degree");
        let rows = [0, p.len()];
        assert_eq!(
            argument(assembly.reproducing_rows(&rows, lap, &ReproducingOptions::default()).unwrap_err()),
            "rows"
        );
        let one = [lap];
        assert_eq!(
            argument(assembly.reproducing(one.as_slice(), &ReproducingOptions::default()).unwrap_err()),
            "functionals"
        );
    }
}
