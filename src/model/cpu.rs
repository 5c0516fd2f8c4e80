//! The processor's vector state between the linear algebra and the contact loops.
//!
//! The dense kernels under `faer` use 256- and 512-bit vector instructions and may return with the upper
//! halves of the vector registers in use. The contact loops are compiled for the baseline x86-64
//! instruction set (128-bit SSE), and on such a processor each SSE instruction then carries a dependency
//! on the stale upper half: measured on an N = 1400 packing, a step of the dynamics after one dense
//! product cost 65 ns a disk instead of 20 (validation/cost.md). [`clear_upper_vector_state`] marks the
//! upper halves unused (`vzeroupper`); the contact loops call it on entry, so they run at their own
//! speed whatever ran before them. Elsewhere, and on a processor without AVX, it does nothing.

/// Mark the upper halves of the vector registers unused (`vzeroupper`) where the processor has AVX
/// (module docs). Costs a few cycles; the results of any computation are unchanged.
#[inline]
pub fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor has AVX, checked just above.
            unsafe { zero_upper() }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn zero_upper() {
    std::arch::x86_64::_mm256_zeroupper()
}
