//! Vector types of the explicit-vector bulk kernels (x86_64): `F32x16` and `F64x8`
//! (AVX-512), `F32x8` and `F64x4` (AVX2 + FMA, the in-place kernel). Each
//! operator is one IEEE lane-wise instruction (`mul_add` the fused multiply-add,
//! rounded once like the scalar `f32::mul_add`; nothing contracted or reassociated),
//! so the collision written once over [`Lane`](super::cell::Lane) gives the scalar path's
//! bits in every lane. The methods call
//! `std::arch` intrinsics and are `#[inline(always)]`: they are only sound, and only
//! compile to single instructions, inside the `#[target_feature]` span functions of
//! `stream_collide` and `stream_collide_in_place` that enable the matching instruction set.

use super::cell::Lane;
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Sub};

/// A vector of `LANES` populations with the loads and stores of the span loop.
pub trait Vector<R: crate::lattice::Real>: Lane<R> {
    /// Lanes per vector.
    const LANES: usize;
    /// Unaligned load of `LANES` values.
    ///
    /// # Safety
    /// `p..p + LANES` readable; the instruction set enabled.
    unsafe fn load(p: *const R) -> Self;
    /// Unaligned store.
    ///
    /// # Safety
    /// `p..p + LANES` writable; the instruction set enabled.
    unsafe fn store(self, p: *mut R);
    /// Streaming (non-temporal) store.
    ///
    /// # Safety
    /// As [`Vector::store`], and `p` aligned to the vector's size.
    unsafe fn stream(self, p: *mut R);
    /// Load `2 LANES` interleaved values `x0 y0 x1 y1 ...` as `(x, y)`.
    ///
    /// # Safety
    /// `p..p + 2 LANES` readable; the instruction set enabled.
    unsafe fn load_pairs(p: *const R) -> (Self, Self);
    /// The first `n` values (`n < LANES`), the other lanes zero; nothing past them is
    /// read (a masked load).
    ///
    /// # Safety
    /// `p..p + n` readable; the instruction set enabled.
    unsafe fn load_first(p: *const R, n: usize) -> Self;
    /// Store the first `n` lanes (`n < LANES`); nothing past them is written.
    ///
    /// # Safety
    /// `p..p + n` writable; the instruction set enabled.
    unsafe fn store_first(self, p: *mut R, n: usize);
    /// [`Vector::load_pairs`] of the first `n` pairs (`n < LANES`), the other lanes
    /// zero.
    ///
    /// # Safety
    /// `p..p + 2 n` readable; the instruction set enabled.
    unsafe fn load_pairs_first(p: *const R, n: usize) -> (Self, Self);
}

macro_rules! vector {
    ($name:ident, $raw:ty, $r:ty, $lanes:expr, $add:ident, $sub:ident, $mul:ident,
     $div:ident, $fmadd:ident, $set1:ident, $loadu:ident, $storeu:ident, $stream:ident) => {
        #[derive(Clone, Copy)]
        pub struct $name($raw);
        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                // SAFETY: see the module doc (only inlined into target_feature code)
                $name(unsafe { $add(self.0, o.0) })
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                $name(unsafe { $sub(self.0, o.0) })
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                $name(unsafe { $mul(self.0, o.0) })
            }
        }
        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                $name(unsafe { $div(self.0, o.0) })
            }
        }
        impl Lane<$r> for $name {
            #[inline(always)]
            fn splat(r: $r) -> Self {
                $name(unsafe { $set1(r) })
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                $name(unsafe { $fmadd(self.0, a.0, b.0) })
            }
        }
        // `load_pairs` is each type's own `pairs`, the masked ones its `first`,
        // `store_first` and `pairs_first`
        impl Vector<$r> for $name {
            const LANES: usize = $lanes;
            #[inline(always)]
            unsafe fn load(p: *const $r) -> Self {
                $name($loadu(p as _))
            }
            #[inline(always)]
            unsafe fn store(self, p: *mut $r) {
                $storeu(p as _, self.0)
            }
            #[inline(always)]
            unsafe fn stream(self, p: *mut $r) {
                $stream(p as _, self.0)
            }
            #[inline(always)]
            unsafe fn load_pairs(p: *const $r) -> (Self, Self) {
                Self::pairs(p)
            }
            #[inline(always)]
            unsafe fn load_first(p: *const $r, n: usize) -> Self {
                Self::first(p, n)
            }
            #[inline(always)]
            unsafe fn store_first(self, p: *mut $r, n: usize) {
                self.put_first(p, n)
            }
            #[inline(always)]
            unsafe fn load_pairs_first(p: *const $r, n: usize) -> (Self, Self) {
                Self::pairs_first(p, n)
            }
        }
        const _: () = assert!(std::mem::size_of::<$raw>() == $lanes * std::mem::size_of::<$r>());
    };
}

vector!(
    F32x16,
    __m512,
    f32,
    16,
    _mm512_add_ps,
    _mm512_sub_ps,
    _mm512_mul_ps,
    _mm512_div_ps,
    _mm512_fmadd_ps,
    _mm512_set1_ps,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_stream_ps
);
vector!(
    F64x8,
    __m512d,
    f64,
    8,
    _mm512_add_pd,
    _mm512_sub_pd,
    _mm512_mul_pd,
    _mm512_div_pd,
    _mm512_fmadd_pd,
    _mm512_set1_pd,
    _mm512_loadu_pd,
    _mm512_storeu_pd,
    _mm512_stream_pd
);
/// The mask of the first `n` of 64 lanes (all of them from 64 on).
#[inline(always)]
fn first_bits(n: usize) -> u64 {
    if n >= 64 {
        u64::MAX
    } else {
        (1u64 << n) - 1
    }
}

impl F32x16 {
    /// [`Vector::load_first`].
    ///
    /// # Safety
    /// As [`Vector::load_first`].
    #[inline(always)]
    unsafe fn first(p: *const f32, n: usize) -> Self {
        F32x16(_mm512_maskz_loadu_ps(first_bits(n) as u16, p))
    }

    /// [`Vector::store_first`].
    ///
    /// # Safety
    /// As [`Vector::store_first`].
    #[inline(always)]
    unsafe fn put_first(self, p: *mut f32, n: usize) {
        _mm512_mask_storeu_ps(p, first_bits(n) as u16, self.0)
    }

    /// [`Vector::load_pairs_first`]: the pairs' halves masked, then as [`Self::pairs`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs_first`].
    #[inline(always)]
    unsafe fn pairs_first(p: *const f32, n: usize) -> (Self, Self) {
        let lo = _mm512_maskz_loadu_ps(first_bits(2 * n) as u16, p);
        let hi = _mm512_maskz_loadu_ps((first_bits(2 * n) >> 16) as u16, p.add(16));
        Self::deinterleave(lo, hi)
    }

    /// [`Vector::load_pairs`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs`].
    #[inline(always)]
    unsafe fn pairs(p: *const f32) -> (Self, Self) {
        Self::deinterleave(_mm512_loadu_ps(p), _mm512_loadu_ps(p.add(16)))
    }

    /// `x0 y0 x1 y1 ...` in `lo, hi` as `(x, y)`.
    ///
    /// # Safety
    /// The instruction set enabled.
    #[inline(always)]
    unsafe fn deinterleave(lo: __m512, hi: __m512) -> (Self, Self) {
        let ev = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let od = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
        (
            F32x16(_mm512_permutex2var_ps(lo, ev, hi)),
            F32x16(_mm512_permutex2var_ps(lo, od, hi)),
        )
    }
}

impl F64x8 {
    /// [`Vector::load_first`].
    ///
    /// # Safety
    /// As [`Vector::load_first`].
    #[inline(always)]
    unsafe fn first(p: *const f64, n: usize) -> Self {
        F64x8(_mm512_maskz_loadu_pd(first_bits(n) as u8, p))
    }

    /// [`Vector::store_first`].
    ///
    /// # Safety
    /// As [`Vector::store_first`].
    #[inline(always)]
    unsafe fn put_first(self, p: *mut f64, n: usize) {
        _mm512_mask_storeu_pd(p, first_bits(n) as u8, self.0)
    }

    /// [`Vector::load_pairs_first`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs_first`].
    #[inline(always)]
    unsafe fn pairs_first(p: *const f64, n: usize) -> (Self, Self) {
        let lo = _mm512_maskz_loadu_pd(first_bits(2 * n) as u8, p);
        let hi = _mm512_maskz_loadu_pd((first_bits(2 * n) >> 8) as u8, p.add(8));
        Self::deinterleave(lo, hi)
    }

    /// [`Vector::load_pairs`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs`].
    #[inline(always)]
    unsafe fn pairs(p: *const f64) -> (Self, Self) {
        Self::deinterleave(_mm512_loadu_pd(p), _mm512_loadu_pd(p.add(8)))
    }

    /// `x0 y0 x1 y1 ...` in `lo, hi` as `(x, y)`.
    ///
    /// # Safety
    /// The instruction set enabled.
    #[inline(always)]
    unsafe fn deinterleave(lo: __m512d, hi: __m512d) -> (Self, Self) {
        let ev = _mm512_set_epi64(14, 12, 10, 8, 6, 4, 2, 0);
        let od = _mm512_set_epi64(15, 13, 11, 9, 7, 5, 3, 1);
        (
            F64x8(_mm512_permutex2var_pd(lo, ev, hi)),
            F64x8(_mm512_permutex2var_pd(lo, od, hi)),
        )
    }
}

vector!(
    F32x8,
    __m256,
    f32,
    8,
    _mm256_add_ps,
    _mm256_sub_ps,
    _mm256_mul_ps,
    _mm256_div_ps,
    _mm256_fmadd_ps,
    _mm256_set1_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_stream_ps
);
vector!(
    F64x4,
    __m256d,
    f64,
    4,
    _mm256_add_pd,
    _mm256_sub_pd,
    _mm256_mul_pd,
    _mm256_div_pd,
    _mm256_fmadd_pd,
    _mm256_set1_pd,
    _mm256_loadu_pd,
    _mm256_storeu_pd,
    _mm256_stream_pd
);

impl F32x8 {
    /// The mask of lanes below `n` (none for `n <= 0`, all from 8 on).
    ///
    /// # Safety
    /// AVX2 enabled.
    #[inline(always)]
    unsafe fn mask(n: i32) -> __m256i {
        _mm256_cmpgt_epi32(
            _mm256_set1_epi32(n),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        )
    }

    /// [`Vector::load_first`].
    ///
    /// # Safety
    /// As [`Vector::load_first`].
    #[inline(always)]
    unsafe fn first(p: *const f32, n: usize) -> Self {
        F32x8(_mm256_maskload_ps(p, Self::mask(n as i32)))
    }

    /// [`Vector::store_first`].
    ///
    /// # Safety
    /// As [`Vector::store_first`].
    #[inline(always)]
    unsafe fn put_first(self, p: *mut f32, n: usize) {
        _mm256_maskstore_ps(p, Self::mask(n as i32), self.0)
    }

    /// [`Vector::load_pairs_first`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs_first`].
    #[inline(always)]
    unsafe fn pairs_first(p: *const f32, n: usize) -> (Self, Self) {
        let m = 2 * n as i32;
        let lo = _mm256_maskload_ps(p, Self::mask(m));
        let hi = _mm256_maskload_ps(p.add(8), Self::mask(m - 8));
        Self::deinterleave(lo, hi)
    }

    /// [`Vector::load_pairs`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs`].
    #[inline(always)]
    unsafe fn pairs(p: *const f32) -> (Self, Self) {
        Self::deinterleave(_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)))
    }

    /// `x0 y0 x1 y1 ...` in `lo, hi` as `(x, y)`.
    ///
    /// # Safety
    /// AVX2 enabled.
    #[inline(always)]
    unsafe fn deinterleave(lo: __m256, hi: __m256) -> (Self, Self) {
        // per 128-bit half: x0 x1 x4 x5 | x2 x3 x6 x7, then the middle quarters swapped
        let ev = _mm256_shuffle_ps::<0b10_00_10_00>(lo, hi);
        let od = _mm256_shuffle_ps::<0b11_01_11_01>(lo, hi);
        let order = |v: __m256| {
            _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(v)))
        };
        (F32x8(order(ev)), F32x8(order(od)))
    }
}

impl F64x4 {
    /// The mask of lanes below `n` (none for `n <= 0`, all from 4 on).
    ///
    /// # Safety
    /// AVX2 enabled.
    #[inline(always)]
    unsafe fn mask(n: i64) -> __m256i {
        _mm256_cmpgt_epi64(_mm256_set1_epi64x(n), _mm256_setr_epi64x(0, 1, 2, 3))
    }

    /// [`Vector::load_first`].
    ///
    /// # Safety
    /// As [`Vector::load_first`].
    #[inline(always)]
    unsafe fn first(p: *const f64, n: usize) -> Self {
        F64x4(_mm256_maskload_pd(p, Self::mask(n as i64)))
    }

    /// [`Vector::store_first`].
    ///
    /// # Safety
    /// As [`Vector::store_first`].
    #[inline(always)]
    unsafe fn put_first(self, p: *mut f64, n: usize) {
        _mm256_maskstore_pd(p, Self::mask(n as i64), self.0)
    }

    /// [`Vector::load_pairs_first`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs_first`].
    #[inline(always)]
    unsafe fn pairs_first(p: *const f64, n: usize) -> (Self, Self) {
        let m = 2 * n as i64;
        let lo = _mm256_maskload_pd(p, Self::mask(m));
        let hi = _mm256_maskload_pd(p.add(4), Self::mask(m - 4));
        Self::deinterleave(lo, hi)
    }

    /// [`Vector::load_pairs`].
    ///
    /// # Safety
    /// As [`Vector::load_pairs`].
    #[inline(always)]
    unsafe fn pairs(p: *const f64) -> (Self, Self) {
        Self::deinterleave(_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4)))
    }

    /// `x0 y0 x1 y1 ...` in `lo, hi` as `(x, y)`.
    ///
    /// # Safety
    /// AVX2 enabled.
    #[inline(always)]
    unsafe fn deinterleave(lo: __m256d, hi: __m256d) -> (Self, Self) {
        // x0 x2 | x1 x3 (and the y), then the middle quarters swapped
        (
            F64x4(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_unpacklo_pd(
                lo, hi,
            ))),
            F64x4(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_unpackhi_pd(
                lo, hi,
            ))),
        )
    }
}
