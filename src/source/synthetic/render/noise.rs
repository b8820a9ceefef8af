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
    labels.iter().fold(mix64(seed ^ GAMMA), |k, &l| {
        mix64(k ^ mix64(l.wrapping_add(GAMMA)))
    })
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

    /// A standard normal deviate (Box-Muller, two draws, the cosine branch).
    pub fn gaussian(&mut self) -> f64 {
        let u = self.unit().max(1e-300);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// A unit vector uniformly distributed on the sphere (two draws: `z`
    /// uniform in `[-1, 1)`, then the azimuth; Archimedes' hat-box theorem).
    pub fn unit_vector(&mut self) -> crate::geometry::Vector3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        crate::geometry::Vector3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

/// The sensor noise distribution: a 4-bit hash nibble indexes this table,
/// giving a symmetric, zero-mean, roughly triangular-topped distribution
/// over `[-4, 4]` 8-bit levels (variance 5.25).
pub const NOISE_LEVELS: [i16; 16] = [-4, -3, -3, -2, -2, -1, -1, 0, 0, 1, 1, 2, 2, 3, 3, 4];

/// Largest absolute value in [`NOISE_LEVELS`].
pub const NOISE_AMPLITUDE: i16 = 4;

/// Write `dst[i] = src[i] + noise_i` (clamped to 0..=255) for one row of
/// interleaved channel bytes, the noise of byte `i` being the `i`-th value
/// of stream `key`'s row `row` (16 bytes per hash: one nibble each).
#[inline]
pub fn add_row_noise(key: u64, row: u64, src: &[u8], dst: &mut [u8]) {
    let row_key = hash_at(key, row);
    for (j, (s, d)) in src.chunks(16).zip(dst.chunks_mut(16)).enumerate() {
        let h = hash_at(row_key, j as u64);
        for (k, (&s, d)) in s.iter().zip(d.iter_mut()).enumerate() {
            let n = NOISE_LEVELS[((h >> (4 * k)) & 15) as usize];
            *d = (s as i16 + n).clamp(0, 255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_bounded_symmetric_and_zero_mean() {
        assert_eq!(NOISE_LEVELS.iter().sum::<i16>(), 0);
        assert_eq!(
            NOISE_LEVELS.iter().map(|n| n.abs()).max(),
            Some(NOISE_AMPLITUDE)
        );
        let src = vec![100u8; 48_000];
        let mut dst = vec![0u8; 48_000];
        add_row_noise(42, 3, &src, &mut dst);
        let mut seen = [0usize; 9];
        for &d in &dst {
            let n = d as i16 - 100;
            assert!((-4..=4).contains(&n));
            seen[(n + 4) as usize] += 1;
        }
        // Each level near its share of the table (1/16 at the ends, 2/16
        // elsewhere).
        for (level, &count) in seen.iter().enumerate() {
            let share = if level == 0 || level == 8 { 1.0 } else { 2.0 } / 16.0;
            let expected = share * dst.len() as f64;
            assert!(
                (count as f64 - expected).abs() < 0.1 * expected,
                "level {level}: {count}"
            );
        }
        // Other rows and keys give other noise; the same gives the same.
        let mut again = vec![0u8; 48_000];
        add_row_noise(42, 3, &src, &mut again);
        assert_eq!(dst, again);
        add_row_noise(42, 4, &src, &mut again);
        assert_ne!(dst, again);
        // Values at the ends of the range clamp instead of wrapping.
        let mut edge = [0u8; 2];
        add_row_noise(1, 0, &[0, 255], &mut edge);
        assert!(edge[0] <= 4 && edge[1] >= 251);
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
