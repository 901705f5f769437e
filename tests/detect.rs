//! `vsphere detect` on AprilTag's own test photos (three NASA Swarmathon
//! JPEGs with AprilTag 3.4.5's reference detections, tests/data/apriltag/),
//! and its output formats and errors.
//!
//! The reference was printed by AprilTag's test harness, which decodes the
//! JPEGs with AprilTag's own baseline decoder (pjpeg, its luma channel).
//! Fed that decoder's pixels, vsphere's detector must print the reference
//! to its last digit; fed the pixels vsphere's reader decodes (zune-jpeg,
//! whose IDCT rounds differently), the same tags in the same order, with
//! the corners within a measured tolerance.

mod common;

use std::path::{Path, PathBuf};
use vsphere::detect::{ApriltagDetector, DetectorConfig, TagDetection, TagDetector};
use vsphere::render::GrayImage;

const PHOTOS: [&str; 3] = [
    "33369213973_9d9bb4cc96_c",
    "34085369442_304b6bafd9_c",
    "34139872896_defdb2f8d9_c",
];

fn data() -> PathBuf {
    common::root().join("tests/data/apriltag")
}

/// One reference line: `id, (u v), (u v), (u v), (u v)`, AprilTag's pixels.
fn reference(stem: &str) -> Vec<(u32, [[f64; 2]; 4])> {
    let text = std::fs::read_to_string(data().join(format!("{stem}.txt"))).expect("reference");
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let numbers: Vec<f64> = line
                .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
                .filter(|s| !s.is_empty())
                .map(|s| s.parse().expect("a number"))
                .collect();
            assert_eq!(numbers.len(), 9, "{stem}: {line}");
            let corner = |k: usize| [numbers[1 + 2 * k], numbers[2 + 2 * k]];
            (
                numbers[0] as u32,
                [corner(0), corner(1), corner(2), corner(3)],
            )
        })
        .collect()
}

/// AprilTag's pixels of a vsphere detection ([`vsphere::detect::pixel_from_apriltag`]
/// inverted: + ½).
fn apriltag_corners(d: &TagDetection) -> [[f64; 2]; 4] {
    d.corners.map(|c| [c.x + 0.5, c.y + 0.5])
}

/// The harness's order: by id, then by the corners, compared to 0.1 px.
fn harness_order(a: &(u32, [[f64; 2]; 4]), b: &(u32, [[f64; 2]; 4])) -> std::cmp::Ordering {
    a.0.cmp(&b.0).then_with(|| {
        for k in 0..4 {
            for c in 0..2 {
                let d = a.1[k][c] - b.1[k][c];
                if d.abs() > 1e-1 {
                    return d.total_cmp(&0.0);
                }
            }
        }
        std::cmp::Ordering::Equal
    })
}

fn test_options() -> DetectorConfig {
    vsphere::config::load_stages(&data().join("test-options.toml"))
        .expect("test-options.toml")
        .detector
}

/// The largest corner difference (px) between `found` (in AprilTag's
/// pixels) and the reference, which must have the same ids in the same
/// order.
fn worst_difference(stem: &str, mut found: Vec<(u32, [[f64; 2]; 4])>) -> f64 {
    let expected = reference(stem);
    found.sort_by(harness_order);
    let ids = |v: &[(u32, [[f64; 2]; 4])]| v.iter().map(|d| d.0).collect::<Vec<_>>();
    assert_eq!(ids(&found), ids(&expected), "{stem}: ids");
    let mut worst = 0.0_f64;
    for ((_, ours), (_, theirs)) in found.iter().zip(&expected) {
        for k in 0..4 {
            for c in 0..2 {
                let d = (ours[k][c] - theirs[k][c]).abs();
                assert!(d.is_finite(), "{stem}: a non-finite corner");
                worst = worst.max(d);
            }
        }
    }
    worst
}

mod pjpeg {
    //! AprilTag's own JPEG decoder, in the static library vsphere links
    //! (common/pjpeg.c), declared here for this test alone.
    use std::ffi::{c_char, c_int, c_void, CString};

    #[repr(C)]
    struct ImageU8 {
        width: i32,
        height: i32,
        stride: i32,
        buf: *mut u8,
    }

    extern "C" {
        fn pjpeg_create_from_file(
            path: *const c_char,
            flags: u32,
            error: *mut c_int,
        ) -> *mut c_void;
        fn pjpeg_to_u8_baseline(pj: *mut c_void) -> *mut ImageU8;
        fn pjpeg_destroy(pj: *mut c_void);
        fn image_u8_destroy(im: *mut ImageU8);
    }

    /// The luma channel of the JPEG at `path`, as AprilTag's harness reads it.
    pub fn read(path: &std::path::Path) -> super::GrayImage {
        let c_path = CString::new(path.to_string_lossy().as_bytes()).expect("a path without NUL");
        let mut error = 0;
        // SAFETY: a NUL-terminated path and a valid error pointer; the
        // results are checked for null, read within width × height at
        // their stride, and freed once.
        unsafe {
            let pj = pjpeg_create_from_file(c_path.as_ptr(), 0, &mut error);
            assert!(!pj.is_null() && error == 0, "pjpeg: error {error}");
            let im = pjpeg_to_u8_baseline(pj);
            assert!(!im.is_null());
            let (w, h, stride) = (
                (*im).width as usize,
                (*im).height as usize,
                (*im).stride as usize,
            );
            let mut pixels = Vec::with_capacity(w * h);
            for row in 0..h {
                pixels
                    .extend_from_slice(std::slice::from_raw_parts((*im).buf.add(row * stride), w));
            }
            image_u8_destroy(im);
            pjpeg_destroy(pj);
            super::GrayImage::from_raw(w as u32, h as u32, pixels).expect("w × h pixels")
        }
    }
}

/// vsphere's AprilTag-rounding decoder ([`vsphere::jpeg`]) gives
/// AprilTag's own decoder's pixels, every one, on the three photos.
#[test]
fn the_apriltag_rounding_decoder_gives_apriltags_pixels() {
    for stem in PHOTOS {
        let path = data().join(format!("{stem}.jpg"));
        let theirs = pjpeg::read(&path);
        let ours = vsphere::jpeg::decode_luma(&std::fs::read(&path).expect("the photo"))
            .expect("a baseline JPEG");
        assert_eq!(ours.dimensions(), theirs.dimensions(), "{stem}");
        let differ = ours
            .pixels()
            .zip(theirs.pixels())
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(differ, 0, "{stem}: {differ} pixels differ");
        // zune-jpeg, for scale: the difference the decoder makes.
        let zune = vsphere::sequence::read_grey(&path).expect("the photo");
        let off = zune
            .pixels()
            .zip(theirs.pixels())
            .filter(|(a, b)| a != b)
            .count();
        eprintln!("{stem}: zune-jpeg differs from AprilTag's decoder in {off} pixels");
    }
}

#[test]
fn on_apriltags_own_pixels_the_detector_prints_the_reference_to_its_last_digit() {
    let DetectorConfig::Apriltag(options) = test_options() else {
        panic!("test-options.toml names the AprilTag detector");
    };
    for stem in PHOTOS {
        let image = pjpeg::read(&data().join(format!("{stem}.jpg")));
        let mut detector = ApriltagDetector::new(&options).expect("a detector");
        let found: Vec<_> = detector
            .detect(&image)
            .iter()
            .map(|d| (d.id, apriltag_corners(d)))
            .collect();
        let worst = worst_difference(stem, found);
        // Printed with 4 decimals: equal to within half the last digit.
        assert!(worst <= 0.5e-4 + 1e-9, "{stem}: off by {worst:.2e} px");
    }
}

/// kornia-rs on the same photos with the same options (full resolution,
/// no edge refinement, 2 bits), against AprilTag 3.4.5's reference: the
/// tags it finds, and how far its corners are from the reference's
/// (kornia's corner order and pixel convention mapped, as
/// `kornia_corners_are_apriltags_corners` pins).
#[test]
fn kornia_apriltag_on_apriltags_photos() {
    let DetectorConfig::Apriltag(c) = test_options() else {
        panic!("test-options.toml names the AprilTag detector");
    };
    let config = DetectorConfig::KorniaApriltag(vsphere::detect::KorniaConfig {
        decimate: c.decimate,
        refine_edges: c.refine_edges,
        max_hamming: c.max_hamming,
        retry_full_resolution: false,
        ..Default::default()
    });
    let mut summary = Vec::new();
    for stem in PHOTOS {
        let image = pjpeg::read(&data().join(format!("{stem}.jpg")));
        let mut detector = config.build().expect("a detector");
        let found = detector.detect(&image);
        let expected = reference(stem);
        let mut matched = 0;
        let mut worst = 0.0_f64;
        let mut sum = 0.0;
        for (id, corners) in &expected {
            // The reference may list an id more than once: the nearest.
            let distance = |d: &TagDetection| {
                let ours = apriltag_corners(d);
                (0..4)
                    .map(|k| {
                        ((ours[k][0] - corners[k][0]).powi(2)
                            + (ours[k][1] - corners[k][1]).powi(2))
                        .sqrt()
                    })
                    .fold(0.0, f64::max)
            };
            let Some(best) = found
                .iter()
                .filter(|d| d.id == *id)
                .map(distance)
                .min_by(f64::total_cmp)
            else {
                continue;
            };
            assert!(best.is_finite(), "{stem}: tag {id}");
            if best < 2.0 {
                matched += 1;
                worst = worst.max(best);
                sum += best;
            }
        }
        eprintln!(
            "{stem}: kornia-rs found {} tags, {matched} of the reference's {} within 2 px (worst {worst:.3} px, mean {:.3})",
            found.len(),
            expected.len(),
            sum / matched.max(1) as f64
        );
        summary.push((matched, expected.len(), worst));
    }
    for (stem, (matched, total, worst)) in PHOTOS.iter().zip(&summary) {
        assert!(*matched > 0 && *matched <= *total, "{stem}");
        assert!(*worst < 2.0, "{stem}");
    }
}

fn detect_jsonl(args: &[&str], cwd: &Path) -> Vec<serde_json::Value> {
    let output = common::vsphere(&[&["detect"], args].concat(), cwd);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

/// The corners `detect` prints for `photo` with AprilTag's test options
/// and `decoder`, in AprilTag's pixel convention.
fn command_corners(photo: &Path, decoder: &str, cwd: &Path) -> Vec<(u32, [[f64; 2]; 4])> {
    let options = data().join("test-options.toml");
    let lines = detect_jsonl(
        &[
            photo.to_str().unwrap(),
            "--config",
            options.to_str().unwrap(),
            "--jpeg-decoder",
            decoder,
        ],
        cwd,
    );
    lines
        .iter()
        .map(|l| {
            assert_eq!(l["family"], "tag36h11");
            assert_eq!(l["image"], photo.to_str().unwrap());
            // The documented shift: AprilTag's pixel centres are at i + ½.
            let c = |k: usize, i: usize| l["corners"][k][i].as_f64().expect("a corner") + 0.5;
            let id = l["id"].as_u64().expect("an id") as u32;
            (
                id,
                [
                    [c(0, 0), c(0, 1)],
                    [c(1, 0), c(1, 1)],
                    [c(2, 0), c(2, 1)],
                    [c(3, 0), c(3, 1)],
                ],
            )
        })
        .collect()
}

#[test]
fn the_command_prints_the_reference_exactly_with_apriltags_rounding() {
    let dir = tempfile::tempdir().expect("a folder");
    for stem in PHOTOS {
        let photo = data().join(format!("{stem}.jpg"));
        let worst = worst_difference(stem, command_corners(&photo, "apriltag", dir.path()));
        // Printed with 4 decimals: equal to within half the last digit.
        assert!(worst <= 0.5e-4 + 1e-9, "{stem}: off by {worst:.2e} px");
    }
}

#[test]
fn the_command_finds_the_reference_tags_with_vspheres_decoder() {
    let dir = tempfile::tempdir().expect("a folder");
    for stem in PHOTOS {
        let photo = data().join(format!("{stem}.jpg"));
        // zune-jpeg's IDCT rounds some pixels one grey level away from
        // AprilTag's decoder: measured 0.072, 0.139 and 0.041 px.
        let worst = worst_difference(stem, command_corners(&photo, "vsphere", dir.path()));
        assert!(worst < 0.15, "{stem}: off by {worst:.3} px");
    }
    // A file that is not a baseline JPEG is refused by name.
    let bad = dir.path().join("not-a.jpg");
    std::fs::write(&bad, b"\xff\xd8 not really").expect("write");
    let output = common::vsphere(
        &[
            "detect",
            bad.to_str().unwrap(),
            "--jpeg-decoder",
            "apriltag",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("not-a.jpg") && stderr.contains("JPEG at byte"),
        "{stderr}"
    );
}

#[test]
fn csv_and_jsonl_hold_the_same_tags_and_drawings_are_written() {
    let dir = tempfile::tempdir().expect("a folder");
    let photo = data().join(format!("{}.jpg", PHOTOS[2]));
    let photo = photo.to_str().unwrap();
    let csv = dir.path().join("tags.csv");
    let draw = dir.path().join("drawn");
    let output = common::vsphere(
        &[
            "detect",
            photo,
            photo,
            "--out",
            csv.to_str().unwrap(),
            "--draw",
            draw.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let rows: Vec<vsphere::detect::report::TagRow> =
        vsphere::rows::read_csv(&csv).expect("tags.csv reads back");
    let lines = detect_jsonl(&[photo], dir.path());
    assert_eq!(rows.len(), 2 * lines.len(), "the photo twice");
    assert!(!lines.is_empty());
    for (row, line) in rows.iter().zip(&lines) {
        assert_eq!(u64::from(row.id), line["id"].as_u64().unwrap());
        assert_eq!(row.u2, line["corners"][2][0].as_f64().unwrap());
        assert_eq!(row.centre_v, line["centre"][1].as_f64().unwrap());
        assert_eq!(row.hamming as u64, line["hamming"].as_u64().unwrap());
    }
    let drawn = image::open(draw.join(format!("{}.png", PHOTOS[2])))
        .expect("the drawing")
        .to_rgb8();
    let original = vsphere::sequence::read_grey(Path::new(photo)).expect("the photo");
    assert_eq!(drawn.dimensions(), original.dimensions());
    // Corner 0 of the first tag is drawn red.
    let (u, v) = (rows[0].u0.round() as u32, rows[0].v0.round() as u32);
    assert_eq!(drawn.get_pixel(u, v).0, [230, 30, 30]);
}

#[test]
fn an_unreadable_image_fails_after_the_others_are_written() {
    let dir = tempfile::tempdir().expect("a folder");
    let broken = dir.path().join("broken.jpg");
    std::fs::write(&broken, b"\xff\xd8\xff not a jpeg").expect("write");
    let photo = data().join(format!("{}.jpg", PHOTOS[2]));
    let out = dir.path().join("tags.jsonl");
    let output = common::vsphere(
        &[
            "detect",
            broken.to_str().unwrap(),
            photo.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("broken.jpg") && stderr.contains("1 of 2 images could not be read"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&out).expect("the rows");
    assert!(text.lines().count() > 0 && text.lines().all(|l| l.contains("34139872896")));
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[detector]\nkind = \"apriltag\"\nmax_hamming = 3\n").expect("write");
    let output = common::vsphere(
        &[
            "detect",
            photo.to_str().unwrap(),
            "--config",
            bad.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("max_hamming"));
}

/// kornia-apriltag's options out of its range are usage errors naming the
/// field; in range, `detect` runs it on a photo.
#[test]
fn kornia_apriltag_options_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let photo = data().join(format!("{}.jpg", PHOTOS[1]));
    for (options, field) in [
        ("decimate = 1.5", "decimate"),
        ("quad_sigma = 0.8", "quad_sigma"),
        ("max_hamming = 3", "max_hamming"),
    ] {
        let config = tmp.path().join("kornia.toml");
        std::fs::write(
            &config,
            format!("[detector]\nkind = \"kornia-apriltag\"\n{options}\n"),
        )
        .unwrap();
        let o = common::vsphere(
            &[
                "detect",
                photo.to_str().unwrap(),
                "--config",
                config.to_str().unwrap(),
            ],
            tmp.path(),
        );
        assert_eq!(o.status.code(), Some(2), "{options}");
        let message = String::from_utf8_lossy(&o.stderr);
        assert!(message.contains(field), "{options}: {message}");
    }
    let config = tmp.path().join("kornia.toml");
    std::fs::write(
        &config,
        "[detector]\nkind = \"kornia-apriltag\"\ndecimate = 1.0\n",
    )
    .unwrap();
    let lines = detect_jsonl(
        &[
            photo.to_str().unwrap(),
            "--config",
            config.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(lines.len() >= 10, "{} tags", lines.len());
}
