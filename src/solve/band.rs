//! Band LU with partial pivoting (the algorithm of LAPACK's `dgbtf2`/`dgbtrs`), for matrices
//! whose entries lie within `kl` below and `ku` above the diagonal: 1D operators on sorted
//! particles. Its work is `O(n kl (kl + ku))` with no ordering or symbolic analysis, which is
//! what makes small 1D solves cheap (faer has no band solver).

// Band storage reads clearest with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::singular;
use super::Norms;
use crate::error::SphError;
use crate::memory::try_filled;
use crate::sparse::SquareView;

/// The lower and upper bandwidths `(kl, ku)` of a square CSR matrix (every entry `(i, j)` has
/// `i - kl <= j <= i + ku`) and its most entries in a row.
pub fn bandwidths(a: &SquareView<'_>) -> (usize, usize, usize) {
    let (indptr, indices) = (a.indptr(), a.indices());
    let (mut kl, mut ku, mut widest) = (0, 0, 0);
    for i in 0..a.n() {
        let cols = &indices[indptr[i]..indptr[i + 1]];
        // columns may be unsorted: the extremes are a min and a max
        let (lo, hi) = cols.iter().fold((i, i), |(lo, hi), &j| (lo.min(j), hi.max(j)));
        kl = kl.max(i - lo);
        ku = ku.max(hi - i);
        widest = widest.max(cols.len());
    }
    (kl, ku, widest)
}

/// Whether a matrix with bandwidths `(kl, ku)` and at most `widest` entries per row is better
/// factorised as a band: the band LU's storage, `2 kl + ku + 1` values per column, is within a
/// few times the matrix's own entries (so the band is the matrix's real shape).
pub fn suits_band(kl: usize, ku: usize, widest: usize) -> bool {
    let storage = 2 * kl + ku + 1;
    storage <= 3 * widest.max(1) + 8
}

/// `P A = L U` in LAPACK band storage: column `j` holds `A[i, j]` for
/// `j - kl - ku <= i <= j + kl` at position `kl + ku + i - j` (the top `kl` rows take the fill
/// of pivoting); `pivot[j]` is the row swapped with row `j` at step `j`.
#[derive(Debug)]
pub struct BandLu {
    n: usize,
    kl: usize,
    ku: usize,
    ab: Vec<f64>,
    pivot: Vec<usize>,
    /// `1 / U_jj`: each solve then multiplies (divisions are slow; a condition estimate takes
    /// several solves).
    inv_diag: Vec<f64>,
}

impl BandLu {
    /// Factorises `D a` with bandwidths `(kl, ku)` (from [`bandwidths`]; repeated entries are
    /// summed; `D = diag(scale)`, identity when `None`); also returns its norms.
    ///
    /// Errors: `Singular` on an exactly zero pivot; `OutOfMemory`.
    pub(crate) fn factorise(
        a: &SquareView<'_>,
        scale: Option<&[f64]>,
        kl: usize,
        ku: usize,
    ) -> Result<(BandLu, Norms), SphError> {
        let n = a.n();
        let ld = 2 * kl + ku + 1;
        let size =
            ld.checked_mul(n).ok_or_else(|| SphError::OutOfMemory { what: format!("a band LU of order {n}") })?;
        let mut lu = BandLu {
            n,
            kl,
            ku,
            ab: try_filled(size, 0.0, "a band LU")?,
            pivot: try_filled(n, 0, "pivots")?,
            inv_diag: try_filled(n, 0.0, "pivots")?,
        };
        let (indptr, indices, data) = (a.indptr(), a.indices(), a.data());
        let mut row_sums = try_filled(n, 0.0, "row sums")?;
        for i in 0..n {
            let d = scale.map_or(1.0, |s| s[i]);
            for q in indptr[i]..indptr[i + 1] {
                *lu.at_mut(i, indices[q]) += d * data[q];
            }
        }
        // each column's entries are contiguous in band storage
        let mut one = 0.0f64;
        for j in 0..n {
            one = one.max(lu.ab[j * ld..(j + 1) * ld].iter().map(|v| v.abs()).sum());
            for i in j.saturating_sub(ku)..(j + kl + 1).min(n) {
                row_sums[i] += lu.at(i, j).abs();
            }
        }
        let norms = Norms { one, inf: row_sums.into_iter().fold(0.0, f64::max) };
        lu.eliminate()?;
        for j in 0..n {
            lu.inv_diag[j] = 1.0 / lu.at(j, j);
        }
        Ok((lu, norms))
    }

    #[inline(always)]
    fn index(&self, i: usize, j: usize) -> usize {
        j * (2 * self.kl + self.ku + 1) + self.kl + self.ku + i - j
    }

    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.ab[self.index(i, j)]
    }

    #[inline(always)]
    fn at_mut(&mut self, i: usize, j: usize) -> &mut f64 {
        let k = self.index(i, j);
        &mut self.ab[k]
    }

    /// Gaussian elimination with partial pivoting, column by column (`dgbtf2`).
    fn eliminate(&mut self) -> Result<(), SphError> {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let ld = 2 * kl + ku + 1;
        // the last column the rows of U reach so far
        let mut ju = 0;
        for j in 0..n {
            let km = kl.min(n - 1 - j);
            let (mut p, mut best) = (j, self.at(j, j).abs());
            for i in j + 1..=j + km {
                let v = self.at(i, j).abs();
                if v > best {
                    (p, best) = (i, v);
                }
            }
            self.pivot[j] = p;
            if !(best > 0.0 && best.is_finite()) {
                return Err(singular(format!("band LU found a zero pivot in column {j}")));
            }
            ju = ju.max((j + ku + p - j).min(n - 1));
            if p != j {
                for c in j..=ju {
                    let (x, y) = (self.index(j, c), self.index(p, c));
                    self.ab.swap(x, y);
                }
            }
            if km == 0 {
                continue;
            }
            let inv = 1.0 / self.at(j, j);
            // Column j's multipliers (rows j+1..=j+km) end by (j + 1) ld, where the columns c > j
            // begin: one split serves the whole rank-1 update.
            let l_at = self.index(j + 1, j);
            let (head, tail) = self.ab.split_at_mut((j + 1) * ld);
            let l = &mut head[l_at..l_at + km];
            l.iter_mut().for_each(|m| *m *= inv);
            for c in j + 1..=ju {
                // (j, c) and rows j+1..=j+km of column c, relative to the split
                let top = c * ld + kl + ku + j - c - (j + 1) * ld;
                let ujc = tail[top];
                if ujc != 0.0 {
                    for (x, &m) in tail[top + 1..top + 1 + km].iter_mut().zip(l.iter()) {
                        *x -= m * ujc;
                    }
                }
            }
        }
        Ok(())
    }

    /// Column `j` of the factors: `L`'s multipliers below the diagonal (rows j+1..=j+km) and
    /// `U`'s entries above it (rows lo..j), with the diagonal.
    #[inline(always)]
    fn column(&self, j: usize) -> (&[f64], f64, &[f64]) {
        let (n, kl, kv) = (self.n, self.kl, self.kl + self.ku);
        let km = kl.min(n - 1 - j);
        let lo = j.saturating_sub(kv);
        let diag = self.index(j, j);
        (&self.ab[diag + 1..diag + 1 + km], self.ab[diag], &self.ab[diag - (j - lo)..diag])
    }

    /// Solves `A x = b` in place (`x` holds `b` on entry).
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let n = self.n;
        for j in 0..n {
            let p = self.pivot[j];
            if p != j {
                x.swap(j, p);
            }
            let xj = x[j];
            let (l, _, _) = self.column(j);
            for (xi, &m) in x[j + 1..j + 1 + l.len()].iter_mut().zip(l) {
                *xi -= m * xj;
            }
        }
        for j in (0..n).rev() {
            let (_, _, u) = self.column(j);
            x[j] *= self.inv_diag[j];
            let xj = x[j];
            for (xi, &v) in x[j - u.len()..j].iter_mut().zip(u) {
                *xi -= v * xj;
            }
        }
    }

    /// Solves `A^T x = b` in place.
    pub fn solve_transpose_in_place(&self, x: &mut [f64]) {
        let n = self.n;
        for j in 0..n {
            let (_, _, u) = self.column(j);
            let s: f64 = x[j - u.len()..j].iter().zip(u).map(|(xi, v)| xi * v).sum();
            x[j] = (x[j] - s) * self.inv_diag[j];
        }
        for j in (0..n).rev() {
            let (l, _, _) = self.column(j);
            let s: f64 = x[j + 1..j + 1 + l.len()].iter().zip(l).map(|(xi, m)| xi * m).sum();
            x[j] -= s;
            let p = self.pivot[j];
            if p != j {
                x.swap(j, p);
            }
        }
    }
}
