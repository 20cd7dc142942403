//! A software prefetch: ask the cache for the line holding an element ahead of its
//! use.
//!
//! Between two coupled steps the fluid sweep moves the whole lattice through each
//! core's caches, so the membrane work finds its scattered data (the populations at
//! the stencil nodes, the force fields, the dense scratch of the half-force change)
//! evicted. Loops that walk such data by index would otherwise wait on one line at a
//! time; they ask for the lines of entries a fixed distance ahead. A prefetch
//! changes no value, so the results keep their bits. Measured on a 2-core Zen 5, it
//! takes 3-8% off the side job's time (BENCHMARKS.md, 2026-12-21).

/// Entries ahead of the one in use at which the scattered loops prefetch: far enough
/// to cover a load from the last-level cache, near enough that the lines are still
/// there when used.
pub(crate) const AHEAD: usize = 32;

/// Prefetch the line of `slice[i]` (wrapping: any index is allowed, a prefetch never
/// faults and reads nothing).
#[inline(always)]
pub(crate) fn at<T>(slice: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint; it reads nothing and never faults, whatever the
    // address (SSE is part of x86_64)
    #[allow(unused_unsafe)]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            slice.as_ptr().wrapping_add(i) as *const i8,
        )
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (slice, i);
}

/// Prefetch `data[index[k + AHEAD]]`, if there is such an entry: for a loop over the
/// entries `k` of an index list into a large array.
#[inline(always)]
pub(crate) fn ahead<T>(index: &[u32], k: usize, data: &[T]) {
    if let Some(&n) = index.get(k + AHEAD) {
        at(data, n as usize);
    }
}
