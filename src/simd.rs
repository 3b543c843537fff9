//! Runtime dispatch to wider vector instructions for the hot candidate loops.
//!
//! The wheel is built for the x86-64 baseline (SSE2: two doubles per instruction). Where the
//! CPU has AVX2, [`with_best`] runs a closure compiled with AVX2 enabled, so the loops the
//! closure inlines use four doubles per instruction. Results are bit-identical either way:
//! Rust never contracts `a * b + c` into a fused multiply-add, and every lane rounds as the
//! scalar code does.

/// Run `f`, compiled for AVX2 when this CPU supports it (checked once, then cached by std).
#[inline(always)]
pub(crate) fn with_best<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn run_avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        if avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { run_avx2(f) };
        }
    }
    f()
}

/// Whether this CPU has AVX2 (checked once, then cached by std), unless a test forces the
/// baseline path.
#[inline(always)]
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2") && !forced_baseline();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Tests force the baseline path to check it gives the same results (it is the path of CPUs
/// without AVX2). Process-wide; harmless to concurrent tests since both paths agree.
#[cfg(test)]
pub(crate) static FORCE_BASELINE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[inline(always)]
fn forced_baseline() -> bool {
    #[cfg(test)]
    return FORCE_BASELINE.load(std::sync::atomic::Ordering::Relaxed);
    #[cfg(not(test))]
    false
}
