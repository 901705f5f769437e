//! The unified central projection model (Geyer and Daniilidis; paper §II-A).

use super::{CentralCamera, ImageSize, LiftError, NotVisible, Pixel};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Plain parameters of the unified model, as read from a file: K of the
/// paper (fu, fv, skew = α_uv, u0, v0, in pixels,
/// [`crate::conventions::pixel_centre`]) and the mirror parameter ξ.
/// Validated into a [`UnifiedCamera`] by [`UnifiedCamera::new`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnifiedParams {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Skew α_uv (px); 0 for square pixel grids.
    #[serde(default)]
    pub skew: f64,
    /// Principal point column (px).
    pub u0: f64,
    /// Principal point row (px).
    pub v0: f64,
    /// Mirror parameter ξ ≥ 0: 0 is a perspective camera, 1 a parabolic
    /// catadioptric one.
    pub xi: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

/// An invalid camera parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("camera parameter `{field}` = {value} is invalid: expected {expected}")]
pub struct InvalidCameraParameter {
    /// The parameter's name.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

/// A validated unified camera: finite K with fu, fv > 0, ξ ≥ 0, non-empty image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnifiedCamera {
    params: UnifiedParams,
    /// 1/fu and 1/fv, for [`UnifiedCamera::normalised_from_pixel`]: a
    /// product instead of a division (within an ulp of it), on every
    /// lifted point.
    inverse_focal: (f64, f64),
}

impl UnifiedCamera {
    /// Validate `params` into a camera.
    pub fn new(params: UnifiedParams) -> Result<Self, InvalidCameraParameter> {
        let check = |field: &'static str, value: f64, ok: bool, expected: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(InvalidCameraParameter {
                    field,
                    value,
                    expected,
                })
            }
        };
        let p = &params;
        check("fu", p.fu, p.fu > 0.0, "a finite focal length > 0 px")?;
        check("fv", p.fv, p.fv > 0.0, "a finite focal length > 0 px")?;
        check("skew", p.skew, true, "a finite skew in px")?;
        check("u0", p.u0, true, "a finite principal point column in px")?;
        check("v0", p.v0, true, "a finite principal point row in px")?;
        check(
            "xi",
            p.xi,
            p.xi >= 0.0,
            "a finite ξ ≥ 0 (0: perspective, 1: parabolic)",
        )?;
        let w = p.width as f64;
        check("width", w, p.width > 0, "an image width ≥ 1 px")?;
        let h = p.height as f64;
        check("height", h, p.height > 0, "an image height ≥ 1 px")?;
        Ok(Self {
            params,
            inverse_focal: (1.0 / p.fu, 1.0 / p.fv),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &UnifiedParams {
        &self.params
    }

    /// The mirror parameter ξ.
    pub fn xi(&self) -> f64 {
        self.params.xi
    }

    /// The collineation matrix K of §II-A.
    pub fn k(&self) -> Matrix3<f64> {
        let p = &self.params;
        Matrix3::new(p.fu, p.skew, p.u0, 0.0, p.fv, p.v0, 0.0, 0.0, 1.0)
    }

    /// K⁻¹, which takes (u, v, 1) to the normalised (x, y, 1) of eq. (2):
    /// the matrix form of [`UnifiedCamera::normalised_from_pixel`], for
    /// callers that compose it with other linear maps.
    pub fn k_inverse(&self) -> Matrix3<f64> {
        let p = &self.params;
        let (inverse_fu, inverse_fv) = self.inverse_focal;
        // y = (v − v0)/fv, x = (u − u0 − s y)/fu.
        Matrix3::new(
            inverse_fu,
            -p.skew / (p.fu * p.fv),
            (p.skew * p.v0 / p.fv - p.u0) / p.fu,
            0.0,
            inverse_fv,
            -p.v0 / p.fv,
            0.0,
            0.0,
            1.0,
        )
    }

    /// The point x = K⁻¹ x_i on the normalised plane, eq. (2).
    pub fn normalised_from_pixel(&self, pixel: &Pixel) -> (f64, f64) {
        let p = &self.params;
        let (inverse_fu, inverse_fv) = self.inverse_focal;
        let y = (pixel.y - p.v0) * inverse_fv;
        let x = (pixel.x - p.u0 - p.skew * y) * inverse_fu;
        (x, y)
    }

    /// The third coordinate of the ray through the normalised point (x, y)
    /// when its first two are x and y: eq. (3) lifts it to
    /// X_m = λ (x, y, 1 − ξ/λ) with λ > 0 (ξ ≥ 0), so (x, y, 1 − ξ/λ) is the
    /// same ray, unnormalised; 1 for a perspective camera. `None` where
    /// [`CentralCamera::lift`] fails. The renderer stores this one number
    /// per pixel corner instead of the whole ray.
    pub fn ray_z(&self, x: f64, y: f64) -> Option<f64> {
        if self.params.xi == 0.0 {
            // 1 − 0/λ with λ = 1/√(1 + r²) > 0: exactly 1, no root needed.
            return (x * x + y * y).is_finite().then_some(1.0);
        }
        let lambda = self.lambda(x * x + y * y)?;
        Some(1.0 - self.params.xi / lambda)
    }

    /// λ of eq. (3) at r² = x² + y², `None` where 1 + (1 − ξ²) r² < 0.
    fn lambda(&self, r2: f64) -> Option<f64> {
        let xi = self.params.xi;
        let discriminant = 1.0 + (1.0 - xi * xi) * r2;
        if discriminant.is_nan() || discriminant < 0.0 || !r2.is_finite() {
            return None;
        }
        Some((xi + discriminant.sqrt()) / (r2 + 1.0))
    }
}

impl CentralCamera for UnifiedCamera {
    /// Eq. (1) then x_i = K x:
    ///
    /// ```text
    /// ρ = |X|,  x = X / (Z + ξρ),  y = Y / (Z + ξρ),  (u, v, 1)ᵀ = K (x, y, 1)ᵀ
    /// ```
    ///
    /// Not visible where Z + ξρ ≤ 0 and, for ξ > 1, beyond the fold
    /// Z/ρ < −1/ξ, so that [`CentralCamera::lift`] inverts it everywhere it is
    /// defined. Never returns a non-finite pixel.
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        let rho = p_camera.norm();
        if !(rho.is_finite() && rho > 0.0) {
            return Err(NotVisible::Degenerate { x, y, z });
        }
        let xi = self.params.xi;
        let denominator = z + xi * rho;
        if denominator <= 0.0 {
            return Err(NotVisible::BehindCentre {
                x,
                y,
                z,
                denominator,
            });
        }
        let cos_angle = z / rho;
        if xi > 1.0 && cos_angle * xi < -1.0 {
            return Err(NotVisible::BeyondFold { cos_angle, xi });
        }
        let (xn, yn) = (x / denominator, y / denominator);
        let p = &self.params;
        let pixel = Pixel::new(p.fu * xn + p.skew * yn + p.u0, p.fv * yn + p.v0);
        if pixel.x.is_finite() && pixel.y.is_finite() {
            Ok(pixel)
        } else {
            Err(NotVisible::Degenerate { x, y, z })
        }
    }

    /// Eqs. (2)–(3):
    ///
    /// ```text
    /// (x, y, 1)ᵀ = K⁻¹ (u, v, 1)ᵀ,  r² = x² + y²
    /// λ = (ξ + √(1 + (1 − ξ²) r²)) / (r² + 1)
    /// X_m = (λx, λy, λ − ξ)
    /// ```
    ///
    /// Fails with [`LiftError::Unliftable`] where 1 + (1 − ξ²) r² < 0.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        if !(pixel.x.is_finite() && pixel.y.is_finite()) {
            return Err(LiftError::NonFinite {
                u: pixel.x,
                v: pixel.y,
            });
        }
        let xi = self.params.xi;
        let (x, y) = self.normalised_from_pixel(pixel);
        let r2 = x * x + y * y;
        let lambda = self.lambda(r2).ok_or(LiftError::Unliftable {
            u: pixel.x,
            v: pixel.y,
            r2,
            xi,
        })?;
        Ok(Vector3::new(lambda * x, lambda * y, lambda - xi))
    }

    fn size(&self) -> ImageSize {
        ImageSize {
            width: self.params.width,
            height: self.params.height,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::conformance;

    fn camera(xi: f64, f: f64) -> UnifiedCamera {
        UnifiedCamera::new(UnifiedParams {
            fu: f,
            fv: f * 1.01,
            skew: 0.5,
            u0: 652.0,
            v0: 511.0,
            xi,
            width: 1304,
            height: 1022,
        })
        .unwrap()
    }

    #[test]
    fn k_inverse_inverts_k_and_normalises_pixels() {
        let camera = camera(0.5, 300.0);
        let identity = camera.k_inverse() * camera.k();
        assert!(
            (identity - Matrix3::identity()).abs().max() < 1e-15,
            "{identity}"
        );
        for (u, v) in [(0.0, 0.0), (652.0, 511.0), (1303.5, -0.5), (-200.0, 3000.0)] {
            let (x, y) = camera.normalised_from_pixel(&Pixel::new(u, v));
            let m = camera.k_inverse() * Vector3::new(u, v, 1.0);
            assert!((m - Vector3::new(x, y, 1.0)).norm() < 1e-14, "({u}, {v})");
        }
    }

    #[test]
    fn round_trips_for_paper_mirror_parameters() {
        for xi in [0.0, 0.5, 1.0, 1.5] {
            conformance::check_round_trips(&camera(xi, 300.0));
        }
    }

    #[test]
    fn the_ray_from_ray_z_is_the_lifted_ray() {
        for xi in [0.0, 0.5, 1.0, 1.5] {
            let cam = camera(xi, 300.0);
            for (u, v) in [(652.0, 511.0), (0.0, 0.0), (1303.5, 200.25), (40.0, 1000.0)] {
                let pixel = Pixel::new(u, v);
                let (x, y) = cam.normalised_from_pixel(&pixel);
                match (cam.lift(&pixel), cam.ray_z(x, y)) {
                    (Ok(lifted), Some(z)) => {
                        let ray = Vector3::new(x, y, z);
                        // Same direction, same sense.
                        assert!(
                            (ray.normalize() - lifted).norm() < 1e-12,
                            "ξ = {xi}, ({u}, {v})"
                        );
                    }
                    (Err(_), None) => assert!(xi > 1.0),
                    (l, z) => panic!("ξ = {xi}, ({u}, {v}): lift {l:?}, ray_z {z:?}"),
                }
            }
        }
    }

    #[test]
    fn perspective_reduces_to_pinhole() {
        let cam = camera(0.0, 900.0);
        let p = Vector3::new(0.3, -0.2, 2.0);
        let px = cam.project(&p).unwrap();
        let expected = cam.k() * (p / p.z);
        assert!((px.x - expected.x).abs() < 1e-12 && (px.y - expected.y).abs() < 1e-12);
    }

    #[test]
    fn behind_perspective_camera_is_not_visible() {
        let cam = camera(0.0, 900.0);
        let err = cam.project(&Vector3::new(0.1, 0.1, -1.0)).unwrap_err();
        assert!(matches!(err, NotVisible::BehindCentre { .. }));
        assert!(matches!(
            cam.project(&Vector3::zeros()),
            Err(NotVisible::Degenerate { .. })
        ));
    }

    #[test]
    fn parabolic_sees_behind_the_image_plane() {
        let cam = camera(1.0, 303.0);
        let p = Vector3::new(1.0, 0.0, -0.5);
        let px = cam.project(&p).unwrap();
        let back = cam.lift(&px).unwrap();
        assert!((back - p.normalize()).norm() < 1e-12);
    }

    #[test]
    fn beyond_the_fold_is_not_visible_for_xi_above_one() {
        let cam = camera(1.5, 300.0);
        // Z/ρ = −0.9 < −1/1.5.
        let p = Vector3::new((1.0f64 - 0.81).sqrt(), 0.0, -0.9);
        assert!(matches!(
            cam.project(&p),
            Err(NotVisible::BeyondFold { .. })
        ));
    }

    #[test]
    fn outside_mirror_is_unliftable() {
        let cam = camera(1.5, 300.0);
        // r² > 1/(ξ² − 1) = 0.8: x = 1 (r² ≈ 1).
        let err = cam.lift(&Pixel::new(652.0 + 300.0, 511.0)).unwrap_err();
        match err {
            LiftError::Unliftable { r2, xi, .. } => {
                assert!((r2 - 1.0).abs() < 1e-12);
                assert_eq!(xi, 1.5);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(cam.lift(&Pixel::new(f64::NAN, 0.0)).is_err());
    }

    #[test]
    fn invalid_parameters_are_rejected_with_field() {
        let mut p = *camera(0.0, 900.0).params();
        p.xi = -0.1;
        let err = UnifiedCamera::new(p).unwrap_err();
        assert_eq!(err.field, "xi");
        assert!(err.to_string().contains("ξ ≥ 0"), "{err}");
        p.xi = 0.0;
        p.fu = f64::NAN;
        assert_eq!(UnifiedCamera::new(p).unwrap_err().field, "fu");
        p.fu = 900.0;
        p.fv = 0.0;
        assert_eq!(UnifiedCamera::new(p).unwrap_err().field, "fv");
    }
}
