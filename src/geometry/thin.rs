//! [`thin`]: a subset of points separated by their spacings, chosen greedily in order.

use super::SeparationGrid;
use crate::error::SphError;

/// The indices of the points kept when each of `points`, in order, is kept exactly when no
/// point kept before it lies closer than its own `spacing`. Every dropped point has a kept one
/// within its spacing, so the kept points cover the input at that resolution.
pub fn thin<const D: usize>(points: &[[f64; D]], spacing: &[f64]) -> Result<Vec<usize>, SphError> {
    if spacing.len() != points.len() {
        return Err(SphError::invalid("spacing", format!("has {} values for {} points", spacing.len(), points.len())));
    }
    if points.is_empty() {
        return Ok(Vec::new());
    }
    if let Some(k) = spacing.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(SphError::invalid("spacing", format!("must be positive and finite, got {} at {k}", spacing[k])));
    }
    if let Some(k) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(SphError::invalid("points", format!("point {k} is not finite")));
    }
    let lo: [f64; D] = std::array::from_fn(|a| points.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min));
    let hi: [f64; D] = std::array::from_fn(|a| points.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max));
    let smallest = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    let largest = spacing.iter().copied().fold(0.0, f64::max);
    let mut grid = SeparationGrid::new(lo, hi, smallest, largest, points.len())?;
    let mut kept = Vec::new();
    for (k, p) in points.iter().enumerate() {
        if grid.is_clear(p, spacing[k]) {
            grid.insert(*p);
            kept.push(k);
        }
    }
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_a_separated_covering_subset() {
        let points: Vec<[f64; 2]> = (0..100).map(|k| [k as f64 * 0.01, 0.0]).collect();
        let kept = thin(&points, &[0.035; 100]).unwrap();
        assert_eq!(
            kept,
            vec![0, 4, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 52, 56, 60, 64, 68, 72, 76, 80, 84, 88, 92, 96]
        );
        assert!(thin(&points, &[0.0; 100]).is_err());
    }
}
