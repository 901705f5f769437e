//! Ray casting through any central camera: the renderer asks the camera for
//! the ray through each sample ([`RayLayout`]).

use super::blur::{defocus_radius, GaussianKernel};
use super::memo::{FrameKey, FrameMemo};
use super::noise::{frame_key, PixelNoise};
use super::optics::OpticalGain;
use super::plane::Plane;
use super::scene::{
    bounding_rectangle, Distractors, EnvironmentMap, Exit, Room, Scene, SceneConfig,
};
use super::texture::{BoardTexture, Region, BACKGROUND, NO_RAY};
use super::{GrayImage, RaycastConfig, Renderer, RendererError};
use crate::board::Board;
use crate::camera::{Camera, Pixel, PixelWindow as Window, RayLayout, RayZBlendBound};
use crate::geometry::Pose;
use nalgebra::{Matrix3, Vector3, Vector6};
use rayon::prelude::*;
use std::sync::Arc;

/// For every sample: lift the sample's position through the true camera
/// (eqs. 2–3), intersect the ray with the board plane z = 0, and sample the
/// board's texture; a pixel averages its k × k samples, one in each cell of
/// a k × k grid over the pixel's square ([`crate::conventions::pixel_centre`]),
/// jittered (stratified: one sample per cell of a k × k grid, at a fixed hashed offset). Rays that miss the board (or
/// meet its plane behind the camera) see the grey background; samples that
/// cannot be lifted are black. Then the optional Gaussian blur
/// (`render::blur`, as OpenCV's `GaussianBlur`), then the seeded Gaussian
/// noise, then rounding to 8 bits.
///
/// The effects of [`RaycastConfig`] beyond those ([`RaycastConfig::is_realistic`])
/// take another path, in the order light takes: the scene and distractors
/// are shaded with the board; the frame is the mean of the renders at the
/// exposure's sub-frame poses (motion blur); the light gradient and the
/// defocus follow where each pixel centre's ray ends at the frame's pose;
/// then the blur, the optics' fixed gain (field of view, body, vignetting),
/// the Gaussian noise, the sensor (shot and read noise, converter, response
/// curve) and the JPEG round trip.
///
/// Only pixels that need it are supersampled: the texture is first sampled
/// at the four corners of every pixel (their rays lifted once, when the renderer
/// is built); a pixel whose four corners see one grey level, and that holds
/// no corner of a texture cell (projected every frame), takes that level. This equals full supersampling
/// wherever texture cells span more than about two pixels
/// (`adaptive_supersampling_equals_full_supersampling`). And only the
/// pixels near the board's projected outline are cast at all; the rest copy
/// a blank frame cast once (`windowed_render_equals_the_full_image_render`).
pub struct RaycastRenderer {
    camera: Camera,
    /// How the camera's rays depend on image points.
    layout: RayLayout,
    texture: BoardTexture,
    config: RaycastConfig,
    /// The Gaussian intensity noise, when `noise_sigma` > 0.
    noise: Option<PixelNoise>,
    /// Frames rendered so far: the next frame's number, which selects its
    /// Gaussian noise.
    shots: u64,
    /// The frame last rendered by `render_moving_window` with only part of
    /// it made, for `complete_frame`: its pose, the camera's velocity and
    /// its number.
    pending: Option<(Pose, Vector6<f64>, u64)>,
    /// For [`RayLayout::General`], the third coordinates of the rays
    /// through the pixel corners, (W + 1) × (H + 1), row-major, in
    /// [`RayBatch`]'s coordinates; NaN where the corner cannot be lifted.
    /// Empty for [`RayLayout::Unified`], whose ray through corner
    /// (col − ½, row − ½) is (x, y, z) with (x, y) its normalised
    /// coordinates and z the closed form
    /// [`crate::camera::UnifiedCamera::ray_z`] (1 for ξ = 0), computed as
    /// the corner is cast.
    corner_ray_z: Vec<f64>,
    /// For [`RayLayout::General`], the first two coordinates of those rays
    /// (empty otherwise).
    corner_ray_xy: Vec<[f64; 2]>,
    /// For [`RayLayout::General`], per pixel (row-major): whether its
    /// samples' rays may be blended from its corners' (the blend's error
    /// bound there is below [`INTERPOLATION_TOLERANCE_PX`]); empty
    /// otherwise.
    interpolable: Vec<bool>,
    /// For a unified camera with 0 < ξ ≤ 1, how far the blend of its ray_z
    /// over a block can miss it ([`crate::camera::UnifiedCamera::ray_z_blend_bound`]),
    /// which widens a block's corner rays into a cone that holds all its
    /// rays ([`super::cone::widened_cone`]); `None` otherwise.
    ray_z_blend: Option<RayZBlendBound>,
    /// The frame without the board, cast once.
    blank: Vec<f32>,
    /// `blank` rounded to bytes, made on first use.
    blank_bytes: Vec<u8>,
    /// A full-size frame that clean renders cast their window into (only
    /// the window is ever read back, so what lies outside it is stale).
    scratch: Vec<f32>,
    /// What the realistic effects need, built once; None when none is set.
    effects: Option<Effects>,
    /// Where whole frames are remembered and read back, with this
    /// renderer's identity there ([`RaycastRenderer::remembering`]).
    memo: Option<(FrameMemo, Arc<str>)>,
}

/// The prepared state of the effects.
struct Effects {
    scene: Option<Scene>,
    distractors: Option<Distractors>,
    gain: Option<OpticalGain>,
    /// With motion blur, the least angle a one-pixel step spans
    /// ([`RaycastRenderer::smallest_pixel_angle`]), which sets how many
    /// sub-frames an exposure needs.
    pixel_angle: Option<f64>,
}

/// The largest side JPEG can hold (px).
const JPEG_MAX_SIDE: u32 = 65_535;

/// The side of a JPEG block of a grey image (px).
const JPEG_BLOCK: usize = 8;

/// The stream of [`frame_key`] the sensor's shot and read noise draw from.
const SENSOR_NOISE: u64 = 1;

/// Where the rays through a window's pixel centres end
/// ([`RaycastRenderer::surfaces`]).
struct Surfaces {
    /// Distance (m).
    distance: Plane,
    /// Light factor.
    factor: Plane,
}

impl Effects {
    fn new(camera: &Camera, board: &Board, config: &RaycastConfig) -> Result<Self, RendererError> {
        let scene = match &config.scene {
            None => None,
            Some(SceneConfig::Room { seed }) => {
                Some(Scene::Room(Box::new(super::scene::Room::new(*seed))))
            }
            Some(SceneConfig::EnvironmentMap { image }) => {
                let failed = |message: String| RendererError::EnvironmentMap {
                    path: image.clone(),
                    message,
                };
                let grey = image::open(image)
                    .map_err(|e| failed(e.to_string()))?
                    .to_luma8();
                Some(Scene::EnvironmentMap(
                    EnvironmentMap::new(&grey).map_err(|e| failed(e.to_string()))?,
                ))
            }
        };
        let distractors = config
            .distractors
            .as_ref()
            .map(|d| Distractors::new(d, board))
            .transpose()?;
        let gain = config
            .optics
            .as_ref()
            .filter(|o| o.has_gain())
            .map(|o| OpticalGain::new(camera, o, config.supersampling.max(4) as usize));
        let size = camera.size();
        if config.sensor.is_some_and(|s| s.jpeg_quality.is_some())
            && (size.width > JPEG_MAX_SIDE || size.height > JPEG_MAX_SIDE)
        {
            return Err(super::InvalidRendererParameter {
                field: "sensor.jpeg_quality",
                value: f64::from(size.width.max(size.height)),
                expected: "an image no wider or taller than 65535 px (JPEG's limit)",
            }
            .into());
        }
        Ok(Self {
            scene,
            distractors,
            gain,
            pixel_angle: None,
        })
    }
}

/// A grey level to a byte: round half up after clamping (non-negative, so
/// truncation is floor), NaN to 0. `max` and `min` clamp NaN too, so the
/// conversion needs no saturation and vectorises (4× faster than `as u8`).
#[inline]
#[allow(clippy::manual_clamp)] // f32::clamp keeps NaN
pub(super) fn to_byte(v: f32) -> u8 {
    let clamped = v.max(0.0).min(255.0) + 0.5;
    // SAFETY: `clamped` is in [0.5, 255.5], representable as i32.
    unsafe { clamped.to_int_unchecked::<i32>() as u8 }
}

/// splitmix64: a fixed pseudo-random 64-bit value of `x`.
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// The k × k sample positions of pixel (col, row) ([`sample_offset`]),
/// in cell order.
#[cfg(test)]
pub(super) fn sample_offsets(col: usize, row: usize, k: usize) -> impl Iterator<Item = (f64, f64)> {
    let seed = pixel_seed(col, row);
    let per_cell = 1.0 / k as f64;
    // Cell i = b k + a, row-major, as the supersampling visits them.
    (0..k)
        .flat_map(move |b| (0..k).map(move |a| (a, b)))
        .enumerate()
        .map(move |(i, (a, b))| sample_offset(seed, i, a, b, per_cell))
}

/// The hash seed of pixel (col, row)'s sample positions ([`sample_offset`]).
#[inline(always)]
fn pixel_seed(col: usize, row: usize) -> u64 {
    ((row as u64) << 32) ^ col as u64
}

/// Sample i = b k + a of the pixel whose seed is `seed` ([`pixel_seed`]),
/// relative to its centre, with cells `per_cell` = 1 / k px wide: one
/// sample in each cell of a k × k grid over the pixel's square, at a
/// position jittered within the cell by a fixed hash of the pixel and the
/// cell (stratified sampling). The same pixel always gets the same
/// positions, so images are deterministic; neighbouring pixels get
/// different ones, so a sub-pixel motion of an edge changes the image
/// whatever the edge's direction (a regular grid would make axis-aligned
/// edges move in steps of 1/k px).
#[inline(always)]
fn sample_offset(seed: u64, i: usize, a: usize, b: usize, per_cell: f64) -> (f64, f64) {
    // A 53-bit integer to [0, 1): exact, through i64 (one instruction; u64
    // to f64 takes several on x86-64).
    let unit = |bits: u64| (bits >> 11) as i64 as f64 * (1.0 / (1u64 << 53) as f64);
    let h = mix(seed.wrapping_mul(31).wrapping_add(i as u64));
    let (jx, jy) = (unit(h), unit(mix(h)));
    (
        (a as f64 + jx) * per_cell - 0.5,
        (b as f64 + jy) * per_cell - 0.5,
    )
}

/// What rays see. A batch at a time: the arithmetic of a whole batch runs
/// first (it vectorises), then the texture lookups.
trait Shade: Sync {
    /// What [`Shade::common_value`] needs to know of one ray.
    type Vertex: Copy + Send + Sync;

    /// `out[i]` = what ray i of `rays` sees, for i < out.len() ≤ [`BATCH`].
    fn shade(&self, rays: &mut RayBatch, out: &mut [f32]);

    /// Where the ray through (u, v) with third coordinate z ([`RayBatch`])
    /// meets the scene, for [`Shade::common_value`].
    fn locate(&self, u: f64, v: f64, z: f64) -> Self::Vertex;

    /// What every ray of the convex cone spanned by four rays sees, when
    /// where they meet the scene (`vertices`, [`Shade::locate`]) shows it
    /// is one value: a block's corner rays for a perspective camera (only
    /// there do the rays through a block of pixels form that cone), or
    /// those rays widened to hold them all
    /// ([`RaycastRenderer::common_block_values`]).
    fn common_value(&self, _vertices: &[Self::Vertex; 4]) -> Option<f32> {
        None
    }

    /// 0 for a shade that is piecewise constant: a pixel is supersampled
    /// unless its four corners see exactly one value. Above 0, for a
    /// smooth shade: a pixel whose corners differ by at most this much
    /// takes their mean instead of being supersampled.
    fn smooth_tolerance(&self) -> f32 {
        0.0
    }
}

/// Where a ray meets the board plane ([`BoardView`]'s [`Shade::locate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Located {
    /// Nowhere (at or behind the camera, or parallel).
    Miss,
    /// In this region of the texture.
    At(Region),
}

/// Rays per [`Shade::shade`] call: k² ≤ 256 samples of a pixel fit.
const BATCH: usize = 256;

/// Pixel corners per side of the blocks whose value a perspective render
/// takes from their vertices when it can ([`Shade::common_value`]).
const CULL_BLOCK: usize = 8;

/// A batch of rays through image points (u[i], v[i]) (px): the ray
/// through (u, v) is (x, y, z[i]) in the camera frame, (x, y) the point's
/// normalised coordinates (eq. 2, affine in u and v) and z[i] =
/// [`crate::camera::UnifiedCamera::ray_z`] (1 for a perspective camera), NaN for a point
/// that has no ray; and the shader's scratch. Made once per rayon job:
/// zeroing one per call cost a quarter of the render.
struct RayBatch {
    u: [f64; BATCH],
    v: [f64; BATCH],
    z: [f64; BATCH],
    board_x: [f64; BATCH],
    board_y: [f64; BATCH],
}

impl RayBatch {
    fn new() -> Self {
        Self {
            u: [0.0; BATCH],
            v: [0.0; BATCH],
            z: [0.0; BATCH],
            board_x: [0.0; BATCH],
            board_y: [0.0; BATCH],
        }
    }

    /// The first `n` rays: [`batch_ray`] through the image points (`u0` +
    /// i, `v`), with the layout's case decided once (the perspective rays
    /// then fill without a branch).
    #[inline]
    fn fill_row(&mut self, camera: &Camera, layout: &RayLayout, u0: f64, v: f64, n: usize) {
        match layout {
            _ if is_perspective(layout) => {
                for i in 0..n {
                    (self.u[i], self.v[i], self.z[i]) = (u0 + i as f64, v, 1.0);
                }
            }
            _ => {
                for i in 0..n {
                    (self.u[i], self.v[i], self.z[i]) = batch_ray(camera, layout, u0 + i as f64, v);
                }
            }
        }
    }
}

/// The frame without the board: background, black where no ray.
struct Blank;

impl Shade for Blank {
    type Vertex = ();

    fn locate(&self, _u: f64, _v: f64, _z: f64) {}

    fn shade(&self, rays: &mut RayBatch, out: &mut [f32]) {
        for (value, z) in out.iter_mut().zip(&rays.z) {
            *value = if z.is_nan() { NO_RAY } else { BACKGROUND };
        }
    }
}

/// The board seen from the camera at `origin` (board frame).
///
/// The ray through (u, v) with third coordinate z ([`RayBatch`]), turned
/// into the board frame, is bRc (x, y, z) = M (u, v, 1) + (z − 1) bRc e₃
/// with M = bRc K⁻¹ (K⁻¹ takes (u, v, 1) to (x, y, 1)): six products and
/// sums a ray, and none of the normalisation.
struct BoardView<'a> {
    texture: &'a BoardTexture,
    /// M = bRc K⁻¹.
    board_from_pixel: Matrix3<f64>,
    /// bRc e₃, the term of z − 1.
    board_z: Vector3<f64>,
    origin: Vector3<f64>,
}

impl BoardView<'_> {
    /// The direction, in the board frame, of the ray through (u, v) with
    /// third coordinate z.
    #[inline(always)]
    fn direction(&self, u: f64, v: f64, z: f64) -> (f64, f64, f64) {
        let (m, e, w) = (&self.board_from_pixel, &self.board_z, z - 1.0);
        (
            m[(0, 0)] * u + m[(0, 1)] * v + m[(0, 2)] + w * e.x,
            m[(1, 0)] * u + m[(1, 1)] * v + m[(1, 2)] + w * e.y,
            m[(2, 0)] * u + m[(2, 1)] * v + m[(2, 2)] + w * e.z,
        )
    }

    /// Where that ray meets the board plane, `None` where it does not (at
    /// or behind the camera, or parallel).
    fn board_point(&self, u: f64, v: f64, z: f64) -> Option<(f64, f64)> {
        self.plane_point(self.direction(u, v, z))
    }

    /// Where the ray of board-frame direction (dx, dy, dz) from the camera
    /// meets the board plane, as [`BoardView::board_point`].
    fn plane_point(&self, (dx, dy, dz): (f64, f64, f64)) -> Option<(f64, f64)> {
        let lambda = -self.origin.z / dz;
        (lambda > 0.0 && lambda < f64::INFINITY)
            .then(|| (self.origin.x + lambda * dx, self.origin.y + lambda * dy))
    }
}

impl Shade for BoardView<'_> {
    type Vertex = Located;

    fn locate(&self, u: f64, v: f64, z: f64) -> Located {
        match self.board_point(u, v, z) {
            Some((x, y)) => Located::At(self.texture.region(x, y)),
            None => Located::Miss,
        }
    }

    /// The rays that miss the plane form a half-space, those that meet it
    /// the other half, mapped to the plane by a homography that keeps
    /// segments there: so when all four vertices miss, every ray misses
    /// (BACKGROUND); when all meet it, the cone meets it in the convex
    /// hull of their points, one level when
    /// [`BoardTexture::common_level`] says so.
    fn common_value(&self, vertices: &[Located; 4]) -> Option<f32> {
        use Located::{At, Miss};
        match *vertices {
            [Miss, Miss, Miss, Miss] => Some(BACKGROUND),
            [At(a), At(b), At(c), At(d)] => self.texture.common_level(&[a, b, c, d]),
            _ => None,
        }
    }

    #[inline(always)]
    fn shade(&self, rays: &mut RayBatch, out: &mut [f32]) {
        let n = out.len();
        let o = &self.origin;
        // Where each ray meets the board plane, NaN where it does not.
        for i in 0..n {
            let (dx, dy, dz) = self.direction(rays.u[i], rays.v[i], rays.z[i]);
            // origin.z + λ dz = 0 with 0 < λ < ∞ (false for NaN).
            let lambda = -o.z / dz;
            let hit = lambda > 0.0 && lambda < f64::INFINITY;
            rays.board_x[i] = if hit { o.x + lambda * dx } else { f64::NAN };
            rays.board_y[i] = if hit { o.y + lambda * dy } else { f64::NAN };
        }
        // NaN board points lie beyond the board: BACKGROUND.
        let points = rays.board_x.iter().zip(&rays.board_y).zip(&rays.z);
        for (value, ((&x, &y), z)) in out.iter_mut().zip(points) {
            let seen = self.texture.sample(x, y);
            *value = if z.is_nan() { NO_RAY } else { seen };
        }
    }
}

/// Pixels of an environment-map scene whose corners differ by at most this
/// many grey levels take their corners' mean, not k × k samples: the map is
/// bilinear, so across one camera pixel it is all but linear, and the mean
/// of the corners is then the pixel's mean: within half this tolerance of
/// full supersampling on every camera model
/// (`the_background_is_the_environment_map_along_the_same_rays`).
const ENVIRONMENT_TOLERANCE: f32 = 1.0;

/// The board in its scene: rays that miss the board see the distractors
/// where they meet its plane, else the scene (or the plain background).
struct SceneView<'a> {
    board: BoardView<'a>,
    scene: Option<&'a Scene>,
    distractors: Option<&'a Distractors>,
}

impl SceneView<'_> {
    /// What the ray through (u, v) with third coordinate z sees beyond the
    /// board, given where it meets the board plane (NaN: nowhere).
    #[inline]
    fn beyond(&self, u: f64, v: f64, z: f64, board_x: f64, board_y: f64) -> f32 {
        if let Some(level) = self
            .distractors
            .filter(|_| !board_x.is_nan())
            .and_then(|d| d.level(board_x, board_y))
        {
            return level;
        }
        let o = &self.board.origin;
        let o = [o.x, o.y, o.z];
        match self.scene {
            // The board plane's point is where the room would find the
            // ray's exit, to the bit (both are o + (−o_z / d_z) d).
            Some(Scene::Room(room)) if Room::ends_on_back_wall(o, board_x, board_y) => {
                room.back_wall_level(board_x, board_y)
            }
            Some(scene) => {
                let (dx, dy, dz) = self.board.direction(u, v, z);
                scene.sample(o, [dx, dy, dz]).level
            }
            None => BACKGROUND,
        }
    }
}

/// Where a ray meets a [`SceneView`]: the board plane (and where on it),
/// and where it leaves the room when the scene is one.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SceneVertex {
    board: Located,
    plane_point: Option<[f64; 2]>,
    exit: Option<Exit>,
}

impl Shade for SceneView<'_> {
    /// `None` for a ray that does not exist.
    type Vertex = Option<SceneVertex>;

    fn locate(&self, u: f64, v: f64, z: f64) -> Option<SceneVertex> {
        if z.is_nan() {
            return None;
        }
        let direction = self.board.direction(u, v, z);
        let plane_point = self.board.plane_point(direction).map(|(x, y)| [x, y]);
        let exit = match self.scene {
            Some(Scene::Room(_)) => {
                let (dx, dy, dz) = direction;
                let o = &self.board.origin;
                Room::exit([o.x, o.y, o.z], [dx, dy, dz])
            }
            _ => None,
        };
        Some(SceneVertex {
            board: plane_point.map_or(Located::Miss, |[x, y]| {
                Located::At(self.board.texture.region(x, y))
            }),
            plane_point,
            exit,
        })
    }

    /// The board's common value where it is not the background. Where
    /// the whole cone sees beyond the board: the plain background without
    /// a scene, else the room's common level ([`Room::common_level`]) when
    /// the cone is clear of every distractor (all four rays miss the board
    /// plane, or its rectangle of their points is clear of them,
    /// [`Distractors::clear_of`]). An environment map varies.
    fn common_value(&self, vertices: &[Option<SceneVertex>; 4]) -> Option<f32> {
        let [a, b, c, d] = *vertices;
        let vertices = [a?, b?, c?, d?];
        let board = self.board.common_value(&vertices.map(|v| v.board))?;
        if board != BACKGROUND {
            return Some(board);
        }
        if let Some(distractors) = self.distractors {
            let points = vertices.map(|v| v.plane_point);
            if points.iter().any(Option::is_some) {
                let [a, b, c, d] = points;
                let (lo, hi) = bounding_rectangle(&[a?, b?, c?, d?]);
                if !distractors.clear_of(lo, hi) {
                    return None;
                }
            }
        }
        match self.scene {
            None => Some(BACKGROUND),
            Some(Scene::Room(room)) => {
                let o = &self.board.origin;
                room.common_level([o.x, o.y, o.z], &vertices.map(|v| v.exit))
            }
            Some(Scene::EnvironmentMap(_)) => None,
        }
    }

    /// An environment map is smooth (bilinear between its pixels, coarser
    /// than the camera's): [`ENVIRONMENT_TOLERANCE`].
    fn smooth_tolerance(&self) -> f32 {
        match self.scene {
            Some(Scene::EnvironmentMap(_)) => ENVIRONMENT_TOLERANCE,
            _ => 0.0,
        }
    }

    fn shade(&self, rays: &mut RayBatch, out: &mut [f32]) {
        self.board.shade(rays, out);
        for (i, value) in out.iter_mut().enumerate() {
            // BACKGROUND is the board texture's level beyond the board only.
            if *value == BACKGROUND && !rays.z[i].is_nan() {
                *value = self.beyond(
                    rays.u[i],
                    rays.v[i],
                    rays.z[i],
                    rays.board_x[i],
                    rays.board_y[i],
                );
            }
        }
    }
}

/// Whether `layout` is a perspective camera's (unified, ξ = 0): the ray
/// through image point (u, v) is then (u, v, 1) in [`RayBatch`]'s
/// coordinates, since ray_z is 1 (u and v are finite).
#[inline(always)]
fn is_perspective(layout: &RayLayout) -> bool {
    matches!(layout, RayLayout::Unified(unified) if unified.xi() == 0.0)
}

/// The ray through image point (u, v) in [`RayBatch`]'s coordinates for
/// `layout`: (u, v, ray_z) for [`RayLayout::Unified`], the lifted ray
/// for [`RayLayout::General`]; z is NaN where the point cannot be lifted.
#[inline]
fn batch_ray(camera: &Camera, layout: &RayLayout, u: f64, v: f64) -> (f64, f64, f64) {
    match layout {
        _ if is_perspective(layout) => (u, v, 1.0),
        RayLayout::Unified(unified) => {
            let (x, y) = unified.normalised_from_pixel(&Pixel::new(u, v));
            (u, v, unified.ray_z(x, y).unwrap_or(f64::NAN))
        }
        RayLayout::General => match camera.lift(&Pixel::new(u, v)) {
            Ok(ray) => (ray.x, ray.y, ray.z),
            Err(_) => (0.0, 0.0, f64::NAN),
        },
    }
}

/// The largest error allowed to a sample ray blended from its pixel's
/// corner rays, as a share of the angle its pixel spans: 1e-3 px.
pub(super) const INTERPOLATION_TOLERANCE_PX: f64 = 1e-3;

/// Which pixels of a `w − 1` × `h − 1` image (corner tables `w` × `h`)
/// may blend their sample rays: bilinear interpolation over a unit cell errs
/// by at most (|∂²r/∂u²| + |∂²r/∂v²|) / 8, of which only the part across
/// the ray turns it; the second differences of the corner rays around the
/// pixel's corners, less their part along the ray, estimate those
/// derivatives, and the bound must stay below
/// [`INTERPOLATION_TOLERANCE_PX`] of the angle between the pixel's first
/// two corners.
fn interpolable_pixels(xy: &[[f64; 2]], z: &[f64], w: usize, h: usize) -> Vec<bool> {
    let ray = |col: usize, row: usize| {
        let i = row * w + col;
        Vector3::new(xy[i][0], xy[i][1], z[i])
    };
    // |second difference| along one axis at corner (col, row), or ∞ at the
    // table's edge or without a ray.
    let bend = |col: usize, row: usize, along_u: bool| -> f64 {
        let (a, b) = if along_u {
            (
                col.checked_sub(1).map(|c| (c, row)),
                (col + 1 < w).then_some((col + 1, row)),
            )
        } else {
            (
                row.checked_sub(1).map(|r| (col, r)),
                (row + 1 < h).then_some((col, row + 1)),
            )
        };
        match (a, b) {
            (Some(a), Some(b)) => {
                let r = ray(col, row);
                let d = ray(a.0, a.1) - 2.0 * r + ray(b.0, b.1);
                // Only the part across the ray turns it: along the ray the
                // blend is merely longer or shorter (the rays' curvature
                // on the unit sphere), which no shade sees.
                let across = d - r * (d.dot(&r) / r.norm_squared());
                if across.x.is_nan() || across.y.is_nan() || across.z.is_nan() {
                    f64::INFINITY
                } else {
                    across.norm()
                }
            }
            _ => f64::INFINITY,
        }
    };
    let mut out = vec![false; (w - 1) * (h - 1)];
    for row in 0..h - 1 {
        for col in 0..w - 1 {
            let corners = [
                (col, row),
                (col + 1, row),
                (col, row + 1),
                (col + 1, row + 1),
            ];
            let (mut du, mut dv) = (0.0f64, 0.0f64);
            for (c, r) in corners {
                du = du.max(bend(c, r, true));
                dv = dv.max(bend(c, r, false));
            }
            // The corner rays are unit vectors: the bound is on the
            // chord, which equals the angle to first order, as does the
            // pixel's span.
            let span = (ray(col + 1, row) - ray(col, row)).norm();
            out[row * (w - 1) + col] = (du + dv) / 8.0 < INTERPOLATION_TOLERANCE_PX * span;
        }
    }
    out
}

/// Pixels beyond the projected board outline by more than this keep the
/// blank frame: one pixel of corner sampling, one for the straight chords
/// between outline samples, and slack.
const WINDOW_MARGIN: f64 = 4.0;
/// Samples along each side of the board's outline.
const OUTLINE_SAMPLES: usize = 128;

impl RaycastRenderer {
    /// A renderer of `board` through `camera`, reading the environment map
    /// of the scene, if any.
    pub fn new(
        camera: Camera,
        board: &Board,
        config: RaycastConfig,
    ) -> Result<Self, RendererError> {
        let effects = if config.is_realistic() {
            Some(Effects::new(&camera, board, &config)?)
        } else {
            None
        };
        let mut renderer = Self::plain(camera, board, config);
        renderer.effects = effects.map(|mut effects| {
            if renderer.config.motion.is_some() {
                effects.pixel_angle = Some(renderer.smallest_pixel_angle());
            }
            effects
        });
        Ok(renderer)
    }

    /// [`RaycastRenderer::new`], its whole frames remembered in `memo`
    /// ([`FrameMemo`]): a frame another renderer of the same camera, board
    /// and configuration (the seed included) made from the same pose and
    /// velocity, with the same number, is read back instead of made. Its
    /// identity there is all of those written out (their `Debug` text).
    pub fn remembering(
        camera: Camera,
        board: &Board,
        config: RaycastConfig,
        memo: FrameMemo,
    ) -> Result<Self, RendererError> {
        let identity = format!("{config:?} {camera:?} {board:?}");
        let mut renderer = Self::new(camera, board, config)?;
        renderer.memo = Some((memo, identity.into()));
        Ok(renderer)
    }

    /// The least angle (rad) a one-pixel step spans, in any direction,
    /// anywhere in the image: over each pixel, the smallest singular value
    /// of the differences of the unit rays through its corners (skipping
    /// pixels with a corner that has no ray; ∞ when none is left).
    fn smallest_pixel_angle(&self) -> f64 {
        let size = self.camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let corner = |col: usize, row: usize| -> Option<Vector3<f64>> {
            let ray = match self.layout {
                RayLayout::General => {
                    let i = row * (w + 1) + col;
                    let [x, y] = self.corner_ray_xy[i];
                    Vector3::new(x, y, self.corner_ray_z[i])
                }
                RayLayout::Unified(unified) => {
                    unified.unnormalised_ray(&Pixel::new(col as f64 - 0.5, row as f64 - 0.5))?
                }
            };
            let length = ray.norm();
            (length > 0.0 && length < f64::INFINITY).then(|| ray / length)
        };
        let corner_row = |row: usize| -> Vec<_> { (0..=w).map(|col| corner(col, row)).collect() };
        // Bands of rows in parallel, each corner row cast once per band
        // (once in all but the bands' first rows).
        const BAND: usize = 32;
        (0..h.div_ceil(BAND))
            .into_par_iter()
            .map(|band| {
                let mut least = f64::INFINITY;
                let mut above = corner_row(band * BAND);
                for row in band * BAND..((band + 1) * BAND).min(h) {
                    let below = corner_row(row + 1);
                    for col in 0..w {
                        let (Some(o), Some(right), Some(down)) =
                            (above[col], above[col + 1], below[col])
                        else {
                            continue;
                        };
                        let (a, b) = (right - o, down - o);
                        let (aa, ab, bb) = (a.dot(&a), a.dot(&b), b.dot(&b));
                        let gap = (0.25 * (aa - bb).powi(2) + ab * ab).sqrt();
                        let smallest = (0.5 * (aa + bb) - gap).max(0.0).sqrt();
                        if smallest < least {
                            least = smallest;
                        }
                    }
                    above = below;
                }
                least
            })
            .reduce(|| f64::INFINITY, f64::min)
    }

    /// The least distance (m) from the camera at `current_from_board` to
    /// the planes of what it sees: the board's (with the distractors) and
    /// the scene's; NaN for a pose that is not finite.
    fn nearest_surface(&self, current_from_board: &Pose) -> f64 {
        let o = current_from_board.inverse().translation.vector;
        let plane = o.z.abs();
        let scene = self
            .effects
            .as_ref()
            .and_then(|e| e.scene.as_ref())
            .map_or(f64::INFINITY, |s| s.nearest_surface([o.x, o.y, o.z]));
        if scene.is_nan() || scene < plane {
            scene
        } else {
            plane
        }
    }

    /// The renderer without its effects.
    fn plain(camera: Camera, board: &Board, config: RaycastConfig) -> Self {
        let size = camera.size();
        let layout = camera.ray_layout();
        let general = layout == RayLayout::General;
        let (w, h) = (size.width as usize + 1, size.height as usize + 1);
        // The unified model's ray_z is a closed form, computed where it is
        // needed: only lens models keep a table (24 bytes a corner, 32 MB
        // at 1304 × 1022).
        let mut corner_ray_z = if general {
            vec![f64::NAN; w * h]
        } else {
            Vec::new()
        };
        let mut corner_ray_xy = if general {
            vec![[0.0; 2]; w * h]
        } else {
            Vec::new()
        };
        let xy_rows: Vec<&mut [[f64; 2]]> = if general {
            corner_ray_xy.chunks_mut(w).collect()
        } else {
            (0..h).map(|_| &mut [][..]).collect()
        };
        corner_ray_z
            .par_chunks_mut(w)
            .zip(xy_rows)
            .enumerate()
            .for_each(|(row, (line, xy))| {
                // A lens model's lift starts from the corner before's ray
                // (`CentralCamera::lift_near`).
                let mut before = Vector3::repeat(f64::NAN);
                for (col, z) in line.iter_mut().enumerate() {
                    let (u, v) = (col as f64 - 0.5, row as f64 - 0.5);
                    if general {
                        let ray = camera.lift_near(&Pixel::new(u, v), &before);
                        before = ray.unwrap_or(Vector3::repeat(f64::NAN));
                        (xy[col], *z) = ([before.x, before.y], before.z);
                    } else {
                        *z = batch_ray(&camera, &layout, u, v).2;
                    }
                }
            });
        let interpolable = if general {
            interpolable_pixels(&corner_ray_xy, &corner_ray_z, w, h)
        } else {
            Vec::new()
        };
        let ray_z_blend = match layout {
            RayLayout::Unified(unified) if unified.xi() > 0.0 => unified.ray_z_blend_bound(),
            _ => None,
        };
        let mut renderer = Self {
            camera,
            layout,
            ray_z_blend,
            texture: BoardTexture::new(board),
            noise: (config.noise_sigma > 0.0)
                .then(|| PixelNoise::new(config.noise_sigma, config.seed)),
            shots: 0,
            pending: None,
            config,
            corner_ray_z,
            interpolable,
            corner_ray_xy,
            blank: Vec::new(),
            blank_bytes: Vec::new(),
            scratch: Vec::new(),
            effects: None,
            memo: None,
        };
        renderer.blank = renderer.blank_frame();
        renderer
    }

    /// The frame without the board ([`Blank`]). A unified camera with
    /// ξ ≤ 1 lifts every point of its image (λ of eq. (3) exists for every
    /// r² when 1 − ξ² ≥ 0), so its blank frame is the background
    /// everywhere, with nothing to cast
    /// (`the_blank_frame_is_the_cast_of_the_blank_view`); other cameras
    /// cast it, black where no ray.
    fn blank_frame(&self) -> Vec<f32> {
        let size = self.camera.size();
        let pixels = size.width as usize * size.height as usize;
        match self.layout {
            RayLayout::Unified(unified) if unified.xi() <= 1.0 => vec![BACKGROUND; pixels],
            _ => self.cast_blank(),
        }
    }

    /// [`Blank`] cast over the whole frame.
    fn cast_blank(&self) -> Vec<f32> {
        let size = self.camera.size();
        let mut blank = vec![0f32; size.width as usize * size.height as usize];
        self.cast_into(&mut blank, self.full_window(), true, &[], &Blank);
        blank
    }

    fn full_window(&self) -> Window {
        let size = self.camera.size();
        Window::whole(size.width as usize, size.height as usize)
    }

    /// The pixels the board can touch seen from `current_from_board`: the
    /// bounding box of its projected outline plus [`WINDOW_MARGIN`], or the
    /// whole image when part of the outline has no image (the board then
    /// crosses the camera's horizon and its image is not bounded by it).
    fn board_window(&self, current_from_board: &Pose) -> Window {
        let full = self.full_window();
        let (hx, hy) = self.texture.half_extent();
        let mut lo = nalgebra::Vector2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        let corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)];
        for side in 0..4 {
            let (a, b) = (corners[side], corners[(side + 1) % 4]);
            for i in 0..OUTLINE_SAMPLES {
                let t = i as f64 / OUTLINE_SAMPLES as f64;
                let p = nalgebra::Point3::new(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, 0.0);
                let Ok(pixel) = self.camera.project(&(current_from_board * p).coords) else {
                    return full;
                };
                lo = lo.inf(&pixel.coords);
                hi = hi.sup(&pixel.coords);
            }
        }
        // Empty when the board is entirely outside the image.
        Window::around([lo.x, lo.y], [hi.x, hi.y], WINDOW_MARGIN, full.x1, full.y1)
    }

    /// The noise-free, unblurred, unrounded image, row-major: the blank
    /// frame, with the board cast over the window it can touch.
    #[cfg(test)]
    fn cast(&self, current_from_board: &Pose) -> Vec<f32> {
        let mut out = self.blank.clone();
        let window = self.board_window(current_from_board);
        self.cast_board(&mut out, current_from_board, window, true);
        out
    }

    /// A frame without noise or blur, as bytes: only the board's window
    /// differs from the blank frame, so only its part within `region` is
    /// cast (into the reused scratch frame, every such pixel written) and
    /// rounded, into a copy of the blank frame's bytes. No full-frame copy
    /// or rounding of floats (`clean_frames_equal_the_full_frame_path`).
    fn render_clean(&mut self, current_from_board: &Pose, region: Window) -> Vec<u8> {
        let width = self.camera.size().width as usize;
        let window = self.board_window(current_from_board).intersection(&region);
        let mut scratch = self.take_scratch();
        self.cast_board(&mut scratch, current_from_board, window, true);
        let mut bytes = self.blank_frame_bytes();
        for range in window.rows(width) {
            for (byte, &v) in bytes[range.clone()].iter_mut().zip(&scratch[range]) {
                *byte = to_byte(v);
            }
        }
        self.scratch = scratch;
        bytes
    }

    /// The reused full-size scratch frame, made on first use (so that
    /// renderers that never need it do not carry it).
    fn take_scratch(&mut self) -> Vec<f32> {
        if self.scratch.is_empty() {
            self.scratch = vec![0f32; self.blank.len()];
        }
        std::mem::take(&mut self.scratch)
    }

    /// A copy of the blank frame's bytes, which are made on first use.
    fn blank_frame_bytes(&mut self) -> Vec<u8> {
        if self.blank_bytes.is_empty() {
            self.blank_bytes = self.blank.iter().map(|&v| to_byte(v)).collect();
        }
        self.blank_bytes.clone()
    }

    /// Frame `shot` with Gaussian noise and no blur, as bytes: over
    /// `region`, the board's light ([`RaycastRenderer::board_light`], a row
    /// at a time: the scratch frame's cast where the board's window
    /// reaches, the blank frame's elsewhere) with the noise of `region`
    /// added ([`PixelNoise`]: a pixel's noise does not depend on the
    /// region) and rounded. Pixels outside `region` keep the blank frame's
    /// bytes.
    fn render_noisy(&mut self, current_from_board: &Pose, region: Window, shot: u64) -> Vec<u8> {
        let width = self.camera.size().width as usize;
        let board = self.board_window(current_from_board).intersection(&region);
        let mut scratch = self.take_scratch();
        self.cast_board(&mut scratch, current_from_board, board, true);
        let mut bytes = self.blank_frame_bytes();
        let noise = self.noise.as_ref().map(|n| n.frame(shot));
        for (row, range) in (region.y0..).zip(region.rows(width)) {
            let first = range.start;
            // EMPTY's rows are none.
            let cast = if (board.y0..board.y1).contains(&row) {
                first - region.x0 + board.x0..first - region.x0 + board.x1
            } else {
                first..first
            };
            // The blank frame's light, the board's cast, the blank frame's:
            // each made noisy bytes straight from where it is.
            let parts: [(usize, &[f32]); 3] = [
                (first, &self.blank[first..cast.start]),
                (cast.start, &scratch[cast.clone()]),
                (cast.end, &self.blank[cast.end..range.end]),
            ];
            for (start, light) in parts {
                let out = &mut bytes[start..start + light.len()];
                match &noise {
                    Some(noise) => noise.apply(start, light, out, to_byte),
                    None => out
                        .iter_mut()
                        .zip(light)
                        .for_each(|(b, &v)| *b = to_byte(v)),
                }
            }
        }
        self.scratch = scratch;
        bytes
    }

    /// The light of `region` from `current_from_board` with no scene or
    /// distractors: the blank frame's, with the board cast over its window
    /// there (into the reused scratch frame).
    fn board_light(&mut self, current_from_board: &Pose, region: Window) -> Plane {
        let size = self.camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let board = self.board_window(current_from_board).intersection(&region);
        let mut scratch = self.take_scratch();
        self.cast_board(&mut scratch, current_from_board, board, true);
        let mut plane = Plane::crop(&self.blank, w, h, region);
        for row in board.y0..board.y1 {
            plane.row_mut(row)[board.x0 - region.x0..board.x1 - region.x0]
                .copy_from_slice(&scratch[row * w + board.x0..row * w + board.x1]);
        }
        self.scratch = scratch;
        plane
    }

    /// Frame `shot` as bytes, with only `region` sure to be made; the
    /// rest of the frame keeps the blank frame's bytes.
    fn render_frame(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
        region: Window,
        shot: u64,
    ) -> Vec<u8> {
        if self.effects.is_some() || self.config.blur_sigma > 0.0 {
            self.render_effects(current_from_board, camera_velocity, region, shot)
        } else if self.noise.is_some() {
            self.render_noisy(current_from_board, region, shot)
        } else {
            self.render_clean(current_from_board, region)
        }
    }

    fn image(&self, bytes: Vec<u8>) -> GrayImage {
        let size = self.camera.size();
        GrayImage::from_raw(size.width, size.height, bytes)
            .unwrap_or_else(|| GrayImage::new(size.width, size.height))
    }

    /// The board seen from `current_from_board`.
    fn board_view(&self, current_from_board: &Pose) -> BoardView<'_> {
        let board_from_current = current_from_board.inverse();
        let rotation = board_from_current
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let k_inverse = match self.layout {
            RayLayout::Unified(unified) => unified.k_inverse(),
            RayLayout::General => Matrix3::identity(),
        };
        BoardView {
            texture: &self.texture,
            board_from_pixel: rotation * k_inverse,
            board_z: rotation.column(2).into_owned(),
            origin: board_from_current.translation.vector,
        }
    }

    /// The board in its scene (the renderer's room or environment map and
    /// distractors, if any) seen from `current_from_board`.
    fn scene_view(&self, current_from_board: &Pose) -> SceneView<'_> {
        let effects = self.effects.as_ref();
        SceneView {
            board: self.board_view(current_from_board),
            scene: effects.and_then(|e| e.scene.as_ref()),
            distractors: effects.and_then(|e| e.distractors.as_ref()),
        }
    }

    /// Cast the board over `window` of `out`.
    fn cast_board(
        &self,
        out: &mut [f32],
        current_from_board: &Pose,
        window: Window,
        adaptive: bool,
    ) {
        let view = self.board_view(current_from_board);
        let poked = self.poked(current_from_board, self.texture.corners().iter().copied());
        self.cast_into(out, window, adaptive, &poked, &view);
    }

    /// The pixels (row, col) that contain one of the board-plane `points`
    /// seen from `current_from_board`.
    fn poked(
        &self,
        current_from_board: &Pose,
        points: impl Iterator<Item = (f64, f64)>,
    ) -> Vec<(usize, usize)> {
        points
            .filter_map(|(x, y)| {
                let p = current_from_board * nalgebra::Point3::new(x, y, 0.0);
                let pixel = self.camera.project(&p.coords).ok()?;
                let (col, row) = ((pixel.x + 0.5).floor(), (pixel.y + 0.5).floor());
                (col >= 0.0 && row >= 0.0).then_some((row as usize, col as usize))
            })
            .collect()
    }

    /// The light of `region` from `current_from_board`: the board, the
    /// distractors and the scene, unblurred and noise-free.
    fn cast_scene(&mut self, current_from_board: &Pose, region: Window) -> Plane {
        let board_alone = self
            .effects
            .as_ref()
            .is_none_or(|e| e.scene.is_none() && e.distractors.is_none());
        if board_alone {
            return self.board_light(current_from_board, region);
        }
        let size = self.camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let mut scratch = self.take_scratch();
        let distractors = self.effects.as_ref().and_then(|e| e.distractors.as_ref());
        let view = self.scene_view(current_from_board);
        let mut points: Vec<(f64, f64)> = self.texture.corners().to_vec();
        if let Some(d) = distractors {
            points.extend(d.corners());
        }
        let poked = self.poked(current_from_board, points.into_iter());
        self.cast_into(&mut scratch, region, true, &poked, &view);
        let plane = Plane::crop(&scratch, w, h, region);
        self.scratch = scratch;
        plane
    }

    /// Where the ray through each pixel centre of `region` ends, seen from
    /// `current_from_board`: its distance (m; ∞ for the plain background
    /// or an environment map, and for pixels with no ray) and the light
    /// factor there (the illumination's on the board's wall, 1 elsewhere).
    /// Where `known_factor` (of the same pose) holds a pixel, its factor
    /// is copied and its distance left at ∞ (unused: only the factor is
    /// extended beyond the pixels whose defocus is made).
    fn surfaces(
        &self,
        current_from_board: &Pose,
        region: Window,
        known_factor: Option<&Plane>,
    ) -> Surfaces {
        let size = self.camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let view = self.board_view(current_from_board);
        let effects = self.effects.as_ref();
        let scene = effects.and_then(|e| e.scene.as_ref());
        let distractors = effects.and_then(|e| e.distractors.as_ref());
        let light = self
            .config
            .illumination
            .map(|l| l.over(self.texture.half_extent()));
        let o = view.origin;
        let room = matches!(scene, Some(Scene::Room(_)));
        let at = |col: usize, row: usize| -> (f32, f32) {
            let (x, y, z) = batch_ray(&self.camera, &self.layout, col as f64, row as f64);
            if z.is_nan() {
                return (f32::INFINITY, 1.0);
            }
            let (dx, dy, dz) = view.direction(x, y, z);
            let length = (dx * dx + dy * dy + dz * dz).sqrt();
            let lambda = -o.z / dz;
            let plane = (lambda > 0.0 && lambda < f64::INFINITY)
                .then(|| (o.x + lambda * dx, o.y + lambda * dy));
            let lit = |px: f64, py: f64| light.map_or(1.0, |l| l.factor(px, py)) as f32;
            if let Some((px, py)) = plane {
                // The board, a distractor or the room's back wall: all on
                // its plane, at the same distance and in the same light.
                if room && Room::ends_on_back_wall([o.x, o.y, o.z], px, py) {
                    return ((lambda * length) as f32, lit(px, py));
                }
                let on_board = self.texture.sample(px, py) != BACKGROUND;
                let on_distractor = distractors.is_some_and(|d| d.level(px, py).is_some());
                if on_board || on_distractor {
                    return ((lambda * length) as f32, lit(px, py));
                }
            }
            match scene {
                Some(scene) => {
                    let hit = scene.sample([o.x, o.y, o.z], [dx, dy, dz]);
                    let factor = match (hit.on_board_wall, plane) {
                        (true, Some((px, py))) => lit(px, py),
                        _ => 1.0,
                    };
                    ((hit.distance * length) as f32, factor)
                }
                None => (f32::INFINITY, 1.0),
            }
        };
        // Inside the room nearly every ray ends on its back wall: a span of
        // a row's rays is first all taken to end there, in loops without
        // branches (half the time of `at` pixel by pixel), with the same
        // operations as `at`, so the same values; `at` then redoes every
        // pixel that does not.
        let span = |rays: &mut RayBatch, first: usize, row: usize, d: &mut [f32], f: &mut [f32]| {
            if !room {
                for (j, (d, f)) in d.iter_mut().zip(f.iter_mut()).enumerate() {
                    (*d, *f) = at(first + j, row);
                }
                return;
            }
            for (start, (d, f)) in d.chunks_mut(BATCH).zip(f.chunks_mut(BATCH)).enumerate() {
                let first = first + start * BATCH;
                let n = d.len();
                rays.fill_row(&self.camera, &self.layout, first as f64, row as f64, n);
                // Where each ray meets the board plane, its distance, and
                // (in the rays' z) λ.
                let RayBatch {
                    u,
                    v,
                    z,
                    board_x,
                    board_y,
                } = &mut *rays;
                let points = board_x[..n].iter_mut().zip(&mut board_y[..n]);
                let batch = u[..n].iter().zip(&v[..n]).zip(&mut z[..n]).zip(points);
                for (d, (((&u, &v), z), (x, y))) in d.iter_mut().zip(batch) {
                    let (dx, dy, dz) = view.direction(u, v, *z);
                    let length = (dx * dx + dy * dy + dz * dz).sqrt();
                    let lambda = -o.z / dz;
                    (*x, *y) = (o.x + lambda * dx, o.y + lambda * dy);
                    *z = lambda;
                    *d = (lambda * length) as f32;
                }
                let (xs, ys) = (&rays.board_x[..n], &rays.board_y[..n]);
                match light {
                    Some(light) => {
                        for ((f, &x), &y) in f.iter_mut().zip(xs).zip(ys) {
                            *f = light.factor(x, y) as f32;
                        }
                    }
                    None => f.fill(1.0),
                }
                // False for NaN (no ray, no crossing). Whether any ray of
                // the span does not end there is found first, without
                // branches (nearly every span has none).
                let ended = |j: usize| {
                    let lambda = rays.z[j];
                    (lambda > 0.0)
                        & (lambda < f64::INFINITY)
                        & Room::ends_on_back_wall([o.x, o.y, o.z], xs[j], ys[j])
                };
                if (0..n).fold(false, |missed, j| missed | !ended(j)) {
                    for j in (0..n).filter(|&j| !ended(j)) {
                        (d[j], f[j]) = at(first + j, row);
                    }
                }
            }
        };
        let mut distance = Plane::filled(region, w, h, 0.0);
        let mut factor = Plane::filled(region, w, h, 0.0);
        let row_len = region.width().max(1);
        distance
            .data
            .par_chunks_mut(row_len)
            .zip(factor.data.par_chunks_mut(row_len))
            .enumerate()
            .for_each_init(RayBatch::new, |rays, (i, (d, f))| {
                let row = region.y0 + i;
                // The known pixels of the row, as columns of the region.
                let (lo, hi) = match known_factor {
                    Some(k) if (k.window.y0..k.window.y1).contains(&row) => (
                        k.window.x0.clamp(region.x0, region.x1) - region.x0,
                        k.window.x1.clamp(region.x0, region.x1) - region.x0,
                    ),
                    _ => (0, 0),
                };
                let (lo, hi) = if lo < hi { (lo, hi) } else { (0, 0) };
                let (d_before, d_rest) = d.split_at_mut(lo);
                let (d_known, d_after) = d_rest.split_at_mut(hi - lo);
                let (f_before, f_rest) = f.split_at_mut(lo);
                let (f_known, f_after) = f_rest.split_at_mut(hi - lo);
                span(rays, region.x0, row, d_before, f_before);
                if let Some(k) = known_factor.filter(|_| hi > lo) {
                    d_known.fill(f32::INFINITY);
                    let from = region.x0 + lo - k.window.x0;
                    f_known.copy_from_slice(&k.row(row)[from..from + (hi - lo)]);
                }
                span(rays, region.x0 + hi, row, d_after, f_after);
            });
        Surfaces { distance, factor }
    }

    /// Frame `shot` with the blur or the realistic effects
    /// ([`RaycastRenderer`]'s order), as bytes, made over `request` only
    /// (grown to whole JPEG blocks when the frame is compressed), from the
    /// light cast over it grown by what the blur and the defocus read;
    /// elsewhere the blank frame's bytes. Every effect is a function of
    /// the pixel and what it reads, never of the region, so the made part
    /// is what the whole frame has there (`windowed_effects_equal_whole_frames`).
    fn render_effects(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
        request: Window,
        shot: u64,
    ) -> Vec<u8> {
        let size = self.camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let sensor = self.config.sensor.unwrap_or_default();
        // The JPEG round trip is a function of each 8 × 8 block alone (one
        // grey component, no subsampling).
        let out = if sensor.jpeg_quality.is_some() {
            request.to_blocks(JPEG_BLOCK, w, h)
        } else {
            request
        };
        let blur =
            (self.config.blur_sigma > 0.0).then(|| GaussianKernel::new(self.config.blur_sigma));
        let defocused = out.grown(blur.as_ref().map_or(0, GaussianKernel::radius), w, h);
        let defocus = self.config.optics.as_ref().and_then(|o| o.defocus);
        let lit = self.config.illumination.is_some();
        // σ of the defocus over `defocused`, computed in place of the
        // distances, and the light factor over what is cast.
        let (sigmas, mut factor) = match (defocus.is_some() || lit)
            .then(|| self.surfaces(current_from_board, defocused, None))
        {
            Some(Surfaces {
                mut distance,
                factor,
            }) => {
                let sigmas = defocus.map(|d| {
                    distance
                        .data
                        .iter_mut()
                        .for_each(|v| *v = d.sigma(f64::from(*v)) as f32);
                    distance
                });
                (sigmas, Some(factor).filter(|_| lit))
            }
            None => (None, None),
        };
        let cast = match &sigmas {
            Some(sigmas) => {
                let largest = sigmas.data.iter().fold(0f32, |m, &s| m.max(s));
                defocused.grown(defocus_radius(largest), w, h)
            }
            None => defocused,
        };
        if let Some(known) = factor.as_ref().filter(|_| cast != defocused) {
            factor = Some(self.surfaces(current_from_board, cast, Some(known)).factor);
        }
        let poses = match &self.config.motion {
            Some(motion) => {
                let subframes = motion.subframes_needed(
                    camera_velocity,
                    self.nearest_surface(current_from_board),
                    self.effects
                        .as_ref()
                        .and_then(|e| e.pixel_angle)
                        .unwrap_or(f64::NAN),
                    self.config.supersampling,
                );
                motion.subframe_poses(current_from_board, camera_velocity, subframes)
            }
            None => vec![*current_from_board],
        };
        let mut light = self.cast_scene(&poses[0], cast);
        if poses.len() > 1 {
            for pose in &poses[1..] {
                for (sum, v) in light.data.iter_mut().zip(self.cast_scene(pose, cast).data) {
                    *sum += v;
                }
            }
            let scale = 1.0 / poses.len() as f32;
            light.data.iter_mut().for_each(|v| *v *= scale);
        }
        if let Some(factor) = factor {
            light
                .data
                .iter_mut()
                .zip(&factor.data)
                .for_each(|(v, f)| *v *= f);
        }
        if let Some(sigmas) = &sigmas {
            light = super::blur::defocus(&light, sigmas, defocused);
        }
        light = match &blur {
            Some(kernel) => super::blur::blur(&light, kernel, out),
            None => light.into_cropped(out),
        };
        let gain = self.effects.as_ref().and_then(|e| e.gain.as_ref());
        let noise = self.noise.as_ref().map(|n| n.frame(shot));
        let key = frame_key(self.config.seed, shot, SENSOR_NOISE);
        for (first, row) in light.rows_mut() {
            if let Some(gain) = gain {
                gain.apply(first, row);
            }
            if let Some(noise) = &noise {
                noise.add(first, row);
            }
            sensor.expose(key, first, row);
        }
        let bytes = sensor.output(&light.data);
        let bytes = sensor
            .compress(&bytes, out.width(), out.height())
            .unwrap_or(bytes);
        let mut frame = self.blank_frame_bytes();
        for (range, made) in out.rows(w).zip(bytes.chunks(out.width().max(1))) {
            frame[range].copy_from_slice(made);
        }
        frame
    }

    /// Fill `window` of `out` with `shade` of the rays: pixels whose corners
    /// and whose neighbours' corners all shade alike take that value, the
    /// others (all of them unless `adaptive`) average k × k samples.
    fn cast_into(
        &self,
        out: &mut [f32],
        window: Window,
        adaptive: bool,
        poked: &[(usize, usize)],
        view: &impl Shade,
    ) {
        if window.is_empty() {
            return;
        }
        let size = self.camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        // The window grown by one pixel: its mixed flags decide the window's
        // pixels exactly as in a full-image pass.
        let (gx0, gy0) = (window.x0.saturating_sub(1), window.y0.saturating_sub(1));
        let (gx1, gy1) = ((window.x1 + 1).min(w), (window.y1 + 1).min(h));
        let (gw, gh) = (gx1 - gx0, gy1 - gy0);
        let corner_w = gw + 1;
        let blocks = self.common_block_values(view, gx0, gy0, gw, gh);
        let block_columns = gw.div_ceil(CULL_BLOCK);
        let mut corners = vec![0f32; corner_w * (gh + 1)];
        corners.par_chunks_mut(corner_w).enumerate().for_each_init(
            RayBatch::new,
            |rays, (r, line)| {
                let block_row = (r / CULL_BLOCK).min(gh.div_ceil(CULL_BLOCK) - 1);
                let known = blocks.as_ref().map_or(&[][..], |b| {
                    &b[block_row * block_columns..][..block_columns]
                });
                self.shade_corner_row(view, gy0 + r, gx0, known, rays, line)
            },
        );
        // A pixel is mixed when its corners differ: row-slice comparisons
        // (they vectorise).
        let mut mixed = vec![!adaptive; gw * gh];
        let tolerance = view.smooth_tolerance();
        if adaptive && tolerance == 0.0 {
            mixed
                .par_chunks_mut(gw)
                .zip(corners.par_chunks(corner_w))
                .zip(corners[corner_w..].par_chunks(corner_w))
                .for_each(|((flags, top), bottom)| {
                    for (c, flag) in flags.iter_mut().enumerate() {
                        let v = top[c];
                        *flag = (top[c + 1] != v) | (bottom[c] != v) | (bottom[c + 1] != v);
                    }
                });
        }
        // A smooth shade: pixels whose corners agree within the tolerance
        // take their corners' mean (a pixel's mean for a field linear across
        // it); it is written into the top-left corner, which every pixel
        // copies below, so the corner grid is replaced by pixel values.
        if adaptive && tolerance > 0.0 {
            let pixels: Vec<(bool, f32)> = (0..gw * gh)
                .into_par_iter()
                .map(|i| {
                    let (r, c) = (i / gw, i % gw);
                    let at = |dr: usize, dc: usize| corners[(r + dr) * corner_w + c + dc];
                    let v = [at(0, 0), at(0, 1), at(1, 0), at(1, 1)];
                    let (lo, hi) = v
                        .iter()
                        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &x| {
                            (lo.min(x), hi.max(x))
                        });
                    // NaN-free corners only: a NaN fails the comparison.
                    let smooth = hi - lo <= tolerance;
                    (!smooth, 0.25 * (v[0] + v[1] + v[2] + v[3]))
                })
                .collect();
            for (i, (flag, mean)) in pixels.into_iter().enumerate() {
                mixed[i] = flag;
                corners[(i / gw) * corner_w + i % gw] = mean;
            }
        }
        // A texture corner inside a pixel can cover part of it without
        // changing any of its corner samples: such pixels are mixed too.
        for &(row, col) in poked {
            if (gy0..gy1).contains(&row) && (gx0..gx1).contains(&col) {
                mixed[(row - gy0) * gw + (col - gx0)] = true;
            }
        }
        // Every pixel takes its top-left corner's value, then the mixed
        // ones are supersampled over it.
        let (x0, x1) = (window.x0 - gx0, window.x1 - gx0);
        let k = self.config.supersampling as usize;
        // Whole pixels per batch of samples (k ≤ 16, so at least one).
        let group = BATCH / (k * k);
        out.par_chunks_mut(w)
            .enumerate()
            .skip(window.y0)
            .take(window.y1 - window.y0)
            .for_each_init(
                || (RayBatch::new(), [0f32; BATCH]),
                |(rays, shaded), (row, line)| {
                    let r = row - gy0;
                    let line = &mut line[window.x0..window.x1];
                    line.copy_from_slice(&corners[r * corner_w..][x0..x1]);
                    let flags = &mixed[r * gw..][x0..x1];
                    let mut columns = [0usize; BATCH];
                    let mut n = 0;
                    for (c, _) in flags.iter().enumerate().filter(|(_, &m)| m) {
                        columns[n] = c;
                        n += 1;
                        if n == group {
                            self.supersample(
                                view,
                                row,
                                window.x0,
                                &columns[..n],
                                rays,
                                shaded,
                                line,
                            );
                            n = 0;
                        }
                    }
                    if n > 0 {
                        self.supersample(view, row, window.x0, &columns[..n], rays, shaded, line);
                    }
                },
            );
    }

    /// For a unified camera with ξ ≤ 1, the value of each block of
    /// [`CULL_BLOCK`] × [`CULL_BLOCK`] pixel corners of the (w + 1) × (h + 1)
    /// corners from (x0 − ½, y0 − ½) whose every corner sees one value, known
    /// from the block's four vertices alone ([`Shade::common_value`]; for
    /// ξ > 0, those of its widened cone,
    /// [`RaycastRenderer::widened_block_values`]); row-major, blocks at the
    /// right and bottom edges cut short. `None` for other cameras.
    fn common_block_values<S: Shade>(
        &self,
        view: &S,
        x0: usize,
        y0: usize,
        w: usize,
        h: usize,
    ) -> Option<Vec<Option<f32>>> {
        if w == 0 || h == 0 {
            return None;
        }
        match self.layout {
            _ if is_perspective(&self.layout) => {}
            RayLayout::Unified(c) => {
                let blend = self.ray_z_blend?;
                return Some(Self::widened_block_values(view, &c, &blend, x0, y0, w, h));
            }
            RayLayout::General => return None,
        }
        let (rows, cols) = (h.div_ceil(CULL_BLOCK), w.div_ceil(CULL_BLOCK));
        // The vertices: corner rows and columns 0, B, 2B, … and the last.
        let vertices: Vec<S::Vertex> = (0..=rows)
            .flat_map(|i| (0..=cols).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (r, c) = ((i * CULL_BLOCK).min(h), (j * CULL_BLOCK).min(w));
                let (u, v) = ((x0 + c) as f64 - 0.5, (y0 + r) as f64 - 0.5);
                let (u, v, z) = batch_ray(&self.camera, &self.layout, u, v);
                view.locate(u, v, z)
            })
            .collect();
        let at = |i: usize, j: usize| vertices[i * (cols + 1) + j];
        Some(
            (0..rows * cols)
                .map(|b| {
                    let (i, j) = (b / cols, b % cols);
                    view.common_value(&[at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)])
                })
                .collect(),
        )
    }

    /// [`RaycastRenderer::common_block_values`] for a unified camera with
    /// ξ > 0, whose rays through a block are not in the cone of its corner
    /// rays: each block's corner rays are widened first into a cone that
    /// holds them all. Over a block of B_u × B_v pixels the rays' first two
    /// coordinates are affine, so bilinear interpolation of the corners'
    /// rays (a ray of their cone) misses a ray only in its third,
    /// ray_z, by at most (B_u² |z_uu| + B_v² |z_vv|) / 8, with |z_uu| ≤
    /// `hessian` |∂(x, y)/∂u|² (and so for v).
    fn widened_block_values<S: Shade>(
        view: &S,
        camera: &crate::camera::UnifiedCamera,
        blend: &RayZBlendBound,
        x0: usize,
        y0: usize,
        w: usize,
        h: usize,
    ) -> Vec<Option<f32>> {
        let (rows, cols) = (h.div_ceil(CULL_BLOCK), w.div_ceil(CULL_BLOCK));
        let ray = |u: f64, v: f64| camera.unnormalised_ray(&Pixel::new(u, v));
        // The corner rows and columns 0, B, 2B, … and the last.
        let corner = |i: usize, j: usize| ((i * CULL_BLOCK).min(h), (j * CULL_BLOCK).min(w));
        let vertex_rays: Vec<Option<Vector3<f64>>> = (0..=rows)
            .flat_map(|i| (0..=cols).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (r, c) = corner(i, j);
                ray((x0 + c) as f64 - 0.5, (y0 + r) as f64 - 0.5)
            })
            .collect();
        let at = |i: usize, j: usize| vertex_rays[i * (cols + 1) + j];
        (0..rows * cols)
            .map(|b| {
                let (i, j) = (b / cols, b % cols);
                let corners = [at(i, j)?, at(i, j + 1)?, at(i + 1, j + 1)?, at(i + 1, j)?];
                let ((r0, c0), (r1, c1)) = (corner(i, j), corner(i + 1, j + 1));
                let centre = ray(
                    x0 as f64 + 0.5 * (c0 + c1) as f64 - 0.5,
                    y0 as f64 + 0.5 * (r0 + r1) as f64 - 0.5,
                )?;
                let (bu, bv) = ((c1 - c0) as f64, (r1 - r0) as f64);
                let cone = super::cone::widened_cone(corners, centre, blend.over(bu, bv))?;
                // Back to RayBatch's coordinates: (u, v) with K⁻¹ (u, v) = (x, y).
                let vertices = cone.map(|r| {
                    let pixel = camera.pixel_from_normalised(r.x, r.y);
                    view.locate(pixel.x, pixel.y, r.z)
                });
                view.common_value(&vertices)
            })
            .collect()
    }

    /// Shade the pixel corners (col − ½, row − ½) for col = first_col, … into
    /// `line`, a batch at a time; corners in a block with a `known` value
    /// (per block of [`CULL_BLOCK`] columns, the last one longer) take it.
    fn shade_corner_row(
        &self,
        view: &impl Shade,
        row: usize,
        first_col: usize,
        known: &[Option<f32>],
        rays: &mut RayBatch,
        line: &mut [f32],
    ) {
        let width = self.camera.size().width as usize;
        let v = row as f64 - 0.5;
        let first = row * (width + 1) + first_col;
        // None for the unified model, whose ray_z is computed here.
        let zs = self.corner_ray_z.get(first..first + line.len());
        let xys = self.corner_ray_xy.get(first..first + line.len());
        let mut cast = |from: usize, to: usize, line: &mut [f32]| {
            for start in (from..to).step_by(BATCH) {
                let end = (start + BATCH).min(to);
                match xys {
                    // General rays: the table holds them whole.
                    Some(xys) => {
                        for (i, col) in (start..end).enumerate() {
                            [rays.u[i], rays.v[i]] = xys[col];
                            rays.z[i] = zs.map_or(f64::NAN, |zs| zs[col]);
                        }
                    }
                    None => {
                        let u0 = (first_col + start) as f64 - 0.5;
                        rays.fill_row(&self.camera, &self.layout, u0, v, end - start);
                    }
                }
                view.shade(rays, &mut line[start..end]);
            }
        };
        if known.is_empty() {
            return cast(0, line.len(), line);
        }
        // Block j holds corners [jB, (j + 1)B), the last one up to the end;
        // runs of unknown blocks are cast together.
        let mut unknown_from = None;
        for (j, value) in known.iter().enumerate() {
            let from = j * CULL_BLOCK;
            let to = if j + 1 == known.len() {
                line.len()
            } else {
                from + CULL_BLOCK
            };
            match value {
                Some(v) => {
                    if let Some(start) = unknown_from.take() {
                        cast(start, from, line);
                    }
                    line[from..to].fill(*v);
                }
                None => {
                    unknown_from.get_or_insert(from);
                }
            }
        }
        if let Some(start) = unknown_from {
            cast(start, line.len(), line);
        }
    }

    /// `line[c]` = the mean of the k × k samples ([`sample_offset`]) of
    /// pixel (first_col + c, row) for each c of `columns`, at most
    /// [`BATCH`] / k² of them: their samples are shaded as one batch. Not
    /// inlined: it runs for a few percent of the pixels, and inlined it
    /// crowded the registers of the loop over all of them.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn supersample(
        &self,
        view: &impl Shade,
        row: usize,
        first_col: usize,
        columns: &[usize],
        rays: &mut RayBatch,
        shaded: &mut [f32; BATCH],
        line: &mut [f32],
    ) {
        let k = self.config.supersampling as usize;
        let per_cell = 1.0 / k as f64;
        // Decided once: a perspective camera's sample rays are its image
        // points.
        let perspective = is_perspective(&self.layout);
        let mut n = 0;
        // Plain loops over the cells (an iterator over them took about a
        // quarter of the supersampling's own instructions).
        for &c in columns {
            let col = first_col + c;
            let seed = pixel_seed(col, row);
            for b in 0..k {
                for a in 0..k {
                    let (dx, dy) = sample_offset(seed, b * k + a, a, b, per_cell);
                    (rays.u[n], rays.v[n], rays.z[n]) = if perspective {
                        (col as f64 + dx, row as f64 + dy, 1.0)
                    } else {
                        self.sample_ray(col, row, dx, dy)
                    };
                    n += 1;
                }
            }
        }
        view.shade(rays, &mut shaded[..n]);
        for (&c, samples) in columns.iter().zip(shaded[..n].chunks_exact(k * k)) {
            line[c] = samples.iter().fold(0f32, |s, &v| s + v) * (1.0 / (k * k) as f32);
        }
    }
}

impl RaycastRenderer {
    /// For [`RayLayout::General`], the ray through the point (col + dx,
    /// row + dy) of pixel (col, row) (|dx|, |dy| ≤ ½): the bilinear
    /// blend of the rays through the pixel's four corners, from the table.
    /// A lens model's lift is iterative (radial-tangential undistortion
    /// took 86% of a render through it). Used only where the corner rays'
    /// second differences bound the blend's error below
    /// [`INTERPOLATION_TOLERANCE_PX`] (`interpolated_rays_equal_lifted_rays`);
    /// None elsewhere (among them every pixel with a corner that has no
    /// ray) and for the unified layout, whose rays are cheap.
    #[inline]
    fn interpolated_ray(
        &self,
        col: usize,
        row: usize,
        dx: f64,
        dy: f64,
    ) -> Option<(f64, f64, f64)> {
        let width = self.camera.size().width as usize;
        let interpolable = self.interpolable.get(row * width + col).copied();
        // An interpolable pixel's four corners all have finite rays: a
        // missing one makes its second differences, hence its bound, NaN
        // or infinite (`interpolable_pixels`).
        interpolable
            .unwrap_or(false)
            .then(|| self.blended_ray(col, row, dx, dy))
    }

    /// For [`RayLayout::General`], the bilinear blend of the rays through
    /// the four corners of pixel (col, row) at its point (col + dx,
    /// row + dy): NaN where a corner has no ray.
    #[inline]
    fn blended_ray(&self, col: usize, row: usize, dx: f64, dy: f64) -> (f64, f64, f64) {
        let stride = self.camera.size().width as usize + 1;
        let first = row * stride + col;
        let at = [first, first + 1, first + stride, first + stride + 1];
        let (a, b) = (dx + 0.5, dy + 0.5);
        let weights = [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b];
        let mut ray = (0.0, 0.0, 0.0);
        for (&i, w) in at.iter().zip(weights) {
            let ([x, y], z) = (self.corner_ray_xy[i], self.corner_ray_z[i]);
            ray = (ray.0 + w * x, ray.1 + w * y, ray.2 + w * z);
        }
        ray
    }

    /// The ray of sample (col + dx, row + dy) in [`RayBatch`]'s
    /// coordinates: [`batch_ray`] for the unified layout (decided first: it
    /// has no blend table); for [`RayLayout::General`],
    /// [`Self::interpolated_ray`] where the blend is exact enough, and
    /// elsewhere the camera's lift started from the blend
    /// ([`crate::camera::CentralCamera::lift_near`]: the same ray, in a
    /// third of the time through radial-tangential distortion).
    #[inline]
    fn sample_ray(&self, col: usize, row: usize, dx: f64, dy: f64) -> (f64, f64, f64) {
        let (u, v) = (col as f64 + dx, row as f64 + dy);
        if !matches!(self.layout, RayLayout::General) {
            return batch_ray(&self.camera, &self.layout, u, v);
        }
        if let Some(ray) = self.interpolated_ray(col, row, dx, dy) {
            return ray;
        }
        let (x, y, z) = self.blended_ray(col, row, dx, dy);
        match self
            .camera
            .lift_near(&Pixel::new(u, v), &Vector3::new(x, y, z))
        {
            Ok(ray) => (ray.x, ray.y, ray.z),
            Err(_) => (0.0, 0.0, f64::NAN),
        }
    }
}

impl Renderer for RaycastRenderer {
    fn render_moving(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
    ) -> GrayImage {
        let shot = self.shots;
        self.shots += 1;
        self.pending = None;
        let key = FrameKey::new(current_from_board, camera_velocity, shot);
        if let Some(frame) = self.memo.as_ref().and_then(|(m, id)| m.recall(id, &key)) {
            return frame;
        }
        let full = self.full_window();
        let bytes = self.render_frame(current_from_board, camera_velocity, full, shot);
        let frame = self.image(bytes);
        if let Some((memo, identity)) = &self.memo {
            memo.remember(identity, key, &frame);
        }
        frame
    }

    /// Makes only `window` (grown to what the frame's effects need there).
    fn render_moving_window(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
        window: Window,
    ) -> GrayImage {
        let shot = self.shots;
        self.shots += 1;
        self.pending = Some((*current_from_board, *camera_velocity, shot));
        let bytes = self.render_frame(current_from_board, camera_velocity, window, shot);
        self.image(bytes)
    }

    fn complete_frame(&mut self, image: &mut GrayImage) {
        if let Some((pose, velocity, shot)) = self.pending.take() {
            let full = self.full_window();
            let bytes = self.render_frame(&pose, &velocity, full, shot);
            *image = self.image(bytes);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::render::{BLACK, WHITE};

    /// Every model renders through its own rays: in the middle of each
    /// tag's black ring (0.875 of the way from its centre to a corner) the
    /// image is black, just outside the black square (1.2) white, at the
    /// pixels the camera's
    /// own projection gives, for every example camera and three poses, one
    /// of them with the board more than 90° off the axis for the fisheyes.
    #[test]
    fn every_model_renders_the_board_where_it_projects_it() {
        use crate::board::PointName;
        let board = crate::testing::paper_board();
        for camera in crate::camera::conformance::examples() {
            let mut renderer =
                RaycastRenderer::new(camera.clone(), &board, RaycastConfig::default()).unwrap();
            let wide = !camera.sees_only_ahead();
            let poses = [
                Pose::translation(0.0, 0.0, 0.8),
                Pose::translation(0.05, 0.0, 0.35),
                crate::geometry::se3::exp(&nalgebra::Vector6::new(0.1, -0.1, 0.1, 0.2, 0.3, 0.4))
                    * Pose::translation(0.0, 0.0, 0.9),
                // Beside the camera, tilted to face it: 100° off the axis.
                Pose::from_parts(
                    nalgebra::Translation3::new(1.0, 0.0, -0.18),
                    nalgebra::UnitQuaternion::from_euler_angles(0.0, -1.75, 0.0),
                ),
            ];
            let mut checked = 0;
            let mut beyond_90 = 0;
            for (n, pose) in poses.iter().enumerate() {
                if n == 3 && !wide {
                    continue;
                }
                let image = renderer.render(pose);
                let size = camera.size();
                let pixel_of = |p: Vector3<f64>| {
                    camera
                        .project(&(pose * nalgebra::Point3::from(p)).coords)
                        .ok()
                };
                // The grey level at c + t (k − c) (per axis), the point
                // with tag coordinates t of its corner's quadrant, when it is
                // at least 1.5 px in the image from the edges of its band
                // [lo, hi] along both axes (else the pixel may be mixed).
                let level = |c: Vector3<f64>, k: Vector3<f64>, t: f64, lo: f64, hi: f64| {
                    let at = |sx: f64, sy: f64| {
                        let d = k - c;
                        pixel_of(c + Vector3::new(d.x * sx, d.y * sy, 0.0))
                    };
                    let pixel = at(t, t)?;
                    let edges = [at(lo, t)?, at(hi, t)?, at(t, lo)?, at(t, hi)?];
                    let clear = edges.iter().all(|e| (pixel - e).norm() >= 1.5);
                    (clear && size.border_distance(&pixel) > 3.0)
                        .then(|| image.get_pixel(pixel.x.round() as u32, pixel.y.round() as u32)[0])
                };
                for p in board.points() {
                    let PointName::Corner(id, _) = p.name else {
                        continue;
                    };
                    let Some(centre) = board.point(PointName::Centre(id)) else {
                        continue;
                    };
                    let (c, k) = (centre.p_board, p.p_board);
                    if let (Some(inside), Some(outside)) =
                        (level(c, k, 0.875, 0.75, 1.0), level(c, k, 1.2, 1.0, 1.4))
                    {
                        assert!(
                            f32::from(inside) < BLACK + 20.0 && f32::from(outside) > WHITE - 20.0,
                            "{} pose {n}, {}: inside {inside}, outside {outside}",
                            camera.model(),
                            p.name
                        );
                        checked += 1;
                        beyond_90 += usize::from(n == 3);
                    }
                }
            }
            assert!(
                checked >= 24,
                "{}: {checked} corners checked",
                camera.model()
            );
            // The fisheye examples (190°–200°) resolve the board at 100°.
            let fisheye = ["unified-radtan", "kannala-brandt", "double-sphere", "eucm"];
            if fisheye.contains(&camera.model()) {
                assert!(
                    beyond_90 >= 8,
                    "{}: {beyond_90} corners at 100°",
                    camera.model()
                );
            }
        }
    }

    fn setup(xi: f64, f: f64, k: u32) -> RaycastRenderer {
        let camera = crate::testing::camera(xi, f);
        let board = crate::testing::paper_board();
        RaycastRenderer::new(
            camera,
            &board,
            RaycastConfig {
                supersampling: k,
                ..Default::default()
            },
        )
        .unwrap()
    }

    /// The blank frame a renderer keeps is the [`Blank`] view cast over the
    /// whole frame, to the bit, for every example camera and three more
    /// unified ones (ξ = 0.5 and 1 skip the cast, ξ = 1.5 does not); and
    /// the cameras whose image has points without a ray show them black.
    #[test]
    fn the_blank_frame_is_the_cast_of_the_blank_view() {
        let board = crate::testing::paper_board();
        let mut cameras = crate::camera::conformance::examples();
        cameras.extend([0.5, 1.0, 1.5].map(|xi| crate::testing::camera(xi, 300.0)));
        let (mut skipped, mut with_black) = (0, 0);
        for camera in cameras {
            let r = RaycastRenderer::new(camera.clone(), &board, RaycastConfig::default()).unwrap();
            let cast = r.cast_blank();
            assert_eq!(r.blank.len(), cast.len(), "{}", camera.model());
            let differ = r
                .blank
                .iter()
                .zip(&cast)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(differ, 0, "{} ξ-layout {:?}", camera.model(), r.layout);
            skipped += usize::from(matches!(r.layout, RayLayout::Unified(u) if u.xi() <= 1.0));
            with_black += usize::from(cast.contains(&NO_RAY));
        }
        assert!(skipped >= 4 && with_black >= 2, "{skipped} {with_black}");
    }

    #[test]
    fn fronto_parallel_view_shows_tag_board_and_background_where_expected() {
        let mut r = setup(0.0, 900.0, 2);
        let img = r.render(&Pose::translation(0.0, 0.0, 2.0));
        let at = |u: u32, v: u32| img.get_pixel(u, v).0[0] as f32;
        // Centre of tag 4's black ring: board x = 0.0525 m → u = 652 + 23.6.
        assert_eq!(at(652 + 24, 511), BLACK.round());
        // The white margin between tags 4 and 5: x = 0.125 m → u = 708.
        assert_eq!(at(708, 511), WHITE.round());
        // Beyond the board: x > 0.375 m → u > 821.
        assert_eq!(at(900, 511), BACKGROUND.round());
    }

    #[test]
    fn edge_pixels_are_area_averages() {
        // The black square's right edge of tag 4 at x = 0.06 m falls at
        // u = 652 + 27 = 679 exactly, so pixel 679 straddles it half and half.
        let mut r = setup(0.0, 900.0, 4);
        let img = r.render(&Pose::translation(0.0, 0.0, 2.0));
        let v = img.get_pixel(679, 511 + 10).0[0] as f32;
        assert!((v - 0.5 * (BLACK + WHITE)).abs() <= 1.0, "{v}");
    }

    fn full_render(r: &RaycastRenderer, pose: &Pose, adaptive: bool) -> Vec<f32> {
        let mut out = vec![0f32; r.blank.len()];
        r.cast_board(&mut out, pose, r.full_window(), adaptive);
        out
    }

    fn max_difference(a: &[f32], b: &[f32]) -> f64 {
        crate::testing::max_abs_difference(a, b).unwrap()
    }

    fn test_poses(depth: f64) -> Vec<Pose> {
        vec![
            crate::geometry::se3::exp(&nalgebra::Vector6::new(0.1, -0.05, 0.3, 0.3, -0.2, 0.4))
                * Pose::translation(0.0, 0.0, depth),
            Pose::translation(0.0, 0.0, depth),
            // Board partly outside the image.
            Pose::translation(0.55 * depth, 0.0, depth),
        ]
    }

    /// `n` sample points (col, row, dx, dy) scattered over a w × h image,
    /// |dx|, |dy| < ½.
    fn scattered_samples(
        w: usize,
        h: usize,
        n: usize,
    ) -> impl Iterator<Item = (usize, usize, f64, f64)> {
        (0..n).map(move |i| {
            let h1 = mix(i as u64);
            (
                (i * 7919) % w,
                (i * 104_729) % h,
                (h1 % 1000) as f64 / 1000.0 - 0.5,
                (mix(h1) % 1000) as f64 / 1000.0 - 0.5,
            )
        })
    }

    /// The example cameras with a general ray layout (the lens models),
    /// each with its default renderer of the paper's board and its image
    /// width and height.
    fn lens_model_renderers() -> Vec<(Camera, RaycastRenderer, usize, usize)> {
        let board = crate::testing::paper_board();
        crate::camera::conformance::examples()
            .into_iter()
            .filter(|camera| camera.ray_layout() == RayLayout::General)
            .map(|camera| {
                let r =
                    RaycastRenderer::new(camera.clone(), &board, RaycastConfig::default()).unwrap();
                let size = camera.size();
                (camera, r, size.width as usize, size.height as usize)
            })
            .collect()
    }

    /// Interpolated sample rays are the lifted ones: for every example
    /// camera with a general layout, at random points of pixels all over
    /// the image, within twice the tolerance in pixels (the bound uses
    /// estimated derivatives); and most pixels may blend (more than half:
    /// the bound counts only what turns a ray).
    #[test]
    fn interpolated_rays_equal_lifted_rays() {
        let mut checked = 0;
        for (camera, r, w, h) in lens_model_renderers() {
            let mut worst = 0.0f64;
            for (col, row, dx, dy) in scattered_samples(w, h, 400) {
                let Some(ray) = r.interpolated_ray(col, row, dx, dy) else {
                    continue;
                };
                let lifted = camera
                    .lift(&Pixel::new(col as f64 + dx, row as f64 + dy))
                    .unwrap();
                let ray = Vector3::new(ray.0, ray.1, ray.2).normalize();
                // In pixels: over the angle to the next pixel's ray.
                let next = camera
                    .lift(&Pixel::new(col as f64 + dx + 1.0, row as f64 + dy))
                    .unwrap();
                worst = worst.max(ray.angle(&lifted) / lifted.angle(&next));
                checked += 1;
            }
            assert!(
                worst < 2.0 * INTERPOLATION_TOLERANCE_PX,
                "{:?}: {worst:e} px",
                camera.values()
            );
            let share =
                r.interpolable.iter().filter(|&&b| b).count() as f64 / r.interpolable.len() as f64;
            // Measured: 79% of the catadioptric radial-tangential camera's
            // pixels, 62–97% of the others', each at worst 8.4e-4 px (with
            // the whole second difference, along the ray too: 40%).
            assert!(
                share > 0.55,
                "{:?}: {share} of the pixels blend",
                camera.values()
            );
        }
        assert!(checked > 1000, "{checked} rays checked");
        // The unified layout lifts its own (cheap) rays.
        assert!(setup(1.0, 303.0, 4)
            .interpolated_ray(10, 10, 0.1, 0.1)
            .is_none());
    }

    /// Where a lens model's sample rays are not blended they are lifted
    /// from the blend (`lift_near`), and its corner table from the corner
    /// before: both the camera's own lift, to 1e-10, and no ray exactly
    /// where the lift has none.
    #[test]
    fn lifted_sample_and_corner_rays_equal_the_lift() {
        let (mut samples, mut corners, mut missing) = (0, 0, 0);
        for (camera, r, w, h) in lens_model_renderers() {
            let mut same =
                |(x, y, z): (f64, f64, f64), u: f64, v: f64| match camera.lift(&Pixel::new(u, v)) {
                    Ok(ray) => {
                        let error = (Vector3::new(x, y, z) - ray).norm();
                        assert!(error < 1e-10, "{}: ({u}, {v}): {error:e}", camera.model());
                    }
                    Err(_) => {
                        assert!(z.is_nan(), "{}: ({u}, {v}) has a ray", camera.model());
                        missing += 1;
                    }
                };
            for (col, row, dx, dy) in scattered_samples(w, h, 4000) {
                if r.interpolated_ray(col, row, dx, dy).is_none() {
                    same(
                        r.sample_ray(col, row, dx, dy),
                        col as f64 + dx,
                        row as f64 + dy,
                    );
                    samples += 1;
                }
                let at = row * (w + 1) + col;
                let [x, y] = r.corner_ray_xy[at];
                same(
                    (x, y, r.corner_ray_z[at]),
                    col as f64 - 0.5,
                    row as f64 - 0.5,
                );
                corners += 1;
            }
        }
        // Measured: 5,132 samples lifted, 20,000 corners, 2,195 without a ray.
        assert!(
            samples > 2000 && corners > 10_000,
            "{samples} samples, {corners} corners"
        );
        assert!(missing > 100, "{missing} without a ray");
    }

    /// A frame rendered in a window equals the whole frame inside the
    /// window (noise included), and once completed equals it everywhere.
    #[test]
    fn window_renders_equal_whole_renders_inside_the_window() {
        for noise_sigma in [0.0, 2.0] {
            let config = RaycastConfig {
                noise_sigma,
                seed: 9,
                ..Default::default()
            };
            let camera = crate::testing::camera(1.0, 303.0);
            let board = crate::testing::paper_board();
            let mut whole = RaycastRenderer::new(camera.clone(), &board, config.clone()).unwrap();
            let mut windowed = RaycastRenderer::new(camera, &board, config).unwrap();
            let window = Window {
                x0: 480,
                y0: 384,
                x1: 700,
                y1: 600,
            };
            for (n, pose) in test_poses(0.8).iter().enumerate() {
                let reference = whole.render(pose);
                let mut part = windowed.render_moving_window(pose, &Vector6::zeros(), window);
                let width = reference.width() as usize;
                for range in window.rows(width) {
                    assert_eq!(
                        &part.as_raw()[range.clone()],
                        &reference.as_raw()[range],
                        "σ = {noise_sigma}, pose {n}"
                    );
                }
                windowed.complete_frame(&mut part);
                assert!(part == reference, "σ = {noise_sigma}, pose {n}: completed");
            }
        }
    }

    #[test]
    fn adaptive_supersampling_equals_full_supersampling() {
        for (xi, f, depth) in [(0.0, 900.0, 2.0), (1.0, 303.0, 0.8)] {
            let r = setup(xi, f, 4);
            for pose in test_poses(depth) {
                let max = max_difference(
                    &full_render(&r, &pose, true),
                    &full_render(&r, &pose, false),
                );
                assert!(max < 1e-3, "ξ = {xi}: max difference {max}");
            }
        }
    }

    #[test]
    fn blocks_known_from_their_vertices_equal_the_cast_pixels() {
        // ξ = 1e-300 casts bit-identical rays (z = 1 − ξ/λ rounds to 1) but
        // is no perspective camera: without the Hessian bound that widens
        // its blocks' cones, it knows no block from its vertices.
        let (exact, mut cast) = (setup(0.0, 900.0, 4), setup(1e-300, 900.0, 4));
        cast.ray_z_blend = None;
        let mut poses = test_poses(2.0);
        // Views that cross the camera's horizon: the board plane seen
        // edge-on, close, part of it behind the camera.
        for (angle, depth) in [(80.0f64, 0.3), (89.0, 0.05), (95.0, 0.1), (60.0, 0.0)] {
            poses.push(
                Pose::translation(0.0, 0.0, depth)
                    * crate::geometry::se3::exp(&nalgebra::Vector6::new(
                        0.0,
                        0.0,
                        0.0,
                        angle.to_radians(),
                        0.0,
                        0.0,
                    )),
            );
        }
        let mut known_blocks = 0;
        for pose in &poses {
            let window = exact.full_window();
            let (w, h) = (window.x1, window.y1);
            let blocks = exact
                .common_block_values(&exact.board_view(pose), 0, 0, w, h)
                .unwrap();
            known_blocks += blocks.iter().flatten().count();
            assert!(cast
                .common_block_values(&cast.board_view(pose), 0, 0, w, h)
                .is_none());
            assert_eq!(exact.cast(pose), cast.cast(pose), "{pose}");
        }
        assert!(known_blocks > 100_000, "{known_blocks} blocks known");
    }

    /// The room of seed 1 with six distractor tags and the checkerboard,
    /// at k = 2.
    fn room_with_distractors() -> RaycastConfig {
        RaycastConfig {
            supersampling: 2,
            scene: Some(SceneConfig::Room { seed: 1 }),
            distractors: Some(crate::render::scene::DistractorsConfig {
                tags: 6,
                tag_size: None,
                pattern: true,
                seed: 1,
            }),
            ..Default::default()
        }
    }

    /// A turn about the camera's x and y axes (rad).
    fn turn(wx: f64, wy: f64) -> Pose {
        crate::geometry::se3::exp(&nalgebra::Vector6::new(0.0, 0.0, 0.0, wx, wy, 0.0))
    }

    #[test]
    fn room_blocks_known_from_their_vertices_equal_the_cast_pixels() {
        // As for the board alone: ξ = 1e-300 without its Hessian bound casts
        // the same rays but knows no block, so it shades every corner.
        let config = room_with_distractors();
        let board = crate::testing::paper_board();
        let make = |xi: f64| {
            RaycastRenderer::new(crate::testing::camera(xi, 900.0), &board, config.clone()).unwrap()
        };
        let (mut exact, mut cast) = (make(0.0), make(1e-300));
        cast.ray_z_blend = None;
        let mut poses = test_poses(2.0);
        poses.extend([
            // The distractors and the back wall's posters, from afar.
            Pose::translation(0.0, 0.0, 4.0),
            // Toward a side wall, the floor's tiles, the ceiling.
            turn(0.0, 1.2) * Pose::translation(0.3, 0.0, 2.5),
            turn(-0.9, 0.0) * Pose::translation(0.0, -0.5, 2.0),
            turn(0.9, 0.3) * Pose::translation(0.0, 0.5, 3.0),
            // From outside the room: the plain background beyond the board.
            Pose::translation(0.0, 0.0, 6.0),
        ]);
        let (mut room_blocks, mut outside_blocks) = (0, 0);
        for (n, pose) in poses.iter().enumerate() {
            let full = exact.full_window();
            let blocks = exact
                .common_block_values(&exact.scene_view(pose), 0, 0, full.x1, full.y1)
                .unwrap();
            let beyond = blocks
                .iter()
                .flatten()
                .filter(|&&v| v != BLACK && v != WHITE);
            if n + 1 == poses.len() {
                outside_blocks += beyond.filter(|&&v| v == BACKGROUND).count();
            } else {
                room_blocks += beyond.count();
            }
            let (a, b) = (exact.cast_scene(pose, full), cast.cast_scene(pose, full));
            assert!(a.data == b.data, "pose {n}: {pose}");
        }
        assert!(room_blocks > 50_000, "{room_blocks} room blocks known");
        assert!(outside_blocks > 10_000, "{outside_blocks} blocks outside");
    }

    #[test]
    fn catadioptric_blocks_known_from_their_widened_cones_equal_the_cast_pixels() {
        // The renderer without the Hessian bound knows no block of a ξ > 0
        // camera, so it shades every corner: the same frames, bit for bit,
        // for the board alone and in its room, with mirrors of ξ = 0.5, 0.8
        // and 1 (exp2's paraboloid), and many blocks known.
        let board = crate::testing::paper_board();
        let room = room_with_distractors();
        let plain = RaycastConfig {
            supersampling: 2,
            ..Default::default()
        };
        let (mut known, mut corners) = (0, 0);
        for (xi, f) in [(0.5, 500.0), (0.8, 400.0), (1.0, 303.0)] {
            for config in [&plain, &room] {
                let camera = crate::testing::camera(xi, f);
                let mut culled =
                    RaycastRenderer::new(camera.clone(), &board, config.clone()).unwrap();
                let mut cast = RaycastRenderer::new(camera, &board, config.clone()).unwrap();
                assert!(culled.ray_z_blend.is_some());
                cast.ray_z_blend = None;
                let mut poses = test_poses(0.9);
                poses.extend([
                    Pose::translation(0.0, 0.0, 3.0),
                    turn(0.0, 0.8) * Pose::translation(0.3, 0.0, 1.5),
                    turn(-0.7, 0.2) * Pose::translation(0.0, -0.4, 1.2),
                ]);
                for pose in &poses {
                    let full = culled.full_window();
                    let blocks = culled
                        .common_block_values(&culled.scene_view(pose), 0, 0, full.x1, full.y1)
                        .unwrap();
                    known += blocks.iter().flatten().count();
                    corners += blocks.len();
                    assert!(cast
                        .common_block_values(&cast.scene_view(pose), 0, 0, full.x1, full.y1)
                        .is_none());
                    let (mut a, mut b) = (culled.blank.clone(), cast.blank.clone());
                    assert!(a == b);
                    if config.scene.is_some() {
                        let (a, b) = (culled.cast_scene(pose, full), cast.cast_scene(pose, full));
                        assert!(a.data == b.data, "ξ = {xi}, room, {pose}");
                    } else {
                        let window = culled.board_window(pose);
                        culled.cast_board(&mut a, pose, window, true);
                        cast.cast_board(&mut b, pose, window, true);
                        assert!(a == b, "ξ = {xi}, {pose}");
                    }
                }
            }
        }
        assert!(known * 2 > corners, "{known} of {corners} blocks known");
    }

    #[test]
    fn windowed_render_equals_the_full_image_render() {
        for (xi, f, depth) in [(0.0, 900.0, 2.0), (1.0, 303.0, 0.8), (1.5, 300.0, 0.8)] {
            let r = setup(xi, f, 4);
            for pose in test_poses(depth) {
                let window = r.board_window(&pose);
                assert!(
                    window != r.full_window() || xi > 1.0,
                    "ξ = {xi}: no window for {pose}"
                );
                assert_eq!(r.cast(&pose), full_render(&r, &pose, true), "ξ = {xi}");
            }
        }
    }

    #[test]
    fn clean_frames_equal_the_full_frame_path() {
        // A sequence, so that each frame reuses the last one's scratch
        // frame: board in view, moved, partly out, wholly out, back.
        for (xi, f, depth) in [(0.0, 900.0, 2.0), (1.0, 303.0, 0.8), (1.5, 300.0, 0.8)] {
            let mut r = setup(xi, f, 2);
            let mut poses = test_poses(depth);
            poses.push(Pose::translation(50.0 * depth, 0.0, depth));
            poses.extend(test_poses(depth));
            for pose in poses {
                let full: Vec<u8> = r.cast(&pose).iter().map(|&v| to_byte(v)).collect();
                assert_eq!(r.render(&pose).into_raw(), full, "ξ = {xi}, {pose}");
            }
        }
    }

    #[test]
    fn grey_levels_round_half_up_into_bytes() {
        let cases = [
            (f32::NAN, 0),
            (f32::NEG_INFINITY, 0),
            (-1.0, 0),
            (0.49, 0),
            (0.5, 1),
            (127.5, 128),
            (254.49, 254),
            (254.5, 255),
            (300.0, 255),
            (f32::INFINITY, 255),
        ];
        for (v, byte) in cases {
            assert_eq!(to_byte(v), byte, "{v}");
        }
    }

    #[test]
    fn unliftable_pixels_are_black_for_xi_above_one() {
        let mut r = setup(1.5, 300.0, 1);
        let img = r.render(&Pose::translation(0.0, 0.0, 1.0));
        // The image of the mirror is the disc r² ≤ 1/(ξ² − 1) = 0.8: 268 px.
        assert_eq!(img.get_pixel(0, 0).0[0] as f32, NO_RAY);
        assert_ne!(img.get_pixel(652, 511).0[0] as f32, NO_RAY);
    }

    #[test]
    fn noise_is_seeded_and_has_the_configured_sigma() {
        let mut clean = setup(0.0, 900.0, 1);
        let pose = Pose::translation(0.0, 0.0, 2.0);
        let base = clean.render(&pose);
        let noisy_config = RaycastConfig {
            supersampling: 1,
            noise_sigma: 2.0,
            seed: 5,
            blur_sigma: 0.0,
            ..Default::default()
        };
        let mut a = RaycastRenderer::new(
            clean.camera.clone(),
            &crate::testing::paper_board(),
            noisy_config.clone(),
        )
        .unwrap();
        let mut b = RaycastRenderer::new(
            clean.camera.clone(),
            &crate::testing::paper_board(),
            noisy_config,
        )
        .unwrap();
        let (ia, ib) = (a.render(&pose), b.render(&pose));
        assert_eq!(ia, ib, "same seed, same noise");
        assert_ne!(a.render(&pose), ia, "fresh noise on every frame");
        // Background pixels (128, far from clipping): measure σ.
        let diffs: Vec<f64> = ia
            .pixels()
            .zip(base.pixels())
            .filter(|(_, c)| c.0[0] == 128)
            .map(|(n, c)| n.0[0] as f64 - c.0[0] as f64)
            .collect();
        let var = diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64;
        // Rounding adds 1/12 to the variance.
        assert!((var - (4.0 + 1.0 / 12.0)).abs() < 0.1, "variance {var}");
    }

    #[test]
    fn blur_keeps_the_mean_and_softens_edges() {
        let camera = setup(0.0, 900.0, 1).camera;
        let board = crate::testing::paper_board();
        let pose = Pose::translation(0.0, 0.0, 2.0);
        let mut sharp = RaycastRenderer::new(
            camera.clone(),
            &board,
            RaycastConfig {
                supersampling: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let mut soft = RaycastRenderer::new(
            camera,
            &board,
            RaycastConfig {
                supersampling: 1,
                blur_sigma: 1.5,
                ..Default::default()
            },
        )
        .unwrap();
        let (a, b) = (sharp.render(&pose), soft.render(&pose));
        let mean = |i: &GrayImage| {
            i.pixels().map(|p| p.0[0] as f64).sum::<f64>() / (i.width() * i.height()) as f64
        };
        assert!((mean(&a) - mean(&b)).abs() < 0.5);
        // Across the black square's edge at u = 679, the blurred step is wider.
        let step = |i: &GrayImage, u| i.get_pixel(u, 521).0[0] as i32;
        assert!(step(&b, 677) > step(&a, 677) && step(&b, 681) < step(&a, 681));
    }
}

#[cfg(test)]
#[path = "realism_tests.rs"]
mod realism_tests;
