//! Reuse of the neighbour lists' large output buffers from one search to the next.
//!
//! A fresh buffer costs the kernel's zeroing of every page on first touch (on this project's
//! 2-core benchmark machine, the fill pass of 322 MB of lists takes 74 ms with it, 53 without). Buffers that the
//! Python binding gets back when the user drops a result are kept here, at most one per
//! element type and at most [`MAX_POOLED_BYTES`] each, and handed to the next search whose
//! lists fit in them; [`release`] frees them at once. The Rust API never pools: its `Csr`
//! owns and frees its vectors as usual.

use std::sync::Mutex;

/// Buffers larger than this are freed, not kept.
pub const MAX_POOLED_BYTES: usize = 1 << 30;

/// Element types whose buffers are pooled, one slot each.
pub trait Pooled: Sized + Send + 'static {
    fn slot(pool: &mut Pool) -> &mut Option<Vec<Self>>;
}

/// The kept buffers.
#[derive(Default)]
pub struct Pool {
    i64s: Option<Vec<i64>>,
    f64s: Option<Vec<f64>>,
}

impl Pooled for i64 {
    fn slot(pool: &mut Pool) -> &mut Option<Vec<i64>> {
        &mut pool.i64s
    }
}

impl Pooled for f64 {
    fn slot(pool: &mut Pool) -> &mut Option<Vec<f64>> {
        &mut pool.f64s
    }
}

static POOL: Mutex<Pool> = Mutex::new(Pool { i64s: None, f64s: None });

fn with_pool<R>(f: impl FnOnce(&mut Pool) -> R) -> R {
    // A panic elsewhere while holding the lock leaves nothing inconsistent: recover the pool.
    let mut guard = POOL.lock().unwrap_or_else(|e| e.into_inner());
    f(&mut guard)
}

/// An empty vector with room for `len` elements from the pool, if the kept one is big
/// enough (a kept buffer too small for this request is freed).
pub fn take<T: Pooled>(len: usize) -> Option<Vec<T>> {
    let kept = with_pool(|p| T::slot(p).take())?;
    if kept.capacity() < len {
        return None;
    }
    let mut v = kept;
    v.clear();
    Some(v)
}

/// Keep `v`'s buffer for a later search (replacing any kept one), unless it is larger than
/// [`MAX_POOLED_BYTES`] or empty.
pub fn give<T: Pooled>(v: Vec<T>) {
    let bytes = v.capacity() * std::mem::size_of::<T>();
    if bytes == 0 || bytes > MAX_POOLED_BYTES {
        return;
    }
    let old = with_pool(|p| T::slot(p).replace(v));
    drop(old); // freed outside the lock
}

/// Free the kept buffers; returns the bytes released.
pub fn release() -> usize {
    let (a, b) = with_pool(|p| (p.i64s.take(), p.f64s.take()));
    a.map_or(0, |v| v.capacity() * 8) + b.map_or(0, |v| v.capacity() * 8)
}

#[cfg(test)]
mod tests {
    use super::*;

    // One test: the pool is process-wide, so its steps must not interleave with another test's.
    #[test]
    fn keeps_one_buffer_per_type_and_hands_it_out_when_it_fits() {
        release();
        assert!(take::<i64>(1).is_none());
        give(Vec::<i64>::with_capacity(100));
        give(Vec::<f64>::with_capacity(10));
        // Too small for 200: freed, not handed out, and not kept.
        assert!(take::<i64>(200).is_none());
        assert!(take::<i64>(1).is_none());
        // Fits: handed out empty, with its capacity.
        let v = take::<f64>(10).expect("kept buffer fits");
        assert!(v.is_empty() && v.capacity() >= 10);
        // Replacing keeps the newer buffer only; release reports the bytes.
        give(Vec::<i64>::with_capacity(50));
        give(Vec::<i64>::with_capacity(70));
        assert_eq!(release(), 70 * 8);
        assert_eq!(release(), 0);
        // Oversized buffers are not kept (reserved, never touched: no memory is used).
        give(Vec::<i64>::with_capacity(MAX_POOLED_BYTES / 8 + 1));
        assert_eq!(release(), 0);
    }
}
