//! The virtual sphere through two points, §II-B and §III.

use super::FeatureError;
use crate::geometry::so3::hat;
use nalgebra::{Matrix3, Matrix3x6, RowVector6, Vector3};

/// The feature s1 = S1/r of a virtual sphere centred on P1 whose radius R is
/// the distance from P1 to the ray through P2 (paper Fig. 2).
///
/// S1, S2 are the unit-sphere images of P1, P2; r is the radius of the small
/// circle the sphere's occluding contour projects to, eq. (6):
///
/// ```text
/// r = sin(acos(S1ᵀS2)) = √(1 − (S1ᵀS2)²),   s1 = S1 / r
/// ```
///
/// The code computes r as |S1 × S2|, equal to eq. (6) for unit vectors but
/// without its cancellation when S1 and S2 are close. Since r = R/|P1|
/// (eq. 5), s1 = P1/R: the feature is the 3D point scaled by the unknown
/// radius, which is why its interaction (eq. 12) is so simple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualSphere {
    s1_sphere: Vector3<f64>,
    r: f64,
}

impl VirtualSphere {
    /// Build the feature from the sphere points `s1_sphere` (centre P1) and
    /// `s2_sphere` (P2). Both are normalised first. Fails with
    /// [`FeatureError::DegeneratePair`] when r < `min_radius`.
    pub fn from_pair(
        s1_sphere: &Vector3<f64>,
        s2_sphere: &Vector3<f64>,
        min_radius: f64,
    ) -> Result<Self, FeatureError> {
        let s1 = s1_sphere.normalize();
        let s2 = s2_sphere.normalize();
        let r = s1.cross(&s2).norm();
        if r.is_nan() || r < min_radius {
            return Err(FeatureError::DegeneratePair {
                r: if r.is_finite() { r } else { 0.0 },
                min_radius,
            });
        }
        Ok(Self { s1_sphere: s1, r })
    }

    /// The radius r of the projected small circle, eq. (6).
    pub fn r(&self) -> f64 {
        self.r
    }

    /// The sphere point S1.
    pub fn s1_sphere(&self) -> Vector3<f64> {
        self.s1_sphere
    }

    /// The feature value s1 = S1/r.
    pub fn value(&self) -> Vector3<f64> {
        self.s1_sphere / self.r
    }

    /// L_S1 of eq. (10), Ṡ1 = L_S1 τ, for sphere radius `radius` (R):
    ///
    /// ```text
    /// L_S1 = [ (r/R)(S1 S1ᵀ − I)   [S1]× ]
    /// ```
    pub fn sphere_point_interaction(&self, radius: f64) -> Matrix3x6<f64> {
        let s = self.s1_sphere;
        let mut l = Matrix3x6::zeros();
        l.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&((self.r / radius) * (s * s.transpose() - Matrix3::identity())));
        l.fixed_view_mut::<3, 3>(0, 3).copy_from(&hat(&s));
        l
    }

    /// L_r of eq. (9), ṙ = L_r τ with R held fixed:
    ///
    /// ```text
    /// L_r = [ (r²/R) S1ᵀ   0₁ₓ₃ ]
    /// ```
    pub fn radius_interaction(&self, radius: f64) -> RowVector6<f64> {
        let top = (self.r * self.r / radius) * self.s1_sphere.transpose();
        RowVector6::new(top[0], top[1], top[2], 0.0, 0.0, 0.0)
    }

    /// L_s1 of eqs. (11)–(12), ṡ1 = L_s1 τ with R held fixed, for sphere
    /// radius `radius` (R, or its estimate R̂ in the law):
    ///
    /// ```text
    /// L_s1 = [ −I/R   [s1]× ],   [s1]× = [S1]× / r
    /// ```
    pub fn interaction(&self, radius: f64) -> Matrix3x6<f64> {
        let mut l = Matrix3x6::zeros();
        l.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-Matrix3::identity() / radius));
        l.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&self.rotational_interaction());
        l
    }

    /// The rotational block L_s1ω = \[s1\]× of eq. (12); it does not depend on R.
    pub fn rotational_interaction(&self) -> Matrix3<f64> {
        hat(&self.value())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::finite_difference;
    use crate::geometry::{se3, Pose};
    use nalgebra::{DMatrix, DVector, Point3, Vector6};

    fn poses() -> Vec<Pose> {
        vec![
            Pose::identity(),
            se3::exp(&Vector6::new(0.3, -0.2, 0.1, 0.2, -0.4, 0.9)),
            se3::exp(&Vector6::new(-1.0, 0.7, -0.7, 0.0, 0.0, 3.0)),
        ]
    }

    const P1: Point3<f64> = Point3::new(0.1, -0.05, 2.0);
    const P2: Point3<f64> = Point3::new(0.35, 0.02, 2.1);

    #[test]
    fn radius_is_eq6_and_s1_is_point_over_true_radius() {
        for current_from_world in poses() {
            let p1 = (current_from_world * P1).coords;
            let p2 = (current_from_world * P2).coords;
            let (s1, s2) = (p1.normalize(), p2.normalize());
            let feature = VirtualSphere::from_pair(&s1, &s2, 1e-6).unwrap();
            let eq6 = (1.0 - s1.dot(&s2).powi(2)).sqrt();
            assert!((feature.r() - eq6).abs() < 1e-12);
            // R = distance from P1 to the ray through P2, and s1 = P1 / R.
            let true_radius = p1.cross(&s2).norm();
            assert!((feature.value() - p1 / true_radius).norm() < 1e-12);
            // Eq. (5): r = R / |P1|.
            assert!((feature.r() - true_radius / p1.norm()).abs() < 1e-14);
        }
    }

    #[test]
    fn sphere_point_interaction_matches_finite_difference() {
        for current_from_world in poses() {
            let p1 = (current_from_world * P1).coords;
            let p2 = (current_from_world * P2).coords;
            let f = VirtualSphere::from_pair(&p1.normalize(), &p2.normalize(), 1e-6).unwrap();
            // Any R with r = R/|P1| gives r/R = 1/|P1|.
            let radius = f.r() * p1.norm();
            let l = f.sphere_point_interaction(radius);
            finite_difference::check(
                "Ṡ1 (eq. 10)",
                &current_from_world,
                |pose| DVector::from_column_slice((pose * P1).coords.normalize().as_slice()),
                &DMatrix::from_column_slice(3, 6, l.as_slice()),
                1e-6,
            );
        }
    }

    #[test]
    fn radius_interaction_matches_finite_difference_with_radius_fixed() {
        let radius = 0.2;
        for current_from_world in poses() {
            let p1 = (current_from_world * P1).coords;
            let p2 = (current_from_world * P2).coords;
            let mut f = VirtualSphere::from_pair(&p1.normalize(), &p2.normalize(), 1e-6).unwrap();
            f.r = radius / p1.norm(); // r of a sphere of fixed radius R, eq. (5)
            let l = f.radius_interaction(radius);
            finite_difference::check(
                "ṙ (eq. 9)",
                &current_from_world,
                |pose| DVector::from_element(1, radius / (pose * P1).coords.norm()),
                &DMatrix::from_row_slice(1, 6, l.as_slice()),
                1e-6,
            );
        }
    }

    #[test]
    fn s1_interaction_matches_finite_difference_with_radius_fixed() {
        let radius = 0.2;
        for current_from_world in poses() {
            let p1 = (current_from_world * P1).coords;
            let p2 = (current_from_world * P2).coords;
            let mut f = VirtualSphere::from_pair(&p1.normalize(), &p2.normalize(), 1e-6).unwrap();
            f.r = radius / p1.norm();
            let l = f.interaction(radius);
            // With R fixed, s1 = S1/r = P1/R.
            finite_difference::check(
                "ṡ1 (eqs. 11–12)",
                &current_from_world,
                |pose| DVector::from_column_slice(((pose * P1).coords / radius).as_slice()),
                &DMatrix::from_column_slice(3, 6, l.as_slice()),
                1e-6,
            );
        }
    }

    #[test]
    fn eq8_combines_eq9_and_eq10_into_eq11() {
        // ṡ1 = (r Ṡ1 − S1 ṙ)/r², eq. (8).
        let radius = 0.3;
        let p1 = P1.coords;
        let mut f =
            VirtualSphere::from_pair(&p1.normalize(), &P2.coords.normalize(), 1e-6).unwrap();
        f.r = radius / p1.norm();
        let combined = (f.r() * f.sphere_point_interaction(radius)
            - f.s1_sphere() * f.radius_interaction(radius))
            / (f.r() * f.r());
        assert!((combined - f.interaction(radius)).norm() < 1e-12);
    }

    #[test]
    fn coincident_and_collinear_pairs_are_degenerate() {
        let s = Vector3::new(0.1, 0.2, 0.9);
        for other in [s, 3.0 * s, -s] {
            match VirtualSphere::from_pair(&s, &other, 1e-3) {
                Err(FeatureError::DegeneratePair { r, min_radius }) => {
                    assert!(r < 1e-12);
                    assert_eq!(min_radius, 1e-3);
                }
                other => panic!("expected degenerate, got {other:?}"),
            }
        }
        let err = VirtualSphere::from_pair(&s, &Vector3::zeros(), 1e-3).unwrap_err();
        assert!(err.to_string().contains("pair degenerate"));
    }
}
