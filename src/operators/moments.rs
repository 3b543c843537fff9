//! The moment system of one polynomial-reproducing row for bases of degree <= 3, solved by
//! LDL^T in fixed-size arrays: the fast path of [`super::reproducing`].
//!
//! M_kl = sum_j w_j P_k(y_j) P_l(y_j) depends only on alpha_k + alpha_l, so M is gathered from
//! the K moments S_b = sum_j w_j y_j^b, |b| <= 2p (7 sums instead of 10 in 1D at degree 3, 28
//! instead of 55 in 2D), with no square root per neighbour or pivot, and everything sized at
//! compile time per dimension and degree.
//!
//! Accuracy: forming M squares the condition number of the weighted Vandermonde matrix B, but
//! so does the QR path, which solves through R with R^T R = M: both give c with error about
//! kappa(B)^2 eps. What QR adds is a rank decision on R_kk free of cancellation. A pivot d_k is
//! R_kk^2, and d_k / M_kk is the squared sine of the angle between column k of B and the
//! earlier ones; when it falls below [`MIN_PIVOT`] the pivot has lost too many digits to
//! cancellation and the row goes back to QR, which decides.

// Small dense factorisations read clearest with explicit indices.
#![allow(clippy::needless_range_loop)]

/// Smallest accepted d_k / M_kk: below it d_k keeps fewer than about 10 of its digits.
pub(crate) const MIN_PIVOT: f64 = 1e-6;

/// Weights of one row: `y` holds the n scaled offsets (D per neighbour), `w` the n values
/// V_j W_ij, `rhs` L[P_k](0); writes w_j P(y_j) . c into `out`, with `scratch` for its own use.
/// False when a pivot is too small (see [`MIN_PIVOT`]): the caller then solves the row by QR.
pub(crate) type SmallSolve = fn(y: &[f64], w: &[f64], rhs: &[f64], out: &mut [f64], scratch: &mut Vec<f64>) -> bool;

/// The fast path for `dim` and `degree`, if there is one: degrees 1 to 3 (K = C(2p + d, d)
/// moments, 84 in 3D at degree 3); the higher degrees in 1D in the Chebyshev basis
/// ([`super::chebyshev`]), in 2D and 3D by tables built at run time ([`super::graded`]).
pub(crate) fn small_solver(dim: usize, degree: usize) -> Option<SmallSolve> {
    Some(match (dim, degree) {
        (1, 4..) => return super::chebyshev::solver(degree),
        (2 | 3, 4..) => return super::graded::solver(dim, degree),
        (1, 1) => solve::<1, 2, 3>,
        (1, 2) => solve::<1, 3, 5>,
        (1, 3) => solve::<1, 4, 7>,
        (2, 1) => solve::<2, 3, 6>,
        (2, 2) => solve::<2, 6, 15>,
        (2, 3) => solve::<2, 10, 28>,
        (3, 1) => solve::<3, 4, 10>,
        (3, 2) => solve::<3, 10, 35>,
        (3, 3) => solve::<3, 20, 84>,
        _ => return None,
    })
}

/// The first `N` exponents in `D` variables in graded order (the order of `Basis::new`).
const fn graded<const D: usize, const N: usize>() -> [[usize; 3]; N] {
    let mut out = [[0; 3]; N];
    let mut n = 0;
    let mut total = 0;
    while n < N {
        let mut a = total + 1;
        while a > 0 && n < N {
            a -= 1;
            let mut b = total - a + 1;
            while b > 0 && n < N {
                b -= 1;
                let c = total - a - b;
                if (D == 1 && b == 0 && c == 0) || (D == 2 && c == 0) || D == 3 {
                    out[n] = [a, b, c];
                    n += 1;
                }
            }
        }
        total += 1;
    }
    out
}

/// `pairs[k][l]`: the index among the K moment exponents of alpha_k + alpha_l.
const fn pairs<const D: usize, const M: usize, const K: usize>() -> [[usize; M]; M] {
    let basis = graded::<D, M>();
    let moments = graded::<D, K>();
    let mut out = [[0; M]; M];
    let mut k = 0;
    while k < M {
        let mut l = 0;
        while l < M {
            let (a, b) = (basis[k], basis[l]);
            let mut i = 0;
            while !(moments[i][0] == a[0] + b[0] && moments[i][1] == a[1] + b[1] && moments[i][2] == a[2] + b[2]) {
                i += 1; // out of bounds (a compile error) if K is too small for the pair
            }
            out[k][l] = i;
            l += 1;
        }
        k += 1;
    }
    out
}

#[cfg(test)]
const fn total<const N: usize>(e: &[[usize; 3]; N]) -> usize {
    e[N - 1][0] + e[N - 1][1] + e[N - 1][2]
}

/// Compile-time tables for `D` variables, `M` basis monomials and `K` moments.
struct Table<const D: usize, const M: usize, const K: usize>;

impl<const D: usize, const M: usize, const K: usize> Table<D, M, K> {
    #[cfg(test)]
    const BASIS: [[usize; 3]; M] = graded::<D, M>();
    #[cfg(test)]
    const MOMENTS: [[usize; 3]; K] = graded::<D, K>();
    const PAIRS: [[usize; M]; M] = pairs::<D, M, K>();
    const BASIS_PARENTS: [(usize, usize); M] = parents::<D, M>();
    const MOMENT_PARENTS: [(usize, usize); K] = parents::<D, K>();
    #[cfg(test)]
    const DEGREE: usize = total(&Self::BASIS);
    #[cfg(test)]
    const TOP: usize = total(&Self::MOMENTS);
}

/// For each exponent after the first: (index of the exponent with one power of `axis` fewer,
/// axis), so each monomial costs one product. Graded order puts the parent first.
const fn parents<const D: usize, const N: usize>() -> [(usize, usize); N] {
    let e = graded::<D, N>();
    let mut out = [(0, 0); N];
    let mut i = 1;
    while i < N {
        let mut axis = 0;
        while e[i][axis] == 0 {
            axis += 1;
        }
        let mut parent = e[i];
        parent[axis] -= 1;
        let mut j = 0;
        while !(e[j][0] == parent[0] && e[j][1] == parent[1] && e[j][2] == parent[2]) {
            j += 1;
        }
        out[i] = (j, axis);
        i += 1;
    }
    out
}

/// The `N` monomials at `y`, built by one product each from their `parents`.
#[inline(always)]
fn monomials<const N: usize>(y: &[f64], parents: &[(usize, usize); N]) -> [f64; N] {
    let mut out = [1.0; N];
    for i in 1..N {
        let (j, axis) = parents[i];
        out[i] = out[j] * y[axis];
    }
    out
}

fn solve<const D: usize, const M: usize, const K: usize>(
    y: &[f64],
    w: &[f64],
    rhs: &[f64],
    out: &mut [f64],
    _scratch: &mut Vec<f64>,
) -> bool {
    let mut s = [0.0; K];
    for (yj, &wj) in y.chunks_exact(D).zip(w) {
        let q = monomials(yj, &Table::<D, M, K>::MOMENT_PARENTS);
        for b in 0..K {
            s[b] += wj * q[b];
        }
    }
    // LDL^T of M in place: the strict lower triangle of `a` becomes L
    let pairs = &Table::<D, M, K>::PAIRS;
    let mut a = [[0.0; M]; M];
    for k in 0..M {
        for l in 0..=k {
            a[k][l] = s[pairs[k][l]];
        }
    }
    let mut d = [0.0; M];
    for k in 0..M {
        let mut dk = a[k][k];
        for l in 0..k {
            dk -= a[k][l] * a[k][l] * d[l];
        }
        // a NaN diagonal makes dk NaN too
        if dk.is_nan() || dk <= MIN_PIVOT * a[k][k] {
            return false;
        }
        d[k] = dk;
        for i in k + 1..M {
            let mut v = a[i][k];
            for l in 0..k {
                v -= a[i][l] * a[k][l] * d[l];
            }
            a[i][k] = v / dk;
        }
    }
    let mut c = [0.0; M];
    c.copy_from_slice(rhs);
    for i in 0..M {
        for l in 0..i {
            c[i] -= a[i][l] * c[l];
        }
    }
    for i in 0..M {
        c[i] /= d[i];
    }
    for i in (0..M).rev() {
        for l in i + 1..M {
            c[i] -= a[l][i] * c[l];
        }
    }
    for ((o, yj), &wj) in out.iter_mut().zip(y.chunks_exact(D)).zip(w) {
        let p = monomials(yj, &Table::<D, M, K>::BASIS_PARENTS);
        let mut v = 0.0;
        for k in 0..M {
            v += p[k] * c[k];
        }
        *o = wj * v;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::super::monomials::Basis;
    use super::*;

    fn check_tables<const D: usize, const M: usize, const K: usize>() {
        let basis = Basis::new(D, Table::<D, M, K>::DEGREE);
        assert_eq!(basis.exponents, Table::<D, M, K>::BASIS.to_vec(), "{D}D basis order");
        assert_eq!(Basis::new(D, Table::<D, M, K>::TOP).exponents, Table::<D, M, K>::MOMENTS.to_vec());
        assert_eq!(Table::<D, M, K>::TOP, 2 * Table::<D, M, K>::DEGREE);
        let y = [0.7, -0.3, 0.45];
        let q = monomials(&y, &Table::<D, M, K>::MOMENT_PARENTS);
        for (qi, e) in q.iter().zip(&Table::<D, M, K>::MOMENTS) {
            let want: f64 = (0..D).map(|a| y[a].powi(e[a] as i32)).product();
            assert!((qi - want).abs() <= 1e-15 * want.abs(), "{D}D y^{e:?}: {qi} vs {want}");
        }
    }

    #[test]
    fn tables_follow_the_basis_order() {
        check_tables::<1, 2, 3>();
        check_tables::<1, 3, 5>();
        check_tables::<1, 4, 7>();
        check_tables::<2, 3, 6>();
        check_tables::<2, 6, 15>();
        check_tables::<2, 10, 28>();
        check_tables::<3, 4, 10>();
        check_tables::<3, 10, 35>();
        check_tables::<3, 20, 84>();
        for dim in 1..=3 {
            assert!(small_solver(dim, 0).is_none());
            assert!((1..=3).all(|p| small_solver(dim, p).is_some()));
        }
        // above degree 3, the Chebyshev path in 1D and the graded moments in 2D and 3D
        assert!((4..=12).all(|p| (1..=3).all(|dim| small_solver(dim, p).is_some())));
        assert!(small_solver(1, 13).is_none() && small_solver(2, 13).is_none());
    }

    #[test]
    fn a_collinear_direction_is_handed_back() {
        // 2D points all on the x axis: every y-monomial column of B is zero, so d_k = 0
        let y: Vec<f64> = (0..9).flat_map(|j| [j as f64 / 8.0 - 0.5, 0.0]).collect();
        let w = vec![1.0; 9];
        let mut out = vec![0.0; 9];
        let solve = small_solver(2, 2).unwrap();
        assert!(!solve(&y, &w, &[0.0, 0.0, 0.0, 2.0, 0.0, 2.0], &mut out, &mut Vec::new()));
        // the same points as a 1D row are fine, and reproduce the second derivative of y^2
        let y1: Vec<f64> = y.iter().step_by(2).copied().collect();
        assert!(small_solver(1, 2).unwrap()(&y1, &w, &[0.0, 0.0, 2.0], &mut out, &mut Vec::new()));
        let d2: f64 = out.iter().zip(&y1).map(|(o, v)| o * v * v).sum();
        assert!((d2 - 2.0).abs() < 1e-12, "{d2}");
    }
}
