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

/// `n` zeros, or `OutOfMemory` naming `what`: from the allocator's zeroed memory, which for
/// large sizes is fresh pages the system zeroes when first touched. The zeroing then happens
/// where the values are first written (in parallel, by a loop that can be interrupted),
/// instead of in one serial pass here: 0.4 s for 480 MB on a 2-core virtual machine.
pub fn try_zeros(n: usize, what: &str) -> Result<Vec<f64>, SphError> {
    if n == 0 {
        return Ok(Vec::new());
    }
    let layout = std::alloc::Layout::array::<f64>(n).map_err(|_| out_of_memory(what, n))?;
    // SAFETY: the layout's size is not zero (n > 0).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<f64>();
    if ptr.is_null() {
        return Err(out_of_memory(what, n));
    }
    // SAFETY: `ptr` comes from the global allocator with the layout of n f64s (which is what
    // Vec frees with), and all its bytes are zero: n valid values 0.0.
    Ok(unsafe { Vec::from_raw_parts(ptr, n, n) })
}

fn out_of_memory(what: &str, n: usize) -> SphError {
    SphError::OutOfMemory { what: format!("{what} ({n} elements)") }
}

/// Bytes of memory this process can still use, if known (Linux): the least of what the system
/// reports available (`MemAvailable`), what the process's memory cgroup leaves (v2 `memory.max`
/// less `memory.current`, or v1 `memory.limit_in_bytes` less `memory.usage_in_bytes`) and what
/// its address-space limit (`ulimit -v`) leaves beyond its current size.
pub fn available_memory() -> Option<u128> {
    [system_available(), cgroup_available(), address_space_available()].into_iter().flatten().min()
}

fn read_number(path: &str) -> Option<u128> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// A `/proc/...` file's `key:` line value, in kB, as bytes.
fn kilobytes(path: &str, key: &str) -> Option<u128> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn system_available() -> Option<u128> {
    kilobytes("/proc/meminfo", "MemAvailable:")
}

fn cgroup_available() -> Option<u128> {
    // v2 (a limit of "max" does not parse: no limit), then v1 (an unlimited group reports ~2^63)
    let limited = |limit: u128, used: u128| (limit < 1u128 << 60).then(|| limit.saturating_sub(used));
    if let (Some(limit), Some(used)) =
        (read_number("/sys/fs/cgroup/memory.max"), read_number("/sys/fs/cgroup/memory.current"))
    {
        return limited(limit, used);
    }
    let v1 = "/sys/fs/cgroup/memory/memory";
    limited(read_number(&format!("{v1}.limit_in_bytes"))?, read_number(&format!("{v1}.usage_in_bytes"))?)
}

/// Bytes of address space the process's limit (`ulimit -v`) leaves beyond its current size; `None`
/// without a limit.
pub fn address_space_available() -> Option<u128> {
    #[cfg(target_os = "linux")]
    {
        let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
        // SAFETY: getrlimit only writes the struct it is given, which lives on this stack.
        if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut limit) } != 0 || limit.rlim_cur == libc::RLIM_INFINITY {
            return None;
        }
        let size = kilobytes("/proc/self/status", "VmSize:")?;
        Some((limit.rlim_cur as u128).saturating_sub(size))
    }
    #[cfg(not(target_os = "linux"))]
    None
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
