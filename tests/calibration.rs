//! `vsphere calibrate` and `vsphere check-calibration`, driven as a user
//! would, on the committed calibration shots and scenarios.

mod common;

use common::{assert_no_non_finite, root, vsphere};
use std::path::Path;
use vsphere::config::load_calibration;

/// The unified-model parameters of the calibration file at `path`.
fn unified(path: &std::path::Path) -> vsphere::camera::UnifiedParams {
    match load_calibration(path).unwrap().config() {
        vsphere::camera::CameraConfig::Unified(p) => p,
        other => panic!("{}: not a unified camera: {other:?}", path.display()),
    }
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Copy the committed shots of `camera` into `dir`, with one corrupt frame.
fn shots_with_a_corrupt_frame(camera: &str, dir: &Path) {
    let source = root().join("datasets/calibration").join(camera);
    for entry in std::fs::read_dir(source).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dir.join(path.file_name().unwrap())).unwrap();
    }
    std::fs::write(dir.join("view-05b.png"), b"not a PNG at all").unwrap();
}

fn calibrate(
    images: &Path,
    model: &str,
    scenario: &str,
    out: &Path,
    extra: &[&str],
) -> std::process::Output {
    let config = root().join("datasets/scenarios").join(scenario);
    let board = root().join("datasets/boards/paper-3x3.toml");
    let mut args = vec![
        "calibrate",
        "--images",
        images.to_str().unwrap(),
        "--board",
        board.to_str().unwrap(),
        "--model",
        model,
        "--out",
        out.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    vsphere(&args, &root())
}

#[test]
fn committed_shots_calibrate_within_the_targets_despite_a_corrupt_frame() {
    for (camera, model, scenario, truth, focal, xi_bound) in [
        (
            "perspective",
            "pinhole",
            "exp1-images-ideal.toml",
            "calib/paper-perspective.toml",
            0.002,
            0.0,
        ),
        (
            "catadioptric",
            "unified",
            "exp2-images-ideal.toml",
            "calib/paper-catadioptric.toml",
            0.003,
            0.01,
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let images = dir.path().join("shots");
        std::fs::create_dir(&images).unwrap();
        shots_with_a_corrupt_frame(camera, &images);
        let out = dir.path().join("cal.yaml");
        let report = dir.path().join("report.json");
        let run = calibrate(
            &images,
            model,
            scenario,
            &out,
            &["--format", "kalibr", "--report", report.to_str().unwrap()],
        );
        let stdout = text(&run.stdout);
        assert!(
            run.status.success(),
            "{camera}: {stdout}{}",
            text(&run.stderr)
        );
        assert!(stdout.contains("12 of 13 views used"), "{stdout}");
        assert!(
            stdout.contains("view-05b.png") && stdout.contains("skipped: cannot decode"),
            "{stdout}"
        );
        // The Kalibr file is found by content and loads as the calibration.
        let got = unified(&out);
        let want = unified(&root().join(truth));
        assert!(
            (got.fu - want.fu).abs() / want.fu < focal,
            "{camera}: {got:?}"
        );
        assert!(
            (got.fv - want.fv).abs() / want.fv < focal,
            "{camera}: {got:?}"
        );
        assert!(
            (got.u0 - want.u0).abs() < 1.0 && (got.v0 - want.v0).abs() < 1.0,
            "{got:?}"
        );
        assert!((got.xi - want.xi).abs() <= xi_bound, "{camera}: {got:?}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        assert_eq!(json["vsphere"]["views"].as_array().unwrap().len(), 12);
        assert_eq!(json["skipped"][0]["name"], "view-05b.png");
        let sd = json["vsphere"]["std_dev"]["fu"].as_f64().unwrap();
        assert!(sd > 0.0 && sd < 1.0, "σ(fu) = {sd}");
        // OpenCV ran on the same corners and agrees.
        let theirs = json["opencv"]["camera"]["fu"].as_f64().unwrap();
        assert!(
            (theirs - got.fu).abs() < 0.05,
            "OpenCV fu {theirs} vs {}",
            got.fu
        );
    }
}

#[test]
fn the_opencv_solver_writes_opencvs_result() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.toml");
    let images = root().join("datasets/calibration/catadioptric");
    let report = dir.path().join("report.json");
    let run = calibrate(
        &images,
        "unified",
        "exp2-images-ideal.toml",
        &out,
        &["--solver", "opencv", "--report", report.to_str().unwrap()],
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let got = unified(&out);
    assert!(
        (got.xi - 1.0).abs() < 0.01 && (got.fu - 303.0).abs() < 1.0,
        "{got:?}"
    );
    // The file holds OpenCV's estimate, to the last digit, and not ours:
    // the two solvers differ from the 7th significant digit on.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let estimate = |solver: &str, key: &str| json[solver]["camera"][key].as_f64().unwrap();
    // (serde_json reads floats to within an ulp, not exactly.)
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-14 * b.abs().max(1.0);
    let written = [got.fu, got.fv, got.u0, got.v0, got.xi];
    for (key, value) in ["fu", "fv", "u0", "v0", "xi"].iter().zip(written) {
        let theirs = estimate("opencv", key);
        assert!(same(value, theirs), "{key}: {value} vs {theirs}");
    }
    let apart = ["fu", "fv", "u0", "v0", "xi"]
        .iter()
        .filter(|key| !same(estimate("opencv", key), estimate("vsphere", key)))
        .count();
    assert!(apart >= 3, "the two solvers agree exactly: {json}");

    // Without --solver the file holds ours.
    let ours = dir.path().join("ours.toml");
    let run = calibrate(&images, "unified", "exp2-images-ideal.toml", &ours, &[]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let p = unified(&ours);
    for (key, value) in ["fu", "fv", "u0", "v0", "xi"]
        .iter()
        .zip([p.fu, p.fv, p.u0, p.v0, p.xi])
    {
        let ours = estimate("vsphere", key);
        assert!(same(value, ours), "{key}: {value} vs {ours}");
    }
}

#[test]
fn unusable_calibration_inputs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = dir.path().join("cal.toml");
    let run = calibrate(&empty, "unified", "exp1-images-ideal.toml", &out, &[]);
    assert_eq!(run.status.code(), Some(2), "{}", text(&run.stderr));
    assert!(
        text(&run.stderr).contains("no frames found"),
        "{}",
        text(&run.stderr)
    );

    let broken = dir.path().join("broken");
    std::fs::create_dir(&broken).unwrap();
    std::fs::write(broken.join("a.png"), b"").unwrap();
    std::fs::write(broken.join("b.png"), b"text").unwrap();
    let run = calibrate(&broken, "unified", "exp1-images-ideal.toml", &out, &[]);
    assert_eq!(run.status.code(), Some(1));
    let stderr = text(&run.stderr);
    assert!(
        stderr.contains("none of the 2 image(s) could be read"),
        "{stderr}"
    );

    // Two good views are too few: the error says how many and why.
    let two = dir.path().join("two");
    std::fs::create_dir(&two).unwrap();
    for name in ["view-00.png", "view-01.png"] {
        std::fs::copy(
            root().join("datasets/calibration/perspective").join(name),
            two.join(name),
        )
        .unwrap();
    }
    let run = calibrate(&two, "pinhole", "exp1-images-ideal.toml", &out, &[]);
    assert_eq!(run.status.code(), Some(1));
    let stderr = text(&run.stderr);
    assert!(
        stderr.contains("2 usable view(s), but a calibration needs at least 3"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked") && !out.exists());
}

#[test]
fn check_calibration_meets_its_targets_and_servos_with_the_result() {
    // The paper's two cameras, and one scenario per other model. Regression
    // (double sphere): its (f, ξ, α) has a second minimum that the single
    // start found (f 368 against 230); it now runs from every searched
    // shape and keeps the lowest cost.
    for scenario in [
        "exp1-images-ideal.toml",
        "exp2-images-ideal.toml",
        "catadioptric-radtan-images-ideal.toml",
        "wide-pinhole-radtan-images-ideal.toml",
        "fisheye-kb4-images-ideal.toml",
        "fisheye-eucm-images-ideal.toml",
        "fisheye-ds-images-ideal.toml",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let path = root().join("datasets/scenarios").join(scenario);
        let run = vsphere(
            &[
                "check-calibration",
                path.to_str().unwrap(),
                "--views",
                "10",
                "--out",
                dir.path().to_str().unwrap(),
            ],
            &root(),
        );
        let stdout = text(&run.stdout);
        assert!(
            run.status.success(),
            "{scenario}: {stdout}{}",
            text(&run.stderr)
        );
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
                .unwrap();
        assert_eq!(report["passed"], true, "{stdout}");
        assert_eq!(report["servo"]["converged"], true);
        for p in report["parameters"].as_array().unwrap() {
            assert_eq!(p["met"], true, "{p}");
            // No worse than OpenCV on the same corners (to 1e-6 of the
            // value), where OpenCV has the model.
            let ours = p["vsphere_error"].as_f64().unwrap();
            if let Some(theirs) = p["opencv_error"].as_f64() {
                assert!(
                    ours <= theirs + 1e-6 * p["truth"].as_f64().unwrap().abs().max(1.0),
                    "{scenario}: {p}"
                );
            }
        }
        assert_no_non_finite(dir.path());
        let calibrated = load_calibration(&dir.path().join("calibration.toml")).unwrap();
        assert_eq!(
            calibrated.values()[0],
            report["vsphere"]["camera"]["fu"].as_f64().unwrap()
        );
        for file in [
            "report.md",
            "reprojection_residuals.png",
            "reprojection_residuals.svg",
            "servo/errors.png",
            "servo/log.csv",
        ] {
            assert!(
                dir.path().join(file).is_file(),
                "{scenario}: {file} missing"
            );
        }
    }
}

#[test]
fn check_calibration_rejects_bad_options() {
    let dir = tempfile::tempdir().unwrap();
    let path = root().join("datasets/scenarios/exp1-images-ideal.toml");
    for (option, expect) in [("--views=2", "at least 3 views"), ("--noise=-1", "σ ≥ 0")] {
        let run = vsphere(
            &[
                "check-calibration",
                path.to_str().unwrap(),
                option,
                "--out",
                dir.path().to_str().unwrap(),
            ],
            &root(),
        );
        assert_eq!(run.status.code(), Some(2));
        assert!(text(&run.stderr).contains(expect), "{}", text(&run.stderr));
    }
}

/// The corners of `datasets/calibration/corners-wide-pinhole.csv`: the
/// board at 12 calibration poses through `calib/wide-pinhole-radtan.toml`,
/// projected by OpenCV (`cv::projectPoints` with k1, k2, p1, p2, k3), as
/// `view,point,u,v`.
fn opencv_corners_csv() -> String {
    use opencv::core::{Mat, Vec2d, Vec3d};
    use opencv::prelude::*;
    let truth = load_calibration(&root().join("calib/wide-pinhole-radtan.toml")).unwrap();
    let vsphere::camera::CameraConfig::PinholeRadtan(p) = truth.config() else {
        unreachable!()
    };
    let board =
        vsphere::config::load_board(&root().join("datasets/boards/paper-3x3.toml")).unwrap();
    let poses = vsphere::calibrate::calibration_poses(truth.as_ref(), &board, 12, 5);
    assert_eq!(poses.len(), 12);
    let k = Mat::from_slice_2d(&[[p.fu, 0.0, p.u0], [0.0, p.fv, p.v0], [0.0, 0.0, 1.0]]).unwrap();
    let d = Mat::from_slice(&[p.k1, p.k2, p.p1, p.p2, p.k3])
        .unwrap()
        .try_clone()
        .unwrap();
    let object: Vec<Vec3d> = board
        .points()
        .iter()
        .map(|b| Vec3d::from([b.p_board.x, b.p_board.y, b.p_board.z]))
        .collect();
    let object = Mat::from_slice(&object).unwrap().try_clone().unwrap();
    let mut csv = String::from("view,point,u,v\n");
    for (i, pose) in poses.iter().enumerate() {
        let rvec = pose.rotation.scaled_axis();
        let t = pose.translation.vector;
        let rvec = Mat::from_slice(&[rvec.x, rvec.y, rvec.z])
            .unwrap()
            .try_clone()
            .unwrap();
        let tvec = Mat::from_slice(&[t.x, t.y, t.z])
            .unwrap()
            .try_clone()
            .unwrap();
        let mut pixels = Mat::default();
        opencv::calib3d::project_points_def(&object, &rvec, &tvec, &k, &d, &mut pixels).unwrap();
        for (n, b) in board.points().iter().enumerate() {
            let px = pixels.at::<Vec2d>(n as i32).unwrap();
            csv += &format!("shot-{i:02},{},{},{}\n", b.name, px[0], px[1]);
        }
    }
    csv
}

/// `--corners`: corners projected by OpenCV for a wide-angle
/// pinhole-radtan lens calibrate back to it, and a bad row is a usage error
/// that names the file and line. The committed corners file is OpenCV's
/// projection, to 1e-9 px (`REGENERATE=1` rewrites it).
#[test]
fn corners_projected_by_opencv_calibrate_back_to_the_lens() {
    let truth = load_calibration(&root().join("calib/wide-pinhole-radtan.toml")).unwrap();
    let board_path = root().join("datasets/boards/paper-3x3.toml");
    let committed = root().join("datasets/calibration/corners-wide-pinhole.csv");
    let csv = opencv_corners_csv();
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::write(&committed, &csv).unwrap();
    }
    let parse = |text: &str| -> Vec<(String, String, f64, f64)> {
        text.lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                assert_eq!(f.len(), 4, "{l}");
                (
                    f[0].into(),
                    f[1].into(),
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                )
            })
            .collect()
    };
    let (ours, theirs) = (
        parse(&std::fs::read_to_string(&committed).unwrap()),
        parse(&csv),
    );
    assert_eq!(ours.len(), theirs.len());
    assert_eq!(ours.len(), 12 * 45);
    for (a, b) in ours.iter().zip(&theirs) {
        assert!(
            a.0 == b.0 && a.1 == b.1 && (a.2 - b.2).abs() < 1e-9 && (a.3 - b.3).abs() < 1e-9,
            "{a:?} vs {b:?}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let corners = committed;
    let out = dir.path().join("cal.yaml");
    let run = vsphere(
        &[
            "calibrate",
            "--corners",
            corners.to_str().unwrap(),
            "--size",
            "1304x1022",
            "--board",
            board_path.to_str().unwrap(),
            "--model",
            "pinhole-radtan",
            "--format",
            "ros",
            "--out",
            out.to_str().unwrap(),
        ],
        &root(),
    );
    let stdout = text(&run.stdout);
    assert!(run.status.success(), "{stdout}{}", text(&run.stderr));
    assert!(stdout.contains("12 of 12 views used"), "{stdout}");
    let got = load_calibration(&out).unwrap();
    assert_eq!(got.model(), "pinhole-radtan");
    for ((param, a), b) in truth
        .parameters()
        .iter()
        .zip(got.values())
        .zip(truth.values())
    {
        let tolerance = if param.name.starts_with('f') || param.name.ends_with('0') {
            1e-6 * b.abs()
        } else {
            1e-7
        };
        assert!((a - b).abs() <= tolerance, "{}: {a} vs {b}", param.name);
    }

    // A point the board does not have: exit 2, file and line named.
    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "view,point,u,v\nshot-0,t0k1,10.5,20.5\nshot-0,t42k0,11.0,21.0\n",
    )
    .unwrap();
    let run = vsphere(
        &[
            "calibrate",
            "--corners",
            bad.to_str().unwrap(),
            "--size",
            "1304x1022",
            "--board",
            board_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &root(),
    );
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.csv, line 3") && stderr.contains("t42k0"),
        "{stderr}"
    );
    // --corners needs --size, and not with --images.
    let run = vsphere(
        &[
            "calibrate",
            "--corners",
            bad.to_str().unwrap(),
            "--board",
            board_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &root(),
    );
    assert_eq!(run.status.code(), Some(2));
    assert!(
        text(&run.stderr).contains("--size"),
        "{}",
        text(&run.stderr)
    );
}

/// Regression: `calibrate` without `--config` used the scenario detector's
/// defaults (decimate 2, no refinement), lost small tags and came out far
/// off in f on catadioptric views. Its defaults now find every tag (a
/// second search at full resolution, reported) and refine the corners on
/// the sphere.
#[test]
fn calibrate_without_a_config_finds_small_tags_and_refines() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.toml");
    let images = root().join("datasets/calibration/catadioptric");
    let board = root().join("datasets/boards/paper-3x3.toml");
    let run = vsphere(
        &[
            "calibrate",
            "--images",
            images.to_str().unwrap(),
            "--board",
            board.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &root(),
    );
    let stdout = text(&run.stdout);
    assert!(run.status.success(), "{stdout}{}", text(&run.stderr));
    assert!(stdout.contains("12 of 12 views used"), "{stdout}");
    assert!(stdout.contains("searched again at decimate 1"), "{stdout}");
    let got = unified(&out);
    assert!((got.fu - 303.0).abs() / 303.0 < 5e-4, "{got:?}");
    assert!((got.fv - 303.0).abs() / 303.0 < 5e-4, "{got:?}");
}

/// Regression: on a 2 × 2 board seen by the paper's catadioptric camera
/// (tag 0.12 m, pitch 0.25 m, decimate 1, great-circle refinement, 12
/// noise-free views) calibration was 0.68% off in fu and 2.8 px in v0: the
/// refinement refused to move AprilTag's corners by more than 4 px, the
/// raw ones (4–5 px off on the large tags) were used anyway, and the report
/// still said "refined". The bound now scales with the tag, and corners the
/// refinement cannot place are left out and counted.
#[test]
fn a_two_by_two_board_calibrates_from_refined_corners() {
    let dir = tempfile::tempdir().unwrap();
    let calib = root().join("calib/paper-catadioptric.toml");
    let toml = format!(
        "[board]\nfamily = \"tag36h11\"\nrows = 2\ncols = 2\nfirst_id = 0\ntag_size = 0.12\npitch = 0.25\n\
         [camera]\ncalib = \"{}\"\n[poses]\ndesired_depth = 0.8\n\
         desired_in_start = {{ t = [0.0, 0.3, 0.0], theta_u_deg = [0.0, 20.0, 30.0] }}\n\
         [observer]\nkind = \"images\"\n[observer.renderer]\nkind = \"raycast\"\n\
         [stages.detector]\nkind = \"apriltag\"\ndecimate = 1.0\nrefine = \"great-circle\"\n\
         [stages.control]\nkind = \"virtual-sphere\"\npair = {{ p1 = \"c0\", p2 = \"c3\" }}\n\
         [sim]\ndt = 1.0\nmax_iterations = 300\ntol = 1e-3\n",
        calib.display()
    );
    let scenario = dir.path().join("board-2x2.toml");
    std::fs::write(&scenario, toml).unwrap();
    let out = dir.path().join("check");
    let run = vsphere(
        &[
            "check-calibration",
            scenario.to_str().unwrap(),
            "--views",
            "12",
            "--noise",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        &root(),
    );
    let stdout = text(&run.stdout);
    assert!(run.status.success(), "{stdout}{}", text(&run.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let error = |name: &str| {
        report["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()["vsphere_error"]
            .as_f64()
            .unwrap()
    };
    assert!(error("fu") < 5e-4 && error("fv") < 5e-4, "{stdout}");
    assert!(error("u0") < 0.3 && error("v0") < 0.3, "{stdout}");
    assert!(
        report["vsphere"]["rms_px"].as_f64().unwrap() < 0.1,
        "{stdout}"
    );
}
