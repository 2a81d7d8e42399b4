//! What the CPU can do beyond the default target, checked at run time
//! (the release build targets baseline x86-64: two-lane SSE2, no fused
//! multiply-add). Hot loops compiled with
//! `#[target_feature(enable = "avx2,fma")]` are called only where
//! [`has_avx2_fma`] is true, as faer dispatches its own kernels.

/// True where the CPU has AVX2 and FMA (std caches the check).
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}
