//! [`NodeField`]: a scalar field known at the nodes of a regular grid.

use crate::error::SphError;

/// Values at the nodes `lo + cell * k` (`k[a]` in `0..shape[a]`, the last axis fastest),
/// multilinearly interpolated in between and held constant beyond the grid.
#[derive(Clone, Debug)]
pub struct NodeField<const D: usize> {
    lo: [f64; D],
    cell: f64,
    shape: [usize; D],
    values: Vec<f64>,
}

impl<const D: usize> NodeField<D> {
    /// A field from its node values, checked: `shape` has at least two nodes per axis, `cell`
    /// is positive and finite, and there is one finite value per node. `name` names the field in
    /// errors.
    pub fn new(
        lo: [f64; D],
        cell: f64,
        shape: [usize; D],
        values: Vec<f64>,
        name: &'static str,
    ) -> Result<NodeField<D>, SphError> {
        if !(cell.is_finite() && cell > 0.0) || lo.iter().any(|v| !v.is_finite()) {
            return Err(SphError::invalid(name, "the grid needs a finite origin and a positive, finite cell"));
        }
        if shape.iter().any(|&s| s < 2) {
            return Err(SphError::invalid(name, "the grid needs at least two nodes per axis"));
        }
        let nodes: usize = shape.iter().product();
        if values.len() != nodes {
            return Err(SphError::invalid(name, format!("has {} values for {nodes} grid nodes", values.len())));
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(SphError::invalid(name, format!("is not finite at grid node {k}")));
        }
        Ok(NodeField { lo, cell, shape, values })
    }

    /// The smallest node value.
    pub fn min(&self) -> f64 {
        self.values.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// The largest node value.
    pub fn max(&self) -> f64 {
        self.values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }

    /// The field at `x`: multilinear in the cell holding `x` (clamped to the grid).
    pub fn at(&self, x: &[f64; D]) -> f64 {
        let mut base = [0usize; D];
        let mut frac = [0.0; D];
        for a in 0..D {
            let s = ((x[a] - self.lo[a]) / self.cell).clamp(0.0, (self.shape[a] - 1) as f64);
            let k = (s.floor() as usize).min(self.shape[a] - 2);
            base[a] = k;
            frac[a] = s - k as f64;
        }
        let mut total = 0.0;
        for corner in 0..(1usize << D) {
            let mut weight = 1.0;
            let mut index = 0;
            for a in 0..D {
                let up = (corner >> a) & 1;
                weight *= if up == 1 { frac[a] } else { 1.0 - frac[a] };
                index = index * self.shape[a] + base[a] + up;
            }
            total += weight * self.values[index];
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_linear_field_and_clamps_outside() {
        let (nx, ny) = (4, 3);
        let values: Vec<f64> = (0..nx * ny).map(|k| (k / ny) as f64 * 0.5 + 2.0 * (k % ny) as f64 * 0.5).collect();
        let f = NodeField::new([0.0, 0.0], 0.5, [nx, ny], values, "f").unwrap();
        assert!((f.at(&[0.3, 0.7]) - (0.3 + 2.0 * 0.7)).abs() < 1e-12);
        assert!((f.at(&[-1.0, 0.2]) - 0.4).abs() < 1e-12);
        assert_eq!(f.min(), 0.0);
        assert_eq!(f.max(), 1.5 + 2.0);
    }

    #[test]
    fn refuses_a_bad_grid() {
        assert!(NodeField::new([0.0], 0.0, [3], vec![0.0; 3], "f").is_err());
        assert!(NodeField::new([0.0], 1.0, [1], vec![0.0], "f").is_err());
        assert!(NodeField::new([0.0], 1.0, [3], vec![0.0, f64::NAN, 1.0], "f").is_err());
    }
}
