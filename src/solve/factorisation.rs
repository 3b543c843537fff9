//! [`Factorisation`]: one factorised matrix that solves many right-hand sides and refactorises
//! new values on the same pattern without redoing the symbolic analysis; and [`Factors`], the
//! factors alone, which a one-shot [`super::solve`] uses without copying the matrix.

use faer::MatMut;

use super::band::{bandwidths, BandLu};
use super::condition::{estimate_inverse_norm_1, InverseOperator};
use super::csc::CscMatrix;
use super::dense::DenseLu;
use super::ordering::ColumnOrdering;
use super::sparse::{LuKernel, SparseCholesky, SparseLu};
use super::workspace::reserve_dense_workspace;
use super::{Norms, SolveMethod};
use crate::error::SphError;
use crate::sparse::SquareView;

/// Relative tolerance of the symmetry check before a Cholesky factorisation:
/// `|a_ij - a_ji| <= SYMMETRY_TOLERANCE * max |a|`.
pub const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// The factors, with the CSC copy the sparse ones need (faer factorises compressed columns;
/// the copy also maps refactorised CSR values to their slots).
#[derive(Debug)]
enum Kind {
    Dense(DenseLu),
    Band(BandLu),
    SparseLu(Box<SparseLu>, CscMatrix),
    Cholesky(Box<SparseCholesky>, CscMatrix),
}

/// The factors of `D A` (`D` the optional row scales), with its norms: everything a solve,
/// a condition estimate and a backward error need but the matrix itself.
#[derive(Debug)]
pub(crate) struct Factors {
    method: SolveMethod,
    n: usize,
    norms: Norms,
    kind: Kind,
}

impl Factors {
    /// Factorises `D A`, `D = diag(scale)` (identity when `None`), with `method` (`Auto`: see
    /// [`SolveMethod::resolve`]).
    pub(crate) fn new(
        matrix: &SquareView<'_>,
        scale: Option<&[f64]>,
        method: SolveMethod,
        kernel: LuKernel,
        ordering: &ColumnOrdering,
    ) -> Result<Factors, SphError> {
        if let ColumnOrdering::Given(perm) = ordering {
            super::ordering::check_permutation(perm, matrix.n())?;
        }
        let (kl, ku, widest) = bandwidths(matrix);
        let method = method.resolve(matrix.n(), (kl, ku), widest);
        if method != SolveMethod::BandLu {
            reserve_dense_workspace()?;
        }
        let sparse_norms = |csc: &CscMatrix| Norms { one: csc.norm_1(), inf: csc.norm_inf() };
        let (kind, norms) = match method {
            SolveMethod::DenseLu => {
                let (lu, norms) = DenseLu::factorise(matrix, scale)?;
                (Kind::Dense(lu), norms)
            }
            SolveMethod::BandLu => {
                let (lu, norms) = BandLu::factorise(matrix, scale, kl, ku)?;
                (Kind::Band(lu), norms)
            }
            SolveMethod::SparseLu => {
                let csc = CscMatrix::from_csr(matrix, scale);
                let lu = SparseLu::factorise(csc.as_faer(), kernel, ordering)?;
                let norms = sparse_norms(&csc);
                (Kind::SparseLu(Box::new(lu), csc), norms)
            }
            SolveMethod::Cholesky => {
                let csc = CscMatrix::from_csr(matrix, scale);
                check_symmetric(&csc)?;
                let llt = SparseCholesky::factorise(csc.as_faer())?;
                let norms = sparse_norms(&csc);
                (Kind::Cholesky(Box::new(llt), csc), norms)
            }
            SolveMethod::Auto => unreachable!("resolved above"),
        };
        Ok(Factors { method, n: matrix.n(), norms, kind })
    }

    /// Refactorises new values on the pattern the factors were built from (checked by the
    /// caller), reusing the symbolic analysis.
    fn refactorise(&mut self, matrix: &SquareView<'_>) -> Result<(), SphError> {
        match &mut self.kind {
            Kind::Dense(lu) => (*lu, self.norms) = DenseLu::factorise(matrix, None)?,
            Kind::Band(lu) => {
                let (kl, ku, _) = bandwidths(matrix);
                (*lu, self.norms) = BandLu::factorise(matrix, None, kl, ku)?;
            }
            Kind::SparseLu(lu, csc) => {
                // in place: no copy of the CSC (after a failure the factors are unusable
                // whatever the values kept, so the old ones need not survive)
                csc.set_values(matrix.data());
                self.norms = Norms { one: csc.norm_1(), inf: csc.norm_inf() };
                lu.refactorise(csc.as_faer())?;
            }
            Kind::Cholesky(llt, csc) => {
                let mut updated = csc.clone();
                updated.set_values(matrix.data());
                check_symmetric(&updated)?;
                llt.refactorise(updated.as_faer())?;
                self.norms = Norms { one: updated.norm_1(), inf: updated.norm_inf() };
                *csc = updated;
            }
        }
        Ok(())
    }

    pub(crate) fn method(&self) -> SolveMethod {
        self.method
    }

    pub(crate) fn ordering(&self) -> Option<&ColumnOrdering> {
        match &self.kind {
            Kind::SparseLu(lu, _) => Some(lu.ordering()),
            _ => None,
        }
    }

    fn fill(&self) -> Option<usize> {
        match &self.kind {
            Kind::SparseLu(lu, _) => Some(lu.fill()),
            _ => None,
        }
    }

    fn is_supernodal(&self) -> Option<bool> {
        match &self.kind {
            Kind::SparseLu(lu, _) => Some(lu.is_supernodal()),
            _ => None,
        }
    }

    pub(crate) fn norms(&self) -> Norms {
        self.norms
    }

    /// `x` (holding `nrhs` right-hand sides column after column) overwritten by the solutions
    /// of the factored system, or of its transpose.
    pub(crate) fn solve_in_place(&self, x: &mut [f64], nrhs: usize, transpose: bool) {
        let n = self.n;
        match &self.kind {
            Kind::Band(lu) => {
                for col in x.chunks_exact_mut(n) {
                    if transpose {
                        lu.solve_transpose_in_place(col);
                    } else {
                        lu.solve_in_place(col);
                    }
                }
            }
            Kind::Dense(lu) if transpose => {
                lu.solve_transpose_in_place(MatMut::from_column_major_slice_mut(x, n, nrhs))
            }
            Kind::Dense(lu) => lu.solve_in_place(MatMut::from_column_major_slice_mut(x, n, nrhs)),
            Kind::SparseLu(lu, _) if transpose => {
                lu.solve_transpose_in_place(MatMut::from_column_major_slice_mut(x, n, nrhs))
            }
            Kind::SparseLu(lu, _) => lu.solve_in_place(MatMut::from_column_major_slice_mut(x, n, nrhs)),
            Kind::Cholesky(llt, _) => llt.solve_in_place(MatMut::from_column_major_slice_mut(x, n, nrhs)),
        }
    }

    /// Estimate of the 1-norm condition number of the factored matrix (a lower bound; infinite
    /// when a solve meets a zero pivot).
    pub(crate) fn condition_estimate(&self) -> f64 {
        let inv = estimate_inverse_norm_1(self);
        if inv.is_finite() {
            self.norms.one * inv
        } else {
            f64::INFINITY
        }
    }
}

impl InverseOperator for Factors {
    fn dim(&self) -> usize {
        self.n
    }
    fn solve_in_place(&self, x: &mut [f64]) {
        Factors::solve_in_place(self, x, 1, false);
    }
    fn solve_transpose_in_place(&self, x: &mut [f64]) {
        Factors::solve_in_place(self, x, 1, true);
    }
}

/// `max_k ||D (b_k - A x_k)||_inf / (||D A||_inf ||x_k||_inf + ||D b_k||_inf)` over the
/// columns: the normwise backward error (Rigal & Gaches 1967) of the system scaled by `D =
/// diag(scale)` (identity when `None`), `norm_inf` being `||D A||_inf`. 0 when both `b` and `x`
/// are zero.
pub(crate) fn backward_error(
    a: &SquareView<'_>,
    scale: Option<&[f64]>,
    norm_inf: f64,
    x: &[f64],
    rhs: &[f64],
    nrhs: usize,
) -> f64 {
    let n = a.n();
    let mut ax = vec![0.0; n];
    let mut worst: f64 = 0.0;
    let d = |i: usize| scale.map_or(1.0, |s| s[i]);
    for k in 0..nrhs {
        let (xk, bk) = (&x[k * n..(k + 1) * n], &rhs[k * n..(k + 1) * n]);
        a.matvec(xk, &mut ax);
        let r = (0..n).fold(0.0f64, |m, i| m.max((d(i) * (bk[i] - ax[i])).abs()));
        let b_inf = (0..n).fold(0.0f64, |m, i| m.max((d(i) * bk[i]).abs()));
        let x_inf = xk.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let eta = if r == 0.0 { 0.0 } else { r / (norm_inf * x_inf + b_inf) };
        worst = worst.max(if eta.is_nan() { f64::INFINITY } else { eta });
    }
    worst
}

/// A factorised square matrix `A` (dense LU, band LU, sparse LU or sparse Cholesky), kept with
/// a copy of `A` for backward errors and for [`Factorisation::refactorise`].
///
/// ```
/// use sphkit::solve::{Factorisation, SolveMethod};
/// use sphkit::sparse::SquareView;
/// // the 1D Dirichlet Laplacian [[2,-1,0],[-1,2,-1],[0,-1,2]]
/// let indptr = [0, 2, 5, 7];
/// let indices = [0, 1, 0, 1, 2, 1, 2];
/// let data = [2.0, -1.0, -1.0, 2.0, -1.0, -1.0, 2.0];
/// let a = SquareView::try_new(3, &indptr, &indices, &data).unwrap();
/// let f = Factorisation::new(&a, SolveMethod::SparseLu).unwrap();
/// let x = f.solve(&[1.0, 0.0, 1.0], 1).unwrap();
/// assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-14));
/// ```
#[derive(Debug)]
pub struct Factorisation {
    factors: Factors,
    kernel: LuKernel,
    /// `A` as given (CSR), for the backward error and the pattern check of `refactorise`.
    indptr: Vec<usize>,
    indices: Vec<usize>,
    data: Vec<f64>,
}

impl Factorisation {
    /// Factorises `matrix` with `method` (`Auto`: see [`SolveMethod::resolve`]).
    ///
    /// Errors: `Singular` for a structurally singular matrix or a zero pivot (dense, band);
    /// `InvalidArgument` (argument `method`) for Cholesky on a matrix that is not symmetric or
    /// not positive definite; `OutOfMemory` when the factors do not fit.
    pub fn new(matrix: &SquareView<'_>, method: SolveMethod) -> Result<Factorisation, SphError> {
        Self::with_kernel(matrix, method, LuKernel::Auto)
    }

    /// As [`Factorisation::new`], choosing faer's sparse LU kernel (only used by `SparseLu`).
    pub fn with_kernel(
        matrix: &SquareView<'_>,
        method: SolveMethod,
        kernel: LuKernel,
    ) -> Result<Factorisation, SphError> {
        Self::with_ordering(matrix, method, kernel, &ColumnOrdering::Auto)
    }

    /// As [`Factorisation::with_kernel`], choosing the sparse LU's column ordering too (only
    /// used by `SparseLu`; a `Given` permutation is checked against the order of `matrix`).
    pub fn with_ordering(
        matrix: &SquareView<'_>,
        method: SolveMethod,
        kernel: LuKernel,
        ordering: &ColumnOrdering,
    ) -> Result<Factorisation, SphError> {
        let factors = Factors::new(matrix, None, method, kernel, ordering)?;
        Ok(Factorisation {
            factors,
            kernel,
            indptr: matrix.indptr().to_vec(),
            indices: matrix.indices().to_vec(),
            data: matrix.data().to_vec(),
        })
    }

    /// Refactorises a matrix with exactly the same CSR pattern (`indptr` and `indices`) as the
    /// one this was built from, reusing the ordering and symbolic analysis.
    pub fn refactorise(&mut self, matrix: &SquareView<'_>) -> Result<(), SphError> {
        if matrix.indptr() != self.indptr.as_slice() || matrix.indices() != self.indices.as_slice() {
            return Err(SphError::invalid(
                "matrix",
                "refactorise needs the same sparsity pattern (indptr and indices) as the original matrix; \
                 build a new Factorisation for a new pattern",
            ));
        }
        self.factors.refactorise(matrix)?;
        self.data.copy_from_slice(matrix.data());
        Ok(())
    }

    /// True when `indptr` and `indices` (any integer type, e.g. numpy's int64) are the CSR
    /// pattern this was built from: compared in place, without a converted copy.
    pub fn has_pattern<T: Copy + TryInto<usize>>(&self, indptr: &[T], indices: &[T]) -> bool {
        fn same<T: Copy + TryInto<usize>>(given: &[T], kept: &[usize]) -> bool {
            given.len() == kept.len() && given.iter().zip(kept).all(|(&g, &k)| g.try_into().ok() == Some(k))
        }
        same(indptr, &self.indptr) && same(indices, &self.indices)
    }

    /// [`Factorisation::refactorise`] with new values (`data`, in the CSR order of the kept
    /// pattern, every entry finite) on the kept pattern: what a time loop calls.
    pub fn refactorise_values(&mut self, data: &[f64]) -> Result<(), SphError> {
        let (n, indptr, indices) =
            (self.factors.n, std::mem::take(&mut self.indptr), std::mem::take(&mut self.indices));
        let result = match SquareView::try_new(n, &indptr, &indices, data) {
            Ok(view) => self.factors.refactorise(&view),
            Err(e) => Err(e),
        };
        (self.indptr, self.indices) = (indptr, indices);
        result?;
        self.data.copy_from_slice(data);
        Ok(())
    }

    fn matrix(&self) -> SquareView<'_> {
        SquareView::trusted(self.factors.n, &self.indptr, &self.indices, &self.data)
    }

    /// The order of `A`.
    pub fn n(&self) -> usize {
        self.factors.n
    }

    /// The method actually used (never `Auto`).
    pub fn method(&self) -> SolveMethod {
        self.factors.method()
    }

    /// The sparse LU kernel requested (meaningful for `SparseLu` only).
    pub fn lu_kernel(&self) -> LuKernel {
        self.kernel
    }

    /// The column ordering the sparse LU used (`Auto` resolved); `None` for other methods.
    pub fn ordering(&self) -> Option<&ColumnOrdering> {
        self.factors.ordering()
    }

    /// Whether the sparse LU runs faer's supernodal kernel; `None` for other methods.
    pub fn is_supernodal(&self) -> Option<bool> {
        self.factors.is_supernodal()
    }

    /// Entries of the sparse LU's `L + U` (the predicted bound the supernodal kernel stores, or
    /// the simplicial factors' entries); `None` for other methods.
    pub fn fill(&self) -> Option<usize> {
        self.factors.fill()
    }

    /// `||A||_1`, the largest absolute column sum.
    pub fn norm_1(&self) -> f64 {
        self.factors.norms().one
    }

    /// `||A||_inf`, the largest absolute row sum.
    pub fn norm_inf(&self) -> f64 {
        self.factors.norms().inf
    }

    /// Solves `A X = B` for `nrhs` right-hand sides stored column after column in `rhs`
    /// (length `n * nrhs`), returning `X` in the same layout. The solution is not checked here:
    /// [`super::solve`] checks it (finite, condition estimate, backward error).
    pub fn solve(&self, rhs: &[f64], nrhs: usize) -> Result<Vec<f64>, SphError> {
        let mut x = check_rhs(self.n(), rhs, nrhs)?;
        reserve_dense_workspace()?; // this call may run on other threads than the factorisation
        self.factors.solve_in_place(&mut x, nrhs, false);
        Ok(x)
    }

    /// Solves `A^T X = B`, layout as in [`Factorisation::solve`].
    pub fn solve_transpose(&self, rhs: &[f64], nrhs: usize) -> Result<Vec<f64>, SphError> {
        let mut x = check_rhs(self.n(), rhs, nrhs)?;
        reserve_dense_workspace()?;
        self.factors.solve_in_place(&mut x, nrhs, true);
        Ok(x)
    }

    /// Hager/Higham estimate of `||A^-1||_1` (a lower bound, usually within a factor of 3).
    /// `f64::INFINITY` when a solve meets a zero pivot.
    pub fn inverse_norm_1_estimate(&self) -> f64 {
        estimate_inverse_norm_1(&self.factors)
    }

    /// Estimate of the 1-norm condition number `||A||_1 ||A^-1||_1` (a lower bound).
    pub fn condition_estimate(&self) -> f64 {
        self.factors.condition_estimate()
    }

    /// `max_k ||b_k - A x_k||_inf / (||A||_inf ||x_k||_inf + ||b_k||_inf)` over the columns: the
    /// normwise backward error (Rigal & Gaches 1967). 0 when both `b` and `x` are zero.
    pub fn backward_error(&self, x: &[f64], rhs: &[f64], nrhs: usize) -> f64 {
        backward_error(&self.matrix(), None, self.norm_inf(), x, rhs, nrhs)
    }
}

/// A copy of `rhs` after checking its length (`n * nrhs`) and values (finite).
pub(crate) fn check_rhs(n: usize, rhs: &[f64], nrhs: usize) -> Result<Vec<f64>, SphError> {
    if nrhs == 0 || Some(rhs.len()) != n.checked_mul(nrhs) {
        return Err(SphError::invalid("rhs", format!("must hold n * nrhs = {n} * {nrhs} values, got {}", rhs.len())));
    }
    if let Some(p) = rhs.iter().position(|v| !v.is_finite()) {
        return Err(SphError::invalid(
            "rhs",
            format!("entry {} of column {} is {}: must be finite", p % n, p / n, rhs[p]),
        ));
    }
    Ok(rhs.to_vec())
}

fn check_symmetric(a: &CscMatrix) -> Result<(), SphError> {
    let tol = SYMMETRY_TOLERANCE * a.max_abs();
    for j in 0..a.n {
        for q in a.col_ptr[j]..a.col_ptr[j + 1] {
            let i = a.row_idx[q];
            if i > j && (a.values[q] - a.get(j, i)).abs() > tol {
                return Err(SphError::invalid(
                    "method",
                    format!(
                        "Cholesky needs a symmetric matrix, but A[{i}, {j}] = {} and A[{j}, {i}] = {}; \
                         use the sparse LU instead",
                        a.values[q],
                        a.get(j, i)
                    ),
                ));
            }
        }
        // Entries stored only above the diagonal have an implicit zero partner below it.
        for q in a.col_ptr[j]..a.col_ptr[j + 1] {
            let i = a.row_idx[q];
            if i < j && a.values[q].abs() > tol && a.get(j, i) == 0.0 {
                return Err(SphError::invalid(
                    "method",
                    format!("Cholesky needs a symmetric matrix, but A[{i}, {j}] = {} and A[{j}, {i}] = 0; use the sparse LU instead", a.values[q]),
                ));
            }
        }
    }
    Ok(())
}

/// What a sparse LU of `matrix` would cost under `ordering` (the pattern analysed, nothing
/// factorised): faer's predicted flops and entries of `L + U` ([`super::LuPrediction`]).
///
/// Errors: `InvalidArgument` for a bad permutation; `OutOfMemory`.
pub fn predict_sparse_lu(matrix: &SquareView<'_>, ordering: &ColumnOrdering) -> Result<super::LuPrediction, SphError> {
    let csc = CscMatrix::from_csr(matrix, None);
    super::sparse::predict(csc.as_faer(), ordering)
}
