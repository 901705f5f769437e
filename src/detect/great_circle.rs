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
/// The most samples a profile takes: (MAX_INNER_REACH + OUTER_REACH) /
/// PROFILE_STEP + 1.
const PROFILE_SAMPLES: usize = 25;
/// Profiles need at least this much contrast (grey levels).
const MIN_CONTRAST: f64 = 20.0;
/// Edge samples keep this fraction of a side's length away from its corners.
const END_MARGIN: f64 = 0.12;
/// Fewest edge points for a side's fit.
const MIN_EDGE_POINTS: usize = 4;
/// Edge points further than this many robust deviations (1.4826 × the
/// median residual) from a side's fit to its better half are left out of
/// its final fit ([`fit_side`]).
const TRIM_MADS: f64 = 3.0;
/// ... but never those within this distance (px) of it.
const MIN_TRIM_PX: f64 = 0.05;
/// A side whose trimmed edge points lie further than this (px, RMS) from
/// their fitted great circle does not refine its corners: through the true
/// camera a straight side's edge is a great circle, and on rendered views
/// of every model the sides that miss it by more are the ones whose
/// corners refinement would make worse than AprilTag's.
pub const MAX_EDGE_FIT_RMS: f64 = 0.2;
/// Refinement passes at most: the second re-centres the profiles on the
/// fitted arcs. A tag whose sides are straight in the image
/// ([`STRAIGHT_SAG_PX`]) takes it only when the first moved a corner by
/// more than [`SETTLED_SHIFT_PX`]: otherwise the first pass's profiles,
/// laid along the detected sides, were centred on the arcs already.
///
/// Measured with `vsphere corners` (40 poses, σ = 0 and 2): through
/// exp1-images-paper's perspective camera, one pass reads the corners at
/// 0.0285 and 0.0334 px RMS, two at 0.0287 and 0.0334. (A first pass with
/// a third of the profiles, to place the arcs of curved sides, read those
/// of fisheye-eucm-images-ideal at 0.0477 px RMS against 0.0444.)
const PASSES: usize = 2;
/// A side is straight in the image when the middle of its arc lies within
/// this distance (px) of the line through its ends.
const STRAIGHT_SAG_PX: f64 = 0.05;
/// Corners that the first pass through straight sides moved by no more
/// than this (px) end the refinement.
const SETTLED_SHIFT_PX: f64 = 0.5;
/// A refined corner may move this far (px) from the detected one, or
/// [`MAX_CORNER_SHIFT_SIDES`] of its sides' mean length if more: AprilTag
/// fits straight lines to sides that a wide lens curves, and its corners of
/// large tags can be several pixels off. A corner that moves further is
/// kept as detected ([`Refined::kept_raw`]).
const MAX_CORNER_SHIFT: f64 = 4.0;
/// The shift bound in side lengths.
const MAX_CORNER_SHIFT_SIDES: f64 = 0.15;

/// Grey level at `p` by bilinear interpolation, pixel centres at integers
/// ([`crate::conventions::pixel_centre`]); None unless all four neighbours
/// are in the image. On the coordinates it accepts (0 ≤ x < width − 1,
/// and so for y), truncation is the floor: no library call for `floor`
/// (it was a tenth of the refinement's time on x86-64 without SSE4.1).
fn bilinear(image: &GrayImage, p: &Pixel) -> Option<f64> {
    // NaN fails every comparison.
    if !(p.x >= 0.0
        && p.y >= 0.0
        && p.x < f64::from(image.width()) - 1.0
        && p.y < f64::from(image.height()) - 1.0)
    {
        return None;
    }
    let (col, row) = (p.x as usize, p.y as usize);
    let (fx, fy) = (p.x - col as f64, p.y - row as f64);
    // Row-major grey bytes: the four neighbours are in bounds (checked
    // above), as a slice of two rows from the top-left one.
    let width = image.width() as usize;
    let first = row * width + col;
    let rows = &image.as_raw()[first..first + width + 2];
    let at = |dx: usize, dy: usize| f64::from(rows[dy * width + dx]);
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
    let mut profile = [0.0; PROFILE_SAMPLES];
    let values = profile.get_mut(..n)?;
    for (i, value) in values.iter_mut().enumerate() {
        let s = -inner + i as f64 * PROFILE_STEP;
        *value = bilinear(image, &(p + outward * s))?;
    }
    let mut values: &[f64] = values;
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
            values = &values[..=peak];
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

/// Pixel distance of each edge point from the projection of the great
/// circle `normal`: the point's ray moved onto the circle, projected.
fn pixel_residuals(
    camera: &dyn CentralCamera,
    normal: &Vector3<f64>,
    rays: &[Vector3<f64>],
    pixels: &[Pixel],
) -> Vec<f64> {
    rays.iter()
        .zip(pixels)
        .map(|(s, p)| {
            (s - normal * normal.dot(s))
                .try_normalize(1e-12)
                .and_then(|on| camera.project(&on).ok())
                .map_or(f64::INFINITY, |q| (q - p).norm())
        })
        .collect()
}

/// Fit a side's great circle, trimmed: a first fit to all points, a second
/// to the better half of them, then the final fit to every point within
/// [`TRIM_MADS`] robust deviations of the second (a few stray profiles, such
/// as one that crossed into a neighbour, pull a plain fit aside).
/// Returns the normal and the RMS pixel residual of the points kept.
fn fit_side(
    camera: &dyn CentralCamera,
    rays: &[Vector3<f64>],
    pixels: &[Pixel],
) -> Option<(Vector3<f64>, f64)> {
    let rms = |r: &[f64]| (r.iter().map(|r| r * r).sum::<f64>() / r.len() as f64).sqrt();
    let first = fit_great_circle(rays)?;
    let residuals = pixel_residuals(camera, &first, rays, pixels);
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let half = sorted[(sorted.len() - 1) / 2];
    let better: Vec<Vector3<f64>> = rays
        .iter()
        .zip(&residuals)
        .filter(|(_, &r)| r <= half)
        .map(|(s, _)| *s)
        .collect();
    let Some(second) = fit_great_circle(&better) else {
        return Some((first, rms(&residuals)));
    };
    let residuals = pixel_residuals(camera, &second, rays, pixels);
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let limit = (TRIM_MADS * 1.4826 * sorted[sorted.len() / 2]).max(MIN_TRIM_PX);
    let (kept_rays, kept_pixels): (Vec<_>, Vec<_>) = rays
        .iter()
        .zip(pixels)
        .zip(&residuals)
        .filter(|(_, &r)| r <= limit)
        .map(|((s, p), _)| (*s, *p))
        .unzip();
    let Some(normal) = fit_great_circle(&kept_rays) else {
        return Some((second, rms(&residuals)));
    };
    Some((
        normal,
        rms(&pixel_residuals(camera, &normal, &kept_rays, &kept_pixels)),
    ))
}

/// Whether each side of the quadrilateral `corners` (pixels; their rays
/// `rays`) is straight in the image through `camera`: the middle of its
/// great-circle arc (the normalised sum of its end rays, on the circle)
/// lies within [`STRAIGHT_SAG_PX`] of the line through its ends. Through a
/// perspective camera every side is; through a mirror or a fisheye lens,
/// only short ones near the centre. A comparison that meets NaN says no.
fn sides_are_straight(
    camera: &dyn CentralCamera,
    corners: &[Pixel; 4],
    rays: &[Vector3<f64>],
) -> bool {
    (0..4).all(|a| {
        let b = (a + 1) % 4;
        let chord = corners[b] - corners[a];
        (rays[a] + rays[b])
            .try_normalize(1e-12)
            .and_then(|middle| camera.project(&middle).ok())
            .is_some_and(|middle| {
                let off = middle - corners[a];
                (chord.x * off.y - chord.y * off.x).abs() <= STRAIGHT_SAG_PX * chord.norm()
            })
    })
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
/// the profiles on the fitted arcs, where they were not centred on them:
/// where a side curves in the image (its arc's middle more than 0.05 px
/// from the line through its ends) or the first pass moved a corner by
/// more than half a pixel. Returns `None` when a side has too few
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
    let mut fit_rms = [0.0; 4];
    let straight = sides_are_straight(camera, &corners_pixel, &raw);
    let mut passes = 0;
    for pass in 0..PASSES {
        passes = pass + 1;
        let centre_pixel =
            Pixel::from(corners_pixel.iter().map(|c| c.coords).sum::<Vector2<f64>>() / 4.0);
        // `side` names a side and its two corners; it indexes three arrays.
        #[allow(clippy::needless_range_loop)]
        for side in 0..4 {
            let (a, b) = (side, (side + 1) % 4);
            let length = (corners_pixel[b] - corners_pixel[a]).norm();
            // The black ring's width along this side's normal is a cell of
            // the tag's extent across the side: the mean of the two
            // adjacent sides, which differ from this one on a foreshortened
            // or strongly distorted tag.
            let across = 0.5
                * ((corners_pixel[(b + 1) % 4] - corners_pixel[b]).norm()
                    + (corners_pixel[a] - corners_pixel[(a + 3) % 4]).norm());
            let inner = (INNER_REACH_CELLS * across / 8.0).min(MAX_INNER_REACH);
            let count = ((length / 1.5).round() as usize).clamp(6, 60);
            let mut edge_points = Vec::with_capacity(count);
            let mut edge_pixels: Vec<Pixel> = Vec::with_capacity(count);
            for i in 0..count {
                let t = END_MARGIN + (1.0 - 2.0 * END_MARGIN) * i as f64 / (count - 1) as f64;
                // The expected edge: the straight side, then the fitted arc;
                // and a ray near the edge point's, that an iterative lift
                // starts from (`CentralCamera::lift_near`): the side's last
                // edge point's, then the arc's.
                let (at, tangent, near) = if pass == 0 {
                    let at = corners_pixel[a] + (corners_pixel[b] - corners_pixel[a]) * t;
                    let near = edge_points.last().copied().unwrap_or(raw[a]);
                    (at, corners_pixel[b] - corners_pixel[a], near)
                } else {
                    let on_arc = |t: f64| -> Vector3<f64> {
                        let s = corners_sphere[a] * (1.0 - t) + corners_sphere[b] * t;
                        s - normals[side] * normals[side].dot(&s)
                    };
                    let near = on_arc(t);
                    let (Ok(at), Ok(before), Ok(after)) = (
                        camera.project(&near),
                        camera.project(&on_arc(t - 0.01)),
                        camera.project(&on_arc(t + 0.01)),
                    ) else {
                        continue;
                    };
                    (at, after - before, near.normalize())
                };
                let Some(outward) = outward_normal(&tangent, &at, &centre_pixel) else {
                    continue;
                };
                let Some(offset) = edge_offset(image, &at, &outward, inner) else {
                    continue;
                };
                if let Ok(s) = camera.lift_near(&(at + outward * offset), &near) {
                    edge_points.push(s);
                    edge_pixels.push(at + outward * offset);
                }
            }
            let (normal, rms) = fit_side(camera, &edge_points, &edge_pixels)?;
            normals[side] = normal;
            fit_rms[side] = rms;
        }
        let laid_out = corners_pixel;
        for k in 0..4 {
            let previous = (k + 3) % 4;
            let s = normals[previous].cross(&normals[k]).try_normalize(1e-12)?;
            corners_sphere[k] = if s.dot(&raw[k]) < 0.0 { -s } else { s };
            corners_pixel[k] = camera.project(&corners_sphere[k]).ok()?;
        }
        // A NaN shift is not settled.
        let settled = (0..4).all(|k| (corners_pixel[k] - laid_out[k]).norm() <= SETTLED_SHIFT_PX);
        if straight && settled {
            break;
        }
    }
    // Per corner: one on a side whose edge points stray from a great circle,
    // or one that moved beyond its bound, keeps its detected position (and
    // its detected ray).
    let side = |a: usize, b: usize| (tag.corners[b] - tag.corners[a]).norm();
    let mut kept_raw = [None; 4];
    for k in 0..4 {
        let previous = (k + 3) % 4;
        let sides = 0.5 * (side(k, (k + 1) % 4) + side(previous, k));
        let bound = MAX_CORNER_SHIFT.max(MAX_CORNER_SHIFT_SIDES * sides);
        let worst_fit = crate::finite::max_or_nan(fit_rms[k], fit_rms[previous]);
        // A NaN fit is a poor one.
        let reason = if worst_fit.is_nan() || worst_fit > MAX_EDGE_FIT_RMS {
            Some(KeptRaw::PoorEdgeFit { rms_px: worst_fit })
        } else {
            let shift = (corners_pixel[k] - tag.corners[k]).norm();
            (shift > bound).then_some(KeptRaw::FarShift {
                shift_px: shift,
                bound_px: bound,
            })
        };
        if reason.is_some() {
            kept_raw[k] = reason;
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
        passes,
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
    /// Per corner, why it was kept as detected, or `None` if refined.
    pub kept_raw: [Option<KeptRaw>; 4],
    /// The passes made ([`refine_tag`]): 1 for straight sides whose
    /// corners settled in the first, else 2.
    pub passes: usize,
}

/// Why [`refine_tag`] kept a corner as AprilTag detected it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeptRaw {
    /// One of its two sides' edge points lie further from their great
    /// circle than [`MAX_EDGE_FIT_RMS`] px (RMS): the profiles measured
    /// something other than the side (a neighbour, the image's rim, a
    /// data cell), and the intersection would be wrong.
    PoorEdgeFit {
        /// The worse side's RMS residual (px).
        rms_px: f64,
    },
    /// The refined corner moved further from the detected one than its
    /// bound (4 px, or 0.15 of its sides' mean length if more).
    FarShift {
        /// The move (px).
        shift_px: f64,
        /// The bound (px).
        bound_px: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_buffer_holds_the_longest_profile() {
        let longest = ((MAX_INNER_REACH + OUTER_REACH) / PROFILE_STEP).round() as usize + 1;
        assert_eq!(longest, PROFILE_SAMPLES);
    }

    #[test]
    fn bilinear_interpolates_between_pixel_centres_and_refuses_the_border() {
        let image = GrayImage::from_fn(4, 3, |x, y| image::Luma([(10 * x + 50 * y) as u8]));
        // A plane in x and y is reproduced exactly.
        let value = bilinear(&image, &Pixel::new(1.25, 0.5)).unwrap();
        assert!((value - (12.5 + 25.0)).abs() < 1e-12, "{value}");
        assert_eq!(bilinear(&image, &Pixel::new(2.0, 1.0)), Some(70.0));
        // The last column and row have no right or lower neighbours.
        assert_eq!(bilinear(&image, &Pixel::new(3.0, 1.0)), None);
        assert_eq!(bilinear(&image, &Pixel::new(1.0, 2.0)), None);
        assert_eq!(bilinear(&image, &Pixel::new(-0.1, 1.0)), None);
        assert_eq!(bilinear(&image, &Pixel::new(f64::NAN, 1.0)), None);
    }

    /// The interpolation written with the floor, as the conventions state
    /// it: the weights of the pixel centres ⌊x⌋, ⌊x⌋ + 1 (and so for y).
    fn bilinear_from_floor(image: &GrayImage, p: &Pixel) -> Option<f64> {
        let (x0, y0) = (p.x.floor(), p.y.floor());
        let inside = x0 >= 0.0
            && y0 >= 0.0
            && x0 + 1.0 < f64::from(image.width())
            && y0 + 1.0 < f64::from(image.height());
        if !inside {
            return None;
        }
        let (fx, fy) = (p.x - x0, p.y - y0);
        let at = |x: f64, y: f64| f64::from(image.get_pixel(x as u32, y as u32).0[0]);
        Some(
            at(x0, y0) * (1.0 - fx) * (1.0 - fy)
                + at(x0 + 1.0, y0) * fx * (1.0 - fy)
                + at(x0, y0 + 1.0) * (1.0 - fx) * fy
                + at(x0 + 1.0, y0 + 1.0) * fx * fy,
        )
    }

    #[test]
    fn bilinear_equals_the_floor_formula_to_the_bit() {
        use rand::{Rng, SeedableRng};
        let image = GrayImage::from_fn(37, 23, |x, y| {
            image::Luma([((x * 97 + y * 31) % 251) as u8])
        });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut points: Vec<Pixel> = (0..200_000)
            .map(|_| Pixel::new(rng.random_range(-2.0..39.0), rng.random_range(-2.0..25.0)))
            .collect();
        // The edges of the accepted range, whole and just off whole.
        for x in [
            -1.0,
            -0.0,
            0.0,
            1e-300,
            35.0,
            35.999999999999,
            36.0,
            36.0000001,
        ] {
            for y in [-1e-300, 0.0, 0.5, 21.9999999999, 22.0, 23.0] {
                points.push(Pixel::new(x, y));
            }
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300] {
            points.push(Pixel::new(bad, 3.0));
            points.push(Pixel::new(3.0, bad));
        }
        let (mut inside, mut outside) = (0, 0);
        for p in &points {
            let (got, want) = (bilinear(&image, p), bilinear_from_floor(&image, p));
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "at {p:?}");
            if want.is_some() {
                inside += 1;
            } else {
                outside += 1;
            }
        }
        assert!(inside > 100_000 && outside > 10_000, "{inside} {outside}");
    }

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

    /// A black quadrilateral on white, pixel-area averaged (8 × 8 samples),
    /// with corners at (100, 100), (180, 100), (180, 180), (100, 180) and its
    /// top side bent down by `sag` px at its middle (a V).
    fn square(sag: f64) -> GrayImage {
        let mut image = GrayImage::new(280, 280);
        let black = |x: f64, y: f64| {
            let top = 100.0 + sag * (1.0 - (x - 140.0).abs() / 40.0);
            (100.0..180.0).contains(&x) && y >= top && y < 180.0
        };
        for (x, y, p) in image.enumerate_pixels_mut() {
            let mut covered = 0;
            for i in 0..8 {
                for j in 0..8 {
                    let (sx, sy) = (
                        x as f64 - 0.5 + (i as f64 + 0.5) / 8.0,
                        y as f64 - 0.5 + (j as f64 + 0.5) / 8.0,
                    );
                    covered += usize::from(black(sx, sy));
                }
            }
            p.0[0] = (220.0 - 190.0 * covered as f64 / 64.0).round() as u8;
        }
        image
    }

    fn detection() -> TagDetection {
        // AprilTag's corners, 0.6 px off the true ones.
        let c = |x: f64, y: f64| Pixel::new(x, y);
        TagDetection {
            id: 0,
            corners: [
                c(100.6, 99.6),
                c(179.4, 100.5),
                c(180.5, 179.5),
                c(99.5, 180.4),
            ],
            centre: c(140.0, 140.0),
            decision_margin: 100.0,
            hamming: 0,
        }
    }

    #[test]
    fn straight_sides_refine_every_corner_to_the_truth() {
        let camera = crate::testing::camera(0.0, 900.0);
        let refined = refine_tag(&square(0.0), camera.as_ref(), &detection()).unwrap();
        assert_eq!(refined.kept_raw, [None; 4]);
        // The square's edges lie at 100 and 180 (pixel x covers
        // [x − ½, x + ½], crate::conventions::pixel_centre).
        let truth = [
            (100.0, 100.0),
            (180.0, 100.0),
            (180.0, 180.0),
            (100.0, 180.0),
        ];
        for (got, (x, y)) in refined.tag.corners.iter().zip(truth) {
            assert!(
                (got - Pixel::new(x, y)).norm() < 0.02,
                "{got} vs ({x}, {y})"
            );
        }
    }

    /// Detected corners a few tenths of a pixel from straight sides are
    /// refined to the truth in one pass; those 0.6 px off take two.
    #[test]
    fn straight_sides_whose_corners_settle_take_one_pass() {
        let camera = crate::testing::camera(0.0, 900.0);
        let c = |x: f64, y: f64| Pixel::new(x, y);
        let mut near = detection();
        near.corners = [
            c(100.2, 99.8),
            c(179.8, 100.2),
            c(180.2, 179.8),
            c(99.8, 180.2),
        ];
        let truth = [
            c(100.0, 100.0),
            c(180.0, 100.0),
            c(180.0, 180.0),
            c(100.0, 180.0),
        ];
        for (tag, passes) in [(near, 1), (detection(), 2)] {
            let refined = refine_tag(&square(0.0), camera.as_ref(), &tag).unwrap();
            assert_eq!(refined.passes, passes, "{:?}", tag.corners);
            for (got, want) in refined.tag.corners.iter().zip(truth) {
                assert!((got - want).norm() < 0.02, "{got} vs {want}");
            }
        }
    }

    /// A square's sides are straight through a pinhole and, by more than
    /// the tolerance, curved through ξ = 1; a NaN corner is not straight.
    #[test]
    fn sides_are_straight_through_a_pinhole_only() {
        let rays = [
            Vector3::new(0.3, 0.3, 1.0),
            Vector3::new(0.6, 0.3, 1.0),
            Vector3::new(0.6, 0.6, 1.0),
            Vector3::new(0.3, 0.6, 1.0),
        ]
        .map(|p| p.normalize());
        let pinhole = crate::testing::camera(0.0, 300.0);
        let mirror = crate::testing::camera(1.0, 300.0);
        let pixels = |camera: &crate::camera::Camera| rays.map(|s| camera.project(&s).unwrap());
        let (straight, curved) = (pixels(&pinhole), pixels(&mirror));
        assert!(sides_are_straight(pinhole.as_ref(), &straight, &rays));
        assert!(!sides_are_straight(mirror.as_ref(), &curved, &rays));
        // The mirror's sag, computed apart: above the tolerance.
        let middle = mirror.project(&(rays[0] + rays[1]).normalize()).unwrap();
        let (chord, off) = (curved[1] - curved[0], middle - curved[0]);
        let sag = (chord.x * off.y - chord.y * off.x).abs() / chord.norm();
        assert!(sag > 2.0 * STRAIGHT_SAG_PX, "{sag}");
        let mut lost = straight;
        lost[2].x = f64::NAN;
        assert!(!sides_are_straight(pinhole.as_ref(), &lost, &rays));
    }

    /// A side that is not a great circle (through a pinhole: not a line)
    /// leaves its two corners as detected, with the reason and its size.
    #[test]
    fn a_side_off_its_great_circle_keeps_its_corners_as_detected() {
        let camera = crate::testing::camera(0.0, 900.0);
        let tag = detection();
        let refined = refine_tag(&square(2.0), camera.as_ref(), &tag).unwrap();
        for k in [0, 1] {
            let Some(KeptRaw::PoorEdgeFit { rms_px }) = refined.kept_raw[k] else {
                panic!("corner {k}: {:?}", refined.kept_raw[k]);
            };
            assert!(rms_px > MAX_EDGE_FIT_RMS && rms_px < 2.0, "{rms_px}");
            assert_eq!(refined.tag.corners[k], tag.corners[k]);
        }
        assert_eq!(refined.kept_raw[2..], [None, None]);
        assert!((refined.tag.corners[2] - Pixel::new(180.0, 180.0)).norm() < 0.02);
    }

    #[test]
    fn the_trimmed_fit_ignores_a_few_stray_edge_points() {
        let camera = crate::testing::camera(0.0, 900.0);
        // Edge points on the image line y = 300, four of twenty 3 px off.
        let pixels: Vec<Pixel> = (0..20)
            .map(|i| {
                Pixel::new(
                    500.0 + 10.0 * i as f64,
                    if i % 5 == 2 { 303.0 } else { 300.0 },
                )
            })
            .collect();
        let rays: Vec<Vector3<f64>> = pixels.iter().map(|p| camera.lift(p).unwrap()).collect();
        let (normal, rms) = fit_side(camera.as_ref(), &rays, &pixels).unwrap();
        assert!(rms < 1e-9, "{rms}");
        let on_line = camera.lift(&Pixel::new(777.0, 300.0)).unwrap();
        assert!(normal.dot(&on_line).abs() < 1e-12);
    }
}
