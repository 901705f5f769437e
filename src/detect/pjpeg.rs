//! JPEG decoded as AprilTag's own tools decode it: pjpeg, the baseline
//! decoder in the AprilTag library vsphere links (common/pjpeg.c), luma
//! channel only. `apriltag_demo` and AprilTag's test harness read their
//! photos this way; its IDCT rounds differently from zune-jpeg's (vsphere's
//! reader, [`crate::sequence::read_grey`]), by one grey level here and
//! there, which moves detected corners by up to about 0.1 px. `vsphere
//! detect --jpeg-decoder apriltag` uses it to reproduce AprilTag's numbers
//! to their last digit.
//!
//! pjpeg is C that trusts its input (it asserts and allocates from header
//! fields), so a file reaches it only once zune-jpeg has decoded it whole
//! at the same size, and only if it is baseline (pjpeg's one mode).

use crate::render::GrayImage;
use std::ffi::c_int;

#[repr(C)]
struct ImageU8 {
    width: i32,
    height: i32,
    stride: i32,
    buf: *mut u8,
}

#[repr(C)]
struct Component {
    width: u32,
    height: u32,
    stride: u32,
    data: *mut u8,
    id: u8,
    hv: u8,
    scalex: u8,
    scaley: u8,
    tq: u8,
    tda: u8,
}

#[repr(C)]
struct Pjpeg {
    error: c_int,
    width: u32,
    height: u32,
    ncomponents: c_int,
    components: *mut Component,
}

extern "C" {
    fn pjpeg_create_from_buffer(
        buf: *mut u8,
        len: c_int,
        flags: u32,
        error: *mut c_int,
    ) -> *mut Pjpeg;
    fn pjpeg_to_u8_baseline(pj: *mut Pjpeg) -> *mut ImageU8;
    fn pjpeg_destroy(pj: *mut Pjpeg);
    fn image_u8_destroy(im: *mut ImageU8);
}

/// Whether the JPEG's first frame header is baseline (SOF0).
pub fn is_baseline(bytes: &[u8]) -> bool {
    let mut i = 2; // after SOI
    while i + 4 <= bytes.len() {
        if bytes[i] != 0xFF {
            return false;
        }
        let marker = bytes[i + 1];
        match marker {
            0xC0 => return true,
            0xC1..=0xCF if ![0xC4, 0xC8, 0xCC].contains(&marker) => return false,
            0xD8 | 0x01 | 0xFF => i += if marker == 0xFF { 1 } else { 2 },
            _ => {
                let len = usize::from(u16::from_be_bytes([bytes[i + 2], bytes[i + 3]]));
                i += 2 + len;
            }
        }
    }
    false
}

/// `bytes` without the metadata segments before the scan (APP1–APP15,
/// COM), which pjpeg skips but reports on standard output ("Unknown
/// marker"), where `detect` writes its rows; they hold nothing it decodes.
fn without_metadata(bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes[..2.min(bytes.len())].to_vec();
    let mut i = 2;
    while i + 4 <= bytes.len() && bytes[i] == 0xFF {
        let marker = bytes[i + 1];
        if marker == 0xDA || marker == 0xD8 || marker == 0xFF {
            break;
        }
        let end = (i + 2 + usize::from(u16::from_be_bytes([bytes[i + 2], bytes[i + 3]])))
            .min(bytes.len());
        if !matches!(marker, 0xE1..=0xEF | 0xFE) {
            out.extend_from_slice(&bytes[i..end]);
        }
        i = end;
    }
    out.extend_from_slice(&bytes[i.min(bytes.len())..]);
    out
}

/// The luma channel of the JPEG `bytes`, as pjpeg decodes it.
pub fn decode(bytes: &[u8]) -> Result<GrayImage, String> {
    // zune-jpeg first: a file it cannot decode whole never reaches the C.
    let checked = crate::sequence::decode_grey(bytes, None)?;
    if !bytes.starts_with(&[0xFF, 0xD8]) || !is_baseline(bytes) {
        return Err("AprilTag's JPEG decoder reads baseline JPEGs only (this one is progressive or not a JPEG)".into());
    }
    let mut copy = without_metadata(bytes);
    let len = c_int::try_from(copy.len()).map_err(|_| "a JPEG over 2 GB".to_string())?;
    let mut error: c_int = 0;
    // SAFETY: `copy` outlives the call and is `len` bytes long; pjpeg reads
    // it and keeps no pointer into it. Every pointer it returns is checked
    // for null, the component's size is checked before
    // pjpeg_to_u8_baseline (which asserts it), the image is read within
    // width × height at its stride, and both are freed once.
    unsafe {
        let pj = pjpeg_create_from_buffer(copy.as_mut_ptr(), len, 0, &mut error);
        if pj.is_null() {
            return Err(format!("AprilTag's JPEG decoder failed (error {error})"));
        }
        let result = (|| {
            let p = &*pj;
            if error != 0 || p.error != 0 || p.ncomponents < 1 || p.components.is_null() {
                return Err(format!("AprilTag's JPEG decoder failed (error {error})"));
            }
            let luma = &*p.components;
            if (p.width, p.height) != checked.dimensions()
                || luma.width < p.width
                || luma.height < p.height
                || luma.data.is_null()
            {
                return Err(format!(
                    "AprilTag's JPEG decoder reads {}×{} px where zune-jpeg reads {}×{}",
                    p.width,
                    p.height,
                    checked.width(),
                    checked.height()
                ));
            }
            let im = pjpeg_to_u8_baseline(pj);
            if im.is_null() {
                return Err("AprilTag's JPEG decoder gave no image".into());
            }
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
            GrayImage::from_raw(w as u32, h as u32, pixels)
                .ok_or_else(|| "pixel buffer".to_string())
        })();
        pjpeg_destroy(pj);
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baseline_and_progressive_frames_are_told_apart() {
        // SOI, an APP0 segment of length 4, then SOF0 or SOF2.
        let head = [0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x04, 0x00, 0x00];
        let with = |sof: u8| [&head[..], &[0xFF, sof, 0x00, 0x02]].concat();
        assert!(is_baseline(&with(0xC0)));
        assert!(!is_baseline(&with(0xC2)));
        assert!(!is_baseline(&head));
        assert!(decode(b"not a jpeg").is_err());
        // APP13 and COM go, APP0 and the frame header stay.
        let file = [
            &head[..],
            &[0xFF, 0xED, 0x00, 0x03, 0x07],
            &[0xFF, 0xFE, 0x00, 0x02],
            &[0xFF, 0xC0, 0x00, 0x02, 0xFF, 0xDA, 0x01],
        ]
        .concat();
        let expected = [&head[..], &[0xFF, 0xC0, 0x00, 0x02, 0xFF, 0xDA, 0x01]].concat();
        assert_eq!(without_metadata(&file), expected);
    }
}
