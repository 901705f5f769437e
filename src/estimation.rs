//! Estimation options between the homography and the law, for noisy
//! views: the desired view measured from several frames, and the bearings
//! of the virtual-sphere pair P1, P2 predicted through the homography
//! instead of measured alone. All off by default: the `-paper` scenarios
//! run the paper's method, which measures both once.
//!
//! ```text
//! desired:    S*_i = Σ_k S*_ik / ‖Σ_k S*_ik‖           (over the frames k that see i)
//! predicted:  Ŝ_j = H S*_j / ‖H S*_j‖,  j ∈ {P1, P2}    (S ∝ H S*, §III)
//! ```
//!
//! The prediction rests on all the points the homography was estimated
//! from, not on two: at the goal H = I, so Ŝ_j = S*_j exactly and the
//! noise of the desired view cancels out of s1 − s1* (eq. 7).

use crate::board::PointName;
use crate::lift::SphereView;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Where the law's P1 and P2 bearings come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairBearings {
    /// Measured, as every other point (the paper).
    #[default]
    Measured,
    /// Predicted through the homography estimated from every point,
    /// Ŝ = H S*/‖H S*‖.
    Homography,
}

/// The `[stages.estimation]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimationConfig {
    /// Frames the desired view is measured from, averaged on the sphere
    /// (≥ 1; the paper measures it once).
    #[serde(default = "one")]
    pub desired_frames: u32,
    /// Where the P1 and P2 bearings of the law come from.
    #[serde(default)]
    pub pair_bearings: PairBearings,
    /// With measured bearings, predict a P1 or P2 that was not seen rather
    /// than stop (the law keeps running while the homography does).
    #[serde(default)]
    pub predict_lost_pair: bool,
}

fn one() -> u32 {
    1
}

impl Default for EstimationConfig {
    fn default() -> Self {
        Self {
            desired_frames: 1,
            pair_bearings: PairBearings::Measured,
            predict_lost_pair: false,
        }
    }
}

/// Why an estimation option is invalid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EstimationError {
    /// `desired_frames` is 0.
    #[error("estimation: desired_frames = 0; the desired view needs at least 1 frame")]
    NoDesiredFrames,
}

impl EstimationConfig {
    /// Check the options.
    pub fn validate(&self) -> Result<(), EstimationError> {
        if self.desired_frames == 0 {
            return Err(EstimationError::NoDesiredFrames);
        }
        Ok(())
    }

    /// Whether the law's P1 and P2 bearings may be predicted.
    pub fn predicts_pair(&self) -> bool {
        self.pair_bearings == PairBearings::Homography || self.predict_lost_pair
    }
}

/// The views averaged on the sphere: each point the normalised sum of its
/// bearings over the views that see it (the chordal mean, equal to the
/// geodesic mean to second order in the spread). A point seen in no view
/// is absent; one view is returned as it is, bit for bit.
pub fn average_views(views: &[SphereView]) -> SphereView {
    if let [view] = views {
        return view.clone();
    }
    let mut sums: Vec<(PointName, Vector3<f64>)> = Vec::new();
    for view in views {
        for (name, s) in view.iter() {
            match sums.binary_search_by(|(n, _)| n.cmp(name)) {
                Ok(i) => sums[i].1 += s,
                Err(i) => sums.insert(i, (*name, *s)),
            }
        }
    }
    sums.into_iter()
        .filter_map(|(name, sum)| {
            let norm = sum.norm();
            (norm > 0.0 && norm.is_finite()).then(|| (name, sum / norm))
        })
        .collect()
}

/// The bearing of a point in the current view predicted from its desired
/// bearing through H (S ∝ H S*), with H signed so that Sᵀ H S* > 0
/// ([`crate::homography::normalise`]); `None` if H S* vanishes.
pub fn predict_bearing(homography: &Matrix3<f64>, desired: &Vector3<f64>) -> Option<Vector3<f64>> {
    let image = homography * desired;
    let norm = image.norm();
    (norm > 1e-12 && norm.is_finite()).then(|| image / norm)
}

/// What [`pair_view`] did to P1 and P2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairPrediction {
    /// P1 or P2 was not seen and its bearing was predicted.
    pub lost_predicted: bool,
}

/// The current view the law reads: `current` with the bearings of `pair`
/// predicted through `homography` from `desired`, all of them (with
/// [`PairBearings::Homography`]) or those not seen (with
/// `predict_lost_pair`). Points of the pair absent from the desired view
/// are left as they are (the law reports them).
pub fn pair_view(
    config: &EstimationConfig,
    pair: (PointName, PointName),
    homography: &Matrix3<f64>,
    desired: &SphereView,
    current: &SphereView,
) -> (SphereView, PairPrediction) {
    let mut view = current.clone();
    let mut prediction = PairPrediction::default();
    for name in [pair.0, pair.1] {
        let seen = current.contains_key(&name);
        let predict = match config.pair_bearings {
            PairBearings::Homography => true,
            PairBearings::Measured => !seen && config.predict_lost_pair,
        };
        if !predict {
            continue;
        }
        if let Some(s) = desired
            .get(&name)
            .and_then(|s| predict_bearing(homography, s))
        {
            view.insert(name, s);
            prediction.lost_predicted |= !seen;
        }
    }
    (view, prediction)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use nalgebra::{Rotation3, Translation3, UnitQuaternion};

    fn name(s: &str) -> PointName {
        s.parse().unwrap()
    }

    #[test]
    fn the_average_of_noisy_bearings_is_closer_to_the_truth_by_about_root_n() {
        // 16 frames of one bearing with isotropic noise of 1e-3 rad: the
        // mean's error is about 1e-3/4; a single frame's about 1e-3.
        let truth = Vector3::new(0.3, -0.2, 1.0).normalize();
        let mut state = 12345u64;
        let mut uniform = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut single = 0.0;
        let mut averaged = 0.0;
        let trials = 200;
        for _ in 0..trials {
            let views: Vec<SphereView> = (0..16)
                .map(|_| {
                    let noise = Vector3::new(uniform(), uniform(), uniform()) * 3.5e-3;
                    [(name("c4"), (truth + noise).normalize())]
                        .into_iter()
                        .collect()
                })
                .collect();
            single += views[0].get(&name("c4")).unwrap().angle(&truth);
            let mean = average_views(&views);
            let s = mean.get(&name("c4")).unwrap();
            assert!((s.norm() - 1.0).abs() < 1e-15);
            averaged += s.angle(&truth);
        }
        let ratio = averaged / single;
        assert!((0.18..0.35).contains(&ratio), "{ratio}");
    }

    #[test]
    fn averaging_keeps_points_seen_in_any_view_and_one_view_unchanged() {
        let a: SphereView = [(name("c1"), Vector3::x()), (name("c2"), Vector3::y())]
            .into_iter()
            .collect();
        let b: SphereView = [(name("c2"), Vector3::z()), (name("c3"), Vector3::z())]
            .into_iter()
            .collect();
        let mean = average_views(&[a.clone(), b]);
        assert_eq!(mean.len(), 3);
        assert_eq!(mean.get(&name("c1")), Some(&Vector3::x()));
        let c2 = mean.get(&name("c2")).unwrap();
        assert!((c2 - Vector3::new(0.0, 1.0, 1.0).normalize()).norm() < 1e-15);
        assert_eq!(average_views(std::slice::from_ref(&a)), a);
        assert!(average_views(&[]).is_empty());
    }

    /// A motion and its homography H = cRc* + (ctc*/d*) n*ᵀ.
    fn motion() -> (Pose, Matrix3<f64>) {
        let current_from_desired = Pose::from_parts(
            Translation3::new(0.2, -0.1, 0.3),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(0.2, -0.3, 0.5)),
        );
        let depth = 2.0;
        let normal = Vector3::z();
        let h = current_from_desired
            .rotation
            .to_rotation_matrix()
            .into_inner()
            + current_from_desired.translation.vector * normal.transpose() / depth;
        (current_from_desired, h)
    }

    #[test]
    fn the_prediction_is_the_bearing_of_the_point_in_the_current_frame() {
        let (current_from_desired, h) = motion();
        // Points on the plane Z* = 2 of the desired frame.
        for (x, y) in [(0.0, 0.0), (0.4, -0.3), (-0.6, 0.5)] {
            let p_desired = nalgebra::Point3::new(x, y, 2.0);
            let p_current = current_from_desired * p_desired;
            let truth = p_current.coords.normalize();
            let predicted = predict_bearing(&h, &p_desired.coords.normalize()).unwrap();
            assert!((predicted - truth).norm() < 1e-14, "{predicted} {truth}");
            // Up to a positive scale, H predicts the same bearing.
            let scaled = predict_bearing(&(h * 3.7), &p_desired.coords.normalize()).unwrap();
            assert!((scaled - truth).norm() < 1e-14);
        }
        assert_eq!(predict_bearing(&Matrix3::zeros(), &Vector3::z()), None);
    }

    #[test]
    fn the_pair_view_predicts_what_the_options_say_and_counts_lost_points() {
        let (_, h) = motion();
        let pair = (name("c4"), name("c5"));
        let desired: SphereView = [
            (name("c4"), Vector3::new(0.1, 0.0, 1.0).normalize()),
            (name("c5"), Vector3::new(-0.1, 0.0, 1.0).normalize()),
        ]
        .into_iter()
        .collect();
        let measured_c4 = Vector3::new(0.5, 0.5, 0.5).normalize();
        let current: SphereView = [(name("c4"), measured_c4)].into_iter().collect();
        let predicted = |n: &str| predict_bearing(&h, desired.get(&name(n)).unwrap()).unwrap();

        let paper = EstimationConfig::default();
        assert!(!paper.predicts_pair());
        let (view, p) = pair_view(&paper, pair, &h, &desired, &current);
        assert_eq!((view, p.lost_predicted), (current.clone(), false));

        let lost = EstimationConfig {
            predict_lost_pair: true,
            ..paper
        };
        let (view, p) = pair_view(&lost, pair, &h, &desired, &current);
        assert_eq!(view.get(&name("c4")), Some(&measured_c4));
        assert_eq!(view.get(&name("c5")), Some(&predicted("c5")));
        assert!(p.lost_predicted);

        let through = EstimationConfig {
            pair_bearings: PairBearings::Homography,
            ..paper
        };
        let (view, p) = pair_view(&through, pair, &h, &desired, &current);
        assert_eq!(view.get(&name("c4")), Some(&predicted("c4")));
        assert_eq!(view.get(&name("c5")), Some(&predicted("c5")));
        assert!(p.lost_predicted);
        let full: SphereView = [(name("c4"), measured_c4), (name("c5"), Vector3::z())]
            .into_iter()
            .collect();
        assert!(
            !pair_view(&through, pair, &h, &desired, &full)
                .1
                .lost_predicted
        );
    }

    #[test]
    fn zero_desired_frames_is_refused() {
        let config = EstimationConfig {
            desired_frames: 0,
            ..Default::default()
        };
        assert_eq!(config.validate(), Err(EstimationError::NoDesiredFrames));
        assert!(EstimationConfig::default().validate().is_ok());
        let parsed: EstimationConfig =
            toml::from_str("desired_frames = 5\npair_bearings = \"homography\"").unwrap();
        assert_eq!(parsed.desired_frames, 5);
        assert_eq!(parsed.pair_bearings, PairBearings::Homography);
        assert!(toml::from_str::<EstimationConfig>("desired_frame = 5").is_err());
    }
}
