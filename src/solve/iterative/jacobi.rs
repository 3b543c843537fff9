//! The Jacobi preconditioner `M = diag(A)`: one multiplication per entry, for easy systems.

use rayon::prelude::*;

use super::operator::Preconditioner;
use super::vector::CHUNK;
use crate::error::SphError;
use crate::sparse::SquareView;

/// `z = D^-1 r`.
#[derive(Clone, Debug)]
pub struct Jacobi {
    inv_diag: Vec<f64>,
}

impl Jacobi {
    /// Errors: `Singular` naming the first row whose diagonal is zero.
    pub fn new(a: &SquareView<'_>) -> Result<Jacobi, SphError> {
        let diag = diagonal(a)?;
        let what = "the Jacobi preconditioner";
        Ok(Jacobi { inv_diag: inverted(diag, what)? })
    }
}

impl Preconditioner for Jacobi {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        z.par_chunks_mut(CHUNK).zip(r.par_chunks(CHUNK)).zip(self.inv_diag.par_chunks(CHUNK)).for_each(
            |((z, r), d)| {
                for k in 0..z.len() {
                    z[k] = r[k] * d[k];
                }
            },
        );
    }
    fn is_symmetric(&self) -> bool {
        true
    }
}

/// The diagonal of `a` (repeated entries summed; 0 where a row stores none).
pub(crate) fn diagonal(a: &SquareView<'_>) -> Result<Vec<f64>, SphError> {
    let (indptr, indices, data) = (a.indptr(), a.indices(), a.data());
    let mut diag = crate::memory::try_filled(a.n(), 0.0, "a diagonal")?;
    diag.par_iter_mut().enumerate().with_min_len(CHUNK).for_each(|(i, d)| {
        for q in indptr[i]..indptr[i + 1] {
            if indices[q] == i {
                *d += data[q];
            }
        }
    });
    Ok(diag)
}

/// `1 / d` entry by entry; a zero (or non-finite inverse) is `Singular`, naming the row and
/// `what` needed it.
pub(crate) fn inverted(mut d: Vec<f64>, what: &str) -> Result<Vec<f64>, SphError> {
    if let Some(i) = d.iter().position(|v| !(1.0 / v).is_finite()) {
        return Err(SphError::Singular {
            message: format!(
                "row {i} has a zero diagonal entry ({}), which {what} divides by; \
                 use solver=\"sparse_lu\" (pivoting) or a different preconditioner",
                d[i]
            ),
        });
    }
    d.iter_mut().for_each(|v| *v = 1.0 / *v);
    Ok(d)
}
