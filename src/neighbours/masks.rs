//! Neighbour bitmasks: the count pass records, for each query of a gathered cell, one bit per
//! candidate (set for a neighbour), so that the fill pass computes the distances of the
//! neighbours only instead of those of every candidate a second time.
//!
//! The candidates of a gathered cell are sorted by the caller's index, so visiting the set bits
//! in order yields the row already sorted. A mask costs one bit per candidate, a small fraction
//! of the 16 bytes each neighbour costs in the output; cells with more than
//! [`MAX_CANDIDATES`] candidates are not masked (their rows are recomputed in the fill pass),
//! which bounds the masks at `MAX_CANDIDATES / 8` bytes per query.

/// Cells with more candidates than this are not masked.
pub(crate) const MAX_CANDIDATES: usize = 1024;

/// Mask words for `candidates` candidates.
#[inline]
pub(crate) fn words(candidates: usize) -> usize {
    candidates.div_ceil(64)
}

/// Clear the bit of `skip` (a slot) in the mask `out[start..]`; returns its number of set bits.
#[inline]
pub(crate) fn finish(out: &mut [u64], start: usize, skip: Option<usize>) -> usize {
    if let Some(k) = skip {
        out[start + k / 64] &= !(1u64 << (k % 64));
    }
    out[start..].iter().map(|m| m.count_ones() as usize).sum()
}

/// Bit `b` set iff `r2[b] <= r2_max` (`r2` at most 64 long). (Explicit SSE2 compares with
/// movemask measured no faster than this loop.)
#[inline(always)]
pub(crate) fn word(r2: &[f64], r2_max: f64) -> u64 {
    debug_assert!(r2.len() <= 64);
    r2.iter().enumerate().fold(0u64, |m, (b, &r)| m | (u64::from(r <= r2_max) << b))
}
