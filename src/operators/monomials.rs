//! Monomials y^alpha with |alpha| <= degree in 1 to 3 variables, in graded order.

/// The monomial basis of polynomials of total degree <= `degree` in `dim` variables.
#[derive(Clone, Debug)]
pub(crate) struct Basis {
    pub exponents: Vec<[usize; 3]>,
    pub degree: usize,
    pub dim: usize,
}

impl Basis {
    pub fn new(dim: usize, degree: usize) -> Basis {
        let mut exponents = Vec::new();
        for total in 0..=degree {
            for a in (0..=total).rev() {
                if dim == 1 {
                    if a == total {
                        exponents.push([a, 0, 0]);
                    }
                    continue;
                }
                for b in (0..=total - a).rev() {
                    let c = total - a - b;
                    if (dim == 2 && c == 0) || dim == 3 {
                        exponents.push([a, b, c]);
                    }
                }
            }
        }
        Basis { exponents, degree, dim }
    }

    pub fn len(&self) -> usize {
        self.exponents.len()
    }

    /// The number of monomials of degree <= `degree` in `dim` variables, C(degree + dim, dim),
    /// without building the basis.
    pub fn size(dim: usize, degree: usize) -> usize {
        (1..=dim).fold(1, |c, i| c * (degree + i) / i)
    }

    /// All monomials at `y`; `powers` is scratch of length dim * (degree + 1).
    #[inline]
    pub fn eval(&self, y: &[f64], powers: &mut [f64], out: &mut [f64]) {
        let stride = self.degree + 1;
        for a in 0..self.dim {
            let p = &mut powers[a * stride..(a + 1) * stride];
            p[0] = 1.0;
            for e in 1..stride {
                p[e] = p[e - 1] * y[a];
            }
        }
        for (o, alpha) in out.iter_mut().zip(&self.exponents) {
            let mut v = 1.0;
            for a in 0..self.dim {
                v *= powers[a * stride + alpha[a]];
            }
            *o = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Basis;

    #[test]
    fn sizes_are_binomials() {
        // C(p + d, d)
        assert_eq!(Basis::new(1, 7).len(), 8);
        assert_eq!(Basis::new(2, 3).len(), 10);
        assert_eq!(Basis::new(2, 5).len(), 21);
        assert_eq!(Basis::new(3, 3).len(), 20);
        let b = Basis::new(3, 4);
        let mut sorted = b.exponents.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), b.len());
        for dim in 1..=3 {
            for degree in 0..=12 {
                assert_eq!(Basis::size(dim, degree), Basis::new(dim, degree).len(), "{dim}D degree {degree}");
            }
        }
    }
}
