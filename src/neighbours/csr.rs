//! The two-pass CSR build: count every row's neighbours, check the memory the lists need, then
//! fill each row in place. Parallel over rows; each row depends on its own query alone, so the
//! output does not depend on the thread count. No allocation per row: each parallel task owns
//! one scratch buffer.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::cell_list::CellList;
use super::Csr;
use crate::error::SphError;

/// Query rows per parallel task.
const ROWS_PER_TASK: usize = 512;

/// Bytes one neighbour pair costs in the output (an i64 index and an f64 distance).
pub const BYTES_PER_PAIR: u128 = 16;

/// Number of particles of `cl` within the radius of `x` (branch-free candidate loop).
#[inline(always)]
fn count_row<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    ranges: &[(usize, usize)],
) -> usize {
    let mut k = 0usize;
    for &(a, b) in ranges {
        let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][a..b]);
        k += cl.geom.count_within::<P>(x, &cols);
    }
    k
}

/// Sort keys of a row: the caller's index above `SLOT_BITS` bits, the slot in `r2` below.
const SLOT_BITS: u32 = 24;

/// Write the neighbours of `x` (other than `skip`) sorted by caller's index into `idx`/`dst`,
/// which must have exactly their number of slots.
///
/// Candidates are written to the scratch unconditionally and kept by advancing the length, so
/// the loop has no data-dependent branch; packed u64 keys sort faster than (index, r2) pairs.
#[inline(always)]
fn fill_row<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    skip: usize,
    s: &mut Scratch<D>,
    idx: &mut [MaybeUninit<i64>],
    dst: &mut [MaybeUninit<f64>],
) {
    let r2_max = cl.geom.r2_max;
    let candidates: usize = s.ranges.iter().map(|&(a, b)| b - a).sum();
    if candidates < (1 << SLOT_BITS) {
        if s.keys.len() < candidates {
            s.keys.resize(candidates, 0);
            s.r2.resize(candidates, 0.0);
        }
        let (keys, r2s) = (&mut s.keys[..candidates], &mut s.r2[..candidates]);
        // Distances of all candidates first (vectorised), then a branch-free compaction.
        let mut at = 0usize;
        for &(a, b) in &s.ranges {
            let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][a..b]);
            let out = &mut r2s[at..at + (b - a)];
            cl.geom.r2_into::<P>(x, &cols, out);
            at += b - a;
        }
        let mut len = 0usize;
        let mut slot = 0usize;
        for &(a, b) in &s.ranges {
            for &j in &cl.id[a..b] {
                let r2 = r2s[slot];
                keys[len] = ((j as u64) << SLOT_BITS) | slot as u64;
                len += usize::from((r2 <= r2_max) & (j != skip));
                slot += 1;
            }
        }
        assert_eq!(len, idx.len(), "neighbour count changed between passes");
        let keys = &mut keys[..len];
        keys.sort_unstable();
        for ((&key, o), d) in keys.iter().zip(idx.iter_mut()).zip(dst.iter_mut()) {
            o.write((key >> SLOT_BITS) as i64);
            d.write(r2s[(key & ((1 << SLOT_BITS) - 1)) as usize].sqrt());
        }
    } else {
        // Rows with this many candidates are rare (and huge anyway): sort (index, r2) pairs.
        let mut row: Vec<(usize, f64)> = Vec::new();
        for &(a, b) in &s.ranges {
            let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][a..b]);
            let mut r2s = vec![0.0; b - a];
            cl.geom.r2_into::<P>(x, &cols, &mut r2s);
            for (k, &r2) in r2s.iter().enumerate() {
                if r2 <= r2_max && cl.id[a + k] != skip {
                    row.push((cl.id[a + k], r2));
                }
            }
        }
        assert_eq!(
            row.len(),
            idx.len(),
            "neighbour count changed between passes"
        );
        row.sort_unstable_by_key(|&(j, _)| j);
        for ((&(j, r2), o), d) in row.iter().zip(idx.iter_mut()).zip(dst.iter_mut()) {
            o.write(j as i64);
            d.write(r2.sqrt());
        }
    }
}

/// Per-task state: the candidate ranges of the last query cell, and a row buffer.
struct Scratch<const D: usize> {
    cell: Option<[i64; D]>,
    ranges: Vec<(usize, usize)>,
    keys: Vec<u64>,
    r2: Vec<f64>,
}

impl<const D: usize> Scratch<D> {
    fn new() -> Self {
        Scratch {
            cell: None,
            ranges: Vec::new(),
            keys: Vec::new(),
            r2: Vec::new(),
        }
    }

    #[inline]
    fn ranges_for(&mut self, cl: &CellList<D>, x: &[f64; D]) {
        let c = cl.geom.cell_of(x);
        if self.cell != Some(c) {
            cl.ranges(&c, &mut self.ranges);
            self.cell = Some(c);
        }
    }
}

/// Neighbour lists of the `queries` (wrapped like the data) against `cl`. With `skip_self`,
/// query `i` is data particle `i` and the pair (i, i) is left out. `limit_bytes` caps the
/// output size; exceeding it is [`SphError::OutOfMemory`].
pub(crate) fn build<const D: usize>(
    cl: &CellList<D>,
    queries: &[[f64; D]],
    skip_self: bool,
    limit_bytes: u128,
) -> Result<Csr, SphError> {
    if cl.geom.any_periodic() {
        build_p::<D, true>(cl, queries, skip_self, limit_bytes)
    } else {
        build_p::<D, false>(cl, queries, skip_self, limit_bytes)
    }
}

fn build_p<const D: usize, const P: bool>(
    cl: &CellList<D>,
    queries: &[[f64; D]],
    skip_self: bool,
    limit_bytes: u128,
) -> Result<Csr, SphError> {
    let n = queries.len();
    let too_big = |pairs: u128| {
        SphError::OutOfMemory {
        what: format!(
            "{pairs} neighbour pairs ({:.2} GB of output, limit {:.2} GB): lower the radius or use fewer points",
            (pairs * BYTES_PER_PAIR) as f64 / 1e9,
            limit_bytes as f64 / 1e9
        ),
    }
    };

    // Pass 1: count.
    let mut counts = try_vec::<usize>(n, "neighbour counts")?;
    counts.spare_capacity_mut()[..n]
        .par_chunks_mut(ROWS_PER_TASK)
        .enumerate()
        .for_each(|(t, out)| {
            let mut s = Scratch::new();
            for (r, c) in out.iter_mut().enumerate() {
                let i = t * ROWS_PER_TASK + r;
                let x = &queries[i];
                s.ranges_for(cl, x);
                let k = count_row::<D, P>(cl, x, &s.ranges);
                // A query that is data particle i always finds itself (distance exactly 0).
                c.write(k - usize::from(skip_self));
            }
        });
    // SAFETY: every one of the n slots was written just above.
    unsafe { counts.set_len(n) };

    let mut indptr = try_vec::<i64>(n + 1, "the CSR row pointer")?;
    indptr.push(0);
    let mut total: u128 = 0;
    for &c in &counts {
        total += c as u128;
        indptr.push(total.min(i64::MAX as u128) as i64);
    }
    if total * BYTES_PER_PAIR > limit_bytes || total > i64::MAX as u128 {
        return Err(too_big(total));
    }
    let total = total as usize;
    drop(counts);

    // Pass 2: fill, each task writing its own rows' contiguous slices.
    let mut indices =
        try_vec::<i64>(total, "neighbour indices").map_err(|_| too_big(total as u128))?;
    let mut distances =
        try_vec::<f64>(total, "neighbour distances").map_err(|_| too_big(total as u128))?;
    {
        let mut idx_rest = &mut indices.spare_capacity_mut()[..total];
        let mut dst_rest = &mut distances.spare_capacity_mut()[..total];
        let mut tasks = Vec::with_capacity(n.div_ceil(ROWS_PER_TASK));
        for start in (0..n).step_by(ROWS_PER_TASK) {
            let end = (start + ROWS_PER_TASK).min(n);
            let len = (indptr[end] - indptr[start]) as usize;
            let (a, b) = std::mem::take(&mut idx_rest).split_at_mut(len);
            let (c, d) = std::mem::take(&mut dst_rest).split_at_mut(len);
            (idx_rest, dst_rest) = (b, d);
            tasks.push((start, end, a, c));
        }
        tasks.into_par_iter().for_each(|(start, end, idx, dst)| {
            let mut s = Scratch::new();
            let mut at = 0usize;
            for (i, x) in (start..end).zip(&queries[start..end]) {
                s.ranges_for(cl, x);
                let want = (indptr[i + 1] - indptr[i]) as usize;
                let skip = if skip_self { i } else { usize::MAX };
                fill_row::<D, P>(
                    cl,
                    x,
                    skip,
                    &mut s,
                    &mut idx[at..at + want],
                    &mut dst[at..at + want],
                );
                at += want;
            }
            assert_eq!(at, idx.len());
        });
    }
    // SAFETY: the tasks above wrote every slot in 0..total (each asserts its slice is full).
    unsafe {
        indices.set_len(total);
        distances.set_len(total);
    }
    Ok(Csr {
        indptr,
        indices,
        distances,
        ncols: cl.len(),
    })
}

/// An empty vector with room for `n` elements, or OutOfMemory instead of an abort.
pub(crate) fn try_vec<T>(n: usize, what: &str) -> Result<Vec<T>, SphError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| SphError::OutOfMemory {
        what: format!("{what} ({n} elements)"),
    })?;
    Ok(v)
}

/// Bytes of memory the system reports available (Linux `MemAvailable`), if known.
pub(crate) fn available_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
