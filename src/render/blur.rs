//! Gaussian blur and depth-dependent defocus of f32 images, over a window.
//!
//! Each output pixel is the same sum of the same products in the same
//! order whatever the window asked for, so the window of a blurred frame is,
//! bit for bit, that window of the whole frame blurred
//! (`a_window_blurs_as_the_whole_image`): a closed loop can render only the
//! part of a realistic frame its detector searches. Borders reflect as
//! OpenCV's `BORDER_REFLECT` (…cba|abc…|cba…), and a kernel has OpenCV's
//! size for f32 images ([`GaussianKernel::new`]): OpenCV's `GaussianBlur`
//! is the test oracle (`blur_matches_opencv`).

use super::plane::Plane;
use crate::camera::PixelWindow as Window;

/// The taps of a normalised, sampled Gaussian.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianKernel {
    taps: Vec<f32>,
}

impl GaussianKernel {
    /// The kernel of standard deviation `sigma` (px, > 0): taps
    /// exp(−x² / 2σ²) for x = −r..=r, divided by their sum (in f64, then
    /// rounded to f32), with OpenCV's size for f32 images, 2r + 1 = the odd
    /// number at or above round(8σ + 1).
    pub fn new(sigma: f64) -> Self {
        let taps = ((8.0 * sigma + 1.0).round().max(1.0) as usize) | 1;
        let radius = taps / 2;
        let scale = -0.5 / (sigma * sigma);
        let raw: Vec<f64> = (0..=2 * radius)
            .map(|i| {
                let x = i as f64 - radius as f64;
                (scale * x * x).exp()
            })
            .collect();
        let sum: f64 = raw.iter().sum();
        Self {
            taps: raw.iter().map(|t| (t / sum) as f32).collect(),
        }
    }

    /// r: the kernel spans 2r + 1 pixels.
    pub fn radius(&self) -> usize {
        self.taps.len() / 2
    }
}

/// The index `p` of a row or column reflected into 0..n (…cba|abc…|cba…).
#[inline]
fn reflect(mut p: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    loop {
        if p < 0 {
            p = -p - 1;
        } else if p >= n {
            p = 2 * n - p - 1;
        } else {
            return p as usize;
        }
    }
}

/// `out` of `source`'s image blurred by `kernel`. `source` must hold `out`
/// grown by the kernel's radius (within the image).
pub fn blur(source: &Plane, kernel: &GaussianKernel, out: Window) -> Plane {
    let (width, height) = (source.width, source.height);
    let r = kernel.radius();
    if out.is_empty() {
        return Plane::filled(Window::EMPTY, width, height, 0.0);
    }
    // The rows the vertical pass reads, reflected.
    let reads =
        |y: usize| (0..=2 * r).map(move |k| reflect(y as isize + k as isize - r as isize, height));
    let (first, last) = (out.y0..out.y1)
        .flat_map(reads)
        .fold((usize::MAX, 0), |(lo, hi), y| (lo.min(y), hi.max(y)));
    // Horizontal pass over those rows and `out`'s columns.
    let across = Window {
        x0: out.x0,
        y0: first,
        x1: out.x1,
        y1: last + 1,
    };
    let mut horizontal = Plane::filled(across, width, height, 0.0);
    let w = out.width();
    // Columns c whose taps all fall inside the image read a contiguous run.
    let inner_from = out.x0.max(r).min(out.x1);
    let inner_to = out.x1.min(width.saturating_sub(r)).max(inner_from);
    for y in across.y0..across.y1 {
        let src = source.row(y);
        let base = source.window.x0;
        let line = horizontal.row_mut(y);
        let (a, b) = (inner_from - out.x0, inner_to - out.x0);
        for (k, &t) in kernel.taps.iter().enumerate() {
            let edge = |i: usize| {
                let c = (out.x0 + i) as isize + k as isize - r as isize;
                src[reflect(c, width) - base]
            };
            for i in (0..a).chain(b..w) {
                line[i] += t * edge(i);
            }
            // The same product and sum as at the edges, in a contiguous run.
            if b > a {
                let run = &src[inner_from + k - r - base..][..b - a];
                for (value, &s) in line[a..b].iter_mut().zip(run) {
                    *value += t * s;
                }
            }
        }
    }
    // Vertical pass.
    let mut blurred = Plane::filled(out, width, height, 0.0);
    for y in out.y0..out.y1 {
        let line = blurred.row_mut(y);
        for (k, &t) in kernel.taps.iter().enumerate() {
            let from = reflect(y as isize + k as isize - r as isize, height);
            let src = horizontal.row(from);
            for (value, &s) in line.iter_mut().zip(&src[..w]) {
                *value += t * s;
            }
        }
    }
    blurred
}

/// The spacing of the blur levels of [`defocus`] (px of σ).
pub const DEFOCUS_STEP: f64 = 0.25;

/// The kernel radius (px) that [`defocus`] reads around a pixel of blur
/// `sigma`: that of the level at or above it.
pub fn defocus_radius(sigma: f32) -> usize {
    let level = (f64::from(sigma) / DEFOCUS_STEP).ceil();
    if level <= 0.0 {
        0
    } else {
        GaussianKernel::new(level * DEFOCUS_STEP).radius()
    }
}

/// `out` of `sharp`'s image defocused: pixel i, of blur `sigmas` (σ, px,
/// for every pixel of `out`), takes the image blurred at the two levels
/// σ = j [`DEFOCUS_STEP`] around its σ (level 0: the sharp image),
/// interpolated linearly (each pixel gathers from its neighbours with its
/// own σ). `sharp` must hold `out` grown by the [`defocus_radius`] of the
/// largest σ there.
pub fn defocus(sharp: &Plane, sigmas: &Plane, out: Window) -> Plane {
    let mut result = sharp.cropped(out);
    let largest = sigmas.data.iter().fold(0f32, |m, &s| m.max(s));
    let steps = (f64::from(largest) / DEFOCUS_STEP).ceil() as usize;
    // Level 0, the sharp image, is `result` itself until level 1 is made.
    let mut lower: Option<Plane> = None;
    for j in 0..steps {
        let upper = blur(
            sharp,
            &GaussianKernel::new((j + 1) as f64 * DEFOCUS_STEP),
            out,
        );
        let (from, to) = (
            j as f32 * DEFOCUS_STEP as f32,
            (j + 1) as f32 * DEFOCUS_STEP as f32,
        );
        for (i, value) in result.data.iter_mut().enumerate() {
            let s = sigmas.data[i];
            if s >= from && (s < to || (j + 1 == steps && s <= to)) {
                let below = lower.as_ref().map_or(*value, |l| l.data[i]);
                let t = (s - from) / (to - from);
                *value = below * (1.0 - t) + upper.data[i] * t;
            }
        }
        lower = Some(upper);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_image(w: usize, h: usize) -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let check = if (x as usize / 5 + y as usize / 7) % 2 == 0 {
                    40.0
                } else {
                    210.0
                };
                check + 3.0 * (0.37 * x).sin() * (0.23 * y).cos()
            })
            .collect()
    }

    #[test]
    fn reflection_repeats_the_edge_pixel() {
        let got: Vec<usize> = (-4..9).map(|p| reflect(p, 4)).collect();
        assert_eq!(got, vec![3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]);
        assert_eq!(reflect(-3, 1), 0);
    }

    #[test]
    fn kernels_have_opencvs_size_and_sum_to_one() {
        for (sigma, taps) in [
            (0.25, 3),
            (0.375, 5),
            (0.5, 5),
            (0.6, 7),
            (2.0, 17),
            (8.0, 65),
        ] {
            let k = GaussianKernel::new(sigma);
            assert_eq!(k.taps.len(), taps, "σ = {sigma}");
            let sum: f32 = k.taps.iter().sum();
            assert!((sum - 1.0).abs() < 1e-6, "σ = {sigma}: {sum}");
            assert!(k.taps.windows(2).take(k.radius()).all(|p| p[0] < p[1]));
        }
    }

    /// OpenCV's `GaussianBlur` (BORDER_REFLECT, f32) is the oracle.
    #[test]
    fn blur_matches_opencv() {
        use opencv::prelude::*;
        let (w, h) = (61, 43);
        let image = test_image(w, h);
        for sigma in [0.25, 0.6, 1.5, 4.0, 8.0] {
            let whole = Window::whole(w, h);
            let ours = blur(
                &Plane::crop(&image, w, h, whole),
                &GaussianKernel::new(sigma),
                whole,
            );
            let source = Mat::new_rows_cols_with_data(h as i32, w as i32, &image)
                .unwrap()
                .try_clone()
                .unwrap();
            let mut target = Mat::default();
            opencv::imgproc::gaussian_blur(
                &source,
                &mut target,
                opencv::core::Size::new(0, 0),
                sigma,
                sigma,
                opencv::core::BORDER_REFLECT,
            )
            .unwrap();
            let theirs: Vec<f32> = target.data_typed::<f32>().unwrap().to_vec();
            let worst = crate::testing::max_abs_difference(&ours.data, &theirs).unwrap();
            assert!(worst < 2e-4, "σ = {sigma}: {worst} grey levels from OpenCV");
        }
    }

    /// Any window of a blurred or defocused image is, bit for bit, that
    /// window of the whole image blurred or defocused, at the image's
    /// edges and inside it.
    #[test]
    fn a_window_blurs_as_the_whole_image() {
        let (w, h) = (70, 52);
        let image = test_image(w, h);
        let whole = Window::whole(w, h);
        let sigmas_image: Vec<f32> = (0..w * h)
            .map(|i| ((i % w) as f32 * 0.03).min(1.6))
            .collect();
        let sigmas_whole = Plane::crop(&sigmas_image, w, h, whole);
        let sharp_whole = Plane::crop(&image, w, h, whole);
        let kernel = GaussianKernel::new(1.3);
        let blurred = blur(&sharp_whole, &kernel, whole);
        let defocused = defocus(&sharp_whole, &sigmas_whole, whole);
        for out in [
            Window {
                x0: 0,
                y0: 0,
                x1: 9,
                y1: 5,
            },
            Window {
                x0: 20,
                y0: 17,
                x1: 41,
                y1: 30,
            },
            Window {
                x0: 55,
                y0: 40,
                x1: 70,
                y1: 52,
            },
            Window {
                x0: 3,
                y0: 30,
                x1: 70,
                y1: 31,
            },
        ] {
            let source = Plane::crop(&image, w, h, out.grown(kernel.radius(), w, h));
            assert_eq!(
                blur(&source, &kernel, out).data,
                blurred.cropped(out).data,
                "{out:?}"
            );
            let sigmas = Plane::crop(&sigmas_image, w, h, out);
            let largest = sigmas.data.iter().fold(0f32, |m, &s| m.max(s));
            let source = Plane::crop(&image, w, h, out.grown(defocus_radius(largest), w, h));
            assert_eq!(
                defocus(&source, &sigmas, out).data,
                defocused.cropped(out).data,
                "{out:?}"
            );
        }
    }

    #[test]
    fn a_constant_sigma_defocuses_as_one_blur_and_zero_keeps_the_image() {
        let (w, h) = (64, 48);
        let image = test_image(w, h);
        let whole = Window::whole(w, h);
        let sharp = Plane::crop(&image, w, h, whole);
        let at = |s: f32| defocus(&sharp, &Plane::filled(whole, w, h, s), whole);
        // A level exactly: that blur.
        let blurred = blur(&sharp, &GaussianKernel::new(0.75), whole);
        assert!(crate::testing::max_abs_difference(&at(0.75).data, &blurred.data).unwrap() < 1e-4);
        // Between levels: between their blurs.
        let (b50, between) = (blur(&sharp, &GaussianKernel::new(0.5), whole), at(0.6));
        for i in 0..w * h {
            let (lo, hi) = (
                b50.data[i].min(blurred.data[i]),
                b50.data[i].max(blurred.data[i]),
            );
            assert!(between.data[i] >= lo - 1e-3 && between.data[i] <= hi + 1e-3);
        }
        assert_eq!(at(0.0).data, image);
        assert_eq!(defocus_radius(0.0), 0);
        assert_eq!(defocus_radius(0.6), GaussianKernel::new(0.75).radius());
    }
}
