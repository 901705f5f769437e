//! The test kit every [`CentralCamera`] must pass, and the example cameras
//! of every model it runs on:
//!
//! * `project` inverts `lift` over the whole image (to [`PIXEL_TOLERANCE`]),
//!   and `lift` inverts `project` over every visible direction (to
//!   [`DIRECTION_TOLERANCE`]);
//! * the Jacobians of `project` with respect to the point and to the
//!   intrinsics equal central finite differences (to [`JACOBIAN_TOLERANCE`],
//!   relative);
//! * what lies outside the valid region is an error, never a NaN;
//! * `lift_near` lifts what `lift` does, whatever ray it is told.
//!
//! Each check counts its samples and fails below a minimum, so that it
//! cannot pass vacuously.

use super::Camera;
use super::{CameraConfig, CentralCamera, Pixel};
use super::{
    DoubleSphereParams, EucmParams, KannalaBrandtParams, PinholeRadtanParams, UnifiedParams,
    UnifiedRadtanParams,
};
use nalgebra::Vector3;

/// Largest pixel error (px) allowed for project(lift(pixel)).
pub const PIXEL_TOLERANCE: f64 = 1e-9;
/// Largest direction error allowed for lift(project(X)), and for |lift| − 1.
pub const DIRECTION_TOLERANCE: f64 = 1e-10;
/// Largest relative difference between an analytic Jacobian column and its
/// central finite difference.
pub const JACOBIAN_TOLERANCE: f64 = 1e-6;
/// Below this size (px per unit of the variable) a Jacobian column is
/// compared absolutely, to [`JACOBIAN_TOLERANCE`] times it.
pub const JACOBIAN_FLOOR: f64 = 1.0;
/// The rounding error of one projection, in units in the last place of the
/// pixel: a central difference with step h is also allowed this many ulps
/// over 2h (about 1e-6 px per unit for a 600 px pixel and h = 3e-7).
pub const PROJECTION_ULPS: f64 = 16.0;

/// Run both round trips on a dense grid; panics with the first failure.
/// Each direction must have at least 100 valid samples.
pub fn check_round_trips(camera: &dyn CentralCamera) {
    let size = camera.size();
    let mut lifted = 0usize;
    let steps = 60;
    for i in 0..=steps {
        for j in 0..=steps {
            // From edge to edge, edges included.
            let u = -0.5 + size.width as f64 * i as f64 / steps as f64;
            let v = -0.5 + size.height as f64 * j as f64 / steps as f64;
            let pixel = Pixel::new(u, v);
            let Ok(ray) = camera.lift(&pixel) else {
                continue;
            };
            lifted += 1;
            assert!(
                (ray.norm() - 1.0).abs() < DIRECTION_TOLERANCE,
                "{}: lift({pixel}) = {ray} is not a unit vector",
                camera.model()
            );
            let back = camera.project(&ray).unwrap_or_else(|e| {
                panic!(
                    "{}: lift({pixel}) = {ray} does not project back: {e}",
                    camera.model()
                )
            });
            assert!(
                (back - pixel).norm() < PIXEL_TOLERANCE,
                "{}: project(lift({pixel})) = {back}, error {:e} px",
                camera.model(),
                (back - pixel).norm()
            );
        }
    }
    assert!(
        lifted >= 100,
        "{}: only {lifted} pixels lifted",
        camera.model()
    );

    let mut projected = 0usize;
    let n = 90;
    for direction in directions(n) {
        for scale in [0.01, 1.0, 250.0] {
            let Ok(pixel) = camera.project(&(direction * scale)) else {
                continue;
            };
            projected += 1;
            assert!(pixel.x.is_finite() && pixel.y.is_finite());
            let back = camera.lift(&pixel).unwrap_or_else(|e| {
                panic!(
                    "{}: project({direction}) = {pixel} does not lift back: {e}",
                    camera.model()
                )
            });
            // An absolute tolerance on the unit direction, the same at the
            // principal point as at the image's corners.
            assert!(
                (back - direction).norm() < DIRECTION_TOLERANCE,
                "{}: lift(project({direction})) = {back}, error {:e}",
                camera.model(),
                (back - direction).norm()
            );
        }
    }
    assert!(
        projected >= 100,
        "{}: only {projected} directions projected",
        camera.model()
    );
}

/// Unit directions over the whole sphere, both poles included: `n` + 1
/// polar angles times 2`n` azimuths.
fn directions(n: usize) -> impl Iterator<Item = Vector3<f64>> {
    (0..=n).flat_map(move |i| {
        let polar = std::f64::consts::PI * i as f64 / n as f64;
        (0..2 * n).map(move |j| {
            let azimuth = std::f64::consts::PI * j as f64 / n as f64;
            Vector3::new(
                polar.sin() * azimuth.cos(),
                polar.sin() * azimuth.sin(),
                polar.cos(),
            )
        })
    })
}

/// The derivative at 0 of `f`, whose value there is `f0`, and the step it
/// was taken with: the five-point central difference (error O(h⁴): near the
/// edge of a distortion's region the third derivative reaches 1e5 px per
/// unit³, too much for the three-point difference's O(h²)) with the largest
/// of h, h/2, h/4 whose ±2 steps are valid; else the three-point one with
/// step h; at a bound of the region (ξ = 0, α = 0), a one-sided difference
/// of second order; `None` where neither side has two valid steps.
fn derivative(
    f: impl Fn(f64) -> Option<nalgebra::Vector2<f64>>,
    f0: nalgebra::Vector2<f64>,
    h: f64,
) -> Option<(nalgebra::Vector2<f64>, f64)> {
    for scale in [1.0, 0.5, 0.25] {
        if let (Some(a), Some(b), Some(a2), Some(b2)) =
            (f(scale), f(-scale), f(2.0 * scale), f(-2.0 * scale))
        {
            let step = scale * h;
            return Some(((8.0 * (a - b) - (a2 - b2)) / (12.0 * step), step));
        }
    }
    let numeric = match (f(1.0), f(-1.0)) {
        (Some(a), Some(b)) => (a - b) / (2.0 * h),
        (Some(a), None) => (4.0 * a - 3.0 * f0 - f(2.0)?) / (2.0 * h),
        (None, Some(b)) => (3.0 * f0 - 4.0 * b + f(-2.0)?) / (2.0 * h),
        (None, None) => return None,
    };
    Some((numeric, h))
}

/// Whether `a` equals the finite difference `n`, taken with step `h` at
/// `pixel`, to [`JACOBIAN_TOLERANCE`] relative to the larger of |n| and
/// [`JACOBIAN_FLOOR`], plus the difference's rounding error
/// ([`PROJECTION_ULPS`] ulps of the pixel over 2h).
fn close(a: nalgebra::Vector2<f64>, n: nalgebra::Vector2<f64>, pixel: &Pixel, h: f64) -> bool {
    let ulp = f64::EPSILON * pixel.x.abs().max(pixel.y.abs()).max(1.0);
    let rounding = PROJECTION_ULPS * ulp / (2.0 * h);
    (a - n).norm() <= JACOBIAN_TOLERANCE * n.norm().max(JACOBIAN_FLOOR) + rounding
}

/// The Jacobians of `project` against central finite differences, at points
/// in every visible direction; panics with the first mismatch. At least 100
/// points must be checked.
pub fn check_jacobians(camera: &dyn CentralCamera) {
    let values = camera.values();
    let mut checked = 0usize;
    for (k, direction) in directions(24).enumerate() {
        // Points at depths from 0.3 to 3 (the result does not depend on it
        // in theory; the arithmetic does).
        let p = direction * (0.3 + (k % 7) as f64 * 0.45);
        let Ok(projection) = camera.project_with_jacobians(&p) else {
            continue;
        };
        // Only points within an image diagonal of the image's centre: far
        // off it (a pinhole's near-horizon points reach 1e19 px, a mirror's
        // near-fold ones 1e5 px per unit of ξ) a finite difference is all
        // rounding or truncation.
        let size = camera.size();
        let (w, h) = (f64::from(size.width), f64::from(size.height));
        let from_centre = projection.pixel - Pixel::new(0.5 * w, 0.5 * h);
        if from_centre.norm() > w.hypot(h) {
            continue;
        }
        assert!(
            projection
                .d_point
                .iter()
                .chain(projection.d_parameters.iter())
                .all(|v| v.is_finite()),
            "{}: non-finite Jacobian at {p}",
            camera.model()
        );
        assert_eq!(projection.pixel, camera.project(&p).unwrap());
        // ∂/∂P: a step of 1e-6 |P|.
        let h = 1e-6 * p.norm();
        let mut all = true;
        for c in 0..3 {
            let pixel_at = |offset: f64| {
                let mut q = p;
                q[c] += offset * h;
                camera.project(&q).ok().map(|pixel| pixel.coords)
            };
            let Some((numeric, step)) = derivative(pixel_at, projection.pixel.coords, h) else {
                all = false;
                continue;
            };
            let analytic = projection.d_point.column(c).into_owned();
            assert!(
                close(analytic, numeric, &projection.pixel, step),
                "{}: ∂pixel/∂P[{c}] at {p}: analytic {analytic}, numeric {numeric}",
                camera.model()
            );
        }
        // ∂/∂θ: a step of 1e-5 max(|θ|, 1).
        for (c, value) in values.iter().enumerate() {
            let h = 1e-5 * value.abs().max(1.0);
            let pixel_at = |offset: f64| {
                let mut v = values.clone();
                v[c] += offset * h;
                let pixel = camera.with_values(&v).ok()?.project(&p).ok()?;
                Some(pixel.coords)
            };
            let Some((numeric, step)) = derivative(pixel_at, projection.pixel.coords, h) else {
                all = false;
                continue;
            };
            let analytic = projection.d_parameters.column(c).into_owned();
            assert!(
                close(analytic, numeric, &projection.pixel, step),
                "{}: ∂pixel/∂{} at {p}: analytic {analytic}, numeric {numeric}",
                camera.model(),
                camera.parameters()[c].name
            );
        }
        checked += usize::from(all);
    }
    assert!(
        checked >= 100,
        "{}: only {checked} points checked",
        camera.model()
    );
}

/// Outside the valid region: errors, never NaN. Pixels far outside the
/// image and points everywhere either work or fail cleanly; non-finite input
/// fails.
pub fn check_errors_not_nans(camera: &dyn CentralCamera) {
    let size = camera.size();
    let (w, h) = (size.width as f64, size.height as f64);
    for i in -20..=40 {
        for j in -20..=40 {
            let pixel = Pixel::new(w * i as f64 / 20.0, h * j as f64 / 20.0);
            if let Ok(ray) = camera.lift(&pixel) {
                assert!(
                    ray.iter().all(|v| v.is_finite()),
                    "{}: {pixel}",
                    camera.model()
                );
            }
        }
    }
    for direction in directions(60) {
        if let Ok(pixel) = camera.project(&direction) {
            assert!(
                pixel.x.is_finite() && pixel.y.is_finite(),
                "{}",
                camera.model()
            );
        }
    }
    assert!(camera.lift(&Pixel::new(f64::NAN, 1.0)).is_err());
    assert!(camera.project(&Vector3::new(f64::NAN, 0.0, 1.0)).is_err());
    assert!(camera.project(&Vector3::zeros()).is_err());
}

/// `lift_near` is `lift` whatever it is told: over a grid of the image
/// and beyond its edges, told the ray through a point a third of a pixel
/// away (what a renderer passes), the ray through the image centre, the
/// opposite ray, the zero vector and NaN, it lifts the same ray (to
/// [`DIRECTION_TOLERANCE`]) exactly where `lift` does. At least 100
/// pixels must lift.
pub fn check_lift_near(camera: &dyn CentralCamera) {
    let size = camera.size();
    let (w, h) = (size.width as f64, size.height as f64);
    let centre = camera.lift(&Pixel::new(w / 2.0, h / 2.0)).ok();
    let mut lifted = 0usize;
    for i in -2..=42 {
        for j in -2..=42 {
            let pixel = Pixel::new(-0.5 + w * i as f64 / 40.0, -0.5 + h * j as f64 / 40.0);
            let lift = camera.lift(&pixel);
            let neighbour = camera.lift(&Pixel::new(pixel.x + 0.3, pixel.y - 0.2)).ok();
            let opposite = lift.as_ref().ok().map(|r| -r);
            let hints = [neighbour, centre, opposite, Some(Vector3::zeros())]
                .into_iter()
                .flatten()
                .chain([Vector3::repeat(f64::NAN)]);
            for near in hints {
                match (&lift, camera.lift_near(&pixel, &near)) {
                    (Ok(ray), Ok(told)) => assert!(
                        (told - ray).norm() < DIRECTION_TOLERANCE,
                        "{}: lift_near({pixel}, {near}) = {told}, lift = {ray}",
                        camera.model()
                    ),
                    (Err(_), Err(_)) => {}
                    (lift, told) => panic!(
                        "{}: lift({pixel}) = {lift:?} but lift_near(…, {near}) = {told:?}",
                        camera.model()
                    ),
                }
            }
            lifted += usize::from(lift.is_ok());
        }
    }
    assert!(
        lifted >= 100,
        "{}: only {lifted} pixels lifted",
        camera.model()
    );
}

/// Every check of the kit.
pub fn check(camera: &dyn CentralCamera) {
    check_round_trips(camera);
    check_jacobians(camera);
    check_errors_not_nans(camera);
    check_lift_near(camera);
}

/// Example cameras of every model, with parameters of real lenses, on a
/// 1304 × 1022 image: the unified model of the paper (perspective,
/// parabolic, ξ = 1.5), a wide-angle catadioptric camera with Mei's
/// distortion, a barrel-distorted pinhole, and 190°–200° fisheyes in KB4,
/// double sphere and EUCM.
pub fn examples() -> Vec<Camera> {
    let (width, height) = (1304, 1022);
    let unified = |xi: f64, f: f64| {
        CameraConfig::Unified(UnifiedParams {
            fu: f,
            fv: f * 1.01,
            skew: 0.5,
            u0: 652.0,
            v0: 511.0,
            xi,
            width,
            height,
        })
    };
    [
        unified(0.0, 900.0),
        unified(1.0, 303.0),
        unified(1.5, 300.0),
        CameraConfig::UnifiedRadtan(UnifiedRadtanParams {
            fu: 430.0,
            fv: 432.0,
            skew: 0.0,
            u0: 650.0,
            v0: 509.0,
            xi: 0.9,
            k1: -0.2,
            k2: 0.04,
            p1: 1e-3,
            p2: -8e-4,
            width,
            height,
        }),
        CameraConfig::PinholeRadtan(PinholeRadtanParams {
            fu: 700.0,
            fv: 702.0,
            u0: 649.0,
            v0: 512.0,
            k1: -0.28,
            k2: 0.08,
            p1: 6e-4,
            p2: -3e-4,
            k3: -0.01,
            width,
            height,
        }),
        CameraConfig::KannalaBrandt(KannalaBrandtParams {
            fu: 320.0,
            fv: 321.0,
            u0: 651.0,
            v0: 510.0,
            k1: 0.02,
            k2: -0.006,
            k3: 0.001,
            k4: -1e-4,
            width,
            height,
        }),
        CameraConfig::DoubleSphere(DoubleSphereParams {
            fu: 250.0,
            fv: 251.0,
            u0: 653.0,
            v0: 512.0,
            xi: -0.2,
            alpha: 0.59,
            width,
            height,
        }),
        CameraConfig::Eucm(EucmParams {
            fu: 380.0,
            fv: 381.0,
            u0: 650.0,
            v0: 510.0,
            alpha: 0.62,
            beta: 1.1,
            width,
            height,
        }),
    ]
    .iter()
    .map(|c| c.build().expect("the example cameras are valid"))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_example_model_passes_the_kit() {
        let cameras = examples();
        let models: std::collections::BTreeSet<_> = cameras.iter().map(|c| c.model()).collect();
        assert_eq!(models.len(), super::super::MODELS.len(), "{models:?}");
        for camera in &cameras {
            check(camera.as_ref());
        }
    }

    /// A real camera with one fault the kit must catch.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Fault {
        /// ∂u/∂(second intrinsic) off by a thousandth.
        WrongJacobian,
        /// `lift_near` returns a hint within 1e-2 of the ray unpolished,
        /// as an iteration cut short would.
        TrustsItsHint,
    }

    #[derive(Debug)]
    struct Faulty(Camera, Fault);

    impl CentralCamera for Faulty {
        fn model(&self) -> &'static str {
            "faulty"
        }
        fn size(&self) -> super::super::ImageSize {
            self.0.size()
        }
        fn parameters(&self) -> &'static [super::super::Parameter] {
            self.0.parameters()
        }
        fn values(&self) -> Vec<f64> {
            self.0.values()
        }
        fn with_values(&self, v: &[f64]) -> Result<Camera, super::super::InvalidCameraParameter> {
            Ok(std::sync::Arc::new(Faulty(self.0.with_values(v)?, self.1)))
        }
        fn config(&self) -> CameraConfig {
            self.0.config()
        }
        fn project_with_jacobians(
            &self,
            p: &Vector3<f64>,
        ) -> Result<super::super::Projection, super::super::NotVisible> {
            let mut j = self.0.project_with_jacobians(p)?;
            if self.1 == Fault::WrongJacobian {
                j.d_parameters[(0, 1)] += 1e-3 * (1.0 + j.d_parameters[(0, 1)].abs());
            }
            Ok(j)
        }
        fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, super::super::LiftError> {
            self.0.lift(pixel)
        }
        fn lift_near(
            &self,
            pixel: &Pixel,
            near: &Vector3<f64>,
        ) -> Result<Vector3<f64>, super::super::LiftError> {
            let ray = self.0.lift(pixel)?;
            let trusted = self.1 == Fault::TrustsItsHint && (near - ray).norm() < 1e-2;
            Ok(if trusted { *near } else { ray })
        }
        fn sees_only_ahead(&self) -> bool {
            false
        }
    }

    /// Whether `check` panics on `camera`.
    fn caught(check: fn(&dyn CentralCamera), camera: &Faulty) -> bool {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(camera))).is_err()
    }

    #[test]
    fn the_kit_catches_a_wrong_jacobian() {
        let wrong = Faulty(examples().remove(5), Fault::WrongJacobian);
        assert!(!caught(check_round_trips, &wrong));
        assert!(!caught(check_lift_near, &wrong));
        assert!(caught(check_jacobians, &wrong));
    }

    #[test]
    fn the_kit_catches_a_lift_near_that_trusts_its_hint() {
        let trusting = Faulty(examples().remove(4), Fault::TrustsItsHint);
        assert!(!caught(check_round_trips, &trusting));
        assert!(!caught(check_jacobians, &trusting));
        assert!(caught(check_lift_near, &trusting));
    }
}
