//! The two-pass CSR build: count every row's neighbours, check the memory the lists need, then
//! fill each row in place. For queries of gathered cells the count pass also records which
//! candidates are neighbours (`masks`), so the fill pass touches the neighbours only.
//!
//! Queries are processed in cell order (consecutive queries share a cell, hence candidates and
//! cache lines), in parallel over blocks of that order. For a cell holding several queries the
//! candidates are gathered once (in the count pass), sorted by the caller's index, and every
//! query's row then comes out sorted with no per-row sort; the count pass saves that sorted
//! list and each query's neighbour bitmask, so the fill pass neither gathers nor sorts again
//! and computes the distances of the neighbours only. Lone queries sort their own (short) rows. Each row
//! depends on its own query alone, so the output does not depend on the thread count. No
//! allocation per row: each parallel task owns its scratch buffers.

use std::borrow::Cow;
use std::mem::MaybeUninit;
use std::ops::Range;

use rayon::prelude::*;

use super::cell_list::CellList;
use super::masks;
use super::pool;
use super::radix;
use super::screen::Screen;
use super::sink::Sink;
use super::Csr;
use crate::error::SphError;

/// Queries per parallel task.
const ROWS_PER_TASK: usize = 1024;

/// A cell with at least this many queries gathers and sorts its candidates once.
const GATHER_MIN_QUERIES: usize = 4;

/// Bytes one neighbour pair costs in the output (an i64 index and an f64 distance).
pub const BYTES_PER_PAIR: u128 = 16;

/// A gathered cell's candidates are sorted through a bitmap of their span of caller's indices
/// when the span is at most this many times their number (the bitmap is scanned a word at a
/// time: at most four words per candidate), else by the radix sort.
const BITMAP_SPAN_PER_CANDIDATE: usize = 256;

/// Sort keys of a row: the caller's index above `SLOT_BITS` bits, the candidate slot below.
const SLOT_BITS: u32 = 24;

/// A gathered cell's candidates in caller's order: caller's index, cell-list position and
/// coordinates. The columns keep their largest length and the first `len` entries are the
/// candidates, so refilling writes in place (no length update per element).
struct Gathered<const D: usize> {
    len: usize,
    id: Vec<usize>,
    pos: Vec<usize>,
    cols: [Vec<f64>; D],
}

impl<const D: usize> Gathered<D> {
    fn new() -> Self {
        Gathered { len: 0, id: Vec::new(), pos: Vec::new(), cols: std::array::from_fn(|_| Vec::new()) }
    }

    /// Refill with at most `cap` candidates: `fill` pushes them to the writer in caller's order;
    /// their coordinates are then copied an axis at a time (few live pointers per loop).
    #[inline(always)]
    fn refill(&mut self, cl: &CellList<D>, cap: usize, fill: impl FnOnce(&mut Writer<'_>)) {
        if self.id.len() < cap {
            self.id.resize(cap, 0);
            self.pos.resize(cap, 0);
            for c in &mut self.cols {
                c.resize(cap, 0.0);
            }
        }
        let mut w = Writer { n: 0, id: &mut self.id[..cap], pos: &mut self.pos[..cap] };
        fill(&mut w);
        self.len = w.n;
        let pos = &self.pos[..self.len];
        for (col, coords) in self.cols.iter_mut().zip(&cl.coords) {
            for (c, &k) in col[..pos.len()].iter_mut().zip(pos) {
                *c = coords[k];
            }
        }
    }

    fn ids(&self) -> &[usize] {
        &self.id[..self.len]
    }

    fn positions(&self) -> &[usize] {
        &self.pos[..self.len]
    }

    fn cols(&self) -> [&[f64]; D] {
        std::array::from_fn(|ax| &self.cols[ax][..self.len])
    }
}

/// Writes the candidates of [`Gathered::refill`] in place.
struct Writer<'a> {
    n: usize,
    id: &'a mut [usize],
    pos: &'a mut [usize],
}

impl Writer<'_> {
    /// Append the candidate of caller's index `j` at cell-list position `k`.
    #[inline(always)]
    fn push(&mut self, j: usize, k: usize) {
        let n = self.n;
        self.id[n] = j;
        self.pos[n] = k;
        self.n = n + 1;
    }
}

/// Per-task state: the candidate ranges of the current cell, the gathered candidates, and
/// row buffers.
struct Scratch<const D: usize> {
    cell: Option<[i64; D]>,
    ranges: Vec<(usize, usize)>,
    /// The least and greatest caller's index in `ranges`.
    id_span: (usize, usize),
    /// Whether `cand` holds the current cell's candidates (sorted by caller's index).
    gathered: bool,
    cand: Gathered<D>,
    /// The gathered candidates in single precision, for the count pass (open boxes only).
    screen: Screen<D>,
    /// One bit per caller's index in the gathered candidates' span (the narrow-span sort).
    bitmap: Vec<u64>,
    /// The candidates kept by [`keep_near`]: cell-list positions and caller's indices.
    slots: Vec<usize>,
    kept_ids: Vec<usize>,
    /// Squared distances of a row of candidates to the cell's box ([`keep_near`]).
    near_g2: Vec<f64>,
    keys: Vec<u64>,
    sort_tmp: Vec<u64>,
    r2: Vec<f64>,
    sel_j: Vec<usize>,
    sel_r2: Vec<f64>,
}

impl<const D: usize> Scratch<D> {
    fn new() -> Self {
        Scratch {
            cell: None,
            ranges: Vec::new(),
            id_span: (usize::MAX, 0),
            gathered: false,
            cand: Gathered::new(),
            screen: Screen::new(),
            bitmap: Vec::new(),
            slots: Vec::new(),
            kept_ids: Vec::new(),
            near_g2: Vec::new(),
            keys: Vec::new(),
            sort_tmp: Vec::new(),
            r2: Vec::new(),
            sel_j: Vec::new(),
            sel_r2: Vec::new(),
        }
    }

    /// Make `ranges` (and, if `gather`, the sorted candidates) those of cell `c`.
    fn set_cell(&mut self, cl: &CellList<D>, c: [i64; D], gather: bool) {
        if self.cell != Some(c) {
            self.id_span = cl.ranges(&c, &mut self.ranges);
            self.cell = Some(c);
            self.gathered = false;
        }
        if gather && !self.gathered {
            let total: usize = self.ranges.iter().map(|&(a, b)| b - a).sum();
            if total == 0 || total >= (1 << GATHER_BITS) {
                return;
            }
            // Candidates are kept only within the radius of the cell's box (every query of
            // the cell is inside it): this drops the far corners of the neighbouring cells.
            let (lo, hi) = cl.geom.cell_box(&c);
            if self.slots.len() < total {
                self.slots.resize(total, 0);
                self.kept_ids.resize(total, 0);
            }
            let kept = crate::simd::with_best(
                #[inline(always)]
                || keep_near(cl, &self.ranges, &lo, &hi, &mut self.near_g2, &mut self.slots, &mut self.kept_ids),
            );
            let (id_lo, id_hi) = self.id_span;
            if kept == 0 {
                self.cand.refill(cl, 0, |_| {});
            } else if !cl.pos_of_id.is_empty() && id_hi - id_lo < BITMAP_SPAN_PER_CANDIDATE * kept {
                self.gather_by_bitmap(cl, kept, id_lo, id_hi - id_lo + 1);
            } else {
                self.gather_by_radix(cl, kept);
            }
            self.gathered = true;
        }
    }

    /// Gather the `kept` candidates of `slots` sorted by caller's index, when those indices
    /// span a narrow range starting at `id_lo`: one bit per index of the span, set for the
    /// kept candidates; reading the set bits in order is the sort.
    fn gather_by_bitmap(&mut self, cl: &CellList<D>, kept: usize, id_lo: usize, span: usize) {
        self.bitmap.clear();
        self.bitmap.resize(span.div_ceil(64), 0);
        for &j in &self.kept_ids[..kept] {
            let bit = j - id_lo;
            self.bitmap[bit / 64] |= 1 << (bit % 64);
        }
        let bitmap = &self.bitmap;
        self.cand.refill(cl, kept, |out| {
            // Most words are empty (a lattice's candidates are short runs of indices): skip
            // them eight at a time.
            for (q, block) in bitmap.chunks(8).enumerate() {
                if block.iter().fold(0, |a, &m| a | m) == 0 {
                    continue;
                }
                for (r, &word) in block.iter().enumerate() {
                    let mut m = word;
                    while m != 0 {
                        let j = id_lo + (8 * q + r) * 64 + m.trailing_zeros() as usize;
                        out.push(j, cl.pos_of_id[j] as usize);
                        m &= m - 1;
                    }
                }
            }
        });
    }

    /// Gather the `kept` candidates of `slots` sorted by caller's index through packed u64
    /// keys (index above GATHER_BITS bits, position in `slots` below).
    fn gather_by_radix(&mut self, cl: &CellList<D>, kept: usize) {
        self.keys.clear();
        self.keys
            .extend(self.kept_ids[..kept].iter().enumerate().map(|(t, &j)| ((j as u64) << GATHER_BITS) | t as u64));
        radix::sort_keys(&mut self.keys, &mut self.sort_tmp, GATHER_BITS);
        let (keys, slots) = (&self.keys, &self.slots);
        self.cand.refill(cl, kept, |out| {
            for &key in keys {
                let k = slots[(key & GATHER_MASK) as usize];
                out.push(cl.id[k], k);
            }
        });
    }

    /// Whether the current cell's queries get neighbour masks (gathered, not too many
    /// candidates, and cell-list positions that fit the saved u32 candidate lists).
    fn masked(&self, cl: &CellList<D>) -> bool {
        self.gathered && self.cand.len <= masks::MAX_CANDIDATES && cl.len() <= u32::MAX as usize
    }

    /// Append the gathered candidates (cell-list positions, in sorted order) to `out`, whose
    /// capacity holds them, so the fill pass can use them without gathering or sorting.
    fn save_gathered(&self, out: &mut Vec<u32>) {
        out.extend(self.cand.positions().iter().map(|&k| k as u32));
    }
}

/// Compact into `slots` and `ids` (each at least as long as the candidates) the cell-list
/// positions and caller's indices of the candidates of `ranges` within the radius of the box
/// `lo..=hi`, in order; returns how many.
/// The squared distances to the box are computed a range at a time (vectorised, in `g2`),
/// then kept by a branch-free compaction.
#[inline(always)]
fn keep_near<const D: usize>(
    cl: &CellList<D>,
    ranges: &[(usize, usize)],
    lo: &[f64; D],
    hi: &[f64; D],
    g2: &mut Vec<f64>,
    slots: &mut [usize],
    ids: &mut [usize],
) -> usize {
    let r2_max = cl.geom.r2_max;
    let mut len = 0usize;
    for &(a, b) in ranges {
        let m = b - a;
        // Rows are short (tens of particles): the distances are computed over whole vectors
        // (up to 7 particles past the row where the cell list has them, then ignored) so that
        // no scalar remainder loop runs.
        let padded = m.next_multiple_of(8).min(cl.len() - a);
        if g2.len() < padded {
            g2.resize(padded, 0.0);
        }
        let g2 = &mut g2[..padded];
        g2.fill(0.0);
        for ax in 0..D {
            let (l, h) = (lo[ax], hi[ax]);
            for (o, &y) in g2.iter_mut().zip(&cl.coords[ax][a..a + padded]) {
                // No NaN here (finite coordinates, infinite box sides): plain selects, which
                // compile to vector max instructions.
                let g = if l - y > y - h { l - y } else { y - h };
                let g = if g > 0.0 { g } else { 0.0 };
                *o += g * g;
            }
        }
        assert!(slots.len() >= len + m && ids.len() >= len + m);
        for ((k, &d), &j) in (a..b).zip(g2.iter()).zip(&cl.id[a..b]) {
            slots[len] = k;
            ids[len] = j;
            len += usize::from(d <= r2_max);
        }
    }
    len
}

/// The runs of consecutive queries of `ts` (positions in cell order) that share a cell, with
/// the cell. Both passes walk the same runs, so they make the same gather (and mask) decisions.
fn runs<'a, const D: usize>(
    q: &'a Queries<'a, D>,
    ts: Range<usize>,
) -> impl Iterator<Item = ([i64; D], Range<usize>)> + 'a {
    let mut t = ts.start;
    std::iter::from_fn(move || {
        if t == ts.end {
            return None;
        }
        let c = q.cell(t);
        let start = t;
        if q.points.is_none() {
            // The data's own cell order: the cell's particles are one range of positions.
            t = q.cl.cell_range(&c).1.min(ts.end);
        } else {
            t += 1;
            while t < ts.end && q.cell(t) == c {
                t += 1;
            }
        }
        Some((c, start..t))
    })
}

/// Count one masked query: its mask over the gathered candidates (appended to `words`, whose
/// capacity holds it) of the neighbours other than `skip`, from the f32 screen when the cell
/// has one, else from the f64 squared distances (vectorised).
#[inline(always)]
fn count_masked<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    skip: usize,
    s: &mut Scratch<D>,
    words: &mut Vec<u64>,
) -> usize {
    let n = s.cand.len;
    let start = words.len();
    let r2_max = cl.geom.r2_max;
    let cols = s.cand.cols();
    let exact = |t: usize| cl.geom.r2_at::<P>(x, &cols, t) <= r2_max;
    if !(s.screen.active && s.screen.record(x, r2_max, cl.geom.radius, exact, words)) {
        if s.r2.len() < n {
            s.r2.resize(n, 0.0);
        }
        cl.geom.r2_into::<P>(x, &cols, &mut s.r2[..n]);
        for chunk in s.r2[..n].chunks(64) {
            words.push(masks::word(chunk, r2_max));
        }
    }
    // The candidates are sorted by caller's index: the query itself is found by bisection.
    let skip_slot = if skip == usize::MAX { None } else { s.cand.ids().binary_search(&skip).ok() };
    masks::finish(words, start, skip_slot)
}

/// Fill one masked query's row from its mask over `list` (the cell-list positions of its
/// cell's candidates, saved by the count pass): only the neighbours' distances are computed (by
/// the same formula as in the count pass, so bit for bit the same), in mask order, which is the
/// caller's order.
#[inline(always)]
fn fill_masked<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    list: &[u32],
    mask: &[u64],
    idx: &mut [MaybeUninit<i64>],
    dst: &mut [MaybeUninit<f64>],
) {
    let n = list.len();
    let bits: usize = mask.iter().map(|m| m.count_ones() as usize).sum();
    assert!(bits == idx.len() && bits == dst.len(), "neighbour count changed between passes");
    let (idx, dst) = (&mut idx[..bits], &mut dst[..bits]);
    let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][..]);
    let mut o = 0usize;
    for (w, &m) in mask.iter().enumerate() {
        let mut m = m;
        while m != 0 {
            let slot = w * 64 + m.trailing_zeros() as usize;
            // One check against each common length lets the compiler drop the per-array ones.
            assert!(slot < n && o < bits);
            let k = list[slot] as usize;
            idx[o].write(cl.id[k] as i64);
            dst[o].write(cl.geom.r2_at::<P>(x, &cols, k).sqrt());
            o += 1;
            m &= m - 1;
        }
    }
}

/// The head of a run's saved candidate list when the run is not masked.
const NOT_MASKED: u32 = u32::MAX;

/// Candidates of a gathered cell are addressed by this many bits of a packed sort key.
const GATHER_BITS: u32 = 20;
const GATHER_MASK: u64 = (1 << GATHER_BITS) - 1;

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

/// Number of particles of `cl` within the radius of `x` (branch-free candidate loops).
#[inline(always)]
fn count_row<const D: usize, const P: bool>(cl: &CellList<D>, x: &[f64; D], ranges: &[(usize, usize)]) -> usize {
    let mut k = 0usize;
    for &(a, b) in ranges {
        let cols: [&[f64]; D] = std::array::from_fn(|ax| &cl.coords[ax][a..b]);
        k += cl.geom.count_within::<P>(x, &cols);
    }
    k
}

/// Write the neighbours of `x` (other than `skip`) sorted by caller's index into `idx`/`dst`,
/// which have exactly their number of slots. Uses the gathered candidates when present.
///
/// Distances are computed for all candidates first (vectorised), then kept by a branch-free
/// compaction that advances the length only for neighbours.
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
        assert_eq!(len, idx.len(), "neighbour count changed between passes");
        for (o, &j) in idx.iter_mut().zip(&s.sel_j[..len]) {
            o.write(j as i64);
        }
        for (d, &r2) in dst.iter_mut().zip(&s.sel_r2[..len]) {
            d.write(r2.sqrt());
        }
        return;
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
    assert_eq!(len, idx.len(), "neighbour count changed between passes");
    let keys = &mut keys[..len];
    keys.sort_unstable();
    for ((&key, o), d) in keys.iter().zip(idx.iter_mut()).zip(dst.iter_mut()) {
        o.write((key >> SLOT_BITS) as i64);
        d.write(r2s[(key & ((1 << SLOT_BITS) - 1)) as usize].sqrt());
    }
}

/// `fill_row` for rows with more candidates than packed keys address (rare, and huge anyway).
#[cold]
fn fill_row_long<const D: usize, const P: bool>(
    cl: &CellList<D>,
    x: &[f64; D],
    skip: usize,
    ranges: &[(usize, usize)],
    idx: &mut [MaybeUninit<i64>],
    dst: &mut [MaybeUninit<f64>],
) {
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
    assert_eq!(row.len(), idx.len(), "neighbour count changed between passes");
    row.sort_unstable_by_key(|&(j, _)| j);
    for ((&(j, r2), o), d) in row.iter().zip(idx.iter_mut()).zip(dst.iter_mut()) {
        o.write(j as i64);
        d.write(r2.sqrt());
    }
}

/// The queries in cell order: the `t`-th has caller's index `order[t]`.
struct Queries<'a, const D: usize> {
    cl: &'a CellList<D>,
    order: Cow<'a, [usize]>,
    /// The other points (by caller's index), or `None` when the queries are the data, in
    /// the cell list's own order (the `t`-th query is its particle `t`).
    points: Option<&'a [[f64; D]]>,
}

impl<'a, const D: usize> Queries<'a, D> {
    /// The data themselves (`None`) or other points sorted by (cell, caller's index).
    fn new(cl: &'a CellList<D>, points: Option<&'a [[f64; D]]>) -> Self {
        let order = match points {
            None => Cow::Borrowed(&cl.id[..]),
            Some(p) => {
                let mut keyed: Vec<([i64; D], usize)> =
                    p.par_iter().enumerate().map(|(i, q)| (cl.geom.cell_of(q), i)).collect();
                keyed.par_sort_unstable();
                Cow::Owned(keyed.into_iter().map(|(_, i)| i).collect())
            }
        };
        Queries { cl, order, points }
    }

    fn len(&self) -> usize {
        self.order.len()
    }

    /// The `t`-th query point.
    #[inline(always)]
    fn point(&self, t: usize) -> [f64; D] {
        match self.points {
            None => self.cl.point(t),
            Some(p) => p[self.order[t]],
        }
    }

    #[inline(always)]
    fn cell(&self, t: usize) -> [i64; D] {
        self.cl.geom.cell_of(&self.point(t))
    }
}

/// Neighbour lists against `cl` of the data themselves (`points` None) or of other points
/// (wrapped like the data). With `skip_self` (data only) the pair (i, i) is left out.
/// `limit_bytes` caps the output size; exceeding it is [`SphError::OutOfMemory`].
pub(crate) fn build<const D: usize>(
    cl: &CellList<D>,
    points: Option<&[[f64; D]]>,
    skip_self: bool,
    limit_bytes: u128,
) -> Result<Csr, SphError> {
    let q = Queries::new(cl, points);
    if cl.geom.any_periodic() {
        build_p::<D, true>(&q, skip_self, limit_bytes)
    } else {
        build_p::<D, false>(&q, skip_self, limit_bytes)
    }
}

/// The blocks of queries (positions in cell order) of the parallel tasks.
fn task_blocks(n: usize) -> impl IndexedParallelIterator<Item = Range<usize>> {
    (0..n.div_ceil(ROWS_PER_TASK)).into_par_iter().map(move |b| b * ROWS_PER_TASK..((b + 1) * ROWS_PER_TASK).min(n))
}

fn build_p<const D: usize, const P: bool>(
    q: &Queries<'_, D>,
    skip_self: bool,
    limit_bytes: u128,
) -> Result<Csr, SphError> {
    let cl = q.cl;
    let n = q.len();
    let too_big = |pairs: u128| SphError::OutOfMemory {
        what: format!(
            "{pairs} neighbour pairs ({:.2} GB of output, limit {:.2} GB): lower the radius or use fewer points",
            (pairs * BYTES_PER_PAIR) as f64 / 1e9,
            limit_bytes as f64 / 1e9
        ),
    };

    // Pass 1: count, in cell order, each row's count into indptr[i + 1]; each task also returns
    // the masks of its masked queries and the sorted candidate lists of its masked cells (each
    // prefixed by its length).
    let mut indptr = try_vec::<i64>(n + 1, "the CSR row pointer")?;
    let task_masks: Vec<(Vec<u64>, Vec<u32>)> = {
        let counts = Sink::new(&mut indptr.spare_capacity_mut()[..n + 1]);
        // SAFETY: slot 0 is written here only; the tasks write slot i + 1 for their queries i.
        unsafe { counts.write(0, 0) };
        task_blocks(n)
            .map(|ts| {
                crate::simd::with_best(
                    #[inline(always)]
                    || count_task::<D, P>(q, ts, skip_self, &counts),
                )
            })
            .collect::<Result<_, SphError>>()?
    };
    // SAFETY: every slot was written: slot 0 above, and slot i + 1 by the task owning query i
    // (the order is a permutation of 0..n, and every task succeeded).
    unsafe { indptr.set_len(n + 1) };
    let mut total: u128 = 0;
    for c in &mut indptr[1..] {
        total += *c as u128;
        *c = total.min(i64::MAX as u128) as i64;
    }
    if total * BYTES_PER_PAIR > limit_bytes || total > i64::MAX as u128 {
        return Err(too_big(total));
    }
    let total = total as usize;

    // Pass 2: fill, in cell order, each row into its own slots.
    let mut indices = output_buffer::<i64>(total, "neighbour indices").map_err(|_| too_big(total as u128))?;
    let mut distances = output_buffer::<f64>(total, "neighbour distances").map_err(|_| too_big(total as u128))?;
    {
        let idx_sink = Sink::new(&mut indices.spare_capacity_mut()[..total]);
        let dst_sink = Sink::new(&mut distances.spare_capacity_mut()[..total]);
        let written: usize = task_blocks(n)
            .zip(task_masks.par_iter())
            .map(|(ts, (words, lists))| {
                crate::simd::with_best(
                    #[inline(always)]
                    || fill_task::<D, P>(q, ts, skip_self, words, lists, &indptr, &idx_sink, &dst_sink),
                )
            })
            .sum();
        assert_eq!(written, total, "every neighbour slot must be written");
    }
    // SAFETY: the tasks wrote every slot in 0..total: rows partition 0..total, each row was
    // filled completely (fill_row asserts its length) and the total was checked above.
    unsafe {
        indices.set_len(total);
        distances.set_len(total);
    }
    Ok(Csr { indptr, indices, distances, ncols: cl.len() })
}

/// Pass 1 for one block of queries `ts` (positions in cell order): their counts into
/// `counts` (slot i + 1 for caller's index i), and the masks of the masked queries with the
/// sorted candidate lists of the masked cells (each prefixed by its length, or `NOT_MASKED`).
/// Inlined into the AVX2-compiled caller.
#[inline(always)]
fn count_task<const D: usize, const P: bool>(
    q: &Queries<'_, D>,
    ts: Range<usize>,
    skip_self: bool,
    counts: &Sink<i64>,
) -> Result<(Vec<u64>, Vec<u32>), SphError> {
    let cl = q.cl;
    let mut s = Scratch::new();
    let mut words: Vec<u64> = Vec::new();
    let mut lists: Vec<u32> = Vec::new();
    let end = ts.end;
    for (c, run) in runs(q, ts) {
        s.set_cell(cl, c, run.len() >= GATHER_MIN_QUERIES);
        let masked = s.masked(cl);
        let (mut need, len) = if masked { (run.len() * masks::words(s.cand.len), s.cand.len) } else { (0, 0) };
        let mut need_lists = len + 1;
        if masked && words.capacity() == 0 {
            // The first masked cell sets the pace: room for the rest of the block at 1.25 times
            // its size (growing by doubling would copy the buffers and touch fresh memory).
            let rest = end - run.start;
            need = need.max(rest * masks::words(len) * 5 / 4);
            need_lists = need_lists.max(rest.div_ceil(run.len()) * (len + 1) * 5 / 4);
        }
        let oom = |_| SphError::OutOfMemory { what: format!("neighbour masks ({need} words)") };
        words.try_reserve(need).map_err(oom)?;
        lists.try_reserve(need_lists).map_err(oom)?;
        if masked {
            lists.push(len as u32);
            s.save_gathered(&mut lists);
            s.screen.active = false;
            if !P {
                s.screen.load(cl.geom.cell_centre(&c), s.cand.cols(), cl.geom.radius);
            }
        } else {
            lists.push(NOT_MASKED);
        }
        for t in run {
            let (i, x) = (q.order[t], q.point(t));
            let count = if masked {
                count_masked::<D, P>(cl, &x, if skip_self { i } else { usize::MAX }, &mut s, &mut words)
            } else {
                // A query that is data particle i always finds itself (distance 0).
                count_row::<D, P>(cl, &x, &s.ranges) - usize::from(skip_self)
            };
            // SAFETY: slot i + 1 belongs to query i, which this task owns.
            unsafe { counts.write(i + 1, count as i64) };
        }
    }
    Ok((words, lists))
}

/// Pass 2 for one block of queries `ts`: each row into its slots of the sinks, from the masks
/// and lists `count_task` returned for the same block. Returns the slots written.
#[inline(always)]
fn fill_task<const D: usize, const P: bool>(
    q: &Queries<'_, D>,
    ts: Range<usize>,
    skip_self: bool,
    words: &[u64],
    lists: &[u32],
    indptr: &[i64],
    idx_sink: &Sink<i64>,
    dst_sink: &Sink<f64>,
) -> usize {
    let cl = q.cl;
    let mut s = Scratch::new();
    let mut written = 0usize;
    let (mut at, mut list_at) = (0usize, 0usize);
    for (c, run) in runs(q, ts) {
        // Runs the count pass masked use their saved candidate positions; the others gather
        // (or not) again, as the count pass did.
        let head = lists[list_at];
        list_at += 1;
        let (nw, list) = if head == NOT_MASKED {
            s.set_cell(cl, c, run.len() >= GATHER_MIN_QUERIES);
            (0, &lists[..0])
        } else {
            let len = head as usize;
            list_at += len;
            (masks::words(len), &lists[list_at - len..list_at])
        };
        for t in run {
            let (i, x) = (q.order[t], q.point(t));
            let start = indptr[i] as usize;
            let want = indptr[i + 1] as usize - start;
            // SAFETY: row i's slots belong to query i alone, which this task owns.
            let (idx, dst) = unsafe { (idx_sink.slots(start, want), dst_sink.slots(start, want)) };
            if nw > 0 {
                fill_masked::<D, P>(cl, &x, list, &words[at..at + nw], idx, dst);
                at += nw;
            } else {
                let skip = if skip_self { i } else { usize::MAX };
                fill_row::<D, P>(cl, &x, skip, &mut s, idx, dst);
            }
            written += want;
        }
    }
    assert_eq!((at, list_at), (words.len(), lists.len()), "every mask must be used");
    written
}

/// An empty vector with room for `n` elements: a pooled buffer (already backed by memory) if
/// one fits, else a fresh one advised onto huge pages.
fn output_buffer<T: pool::Pooled>(n: usize, what: &str) -> Result<Vec<T>, SphError> {
    if let Some(v) = pool::take::<T>(n) {
        return Ok(v);
    }
    let mut v = try_vec::<T>(n, what)?;
    advise_huge_pages(&mut v);
    Ok(v)
}

/// Ask the kernel to back a large, freshly reserved vector with transparent huge pages: the
/// fill then takes one page fault per 2 MB instead of per 4 kB. A hint only; errors ignored.
fn advise_huge_pages<T>(v: &mut Vec<T>) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let bytes = v.capacity() * std::mem::size_of::<T>();
        if bytes >= 4 * HUGE {
            let start = v.as_mut_ptr() as usize;
            let aligned = start.next_multiple_of(HUGE);
            let len = (start + bytes - aligned) / HUGE * HUGE;
            // SAFETY: the range lies inside the vector's own allocation; madvise only changes
            // how the kernel backs those pages, never their contents or validity.
            unsafe {
                libc::madvise(aligned as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}

/// An empty vector with room for `n` elements, or OutOfMemory instead of an abort.
pub(crate) fn try_vec<T>(n: usize, what: &str) -> Result<Vec<T>, SphError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| SphError::OutOfMemory { what: format!("{what} ({n} elements)") })?;
    Ok(v)
}

/// Bytes of memory the system reports available (Linux `MemAvailable`), if known.
pub(crate) fn available_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
