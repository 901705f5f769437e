//! Fixtures for tests and benchmarks: the board and the camera geometry of
//! the paper's scenarios, built in code so that no test depends on a file.

use crate::board::{Board, BoardSpec, TagFamily};
use crate::camera::{Camera, CameraConfig, UnifiedParams};
use crate::geometry::Pose;
use crate::lift::SphereView;

/// The 3 × 3 tag36h11 board of the paper's scenarios.
pub fn paper_board() -> Board {
    Board::new(BoardSpec {
        family: TagFamily::Tag36h11,
        rows: 3,
        cols: 3,
        first_id: 0,
        tag_size: 0.12,
        pitch: 0.25,
    })
    .expect("the paper board is valid")
}

/// A 1304 × 1022 camera with principal point (652, 511), focal `f`, mirror `xi`.
pub fn camera(xi: f64, f: f64) -> Camera {
    try_camera(xi, f).expect("the fixture camera is valid")
}

/// [`camera`], or `None` when `xi` or `f` is out of range.
pub fn try_camera(xi: f64, f: f64) -> Option<Camera> {
    CameraConfig::Unified(UnifiedParams {
        fu: f,
        fv: f,
        skew: 0.0,
        u0: 652.0,
        v0: 511.0,
        xi,
        width: 1304,
        height: 1022,
    })
    .build()
    .ok()
}

/// The exact bearings of every point of [`paper_board`] seen from
/// `current_from_board` ([`crate::conventions::frames`]).
pub fn paper_view(current_from_board: &Pose) -> SphereView {
    paper_board()
        .points()
        .iter()
        .map(|p| {
            let point = current_from_board * nalgebra::Point3::from(p.p_board);
            (p.name, point.coords.normalize())
        })
        .collect()
}

/// The input of the `control_step` fuzz target (`fuzz/fuzz_targets/`),
/// decoded: ξ and f as little-endian f64, then for each board point of the
/// desired view and then of the current one a flag byte (bit 0: seen) and
/// u, v as f64. Regression tests replay the fuzzer's finds through it.
/// `None` when the bytes do not hold ξ and f or the camera is invalid.
pub fn control_step_input(
    mut data: &[u8],
) -> Option<(
    Camera,
    crate::observe::Observation,
    crate::observe::Observation,
)> {
    fn take(data: &mut &[u8]) -> Option<f64> {
        let (head, tail) = data.split_first_chunk::<8>()?;
        *data = tail;
        Some(f64::from_le_bytes(*head))
    }
    fn observation(data: &mut &[u8], board: &Board) -> crate::observe::Observation {
        let mut points = Vec::new();
        for p in board.points() {
            let Some((&flag, rest)) = data.split_first() else {
                break;
            };
            *data = rest;
            let (Some(u), Some(v)) = (take(data), take(data)) else {
                break;
            };
            if flag & 1 == 1 {
                points.push(crate::observe::ImagePoint {
                    name: p.name,
                    pixel: nalgebra::Point2::new(u, v),
                });
            }
        }
        crate::observe::Observation {
            points,
            ..Default::default()
        }
    }
    let camera = try_camera(take(&mut data)?, take(&mut data)?)?;
    let board = paper_board();
    let desired = observation(&mut data, &board);
    let current = observation(&mut data, &board);
    Some((camera, desired, current))
}

/// The oracle of the `control_step` fuzz target, for the target and for
/// the tests that replay its seeds: build every law's default pipeline on
/// the decoded desired view and step it on the current one. `Err` names
/// the first law whose step succeeded with a non-finite homography, feature,
/// error, screw or radius; building or stepping may fail, cleanly.
pub fn check_control_step(data: &[u8]) -> Result<(), String> {
    use crate::control::ControlConfig;
    use crate::pipeline::{Pipeline, StagesConfig};
    let Some((camera, desired, current)) = control_step_input(data) else {
        return Ok(());
    };
    let board = paper_board();
    for control in [
        ControlConfig::default(),
        ControlConfig::Pbvs(Default::default()),
        ControlConfig::Classic25d(Default::default()),
        ControlConfig::IbvsPoints(Default::default()),
        ControlConfig::IbvsSphere(Default::default()),
        ControlConfig::VirtualSphere2d(Default::default()),
    ] {
        let kind = control.kind();
        let stages = StagesConfig {
            control,
            ..StagesConfig::default()
        };
        let Ok(pipeline) = Pipeline::new(
            &stages,
            camera.clone(),
            &board,
            std::slice::from_ref(&desired),
        ) else {
            continue;
        };
        if let Ok(report) = pipeline.step(&current) {
            let law = &report.law;
            let finite = report
                .decomposition
                .homography
                .iter()
                .chain(&law.features)
                .chain(&law.error)
                .chain(&law.velocity)
                .all(|v| v.is_finite())
                && law.radius.is_none_or(f64::is_finite);
            if !finite {
                return Err(format!("{kind}: non-finite step output: {report:?}"));
            }
        }
    }
    Ok(())
}

/// Why two series of numbers do not agree, for [`max_abs_difference`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Disagreement {
    /// The series have different lengths: a row or a value is missing.
    #[error("{ours} values against {reference} in the reference")]
    Length {
        /// Our count.
        ours: usize,
        /// The reference's count.
        reference: usize,
    },
    /// A value on either side is NaN or infinite.
    #[error("value {index} is not finite: ours {ours}, reference {reference}")]
    NonFinite {
        /// Its index.
        index: usize,
        /// Ours.
        ours: f64,
        /// The reference's.
        reference: f64,
    },
}

/// The largest |ours_i − reference_i|, refusing what a plain fold of
/// `f64::max` lets through: a length mismatch and any non-finite value on
/// either side (`f64::max` drops a NaN and returns the other argument).
pub fn max_abs_difference<T: Copy + Into<f64>>(
    ours: &[T],
    reference: &[T],
) -> Result<f64, Disagreement> {
    if ours.len() != reference.len() {
        return Err(Disagreement::Length {
            ours: ours.len(),
            reference: reference.len(),
        });
    }
    let mut largest = 0.0f64;
    for (index, (&a, &b)) in ours.iter().zip(reference).enumerate() {
        let (a, b): (f64, f64) = (a.into(), b.into());
        if !a.is_finite() || !b.is_finite() {
            return Err(Disagreement::NonFinite {
                index,
                ours: a,
                reference: b,
            });
        }
        largest = largest.max((a - b).abs());
    }
    Ok(largest)
}

/// Panic unless `ours` and `reference` have the same rows, each of the same
/// length, all finite, and every value within `tolerance` of the other;
/// the message names `what`, the row and the values.
#[track_caller]
pub fn assert_rows_close<R: AsRef<[f64]>>(what: &str, ours: &[R], reference: &[R], tolerance: f64) {
    assert_eq!(
        ours.len(),
        reference.len(),
        "{what}: {} rows against {} in the reference",
        ours.len(),
        reference.len()
    );
    for (row, (a, b)) in ours.iter().zip(reference).enumerate() {
        let (a, b) = (a.as_ref(), b.as_ref());
        match max_abs_difference(a, b) {
            Ok(d) if d <= tolerance => {}
            Ok(d) => panic!(
                "{what}, row {row}: differs by {d:e} > {tolerance:e}: ours {a:?}, reference {b:?}"
            ),
            Err(e) => panic!("{what}, row {row}: {e}: ours {a:?}, reference {b:?}"),
        }
    }
}

/// A test that cannot run on this machine (no `/dev/full`, no mount
/// namespace): under CI (`CI` set to `true`) it fails, since CI's machine
/// must run it; elsewhere it says so on stderr and the caller returns.
#[track_caller]
pub fn cannot_run(what: &str) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{what}: CI must be able to run this test");
    }
    eprintln!("skipped: {what}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_abs_difference_refuses_nan_infinity_and_length_mismatch() {
        assert_eq!(max_abs_difference(&[1.0, 2.0], &[1.5, 2.0]), Ok(0.5));
        assert_eq!(max_abs_difference::<f32>(&[1.0], &[1.25]), Ok(0.25));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                max_abs_difference(&[0.0, bad], &[0.0, 0.0]),
                Err(Disagreement::NonFinite { index: 1, .. })
            ));
            assert!(matches!(
                max_abs_difference(&[0.0, 0.0], &[bad, 0.0]),
                Err(Disagreement::NonFinite { index: 0, .. })
            ));
        }
        assert_eq!(
            max_abs_difference(&[0.0; 3], &[0.0; 2]),
            Err(Disagreement::Length {
                ours: 3,
                reference: 2
            })
        );
    }

    #[test]
    #[should_panic(expected = "row 1: value 0 is not finite")]
    fn assert_rows_close_fails_on_a_nan_row() {
        assert_rows_close(
            "log",
            &[vec![1.0], vec![f64::NAN]],
            &[vec![1.0], vec![2.0]],
            1e-9,
        );
    }

    #[test]
    #[should_panic(expected = "2 rows against 3")]
    fn assert_rows_close_fails_on_a_missing_row() {
        assert_rows_close("log", &[[1.0], [2.0]], &[[1.0], [2.0], [3.0]], 1e-9);
    }

    #[test]
    #[should_panic(expected = "1 values against 2")]
    fn assert_rows_close_fails_on_a_short_row() {
        assert_rows_close("log", &[vec![1.0]], &[vec![1.0, 2.0]], 1e-9);
    }

    #[test]
    #[should_panic(expected = "differs by")]
    fn assert_rows_close_fails_beyond_the_tolerance() {
        assert_rows_close("log", &[[1.0]], &[[1.1]], 1e-9);
    }
}
