//! Convex cones of rays that hold every ray through a block of pixels,
//! for cameras whose rays through a straight image segment do not lie in
//! one plane (the unified model with ξ > 0), so that a block's corner rays
//! alone do not span them.

use nalgebra::{Vector2, Vector3};

/// Four rays whose convex cone holds every ray within `deviation` of the
/// convex cone of `corners`, where the deviation is that of an
/// unnormalised ray (a length along it, of rays at the scale of
/// `corners`), or `None` when this cannot be shown: the corners in order
/// around the block, `centre` a ray inside it.
///
/// In the plane r · m = 1, m the unit `centre`, the cone of the corners
/// is the quadrilateral Q of their points g_k. A ray r = q + d with q in
/// that cone and |d| ≤ `deviation` turns from q by at most
/// asin(`deviation` / μ), μ = min_k c_k · m ≤ |q|; along that turn its
/// point in the plane moves by at most the angle times 1 + tan² of the
/// largest angle from m. When Q is convex and holds m's point 0 inside,
/// at distance r_in from its nearest edge, scaling it about 0 by
/// 1 + (that distance) / r_in moves every edge out by at least that
/// distance, so the scaled quadrilateral, the cone of m + s g_k, holds r.
pub(super) fn widened_cone(
    corners: [Vector3<f64>; 4],
    centre: Vector3<f64>,
    deviation: f64,
) -> Option<[Vector3<f64>; 4]> {
    let m = centre.try_normalize(0.0)?;
    let mu = corners
        .iter()
        .map(|c| c.dot(&m))
        .fold(f64::INFINITY, f64::min);
    // Written to fail on NaN: a ray at or beyond 90° from the centre, or a
    // deviation that is not small beside the rays.
    if !(mu > 0.0 && deviation >= 0.0 && deviation < 0.5 * mu) {
        return None;
    }
    let turn = (deviation / mu).asin();
    // An orthonormal basis of the plane's directions.
    let helper = if m.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = m.cross(&helper).normalize();
    let e2 = m.cross(&e1);
    let points = corners.map(|c| {
        let g = c / c.dot(&m) - m;
        Vector2::new(g.dot(&e1), g.dot(&e2))
    });
    let farthest = points.iter().map(|g| g.norm()).fold(0.0, f64::max);
    let steepest = (farthest.atan() + turn).tan();
    if !(steepest.is_finite() && farthest.atan() + turn < 1.5) {
        return None;
    }
    let moved = turn * (1.0 + steepest * steepest);
    // Convex, turning one way, with 0 strictly inside: every edge has 0 and
    // the next corner on the same side.
    let cross = |a: Vector2<f64>, b: Vector2<f64>| a.x * b.y - a.y * b.x;
    let mut inradius = f64::INFINITY;
    let mut sign = 0.0;
    for k in 0..4 {
        let (a, b, next) = (points[k], points[(k + 1) % 4], points[(k + 2) % 4]);
        let edge = b - a;
        let length = edge.norm();
        let origin_side = cross(edge, -a);
        let turn_side = cross(edge, next - b);
        if sign == 0.0 {
            sign = origin_side.signum();
        }
        if !(length > 0.0 && origin_side * sign > 0.0 && turn_side * sign > 0.0) {
            return None;
        }
        inradius = inradius.min(origin_side.abs() / length);
    }
    // A relative 1e-9 beyond the bound for the rounding of the rays.
    let scale = 1.0 + moved / inradius + 1e-9;
    if !scale.is_finite() {
        return None;
    }
    Some(corners.map(|c| m + (c / c.dot(&m) - m) * scale))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Pixel, UnifiedCamera, UnifiedParams};
    use rand::{Rng, SeedableRng};

    /// Whether `ray` lies in the convex cone of the four `rays` (in order
    /// around it), with `slack` of its length.
    fn in_cone(rays: &[Vector3<f64>; 4], ray: &Vector3<f64>, slack: f64) -> bool {
        let centre: Vector3<f64> = rays.iter().map(|r| r.normalize()).sum();
        (0..4).all(|k| {
            let mut normal = rays[k].cross(&rays[(k + 1) % 4]).normalize();
            if normal.dot(&centre) < 0.0 {
                normal = -normal;
            }
            normal.dot(&ray.normalize()) >= -slack
        })
    }

    fn catadioptric(xi: f64) -> UnifiedCamera {
        UnifiedCamera::new(UnifiedParams {
            fu: 300.0,
            fv: 310.0,
            skew: 0.4,
            u0: 640.0,
            v0: 512.0,
            xi,
            width: 1280,
            height: 1024,
        })
        .unwrap()
    }

    #[test]
    fn a_widened_cone_holds_every_ray_of_its_block() {
        // Blocks all over catadioptric images (ξ = 0.8 and 1): the rays
        // through a block's pixels, bent from its corners' cone by up to
        // the bilinear bound on ray_z, all lie in the widened cone; for
        // large blocks, many lie outside the corners' own cone.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut outside_corner_cone, mut blocks) = (0, 0);
        for xi in [0.8, 1.0] {
            let camera = catadioptric(xi);
            let blend = camera.ray_z_blend_bound().unwrap();
            let ray = |u: f64, v: f64| camera.unnormalised_ray(&Pixel::new(u, v)).unwrap();
            for side in [8.0, 64.0] {
                for _ in 0..300 {
                    let (u0, v0) = (rng.random_range(0.0..1200.0), rng.random_range(0.0..950.0));
                    let (u1, v1) = (u0 + side, v0 + side * 0.75);
                    let corners = [ray(u0, v0), ray(u1, v0), ray(u1, v1), ray(u0, v1)];
                    let centre = ray(0.5 * (u0 + u1), 0.5 * (v0 + v1));
                    let (bu, bv) = (u1 - u0, v1 - v0);
                    let Some(widened) = widened_cone(corners, centre, blend.over(bu, bv)) else {
                        continue;
                    };
                    blocks += 1;
                    for _ in 0..200 {
                        let r = ray(rng.random_range(u0..=u1), rng.random_range(v0..=v1));
                        assert!(
                            in_cone(&widened, &r, 0.0),
                            "ξ = {xi}, block at ({u0}, {v0}) of side {side}"
                        );
                        if !in_cone(&corners, &r, 0.0) {
                            outside_corner_cone += 1;
                        }
                    }
                }
            }
        }
        assert!(blocks > 1000, "{blocks} blocks widened");
        assert!(outside_corner_cone > 1000, "{outside_corner_cone}");
    }

    #[test]
    fn a_cone_that_cannot_be_shown_is_none() {
        let corners = [
            Vector3::new(-0.1, -0.1, 1.0),
            Vector3::new(0.1, -0.1, 1.0),
            Vector3::new(0.1, 0.1, 1.0),
            Vector3::new(-0.1, 0.1, 1.0),
        ];
        let centre = Vector3::z();
        // No deviation: the corners' own cone, scaled by 1 + 1e-9.
        let same = widened_cone(corners, centre, 0.0).unwrap();
        for (w, c) in same.iter().zip(&corners) {
            assert!((w - c).norm() < 1e-8);
        }
        // A centre outside the block, a crossed quadrilateral, NaN, a
        // deviation as large as the rays.
        assert!(widened_cone(corners, Vector3::new(0.5, 0.0, 1.0), 0.0).is_none());
        let crossed = [corners[0], corners[2], corners[1], corners[3]];
        assert!(widened_cone(crossed, centre, 0.0).is_none());
        assert!(widened_cone(corners, centre, f64::NAN).is_none());
        assert!(widened_cone(corners, Vector3::repeat(f64::NAN), 0.0).is_none());
        assert!(widened_cone(corners, centre, 0.9).is_none());
    }
}
