//! [`Workspace`]: the vectors of a Krylov solve, kept between the solves of one
//! [`super::IterativeSolver`] (a time loop allocates them once). Fresh vectors are advised for
//! huge pages: zeroing 8 MB vectors page by page cost more than the first iterations
//! (0.58 s for GMRES's 41 vectors at n = 1e6, before this).

use crate::error::SphError;
use crate::memory::{advise_huge_pages, try_vec};

/// Vectors of one length, lent out and given back.
#[derive(Debug, Default)]
pub struct Workspace {
    spare: Vec<Vec<f64>>,
}

impl Workspace {
    /// A vector of `n` entries (contents unspecified: callers overwrite it).
    pub fn take(&mut self, n: usize) -> Result<Vec<f64>, SphError> {
        if let Some(v) = self.spare.iter().position(|v| v.len() == n).map(|k| self.spare.swap_remove(k)) {
            return Ok(v);
        }
        let mut v = try_vec(n, "a Krylov vector")?;
        advise_huge_pages(&mut v);
        v.resize(n, 0.0);
        Ok(v)
    }

    /// Keep `v` for a later [`Workspace::take`].
    pub fn give(&mut self, v: Vec<f64>) {
        self.spare.push(v);
    }

    /// `f` on `N` vectors of `n` entries, given back afterwards whatever `f` returns.
    pub(crate) fn lend<const N: usize, T>(
        &mut self,
        n: usize,
        f: impl FnOnce(&mut [Vec<f64>; N]) -> Result<T, SphError>,
    ) -> Result<T, SphError> {
        let mut taken = Vec::with_capacity(N);
        for _ in 0..N {
            taken.push(self.take(n)?);
        }
        let mut vectors: [Vec<f64>; N] = taken.try_into().expect("N vectors were taken");
        let result = f(&mut vectors);
        vectors.into_iter().for_each(|v| self.give(v));
        result
    }
}
