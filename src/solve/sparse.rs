//! Sparse LU (faer's supernodal/simplicial LU with COLAMD ordering and partial pivoting) and
//! sparse Cholesky (AMD ordering), each split into a symbolic analysis of the pattern, kept
//! for reuse, and a numeric factorisation of the values.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::prelude::*;
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, LuSymbolicParams, NumericLu, SymbolicLu};
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::linalg::{LltError, LuError, SupernodalThreshold};
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut, Side};

use super::singular;
use crate::error::SphError;

/// Which LU kernel faer uses; `Auto` lets faer pick from the predicted flop count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LuKernel {
    /// faer's choice (supernodal when the flops per nonzero are high enough).
    #[default]
    Auto,
    /// Left-looking column-by-column LU (best for very sparse factors, e.g. banded 1D).
    Simplicial,
    /// Supernodal LU with dense BLAS-3 blocks (best with more fill, e.g. 2D/3D).
    Supernodal,
}

impl LuKernel {
    fn threshold(self) -> SupernodalThreshold {
        match self {
            LuKernel::Auto => SupernodalThreshold::AUTO,
            LuKernel::Simplicial => SupernodalThreshold::FORCE_SIMPLICIAL,
            LuKernel::Supernodal => SupernodalThreshold::FORCE_SUPERNODAL,
        }
    }
}

fn oom(what: &str) -> SphError {
    SphError::OutOfMemory { what: what.to_string() }
}

fn from_faer(e: faer::sparse::FaerError, what: &str) -> SphError {
    match e {
        faer::sparse::FaerError::OutOfMemory => oom(what),
        other => SphError::invalid("matrix", format!("{what} failed: {other:?}")),
    }
}

/// Sparse `P A Q = L U` with the column ordering and elimination structure kept for reuse.
#[derive(Debug)]
pub struct SparseLu {
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
}

impl SparseLu {
    /// Orders the columns (COLAMD) and analyses the pattern of `a`, then factorises it.
    pub fn factorise(a: SparseColMatRef<'_, usize, f64>, kernel: LuKernel) -> Result<SparseLu, SphError> {
        let params = LuSymbolicParams { supernodal_flop_ratio_threshold: kernel.threshold(), ..Default::default() };
        let symbolic =
            factorize_symbolic_lu(a.symbolic(), params).map_err(|e| from_faer(e, "the sparse LU analysis"))?;
        let mut lu = SparseLu { symbolic, numeric: NumericLu::new() };
        lu.refactorise(a)?;
        Ok(lu)
    }

    /// Factorises new values on the pattern analysed before (the symbolic part is reused).
    pub fn refactorise(&mut self, a: SparseColMatRef<'_, usize, f64>) -> Result<(), SphError> {
        let par = faer::get_global_parallelism();
        let req = self.symbolic.factorize_numeric_lu_scratch::<f64>(par, Default::default());
        let mut mem = MemBuffer::try_new(req).map_err(|_| oom("the sparse LU workspace"))?;
        self.symbolic
            .factorize_numeric_lu(&mut self.numeric, a, par, MemStack::new(&mut mem), Default::default())
            .map(|_| ())
            .map_err(|e| match e {
                LuError::SymbolicSingular { index } => singular(format!(
                    "the matrix is structurally singular (no pivot available at elimination step {index}: \
                     some rows or columns have no usable entries)"
                )),
                LuError::Generic(e) => from_faer(e, "the sparse LU factorisation"),
            })
    }

    fn lu_ref(&self) -> LuRef<'_, usize, f64> {
        LuRef::new_unchecked(&self.symbolic, &self.numeric)
    }

    /// Solves `A X = B` in place.
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        let par = faer::get_global_parallelism();
        let req = self.symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), par);
        let mut mem = MemBuffer::new(req);
        self.lu_ref().solve_in_place_with_conj(Conj::No, rhs, par, MemStack::new(&mut mem));
    }

    /// Solves `A^T X = B` in place.
    pub fn solve_transpose_in_place(&self, rhs: MatMut<'_, f64>) {
        let par = faer::get_global_parallelism();
        let req = self.symbolic.solve_transpose_in_place_scratch::<f64>(rhs.ncols(), par);
        let mut mem = MemBuffer::new(req);
        self.lu_ref().solve_transpose_in_place_with_conj(Conj::No, rhs, par, MemStack::new(&mut mem));
    }
}

/// Sparse `P A P^T = L L^T` of a symmetric positive definite matrix (only the lower triangle
/// is read: callers check symmetry first).
#[derive(Debug)]
pub struct SparseCholesky {
    symbolic: SymbolicLlt<usize>,
    llt: Llt<usize, f64>,
}

impl SparseCholesky {
    /// Orders (AMD) and analyses the pattern of `a`, then factorises it.
    pub fn factorise(a: SparseColMatRef<'_, usize, f64>) -> Result<SparseCholesky, SphError> {
        let symbolic = SymbolicLlt::try_new(a.symbolic(), Side::Lower)
            .map_err(|e| from_faer(e, "the sparse Cholesky analysis"))?;
        let llt = Self::numeric(symbolic.clone(), a)?;
        Ok(SparseCholesky { symbolic, llt })
    }

    fn numeric(symbolic: SymbolicLlt<usize>, a: SparseColMatRef<'_, usize, f64>) -> Result<Llt<usize, f64>, SphError> {
        Llt::try_new_with_symbolic(symbolic, a, Side::Lower).map_err(|e| match e {
            LltError::Numeric(faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }) => {
                SphError::invalid(
                    "method",
                    format!(
                        "Cholesky needs a symmetric positive definite matrix, but pivot {index} (in the \
                         fill-reducing order) is not positive: the matrix is indefinite or singular; \
                         use the sparse LU instead"
                    ),
                )
            }
            LltError::Generic(e) => from_faer(e, "the sparse Cholesky factorisation"),
        })
    }

    /// Factorises new values on the pattern analysed before.
    pub fn refactorise(&mut self, a: SparseColMatRef<'_, usize, f64>) -> Result<(), SphError> {
        self.llt = Self::numeric(self.symbolic.clone(), a)?;
        Ok(())
    }

    /// Solves `A X = B` in place (also `A^T X = B`: `A` is symmetric).
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.llt.solve_in_place(rhs);
    }
}
