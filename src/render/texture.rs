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
struct Bitmap {
    size: usize,
    cells: Vec<bool>, // true = black
}

/// The board's texture, sampled at board-frame points (m).
#[derive(Debug, Clone)]
pub struct BoardTexture {
    rows: u32,
    cols: u32,
    pitch: f64,
    /// 1 / pitch (1/m).
    per_pitch: f64,
    /// pitch / cell size.
    cells_per_pitch: f64,
    bitmaps: Vec<Bitmap>,
    corners: Vec<(f64, f64)>,
}

/// The bitmap of tag `id` of `family`, from `apriltag_to_image`.
fn bitmap(family: TagFamily, id: u32) -> Bitmap {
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
fn width_at_border(family: TagFamily) -> u32 {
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
        Self {
            rows: spec.rows,
            cols: spec.cols,
            pitch: spec.pitch,
            per_pitch: 1.0 / spec.pitch,
            cells_per_pitch: spec.pitch / cell,
            bitmaps,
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

    /// Grey level at board point (x, y) (m).
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        // Multiplications by reciprocals: this runs once a ray.
        let gx = x * self.per_pitch + 0.5 * self.cols as f64;
        let gy = y * self.per_pitch + 0.5 * self.rows as f64;
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.cols as f64 && gy < self.rows as f64) {
            return BACKGROUND;
        }
        let (col, row) = (gx as usize, gy as usize);
        // Offset from the tag centre, in cells.
        let dx = (gx - col as f64 - 0.5) * self.cells_per_pitch;
        let dy = (gy - row as f64 - 0.5) * self.cells_per_pitch;
        let bitmap = &self.bitmaps[row * self.cols as usize + col];
        let half = 0.5 * bitmap.size as f64;
        let (i, j) = (dx + half, dy + half);
        if i < 0.0 || j < 0.0 || i >= bitmap.size as f64 || j >= bitmap.size as f64 {
            return WHITE;
        }
        if bitmap.cells[j as usize * bitmap.size + i as usize] {
            BLACK
        } else {
            WHITE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture() -> BoardTexture {
        BoardTexture::new(&crate::testing::paper_board())
    }

    #[test]
    fn tag36h11_bitmaps_have_a_white_border_around_a_black_ring() {
        let t = texture();
        assert_eq!(t.bitmaps.len(), 9);
        for b in &t.bitmaps {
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
        assert_ne!(t.bitmaps[0].cells, t.bitmaps[1].cells);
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
