//! A ROS 2 recording's reader on arbitrary bytes: the MCAP file read as
//! `process --frames bag.mcap` reads it (topics from the summary or the
//! channel records, every image topic's messages CDR-decoded and converted
//! to grey), and the CDR decoders on the bytes themselves. Oracle: no
//! panic, no allocation beyond libFuzzer's -malloc_limit_mb (a message
//! claiming a huge image is refused before allocating), every frame the
//! size asked for or an error, and a cut file reported as cut.

#![no_main]

use libfuzzer_sys::fuzz_target;
use vsphere::source::mcap::{choose_topic, record_limit, topics, McapSource};
use vsphere::source::FrameSource;

/// The seeds' frames (fuzz/seeds/mcap_frames, written by scripts/fuzz-seeds.py).
const SIZE: (u32, u32) = (16, 12);

fuzz_target!(|data: &[u8]| {
    let _ = vsphere::ros2::Image::decode(data);
    let _ = vsphere::ros2::CompressedImage::decode(data);
    let _ = vsphere::ros2::TwistStamped::decode(data);
    thread_local! {
        static PATH: std::path::PathBuf = {
            let dir = std::env::temp_dir().join(format!("vsphere-fuzz-mcap-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("temp folder");
            dir.join("input.mcap")
        };
    }
    PATH.with(|path| {
        std::fs::write(path, data).expect("temp file");
        let files = [path.clone()];
        let Ok(found) = topics(&files, record_limit(SIZE.0, SIZE.1)) else {
            return;
        };
        for topic in found.iter().filter(|t| t.is_image()) {
            let chosen = choose_topic(path, &found, Some(&topic.name)).expect("an image topic");
            assert_eq!(&chosen, topic);
            let Ok(mut source) = McapSource::open(path, Some(&topic.name), SIZE.0, SIZE.1) else {
                continue;
            };
            let mut frames = 0usize;
            while let Some(frame) = source.next_frame() {
                frames += 1;
                assert!(frames < 1 << 20, "a frame source that does not end");
                if let Ok(image) = &frame.image {
                    assert_eq!(image.dimensions(), SIZE);
                    assert!(frame.stamp.is_some(), "a decoded frame has its header's stamp");
                }
            }
            assert!(source.next_frame().is_none(), "frames after the end");
        }
    });
});
