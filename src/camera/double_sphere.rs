//! The double sphere model (Usenko, Demmel, Cremers 2018; Kalibr `ds`;
//! basalt `ds`): a point is projected on a first unit sphere, shifted by ξ
//! onto a second one, then through a pinhole shifted by α/(1 − α).

use super::{
    centre_u, centre_v, check_size, check_values, d_parameters_through_focal,
    d_point_through_focal, focal, Camera, CameraConfig, CentralCamera, ImageSize,
    InvalidCameraParameter, LiftError, NotVisible, Parameter, Pixel, Projection, Start,
    ALPHA_SEARCH, DS_XI_SEARCH,
};
use nalgebra::{Matrix2, Matrix2x3, RowVector3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Plain parameters of [`DoubleSphereCamera`]: K (px,
/// [`crate::conventions::pixel_centre`]), ξ and α.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoubleSphereParams {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Principal point column (px).
    pub u0: f64,
    /// Principal point row (px).
    pub v0: f64,
    /// The shift between the two spheres, in (−1, 1).
    pub xi: f64,
    /// The pinhole's share, in [0, 1].
    pub alpha: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

const PARAMETERS: [Parameter; 6] = [
    focal("fu"),
    focal("fv"),
    centre_u(),
    centre_v(),
    Parameter {
        name: "xi",
        min: -1.0 + 1e-9,
        max: 1.0 - 1e-9,
        expected: "a finite ξ in (−1, 1)",
        start: Start::Search(&DS_XI_SEARCH),
    },
    Parameter {
        name: "alpha",
        min: 0.0,
        max: 1.0,
        expected: "a finite α in [0, 1]",
        start: Start::Search(&ALPHA_SEARCH),
    },
];

const REGION: &str = "Z > −w₂ d₁ with w₁ = α/(1 − α) for α ≤ ½, (1 − α)/α otherwise, and w₂ = (w₁ + ξ)/√(2 w₁ ξ + ξ² + 1); for α > ½ the pixel's r² ≤ 1/(2α − 1)";

/// A validated double sphere camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoubleSphereCamera {
    params: DoubleSphereParams,
    /// w₂ of the valid region Z > −w₂ d₁.
    w2: f64,
}

impl DoubleSphereCamera {
    /// Validate `params` into a camera.
    pub fn new(params: DoubleSphereParams) -> Result<Self, InvalidCameraParameter> {
        let p = &params;
        check_values(&PARAMETERS, &[p.fu, p.fv, p.u0, p.v0, p.xi, p.alpha])?;
        check_size(p.width, p.height)?;
        let w1 = if p.alpha <= 0.5 {
            p.alpha / (1.0 - p.alpha)
        } else {
            (1.0 - p.alpha) / p.alpha
        };
        let w2 = (w1 + p.xi) / (2.0 * w1 * p.xi + p.xi * p.xi + 1.0).sqrt();
        Ok(Self { params, w2 })
    }

    /// The parameters.
    pub fn params(&self) -> &DoubleSphereParams {
        &self.params
    }

    /// d₁, ζ = ξ d₁ + Z, d₂ and the denominator α d₂ + (1 − α) ζ, in the
    /// valid region.
    fn terms(&self, p_camera: &Vector3<f64>) -> Result<(f64, f64, f64, f64), NotVisible> {
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        let d1 = p_camera.norm();
        if !(d1.is_finite() && d1 > 0.0) {
            return Err(NotVisible::Degenerate { x, y, z });
        }
        let (xi, alpha) = (self.params.xi, self.params.alpha);
        let zeta = xi * d1 + z;
        let d2 = (x * x + y * y + zeta * zeta).sqrt();
        let denominator = alpha * d2 + (1.0 - alpha) * zeta;
        if z <= -self.w2 * d1 || denominator <= 0.0 {
            return Err(NotVisible::OutsideModel {
                x,
                y,
                z,
                model: "double-sphere",
                condition: REGION,
            });
        }
        Ok((d1, zeta, d2, denominator))
    }
}

impl CentralCamera for DoubleSphereCamera {
    fn model(&self) -> &'static str {
        "double-sphere"
    }

    fn size(&self) -> ImageSize {
        ImageSize {
            width: self.params.width,
            height: self.params.height,
        }
    }

    fn parameters(&self) -> &'static [Parameter] {
        &PARAMETERS
    }

    fn values(&self) -> Vec<f64> {
        let p = &self.params;
        vec![p.fu, p.fv, p.u0, p.v0, p.xi, p.alpha]
    }

    fn with_values(&self, v: &[f64]) -> Result<Camera, InvalidCameraParameter> {
        check_values(&PARAMETERS, v)?;
        Ok(Arc::new(Self::new(DoubleSphereParams {
            fu: v[0],
            fv: v[1],
            u0: v[2],
            v0: v[3],
            xi: v[4],
            alpha: v[5],
            ..self.params
        })?))
    }

    fn config(&self) -> CameraConfig {
        CameraConfig::DoubleSphere(self.params)
    }

    /// ```text
    /// d₁ = |P|,  ζ = ξ d₁ + Z,  d₂ = √(X² + Y² + ζ²)
    /// u = fu X/(α d₂ + (1 − α) ζ) + u0,  v = fv Y/(α d₂ + (1 − α) ζ) + v0
    /// ```
    ///
    /// Valid where Z > −w₂ d₁ (see the module's region).
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        let (_, _, _, denominator) = self.terms(p_camera)?;
        let p = &self.params;
        Ok(Pixel::new(
            p.fu * p_camera.x / denominator + p.u0,
            p.fv * p_camera.y / denominator + p.v0,
        ))
    }

    /// With D = α d₂ + (1 − α) ζ and m = (X, Y)/D:
    ///
    /// ```text
    /// ∂ζ/∂P = ξ P/d₁ + e_z,  ∂d₂/∂P = (X, Y, 0)/d₂ + (ζ/d₂) ∂ζ/∂P
    /// ∂D/∂P = α ∂d₂/∂P + (1 − α) ∂ζ/∂P,  ∂m/∂P = ([I₂ 0] − m ∂D/∂P)/D
    /// ∂D/∂ξ = d₁ (α ζ/d₂ + 1 − α),  ∂D/∂α = d₂ − ζ,  ∂m/∂θ = −m (∂D/∂θ)/D
    /// ```
    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible> {
        let pixel = self.project(p_camera)?;
        let (d1, zeta, d2, den) = self.terms(p_camera)?;
        let p = &self.params;
        let (x, y) = (p_camera.x, p_camera.y);
        let m = Vector2::new(x / den, y / den);
        let d_zeta = (p_camera * (p.xi / d1) + Vector3::z()).transpose();
        let d_d2 = RowVector3::new(x, y, 0.0) / d2 + d_zeta * (zeta / d2);
        let d_den = d_d2 * p.alpha + d_zeta * (1.0 - p.alpha);
        let dm_dp = (Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0) - m * d_den) / den;
        let d_point = d_point_through_focal(&dm_dp, p.fu, p.fv);
        let dm_dxi = -m * (d1 * (p.alpha * zeta / d2 + 1.0 - p.alpha)) / den;
        let dm_dalpha = -m * (d2 - zeta) / den;
        let d_parameters = d_parameters_through_focal(
            (m.x, m.y),
            p.fu,
            p.fv,
            &Matrix2::from_columns(&[dm_dxi, dm_dalpha]),
        );
        Ok(Projection {
            pixel,
            d_point,
            d_parameters,
        })
    }

    /// Closed form (Usenko et al., eqs. 47–50): m = K⁻¹ (u, v), r² = |m|²,
    ///
    /// ```text
    /// m_z = (1 − α² r²) / (α √(1 − (2α − 1) r²) + 1 − α)
    /// P = (m_z ξ + √(m_z² + (1 − ξ²) r²)) / (m_z² + r²) (m_x, m_y, m_z) − (0, 0, ξ)
    /// ```
    ///
    /// outside the model where α > ½ and r² > 1/(2α − 1), or where P falls
    /// outside the projection's region.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        let (u, v) = (pixel.x, pixel.y);
        if !(u.is_finite() && v.is_finite()) {
            return Err(LiftError::NonFinite { u, v });
        }
        let p = &self.params;
        let outside = LiftError::OutsideModel {
            u,
            v,
            model: "double-sphere",
            condition: REGION,
        };
        let (mx, my) = ((u - p.u0) / p.fu, (v - p.v0) / p.fv);
        let r2 = mx * mx + my * my;
        let root = 1.0 - (2.0 * p.alpha - 1.0) * r2;
        if root < 0.0 {
            return Err(outside);
        }
        let mz = (1.0 - p.alpha * p.alpha * r2) / (p.alpha * root.sqrt() + 1.0 - p.alpha);
        let discriminant = mz * mz + (1.0 - p.xi * p.xi) * r2;
        if discriminant < 0.0 {
            return Err(outside);
        }
        let k = (mz * p.xi + discriminant.sqrt()) / (mz * mz + r2);
        let ray = Vector3::new(k * mx, k * my, k * mz - p.xi);
        let norm = ray.norm();
        if !(norm.is_finite() && norm > 0.0) || ray.z <= -self.w2 * norm {
            return Err(outside);
        }
        Ok(ray / norm)
    }

    fn sees_only_ahead(&self) -> bool {
        self.w2 <= 0.0
    }
}
