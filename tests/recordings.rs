//! The fuzz targets' committed seeds, read as users' files: the ROS 2 bags
//! of `mcap_frames` (written by the official Python MCAP writers,
//! scripts/fuzz-seeds.py) through the recording source, and the
//! calibration files of `config_files` (every model in every format that
//! carries it) through the loader. python/tests/test_recordings.py runs
//! `process` on full-size bags.

mod common;

use std::path::{Path, PathBuf};
use vsphere::source::mcap::{choose_topic, record_limit, recording_files, topics, McapSource};
use vsphere::source::{FrameSource, Stamp};

fn seeds(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/seeds")
        .join(target)
}

/// A bag's frames: each image's pixels (or its error), each stamp, and the
/// source after its end.
type Read = (Vec<Result<Vec<u8>, String>>, Vec<Option<Stamp>>, McapSource);

/// The frames of `bag`'s `topic`: each image (or its error) and stamp.
fn read(bag: &str, topic: Option<&str>) -> Read {
    let path = seeds("mcap_frames").join(bag);
    let mut source =
        McapSource::open(&path, topic, 16, 12).unwrap_or_else(|e| panic!("{bag}: {e}"));
    let (mut images, mut stamps) = (Vec::new(), Vec::new());
    while let Some(frame) = source.next_frame() {
        images.push(frame.image.map(|i| i.into_raw()).map_err(|e| e.to_string()));
        stamps.push(frame.stamp);
    }
    (images, stamps, source)
}

/// python/tests/ros2_bags.py's stamp of frame k.
fn stamp(k: i64) -> Stamp {
    Stamp {
        sec: 1_700_000_000 + k,
        nanosec: ((k * 123_456_789 + 7) % 1_000_000_000) as u32,
    }
}

#[test]
fn every_raw_encoding_and_png_give_the_same_grey_frames_and_stamps() {
    let (reference, stamps, source) = read("raw-mono8.mcap", None);
    assert_eq!(source.len_hint(), Some(3));
    assert_eq!(stamps, (0..3).map(|k| Some(stamp(k))).collect::<Vec<_>>());
    let reference: Vec<Vec<u8>> = reference.into_iter().map(|f| f.expect("mono8")).collect();
    // Random pixels, so that no two frames or encodings agree by chance.
    assert_ne!(reference[0], reference[1]);
    for bag in [
        "raw-mono16.mcap",
        "raw-rgb8.mcap",
        "raw-bgr8.mcap",
        "raw-rgba8.mcap",
        "raw-bgra8.mcap",
        "compressed-png.mcap",
        "uncompressed.mcap",
    ] {
        let (images, stamps_here, source) = read(bag, None);
        let images: Vec<Vec<u8>> = images
            .into_iter()
            .map(|f| f.unwrap_or_else(|e| panic!("{bag}: {e}")))
            .collect();
        assert_eq!(images, reference, "{bag}");
        assert_eq!(stamps_here, stamps, "{bag}");
        assert_eq!(source.cut_short(), None, "{bag}");
    }
    // JPEG is lossy: close, not equal.
    let (jpeg, _, _) = read("compressed-jpeg.mcap", None);
    for (a, b) in jpeg.iter().zip(&reference) {
        let a = a.as_ref().expect("a JPEG frame");
        let worst = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max();
        assert!(worst.is_some_and(|w| w > 0 && w < 128), "{worst:?}");
    }
}

#[test]
fn an_unknown_encoding_a_mixed_bag_and_a_cut_one() {
    let (images, stamps, _) = read("raw-yuv422.mcap", None);
    assert_eq!(images.len(), 3);
    for image in &images {
        let message = image.as_ref().expect_err("yuv422 is not read");
        assert!(message.contains("encoding `yuv422`"), "{message}");
    }
    assert!(
        stamps.iter().all(Option::is_some),
        "the header is read still"
    );

    let mixed = seeds("mcap_frames").join("mixed.mcap");
    let limit = record_limit(16, 12);
    let found = topics(&recording_files(&mixed).unwrap(), limit).unwrap();
    let names: Vec<(&str, &str, Option<u64>)> = found
        .iter()
        .map(|t| (t.name.as_str(), t.message_type.as_str(), t.messages))
        .collect();
    assert_eq!(
        names,
        [
            ("/camera/image_raw", "sensor_msgs/msg/Image", Some(3)),
            (
                "/camera/image_raw/compressed",
                "sensor_msgs/msg/CompressedImage",
                Some(3)
            ),
            ("/chatter", "std_msgs/msg/String", Some(3)),
        ]
    );
    let err = choose_topic(&mixed, &found, None).unwrap_err().to_string();
    assert!(err.contains("choose one with --topic"), "{err}");
    let (raw, _, _) = read("mixed.mcap", Some("/camera/image_raw"));
    let (png, _, _) = read("mixed.mcap", Some("/camera/image_raw/compressed"));
    assert_eq!(raw.len(), 3);
    assert_eq!(raw, png);

    // Cut two thirds in: no summary, so the topics come from the channel
    // records before the cut, and the frames end with the cut reported.
    let cut = seeds("mcap_frames").join("cut.mcap");
    let found = topics(&recording_files(&cut).unwrap(), limit).unwrap();
    assert!(found.iter().all(|t| t.messages.is_none()));
    let (frames, _, source) = read("cut.mcap", Some("/camera/image_raw"));
    let whole = frames.iter().filter(|f| f.is_ok()).count();
    assert_eq!(
        frames.len(),
        whole + 1,
        "the frames before the cut, then the cut"
    );
    assert_eq!(&frames[..whole], &raw[..whole]);
    let last = frames
        .last()
        .expect("a frame")
        .as_ref()
        .expect_err("the cut");
    assert!(last.contains("ends inside a record"), "{last}");
    assert!(source
        .cut_short()
        .is_some_and(|why| why.contains("cut.mcap")));
}

/// Each calibration seed of `config_files` is a model written in a
/// format by vsphere's writer from `calib/`; it must load back to the
/// same parameters. `VSPHERE_WRITE_SEEDS=1` rewrites them.
#[test]
fn the_calibration_fuzz_seeds_load_to_their_cameras() {
    use vsphere::config::formats::CalibrationFormat;
    let formats = [
        (CalibrationFormat::Kalibr, "kalibr.yaml"),
        (CalibrationFormat::OpenCv, "opencv.yaml"),
        (CalibrationFormat::Basalt, "basalt.json"),
        (CalibrationFormat::Ros, "ros.yaml"),
    ];
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut written = 0;
    for entry in std::fs::read_dir(root.join("calib")).unwrap() {
        let path = entry.unwrap().path();
        let camera = vsphere::config::load_calibration(&path).unwrap();
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        for (format, ending) in formats {
            let seed = seeds("config_files").join(format!("{stem}.{ending}"));
            if std::env::var_os("VSPHERE_WRITE_SEEDS").is_some() {
                // A format that cannot carry the model refuses it.
                if vsphere::config::save_calibration(camera.as_ref(), format, &seed).is_err() {
                    let _ = std::fs::remove_file(&seed);
                }
            }
            if !seed.exists() {
                continue;
            }
            written += 1;
            let back = vsphere::config::load_calibration(&seed)
                .unwrap_or_else(|e| panic!("{}: {e}", seed.display()));
            if back.model() == camera.model() {
                vsphere::testing::assert_rows_close(
                    &seed.display().to_string(),
                    &[back.values()],
                    &[camera.values()],
                    1e-9,
                );
            }
            // Another model (the unified camera with ξ = 0 is written as a
            // pinhole) must be the same camera: the same pixel for every ray.
            let rays = (0..64).map(|k| {
                let (a, b) = (f64::from(k % 8) / 8.0 - 0.45, f64::from(k / 8) / 8.0 - 0.45);
                nalgebra::Vector3::new(a, b, 1.0).normalize()
            });
            let (ours, theirs): (Vec<[f64; 2]>, Vec<[f64; 2]>) = rays
                .filter_map(|ray| Some((camera.project(&ray).ok()?, back.project(&ray).ok()?)))
                .map(|(a, b)| ([a.x, a.y], [b.x, b.y]))
                .unzip();
            assert!(
                ours.len() >= 32,
                "{}: {} rays project",
                seed.display(),
                ours.len()
            );
            vsphere::testing::assert_rows_close(&seed.display().to_string(), &theirs, &ours, 1e-6);
        }
    }
    assert!(
        written >= 12,
        "{written} calibration seeds (VSPHERE_WRITE_SEEDS=1 writes them)"
    );
}

/// The committed sequence as a recording (scripts/sequence-bag.py, the
/// official writer): `process` gives the PNG folder's velocities to 1e-9
/// and the header stamps as `t`.
#[test]
fn the_committed_bag_gives_the_folders_velocities() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sequence = root.join("datasets/sequences/exp1-perspective");
    let config = root.join("datasets/scenarios/exp1-images-ideal.toml");
    let dir = tempfile::tempdir().expect("a folder");
    let rows = |frames: &Path, name: &str| {
        let out = dir.path().join(name);
        let output = common::process(
            dir.path(),
            &sequence.join("desired.png"),
            frames.to_str().unwrap(),
            &config,
            &["--out", out.to_str().unwrap()],
        );
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        vsphere::rows::read_csv::<vsphere::sequence::FrameRow>(&out).expect("rows")
    };
    let (bag, folder) = (
        rows(&sequence.with_extension("mcap"), "bag.csv"),
        rows(&sequence, "folder.csv"),
    );
    assert_eq!(bag.len(), 40);
    let screw = |r: &vsphere::sequence::FrameRow| {
        [r.vx, r.vy, r.vz, r.wx, r.wy, r.wz].map(|v| v.expect("a velocity"))
    };
    let (a, b): (Vec<[f64; 6]>, Vec<[f64; 6]>) = (
        bag.iter().map(screw).collect(),
        folder.iter().map(screw).collect(),
    );
    vsphere::testing::assert_rows_close("bag against folder", &a, &b, 1e-9);
    for (k, row) in bag.iter().enumerate() {
        assert_eq!(row.frame, k.to_string());
        assert_eq!(row.t, Some(stamp(k as i64).seconds()), "frame {k}");
    }
}

/// Every committed seed of `mcap_frames` (its find included: a Schema
/// record whose name claims 1.5 GB, which the `mcap` crate's parser
/// reserved before checking) reads to its end without a panic, each frame
/// the size asked for or an error.
#[test]
fn every_mcap_fuzz_seed_reads_to_its_end() {
    let mut count = 0;
    for entry in std::fs::read_dir(seeds("mcap_frames")).unwrap() {
        let path = entry.unwrap().path();
        count += 1;
        let Ok(found) = topics(std::slice::from_ref(&path), record_limit(16, 12)) else {
            continue;
        };
        for topic in found.iter().filter(|t| t.is_image()) {
            let mut source = McapSource::open(&path, Some(&topic.name), 16, 12).unwrap();
            let mut frames = 0;
            while let Some(frame) = source.next_frame() {
                frames += 1;
                assert!(frames <= 1000, "{}", path.display());
                if let Ok(image) = frame.image {
                    assert_eq!(image.dimensions(), (16, 12));
                }
            }
        }
    }
    assert!(count >= 13, "{count} seeds");
}
