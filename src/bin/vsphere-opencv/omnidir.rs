//! `omnidir`: `cv::omnidir::calibrate` (contrib ccalib, Mei's model) with
//! the skew held at 0, and k1, k2, p1, p2 held at 0 when asked.

use opencv::core::{Mat, Size, TermCriteria, TermCriteria_Type, Vec2d, Vec3d, Vector};
use opencv::prelude::*;
use std::io::{Read, Write};
use vsphere::opencv_child::omnidir::{Request, Solution};

/// Read the request from standard input, calibrate, write the solution.
pub fn calibrate(out: &mut impl Write) -> Result<(), String> {
    let mut json = String::new();
    std::io::stdin()
        .read_to_string(&mut json)
        .map_err(|e| format!("standard input: {e}"))?;
    let request: Request =
        serde_json::from_str(&json).map_err(|e| format!("the request is not one: {e}"))?;
    let solution = solve(&request).map_err(|e| format!("omnidir::calibrate: {}", e.message))?;
    let json = serde_json::to_string(&solution).map_err(|e| e.to_string())?;
    writeln!(out, "result {json}").map_err(|e| format!("standard output: {e}"))
}

fn solve(request: &Request) -> opencv::Result<Solution> {
    let mut object = Vector::<Mat>::new();
    let mut image = Vector::<Mat>::new();
    for (board, pixels) in request.board.iter().zip(&request.pixels) {
        // omnidir asserts CV_64FC3 and CV_64FC2, 1 × N each.
        let o: Vec<Vec3d> = board
            .iter()
            .map(|p| Vec3d::from([p[0], p[1], 0.0]))
            .collect();
        let i: Vec<Vec2d> = pixels.iter().map(|p| Vec2d::from([p[0], p[1]])).collect();
        object.push(Mat::from_slice(&o)?.try_clone()?);
        image.push(Mat::from_slice(&i)?.try_clone()?);
    }
    let mut flags = opencv::ccalib::CALIB_FIX_SKEW;
    if request.fix_distortion {
        flags |= opencv::ccalib::CALIB_FIX_K1
            | opencv::ccalib::CALIB_FIX_K2
            | opencv::ccalib::CALIB_FIX_P1
            | opencv::ccalib::CALIB_FIX_P2;
    }
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        i32::try_from(request.max_iterations).unwrap_or(i32::MAX),
        request.epsilon,
    )?;
    let (mut k, mut xi, mut d, mut idx) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let size = Size::new(request.width as i32, request.height as i32);
    opencv::ccalib::calibrate(
        &object, &image, size, &mut k, &mut xi, &mut d, &mut rvecs, &mut tvecs, flags, criteria,
        &mut idx,
    )?;
    let mut km = [[0.0; 3]; 3];
    for (i, row) in km.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = *k.at_2d::<f64>(i as i32, j as i32)?;
        }
    }
    let vector3 = |m: &Mat| -> opencv::Result<[f64; 3]> {
        Ok([*m.at::<f64>(0)?, *m.at::<f64>(1)?, *m.at::<f64>(2)?])
    };
    Ok(Solution {
        k: km,
        xi: *xi.at::<f64>(0)?,
        d: (0..d.total() as i32)
            .map(|i| d.at::<f64>(i).copied())
            .collect::<opencv::Result<_>>()?,
        used: (0..idx.total() as i32)
            .map(|i| idx.at::<i32>(i).map(|&v| v.max(0) as usize))
            .collect::<opencv::Result<_>>()?,
        rvecs: rvecs
            .iter()
            .map(|m| vector3(&m))
            .collect::<opencv::Result<_>>()?,
        tvecs: tvecs
            .iter()
            .map(|m| vector3(&m))
            .collect::<opencv::Result<_>>()?,
    })
}
