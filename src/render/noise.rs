//! Gaussian intensity noise that is a function of (seed, frame, pixel).
//!
//! The noise of pixel `i` (row-major index) in frame `shot` of a renderer
//! seeded with `seed` depends on those three numbers only, not on the order
//! in which pixels are drawn nor on which of them are: a window of a frame
//! carries exactly the noise of the same window of the whole frame, which
//! lets a closed loop render only the window its detector searches
//! ([`super::Renderer::render_moving_window`]).
//!
//! Each value is an inverse-CDF sample: a 16-bit uniform index from a
//! 64-bit hash (splitmix64's finaliser of the frame's key plus the index of
//! the pixel's group of four times an odd constant; one hash gives four
//! pixels 16 bits each) picks one of 2¹⁶ equiprobable quantiles of N(0, σ²),
//! Φ⁻¹((j + ½) / 2¹⁶) σ. The tails are cut at ±4.33σ (the outermost
//! quantiles), where a sample has probability 1.5e-5; the variance of the
//! table is σ² to 2e-4.

/// Uniform indices into the quantile table: 16 bits.
const INDEX_BITS: u32 = 16;
const TABLE_LEN: usize = 1 << INDEX_BITS;
/// An odd 64-bit constant (2⁶⁴ / φ): the step between consecutive groups
/// of four pixels before hashing.
const GROUP_STEP: u64 = 0x9e37_79b9_7f4a_7c15;

/// The noise of one renderer: σ and the seed, with the quantile table.
#[derive(Debug, Clone)]
pub struct PixelNoise {
    seed: u64,
    table: Vec<f32>,
}

/// The noise of one frame of a [`PixelNoise`].
#[derive(Debug, Clone, Copy)]
pub struct FrameNoise<'a> {
    key: u64,
    table: &'a [f32],
}

impl PixelNoise {
    /// Noise of standard deviation `sigma` (grey levels), seeded by `seed`.
    pub fn new(sigma: f64, seed: u64) -> Self {
        let table = (0..TABLE_LEN)
            .map(|j| (sigma * standard_normal_quantile((j as f64 + 0.5) / TABLE_LEN as f64)) as f32)
            .collect();
        Self { seed, table }
    }

    /// The noise of frame number `shot`.
    pub fn frame(&self, shot: u64) -> FrameNoise<'_> {
        FrameNoise {
            key: finalise(self.seed ^ finalise(shot.wrapping_add(GROUP_STEP))),
            table: &self.table,
        }
    }
}

impl FrameNoise<'_> {
    /// Add the noise of pixels `first..first + values.len()` (row-major
    /// indices) to `values`.
    pub fn add(&self, first: usize, values: &mut [f32]) {
        self.each(first, values.len(), |i, noise| values[i] += noise);
    }

    /// `out[i] = f(light[i] + noise)` for pixels `first + i` (row-major
    /// indices): [`FrameNoise::add`] and a conversion in one pass, with no
    /// noisy copy of `light` (a noisy frame's bytes straight from its
    /// light). Over the shorter of the two slices.
    pub fn apply<T>(&self, first: usize, light: &[f32], out: &mut [T], f: impl Fn(f32) -> T) {
        let n = light.len().min(out.len());
        let (light, out) = (&light[..n], &mut out[..n]);
        self.each(first, n, |i, noise| out[i] = f(light[i] + noise));
    }

    /// `visit(i, noise of pixel first + i)` for i in 0..len, in order: one
    /// hash per group of four pixels, each group's lanes from the first
    /// pixel's (the first group) or 0 to its last or the slice's end.
    #[inline(always)]
    fn each(&self, first: usize, len: usize, mut visit: impl FnMut(usize, f32)) {
        let (mut group, mut lane) = (first / 4, first % 4);
        let mut i = 0;
        while i < len {
            let bits = self.group_bits(group);
            let lanes = (4 - lane).min(len - i);
            for k in 0..lanes {
                let index = (bits >> (INDEX_BITS * (lane + k) as u32)) as usize & (TABLE_LEN - 1);
                visit(i + k, self.table[index]);
            }
            (group, lane, i) = (group + 1, 0, i + lanes);
        }
    }

    /// The 64 hashed bits of pixel group `group` (pixels 4g..4g + 3).
    #[inline]
    fn group_bits(&self, group: usize) -> u64 {
        counter_hash(self.key, group)
    }
}

/// Bits of a [`PixelNormals`] draw: its table has 2¹² entries (16 KB,
/// which stays in the first-level cache; a 2¹⁶-entry table's lookups
/// missed it and took half of an exposure's time).
const NORMAL_BITS: u32 = 12;
const NORMAL_LEN: usize = 1 << NORMAL_BITS;

/// Two independent standard normal draws per pixel of one frame: pixel
/// `i`'s are the entries of the unit normal table at the lowest and the
/// next 12 bits of splitmix64's finaliser of the frame's key plus `i`
/// times an odd constant. One hash per pixel, and no rejection, branch or
/// logarithm (a ziggurat pair took more than twice as long).
///
/// Entry j of the table is the mean of N(0, 1) over its j-th of 2¹²
/// equiprobable slices, (φ(Φ⁻¹(j / 2¹²)) − φ(Φ⁻¹((j + 1) / 2¹²))) 2¹²: a
/// draw has the law's mean exactly, its variance to 4e-5 (what a slice's
/// spread lacks), and is at most 3.74 from 0 (the outer slices' means).
#[derive(Debug, Clone, Copy)]
pub struct PixelNormals {
    key: u64,
    table: &'static [f32; NORMAL_LEN],
}

impl PixelNormals {
    /// The draws of the frame whose noise key is `key` ([`frame_key`]).
    pub fn new(key: u64) -> Self {
        static TABLE: std::sync::OnceLock<[f32; NORMAL_LEN]> = std::sync::OnceLock::new();
        Self {
            key,
            table: TABLE.get_or_init(slice_means),
        }
    }

    /// The two draws of pixel `index` (row-major).
    #[inline]
    pub fn pair(&self, index: usize) -> (f32, f32) {
        let bits = counter_hash(self.key, index);
        let at = |shift: u32| self.table[(bits >> shift) as usize & (NORMAL_LEN - 1)];
        (at(0), at(NORMAL_BITS))
    }
}

/// The means of N(0, 1) over its 2¹² equiprobable slices, lowest first
/// ([`PixelNormals`]).
fn slice_means() -> [f32; NORMAL_LEN] {
    let density = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    // φ at the slices' bounds, 0 at ±∞.
    let bound_density = |j: usize| match j {
        0 | NORMAL_LEN => 0.0,
        _ => density(standard_normal_quantile(j as f64 / NORMAL_LEN as f64)),
    };
    std::array::from_fn(|j| ((bound_density(j) - bound_density(j + 1)) * NORMAL_LEN as f64) as f32)
}

/// The 64 hashed bits of counter `i` of the stream `key`: splitmix64's
/// finaliser of the key plus `i` times an odd constant (a pixel group's
/// for [`FrameNoise`], a pixel's for [`PixelNormals`]).
#[inline]
fn counter_hash(key: u64, i: usize) -> u64 {
    finalise(key.wrapping_add((i as u64).wrapping_mul(GROUP_STEP)))
}

/// The key of frame `shot` of a renderer seeded with `seed`, for the noise
/// stream `stream` (streams of one frame are independent).
pub fn frame_key(seed: u64, shot: u64, stream: u64) -> u64 {
    finalise(seed ^ finalise(shot.wrapping_add(GROUP_STEP)) ^ finalise(stream))
}

/// The random numbers of one pixel of one frame: splitmix64 from a state
/// that hashes the frame's key ([`frame_key`]) and the pixel's row-major
/// index, so they depend on those two only, as [`PixelNoise`]'s do.
#[derive(Debug, Clone)]
pub struct PixelRng(u64);

impl PixelRng {
    /// The generator of pixel `index` of the frame of `key`.
    #[inline]
    pub fn new(key: u64, index: usize) -> Self {
        Self(finalise(
            key ^ finalise((index as u64).wrapping_mul(GROUP_STEP)),
        ))
    }
}

impl rand::RngCore for PixelRng {
    #[inline]
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GROUP_STEP);
        finalise(self.0)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(8) {
            let bytes = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }
}

/// splitmix64's output function: a bijection of 64-bit values whose every
/// output bit depends on every input bit.
#[inline]
fn finalise(mut x: u64) -> u64 {
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Φ⁻¹(p) for p in (0, 1): Acklam's rational approximations (relative
/// error below 1.2e-9), central region |p − ½| ≤ 0.475 and the two tails.
fn standard_normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ by Simpson's rule from 0 (independent of the approximation).
    fn cdf(x: f64) -> f64 {
        let n = 20_000;
        let h = x / n as f64;
        let density = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mut sum = density(0.0) + density(x);
        for i in 1..n {
            sum += density(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        0.5 + sum * h / 3.0
    }

    #[test]
    fn the_quantiles_invert_the_normal_cdf() {
        for p in [
            1e-5, 0.001, 0.02, 0.024, 0.03, 0.2, 0.5, 0.7, 0.976, 0.99, 0.99999,
        ] {
            let x = standard_normal_quantile(p);
            assert!(
                (cdf(x) - p).abs() < 1e-8 * p.min(1.0 - p),
                "p = {p}: Φ({x}) = {}",
                cdf(x)
            );
        }
        // Known values.
        assert!((standard_normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-8);
        assert!(standard_normal_quantile(0.5).abs() < 1e-15);
    }

    fn frame_values(noise: &PixelNoise, shot: u64, n: usize) -> Vec<f32> {
        let mut v = vec![0f32; n];
        noise.frame(shot).add(0, &mut v);
        v
    }

    #[test]
    fn noise_has_the_moments_of_a_gaussian_and_no_correlation() {
        let sigma = 2.0;
        let noise = PixelNoise::new(sigma, 11);
        let (w, h) = (1304, 1022);
        let a = frame_values(&noise, 0, w * h);
        let b = frame_values(&noise, 1, w * h);
        let n = a.len() as f64;
        let mean = a.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = a.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
        let kurtosis = a.iter().map(|&v| (v as f64 - mean).powi(4)).sum::<f64>() / n / var.powi(2);
        // σ/√n = 1.8e-3 for the mean; the variance's relative sd √(2/n) = 1.2e-3.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!(
            (var / (sigma * sigma) - 1.0).abs() < 0.006,
            "variance {var}"
        );
        assert!((kurtosis - 3.0).abs() < 0.03, "kurtosis {kurtosis}");
        let correlation = |x: &[f32], y: &[f32]| {
            let m = x.len() as f64;
            x.iter()
                .zip(y)
                .map(|(&p, &q)| p as f64 * q as f64)
                .sum::<f64>()
                / m
                / (sigma * sigma)
        };
        // Neighbours in a row, in a group of four and across groups, in a
        // column, and the same pixel in the next frame: |ρ| ≤ 4/√n.
        let bound = 4.0 / n.sqrt();
        for (what, rho) in [
            ("next pixel", correlation(&a[..a.len() - 1], &a[1..])),
            ("pixel 4 on", correlation(&a[..a.len() - 4], &a[4..])),
            ("next row", correlation(&a[..a.len() - w], &a[w..])),
            ("next frame", correlation(&a, &b)),
        ] {
            assert!(rho.abs() < bound, "{what}: ρ = {rho}");
        }
        // Every lane of a group is uniform over the table: its mean is 0.
        for lane in 0..4 {
            let m = a
                .iter()
                .skip(lane)
                .step_by(4)
                .map(|&v| v as f64)
                .sum::<f64>()
                / (n / 4.0);
            assert!(m.abs() < 0.02, "lane {lane}: mean {m}");
        }
    }

    /// The noise of pixel i is the table's entry at lane i mod 4 (16 bits
    /// each, lowest first) of the hash of group ⌊i / 4⌋, whatever slice
    /// of the row `add` is given.
    #[test]
    fn add_draws_each_pixel_from_its_lane_of_its_groups_hash() {
        let noise = PixelNoise::new(2.0, 9);
        let frame = noise.frame(4);
        let of_pixel = |i: usize| {
            let bits = frame.group_bits(i / 4);
            noise.table[((bits >> (16 * (i % 4))) & 0xffff) as usize]
        };
        for first in 0..9 {
            for len in 0..23 {
                let mut values = vec![0.5f32; len];
                frame.add(first, &mut values);
                let expected: Vec<f32> = (first..first + len).map(|i| 0.5 + of_pixel(i)).collect();
                assert_eq!(values, expected, "first {first}, len {len}");
            }
        }
    }

    /// `apply` gives what `add` then the conversion give, at every
    /// alignment of the first pixel to its group and every length around a
    /// group's; its output stops at the shorter slice.
    #[test]
    fn apply_is_add_then_the_conversion() {
        let noise = PixelNoise::new(2.0, 9);
        let frame = noise.frame(4);
        let light: Vec<f32> = (0..40).map(|i| 100.0 + 0.37 * i as f32).collect();
        let byte = |v: f32| (v * 16.0) as i64;
        for first in 0..9 {
            for len in 0..light.len() {
                let mut added = light[..len].to_vec();
                frame.add(first, &mut added);
                let expected: Vec<i64> = added.iter().map(|&v| byte(v)).collect();
                let mut out = vec![-1i64; len];
                frame.apply(first, &light[..len], &mut out, byte);
                assert_eq!(out, expected, "first {first}, len {len}");
            }
        }
        let mut short = vec![-1i64; 3];
        frame.apply(1, &light, &mut short, byte);
        let mut added = light[..3].to_vec();
        frame.add(1, &mut added);
        assert_eq!(short, added.iter().map(|&v| byte(v)).collect::<Vec<_>>());
    }

    /// The slices' means: symmetric and increasing, the law's mean and
    /// variance (0.99997, less than 1: a slice's own spread is lost), the
    /// central slices' at their quantiles and the outer ones' at
    /// E[z | z > Φ⁻¹(1 − 2⁻¹²)] (3.7392, by Simpson's rule independently
    /// of the quantile function; Python's `statistics.NormalDist` gives
    /// 3.739232 and a variance of 0.999969).
    #[test]
    fn the_normal_table_holds_the_means_of_equiprobable_slices() {
        let table = slice_means();
        let n = NORMAL_LEN as f64;
        assert!(table.windows(2).all(|w| w[0] < w[1]));
        for j in 0..NORMAL_LEN {
            assert!((table[j] + table[NORMAL_LEN - 1 - j]).abs() < 1e-5, "{j}");
        }
        let mean = table.iter().map(|&z| f64::from(z)).sum::<f64>() / n;
        let var = table.iter().map(|&z| f64::from(z).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 1e-7, "mean {mean}");
        assert!((var - 0.999_969).abs() < 2e-6, "variance {var}");
        let middle = standard_normal_quantile((2048.0 + 0.5) / n);
        assert!((f64::from(table[2048]) - middle).abs() < 1e-6);
        // E[z | z > a] = φ(a) / (1 − Φ(a)), with a = Φ⁻¹(1 − 1/n) found
        // by bisection on the Simpson Φ.
        let (mut lo, mut hi) = (3.0, 4.5);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < 1.0 - 1.0 / n {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let density = (-0.5 * lo * lo).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let outer = density * n;
        assert!((outer - 3.739_232).abs() < 1e-5, "{outer}");
        assert!((f64::from(table[NORMAL_LEN - 1]) - outer).abs() < 1e-4);
    }

    /// Pixel i's pair is the table's entries at the lowest 12 bits and the
    /// next 12 of the hash of i; its draws are uncorrelated with each
    /// other and with their neighbours', and depend on the key.
    #[test]
    fn a_pixels_normals_are_its_hashs_two_lowest_entries() {
        let normals = PixelNormals::new(21);
        let table = slice_means();
        for i in [0usize, 1, 2, 4095, 1 << 20] {
            let bits = finalise(21u64.wrapping_add((i as u64).wrapping_mul(GROUP_STEP)));
            let expected = (
                table[(bits & 0xfff) as usize],
                table[((bits >> 12) & 0xfff) as usize],
            );
            assert_eq!(normals.pair(i), expected, "pixel {i}");
        }
        let m = 1_000_000;
        let pairs: Vec<(f64, f64)> = (0..m)
            .map(|i| {
                let (a, b) = normals.pair(i);
                (f64::from(a), f64::from(b))
            })
            .collect();
        let bound = 4.0 / (m as f64).sqrt();
        let mean = |f: &dyn Fn(usize) -> f64| (0..m - 1).map(f).sum::<f64>() / (m - 1) as f64;
        for (what, rho) in [
            ("shot with read", mean(&|i| pairs[i].0 * pairs[i].1)),
            ("next pixel's shot", mean(&|i| pairs[i].0 * pairs[i + 1].0)),
            ("next pixel's read", mean(&|i| pairs[i].1 * pairs[i + 1].1)),
        ] {
            assert!(rho.abs() < bound, "{what}: ρ = {rho}");
        }
        assert_ne!(PixelNormals::new(22).pair(5), normals.pair(5));
    }

    #[test]
    fn a_pixels_noise_depends_only_on_seed_frame_and_index() {
        let noise = PixelNoise::new(2.0, 5);
        let whole = frame_values(&noise, 3, 10_000);
        for (first, len) in [(0, 1), (1, 7), (4, 4), (1303, 1305), (9_999, 1)] {
            let mut part = vec![0f32; len];
            noise.frame(3).add(first, &mut part);
            assert_eq!(part, whole[first..first + len], "pixels {first}..+{len}");
        }
        assert_eq!(whole, frame_values(&PixelNoise::new(2.0, 5), 3, 10_000));
        assert_ne!(whole, frame_values(&noise, 4, 10_000), "another frame");
        assert_ne!(
            whole,
            frame_values(&PixelNoise::new(2.0, 6), 3, 10_000),
            "another seed"
        );
    }
}
