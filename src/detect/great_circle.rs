//! Sphere-aware corner refinement. A straight 3D edge projects to a great
//! circle of the unit sphere (§II-B, after eq. 4: a line's interpretation
//! plane passes through the sphere centre, d = 0), so through any central
//! camera a tag's sides are fitted as planes through the centre rather than
//! as image lines, and its corners are the intersections of adjacent circles.

use super::TagDetection;
use crate::camera::{CentralCamera, Pixel};
use crate::render::GrayImage;
use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};

/// Step (px) between samples of an intensity profile.
const PROFILE_STEP: f64 = 0.25;
/// How far (px) a profile reaches outside the tag, into its white border, at
/// most: it stops earlier where the white ends ([`RETURN_SHARE`]).
const OUTER_REACH: f64 = 3.0;
/// A profile's white side ends where it falls back from its peak by this
/// share of its rise ([`edge_offset`]): on a board whose tags nearly fill
/// the pitch, 3 px outside a tag can be the next tag's black ring or the
/// grey beyond the board.
const RETURN_SHARE: f64 = 0.25;
/// How far a profile reaches inside the tag, in cells: the black ring is
/// one cell wide, and data cells beyond it may be white.
const INNER_REACH_CELLS: f64 = 0.7;
/// Profiles reach at most this far inside (px).
const MAX_INNER_REACH: f64 = 3.0;
/// Profiles need at least this much contrast (grey levels).
const MIN_CONTRAST: f64 = 20.0;
/// Edge samples keep this fraction of a side's length away from its corners.
const END_MARGIN: f64 = 0.12;
/// Fewest edge points for a side's fit.
const MIN_EDGE_POINTS: usize = 4;
/// Refinement passes: the second re-centres the profiles on the fitted arcs.
const PASSES: usize = 2;
/// A refined corner may move this far (px) from the detected one, or
/// [`MAX_CORNER_SHIFT_SIDES`] of its sides' mean length if more: AprilTag
/// fits straight lines to sides that a wide lens curves, and its corners of
/// large tags can be several pixels off. A corner that moves further is
/// kept as detected ([`Refined::kept_raw`]).
const MAX_CORNER_SHIFT: f64 = 4.0;
/// The shift bound in side lengths.
const MAX_CORNER_SHIFT_SIDES: f64 = 0.15;

/// Grey level at `p` by bilinear interpolation, pixel centres at integers
/// ([`crate::conventions::pixel_centre`]).
fn bilinear(image: &GrayImage, p: &Pixel) -> Option<f64> {
    let (x0, y0) = (p.x.floor(), p.y.floor());
    if !(x0 >= 0.0
        && y0 >= 0.0
        && x0 + 1.0 < image.width() as f64
        && y0 + 1.0 < image.height() as f64)
    {
        return None;
    }
    let (fx, fy) = (p.x - x0, p.y - y0);
    let (x, y) = (x0 as u32, y0 as u32);
    let at = |dx, dy| image.get_pixel(x + dx, y + dy).0[0] as f64;
    Some(
        at(0, 0) * (1.0 - fx) * (1.0 - fy)
            + at(1, 0) * fx * (1.0 - fy)
            + at(0, 1) * (1.0 - fx) * fy
            + at(1, 1) * fx * fy,
    )
}

/// Signed offset (px, along `outward`) of the black-to-white edge near `p`.
///
/// The area method: with q(s) the profile normalised from the inner level
/// (0) to the outer level (1) over s ∈ [−inner, outer], a step at e has
/// ∫q ds = outer − e. Blur by any symmetric kernel (pixel area, bilinear
/// interpolation, optics) leaves the integral unchanged, so the estimate is
/// unbiased as long as the profile spans the whole transition.
fn edge_offset(image: &GrayImage, p: &Pixel, outward: &Vector2<f64>, inner: f64) -> Option<f64> {
    let n = ((inner + OUTER_REACH) / PROFILE_STEP).round() as usize + 1;
    let mut values = Vec::with_capacity(n);
    for i in 0..n {
        let s = -inner + i as f64 * PROFILE_STEP;
        values.push(bilinear(image, &(p + outward * s))?);
    }
    let ends = (1.0 / PROFILE_STEP) as usize; // one pixel's worth at each end
    let inside = values[..2].iter().sum::<f64>() / 2.0;
    // The white side ends where the profile falls back from its peak by more
    // than a quarter of its rise: the next tag's black ring, or the grey
    // beyond the board, on boards whose tags nearly fill the pitch. The
    // profile stops at its peak there.
    let mut peak = 0;
    let mut cut = false;
    for (i, &v) in values.iter().enumerate() {
        if v > values[peak] {
            peak = i;
        }
        let rise = values[peak] - inside;
        if rise > MIN_CONTRAST && v < values[peak] - RETURN_SHARE * rise {
            values.truncate(peak + 1);
            cut = true;
            break;
        }
    }
    let n = values.len();
    if n < 2 * ends + 2 {
        return None;
    }
    // The white level: the last pixel's worth, or the peak of a cut profile
    // (which ends where the white does, without a plateau to average).
    let outside = if cut {
        values[n - 1]
    } else {
        values[n - ends..].iter().sum::<f64>() / ends as f64
    };
    let contrast = outside - inside;
    if contrast < MIN_CONTRAST {
        return None;
    }
    let area: f64 = values
        .windows(2)
        .map(|w| 0.5 * (w[0] + w[1] - 2.0 * inside) / contrast * PROFILE_STEP)
        .sum();
    let end = (n - 1) as f64 * PROFILE_STEP - inner;
    let edge = end - area;
    // The profile must reach half a pixel beyond the edge into the white.
    (edge > -inner && edge < end - 0.5).then_some(edge)
}

/// The unit normal of the plane through the sphere centre that best fits
/// `points` (smallest eigenvector of Σ S Sᵀ).
fn fit_great_circle(points: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    if points.len() < MIN_EDGE_POINTS {
        return None;
    }
    let scatter: Matrix3<f64> = points.iter().map(|s| s * s.transpose()).sum();
    let eigen = SymmetricEigen::new(scatter);
    let i = eigen.eigenvalues.imin();
    Some(eigen.eigenvectors.column(i).into_owned())
}

/// Perpendicular of `v`, pointing away from `centre` as seen from `at`.
fn outward_normal(v: &Vector2<f64>, at: &Pixel, centre: &Pixel) -> Option<Vector2<f64>> {
    let n = Vector2::new(-v.y, v.x).try_normalize(1e-9)?;
    Some(if n.dot(&(at - centre)) < 0.0 { -n } else { n })
}

/// Refine one tag. Each side is sampled between its corners; at each sample
/// the edge is located to sub-pixel precision along the image normal
/// (the area method), lifted through `camera`, and a great circle is fitted
/// to the side's edge points. Corners are the intersections of adjacent
/// circles, the centre the intersection of the diagonals' circles (exact
/// for any central projection of a planar square). A second pass re-centres
/// the profiles on the fitted arcs. Returns `None` when a side has too few
/// edge points; a corner that would move further than its bound
/// (4 px, or 0.15 of its sides' mean length if more) is kept as detected,
/// and said so.
pub fn refine_tag(
    image: &GrayImage,
    camera: &dyn CentralCamera,
    tag: &TagDetection,
) -> Option<Refined> {
    let raw: Vec<Vector3<f64>> = tag
        .corners
        .iter()
        .map(|c| camera.lift(c).ok())
        .collect::<Option<_>>()?;
    let mut corners_sphere = raw.clone();
    let mut corners_pixel = tag.corners;
    let mut normals = [Vector3::zeros(); 4];
    for pass in 0..PASSES {
        let centre_pixel =
            Pixel::from(corners_pixel.iter().map(|c| c.coords).sum::<Vector2<f64>>() / 4.0);
        // `side` names a side and its two corners; it indexes three arrays.
        #[allow(clippy::needless_range_loop)]
        for side in 0..4 {
            let (a, b) = (side, (side + 1) % 4);
            let length = (corners_pixel[b] - corners_pixel[a]).norm();
            let inner = (INNER_REACH_CELLS * length / 8.0).min(MAX_INNER_REACH);
            let count = ((length / 1.5).round() as usize).clamp(6, 60);
            let mut edge_points = Vec::with_capacity(count);
            for i in 0..count {
                let t = END_MARGIN + (1.0 - 2.0 * END_MARGIN) * i as f64 / (count - 1) as f64;
                // The expected edge: the straight side, then the fitted arc.
                let (at, tangent) = if pass == 0 {
                    let at = corners_pixel[a] + (corners_pixel[b] - corners_pixel[a]) * t;
                    (at, corners_pixel[b] - corners_pixel[a])
                } else {
                    let on_arc = |t: f64| -> Option<Pixel> {
                        let s = corners_sphere[a] * (1.0 - t) + corners_sphere[b] * t;
                        let s = s - normals[side] * normals[side].dot(&s);
                        camera.project(&s).ok()
                    };
                    let (Some(at), Some(before), Some(after)) =
                        (on_arc(t), on_arc(t - 0.01), on_arc(t + 0.01))
                    else {
                        continue;
                    };
                    (at, after - before)
                };
                let Some(outward) = outward_normal(&tangent, &at, &centre_pixel) else {
                    continue;
                };
                let Some(offset) = edge_offset(image, &at, &outward, inner) else {
                    continue;
                };
                if let Ok(s) = camera.lift(&(at + outward * offset)) {
                    edge_points.push(s);
                }
            }
            normals[side] = fit_great_circle(&edge_points)?;
        }
        for k in 0..4 {
            let previous = (k + 3) % 4;
            let s = normals[previous].cross(&normals[k]).try_normalize(1e-12)?;
            corners_sphere[k] = if s.dot(&raw[k]) < 0.0 { -s } else { s };
            corners_pixel[k] = camera.project(&corners_sphere[k]).ok()?;
        }
    }
    // Per corner: one that moved beyond its bound keeps its detected
    // position (and its detected ray).
    let side = |a: usize, b: usize| (tag.corners[b] - tag.corners[a]).norm();
    let mut kept_raw = [false; 4];
    for k in 0..4 {
        let sides = 0.5 * (side(k, (k + 1) % 4) + side((k + 3) % 4, k));
        let bound = MAX_CORNER_SHIFT.max(MAX_CORNER_SHIFT_SIDES * sides);
        if (corners_pixel[k] - tag.corners[k]).norm() > bound {
            kept_raw[k] = true;
            corners_pixel[k] = tag.corners[k];
            corners_sphere[k] = raw[k];
        }
    }
    let diagonal_a = corners_sphere[0].cross(&corners_sphere[2]);
    let diagonal_b = corners_sphere[1].cross(&corners_sphere[3]);
    let mean: Vector3<f64> = corners_sphere.iter().sum();
    let centre = diagonal_a.cross(&diagonal_b).try_normalize(1e-12)?;
    let centre = if centre.dot(&mean) < 0.0 {
        -centre
    } else {
        centre
    };
    Some(Refined {
        tag: TagDetection {
            corners: corners_pixel,
            centre: camera.project(&centre).ok()?,
            ..*tag
        },
        kept_raw,
    })
}

/// A refined tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// The tag, its corners and centre refined but for those `kept_raw`.
    pub tag: TagDetection,
    /// Corners kept as detected: the refined one moved beyond its bound.
    pub kept_raw: [bool; 4],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_method_locates_a_blurred_step_without_bias() {
        // A vertical step at x = 10.3 rendered with pixel-area averaging.
        let mut image = GrayImage::new(30, 10);
        for (x, _, p) in image.enumerate_pixels_mut() {
            let coverage = ((x as f64 + 0.5) - 10.3).clamp(0.0, 1.0);
            p.0[0] = (30.0 + 195.0 * coverage).round() as u8;
        }
        let e = edge_offset(&image, &Pixel::new(9.0, 5.0), &Vector2::x(), 3.0).unwrap();
        assert!((9.0 + e - 10.3).abs() < 0.01, "edge at {}", 9.0 + e);
    }

    /// Regression (tags that nearly fill the pitch): a white gap of 1.6 px
    /// and then the next tag's black, within the profile's 3 px reach. Cut
    /// where the white ends, the edge is exact.
    #[test]
    fn a_narrow_white_gap_does_not_pull_the_edge() {
        let mut image = GrayImage::new(30, 10);
        for (x, _, p) in image.enumerate_pixels_mut() {
            let centre = x as f64 + 0.5;
            // White on [10, 11.6], black elsewhere, pixel-area averaged.
            let white = (centre - 10.0).clamp(0.0, 1.0) - (centre - 11.6).clamp(0.0, 1.0);
            p.0[0] = (30.0 + 195.0 * white).round() as u8;
        }
        let e = edge_offset(&image, &Pixel::new(9.0, 5.0), &Vector2::x(), 3.0).unwrap();
        assert!((9.0 + e - 10.0).abs() < 0.02, "edge at {}", 9.0 + e);
    }

    #[test]
    fn great_circle_fit_recovers_a_plane() {
        let n = Vector3::new(0.2, -0.4, 0.9).normalize();
        let u = n.cross(&Vector3::x()).normalize();
        let v = n.cross(&u);
        let points: Vec<_> = (0..10)
            .map(|i| u * (i as f64 * 0.1).cos() + v * (i as f64 * 0.1).sin())
            .collect();
        let fit = fit_great_circle(&points).unwrap();
        assert!((fit.dot(&n).abs() - 1.0).abs() < 1e-12);
    }
}
