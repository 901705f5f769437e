//! The Kannala–Brandt fisheye model with four coefficients, KB4 (Kannala
//! and Brandt 2006; OpenCV `fisheye`; Kalibr `pinhole` + `equi`; basalt
//! `kb4`), valid beyond 90° from the optical axis.

use super::{
    centre_u, centre_v, check_size, check_values, coefficient, d_parameters_through_focal,
    d_point_through_focal, focal, Camera, CameraConfig, CentralCamera, ImageSize,
    InvalidCameraParameter, LiftError, NotVisible, Parameter, Pixel, Projection, MIN_RADIAL_SLOPE,
};
use nalgebra::{Matrix2x3, Matrix2x4, RowVector3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

/// Plain parameters of [`KannalaBrandtCamera`]: K (px,
/// [`crate::conventions::pixel_centre`]) and k1…k4 of r(θ), each 0 when
/// absent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KannalaBrandtParams {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Principal point column (px).
    pub u0: f64,
    /// Principal point row (px).
    pub v0: f64,
    /// Coefficient of θ³.
    #[serde(default)]
    pub k1: f64,
    /// Coefficient of θ⁵.
    #[serde(default)]
    pub k2: f64,
    /// Coefficient of θ⁷.
    #[serde(default)]
    pub k3: f64,
    /// Coefficient of θ⁹.
    #[serde(default)]
    pub k4: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

const PARAMETERS: [Parameter; 8] = [
    focal("fu"),
    focal("fv"),
    centre_u(),
    centre_v(),
    coefficient("k1"),
    coefficient("k2"),
    coefficient("k3"),
    coefficient("k4"),
];

const REGION: &str = "θ = atan2(√(X² + Y²), Z) below θ_max, the first θ in (0, π] where \
     r'(θ) falls to 1e-4, and below π";

/// Newton steps the inverse of r(θ) may take.
const MAX_ITERATIONS: usize = 100;
/// Its convergence test: the Newton step |r(θ) − r_d| / r'(θ) ≤ this (rad),
/// or the residual at the rounding floor of r_d.
const TOLERANCE: f64 = 1e-12;
/// Below this share of ρ, √(X² + Y²) is treated as the optical axis in the
/// Jacobian (its terms cancel there; the limit is exact to O(r²)).
const AXIS: f64 = 1e-7;

/// A validated KB4 camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KannalaBrandtCamera {
    params: KannalaBrandtParams,
    /// The largest valid θ (exclusive).
    theta_max: f64,
}

impl KannalaBrandtCamera {
    /// Validate `params` into a camera.
    pub fn new(params: KannalaBrandtParams) -> Result<Self, InvalidCameraParameter> {
        let p = &params;
        check_values(
            &PARAMETERS,
            &[p.fu, p.fv, p.u0, p.v0, p.k1, p.k2, p.k3, p.k4],
        )?;
        check_size(p.width, p.height)?;
        let mut camera = Self {
            params,
            theta_max: PI,
        };
        // The first θ where r'(θ) falls to MIN_RADIAL_SLOPE: a scan, then bisection.
        let steps = 4096;
        for i in 1..=steps {
            let theta = PI * i as f64 / steps as f64;
            if camera.d_radius(theta) <= MIN_RADIAL_SLOPE {
                let (mut lo, mut hi) = (PI * (i - 1) as f64 / steps as f64, theta);
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    if camera.d_radius(mid) > MIN_RADIAL_SLOPE {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                camera.theta_max = lo;
                break;
            }
        }
        Ok(camera)
    }

    /// The parameters.
    pub fn params(&self) -> &KannalaBrandtParams {
        &self.params
    }

    /// The largest angle from the optical axis the camera sees (rad,
    /// exclusive).
    pub fn theta_max(&self) -> f64 {
        self.theta_max
    }

    /// r(θ) = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸).
    fn radius(&self, theta: f64) -> f64 {
        let p = &self.params;
        let t2 = theta * theta;
        theta * (1.0 + t2 * (p.k1 + t2 * (p.k2 + t2 * (p.k3 + t2 * p.k4))))
    }

    /// r'(θ) = 1 + 3 k1 θ² + 5 k2 θ⁴ + 7 k3 θ⁶ + 9 k4 θ⁸.
    fn d_radius(&self, theta: f64) -> f64 {
        let p = &self.params;
        let t2 = theta * theta;
        1.0 + t2 * (3.0 * p.k1 + t2 * (5.0 * p.k2 + t2 * (7.0 * p.k3 + t2 * 9.0 * p.k4)))
    }

    /// θ and r = √(X² + Y²), in the valid region.
    fn angle(&self, p_camera: &Vector3<f64>) -> Result<(f64, f64), NotVisible> {
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        let rho = p_camera.norm();
        if !(rho.is_finite() && rho > 0.0) {
            return Err(NotVisible::Degenerate { x, y, z });
        }
        let r = x.hypot(y);
        let theta = r.atan2(z);
        if theta >= self.theta_max {
            return Err(NotVisible::OutsideModel {
                x,
                y,
                z,
                model: "kannala-brandt",
                condition: REGION,
            });
        }
        Ok((theta, r))
    }

    /// The lift ([`CentralCamera::lift`]), Newton started at `start` when
    /// it lies in (0, θ_max), else at min(r_d, θ_max / 2).
    fn lift_from(&self, pixel: &Pixel, start: Option<f64>) -> Result<Vector3<f64>, LiftError> {
        let (u, v) = (pixel.x, pixel.y);
        if !(u.is_finite() && v.is_finite()) {
            return Err(LiftError::NonFinite { u, v });
        }
        let p = &self.params;
        let (mx, my) = ((u - p.u0) / p.fu, (v - p.v0) / p.fv);
        let rd = mx.hypot(my);
        if rd == 0.0 {
            return Ok(Vector3::z());
        }
        let outside = LiftError::OutsideModel {
            u,
            v,
            model: "kannala-brandt",
            condition: REGION,
        };
        if rd >= self.radius(self.theta_max) {
            return Err(outside);
        }
        let (mut lo, mut hi) = (0.0, self.theta_max);
        // False for NaN.
        let mut theta = match start {
            Some(theta) if theta > lo && theta < hi => theta,
            _ => rd.min(0.5 * (lo + hi)),
        };
        let mut residual = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            residual = self.radius(theta) - rd;
            let slope = self.d_radius(theta);
            if residual.abs() <= TOLERANCE * slope || residual.abs() <= 4.0 * f64::EPSILON * rd {
                let (sin, cos) = theta.sin_cos();
                return Ok(Vector3::new(sin * mx / rd, sin * my / rd, cos));
            }
            if residual > 0.0 {
                hi = theta;
            } else {
                lo = theta;
            }
            let newton = theta - residual / slope;
            theta = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        Err(LiftError::NotConverged {
            u,
            v,
            model: "kannala-brandt",
            iterations: MAX_ITERATIONS,
            residual: residual.abs(),
        })
    }
}

impl CentralCamera for KannalaBrandtCamera {
    fn model(&self) -> &'static str {
        "kannala-brandt"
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
        vec![p.fu, p.fv, p.u0, p.v0, p.k1, p.k2, p.k3, p.k4]
    }

    fn with_values(&self, v: &[f64]) -> Result<Camera, InvalidCameraParameter> {
        check_values(&PARAMETERS, v)?;
        Ok(Arc::new(Self::new(KannalaBrandtParams {
            fu: v[0],
            fv: v[1],
            u0: v[2],
            v0: v[3],
            k1: v[4],
            k2: v[5],
            k3: v[6],
            k4: v[7],
            ..self.params
        })?))
    }

    fn config(&self) -> CameraConfig {
        CameraConfig::KannalaBrandt(self.params)
    }

    /// ```text
    /// θ = atan2(√(X² + Y²), Z),  r(θ) = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)
    /// u = fu r(θ) X/√(X² + Y²) + u0,  v = fv r(θ) Y/√(X² + Y²) + v0
    /// ```
    ///
    /// Valid for θ < θ_max: the first θ in (0, π] where r'(θ) falls to
    /// 1e-4 (`MIN_RADIAL_SLOPE`), or π.
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        let (theta, r) = self.angle(p_camera)?;
        let p = &self.params;
        // r(θ)/r → 1/Z on the axis.
        let scale = if r > 0.0 {
            self.radius(theta) / r
        } else {
            1.0 / p_camera.z
        };
        Ok(Pixel::new(
            p.fu * scale * p_camera.x + p.u0,
            p.fv * scale * p_camera.y + p.v0,
        ))
    }

    /// With s = r(θ)/r and m = s (X, Y):
    ///
    /// ```text
    /// ∂θ/∂P = (Z X/r, Z Y/r, −r)/ρ²,  ∂s/∂P = (r'(θ) ∂θ/∂P − s ∂r/∂P)/r
    /// ∂m/∂P = s [I₂ 0] + (X, Y)ᵀ ∂s/∂P,  ∂m/∂k_i = (X, Y) θ^(2i+1)/r
    /// ```
    ///
    /// and on the axis (r < 1e-7 ρ) the limit ∂m/∂P = [I₂ −(X, Y)ᵀ/Z]/Z.
    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible> {
        let pixel = self.project(p_camera)?;
        let (theta, r) = self.angle(p_camera)?;
        let p = &self.params;
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        let rho2 = p_camera.norm_squared();
        let (m, dm_dp, powers) = if r > AXIS * rho2.sqrt() {
            let s = self.radius(theta) / r;
            let d_theta = RowVector3::new(z * x / r, z * y / r, -r) / rho2;
            let d_r = RowVector3::new(x / r, y / r, 0.0);
            let d_s = (d_theta * self.d_radius(theta) - d_r * s) / r;
            let dm = Matrix2x3::new(s, 0.0, 0.0, 0.0, s, 0.0)
                + Matrix2x3::from_rows(&[d_s * x, d_s * y]);
            let t2 = theta * theta;
            let t3 = theta * t2;
            let powers = [t3 / r, t3 * t2 / r, t3 * t2 * t2 / r, t3 * t2 * t2 * t2 / r];
            ((s * x, s * y), dm, powers)
        } else {
            let dm = Matrix2x3::new(1.0 / z, 0.0, -x / (z * z), 0.0, 1.0 / z, -y / (z * z));
            ((x / z, y / z), dm, [0.0; 4])
        };
        // ∂m/∂k_i = (X, Y) θ^(2i+3)/r.
        let dm_dk = Matrix2x4::from_fn(|row, i| [x, y][row] * powers[i]);
        let d_parameters = d_parameters_through_focal(m, p.fu, p.fv, &dm_dk);
        let d_point = d_point_through_focal(&dm_dp, p.fu, p.fv);
        Ok(Projection {
            pixel,
            d_point,
            d_parameters,
        })
    }

    /// (m_x, m_y) = K⁻¹ (u, v), r_d = |m|, θ with r(θ) = r_d by Newton
    /// safeguarded by bisection on [0, θ_max) (r is increasing there),
    /// converged when the Newton step is at most 1e-12 rad or the residual
    /// is at the rounding floor of r_d; then (sin θ m/r_d, cos θ).
    /// Pixels with r_d ≥ r(θ_max) are outside the model.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        self.lift_from(pixel, None)
    }

    /// Newton starts from `near`'s angle to the axis, atan2(|(X, Y)|, Z).
    fn lift_near(&self, pixel: &Pixel, near: &Vector3<f64>) -> Result<Vector3<f64>, LiftError> {
        self.lift_from(pixel, Some(near.x.hypot(near.y).atan2(near.z)))
    }

    fn sees_only_ahead(&self) -> bool {
        self.theta_max <= FRAC_PI_2
    }
}
