//! What `vsphere` and its helper `vsphere-opencv` say to each other, one
//! text line per message (binary pixels follow a `frame` line). Both
//! sides use these types, so a message written is a message parsed.
//!
//! The helper first writes [`greeting`]; then, per command:
//!
//! | command | helper's standard input | helper's standard output |
//! |---|---|---|
//! | `decode PATH` | nothing | [`Decoded`] lines: `opened`, then per frame `frame W H MS` and W·H grey bytes (or `bad WHY`), then `end`; `error WHY` instead when it cannot go on |
//! | `encode PATH FPS W H FOURCC` | frames of W·H·3 bytes (BGR), then end of file | [`Encoded`] lines: `ready` (or `error WHY`), then `done N` (or `error WHY`) |
//! | `omnidir` | one [`super::omnidir::Request`] as JSON | `result` and the JSON of [`super::omnidir::Solution`] on the same line, or `error WHY` |

/// The first line the helper writes: its name and the version of these
/// formats, which both sides must share.
pub fn greeting() -> String {
    format!(
        "{} wire 1 vsphere {}",
        super::HELPER,
        env!("CARGO_PKG_VERSION")
    )
}

/// `why` on one line, so that it fits a message.
fn one_line(why: &str) -> String {
    why.replace(['\r', '\n'], " ")
}

/// The line `error WHY`.
pub fn error_line(why: &str) -> String {
    format!("error {}", one_line(why))
}

/// The `WHY` of an `error WHY` line.
pub fn error_of(line: &str) -> Option<&str> {
    line.strip_prefix("error ")
}

/// A line of `decode`'s output.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    /// The video is open; it announces `frames` frames, when its container
    /// says.
    Opened {
        /// The container's frame count.
        frames: Option<usize>,
    },
    /// A frame of `width` × `height` grey bytes follows, shown at `ms`
    /// milliseconds from the start when the container stamps it.
    Frame {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Presentation time (ms).
        ms: Option<f64>,
    },
    /// A frame was decoded but cannot be given as 8-bit grey: why.
    Bad(String),
    /// No more frames.
    End,
    /// The helper cannot go on: why.
    Error(String),
}

impl Decoded {
    /// The line (without its newline).
    pub fn line(&self) -> String {
        let optional = |v: Option<String>| v.unwrap_or_else(|| "-".into());
        match self {
            Self::Opened { frames } => {
                format!("opened {}", optional(frames.map(|n| n.to_string())))
            }
            Self::Frame { width, height, ms } => format!(
                "frame {width} {height} {}",
                optional(ms.map(|ms| ms.to_string()))
            ),
            Self::Bad(why) => format!("bad {}", one_line(why)),
            Self::End => "end".into(),
            Self::Error(why) => error_line(why),
        }
    }

    /// Parse a line (without its newline); the error names what is wrong.
    pub fn parse(line: &str) -> Result<Self, String> {
        let bad = || format!("unexpected line `{line}`");
        let (word, rest) = line.split_once(' ').unwrap_or((line, ""));
        let optional =
            |s: &str| -> Result<Option<String>, String> { Ok((s != "-").then(|| s.to_string())) };
        match word {
            "opened" => {
                let frames = optional(rest)?
                    .map(|n| n.parse::<usize>().map_err(|_| bad()))
                    .transpose()?;
                Ok(Self::Opened { frames })
            }
            "frame" => {
                let fields: Vec<&str> = rest.split(' ').collect();
                let [w, h, ms] = fields[..] else {
                    return Err(bad());
                };
                let ms = optional(ms)?
                    .map(|ms| ms.parse::<f64>().map_err(|_| bad()))
                    .transpose()?;
                Ok(Self::Frame {
                    width: w.parse().map_err(|_| bad())?,
                    height: h.parse().map_err(|_| bad())?,
                    ms,
                })
            }
            "bad" => Ok(Self::Bad(rest.into())),
            "end" if rest.is_empty() => Ok(Self::End),
            "error" => Ok(Self::Error(rest.into())),
            _ => Err(bad()),
        }
    }
}

/// A line of `encode`'s output.
#[derive(Debug, Clone, PartialEq)]
pub enum Encoded {
    /// The file is open for frames.
    Ready,
    /// The file is closed, with this many frames.
    Done(usize),
    /// The helper cannot go on: why.
    Error(String),
}

impl Encoded {
    /// The line (without its newline).
    pub fn line(&self) -> String {
        match self {
            Self::Ready => "ready".into(),
            Self::Done(n) => format!("done {n}"),
            Self::Error(why) => error_line(why),
        }
    }

    /// Parse a line (without its newline).
    pub fn parse(line: &str) -> Result<Self, String> {
        let bad = || format!("unexpected line `{line}`");
        match line.split_once(' ').unwrap_or((line, "")) {
            ("ready", "") => Ok(Self::Ready),
            ("done", n) => n.parse().map(Self::Done).map_err(|_| bad()),
            ("error", why) => Ok(Self::Error(why.into())),
            _ => Err(bad()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decoded_lines_round_trip() {
        let cases = [
            Decoded::Opened { frames: Some(240) },
            Decoded::Opened { frames: None },
            Decoded::Frame {
                width: 1304,
                height: 1022,
                ms: Some(33.366_666_666_666_67),
            },
            Decoded::Frame {
                width: 1,
                height: 2,
                ms: None,
            },
            Decoded::Bad("frame 3: 2 channels".into()),
            Decoded::End,
            Decoded::Error("OpenCV's FFmpeg cannot open it".into()),
        ];
        for case in cases {
            let line = case.line();
            assert!(!line.contains('\n'), "{line}");
            assert_eq!(Decoded::parse(&line), Ok(case), "{line}");
        }
        // A time stamp survives to the last bit.
        let ms = 1.0 / 3.0;
        let line = Decoded::Frame {
            width: 1,
            height: 1,
            ms: Some(ms),
        }
        .line();
        let Ok(Decoded::Frame { ms: Some(back), .. }) = Decoded::parse(&line) else {
            panic!("{line}");
        };
        assert_eq!(back.to_bits(), ms.to_bits());
    }

    #[test]
    fn encoded_lines_round_trip() {
        for case in [
            Encoded::Ready,
            Encoded::Done(17),
            Encoded::Error("cannot write".into()),
        ] {
            assert_eq!(Encoded::parse(&case.line()), Ok(case));
        }
    }

    #[test]
    fn messages_stay_on_one_line() {
        let line = Decoded::Error("OpenCV(4.6.0) error:\nline two\r\n".into()).line();
        assert_eq!(line, "error OpenCV(4.6.0) error: line two  ");
        assert_eq!(error_of(&line), Some("OpenCV(4.6.0) error: line two  "));
    }

    #[test]
    fn malformed_lines_are_errors_that_quote_them() {
        for line in [
            "",
            "frame 10 20",
            "frame 10 x -",
            "frame -1 20 -",
            "frame 10 20 fast",
            "opened many",
            "end now",
            "hello",
        ] {
            let err = Decoded::parse(line).unwrap_err();
            assert!(err.contains(&format!("`{line}`")), "{err}");
        }
        for line in ["", "done", "done -3", "ready now", "frame 1 1 -"] {
            assert!(Encoded::parse(line).is_err(), "{line}");
        }
    }
}
