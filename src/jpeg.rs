//! A baseline JPEG decoder for the luma channel that rounds as AprilTag's
//! own tools do, in safe Rust. Pure: no I/O.
//!
//! `apriltag_demo` and AprilTag's test harness decode their photos with the
//! library's baseline decoder, whose inverse DCT is the integer
//! Chen–Wang algorithm with 11-bit constants (Wᵢ = 2048·√2·cos(iπ/16),
//! rounded), as in the MPEG reference decoder. zune-jpeg (vsphere's reader,
//! [`crate::sequence::read_grey`]) rounds differently, by one grey level
//! here and there, which moves detected corners by up to about 0.1 px.
//! This decoder gives the same pixels as AprilTag's, so `vsphere detect
//! --jpeg-decoder apriltag` reproduces AprilTag's reference detections to
//! their last digit. AprilTag's C decoder itself is not used: it reads and
//! writes past its tables on corrupt data (an AC run length it never
//! bounds), which this one refuses.
//!
//! Scope: baseline and extended sequential Huffman JPEG (SOF0, SOF1) with
//! 8-bit samples, one interleaved scan (or one component), restart
//! intervals; the first component (Y) is decoded, the others only parsed.
//! Progressive, arithmetic-coded and 12-bit files are refused.

use crate::render::GrayImage;
use thiserror::Error;

/// Why a JPEG cannot be decoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("JPEG at byte {offset}: {message}")]
pub struct JpegError {
    /// Where in the file.
    pub offset: usize,
    /// What is wrong.
    pub message: String,
}

fn fail<T>(offset: usize, message: impl Into<String>) -> Result<T, JpegError> {
    Err(JpegError {
        offset,
        message: message.into(),
    })
}

/// Zigzag index → row-major index in an 8 × 8 block.
const NATURAL: [usize; 64] = {
    let mut order = [0; 64];
    let (mut r, mut c) = (0i32, 0i32);
    let mut k = 0;
    while k < 64 {
        order[k] = (r * 8 + c) as usize;
        // Up-right on even diagonals, down-left on odd ones.
        if (r + c) % 2 == 0 {
            if c == 7 {
                r += 1;
            } else if r == 0 {
                c += 1;
            } else {
                r -= 1;
                c += 1;
            }
        } else if r == 7 {
            c += 1;
        } else if c == 0 {
            r += 1;
        } else {
            r += 1;
            c -= 1;
        }
        k += 1;
    }
    order
};

/// The largest image side decoded (px), and the largest pixel count.
const MAX_SIDE: usize = 16384;
const MAX_PIXELS: usize = 64 << 20;

/// A canonical Huffman table (JPEG Annex C), decoded a bit at a time.
#[derive(Clone, Default)]
struct Huffman {
    /// Codes of each length 1..=16.
    counts: [u16; 17],
    /// The symbols, in code order.
    symbols: Vec<u8>,
}

#[derive(Clone, Copy)]
struct Component {
    id: u8,
    h: usize,
    v: usize,
    quant: usize,
    dc: usize,
    ac: usize,
}

/// The entropy-coded bits of one restart interval, unstuffed.
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    buffer: u32,
    count: u32,
}

impl Bits<'_> {
    fn bit(&mut self) -> u32 {
        if self.count == 0 {
            // Past the end: zeros (only a damaged file gets here).
            self.buffer = u32::from(self.data.get(self.pos).copied().unwrap_or(0));
            self.pos += 1;
            self.count = 8;
        }
        self.count -= 1;
        (self.buffer >> self.count) & 1
    }

    fn bits(&mut self, n: u32) -> u32 {
        (0..n).fold(0, |v, _| (v << 1) | self.bit())
    }

    fn symbol(&mut self, table: &Huffman) -> Option<u8> {
        let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
        for len in 1..=16 {
            code |= self.bit() as i32;
            let count = i32::from(table.counts[len]);
            if code - first < count {
                return table.symbols.get((index + code - first) as usize).copied();
            }
            index += count;
            first = (first + count) << 1;
            code <<= 1;
        }
        None
    }

    /// A coefficient of `size` bits, sign-extended (JPEG's EXTEND).
    fn value(&mut self, size: u32) -> i32 {
        if size == 0 {
            return 0;
        }
        let v = self.bits(size) as i32;
        if v < 1 << (size - 1) {
            v - (1 << size) + 1
        } else {
            v
        }
    }
}

/// One pass of the Chen–Wang butterfly over 8 values `x[i·stride]`: the
/// row pass (`column == false`) keeps 8 more bits of precision, the column
/// pass rounds and shifts them away.
fn chen_wang(x: [i32; 8], column: bool) -> [i32; 8] {
    const W1: i32 = 2841;
    const W2: i32 = 2676;
    const W3: i32 = 2408;
    const W5: i32 = 1609;
    const W6: i32 = 1108;
    const W7: i32 = 565;
    let (pre, bias, round, post) = if column {
        (8, 8192, 4, 3)
    } else {
        (11, 128, 0, 0)
    };
    let m = |a: i32, b: i32| a.wrapping_mul(b);
    let even0 = (x[0] << pre).wrapping_add(bias);
    let even1 = x[4] << pre;
    let odd_a = m(W7, x[1].wrapping_add(x[7])).wrapping_add(round);
    let o1 = (odd_a.wrapping_add(m(W1 - W7, x[1]))) >> post;
    let o7 = (odd_a.wrapping_sub(m(W1 + W7, x[7]))) >> post;
    let odd_b = m(W3, x[5].wrapping_add(x[3])).wrapping_add(round);
    let o5 = (odd_b.wrapping_sub(m(W3 - W5, x[5]))) >> post;
    let o3 = (odd_b.wrapping_sub(m(W3 + W5, x[3]))) >> post;
    let sum = even0.wrapping_add(even1);
    let diff = even0.wrapping_sub(even1);
    let rot = m(W6, x[2].wrapping_add(x[6])).wrapping_add(round);
    let e6 = (rot.wrapping_sub(m(W2 + W6, x[6]))) >> post;
    let e2 = (rot.wrapping_add(m(W2 - W6, x[2]))) >> post;
    let a = o1.wrapping_add(o5);
    let b = o1.wrapping_sub(o5);
    let c = o7.wrapping_add(o3);
    let d = o7.wrapping_sub(o3);
    let p = sum.wrapping_add(e2);
    let q = sum.wrapping_sub(e2);
    let r = diff.wrapping_add(e6);
    let s = diff.wrapping_sub(e6);
    let u = (m(181, b.wrapping_add(d)).wrapping_add(128)) >> 8;
    let w = (m(181, b.wrapping_sub(d)).wrapping_add(128)) >> 8;
    [
        p.wrapping_add(a),
        r.wrapping_add(u),
        s.wrapping_add(w),
        q.wrapping_add(c),
        q.wrapping_sub(c),
        s.wrapping_sub(w),
        r.wrapping_sub(u),
        p.wrapping_sub(a),
    ]
}

/// The inverse DCT of `block` (row-major, dequantised) into 8 × 8 pixels
/// at `out[..]` with row `stride`.
fn idct(block: &mut [i32; 64], out: &mut [u8], stride: usize) {
    for row in block.chunks_exact_mut(8) {
        if row[1..].iter().all(|&c| c == 0) {
            let dc = row[0] << 3;
            row.fill(dc);
            continue;
        }
        let x: [i32; 8] = row.try_into().unwrap_or([0; 8]);
        let y = chen_wang(x, false);
        for (r, y) in row.iter_mut().zip(y) {
            *r = y >> 8;
        }
    }
    let clip = |v: i32| v.clamp(0, 255) as u8;
    for col in 0..8 {
        let x: [i32; 8] = std::array::from_fn(|i| block[i * 8 + col]);
        let values: [u8; 8] = if x[1..].iter().all(|&c| c == 0) {
            [clip(((x[0].wrapping_add(32)) >> 6) + 128); 8]
        } else {
            chen_wang(x, true).map(|y| clip((y >> 14) + 128))
        };
        for (i, v) in values.into_iter().enumerate() {
            out[i * stride + col] = v;
        }
    }
}

fn u16_at(bytes: &[u8], at: usize) -> Result<usize, JpegError> {
    match bytes.get(at..at + 2) {
        Some(b) => Ok(usize::from(u16::from_be_bytes([b[0], b[1]]))),
        None => fail(at, "the file ends inside a segment"),
    }
}

/// The luma channel of a baseline JPEG, as AprilTag's decoder gives it.
pub fn decode_luma(bytes: &[u8]) -> Result<GrayImage, JpegError> {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return fail(0, "not a JPEG (no start-of-image marker)");
    }
    let mut quant = [[0i32; 64]; 4];
    let mut dc_tables: [Huffman; 4] = Default::default();
    let mut ac_tables: [Huffman; 4] = Default::default();
    let mut frame: Option<(usize, usize, Vec<Component>)> = None;
    let mut restart = 0usize;
    let mut at = 2;
    loop {
        // A marker: 0xFF, fill bytes, its code.
        if bytes.get(at) != Some(&0xFF) {
            return fail(at, "expected a marker");
        }
        while bytes.get(at) == Some(&0xFF) {
            at += 1;
        }
        let Some(&marker) = bytes.get(at) else {
            return fail(at, "the file ends before its image");
        };
        at += 1;
        if marker == 0xD9 {
            return fail(at, "the image ends before its scan");
        }
        let len = u16_at(bytes, at)?;
        let Some(segment) = bytes.get(at + 2..at + len.max(2)) else {
            return fail(at, format!("a segment of {len} bytes runs past the file"));
        };
        let segment_at = at + 2;
        at += len.max(2);
        match marker {
            0xDB => {
                let mut i = 0;
                while i < segment.len() {
                    let (precision, id) = (segment[i] >> 4, usize::from(segment[i] & 15));
                    let size = if precision == 0 { 1 } else { 2 };
                    let Some(values) = segment.get(i + 1..i + 1 + 64 * size) else {
                        return fail(segment_at + i, "a quantisation table is cut");
                    };
                    if id > 3 {
                        return fail(segment_at + i, format!("quantisation table {id}"));
                    }
                    for (k, q) in quant[id].iter_mut().enumerate() {
                        *q = if size == 1 {
                            i32::from(values[k])
                        } else {
                            i32::from(u16::from_be_bytes([values[2 * k], values[2 * k + 1]]))
                        };
                    }
                    i += 1 + 64 * size;
                }
            }
            0xC4 => {
                let mut i = 0;
                while i < segment.len() {
                    let (class, id) = (segment[i] >> 4, usize::from(segment[i] & 15));
                    let Some(counts) = segment.get(i + 1..i + 17) else {
                        return fail(segment_at + i, "a Huffman table is cut");
                    };
                    let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
                    let Some(symbols) = segment.get(i + 17..i + 17 + total) else {
                        return fail(segment_at + i, "a Huffman table's symbols are cut");
                    };
                    if id > 3 || class > 1 {
                        return fail(segment_at + i, format!("Huffman table {class}/{id}"));
                    }
                    let mut table = Huffman {
                        symbols: symbols.to_vec(),
                        ..Huffman::default()
                    };
                    for (l, &c) in counts.iter().enumerate() {
                        table.counts[l + 1] = u16::from(c);
                    }
                    if class == 0 {
                        dc_tables[id] = table;
                    } else {
                        ac_tables[id] = table;
                    }
                    i += 17 + total;
                }
            }
            0xC0 | 0xC1 => {
                if segment.len() < 6 || segment[0] != 8 {
                    return fail(segment_at, "only 8-bit samples are read");
                }
                let height = u16_at(segment, 1)?;
                let width = u16_at(segment, 3)?;
                let n = usize::from(segment[5]);
                if width == 0
                    || height == 0
                    || width.max(height) > MAX_SIDE
                    || width * height > MAX_PIXELS
                {
                    return fail(segment_at, format!("{width}×{height} px"));
                }
                let mut components = Vec::new();
                for c in 0..n {
                    let Some(spec) = segment.get(6 + 3 * c..9 + 3 * c) else {
                        return fail(segment_at, "a component is cut");
                    };
                    let (h, v) = (usize::from(spec[1] >> 4), usize::from(spec[1] & 15));
                    if !(1..=4).contains(&h) || !(1..=4).contains(&v) || spec[2] > 3 {
                        return fail(
                            segment_at,
                            format!("component {c}: sampling {h}×{v}, table {}", spec[2]),
                        );
                    }
                    components.push(Component {
                        id: spec[0],
                        h,
                        v,
                        quant: usize::from(spec[2]),
                        dc: 0,
                        ac: 0,
                    });
                }
                if components.is_empty() {
                    return fail(segment_at, "no component");
                }
                frame = Some((width, height, components));
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => {
                return fail(segment_at, format!("frame type 0x{marker:02X}: only baseline and sequential Huffman JPEGs are read"));
            }
            0xDD => restart = u16_at(segment, 0)?,
            0xDA => {
                let Some((width, height, mut components)) = frame.take() else {
                    return fail(segment_at, "a scan before the frame header");
                };
                let n = usize::from(*segment.first().unwrap_or(&0));
                let mut in_scan = Vec::new();
                for s in 0..n {
                    let Some(spec) = segment.get(1 + 2 * s..3 + 2 * s) else {
                        return fail(segment_at, "a scan component is cut");
                    };
                    let Some(c) = components.iter().position(|c| c.id == spec[0]) else {
                        return fail(
                            segment_at,
                            format!("scan component {} is not in the frame", spec[0]),
                        );
                    };
                    components[c].dc = usize::from(spec[1] >> 4) & 3;
                    components[c].ac = usize::from(spec[1] & 15) & 3;
                    in_scan.push(c);
                }
                if in_scan.first() != Some(&0) || (n != components.len() && components.len() > 1) {
                    return fail(
                        segment_at,
                        "only one scan with every component, interleaved, is read",
                    );
                }
                return decode_scan(
                    &bytes[at..],
                    at,
                    width,
                    height,
                    &components,
                    &in_scan,
                    &quant,
                    &dc_tables,
                    &ac_tables,
                    restart,
                );
            }
            _ => {} // APPn, COM and others: skipped.
        }
    }
}

/// The scan's entropy-coded data from `data` (at file offset `at`).
#[allow(clippy::too_many_arguments)]
fn decode_scan(
    data: &[u8],
    at: usize,
    width: usize,
    height: usize,
    components: &[Component],
    in_scan: &[usize],
    quant: &[[i32; 64]; 4],
    dc_tables: &[Huffman; 4],
    ac_tables: &[Huffman; 4],
    restart: usize,
) -> Result<GrayImage, JpegError> {
    // The restart intervals, unstuffed (0xFF 0x00 is 0xFF; RSTn splits).
    let (mut intervals, mut current): (Vec<Vec<u8>>, Vec<u8>) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < data.len() {
        let b = data[i];
        if b != 0xFF {
            current.push(b);
            i += 1;
            continue;
        }
        match data.get(i + 1) {
            Some(0x00) => {
                current.push(0xFF);
                i += 2;
            }
            Some(0xD0..=0xD7) => {
                intervals.push(std::mem::take(&mut current));
                i += 2;
            }
            Some(0xFF) => i += 1,
            _ => break,
        }
    }
    intervals.push(current);
    let (hmax, vmax) = components
        .iter()
        .fold((1, 1), |(h, v), c| (h.max(c.h), v.max(c.v)));
    let single = in_scan.len() == 1;
    let luma = components[0];
    let (mcus_x, mcus_y) = if single {
        // One component: its blocks in raster order, an MCU each.
        let w = (width * luma.h).div_ceil(hmax);
        let h = (height * luma.v).div_ceil(vmax);
        (w.div_ceil(8), h.div_ceil(8))
    } else {
        (width.div_ceil(8 * hmax), height.div_ceil(8 * vmax))
    };
    let (bw, bh) = if single { (1, 1) } else { (luma.h, luma.v) };
    let stride = mcus_x * bw * 8;
    let mut plane = vec![0u8; stride * mcus_y * bh * 8];
    let total = mcus_x * mcus_y;
    let per_interval = if restart == 0 { total } else { restart };
    let mut mcu = 0;
    for interval in &intervals {
        if mcu >= total {
            break;
        }
        let mut bits = Bits {
            data: interval,
            pos: 0,
            buffer: 0,
            count: 0,
        };
        let mut dc_pred = vec![0i32; components.len()];
        for _ in 0..per_interval.min(total - mcu) {
            let (mx, my) = (mcu % mcus_x, mcu / mcus_x);
            for &c in in_scan {
                let comp = components[c];
                let (h, v) = if single { (1, 1) } else { (comp.h, comp.v) };
                for sby in 0..v {
                    for sbx in 0..h {
                        let mut block = [0i32; 64];
                        let q = &quant[comp.quant];
                        let bad = |what: &str| JpegError {
                            offset: at,
                            message: format!("MCU {mcu}: {what} (damaged data)"),
                        };
                        let size = bits
                            .symbol(&dc_tables[comp.dc])
                            .ok_or_else(|| bad("a DC code no table has"))?;
                        if size > 11 {
                            return Err(bad("a DC difference over 11 bits"));
                        }
                        dc_pred[c] = dc_pred[c].wrapping_add(bits.value(u32::from(size)));
                        block[0] = dc_pred[c].wrapping_mul(q[0]);
                        let mut k = 1;
                        while k < 64 {
                            let rs = bits
                                .symbol(&ac_tables[comp.ac])
                                .ok_or_else(|| bad("an AC code no table has"))?;
                            let (run, size) = (usize::from(rs >> 4), u32::from(rs & 15));
                            if size == 0 {
                                if run != 15 {
                                    break; // end of block
                                }
                                k += 16;
                                continue;
                            }
                            k += run;
                            if k > 63 {
                                return Err(bad("an AC run past the block's end"));
                            }
                            block[NATURAL[k]] = bits.value(size).wrapping_mul(q[k]);
                            k += 1;
                        }
                        if c == 0 {
                            let x = (mx * bw + sbx) * 8;
                            let y = (my * bh + sby) * 8;
                            idct(&mut block, &mut plane[y * stride + x..], stride);
                        }
                    }
                }
            }
            mcu += 1;
        }
    }
    if mcu < total {
        return fail(at, format!("the scan ends after {mcu} of its {total} MCUs"));
    }
    let mut pixels = Vec::with_capacity(width * height);
    for row in plane.chunks_exact(stride).take(height) {
        pixels.extend_from_slice(&row[..width]);
    }
    GrayImage::from_raw(width as u32, height as u32, pixels).ok_or_else(|| JpegError {
        offset: at,
        message: "pixel buffer".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zigzag_order_is_the_standards() {
        assert_eq!(&NATURAL[..10], &[0, 1, 8, 16, 9, 2, 3, 10, 17, 24]);
        assert_eq!(NATURAL[63], 63);
        let mut sorted = NATURAL;
        sorted.sort_unstable();
        assert!(sorted.iter().enumerate().all(|(i, &n)| i == n));
    }

    /// A flat block of DC d decodes to 128 + d/8 everywhere (the DCT's
    /// scaling), through both the shortcut and the full butterfly.
    #[test]
    fn a_flat_block_is_its_dc_over_eight() {
        let mut block = [0i32; 64];
        block[0] = 80;
        let mut out = [0u8; 64];
        idct(&mut block, &mut out, 8);
        assert!(out.iter().all(|&v| v == 138), "{out:?}");
        // One AC coefficient: the rows ramp, left to right, symmetric about 128.
        let mut block = [0i32; 64];
        block[1] = 100;
        idct(&mut block, &mut out, 8);
        assert!(
            out[0] > out[7] && out[..8].windows(2).all(|w| w[0] >= w[1]),
            "{out:?}"
        );
        assert_eq!(u16::from(out[0]) + u16::from(out[7]), 256);
    }

    #[test]
    fn damaged_files_are_refused_with_where() {
        assert!(decode_luma(b"not a jpeg").is_err());
        let err = decode_luma(&[0xFF, 0xD8, 0xFF, 0xC2, 0x00, 0x08, 8, 0, 1, 0, 1, 1]).unwrap_err();
        assert!(err.message.contains("0xC2"), "{err}");
        let err = decode_luma(&[0xFF, 0xD8, 0xFF, 0xDB, 0x10, 0x00]).unwrap_err();
        assert!(err.message.contains("runs past the file"), "{err}");
    }
}
