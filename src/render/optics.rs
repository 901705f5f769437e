//! What the lens and the mirror do to the light: the field of view's
//! boundary (a catadioptric mirror's rim, a fisheye's image circle), the
//! camera's own body seen in its mirror, vignetting, and defocus.

use crate::camera::{Camera, Pixel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Options of the optics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpticsConfig {
    /// The full field of view (degrees) of the mirror or lens: a ray more
    /// than half of it off the optical axis sees nothing (black). For a
    /// catadioptric camera this is the mirror's rim, whose image is the
    /// circle of the model's projection of those rays; for a fisheye, its
    /// image circle. None: every pixel the model can lift sees.
    #[serde(default)]
    pub field_of_view_deg: Option<f64>,
    /// Radius (px) of the dark disk at the image of the optical axis: the
    /// camera's own body, seen in its mirror. 0 for none.
    #[serde(default)]
    pub body_radius_px: f64,
    /// Grey level of that disk.
    #[serde(default = "default_body_level")]
    pub body_level: f64,
    /// Fall-off of light away from the optical axis.
    #[serde(default)]
    pub vignetting: Option<Vignetting>,
    /// Blur away from the focus distance.
    #[serde(default)]
    pub defocus: Option<DefocusConfig>,
}

fn default_body_level() -> f64 {
    20.0
}

impl Default for OpticsConfig {
    /// Nothing set.
    fn default() -> Self {
        Self {
            field_of_view_deg: None,
            body_radius_px: 0.0,
            body_level: default_body_level(),
            vignetting: None,
            defocus: None,
        }
    }
}

/// How light falls off away from the optical axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Vignetting {
    /// cos⁴ θ of the angle θ between a pixel's ray and the optical axis
    /// (natural vignetting of a thin lens; 0 beyond 90°, so meant for
    /// perspective lenses).
    Cos4,
    /// 1 + a₁ r² + a₂ r⁴ + …, clamped at 0, with r the distance (px) of
    /// the pixel from the image of the optical axis over `radius_px`.
    Polynomial {
        /// a₁, a₂, …
        coefficients: Vec<f64>,
        /// The radius at which r = 1 (px).
        radius_px: f64,
    },
}

/// Thin-lens defocus: an object at distance d (m, along the ray) is
/// blurred into a disk of diameter c = k |1/d − 1/d_f| px, drawn as the
/// Gaussian of the same variance (σ = c/4). For a thin lens k is the
/// aperture's diameter (m) times the focal length (px): an f = 900 px lens
/// at f/2.8 with an 8 mm focal length has an aperture of 2.9 mm, k = 2.6.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefocusConfig {
    /// d_f (m).
    pub focus_distance: f64,
    /// k (px m): the blur disk's diameter (px) per dioptre of defocus.
    pub circle_px_per_dioptre: f64,
}

/// The widest defocus blur drawn (σ, px); farther from focus stays at it.
pub const MAX_DEFOCUS_SIGMA: f64 = 8.0;

impl DefocusConfig {
    /// σ (px) of the blur of an object at `distance` (m; ∞ allowed).
    pub fn sigma(&self, distance: f64) -> f64 {
        let dioptres = (1.0 / distance - 1.0 / self.focus_distance).abs();
        (0.25 * self.circle_px_per_dioptre * dioptres).min(MAX_DEFOCUS_SIGMA)
    }
}

impl OpticsConfig {
    /// Whether anything is set that changes a fixed pixel's gain: the
    /// field of view, the body, vignetting.
    pub fn has_gain(&self) -> bool {
        self.field_of_view_deg.is_some() || self.body_radius_px > 0.0 || self.vignetting.is_some()
    }
}

/// The image of the optical axis (px): where the body disk and the
/// polynomial vignetting are centred.
pub fn axis_pixel(camera: &Camera) -> Option<Pixel> {
    camera.project(&Vector3::new(0.0, 0.0, 1.0)).ok()
}

/// The angle (rad) between the ray of `pixel` and the optical axis; None
/// where the pixel has no ray.
fn ray_angle(camera: &Camera, u: f64, v: f64) -> Option<f64> {
    let ray = camera.lift(&Pixel::new(u, v)).ok()?;
    Some(ray.x.hypot(ray.y).atan2(ray.z))
}

/// The vignetting factor at pixel (u, v).
pub fn vignetting_factor(camera: &Camera, vignetting: &Vignetting, u: f64, v: f64) -> f64 {
    match vignetting {
        Vignetting::Cos4 => match ray_angle(camera, u, v) {
            Some(theta) if theta < std::f64::consts::FRAC_PI_2 => theta.cos().powi(4),
            _ => 0.0,
        },
        Vignetting::Polynomial {
            coefficients,
            radius_px,
        } => {
            let Some(axis) = axis_pixel(camera) else {
                return 1.0;
            };
            let r2 = ((u - axis.x).powi(2) + (v - axis.y).powi(2)) / radius_px.powi(2);
            let mut power = 1.0;
            let mut factor = 1.0;
            for a in coefficients {
                power *= r2;
                factor += a * power;
            }
            factor.max(0.0)
        }
    }
}

/// The fixed per-pixel gain of the optics: a render's grey level v at
/// pixel i becomes v · gainᵢ + offsetᵢ, where gain is the fraction of
/// the pixel that sees through the field of view and outside the body,
/// times the vignetting at its centre, and offset is the fraction on the
/// body times its grey level.
#[derive(Debug, Clone)]
pub struct OpticalGain {
    /// Per pixel, row-major.
    pub gain: Vec<f32>,
    /// Per pixel, row-major.
    pub offset: Vec<f32>,
}

/// What a point of the image sees, for the coverage of the field of view
/// and the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    Scene,
    Nothing,
    Body,
}

impl OpticalGain {
    /// The gain of `config` through `camera`. A pixel whose four corners
    /// see alike (scene, nothing, or body) is taken as wholly so; the others
    /// average `samples` × `samples` points of their square.
    pub fn new(camera: &Camera, config: &OpticsConfig, samples: usize) -> Self {
        let size = camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let axis = axis_pixel(camera);
        let half_fov = config.field_of_view_deg.map(|f| 0.5 * f.to_radians());
        let seen = |u: f64, v: f64| -> Seen {
            if let Some(a) = axis {
                if (u - a.x).hypot(v - a.y) < config.body_radius_px {
                    return Seen::Body;
                }
            }
            match (half_fov, ray_angle(camera, u, v)) {
                (_, None) => Seen::Nothing,
                (Some(limit), Some(theta)) if theta > limit => Seen::Nothing,
                _ => Seen::Scene,
            }
        };
        use rayon::prelude::*;
        let corners: Vec<Seen> = (0..(h + 1) * (w + 1))
            .into_par_iter()
            .map(|i| {
                let (r, c) = (i / (w + 1), i % (w + 1));
                seen(c as f64 - 0.5, r as f64 - 0.5)
            })
            .collect();
        let per_pixel: Vec<(f32, f32)> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let (r, c) = (i / w, i % w);
                let at = |dr: usize, dc: usize| corners[(r + dr) * (w + 1) + c + dc];
                let first = at(0, 0);
                let (scene, body) = if [at(0, 1), at(1, 0), at(1, 1)].iter().all(|&s| s == first) {
                    (
                        f32::from(u8::from(first == Seen::Scene)),
                        f32::from(u8::from(first == Seen::Body)),
                    )
                } else {
                    let n = samples.max(1);
                    let (mut scene, mut body) = (0u32, 0u32);
                    for b in 0..n {
                        for a in 0..n {
                            let u = c as f64 + (a as f64 + 0.5) / n as f64 - 0.5;
                            let v = r as f64 + (b as f64 + 0.5) / n as f64 - 0.5;
                            match seen(u, v) {
                                Seen::Scene => scene += 1,
                                Seen::Body => body += 1,
                                Seen::Nothing => {}
                            }
                        }
                    }
                    let all = (n * n) as f32;
                    (scene as f32 / all, body as f32 / all)
                };
                let vignetting = config
                    .vignetting
                    .as_ref()
                    .map_or(1.0, |v| vignetting_factor(camera, v, c as f64, r as f64));
                (scene * vignetting as f32, body * config.body_level as f32)
            })
            .collect();
        let (gain, offset) = per_pixel.into_iter().unzip();
        Self { gain, offset }
    }

    /// Apply it to `values`, the pixels `first..` (row-major indices) of
    /// an image.
    pub fn apply(&self, first: usize, values: &mut [f32]) {
        let n = values.len();
        for ((v, g), o) in values
            .iter_mut()
            .zip(&self.gain[first..first + n])
            .zip(&self.offset[first..first + n])
        {
            *v = *v * g + o;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defocus_is_zero_at_the_focus_distance_and_grows_away_from_it() {
        let d = DefocusConfig {
            focus_distance: 2.0,
            circle_px_per_dioptre: 4.0,
        };
        assert_eq!(d.sigma(2.0), 0.0);
        // 1 m: |1 − 0.5| = 0.5 dioptre, c = 2 px, σ = 0.5 px.
        assert!((d.sigma(1.0) - 0.5).abs() < 1e-12);
        assert!((d.sigma(f64::INFINITY) - 0.5).abs() < 1e-12);
        assert!(d.sigma(0.5) > d.sigma(1.0));
        assert_eq!(d.sigma(1e-6), MAX_DEFOCUS_SIGMA);
    }

    #[test]
    fn polynomial_vignetting_follows_its_coefficients() {
        let camera = crate::testing::camera(0.0, 900.0);
        let v = Vignetting::Polynomial {
            coefficients: vec![-0.3, 0.05],
            radius_px: 500.0,
        };
        assert!((vignetting_factor(&camera, &v, 652.0, 511.0) - 1.0).abs() < 1e-12);
        // r = 1 at 500 px right of the axis: 1 − 0.3 + 0.05.
        assert!((vignetting_factor(&camera, &v, 1152.0, 511.0) - 0.75).abs() < 1e-9);
        // cos⁴ at 45° off the axis (900 px): 1/4.
        let c = vignetting_factor(&camera, &Vignetting::Cos4, 652.0 + 900.0, 511.0);
        assert!((c - 0.25).abs() < 1e-9, "{c}");
    }
}
