//! Allocations whose size depends on the input: fallible, so that a request too large for the
//! machine is an [`SphError::OutOfMemory`] (Python: `MemoryError`) instead of an abort.

use crate::error::SphError;

/// An empty vector with room for `n` elements, or `OutOfMemory` naming `what`.
pub fn try_vec<T>(n: usize, what: &str) -> Result<Vec<T>, SphError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| out_of_memory(what, n))?;
    Ok(v)
}

/// A vector of `n` copies of `value`, or `OutOfMemory` naming `what`.
pub fn try_filled<T: Clone>(n: usize, value: T, what: &str) -> Result<Vec<T>, SphError> {
    let mut v = try_vec(n, what)?;
    v.resize(n, value);
    Ok(v)
}

fn out_of_memory(what: &str, n: usize) -> SphError {
    SphError::OutOfMemory { what: format!("{what} ({n} elements)") }
}

/// Bytes of memory the system reports available (Linux `MemAvailable`), if known.
pub fn available_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Ask the kernel to back a large, freshly reserved vector with transparent huge pages: filling
/// it then takes one page fault per 2 MB instead of per 4 kB. A hint only; errors are ignored.
pub fn advise_huge_pages<T>(v: &mut Vec<T>) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let bytes = v.capacity() * std::mem::size_of::<T>();
        if bytes >= 4 * HUGE {
            let start = v.as_mut_ptr() as usize;
            let aligned = start.next_multiple_of(HUGE);
            let len = (start + bytes - aligned) / HUGE * HUGE;
            // SAFETY: the range lies inside the vector's own allocation; madvise only changes
            // how the kernel backs those pages, never their contents or validity.
            unsafe {
                libc::madvise(aligned as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}
