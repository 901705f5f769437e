//! Observation by projecting the true points (no image).

use super::{ImagePoint, Observation, Observer};
use crate::board::Board;
use crate::camera::{Camera, CentralCamera, Pixel};
use crate::geometry::Pose;
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The exact pixels of every visible board point seen from `current_from_board`.
pub fn true_pixels(
    camera: &dyn CentralCamera,
    board: &Board,
    current_from_board: &Pose,
) -> Vec<ImagePoint> {
    board
        .points()
        .iter()
        .filter_map(|point| {
            let p = current_from_board * Point3::from(point.p_board);
            let pixel = camera.project(&p.coords).ok()?;
            camera.size().contains(&pixel).then_some(ImagePoint {
                name: point.name,
                pixel,
            })
        })
        .collect()
}

/// Projects every board point with the true camera and adds independent
/// uniform noise on each coordinate. A uniform law on [−a, a] has variance
/// a²/3, so a = √(3 σ²) for the configured variance σ² (the paper's §IV:
/// "uniform distribution random noise of variance 2 pixels"). Points that
/// are not visible, or fall outside the image after noise, are not seen.
#[derive(Debug, Clone)]
pub struct ProjectionObserver {
    camera: Camera,
    board: Board,
    half_width: f64,
    rng: ChaCha8Rng,
}

impl ProjectionObserver {
    /// An observer with noise of variance `noise_variance_px2` (px²), seeded.
    pub fn new(camera: Camera, board: Board, noise_variance_px2: f64, seed: u64) -> Self {
        Self {
            camera,
            board,
            half_width: (3.0 * noise_variance_px2).sqrt(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Observer for ProjectionObserver {
    /// Projection is instantaneous: the velocity plays no part.
    fn observe_moving(
        &mut self,
        current_from_board: &Pose,
        _camera_velocity: &nalgebra::Vector6<f64>,
    ) -> Observation {
        let size = self.camera.size();
        let mut observation = Observation::default();
        for point in self.board.points() {
            let p_current = current_from_board * Point3::from(point.p_board);
            let Ok(mut pixel) = self.camera.project(&p_current.coords) else {
                observation.hidden += 1;
                continue;
            };
            if self.half_width > 0.0 {
                let a = self.half_width;
                pixel +=
                    Pixel::new(self.rng.random_range(-a..=a), self.rng.random_range(-a..=a)).coords;
            }
            if size.contains(&pixel) {
                observation.points.push(ImagePoint {
                    name: point.name,
                    pixel,
                });
            } else {
                observation.hidden += 1;
            }
        }
        observation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(variance: f64) -> ProjectionObserver {
        let camera = crate::testing::camera(0.0, 900.0);
        let board = crate::testing::paper_board();
        ProjectionObserver::new(camera, board, variance, 3)
    }

    #[test]
    fn noise_has_the_configured_variance_and_bound() {
        let mut noisy = setup(2.0);
        let mut exact = setup(0.0);
        let pose = Pose::translation(0.0, 0.0, 2.0);
        let reference = exact.observe(&pose);
        let (mut sum, mut sum2, mut n, mut max) = (0.0, 0.0, 0.0, 0.0f64);
        for _ in 0..400 {
            let seen = noisy.observe(&pose);
            for (a, b) in seen.points.iter().zip(&reference.points) {
                for d in [a.pixel.x - b.pixel.x, a.pixel.y - b.pixel.y] {
                    sum += d;
                    sum2 += d * d;
                    n += 1.0;
                    max = max.max(d.abs());
                }
            }
        }
        let variance = sum2 / n - (sum / n).powi(2);
        assert!((variance - 2.0).abs() < 0.05, "variance {variance}");
        assert!(max <= 6.0f64.sqrt() + 1e-12 && max > 2.3, "max {max}");
    }

    #[test]
    fn points_behind_or_outside_are_hidden() {
        let mut obs = setup(0.0);
        let all = obs.observe(&Pose::translation(0.0, 0.0, 2.0));
        assert_eq!((all.points.len(), all.hidden), (45, 0));
        let behind = obs.observe(&Pose::translation(0.0, 0.0, -2.0));
        assert_eq!((behind.points.len(), behind.hidden), (0, 45));
        let aside = obs.observe(&Pose::translation(1.5, 0.0, 2.0));
        assert!(aside.hidden > 0 && !aside.points.is_empty());
    }
}
