//! The board's appearance: white board, tag bitmaps from the AprilTag
//! library itself, grey beyond the board.

use crate::board::{Board, TagFamily};

/// Grey level of a tag's black cells.
pub const BLACK: f32 = 30.0;
/// Grey level of the board and the tags' white cells.
pub const WHITE: f32 = 225.0;
/// Grey level beyond the board (rays that miss it).
pub const BACKGROUND: f32 = 128.0;
/// Grey level of pixels with no ray (outside the mirror for ξ > 1).
pub const NO_RAY: f32 = 0.0;

/// A tag's bitmap: `size` × `size` cells, white border included, row 0 at
/// the top (smallest board y, [`crate::conventions::frames`]).
#[derive(Debug, Clone)]
pub(super) struct Bitmap {
    pub(super) size: usize,
    /// True for black.
    pub(super) cells: Vec<bool>,
}

/// The board's texture, sampled at board-frame points (m).
#[derive(Debug, Clone)]
pub struct BoardTexture {
    rows: u32,
    cols: u32,
    pitch: f64,
    /// Where the grey level can change along the board's x and y axes.
    x_axis: Axis,
    y_axis: Axis,
    /// The grey level of every (y interval, x interval) pair, row-major:
    /// the texture is constant on each such rectangle.
    levels: Vec<f32>,
    corners: Vec<(f64, f64)>,
}

/// The bitmap of tag `id` of `family`, from `apriltag_to_image`.
pub(super) fn bitmap(family: TagFamily, id: u32) -> Bitmap {
    match family {
        // SAFETY: the family and the image are created and destroyed here;
        // the image is read within its width × height, row stride `stride`.
        TagFamily::Tag36h11 => unsafe {
            let fam = apriltag_sys::tag36h11_create();
            let image = apriltag_sys::apriltag_to_image(fam, id);
            let (w, h, stride) = (
                (*image).width as usize,
                (*image).height as usize,
                (*image).stride as usize,
            );
            let buf = std::slice::from_raw_parts((*image).buf, stride * h);
            let cells = (0..h)
                .flat_map(|r| (0..w).map(move |c| (r, c)))
                .map(|(r, c)| buf[r * stride + c] < 128)
                .collect();
            apriltag_sys::image_u8_destroy(image);
            apriltag_sys::tag36h11_destroy(fam);
            Bitmap { size: w, cells }
        },
    }
}

/// Cells across the black square of a family's tags (its `width_at_border`).
pub(super) fn width_at_border(family: TagFamily) -> u32 {
    match family {
        // SAFETY: as in `bitmap`.
        TagFamily::Tag36h11 => unsafe {
            let fam = apriltag_sys::tag36h11_create();
            let w = (*fam).width_at_border;
            apriltag_sys::tag36h11_destroy(fam);
            w as u32
        },
    }
}

/// How many ids a family has (its `ncodes`).
pub(super) fn family_size(family: TagFamily) -> u32 {
    match family {
        // SAFETY: as in `bitmap`.
        TagFamily::Tag36h11 => unsafe {
            let fam = apriltag_sys::tag36h11_create();
            let n = (*fam).ncodes;
            apriltag_sys::tag36h11_destroy(fam);
            n
        },
    }
}

impl BoardTexture {
    /// The texture of `board`. Its extent is cols × pitch by rows × pitch,
    /// centred, so every tag has a white margin of (pitch − tag_size)/2.
    pub fn new(board: &Board) -> Self {
        let spec = board.spec();
        let cell = spec.tag_size / width_at_border(spec.family) as f64;
        let bitmaps: Vec<Bitmap> = board.tag_ids().map(|id| bitmap(spec.family, id)).collect();
        // Every corner of every bitmap cell, and the board's own corners.
        let mut corners = Vec::new();
        for (i, b) in bitmaps.iter().enumerate() {
            let (row, col) = (
                (i / spec.cols as usize) as f64,
                (i % spec.cols as usize) as f64,
            );
            let cx = (col - 0.5 * (spec.cols as f64 - 1.0)) * spec.pitch;
            let cy = (row - 0.5 * (spec.rows as f64 - 1.0)) * spec.pitch;
            let half = 0.5 * b.size as f64 * cell;
            for j in 0..=b.size {
                for k in 0..=b.size {
                    corners.push((cx - half + k as f64 * cell, cy - half + j as f64 * cell));
                }
            }
        }
        let (hx, hy) = (
            0.5 * spec.cols as f64 * spec.pitch,
            0.5 * spec.rows as f64 * spec.pitch,
        );
        corners.extend([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]);
        let size = bitmaps.first().map_or(0, |b| b.size);
        let axis = |tags: u32| AxisSpec {
            tags,
            pitch: spec.pitch,
            cell,
            size,
        };
        let (x_spec, y_spec) = (axis(spec.cols), axis(spec.rows));
        let (x_breaks, y_breaks) = (x_spec.breaks(), y_spec.breaks());
        let (x_roles, y_roles) = (x_spec.roles(&x_breaks), y_spec.roles(&y_breaks));
        let mut levels = Vec::with_capacity(x_roles.len() * y_roles.len());
        for y_role in &y_roles {
            for x_role in &x_roles {
                levels.push(match (y_role, x_role) {
                    (Role::Beyond, _) | (_, Role::Beyond) => BACKGROUND,
                    (Role::Tag(row, Some(j)), Role::Tag(col, Some(i))) => {
                        let bitmap = &bitmaps[*row * spec.cols as usize + *col];
                        if bitmap.cells[j * bitmap.size + i] {
                            BLACK
                        } else {
                            WHITE
                        }
                    }
                    _ => WHITE,
                });
            }
        }
        Self {
            rows: spec.rows,
            cols: spec.cols,
            pitch: spec.pitch,
            x_axis: Axis::new(&x_breaks),
            y_axis: Axis::new(&y_breaks),
            levels,
            corners,
        }
    }

    /// The board-frame corners of every texture cell and of the board: the
    /// only points where a pixel can be partly covered without any of its
    /// corners seeing it.
    pub fn corners(&self) -> &[(f64, f64)] {
        &self.corners
    }

    /// Half the board's width and height (m): it spans [−x, x] × [−y, y].
    pub fn half_extent(&self) -> (f64, f64) {
        (
            0.5 * self.cols as f64 * self.pitch,
            0.5 * self.rows as f64 * self.pitch,
        )
    }

    /// Grey level at board point (x, y) (m): the level of the rectangle of
    /// x and y intervals that holds it. Without a branch on the point:
    /// samples that straddle cell edges (the supersampled ones) would
    /// mispredict one branch in two.
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        self.level(self.region(x, y))
    }

    /// The rectangle of x and y intervals that holds board point (x, y):
    /// the texture is constant on it (NaN: a region beyond the board).
    #[inline]
    pub fn region(&self, x: f64, y: f64) -> Region {
        Region {
            x: self.x_axis.interval(x),
            y: self.y_axis.interval(y),
        }
    }

    /// The grey level of `region`.
    #[inline]
    pub fn level(&self, region: Region) -> f32 {
        self.levels[region.y * self.x_axis.intervals() + region.x]
    }

    /// The one grey level of every point of a convex set whose vertices
    /// lie in `regions`, if the regions show it has one: the set lies in
    /// the rectangle of intervals they span, which may be of one level
    /// (checked up to `MAX_SPAN` = 8 intervals a side), or all vertices lie
    /// beyond the same edge of the board (a half-plane).
    pub fn common_level(&self, regions: &[Region]) -> Option<f32> {
        let first = *regions.first()?;
        let (mut lo, mut hi) = (first, first);
        for r in regions {
            (lo.x, lo.y) = (lo.x.min(r.x), lo.y.min(r.y));
            (hi.x, hi.y) = (hi.x.max(r.x), hi.y.max(r.y));
        }
        let (last_x, last_y) = (self.x_axis.intervals() - 1, self.y_axis.intervals() - 1);
        if hi.x == 0 || lo.x == last_x || hi.y == 0 || lo.y == last_y {
            return Some(BACKGROUND);
        }
        if hi.x - lo.x >= MAX_SPAN || hi.y - lo.y >= MAX_SPAN {
            return None;
        }
        let level = self.level(lo);
        let uniform =
            (lo.y..=hi.y).all(|y| (lo.x..=hi.x).all(|x| self.level(Region { x, y }) == level));
        uniform.then_some(level)
    }
}

/// The most intervals a side [`BoardTexture::common_level`] checks.
const MAX_SPAN: usize = 8;

/// A rectangle of the board on which the texture is constant: an x
/// interval by a y interval ([`BoardTexture::region`]). Intervals 0 and the
/// last of each axis lie beyond the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    x: usize,
    y: usize,
}

/// One axis of the board: `tags` pitch squares of side `pitch` centred on 0,
/// each holding a bitmap of `size` cells of side `cell`, centred.
struct AxisSpec {
    tags: u32,
    pitch: f64,
    cell: f64,
    size: usize,
}

/// What an interval of an axis is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    /// Beyond the board.
    Beyond,
    /// In pitch square `.0`, in bitmap cell `.1` (`None`: the margin
    /// around the bitmap).
    Tag(usize, Option<usize>),
}

impl AxisSpec {
    /// The sorted positions where the role can change: the pitch squares'
    /// edges and the bitmap cells' edges inside them, breaks closer than a
    /// millionth of the board merged (a narrower interval is not drawn).
    fn breaks(&self) -> Vec<f64> {
        let half_board = 0.5 * self.tags as f64 * self.pitch;
        let mut breaks = Vec::new();
        for t in 0..=self.tags {
            breaks.push(-half_board + t as f64 * self.pitch);
        }
        for t in 0..self.tags {
            let lo = -half_board + t as f64 * self.pitch;
            let first = lo + 0.5 * self.pitch - 0.5 * self.size as f64 * self.cell;
            for k in 0..=self.size {
                let edge = first + k as f64 * self.cell;
                if edge > lo && edge < lo + self.pitch {
                    breaks.push(edge);
                }
            }
        }
        breaks.sort_by(f64::total_cmp);
        let merge = 1e-6 * 2.0 * half_board;
        breaks.dedup_by(|b, a| *b - *a < merge);
        breaks
    }

    /// The role of each interval of `breaks` ([`AxisSpec::breaks`]), the
    /// two unbounded ones included, from its midpoint by the texture's
    /// definition.
    fn roles(&self, breaks: &[f64]) -> Vec<Role> {
        let mut roles = vec![Role::Beyond];
        for pair in breaks.windows(2) {
            roles.push(self.role(0.5 * (pair[0] + pair[1])));
        }
        roles.push(Role::Beyond);
        roles
    }

    /// The role of position `v` (m) on the axis.
    fn role(&self, v: f64) -> Role {
        let g = v / self.pitch + 0.5 * self.tags as f64;
        if !(g >= 0.0 && g < self.tags as f64) {
            return Role::Beyond;
        }
        let t = g.floor();
        let i = (g - t - 0.5) * (self.pitch / self.cell) + 0.5 * self.size as f64;
        let cell = (i >= 0.0 && i < self.size as f64).then_some(i as usize);
        Role::Tag(t as usize, cell)
    }
}

/// The intervals of an axis cut at sorted breaks b₀ < … < bₙ₋₁: interval 0
/// is (−∞, b₀), interval k is [bₖ₋₁, bₖ), interval n is [bₙ₋₁, ∞). Found
/// without search: the axis is cut into buckets no wider than half the
/// narrowest interval, so a bucket holds at most one break; each bucket
/// knows the interval of its start and its break (∞ if none).
#[derive(Debug, Clone)]
struct Axis {
    origin: f64,
    per_bucket: f64,
    buckets: Vec<Bucket>,
    /// The last bucket's index, as a float (the clamp of every lookup).
    last: f64,
    breaks: usize,
}

/// One bucket of an [`Axis`]: one load finds both.
#[derive(Debug, Clone, Copy)]
struct Bucket {
    /// The break inside the bucket, or ∞.
    split: f64,
    /// The interval at the bucket's start.
    first: u32,
}

impl Axis {
    fn new(breaks: &[f64]) -> Self {
        let (lo, hi) = (breaks[0], breaks[breaks.len() - 1]);
        let narrowest = breaks
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let per_bucket = if narrowest.is_finite() {
            2.0 / narrowest
        } else {
            1.0
        };
        // Buckets 0..=last; the same bucket() as lookups use, so a break
        // and the values beside it land in the same bucket whatever the
        // rounding.
        let last = ((hi - lo) * per_bucket).floor() as usize;
        let bucket = |v: f64| clamped_floor((v - lo) * per_bucket, last as f64);
        let empty = Bucket {
            split: f64::INFINITY,
            first: 0,
        };
        let mut buckets = vec![empty; last + 1];
        for (k, &b) in breaks.iter().enumerate() {
            buckets[bucket(b)].split = b;
            for later in &mut buckets[bucket(b) + 1..] {
                later.first = k as u32 + 1;
            }
        }
        Self {
            origin: lo,
            per_bucket,
            buckets,
            last: last as f64,
            breaks: breaks.len(),
        }
    }

    /// How many intervals: one more than breaks.
    #[inline(always)]
    fn intervals(&self) -> usize {
        self.breaks + 1
    }

    /// The interval holding `v` (NaN: interval 0, beyond the board).
    #[inline(always)]
    fn interval(&self, v: f64) -> usize {
        let bucket = self.buckets[clamped_floor((v - self.origin) * self.per_bucket, self.last)];
        bucket.first as usize + (v >= bucket.split) as usize
    }
}

/// ⌊v⌋ clamped into [0, max] (max a whole number), NaN to 0: `max` and
/// `min` clamp first, so the conversion is one instruction instead of
/// Rust's saturating `as` (a dozen, and this runs twice a ray).
#[inline(always)]
fn clamped_floor(v: f64, max: f64) -> usize {
    let clamped = v.max(0.0).min(max);
    // SAFETY: `clamped` is finite, in [0, max] and max < 2³¹ (a bucket
    // count), so it is representable as i32.
    unsafe { clamped.to_int_unchecked::<i32>() as usize }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture() -> BoardTexture {
        BoardTexture::new(&crate::testing::paper_board())
    }

    /// The board's bitmaps, in board order.
    fn bitmaps() -> Vec<Bitmap> {
        let board = crate::testing::paper_board();
        board
            .tag_ids()
            .map(|id| bitmap(board.spec().family, id))
            .collect()
    }

    #[test]
    fn tag36h11_bitmaps_have_a_white_border_around_a_black_ring() {
        let bitmaps = bitmaps();
        assert_eq!(bitmaps.len(), 9);
        for b in &bitmaps {
            assert_eq!(b.size, 10);
            for k in 0..10 {
                // Outer ring white, next ring black.
                assert!(
                    !b.cells[k] && !b.cells[90 + k] && !b.cells[k * 10] && !b.cells[k * 10 + 9]
                );
                if (1..9).contains(&k) {
                    assert!(
                        b.cells[10 + k]
                            && b.cells[80 + k]
                            && b.cells[k * 10 + 1]
                            && b.cells[k * 10 + 8]
                    );
                }
            }
        }
        // Different ids, different codes.
        assert_ne!(bitmaps[0].cells, bitmaps[1].cells);
    }

    /// The texture by its definition, with a branch per case.
    fn plain_sample(t: &BoardTexture, bitmaps: &[Bitmap], x: f64, y: f64) -> f32 {
        let spec = crate::testing::paper_board().spec().clone();
        let cells_per_pitch = spec.pitch / (spec.tag_size / width_at_border(spec.family) as f64);
        let gx = x / t.pitch + 0.5 * t.cols as f64;
        let gy = y / t.pitch + 0.5 * t.rows as f64;
        if !(gx >= 0.0 && gy >= 0.0 && gx < t.cols as f64 && gy < t.rows as f64) {
            return BACKGROUND;
        }
        let (col, row) = (gx.floor(), gy.floor());
        let bitmap = &bitmaps[row as usize * t.cols as usize + col as usize];
        let half = 0.5 * bitmap.size as f64;
        let i = (gx - col - 0.5) * cells_per_pitch + half;
        let j = (gy - row - 0.5) * cells_per_pitch + half;
        if i < 0.0 || j < 0.0 || i >= bitmap.size as f64 || j >= bitmap.size as f64 {
            WHITE
        } else if bitmap.cells[j as usize * bitmap.size + i as usize] {
            BLACK
        } else {
            WHITE
        }
    }

    #[test]
    fn axis_intervals_equal_a_search_of_the_breaks() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        // Uneven breaks, one gap 1000 times narrower than another.
        let breaks = [-0.3, -0.2999, -0.1, 0.0, 0.05, 0.2, 0.2005, 0.31];
        let axis = Axis::new(&breaks);
        assert_eq!(axis.intervals(), breaks.len() + 1);
        let search = |v: f64| breaks.iter().filter(|&&b| v >= b).count();
        for _ in 0..100_000 {
            let v = rng.random_range(-0.4..0.4);
            assert_eq!(axis.interval(v), search(v), "at {v}");
        }
        for &b in &breaks {
            for v in [b, b.next_down(), b.next_up()] {
                assert_eq!(axis.interval(v), search(v), "at {v}");
            }
        }
        assert_eq!(axis.interval(f64::NAN), 0);
        assert_eq!(axis.interval(f64::INFINITY), breaks.len());
        assert_eq!(axis.interval(f64::NEG_INFINITY), 0);
    }

    #[test]
    fn a_common_level_holds_on_the_whole_convex_set() {
        use rand::{Rng, SeedableRng};
        let t = texture();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut uniform, mut beyond, mut merged) = (0, 0, 0);
        for _ in 0..20_000 {
            // A random small quadrilateral (convex: a jittered square).
            let (cx, cy) = (rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            let side = rng.random_range(0.001..0.2);
            let vertices: Vec<(f64, f64)> = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
                .iter()
                .map(|(a, b)| (cx + side * a, cy + side * b))
                .collect();
            let regions: Vec<Region> = vertices.iter().map(|&(x, y)| t.region(x, y)).collect();
            let Some(level) = t.common_level(&regions) else {
                continue;
            };
            uniform += 1;
            if regions.iter().any(|r| *r != regions[0]) {
                if level == BACKGROUND {
                    beyond += 1;
                } else {
                    merged += 1;
                }
            }
            // Every point inside has it.
            for _ in 0..20 {
                let (a, b) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
                let (x, y) = (cx + side * a, cy + side * b);
                assert_eq!(
                    t.sample(x, y),
                    level,
                    "({x}, {y}) in the square at ({cx}, {cy})"
                );
            }
        }
        assert!(
            uniform > 2_000 && beyond > 200 && merged > 200,
            "{uniform} uniform, {beyond} beyond, {merged} across regions of one level"
        );
        // A square across a cell edge has none.
        let regions = [t.region(0.055, 0.0), t.region(0.065, 0.0)];
        assert_eq!(t.common_level(&regions), None);
    }

    #[test]
    fn branchless_sample_equals_the_plain_definition() {
        use rand::{Rng, SeedableRng};
        let (t, bitmaps) = (texture(), bitmaps());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut seen = [0usize; 3];
        for _ in 0..200_000 {
            let (x, y) = (rng.random_range(-0.45..0.45), rng.random_range(-0.45..0.45));
            let v = t.sample(x, y);
            assert_eq!(v, plain_sample(&t, &bitmaps, x, y), "at ({x}, {y})");
            seen[[BLACK, WHITE, BACKGROUND]
                .iter()
                .position(|&c| c == v)
                .unwrap()] += 1;
        }
        // Every case is exercised, often.
        assert!(seen.iter().all(|&n| n > 10_000), "{seen:?}");
        for (x, y) in [(f64::NAN, 0.0), (0.0, f64::INFINITY), (-1e300, 1e300)] {
            assert_eq!(t.sample(x, y), BACKGROUND);
        }
        // A lattice puts many points on edges, where the two may round
        // either way: they differ only within 1e-12 m of an edge.
        let mut on_edges = 0;
        for r in 0..1000 {
            for c in 0..1000 {
                let (x, y) = (c as f64 * 8e-4 - 0.4, r as f64 * 8e-4 - 0.4);
                if t.sample(x, y) != plain_sample(&t, &bitmaps, x, y) {
                    on_edges += 1;
                    let steps = [-1e-12, 0.0, 1e-12];
                    let near = steps.iter().any(|dx| {
                        steps
                            .iter()
                            .any(|dy| plain_sample(&t, &bitmaps, x + dx, y + dy) == t.sample(x, y))
                    });
                    assert!(near, "({x}, {y}) is no edge");
                }
            }
        }
        assert!(on_edges < 5_000, "{on_edges} of 10⁶ lattice points differ");
    }

    #[test]
    fn samples_black_square_white_margin_and_background() {
        let t = texture();
        // Just inside the black square of tag 4 (centre at the origin): 0.06 m.
        assert_eq!(t.sample(0.059, 0.0), BLACK);
        assert_eq!(t.sample(0.0, -0.059), BLACK);
        // The white ring of the bitmap and the board margin.
        assert_eq!(t.sample(0.061, 0.0), WHITE);
        assert_eq!(t.sample(0.12, 0.0), WHITE);
        // Beyond the board (±0.375 m).
        assert_eq!(t.sample(0.376, 0.0), BACKGROUND);
        assert_eq!(t.sample(0.0, -0.38), BACKGROUND);
        assert_eq!(t.sample(f64::NAN, 0.0), BACKGROUND);
    }
}
