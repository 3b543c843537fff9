//! Batch evaluation over slices: validated, parallel over chunks, no allocation per element.
//! Each batch checks an [`Interrupt`] before each chunk, so a caller watching for Ctrl-C stops
//! a long batch within a chunk's time (tens of microseconds); [`NEVER`](crate::interrupt::NEVER)
//! for none.

use rayon::prelude::*;

use super::{check_h, check_order, with_profile, Family, Kernel, Profile};
use crate::error::SphError;
use crate::interrupt::Interrupt;

/// Elements per parallel task: large enough that scheduling costs nothing next to the work.
pub(crate) const CHUNK: usize = 1 << 14;

/// What an interrupted batch reports.
const WHAT: &str = "the kernel evaluation";

impl Kernel {
    /// Fill `out[i] = d^order W / dr^order (r[i], h)`.
    ///
    /// Fails on an invalid `h` or `order`, a length mismatch, or any `r[i]` that is negative or
    /// not finite (the error names the first such index), and with [`SphError::Interrupted`]
    /// (`out` then partly written) once `interrupt` is raised. Parallel when `r` is large; each
    /// output depends on its input alone, so results do not depend on the thread count.
    pub fn eval_many(
        &self,
        r: &[f64],
        h: f64,
        order: usize,
        out: &mut [f64],
        interrupt: &Interrupt,
    ) -> Result<(), SphError> {
        check_h(h)?;
        check_order(order)?;
        if r.len() != out.len() {
            return Err(SphError::invalid("out", format!("length {} differs from r's {}", out.len(), r.len())));
        }
        let scale = self.scale(h, order);
        let inv_h = 1.0 / h;
        let bad = with_profile!(&self.family, p => match order {
            0 => fill::<_, 0>(p, r, inv_h, scale, out, interrupt),
            1 => fill::<_, 1>(p, r, inv_h, scale, out, interrupt),
            2 => fill::<_, 2>(p, r, inv_h, scale, out, interrupt),
            _ => fill::<_, 3>(p, r, inv_h, scale, out, interrupt),
        });
        interrupt.check(WHAT)?;
        match bad {
            None => Ok(()),
            Some(i) => Err(SphError::invalid("r", format!("r[{i}] = {} is not a finite distance >= 0", r[i]))),
        }
    }

    /// Gradients of W at displacement vectors `dx` (row-major, `dim` per row): W'(r) dx / r;
    /// [`SphError::Interrupted`] (`out` then partly written) once `interrupt` is raised.
    pub fn gradient_many(&self, dx: &[f64], h: f64, out: &mut [f64], interrupt: &Interrupt) -> Result<(), SphError> {
        check_h(h)?;
        let dim = self.dim;
        if !dx.len().is_multiple_of(dim) || out.len() != dx.len() {
            return Err(SphError::invalid("dx", format!("needs shape (N, {dim})")));
        }
        let scale = self.scale(h, 1);
        let inv_h = 1.0 / h;
        let bad = with_profile!(&self.family, p => {
            let support = p.support();
            first_bad(out.par_chunks_mut(CHUNK * dim).zip(dx.par_chunks(CHUNK * dim)).enumerate().map(
                |(c, (o, x))| {
                    if interrupt.is_raised() {
                        return None; // the error is returned below
                    }
                    let mut bad = None;
                    for (i, (gi, xi)) in o.chunks_exact_mut(dim).zip(x.chunks_exact(dim)).enumerate() {
                        let r2: f64 = xi.iter().map(|v| v * v).sum();
                        if !r2.is_finite() {
                            bad.get_or_insert(c * CHUNK + i);
                        }
                        let r = if r2 >= f64::MIN_POSITIVE { r2.sqrt() } else { scaled_norm(xi) };
                        let q = r * inv_h;
                        let coef = if r > 0.0 && q <= support { scale * p.derivative(q, 1) / r } else { 0.0 };
                        for (g, v) in gi.iter_mut().zip(xi) {
                            *g = coef * v;
                        }
                    }
                    bad
                },
            ))
        });
        interrupt.check(WHAT)?;
        match bad {
            None => Ok(()),
            Some(i) => Err(SphError::invalid("dx", format!("row {i} is not finite"))),
        }
    }
}

/// The hot loop, monomorphised per profile and derivative order (so the profile's branches on
/// the order fold away). Returns the first invalid index, if any, among the chunks it ran:
/// once `interrupt` is raised the remaining chunks are skipped.
fn fill<P: Profile + Clone, const ORDER: usize>(
    p: &P,
    r: &[f64],
    inv_h: f64,
    scale: f64,
    out: &mut [f64],
    interrupt: &Interrupt,
) -> Option<usize> {
    first_bad(out.par_chunks_mut(CHUNK).zip(r.par_chunks(CHUNK)).enumerate().map(|(c, (o, x))| {
        if interrupt.is_raised() {
            return None;
        }
        let valid = crate::simd::with_best(|| fill_chunk::<P, ORDER>(p, x, inv_h, scale, o));
        // Rescan only the (rare) failing chunk to name the index.
        (!valid).then(|| c * CHUNK + x.iter().position(|&ri| !is_distance(ri)).unwrap_or(0))
    }))
}

/// Values per block: fixed-size blocks with no branch inside let the compiler keep the
/// profile's constants in registers and use vector instructions.
const LANES: usize = 8;

/// `scale f^(ORDER)(r inv_h)`, 0 beyond the support: computed at a clamped q and masked, so
/// random distances cost no mispredicted branch. Bit for bit [`Kernel::eval`] inside the support.
#[inline(always)]
fn value<P: Profile, const ORDER: usize>(p: &P, support: f64, inv_h: f64, scale: f64, r: f64) -> f64 {
    let q = r * inv_h;
    let value = scale * p.derivative(q.min(support), ORDER);
    let keep = if q <= support { u64::MAX } else { 0 };
    f64::from_bits(value.to_bits() & keep)
}

/// One chunk of [`fill`]; whether every distance in it was valid. Validity is carried in float
/// lanes (NaN or inf times 0 is NaN; a negative distance lowers the minimum below 0), so the
/// blocks stay branch-free.
#[inline(always)]
fn fill_chunk<P: Profile + Clone, const ORDER: usize>(p: &P, x: &[f64], inv_h: f64, scale: f64, o: &mut [f64]) -> bool {
    // A local copy: the profile's constants cannot alias `o`, so they stay in registers.
    let p = p.clone();
    let support = p.support();
    let mut non_finite = [0.0f64; LANES];
    let mut least = [0.0f64; LANES];
    let mut blocks_out = o.chunks_exact_mut(LANES);
    let mut blocks_in = x.chunks_exact(LANES);
    for (ob, xb) in (&mut blocks_out).zip(&mut blocks_in) {
        let mut block = [0.0f64; LANES];
        for l in 0..LANES {
            let ri = xb[l];
            non_finite[l] += ri * 0.0;
            least[l] = least[l].min(ri);
            block[l] = value::<P, ORDER>(&p, support, inv_h, scale, ri);
        }
        ob.copy_from_slice(&block);
    }
    let mut valid = non_finite.iter().all(|&v| v == 0.0) && least.iter().all(|&v| v >= 0.0);
    for (oi, &ri) in blocks_out.into_remainder().iter_mut().zip(blocks_in.remainder()) {
        *oi = value::<P, ORDER>(&p, support, inv_h, scale, ri);
        valid &= is_distance(ri);
    }
    valid
}

/// Replace each (valid, unchecked) distance in `r` by its value, in the blocks of [`fill`]:
/// for the short rows of neighbours the assembly evaluates.
#[inline(always)]
pub(super) fn map_in_place<P: Profile, const ORDER: usize>(p: &P, inv_h: f64, scale: f64, r: &mut [f64]) {
    let support = p.support();
    let mut blocks = r.chunks_exact_mut(LANES);
    for b in &mut blocks {
        let mut block = [0.0f64; LANES];
        for l in 0..LANES {
            block[l] = value::<P, ORDER>(p, support, inv_h, scale, b[l]);
        }
        b.copy_from_slice(&block);
    }
    for v in blocks.into_remainder() {
        *v = value::<P, ORDER>(p, support, inv_h, scale, *v);
    }
}

/// A finite distance >= 0.
#[inline(always)]
fn is_distance(r: f64) -> bool {
    (0.0..f64::INFINITY).contains(&r)
}

/// The smallest index reported by any chunk (deterministic whatever the scheduling).
fn first_bad(chunks: impl ParallelIterator<Item = Option<usize>>) -> Option<usize> {
    chunks.filter_map(|b| b).min()
}

/// |x| without the precision lost when |x|^2 is subnormal.
fn scaled_norm(x: &[f64]) -> f64 {
    let m = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 {
        return 0.0;
    }
    m * x.iter().map(|v| (v / m) * (v / m)).sum::<f64>().sqrt()
}
