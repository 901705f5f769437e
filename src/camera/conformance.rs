//! A round-trip test kit that every [`CentralCamera`] must pass: `project`
//! inverts `lift` over the whole image, and `lift` inverts `project` over
//! every visible direction.

use super::{CentralCamera, Pixel};
use nalgebra::Vector3;

/// Largest pixel error (px) allowed for project(lift(pixel)).
pub const PIXEL_TOLERANCE: f64 = 1e-8;
/// Largest direction error allowed for lift(project(X)), and for |lift| − 1.
pub const DIRECTION_TOLERANCE: f64 = 1e-10;

/// Run both round trips on a dense grid; panics with the first failure.
/// Each direction must have at least 100 valid samples, so the check cannot
/// pass vacuously.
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
                "lift({pixel}) = {ray} is not a unit vector"
            );
            let back = camera
                .project(&ray)
                .unwrap_or_else(|e| panic!("lift({pixel}) = {ray} does not project back: {e}"));
            assert!(
                (back - pixel).norm() < PIXEL_TOLERANCE,
                "project(lift({pixel})) = {back}, error {:e} px",
                (back - pixel).norm()
            );
        }
    }
    assert!(lifted >= 100, "only {lifted} pixels lifted");

    let mut projected = 0usize;
    let n = 90;
    for i in 0..=n {
        // Polar angle from the optical axis, both poles included.
        let polar = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..(2 * n) {
            let azimuth = std::f64::consts::PI * j as f64 / n as f64;
            let direction = Vector3::new(
                polar.sin() * azimuth.cos(),
                polar.sin() * azimuth.sin(),
                polar.cos(),
            );
            for scale in [0.01, 1.0, 250.0] {
                let Ok(pixel) = camera.project(&(direction * scale)) else {
                    continue;
                };
                projected += 1;
                assert!(pixel.x.is_finite() && pixel.y.is_finite());
                let back = camera.lift(&pixel).unwrap_or_else(|e| {
                    panic!("project({direction}) = {pixel} does not lift back: {e}")
                });
                // An absolute tolerance on the unit direction, the same at
                // the principal point as at the image's corners.
                assert!(
                    (back - direction).norm() < DIRECTION_TOLERANCE,
                    "lift(project({direction})) = {back}, error {:e}",
                    (back - direction).norm()
                );
            }
        }
    }
    assert!(projected >= 100, "only {projected} directions projected");
}
