//! Golden-image regression: rendered frames and their detections, compared
//! with the files in `tests/golden/`. Regenerate them (after an intended
//! change, and say why in the commit) with
//!
//! ```sh
//! VSPHERE_REGENERATE_GOLDEN=1 cargo test --release --test golden
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use vsphere::config::Scenario;
use vsphere::detect::observe_tags;
use vsphere::geometry::Pose;
use vsphere::observe::ObserverConfig;

/// No pixel may differ by more than this (grey levels).
const PIXEL_TOLERANCE: i32 = 1;
/// Detected corners must agree to this (px).
const CORNER_TOLERANCE: f64 = 1e-3;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn regenerate() -> bool {
    std::env::var_os("VSPHERE_REGENERATE_GOLDEN").is_some()
}

/// Render and detect `pose` ("start" or "desired") of `scenario`.
fn frame(scenario: &str, pose: &str) -> (image::GrayImage, BTreeMap<String, [f64; 2]>) {
    let path = root()
        .join("datasets/scenarios")
        .join(format!("{scenario}.toml"));
    let s = Scenario::load(&path, &[]).unwrap();
    let ObserverConfig::Images { renderer } = s.observer.clone() else {
        panic!("{scenario} is not an image scenario")
    };
    let desired_from_current = match pose {
        "start" => s.desired_from_start,
        _ => Pose::identity(),
    };
    let current_from_board = desired_from_current.inverse() * s.desired_from_board();
    let image = renderer
        .build(s.true_camera, &s.board)
        .unwrap()
        .render(&current_from_board);
    let detections = s.stages.detector.build().unwrap().detect(&image);
    let observation = observe_tags(
        &s.board,
        &detections,
        s.stages.detector.refinement(),
        &image,
        s.controller_camera.as_ref(),
    );
    let points = observation
        .points
        .iter()
        .map(|p| (p.name.to_string(), [p.pixel.x, p.pixel.y]))
        .collect();
    (image, points)
}

fn check(scenario: &str, pose: &str) {
    let dir = root().join("tests/golden");
    let stem = dir.join(format!("{scenario}-{pose}"));
    let (image, points) = frame(scenario, pose);
    if regenerate() {
        image.save(stem.with_extension("png")).unwrap();
        let json = serde_json::to_string_pretty(&points).unwrap();
        std::fs::write(stem.with_extension("json"), json + "\n").unwrap();
        return;
    }
    let expected = image::open(stem.with_extension("png")).unwrap().to_luma8();
    assert_eq!(
        expected.dimensions(),
        image.dimensions(),
        "{}",
        stem.display()
    );
    let worst = expected
        .pixels()
        .zip(image.pixels())
        .map(|(a, b)| (a.0[0] as i32 - b.0[0] as i32).abs())
        .max()
        .unwrap_or(0);
    assert!(
        worst <= PIXEL_TOLERANCE,
        "{}: a pixel differs by {worst} grey levels",
        stem.display()
    );
    let expected_points: BTreeMap<String, [f64; 2]> =
        serde_json::from_str(&std::fs::read_to_string(stem.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(
        expected_points.keys().collect::<Vec<_>>(),
        points.keys().collect::<Vec<_>>(),
        "{}: different points detected",
        stem.display()
    );
    for (name, p) in &points {
        let e = expected_points[name];
        let d = ((p[0] - e[0]).powi(2) + (p[1] - e[1]).powi(2)).sqrt();
        assert!(
            d <= CORNER_TOLERANCE,
            "{}: {name} moved by {d:e} px",
            stem.display()
        );
    }
    assert!(
        points.len() >= 40,
        "{}: only {} points detected",
        stem.display(),
        points.len()
    );
}

#[test]
fn perspective_desired_frame() {
    check("exp1-images-ideal", "desired");
}

#[test]
fn perspective_start_frame() {
    check("exp1-images-ideal", "start");
}

#[test]
fn catadioptric_desired_frame() {
    check("exp2-images-ideal", "desired");
}

#[test]
fn catadioptric_start_frame() {
    check("exp2-images-ideal", "start");
}

#[test]
fn golden_files_are_small() {
    let size = |dir: &str| -> u64 {
        std::fs::read_dir(Path::new(&root()).join(dir))
            .unwrap()
            .map(|e| e.unwrap().metadata().unwrap())
            .filter(|m| m.is_file())
            .map(|m| m.len())
            .sum()
    };
    let total = size("tests/golden");
    assert!(total < 600_000, "tests/golden holds {total} bytes");
    let effects = size("tests/golden/effects");
    assert!(
        effects < 1_500_000,
        "tests/golden/effects holds {effects} bytes"
    );
}

/// One effect's golden frame ([`EFFECTS`]).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Effect {
    name: String,
    scenario: String,
    pose: String,
    set: Vec<String>,
    #[serde(default)]
    moving_with: Option<[f64; 6]>,
    crop: [u32; 4],
}

/// The list of effect frames.
const EFFECTS: &str = "tests/golden/effects.toml";

/// Every renderer effect alone, rendered as `vsphere render` renders it,
/// against its golden frame: no pixel of the crop may differ by more than
/// one grey level. Each frame must also differ from the view without the
/// effect, or the golden frame would pin nothing.
#[test]
fn effect_frames() {
    #[derive(serde::Deserialize)]
    struct List {
        effect: Vec<Effect>,
    }
    let text = std::fs::read_to_string(root().join(EFFECTS)).unwrap();
    let list: List = toml::from_str(&text).unwrap();
    assert!(list.effect.len() >= 11, "{} effects", list.effect.len());
    let mut failures = Vec::new();
    for effect in &list.effect {
        let path = root()
            .join("datasets/scenarios")
            .join(format!("{}.toml", effect.scenario));
        let render = |set: &[String]| {
            let s = Scenario::load(&path, set).unwrap();
            let pose = vsphere::sim::named_pose(&s, &effect.pose).unwrap();
            let moving_with = effect
                .moving_with
                .map(|v| nalgebra::Vector6::from_column_slice(&v))
                .unwrap_or(pose.moving_with);
            let frame =
                vsphere::frames::render_view(&s, &pose.desired_from_current, &moving_with).unwrap();
            let [x, y, w, h] = effect.crop;
            image::imageops::crop_imm(&*frame.image, x, y, w, h).to_image()
        };
        let image = render(&effect.set);
        let plain = render(&[]);
        let changed = image
            .pixels()
            .zip(plain.pixels())
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            changed > 100,
            "{}: only {changed} pixels of the crop differ from the plain view",
            effect.name
        );
        let file = root()
            .join("tests/golden/effects")
            .join(format!("{}.png", effect.name));
        if regenerate() {
            image.save(&file).unwrap();
            continue;
        }
        let expected = image::open(&file).unwrap().to_luma8();
        assert_eq!(
            expected.dimensions(),
            image.dimensions(),
            "{}",
            file.display()
        );
        let worst = expected
            .pixels()
            .zip(image.pixels())
            .map(|(a, b)| (i32::from(a.0[0]) - i32::from(b.0[0])).abs())
            .max()
            .unwrap_or(0);
        if worst > PIXEL_TOLERANCE {
            failures.push(format!(
                "{}: a pixel differs by {worst} grey levels",
                effect.name
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
