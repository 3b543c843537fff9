//! The fill pass: every row's neighbours (sorted by the caller's index) and, when asked for,
//! their distances, written into the row's own slots of the output.
//!
//! The count pass's [`CountedBlock`] says which runs of queries have masks: those rows visit the
//! set bits of their mask over the saved candidates and compute the distances of the neighbours
//! only (by the count pass's formula, so bit for bit the same decisions). The other rows gather
//! (or not) again, as the count pass did, and compact their candidates.

use std::mem::MaybeUninit;
use std::ops::Range;

use super::cell_list::CellList;
use super::count::CountedBlock;
use super::gather::{Scratch, GATHER_MIN_QUERIES};
use super::masks;
use super::queries::Queries;
use super::sink::Sink;

/// Sort keys of a row: the caller's index above `SLOT_BITS` bits, the candidate slot below.
const SLOT_BITS: u32 = 24;

/// Where the fill pass writes: the neighbour indices and, if asked for, the distances.
pub(crate) struct Output<'a> {
    pub(crate) indices: Sink<usize>,
    pub(crate) distances: Option<Sink<f64>>,
    pub(crate) indptr: &'a [usize],
}

/// Pass 2 for one block of queries: each row into its slots of `out`, as `block` (what the
/// count pass found for the same queries) says. Returns the slots written (every slot of the
/// block's rows, since both passes see the same immutable points; the caller checks it).
/// Inlined into the AVX2-compiled caller.
#[inline(always)]
pub(crate) fn fill_task<const D: usize, const P: bool>(
    q: &Queries<'_, D>,
    block: &CountedBlock<D>,
    skip_self: bool,
    out: &Output<'_>,
) -> usize {
    let cl = q.cl;
    let mut s = Scratch::new();
    let mut written = 0usize;
    for run in &block.runs {
        let rows = run.queries.clone();
        match &run.masked {
            Some(m) => {
                let list = &block.candidates[m.candidates.clone()];
                let nw = masks::words(list.len());
                for (k, t) in rows.enumerate() {
                    let (i, x) = (q.order[t], q.point(t));
                    // SAFETY: this task owns query i (the blocks partition the queries).
                    let (idx, dst) = unsafe { row_slots(out, i) };
                    let mask = &block.masks[m.masks + k * nw..m.masks + (k + 1) * nw];
                    written += fill_masked::<D, P>(cl, &x, list, mask, idx, dst);
                }
            }
            None => {
                s.set_cell(cl, run.cell, rows.len() >= GATHER_MIN_QUERIES);
                for t in rows {
                    let (i, x) = (q.order[t], q.point(t));
                    // SAFETY: this task owns query i (the blocks partition the queries).
                    let (idx, dst) = unsafe { row_slots(out, i) };
                    written += fill_row::<D, P>(cl, &x, if skip_self { i } else { usize::MAX }, &mut s, idx, dst);
                }
            }
        }
    }
    written
}

/// Row `i`'s slots of the output.
///
/// # Safety
/// The caller owns query `i` (no other task writes or holds row `i`'s slots).
#[inline(always)]
#[allow(clippy::type_complexity, clippy::mut_from_ref)]
unsafe fn row_slots<'a>(
    out: &'a Output<'_>,
    i: usize,
) -> (&'a mut [MaybeUninit<usize>], Option<&'a mut [MaybeUninit<f64>]>) {
    let Range { start, end } = out.indptr[i]..out.indptr[i + 1];
    // SAFETY: row i's slots belong to query i alone, which the caller owns.
    unsafe { (out.indices.slots(start, end - start), out.distances.as_ref().map(|d| d.slots(start, end - start))) }
}

/// Fill one masked query's row from its mask over `list` (the cell-list positions of its
/// cell's candidates, saved by the count pass), in mask order, which is the caller's order.
/// Returns the slots written.
#[inline(always)]
fn fill_masked<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    list: &[u32],
    mask: &[u64],
    idx: &mut [MaybeUninit<usize>],
    dst: Option<&mut [MaybeUninit<f64>]>,
) -> usize {
    let n = list.len();
    let bits = idx.len();
    debug_assert_eq!(bits, mask.iter().map(|m| m.count_ones() as usize).sum::<usize>());
    let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][..]);
    let mut o = 0usize;
    let mut dst = dst;
    for (w, &m) in mask.iter().enumerate() {
        let mut m = m;
        while m != 0 {
            let slot = w * 64 + m.trailing_zeros() as usize;
            // One check against each common length lets the compiler drop the per-array ones.
            assert!(slot < n && o < bits);
            let k = list[slot] as usize;
            idx[o].write(cl.id[k]);
            if let Some(d) = dst.as_deref_mut() {
                d[o].write(cl.geom.r2_at::<P>(x, &cols, k).sqrt());
            }
            o += 1;
            m &= m - 1;
        }
    }
    o
}

/// Keep the candidates with `r2 <= r2_max` and id != `skip`, in order, in `sel_j`/`sel_r2`
/// (each at least as long as `r2`); returns how many. Branch-free: every candidate is stored
/// and the length advances only for neighbours.
#[inline(always)]
fn compact(r2: &[f64], ids: &[usize], r2_max: f64, skip: usize, sel_j: &mut [usize], sel_r2: &mut [f64]) -> usize {
    let n = r2.len();
    assert!(ids.len() == n && sel_j.len() >= n && sel_r2.len() >= n);
    let mut len = 0usize;
    for k in 0..n {
        let (r, j) = (r2[k], ids[k]);
        sel_j[len] = j;
        sel_r2[len] = r;
        len += usize::from((r <= r2_max) & (j != skip));
    }
    len
}

/// Write the neighbours of `x` (other than `skip`) sorted by caller's index into `idx` (and
/// their distances into `dst`), which have exactly their number of slots. Uses the gathered
/// candidates when present.
///
/// Distances are computed for all candidates first (vectorised), then kept by a branch-free
/// compaction that advances the length only for neighbours. Returns the slots written.
#[inline(always)]
fn fill_row<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    skip: usize,
    s: &mut Scratch<D>,
    idx: &mut [MaybeUninit<usize>],
    dst: Option<&mut [MaybeUninit<f64>]>,
) -> usize {
    let r2_max = cl.geom.r2_max;
    if s.gathered {
        let n = s.cand.len;
        if s.r2.len() < n {
            s.r2.resize(n, 0.0);
        }
        if s.sel_j.len() < n {
            s.sel_j.resize(n, 0);
            s.sel_r2.resize(n, 0.0);
        }
        cl.geom.r2_into::<P>(x, &s.cand.cols(), &mut s.r2[..n]);
        // The candidates are already in caller's order: the kept ones are the sorted row.
        let len = compact(&s.r2[..n], s.cand.ids(), r2_max, skip, &mut s.sel_j, &mut s.sel_r2);
        debug_assert_eq!(len, idx.len(), "the two passes disagree");
        for (o, &j) in idx.iter_mut().zip(&s.sel_j[..len]) {
            o.write(j);
        }
        if let Some(dst) = dst {
            for (d, &r2) in dst.iter_mut().zip(&s.sel_r2[..len]) {
                d.write(r2.sqrt());
            }
        }
        return len.min(idx.len());
    }
    let candidates: usize = s.ranges.iter().map(|&(a, b)| b - a).sum();
    if candidates >= (1 << SLOT_BITS) {
        return fill_row_long::<D, P>(cl, x, skip, &s.ranges, idx, dst);
    }
    if s.keys.len() < candidates {
        s.keys.resize(candidates, 0);
    }
    if s.r2.len() < candidates {
        s.r2.resize(candidates, 0.0);
    }
    let (keys, r2s) = (&mut s.keys[..candidates], &mut s.r2[..candidates]);
    let mut at = 0usize;
    for &(a, b) in &s.ranges {
        let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][a..b]);
        cl.geom.r2_into::<P>(x, &cols, &mut r2s[at..at + (b - a)]);
        at += b - a;
    }
    let mut len = 0usize;
    let mut slot = 0usize;
    for &(a, b) in &s.ranges {
        for &j in &cl.id[a..b] {
            keys[len] = ((j as u64) << SLOT_BITS) | slot as u64;
            len += usize::from((r2s[slot] <= r2_max) & (j != skip));
            slot += 1;
        }
    }
    debug_assert_eq!(len, idx.len(), "the two passes disagree");
    let keys = &mut keys[..len];
    keys.sort_unstable();
    for (&key, o) in keys.iter().zip(idx.iter_mut()) {
        o.write((key >> SLOT_BITS) as usize);
    }
    if let Some(dst) = dst {
        for (&key, d) in keys.iter().zip(dst.iter_mut()) {
            d.write(r2s[(key & ((1 << SLOT_BITS) - 1)) as usize].sqrt());
        }
    }
    len.min(idx.len())
}

/// `fill_row` for rows with more candidates than packed keys address (rare, and huge anyway).
#[cold]
fn fill_row_long<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    skip: usize,
    ranges: &[(usize, usize)],
    idx: &mut [MaybeUninit<usize>],
    dst: Option<&mut [MaybeUninit<f64>]>,
) -> usize {
    let r2_max = cl.geom.r2_max;
    let mut row: Vec<(usize, f64)> = Vec::new();
    let mut r2s = Vec::new();
    for &(a, b) in ranges {
        let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][a..b]);
        r2s.resize(b - a, 0.0);
        cl.geom.r2_into::<P>(x, &cols, &mut r2s);
        for (&r2, &j) in r2s.iter().zip(&cl.id[a..b]) {
            if r2 <= r2_max && j != skip {
                row.push((j, r2));
            }
        }
    }
    debug_assert_eq!(row.len(), idx.len(), "the two passes disagree");
    row.sort_unstable_by_key(|&(j, _)| j);
    for (&(j, _), o) in row.iter().zip(idx.iter_mut()) {
        o.write(j);
    }
    if let Some(dst) = dst {
        for (&(_, r2), d) in row.iter().zip(dst.iter_mut()) {
            d.write(r2.sqrt());
        }
    }
    row.len().min(idx.len())
}
