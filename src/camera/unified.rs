//! The unified central projection model (Geyer and Daniilidis; paper §II-A).

use super::{
    centre_u, centre_v, check_size, check_values, focal, skew, Camera, CameraConfig, CentralCamera,
    ImageSize, InvalidCameraParameter, LiftError, NotVisible, Parameter, Pixel, Projection,
    RayLayout, Start, XI_SEARCH,
};
use nalgebra::{Dyn, Matrix2x3, Matrix3, OMatrix, Vector3, U2};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

/// The parameters of [`UnifiedCamera`], in the order of
/// [`CentralCamera::values`].
const PARAMETERS: [Parameter; 6] = [
    focal("fu"),
    focal("fv"),
    skew(),
    centre_u(),
    centre_v(),
    Parameter {
        name: "xi",
        min: 0.0,
        max: f64::MAX,
        expected: "a finite ξ ≥ 0 (0: perspective, 1: parabolic)",
        start: Start::Search(&XI_SEARCH),
    },
];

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
        let p = &params;
        check_values(&PARAMETERS, &[p.fu, p.fv, p.skew, p.u0, p.v0, p.xi])?;
        check_size(p.width, p.height)?;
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

    /// The pixel x_i = K (x, y, 1)ᵀ of the normalised point (x, y), eq.
    /// (1)'s last step: the inverse of
    /// [`UnifiedCamera::normalised_from_pixel`].
    pub fn pixel_from_normalised(&self, x: f64, y: f64) -> Pixel {
        let p = &self.params;
        Pixel::new(p.fu * x + p.skew * y + p.u0, p.fv * y + p.v0)
    }

    /// The ray through `pixel` unnormalised, (x, y, [`UnifiedCamera::ray_z`])
    /// with (x, y) = K⁻¹ x_i: [`CentralCamera::lift`]'s direction without
    /// its root and division; `None` where the lift fails.
    pub fn unnormalised_ray(&self, pixel: &Pixel) -> Option<Vector3<f64>> {
        let (x, y) = self.normalised_from_pixel(pixel);
        Some(Vector3::new(x, y, self.ray_z(x, y)?))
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

    /// A bound on the norm of the Hessian of [`UnifiedCamera::ray_z`] over
    /// the normalised points with x² + y² ≤ `r2_max`, for 0 ≤ ξ ≤ 1 (where
    /// `ray_z` is smooth everywhere); `None` for ξ > 1 or a `r2_max` that is
    /// not finite and non-negative.
    ///
    /// `ray_z` = G(r²) with G(q) = 1 − ξ (1 + q) / (ξ + s), s = √(1 + (1 − ξ²) q),
    /// so its Hessian 2G′ I + 4G″ (x, y)(x, y)ᵀ has the eigenvalues 2G′ and
    /// 2G′ + 4 q G″. Their largest magnitude is taken over 4096 steps of
    /// q ∈ [0, `r2_max`] (G′ and G″ in closed form) and widened by a
    /// quarter: both are smooth and vary over the scale of q ~ 1, far
    /// coarser than the steps (`the_ray_z_hessian_bound_holds_over_the_disc`).
    pub fn ray_z_hessian_bound(&self, r2_max: f64) -> Option<f64> {
        let xi = self.params.xi;
        if !(0.0..=1.0).contains(&xi) || !(0.0..f64::INFINITY).contains(&r2_max) {
            return None;
        }
        let a = 1.0 - xi * xi;
        let eigenvalues = |q: f64| -> (f64, f64) {
            let s = (1.0 + a * q).sqrt();
            let (d, n) = (xi + s, 1.0 + q);
            // G′ = −ξ P / D², P = D − N s′ with s′ = a / (2s), P′ = N a² / (4s³).
            let ds = a / (2.0 * s);
            let p = d - n * ds;
            let dp = n * a * a / (4.0 * s * s * s);
            let g1 = -xi * p / (d * d);
            let g2 = -xi * (dp * d - 2.0 * p * ds) / (d * d * d);
            (2.0 * g1, 2.0 * g1 + 4.0 * q * g2)
        };
        const STEPS: u32 = 4096;
        let largest = (0..=STEPS)
            .map(|i| {
                let (tangential, radial) = eigenvalues(r2_max * f64::from(i) / f64::from(STEPS));
                tangential.abs().max(radial.abs())
            })
            .fold(0.0, f64::max);
        largest.is_finite().then_some(1.25 * largest)
    }

    /// How far the bilinear blend of [`UnifiedCamera::ray_z`] over a block
    /// of pixels can miss it anywhere in the image, for 0 ≤ ξ ≤ 1 (None
    /// otherwise): [`UnifiedCamera::ray_z_hessian_bound`] over the largest
    /// r² of the image, at a corner of the pixels' span [−½, width − ½] ×
    /// [−½, height − ½] ([`crate::conventions::pixel_centre`]; r² is convex
    /// in the pixel, the normalised point being affine in it).
    pub fn ray_z_blend_bound(&self) -> Option<RayZBlendBound> {
        let (w, h) = (f64::from(self.params.width), f64::from(self.params.height));
        let r2_max = [
            (-0.5, -0.5),
            (w - 0.5, -0.5),
            (-0.5, h - 0.5),
            (w - 0.5, h - 0.5),
        ]
        .iter()
        .map(|&(u, v)| {
            let (x, y) = self.normalised_from_pixel(&Pixel::new(u, v));
            x * x + y * y
        })
        .fold(0.0, f64::max);
        let k_inverse = self.k_inverse();
        Some(RayZBlendBound {
            hessian: self.ray_z_hessian_bound(r2_max)?,
            along_u: k_inverse.fixed_view::<2, 1>(0, 0).norm_squared(),
            along_v: k_inverse.fixed_view::<2, 1>(0, 1).norm_squared(),
        })
    }

    /// (x, y) of eq. (1) with D = Z + ξρ and ρ ([`normalised_from_point`]).
    fn normalised_from_point(
        &self,
        p_camera: &Vector3<f64>,
    ) -> Result<(f64, f64, f64, f64), NotVisible> {
        normalised_from_point(self.params.xi, p_camera)
    }

    /// λ of eq. (3) at r² = x² + y² ([`lambda`]).
    fn lambda(&self, r2: f64) -> Option<f64> {
        lambda(self.params.xi, r2)
    }
}

/// How far the bilinear blend of [`UnifiedCamera::ray_z`] from the
/// corners of a block of pixels can miss it inside the block
/// ([`UnifiedCamera::ray_z_blend_bound`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayZBlendBound {
    /// [`UnifiedCamera::ray_z_hessian_bound`] over the image.
    hessian: f64,
    /// |∂(x, y)/∂u|² and |∂(x, y)/∂v|²: the squared step of the normalised
    /// point per pixel along u and v (the columns of K⁻¹).
    along_u: f64,
    along_v: f64,
}

impl RayZBlendBound {
    /// The bound over a block `bu` × `bv` pixels wide: the blend misses
    /// ray_z by at most (bu² |z_uu| + bv² |z_vv|) / 8, with |z_uu| ≤
    /// hessian |∂(x, y)/∂u|² (and so for v).
    pub fn over(&self, bu: f64, bv: f64) -> f64 {
        self.hessian * (bu * bu * self.along_u + bv * bv * self.along_v) / 8.0
    }
}

/// (x, y) of eq. (1), D = Z + ξρ and ρ = |P| of `p_camera`, or why it has no
/// image: D ≤ 0, or ξ > 1 and Z/ρ < −1/ξ (beyond the fold).
pub(crate) fn normalised_from_point(
    xi: f64,
    p_camera: &Vector3<f64>,
) -> Result<(f64, f64, f64, f64), NotVisible> {
    let (x, y, z) = (p_camera.x, p_camera.y, p_camera.z);
    let rho = p_camera.norm();
    if !(rho.is_finite() && rho > 0.0) {
        return Err(NotVisible::Degenerate { x, y, z });
    }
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
    Ok((x / denominator, y / denominator, denominator, rho))
}

/// ∂(x, y)/∂P and ∂(x, y)/∂ξ of eq. (1) at P, given (x, y), D and ρ from
/// [`normalised_from_point`]:
///
/// ```text
/// ∂D/∂P = ξ P/ρ + e_z,  ∂m/∂P = (I₂ₓ₃ − m ∂D/∂P) / D,  ∂m/∂ξ = −m ρ / D
/// ```
pub(crate) fn normalised_jacobians(
    xi: f64,
    p_camera: &Vector3<f64>,
    (x, y, denominator, rho): (f64, f64, f64, f64),
) -> (Matrix2x3<f64>, nalgebra::Vector2<f64>) {
    let dd_dp = (p_camera * (xi / rho) + Vector3::z()).transpose();
    let dm_dp = (Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
        - nalgebra::Vector2::new(x, y) * dd_dp)
        / denominator;
    (
        dm_dp,
        nalgebra::Vector2::new(-x * rho / denominator, -y * rho / denominator),
    )
}

/// λ of eq. (3) at r² = x² + y², `None` where 1 + (1 − ξ²) r² < 0.
pub(crate) fn lambda(xi: f64, r2: f64) -> Option<f64> {
    let discriminant = 1.0 + (1.0 - xi * xi) * r2;
    if discriminant.is_nan() || discriminant < 0.0 || !r2.is_finite() {
        return None;
    }
    Some((xi + discriminant.sqrt()) / (r2 + 1.0))
}

impl CentralCamera for UnifiedCamera {
    fn model(&self) -> &'static str {
        "unified"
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
        vec![p.fu, p.fv, p.skew, p.u0, p.v0, p.xi]
    }

    fn with_values(&self, values: &[f64]) -> Result<Camera, InvalidCameraParameter> {
        check_values(&PARAMETERS, values)?;
        let p = UnifiedParams {
            fu: values[0],
            fv: values[1],
            skew: values[2],
            u0: values[3],
            v0: values[4],
            xi: values[5],
            ..self.params
        };
        Ok(Arc::new(Self::new(p)?))
    }

    fn config(&self) -> CameraConfig {
        CameraConfig::Unified(self.params)
    }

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
        let (x, y, _, _) = self.normalised_from_point(p_camera)?;
        let pixel = self.pixel_from_normalised(x, y);
        if pixel.x.is_finite() && pixel.y.is_finite() {
            Ok(pixel)
        } else {
            Err(NotVisible::Degenerate {
                x: p_camera.x,
                y: p_camera.y,
                z: p_camera.z,
            })
        }
    }

    /// With m = (x, y) of eq. (1) and its derivatives from
    /// `normalised_jacobians`:
    ///
    /// ```text
    /// ∂u/∂P = fu ∂x/∂P + s ∂y/∂P,  ∂v/∂P = fv ∂y/∂P
    /// ∂u/∂(fu, fv, s, u0, v0) = (x, 0, y, 1, 0),  ∂v/∂… = (0, y, 0, 0, 1)
    /// ```
    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible> {
        let pixel = self.project(p_camera)?;
        let m = self.normalised_from_point(p_camera)?;
        let (x, y) = (m.0, m.1);
        let p = &self.params;
        let (dm_dp, dm_dxi) = normalised_jacobians(p.xi, p_camera, m);
        let d_point = Matrix2x3::from_rows(&[
            dm_dp.row(0) * p.fu + dm_dp.row(1) * p.skew,
            dm_dp.row(1) * p.fv,
        ]);
        let (dx_dxi, dy_dxi) = (dm_dxi.x, dm_dxi.y);
        let mut d_parameters = OMatrix::<f64, U2, Dyn>::zeros(6);
        d_parameters[(0, 0)] = x;
        d_parameters[(0, 2)] = y;
        d_parameters[(0, 3)] = 1.0;
        d_parameters[(0, 5)] = p.fu * dx_dxi + p.skew * dy_dxi;
        d_parameters[(1, 1)] = y;
        d_parameters[(1, 4)] = 1.0;
        d_parameters[(1, 5)] = p.fv * dy_dxi;
        Ok(Projection {
            pixel,
            d_point,
            d_parameters,
        })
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

    fn sees_only_ahead(&self) -> bool {
        self.params.xi == 0.0
    }

    fn ray_layout(&self) -> RayLayout {
        RayLayout::Unified(*self)
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_ray_z_hessian_bound_holds_over_the_disc() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for xi in [0.0, 0.2, 0.5, 0.8, 0.95, 1.0] {
            let camera = UnifiedCamera::new(UnifiedParams {
                fu: 300.0,
                fv: 300.0,
                skew: 0.0,
                u0: 320.0,
                v0: 240.0,
                xi,
                width: 640,
                height: 480,
            })
            .unwrap();
            let r2_max = 9.0;
            let bound = camera.ray_z_hessian_bound(r2_max).unwrap();
            let z = |x: f64, y: f64| camera.ray_z(x, y).unwrap();
            let h = 1e-4;
            let mut largest: f64 = 0.0;
            for _ in 0..20_000 {
                let (r, t) = (
                    rng.random_range(0.0..r2_max.sqrt() - h),
                    rng.random_range(0.0..6.3),
                );
                let (x, y) = (r * f64::cos(t), r * f64::sin(t));
                let zxx = (z(x + h, y) - 2.0 * z(x, y) + z(x - h, y)) / (h * h);
                let zyy = (z(x, y + h) - 2.0 * z(x, y) + z(x, y - h)) / (h * h);
                let zxy = (z(x + h, y + h) - z(x + h, y - h) - z(x - h, y + h) + z(x - h, y - h))
                    / (4.0 * h * h);
                let hessian = nalgebra::Matrix2::new(zxx, zxy, zxy, zyy);
                let norm = hessian.symmetric_eigenvalues().abs().max();
                assert!(norm <= bound, "ξ = {xi} at ({x}, {y}): {norm} > {bound}");
                largest = largest.max(norm);
            }
            // Tight: the quarter of slack, and no more than a little besides.
            if xi > 0.0 {
                assert!(
                    bound <= 1.3 * largest,
                    "ξ = {xi}: {bound} against {largest}"
                );
            } else {
                assert_eq!(bound, 0.0);
            }
        }
        let fold = UnifiedCamera::new(UnifiedParams {
            fu: 300.0,
            fv: 300.0,
            skew: 0.0,
            u0: 320.0,
            v0: 240.0,
            xi: 1.2,
            width: 640,
            height: 480,
        })
        .unwrap();
        assert_eq!(fold.ray_z_hessian_bound(1.0), None);
    }

    /// The blend of ray_z from a block's four corners misses it by no more
    /// than the bound, in blocks all over the image (to its outermost
    /// corners, where r² is largest); a bound a quarter as large is broken
    /// there, so it is not loose; a camera with ξ > 1 has none.
    #[test]
    fn the_blend_of_ray_z_over_a_block_stays_within_its_bound() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for xi in [0.3, 0.8, 1.0] {
            let camera = camera(xi, 250.0);
            let blend = camera.ray_z_blend_bound().unwrap();
            let z = |u: f64, v: f64| camera.unnormalised_ray(&Pixel::new(u, v)).unwrap().z;
            let mut worst_share: f64 = 0.0;
            for side in [8.0, 64.0] {
                for _ in 0..2000 {
                    let (bu, bv) = (side, side * 0.75);
                    let u0 = rng.random_range(-0.5..=1303.5 - bu);
                    let v0 = rng.random_range(-0.5..=1021.5 - bv);
                    let corners = [
                        z(u0, v0),
                        z(u0 + bu, v0),
                        z(u0, v0 + bv),
                        z(u0 + bu, v0 + bv),
                    ];
                    let bound = blend.over(bu, bv);
                    for _ in 0..20 {
                        let (a, b) = (rng.random_range(0.0..=1.0), rng.random_range(0.0..=1.0));
                        let blended = corners[0] * (1.0 - a) * (1.0 - b)
                            + corners[1] * a * (1.0 - b)
                            + corners[2] * (1.0 - a) * b
                            + corners[3] * a * b;
                        let miss = (blended - z(u0 + a * bu, v0 + b * bv)).abs();
                        assert!(miss <= bound, "ξ = {xi}: {miss} > {bound}");
                        worst_share = worst_share.max(miss / bound);
                    }
                }
            }
            assert!(
                worst_share > 0.25,
                "ξ = {xi}: at most {worst_share} of the bound"
            );
        }
        assert_eq!(camera(1.2, 250.0).ray_z_blend_bound(), None);
    }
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
                let back = cam.pixel_from_normalised(x, y);
                assert!((back - pixel).norm() < 1e-9, "ξ = {xi}, ({u}, {v}): {back}");
                match (cam.lift(&pixel), cam.ray_z(x, y)) {
                    (Ok(lifted), Some(z)) => {
                        let ray = Vector3::new(x, y, z);
                        assert_eq!(cam.unnormalised_ray(&pixel), Some(ray));
                        // Same direction, same sense.
                        assert!(
                            (ray.normalize() - lifted).norm() < 1e-12,
                            "ξ = {xi}, ({u}, {v})"
                        );
                    }
                    (Err(_), None) => {
                        assert!(xi > 1.0);
                        assert_eq!(cam.unnormalised_ray(&pixel), None);
                    }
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
