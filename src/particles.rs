//! [`Particles`]: positions (and optionally volumes) checked once, then trusted by every stage.
//!
//! Every stage that reads particle positions (the neighbour search, the operator assembly, the
//! nested-dissection ordering) takes a `Particles`, so the checks live here and nowhere else:
//! a dimension of 1, 2 or 3, a length that is a whole number of points, finite coordinates
//! and, when volumes are given, one finite positive volume per particle.
//!
//! ```
//! use sphkit::Particles;
//! let p = Particles::new(&[0.0, 0.5, 1.0], 1).unwrap().with_volumes(&[0.25, 0.5, 0.25]).unwrap();
//! assert_eq!((p.len(), p.dim()), (3, 1));
//! assert!(Particles::new(&[0.0, f64::NAN], 1).is_err());
//! ```

use rayon::prelude::*;

use crate::error::SphError;

/// Validated particle positions (row-major, `dim` coordinates per particle) and volumes
/// V = m / rho (empty when not given), in a space periodic along some axes (box lengths
/// `period`, infinite on open axes): the operators then measure minimum-image displacements.
#[derive(Clone, Copy, Debug)]
pub struct Particles<'a> {
    points: &'a [f64],
    volumes: &'a [f64],
    dim: usize,
    period: [f64; 3],
}

/// No axis periodic.
pub const OPEN: [f64; 3] = [f64::INFINITY; 3];

/// Inputs at least this long are checked in parallel blocks of this size.
const CHECK_BLOCK: usize = 1 << 14;

/// The position of the first value of `values` for which `bad` holds, found in parallel blocks
/// (the first block that has one), so the error names the same entry whatever the thread count.
fn first_bad(values: &[f64], bad: impl Fn(f64) -> bool + Sync) -> Option<usize> {
    // A fold without early exit vectorises; the position is searched for only on failure.
    let any = |block: &[f64]| block.iter().fold(false, |acc, &v| acc | bad(v));
    values
        .par_chunks(CHECK_BLOCK)
        .enumerate()
        .find_map_first(|(b, block)| any(block).then(|| b * CHECK_BLOCK + block.iter().position(|&v| bad(v)).unwrap()))
}

impl<'a> Particles<'a> {
    /// Positions `points` (row-major, `dim` per particle, `dim` in 1..=3), every one finite.
    ///
    /// Errors (`InvalidArgument`, argument `points`): a bad `dim`, a length that is not a
    /// multiple of `dim`, a non-finite coordinate (naming the particle and the value).
    pub fn new(points: &'a [f64], dim: usize) -> Result<Particles<'a>, SphError> {
        if !(1..=3).contains(&dim) {
            return Err(SphError::invalid(
                "points",
                format!("must have 1, 2 or 3 coordinates per particle, got {dim}"),
            ));
        }
        if !points.len().is_multiple_of(dim) {
            return Err(SphError::invalid(
                "points",
                format!("length {} is not a multiple of the dimension {dim}", points.len()),
            ));
        }
        if let Some(k) = first_bad(points, |v| !v.is_finite()) {
            return Err(SphError::invalid(
                "points",
                format!("particle {} has a non-finite coordinate ({})", k / dim, points[k]),
            ));
        }
        Ok(Particles { points, volumes: &[], dim, period: OPEN })
    }

    /// The same particles in a space periodic with box length `period[a]` along axis `a`
    /// (infinite: open). Coordinates should lie in `[0, period[a])`; displacements are folded
    /// to the minimum image once, which holds for any two points of one box.
    ///
    /// Errors (`InvalidArgument`, argument `periodic`): a length that is not > 0 (NaN included).
    pub fn periodic(self, period: [f64; 3]) -> Result<Particles<'a>, SphError> {
        if let Some(a) = period.iter().position(|l| l.is_nan() || *l <= 0.0) {
            return Err(SphError::invalid("periodic", format!("box length {} on axis {a} must be > 0", period[a])));
        }
        Ok(Particles { period, ..self })
    }

    /// The same particles with volumes, one finite `> 0` value per particle.
    ///
    /// Errors (`InvalidArgument`, argument `volumes`): a wrong length, or a value that is not
    /// finite and positive (naming the particle).
    pub fn with_volumes(self, volumes: &'a [f64]) -> Result<Particles<'a>, SphError> {
        if volumes.len() != self.len() {
            return Err(SphError::invalid(
                "volumes",
                format!("has {} entries for {} particles", volumes.len(), self.len()),
            ));
        }
        if let Some(i) = first_bad(volumes, |v| !(v.is_finite() && v > 0.0)) {
            return Err(SphError::invalid("volumes", format!("volumes[{i}] = {} must be finite and > 0", volumes[i])));
        }
        Ok(Particles { volumes, ..self })
    }

    /// Particles whose owner validated them with [`Particles::new`] and
    /// [`Particles::with_volumes`] when it made its copy (checked in debug builds only).
    #[cfg_attr(not(feature = "python"), allow(dead_code))]
    pub(crate) fn trusted(points: &'a [f64], volumes: &'a [f64], dim: usize, period: [f64; 3]) -> Particles<'a> {
        debug_assert!(Particles::new(points, dim).is_ok_and(|p| volumes.is_empty() || p.with_volumes(volumes).is_ok()));
        Particles { points, volumes, dim, period }
    }

    /// The box length per axis (infinite on open axes).
    pub fn period(&self) -> [f64; 3] {
        self.period
    }

    /// Whether no axis is periodic.
    #[inline]
    pub fn is_open(&self) -> bool {
        self.period == OPEN
    }

    /// `d`, a difference of coordinates along `axis`, folded to the minimum image.
    #[inline]
    pub fn image(&self, axis: usize, d: f64) -> f64 {
        let l = self.period[axis];
        // on an open axis l is infinite and neither branch fires
        if d > 0.5 * l {
            d - l
        } else if d < -0.5 * l {
            d + l
        } else {
            d
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.points.len() / self.dim
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Coordinates per particle.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Every coordinate, row-major.
    pub fn points(&self) -> &'a [f64] {
        self.points
    }

    /// The volumes; empty when none were given.
    pub fn volumes(&self) -> &'a [f64] {
        self.volumes
    }

    /// Whether volumes were given.
    pub fn has_volumes(&self) -> bool {
        !self.volumes.is_empty() || self.points.is_empty()
    }

    /// The coordinates of particle `i`.
    #[inline]
    pub fn point(&self, i: usize) -> &'a [f64] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    /// The volume of particle `i` (volumes must have been given).
    #[inline]
    pub fn volume(&self, i: usize) -> f64 {
        self.volumes[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_bad_entry_is_named_whatever_the_block() {
        let mut x = vec![0.0; 3 * CHECK_BLOCK];
        x[2 * CHECK_BLOCK + 7] = f64::INFINITY;
        x[3 * CHECK_BLOCK - 1] = f64::NAN;
        let err = Particles::new(&x, 1).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("points: particle {} has a non-finite coordinate (inf)", 2 * CHECK_BLOCK + 7)
        );
        let p = Particles::new(&x[..4], 2).unwrap();
        assert!(p.with_volumes(&[1.0]).is_err());
        assert!(p.with_volumes(&[1.0, 0.0]).unwrap_err().to_string().contains("volumes[1] = 0"));
        assert_eq!(p.with_volumes(&[1.0, 2.0]).unwrap().volume(1), 2.0);
        assert!(Particles::new(&x[..3], 2).is_err());
        assert!(Particles::new(&x[..3], 4).is_err());
    }
}
