//! `common`: what every CPU kernel shares, the CPU side of `shaders/common.wgsl`: the
//! instruction set the kernels run ([`Isa`], picked once per backend, as the GPU's
//! pipeline constants pick its collision) and the precisions they run in
//! ([`CpuReal`]: f32 and f64, each with its vector types), so that every kernel is
//! chosen by a `match` on the instruction set, generic over the precision; and how
//! the populations are stored ([`Storage`]).

pub use crate::lattice::cell::{MODE_FIELD, MODE_NONE, MODE_UNIFORM};
use crate::lattice::Real;

/// How the populations are stored and stepped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Storage {
    /// One buffer, every node reading and writing only its own nine locations
    /// (`in_place.rs`; BGK on a plan that allows it, else two buffers).
    InPlace,
    /// Two buffers, read one and write the other (`two_buffers.rs`).
    TwoBuffers,
}

/// Instruction set the CPU kernels run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Isa {
    /// Baseline (SSE2 on x86_64).
    Generic,
    /// AVX2 + FMA.
    Avx2,
    /// AVX-512F.
    Avx512,
}

impl Isa {
    /// The best the running CPU supports. `CAPFLOW_ISA=generic|avx2|avx512` caps it
    /// (for benchmarks and to rule the SIMD path out when chasing a bug).
    pub fn detect() -> Isa {
        let cap = std::env::var("CAPFLOW_ISA").unwrap_or_default();
        #[cfg(target_arch = "x86_64")]
        {
            if cap != "generic"
                && cap != "avx2"
                && std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512vl")
                && std::is_x86_feature_detected!("fma")
            {
                return Isa::Avx512;
            }
            if cap != "generic"
                && std::is_x86_feature_detected!("avx2")
                && std::is_x86_feature_detected!("fma")
            {
                return Isa::Avx2;
            }
        }
        let _ = cap;
        Isa::Generic
    }
}

/// A precision of the CPU backend (f32 or f64): its explicit vector types per
/// instruction set (`super::simd`) and the few operations whose vector form depends
/// on the element type.
pub trait CpuReal: Real {
    /// 512-bit vector (AVX-512).
    #[cfg(target_arch = "x86_64")]
    type Avx512: super::simd::Vector<Self>;
    /// 256-bit vector (AVX2 + FMA).
    #[cfg(target_arch = "x86_64")]
    type Avx2: super::simd::Vector<Self>;
    /// `c += R(w_k F)` on a row's four cells `[x, y]` of the spread, as vectors
    /// (`super::spread`).
    ///
    /// # Safety
    /// AVX2 enabled (only inlined into code compiled for it).
    #[cfg(target_arch = "x86_64")]
    unsafe fn add_row_avx2(row: &mut [[Self; 2]; 4], w: &[f64; 4], f: &[f64; 2]);
}

impl CpuReal for f32 {
    #[cfg(target_arch = "x86_64")]
    type Avx512 = super::simd::F32x16;
    #[cfg(target_arch = "x86_64")]
    type Avx2 = super::simd::F32x8;
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn add_row_avx2(row: &mut [[f32; 2]; 4], w: &[f64; 4], f: &[f64; 2]) {
        super::spread::add_row_f32_avx2(row, w, f)
    }
}

impl CpuReal for f64 {
    #[cfg(target_arch = "x86_64")]
    type Avx512 = super::simd::F64x8;
    #[cfg(target_arch = "x86_64")]
    type Avx2 = super::simd::F64x4;
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn add_row_avx2(row: &mut [[f64; 2]; 4], w: &[f64; 4], f: &[f64; 2]) {
        super::spread::add_row_f64_avx2(row, w, f)
    }
}

/// The force acting on a node: uniform body force plus an optional per-node field
/// `field[2 n + c]`.
#[derive(Debug, Clone, Copy)]
pub struct Forcing<'a, R> {
    /// Uniform body force.
    pub body: [R; 2],
    /// Per-node force (markers), if any.
    pub field: Option<&'a [R]>,
}

impl<R: Real> Forcing<'_, R> {
    /// Total force at node `n`.
    #[inline(always)]
    pub fn at(&self, n: usize) -> [R; 2] {
        match self.field {
            Some(f) => [self.body[0] + f[2 * n], self.body[1] + f[2 * n + 1]],
            None => self.body,
        }
    }
}

/// The function of a kernel family `$f::<R, MODE>` for the forcing mode `$mode`, as
/// a pointer of type `$ty<R>`.
macro_rules! by_mode {
    ($ty:ident, $f:ident, $mode:expr) => {
        match $mode {
            MODE_NONE => $f::<R, MODE_NONE> as $ty<R>,
            MODE_UNIFORM => $f::<R, MODE_UNIFORM>,
            _ => $f::<R, MODE_FIELD>,
        }
    };
}
pub(super) use by_mode;
