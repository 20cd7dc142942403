//! The population buffers of the CPU backend: 64-byte (large ones 2 MiB) aligned
//! allocations with transparent huge pages, the padded plane stride, the second
//! buffer's skew, and when the bulk writes with streaming stores.

use super::layout::Layout;
use crate::lattice::{Real, Q};

/// A heap buffer whose first element is 64-byte aligned (for streaming stores).
pub(super) struct AlignedBuf<R> {
    raw: Vec<R>,
    off: usize,
    len: usize,
}

impl<R: Real> AlignedBuf<R> {
    /// `skew` bytes (a multiple of 64) past the alignment boundary.
    pub(super) fn zeros(len: usize, skew: usize) -> Self {
        // large buffers start on a 2 MiB boundary and ask for transparent huge pages
        // (before the first touch, so that the kernel can back them with 2 MiB pages)
        let huge = len * std::mem::size_of::<R>() >= HUGE_MIN_BYTES && want_huge_pages();
        let align = if huge { 2 << 20 } else { 64 };
        let size = std::mem::size_of::<R>();
        let pad = (align + skew) / size;
        let raw = vec![R::from_f64(0.0); len + pad];
        let off = raw.as_ptr().align_offset(align).min(align / size) + skew / size;
        #[cfg(target_os = "linux")]
        if huge {
            // SAFETY: advice on memory we own; failure is harmless
            unsafe {
                libc::madvise(
                    raw.as_ptr().add(off) as *mut libc::c_void,
                    len * std::mem::size_of::<R>(),
                    libc::MADV_HUGEPAGE,
                );
            }
        }
        AlignedBuf { raw, off, len }
    }
    pub(super) fn as_slice(&self) -> &[R] {
        &self.raw[self.off..self.off + self.len]
    }
    pub(super) fn as_mut_slice(&mut self) -> &mut [R] {
        &mut self.raw[self.off..self.off + self.len]
    }
}

/// Copy the canonical populations `canon[i * nodes + n]` of every stored node into
/// `buf[i * stride + s(n)]`.
pub(super) fn scatter<R: Real>(lay: &Layout, stride: usize, canon: &[R], buf: &mut [R]) {
    let nodes = canon.len() / Q;
    for n in (0..nodes).filter(|&n| lay.stored(n)) {
        for i in 0..Q {
            buf[i * stride + lay.at(n)] = canon[i * nodes + n];
        }
    }
}

/// Plane stride of the backend's buffers: nodes rounded up to 16 (every plane starts
/// on a cache line), nudged off multiples of 4 KiB (cache-set aliasing of the planes).
pub(super) fn padded_stride(nodes: usize, size: usize) -> usize {
    let mut s = nodes.div_ceil(16) * 16;
    if (s * size).is_multiple_of(4096) {
        s += 16;
    }
    s
}

/// Whether streaming stores pay off: when the two buffers are far beyond the caches.
/// `CAPFLOW_NT=0|1` overrides.
pub(super) fn want_nontemporal(bytes: usize) -> bool {
    match std::env::var("CAPFLOW_NT").as_deref() {
        Ok("0") => false,
        Ok("1") => true,
        _ => bytes > NT_THRESHOLD_BYTES,
    }
}

/// Offset of the second population buffer past its alignment boundary, bytes.
pub(super) const BUFFER_SKEW: usize = 17 * 64;

/// Buffers from this size on ask for transparent huge pages.
pub(super) const HUGE_MIN_BYTES: usize = 8 << 20;

/// `CAPFLOW_THP=0` turns the huge-page advice off.
pub(super) fn want_huge_pages() -> bool {
    std::env::var("CAPFLOW_THP").as_deref() != Ok("0")
}

/// Working set (both population buffers) above which the bulk uses streaming stores.
pub const NT_THRESHOLD_BYTES: usize = 192 << 20;
