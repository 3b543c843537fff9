//! A slice written from several parallel tasks at disjoint positions: the CSR rows of the fill
//! pass, the particles of the cell list's counting sort.

use std::mem::MaybeUninit;

/// Shared write access to a slice whose positions the tasks partition among themselves (each
/// position written by one task only). The caller upholds that partition.
pub(crate) struct Sink<T> {
    ptr: *mut MaybeUninit<T>,
    len: usize,
}

// SAFETY: tasks write disjoint slots (see `Sink`); T itself is sent between threads.
unsafe impl<T: Send> Sync for Sink<T> {}

impl<T> Sink<T> {
    pub(crate) fn new(v: &mut [MaybeUninit<T>]) -> Self {
        Sink { ptr: v.as_mut_ptr(), len: v.len() }
    }

    /// Slots `start..start + len`.
    ///
    /// # Safety
    /// No other live slice from this sink may overlap the range, and no other task may write it.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn slots(&self, start: usize, len: usize) -> &mut [MaybeUninit<T>] {
        assert!(start <= self.len && len <= self.len - start);
        // SAFETY: in bounds (asserted); exclusive by the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), len) }
    }

    /// Write `value` at position `at`.
    ///
    /// # Safety
    /// No other task may write `at`, nor hold a slice over it.
    pub(crate) unsafe fn write(&self, at: usize, value: T) {
        assert!(at < self.len);
        // SAFETY: in bounds (asserted); exclusive by the caller's contract.
        unsafe { (*self.ptr.add(at)).write(value) };
    }
}
