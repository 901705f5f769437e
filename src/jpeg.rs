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
//!
//! [`lossy_luma`] is what baseline JPEG makes of a grey image, the way the
//! renderer's sensor compresses its frames: the encoder's lossy step and
//! this decoder's, without the entropy coding between them (lossless, so
//! nothing is lost by leaving it out).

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

/// The luminance quantisation table of ITU-T T.81 Annex K (Table K.1),
/// row-major (row: vertical frequency), the table libjpeg and the
/// encoders that follow it scale by quality.
const ANNEX_K_LUMA: [u16; 64] = [
    16, 11, 10, 16, 24, 40, 51, 61, //
    12, 12, 14, 19, 26, 58, 60, 55, //
    14, 13, 16, 24, 40, 57, 69, 56, //
    14, 17, 22, 29, 51, 87, 80, 62, //
    18, 22, 37, 56, 68, 109, 103, 77, //
    24, 35, 55, 64, 81, 104, 113, 92, //
    49, 64, 78, 87, 103, 121, 120, 101, //
    72, 92, 95, 98, 112, 100, 103, 99,
];

/// The luminance quantisation steps of baseline JPEG at `quality` (1..=100,
/// clamped), row-major: the Annex K table scaled as libjpeg scales it
/// (by 5000 / q % below quality 50, by 200 − 2q % from 50), rounded to
/// nearest and kept within 1..=255 for 8-bit tables: the steps
/// libjpeg-turbo and the `image` crate's encoder write
/// (`the_quantisation_steps_are_those_encoders_write`).
pub fn luma_quantization(quality: u8) -> [u16; 64] {
    let q = u32::from(quality.clamp(1, 100));
    let percent = if q < 50 { 5000 / q } else { 200 - 2 * q };
    ANNEX_K_LUMA.map(|step| ((u32::from(step) * percent + 50) / 100).clamp(1, 255) as u16)
}

/// The 8-point DCT of T.81 A.3.3 as a matrix: `basis[u][x]` = C(u)/2 ·
/// cos((2x + 1)uπ/16), C(0) = 1/√2 and 1 otherwise, so that a block's
/// coefficients are `basis · block · basisᵀ`.
fn dct_basis() -> [[f32; 8]; 8] {
    std::array::from_fn(|u| {
        let c = if u == 0 {
            std::f64::consts::FRAC_1_SQRT_2
        } else {
            1.0
        };
        std::array::from_fn(|x| {
            let angle = (2 * x + 1) as f64 * u as f64 * std::f64::consts::PI / 16.0;
            (0.5 * c * angle.cos()) as f32
        })
    })
}

/// `x` rounded to the nearest integer, halves away from zero, without the
/// library call `f32::round` is on baseline x86-64 (|x| < 2³¹ here: DCT
/// coefficients of 8-bit samples are within ±2048).
#[inline]
fn round_to_int(x: f32) -> i32 {
    let magnitude = (x.abs() + 0.5) as i32;
    if x < 0.0 {
        -magnitude
    } else {
        magnitude
    }
}

/// The `width` × `height` grey image `pixels` (row-major) after baseline
/// JPEG at `quality` (1..=100, clamped) and back: each 8 × 8 block of the
/// image's grid (those on the right and bottom edges completed by
/// repeating the last column and row, as encoders complete them) shifted
/// by −128, transformed by the exact DCT (T.81 A.3.3, in f32), each
/// coefficient divided by its step of [`luma_quantization`] and rounded
/// to nearest, multiplied back, and restored by this module's inverse DCT
/// (AprilTag's decoder's integer rounding). Encoders differ from this in
/// their DCT's arithmetic: libjpeg-turbo's round trip differs from it on
/// about a fifth of the pixels, by at most 5 grey levels at quality 90
/// (`the_lossy_step_is_what_libjpeg_makes`). Each block is a function of
/// its own pixels alone. A `pixels` of another length than
/// `width × height` is returned unchanged.
pub fn lossy_luma(pixels: &[u8], width: usize, height: usize, quality: u8) -> Vec<u8> {
    if pixels.len() != width * height || pixels.is_empty() {
        return pixels.to_vec();
    }
    let steps = luma_quantization(quality);
    let inverse = steps.map(|s| 1.0 / f32::from(s));
    let basis = dct_basis();
    // basis_t[x][u] = basis[u][x]: the row pass adds each sample times a
    // row of it into the block row's 8 coefficients, as the column pass
    // adds rows (the order of the sums; no faster than sums of products,
    // 0.938 against 0.940 ms for 376 × 368 px).
    let basis_t: [[f32; 8]; 8] = std::array::from_fn(|x| std::array::from_fn(|u| basis[u][x]));
    let mut out = vec![0u8; pixels.len()];
    let mut restored = [0u8; 64];
    for by in (0..height).step_by(8) {
        for bx in (0..width).step_by(8) {
            // The block, level-shifted; its rows' DCT, then the columns'.
            let mut rows = [[0f32; 8]; 8];
            for (y, row) in rows.iter_mut().enumerate() {
                let line = &pixels[(by + y).min(height - 1) * width..][..width];
                for (x, b) in basis_t.iter().enumerate() {
                    let sample = f32::from(line[(bx + x).min(width - 1)]) - 128.0;
                    for (r, b) in row.iter_mut().zip(b) {
                        *r += sample * b;
                    }
                }
            }
            let mut coefficients = [0i32; 64];
            for (v, basis_v) in basis.iter().enumerate() {
                let mut f = [0f32; 8];
                for (b, row) in basis_v.iter().zip(&rows) {
                    for (f, r) in f.iter_mut().zip(row) {
                        *f += b * r;
                    }
                }
                for (u, f) in f.into_iter().enumerate() {
                    let k = v * 8 + u;
                    coefficients[k] = round_to_int(f * inverse[k]) * i32::from(steps[k]);
                }
            }
            idct(&mut coefficients, &mut restored, 8);
            let (bw, bh) = ((width - bx).min(8), (height - by).min(8));
            for (y, block_row) in restored.chunks_exact(8).take(bh).enumerate() {
                out[(by + y) * width + bx..][..bw].copy_from_slice(&block_row[..bw]);
            }
        }
    }
    out
}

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

    /// The oracle files (tests/data/jpeg, written by Pillow's libjpeg-turbo).
    fn oracle(name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/jpeg")
            .join(name)
    }

    /// The oracle's input image: its pixels, width and height.
    fn oracle_input() -> (Vec<u8>, usize, usize) {
        let image = image::open(oracle("input.pgm")).unwrap().to_luma8();
        let (w, h) = (image.width() as usize, image.height() as usize);
        assert_eq!((w, h), (203, 77));
        (image.into_raw(), w, h)
    }

    /// The `image` crate's baseline JPEG of `pixels` at `quality`.
    fn image_crate_file(pixels: &[u8], width: usize, height: usize, quality: u8) -> Vec<u8> {
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
            .encode(
                pixels,
                width as u32,
                height as u32,
                image::ExtendedColorType::L8,
            )
            .unwrap();
        out
    }

    /// The first quantisation table of a JPEG file, row-major.
    fn first_table(file: &[u8]) -> [u16; 64] {
        let at = file
            .windows(2)
            .position(|w| w == [0xFF, 0xDB])
            .expect("a DQT segment");
        // Length (2 bytes), precision and id (1), 64 steps in zigzag order.
        assert_eq!(file[at + 4] >> 4, 0, "8-bit steps");
        let mut table = [0u16; 64];
        for (k, &step) in file[at + 5..at + 5 + 64].iter().enumerate() {
            table[NATURAL[k]] = u16::from(step);
        }
        table
    }

    /// The steps are those libjpeg-turbo (Pillow's files) and the `image`
    /// crate's encoder write, and at quality 50 the Annex K table itself.
    #[test]
    fn the_quantisation_steps_are_those_encoders_write() {
        let (pixels, _, _) = oracle_input();
        for quality in [50, 90, 95] {
            let file = std::fs::read(oracle(&format!("pillow-q{quality}.jpg"))).unwrap();
            assert_eq!(
                luma_quantization(quality),
                first_table(&file),
                "Pillow, quality {quality}"
            );
        }
        for quality in [1, 10, 25, 49, 50, 51, 75, 90, 95, 100] {
            assert_eq!(
                luma_quantization(quality),
                first_table(&image_crate_file(&pixels[..64], 8, 8, quality)),
                "image crate, quality {quality}"
            );
        }
        assert_eq!(luma_quantization(50), ANNEX_K_LUMA);
        assert_eq!(luma_quantization(100), [1; 64]);
        assert_eq!(luma_quantization(0), luma_quantization(1));
        // Table K.1's first row and last entry, as printed in T.81.
        assert_eq!(&ANNEX_K_LUMA[..8], &[16, 11, 10, 16, 24, 40, 51, 61]);
        assert_eq!(ANNEX_K_LUMA[63], 99);
    }

    /// The basis is orthonormal (the DCT is the identity's inverse up to
    /// f32 rounding) and its first row is flat at 1/(2√2).
    #[test]
    fn the_dct_basis_is_orthonormal() {
        let basis = dct_basis();
        for (i, a) in basis.iter().enumerate() {
            for (j, b) in basis.iter().enumerate() {
                let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((dot - expected).abs() < 1e-6, "rows {i}, {j}: {dot}");
            }
        }
        assert!(basis[0]
            .iter()
            .all(|&b| (b - 0.5 * std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-7));
    }

    /// Largest absolute difference, share of pixels that differ, RMS
    /// difference; a length mismatch fails.
    fn compare(a: &[u8], b: &[u8]) -> (i32, f64, f64) {
        assert_eq!(a.len(), b.len());
        let d: Vec<i32> = a
            .iter()
            .zip(b)
            .map(|(&x, &y)| (i32::from(x) - i32::from(y)).abs())
            .collect();
        let n = d.len() as f64;
        let largest = d.iter().copied().max().unwrap_or(i32::MAX);
        let share = d.iter().filter(|&&v| v > 0).count() as f64 / n;
        let rms = (d.iter().map(|&v| f64::from(v * v)).sum::<f64>() / n).sqrt();
        (largest, share, rms)
    }

    /// The lossy step against libjpeg-turbo (Pillow's files, decoded by
    /// this module's decoder; Pillow's own decoding differs from it by one
    /// grey level on 1–2% of the pixels): they differ by the encoders' DCT
    /// arithmetic only, on about a fifth of the pixels, by at most 5 grey
    /// levels (RMS 0.66 at quality 90, where the loss itself is 2.74), and
    /// are closer than the `image` crate's encoder is to libjpeg-turbo
    /// (RMS 1.14 at quality 90: it truncates each coefficient before
    /// rounding).
    #[test]
    fn the_lossy_step_is_what_libjpeg_makes() {
        let (pixels, w, h) = oracle_input();
        for quality in [50, 90, 95] {
            let file = std::fs::read(oracle(&format!("pillow-q{quality}.jpg"))).unwrap();
            let libjpeg = decode_luma(&file).unwrap().into_raw();
            let ours = lossy_luma(&pixels, w, h, quality);
            let (largest, share, rms) = compare(&ours, &libjpeg);
            let (_, _, loss) = compare(&libjpeg, &pixels);
            let image_crate = decode_luma(&image_crate_file(&pixels, w, h, quality))
                .unwrap()
                .into_raw();
            let (_, _, image_crate_rms) = compare(&image_crate, &libjpeg);
            let (ours_loss, changed, _) = compare(&ours, &pixels);
            assert!(
                rms < 0.15 * loss.max(6.0) && rms < 0.7 * image_crate_rms && share < 0.3,
                "quality {quality}: largest {largest}, share {share}, RMS {rms} \
                 (loss {loss}, image crate {image_crate_rms})"
            );
            if quality >= 90 {
                assert!(largest <= 6, "quality {quality}: largest {largest}");
            }
            // And the loss is a loss, of libjpeg's size.
            assert!(
                changed > 0.5 && ours_loss > 2,
                "quality {quality}: {changed}"
            );
        }
    }

    /// Each block depends on its own pixels only: a block cut out of the
    /// image (edges completed the same way where it is on them) comes out
    /// as in the whole image; flat blocks come back flat, at their DC's
    /// quantised level; a length that is not the size's comes back
    /// unchanged.
    #[test]
    fn the_lossy_step_works_block_by_block() {
        let (pixels, w, h) = oracle_input();
        let whole = lossy_luma(&pixels, w, h, 90);
        for (x0, y0, bw, bh) in [(0, 0, 16, 8), (40, 24, 24, 16), (200, 72, 3, 5)] {
            let crop: Vec<u8> = (y0..y0 + bh)
                .flat_map(|y| pixels[y * w + x0..y * w + x0 + bw].to_vec())
                .collect();
            let part = lossy_luma(&crop, bw, bh, 90);
            for y in 0..bh {
                assert_eq!(
                    &part[y * bw..(y + 1) * bw],
                    &whole[(y0 + y) * w + x0..(y0 + y) * w + x0 + bw],
                    "block at ({x0}, {y0}), row {y}"
                );
            }
        }
        assert_ne!(whole, pixels);
        // A flat block keeps only its DC, quantised: at quality 20 the step
        // is 16 × 250 % = 40, and 8 × (77 − 128) = −408 becomes −400, so
        // 128 − 400 / 8 = 78.
        assert_eq!(luma_quantization(20)[0], 40);
        assert_eq!(lossy_luma(&[77; 64 * 3], 24, 8, 20), vec![78; 64 * 3]);
        assert_eq!(lossy_luma(&[128; 64], 8, 8, 20), vec![128; 64]);
        assert_eq!(lossy_luma(&[1, 2, 3], 2, 2, 90), vec![1, 2, 3]);
        assert!(lossy_luma(&[], 0, 0, 90).is_empty());
    }

    #[test]
    fn rounding_to_int_is_to_nearest_halves_away() {
        for (x, r) in [
            (0.0, 0),
            (0.49, 0),
            (0.5, 1),
            (-0.5, -1),
            (-0.49, 0),
            (2.5, 3),
            (-2.5, -3),
            (-7.6, -8),
            (1000.2, 1000),
        ] {
            assert_eq!(round_to_int(x), r, "{x}");
        }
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
