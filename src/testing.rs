//! Fixtures for tests and benchmarks: the board and the camera geometry of
//! the paper's scenarios, built in code so that no test depends on a file.

use crate::board::{Board, BoardSpec, TagFamily};
use crate::camera::{UnifiedCamera, UnifiedParams};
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
pub fn camera(xi: f64, f: f64) -> UnifiedCamera {
    try_camera(xi, f).expect("the fixture camera is valid")
}

/// [`camera`], or `None` when `xi` or `f` is out of range.
pub fn try_camera(xi: f64, f: f64) -> Option<UnifiedCamera> {
    UnifiedCamera::new(UnifiedParams {
        fu: f,
        fv: f,
        skew: 0.0,
        u0: 652.0,
        v0: 511.0,
        xi,
        width: 1304,
        height: 1022,
    })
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
    UnifiedCamera,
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
        let Ok(pipeline) = Pipeline::new(&stages, camera, &board, &desired) else {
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
