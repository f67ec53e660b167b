//! The instruction set of the hot loops, chosen when they run: the library is built for the
//! baseline x86-64 (SSE2), so that it loads on any 64-bit x86 host, and the pressure solver's
//! loops (and the deformation's spectral product and Anderson step) run compiled for AVX2
//! where the processor has it ([`with_best!`]).
//!
//! The two builds compute the same numbers to the last bit: the loops' arithmetic is written
//! out in a fixed order (sums in explicit lanes), the compiler does not reassociate floating
//! point, and AVX2 (without FMA) only widens the vectors of element-wise operations.
//!
//! A dispatched function `f` keeps its signature and its documentation and runs
//! `with_best!(f_body(..))`; the loop itself is `f_body`, `#[inline(always)]`, and so are the
//! helpers it reaches (a helper that is not inlined runs compiled for the baseline).

use std::sync::atomic::{AtomicBool, Ordering};

static BASELINE_ONLY: AtomicBool = AtomicBool::new(false);

/// Runs the hot loops compiled for the baseline even where the processor has AVX2 (`true`),
/// or lets them choose again (`false`): for benchmarks that compare both in one process.
pub fn baseline_only(on: bool) {
    BASELINE_ONLY.store(on, Ordering::Relaxed);
}

/// Whether the hot loops run compiled for AVX2: the processor has it (checked once, then
/// read from a cache) and [`baseline_only`] is off.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2() -> bool {
    !BASELINE_ONLY.load(Ordering::Relaxed) && std::arch::is_x86_feature_detected!("avx2")
}

/// Runs `f` compiled for AVX2: [`with_best!`] inlines its closure here.
///
/// # Safety
///
/// The processor must have AVX2 ([`has_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Evaluates the expression compiled for AVX2 where the processor has it, for the baseline
/// otherwise. What the expression calls is compiled for AVX2 only where it is inlined into it
/// (`#[inline(always)]` on the loops it reaches).
macro_rules! with_best {
    ($e:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if $crate::numerics::isa::has_avx2() {
                // SAFETY: the processor has AVX2.
                unsafe {
                    $crate::numerics::isa::avx2(
                        #[inline(always)]
                        || $e,
                    )
                }
            } else {
                $e
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            $e
        }
    }};
}
pub(crate) use with_best;
