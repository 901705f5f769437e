//! Lifting through the unified model.

use super::Lifter;
use crate::camera::{CentralCamera, LiftError, Pixel, UnifiedCamera};
use nalgebra::Vector3;

/// Lifts with [`UnifiedCamera::lift`](crate::camera::CentralCamera::lift),
/// eqs. (2)–(3), and renormalises away rounding.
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
        self.camera.lift(pixel).map(|s| s.normalize())
    }
}
