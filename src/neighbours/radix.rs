//! Sorting a gathered cell's candidates by the caller's index.
//!
//! The keys are `(index << shift) | slot`. The indices of one cell's candidates span a narrow
//! range when the caller's order has any spatial locality (lattices, cell-sorted or
//! space-filling-curve orders): then an LSD radix sort on the offset `index - min` needs only
//! two or three digit passes and no comparisons, where a comparison sort mispredicts about
//! every other branch. Wide spans (random orders) fall back to the comparison sort.

/// Passes at most; more and the comparison sort is as fast.
const MAX_PASSES: u32 = 3;

/// Widest digit: its histogram (2^bits counters, cleared and summed each pass) must stay
/// small next to the few hundred keys of a cell.
const MAX_DIGIT_BITS: u32 = 10;

/// Sort `keys` (distinct, `(index << shift) | slot`) ascending, using `tmp` as scratch.
pub(crate) fn sort_keys(keys: &mut Vec<u64>, tmp: &mut Vec<u64>, shift: u32) {
    let Some((lo, hi)) = keys.iter().fold(None, |acc: Option<(u64, u64)>, &k| {
        let i = k >> shift;
        Some(acc.map_or((i, i), |(lo, hi)| (lo.min(i), hi.max(i))))
    }) else {
        return;
    };
    let bits = 64 - (hi - lo).leading_zeros();
    // As few passes as digits of at most MAX_DIGIT_BITS allow, the bits split evenly.
    let passes = bits.div_ceil(MAX_DIGIT_BITS).max(1);
    let digit_bits = bits.div_ceil(passes);
    if passes > MAX_PASSES || keys.len() < 64 {
        keys.sort_unstable();
        return;
    }
    tmp.clear();
    tmp.resize(keys.len(), 0);
    let base = lo << shift;
    let mask = (1u64 << digit_bits) - 1;
    let mut count = [0usize; 1 << MAX_DIGIT_BITS];
    let count = &mut count[..1 << digit_bits];
    for pass in 0..passes {
        let digit = |k: u64| (((k - base) >> (shift + digit_bits * pass)) & mask) as usize;
        count.fill(0);
        for &k in keys.iter() {
            count[digit(k)] += 1;
        }
        let mut at = 0usize;
        for c in count.iter_mut() {
            let n = *c;
            *c = at;
            at += n;
        }
        for &k in keys.iter() {
            let d = digit(k);
            tmp[count[d]] = k;
            count[d] += 1;
        }
        std::mem::swap(keys, tmp);
    }
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    #[test]
    fn sorts_like_sort_unstable() {
        let mut rng = StdRng::seed_from_u64(3);
        let mut tmp = Vec::new();
        for &(n, span) in &[
            (0usize, 1u64),
            (1, 1),
            (63, 100),
            (64, 100),
            (300, 255),
            (300, 256),
            (500, 1 << 16),
            (500, 1 << 24),
            (500, 1 << 25),
            (500, 1 << 29),
            (700, u32::MAX as u64),
        ] {
            let base: u64 = rng.random_range(0..1_000_000);
            let mut keys: Vec<u64> =
                (0..n).map(|slot| ((base + rng.random_range(0..span)) << 20) | slot as u64).collect();
            let mut want = keys.clone();
            want.sort_unstable();
            super::sort_keys(&mut keys, &mut tmp, 20);
            assert_eq!(keys, want, "n {n} span {span}");
        }
    }
}
