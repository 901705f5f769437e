//! The enhanced unified camera model, EUCM (Khomutenko, Garcia, Martinet
//! 2016; Kalibr `eucm`; basalt `eucm`): the unified model with its sphere
//! stretched into an ellipsoid by β.

use super::{
    centre_u, centre_v, check_size, check_values, d_parameters_through_focal,
    d_point_through_focal, focal, Camera, CameraConfig, CentralCamera, ImageSize,
    InvalidCameraParameter, LiftError, NotVisible, Parameter, Pixel, Projection, Start,
    ALPHA_SEARCH,
};
use nalgebra::{Matrix2, Matrix2x3, RowVector3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Plain parameters of [`EucmCamera`]: K (px,
/// [`crate::conventions::pixel_centre`]), α and β.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EucmParams {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Principal point column (px).
    pub u0: f64,
    /// Principal point row (px).
    pub v0: f64,
    /// The ellipsoid's share, in [0, 1].
    pub alpha: f64,
    /// The ellipsoid's shape, > 0 (1: a sphere, the unified model).
    pub beta: f64,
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
        name: "alpha",
        min: 0.0,
        max: 1.0,
        expected: "a finite α in [0, 1]",
        start: Start::Search(&ALPHA_SEARCH),
    },
    Parameter {
        name: "beta",
        min: 1e-9,
        max: f64::MAX,
        expected: "a finite β > 0",
        start: Start::Value(1.0),
    },
];

const REGION: &str = "Z > −w d with d = √(β (X² + Y²) + Z²) and w = α/(1 − α) for α ≤ ½, (1 − α)/α otherwise; for α > ½ the pixel's r² ≤ 1/(β (2α − 1))";

/// A validated EUCM camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EucmCamera {
    params: EucmParams,
    /// w of the valid region Z > −w d.
    w: f64,
}

impl EucmCamera {
    /// Validate `params` into a camera.
    pub fn new(params: EucmParams) -> Result<Self, InvalidCameraParameter> {
        let p = &params;
        check_values(&PARAMETERS, &[p.fu, p.fv, p.u0, p.v0, p.alpha, p.beta])?;
        check_size(p.width, p.height)?;
        let w = if p.alpha <= 0.5 {
            p.alpha / (1.0 - p.alpha)
        } else {
            (1.0 - p.alpha) / p.alpha
        };
        Ok(Self { params, w })
    }

    /// The parameters.
    pub fn params(&self) -> &EucmParams {
        &self.params
    }

    /// d and the denominator α d + (1 − α) Z, in the valid region.
    fn terms(&self, p_camera: &Vector3<f64>) -> Result<(f64, f64), NotVisible> {
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) || p_camera.norm() == 0.0 {
            return Err(NotVisible::Degenerate { x, y, z });
        }
        let (alpha, beta) = (self.params.alpha, self.params.beta);
        let d = (beta * (x * x + y * y) + z * z).sqrt();
        let denominator = alpha * d + (1.0 - alpha) * z;
        if z <= -self.w * d || denominator <= 0.0 {
            return Err(NotVisible::OutsideModel {
                x,
                y,
                z,
                model: "eucm",
                condition: REGION,
            });
        }
        Ok((d, denominator))
    }
}

impl CentralCamera for EucmCamera {
    fn model(&self) -> &'static str {
        "eucm"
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
        vec![p.fu, p.fv, p.u0, p.v0, p.alpha, p.beta]
    }

    fn with_values(&self, v: &[f64]) -> Result<Camera, InvalidCameraParameter> {
        check_values(&PARAMETERS, v)?;
        Ok(Arc::new(Self::new(EucmParams {
            fu: v[0],
            fv: v[1],
            u0: v[2],
            v0: v[3],
            alpha: v[4],
            beta: v[5],
            ..self.params
        })?))
    }

    fn config(&self) -> CameraConfig {
        CameraConfig::Eucm(self.params)
    }

    /// ```text
    /// d = √(β (X² + Y²) + Z²)
    /// u = fu X/(α d + (1 − α) Z) + u0,  v = fv Y/(α d + (1 − α) Z) + v0
    /// ```
    ///
    /// Valid where Z > −w d (see the module's region).
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        let (_, denominator) = self.terms(p_camera)?;
        let p = &self.params;
        Ok(Pixel::new(
            p.fu * p_camera.x / denominator + p.u0,
            p.fv * p_camera.y / denominator + p.v0,
        ))
    }

    /// With D = α d + (1 − α) Z and m = (X, Y)/D:
    ///
    /// ```text
    /// ∂d/∂P = (β X, β Y, Z)/d,  ∂D/∂P = α ∂d/∂P + (1 − α) e_z
    /// ∂m/∂P = ([I₂ 0] − m ∂D/∂P)/D
    /// ∂D/∂α = d − Z,  ∂D/∂β = α (X² + Y²)/(2d),  ∂m/∂θ = −m (∂D/∂θ)/D
    /// ```
    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible> {
        let pixel = self.project(p_camera)?;
        let (d, den) = self.terms(p_camera)?;
        let p = &self.params;
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        let m = Vector2::new(x / den, y / den);
        let d_d = RowVector3::new(p.beta * x, p.beta * y, z) / d;
        let d_den = d_d * p.alpha + RowVector3::new(0.0, 0.0, 1.0 - p.alpha);
        let dm_dp = (Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0) - m * d_den) / den;
        let d_point = d_point_through_focal(&dm_dp, p.fu, p.fv);
        let dm_dalpha = -m * (d - z) / den;
        let dm_dbeta = -m * (p.alpha * (x * x + y * y) / (2.0 * d)) / den;
        let d_parameters = d_parameters_through_focal(
            (m.x, m.y),
            p.fu,
            p.fv,
            &Matrix2::from_columns(&[dm_dalpha, dm_dbeta]),
        );
        Ok(Projection {
            pixel,
            d_point,
            d_parameters,
        })
    }

    /// Closed form (Khomutenko et al.): m = K⁻¹ (u, v), r² = |m|²,
    ///
    /// ```text
    /// m_z = (1 − β α² r²) / (α √(1 − (2α − 1) β r²) + 1 − α),  P ∝ (m_x, m_y, m_z)
    /// ```
    ///
    /// outside the model where α > ½ and r² > 1/(β (2α − 1)), or where P
    /// falls outside the projection's region.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        let (u, v) = (pixel.x, pixel.y);
        if !(u.is_finite() && v.is_finite()) {
            return Err(LiftError::NonFinite { u, v });
        }
        let p = &self.params;
        let outside = LiftError::OutsideModel {
            u,
            v,
            model: "eucm",
            condition: REGION,
        };
        let (mx, my) = ((u - p.u0) / p.fu, (v - p.v0) / p.fv);
        let r2 = mx * mx + my * my;
        let root = 1.0 - (2.0 * p.alpha - 1.0) * p.beta * r2;
        if root < 0.0 {
            return Err(outside);
        }
        let mz = (1.0 - p.beta * p.alpha * p.alpha * r2) / (p.alpha * root.sqrt() + 1.0 - p.alpha);
        let ray = Vector3::new(mx, my, mz);
        let norm = ray.norm();
        let d = (p.beta * r2 + mz * mz).sqrt();
        if !(norm.is_finite() && norm > 0.0) || mz <= -self.w * d {
            return Err(outside);
        }
        Ok(ray / norm)
    }

    fn sees_only_ahead(&self) -> bool {
        self.w <= 0.0
    }
}
