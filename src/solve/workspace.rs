//! Address space for faer's dense matrix products under `ulimit -v`.
//!
//! faer's products come from the private-gemm crate, which gives each thread, at its first
//! product, a thread-local buffer of twice the L3 cache (2 x 480 MiB on the development VM)
//! and keeps it. The buffer is address space that products use a corner of, so without a limit
//! it costs nothing; under an address-space limit a refused reservation aborts the process
//! (`handle_alloc_error` in a thread-local initialiser: no Rust error to catch). So, under a
//! limit only, [`reserve_dense_workspace`] has every thread of the current pool (or the calling
//! thread, outside a pool) that has no buffer yet make one with a small product first, after
//! checking that the limit leaves room for all of them; otherwise it is `OutOfMemory`.

use std::cell::Cell;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};

use crate::error::SphError;
use crate::memory::address_space_available;

thread_local! {
    /// Whether this thread has run a product (and so holds private-gemm's buffer).
    static RESERVED: Cell<bool> = const { Cell::new(false) };
}

/// Room kept beyond the buffers, for the factorisation's own allocations to start.
const HEADROOM: u128 = 64 << 20;

/// Makes sure every thread of the current rayon pool holds faer's product buffer, when the
/// process has an address-space limit (without one it returns at once).
///
/// Errors: `OutOfMemory` when the limit leaves too little room for the buffers still missing,
/// naming their size and what to change.
pub(crate) fn reserve_dense_workspace() -> Result<(), SphError> {
    if address_space_available().is_none() {
        return Ok(());
    }
    // outside a pool (a thread Python started, a forked child) only this thread: a broadcast
    // would start rayon's global pool for nothing
    let in_pool = rayon::current_thread_index().is_some();
    let missing: usize = if in_pool {
        rayon::broadcast(|_| usize::from(!RESERVED.get())).into_iter().sum()
    } else {
        usize::from(!RESERVED.get())
    };
    if missing == 0 {
        return Ok(());
    }
    let per_thread = buffer_bytes();
    let need = missing as u128 * per_thread + HEADROOM;
    let room = address_space_available().unwrap_or(u128::MAX);
    if room < need {
        return Err(SphError::OutOfMemory {
            what: format!(
                "faer's dense matrix products, which reserve {} MiB of address space on each of {missing} threads \
                 (twice the L3 cache; reserved, not used) where the address-space limit (ulimit -v) leaves {} MiB: \
                 raise the limit or use fewer threads (RAYON_NUM_THREADS)",
                per_thread >> 20,
                room >> 20
            ),
        });
    }
    let reserve = || {
        if !RESERVED.get() {
            first_product();
            RESERVED.set(true);
        }
    };
    if in_pool {
        rayon::broadcast(|_| reserve());
    } else {
        reserve();
    }
    Ok(())
}

/// A product large enough to go through private-gemm (nano-gemm takes those up to 16^3), whose
/// first call on a thread makes its buffer.
fn first_product() {
    let a = Mat::<f64>::zeros(32, 32);
    let mut c = Mat::<f64>::zeros(32, 32);
    matmul(c.as_mut(), Accum::Replace, a.as_ref(), a.as_ref(), 1.0, Par::Seq);
}

/// What private-gemm reserves per thread: twice its L3 size, which is the L3 cache sysfs
/// reports for cpu0 but at least four times the L2 (and 2 MiB).
fn buffer_bytes() -> u128 {
    let base = "/sys/devices/system/cpu/cpu0/cache";
    let (mut l2, mut l3) = (0u128, 0u128);
    for index in 0..8 {
        let read = |name: &str| std::fs::read_to_string(format!("{base}/index{index}/{name}")).ok();
        let (Some(level), Some(size)) = (read("level"), read("size")) else { continue };
        let size = size.trim();
        let (digits, unit) = size.split_at(size.find(|c: char| !c.is_ascii_digit()).unwrap_or(size.len()));
        let Ok(value) = digits.parse::<u128>() else { continue };
        let bytes = match unit {
            "K" => value << 10,
            "M" => value << 20,
            "G" => value << 30,
            _ => value,
        };
        match level.trim() {
            "2" => l2 = l2.max(bytes),
            "3" => l3 = l3.max(bytes),
            _ => {}
        }
    }
    2 * l3.max(4 * l2).max(2 << 20)
}
