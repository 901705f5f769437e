//! Lifting through the unified model.

use super::Lifter;
use crate::camera::{CentralCamera, LiftError, Pixel, UnifiedCamera};
use nalgebra::Vector3;

/// Lifts with [`UnifiedCamera::lift`](crate::camera::CentralCamera::lift),
/// eqs. (2)–(3), whose points are unit vectors to within a few ulps
/// (`lifted_points_are_unit_vectors_to_rounding`): no renormalisation (it
/// cost 40% of the lift).
#[derive(Debug, Clone, Copy)]
pub struct UnifiedLifter {
    camera: UnifiedCamera,
}

impl UnifiedLifter {
    /// A lifter for `camera`.
    pub fn new(camera: UnifiedCamera) -> Self {
        Self { camera }
    }
}

impl Lifter for UnifiedLifter {
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError> {
        self.camera.lift(pixel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifted_points_are_unit_vectors_to_rounding() {
        for (xi, f) in [(0.0, 900.0), (0.5, 500.0), (1.0, 303.0), (1.5, 300.0)] {
            let lifter = UnifiedLifter::new(crate::testing::camera(xi, f));
            let mut worst = 0f64;
            for row in (0..1022).step_by(7) {
                for col in (0..1304).step_by(7) {
                    let pixel = Pixel::new(col as f64 + 0.25, row as f64 - 0.5);
                    if let Ok(s) = lifter.lift(&pixel) {
                        worst = worst.max((s.norm() - 1.0).abs());
                    }
                }
            }
            assert!(
                worst <= 4.0 * f64::EPSILON,
                "ξ = {xi}: |‖s‖ − 1| up to {worst:e}"
            );
        }
    }
}
