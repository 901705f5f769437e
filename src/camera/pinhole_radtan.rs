//! The pinhole camera with radial–tangential distortion (Brown–Conrady;
//! OpenCV `calibrateCamera` with k1, k2, p1, p2, k3; ROS `plumb_bob`;
//! Kalibr `pinhole` + `radtan`).

use super::radtan::{PixelMap, Radtan};
use super::{
    centre_u, centre_v, check_size, check_values, coefficient, d_parameters_through_focal, focal,
    Camera, CameraConfig, CentralCamera, ImageSize, InvalidCameraParameter, LiftError, NotVisible,
    Parameter, Pixel, Projection, RayLayout,
};
use nalgebra::{Matrix2, Matrix2x3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Plain parameters of [`PinholeRadtanCamera`]: K (px,
/// [`crate::conventions::pixel_centre`]) and the distortion coefficients in
/// OpenCV's order (k1, k2, p1, p2, k3), each 0 when absent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeRadtanParams {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Principal point column (px).
    pub u0: f64,
    /// Principal point row (px).
    pub v0: f64,
    /// Radial coefficient of r².
    #[serde(default)]
    pub k1: f64,
    /// Radial coefficient of r⁴.
    #[serde(default)]
    pub k2: f64,
    /// First tangential coefficient.
    #[serde(default)]
    pub p1: f64,
    /// Second tangential coefficient.
    #[serde(default)]
    pub p2: f64,
    /// Radial coefficient of r⁶.
    #[serde(default)]
    pub k3: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

const PARAMETERS: [Parameter; 9] = [
    focal("fu"),
    focal("fv"),
    centre_u(),
    centre_v(),
    coefficient("k1"),
    coefficient("k2"),
    coefficient("p1"),
    coefficient("p2"),
    coefficient("k3"),
];

const REGION: &str = "Z > 0, r² = (X² + Y²)/Z² below the first r² where R = 1 + k1 r² + k2 r⁴ + k3 r⁶ or d(r R)/dr falls to 1e-4 + 6 r (|p1| + |p2|), and below 1e6";

/// A validated pinhole-radtan camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeRadtanCamera {
    params: PinholeRadtanParams,
    distortion: Radtan,
}

impl PinholeRadtanCamera {
    /// The lift, its undistortion started from `start` when given
    /// ([`Radtan::undistort_near`]).
    fn lift_from(
        &self,
        pixel: &Pixel,
        start: Option<(f64, f64)>,
    ) -> Result<Vector3<f64>, LiftError> {
        let p = &self.params;
        let pixels = PixelMap::new(p.fu, 0.0, p.u0, p.fv, p.v0);
        let (x, y) =
            self.distortion
                .undistort_pixel(pixel, &pixels, start, "pinhole-radtan", REGION)?;
        Ok(Vector3::new(x, y, 1.0).normalize())
    }

    /// Validate `params` into a camera.
    pub fn new(params: PinholeRadtanParams) -> Result<Self, InvalidCameraParameter> {
        let p = &params;
        check_values(
            &PARAMETERS,
            &[p.fu, p.fv, p.u0, p.v0, p.k1, p.k2, p.p1, p.p2, p.k3],
        )?;
        check_size(p.width, p.height)?;
        Ok(Self {
            params,
            distortion: Radtan::new(p.k1, p.k2, p.p1, p.p2, p.k3),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PinholeRadtanParams {
        &self.params
    }

    fn is_distortion_free(&self) -> bool {
        let p = &self.params;
        [p.k1, p.k2, p.p1, p.p2, p.k3].iter().all(|&k| k == 0.0)
    }

    /// (x, y) = (X/Z, Y/Z), in the valid region.
    fn normalised(&self, p_camera: &Vector3<f64>) -> Result<(f64, f64), NotVisible> {
        let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) || p_camera.norm() == 0.0 {
            return Err(NotVisible::Degenerate { x, y, z });
        }
        if z <= 0.0 {
            return Err(NotVisible::BehindCentre {
                x,
                y,
                z,
                denominator: z,
            });
        }
        let (a, b) = (x / z, y / z);
        if !self.distortion.in_region(a, b) {
            return Err(NotVisible::OutsideModel {
                x,
                y,
                z,
                model: "pinhole-radtan",
                condition: REGION,
            });
        }
        Ok((a, b))
    }
}

impl CentralCamera for PinholeRadtanCamera {
    fn model(&self) -> &'static str {
        "pinhole-radtan"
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
        vec![p.fu, p.fv, p.u0, p.v0, p.k1, p.k2, p.p1, p.p2, p.k3]
    }

    fn with_values(&self, v: &[f64]) -> Result<Camera, InvalidCameraParameter> {
        check_values(&PARAMETERS, v)?;
        Ok(Arc::new(Self::new(PinholeRadtanParams {
            fu: v[0],
            fv: v[1],
            u0: v[2],
            v0: v[3],
            k1: v[4],
            k2: v[5],
            p1: v[6],
            p2: v[7],
            k3: v[8],
            ..self.params
        })?))
    }

    fn config(&self) -> CameraConfig {
        CameraConfig::PinholeRadtan(self.params)
    }

    /// ```text
    /// (x, y) = (X/Z, Y/Z),  (x_d, y_d) = radtan(x, y),  u = fu x_d + u0,  v = fv y_d + v0
    /// ```
    ///
    /// Valid where Z > 0 and (x, y) is in the distortion's valid region
    /// (the disc of `radtan`'s module doc, on which the distortion is one-to-
    /// one with singular values ≥ 1e-4).
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        let (x, y) = self.normalised(p_camera)?;
        let (xd, yd) = self.distortion.distort(x, y);
        let p = &self.params;
        Ok(Pixel::new(p.fu * xd + p.u0, p.fv * yd + p.v0))
    }

    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible> {
        let pixel = self.project(p_camera)?;
        let (x, y) = self.normalised(p_camera)?;
        let (xd, yd) = self.distortion.distort(x, y);
        let p = &self.params;
        let z = p_camera.z;
        let dm_dp = Matrix2x3::new(1.0 / z, 0.0, -x / z, 0.0, 1.0 / z, -y / z);
        let k = Matrix2::new(p.fu, 0.0, 0.0, p.fv);
        let d_point = k * self.distortion.d_point(x, y) * dm_dp;
        let d_parameters =
            d_parameters_through_focal((xd, yd), p.fu, p.fv, &Radtan::d_coefficients(x, y));
        Ok(Projection {
            pixel,
            d_point,
            d_parameters,
        })
    }

    /// (x_d, y_d) = ((u − u0)/fu, (v − v0)/fv), then (x, y) by Newton on
    /// the distortion (converged to 1e-12 in normalised units, inside the
    /// valid region), then (x, y, 1)/|(x, y, 1)|.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        self.lift_from(pixel, None)
    }

    /// Newton starts from `near`'s normalised point, (X, Y) / Z (no start
    /// when Z ≤ 0).
    fn lift_near(&self, pixel: &Pixel, near: &Vector3<f64>) -> Result<Vector3<f64>, LiftError> {
        let start = (near.z > 0.0).then(|| (near.x / near.z, near.y / near.z));
        self.lift_from(pixel, start)
    }

    fn sees_only_ahead(&self) -> bool {
        true
    }

    /// Without distortion, the unified model with ξ = 0.
    fn ray_layout(&self) -> RayLayout {
        let p = &self.params;
        let perspective = super::UnifiedParams {
            fu: p.fu,
            fv: p.fv,
            skew: 0.0,
            u0: p.u0,
            v0: p.v0,
            xi: 0.0,
            width: p.width,
            height: p.height,
        };
        match (
            self.is_distortion_free(),
            super::UnifiedCamera::new(perspective),
        ) {
            (true, Ok(camera)) => RayLayout::Unified(camera),
            _ => RayLayout::General,
        }
    }
}
