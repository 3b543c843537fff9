//! What `method = "auto"` solves with: a factorisation while its fill stays cheap, a Krylov
//! method with multigrid past the measured crossover.
//!
//! The direct choices are [`SolveMethod::resolve`]'s (dense LU for tiny systems, band LU for a
//! 1D band). A general sparse matrix goes to GMRES with smoothed aggregation once it has at
//! least [`ITERATIVE_MIN_N`] unknowns: the LU's fill, and so its time and memory, grows faster
//! than `n` (about `n^1.5` flops in 2D, `n^2` in 3D under nested dissection), while the
//! multigrid solve stays near `n`.

use super::band::bandwidths;
use super::iterative::KrylovMethod;
use super::SolveMethod;
use crate::sparse::SquareView;

/// The solver `auto` picks for a matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AutoChoice {
    /// A factorisation (never [`SolveMethod::Auto`]).
    Direct(SolveMethod),
    /// A Krylov method preconditioned by smoothed-aggregation multigrid.
    Iterative(KrylovMethod),
}

impl AutoChoice {
    /// The method's name, as `sphkit.solve` accepts it.
    pub fn as_str(self) -> &'static str {
        match self {
            AutoChoice::Direct(m) => m.as_str(),
            AutoChoice::Iterative(m) => m.as_str(),
        }
    }
}

/// Unknowns from which a general sparse system is solved iteratively: the multigrid's own
/// `max_coarse` (below it the hierarchy would be one factorised level). Measured with
/// `sphkit.bvp` on Poisson (corrected Laplacian degree 3, Wendland C4, h = 1.3 dx, Dirichlet
/// rows; the solve stage with its ordering, median of 11, Intel Xeon, 2 cores), sparse LU
/// against GMRES + AMG: 2D 400 unknowns 1.8 vs 1.7 ms, 784: 5.4 vs 1.7 ms, 1024: 2.8 vs
/// 3.6 ms, 10,000: 219 vs 32 ms; 3D 512: 2.2 vs 1.7 ms, 1000: 8.8 vs 4.5 ms, 8000: 378 vs
/// 54 ms. `bench/auto_crossover.py` checks the choice against both paths.
pub const ITERATIVE_MIN_N: usize = 500;

/// What `auto` solves `a` with (see the module docs).
pub fn choose_method(a: &SquareView<'_>) -> AutoChoice {
    let n = a.n();
    let (kl, ku, widest) = bandwidths(a);
    match SolveMethod::Auto.resolve(n, (kl, ku), widest) {
        SolveMethod::SparseLu if n >= ITERATIVE_MIN_N => AutoChoice::Iterative(KrylovMethod::Gmres),
        direct => AutoChoice::Direct(direct),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_laplacian(m: usize) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let n = m * m;
        let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
        for k in 0..n {
            for (c, v) in [(k.wrapping_sub(m), -1.0), (k.wrapping_sub(1), -1.0), (k, 4.0), (k + 1, -1.0), (k + m, -1.0)]
            {
                if c < n {
                    indices.push(c);
                    data.push(v);
                }
            }
            indptr.push(indices.len());
        }
        (indptr, indices, data)
    }

    #[test]
    fn small_band_and_large_systems_get_their_solvers() {
        let (p, i, d) = grid_laplacian(5);
        assert_eq!(
            choose_method(&SquareView::try_new(25, &p, &i, &d).unwrap()),
            AutoChoice::Direct(SolveMethod::DenseLu)
        );
        let (p, i, d) = grid_laplacian(20);
        assert_eq!(
            choose_method(&SquareView::try_new(400, &p, &i, &d).unwrap()),
            AutoChoice::Direct(SolveMethod::SparseLu)
        );
        let m = 1 + (ITERATIVE_MIN_N as f64).sqrt() as usize;
        let (p, i, d) = grid_laplacian(m);
        let choice = choose_method(&SquareView::try_new(m * m, &p, &i, &d).unwrap());
        assert_eq!(choice, AutoChoice::Iterative(KrylovMethod::Gmres));
        // a tridiagonal matrix of any size is a band
        let n: usize = 100_000;
        let (mut p, mut i, mut d) = (vec![0], vec![], vec![]);
        for k in 0..n {
            for c in [k.wrapping_sub(1), k, k + 1] {
                if c < n {
                    i.push(c);
                    d.push(if c == k { 2.0 } else { -1.0 });
                }
            }
            p.push(i.len());
        }
        assert_eq!(
            choose_method(&SquareView::try_new(n, &p, &i, &d).unwrap()),
            AutoChoice::Direct(SolveMethod::BandLu)
        );
    }
}
