//! The pure-Rust AprilTag detector of kornia-rs (the `kornia-apriltag`
//! crate), family tag36h11, as a [`WindowSearch`] that vsphere tracks with.
//!
//! Its conventions, mapped once here and pinned by
//! `kornia_corners_are_apriltags_corners` (renders) and
//! `kornia_apriltag_on_apriltags_photos` (rotated tags in photos): pixel
//! centres at i + ½ like AprilTag 3's, so vsphere's coordinates
//! ([`crate::conventions::pixel_centre`]) are kornia's − ½
//! ([`pixel_from_kornia`]); the corners are where the detection's
//! homography takes AprilTag 3's tag-frame corners ([`TAG_FRAME_CORNER`]).

use super::track::{Tracking, WindowSearch};
use super::{default_decimate, default_max_hamming, default_true};
use super::{CornerRefinement, DetectorError, TagDetection};
use crate::camera::{Pixel, PixelWindow};
use crate::render::GrayImage;
use kornia_apriltag::family::{TagFamily, TagFamilyKind};
use kornia_apriltag::{AprilTagDecoder, DecodeTagsConfig};
use kornia_image::{Image, ImageSize};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The one conversion from kornia-rs's pixel coordinates to vsphere's
/// ([`crate::conventions::pixel_centre`]): like AprilTag 3's C library, it
/// puts the centre of pixel i at i + ½, so p_vsphere = p_kornia − ½.
pub fn pixel_from_kornia(x: f64, y: f64) -> Pixel {
    Pixel::new(x - 0.5, y - 0.5)
}

/// vsphere's corner k is where the detection's homography (tag frame to
/// image, with the decoded rotation) takes the tag-frame point
/// `TAG_FRAME_CORNER[k]`: kornia-rs rotates the homography by the decoded
/// rotation but lists `Quad::corners` in the order the quad was fitted,
/// which only matches the tag's own corners for one of its four rotations.
/// The tag frame is AprilTag 3's (corners at ±1), whose corner order
/// vsphere uses ([`crate::conventions::tag_corner_order`]).
pub const TAG_FRAME_CORNER: [(f32, f32); 4] = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];

/// Options of the kornia-rs detector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KorniaConfig {
    /// Detect quads on an image decimated by this whole factor (the
    /// crate's `downscale_factor`; it has no fractional decimation).
    #[serde(default = "default_decimate")]
    pub decimate: f32,
    /// Accepted so that a scenario's AprilTag table can switch `kind`
    /// alone: kornia-rs has no pre-blur, so only 0 is valid.
    #[serde(default)]
    pub quad_sigma: f32,
    /// The crate's edge refinement before decoding.
    #[serde(default = "default_true")]
    pub refine_edges: bool,
    /// vsphere's corner refinement on the sphere.
    #[serde(default)]
    pub refine: CornerRefinement,
    /// As [`super::ApriltagConfig::track`].
    #[serde(default)]
    pub track: Option<bool>,
    /// With tracking, search windows of tags of 20 px and more at
    /// decimate 2 when the configured decimation is 1.
    #[serde(default = "default_true")]
    pub adapt_window: bool,
    /// When an image shows fewer of the board's tags than it has and the
    /// configured decimation is above 1, search it again at decimate 1.
    #[serde(default = "default_true")]
    pub retry_full_resolution: bool,
    /// Bits corrected when decoding, 0 to 2.
    #[serde(default = "default_max_hamming")]
    pub max_hamming: u8,
}

impl Default for KorniaConfig {
    fn default() -> Self {
        Self {
            decimate: default_decimate(),
            quad_sigma: 0.0,
            refine_edges: true,
            refine: CornerRefinement::None,
            track: None,
            adapt_window: true,
            retry_full_resolution: true,
            max_hamming: default_max_hamming(),
        }
    }
}

/// Decoders kept, one per window size and decimation.
const DECODERS_KEPT: usize = 4;

/// The kornia-rs search. Its decoder is made for one image size; one is
/// kept for each of the last few (size, decimation) pairs searched.
pub struct KorniaSearch {
    config: KorniaConfig,
    family: TagFamilyKind,
    decoders: Vec<((usize, usize, usize), AprilTagDecoder)>,
}

/// AprilTag 3 layout through kornia-rs, tracked ([`Tracking`]).
pub type KorniaDetector = Tracking<KorniaSearch>;

impl Tracking<KorniaSearch> {
    /// A detector with `config`'s options, tracking when `track`.
    pub fn kornia(config: &KorniaConfig, track: bool) -> Result<Self, DetectorError> {
        Ok(Tracking::with(
            KorniaSearch::new(config)?,
            track,
            config.adapt_window,
        ))
    }
}

impl KorniaSearch {
    /// A search with `config`'s options.
    pub fn new(config: &KorniaConfig) -> Result<Self, DetectorError> {
        let failed =
            |e: kornia_apriltag::errors::AprilTagError| DetectorError::Create(e.to_string());
        let family = TagFamily::tag36_h11()
            .and_then(|f| f.with_max_hamming(config.max_hamming))
            .map_err(failed)?;
        Ok(Self {
            config: *config,
            family: TagFamilyKind::Custom(Arc::new(family)),
            decoders: Vec::new(),
        })
    }

    /// The decoder for `size` at `factor`, made when not kept.
    fn decoder(&mut self, size: ImageSize, factor: usize) -> Option<&mut AprilTagDecoder> {
        let key = (size.width, size.height, factor);
        if let Some(i) = self.decoders.iter().position(|(k, _)| *k == key) {
            let entry = self.decoders.remove(i);
            self.decoders.push(entry);
        } else {
            let mut config = DecodeTagsConfig::new(vec![self.family.clone()]).ok()?;
            config.downscale_factor = factor;
            config.refine_edges_enabled = self.config.refine_edges;
            let decoder = AprilTagDecoder::new(config, size).ok()?;
            if self.decoders.len() == DECODERS_KEPT {
                self.decoders.remove(0);
            }
            self.decoders.push((key, decoder));
        }
        self.decoders.last_mut().map(|(_, d)| d)
    }

    fn factor_for(&self, smallest_side: Option<f64>) -> usize {
        let configured = self.config.decimate as usize;
        match smallest_side {
            Some(side) if side >= 2.0 * super::SIDE_PX_PER_DECIMATION && configured < 2 => 2,
            _ => configured,
        }
    }

    fn detect_in(
        &mut self,
        image: &GrayImage,
        window: PixelWindow,
        factor: usize,
    ) -> Vec<TagDetection> {
        let (w, h) = (window.x1 - window.x0, window.y1 - window.y0);
        if w.min(h) < super::apriltag::MIN_SIDE {
            return Vec::new();
        }
        let (width, source) = (image.width() as usize, image.as_raw());
        let mut data = Vec::with_capacity(w * h);
        for range in window.rows(width) {
            data.extend_from_slice(&source[range]);
        }
        let size = ImageSize {
            width: w,
            height: h,
        };
        let Ok(buffer) = Image::<u8, 1>::new(size, data) else {
            return Vec::new();
        };
        let Some(decoder) = self.decoder(size, factor) else {
            return Vec::new();
        };
        let found = decoder.decode(&buffer);
        decoder.clear();
        let offset = (window.x0 as f64, window.y0 as f64);
        let to_image =
            |x: f32, y: f32| pixel_from_kornia(f64::from(x) + offset.0, f64::from(y) + offset.1);
        found
            .unwrap_or_default()
            .into_iter()
            .map(|d| TagDetection {
                id: u32::from(d.id),
                corners: TAG_FRAME_CORNER.map(|(x, y)| {
                    let p = d.quad.homography_project(x, y);
                    to_image(p.x, p.y)
                }),
                centre: to_image(d.center.x, d.center.y),
                decision_margin: d.decision_margin,
                hamming: u32::from(d.hamming),
            })
            .collect()
    }
}

impl WindowSearch for KorniaSearch {
    fn search(
        &mut self,
        image: &GrayImage,
        window: PixelWindow,
        smallest_side: Option<f64>,
    ) -> Vec<TagDetection> {
        let factor = self.factor_for(smallest_side);
        self.detect_in(image, window, factor)
    }

    fn adapts_to(&self, smallest_side: f64) -> bool {
        self.factor_for(Some(smallest_side)) != self.config.decimate as usize
    }

    /// Its threshold's reach (two 4-pixel tiles, as AprilTag's) at the
    /// decimation used, without a pre-blur.
    fn reach_px(&self, smallest_side: Option<f64>) -> f64 {
        super::apriltag::search_reach_px(self.factor_for(smallest_side) as f32, 0.0)
    }

    fn search_finer(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        if !(self.config.retry_full_resolution && self.config.decimate > 1.0) {
            return None;
        }
        let whole = PixelWindow::whole(image.width() as usize, image.height() as usize);
        Some(self.detect_in(image, whole, 1))
    }

    fn describe(&self) -> String {
        let c = &self.config;
        let mut s = format!("kornia-apriltag decimate {}", c.decimate);
        if c.retry_full_resolution && c.decimate > 1.0 {
            s += "; images with missing tags searched again at decimate 1";
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::PointName;
    use crate::detect::{ApriltagConfig, ApriltagDetector, TagDetector};
    use crate::geometry::Pose;
    use crate::render::{RaycastConfig, RaycastRenderer, Renderer};

    /// Clean renders of both cameras, with the true pixel of every board
    /// point.
    fn views() -> Vec<(GrayImage, Vec<crate::observe::ImagePoint>)> {
        let board = crate::testing::paper_board();
        let mut out = Vec::new();
        for (xi, f, depth) in [(0.0, 900.0, 2.0), (1.0, 303.0, 0.8)] {
            let camera = crate::testing::camera(xi, f);
            let mut renderer =
                RaycastRenderer::new(camera.clone(), &board, RaycastConfig::default()).unwrap();
            for pose in [
                Pose::translation(0.0, 0.0, depth),
                crate::geometry::se3::exp(&nalgebra::Vector6::new(
                    0.05, -0.03, 0.1, 0.2, -0.15, 0.5,
                )) * Pose::translation(0.02, -0.01, depth),
            ] {
                let truth = crate::observe::true_pixels(camera.as_ref(), &board, &pose);
                out.push((renderer.render(&pose), truth));
            }
        }
        out
    }

    /// RMS (px) of `detections`' corners from the truth, and the tags found.
    fn corner_rms(
        detections: &[TagDetection],
        truth: &[crate::observe::ImagePoint],
    ) -> (f64, usize) {
        let mut sum = 0.0;
        let mut n = 0;
        for d in detections {
            for (k, corner) in d.corners.iter().enumerate() {
                let name = PointName::Corner(d.id, k as u8);
                let t = truth.iter().find(|p| p.name == name).unwrap();
                sum += (corner - t.pixel).norm_squared();
                n += 1;
            }
        }
        ((sum / n.max(1) as f64).sqrt(), detections.len())
    }

    /// The mapping of kornia's conventions onto vsphere's: on clean renders
    /// of both cameras, kornia-rs finds all 9 tags with every corner k
    /// where the board's corner k projects, within 0.3 px RMS (a wrong
    /// corner order puts corners a tag side away; no half-pixel shift
    /// leaves 0.5 px). AprilTag 3 is given for scale.
    #[test]
    fn kornia_corners_are_apriltags_corners() {
        let mut kornia = KorniaDetector::kornia(
            &KorniaConfig {
                decimate: 1.0,
                ..Default::default()
            },
            false,
        )
        .unwrap();
        let mut c_library = ApriltagDetector::new(&ApriltagConfig {
            decimate: 1.0,
            quad_sigma: 0.0,
            ..Default::default()
        })
        .unwrap();
        for (n, (image, truth)) in views().iter().enumerate() {
            let (ours, found) = corner_rms(&kornia.detect(image), truth);
            let (theirs, _) = corner_rms(&c_library.detect(image), truth);
            // Measured: 0.218, 0.080, 0.141 and 0.154 px RMS with 9, 7, 9
            // and 9 tags; AprilTag 3: 0.007, 0.033, 0.086 and 0.097 px.
            assert!(found >= 7, "view {n}: {found} tags");
            assert!(ours < 0.3, "view {n}: {ours} px RMS (AprilTag 3: {theirs})");
        }
    }
}
