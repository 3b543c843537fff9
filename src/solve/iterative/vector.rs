//! Vector kernels of the Krylov solvers, parallel and deterministic: a reduction splits its
//! vectors into fixed chunks of [`CHUNK`] entries and adds the chunks' partial sums in order, so
//! the result is the same bits whatever the number of threads.

use rayon::prelude::*;

/// Entries per parallel task and per partial sum.
pub const CHUNK: usize = 8192;

/// `sum_i x_i y_i` over one chunk, four interleaved sums (a fixed order).
fn chunk_dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (xc, xr) = x.as_chunks::<4>();
    let (yc, yr) = y.as_chunks::<4>();
    for (a, b) in xc.iter().zip(yc) {
        for k in 0..4 {
            acc[k] += a[k] * b[k];
        }
    }
    let tail: f64 = xr.iter().zip(yr).map(|(a, b)| a * b).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `x . y`.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    if x.len() <= CHUNK {
        return chunk_dot(x, y);
    }
    let partial: Vec<f64> = x.par_chunks(CHUNK).zip(y.par_chunks(CHUNK)).map(|(a, b)| chunk_dot(a, b)).collect();
    partial.iter().sum()
}

/// `||x||_2`.
pub fn norm(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// `y += alpha x`.
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).for_each(|(y, x)| {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += alpha * x);
    });
}

/// `y = x + beta y`.
pub fn xpby(x: &[f64], beta: f64, y: &mut [f64]) {
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).for_each(|(y, x)| {
        y.iter_mut().zip(x).for_each(|(y, x)| *y = x + beta * *y);
    });
}

/// `x *= alpha`.
pub fn scale(alpha: f64, x: &mut [f64]) {
    x.par_chunks_mut(CHUNK).for_each(|x| x.iter_mut().for_each(|v| *v *= alpha));
}

/// `y = x`.
pub fn copy(x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).for_each(|(y, x)| y.copy_from_slice(x));
}

/// `r = b - r` (turns a product `A x` held in `r` into the residual).
pub fn residual_from_product(b: &[f64], r: &mut [f64]) {
    r.par_chunks_mut(CHUNK).zip(b.par_chunks(CHUNK)).for_each(|(r, b)| {
        r.iter_mut().zip(b).for_each(|(r, b)| *r = b - *r);
    });
}

/// `out[i] = vs[i] . w` for every `i`, in one pass over `w` (the Gram-Schmidt step of GMRES).
pub fn multi_dot(vs: &[&[f64]], w: &[f64], out: &mut [f64]) {
    debug_assert_eq!(vs.len(), out.len());
    let partial: Vec<Vec<f64>> = w
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, wc)| {
            let lo = c * CHUNK;
            vs.iter().map(|v| chunk_dot(&v[lo..lo + wc.len()], wc)).collect()
        })
        .collect();
    out.iter_mut().enumerate().for_each(|(i, o)| *o = partial.iter().map(|p| p[i]).sum());
}

/// `w -= sum_i coefficients[i] vs[i]`, in one pass over `w`.
pub fn subtract_combination(vs: &[&[f64]], coefficients: &[f64], w: &mut [f64]) {
    w.par_chunks_mut(CHUNK).enumerate().for_each(|(c, wc)| {
        let lo = c * CHUNK;
        for (v, &h) in vs.iter().zip(coefficients) {
            let len = wc.len();
            wc.iter_mut().zip(&v[lo..lo + len]).for_each(|(w, v)| *w -= h * v);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reductions_are_the_same_bits_on_any_number_of_threads() {
        let n = 5 * CHUNK + 17;
        let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 997.0 - 0.5).collect();
        let y: Vec<f64> = (0..n).map(|i| ((i * 104729) % 1000) as f64 / 991.0 + 1e-3).collect();
        let on = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| dot(&x, &y))
        };
        let one = on(1);
        assert_eq!(one.to_bits(), on(2).to_bits());
        assert_eq!(one.to_bits(), on(5).to_bits());
        let naive: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((one - naive).abs() <= 1e-12 * naive.abs().max(1.0));
    }
}
