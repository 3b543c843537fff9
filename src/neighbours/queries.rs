//! The query points of one search, in cell order, and the runs of them that share a cell.

use std::borrow::Cow;
use std::ops::Range;

use rayon::prelude::*;

use super::cell_list::CellList;
use crate::error::SphError;
use crate::memory::try_vec;

/// The queries in cell order: the `t`-th has caller's index `order[t]`.
pub(crate) struct Queries<'a, const D: usize> {
    pub(crate) cl: &'a CellList<D>,
    pub(crate) order: Cow<'a, [usize]>,
    /// The other points (by caller's index), or `None` when the queries are the data, in
    /// the cell list's own order (the `t`-th query is its particle `t`).
    points: Option<&'a [[f64; D]]>,
}

impl<'a, const D: usize> Queries<'a, D> {
    /// The data themselves (`None`) or other points sorted by (cell, caller's index).
    ///
    /// Errors: `OutOfMemory` when the other points' order cannot be allocated.
    pub(crate) fn new(cl: &'a CellList<D>, points: Option<&'a [[f64; D]]>) -> Result<Self, SphError> {
        let order = match points {
            None => Cow::Borrowed(&cl.id[..]),
            Some(p) => {
                let mut keyed = try_vec::<([i64; D], usize)>(p.len(), "the queries' cells")?;
                // the capacity is reserved: the parallel extend writes into it without growing
                keyed.par_extend(p.par_iter().enumerate().map(|(i, q)| (cl.geom.cell_of(q), i)));
                keyed.par_sort_unstable();
                let mut order = try_vec::<usize>(p.len(), "the queries in cell order")?;
                order.extend(keyed.iter().map(|&(_, i)| i));
                Cow::Owned(order)
            }
        };
        Ok(Queries { cl, order, points })
    }

    pub(crate) fn len(&self) -> usize {
        self.order.len()
    }

    /// The `t`-th query point.
    #[inline(always)]
    pub(crate) fn point(&self, t: usize) -> [f64; D] {
        match self.points {
            None => self.cl.point(t),
            Some(p) => p[self.order[t]],
        }
    }

    #[inline(always)]
    pub(crate) fn cell(&self, t: usize) -> [i64; D] {
        self.cl.geom.cell_of(&self.point(t))
    }

    /// The runs of consecutive queries of `ts` (positions in cell order) that share a cell,
    /// with the cell. The count pass walks them and hands them to the fill pass.
    pub(crate) fn runs(&self, ts: Range<usize>) -> impl Iterator<Item = ([i64; D], Range<usize>)> + '_ {
        let mut t = ts.start;
        std::iter::from_fn(move || {
            if t == ts.end {
                return None;
            }
            let c = self.cell(t);
            let start = t;
            if self.points.is_none() {
                // The data's own cell order: the cell's particles are one range of positions.
                t = self.cl.cell_range(&c).1.min(ts.end);
            } else {
                t += 1;
                while t < ts.end && self.cell(t) == c {
                    t += 1;
                }
            }
            Some((c, start..t))
        })
    }
}
