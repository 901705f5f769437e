//! Each realistic effect of the renderer measured against its definition.

use super::*;
use crate::render::motion::MotionConfig;
use crate::render::optics::{OpticsConfig, Vignetting};
use crate::render::scene::{DistractorsConfig, IlluminationConfig, SceneConfig};
use crate::render::sensor::SensorConfig;
use crate::render::WHITE;

/// A view with the board far out of sight: every pixel sees the background.
fn board_out_of_view() -> Pose {
    Pose::translation(0.0, 0.0, -50.0)
}

fn renderer(camera: Camera, config: RaycastConfig) -> RaycastRenderer {
    RaycastRenderer::new(camera, &crate::testing::paper_board(), config).unwrap()
}

fn with(config: impl FnOnce(&mut RaycastConfig)) -> RaycastConfig {
    let mut c = RaycastConfig {
        supersampling: 2,
        ..Default::default()
    };
    config(&mut c);
    c
}

fn camera_named(model: &str) -> Camera {
    crate::camera::conformance::examples()
        .into_iter()
        .find(|c| c.model() == model)
        .unwrap()
}

#[test]
fn the_background_is_the_environment_map_along_the_same_rays() {
    // A smooth panorama: grey level a function of longitude and latitude,
    // uniform at the poles (where longitude is undefined).
    let (w, h) = (360u32, 180u32);
    let map_image = image::GrayImage::from_fn(w, h, |c, r| {
        let (lon, lat) = (
            c as f64 / w as f64 * std::f64::consts::TAU,
            r as f64 / h as f64 * std::f64::consts::PI,
        );
        image::Luma([(128.0 + 60.0 * (2.0 * lon).sin() * lat.sin()) as u8])
    });
    let dir = std::env::temp_dir().join(format!("vsphere-envmap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("panorama.png");
    map_image.save(&path).unwrap();
    let map = crate::render::scene::EnvironmentMap::new(&map_image).unwrap();
    // A camera tilted and turned, with the board out of view behind it.
    let pose = crate::geometry::se3::exp(&nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.3, -0.5, 0.2))
        * board_out_of_view();
    let board_from_current = pose.inverse();
    for camera in [
        crate::testing::camera(0.0, 900.0),
        crate::testing::camera(1.0, 303.0),
        camera_named("kannala-brandt"),
    ] {
        let k = 2usize;
        let mut r = renderer(
            camera.clone(),
            with(|c| {
                c.supersampling = k as u32;
                c.scene = Some(SceneConfig::EnvironmentMap {
                    image: path.clone(),
                });
            }),
        );
        let size = camera.size();
        let whole = crate::camera::PixelWindow::whole(size.width as usize, size.height as usize);
        let cast = r.cast_scene(&pose, whole).data;
        // A wide camera still sees the far board (0.4°): leave it out.
        let board_pixel = camera
            .project(&(pose * nalgebra::Point3::origin()).coords)
            .ok();
        let (mut checked, mut worst, mut within) = (0usize, 0f64, 0usize);
        let (mut shortcut_worst, mut smooth_pixels) = (0f64, 0usize);
        for row in (0..size.height as usize).step_by(7) {
            for col in (0..size.width as usize).step_by(7) {
                // The mean of the map along the rays of the pixel's samples.
                let mut sum = 0.0;
                let mut n = 0;
                for (dx, dy) in sample_offsets(col, row, k) {
                    let Ok(ray) = camera.lift(&Pixel::new(col as f64 + dx, row as f64 + dy)) else {
                        continue;
                    };
                    let d = board_from_current.rotation * ray;
                    sum += f64::from(map.sample([d.x, d.y, d.z]));
                    n += 1;
                }
                // Skip the rim of a fisheye's image circle: a pixel whose
                // corners cannot all be lifted is partly black.
                let corner_levels: Vec<f64> = [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]
                    .iter()
                    .filter_map(|(dx, dy)| {
                        camera
                            .lift(&Pixel::new(col as f64 + dx, row as f64 + dy))
                            .ok()
                    })
                    .map(|ray| {
                        let d = board_from_current.rotation * ray;
                        f64::from(map.sample([d.x, d.y, d.z]))
                    })
                    .collect();
                let near_board =
                    board_pixel.is_some_and(|b| (b.x - col as f64).hypot(b.y - row as f64) < 8.0);
                if n < k * k || corner_levels.len() < 4 || near_board {
                    continue;
                }
                let samples_mean = sum / n as f64;
                // The renderer's rule: corners within the tolerance, their
                // mean; else the samples' mean.
                let (lo, hi) = corner_levels
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                        (lo.min(v), hi.max(v))
                    });
                let corners_mean = corner_levels.iter().sum::<f64>() / 4.0;
                let smooth = hi - lo <= f64::from(ENVIRONMENT_TOLERANCE);
                let expected = if smooth { corners_mean } else { samples_mean };
                if smooth {
                    // The rule's price: the corners' mean against full
                    // supersampling.
                    shortcut_worst = shortcut_worst.max((corners_mean - samples_mean).abs());
                    smooth_pixels += 1;
                }
                let error = (f64::from(cast[row * size.width as usize + col]) - expected).abs();
                worst = worst.max(error);
                within += usize::from(error < 1e-3);
                checked += 1;
            }
        }
        assert!(checked > 10_000, "{}: {checked} pixels", camera.model());
        // A pixel whose corners see one level takes it (adaptive
        // supersampling): off by the map's change across a pixel at most.
        assert!(worst < 0.5, "{}: worst {worst}", camera.model());
        assert!(
            within as f64 > 0.99 * checked as f64,
            "{}: {within} of {checked} exact",
            camera.model()
        );
        assert!(
            smooth_pixels > checked / 2,
            "{}: {smooth_pixels} smooth",
            camera.model()
        );
        // At most half the tolerance: the map's own 1-level steps.
        assert!(
            shortcut_worst <= 0.5 * f64::from(ENVIRONMENT_TOLERANCE) + 1e-3,
            "{}: corners' mean off by {shortcut_worst}",
            camera.model()
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Where the grey level along a row from `from` (px) to the right first
/// falls through `level`, interpolated between pixel centres.
fn crossing(image: &GrayImage, row: u32, from: u32, level: f64) -> f64 {
    let at = |c: u32| f64::from(image.get_pixel(c, row)[0]);
    for c in from..image.width() - 1 {
        let (a, b) = (at(c), at(c + 1));
        if (a - level) * (b - level) <= 0.0 && a != b {
            return c as f64 + (a - level) / (a - b);
        }
    }
    f64::NAN
}

#[test]
fn the_mirror_rim_and_the_body_are_where_the_model_puts_them() {
    for (camera, fov) in [
        (crate::testing::camera(1.0, 303.0), 200.0f64),
        (crate::testing::camera(0.8, 300.0), 160.0),
        (camera_named("kannala-brandt"), 180.0),
    ] {
        let body = 25.0;
        let r = renderer(
            camera.clone(),
            with(|c| {
                c.optics = Some(OpticsConfig {
                    field_of_view_deg: Some(fov),
                    body_radius_px: body,
                    body_level: 20.0,
                    ..Default::default()
                });
            }),
        )
        .render(&board_out_of_view());
        // The model's rim: the image of the rays half the field of view
        // off the axis.
        let half = (0.5 * fov).to_radians();
        let axis = camera.project(&Vector3::new(0.0, 0.0, 1.0)).unwrap();
        let rim = camera
            .project(&Vector3::new(half.sin(), 0.0, half.cos()))
            .unwrap();
        let (row, start) = (axis.y.round() as u32, axis.x.round() as u32);
        // The board frame looks along the camera's axis here, so the row
        // through the axis pixel is horizontal only where the model is; the
        // rays stay in the plane y = 0 along it for these cameras.
        let measured_rim = crossing(&r, row, start + body as u32 + 5, 64.0);
        assert!(
            (measured_rim - rim.x).abs() < 0.3,
            "{}: rim at {measured_rim}, model {}",
            camera.model(),
            rim.x
        );
        let measured_body = crossing(&r, row, start, 74.0) - axis.x;
        assert!(
            (measured_body - body).abs() < 0.3,
            "{}: body {measured_body}",
            camera.model()
        );
        assert_eq!(r.get_pixel(start, row)[0], 20);
    }
}

#[test]
fn vignetting_scales_a_flat_field_by_its_factor() {
    let camera = crate::testing::camera(0.0, 900.0);
    for vignetting in [
        Vignetting::Cos4,
        Vignetting::Polynomial {
            coefficients: vec![-0.35, 0.05],
            radius_px: 830.0,
        },
    ] {
        let image = renderer(
            camera.clone(),
            with(|c| {
                c.optics = Some(OpticsConfig {
                    vignetting: Some(vignetting.clone()),
                    ..Default::default()
                })
            }),
        )
        .render(&board_out_of_view());
        let mut darkest = 255u8;
        for (c, r, p) in image.enumerate_pixels() {
            let factor =
                crate::render::optics::vignetting_factor(&camera, &vignetting, c as f64, r as f64);
            let expected = f64::from(BACKGROUND) * factor;
            assert!(
                (f64::from(p[0]) - expected).abs() <= 0.5 + 1e-3,
                "{vignetting:?} at ({c}, {r}): {} for {expected}",
                p[0]
            );
            darkest = darkest.min(p[0]);
        }
        // The corners are markedly darker.
        assert!(darkest < 100, "{vignetting:?}: darkest {darkest}");
    }
}

#[test]
fn poisson_gaussian_noise_of_a_flat_field_has_its_variance() {
    let camera = crate::testing::camera(0.0, 900.0);
    let sensor = SensorConfig {
        gain: 0.5,
        read_noise: 1.2,
        ..Default::default()
    };
    let mut r = renderer(camera, with(|c| c.sensor = Some(sensor)));
    let image = r.render(&board_out_of_view());
    let values: Vec<f64> = image.pixels().map(|p| f64::from(p[0])).collect();
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    // K v + σ_read² + 1/12 for the rounding to 8 bits.
    let expected = 0.5 * 128.0 + 1.44 + 1.0 / 12.0;
    assert!((mean - 128.0).abs() < 0.05, "mean {mean}");
    assert!(
        (var / expected - 1.0).abs() < 0.01,
        "variance {var}, expected {expected}"
    );
    // Fresh noise each frame, the same for the same seed.
    assert_ne!(r.render(&board_out_of_view()), image);
    let mut again = renderer(
        crate::testing::camera(0.0, 900.0),
        with(|c| c.sensor = Some(sensor)),
    );
    assert_eq!(again.render(&board_out_of_view()), image);
}

#[test]
fn an_ideal_sensor_and_a_still_exposure_change_nothing() {
    let camera = crate::testing::camera(0.0, 900.0);
    let pose = crate::geometry::se3::exp(&nalgebra::Vector6::new(0.1, -0.05, 0.3, 0.3, -0.2, 0.4))
        * Pose::translation(0.0, 0.0, 2.0);
    let plain = renderer(camera.clone(), with(|_| {})).render(&pose);
    let ideal = renderer(
        camera.clone(),
        with(|c| {
            c.sensor = Some(SensorConfig::default());
            c.motion = Some(MotionConfig {
                exposure: 0.5,
                subframes: 4,
            });
        }),
    )
    .render_moving(&pose, &nalgebra::Vector6::zeros());
    assert_eq!(plain, ideal);
}

#[test]
fn motion_blur_is_the_mean_of_the_renders_along_the_exposure() {
    let camera = crate::testing::camera(0.0, 900.0);
    let desired_from_board = Pose::translation(0.0, 0.0, 2.0);
    let desired_from_current =
        crate::geometry::se3::exp(&nalgebra::Vector6::new(0.05, 0.02, -0.1, 0.05, 0.1, 0.3));
    let current_from_board = desired_from_current.inverse() * desired_from_board;
    let screw = nalgebra::Vector6::new(0.2, -0.1, 0.1, 0.1, 0.2, -0.4);
    let (exposure, n) = (0.2, 5);
    let mut r = renderer(
        camera,
        with(|c| {
            c.motion = Some(MotionConfig {
                exposure,
                subframes: n,
            })
        }),
    );
    let blurred = r.render_moving(&current_from_board, &screw);
    // The loop moves the camera by desired_from_current ← desired_from_current
    // exp(τ dt): at time −s it was at desired_from_current exp(−τ s).
    let mut mean = vec![0f32; blurred.len()];
    for i in 0..n {
        let s = exposure * (i as f64 + 0.5) / n as f64;
        let earlier = desired_from_current * crate::geometry::se3::exp(&(-screw * s));
        let cast = r.cast(&(earlier.inverse() * desired_from_board));
        mean.iter_mut().zip(cast).for_each(|(m, v)| *m += v);
    }
    let expected: Vec<u8> = mean.iter().map(|&v| to_byte(v / n as f32)).collect();
    let off: Vec<i32> = blurred
        .as_raw()
        .iter()
        .zip(&expected)
        .map(|(&a, &b)| (i32::from(a) - i32::from(b)).abs())
        .collect();
    assert!(
        off.iter().all(|&d| d <= 1),
        "worst {}",
        off.iter().max().unwrap()
    );
    assert!(off.iter().filter(|&&d| d > 0).count() < blurred.len() / 1000);
    // And it is a blur: the still frame differs.
    let still = r.render(&current_from_board);
    let changed = still
        .as_raw()
        .iter()
        .zip(blurred.as_raw())
        .filter(|(a, b)| a != b)
        .count();
    assert!(changed > 10_000, "{changed} pixels changed");
}

#[test]
fn the_smallest_pixel_angle_is_a_perspective_cameras_radial_step_at_its_corners() {
    // f = 900 px, principal point (652, 511): the farthest pixel corner,
    // (−½, −½), is 829.1 px off axis, at tan θ = 829.1 / 900; a radial
    // step of one pixel there spans cos²θ / f rad, the least anywhere.
    let r = renderer(
        crate::testing::camera(0.0, 900.0),
        with(|c| {
            c.motion = Some(MotionConfig {
                exposure: 0.1,
                subframes: 4,
            })
        }),
    );
    let tan = (652.5f64.hypot(511.5)) / 900.0;
    let expected = 1.0 / (1.0 + tan * tan) / 900.0;
    let angle = r.smallest_pixel_angle();
    assert!((angle / expected - 1.0).abs() < 2e-3, "{angle} {expected}");
    assert_eq!(r.effects.as_ref().and_then(|e| e.pixel_angle), Some(angle));
}

#[test]
fn no_scene_point_moves_in_the_image_by_more_than_the_subframe_bound() {
    // Cameras in the room, turning and moving at random: every scene
    // point a pixel sees at the exposure's end moves in the image, from the
    // exposure's start, by no more than the bound the sub-frame count is
    // made from, and the bound is not vacuous.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let exposure = 0.05;
    let motion = MotionConfig {
        exposure,
        subframes: 64,
    };
    let mut worst_share: f64 = 0.0;
    for camera in [
        crate::testing::camera(0.0, 900.0),
        crate::testing::camera(0.8, 600.0),
        camera_named("kannala-brandt"),
    ] {
        let r = renderer(
            camera.clone(),
            with(|c| {
                c.scene = Some(SceneConfig::Room { seed: 1 });
                c.motion = Some(motion);
            }),
        );
        let angle = r.smallest_pixel_angle();
        let size = camera.size();
        let Some(Scene::Room(room)) = r.effects.as_ref().and_then(|e| e.scene.as_ref()) else {
            panic!("a room");
        };
        for _ in 0..40 {
            let current_from_board = crate::geometry::se3::exp(&nalgebra::Vector6::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
                rng.random_range(-3.0..3.0),
            )) * Pose::translation(0.0, 0.0, rng.random_range(0.8..3.0));
            let scale = 10f64.powf(rng.random_range(-2.0..0.5));
            let screw = nalgebra::Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0)) * scale;
            let nearest = r.nearest_surface(&current_from_board);
            let speed = screw.fixed_rows::<3>(0).norm();
            let turn =
                (screw.fixed_rows::<3>(3).norm() + speed / (nearest - speed * exposure)) * exposure;
            let bound_px = turn / angle;
            let start_from_end = crate::geometry::se3::exp(&(screw * exposure));
            let board_from_current = current_from_board.inverse();
            let o = board_from_current.translation.vector;
            let mut largest: f64 = 0.0;
            for _ in 0..400 {
                let pixel = Pixel::new(
                    rng.random_range(0.0..f64::from(size.width)),
                    rng.random_range(0.0..f64::from(size.height)),
                );
                let Ok(ray) = camera.lift(&pixel) else {
                    continue;
                };
                let d = board_from_current.rotation * ray;
                let hit = room.sample([o.x, o.y, o.z], [d.x, d.y, d.z]);
                if !hit.distance.is_finite() {
                    continue;
                }
                let seen = ray * hit.distance;
                let Ok(before) =
                    camera.project(&(start_from_end * nalgebra::Point3::from(seen)).coords)
                else {
                    continue;
                };
                largest = largest.max((before.coords - pixel.coords).norm());
            }
            assert!(
                largest <= bound_px * 1.001 + 1e-9,
                "{}: moved {largest} px, bound {bound_px} px",
                camera.model()
            );
            worst_share = worst_share.max(largest / bound_px);
        }
    }
    assert!(
        worst_share > 0.3,
        "the bound is {worst_share} of the motion at most"
    );
}

#[test]
fn a_slow_exposure_takes_fewer_subframes_and_keeps_the_frame_within_a_sample() {
    // A turn of 0.003 rad/s over 0.05 s moves the image by at most
    // 1.5e-4 rad / 6.0e-4 rad = 0.25 px: one sub-frame at k = 4 where 8
    // are allowed. An edge that sweeps less than a sample spacing flips at
    // most one column of a pixel's 4 × 4 samples over the exposure, and the
    // middle sub-frame has it half-way: the frame differs from the 8
    // sub-frames' mean by at most half a column, an eighth of the levels,
    // and at few pixels at all. A fast one takes all 8 and equals their
    // mean.
    let camera = crate::testing::camera(0.0, 900.0);
    let motion = MotionConfig {
        exposure: 0.05,
        subframes: 8,
    };
    let mut r = renderer(
        camera,
        RaycastConfig {
            supersampling: 4,
            motion: Some(motion),
            ..Default::default()
        },
    );
    let current_from_board =
        crate::geometry::se3::exp(&nalgebra::Vector6::new(0.05, 0.02, -0.1, 0.05, 0.1, 0.3))
            * Pose::translation(0.0, 0.0, 2.0);
    let mean_of_all = |r: &RaycastRenderer, screw: &nalgebra::Vector6<f64>| -> Vec<u8> {
        let poses = motion.subframe_poses(&current_from_board, screw, 8);
        let mut mean = vec![0f32; r.blank.len()];
        for pose in &poses {
            mean.iter_mut().zip(r.cast(pose)).for_each(|(m, v)| *m += v);
        }
        mean.iter().map(|&v| to_byte(v / 8.0)).collect()
    };
    let slow = nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.003, 0.0, 0.0);
    let nearest = r.nearest_surface(&current_from_board);
    let angle = r.smallest_pixel_angle();
    assert_eq!(motion.subframes_needed(&slow, nearest, angle, 4), 1);
    let frame = r.render_moving(&current_from_board, &slow);
    let off: Vec<i32> = frame
        .as_raw()
        .iter()
        .zip(mean_of_all(&r, &slow))
        .map(|(&a, b)| (i32::from(a) - i32::from(b)).abs())
        .collect();
    let worst = off.iter().copied().max().unwrap();
    let changed = off.iter().filter(|&&d| d > 1).count();
    // Measured: worst 21, 3517 of 1.33 M pixels off by more than 1.
    assert!(worst <= 255 / 8, "worst {worst}");
    assert!(
        changed < off.len() / 200,
        "{changed} pixels off by more than 1"
    );
    // And the one sub-frame is the render at the exposure's middle.
    let middle = motion.subframe_poses(&current_from_board, &slow, 1)[0];
    let cast: Vec<u8> = r.cast(&middle).iter().map(|&v| to_byte(v)).collect();
    assert_eq!(frame.as_raw(), &cast);
    let fast = nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.2, 0.0, 0.0);
    assert_eq!(motion.subframes_needed(&fast, nearest, angle, 4), 8);
    let off_fast = r
        .render_moving(&current_from_board, &fast)
        .as_raw()
        .iter()
        .zip(mean_of_all(&r, &fast))
        .filter(|(&a, b)| (i32::from(a) - i32::from(*b)).abs() > 1)
        .count();
    assert_eq!(off_fast, 0);
}

#[test]
fn defocus_is_sharp_at_the_focus_distance_and_a_gaussian_away_from_it() {
    use crate::render::optics::DefocusConfig;
    let camera = crate::testing::camera(0.0, 900.0);
    let defocused = |focus: f64, pose: &Pose| {
        renderer(
            camera.clone(),
            with(|c| {
                c.optics = Some(OpticsConfig {
                    defocus: Some(DefocusConfig {
                        focus_distance: focus,
                        circle_px_per_dioptre: 4.0,
                    }),
                    ..Default::default()
                })
            }),
        )
        .render(pose)
    };
    let near = Pose::translation(0.0, 0.0, 1.0);
    let plain = renderer(camera.clone(), with(|_| {}));
    // Focused on the board's centre: its middle tag is sharp.
    let sharp = plain.cast(&near);
    let focused = defocused(1.0, &near);
    // At 1 m the board's centre tag spans pixels 652 ± 60.
    let window = |c: u32, r: u32| (592..712).contains(&c) && (451..571).contains(&r);
    let width = camera.size().width as usize;
    for (c, r, p) in focused
        .enumerate_pixels()
        .filter(|(c, r, _)| window(*c, *r))
    {
        let v = sharp[r as usize * width + c as usize];
        assert!(
            (f32::from(p[0]) - v).abs() <= 0.51,
            "({c}, {r}): {} for {v}",
            p[0]
        );
    }
    // Focused at 2 m: the board at 1 m is 0.5 dioptre off, a 2 px disk,
    // σ = 0.5 px (within 1% over the centre tag).
    let height = camera.size().height as usize;
    let whole = crate::camera::PixelWindow::whole(width, height);
    let blurred = crate::render::blur::blur(
        &crate::render::plane::Plane::crop(&sharp, width, height, whole),
        &crate::render::blur::GaussianKernel::new(0.5),
        whole,
    )
    .data;
    let away = defocused(2.0, &near);
    let mut edge_pixels = 0;
    for (c, r, p) in away.enumerate_pixels().filter(|(c, r, _)| window(*c, *r)) {
        let i = r as usize * width + c as usize;
        assert!(
            (f32::from(p[0]) - blurred[i]).abs() <= 1.5,
            "({c}, {r}): {} for {}",
            p[0],
            blurred[i]
        );
        edge_pixels += usize::from((sharp[i] - blurred[i]).abs() > 10.0);
    }
    assert!(edge_pixels > 200, "{edge_pixels} pixels the blur changes");
}

#[test]
fn illumination_lights_white_cells_by_its_gradient() {
    let camera = crate::testing::camera(0.0, 900.0);
    let light = IlluminationConfig {
        gradient: 0.3,
        direction_deg: 0.0,
    };
    let image = renderer(camera.clone(), with(|c| c.illumination = Some(light)))
        .render(&Pose::translation(0.0, 0.0, 2.0));
    // The white margins between tag columns (x = ±0.125 m) and the board's
    // white centre column edges: u = 652 + 450 x.
    for x in [-0.35, -0.125, 0.125, 0.35] {
        for y in [-0.12, 0.0, 0.12] {
            let (u, v) = (652.0 + 450.0 * x, 511.0 + 450.0 * y);
            let expected = f64::from(WHITE) * light.factor(x, y, (0.375, 0.375));
            let seen = f64::from(image.get_pixel(u as u32, v as u32)[0]);
            assert!(
                (seen - expected.min(255.0)).abs() <= 1.0,
                "x = {x}: {seen} for {expected}"
            );
        }
    }
}

#[test]
fn distractor_tags_are_detected_and_left_out_of_the_board() {
    let camera = crate::testing::camera(0.0, 900.0);
    let board = crate::testing::paper_board();
    let distractors = DistractorsConfig {
        tags: 6,
        tag_size: None,
        pattern: true,
        seed: 4,
    };
    let ids = crate::render::scene::Distractors::new(&distractors, &board)
        .unwrap()
        .ids()
        .to_vec();
    let image = renderer(
        camera.clone(),
        with(|c| {
            c.scene = Some(SceneConfig::Room { seed: 1 });
            c.distractors = Some(distractors);
        }),
    )
    .render(&Pose::translation(0.0, 0.0, 2.5));
    let mut detector = crate::detect::DetectorConfig::default().build().unwrap();
    let detections = detector.detect(&image);
    let found: Vec<u32> = detections.iter().map(|d| d.id).collect();
    let seen_distractors = ids.iter().filter(|id| found.contains(id)).count();
    assert!(
        seen_distractors >= 4,
        "{seen_distractors} of {ids:?} in {found:?}"
    );
    let observation = crate::detect::observe_tags(
        &board,
        &detections,
        crate::detect::CornerRefinement::None,
        &image,
        camera.as_ref(),
    );
    assert_eq!(observation.points.len(), board.points().len());
}

/// Every effect on at once, and each alone: a frame made for a window
/// ([`Renderer::render_moving_window`]) is, byte for byte, the whole frame
/// in that window, the window grown to JPEG's blocks when compressed, and
/// completed ([`Renderer::complete_frame`]) it is the whole frame. For the
/// perspective camera and the catadioptric one, windows inside the image
/// and against its edges, a moving camera, and frames in a row (the noise
/// of each is its own).
#[test]
fn windowed_effects_equal_whole_frames() {
    let all = |c: &mut RaycastConfig| {
        c.seed = 5;
        c.noise_sigma = 1.0;
        c.blur_sigma = 0.6;
        c.scene = Some(SceneConfig::Room { seed: 2 });
        c.distractors = Some(DistractorsConfig {
            tags: 4,
            tag_size: None,
            pattern: true,
            seed: 3,
        });
        c.illumination = Some(IlluminationConfig {
            gradient: 0.3,
            direction_deg: 20.0,
        });
        c.optics = Some(OpticsConfig {
            vignetting: Some(Vignetting::Cos4),
            defocus: Some(crate::render::optics::DefocusConfig {
                focus_distance: 2.0,
                circle_px_per_dioptre: 5.0,
            }),
            ..Default::default()
        });
        c.motion = Some(MotionConfig {
            exposure: 0.1,
            subframes: 3,
        });
        c.sensor = Some(SensorConfig {
            gain: 0.2,
            read_noise: 0.8,
            bit_depth: 10,
            jpeg_quality: Some(85),
            ..Default::default()
        });
    };
    let configs: Vec<(&str, RaycastConfig)> = vec![
        ("all", with(all)),
        (
            "defocus",
            with(|c| {
                c.optics = Some(OpticsConfig {
                    defocus: Some(crate::render::optics::DefocusConfig {
                        focus_distance: 3.0,
                        circle_px_per_dioptre: 9.0,
                    }),
                    ..Default::default()
                })
            }),
        ),
        (
            "blur and noise",
            with(|c| {
                c.blur_sigma = 1.5;
                c.noise_sigma = 2.0;
            }),
        ),
        (
            "jpeg",
            with(|c| {
                c.sensor = Some(SensorConfig {
                    jpeg_quality: Some(60),
                    ..Default::default()
                })
            }),
        ),
        (
            "sensor",
            with(|c| {
                c.sensor = Some(SensorConfig {
                    gain: 0.5,
                    read_noise: 1.5,
                    ..Default::default()
                })
            }),
        ),
    ];
    let velocity = nalgebra::Vector6::new(0.05, -0.02, 0.1, 0.02, -0.03, 0.25);
    for (xi, f, depth) in [(0.0, 900.0, 1.2), (1.0, 303.0, 0.7)] {
        let camera = crate::testing::camera(xi, f);
        let size = camera.size();
        let (w, h) = (size.width as usize, size.height as usize);
        let windows = [
            crate::camera::PixelWindow {
                x0: 533,
                y0: 401,
                x1: 777,
                y1: 630,
            },
            crate::camera::PixelWindow {
                x0: 0,
                y0: 0,
                x1: 150,
                y1: 97,
            },
            crate::camera::PixelWindow {
                x0: w - 203,
                y0: h - 131,
                x1: w,
                y1: h,
            },
        ];
        for (name, config) in &configs {
            let mut whole = renderer(camera.clone(), config.clone());
            let mut windowed = renderer(camera.clone(), config.clone());
            let poses = [
                Pose::new(
                    nalgebra::Vector3::new(0.05, -0.03, depth),
                    nalgebra::Vector3::new(0.1, -0.2, 0.3),
                ),
                Pose::translation(-0.02, 0.04, depth * 1.3),
                Pose::new(
                    nalgebra::Vector3::new(0.0, 0.02, depth),
                    nalgebra::Vector3::new(-0.3, 0.1, 2.0),
                ),
            ];
            for (n, (pose, window)) in poses.iter().zip(windows).enumerate() {
                let reference = whole.render_moving(pose, &velocity);
                let mut part = windowed.render_moving_window(pose, &velocity, window);
                let jpeg = config.sensor.is_some_and(|s| s.jpeg_quality.is_some());
                let made = if jpeg {
                    window.to_blocks(8, w, h)
                } else {
                    window
                };
                for range in made.rows(w) {
                    assert!(
                        part.as_raw()[range.clone()] == reference.as_raw()[range],
                        "ξ = {xi}, {name}, frame {n}: the window differs from the whole frame"
                    );
                }
                windowed.complete_frame(&mut part);
                assert!(part == reference, "ξ = {xi}, {name}, frame {n}: completed");
            }
        }
    }
}

/// The surfaces of a render in the room (the distance the defocus reads,
/// the light factor) are, at each pixel, where its lifted ray ends: on
/// the board's plane inside the back wall (the batched pass), else where
/// the ray leaves the room; a pass over a larger window takes the factor
/// of the pixels a first pass knows.
#[test]
fn room_surfaces_are_where_each_pixels_ray_ends() {
    use crate::render::scene::{ROOM_CEILING, ROOM_FLOOR, ROOM_X};
    let camera = crate::testing::camera(0.0, 900.0);
    let light = IlluminationConfig {
        gradient: 0.25,
        direction_deg: 30.0,
    };
    let r = renderer(
        camera.clone(),
        with(|c| {
            c.scene = Some(SceneConfig::Room { seed: 1 });
            c.illumination = Some(light);
        }),
    );
    let scene = r.effects.as_ref().and_then(|e| e.scene.as_ref()).unwrap();
    // Inside the room, turned towards a side wall: the view holds the
    // back wall, the board and the side wall.
    let pose = crate::geometry::se3::exp(&nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.2, 0.9, 0.0))
        * Pose::translation(0.3, 0.2, 1.2);
    let (w, h) = (camera.size().width as usize, camera.size().height as usize);
    let inner = Window {
        x0: 200,
        y0: 150,
        x1: 900,
        y1: 700,
    };
    let first = r.surfaces(&pose, inner, None);
    let whole = r.surfaces(&pose, Window::whole(w, h), Some(&first.factor));
    let board_from_current = pose.inverse();
    let o = board_from_current.translation.vector;
    let (mut on_back_wall, mut elsewhere) = (0, 0);
    for row in (0..h).step_by(3) {
        for col in (0..w).step_by(3) {
            let ray = camera.lift(&Pixel::new(col as f64, row as f64)).unwrap();
            let d = board_from_current.rotation * ray;
            let lambda = -o.z / d.z;
            let p = o + lambda * d;
            let ends_on_back_wall =
                lambda > 0.0 && p.x.abs() < ROOM_X && p.y > -ROOM_CEILING && p.y < ROOM_FLOOR;
            let (distance, factor) = if ends_on_back_wall {
                on_back_wall += 1;
                (lambda, light.factor(p.x, p.y, r.texture.half_extent()))
            } else {
                elsewhere += 1;
                let hit = scene.sample([o.x, o.y, o.z], [d.x, d.y, d.z]);
                assert!(!hit.on_board_wall, "({col}, {row})");
                (hit.distance, 1.0)
            };
            let close = |plane: &Plane, expected: f64, tolerance: f64| {
                let v = f64::from(plane.row(row)[col - plane.window.x0]);
                v == expected || (v - expected).abs() <= tolerance
            };
            if inner.contains(col, row) {
                assert!(
                    close(&first.distance, distance, 1e-6 * distance)
                        && close(&first.factor, factor, 1e-6),
                    "({col}, {row}): {distance} m, {factor}"
                );
                let known = f64::from(first.factor.row(row)[col - inner.x0]);
                assert!(close(&whole.factor, known, 0.0), "({col}, {row})");
                assert!(close(&whole.distance, f64::INFINITY, 0.0), "({col}, {row})");
            } else {
                assert!(
                    close(&whole.distance, distance, 1e-6 * distance)
                        && close(&whole.factor, factor, 1e-6),
                    "({col}, {row}): {distance} m, {factor}"
                );
            }
        }
    }
    assert!(
        on_back_wall > 20_000 && elsewhere > 20_000,
        "{on_back_wall} on the back wall, {elsewhere} elsewhere"
    );
}
