//! Counter-based hashing for the synthetic stage: every random quantity
//! (camera jitter, background clutter, per-pixel sensor noise) is a pure
//! function of a seed and a counter, so renders are deterministic, run in
//! parallel without a shared generator, and the noise of one frame is
//! independent of every other frame and of the clean plate.

/// SplitMix64's finalizer (Steele, Lea and Flood, "Fast splittable
/// pseudorandom number generators", OOPSLA 2014): a bijective 64-bit mixer
/// whose outputs for consecutive inputs are statistically independent.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The golden-ratio increment of SplitMix64.
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// A key for one independent stream of random numbers, derived from a seed
/// and any number of labels (camera index, frame seed, purpose).
pub fn stream_key(seed: u64, labels: &[u64]) -> u64 {
    labels
        .iter()
        .fold(mix64(seed ^ GAMMA), |k, &l| mix64(k ^ mix64(l.wrapping_add(GAMMA))))
}

/// The `counter`-th 64-bit value of the stream `key`.
#[inline]
pub fn hash_at(key: u64, counter: u64) -> u64 {
    mix64(key.wrapping_add(counter.wrapping_mul(GAMMA)))
}

/// A small sequential generator over one stream (for scene set-up, where
/// values are drawn one after another).
#[derive(Debug, Clone)]
pub struct Stream {
    key: u64,
    counter: u64,
}

impl Stream {
    /// The stream of `key` (see [`stream_key`]), from its start.
    pub fn new(key: u64) -> Self {
        Self { key, counter: 0 }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.counter += 1;
        hash_at(self.key, self.counter)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Per-channel sensor noise of one pixel: three integers uniform in
/// `[-amplitude, amplitude]` taken from the bytes of `hash`
/// (`amplitude <= 127`).
#[inline]
pub fn pixel_noise(hash: u64, amplitude: i16) -> [i16; 3] {
    let levels = 2 * amplitude as u32 + 1;
    [0, 1, 2].map(|c| {
        let byte = ((hash >> (8 * c)) & 0xFF) as u32;
        ((byte * levels) >> 8) as i16 - amplitude
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_covers_exactly_the_amplitude_range() {
        let mut seen = [0usize; 9];
        for i in 0..20_000u64 {
            for n in pixel_noise(hash_at(42, i), 4) {
                assert!((-4..=4).contains(&n));
                seen[(n + 4) as usize] += 1;
            }
        }
        // Roughly uniform: every level within 20% of its share.
        for (level, &count) in seen.iter().enumerate() {
            assert!((count as f64 - 60_000.0 / 9.0).abs() < 0.2 * 60_000.0 / 9.0, "level {level}: {count}");
        }
    }

    #[test]
    fn streams_with_different_labels_differ() {
        let a = stream_key(1, &[0, 5]);
        assert_ne!(a, stream_key(1, &[0, 6]));
        assert_ne!(a, stream_key(1, &[1, 5]));
        assert_ne!(a, stream_key(2, &[0, 5]));
        assert_eq!(a, stream_key(1, &[0, 5]));
        let mut s = Stream::new(a);
        let x = s.range(2.0, 3.0);
        assert!((2.0..3.0).contains(&x));
        assert_ne!(s.next_u64(), s.next_u64());
    }
}
