//! The conventions of vsphere, each written once. Code that depends on one
//! cites it by path, e.g. "see [`crate::conventions::frames`]".
//!
//! The paper (Hadj-Abdelkader, Mezouar, Martinet) leaves several of these
//! open; where the printed equations depend on them (eq. 14), the choice made
//! here is stated and a finite-difference test proves the code right.

/// # Frames and the direction of every transform
///
/// * A pose is named `dst_from_src`: it maps coordinates of a point expressed
///   in frame `src` to the same point expressed in frame `dst`,
///   `p_dst = dst_from_src * p_src`. Composition reads left to right:
///   `a_from_b * b_from_c = a_from_c`. In ViSP's notation `dst_from_src` is
///   `dstMsrc`.
/// * Frames: `board` (the planar target), `desired` (the desired camera
///   pose, c* in the paper), `current` (the camera at the current iteration,
///   c), `start` (the camera at iteration 0).
///   `desired_from_current` is c*Mc; `current_from_desired` is cMc*.
/// * Camera frames are the unit-sphere (mirror) frame F_m of the paper,
///   §II-A: x to the right of the image, y down, z along the optical axis,
///   origin at the sphere centre (the single effective viewpoint).
/// * The board frame has its origin at the board centre, x along the rows
///   (to the right as seen by the desired camera), y down the columns, z
///   away from the camera, so the board plane is z = 0 and, at the desired
///   pose, `desired_from_board` is a pure translation (0, 0, d*).
/// * The velocity screw τ = (v, ω) is the camera's own velocity, expressed in
///   the current camera frame, translation first (the block order of eq. 15).
///   Held constant over a period dt (ViSP's simulator does the same), it
///   moves the camera by `previous_from_next = exp(τ dt)` (SE(3) exponential,
///   [`crate::geometry::se3::exp`]); a static point then moves in the camera
///   frame as Ṗ = −v − ω × P.
/// * The homography maps the desired view to the current one,
///   S ∝ H S*, with H = cRc* + (ctc* / d*) n*ᵀ, where n* is the board normal
///   in the desired frame, pointing away from the camera (n*ᵀ P* = d* > 0 for
///   every board point P*).
pub mod frames {}

/// # Pixel-centre convention
///
/// Integer pixel coordinates (u, v) are the *centres* of pixels: the pixel
/// in column i and row j of an image covers [i − ½, i + ½] × [j − ½, j + ½],
/// and the image of size W × H covers [−½, W − ½] × [−½, H − ½]. u grows to
/// the right, v grows down. This is OpenCV's convention; the principal point
/// (u0, v0) of K is given in it, so a calibration file written by OpenCV or
/// Kalibr is used as it is. Any library with another convention is converted
/// in exactly one place, next to the call into it.
pub mod pixel_centre {}

/// # Order of a tag's corners
///
/// The corners of a tag are numbered k = 0..3 in the AprilTag 3 library's
/// order (`apriltag_detection_t::p`): for an upright tag, seen in an image
/// with y down, bottom-left, bottom-right, top-right, top-left
/// (counter-clockwise on screen). In the board frame
/// ([`frames`]), with h half the black square's side and (cx, cy) the tag
/// centre, the corners are
///
/// ```text
/// k0 = (cx − h, cy + h)   k1 = (cx + h, cy + h)
/// k2 = (cx + h, cy − h)   k3 = (cx − h, cy − h)
/// ```
///
/// Point names are `c{id}` for a tag centre and `t{id}k{k}` for its corners.
pub mod tag_corner_order {}

/// # Sign convention of θu
///
/// θu is the rotation vector (axis u times angle θ ∈ [0, π]) of
/// `desired_from_current` rotation, c*Rc = (cRc*)ᵀ, with
/// [`crate::geometry::so3::log`]. With τ = (v, ω) as in [`frames`] the
/// current frame rotates as d(c*Rc)/dt = c*Rc \[ω\]×, and differentiating the
/// logarithm gives
///
/// ```text
/// d(θu)/dt = L_ω ω,
/// L_ω = I + (θ/2) [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²
/// ```
///
/// The paper's eq. (14) prints −θ/2: that sign belongs to θu taken from
/// cRc* (equivalently, to ω expressed the other way round). Both signs give
/// L_ω θu = θu, so the law with L̂_ω⁻¹ = I (the paper's default) is the same
/// either way; the full inverse is not. The finite-difference test
/// `theta_u_interaction_matches_finite_difference` proves the sign used here.
pub mod theta_u_sign {}

/// # Environment maps
///
/// An environment map ([`crate::render::scene::SceneConfig::EnvironmentMap`])
/// is an equirectangular panorama fixed to the board frame ([`frames`]),
/// seen at infinity. A direction d = (x, y, z) in the board frame has
///
/// ```text
/// longitude = atan2(x, z)          ∈ (−π, π], 0 looking through the board
/// latitude  = atan2(−y, √(x² + z²)) ∈ [−π/2, π/2], up (−y) positive
/// u = (longitude / 2π + ½) W − ½   v = (½ − latitude / π) H − ½
/// ```
///
/// in the map's pixel coordinates (centres at integers, [`pixel_centre`]):
/// the direction through the board is the map's centre, up is its top row,
/// +x (right as the desired camera sees it) a quarter of the width to the
/// right of the centre, and the left and right edges meet behind the
/// camera. This is the usual layout of panoramas (a 360° photo taken
/// facing the board, horizon level, loads as it is). Samples are bilinear,
/// wrapping in longitude.
pub mod environment_map {}
