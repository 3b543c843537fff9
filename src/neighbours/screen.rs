//! Single-precision screening of the count pass: a gathered cell's candidates as f32 offsets
//! from the cell's centre, so that a query's squared distances to them take half the vector
//! width of f64 and its neighbour mask comes out twice as fast.
//!
//! The screen decides only the candidates it can decide for certain. With every coordinate
//! within `A` (per axis) of the centre, the f32 squared distance differs from the exact one by
//! at most about 5e-6 A^2 (the error bound below); candidates whose f32 value lies within a
//! band of [`BAND_PER_A2`] A^2 around the threshold are decided by the exact f64 test, the one
//! the rest of the search uses. So the masks are bit for bit those of the f64 path, including
//! points exactly on the support edge. Cells where the bound would be useless (coordinates far
//! from the centre relative to the radius) or f32 could underflow or overflow are not screened.
//!
//! Error bound. Let `u = f32(y - c)`, `v = f32(x - c)` for a candidate `y`, a query `x` and the
//! centre `c`, each within `A` of `c` on each axis, so `|d_a| = |x_a - y_a| <= 2A`. Rounding to
//! f32 (unit roundoff `e = 2^-24`; the f64 subtraction adds `2^-53`) gives `|v - u - d_a| <= 2A
//! (e + 2^-53)`, and the f32 difference `d'_a` adds `e |d'_a|`, so `|d'_a - d_a| <= 4.001 e A`
//! and the error vector `|d' - d| <= sqrt(3) 4.001 e A`. Squaring and summing three terms in
//! f32 rounds at most three times. Altogether `|r2' - r2| <= 2 |d| |d' - d| + |d' - d|^2 +
//! 3.001 e |d'|^2 <= 5.1e-6 A^2` for `|d| <= 2 sqrt(3) A`. The band is nine times that.

/// Half-width of the exact-check band around the threshold, in units of `A^2`.
const BAND_PER_A2: f64 = 4.6e-5;

/// Cells whose coordinates reach farther than this many radii from the centre are not
/// screened (the band would hold a large part of the candidates).
const MAX_A_PER_RADIUS: f64 = 16.0;

/// `A^2` must lie in this range: f32 squares neither underflow (subnormals would break the
/// relative bound) nor overflow.
const MIN_A2: f64 = 1e-30;
const MAX_A2: f64 = 1e30;

/// A gathered cell's candidates as f32 offsets from the cell's centre.
pub(crate) struct Screen<const D: usize> {
    /// Whether the current cell's candidates are loaded (else the caller uses f64 only).
    pub(crate) active: bool,
    centre: [f64; D],
    /// Largest `|y_a - c_a|` over the candidates and axes.
    a_max: f64,
    /// Offsets per axis, padded with +inf to a whole number of mask words.
    cols: [Vec<f32>; D],
    /// Per mask word of a query: f32 distance below the lower threshold, below the upper.
    inside: Vec<u64>,
    maybe: Vec<u64>,
}

impl<const D: usize> Screen<D> {
    pub(crate) fn new() -> Self {
        Screen {
            active: false,
            centre: [0.0; D],
            a_max: 0.0,
            cols: std::array::from_fn(|_| Vec::new()),
            inside: Vec::new(),
            maybe: Vec::new(),
        }
    }

    /// Load the candidates at cell-list positions `pos` (of `coords`, one array per axis) of a
    /// cell centred at `centre`; leaves the screen inactive when the cell cannot be screened.
    #[inline(always)]
    pub(crate) fn load(&mut self, centre: [f64; D], cols: [&[f64]; D], radius: f64) {
        // The largest |offset| from the f32 offsets' bit patterns (an integer maximum, which
        // vectorises), widened by more than their rounding to bound the exact offsets.
        let mut bits_max = 0u32;
        for (ax, col) in cols.iter().enumerate() {
            let c = centre[ax];
            let out = &mut self.cols[ax];
            out.clear();
            out.extend(col.iter().map(|&y| (y - c) as f32));
            bits_max = out.iter().fold(bits_max, |m, u| m.max(u.to_bits() & 0x7fff_ffff));
            // Padding: infinitely far, never a neighbour nor in the band.
            out.resize(col.len().div_ceil(64) * 64, f32::INFINITY);
        }
        let a_max = f64::from(f32::from_bits(bits_max)) * (1.0 + 1e-6);
        self.active = usable(a_max, radius);
        self.centre = centre;
        self.a_max = a_max;
    }

    /// Append the mask of the candidates within the radius of `x` to `out` (whose capacity
    /// holds it), deciding the band's candidates by `exact(slot)`. False (nothing appended)
    /// if `x` is too far from the centre to be screened.
    #[inline(always)]
    pub(crate) fn record(
        &mut self,
        x: &[f64; D],
        r2_max: f64,
        radius: f64,
        exact: impl Fn(usize) -> bool,
        out: &mut Vec<u64>,
    ) -> bool {
        let v: [f64; D] = std::array::from_fn(|ax| x[ax] - self.centre[ax]);
        let a_max = v.iter().fold(self.a_max, |m, &d| m.max(d.abs()));
        if !usable(a_max, radius) {
            return false;
        }
        let band = BAND_PER_A2 * a_max * a_max;
        // Thresholds rounded outward to f32: below `lo` certainly a neighbour, above `hi`
        // certainly not.
        let lo = ((r2_max - band) as f32).next_down();
        let hi = ((r2_max + band) as f32).next_up();
        let nw = self.cols[0].len() / 64;
        if self.inside.len() < nw {
            self.inside.resize(nw, 0);
            self.maybe.resize(nw, 0);
        }
        let v: [f32; D] = v.map(|d| d as f32);
        let cols: [&[f32]; D] = std::array::from_fn(|ax| &self.cols[ax][..]);
        let (inside, maybe) = (&mut self.inside[..nw], &mut self.maybe[..nw]);
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            // SAFETY: this CPU has AVX2 (checked just above).
            unsafe { words_avx2(&v, &cols, lo, hi, inside, maybe) };
        } else {
            words_portable(&v, &cols, lo, hi, inside, maybe);
        }
        #[cfg(not(target_arch = "x86_64"))]
        words_portable(&v, &cols, lo, hi, inside, maybe);
        for (w, (&m_in, &m_maybe)) in inside.iter().zip(maybe.iter()).enumerate() {
            let mut word = m_in;
            let mut band_bits = m_maybe & !m_in;
            while band_bits != 0 {
                let b = band_bits.trailing_zeros() as usize;
                word |= u64::from(exact(64 * w + b)) << b;
                band_bits &= band_bits - 1;
            }
            out.push(word);
        }
        true
    }
}

/// Whether coordinates within `a_max` of the centre can be screened for this radius.
#[inline(always)]
fn usable(a_max: f64, radius: f64) -> bool {
    let a2 = a_max * a_max;
    a_max <= MAX_A_PER_RADIUS * radius && (MIN_A2..=MAX_A2).contains(&a2) && radius * radius <= MAX_A2
}

/// The words of `r2 <= lo` and `r2 <= hi`, bit `b` of word `w` for candidate `64 w + b`, where
/// `r2` is the f32 squared distance from `v` summed over axes in order.
fn words_portable<const D: usize>(
    v: &[f32; D],
    cols: &[&[f32]; D],
    lo: f32,
    hi: f32,
    inside: &mut [u64],
    maybe: &mut [u64],
) {
    for (w, (m_in, m_maybe)) in inside.iter_mut().zip(maybe.iter_mut()).enumerate() {
        (*m_in, *m_maybe) = (0, 0);
        for b in 0..64 {
            let k = 64 * w + b;
            let mut s = 0.0f32;
            for ax in 0..D {
                let d = v[ax] - cols[ax][k];
                s += d * d;
            }
            *m_in |= u64::from(s <= lo) << b;
            *m_maybe |= u64::from(s <= hi) << b;
        }
    }
}

/// [`words_portable`] eight candidates per instruction (bit for bit the same: the same
/// operations in the same order, each lane rounded as the scalar code rounds).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn words_avx2<const D: usize>(
    v: &[f32; D],
    cols: &[&[f32]; D],
    lo: f32,
    hi: f32,
    inside: &mut [u64],
    maybe: &mut [u64],
) {
    use std::arch::x86_64::*;
    let nw = inside.len();
    assert!(maybe.len() == nw && cols.iter().all(|c| c.len() >= 64 * nw));
    let (vlo, vhi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
    let vv: [__m256; D] = std::array::from_fn(|ax| _mm256_set1_ps(v[ax]));
    for w in 0..nw {
        let (mut m_in, mut m_maybe) = (0u64, 0u64);
        for g in 0..8 {
            let k = 64 * w + 8 * g;
            let mut s = _mm256_setzero_ps();
            for ax in 0..D {
                // SAFETY: k + 8 <= 64 nw <= cols[ax].len() (asserted above).
                let y = unsafe { _mm256_loadu_ps(cols[ax].as_ptr().add(k)) };
                let d = _mm256_sub_ps(vv[ax], y);
                s = _mm256_add_ps(s, _mm256_mul_ps(d, d));
            }
            let bits_in = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(s, vlo)) as u32 as u64;
            let bits_maybe = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(s, vhi)) as u32 as u64;
            m_in |= bits_in << (8 * g);
            m_maybe |= bits_maybe << (8 * g);
        }
        inside[w] = m_in;
        maybe[w] = m_maybe;
    }
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    use super::*;
    use crate::neighbours::geometry::r2_threshold;

    /// Candidates spread over the cell's neighbourhood, many of them within a few ulps of the
    /// support edge of the query (where f32 cannot decide), at scales from 1e-6 to 1e6: every
    /// mask bit must be the exact f64 decision, on both instruction paths.
    #[test]
    fn masks_are_the_exact_decisions() {
        let mut rng = StdRng::seed_from_u64(11);
        for trial in 0..400 {
            let scale = 10f64.powi(rng.random_range(-6..=6));
            let radius = scale * rng.random_range(0.5..2.0);
            let r2_max = r2_threshold(radius);
            let centre = [rng.random_range(-100.0..100.0) * scale, rng.random_range(-100.0..100.0) * scale, 0.0];
            let x: [f64; 3] = std::array::from_fn(|a| centre[a] + rng.random_range(-0.5..0.5) * radius);
            let n = rng.random_range(1..300);
            let cols: [Vec<f64>; 3] = {
                let mut cols: [Vec<f64>; 3] = Default::default();
                for _ in 0..n {
                    let p: [f64; 3] = if rng.random_bool(0.5) {
                        // On the sphere of radius `radius` about x, nudged by a few ulps.
                        let dir: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                        let len = dir.iter().map(|d| d * d).sum::<f64>().sqrt().max(1e-3);
                        let r = radius * (1.0 + rng.random_range(-4..=4) as f64 * f64::EPSILON);
                        std::array::from_fn(|a| x[a] + dir[a] / len * r)
                    } else {
                        std::array::from_fn(|a| centre[a] + rng.random_range(-2.0..2.0) * radius)
                    };
                    for a in 0..3 {
                        cols[a].push(p[a]);
                    }
                }
                cols
            };
            let exact = |t: usize| (0..3).map(|a| (x[a] - cols[a][t]) * (x[a] - cols[a][t])).sum::<f64>() <= r2_max;
            let want: Vec<bool> = (0..n).map(exact).collect();
            for baseline in [false, true] {
                crate::simd::FORCE_BASELINE.store(baseline, std::sync::atomic::Ordering::Relaxed);
                let mut screen = Screen::<3>::new();
                screen.load(centre, [&cols[0], &cols[1], &cols[2]], radius);
                assert!(screen.active, "trial {trial}: a cell this size is screened");
                let mut out = Vec::with_capacity(n.div_ceil(64));
                assert!(screen.record(&x, r2_max, radius, exact, &mut out));
                let got: Vec<bool> = (0..n).map(|t| out[t / 64] >> (t % 64) & 1 == 1).collect();
                assert_eq!(got, want, "trial {trial}, baseline {baseline}");
                assert!(out.iter().enumerate().all(|(w, m)| 64 * w + 64 - m.leading_zeros() as usize <= n));
            }
            crate::simd::FORCE_BASELINE.store(false, std::sync::atomic::Ordering::Relaxed);
        }
    }
}
