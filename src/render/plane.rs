//! A window of a row-major f32 image: the unit the realistic effects work
//! on, so that a frame can be made for part of the image only.

use crate::camera::PixelWindow as Window;

/// The values of `window` of a `width` × `height` image, row-major within
/// the window.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    /// Where it lies in the image.
    pub window: Window,
    /// The image's width.
    pub width: usize,
    /// The image's height.
    pub height: usize,
    /// window.width() × window.height() values.
    pub data: Vec<f32>,
}

impl Plane {
    /// `window` of a `width` × `height` image, filled with `value`.
    pub fn filled(window: Window, width: usize, height: usize, value: f32) -> Self {
        Self {
            window,
            width,
            height,
            data: vec![value; window.area()],
        }
    }

    /// `window` of the whole row-major image `image`.
    pub fn crop(image: &[f32], width: usize, height: usize, window: Window) -> Self {
        let mut data = Vec::with_capacity(window.area());
        for range in window.rows(width) {
            data.extend_from_slice(&image[range]);
        }
        Self {
            window,
            width,
            height,
            data,
        }
    }

    /// Row `y` of the image (in the window's rows), the window's columns.
    #[inline]
    pub fn row(&self, y: usize) -> &[f32] {
        let w = self.window.width();
        &self.data[(y - self.window.y0) * w..][..w]
    }

    /// Row `y`, mutable.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> &mut [f32] {
        let w = self.window.width();
        &mut self.data[(y - self.window.y0) * w..][..w]
    }

    /// [`Plane::cropped`], without a copy when `window` is its own.
    pub fn into_cropped(self, window: Window) -> Self {
        if window == self.window {
            self
        } else {
            self.cropped(window)
        }
    }

    /// The part of it in `window` (which it must hold).
    pub fn cropped(&self, window: Window) -> Self {
        let mut data = Vec::with_capacity(window.area());
        for y in window.y0..window.y1 {
            let row = self.row(y);
            data.extend_from_slice(&row[window.x0 - self.window.x0..window.x1 - self.window.x0]);
        }
        Self {
            window,
            width: self.width,
            height: self.height,
            data,
        }
    }

    /// `(first, row)` for each of its rows: the image's row-major index of
    /// the row's first pixel, and the row.
    pub fn rows_mut(&mut self) -> impl Iterator<Item = (usize, &mut [f32])> + '_ {
        let (window, width) = (self.window, self.width);
        let w = window.width().max(1);
        self.data
            .chunks_mut(w)
            .enumerate()
            .map(move |(i, row)| ((window.y0 + i) * width + window.x0, row))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plane_addresses_image_pixels() {
        let (w, h) = (7, 5);
        let image: Vec<f32> = (0..w * h).map(|i| i as f32).collect();
        let window = Window {
            x0: 2,
            y0: 1,
            x1: 5,
            y1: 4,
        };
        let plane = Plane::crop(&image, w, h, window);
        assert_eq!(plane.data.len(), 9);
        // Image pixels (2, 1) and (4, 3).
        assert_eq!(plane.row(1)[0], 9.0);
        assert_eq!(plane.row(3)[2], 25.0);
        assert_eq!(plane.row(2), &[16.0, 17.0, 18.0]);
        let inner = Window {
            x0: 3,
            y0: 2,
            x1: 5,
            y1: 3,
        };
        assert_eq!(plane.cropped(inner).data, vec![17.0, 18.0]);
        let mut plane = plane;
        let firsts: Vec<usize> = plane.rows_mut().map(|(first, _)| first).collect();
        assert_eq!(firsts, vec![9, 16, 23]);
    }
}
