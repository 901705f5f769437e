//! `vsphere-opencv`: OpenCV's videoio and ccalib for `vsphere`, in a
//! process of their own (see `vsphere::opencv_child` for why and for what
//! the two say to each other). Not meant to be run by hand: `vsphere`
//! starts it.
//!
//! Exit status: 0 when done, 1 when OpenCV or a pipe fails (the last line
//! on standard output says why), 2 for a usage error.

use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::opencv_child::wire;

mod omnidir;
mod video;

/// OpenCV's videoio and omnidir, run for vsphere.
#[derive(Parser)]
#[command(name = "vsphere-opencv", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Decode a video's frames as grey onto standard output.
    Decode {
        /// The video file.
        path: PathBuf,
    },
    /// Encode BGR frames from standard input into a video file.
    Encode {
        /// The video file.
        path: PathBuf,
        /// Frames per second.
        fps: f64,
        /// Frame width (px).
        width: u32,
        /// Frame height (px).
        height: u32,
        /// The codec's four characters.
        fourcc: String,
    },
    /// `cv::omnidir::calibrate` on the JSON request on standard input.
    Omnidir,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::with_capacity(1 << 20, stdout.lock());
    if writeln!(out, "{}", wire::greeting())
        .and_then(|()| out.flush())
        .is_err()
    {
        return ExitCode::FAILURE;
    }
    let result = match cli.command {
        Command::Decode { path } => video::decode(&path, &mut out),
        Command::Encode {
            path,
            fps,
            width,
            height,
            fourcc,
        } => video::encode(&path, fps, (width, height), &fourcc, &mut out),
        Command::Omnidir => omnidir::calibrate(&mut out),
    };
    match result {
        Ok(()) => match out.flush() {
            Ok(()) => ExitCode::SUCCESS,
            Err(_) => ExitCode::FAILURE,
        },
        Err(why) => {
            let _ = writeln!(out, "{}", wire::error_line(&why));
            let _ = out.flush();
            ExitCode::FAILURE
        }
    }
}
