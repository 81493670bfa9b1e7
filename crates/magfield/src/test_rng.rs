//! The unit tests' seeded uniform numbers (xorshift64: no dependency, and a failing case replays
//! from its seed).

/// Uniform numbers in [0, 1) from `seed` (non-zero).
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}
