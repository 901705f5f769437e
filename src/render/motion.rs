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
    /// How many poses the exposure is sampled at, 1..=64: the frame is the
    /// mean of the renders at the middles of as many equal slices of it.
    #[serde(default = "default_subframes")]
    pub subframes: u32,
}

fn default_subframes() -> u32 {
    8
}

/// The most sub-frames.
pub const MAX_SUBFRAMES: u32 = 64;

impl MotionConfig {
    /// The camera poses (current_from_board) at the middles of the
    /// exposure's slices, for a camera that is at `current_from_board` when
    /// the exposure ends and has been moving with `camera_velocity` (the
    /// screw τ, [`crate::conventions::frames`]). A camera at time −s before
    /// then was at previous_from_current = exp(−τ s), so it saw the board
    /// from exp(τ s) · current_from_board.
    pub fn subframe_poses(
        &self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
    ) -> Vec<Pose> {
        let n = self.subframes.max(1);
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
        for p in motion.subframe_poses(&pose, &Vector6::zeros()) {
            assert!((p.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-15);
        }
        // Moving forward at 0.4 m/s: before the frame, the board was
        // farther, by 0.4 s at the slices' middles s = 1/16, 3/16, … of 1 s.
        let forward = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let depths: Vec<f64> = motion
            .subframe_poses(&pose, &forward)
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
        let start = long.subframe_poses(&pose, &screw)[0];
        // Half the exposure: the one slice's middle.
        let moved = se3::exp(&(screw * 0.5)).inverse() * start;
        assert!((moved.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
    }
}
