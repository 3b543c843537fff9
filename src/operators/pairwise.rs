//! Operators whose entries are one kernel expression per pair (i, j):
//!
//! | operator | entry (i, j) |
//! | --- | --- |
//! | interpolation | V_j W(r_ij) (Shepard: divided by the row sum) |
//! | plain gradient, axis a | V_j dW/dx_a = V_j W'(r) (x_i - x_j)_a / r |
//! | direct Laplacian (the paper's) | V_j lap W = V_j (W'' + (d-1) W'/r), d W''(0) at r = 0 |
//! | Brookshaw Laplacian | 2 V_j r W'(r) / (r^2 + eta^2) on (f_i - f_j), so the row sums to 0 |
//!
//! Targets must be the first sources for the Brookshaw form (its diagonal is column i).
//! [`Assembly::pairwise`] assembles them.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::assembly::{Assembly, PerDimension};
use super::WHAT;
use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::kernels::RadialEvaluator;
use crate::memory::{advise_huge_pages, try_vec};
use crate::sparse::split_rows_mut;

/// Which kernel-sum operator to build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PairwiseForm {
    Interpolation {
        shepard: bool,
    },
    /// The plain gradient: one matrix per axis.
    Gradient,
    /// The paper's sum_j V_j f_j lap W_ij.
    DirectLaplacian,
    /// Brookshaw (1985): 2 sum_j V_j (f_i - f_j) (x_ij . grad W_ij) / (r^2 + eta^2), `eta` in units of h.
    Brookshaw {
        eta: f64,
    },
}

impl PairwiseForm {
    /// The radial kernel derivatives this form evaluates in `dim` dimensions: the assembly
    /// evaluates exactly these (and reports them through this function).
    pub fn kernel_orders(self, dim: usize) -> &'static [usize] {
        match self {
            PairwiseForm::Interpolation { .. } => &[0],
            PairwiseForm::Gradient | PairwiseForm::Brookshaw { .. } => &[1],
            // lap W = W'' + (d - 1) W'/r; in 1D W'' alone
            PairwiseForm::DirectLaplacian if dim == 1 => &[2],
            PairwiseForm::DirectLaplacian => &[1, 2],
        }
    }
}

/// The values of `form` on the assembly's pattern at smoothing length `h`, one vector per
/// output (`D` for the gradient), ending early with `Interrupted` once `interrupt` is raised
/// (checked before every row: an atomic load, against a row's hundreds of nanoseconds of
/// kernel sums). [`Assembly::pairwise`] has checked the inputs.
pub(super) struct Values<'a> {
    pub assembly: &'a Assembly<'a>,
    pub form: PairwiseForm,
    pub h: f64,
    pub interrupt: &'a Interrupt,
}

impl PerDimension for Values<'_> {
    type Output = Result<Vec<Vec<f64>>, SphError>;

    fn run<const D: usize>(self) -> Self::Output {
        assemble_dim::<D>(self)
    }
}

/// A row's distances and kernel derivatives, kept by each parallel task.
#[derive(Default)]
struct RowScratch {
    /// The row's values, before they go to the output.
    row: Vec<f64>,
    /// Displacements x_i - x_j, D per neighbour (the gradients' only).
    d: Vec<f64>,
    r: Vec<f64>,
    w1: Vec<f64>,
    w2: Vec<f64>,
}

fn assemble_dim<const D: usize>(work: Values<'_>) -> Result<Vec<Vec<f64>>, SphError> {
    let Values { assembly, form, h, interrupt } = work;
    let (pattern, kernel) = (assembly.pattern(), assembly.kernel());
    // One value per entry, or D interleaved values for the gradient, filled row by row in parallel.
    let width = if form == PairwiseForm::Gradient { D } else { 1 };
    let nnz = pattern.nnz();
    // Every entry is written once below: the buffer is not zeroed first (for 5.5M entries the
    // zeroing was as long as the kernel sums), and it asks for huge pages to fault in.
    let mut values = try_vec::<f64>(nnz * width, "operator values")?;
    advise_huge_pages(&mut values);
    let evaluator = |order: usize| kernel.evaluator(h, order);
    let eta2 = match form {
        PairwiseForm::Brookshaw { eta } => (eta * h).powi(2),
        _ => 0.0,
    };
    let rows = Rows {
        assembly,
        form,
        orders: form.kernel_orders(D),
        w: [evaluator(0), evaluator(1), evaluator(2)],
        eta2,
        width,
    };
    let avx2 = crate::simd::avx2();
    let slots = &mut values.spare_capacity_mut()[..nnz * width];
    split_rows_mut(slots, pattern.indptr(), width).into_par_iter().enumerate().with_min_len(256).for_each_init(
        RowScratch::default,
        |s, (i, slots)| {
            if interrupt.is_raised() {
                return; // the length is never set below: the unwritten slots are dropped
            }
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU supports AVX2 (checked above).
                return unsafe { rows.fill_avx2::<D>(i, s, slots) };
            }
            let _ = avx2; // read only on x86-64
            rows.fill::<D>(i, s, slots);
        },
    );
    interrupt.check(WHAT)?;
    // SAFETY: the rows partition the nnz * width slots, and each row wrote all of its own above
    // (none was skipped: the interrupt was not raised).
    unsafe { values.set_len(nnz * width) };
    super::check_finite(&values, h)?;
    if width == 1 {
        return Ok(vec![values]);
    }
    (0..width)
        .map(|a| {
            let mut axis = crate::memory::try_vec(nnz, "gradient values")?;
            axis.extend(values.iter().skip(a).step_by(width));
            Ok(axis)
        })
        .collect()
}

/// What every row of a kernel-sum operator shares.
struct Rows<'a> {
    assembly: &'a Assembly<'a>,
    form: PairwiseForm,
    /// The radial derivatives the form takes.
    orders: &'static [usize],
    /// The kernel's value and first two radial derivatives at h.
    w: [RadialEvaluator<'a>; 3],
    /// (eta h)^2 of the Brookshaw form.
    eta2: f64,
    /// Values per entry: D for the gradient, else 1.
    width: usize,
}

impl Rows<'_> {
    /// [`Rows::fill`] compiled for AVX2: its passes over the row run four neighbours per
    /// instruction, with the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fill_avx2<const D: usize>(&self, i: usize, s: &mut RowScratch, slots: &mut [MaybeUninit<f64>]) {
        self.fill::<D>(i, s, slots);
    }

    /// Row i's values into `slots`, in passes that vectorise: the displacements gathered,
    /// their lengths, the kernel derivatives, then the form's expression.
    #[inline(always)]
    fn fill<const D: usize>(&self, i: usize, s: &mut RowScratch, slots: &mut [MaybeUninit<f64>]) {
        let (targets, sources, pattern) = (self.assembly.targets(), self.assembly.sources(), self.assembly.pattern());
        let (form, width) = (self.form, self.width);
        let xi = targets.point(i);
        let cols = pattern.row(i);
        let n = cols.len();
        s.r.resize(n, 0.0);
        s.row.resize(n * width, 0.0);
        s.d.resize(n * D, 0.0);
        let open = sources.is_open(); // one predictable branch; the folds only where an axis wraps
        for ((&j, d), r2) in cols.iter().zip(s.d.chunks_exact_mut(D)).zip(s.r.iter_mut()) {
            let xj = sources.point(j);
            let mut sum = 0.0;
            for a in 0..D {
                let raw = xi[a] - xj[a];
                d[a] = if open { raw } else { sources.image(a, raw) };
                sum += d[a] * d[a];
            }
            *r2 = sum;
        }
        s.r.iter_mut().for_each(|r| *r = r.sqrt());
        let out = &mut s.row[..n * width];
        // the kernel derivatives of the whole row in one monomorphised loop each
        let derivative = |order: usize, into: &mut Vec<f64>, r: &[f64]| {
            if self.orders.contains(&order) {
                into.clear();
                into.extend_from_slice(r);
                self.w[order].values_in_place(into);
            }
        };
        derivative(1, &mut s.w1, &s.r);
        derivative(2, &mut s.w2, &s.r);
        let volume = |e: usize| sources.volume(cols[e]);
        match form {
            PairwiseForm::Interpolation { shepard } => {
                out.copy_from_slice(&s.r);
                self.w[0].values_in_place(out);
                for (e, o) in out.iter_mut().enumerate() {
                    *o *= volume(e);
                }
                let sum: f64 = out.iter().sum();
                if shepard && sum > 0.0 {
                    out.iter_mut().for_each(|v| *v /= sum);
                }
            }
            PairwiseForm::Gradient => {
                for e in 0..n {
                    let r = s.r[e];
                    let c = if r > 0.0 { volume(e) * s.w1[e] / r } else { 0.0 };
                    for a in 0..D {
                        out[e * D + a] = c * s.d[e * D + a];
                    }
                }
            }
            PairwiseForm::DirectLaplacian => {
                for (e, o) in out.iter_mut().enumerate() {
                    let r = s.r[e];
                    // lap W = W'' + (d - 1) W'/r, d W''(0) at r = 0; in 1D W'' alone
                    let lap = if D == 1 {
                        s.w2[e]
                    } else if r > 0.0 {
                        s.w2[e] + (D as f64 - 1.0) * s.w1[e] / r
                    } else {
                        D as f64 * s.w2[e]
                    };
                    *o = volume(e) * lap;
                }
            }
            PairwiseForm::Brookshaw { .. } => {
                let eta2 = self.eta2;
                for (e, o) in out.iter_mut().enumerate() {
                    let r = s.r[e];
                    *o = -2.0 * volume(e) * r * s.w1[e] / (r * r + eta2);
                }
                // sum_j w_ij (f_j - f_i): the diagonal carries minus the off-diagonal sum, added
                // in column order either side of it
                if let Some(e) = cols.iter().position(|&j| j == i) {
                    let before: f64 = out[..e].iter().fold(0.0, |acc, v| acc + v);
                    out[e] = -out[e + 1..].iter().fold(before, |acc, v| acc + v);
                }
            }
        }
        for (slot, &v) in slots.iter_mut().zip(out.iter()) {
            slot.write(v);
        }
    }
}
