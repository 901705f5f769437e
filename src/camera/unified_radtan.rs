//! The unified model with radial–tangential distortion of its normalised
//! plane (Mei and Rives 2007; Kalibr `omni` + `radtan`; OpenCV `omnidir`
//! with K, ξ, D = (k1, k2, p1, p2)).

use super::radtan::{PixelMap, Radtan};
use super::unified::{lambda, normalised_from_point, normalised_jacobians};
use super::{
    centre_u, centre_v, check_size, check_values, coefficient, focal, skew, Camera, CameraConfig,
    CentralCamera, ImageSize, InvalidCameraParameter, LiftError, NotVisible, Parameter, Pixel,
    Projection, Start, XI_SEARCH,
};
use nalgebra::{Dyn, Matrix2, OMatrix, Vector3, U2};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Plain parameters of [`UnifiedRadtanCamera`]: K with skew (px,
/// [`crate::conventions::pixel_centre`]), ξ, and (k1, k2, p1, p2) in
/// OpenCV omnidir's and Kalibr's order, each 0 when absent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnifiedRadtanParams {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Skew (px); 0 for square pixel grids.
    #[serde(default)]
    pub skew: f64,
    /// Principal point column (px).
    pub u0: f64,
    /// Principal point row (px).
    pub v0: f64,
    /// Mirror parameter ξ ≥ 0.
    pub xi: f64,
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
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

const PARAMETERS: [Parameter; 10] = [
    focal("fu"),
    focal("fv"),
    skew(),
    centre_u(),
    centre_v(),
    Parameter {
        name: "xi",
        min: 0.0,
        max: f64::MAX,
        expected: "a finite ξ ≥ 0",
        start: Start::Search(&XI_SEARCH),
    },
    coefficient("k1"),
    coefficient("k2"),
    coefficient("p1"),
    coefficient("p2"),
];

const REGION: &str = "the unified model's (Z + ξρ > 0, and Z/ρ ≥ −1/ξ for ξ > 1), and (x, y) of eq. (1) in the distortion's region (r² below the first r² where R = 1 + k1 r² + k2 r⁴ or d(r R)/dr falls to 1e-4 + 6 r (|p1| + |p2|), and below 1e6)";

/// A validated unified-radtan camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnifiedRadtanCamera {
    params: UnifiedRadtanParams,
    distortion: Radtan,
}

impl UnifiedRadtanCamera {
    /// Validate `params` into a camera.
    pub fn new(params: UnifiedRadtanParams) -> Result<Self, InvalidCameraParameter> {
        check_values(&PARAMETERS, &values(&params))?;
        check_size(params.width, params.height)?;
        let p = &params;
        Ok(Self {
            params,
            distortion: Radtan::new(p.k1, p.k2, p.p1, p.p2, 0.0),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &UnifiedRadtanParams {
        &self.params
    }

    /// Eq. (1)'s (x, y), D and ρ, in the distortion's region.
    fn normalised(&self, p_camera: &Vector3<f64>) -> Result<(f64, f64, f64, f64), NotVisible> {
        let m = normalised_from_point(self.params.xi, p_camera)?;
        if !self.distortion.in_region(m.0, m.1) {
            return Err(NotVisible::OutsideModel {
                x: p_camera.x,
                y: p_camera.y,
                z: p_camera.z,
                model: "unified-radtan",
                condition: REGION,
            });
        }
        Ok(m)
    }

    /// The lift, its undistortion started from `start` when given
    /// ([`Radtan::undistort_near`]).
    fn lift_from(
        &self,
        pixel: &Pixel,
        start: Option<(f64, f64)>,
    ) -> Result<Vector3<f64>, LiftError> {
        let p = &self.params;
        let pixels = PixelMap::new(p.fu, p.skew, p.u0, p.fv, p.v0);
        let (x, y) =
            self.distortion
                .undistort_pixel(pixel, &pixels, start, "unified-radtan", REGION)?;
        let (u, v) = (pixel.x, pixel.y);
        let r2 = x * x + y * y;
        let l = lambda(p.xi, r2).ok_or(LiftError::Unliftable { u, v, r2, xi: p.xi })?;
        Ok(Vector3::new(l * x, l * y, l - p.xi))
    }
}

fn values(p: &UnifiedRadtanParams) -> [f64; 10] {
    [p.fu, p.fv, p.skew, p.u0, p.v0, p.xi, p.k1, p.k2, p.p1, p.p2]
}

impl CentralCamera for UnifiedRadtanCamera {
    fn model(&self) -> &'static str {
        "unified-radtan"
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
        values(&self.params).to_vec()
    }

    fn with_values(&self, v: &[f64]) -> Result<Camera, InvalidCameraParameter> {
        check_values(&PARAMETERS, v)?;
        Ok(Arc::new(Self::new(UnifiedRadtanParams {
            fu: v[0],
            fv: v[1],
            skew: v[2],
            u0: v[3],
            v0: v[4],
            xi: v[5],
            k1: v[6],
            k2: v[7],
            p1: v[8],
            p2: v[9],
            ..self.params
        })?))
    }

    fn config(&self) -> CameraConfig {
        CameraConfig::UnifiedRadtan(self.params)
    }

    /// Eq. (1), then the distortion, then K:
    ///
    /// ```text
    /// (x, y) = (X, Y)/(Z + ξρ),  (x_d, y_d) = radtan(x, y),
    /// u = fu x_d + s y_d + u0,  v = fv y_d + v0
    /// ```
    ///
    /// Valid where the unified model is and (x, y) lies in the
    /// distortion's region.
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        let (x, y, _, _) = self.normalised(p_camera)?;
        let (xd, yd) = self.distortion.distort(x, y);
        let p = &self.params;
        Ok(Pixel::new(p.fu * xd + p.skew * yd + p.u0, p.fv * yd + p.v0))
    }

    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible> {
        let pixel = self.project(p_camera)?;
        let m = self.normalised(p_camera)?;
        let (x, y) = (m.0, m.1);
        let p = &self.params;
        let (dm_dp, dm_dxi) = normalised_jacobians(p.xi, p_camera, m);
        let (xd, yd) = self.distortion.distort(x, y);
        let k = Matrix2::new(p.fu, p.skew, 0.0, p.fv);
        let kd = k * self.distortion.d_point(x, y);
        let mut d_parameters = OMatrix::<f64, U2, Dyn>::zeros(10);
        d_parameters[(0, 0)] = xd;
        d_parameters[(1, 1)] = yd;
        d_parameters[(0, 2)] = yd;
        d_parameters[(0, 3)] = 1.0;
        d_parameters[(1, 4)] = 1.0;
        d_parameters.column_mut(5).copy_from(&(kd * dm_dxi));
        let dk = k * Radtan::d_coefficients(x, y);
        d_parameters.columns_mut(6, 4).copy_from(&dk.columns(0, 4));
        Ok(Projection {
            pixel,
            d_point: kd * dm_dp,
            d_parameters,
        })
    }

    /// K⁻¹, then (x, y) by Newton on the distortion (converged to 1e-12 in
    /// normalised units, inside its region), then eq. (3).
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        self.lift_from(pixel, None)
    }

    /// Newton starts from `near`'s undistorted point, (X, Y) / (Z + ξ)
    /// (no start when Z + ξ ≤ 0: the ray has no such point).
    fn lift_near(&self, pixel: &Pixel, near: &Vector3<f64>) -> Result<Vector3<f64>, LiftError> {
        let w = near.z + self.params.xi;
        let start = (w > 0.0).then(|| (near.x / w, near.y / w));
        self.lift_from(pixel, start)
    }

    fn sees_only_ahead(&self) -> bool {
        self.params.xi == 0.0
    }
}
