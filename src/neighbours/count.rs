//! The count pass: every row's number of neighbours, and for the queries of gathered cells the
//! neighbour masks that let the fill pass skip the candidates that are not neighbours.

use std::ops::Range;

use super::cell_list::CellList;
use super::gather::{Scratch, GATHER_MIN_QUERIES};
use super::masks;
use super::queries::Queries;
use super::sink::Sink;
use crate::error::SphError;

/// What the count pass found for one block of queries, handed to the fill pass.
pub(crate) struct CountedBlock<const D: usize> {
    /// The runs of queries sharing a cell, in cell order.
    pub(crate) runs: Vec<CountedRun<D>>,
    /// The masks of the masked runs' queries, one after another.
    pub(crate) masks: Vec<u64>,
    /// The sorted candidates (cell-list positions) of the masked runs, one list after another.
    pub(crate) candidates: Vec<u32>,
}

/// One run of queries (positions in cell order) sharing `cell`.
pub(crate) struct CountedRun<const D: usize> {
    pub(crate) cell: [i64; D],
    pub(crate) queries: Range<usize>,
    /// Where the run's masks are, when the count pass recorded them.
    pub(crate) masked: Option<MaskedRun>,
}

/// A masked run: its candidate list and the start of its queries' masks (each query has
/// `masks::words(candidates.len())` words, in query order).
pub(crate) struct MaskedRun {
    pub(crate) candidates: Range<usize>,
    pub(crate) masks: usize,
}

/// Pass 1 for one block of queries `ts` (positions in cell order): each query's count into
/// `counts` (slot i + 1 for caller's index i), and the block's runs with their masks.
/// Inlined into the AVX2-compiled caller.
#[inline(always)]
pub(crate) fn count_task<const D: usize, const P: bool>(
    q: &Queries<'_, D>,
    ts: Range<usize>,
    skip_self: bool,
    counts: &Sink<usize>,
) -> Result<CountedBlock<D>, SphError> {
    let cl = q.cl;
    let mut s = Scratch::new();
    let mut block = CountedBlock { runs: Vec::new(), masks: Vec::new(), candidates: Vec::new() };
    let end = ts.end;
    for (c, run) in q.runs(ts) {
        s.set_cell(cl, c, run.len() >= GATHER_MIN_QUERIES);
        let masked = s.masked(cl);
        let (mut need, len) = if masked { (run.len() * masks::words(s.cand.len), s.cand.len) } else { (0, 0) };
        let mut need_lists = len;
        if masked && block.masks.capacity() == 0 {
            // The first masked cell sets the pace: room for the rest of the block at 1.25 times
            // its size (growing by doubling would copy the buffers and touch fresh memory).
            let rest = end - run.start;
            need = need.max(rest * masks::words(len) * 5 / 4);
            need_lists = need_lists.max(rest.div_ceil(run.len()) * (len + 1) * 5 / 4);
        }
        let oom = |_| SphError::OutOfMemory { what: format!("neighbour masks ({need} words)") };
        block.masks.try_reserve(need).map_err(oom)?;
        block.candidates.try_reserve(need_lists).map_err(oom)?;
        let record = if masked {
            let start = block.candidates.len();
            s.save_gathered(&mut block.candidates);
            s.screen.active = false;
            if !P {
                s.screen.load(cl.geom.cell_centre(&c), s.cand.cols(), cl.geom.radius);
            }
            Some(MaskedRun { candidates: start..block.candidates.len(), masks: block.masks.len() })
        } else {
            None
        };
        for t in run.clone() {
            let (i, x) = (q.order[t], q.point(t));
            let count = if masked {
                count_masked::<D, P>(cl, &x, if skip_self { i } else { usize::MAX }, &mut s, &mut block.masks)
            } else {
                // A query that is data particle i always finds itself (distance 0).
                count_row::<D, P>(cl, &x, &s.ranges) - usize::from(skip_self)
            };
            // SAFETY: slot i + 1 belongs to query i, which this task owns.
            unsafe { counts.write(i + 1, count) };
        }
        block.runs.push(CountedRun { cell: c, queries: run, masked: record });
    }
    Ok(block)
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
