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
    .expect("the fixture camera is valid")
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
    let (xi, f) = (take(&mut data)?, take(&mut data)?);
    let camera = UnifiedCamera::new(UnifiedParams {
        fu: f,
        fv: f,
        skew: 0.0,
        u0: 652.0,
        v0: 511.0,
        xi,
        width: 1304,
        height: 1022,
    })
    .ok()?;
    let board = paper_board();
    let desired = observation(&mut data, &board);
    let current = observation(&mut data, &board);
    Some((camera, desired, current))
}
