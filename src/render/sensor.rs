//! The sensor and the camera's output: Poisson–Gaussian noise, the
//! converter's bit depth, the response curve (gamma), JPEG compression.

use rand::Rng;
use rand_distr::{Distribution, Normal, Poisson};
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
    /// Add the shot and read noise to the light levels.
    pub fn expose(&self, data: &mut [f32], rng: &mut impl Rng) {
        if self.gain > 0.0 {
            for v in data.iter_mut() {
                let electrons = f64::from(v.max(0.0)) / self.gain;
                // Poisson::new fails only for λ ≤ 0 (no light, no shot).
                *v = match Poisson::new(electrons) {
                    Ok(law) => (law.sample(rng) * self.gain) as f32,
                    Err(_) => 0.0,
                };
            }
        }
        if self.read_noise > 0.0 {
            if let Ok(normal) = Normal::new(0.0f32, self.read_noise as f32) {
                for v in data.iter_mut() {
                    *v += normal.sample(rng);
                }
            }
        }
    }

    /// The 8-bit output of the light levels: converted at the bit depth,
    /// through the response curve, rounded (NaN to 0).
    pub fn output(&self, data: &[f32]) -> Vec<u8> {
        let top = ((1u32 << self.bit_depth) - 1) as f32;
        let per_level = top / 255.0;
        let inverse_gamma = (1.0 / self.gamma) as f32;
        let linear = self.gamma == 1.0;
        data.iter()
            .map(|&v| {
                let q = (v * per_level).max(0.0).min(top).round();
                let out = if linear {
                    255.0 * q / top
                } else {
                    255.0 * (q / top).powf(inverse_gamma)
                };
                super::raycast::to_byte(out)
            })
            .collect()
    }

    /// The frame compressed and read back, if compression is set: JPEG
    /// (baseline, the `image` crate's encoder) at the quality, decoded to
    /// grey. None without compression.
    pub fn compress(
        &self,
        bytes: &[u8],
        width: u32,
        height: u32,
    ) -> Result<Option<Vec<u8>>, image::ImageError> {
        let Some(quality) = self.jpeg_quality else {
            return Ok(None);
        };
        let mut encoded = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut encoded, quality).encode(
            bytes,
            width,
            height,
            image::ExtendedColorType::L8,
        )?;
        Ok(Some(
            image::load_from_memory_with_format(&encoded, image::ImageFormat::Jpeg)?
                .to_luma8()
                .into_raw(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn moments(values: &[f64]) -> (f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var)
    }

    #[test]
    fn poisson_gaussian_variance_is_gain_times_signal_plus_read_variance() {
        let sensor = SensorConfig {
            gain: 0.8,
            read_noise: 1.5,
            ..Default::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for level in [20.0f32, 100.0, 200.0] {
            let mut data = vec![level; 200_000];
            sensor.expose(&mut data, &mut rng);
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
        let (w, h) = (96u32, 64u32);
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
            .unwrap()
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
        assert_eq!(
            SensorConfig::default().compress(&bytes, w, h).unwrap(),
            None
        );
    }
}
