//! The sensor and the camera's output: Poisson–Gaussian noise, the
//! converter's bit depth, the response curve (gamma), JPEG compression.

use super::noise::{PixelNormals, PixelRng};
use rand_distr::{Distribution, Poisson};
use serde::{Deserialize, Serialize};

/// Options of the sensor. Grey levels are on the 8-bit scale throughout:
/// 255 is the converter's full scale whatever its bit depth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Grey levels per photo-electron, K: a level v is v / K electrons,
    /// drawn from a Poisson law (shot noise of variance K v). 0 for none.
    #[serde(default)]
    pub gain: f64,
    /// σ (grey levels) of the Gaussian read noise added after it.
    #[serde(default)]
    pub read_noise: f64,
    /// Bits of the converter, 1..=16: the signal is rounded to one of 2ᵇ
    /// levels over [0, 255], then the response curve maps it to the 8-bit
    /// output.
    #[serde(default = "default_bit_depth")]
    pub bit_depth: u32,
    /// γ of the response curve: the output is 255 (q / (2ᵇ − 1))^(1/γ) for
    /// a converter count q. 1 is linear.
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// JPEG quality 1..=100 the frame is compressed at (and read back
    /// from); none for no compression.
    #[serde(default)]
    pub jpeg_quality: Option<u8>,
}

/// The mean electron count at and above which shot noise is drawn from
/// the Poisson law's normal limit ([`SensorConfig::expose`]).
pub const NORMAL_ELECTRONS: f64 = 100.0;

fn default_bit_depth() -> u32 {
    8
}

fn default_gamma() -> f64 {
    1.0
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            gain: 0.0,
            read_noise: 0.0,
            bit_depth: default_bit_depth(),
            gamma: default_gamma(),
            jpeg_quality: None,
        }
    }
}

impl SensorConfig {
    /// Add the shot and read noise to `values`, the light levels of the
    /// pixels `first..` (row-major indices) of the frame whose noise key
    /// is `key`: a pixel's noise depends on the key and its index only
    /// (hashes of both), so a window of a frame has the noise of the whole
    /// frame there.
    ///
    /// The shot noise draws the electrons from the Poisson law of mean
    /// λ = v / K below [`NORMAL_ELECTRONS`] (a splitmix64 stream of the
    /// pixel), and from its normal limit N(λ, λ) rounded to whole
    /// electrons at and above it (the same mean and variance, to 1/12
    /// electron², and a skewness 1/√λ ≤ 0.1 that the normal law lacks);
    /// the read noise is Gaussian. The normal draws are the pixel's pair
    /// (shot, then read) from one hash of the key and its index and a
    /// table of the normal law's 2¹² slice means, within ±3.74σ. In f32:
    /// its 2⁻²⁴ relative step is far below the shot noise's 1/√λ at every
    /// count the 8-bit scale and a gain above 1e-9 give.
    pub fn expose(&self, key: u64, first: usize, values: &mut [f32]) {
        if self.gain <= 0.0 && self.read_noise <= 0.0 {
            return;
        }
        let normals = PixelNormals::new(key);
        let read = self.read_noise.max(0.0) as f32;
        let gain = self.gain as f32;
        let per_electron = (1.0 / self.gain) as f32;
        for (index, v) in (first..).zip(values.iter_mut()) {
            let (shot, read_z) = normals.pair(index);
            if self.gain > 0.0 {
                let electrons = v.max(0.0) * per_electron;
                let drawn = if electrons >= NORMAL_ELECTRONS as f32 {
                    round_positive(electrons + electrons.sqrt() * shot)
                } else {
                    // Poisson::new fails only for λ ≤ 0 (no light, no shot).
                    Poisson::new(f64::from(electrons))
                        .map_or(0.0, |law| law.sample(&mut PixelRng::new(key, index)))
                        as f32
                };
                *v = drawn * gain;
            }
            if read > 0.0 {
                *v += read * read_z;
            }
        }
    }

    /// The 8-bit output of the light levels: converted at the bit depth,
    /// through the response curve, rounded (NaN to 0).
    pub fn output(&self, data: &[f32]) -> Vec<u8> {
        // Each converter count's byte is found once when there are fewer
        // counts than pixels (a window of a 10-bit frame: 1024 against
        // 10⁵): a lookup a pixel takes half the time of the division (and
        // a fraction of the `powf`).
        self.output_by(data, self.levels() <= data.len())
    }

    /// How many converter counts there are: 2ᵇ.
    fn levels(&self) -> usize {
        1 << self.bit_depth
    }

    /// [`SensorConfig::output`], by a table of the counts' bytes or not.
    fn output_by(&self, data: &[f32], table: bool) -> Vec<u8> {
        let top = (self.levels() - 1) as f32;
        let per_level = top / 255.0;
        let inverse_gamma = (1.0 / self.gamma) as f32;
        let linear = self.gamma == 1.0;
        // The count, v × 2ᵇ⁻¹/255 clamped (`max` takes 0 over NaN) and
        // rounded half away from zero, in f32: x ≤ 2¹⁶ − 1 is at least its
        // truncation, and at most twice it from 1 on, so the fraction is
        // exact (`the_count_is_the_rounded_level`).
        let count = |v: f32| -> u32 {
            let x = (v * per_level).max(0.0).min(top);
            // SAFETY: x is in [0, 65535], representable as i32.
            let whole = unsafe { x.to_int_unchecked::<i32>() };
            (whole + i32::from(x - whole as f32 >= 0.5)) as u32
        };
        let byte = |q: u32| {
            let q = q as f32;
            let out = if linear {
                255.0 * q / top
            } else {
                255.0 * (q / top).powf(inverse_gamma)
            };
            super::raycast::to_byte(out)
        };
        if table {
            let bytes: Vec<u8> = (0..self.levels() as u32).map(byte).collect();
            data.iter().map(|&v| bytes[count(v) as usize]).collect()
        } else {
            data.iter().map(|&v| byte(count(v))).collect()
        }
    }

    /// The `width` × `height` frame compressed and read back, if
    /// compression is set: baseline JPEG's loss at the quality
    /// ([`crate::jpeg::lossy_luma`]: libjpeg's quantisation steps, the
    /// exact DCT, AprilTag's decoder's inverse). None without compression.
    pub fn compress(&self, bytes: &[u8], width: usize, height: usize) -> Option<Vec<u8>> {
        let quality = self.jpeg_quality?;
        Some(crate::jpeg::lossy_luma(bytes, width, height, quality))
    }
}

/// `x.round()` for the electrons drawn ([`SensorConfig::expose`]: x > 0),
/// to the bit, without the library call Rust makes for it on x86-64
/// without SSE4.1: below 2²³ the truncation `x as i32` is exact, and so is
/// the fraction `x − trunc(x)`, which decides the step; larger values
/// are whole already. NaN gives 0 (an `as` cast's).
#[inline]
fn round_positive(x: f32) -> f32 {
    if x < 8_388_608.0 {
        let whole = x as i32 as f32;
        whole + f32::from(u8::from(x - whole >= 0.5))
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(values: &[f64]) -> (f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var)
    }

    /// The output by the table of counts is the output count by count,
    /// at every bit depth, linear or not, over a fine ramp beyond both
    /// ends, NaN and infinities included; and the table is used only when
    /// the counts are no more than the pixels.
    #[test]
    fn the_table_of_counts_gives_the_output_of_each_count() {
        let mut levels: Vec<f32> = (-400..=2800).map(|i| i as f32 * 0.1).collect();
        levels.extend([f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 1e30]);
        for bit_depth in 1..=16 {
            for gamma in [1.0, 2.2, 0.45] {
                let sensor = SensorConfig {
                    bit_depth,
                    gamma,
                    ..Default::default()
                };
                assert_eq!(
                    sensor.output_by(&levels, true),
                    sensor.output_by(&levels, false),
                    "{bit_depth} bits, γ = {gamma}"
                );
            }
        }
        let ten = SensorConfig {
            bit_depth: 10,
            ..Default::default()
        };
        assert_eq!((ten.levels(), ten.levels() <= levels.len()), (1024, true));
    }

    /// The count is f32 rounding of the clamped level, as f64 `round`
    /// gives it: at every half count and one f32 step either side, over
    /// one f32 in 997 of [0, 4] (the subnormals among them), over a fine
    /// ramp, at 2ᵇ − 1 for every depth and beyond the ends.
    #[test]
    fn the_count_is_the_rounded_level() {
        let mut common: Vec<f32> = (0..=4f32.to_bits())
            .step_by(997)
            .map(f32::from_bits)
            .collect();
        common.extend((0..300_000).map(|i| i as f32 * 0.001));
        common.extend([
            255.0,
            254.99998,
            255.00002,
            -1.0,
            1e9,
            f32::NAN,
            f32::INFINITY,
        ]);
        for bit_depth in 1..=16 {
            let sensor = SensorConfig {
                bit_depth,
                ..Default::default()
            };
            let top = ((1u32 << bit_depth) - 1) as f32;
            let per_level = top / 255.0;
            // The levels nearest each half count, two f32 steps either side.
            let mut levels = common.clone();
            for q in 0..top as u32 {
                let half = ((q as f32 + 0.5) / per_level).to_bits();
                levels.extend((half - 2..=half + 2).map(f32::from_bits));
            }
            let expected: Vec<u8> = levels
                .iter()
                .map(|&v| {
                    let q = f64::from((v * per_level).max(0.0).min(top)).round() as f32;
                    crate::render::raycast::to_byte(255.0 * q / top)
                })
                .collect();
            assert!(sensor.output(&levels) == expected, "{bit_depth} bits");
        }
    }

    /// The inline rounding equals `round` to the bit over positive f32:
    /// at the halves and next to them, one f32 in 97 of [0, 2²⁵], at and
    /// beyond 2²³, and at infinity.
    #[test]
    fn the_inline_rounding_equals_round_to_the_bit() {
        let mut values: Vec<f32> = (0..=33_554_432f32.to_bits())
            .step_by(97)
            .map(f32::from_bits)
            .collect();
        for k in 0..20_000 {
            let half = k as f32 + 0.5;
            values.extend([half, half.next_up(), half.next_down()]);
        }
        values.extend([0.49999997, 8_388_607.5, 8_388_608.0, 1e30, f32::INFINITY]);
        for x in values {
            assert_eq!(round_positive(x).to_bits(), x.round().to_bits(), "{x:e}");
        }
    }

    /// Above the normal limit a pixel's level is K round(λ + √λ z) + σ z′
    /// for the pair (z, z′) of its index, exactly; no light is no shot.
    #[test]
    fn a_pixel_is_exposed_with_its_pair_of_normals() {
        let sensor = SensorConfig {
            gain: 0.06,
            read_noise: 0.5,
            ..Default::default()
        };
        let levels: Vec<f32> = (0..300).map(|i| 10.0 + 0.8 * i as f32).collect();
        let mut exposed = levels.clone();
        sensor.expose(5, 777, &mut exposed);
        let normals = PixelNormals::new(5);
        for (i, (&level, &out)) in levels.iter().zip(&exposed).enumerate() {
            let (z, z_read) = normals.pair(777 + i);
            let lambda = level / 0.06f32;
            assert!(lambda >= NORMAL_ELECTRONS as f32);
            let electrons = (lambda + lambda.sqrt() * z).round();
            assert_eq!(out, electrons * 0.06f32 + 0.5 * z_read, "pixel {i}");
        }
        let mut dark = vec![0.0f32, -3.0, f32::NAN];
        SensorConfig {
            read_noise: 0.0,
            ..sensor
        }
        .expose(5, 0, &mut dark);
        assert_eq!(dark, [0.0; 3]);
    }

    #[test]
    fn poisson_gaussian_variance_is_gain_times_signal_plus_read_variance() {
        let sensor = SensorConfig {
            gain: 0.8,
            read_noise: 1.5,
            ..Default::default()
        };
        // λ = 25 electrons (Poisson), 125 and 250 (its normal limit).
        for level in [20.0f32, 100.0, 200.0] {
            let mut data = vec![level; 200_000];
            sensor.expose(7, 0, &mut data);
            let values: Vec<f64> = data.iter().map(|&v| f64::from(v)).collect();
            let (mean, var) = moments(&values);
            let expected = 0.8 * f64::from(level) + 1.5 * 1.5;
            assert!(
                (mean - f64::from(level)).abs() < 0.05,
                "{level}: mean {mean}"
            );
            assert!(
                (var / expected - 1.0).abs() < 0.02,
                "{level}: variance {var}, expected {expected}"
            );
        }
    }

    /// Below [`NORMAL_ELECTRONS`] the electrons are Poisson: whole, with
    /// the Poisson law's skewness 1/√λ, which a normal draw lacks.
    #[test]
    fn few_electrons_are_poisson() {
        let sensor = SensorConfig {
            gain: 0.5,
            ..Default::default()
        };
        let mut data = vec![8.0f32; 400_000];
        sensor.expose(3, 0, &mut data);
        let electrons: Vec<f64> = data.iter().map(|&v| f64::from(v) / 0.5).collect();
        assert!(electrons.iter().all(|e| (e - e.round()).abs() < 1e-4));
        let (mean, var) = moments(&electrons);
        let skew = electrons.iter().map(|e| (e - mean).powi(3)).sum::<f64>()
            / electrons.len() as f64
            / var.powf(1.5);
        // λ = 16: skewness 0.25 (its standard error here is 0.004).
        assert!(
            (mean - 16.0).abs() < 0.03 && (var / 16.0 - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        assert!((skew - 0.25).abs() < 0.03, "skewness {skew}");
        // At and above the limit: whole electrons too.
        let mut bright = vec![80.0f32; 1000];
        sensor.expose(3, 0, &mut bright);
        assert!(bright
            .iter()
            .all(|&v| (f64::from(v) / 0.5).fract().abs() < 1e-4));
    }

    /// A pixel's noise is a function of the key and its index: a run of
    /// pixels exposed alone gets the noise of the same run in a longer one,
    /// and another key other noise.
    #[test]
    fn a_pixels_noise_does_not_depend_on_its_neighbours() {
        let sensor = SensorConfig {
            gain: 0.06,
            read_noise: 0.5,
            ..Default::default()
        };
        let levels: Vec<f32> = (0..5000).map(|i| 0.05 * i as f32).collect();
        let mut whole = levels.clone();
        sensor.expose(11, 100, &mut whole);
        let mut part = levels[1234..2345].to_vec();
        sensor.expose(11, 1334, &mut part);
        assert_eq!(part, whole[1234..2345]);
        let mut other = levels.clone();
        sensor.expose(12, 100, &mut other);
        let same = other.iter().zip(&whole).filter(|(a, b)| a == b).count();
        assert!(same < 100, "{same} pixels alike under another key");
    }

    #[test]
    fn the_converter_has_two_to_the_bits_levels_and_gamma_bends_them() {
        let ramp: Vec<f32> = (0..=2550).map(|i| i as f32 * 0.1).collect();
        // 8 bits, linear: plain rounding.
        let eight = SensorConfig::default().output(&ramp);
        assert!(ramp
            .iter()
            .zip(&eight)
            .all(|(&v, &b)| (v - f32::from(b)).abs() <= 0.5 + 1e-4));
        // 3 bits: 8 levels, at 255 k / 7 rounded.
        let three = SensorConfig {
            bit_depth: 3,
            ..Default::default()
        }
        .output(&ramp);
        let mut levels: Vec<u8> = three.clone();
        levels.sort_unstable();
        levels.dedup();
        let expected: Vec<u8> = (0..8)
            .map(|k| (255.0 * k as f64 / 7.0).round() as u8)
            .collect();
        assert_eq!(levels, expected);
        // γ = 2.2: mid-grey of the signal is brighter, the ends are fixed.
        let gamma = SensorConfig {
            gamma: 2.2,
            bit_depth: 12,
            ..Default::default()
        }
        .output(&[0.0, 127.5, 255.0]);
        let mid = (255.0 * 0.5f64.powf(1.0 / 2.2)).round() as u8;
        assert_eq!(gamma, vec![0, mid, 255]);
        assert_eq!(
            SensorConfig::default().output(&[f32::NAN, -3.0, 300.0]),
            vec![0, 0, 255]
        );
    }

    #[test]
    fn jpeg_loses_more_at_lower_quality() {
        let (w, h) = (96usize, 64usize);
        let bytes: Vec<u8> = (0..w * h)
            .map(|i| {
                if (i % w) / 6 % 2 == (i / w) / 6 % 2 {
                    30
                } else {
                    225
                }
            })
            .collect();
        let rms = |q: u8| {
            let out = SensorConfig {
                jpeg_quality: Some(q),
                ..Default::default()
            }
            .compress(&bytes, w, h)
            .unwrap();
            assert_eq!(out.len(), bytes.len());
            let s: f64 = out
                .iter()
                .zip(&bytes)
                .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
                .sum();
            (s / bytes.len() as f64).sqrt()
        };
        let (low, high) = (rms(20), rms(95));
        assert!(
            low > 2.0 * high && high > 0.0 && high < 6.0,
            "q20 {low}, q95 {high}"
        );
        assert_eq!(SensorConfig::default().compress(&bytes, w, h), None);
    }
}
