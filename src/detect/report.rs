//! What `vsphere detect` writes of each tag: a JSON line ([`TagRecord`]) or
//! a CSV row ([`TagRow`]) with the same fields, corners in
//! [`crate::conventions::tag_corner_order`] and vsphere's pixel convention
//! ([`crate::conventions::pixel_centre`]).

use super::TagDetection;
use serde::{Deserialize, Serialize};

/// The family every vsphere detector reads.
pub const FAMILY: &str = "tag36h11";

/// Sort `tags` as `vsphere detect` lists them: by id, then by the first
/// corner (u, then v).
pub fn sort(tags: &mut [TagDetection]) {
    tags.sort_by(|a, b| {
        a.id.cmp(&b.id)
            .then(a.corners[0].x.total_cmp(&b.corners[0].x))
            .then(a.corners[0].y.total_cmp(&b.corners[0].y))
    });
}

/// One tag as a JSON line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TagRecord {
    /// The image it was found in, as given.
    pub image: String,
    /// The tag id.
    pub id: u32,
    /// The tag family.
    pub family: &'static str,
    /// Corners k = 0..3, (u, v) each.
    pub corners: [[f64; 2]; 4],
    /// The tag centre.
    pub centre: [f64; 2],
    /// AprilTag's decision margin.
    pub decision_margin: f32,
    /// Bits corrected.
    pub hamming: u32,
}

impl TagRecord {
    /// The record of `tag`, found in `image`.
    pub fn new(image: &str, tag: &TagDetection) -> Self {
        Self {
            image: image.to_string(),
            id: tag.id,
            family: FAMILY,
            corners: tag.corners.map(|c| [c.x, c.y]),
            centre: [tag.centre.x, tag.centre.y],
            decision_margin: tag.decision_margin,
            hamming: tag.hamming,
        }
    }
}

/// One tag as a CSV row: [`TagRecord`] with the corners and centre as
/// columns `u0, v0, …, u3, v3, centre_u, centre_v`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)] // the fields are TagRecord's
pub struct TagRow {
    pub image: String,
    pub id: u32,
    pub family: String,
    pub u0: f64,
    pub v0: f64,
    pub u1: f64,
    pub v1: f64,
    pub u2: f64,
    pub v2: f64,
    pub u3: f64,
    pub v3: f64,
    pub centre_u: f64,
    pub centre_v: f64,
    pub decision_margin: f32,
    pub hamming: u32,
}

impl From<&TagRecord> for TagRow {
    fn from(r: &TagRecord) -> Self {
        let [[u0, v0], [u1, v1], [u2, v2], [u3, v3]] = r.corners;
        Self {
            image: r.image.clone(),
            id: r.id,
            family: r.family.to_string(),
            u0,
            v0,
            u1,
            v1,
            u2,
            v2,
            u3,
            v3,
            centre_u: r.centre[0],
            centre_v: r.centre[1],
            decision_margin: r.decision_margin,
            hamming: r.hamming,
        }
    }
}
