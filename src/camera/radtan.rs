//! Radial–tangential (Brown–Conrady) distortion of the normalised plane,
//! shared by [`super::PinholeRadtanCamera`] and
//! [`super::UnifiedRadtanCamera`]:
//!
//! ```text
//! r² = x² + y²,  R = 1 + k1 r² + k2 r⁴ + k3 r⁶
//! x_d = x R + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y R + p1 (r² + 2 y²) + 2 p2 x y
//! ```
//!
//! Valid region: the disc r² < r²_max, where r²_max is the first r² at
//! which the radial map's two slopes, R and d(r R)/dr = 1 + 3 k1 r² +
//! 5 k2 r⁴ + 7 k3 r⁶, fall to [`MIN_RADIAL_SLOPE`] (10⁻⁴) plus the largest
//! slope of the tangential terms there, 6 r (|p1| + |p2|); or 10⁶ (89.94°
//! off a pinhole's axis) when they do not below it. On that disc the
//! Jacobian's singular values are at least 10⁻⁴ (the radial part's are R
//! and d(r R)/dr; Weyl's inequality bounds what the tangential part takes),
//! and J + Jᵀ is positive definite, so the map is one-to-one on the disc
//! (Gale–Nikaidô) and resolvable in doubles; its inverse is Newton's.

use super::{LiftError, Pixel, MIN_RADIAL_SLOPE};
use nalgebra::{Matrix2, Matrix2x5, Vector2};

/// Newton steps the inverse may take.
pub(crate) const MAX_ITERATIONS: usize = 100;
/// The inverse's convergence test: |distort(x, y) − (x_d, y_d)| ≤ this
/// times max(1, |(x_d, y_d)|), in normalised units (relative beyond a unit
/// radius, where doubles no longer resolve 1e-12).
pub(crate) const TOLERANCE: f64 = 1e-12;

/// The bisections of [`Radtan::undistort`]'s start: the radius within
/// 2⁻²⁰ r_max, which Newton polishes to the same tolerance. With 60 (to
/// the last bit) a catadioptric-radtan frame took 69 ms to render, with
/// 20 it takes 23 ms.
const START_BISECTIONS: usize = 20;
/// The largest r² of the valid region (r = 1000: 89.94° on a pinhole),
/// where the monotonicity search stops: beyond it a polynomial of degree 7
/// reaches 10⁴² and its inverse is no longer resolvable in doubles.
const R2_LIMIT: f64 = 1e6;

/// The affine map from distorted normalised points (x_d, y_d) to pixels:
/// u = fu x_d + skew y_d + u0, v = fv y_d + v0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PixelMap {
    fu: f64,
    fv: f64,
    u0: f64,
    v0: f64,
    skew: f64,
}

impl PixelMap {
    /// The map of focal lengths fu, fv (px), principal point (u0, v0)
    /// (px) and skew, in the order of K's first row, then its second.
    pub(crate) fn new(fu: f64, skew: f64, u0: f64, fv: f64, v0: f64) -> Self {
        Self {
            fu,
            fv,
            u0,
            v0,
            skew,
        }
    }
}

/// Why (x_d, y_d) has no undistorted point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Undistort {
    /// The solution is outside the valid region, or there is none.
    Outside,
    /// Newton did not meet [`TOLERANCE`].
    NotConverged { iterations: usize, residual: f64 },
}

impl Undistort {
    /// The [`LiftError`] of pixel (u, v) of the `model` camera whose region
    /// is `condition`.
    pub(crate) fn lift_error(
        self,
        u: f64,
        v: f64,
        model: &'static str,
        condition: &'static str,
    ) -> LiftError {
        match self {
            Undistort::Outside => LiftError::OutsideModel {
                u,
                v,
                model,
                condition,
            },
            Undistort::NotConverged {
                iterations,
                residual,
            } => LiftError::NotConverged {
                u,
                v,
                model,
                iterations,
                residual,
            },
        }
    }
}

/// The coefficients (k1, k2, p1, p2, k3) and their valid region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Radtan {
    k1: f64,
    k2: f64,
    p1: f64,
    p2: f64,
    k3: f64,
    r2_max: f64,
}

impl Radtan {
    pub(crate) fn new(k1: f64, k2: f64, p1: f64, p2: f64, k3: f64) -> Self {
        // The margin of the radial slopes R and d(r R)/dr over the least
        // slope plus the tangential terms' largest (the spectral norm of
        // their Jacobian is at most 6 r (|p1| + |p2|)).
        let margin = |s: f64| {
            let radial = 1.0 + s * (k1 + s * (k2 + s * k3));
            let slope = 1.0 + s * (3.0 * k1 + s * (5.0 * k2 + s * 7.0 * k3));
            radial.min(slope) - MIN_RADIAL_SLOPE - 6.0 * s.sqrt() * (p1.abs() + p2.abs())
        };
        // Geometric scan for the first r² where the margin vanishes, then
        // bisection.
        let mut r2_max = R2_LIMIT;
        let (mut lo, mut s) = (0.0, 1e-6);
        while s <= R2_LIMIT {
            if margin(s) <= 0.0 {
                let mut hi = s;
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if margin(mid) > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                r2_max = lo;
                break;
            }
            lo = s;
            s *= 1.02;
        }
        Self {
            k1,
            k2,
            p1,
            p2,
            k3,
            r2_max,
        }
    }

    /// r²_max of the valid region.
    #[cfg(test)]
    pub(crate) fn r2_max(&self) -> f64 {
        self.r2_max
    }

    /// R(r²) = 1 + k1 r² + k2 r⁴ + k3 r⁶.
    fn radial(&self, s: f64) -> f64 {
        1.0 + s * (self.k1 + s * (self.k2 + s * self.k3))
    }

    /// (x_d, y_d).
    pub(crate) fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let s = x * x + y * y;
        let radial = self.radial(s);
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (s + 2.0 * x * x),
            y * radial + self.p1 * (s + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// ∂(x_d, y_d)/∂(x, y).
    pub(crate) fn d_point(&self, x: f64, y: f64) -> Matrix2<f64> {
        let s = x * x + y * y;
        let radial = self.radial(s);
        let d_radial = self.k1 + s * (2.0 * self.k2 + s * 3.0 * self.k3);
        let (p1, p2) = (self.p1, self.p2);
        Matrix2::new(
            radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x,
            2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y,
            2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y,
            radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x,
        )
    }

    /// ∂(x_d, y_d)/∂(k1, k2, p1, p2, k3).
    pub(crate) fn d_coefficients(x: f64, y: f64) -> Matrix2x5<f64> {
        let s = x * x + y * y;
        Matrix2x5::new(
            x * s,
            x * s * s,
            2.0 * x * y,
            s + 2.0 * x * x,
            x * s * s * s,
            y * s,
            y * s * s,
            s + 2.0 * y * y,
            2.0 * x * y,
            y * s * s * s,
        )
    }

    /// Whether (x, y) is in the valid region, the disc r² < r²_max.
    pub(crate) fn in_region(&self, x: f64, y: f64) -> bool {
        x * x + y * y < self.r2_max
    }

    /// The start of [`Self::undistort`]: the inverse of the radial part
    /// alone, r R(r²) = |(x_d, y_d)| on [0, r_max) (increasing there), by
    /// [`START_BISECTIONS`] bisections; the rest of the radius, and the
    /// tangential terms (10⁻³ on real lenses), are left to Newton. A radius
    /// beyond r_max R(r²_max) starts just inside r_max.
    fn radial_start(&self, target: &Vector2<f64>) -> Vector2<f64> {
        let rd = target.norm();
        if rd == 0.0 {
            return *target;
        }
        let radius = |r: f64| r * self.radial(r * r);
        let (mut lo, mut hi) = (0.0, self.r2_max.sqrt());
        if radius(hi) <= rd {
            return target * (0.999 * hi / rd);
        }
        for _ in 0..START_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if radius(mid) < rd {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        target * (0.5 * (lo + hi) / rd)
    }

    /// The (x, y) of the valid region with distort(x, y) = (x_d, y_d):
    /// Newton from the radial inverse ([`Self::radial_start`]), halving a step that would leave the region
    /// or grow the residual. Converged once the residual is ≤ [`TOLERANCE`]
    /// (relative beyond a unit radius) and the next step is ≤ it too, or
    /// no longer lowers the residual (its rounding floor): near the
    /// region's edge the map is flat, and a residual of 1e-12 there is a
    /// larger error in (x, y).
    pub(crate) fn undistort(&self, xd: f64, yd: f64) -> Result<(f64, f64), Undistort> {
        let target = Vector2::new(xd, yd);
        let mut start = self.radial_start(&target);
        if !self.in_region(start.x, start.y) {
            start = Vector2::zeros();
        }
        self.newton(&target, start)
    }

    /// [`Self::undistort`], with Newton started from `near` (the solution
    /// for a nearby point, say) when there is one in the valid region: a
    /// start a thousandth of a pixel off takes one or two steps, where the
    /// radial start takes several and its bisections. The solution is the
    /// same one (the map is one-to-one on the region) to [`TOLERANCE`];
    /// when Newton from `near` fails, or `near` is not in the region, the
    /// answer is [`Self::undistort`]'s.
    pub(crate) fn undistort_near(
        &self,
        xd: f64,
        yd: f64,
        near: Option<(f64, f64)>,
    ) -> Result<(f64, f64), Undistort> {
        // in_region is false for NaN.
        if let Some((x, y)) = near.filter(|&(x, y)| self.in_region(x, y)) {
            if let Ok(solution) = self.newton(&Vector2::new(xd, yd), Vector2::new(x, y)) {
                return Ok(solution);
            }
        }
        self.undistort(xd, yd)
    }

    /// The undistorted normalised point of `pixel`, seen through the pixel
    /// map `pixels` and this distortion: [`Self::undistort_near`] of its
    /// distorted point, with the [`LiftError`]s of the `model` camera whose
    /// region is `condition`. The first step of both radial-tangential
    /// models' lifts.
    pub(crate) fn undistort_pixel(
        &self,
        pixel: &Pixel,
        pixels: &PixelMap,
        near: Option<(f64, f64)>,
        model: &'static str,
        condition: &'static str,
    ) -> Result<(f64, f64), LiftError> {
        let (u, v) = (pixel.x, pixel.y);
        if !(u.is_finite() && v.is_finite()) {
            return Err(LiftError::NonFinite { u, v });
        }
        let yd = (v - pixels.v0) / pixels.fv;
        let xd = (u - pixels.u0 - pixels.skew * yd) / pixels.fu;
        self.undistort_near(xd, yd, near)
            .map_err(|e| e.lift_error(u, v, model, condition))
    }

    /// Newton's iteration for distort(x, y) = `target` from `start`, in
    /// the valid region ([`Self::undistort`]).
    fn newton(&self, target: &Vector2<f64>, start: Vector2<f64>) -> Result<(f64, f64), Undistort> {
        let target = *target;
        let tolerance = TOLERANCE * target.norm().max(1.0);
        let residual_at = |p: &Vector2<f64>| {
            let (a, b) = self.distort(p.x, p.y);
            Vector2::new(a, b) - target
        };
        let mut p = start;
        let mut residual = residual_at(&p);
        for iteration in 0..MAX_ITERATIONS {
            let Some(inverse) = self.d_point(p.x, p.y).try_inverse() else {
                return Err(Undistort::Outside);
            };
            let step = inverse * residual;
            if residual.norm() <= tolerance {
                // Polishing: the full step, kept only if it helps, until
                // it is below the tolerance too.
                let trial = p - step;
                let r = residual_at(&trial);
                if !(r.norm() < residual.norm() && self.in_region(trial.x, trial.y)) {
                    return Ok((p.x, p.y));
                }
                (p, residual) = (trial, r);
                if step.norm() <= TOLERANCE * p.norm().max(1.0) {
                    return Ok((p.x, p.y));
                }
                continue;
            }
            let mut t = 1.0;
            loop {
                let trial = p - step * t;
                if self.in_region(trial.x, trial.y) {
                    let r = residual_at(&trial);
                    if r.norm() < residual.norm() {
                        p = trial;
                        residual = r;
                        break;
                    }
                }
                t *= 0.5;
                if t < 1e-12 {
                    // No step inside the region reduces the residual: the
                    // point's preimage lies outside it (or nowhere).
                    return if residual.norm() <= 1e3 * tolerance {
                        Err(Undistort::NotConverged {
                            iterations: iteration,
                            residual: residual.norm(),
                        })
                    } else {
                        Err(Undistort::Outside)
                    };
                }
            }
        }
        if residual.norm() <= tolerance {
            Ok((p.x, p.y))
        } else {
            Err(Undistort::NotConverged {
                iterations: MAX_ITERATIONS,
                residual: residual.norm(),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_region_ends_where_the_radial_map_stops_growing() {
        // 1 + 3 k1 s = 1e-4 at s = (1 − 1e-4)/0.6 for k1 = −0.2 (k2 = k3 = 0),
        // just inside the fold at s = 1/0.6.
        let d = Radtan::new(-0.2, 0.0, 0.0, 0.0, 0.0);
        let expected = (1.0 - MIN_RADIAL_SLOPE) / 0.6;
        assert!((d.r2_max() - expected).abs() < 1e-12, "{}", d.r2_max());
        // r R(r²) has its maximum there.
        let radius = |s: f64| s.sqrt() * (1.0 - 0.2 * s);
        let s = d.r2_max();
        assert!(radius(s) > radius(s * 0.99) && radius(s) > radius(s * 1.01));
        assert_eq!(Radtan::new(0.1, 0.01, 0.0, 0.0, 0.0).r2_max(), R2_LIMIT);
    }

    #[test]
    fn on_the_region_the_map_is_steep_and_one_to_one_whatever_the_tangential_terms() {
        // Real-lens coefficients and a lens whose radial slope dips to
        // 0.0035 (no fold: 1 + 3 k1 s + 5 k2 s² has no root), where
        // tangential terms of 1e-3 would otherwise fold the map.
        for (k1, k2, p1, p2, k3) in [
            (-0.28, 0.07, 1e-3, -2e-3, -0.01),
            (-0.278, 0.0349, -4.45e-4, 4.9e-5, 0.0),
            (-0.35, -0.05, -5e-4, 5e-4, -0.03),
        ] {
            let d = Radtan::new(k1, k2, p1, p2, k3);
            let r_max = d.r2_max().sqrt();
            let mut checked = 0;
            for i in 0..=40 {
                for j in 0..72 {
                    let r = r_max * i as f64 / 40.0 * (1.0 - 1e-9);
                    let angle = std::f64::consts::PI * j as f64 / 36.0;
                    let (x, y) = (r * angle.cos(), r * angle.sin());
                    assert!(d.in_region(x, y));
                    let jacobian = d.d_point(x, y);
                    let singular = jacobian.singular_values();
                    assert!(
                        singular.min() >= MIN_RADIAL_SLOPE,
                        "{k1}: {singular} at r {r}"
                    );
                    let symmetric = jacobian + jacobian.transpose();
                    assert!(symmetric.symmetric_eigenvalues().min() > 0.0);
                    checked += 1;
                }
            }
            assert_eq!(checked, 41 * 72);
            // The region is the disc: it ends at its edge.
            assert!(!d.in_region(r_max * (1.0 + 1e-9), 0.0));
        }
    }

    #[test]
    fn undistort_inverts_distort_in_the_region_and_refuses_outside() {
        let d = Radtan::new(-0.28, 0.07, 1e-3, -2e-3, -0.01);
        let mut inverted = 0;
        for i in -20..=20 {
            for j in -20..=20 {
                let (x, y) = (i as f64 * 0.06, j as f64 * 0.05);
                if !d.in_region(x, y) {
                    continue;
                }
                let (xd, yd) = d.distort(x, y);
                let (a, b) = d.undistort(xd, yd).unwrap_or_else(|e| {
                    panic!("({x}, {y}) → ({xd}, {yd}): {e:?}, r2_max {}", d.r2_max())
                });
                assert!(
                    (a - x).abs() < 1e-11 && (b - y).abs() < 1e-11,
                    "({x}, {y}): ({a}, {b})"
                );
                inverted += 1;
            }
        }
        assert!(inverted > 800, "{inverted}");
        // Beyond the largest distorted radius there is no preimage.
        let s = d.r2_max();
        let (xd, _) = d.distort(s.sqrt(), 0.0);
        assert_eq!(d.undistort(xd * 1.05, 0.0), Err(Undistort::Outside));
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let d = Radtan::new(-0.28, 0.07, 1e-3, -2e-3, -0.01);
        let (x, y, h) = (0.31, -0.22, 1e-6);
        let j = d.d_point(x, y);
        let fd = |dx: f64, dy: f64| {
            let (a, b) = d.distort(x + dx, y + dy);
            let (c, e) = d.distort(x - dx, y - dy);
            Vector2::new(a - c, b - e) / (2.0 * h)
        };
        assert!((j.column(0) - fd(h, 0.0)).norm() < 1e-8);
        assert!((j.column(1) - fd(0.0, h)).norm() < 1e-8);
        let jc = Radtan::d_coefficients(x, y);
        let k = [-0.28, 0.07, 1e-3, -2e-3, -0.01];
        for c in 0..5 {
            let (mut plus, mut minus) = (k, k);
            plus[c] += h;
            minus[c] -= h;
            let (a, b) = Radtan::new(plus[0], plus[1], plus[2], plus[3], plus[4]).distort(x, y);
            let (e, f) =
                Radtan::new(minus[0], minus[1], minus[2], minus[3], minus[4]).distort(x, y);
            let numeric = Vector2::new(a - e, b - f) / (2.0 * h);
            assert!((jc.column(c) - numeric).norm() < 1e-8, "coefficient {c}");
        }
    }
}
