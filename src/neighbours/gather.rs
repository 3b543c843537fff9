//! The candidates of one cell, gathered once for all of its queries: the cell list's particles
//! near the cell, sorted by the caller's index (through a bitmap of their index span when it is
//! narrow, else a radix sort), with their coordinates. Every query of the cell then takes its
//! row from them already sorted, in both passes.

use super::cell_list::CellList;
use super::masks;
use super::radix;
use super::screen::Screen;

/// A cell with at least this many queries gathers and sorts its candidates once.
pub(crate) const GATHER_MIN_QUERIES: usize = 4;

/// A gathered cell's candidates are sorted through a bitmap of their span of caller's indices
/// when the span is at most this many times their number (the bitmap is scanned a word at a
/// time: at most four words per candidate), else by the radix sort.
const BITMAP_SPAN_PER_CANDIDATE: usize = 256;

/// Candidates of a gathered cell are addressed by this many bits of a packed sort key.
const GATHER_BITS: u32 = 20;
const GATHER_MASK: u64 = (1 << GATHER_BITS) - 1;

/// A gathered cell's candidates in caller's order: caller's index, cell-list position and
/// coordinates. The columns keep their largest length and the first `len` entries are the
/// candidates, so refilling writes in place (no length update per element).
pub(crate) struct Gathered<const D: usize> {
    pub(crate) len: usize,
    pub(crate) id: Vec<usize>,
    pub(crate) pos: Vec<usize>,
    pub(crate) cols: [Vec<f64>; D],
}

impl<const D: usize> Gathered<D> {
    pub(crate) fn new() -> Self {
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

    pub(crate) fn ids(&self) -> &[usize] {
        &self.id[..self.len]
    }

    pub(crate) fn positions(&self) -> &[usize] {
        &self.pos[..self.len]
    }

    pub(crate) fn cols(&self) -> [&[f64]; D] {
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
pub(crate) struct Scratch<const D: usize> {
    pub(crate) cell: Option<[i64; D]>,
    pub(crate) ranges: Vec<(usize, usize)>,
    /// The least and greatest caller's index in `ranges`.
    pub(crate) id_span: (usize, usize),
    /// Whether `cand` holds the current cell's candidates (sorted by caller's index).
    pub(crate) gathered: bool,
    pub(crate) cand: Gathered<D>,
    /// The gathered candidates in single precision, for the count pass (open boxes only).
    pub(crate) screen: Screen<D>,
    /// One bit per caller's index in the gathered candidates' span (the narrow-span sort).
    pub(crate) bitmap: Vec<u64>,
    /// The candidates kept by [`keep_near`]: cell-list positions and caller's indices.
    pub(crate) slots: Vec<usize>,
    pub(crate) kept_ids: Vec<usize>,
    /// Squared distances of a row of candidates to the cell's box ([`keep_near`]).
    pub(crate) near_g2: Vec<f64>,
    pub(crate) keys: Vec<u64>,
    pub(crate) sort_tmp: Vec<u64>,
    pub(crate) r2: Vec<f64>,
    pub(crate) sel_j: Vec<usize>,
    pub(crate) sel_r2: Vec<f64>,
}

impl<const D: usize> Scratch<D> {
    pub(crate) fn new() -> Self {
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
    pub(crate) fn set_cell(&mut self, cl: &CellList<D>, c: [i64; D], gather: bool) {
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
    pub(crate) fn masked(&self, cl: &CellList<D>) -> bool {
        self.gathered && self.cand.len <= masks::MAX_CANDIDATES && cl.len() <= u32::MAX as usize
    }

    /// Append the gathered candidates (cell-list positions, in sorted order) to `out`, whose
    /// capacity holds them, so the fill pass can use them without gathering or sorting.
    pub(crate) fn save_gathered(&self, out: &mut Vec<u32>) {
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
