//! The two-pass build of the neighbour lists: count every row's neighbours (pass 1, [`count`]),
//! check the memory the lists need, then fill each row in place (pass 2, [`fill`]).
//!
//! Queries are processed in cell order (consecutive queries share a cell, hence candidates and
//! cache lines), in parallel over blocks of that order. Each row depends on its own query
//! alone, so the output does not depend on the thread count. No allocation per row: each
//! parallel task owns its scratch buffers.
//!
//! [`count`]: super::count
//! [`fill`]: super::fill

use std::ops::Range;

use rayon::prelude::*;

use super::cell_list::CellList;
use super::count::{count_task, CountedBlock};
use super::fill::{fill_task, Output};
use super::pool::{BufferPool, Pooled};
use super::queries::Queries;
use super::sink::Sink;
use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::memory::{advise_huge_pages, available_memory, try_vec};
use crate::sparse::Pattern;

/// Queries per parallel task.
const ROWS_PER_TASK: usize = 1024;

/// Bytes one neighbour pair costs in the output: its index, and its distance if asked for.
pub fn bytes_per_pair(distances: bool) -> u128 {
    (std::mem::size_of::<usize>() + if distances { 8 } else { 0 }) as u128
}

/// The output memory a search may use.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Limit {
    Bytes(u128),
    /// What the system reports available, read only for requests that could matter (above
    /// [`Limit::UNCHECKED_BYTES`]): small searches never pay for reading it.
    Available,
}

impl Limit {
    const UNCHECKED_BYTES: u128 = 256 << 20;

    /// The limit in bytes, if `bytes` might exceed it.
    pub(crate) fn exceeded_by(self, bytes: u128) -> Option<u128> {
        let limit = match self {
            Limit::Bytes(b) => b,
            Limit::Available if bytes <= Limit::UNCHECKED_BYTES => return None,
            Limit::Available => available_memory().unwrap_or(u128::MAX),
        };
        (bytes > limit).then_some(limit)
    }
}

/// What one search builds and where its buffers come from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Request<'a> {
    /// Leave the pair (i, i) out (searches of the data only).
    pub(crate) skip_self: bool,
    /// Compute the distances too.
    pub(crate) distances: bool,
    pub(crate) limit: Limit,
    pub(crate) pool: Option<&'a BufferPool>,
    /// Checked by every task of both passes: a raised one ends the search with `Interrupted`.
    pub(crate) interrupt: &'a Interrupt,
}

/// What an interrupted search reports.
const WHAT: &str = "the neighbour search";

/// `OutOfMemory` for `pairs` neighbour pairs over `limit` bytes.
pub(crate) fn too_many_pairs(pairs: u128, distances: bool, limit: u128, at_least: bool) -> SphError {
    SphError::OutOfMemory {
        what: format!(
            "{}{pairs} neighbour pairs ({:.2} GB of output, limit {:.2} GB): lower the radius or use fewer points",
            if at_least { "at least " } else { "" },
            (pairs * bytes_per_pair(distances)) as f64 / 1e9,
            limit as f64 / 1e9
        ),
    }
}

/// Neighbour lists against `cl` of the data themselves (`points` None) or of other points
/// (wrapped like the data), with their distances if the request asks for them.
pub(crate) fn build<const D: usize>(
    cl: &CellList<D>,
    points: Option<&[[f64; D]]>,
    request: &Request<'_>,
) -> Result<(Pattern, Option<Vec<f64>>), SphError> {
    let q = Queries::new(cl, points)?;
    if cl.geom.any_periodic() {
        build_p::<D, true>(&q, request)
    } else {
        build_p::<D, false>(&q, request)
    }
}

/// The blocks of queries (positions in cell order) of the parallel tasks.
fn task_blocks(n: usize) -> impl IndexedParallelIterator<Item = Range<usize>> {
    (0..n.div_ceil(ROWS_PER_TASK)).into_par_iter().map(move |b| b * ROWS_PER_TASK..((b + 1) * ROWS_PER_TASK).min(n))
}

fn build_p<const D: usize, const P: bool>(
    q: &Queries<'_, D>,
    request: &Request<'_>,
) -> Result<(Pattern, Option<Vec<f64>>), SphError> {
    let cl = q.cl;
    let n = q.len();

    // Pass 1: count, in cell order, each row's count into indptr[i + 1]; each task returns
    // what the fill pass needs of its block.
    let mut indptr = try_vec::<usize>(n + 1, "the CSR row pointer")?;
    let blocks: Vec<CountedBlock<D>> = {
        let counts = Sink::new(&mut indptr.spare_capacity_mut()[..n + 1]);
        // SAFETY: slot 0 is written here only; the tasks write slot i + 1 for their queries i.
        unsafe { counts.write(0, 0) };
        task_blocks(n)
            .map(|ts| {
                request.interrupt.check(WHAT)?;
                crate::simd::with_best(
                    #[inline(always)]
                    || count_task::<D, P>(q, ts, request.skip_self, &counts),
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
        *c = total.min(usize::MAX as u128) as usize;
    }
    let pairs = total;
    let too_big = |limit: u128| too_many_pairs(pairs, request.distances, limit, false);
    if let Some(limit) = request.limit.exceeded_by(pairs * bytes_per_pair(request.distances)) {
        return Err(too_big(limit));
    }
    let total = usize::try_from(total).map_err(|_| too_big(0))?;

    // Pass 2: fill, in cell order, each row into its own slots.
    let mut indices = output_buffer::<usize>(total, request.pool, "neighbour indices")?;
    let mut distances = match request.distances {
        true => Some(output_buffer::<f64>(total, request.pool, "neighbour distances")?),
        false => None,
    };
    let written: usize = {
        let out = Output {
            indices: Sink::new(&mut indices.spare_capacity_mut()[..total]),
            distances: distances.as_mut().map(|d| Sink::new(&mut d.spare_capacity_mut()[..total])),
            indptr: &indptr,
        };
        blocks
            .par_iter()
            .map(|block| {
                if request.interrupt.is_raised() {
                    return 0; // the lengths are never set below: the unwritten slots are dropped
                }
                crate::simd::with_best(
                    #[inline(always)]
                    || fill_task::<D, P>(q, block, request.skip_self, &out),
                )
            })
            .sum()
    };
    request.interrupt.check(WHAT)?;
    // Both passes see the same immutable points, so every slot was written; this guards the
    // lengths set below.
    assert_eq!(written, total, "the fill pass must write every counted slot");
    // SAFETY: the tasks wrote every slot in 0..total: rows partition 0..total and each row's
    // slots were written (the sum of the writes is `total`).
    unsafe {
        indices.set_len(total);
        if let Some(d) = distances.as_mut() {
            d.set_len(total);
        }
    }
    Ok((Pattern::from_canonical(cl.len(), indptr, indices), distances))
}

/// An empty vector with room for `n` elements: a pooled buffer (already backed by memory) if
/// one fits, else a fresh one advised onto huge pages.
fn output_buffer<T: Pooled>(n: usize, pool: Option<&BufferPool>, what: &str) -> Result<Vec<T>, SphError> {
    if let Some(v) = pool.and_then(|p| p.take::<T>(n)) {
        return Ok(v);
    }
    let mut v = try_vec::<T>(n, what)?;
    advise_huge_pages(&mut v);
    Ok(v)
}
