//! Sparse LU (faer's supernodal/simplicial LU with a chosen column ordering and partial pivoting) and
//! sparse Cholesky (AMD ordering), each split into a symbolic analysis of the pattern, kept
//! for reuse, and a numeric factorisation of the values.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::prelude::*;
use faer::sparse::linalg::lu::simplicial::{
    self, factorize_simplicial_numeric_lu, factorize_simplicial_numeric_lu_scratch, SimplicialLu,
};
use faer::sparse::linalg::lu::supernodal::{
    self, factorize_supernodal_numeric_lu, factorize_supernodal_numeric_lu_scratch, factorize_supernodal_symbolic_lu,
    factorize_supernodal_symbolic_lu_scratch, SupernodalLu, SymbolicSupernodalLu,
};
use faer::sparse::linalg::qr;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::linalg::{LltError, LuError, SupernodalThreshold};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Side};

use super::ordering::ColumnOrdering;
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

fn oom(what: &str) -> SphError {
    SphError::OutOfMemory { what: what.to_string() }
}

fn from_faer(e: faer::sparse::FaerError, what: &str) -> SphError {
    match e {
        faer::sparse::FaerError::OutOfMemory => oom(what),
        other => SphError::invalid("matrix", format!("{what} failed: {other:?}")),
    }
}

/// faer's private `LU_SUPERNODAL_RATIO_FACTOR`: supernodal when the predicted flops per
/// factor nonzero exceed `threshold * 40` (the rule of `factorize_symbolic_lu`).
const SUPERNODAL_RATIO_FACTOR: f64 = 40.0;

#[derive(Debug)]
enum Symbolic {
    Simplicial,
    Supernodal(SymbolicSupernodalLu<usize>),
}

#[derive(Debug)]
enum Numeric {
    Simplicial(SimplicialLu<usize, f64>),
    Supernodal(SupernodalLu<usize, f64>),
}

/// Sparse `P A Q = L U` with the column ordering `Q` and the elimination structure kept for
/// reuse; the row permutation `P` comes from partial pivoting.
///
/// This is faer's `factorize_symbolic_lu` with the ordering step taken out, so that `Q` can be
/// COLAMD, the identity or a caller's permutation: column elimination tree, postorder, column
/// counts of `A^T A`, then simplicial or supernodal by the same predicted-flops rule.
#[derive(Debug)]
pub struct SparseLu {
    col_fwd: Vec<usize>,
    col_inv: Vec<usize>,
    ordering: ColumnOrdering,
    symbolic: Symbolic,
    numeric: Numeric,
    row_fwd: Vec<usize>,
    row_inv: Vec<usize>,
    /// `A^T`, which the supernodal kernel reads, with the map from `A`'s value slots to its
    /// own: a refactorisation scatters the new values instead of transposing again.
    transposed: Option<Transposed>,
    /// The numeric factorisation's workspace, kept for the next refactorisation (its pages
    /// are then already touched).
    workspace: Workspace,
    /// Entries of `L + U`: faer's supernodal kernel stores the predicted bound (the Cholesky
    /// factor of `Q^T A^T A Q`), the simplicial one what pivoting fills.
    fill: usize,
}

/// A kept scratch buffer (`MemBuffer` is not `Debug`).
#[derive(Default)]
struct Workspace(Option<(StackReq, MemBuffer)>);

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Workspace").field(&self.0.as_ref().map(|(req, _)| req.size_bytes())).finish()
    }
}

impl Workspace {
    /// The buffer for `req`, reused when the kept one was made for the same request.
    fn get(&mut self, req: StackReq, what: &str) -> Result<&mut MemBuffer, SphError> {
        if self.0.as_ref().is_none_or(|(kept, _)| *kept != req) {
            self.0 = None; // free the old one first
            self.0 = Some((req, scratch(req, what)?));
        }
        Ok(&mut self.0.as_mut().expect("set above").1)
    }
}

fn scratch(req: StackReq, what: &str) -> Result<MemBuffer, SphError> {
    MemBuffer::try_new(req).map_err(|_| oom(what))
}

/// `A^T` (sorted, values included) in its own buffers, and where each value of `A` goes.
#[derive(Debug)]
struct Transposed {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    /// `slot[q]`: the position in `values` of entry `q` of `A` (column-major).
    slot: Vec<usize>,
}

impl Transposed {
    /// A counting sort over the rows of `a` (square, sorted columns): its columns come out
    /// sorted because the columns of `a` are visited in order.
    fn of(a: SparseColMatRef<'_, usize, f64>) -> Result<Transposed, SphError> {
        let (n, nnz) = (a.nrows(), a.compute_nnz());
        let mut col_ptr = crate::memory::try_filled(n + 1, 0usize, "a transpose")?;
        for j in 0..a.ncols() {
            for &i in a.row_idx_of_col_raw(j) {
                col_ptr[i + 1] += 1;
            }
        }
        for i in 0..n {
            col_ptr[i + 1] += col_ptr[i];
        }
        let mut next = col_ptr[..n].to_vec();
        let mut row_idx = crate::memory::try_filled(nnz, 0usize, "a transpose")?;
        let mut slot = crate::memory::try_filled(nnz, 0usize, "a transpose")?;
        let mut q = 0;
        for j in 0..a.ncols() {
            for &i in a.row_idx_of_col_raw(j) {
                row_idx[next[i]] = j;
                slot[q] = next[i];
                next[i] += 1;
                q += 1;
            }
        }
        let values = crate::memory::try_filled(nnz, 0.0, "a transpose")?;
        let mut t = Transposed { n, col_ptr, row_idx, values, slot };
        t.set_values(a);
        Ok(t)
    }

    /// The values of `a` (the pattern this was built from) scattered to their slots.
    fn set_values(&mut self, a: SparseColMatRef<'_, usize, f64>) {
        let mut q = 0;
        for j in 0..a.ncols() {
            for &v in a.val_of_col(j) {
                self.values[self.slot[q]] = v;
                q += 1;
            }
        }
    }

    fn as_faer(&self) -> SparseColMatRef<'_, usize, f64> {
        let symbolic = SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx);
        SparseColMatRef::new(symbolic, &self.values)
    }
}

/// What a sparse LU of a matrix would cost, from the analysis of its pattern alone (no
/// numeric work): faer's predicted flops and entries of `L + U` under the column ordering.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LuPrediction {
    /// Floating-point operations of the numeric factorisation (faer's count).
    pub flops: f64,
    /// Entries of `L + U` (a lower bound when pivoting fills more).
    pub entries: f64,
    /// Bytes the factors take at the least (12 per entry: a value and its share of the indices).
    pub bytes: f64,
}

/// The cost of factorising `a` (square) with the column `ordering`: the ordering, the column
/// elimination tree and the column counts of `A^T A`, as [`SparseLu::factorise`] computes them.
///
/// Errors: `InvalidArgument` for a bad permutation; `OutOfMemory`.
pub fn predict(a: SparseColMatRef<'_, usize, f64>, ordering: &ColumnOrdering) -> Result<LuPrediction, SphError> {
    let (m, n) = (a.nrows(), a.ncols());
    let ordering = ordering.resolve(a.symbolic());
    let (col_fwd, col_inv) = ordering.permutation(a.symbolic())?;
    let perm = PermRef::new_checked(&col_fwd, &col_inv, n);
    let transposed = Transposed::of(a)?;
    let at = transposed.as_faer().symbolic();
    let mut etree = crate::memory::try_filled(n, 0usize, "the sparse LU analysis")?;
    let mut post = crate::memory::try_filled(n, 0usize, "the sparse LU analysis")?;
    let mut col_counts = crate::memory::try_filled(n, 0usize, "the sparse LU analysis")?;
    let mut min_col = crate::memory::try_filled(m, 0usize, "the sparse LU analysis")?;
    let req = StackReq::any_of(&[
        qr::col_etree_scratch::<usize>(m, n),
        qr::postorder_scratch::<usize>(n),
        qr::column_counts_aat_scratch::<usize>(m, n),
    ]);
    let mut mem = scratch(req, "the sparse LU analysis")?;
    let stack = MemStack::new(&mut mem);
    let tree = qr::col_etree(a.symbolic(), Some(perm), &mut etree, stack);
    qr::postorder(&mut post, tree, stack);
    qr::column_counts_ata(&mut col_counts, &mut min_col, at, Some(perm), tree, &post, stack);
    let (flops, entries) = predicted_work(tree.into_inner(), &col_counts, &min_col);
    Ok(LuPrediction { flops, entries, bytes: entries * FACTOR_ENTRY_BYTES })
}

impl SparseLu {
    /// Orders the columns (`ordering`), analyses the pattern of `a`, then factorises it.
    pub fn factorise(
        a: SparseColMatRef<'_, usize, f64>,
        kernel: LuKernel,
        ordering: &ColumnOrdering,
    ) -> Result<SparseLu, SphError> {
        let (m, n) = (a.nrows(), a.ncols());
        let ordering = ordering.resolve(a.symbolic());
        let (col_fwd, col_inv) = ordering.permutation(a.symbolic())?;
        let perm = PermRef::new_checked(&col_fwd, &col_inv, n);
        if kernel == LuKernel::Simplicial {
            // The analysis below only chooses the kernel and sizes supernodes: not needed.
            let mut lu = SparseLu {
                col_fwd,
                col_inv,
                ordering,
                symbolic: Symbolic::Simplicial,
                numeric: Numeric::Simplicial(SimplicialLu::new()),
                row_fwd: vec![0; m],
                row_inv: vec![0; m],
                transposed: None,
                workspace: Workspace::default(),
                fill: 0,
            };
            lu.refactorise(a)?;
            return Ok(lu);
        }
        let transposed = Transposed::of(a)?;
        let at = transposed.as_faer().symbolic();

        let mut etree = vec![0usize; n];
        let mut post = vec![0usize; n];
        let mut col_counts = vec![0usize; n];
        let mut min_col = vec![0usize; m];
        let req = StackReq::any_of(&[
            qr::col_etree_scratch::<usize>(m, n),
            qr::postorder_scratch::<usize>(n),
            qr::column_counts_aat_scratch::<usize>(m, n),
            factorize_supernodal_symbolic_lu_scratch::<usize>(m, n),
        ]);
        let mut mem = scratch(req, "the sparse LU analysis")?;
        let stack = MemStack::new(&mut mem);
        let tree = qr::col_etree(a.symbolic(), Some(perm), &mut etree, stack);
        qr::postorder(&mut post, tree, stack);
        qr::column_counts_ata(&mut col_counts, &mut min_col, at, Some(perm), tree, &post, stack);

        let (flops, entries) = predicted_work(tree.into_inner(), &col_counts, &min_col);
        check_fits(entries)?;
        let supernodal = match kernel {
            LuKernel::Simplicial => unreachable!("returned above"),
            LuKernel::Supernodal => true,
            LuKernel::Auto => flops / entries > SupernodalThreshold::AUTO.0 * SUPERNODAL_RATIO_FACTOR,
        };
        let (symbolic, numeric) = if supernodal {
            let s = factorize_supernodal_symbolic_lu(
                a.symbolic(),
                Some(perm),
                &min_col,
                tree,
                &col_counts,
                stack,
                Default::default(),
            )
            .map_err(|e| from_faer(e, "the sparse LU analysis"))?;
            (Symbolic::Supernodal(s), Numeric::Supernodal(SupernodalLu::new()))
        } else {
            (Symbolic::Simplicial, Numeric::Simplicial(SimplicialLu::new()))
        };
        drop(mem);
        let mut lu = SparseLu {
            col_fwd,
            col_inv,
            ordering,
            symbolic,
            numeric,
            row_fwd: vec![0; m],
            row_inv: vec![0; m],
            // the supernodal kernel reads A^T at every factorisation: keep this one
            transposed: supernodal.then_some(transposed),
            workspace: Workspace::default(),
            fill: entries as usize,
        };
        lu.refactorise(a)?;
        Ok(lu)
    }

    /// The column ordering used (`Auto` resolved).
    pub fn ordering(&self) -> &ColumnOrdering {
        &self.ordering
    }

    /// Entries of `L + U`: the predicted bound the supernodal kernel stores, or the entries of
    /// the simplicial factors.
    pub fn fill(&self) -> usize {
        self.fill
    }

    /// True when faer's supernodal kernel was chosen (else simplicial).
    pub fn is_supernodal(&self) -> bool {
        matches!(self.symbolic, Symbolic::Supernodal(_))
    }

    fn col_perm(&self) -> PermRef<'_, usize> {
        PermRef::new_checked(&self.col_fwd, &self.col_inv, self.col_fwd.len())
    }

    fn row_perm(&self) -> PermRef<'_, usize> {
        PermRef::new_checked(&self.row_fwd, &self.row_inv, self.row_fwd.len())
    }

    /// Factorises new values on the pattern analysed before (the symbolic part is reused, and
    /// so are the transpose's structure, the workspace and the factors' storage).
    pub fn refactorise(&mut self, a: SparseColMatRef<'_, usize, f64>) -> Result<(), SphError> {
        let par = faer::get_global_parallelism();
        let (m, n) = (a.nrows(), a.ncols());
        let col_perm = PermRef::new_checked(&self.col_fwd, &self.col_inv, n);
        let result = match (&self.symbolic, &mut self.numeric) {
            (Symbolic::Simplicial, Numeric::Simplicial(lu)) => {
                let req = factorize_simplicial_numeric_lu_scratch::<usize, f64>(m, n);
                let mem = self.workspace.get(req, "the sparse LU workspace")?;
                let r = factorize_simplicial_numeric_lu(
                    &mut self.row_fwd,
                    &mut self.row_inv,
                    lu,
                    a,
                    col_perm,
                    MemStack::new(mem),
                );
                if r.is_ok() {
                    self.fill = lu.l_factor_unsorted().compute_nnz() + lu.u_factor_unsorted().compute_nnz();
                }
                r
            }
            (Symbolic::Supernodal(symbolic), Numeric::Supernodal(lu)) => {
                match &mut self.transposed {
                    Some(t) if t.slot.len() == a.compute_nnz() => t.set_values(a),
                    other => *other = Some(Transposed::of(a)?),
                }
                let at = self.transposed.as_ref().expect("set above").as_faer();
                let req = factorize_supernodal_numeric_lu_scratch::<usize, f64>(symbolic, Default::default());
                let mem = self.workspace.get(req, "the sparse LU workspace")?;
                factorize_supernodal_numeric_lu(
                    &mut self.row_fwd,
                    &mut self.row_inv,
                    lu,
                    a,
                    at,
                    col_perm,
                    symbolic,
                    par,
                    MemStack::new(mem),
                    Default::default(),
                )
            }
            _ => unreachable!("the numeric part always matches the symbolic one"),
        };
        result.map_err(|e| match e {
            LuError::SymbolicSingular { index } => singular(format!(
                "the matrix is structurally singular (no pivot available at elimination step {index}: \
                 some rows or columns have no usable entries)"
            )),
            LuError::Generic(e) => from_faer(e, "the sparse LU factorisation"),
        })
    }

    fn solve_with(&self, rhs: MatMut<'_, f64>, transpose: bool) {
        let par = faer::get_global_parallelism();
        let (n, k) = (rhs.nrows(), rhs.ncols());
        let (row, col) = (self.row_perm(), self.col_perm());
        match &self.numeric {
            Numeric::Simplicial(lu) => {
                let mut mem = MemBuffer::new(simplicial::solve_in_place_scratch::<usize, f64>(n, k, par));
                let stack = MemStack::new(&mut mem);
                if transpose {
                    lu.solve_transpose_in_place_with_conj(row, col, Conj::No, rhs, par, stack)
                } else {
                    lu.solve_in_place_with_conj(row, col, Conj::No, rhs, par, stack)
                }
            }
            Numeric::Supernodal(lu) => {
                let mut mem = MemBuffer::new(supernodal::solve_in_place_scratch::<usize, f64>(n, k, par));
                let stack = MemStack::new(&mut mem);
                if transpose {
                    lu.solve_transpose_in_place_with_conj(row, col, Conj::No, rhs, par, stack)
                } else {
                    lu.solve_in_place_with_conj(row, col, Conj::No, rhs, par, stack)
                }
            }
        }
    }

    /// Solves `A X = B` in place.
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.solve_with(rhs, false);
    }

    /// Solves `A^T X = B` in place.
    pub fn solve_transpose_in_place(&self, rhs: MatMut<'_, f64>) {
        self.solve_with(rhs, true);
    }
}

/// Bytes per entry of the factors: a value and, at the least, its share of the row indices.
const FACTOR_ENTRY_BYTES: f64 = 12.0;

/// `OutOfMemory` before the numeric factorisation when the factors' predicted `entries` (a
/// lower bound: the supernodal kernel stores dense blocks, and pivoting may fill more) would
/// not fit the memory the system reports available: a clear MemoryError instead of a process
/// killed, or hit by SIGBUS, halfway through.
fn check_fits(entries: f64) -> Result<(), SphError> {
    let needed = entries * FACTOR_ENTRY_BYTES;
    match crate::memory::available_memory() {
        Some(available) if needed > available as f64 => Err(SphError::OutOfMemory {
            what: format!(
                "the sparse LU's factors (at least {:.1} GB predicted, {:.1} GB available); \
                 solve iteratively instead (solver=\"gmres\", preconditioner=\"amg\")",
                needed / 1e9,
                available as f64 / 1e9
            ),
        }),
        _ => Ok(()),
    }
}

/// faer's predicted flops and entries of `L + U` (as in `factorize_symbolic_lu`, which
/// compares their ratio): `h_j` counts the rows whose first column is `j`, accumulated up the
/// column elimination tree.
fn predicted_work(parent: &[isize], col_counts: &[usize], min_col: &[usize]) -> (f64, f64) {
    let n = col_counts.len();
    let mut h = vec![0usize; n];
    for &c in min_col {
        if (c as isize) >= 0 {
            h[c] += 1;
        }
    }
    for j in 0..n {
        if let Ok(p) = usize::try_from(parent[j]) {
            h[p] += h[j].saturating_sub(1);
        }
    }
    let (mut flops, mut nnz) = (0.0f64, 0.0f64);
    for (&hj, &rj) in h.iter().zip(col_counts) {
        let (hj, rj) = (hj as f64, rj as f64);
        flops += hj + hj * rj;
        nnz += hj + rj;
    }
    (flops, nnz.max(1.0))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_larger_than_the_machine_are_refused_before_the_factorisation() {
        if crate::memory::available_memory().is_none() {
            return; // not Linux: nothing to compare with
        }
        match check_fits(1e18) {
            Err(SphError::OutOfMemory { what }) => assert!(what.contains("gmres"), "{what}"),
            other => panic!("expected OutOfMemory, got {other:?}"),
        }
        assert!(check_fits(1e3).is_ok());
    }
}
