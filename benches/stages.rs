//! Every stage beside a baseline run in the same process, on the same
//! inputs (`make bench`). Criterion measures; the table at the end prints
//! medians and the ratio ours / baseline. Quoted baselines (ViSP, not
//! installed here) are marked as such.

use criterion::Criterion;
use nalgebra::{Point2, Point3, Vector3, Vector6};
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use std::hint::black_box;
use std::path::PathBuf;
use vsphere::board::Board;
use vsphere::camera::Camera;
use vsphere::control::{ControlLaw, VirtualSphereConfig, VirtualSphereLaw};
use vsphere::decompose::{Decomposer, SvdDecomposer};
use vsphere::detect::{refine_tag, ApriltagConfig, ApriltagDetector, TagDetector};
use vsphere::geometry::{se3, Pose};
use vsphere::homography::{HomographyEstimator, SphereDlt};
use vsphere::lift::{LifterConfig, SphereView};
use vsphere::observe::{ImagePoint, Observation};
use vsphere::pipeline::{Pipeline, StagesConfig};
use vsphere::render::{RaycastConfig, RaycastRenderer, Renderer};

fn board() -> Board {
    vsphere::testing::paper_board()
}

fn camera(xi: f64, f: f64) -> Camera {
    vsphere::testing::camera(xi, f)
}

/// A view of the board from near the goal of exp1.
fn current_from_board(depth: f64) -> Pose {
    se3::exp(&Vector6::new(0.05, -0.03, 0.02, 0.05, -0.04, 0.1))
        * Pose::translation(0.0, 0.0, depth)
}

fn views(cam: &Camera) -> (SphereView, SphereView, Vec<nalgebra::Point2<f64>>) {
    let b = board();
    let lifter = LifterConfig::default().build(cam.clone());
    let mut desired = SphereView::new();
    let mut current = SphereView::new();
    let mut pixels = Vec::new();
    for (p, desired_pixel) in b.points().iter().zip(desired_pixels(cam)) {
        let pc = current_from_board(2.0) * Point3::from(p.p_board);
        desired.insert(p.name, lifter.lift(&desired_pixel).unwrap());
        let px = cam.project(&pc.coords).unwrap();
        pixels.push(px);
        current.insert(p.name, lifter.lift(&px).unwrap());
    }
    (desired, current, pixels)
}

fn geometry(c: &mut Criterion) {
    let cam = camera(0.0, 900.0);
    let (desired, current, pixels) = views(&cam);
    let lifter = LifterConfig::default().build(cam.clone());
    let d: Vec<Vector3<f64>> = desired.values().copied().collect();
    let s: Vec<Vector3<f64>> = current.values().copied().collect();
    let pinhole = |v: &[Vector3<f64>]| -> Vec<Point2<f64>> {
        v.iter()
            .map(|p| Point2::new(p.x / p.z, p.y / p.z))
            .collect()
    };
    let (dn, cn) = (pinhole(&d), pinhole(&s));
    let h = SphereDlt.estimate(&d, &s).unwrap();
    let decomposer = SvdDecomposer::new(Vector3::z());
    let law = VirtualSphereLaw::new(&VirtualSphereConfig::default(), &board(), &desired).unwrap();
    let motion = *decomposer.decompose(&h, &d, &s).unwrap().motion();

    c.bench_function("lift/45 points", |b| {
        b.iter(|| {
            pixels
                .iter()
                .map(|p| lifter.lift(black_box(p)).unwrap())
                .fold(0.0, |a, v| a + v.x)
        })
    });
    c.bench_function("homography/sphere DLT 45", |b| {
        b.iter(|| SphereDlt.estimate(black_box(&d), black_box(&s)).unwrap())
    });
    c.bench_function("homography/OpenCV findHomography 45", |b| {
        b.iter(|| {
            vsphere::baseline::opencv::find_homography(black_box(&dn), black_box(&cn)).unwrap()
        })
    });
    c.bench_function("decompose/svd all + choice", |b| {
        b.iter(|| decomposer.decompose(black_box(&h), &d, &s).unwrap())
    });
    c.bench_function("decompose/OpenCV decomposeHomographyMat", |b| {
        b.iter(|| vsphere::baseline::opencv::decompose_homography(black_box(&h)).unwrap())
    });
    c.bench_function("control/law", |b| {
        b.iter(|| {
            law.compute(black_box(&current), black_box(&motion))
                .unwrap()
        })
    });
    // The pipeline's own step, as the closed loop calls it: lift into the
    // view, pair with the desired view, DLT, decomposition, law.
    let pipeline = Pipeline::new(
        &StagesConfig::default(),
        cam.clone(),
        &board(),
        std::slice::from_ref(&observation(&board(), &desired_pixels(&cam))),
    )
    .unwrap();
    let current = observation(&board(), &pixels);
    c.bench_function("control/whole step", |b| {
        b.iter(|| pipeline.step(black_box(&current)).unwrap())
    });
}

/// The board's points at `pixels` (in board order), all seen.
fn observation(board: &Board, pixels: &[Point2<f64>]) -> Observation {
    Observation {
        points: board
            .points()
            .iter()
            .zip(pixels)
            .map(|(p, px)| ImagePoint {
                name: p.name,
                pixel: *px,
            })
            .collect(),
        hidden: 0,
        raw: Vec::new(),
        dropped: Default::default(),
        frame: None,
        timings: None,
    }
}

/// The desired view's pixels of exp1 (board at 2 m, facing the camera).
fn desired_pixels(cam: &Camera) -> Vec<Point2<f64>> {
    let desired_pose = Pose::translation(0.0, 0.0, 2.0);
    board()
        .points()
        .iter()
        .map(|p| {
            cam.project(&(desired_pose * Point3::from(p.p_board)).coords)
                .unwrap()
        })
        .collect()
}

fn texture_mat() -> Mat {
    // The board texture, 1 px per 1 mm, for OpenCV's warps.
    let mut renderer = RaycastRenderer::new(
        camera(0.0, 900.0),
        &board(),
        RaycastConfig {
            supersampling: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let image = renderer.render(&Pose::translation(0.0, 0.0, 2.0));
    let mat =
        Mat::new_rows_cols_with_data(image.height() as i32, image.width() as i32, image.as_raw())
            .unwrap();
    mat.try_clone().unwrap()
}

fn render(c: &mut Criterion) {
    let b = board();
    for (name, xi, f, depth) in [
        ("perspective", 0.0, 900.0, 2.0),
        ("catadioptric", 1.0, 303.0, 0.8),
    ] {
        let cam = camera(xi, f);
        let pose = current_from_board(depth);
        for k in [1u32, 4] {
            let mut r = RaycastRenderer::new(
                cam.clone(),
                &b,
                RaycastConfig {
                    supersampling: k,
                    ..Default::default()
                },
            )
            .unwrap();
            c.bench_function(&format!("render/{name} {k}x{k}"), |bch| {
                bch.iter(|| r.render(black_box(&pose)))
            });
        }
    }
    let source = texture_mat();
    let h =
        Mat::from_slice_2d(&[[1.01, 0.02, -5.0], [-0.015, 0.99, 3.0], [1e-5, -2e-5, 1.0]]).unwrap();
    let mut out = Mat::default();
    c.bench_function("render/OpenCV warpPerspective", |bch| {
        bch.iter(|| {
            opencv::imgproc::warp_perspective(
                &source,
                &mut out,
                &h,
                Size::new(1304, 1022),
                opencv::imgproc::INTER_LINEAR,
                opencv::core::BORDER_CONSTANT,
                Default::default(),
            )
            .unwrap()
        })
    });
    let mut map_x =
        Mat::new_rows_cols_with_default(1022, 1304, opencv::core::CV_32F, 0.0.into()).unwrap();
    let mut map_y =
        Mat::new_rows_cols_with_default(1022, 1304, opencv::core::CV_32F, 0.0.into()).unwrap();
    for r in 0..1022 {
        for col in 0..1304 {
            *map_x.at_2d_mut::<f32>(r, col).unwrap() = col as f32 * 0.97 + 10.0;
            *map_y.at_2d_mut::<f32>(r, col).unwrap() = r as f32 * 1.02 - 5.0;
        }
    }
    c.bench_function("render/OpenCV remap", |bch| {
        bch.iter(|| {
            opencv::imgproc::remap(
                &source,
                &mut out,
                &map_x,
                &map_y,
                opencv::imgproc::INTER_LINEAR,
                opencv::core::BORDER_CONSTANT,
                Default::default(),
            )
            .unwrap()
        })
    });
}

/// The realistic effects' cameras: (bench name, its `-real` scenario).
const REAL_SCENARIOS: [(&str, &str); 2] = [
    ("perspective", "exp1-images-real"),
    ("catadioptric", "exp2-images-real"),
];

/// Each effect of the `-real` scenarios alone and all together
/// ([`vsphere::realism::effects_of`]), on the pose of the `render/` rows,
/// the camera moving with exp1's peak screw: the cost of realism beside
/// the plain render (`render/<camera> 4x4`, the same supersampling).
fn render_effects(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let map = root.join("datasets/environments/courtyard.png");
    let mut group = c.benchmark_group("render-effects");
    group.sample_size(10);
    for (name, scenario) in REAL_SCENARIOS {
        let path = root.join(format!("datasets/scenarios/{scenario}.toml"));
        let s = vsphere::config::Scenario::load(&path, &[]).unwrap();
        let real = vsphere::realism::raycast_config(&s).unwrap();
        let depth = s.desired_depth;
        let pose = current_from_board(depth);
        let screw = vsphere::realism::peak_screw();
        for effect in vsphere::realism::effects_of(&real, &map) {
            let mut r =
                RaycastRenderer::new(s.true_camera.clone(), &s.board, effect.renderer).unwrap();
            group.bench_function(format!("{name} {}", effect.name), |bch| {
                bch.iter(|| r.render_moving(black_box(&pose), &screw))
            });
        }
    }
    group.finish();
}

/// The table rows of [`render_effects`].
fn effect_rows() -> Vec<(String, Option<String>, &'static str)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let map = root.join("datasets/environments/courtyard.png");
    let mut rows = Vec::new();
    for (name, scenario) in REAL_SCENARIOS {
        let path = root.join(format!("datasets/scenarios/{scenario}.toml"));
        let Ok(s) = vsphere::config::Scenario::load(&path, &[]) else {
            continue;
        };
        let Some(real) = vsphere::realism::raycast_config(&s) else {
            continue;
        };
        for effect in vsphere::realism::effects_of(&real, &map) {
            rows.push((
                format!("render-effects/{name} {}", effect.name),
                Some(format!("render/{name} 4x4")),
                "report",
            ));
        }
    }
    rows
}

fn detect(c: &mut Criterion) {
    let cam = camera(0.0, 900.0);
    for sigma in [0.0, 2.0] {
        let mut r = RaycastRenderer::new(
            cam.clone(),
            &board(),
            RaycastConfig {
                noise_sigma: sigma,
                seed: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let image = r.render(&current_from_board(2.0));
        let mut ours = ApriltagDetector::new(&ApriltagConfig::default()).unwrap();
        c.bench_function(&format!("detect/ours sigma {sigma}"), |b| {
            b.iter(|| ours.detect(black_box(&image)))
        });
        // The raw C detector on a buffer prepared once.
        let mut raw = apriltag::DetectorBuilder::new()
            .add_family_bits(apriltag::families::Tag36h11::default(), 1)
            .build()
            .unwrap();
        // The same options as ours.
        let options = ApriltagConfig::default();
        raw.set_decimation(options.decimate);
        raw.set_sigma(options.quad_sigma);
        raw.set_thread_number(options.threads);
        raw.set_refine_edges(options.refine_edges);
        let (w, h) = (image.width() as usize, image.height() as usize);
        let mut buffer = apriltag::Image::zeros_with_stride(w, h, w).unwrap();
        buffer.as_slice_mut()[..w * h].copy_from_slice(image.as_raw());
        c.bench_function(&format!("detect/raw apriltag sigma {sigma}"), |b| {
            b.iter(|| raw.detect(black_box(&buffer)))
        });
        // kornia-rs has no pre-blur: beside the C detector without one.
        raw.set_sigma(0.0);
        c.bench_function(&format!("detect/raw apriltag no blur sigma {sigma}"), |b| {
            b.iter(|| raw.detect(black_box(&buffer)))
        });
        let mut kornia = vsphere::detect::DetectorConfig::KorniaApriltag(Default::default())
            .build()
            .unwrap();
        c.bench_function(&format!("detect/kornia-apriltag sigma {sigma}"), |b| {
            b.iter(|| kornia.detect(black_box(&image)))
        });
        if sigma == 0.0 {
            // Tracking: after one whole-image search, every call searches
            // the window around the last tags.
            let mut tracked = ApriltagDetector::new(&ApriltagConfig {
                track: Some(true),
                ..Default::default()
            })
            .unwrap();
            let tags = tracked.detect(&image);
            c.bench_function("detect/ours tracked sigma 0", |b| {
                b.iter(|| tracked.detect(black_box(&image)))
            });
            c.bench_function("detect/great-circle refinement 9 tags", |b| {
                b.iter(|| {
                    tags.iter()
                        .map(|t| refine_tag(black_box(&image), cam.as_ref(), t))
                        .collect::<Vec<_>>()
                })
            });
        }
    }
}

/// Where criterion keeps its results, as criterion itself chooses it:
/// `$CRITERION_HOME`, else `$CARGO_TARGET_DIR/criterion`, else
/// `target/criterion` below the package (cargo bench's working folder).
fn criterion_home() -> PathBuf {
    if let Some(home) = std::env::var_os("CRITERION_HOME") {
        return PathBuf::from(home);
    }
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(target) => PathBuf::from(target).join("criterion"),
        None => PathBuf::from("target/criterion"),
    }
}

/// The median (ns) criterion stored for `id`.
fn median_ns(id: &str) -> Option<f64> {
    // Criterion names the folder after the id, with '/' and ':' made '_';
    // a group's benchmark ("group/function") sits in a folder per group.
    let flat: PathBuf = criterion_home().join(id.replace(['/', ':'], "_"));
    let nested: PathBuf = match id.split_once('/') {
        Some((group, function)) => criterion_home()
            .join(group)
            .join(function.replace(['/', ':'], "_")),
        None => flat.clone(),
    };
    let text = std::fs::read_to_string(flat.join("new/estimates.json"))
        .or_else(|_| std::fs::read_to_string(nested.join("new/estimates.json")))
        .ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["median"]["point_estimate"].as_f64()
}

/// Points per camera benchmark: pixels spread over the image where the
/// camera can lift, and their rays at 1.5 m.
const CAMERA_POINTS: usize = 1000;

/// The example camera of every model: `project` and `lift` of
/// [`CAMERA_POINTS`] points, beside OpenCV's projection (and, where
/// OpenCV has one, its undistortion) of the same points.
fn cameras(c: &mut Criterion) {
    use opencv::core::{Vec2d, Vec3d};
    // The first example of each model (the unified model has three).
    let mut seen = Vec::new();
    for camera in vsphere::camera::conformance::examples() {
        let model = camera.model();
        if seen.contains(&model) {
            continue;
        }
        seen.push(model);
        let size = camera.size();
        // An 80 × 50 grid over the image, its liftable pixels, thinned
        // evenly to exactly CAMERA_POINTS.
        let liftable: Vec<Point2<f64>> = (0..80)
            .flat_map(|i| (0..50).map(move |j| (i, j)))
            .map(|(i, j)| {
                Point2::new(
                    (i as f64 + 0.5) * size.width as f64 / 80.0,
                    (j as f64 + 0.5) * size.height as f64 / 50.0,
                )
            })
            .filter(|p| camera.lift(p).is_ok())
            .collect();
        assert!(
            liftable.len() >= CAMERA_POINTS,
            "{model}: {} liftable",
            liftable.len()
        );
        let pixels: Vec<Point2<f64>> = (0..CAMERA_POINTS)
            .map(|k| liftable[k * liftable.len() / CAMERA_POINTS])
            .collect();
        let points: Vec<Vector3<f64>> = pixels
            .iter()
            .map(|p| camera.lift(p).unwrap() * 1.5)
            .collect();
        c.bench_function(&format!("camera/{model} project {CAMERA_POINTS}"), |b| {
            b.iter(|| {
                points
                    .iter()
                    .map(|p| camera.project(black_box(p)).map_or(0.0, |q| q.x))
                    .sum::<f64>()
            })
        });
        c.bench_function(&format!("camera/{model} lift {CAMERA_POINTS}"), |b| {
            b.iter(|| {
                pixels
                    .iter()
                    .map(|p| camera.lift(black_box(p)).map_or(0.0, |s| s.x))
                    .sum::<f64>()
            })
        });
        // OpenCV's counterparts, on the points ahead of the camera (its
        // pinhole and fisheye models divide by Z).
        let ahead: Vec<Vec3d> = points
            .iter()
            .filter(|p| p.z > 0.05)
            .map(|p| Vec3d::from([p.x, p.y, p.z]))
            .collect();
        let object = Mat::from_slice(&ahead).unwrap().try_clone().unwrap();
        let image: Vec<Vec2d> = pixels.iter().map(|p| Vec2d::from([p.x, p.y])).collect();
        let image = Mat::from_slice(&image).unwrap().try_clone().unwrap();
        let zero = Mat::from_slice(&[0.0f64, 0.0, 0.0])
            .unwrap()
            .try_clone()
            .unwrap();
        let k_of = |fu: f64, skew: f64, u0: f64, fv: f64, v0: f64| {
            Mat::from_slice_2d(&[[fu, skew, u0], [0.0, fv, v0], [0.0, 0.0, 1.0]]).unwrap()
        };
        let row = |v: &[f64]| Mat::from_slice(v).unwrap().try_clone().unwrap();
        use vsphere::camera::CameraConfig as C;
        match camera.config() {
            C::UnifiedRadtan(p) => {
                let (k, d) = (
                    k_of(p.fu, p.skew, p.u0, p.fv, p.v0),
                    row(&[p.k1, p.k2, p.p1, p.p2]),
                );
                let all: Vec<Vec3d> = points
                    .iter()
                    .map(|q| Vec3d::from([q.x, q.y, q.z]))
                    .collect();
                let all = Mat::from_slice(&all).unwrap().try_clone().unwrap();
                c.bench_function(
                    &format!("camera/OpenCV omnidir::projectPoints {model}"),
                    |b| {
                        b.iter(|| {
                            let mut out = Mat::default();
                            opencv::ccalib::project_points(
                                &all,
                                &mut out,
                                &zero,
                                &zero,
                                &k,
                                p.xi,
                                &d,
                                &mut opencv::core::no_array(),
                            )
                            .unwrap();
                            out
                        })
                    },
                );
                c.bench_function(
                    &format!("camera/OpenCV omnidir::undistortPoints {model}"),
                    |b| {
                        let eye = Mat::from_slice_2d(&[
                            [1.0f64, 0.0, 0.0],
                            [0.0, 1.0, 0.0],
                            [0.0, 0.0, 1.0],
                        ])
                        .unwrap();
                        let xi = Mat::from_slice(&[p.xi]).unwrap().try_clone().unwrap();
                        b.iter(|| {
                            let mut out = Mat::default();
                            opencv::ccalib::undistort_points(&image, &mut out, &k, &d, &xi, &eye)
                                .unwrap();
                            out
                        })
                    },
                );
            }
            C::PinholeRadtan(p) => {
                let (k, d) = (
                    k_of(p.fu, 0.0, p.u0, p.fv, p.v0),
                    row(&[p.k1, p.k2, p.p1, p.p2, p.k3]),
                );
                c.bench_function(&format!("camera/OpenCV projectPoints {model}"), |b| {
                    b.iter(|| {
                        let mut out = Mat::default();
                        opencv::calib3d::project_points_def(
                            &object, &zero, &zero, &k, &d, &mut out,
                        )
                        .unwrap();
                        out
                    })
                });
                c.bench_function(&format!("camera/OpenCV undistortPoints {model}"), |b| {
                    b.iter(|| {
                        let mut out = Mat::default();
                        opencv::calib3d::undistort_points_def(&image, &mut out, &k, &d).unwrap();
                        out
                    })
                });
            }
            C::KannalaBrandt(p) => {
                let (k, d) = (
                    k_of(p.fu, 0.0, p.u0, p.fv, p.v0),
                    row(&[p.k1, p.k2, p.k3, p.k4]),
                );
                c.bench_function(
                    &format!("camera/OpenCV fisheye::projectPoints {model}"),
                    |b| {
                        b.iter(|| {
                            let mut out = Mat::default();
                            opencv::calib3d::fisheye_project_points_vec_def(
                                &object, &mut out, &zero, &zero, &k, &d,
                            )
                            .unwrap();
                            out
                        })
                    },
                );
                c.bench_function(
                    &format!("camera/OpenCV fisheye::undistortPoints {model}"),
                    |b| {
                        b.iter(|| {
                            let mut out = Mat::default();
                            opencv::calib3d::fisheye_undistort_points_def(&image, &mut out, &k, &d)
                                .unwrap();
                            out
                        })
                    },
                );
            }
            _ => {}
        }
    }
}

/// The camera rows of the table: each model's project and lift, beside
/// OpenCV's where it has the model.
fn camera_rows() -> Vec<(String, Option<String>, &'static str)> {
    let mut rows = Vec::new();
    for model in vsphere::camera::MODELS {
        let baseline = |what: &str| -> Option<String> {
            let name = match (model, what) {
                ("unified-radtan", "project") => "omnidir::projectPoints",
                ("unified-radtan", "lift") => "omnidir::undistortPoints",
                ("pinhole-radtan", "project") => "projectPoints",
                ("pinhole-radtan", "lift") => "undistortPoints",
                ("kannala-brandt", "project") => "fisheye::projectPoints",
                ("kannala-brandt", "lift") => "fisheye::undistortPoints",
                _ => return None,
            };
            Some(format!("camera/OpenCV {name} {model}"))
        };
        for what in ["project", "lift"] {
            rows.push((
                format!("camera/{model} {what} {CAMERA_POINTS}"),
                baseline(what),
                "report ns/point",
            ));
        }
    }
    rows
}

fn table() {
    let rows: [(&str, Option<&str>, Option<f64>, &str); 15] = [
        ("lift/45 points", None, None, "report ns/point"),
        (
            "homography/sphere DLT 45",
            Some("homography/OpenCV findHomography 45"),
            None,
            "≤ 0.2",
        ),
        (
            "decompose/svd all + choice",
            Some("decompose/OpenCV decomposeHomographyMat"),
            None,
            "≤ 0.5",
        ),
        ("control/law", None, None, "≤ 1 µs"),
        (
            "control/whole step",
            None,
            Some(29_000.0),
            "≤ 6 µs (ViSP 29 µs quoted)",
        ),
        (
            "render/perspective 1x1",
            Some("render/OpenCV warpPerspective"),
            None,
            "≤ 1.5",
        ),
        (
            "render/catadioptric 1x1",
            Some("render/OpenCV remap"),
            None,
            "≤ 1.5",
        ),
        (
            "render/perspective 4x4",
            Some("render/perspective 1x1"),
            None,
            "report",
        ),
        (
            "render/catadioptric 4x4",
            Some("render/catadioptric 1x1"),
            None,
            "report",
        ),
        (
            "detect/ours sigma 0",
            Some("detect/raw apriltag sigma 0"),
            None,
            "≤ 1.05",
        ),
        (
            "detect/ours sigma 2",
            Some("detect/raw apriltag sigma 2"),
            None,
            "report",
        ),
        (
            "detect/kornia-apriltag sigma 0",
            Some("detect/raw apriltag no blur sigma 0"),
            None,
            "report",
        ),
        (
            "detect/kornia-apriltag sigma 2",
            Some("detect/raw apriltag no blur sigma 2"),
            None,
            "report",
        ),
        (
            "detect/ours tracked sigma 0",
            Some("detect/ours sigma 0"),
            None,
            "report",
        ),
        (
            "detect/great-circle refinement 9 tags",
            Some("detect/ours sigma 0"),
            None,
            "report",
        ),
    ];
    println!(
        "\n{:<38} {:>12} {:>40} {:>12} {:>8}  target",
        "stage", "median", "baseline", "median", "ratio"
    );
    let fmt = |ns: f64| {
        if ns < 1e3 {
            format!("{ns:.0} ns")
        } else if ns < 1e6 {
            format!("{:.2} µs", ns / 1e3)
        } else {
            format!("{:.2} ms", ns / 1e6)
        }
    };
    let mut summary = Vec::new();
    let camera_rows: Vec<_> = camera_rows().into_iter().chain(effect_rows()).collect();
    let rows = rows.into_iter().chain(
        camera_rows
            .iter()
            .map(|(ours, baseline, target)| (ours.as_str(), baseline.as_deref(), None, *target)),
    );
    for (ours, baseline, quoted, target) in rows {
        let Some(m) = median_ns(ours) else { continue };
        let base = baseline.and_then(median_ns).or(quoted);
        let mut row = serde_json::json!({ "stage": ours, "median_ns": m, "target": target });
        // Baseline columns only where there is a baseline: no null.
        if let Some(b) = base {
            row["baseline"] = serde_json::json!(baseline.unwrap_or("ViSP (quoted)"));
            row["baseline_median_ns"] = serde_json::json!(b);
            row["ratio"] = serde_json::json!(m / b);
        }
        summary.push(row);
        let base_name = baseline.unwrap_or(if quoted.is_some() {
            "ViSP (quoted)"
        } else {
            "—"
        });
        println!(
            "{:<38} {:>12} {:>40} {:>12} {:>8}  {target}",
            ours,
            fmt(m),
            base_name,
            base.map(fmt).unwrap_or_else(|| "—".into()),
            base.map(|b| format!("{:.2}", m / b))
                .unwrap_or_else(|| "—".into()),
        );
    }
    // The same table for `make figures` (scripts/figures.py).
    let path = criterion_home().join("vsphere-summary.json");
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    if let Err(e) = std::fs::write(&path, text + "\n") {
        eprintln!("cannot write {}: {e}", path.display());
    } else {
        println!("\n(this table as JSON: {})", path.display());
    }
}

fn main() {
    let mut c = Criterion::default()
        .without_plots()
        .sample_size(30)
        .measurement_time(std::time::Duration::from_secs(2))
        .warm_up_time(std::time::Duration::from_millis(500))
        .configure_from_args();
    geometry(&mut c);
    render(&mut c);
    render_effects(&mut c);
    detect(&mut c);
    cameras(&mut c);
    c.final_summary();
    table();
}
