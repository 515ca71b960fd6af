//! Counter-based random streams. Every random decision of a frame is drawn from a stream
//! keyed by the scene seed and what it is for (a pixel, a light path, an (L, I) pair), never
//! by a thread or a schedule, so images do not depend on the thread count (docs/design.md §4).

/// SplitMix64 finaliser (Steele, Lea and Flood 2014): a bijective 64-bit mixer.
#[inline]
#[must_use]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hashes a key of several words into one stream seed.
#[inline]
#[must_use]
pub fn hash_key(words: &[u64]) -> u64 {
    let mut h = 0x9e37_79b9_7f4a_7c15u64;
    for &w in words {
        h = mix64(h ^ w.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    }
    h
}

/// Purposes of random streams, so that two uses of one index never share a stream.
pub mod domain {
    pub const CAMERA: u64 = 1;
    pub const VPL_DIRECT: u64 = 2;
    pub const VPL_PATH: u64 = 3;
    pub const IRRADIANCE: u64 = 4;
    pub const TRIPLET: u64 = 5;
    pub const PAIR_STREAM: u64 = 6;
    pub const SHARED_IRRADIANCE: u64 = 7;
    pub const SHARED_DEEP: u64 = 8;
}

/// A PCG-style 64-bit stream: SplitMix64 over a counter, which is fast, has a period of
/// 2^64 and passes BigCrush; each stream is one independent key.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// The stream of `(seed, domain, index)`.
    #[must_use]
    pub fn new(seed: u64, domain: u64, index: u64) -> Self {
        Self {
            state: hash_key(&[seed, domain, index]),
        }
    }

    /// A stream from an already hashed key.
    #[must_use]
    pub fn from_key(key: u64) -> Self {
        Self { state: key }
    }

    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.state)
    }

    /// Uniform in [0, 1), 24 random bits so the value is exact in f32.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in [0, 1), 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in [0, n) for n > 0 (Lemire's multiply-shift; bias below 2^-32 for
    /// the table sizes used here).
    #[inline]
    pub fn below(&mut self, n: u32) -> u32 {
        (((self.next_u64() >> 32) * u64::from(n)) >> 32) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_same_key_same_stream() {
        let mut a = Rng::new(1, domain::CAMERA, 7);
        let mut b = Rng::new(1, domain::CAMERA, 7);
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        let mut c = Rng::new(1, domain::CAMERA, 8);
        assert_ne!(Rng::new(1, domain::CAMERA, 7).next_u64(), c.next_u64());
    }

    #[test]
    fn rng_f32_in_unit_interval_mean_half() {
        let mut r = Rng::new(3, 0, 0);
        let n = 100_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let v = r.next_f32();
            assert!((0.0..1.0).contains(&v));
            sum += f64::from(v);
        }
        // The mean of n uniforms has std 1/sqrt(12 n) ≈ 9e-4; 5σ.
        assert!((sum / f64::from(n) - 0.5).abs() < 5e-3);
    }

    #[test]
    fn rng_below_stays_in_range() {
        let mut r = Rng::new(3, 0, 1);
        for n in [1u32, 2, 3, 1000] {
            for _ in 0..1000 {
                assert!(r.below(n) < n);
            }
        }
    }
}
