//! What the camera sees besides the board: a room around it or an
//! environment map (the background), distractor tags and a checkerboard
//! hung beside it, and light that falls off across the board's wall.
//!
//! Every function here takes points and rays in the board frame
//! ([`crate::conventions::frames`]): the board hangs on the plane z = 0,
//! y points down, the camera looks along +z from z < 0.

use super::texture::{bitmap, family_size, width_at_border, BACKGROUND, BLACK, WHITE};
use crate::board::Board;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The background of the board: what a ray sees that misses the board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SceneConfig {
    /// A box-shaped room ([`Room`]) whose back wall is the board's plane:
    /// walls, floor and ceiling of different greys, with posters (grey
    /// rectangles) placed from `seed` and a tiled floor.
    Room {
        /// Seed of the posters' places, sizes and greys.
        #[serde(default)]
        seed: u64,
    },
    /// A panorama around the camera ([`EnvironmentMap`]): an
    /// equirectangular PNG or JPEG (any size, read as grey), seen at
    /// infinity, so the background depends on the camera's orientation
    /// only ([`crate::conventions::environment_map`]). A relative path is
    /// relative to the scenario file.
    EnvironmentMap {
        /// The image.
        image: PathBuf,
    },
}

/// Distractors hung on the board's wall: tags of ids the board does not
/// use (AprilTag decodes them; the pipeline must ignore them) and a
/// checkerboard (a second board-like pattern).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistractorsConfig {
    /// How many tags, 0..=24.
    #[serde(default)]
    pub tags: u32,
    /// Side of their black squares (m); the board's tag size if absent.
    #[serde(default)]
    pub tag_size: Option<f64>,
    /// Whether to hang the checkerboard: 7 × 5 squares of 3 cm in a white
    /// margin of one square.
    #[serde(default)]
    pub pattern: bool,
    /// Seed of the ids, places and in-plane angles.
    #[serde(default)]
    pub seed: u64,
}

/// Light that changes linearly across the board: grey levels on the
/// board's plane are multiplied by 1 + g (x cos φ + y sin φ) / (half the
/// board's width), clamped at 0, with (x, y) clamped to the board's extent
/// (beyond the board the light stays at its edge's value). The board's
/// left and right edges (φ = 0) get 1 − g and 1 + g.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IlluminationConfig {
    /// g, the relative change from the board's centre to its edge along φ.
    pub gradient: f64,
    /// φ (degrees) in the board plane, from the board's x axis toward y.
    #[serde(default)]
    pub direction_deg: f64,
}

impl IlluminationConfig {
    /// The factor at board-plane point (x, y) for a board of half extent
    /// `half` = (half width, half height) (m).
    pub fn factor(&self, x: f64, y: f64, half: (f64, f64)) -> f64 {
        self.over(half).factor(x, y)
    }

    /// The light over a board of half extent `half` (m), its direction's
    /// cosine and sine computed once.
    pub fn over(&self, half: (f64, f64)) -> Light {
        let phi = self.direction_deg.to_radians();
        Light {
            gradient: self.gradient,
            cos: phi.cos(),
            sin: phi.sin(),
            half,
        }
    }
}

/// An [`IlluminationConfig`] over one board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    gradient: f64,
    cos: f64,
    sin: f64,
    half: (f64, f64),
}

impl Light {
    /// The factor at board-plane point (x, y) ([`IlluminationConfig`]).
    #[inline]
    pub fn factor(&self, x: f64, y: f64) -> f64 {
        let half = self.half;
        let (x, y) = (x.clamp(-half.0, half.0), y.clamp(-half.1, half.1));
        (1.0 + self.gradient * (x * self.cos + y * self.sin) / half.0).max(0.0)
    }
}

/// The room's walls (m, board frame): x ∈ [−3, 3], y ∈ [−2, 1.5] (the
/// ceiling 2 m above the board's centre, the floor 1.5 m below), z ∈
/// [−5, 0]: the back wall is the board's plane.
pub const ROOM_X: f64 = 3.0;
/// The ceiling's height above the board's centre (m).
pub const ROOM_CEILING: f64 = 2.0;
/// The floor's depth below the board's centre (m).
pub const ROOM_FLOOR: f64 = 1.5;
/// The room's depth behind the camera's side of the board (m).
pub const ROOM_DEPTH: f64 = 5.0;

/// The background of a render.
#[derive(Debug, Clone)]
pub enum Scene {
    /// A room.
    Room(Box<Room>),
    /// An environment map.
    EnvironmentMap(EnvironmentMap),
}

impl Scene {
    /// The distance (m) from a camera at `o` (board frame) to the nearest
    /// plane of the scene's surfaces, which no point it sees of them is
    /// nearer than: the room's six walls (the back wall is the board's
    /// plane); ∞ for an environment map, which lies at infinity.
    pub(crate) fn nearest_surface(&self, o: [f64; 3]) -> f64 {
        match self {
            Scene::Room(_) => Room::bounds()
                .iter()
                .zip(o)
                .flat_map(|(&(lo, hi), c)| [(c - lo).abs(), (hi - c).abs()])
                .fold(
                    f64::INFINITY,
                    |m, d| if d.is_nan() || d < m { d } else { m },
                ),
            Scene::EnvironmentMap(_) => f64::INFINITY,
        }
    }

    /// What the ray from `origin` along `direction` sees (it has missed
    /// the board and the distractors), and how far away (m along the ray
    /// of unit length; ∞ for an environment map), and whether it is the
    /// board's wall (which the illumination lights).
    #[inline]
    pub fn sample(&self, origin: [f64; 3], direction: [f64; 3]) -> Hit {
        match self {
            Scene::Room(room) => room.sample(origin, direction),
            Scene::EnvironmentMap(map) => Hit {
                level: map.sample(direction),
                distance: f64::INFINITY,
                on_board_wall: false,
            },
        }
    }
}

/// What a ray sees in the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// The grey level.
    pub level: f32,
    /// How far along the ray, in units of the ray's length.
    pub distance: f64,
    /// Whether the point lies on the plane z = 0.
    pub on_board_wall: bool,
}

/// A grey rectangle on a wall, in the wall's two coordinates.
#[derive(Debug, Clone, Copy)]
struct Poster {
    lo: [f64; 2],
    hi: [f64; 2],
    level: f32,
}

/// One face of the room: its base grey, optional floor tiles, posters.
#[derive(Debug, Clone)]
struct Wall {
    base: f32,
    /// Side of the floor's square tiles (m) and the two greys; none on
    /// other walls.
    tiles: Option<(f64, f32, f32)>,
    posters: Vec<Poster>,
}

impl Wall {
    fn level(&self, a: f64, b: f64) -> f32 {
        if let Some(p) = self
            .posters
            .iter()
            .rev()
            .find(|p| a >= p.lo[0] && a < p.hi[0] && b >= p.lo[1] && b < p.hi[1])
        {
            return p.level;
        }
        match self.tiles {
            Some((side, dark, light)) => {
                let parity = ((a / side).floor() + (b / side).floor()) as i64 & 1;
                if parity == 0 {
                    dark
                } else {
                    light
                }
            }
            None => self.base,
        }
    }

    /// The one level of every point of the rectangle [lo, hi] (the
    /// wall's coordinates), if it has one: the first poster from the top
    /// that is not clear of it must hold it whole (its level is then every
    /// point's), and with no such poster, it must lie in one floor tile.
    /// "Clear" and "whole" keep [`CONE_MARGIN`] from the edges.
    fn common_level(&self, lo: [f64; 2], hi: [f64; 2]) -> Option<f32> {
        let m = CONE_MARGIN;
        for p in self.posters.iter().rev() {
            let clear = (0..2).any(|k| hi[k] + m < p.lo[k] || lo[k] - m >= p.hi[k]);
            if clear {
                continue;
            }
            let whole = (0..2).all(|k| lo[k] - m >= p.lo[k] && hi[k] + m < p.hi[k]);
            return whole.then_some(p.level);
        }
        match self.tiles {
            Some((side, _, _)) => {
                let tile = |x: f64| (x / side).floor();
                let one = (0..2).all(|k| tile(lo[k] - m) == tile(hi[k] + m));
                one.then(|| self.level(lo[0], lo[1]))
            }
            None => Some(self.base),
        }
    }
}

/// The room: six walls in the order back (z = 0), front (z = −5), left
/// (x = −3), right (x = 3), ceiling (y = −2), floor (y = 1.5). Each wall's
/// coordinates are the two board-frame coordinates it spans, in x, y, z
/// order.
#[derive(Debug, Clone)]
pub struct Room {
    walls: [Wall; 6],
}

impl Room {
    /// The room of `seed`.
    pub fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // (extent of coordinate a, of b) per wall.
        let spans = Self::spans();
        let bases = [150.0, 110.0, 135.0, 165.0, 190.0, 100.0];
        let walls = std::array::from_fn(|w| {
            let (a_span, b_span) = spans[w];
            let posters = (0..14)
                .map(|_| {
                    let size = [rng.random_range(0.2..1.6), rng.random_range(0.2..1.2)];
                    let centre = [
                        rng.random_range(a_span.0..a_span.1),
                        rng.random_range(b_span.0..b_span.1),
                    ];
                    Poster {
                        lo: [centre[0] - 0.5 * size[0], centre[1] - 0.5 * size[1]],
                        hi: [centre[0] + 0.5 * size[0], centre[1] + 0.5 * size[1]],
                        level: rng.random_range(40.0..215.0f32).round(),
                    }
                })
                .collect();
            Wall {
                base: bases[w],
                tiles: (w == 5).then_some((0.5, 95.0, 125.0)),
                posters,
            }
        });
        Self { walls }
    }

    fn spans() -> [((f64, f64), (f64, f64)); 6] {
        let x = (-ROOM_X, ROOM_X);
        let y = (-ROOM_CEILING, ROOM_FLOOR);
        let z = (-ROOM_DEPTH, 0.0);
        [(x, y), (x, y), (y, z), (y, z), (x, z), (x, z)]
    }

    /// Whether the ray from `o` that meets the board's plane at (x, y)
    /// leaves the room there, through its back wall: `o` is in the room and
    /// (x, y) strictly inside the wall, so no other wall is nearer
    /// ([`Room::sample`] would give that point, on the board's wall).
    pub fn ends_on_back_wall(o: [f64; 3], x: f64, y: f64) -> bool {
        let inside = o[0] >= -ROOM_X
            && o[0] <= ROOM_X
            && o[1] >= -ROOM_CEILING
            && o[1] <= ROOM_FLOOR
            && o[2] >= -ROOM_DEPTH
            && o[2] <= 0.0;
        inside && x > -ROOM_X && x < ROOM_X && y > -ROOM_CEILING && y < ROOM_FLOOR
    }

    /// The level of the back wall (the board's plane) at (x, y): what
    /// [`Room::sample`] gives a ray that ends there
    /// ([`Room::ends_on_back_wall`]), without finding its exit.
    pub(crate) fn back_wall_level(&self, x: f64, y: f64) -> f32 {
        self.walls[0].level(x, y)
    }

    /// Whether the camera at `o` is in the room (walls included): only
    /// then does it see the room ([`Room::sample`]).
    fn contains(o: [f64; 3]) -> bool {
        let bounds = Self::bounds();
        (0..3).all(|i| o[i] >= bounds[i].0 && o[i] <= bounds[i].1)
    }

    /// The room's extent along x, y and z (board frame).
    fn bounds() -> [(f64, f64); 3] {
        [
            (-ROOM_X, ROOM_X),
            (-ROOM_CEILING, ROOM_FLOOR),
            (-ROOM_DEPTH, 0.0),
        ]
    }

    /// Where the ray from `o` (in the room) along `d` leaves it: the wall,
    /// the point in that wall's coordinates and the distance in units of
    /// the ray's length; `None` for a ray of no direction.
    pub(crate) fn exit(o: [f64; 3], d: [f64; 3]) -> Option<Exit> {
        let bounds = Self::bounds();
        // The exit distance along each axis, and the wall it reaches.
        let mut best = (f64::INFINITY, usize::MAX);
        let walls_of_axis = [(2, 3), (4, 5), (1, 0)];
        for axis in 0..3 {
            let (lo, hi) = bounds[axis];
            let (t, wall) = if d[axis] > 0.0 {
                ((hi - o[axis]) / d[axis], walls_of_axis[axis].1)
            } else if d[axis] < 0.0 {
                ((lo - o[axis]) / d[axis], walls_of_axis[axis].0)
            } else {
                continue;
            };
            if t < best.0 {
                best = (t, wall);
            }
        }
        let (t, wall) = best;
        if wall == usize::MAX || !t.is_finite() {
            return None;
        }
        let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
        let point = match wall {
            0 | 1 => [p[0], p[1]],
            2 | 3 => [p[1], p[2]],
            _ => [p[0], p[2]],
        };
        Some(Exit {
            wall,
            point,
            distance: t,
        })
    }

    /// Where the ray leaves the room. A camera outside the room sees the
    /// plain background.
    pub fn sample(&self, o: [f64; 3], d: [f64; 3]) -> Hit {
        match Self::contains(o).then(|| Self::exit(o, d)).flatten() {
            Some(exit) => Hit {
                level: self.walls[exit.wall].level(exit.point[0], exit.point[1]),
                distance: exit.distance,
                on_board_wall: exit.wall == 0,
            },
            None => Hit {
                level: BACKGROUND,
                distance: f64::INFINITY,
                on_board_wall: false,
            },
        }
    }

    /// The one level [`Room::sample`] gives every ray from `o` in the
    /// convex cone spanned by four rays, which leave the room at `exits`
    /// ([`Room::exit`]; `None` for a ray that does not), if they show it
    /// has one. Outside the room, every ray sees the plain background.
    /// Inside, the four must leave through one wall, the rectangle their
    /// points span lying inside it by [`CONE_MARGIN`]: every ray of the
    /// cone then meets that wall's plane (a half-space of directions) in
    /// the convex hull of the four points (a central projection keeps
    /// segments), so it leaves through the same wall, inside the same
    /// rectangle, whose level [`Wall::common_level`] decides.
    pub(crate) fn common_level(&self, o: [f64; 3], exits: &[Option<Exit>; 4]) -> Option<f32> {
        if !Self::contains(o) {
            return Some(BACKGROUND);
        }
        let [a, b, c, d] = *exits;
        let exits = [a?, b?, c?, d?];
        let first = exits[0];
        if exits.iter().any(|e| e.wall != first.wall) {
            return None;
        }
        let (lo, hi) = bounding_rectangle(&exits.map(|e| e.point));
        let (a, b) = Self::spans()[first.wall];
        let inside = lo[0] - CONE_MARGIN > a.0
            && hi[0] + CONE_MARGIN < a.1
            && lo[1] - CONE_MARGIN > b.0
            && hi[1] + CONE_MARGIN < b.1;
        inside
            .then(|| self.walls[first.wall].common_level(lo, hi))
            .flatten()
    }
}

/// The smallest axis-aligned rectangle (lo, hi) holding `points`; all NaN
/// when a coordinate is NaN, so that no test of [`Room::common_level`] or
/// [`Distractors::clear_of`] passes on it.
pub(crate) fn bounding_rectangle(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    if points.iter().flatten().any(|v| v.is_nan()) {
        return ([f64::NAN; 2], [f64::NAN; 2]);
    }
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

/// How far (m) a rectangle of ray points must keep from an edge for
/// [`Room::common_level`] and [`Distractors::clear_of`] to count it on one
/// side: far beyond the rounding of a point (≈ 1e-15 m), so that every
/// ray of a cone, computed in floating point, lands on the side its
/// vertices' rectangle shows.
pub(crate) const CONE_MARGIN: f64 = 1e-9;

/// Where a ray leaves the room ([`Room::exit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Exit {
    /// The wall, in [`Room`]'s order.
    pub wall: usize,
    /// The point in that wall's two coordinates.
    pub point: [f64; 2],
    /// How far along the ray, in units of the ray's length.
    pub distance: f64,
}

/// An equirectangular panorama of grey levels
/// ([`crate::conventions::environment_map`]).
#[derive(Debug, Clone)]
pub struct EnvironmentMap {
    width: usize,
    height: usize,
    levels: Vec<f32>,
}

/// Why an environment map cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("environment map of {width} × {height} px: expected at least 2 × 2 px and at most 2²⁶ px")]
pub struct EmptyEnvironmentMap {
    /// Its width.
    pub width: u32,
    /// Its height.
    pub height: u32,
}

impl EnvironmentMap {
    /// A map from its grey image.
    pub fn new(image: &image::GrayImage) -> Result<Self, EmptyEnvironmentMap> {
        let (width, height) = image.dimensions();
        if width < 2 || height < 2 || (width as u64) * (height as u64) > 1 << 26 {
            return Err(EmptyEnvironmentMap { width, height });
        }
        Ok(Self {
            width: width as usize,
            height: height as usize,
            levels: image.as_raw().iter().map(|&v| f32::from(v)).collect(),
        })
    }

    /// The map's continuous pixel coordinates (u, v) of direction `d`
    /// ([`crate::conventions::environment_map`]; pixel centres at integers).
    pub fn pixel_of(&self, d: [f64; 3]) -> (f64, f64) {
        let longitude = d[0].atan2(d[2]);
        let latitude = (-d[1]).atan2(d[0].hypot(d[2]));
        let u = (longitude / std::f64::consts::TAU + 0.5) * self.width as f64 - 0.5;
        let v = (0.5 - latitude / std::f64::consts::PI) * self.height as f64 - 0.5;
        (u, v)
    }

    /// The grey level seen along direction `d`: bilinear between the four
    /// nearest pixel centres, wrapping around in longitude, clamped at the
    /// poles' rows. A direction with a NaN sees the plain background.
    pub fn sample(&self, d: [f64; 3]) -> f32 {
        let (u, v) = self.pixel_of(d);
        if !(u.is_finite() && v.is_finite()) {
            return BACKGROUND;
        }
        let (w, h) = (self.width as i64, self.height as i64);
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = ((u - u0) as f32, (v - v0) as f32);
        let col = |c: i64| c.rem_euclid(w) as usize;
        let row = |r: i64| r.clamp(0, h - 1) as usize;
        let (c0, c1) = (col(u0 as i64), col(u0 as i64 + 1));
        let (r0, r1) = (row(v0 as i64), row(v0 as i64 + 1));
        let at = |r: usize, c: usize| self.levels[r * self.width + c];
        let top = at(r0, c0) * (1.0 - fu) + at(r0, c1) * fu;
        let bottom = at(r1, c0) * (1.0 - fu) + at(r1, c1) * fu;
        top * (1.0 - fv) + bottom * fv
    }
}

/// A square patch on the board's plane, turned by an angle about its
/// centre.
#[derive(Debug, Clone)]
struct Patch {
    centre: [f64; 2],
    cos: f64,
    sin: f64,
    /// Half its side (m).
    half: f64,
    /// How far (m) along x and along y from its centre the patch reaches,
    /// [`PATCH_REACH_MARGIN`] included: half its turned square's bounding
    /// box.
    reach: f64,
    /// Cells a side and their greys, row-major, row 0 at the smallest
    /// local y.
    cells: usize,
    levels: Vec<f32>,
}

/// What a [`Patch`]'s reach adds to its bounding box (m): a point that
/// [`Patch::level`] finds in the patch lies within rounding (≈ 10⁻¹⁶ m) of
/// the turned square, so the box with this margin holds every one.
const PATCH_REACH_MARGIN: f64 = 1e-9;

impl Patch {
    /// Whether board point (x, y) lies within the patch's [`Patch::reach`]
    /// of its centre: false for every point [`Patch::level`] finds
    /// nothing at, beyond that box (and for NaN), at four comparisons
    /// against its turn's eight operations.
    #[inline]
    fn near(&self, x: f64, y: f64) -> bool {
        (x - self.centre[0]).abs() <= self.reach && (y - self.centre[1]).abs() <= self.reach
    }

    /// The grey level at board point (x, y), if the patch covers it.
    #[inline]
    fn level(&self, x: f64, y: f64) -> Option<f32> {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let lx = self.cos * dx + self.sin * dy + self.half;
        let ly = -self.sin * dx + self.cos * dy + self.half;
        let side = 2.0 * self.half;
        if !(lx >= 0.0 && lx < side && ly >= 0.0 && ly < side) {
            return None;
        }
        let per_cell = self.cells as f64 / side;
        let (i, j) = ((lx * per_cell) as usize, (ly * per_cell) as usize);
        Some(self.levels[j.min(self.cells - 1) * self.cells + i.min(self.cells - 1)])
    }

    /// The board-frame corners of its cells (for the renderer's
    /// supersampling of pixels they poke into).
    fn corners(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let step = 2.0 * self.half / self.cells as f64;
        (0..=self.cells).flat_map(move |j| {
            (0..=self.cells).map(move |i| {
                let (lx, ly) = (i as f64 * step - self.half, j as f64 * step - self.half);
                (
                    self.centre[0] + self.cos * lx - self.sin * ly,
                    self.centre[1] + self.sin * lx + self.cos * ly,
                )
            })
        })
    }
}

/// Distractor patches placed around the board.
#[derive(Debug, Clone)]
pub struct Distractors {
    patches: Vec<Patch>,
    ids: Vec<u32>,
}

/// Why the distractors cannot be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistractorError {
    /// More tags than the family has ids the board does not use, or than
    /// fit beside it.
    #[error("distractors: only {placed} of {asked} patches fit beside the board without overlapping (fewer tags or a smaller tag_size)")]
    NoRoom {
        /// Patches asked for.
        asked: usize,
        /// Patches placed.
        placed: usize,
    },
}

/// The most distractor tags.
pub const MAX_DISTRACTOR_TAGS: u32 = 24;

impl Distractors {
    /// The distractors of `config` beside `board`: in the band from the
    /// board's edge plus 5 cm out to 3.5 half-widths and 3.5 half-heights
    /// of the board, none overlapping another.
    pub fn new(config: &DistractorsConfig, board: &Board) -> Result<Self, DistractorError> {
        let spec = board.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let used: Vec<u32> = board.tag_ids().collect();
        let mut free: Vec<u32> = (0..family_size(spec.family))
            .filter(|id| !used.contains(id))
            .collect();
        let tag_size = config.tag_size.unwrap_or(spec.tag_size);
        let cell = tag_size / width_at_border(spec.family) as f64;
        let mut wanted: Vec<(Vec<f32>, usize, f64)> = Vec::new();
        let mut ids = Vec::new();
        for _ in 0..config.tags.min(free.len() as u32) {
            let id = free.swap_remove(rng.random_range(0..free.len()));
            ids.push(id);
            let b = bitmap(spec.family, id);
            // The bitmap inside one more white cell all round.
            let n = b.size + 2;
            let mut levels = vec![WHITE; n * n];
            for j in 0..b.size {
                for i in 0..b.size {
                    if b.cells[j * b.size + i] {
                        levels[(j + 1) * n + i + 1] = BLACK;
                    }
                }
            }
            wanted.push((levels, n, 0.5 * n as f64 * cell));
        }
        if config.pattern {
            // 7 × 5 squares of 3 cm inside one white square all round: a
            // 9 × 9 patch whose top and bottom rows are white too.
            let n = 9;
            let mut levels = vec![WHITE; n * n];
            for j in 2..7 {
                for i in 1..8 {
                    if (i + j) % 2 == 0 {
                        levels[j * n + i] = BLACK;
                    }
                }
            }
            wanted.push((levels, n, 0.5 * n as f64 * 0.03));
        }
        let (hx, hy) = (
            0.5 * spec.cols as f64 * spec.pitch,
            0.5 * spec.rows as f64 * spec.pitch,
        );
        let (outer_x, outer_y) = (3.5 * hx, 3.5 * hy);
        let mut patches: Vec<Patch> = Vec::new();
        for (levels, cells, half) in wanted {
            let radius = half * std::f64::consts::SQRT_2;
            let mut placed = false;
            for _ in 0..2000 {
                let c = [
                    rng.random_range(-outer_x + radius..outer_x - radius),
                    rng.random_range(-outer_y + radius..outer_y - radius),
                ];
                let clear_of_board =
                    c[0].abs() - radius > hx + 0.05 || c[1].abs() - radius > hy + 0.05;
                let clear_of_others = patches.iter().all(|p| {
                    let r = p.half * std::f64::consts::SQRT_2;
                    (p.centre[0] - c[0]).hypot(p.centre[1] - c[1]) > radius + r + 0.02
                });
                if clear_of_board && clear_of_others {
                    let angle: f64 = rng.random_range(-0.6..0.6);
                    let (cos, sin) = (angle.cos(), angle.sin());
                    patches.push(Patch {
                        centre: c,
                        cos,
                        sin,
                        half,
                        reach: half * (cos.abs() + sin.abs()) + PATCH_REACH_MARGIN,
                        cells,
                        levels: levels.clone(),
                    });
                    placed = true;
                    break;
                }
            }
            if !placed {
                return Err(DistractorError::NoRoom {
                    asked: config.tags as usize + usize::from(config.pattern),
                    placed: patches.len(),
                });
            }
        }
        Ok(Self { patches, ids })
    }

    /// The grey level at board-plane point (x, y), if a distractor covers it.
    #[inline]
    pub fn level(&self, x: f64, y: f64) -> Option<f32> {
        self.patches
            .iter()
            .find_map(|p| p.near(x, y).then(|| p.level(x, y)).flatten())
    }

    /// The ids of the distractor tags.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Every cell corner of every patch (board plane).
    pub fn corners(&self) -> Vec<(f64, f64)> {
        self.patches.iter().flat_map(Patch::corners).collect()
    }

    /// Whether the rectangle [lo, hi] of the board plane is clear of every
    /// patch by [`CONE_MARGIN`] ([`Distractors::level`] is `None` on it).
    pub(crate) fn clear_of(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        self.patches.iter().all(|p| {
            // The patch's axis-aligned bounding box.
            let reach = p.half * (p.cos.abs() + p.sin.abs()) + CONE_MARGIN;
            (0..2).any(|k| hi[k] < p.centre[k] - reach || lo[k] > p.centre[k] + reach)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ray `a` + s (±`b`) + t (±`c`) for s, t ∈ [−1, 1] that
    /// `weights` (in [0, 1]²) picks: a point of the cone of the four rays
    /// a ± b ± c.
    fn ray_in(a: [f64; 3], b: [f64; 3], c: [f64; 3], weights: (f64, f64)) -> [f64; 3] {
        let (s, t) = (2.0 * weights.0 - 1.0, 2.0 * weights.1 - 1.0);
        std::array::from_fn(|k| a[k] + s * b[k] + t * c[k])
    }

    #[test]
    fn a_common_room_level_is_what_every_ray_of_the_cone_sees() {
        let room = Room::new(1);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut known, mut unknown) = (0, 0);
        for _ in 0..20_000 {
            let o = [
                rng.random_range(-2.9..2.9),
                rng.random_range(-1.9..1.4),
                rng.random_range(-4.9..-0.1),
            ];
            let unit = |rng: &mut ChaCha8Rng| -> [f64; 3] {
                std::array::from_fn(|_| rng.random_range(-1.0..1.0))
            };
            let spread: f64 = 10f64.powf(rng.random_range(-4.0..-0.5));
            let (a, b, c) = (unit(&mut rng), unit(&mut rng), unit(&mut rng));
            let (b, c) = (b.map(|v| v * spread), c.map(|v| v * spread));
            let rays = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].map(|w| ray_in(a, b, c, w));
            let exits = rays.map(|d| Room::exit(o, d));
            let Some(level) = room.common_level(o, &exits) else {
                unknown += 1;
                continue;
            };
            known += 1;
            for _ in 0..30 {
                let w = (rng.random_range(0.0..=1.0), rng.random_range(0.0..=1.0));
                let d = ray_in(a, b, c, w);
                assert_eq!(room.sample(o, d).level, level, "o = {o:?}, d = {d:?}");
            }
        }
        // Both answers are common: the test exercises the posters, the
        // tiles and the walls' edges.
        assert!(
            known > 5_000 && unknown > 2_000,
            "{known} known, {unknown} not"
        );
        // Outside the room every ray sees the plain background.
        let outside = [0.0, 0.0, 1.0];
        let exits = [[0.0, 0.0, 1.0]; 4].map(|d| Room::exit(outside, d));
        assert_eq!(room.common_level(outside, &exits), Some(BACKGROUND));
        assert_eq!(room.sample(outside, [0.0, 0.0, 1.0]).level, BACKGROUND);
    }

    #[test]
    fn a_cone_across_a_poster_edge_or_a_tile_edge_has_no_common_level() {
        let room = Room::new(1);
        let o = [0.0, 0.0, -2.0];
        // The cone of half-width 1e-6 m around wall point `at` of `wall`
        // (its coordinates, [`Room`]), and whether the wall's level differs
        // across it along the first coordinate.
        let target = |wall: usize, at: [f64; 2]| -> [f64; 3] {
            match wall {
                0 => [at[0], at[1], 0.0],
                5 => [at[0], ROOM_FLOOR, at[1]],
                _ => unreachable!(),
            }
        };
        let check = |wall: usize, at: [f64; 2]| -> bool {
            let w = &room.walls[wall];
            let (a, b) = Room::spans()[wall];
            let inside = at[0] > a.0 + 1e-3
                && at[0] < a.1 - 1e-3
                && at[1] > b.0 + 1e-3
                && at[1] < b.1 - 1e-3;
            if !inside || w.level(at[0] - 1e-6, at[1]) == w.level(at[0] + 1e-6, at[1]) {
                return false;
            }
            let exits = [(-1e-6, 0.0), (1e-6, 0.0), (1e-6, 1e-6), (-1e-6, 1e-6)].map(|(da, db)| {
                let p = target(wall, [at[0] + da, at[1] + db]);
                Room::exit(o, std::array::from_fn(|k| p[k] - o[k]))
            });
            assert!(exits.iter().all(|e| e.is_some_and(|e| e.wall == wall)));
            assert_eq!(room.common_level(o, &exits), None, "wall {wall} at {at:?}");
            true
        };
        // Every poster's left edge halfway up where it shows, on the back
        // wall and the floor, and the floor's tile edges x = k/2.
        let mut edges = 0;
        for wall in [0, 5] {
            for p in &room.walls[wall].posters {
                edges += usize::from(check(wall, [p.lo[0], 0.5 * (p.lo[1] + p.hi[1])]));
            }
        }
        for k in -5..=5 {
            edges += usize::from(check(5, [0.5 * k as f64, -0.25]));
        }
        assert!(edges > 12, "{edges} edges checked");
        // Two walls: where the back wall meets the floor.
        let exits = [[0.0, 1.49], [0.0, 1.51], [0.01, 1.51], [0.01, 1.49]]
            .map(|[x, y]| Room::exit(o, [x, y, 2.0]));
        let walls: Vec<usize> = exits.iter().flatten().map(|e| e.wall).collect();
        assert!(walls.contains(&0) && walls.contains(&5), "{walls:?}");
        assert_eq!(room.common_level(o, &exits), None);
    }

    /// Eight tags and the checkerboard beside `board`.
    fn eight_distractors(board: &Board) -> Distractors {
        let config = DistractorsConfig {
            tags: 8,
            tag_size: None,
            pattern: true,
            seed: 2,
        };
        Distractors::new(&config, board).unwrap()
    }

    #[test]
    fn a_rectangle_clear_of_the_distractors_sees_none_of_them() {
        let board = crate::testing::paper_board();
        let d = eight_distractors(&board);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut clear, mut not) = (0, 0);
        for _ in 0..5_000 {
            let lo = [rng.random_range(-0.8..0.8), rng.random_range(-0.6..0.6)];
            let size = [rng.random_range(0.0..0.1), rng.random_range(0.0..0.1)];
            let hi = [lo[0] + size[0], lo[1] + size[1]];
            if !d.clear_of(lo, hi) {
                not += 1;
                continue;
            }
            clear += 1;
            for _ in 0..50 {
                let (x, y) = (
                    rng.random_range(lo[0]..=hi[0]),
                    rng.random_range(lo[1]..=hi[1]),
                );
                assert_eq!(d.level(x, y), None, "({x}, {y}) in {lo:?}..{hi:?}");
            }
        }
        assert!(clear > 1_000 && not > 200, "{clear} clear, {not} not");
        for p in &d.patches {
            // A patch's corner, moved a thousandth of the way to its centre.
            let (x, y) = p.corners().next().unwrap();
            let q = [x + 1e-3 * (p.centre[0] - x), y + 1e-3 * (p.centre[1] - y)];
            assert!(d.level(q[0], q[1]).is_some());
            assert!(!d.clear_of(q, q));
        }
    }

    #[test]
    fn room_rays_end_on_the_wall_they_reach() {
        let room = Room::new(3);
        let o = [0.2, -0.1, -1.5];
        // Straight ahead: the back wall (z = 0), 1.5 m away.
        let ahead = room.sample(o, [0.0, 0.0, 1.0]);
        assert!(ahead.on_board_wall && (ahead.distance - 1.5).abs() < 1e-12);
        // Down: the floor at y = 1.5, 1.6 m away.
        let down = room.sample(o, [0.0, 1.0, 0.0]);
        assert!(!down.on_board_wall && (down.distance - 1.6).abs() < 1e-12);
        // Back: the front wall at z = −5.
        let back = room.sample(o, [0.0, 0.0, -2.0]);
        assert!((back.distance * 2.0 - 3.5).abs() < 1e-12);
        // Outside the room: the plain background.
        assert_eq!(
            room.sample([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]).level,
            BACKGROUND
        );
        // Seeded: another seed hangs other posters.
        let differs = (0..200).any(|i| {
            let d = [(i as f64 * 0.37).sin(), (i as f64 * 0.21).cos(), 0.5];
            Room::new(3).sample(o, d).level != Room::new(4).sample(o, d).level
        });
        assert!(differs);
    }

    #[test]
    fn environment_map_directions_follow_the_convention() {
        // A 8 × 4 map whose pixel (c, r) has level 10 r + c.
        let image = image::GrayImage::from_fn(8, 4, |c, r| image::Luma([(10 * r + c) as u8]));
        let map = EnvironmentMap::new(&image).unwrap();
        // +z (through the board) is the map's centre: u = 3.5, v = 1.5.
        let (u, v) = map.pixel_of([0.0, 0.0, 1.0]);
        assert!((u - 3.5).abs() < 1e-12 && (v - 1.5).abs() < 1e-12);
        // Up (−y) is the top edge, +x a quarter turn to the right.
        assert!((map.pixel_of([0.0, -1.0, 0.0]).1 + 0.5).abs() < 1e-12);
        assert!((map.pixel_of([1.0, 0.0, 0.0]).0 - 5.5).abs() < 1e-12);
        // Bilinear: halfway between the centres of (3, 1) and (4, 1).
        assert!(
            (map.sample([0.0, 0.0, 1.0]) - 0.5 * (13.0 + 14.0 + 23.0 + 24.0) / 2.0).abs() < 1e-4
        );
        // Wraps around behind the camera (−z): between columns 7 and 0.
        let behind = map.sample([-1e-9, 0.0, -1.0]);
        assert!(
            (behind - 0.5 * ((17.0 + 10.0) / 2.0 + (27.0 + 20.0) / 2.0)).abs() < 1e-3,
            "{behind}"
        );
        assert!(EnvironmentMap::new(&image::GrayImage::new(1, 5)).is_err());
    }

    #[test]
    fn distractors_are_other_ids_clear_of_the_board_and_of_each_other() {
        let board = crate::testing::paper_board();
        let d = eight_distractors(&board);
        assert_eq!(d.ids().len(), 8);
        assert!(d.ids().iter().all(|id| !board.tag_ids().any(|b| b == *id)));
        assert_eq!(d.patches.len(), 9);
        // Nothing on the board.
        for i in 0..100 {
            for j in 0..100 {
                let (x, y) = (-0.4 + 0.008 * i as f64, -0.4 + 0.008 * j as f64);
                assert_eq!(d.level(x, y), None, "({x}, {y})");
            }
        }
        // Each patch shows its levels: black cells inside, white rim.
        let black = d.patches.iter().all(|p| p.levels.contains(&BLACK));
        assert!(
            black
                && d.level(d.patches[0].centre[0], d.patches[0].centre[1])
                    .is_some()
        );
        assert!(matches!(
            Distractors::new(
                &DistractorsConfig {
                    tags: 24,
                    tag_size: Some(0.3),
                    pattern: false,
                    seed: 0
                },
                &board
            ),
            Err(DistractorError::NoRoom { .. })
        ));
    }

    /// The bounding boxes that [`Distractors::level`] tries first change
    /// nothing: it finds what trying every patch's turned square finds, at
    /// points spread over the band around the board and at points within
    /// 10⁻¹² m of every patch's corners and of its box's corners (where a
    /// box too tight would drop the patch); and the boxes are tight (a
    /// box's corner lies within 1 mm of a point of its patch).
    #[test]
    fn the_patches_boxes_keep_every_point_they_cover() {
        let board = crate::testing::paper_board();
        let d = eight_distractors(&board);
        let every = |x: f64, y: f64| d.patches.iter().find_map(|p| p.level(x, y));
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut points: Vec<(f64, f64)> = (0..200_000)
            .map(|_| (rng.random_range(-1.2..1.2), rng.random_range(-1.2..1.2)))
            .collect();
        for p in &d.patches {
            let (c, r) = (p.centre, p.reach - PATCH_REACH_MARGIN);
            let box_corners =
                [(-r, -r), (r, -r), (r, r), (-r, r)].map(|(a, b)| (c[0] + a, c[1] + b));
            let side = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(a, b)| {
                let (a, b) = (a * p.half, b * p.half);
                (c[0] + p.cos * a - p.sin * b, c[1] + p.sin * a + p.cos * b)
            });
            for (x, y) in box_corners.into_iter().chain(side) {
                for (ex, ey) in [
                    (-1.0, -1.0),
                    (-1.0, 1.0),
                    (1.0, -1.0),
                    (1.0, 1.0),
                    (0.0, 0.0),
                ] {
                    points.push((x + ex * 1e-12, y + ey * 1e-12));
                }
            }
            // A corner of the turned square reaches each side of the box.
            let widest = side
                .iter()
                .map(|s| (s.0 - c[0]).abs())
                .fold(0.0, crate::finite::max_or_nan);
            assert!((widest - r).abs() < 1e-3, "{widest} against {r}");
        }
        let covered = points
            .iter()
            .filter(|(x, y)| every(*x, *y).is_some())
            .count();
        assert!(covered > 1000, "{covered}");
        for (x, y) in points {
            assert_eq!(d.level(x, y), every(x, y), "({x}, {y})");
        }
        assert_eq!(d.level(f64::NAN, 0.0), None);
    }

    /// Where [`Room::ends_on_back_wall`] says so, [`Room::sample`] finds
    /// the back wall (the board's) at the board plane's distance, to the
    /// bit, and sees [`Room::back_wall_level`] there; and it says so for
    /// many rays.
    #[test]
    fn rays_that_end_on_the_back_wall_are_what_the_room_samples() {
        let room = Room::new(4);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut ended = 0;
        for _ in 0..20_000 {
            let o = [
                rng.random_range(-3.5..3.5),
                rng.random_range(-2.5..2.0),
                rng.random_range(-5.5..0.0),
            ];
            let d = [
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(0.01..1.0),
            ];
            let lambda = -o[2] / d[2];
            let (x, y) = (o[0] + lambda * d[0], o[1] + lambda * d[1]);
            if Room::ends_on_back_wall(o, x, y) {
                ended += 1;
                let hit = room.sample(o, d);
                assert!(hit.on_board_wall, "{o:?} {d:?}");
                assert_eq!(hit.distance, lambda, "{o:?} {d:?}");
                assert_eq!(hit.level, room.back_wall_level(x, y), "{o:?} {d:?}");
            }
        }
        assert!(ended > 2_000, "{ended}");
        // A camera outside the room sees no wall.
        assert!(!Room::ends_on_back_wall([0.0, 0.0, -6.0], 0.0, 0.0));
        assert!(!Room::ends_on_back_wall([0.0, 0.0, -1.0], 3.0, 0.0));
    }

    #[test]
    fn illumination_is_one_at_the_centre_and_one_plus_g_at_the_edge() {
        let light = IlluminationConfig {
            gradient: 0.3,
            direction_deg: 0.0,
        };
        let half = (0.375, 0.375);
        assert_eq!(light.factor(0.0, 0.2, half), 1.0);
        assert!((light.factor(0.375, 0.0, half) - 1.3).abs() < 1e-12);
        assert!((light.factor(-0.375, 0.0, half) - 0.7).abs() < 1e-12);
        // Beyond the board: its edge's light.
        assert!((light.factor(2.0, 0.0, half) - 1.3).abs() < 1e-12);
        let down = IlluminationConfig {
            gradient: 2.0,
            direction_deg: 90.0,
        };
        assert_eq!(down.factor(0.0, -0.375, half), 0.0);
    }
}
