//! [`BufferPool`]: the neighbour lists' large output buffers, kept from one search for the next.
//!
//! A fresh buffer costs the kernel's zeroing of every page on first touch (on this project's
//! 2-core benchmark machine, the fill pass of 322 MB of lists takes 74 ms with it, 53 without).
//! A caller that gets the buffers back when its user drops a result (the Python binding) gives
//! them to a pool it owns and passes the pool to the next search
//! ([`super::NeighbourSearch::search_pooled`]), which takes them when its lists fit. The pool
//! keeps at most one buffer per element type, at most [`MAX_POOLED_BYTES`] each; searches
//! without a pool allocate as usual.

use std::sync::Mutex;

/// Buffers larger than this are freed, not kept.
pub const MAX_POOLED_BYTES: usize = 1 << 30;

/// Element types whose buffers are pooled, one slot each.
pub trait Pooled: Sized + Send + 'static {
    fn slot(slots: &mut Slots) -> &mut Option<Vec<Self>>;
}

/// The kept buffers: neighbour indices and distances.
#[derive(Debug, Default)]
pub struct Slots {
    indices: Option<Vec<usize>>,
    distances: Option<Vec<f64>>,
}

impl Pooled for usize {
    fn slot(slots: &mut Slots) -> &mut Option<Vec<usize>> {
        &mut slots.indices
    }
}

impl Pooled for f64 {
    fn slot(slots: &mut Slots) -> &mut Option<Vec<f64>> {
        &mut slots.distances
    }
}

/// At most one kept buffer per element type, shared between threads.
#[derive(Debug, Default)]
pub struct BufferPool {
    slots: Mutex<Slots>,
}

impl BufferPool {
    /// An empty pool (usable in a `static`).
    pub const fn new() -> BufferPool {
        BufferPool { slots: Mutex::new(Slots { indices: None, distances: None }) }
    }

    fn with<R>(&self, f: impl FnOnce(&mut Slots) -> R) -> R {
        // A panic elsewhere while holding the lock leaves nothing inconsistent: recover the pool.
        let mut guard = self.slots.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut guard)
    }

    /// An empty vector with room for `len` elements, if the kept one is big enough (a kept
    /// buffer too small for this request is freed).
    pub fn take<T: Pooled>(&self, len: usize) -> Option<Vec<T>> {
        let mut kept = self.with(|s| T::slot(s).take())?;
        if kept.capacity() < len {
            return None;
        }
        kept.clear();
        Some(kept)
    }

    /// Keep `v`'s buffer for a later search (replacing any kept one), unless it is larger than
    /// [`MAX_POOLED_BYTES`] or empty.
    pub fn give<T: Pooled>(&self, v: Vec<T>) {
        let bytes = v.capacity() * std::mem::size_of::<T>();
        if bytes == 0 || bytes > MAX_POOLED_BYTES {
            return;
        }
        let old = self.with(|s| T::slot(s).replace(v));
        drop(old); // freed outside the lock
    }

    /// Free the kept buffers; returns the bytes released.
    pub fn release(&self) -> usize {
        let (a, b) = self.with(|s| (s.indices.take(), s.distances.take()));
        a.map_or(0, |v| v.capacity() * std::mem::size_of::<usize>()) + b.map_or(0, |v| v.capacity() * 8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_one_buffer_per_type_and_hands_it_out_when_it_fits() {
        let pool = BufferPool::new();
        assert!(pool.take::<usize>(1).is_none());
        pool.give(Vec::<usize>::with_capacity(100));
        pool.give(Vec::<f64>::with_capacity(10));
        // Too small for 200: freed, not handed out, and not kept.
        assert!(pool.take::<usize>(200).is_none());
        assert!(pool.take::<usize>(1).is_none());
        // Fits: handed out empty, with its capacity.
        let v = pool.take::<f64>(10).expect("kept buffer fits");
        assert!(v.is_empty() && v.capacity() >= 10);
        // Replacing keeps the newer buffer only; release reports the bytes.
        pool.give(Vec::<usize>::with_capacity(50));
        pool.give(Vec::<usize>::with_capacity(70));
        assert_eq!(pool.release(), 70 * std::mem::size_of::<usize>());
        assert_eq!(pool.release(), 0);
        // Oversized buffers are not kept (reserved, never touched: no memory is used).
        pool.give(Vec::<usize>::with_capacity(MAX_POOLED_BYTES / std::mem::size_of::<usize>() + 1));
        assert_eq!(pool.release(), 0);
    }
}
