//! Householder QR of a small dense column-major matrix (faer's, with its work space kept
//! between calls), and the solve of the normal equations (B^T B) c = b through R: no
//! allocation per call of one shape.

// Triangular solves read clearest with explicit indices.
#![allow(clippy::needless_range_loop)]

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::qr::no_pivoting::factor::{qr_in_place, qr_in_place_scratch};
use faer::{Mat, MatMut, Par};

/// faer's QR and the work space it needs, kept between calls of one shape.
pub(crate) struct Qr {
    shape: (usize, usize),
    householder: Mat<f64>,
    stack: Option<MemBuffer>,
}

impl Default for Qr {
    fn default() -> Self {
        Qr { shape: (0, 0), householder: Mat::new(), stack: None }
    }
}

impl Qr {
    /// Factorise the `rows x cols` column-major `b` in place (R in the upper triangle) by
    /// faer's Householder QR. Returns false when some |R_kk| is below `rel_tol * max |R_kk|`
    /// (rank deficient).
    pub(crate) fn factorise(&mut self, b: &mut [f64], rows: usize, cols: usize, rel_tol: f64) -> bool {
        if self.shape != (rows, cols) || self.stack.is_none() {
            // unblocked for the 2D rows and blocks of 16 for the 3D ones measured fastest: about
            // 2x and 2.6x a plain Householder loop on 150 x 36 and 520 x 56 (faer's default
            // blocks, 8 and 32 there, about 1.6x and 2.2x)
            let block = if rows * cols <= 128 * 128 { 1 } else { 16.min(cols) };
            self.householder = Mat::zeros(block, cols.min(rows));
            let req = qr_in_place_scratch::<f64>(rows, cols, block, Par::Seq, Default::default());
            self.stack = Some(MemBuffer::new(req));
            self.shape = (rows, cols);
        }
        let stack = self.stack.as_mut().expect("allocated above");
        let a = MatMut::from_column_major_slice_mut(b, rows, cols);
        let info = qr_in_place(a, self.householder.as_mut(), Par::Seq, MemStack::new(stack), Default::default());
        if info.rank < cols {
            return false;
        }
        let (mut rmax, mut rmin) = (0.0f64, f64::INFINITY);
        for k in 0..cols {
            let d = b[k * rows + k].abs();
            rmax = rmax.max(d);
            rmin = rmin.min(d);
        }
        rmin > rel_tol * rmax
    }
}

/// Solve R^T R c = rhs with the R left by [`factorise`]; `c` holds rhs on entry.
pub(crate) fn solve_normal(b: &[f64], rows: usize, cols: usize, c: &mut [f64]) {
    let r = |i: usize, j: usize| b[j * rows + i];
    // R^T z = rhs (forward)
    for i in 0..cols {
        let mut s = c[i];
        for k in 0..i {
            s -= r(k, i) * c[k];
        }
        c[i] = s / r(i, i);
    }
    // R c = z (backward)
    for i in (0..cols).rev() {
        let mut s = c[i];
        for k in i + 1..cols {
            s -= r(i, k) * c[k];
        }
        c[i] = s / r(i, i);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn normal_equations_of_a_small_system() {
        // B = [[1, 0], [1, 1], [1, 2]] column-major; B^T B = [[3, 3], [3, 5]]
        let mut qr = super::Qr::default();
        let mut b = vec![1.0, 1.0, 1.0, 0.0, 1.0, 2.0];
        assert!(qr.factorise(&mut b, 3, 2, 1e-14));
        let mut c = vec![3.0, 5.0]; // rhs = B^T B [0, 1]^T... = [3, 5]
        super::solve_normal(&b, 3, 2, &mut c);
        assert!((c[0] - 0.0).abs() < 1e-14 && (c[1] - 1.0).abs() < 1e-14, "{c:?}");
        let mut singular = vec![1.0, 1.0, 2.0, 2.0];
        assert!(!qr.factorise(&mut singular, 2, 2, 1e-12));
    }
}
