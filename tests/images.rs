//! Pixels in the loop: the renderer, the detector and its refinement
//! against ground truth, and closed loops on rendered images.

mod common;

use nalgebra::Vector2;
use std::path::PathBuf;
use vsphere::accuracy::{measure, random_poses, AccuracyRun};
use vsphere::board::PointName;
use vsphere::config::Scenario;
use vsphere::detect::CornerRefinement;
use vsphere::observe::true_pixels;
use vsphere::sim::{IterationRecord, Simulation, Stop};

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("datasets/scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&path, &[]).unwrap()
}

/// The scenario's renderer's image from `pose`, and the exact pixel of every
/// visible board point.
fn render_with_truth(
    s: &Scenario,
    pose: &vsphere::geometry::Pose,
) -> (
    image::GrayImage,
    std::collections::BTreeMap<PointName, vsphere::camera::Pixel>,
) {
    let vsphere::observe::ObserverConfig::Images { renderer } = &s.observer else {
        panic!("{} is not an image scenario", s.name)
    };
    let image = renderer
        .build(s.true_camera.clone(), &s.board)
        .unwrap()
        .render(pose);
    let truth = true_pixels(s.true_camera.as_ref(), &s.board, pose)
        .into_iter()
        .map(|p| (p.name, p.pixel))
        .collect();
    (image, truth)
}

fn accuracy(name: &str) -> Vec<AccuracyRun> {
    let s = scenario(name);
    let poses = random_poses(s.true_camera.as_ref(), &s.board, s.desired_depth, 50, 1);
    assert_eq!(poses.len(), 50);
    measure(
        &s.true_camera,
        &s.board,
        &poses,
        &[0.0, 2.0],
        &s.stages.detector,
        &Default::default(),
        &nalgebra::Vector6::zeros(),
        1,
    )
    .unwrap()
}

fn run_of(runs: &[AccuracyRun], sigma: f64, refinement: CornerRefinement) -> &AccuracyRun {
    runs.iter()
        .find(|r| r.noise_sigma == sigma && r.refinement == refinement)
        .unwrap()
}

/// Noise-free corners of `s` at `poses`: the refined ones' largest error
/// below the raw ones', and their RMS below `rms_share` of the raw RMS.
fn refinement_beats_raw(
    s: &Scenario,
    poses: &[vsphere::geometry::Pose],
    rms_share: f64,
    what: &str,
) {
    let runs = measure(
        &s.true_camera,
        &s.board,
        poses,
        &[0.0],
        &s.stages.detector,
        &Default::default(),
        &nalgebra::Vector6::zeros(),
        1,
    )
    .unwrap();
    let raw = run_of(&runs, 0.0, CornerRefinement::None);
    let refined = run_of(&runs, 0.0, CornerRefinement::GreatCircle);
    assert_eq!(raw.errors.len(), refined.errors.len(), "{what}");
    let (r, q) = (raw.rms(false).unwrap(), refined.rms(false).unwrap());
    assert!(q < rms_share * r, "{what}: refined RMS {q} vs raw {r}");
    assert!(
        refined.max() < raw.max(),
        "{what}: refined max {} vs raw {}",
        refined.max(),
        raw.max()
    );
}

#[test]
fn apriltag_pixel_convention_is_converted_once() {
    // Raw AprilTag corners, converted by pixel_from_apriltag, are centred on
    // the truth; without the conversion they would sit at +½ px in u and v.
    let s = scenario("exp1-images-ideal");
    let pose = s.desired_from_start.inverse() * s.desired_from_board();
    let (image, truth) = render_with_truth(&s, &pose);
    let detections = s.stages.detector.build().unwrap().detect(&image);
    let mut mean = Vector2::zeros();
    let mut n = 0.0;
    for d in &detections {
        for (k, c) in d.corners.iter().enumerate() {
            mean += c - truth[&PointName::Corner(d.id, k as u8)];
            n += 1.0;
        }
    }
    assert_eq!(n, 36.0);
    mean /= n;
    assert!(mean.norm() < 0.05, "mean corner offset {mean}");
}

#[test]
fn perspective_corners_meet_the_accuracy_targets() {
    let runs = accuracy("exp1-images-ideal");
    let refined = |sigma| run_of(&runs, sigma, CornerRefinement::GreatCircle);
    let raw = |sigma| run_of(&runs, sigma, CornerRefinement::None);
    // Targets of issue #3 (best corner option): ≤ 0.05 px noise-free, ≤ 0.1 px at σ = 2.
    assert!(
        refined(0.0).rms(false).unwrap() <= 0.05,
        "{:?}",
        refined(0.0).rms(false)
    );
    assert!(
        refined(2.0).rms(false).unwrap() <= 0.1,
        "{:?}",
        refined(2.0).rms(false)
    );
    // The refinement must beat the raw corners it starts from.
    assert!(refined(0.0).rms(false) < raw(0.0).rms(false));
    assert_eq!(refined(0.0).missed, 0);
}

#[test]
fn catadioptric_refinement_meets_the_accuracy_targets() {
    let runs = accuracy("exp2-images-ideal");
    for sigma in [0.0, 2.0] {
        let refined = run_of(&runs, sigma, CornerRefinement::GreatCircle);
        let raw = run_of(&runs, sigma, CornerRefinement::None);
        assert!(
            refined.rms(false).unwrap() <= 0.15,
            "σ = {sigma}: {:?}",
            refined.rms(false)
        );
        // At least 2× lower than the raw corners where tags span > 30 px.
        let (r, q) = (raw.rms(true).unwrap(), refined.rms(true).unwrap());
        assert!(
            r >= 2.0 * q,
            "σ = {sigma}: raw {r} vs refined {q} on large tags"
        );
    }
}

fn run(s: &Scenario) -> (Stop, Vec<IterationRecord>) {
    let mut sim = Simulation::new(s).unwrap();
    let mut trace = Vec::new();
    let stop = sim
        .run(|r| {
            let mut r = r.clone();
            r.observation.frame = None;
            trace.push(r);
            Ok::<(), ()>(())
        })
        .unwrap();
    (stop, trace)
}

#[test]
fn ideal_images_converge_close_to_the_geometry_loop() {
    let images = scenario("exp1-images-ideal");
    let (stop, trace) = run(&images);
    assert_eq!(stop, Stop::Converged);
    let last = trace.last().unwrap();
    assert!(
        last.t_err_m < 1e-3 && last.r_err_deg < 0.02,
        "{} m, {} deg",
        last.t_err_m,
        last.r_err_deg
    );
    assert!(trace.iter().all(|r| r.observation.hidden == 0));
    // The same scenario observed by projection: the velocities differ only
    // by what the detector's corner errors cause.
    let geometry = scenario("exp1-ideal");
    let (_, reference) = run(&geometry);
    assert!(trace.len() >= 100 && reference.len() >= 100);
    let worst = trace
        .iter()
        .zip(&reference)
        .take(100)
        .map(|(a, b)| (a.report.law.velocity - b.report.law.velocity).norm())
        .fold(0.0, vsphere::finite::max_or_nan);
    assert!(
        worst < 5e-3,
        "largest velocity difference over 100 iterations: {worst}"
    );
}

#[test]
fn catadioptric_images_loop_converges() {
    let (stop, trace) = run(&scenario("exp2-images-ideal"));
    assert_eq!(stop, Stop::Converged, "{stop:?}");
    let last = trace.last().unwrap();
    assert!(
        last.t_err_m < 2e-3 && last.r_err_deg < 0.1,
        "{} m, {} deg",
        last.t_err_m,
        last.r_err_deg
    );
}

#[test]
fn save_frames_writes_images_and_ground_truth_and_loss_keeps_them() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario_path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios/exp2-images-ideal.toml");
    // At decimate 2, without the search again at full resolution, AprilTag
    // finds no tag at exp2's start: the run stops at iteration 0 with the
    // desired frame kept.
    let out = common::run(
        common::command(tmp.path())
            .args(["simulate", scenario_path.to_str().unwrap(), "--out"])
            .arg(tmp.path().join("lost"))
            .args(["--save-frames", "--set", "stages.detector.decimate=2"])
            .args(["--set", "stages.detector.retry_full_resolution=false"]),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("target lost at iteration 0 (0 tags"), "{err}");
    assert!(tmp.path().join("lost/frames/desired.png").exists());
    assert!(tmp.path().join("lost/summary.json").exists());

    let out = common::run(
        common::command(tmp.path())
            .args(["simulate", scenario_path.to_str().unwrap(), "--out"])
            .arg(tmp.path().join("ok"))
            .args(["--save-frames", "--set", "sim.max_iterations=3"]),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for stem in ["desired", "000000", "000001", "000002"] {
        let png = image::open(tmp.path().join(format!("ok/frames/{stem}.png"))).unwrap();
        assert_eq!((png.width(), png.height()), (1304, 1022));
        let truth: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(tmp.path().join(format!("ok/frames/{stem}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(truth["truth"].as_object().unwrap().len(), 45, "{stem}");
        assert!(truth["detected"]["t4k0"].is_array(), "{stem}");
    }
}

#[test]
fn render_command_writes_the_image_and_its_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario_path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios/exp1-images-paper.toml");
    for pose in ["start", "desired", "iter:2"] {
        let out = common::run(
            common::command(tmp.path())
                .args([
                    "render",
                    scenario_path.to_str().unwrap(),
                    "--pose",
                    pose,
                    "--out",
                ])
                .arg(tmp.path().join("view.png")),
        );
        assert!(
            out.status.success(),
            "{pose}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let truth: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(tmp.path().join("view.json")).unwrap())
                .unwrap();
        let expected_iteration = match pose {
            "start" => serde_json::json!(0),
            "desired" => serde_json::Value::Null,
            _ => serde_json::json!(2),
        };
        assert_eq!(truth["iteration"], expected_iteration);
    }
    let out = common::run(common::command(tmp.path()).args([
        "render",
        scenario_path.to_str().unwrap(),
        "--pose",
        "middle",
        "--out",
        "x.png",
    ]));
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn renderer_and_truth_agree_on_where_the_tags_are() {
    // The black square's centre pixel is dark and the pixel just outside a
    // corner (along the diagonal, away from the tag) is white.
    let s = scenario("exp2-images-ideal");
    let pose = s.desired_from_board();
    let (image, truth) = render_with_truth(&s, &pose);
    for id in 0..9 {
        let corner = truth[&PointName::Corner(id, 0)];
        let centre = truth[&PointName::Centre(id)];
        let outside = corner + (corner - centre) * 0.25;
        let inside = corner + (centre - corner) * 0.08;
        let at = |p: &vsphere::camera::Pixel| {
            image.get_pixel(p.x.round() as u32, p.y.round() as u32).0[0]
        };
        assert!(at(&outside) > 200, "tag {id} outside {}", at(&outside));
        assert!(at(&inside) < 60, "tag {id} inside {}", at(&inside));
    }
}

#[test]
fn exp3_catadioptric_start_is_too_small_to_detect() {
    // A finding, not a wish: at exp3's catadioptric start (2.6 m to the
    // side, ξ = 1, f = 303) each tag spans about 6 px, under one pixel per
    // bit, and no tag is found. The geometry loop runs; the image loop stops.
    let s = scenario("exp3-cata-images-ideal");
    let mut sim = Simulation::new(&s).unwrap();
    let stop = sim.run(|_| Ok::<(), ()>(())).unwrap();
    match stop {
        Stop::TargetLost { iteration, message } => {
            assert_eq!(iteration, 0);
            assert!(message.contains("(0 tags"), "{message}");
        }
        other => panic!("expected the target to be lost, got {other:?}"),
    }
}

/// Regression: with tags that nearly fill the pitch (tag 0.225 m, pitch
/// 0.25 m) the great-circle refinement made corners worse than AprilTag's
/// (raw 0.238 px RMS, 1.14 max; refined 0.397, 2.76): its edge profiles
/// reached past the white gap into the next tag or beyond the board. They
/// now stop where the white ends.
#[test]
fn refinement_beats_raw_corners_when_tags_nearly_fill_the_pitch() {
    let dir = tempfile::tempdir().unwrap();
    let calib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("calib/paper-catadioptric.toml");
    let text = format!(
        "[board]\nfamily = \"tag36h11\"\nrows = 3\ncols = 3\nfirst_id = 0\ntag_size = 0.225\npitch = 0.25\n\
         [camera]\ncalib = \"{}\"\n[poses]\ndesired_depth = 0.8\n\
         desired_in_start = {{ t = [0.0, 0.3, 0.0], theta_u_deg = [0.0, 20.0, 30.0] }}\n\
         [observer]\nkind = \"images\"\n[observer.renderer]\nkind = \"raycast\"\n\
         [stages.detector]\nkind = \"apriltag\"\ndecimate = 1.0\nrefine = \"great-circle\"\n",
        calib.display()
    );
    let path = dir.path().join("full-pitch.toml");
    std::fs::write(&path, text).unwrap();
    let s = Scenario::load(&path, &[]).unwrap();
    let poses = random_poses(s.true_camera.as_ref(), &s.board, s.desired_depth, 30, 1);
    assert_eq!(poses.len(), 30);
    refinement_beats_raw(&s, &poses, 0.6, "full pitch");
}

/// Refinement never makes the largest corner error worse than AprilTag's,
/// through every camera model: noise-free, 30 random poses of each model's
/// shipped image scenario.
#[test]
fn refined_corners_are_never_worse_than_raw_at_their_worst_for_any_model() {
    for name in [
        "exp1-images-ideal",
        "exp2-images-ideal",
        "catadioptric-radtan-images-ideal",
        "wide-pinhole-radtan-images-ideal",
        "fisheye-kb4-images-ideal",
        "fisheye-ds-images-ideal",
        "fisheye-eucm-images-ideal",
    ] {
        let s = scenario(name);
        let poses = random_poses(s.true_camera.as_ref(), &s.board, s.desired_depth, 30, 1);
        assert_eq!(poses.len(), 30, "{name}");
        refinement_beats_raw(&s, &poses, 1.0, name);
    }
}

/// Regression: on calibration views that reach the double-sphere image's
/// rim, where tags are a few pixels deep, the edge profiles reached past the
/// black ring (its width was taken from the side's own length) and sides
/// missed their great circles by 1–2 px: refined corners were up to 2.3 px
/// off where AprilTag's were at most 1.7. The ring width now comes from the
/// adjacent sides, and a side off its circle keeps its corners as detected.
#[test]
fn refinement_is_no_worse_than_raw_at_the_rim_of_a_fisheye() {
    let s = scenario("fisheye-ds-images-ideal");
    let poses = vsphere::calibrate::calibration_poses(s.true_camera.as_ref(), &s.board, 100, 1);
    assert_eq!(poses.len(), 100);
    refinement_beats_raw(&s, &poses, 0.35, "double-sphere rim");
}
