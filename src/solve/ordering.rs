//! [`ColumnOrdering`]: the column permutation `Q` of the sparse LU `P A Q = L U`.
//!
//! The fill of `L + U` under partial pivoting is bounded by the Cholesky factor of
//! `Q^T A^T A Q`, so `Q` decides both memory and flops. COLAMD knows only the pattern; the
//! caller often knows more (a 1D band needs no reordering; particle positions give a nested
//! dissection, [`super::nested_dissection`]).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::{amd, colamd};
use faer::sparse::SymbolicSparseColMatRef;

use crate::error::SphError;

/// How the sparse LU orders the columns before factorising.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum ColumnOrdering {
    /// `Natural` for banded matrices (see [`is_banded`]), `Colamd` otherwise.
    #[default]
    Auto,
    /// faer's COLAMD (approximate minimum degree on `A^T A`, from the pattern alone).
    Colamd,
    /// faer's AMD on the pattern of `A + A^T` (symmetric approximate minimum degree, the
    /// ordering of its Cholesky): far less fill than COLAMD when the pattern is symmetric.
    Amd,
    /// The identity: columns in their given order.
    Natural,
    /// An explicit permutation: `perm[k]` is the column eliminated `k`-th.
    Given(Vec<usize>),
}

impl ColumnOrdering {
    /// The ordering names accepted by [`ColumnOrdering::from_name`].
    pub const NAMES: [&'static str; 4] = ["auto", "amd", "colamd", "natural"];

    /// `"auto"`, `"amd"`, `"colamd"` or `"natural"`.
    pub fn from_name(name: &str) -> Result<ColumnOrdering, SphError> {
        match name {
            "auto" => Ok(ColumnOrdering::Auto),
            "amd" => Ok(ColumnOrdering::Amd),
            "colamd" => Ok(ColumnOrdering::Colamd),
            "natural" => Ok(ColumnOrdering::Natural),
            other => Err(SphError::invalid(
                "ordering",
                format!(
                    "unknown ordering {other:?}; choose one of {:?} or pass a permutation array",
                    ColumnOrdering::NAMES
                ),
            )),
        }
    }

    /// Checks that `perm` is a permutation of `0..n` and wraps it.
    pub fn given(perm: Vec<usize>, n: usize) -> Result<ColumnOrdering, SphError> {
        check_permutation(&perm, n)?;
        Ok(ColumnOrdering::Given(perm))
    }

    /// A short description: the name, or `"permutation"` for an explicit one.
    pub fn as_str(&self) -> &'static str {
        match self {
            ColumnOrdering::Auto => "auto",
            ColumnOrdering::Amd => "amd",
            ColumnOrdering::Colamd => "colamd",
            ColumnOrdering::Natural => "natural",
            ColumnOrdering::Given(_) => "permutation",
        }
    }

    /// The concrete ordering `Auto` stands for on this pattern; others are returned unchanged.
    pub fn resolve(&self, a: SymbolicSparseColMatRef<'_, usize>) -> ColumnOrdering {
        match self {
            ColumnOrdering::Auto if is_banded(a) => ColumnOrdering::Natural,
            ColumnOrdering::Auto => ColumnOrdering::Colamd,
            other => other.clone(),
        }
    }

    /// The permutation (forward: position -> column; inverse: column -> position) for `a`.
    pub(crate) fn permutation(
        &self,
        a: SymbolicSparseColMatRef<'_, usize>,
    ) -> Result<(Vec<usize>, Vec<usize>), SphError> {
        let n = a.ncols();
        let oom = || SphError::OutOfMemory { what: format!("a column ordering of {n} columns") };
        let mut fwd = try_vec(n).ok_or_else(oom)?;
        let mut inv = try_vec(n).ok_or_else(oom)?;
        match self.resolve(a) {
            ColumnOrdering::Colamd => {
                let req = colamd::order_scratch::<usize>(a.nrows(), n, a.compute_nnz());
                let mut mem = MemBuffer::try_new(req).map_err(|_| oom())?;
                colamd::order(&mut fwd, &mut inv, a, Default::default(), MemStack::new(&mut mem)).map_err(|_| oom())?;
                return Ok((fwd, inv));
            }
            ColumnOrdering::Amd => {
                // `order` forms the pattern of A + A^T itself (at most twice the entries of A)
                let req = amd::order_scratch::<usize>(n, a.compute_nnz());
                let mut mem = MemBuffer::try_new(req).map_err(|_| oom())?;
                amd::order(&mut fwd, &mut inv, a, Default::default(), MemStack::new(&mut mem)).map_err(|_| oom())?;
                return Ok((fwd, inv));
            }
            ColumnOrdering::Natural => fwd.iter_mut().enumerate().for_each(|(k, p)| *p = k),
            ColumnOrdering::Given(perm) => {
                check_permutation(&perm, n)?;
                fwd.copy_from_slice(&perm);
            }
            ColumnOrdering::Auto => unreachable!("resolved above"),
        }
        for (k, &j) in fwd.iter().enumerate() {
            inv[j] = k;
        }
        Ok((fwd, inv))
    }
}

fn try_vec(n: usize) -> Option<Vec<usize>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).ok()?;
    v.resize(n, 0);
    Some(v)
}

/// Errors (argument `ordering`) unless `perm` holds each of `0..n` exactly once.
pub fn check_permutation(perm: &[usize], n: usize) -> Result<(), SphError> {
    if perm.len() != n {
        return Err(SphError::invalid(
            "ordering",
            format!("a permutation must have one entry per column (n = {n}), got {}", perm.len()),
        ));
    }
    let mut seen = vec![false; n];
    for (k, &j) in perm.iter().enumerate() {
        if j >= n {
            return Err(SphError::invalid(
                "ordering",
                format!("entry {k} is {j}: a permutation of 0..{n} has entries below {n}"),
            ));
        }
        if std::mem::replace(&mut seen[j], true) {
            return Err(SphError::invalid("ordering", format!("column {j} appears twice (again at entry {k})")));
        }
    }
    Ok(())
}

/// True when every entry lies within `max(8, 2 * longest column)` of the diagonal. Then the
/// natural order's LU (partial pivoting keeps `L` within the band and `U` within twice it) is
/// already about as sparse as any reordering, and COLAMD's analysis would only cost time.
pub fn is_banded(a: SymbolicSparseColMatRef<'_, usize>) -> bool {
    let n = a.ncols();
    let longest = (0..n).map(|j| a.row_idx_of_col_raw(j).len()).max().unwrap_or(0);
    let limit = (2 * longest).max(8);
    (0..n).all(|j| a.row_idx_of_col_raw(j).iter().all(|&i| i.abs_diff(j) <= limit))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutations_are_checked() {
        assert!(check_permutation(&[2, 0, 1], 3).is_ok());
        assert!(check_permutation(&[], 0).is_ok());
        for (bad, what) in [(&[0, 1][..], "one entry per column"), (&[0, 1, 3], "below 3"), (&[0, 1, 1], "twice")] {
            match check_permutation(bad, 3) {
                Err(SphError::InvalidArgument { argument: "ordering", message }) => {
                    assert!(message.contains(what), "{message}")
                }
                other => panic!("{bad:?}: {other:?}"),
            }
        }
        assert!(ColumnOrdering::from_name("metis").is_err());
        for name in ColumnOrdering::NAMES {
            assert_eq!(ColumnOrdering::from_name(name).unwrap().as_str(), name);
        }
    }

    #[test]
    fn band_detection() {
        // tridiagonal 100 x 100: banded; plus one far corner entry: not banded
        let n: usize = 100;
        let mut col_ptr = vec![0];
        let mut rows = vec![];
        for j in 0..n {
            rows.extend(j.saturating_sub(1)..(j + 2).min(n));
            if j == n - 1 {
                rows.insert(rows.len() - 2, 0);
            }
            col_ptr.push(rows.len());
        }
        let corner = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &rows);
        assert!(!is_banded(corner));
        let mut col_ptr = vec![0];
        let mut rows = vec![];
        for j in 0..n {
            rows.extend(j.saturating_sub(1)..(j + 2).min(n));
            col_ptr.push(rows.len());
        }
        let band = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &rows);
        assert!(is_banded(band));
        assert_eq!(ColumnOrdering::Auto.resolve(band), ColumnOrdering::Natural);
        assert_eq!(ColumnOrdering::Auto.resolve(corner), ColumnOrdering::Colamd);
    }
}
