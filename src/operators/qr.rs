//! Householder QR of a small dense column-major matrix held in caller-provided scratch,
//! and the solve of the normal equations (B^T B) c = b through R: no allocation per call.

// Triangular solves read clearest with explicit indices.
#![allow(clippy::needless_range_loop)]

/// Factorise the `rows x cols` column-major `b` in place (R in the upper triangle).
/// Returns false when some |R_kk| is below `rel_tol * max |R_kk|` (rank deficient).
pub(crate) fn factorise(b: &mut [f64], rows: usize, cols: usize, rel_tol: f64) -> bool {
    let mut rmax: f64 = 0.0;
    let mut rmin = f64::INFINITY;
    for k in 0..cols {
        let (head, tail) = b.split_at_mut((k + 1) * rows);
        let col = &mut head[k * rows..];
        let norm = col[k..].iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return false;
        }
        let alpha = if col[k] > 0.0 { -norm } else { norm };
        // v = x - alpha e_k stored in col[k..]; R_kk = alpha
        col[k] -= alpha;
        let vnorm2: f64 = col[k..].iter().map(|v| v * v).sum();
        for j in 0..(cols - k - 1) {
            let other = &mut tail[j * rows..(j + 1) * rows];
            let dot: f64 = col[k..].iter().zip(&other[k..]).map(|(v, o)| v * o).sum();
            let f = 2.0 * dot / vnorm2;
            for (o, v) in other[k..].iter_mut().zip(&col[k..]) {
                *o -= f * v;
            }
        }
        col[k] = alpha;
        rmax = rmax.max(alpha.abs());
        rmin = rmin.min(alpha.abs());
    }
    rmin > rel_tol * rmax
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
        let mut b = vec![1.0, 1.0, 1.0, 0.0, 1.0, 2.0];
        assert!(super::factorise(&mut b, 3, 2, 1e-14));
        let mut c = vec![3.0, 5.0]; // rhs = B^T B [0, 1]^T... = [3, 5]
        super::solve_normal(&b, 3, 2, &mut c);
        assert!((c[0] - 0.0).abs() < 1e-14 && (c[1] - 1.0).abs() < 1e-14, "{c:?}");
        let mut singular = vec![1.0, 1.0, 2.0, 2.0];
        assert!(!super::factorise(&mut singular, 2, 2, 1e-12));
    }
}
