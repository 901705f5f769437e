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
