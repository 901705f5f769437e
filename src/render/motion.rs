//! Motion blur: the camera moves while the shutter is open.

use crate::geometry::{se3, Pose};
use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

/// Options of the motion blur.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// How long the shutter is open (s, the unit of the loop's `sim.dt`):
    /// the exposure ends at the frame's instant, so the camera moves with
    /// the screw of the iteration before it.
    pub exposure: f64,
    /// The most poses the exposure is sampled at, 1..=64: the frame is the
    /// mean of the renders at the middles of as many equal slices of it.
    /// A slower exposure takes fewer ([`MotionConfig::subframes_needed`]).
    #[serde(default = "default_subframes")]
    pub subframes: u32,
}

fn default_subframes() -> u32 {
    8
}

/// The most sub-frames.
pub const MAX_SUBFRAMES: u32 = 64;

impl MotionConfig {
    /// How many sub-frames an exposure of a camera moving with
    /// `camera_velocity` needs: as many as it takes for no ray to turn,
    /// between two sub-frames, by more than the spacing of a pixel's
    /// `samples_per_side` × `samples_per_side` samples, and at most
    /// [`MotionConfig::subframes`]: a finer time sampling would resolve
    /// motion the pixel's samples do not. A still camera needs one.
    ///
    /// The bound: a point at distance ‖P‖ from the camera, seen from a
    /// camera moving with the screw τ = (v, ω), turns at the rate
    /// ‖(I − p pᵀ)(ω × P + v)‖ / ‖P‖ ≤ ‖ω‖ + ‖v‖ / ‖P‖, and ‖P‖ shrinks by
    /// at most ‖v‖ a second; no visible point is nearer the camera at the
    /// exposure's end than `nearest` (m). So no ray turns by more than
    /// (‖ω‖ + ‖v‖ / (nearest − ‖v‖ T)) T over the exposure T, which moves
    /// its image by at most that angle over `pixel_angle`, the least angle
    /// a one-pixel step spans anywhere in the image (rad). Whatever is not
    /// finite or positive there takes [`MotionConfig::subframes`].
    pub fn subframes_needed(
        &self,
        camera_velocity: &Vector6<f64>,
        nearest: f64,
        pixel_angle: f64,
        samples_per_side: u32,
    ) -> u32 {
        let most = self.subframes.max(1);
        let speed = camera_velocity.fixed_rows::<3>(0).norm();
        let turn_rate = camera_velocity.fixed_rows::<3>(3).norm();
        let closest = nearest - speed * self.exposure;
        // Comparisons written to fail on NaN.
        if !(closest > 0.0 && pixel_angle > 0.0) {
            return most;
        }
        let turn = (turn_rate + speed / closest) * self.exposure;
        let steps = (turn / pixel_angle * f64::from(samples_per_side.max(1))).ceil();
        if steps < f64::from(most) {
            (steps as u32).max(1)
        } else {
            most
        }
    }

    /// The camera poses (current_from_board) at the middles of `subframes`
    /// equal slices of the exposure, for a camera that is at `current_from_board` when
    /// the exposure ends and has been moving with `camera_velocity` (the
    /// screw τ, [`crate::conventions::frames`]). A camera at time −s before
    /// then was at previous_from_current = exp(−τ s), so it saw the board
    /// from exp(τ s) · current_from_board.
    pub fn subframe_poses(
        &self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
        subframes: u32,
    ) -> Vec<Pose> {
        let n = subframes.max(1);
        (0..n)
            .map(|i| {
                let s = self.exposure * (f64::from(i) + 0.5) / f64::from(n);
                se3::exp(&(camera_velocity * s)) * current_from_board
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_camera_has_one_pose_and_a_moving_one_retraces_its_path() {
        let pose = Pose::translation(0.1, 0.0, 2.0);
        let motion = MotionConfig {
            exposure: 0.5,
            subframes: 4,
        };
        for p in motion.subframe_poses(&pose, &Vector6::zeros(), motion.subframes) {
            assert!((p.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-15);
        }
        // Moving forward at 0.4 m/s: before the frame, the board was
        // farther, by 0.4 s at the slices' middles s = 1/16, 3/16, … of 1 s.
        let forward = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let depths: Vec<f64> = motion
            .subframe_poses(&pose, &forward, motion.subframes)
            .iter()
            .map(|p| p.translation.vector.z)
            .collect();
        for (i, z) in depths.iter().enumerate() {
            let s = 0.5 * (i as f64 + 0.5) / 4.0;
            assert!((z - (2.0 + 0.4 * s)).abs() < 1e-12, "{i}: {z}");
        }
        // The loop's own step: a camera that moves by exp(τ dt) from the
        // earliest pose (s = exposure) reaches the frame's pose.
        let screw = Vector6::new(0.1, -0.2, 0.3, 0.2, 0.1, -0.3);
        let long = MotionConfig {
            exposure: 1.0,
            subframes: 1,
        };
        let start = long.subframe_poses(&pose, &screw, 1)[0];
        // Half the exposure: the one slice's middle.
        let moved = se3::exp(&(screw * 0.5)).inverse() * start;
        assert!((moved.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn the_subframes_needed_follow_the_turn_of_the_rays() {
        let motion = MotionConfig {
            exposure: 0.05,
            subframes: 8,
        };
        let count = |v: Vector6<f64>| motion.subframes_needed(&v, 2.0, 1e-3, 4);
        assert_eq!(count(Vector6::zeros()), 1);
        // Turning at 1 rad/s: 0.05 rad over the exposure, 50 px at 1 mrad a
        // pixel, 200 sample spacings: the most.
        assert_eq!(count(Vector6::new(0.0, 0.0, 0.0, 0.0, 1.0, 0.0)), 8);
        // 0.019 rad/s: 0.95 px, 3.8 sample spacings.
        assert_eq!(count(Vector6::new(0.0, 0.0, 0.0, 0.019, 0.0, 0.0)), 4);
        // 0.009 rad/s: 0.45 px, 1.8 spacings; 0.004: 0.8 of one.
        assert_eq!(count(Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, -0.009)), 2);
        assert_eq!(count(Vector6::new(0.0, 0.0, 0.0, 0.0, 0.004, 0.0)), 1);
        // Moving at 0.1 m/s towards a point 2 m away: it is at least 1.995 m
        // away during the exposure, so the ray turns by at most
        // 0.005 / 1.995 rad = 2.506 px: 10.03 spacings, the most.
        assert_eq!(count(Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0)), 8);
        // 0.01 m/s: 0.2506 px, 1.0025 spacings: two.
        assert_eq!(count(Vector6::new(0.0, 0.01, 0.0, 0.0, 0.0, 0.0)), 2);
        // 0.0099 m/s: 0.248 px, one.
        assert_eq!(count(Vector6::new(0.0, 0.0, 0.0099, 0.0, 0.0, 0.0)), 1);
        // What cannot be bounded takes the most.
        let slow = Vector6::new(0.0, 0.0, 0.0099, 0.0, 0.0, 0.0);
        for (nearest, angle) in [
            (0.0001, 1e-3),
            (2.0, 0.0),
            (f64::NAN, 1e-3),
            (2.0, f64::NAN),
        ] {
            assert_eq!(motion.subframes_needed(&slow, nearest, angle, 4), 8);
        }
        let nan = Vector6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(motion.subframes_needed(&nan, 2.0, 1e-3, 4), 8);
        assert_eq!(
            motion.subframes_needed(&Vector6::zeros(), f64::INFINITY, 1e-3, 4),
            1
        );
    }
}
