//! The ways of moving one update's bytes that the bench's roof is the best of
//! ([`Roof`]): library copies and fills, the same with explicit vector loads and
//! stores of the widest instruction set the CPU has (AVX-512 or AVX2 on x86_64), and
//! a stream-only pass with the bulk kernel's own access pattern (nine planes read at
//! their pull offsets, nine written, no arithmetic), and a read-modify-write in place
//! over one buffer (the in-place step's working set: half the others', every store to
//! a line just loaded), plain, with explicit vectors, and over nine planes at the pull
//! offsets (the in-place step's own pattern: nine streams, which the hardware
//! prefetchers serve faster than one). A kernel that moves its bytes
//! faster than all of them shows that a way is missing, and the bench says so.

use serde::Serialize;
use std::time::Instant;

/// One cache line of a roof buffer (64-byte aligned: aligned vector and streaming
/// stores).
#[derive(Clone, Copy)]
#[repr(C, align(64))]
pub(super) struct Line([u64; 8]);

/// The ways, in the order of [`ways_bandwidth`]'s result.
pub const WAYS: [&str; 10] = [
    "copy",
    "read + fill",
    "streaming copy",
    "vector copy",
    "vector read + fill",
    "vector streaming copy",
    "stream only",
    "in place",
    "vector in place",
    "planes in place",
];

/// Vector width of the explicit ways on this CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
// off x86_64 only `None` is ever built
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum Width {
    /// No explicit vectors: the explicit ways fall back to 64-byte `copy_nonoverlapping`.
    None,
    /// 256-bit AVX2.
    Avx2,
    /// 512-bit AVX-512F.
    Avx512,
}

fn width() -> Width {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            return Width::Avx512;
        }
        if std::is_x86_feature_detected!("avx2") {
            return Width::Avx2;
        }
    }
    Width::None
}

/// The name of the instruction set the explicit ways use.
pub fn vector_isa() -> &'static str {
    match width() {
        Width::Avx512 => "avx512",
        Width::Avx2 => "avx2",
        Width::None => "none",
    }
}

/// Bandwidths of the ways for one precision, GB/s (bytes read + written per second).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Roof {
    /// "f32" or "f64": whose lattice size the working set has.
    pub precision: String,
    /// Working set, bytes (both population buffers of that precision).
    pub bytes: usize,
    /// Instruction set of the explicit vector ways ("avx512", "avx2" or "none").
    pub vector_isa: String,
    /// Per way of [`WAYS`] (same order) the largest sample, GB/s.
    pub ways_gbs: Vec<f64>,
    /// The largest of them: the roof.
    pub best_gbs: f64,
    /// Which way that is.
    pub best: String,
}

/// Line `k` (of `lines`) of plane `i` of a stream-only buffer: 9 planes of
/// `lines / 9` lines.
struct Planes {
    /// Bytes per plane (a multiple of 64).
    plane: usize,
    /// Pull offset of each direction, bytes (source = node - offset).
    off: [isize; 9],
    /// First and one-past-last byte position inside a plane that every direction
    /// can pull from.
    lo: usize,
    hi: usize,
}

impl Planes {
    fn new(lines: usize, nx: usize, elem: usize) -> Planes {
        let plane = (lines / 9) * 64;
        let o = crate::backend::cpu::stream::offsets(nx);
        let off = o.map(|v| v as isize * elem as isize);
        let margin = ((nx + 1) * elem).div_ceil(64) * 64;
        Planes {
            plane,
            off,
            lo: margin,
            hi: plane.saturating_sub(margin).max(margin),
        }
    }
    /// Bytes one pass reads and writes.
    fn bytes(&self) -> usize {
        2 * 9 * (self.hi - self.lo)
    }
}

/// A pass of way `way` from `a` to `b`; `k` varies the fill value, `sink` keeps
/// the read-only sum alive.
fn run_way(way: usize, w: Width, a: &[Line], b: &mut [Line], p: &Planes, k: u64, sink: &mut u64) {
    // without explicit vectors the vector ways are the library ones
    let way = if w == Width::None && (3..6).contains(&way) {
        way - 3
    } else if w == Width::None && way == 8 {
        7
    } else if w == Width::None && way == 9 {
        10
    } else {
        way
    };
    match way {
        0 => b.copy_from_slice(a),
        10 => {
            // nine planes in place, 64 bytes at a time (no explicit vectors)
            let d = b.as_mut_ptr() as *mut u8;
            let mut pos = p.lo;
            while pos < p.hi {
                for i in 0..9 {
                    // SAFETY: the positions stay inside the planes (see `Planes`)
                    unsafe {
                        let q = d.offset((i * p.plane + pos) as isize - p.off[i]) as *mut u64;
                        for j in 0..8 {
                            *q.add(j) = (*q.add(j)).wrapping_add(k | 1);
                        }
                    }
                }
                pos += 64;
            }
        }
        7 => {
            // SAFETY: `Line` is `repr(C)` over `[u64; 8]`.
            let v =
                unsafe { std::slice::from_raw_parts_mut(b.as_mut_ptr() as *mut u64, 8 * b.len()) };
            for x in v.iter_mut() {
                *x = x.wrapping_add(k | 1);
            }
        }
        1 => {
            // SAFETY: `Line` is `repr(C)` over `[u64; 8]`.
            let v = unsafe { std::slice::from_raw_parts(a.as_ptr() as *const u64, 8 * a.len()) };
            let mut acc = [0u64; 8];
            for c in v.chunks_exact(8) {
                for (x, y) in acc.iter_mut().zip(c) {
                    *x = x.wrapping_add(*y);
                }
            }
            *sink = sink.wrapping_add(acc.iter().sum::<u64>());
            b.fill(Line([k | 1; 8]));
        }
        2 => nt_copy(b, a),
        _ => {
            // `n` feeds only the x86_64 ways
            #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
            let (s, d, n) = (a.as_ptr() as *const u8, b.as_mut_ptr() as *mut u8, a.len());
            // SAFETY: a and b hold n lines each, 64-byte aligned; the instruction set
            // is the one detected; the stream-only positions stay inside the planes
            unsafe {
                match (w, way) {
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx512, 3) => x86::copy_512(d, s, n),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx512, 4) => *sink = sink.wrapping_add(x86::read_fill_512(d, s, n, k)),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx512, 5) => x86::stream_512(d, s, n),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx512, 8) => x86::in_place_512(d, n, k),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx512, 9) => x86::planes_in_place_512(d, p, k),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx2, 9) => x86::planes_in_place_256(d, p, k),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx2, 8) => x86::in_place_256(d, n, k),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx512, _) => x86::pull_512(d, s, p),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx2, 3) => x86::copy_256(d, s, n),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx2, 4) => *sink = sink.wrapping_add(x86::read_fill_256(d, s, n, k)),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx2, 5) => x86::stream_256(d, s, n),
                    #[cfg(target_arch = "x86_64")]
                    (Width::Avx2, _) => x86::pull_256(d, s, p),
                    _ => pull_generic(d, s, p),
                }
            }
        }
    }
}

/// The stream-only pass without explicit vectors: 64 bytes per plane at a time.
///
/// # Safety
/// `d` and `s` hold 9 planes of `p.plane` bytes.
unsafe fn pull_generic(d: *mut u8, s: *const u8, p: &Planes) {
    let mut pos = p.lo;
    while pos < p.hi {
        for i in 0..9 {
            let at = i * p.plane + pos;
            std::ptr::copy_nonoverlapping(s.offset(at as isize - p.off[i]), d.add(at), 64);
        }
        pos += 64;
    }
}

/// `n` lines `f(0)..f(n - 1)`, on transparent huge pages where the system gives them on
/// request (as the backend's population buffers: the roof compares like with like).
fn lines(n: usize, f: impl Fn(u64) -> Line) -> Vec<Line> {
    let mut v: Vec<Line> = Vec::with_capacity(n);
    #[cfg(target_os = "linux")]
    if n * 64 >= (8 << 20) {
        // SAFETY: advice on memory we own, before its first touch; failure is harmless
        unsafe {
            libc::madvise(
                v.as_mut_ptr() as *mut libc::c_void,
                n * 64,
                libc::MADV_HUGEPAGE,
            );
        }
    }
    v.extend((0..n as u64).map(f));
    v
}

/// Copy `src` to `dst` with streaming stores (plain copy off x86_64).
fn nt_copy(dst: &mut [Line], src: &[Line]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        for (d, s) in dst.iter_mut().zip(src) {
            // SAFETY: SSE2 is part of x86_64; `Line` is 64-byte aligned.
            unsafe {
                let dp = d.0.as_mut_ptr() as *mut __m128i;
                let sp = s.0.as_ptr() as *const __m128i;
                for k in 0..4 {
                    _mm_stream_si128(dp.add(k), _mm_load_si128(sp.add(k)));
                }
            }
        }
        // SAFETY: no preconditions.
        unsafe { _mm_sfence() };
    }
    #[cfg(not(target_arch = "x86_64"))]
    dst.copy_from_slice(src);
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The explicit vector ways. Safety of each: `d` and `s` hold `n` 64-byte aligned
    //! lines (or the 9 planes of `p`), the instruction set enabled is present.
    use super::Planes;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn copy_512(d: *mut u8, s: *const u8, n: usize) {
        for k in 0..n {
            let v = _mm512_load_si512(s.add(64 * k) as *const __m512i);
            _mm512_store_si512(d.add(64 * k) as *mut __m512i, v);
        }
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn stream_512(d: *mut u8, s: *const u8, n: usize) {
        for k in 0..n {
            let v = _mm512_load_si512(s.add(64 * k) as *const __m512i);
            _mm512_stream_si512(d.add(64 * k) as *mut __m512i, v);
        }
        _mm_sfence();
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn read_fill_512(d: *mut u8, s: *const u8, n: usize, k: u64) -> u64 {
        // four accumulators: the adds are not the limit
        let mut acc = [_mm512_setzero_si512(); 4];
        let mut j = 0;
        while j + 4 <= n {
            for (q, a) in acc.iter_mut().enumerate() {
                let v = _mm512_load_si512(s.add(64 * (j + q)) as *const __m512i);
                *a = _mm512_add_epi64(*a, v);
            }
            j += 4;
        }
        for q in j..n {
            acc[0] = _mm512_add_epi64(acc[0], _mm512_load_si512(s.add(64 * q) as *const __m512i));
        }
        let sum = _mm512_add_epi64(
            _mm512_add_epi64(acc[0], acc[1]),
            _mm512_add_epi64(acc[2], acc[3]),
        );
        let fill = _mm512_set1_epi64((k | 1) as i64);
        for q in 0..n {
            _mm512_store_si512(d.add(64 * q) as *mut __m512i, fill);
        }
        _mm512_reduce_add_epi64(sum) as u64
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn pull_512(d: *mut u8, s: *const u8, p: &Planes) {
        let (src, dst): ([*const u8; 9], [*mut u8; 9]) = (
            std::array::from_fn(|i| s.offset((i * p.plane) as isize - p.off[i])),
            std::array::from_fn(|i| d.add(i * p.plane)),
        );
        let mut pos = p.lo;
        while pos < p.hi {
            for i in 0..9 {
                let v = _mm512_loadu_si512(src[i].add(pos) as *const __m512i);
                _mm512_store_si512(dst[i].add(pos) as *mut __m512i, v);
            }
            pos += 64;
        }
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn in_place_512(d: *mut u8, n: usize, k: u64) {
        let add = _mm512_set1_epi64((k | 1) as i64);
        for q in 0..n {
            let p = d.add(64 * q) as *mut __m512i;
            _mm512_store_si512(p, _mm512_add_epi64(_mm512_load_si512(p), add));
        }
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn planes_in_place_512(d: *mut u8, p: &Planes, k: u64) {
        let add = _mm512_set1_epi64((k | 1) as i64);
        let at: [*mut u8; 9] = std::array::from_fn(|i| d.offset((i * p.plane) as isize - p.off[i]));
        let mut pos = p.lo;
        while pos < p.hi {
            for a in at {
                let q = a.add(pos) as *mut __m512i;
                _mm512_storeu_si512(q, _mm512_add_epi64(_mm512_loadu_si512(q), add));
            }
            pos += 64;
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn planes_in_place_256(d: *mut u8, p: &Planes, k: u64) {
        let add = _mm256_set1_epi64x((k | 1) as i64);
        let at: [*mut u8; 9] = std::array::from_fn(|i| d.offset((i * p.plane) as isize - p.off[i]));
        let mut pos = p.lo;
        while pos < p.hi {
            for a in at {
                for h in [0, 32] {
                    let q = a.add(pos + h) as *mut __m256i;
                    _mm256_storeu_si256(q, _mm256_add_epi64(_mm256_loadu_si256(q), add));
                }
            }
            pos += 64;
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn in_place_256(d: *mut u8, n: usize, k: u64) {
        let add = _mm256_set1_epi64x((k | 1) as i64);
        for q in 0..2 * n {
            let p = d.add(32 * q) as *mut __m256i;
            _mm256_store_si256(p, _mm256_add_epi64(_mm256_load_si256(p), add));
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn copy_256(d: *mut u8, s: *const u8, n: usize) {
        for k in 0..2 * n {
            let v = _mm256_load_si256(s.add(32 * k) as *const __m256i);
            _mm256_store_si256(d.add(32 * k) as *mut __m256i, v);
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn stream_256(d: *mut u8, s: *const u8, n: usize) {
        for k in 0..2 * n {
            let v = _mm256_load_si256(s.add(32 * k) as *const __m256i);
            _mm256_stream_si256(d.add(32 * k) as *mut __m256i, v);
        }
        _mm_sfence();
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn read_fill_256(d: *mut u8, s: *const u8, n: usize, k: u64) -> u64 {
        let mut acc = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j + 4 <= 2 * n {
            for (q, a) in acc.iter_mut().enumerate() {
                let v = _mm256_load_si256(s.add(32 * (j + q)) as *const __m256i);
                *a = _mm256_add_epi64(*a, v);
            }
            j += 4;
        }
        for q in j..2 * n {
            acc[0] = _mm256_add_epi64(acc[0], _mm256_load_si256(s.add(32 * q) as *const __m256i));
        }
        let sum = _mm256_add_epi64(
            _mm256_add_epi64(acc[0], acc[1]),
            _mm256_add_epi64(acc[2], acc[3]),
        );
        let fill = _mm256_set1_epi64x((k | 1) as i64);
        for q in 0..2 * n {
            _mm256_store_si256(d.add(32 * q) as *mut __m256i, fill);
        }
        let mut out = [0u64; 4];
        _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, sum);
        out.iter().fold(0u64, |x, y| x.wrapping_add(*y))
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pull_256(d: *mut u8, s: *const u8, p: &Planes) {
        let (src, dst): ([*const u8; 9], [*mut u8; 9]) = (
            std::array::from_fn(|i| s.offset((i * p.plane) as isize - p.off[i])),
            std::array::from_fn(|i| d.add(i * p.plane)),
        );
        let mut pos = p.lo;
        while pos < p.hi {
            for i in 0..9 {
                for h in [0, 32] {
                    let v = _mm256_loadu_si256(src[i].add(pos + h) as *const __m256i);
                    _mm256_store_si256(dst[i].add(pos + h) as *mut __m256i, v);
                }
            }
            pos += 64;
        }
    }
}

/// GB/s (read + written) of each of [`WAYS`] on `threads` threads, each moving its
/// own `bytes_per_thread` (half read, half written; the stream-only pass as nine
/// planes of `elem`-byte populations of a lattice `nx` wide); `reps` samples of each
/// way, interleaved, about 20 ms per sample; medians. Each worker times its own part
/// (a main thread descheduled between two barriers would see a sample as too
/// short); a sample takes the slowest worker's time.
pub fn ways_bandwidth(
    threads: usize,
    bytes_per_thread: usize,
    elem: usize,
    nx: usize,
    reps: usize,
) -> Vec<f64> {
    let n = (bytes_per_thread / 128).max(1);
    let iters = ((20usize << 20) / (n * 128 * threads)).clamp(1, 10_000);
    // a pass of an in-place way moves one buffer's bytes: several make a sample
    let passes = |way: usize| if way >= 7 { iters.max(4) } else { iters };
    let reps = reps.max(1);
    let planes = Planes::new(n, nx, elem);
    let w = width();
    let start = std::sync::Barrier::new(threads);
    let nw = WAYS.len();
    let times: Vec<Vec<Vec<f64>>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads)
            .map(|t| {
                let (start, planes) = (&start, &planes);
                s.spawn(move || {
                    let a = lines(n, |i| Line([i ^ t as u64; 8]));
                    let mut b = lines(n, |i| Line([i ^ t as u64; 8]));
                    let mut sink = 0u64;
                    let mut out = Vec::with_capacity(reps);
                    for _ in 0..reps {
                        let mut row = vec![0.0; nw];
                        for (way, r) in row.iter_mut().enumerate() {
                            start.wait();
                            let t0 = Instant::now();
                            for k in 0..passes(way) {
                                run_way(way, w, &a, &mut b, planes, k as u64, &mut sink);
                                std::hint::black_box(&mut b);
                            }
                            *r = t0.elapsed().as_secs_f64();
                        }
                        out.push(row);
                    }
                    std::hint::black_box(sink);
                    out
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("roof worker"))
            .collect()
    });
    (0..nw)
        .map(|way| {
            // the plane ways move the bytes inside the planes' pull margins
            let bytes = if WAYS[way] == "stream only" || WAYS[way] == "planes in place" {
                (threads * planes.bytes() * passes(way)) as f64
            } else {
                (2 * threads * n * 64 * passes(way)) as f64
            };
            let mut v: Vec<f64> = (0..reps)
                .map(|rep| {
                    let slowest = times.iter().map(|t| t[rep][way]).fold(0.0, f64::max);
                    bytes / slowest / 1e9
                })
                .collect();
            v.sort_by(|a, b| a.partial_cmp(b).unwrap());
            v[v.len() / 2]
        })
        .collect()
}

/// The roof of `precision` from samples of [`ways_bandwidth`]: per way the largest
/// sample (a roof bounds what the machine gave at its best moment in the run; a
/// median lets a kernel repetition in a quiet moment pass it), then the best way.
pub fn roof_of(precision: &str, bytes: usize, samples: &[Vec<f64>]) -> Roof {
    let ways_gbs: Vec<f64> = (0..WAYS.len())
        .map(|k| samples.iter().map(|s| s[k]).fold(0.0, f64::max))
        .collect();
    let (bi, best) =
        ways_gbs.iter().enumerate().fold(
            (0, 0.0),
            |acc, (i, v)| if *v > acc.1 { (i, *v) } else { acc },
        );
    Roof {
        precision: precision.into(),
        bytes,
        vector_isa: vector_isa().into(),
        ways_gbs,
        best_gbs: best,
        best: WAYS[bi].into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every way writes what it should: the copies the source, the fills the fill
    /// value, the stream-only pass each plane's pulled source.
    #[test]
    fn ways_move_the_bytes() {
        let (n, nx, elem) = (9 * 40, 5, 4);
        let a: Vec<Line> = (0..n as u64)
            .map(|i| Line(std::array::from_fn(|j| 8 * i + j as u64)))
            .collect();
        let planes = Planes::new(n, nx, elem);
        for w in [Width::None, width()] {
            for (way, name) in WAYS.iter().enumerate() {
                let mut b = vec![Line([0; 8]); n];
                let mut sink = 0;
                run_way(way, w, &a, &mut b, &planes, 6, &mut sink);
                let (sa, sb) = (a.as_ptr() as *const u8, b.as_ptr() as *const u8);
                // SAFETY: n lines each
                let (sa, sb) = unsafe {
                    (
                        std::slice::from_raw_parts(sa, 64 * n),
                        std::slice::from_raw_parts(sb, 64 * n),
                    )
                };
                match *name {
                    "read + fill" | "vector read + fill" => {
                        assert!(b.iter().all(|l| l.0 == [7; 8]), "{w:?} {}", *name);
                        assert_eq!(sink, (0..8 * n as u64).sum::<u64>(), "{w:?} {}", *name);
                    }
                    "planes in place" => {
                        // b held zeros: each pulled word is now k | 1, the rest zero
                        let got =
                            unsafe { std::slice::from_raw_parts(b.as_ptr() as *const u8, 64 * n) };
                        let mut want = vec![0u8; 64 * n];
                        for i in 0..9 {
                            for pos in (planes.lo..planes.hi).step_by(8) {
                                let at = (i * planes.plane + pos) as isize - planes.off[i];
                                want[at as usize..at as usize + 8]
                                    .copy_from_slice(&7u64.to_ne_bytes());
                            }
                        }
                        assert!(got == want.as_slice(), "{w:?} {}", *name);
                        let _ = sb;
                    }
                    "in place" | "vector in place" => {
                        // b held zeros: each word is now k | 1
                        assert!(b.iter().all(|l| l.0 == [7; 8]), "{w:?} {}", *name);
                    }
                    "stream only" => {
                        for i in 0..9 {
                            for pos in planes.lo..planes.hi {
                                let at = i * planes.plane + pos;
                                let from = (at as isize - planes.off[i]) as usize;
                                assert_eq!(sb[at], sa[from], "{w:?} plane {i} byte {pos}");
                            }
                        }
                    }
                    _ => assert!(sa == sb, "{w:?} {}", *name),
                }
            }
        }
    }
}
