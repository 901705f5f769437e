//! The planar AprilTag board and its named points.
//!
//! Geometry in the board frame of [`crate::conventions::frames`]; corner
//! numbering in [`crate::conventions::tag_corner_order`].

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The tag families a board may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TagFamily {
    /// AprilTag 3's tag36h11 (587 codes).
    Tag36h11,
}

impl TagFamily {
    /// Number of codes in the family, as the AprilTag library reports it.
    pub fn code_count(self) -> u32 {
        match self {
            // SAFETY: tag36h11_create returns a heap-allocated, initialised
            // family that we read once and free with its own destructor.
            TagFamily::Tag36h11 => unsafe {
                let family = apriltag_sys::tag36h11_create();
                let n = (*family).ncodes;
                apriltag_sys::tag36h11_destroy(family);
                n
            },
        }
    }
}

/// A board as described in a file: a grid of tags, row-major from the top
/// left as seen by the desired camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardSpec {
    /// Tag family.
    pub family: TagFamily,
    /// Number of tag rows.
    pub rows: u32,
    /// Number of tag columns.
    pub cols: u32,
    /// Id of the top-left tag; ids grow row-major.
    #[serde(default)]
    pub first_id: u32,
    /// Side of a tag's black square (m), AprilTag's "tag size".
    pub tag_size: f64,
    /// Distance between neighbouring tag centres (m).
    pub pitch: f64,
}

/// An invalid board description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoardError {
    /// A dimension is out of range.
    #[error("board field `{field}` = {value} is invalid: expected {expected}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: String,
    },
}

/// The name of a board point: a tag centre or one of its corners. Names
/// order tag by tag, the centre before corners 0..3: the board's own order
/// ([`Board::points`]), so that a view collected from an observation is
/// already sorted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PointName {
    /// The centre of tag `id`, written `c{id}`.
    Centre(u32),
    /// Corner `k` ∈ 0..4 of tag `id`, written `t{id}k{k}`
    /// ([`crate::conventions::tag_corner_order`]).
    Corner(u32, u8),
}

impl Ord for PointName {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // (tag, 0) for the centre, (tag, 1 + k) for corner k.
        let key = |n: &PointName| match *n {
            PointName::Centre(id) => (id, 0u16),
            PointName::Corner(id, k) => (id, 1 + k as u16),
        };
        key(self).cmp(&key(other))
    }
}

impl PartialOrd for PointName {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl PointName {
    /// The tag the point belongs to.
    pub fn tag(&self) -> u32 {
        match *self {
            PointName::Centre(id) | PointName::Corner(id, _) => id,
        }
    }
}

impl fmt::Display for PointName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PointName::Centre(id) => write!(f, "c{id}"),
            PointName::Corner(id, k) => write!(f, "t{id}k{k}"),
        }
    }
}

/// Written and read as its string form (`c4`, `t4k0`).
impl serde::Serialize for PointName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for PointName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// A point name that does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{0}` is not a point name: expected `c<id>` (tag centre) or `t<id>k<0..3>` (tag corner), e.g. `c4` or `t4k0`")]
pub struct BadPointName(pub String);

impl FromStr for PointName {
    type Err = BadPointName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || BadPointName(s.to_string());
        if let Some(id) = s.strip_prefix('c') {
            return id.parse().map(PointName::Centre).map_err(|_| bad());
        }
        let rest = s.strip_prefix('t').ok_or_else(bad)?;
        let (id, k) = rest.split_once('k').ok_or_else(bad)?;
        let id = id.parse().map_err(|_| bad())?;
        let k: u8 = k.parse().map_err(|_| bad())?;
        if k > 3 {
            return Err(bad());
        }
        Ok(PointName::Corner(id, k))
    }
}

/// A named point of the board with its board-frame coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardPoint {
    /// Its name.
    pub name: PointName,
    /// Coordinates in the board frame (m), z = 0.
    pub p_board: Vector3<f64>,
}

/// A validated board.
#[derive(Debug, Clone, PartialEq)]
pub struct Board {
    spec: BoardSpec,
    points: Vec<BoardPoint>,
}

impl Board {
    /// Validate `spec`: at least one tag, 0 < tag_size < pitch, ids within the
    /// family.
    pub fn new(spec: BoardSpec) -> Result<Self, BoardError> {
        let invalid = |field, value: f64, expected: String| BoardError::Invalid {
            field,
            value,
            expected,
        };
        if spec.rows == 0 {
            return Err(invalid("rows", 0.0, "at least 1 row".into()));
        }
        if spec.cols == 0 {
            return Err(invalid("cols", 0.0, "at least 1 column".into()));
        }
        if !(spec.tag_size.is_finite() && spec.tag_size > 0.0) {
            return Err(invalid(
                "tag_size",
                spec.tag_size,
                "a finite size > 0 m".into(),
            ));
        }
        if !(spec.pitch.is_finite() && spec.pitch > spec.tag_size) {
            return Err(invalid(
                "pitch",
                spec.pitch,
                format!(
                    "a finite pitch > tag_size = {} m, so tags do not overlap",
                    spec.tag_size
                ),
            ));
        }
        let codes = spec.family.code_count();
        let last = spec.first_id as u64 + (spec.rows as u64 * spec.cols as u64) - 1;
        if last >= codes as u64 {
            return Err(invalid(
                "first_id",
                spec.first_id as f64,
                format!(
                    "ids first_id..first_id + rows·cols − 1 within the {codes} codes of {:?}, but the last id would be {last}",
                    spec.family
                ),
            ));
        }
        let h = 0.5 * spec.tag_size;
        let mut points = Vec::new();
        for row in 0..spec.rows {
            for col in 0..spec.cols {
                let id = spec.first_id + row * spec.cols + col;
                let cx = (col as f64 - 0.5 * (spec.cols as f64 - 1.0)) * spec.pitch;
                let cy = (row as f64 - 0.5 * (spec.rows as f64 - 1.0)) * spec.pitch;
                points.push(BoardPoint {
                    name: PointName::Centre(id),
                    p_board: Vector3::new(cx, cy, 0.0),
                });
                // conventions::tag_corner_order: BL, BR, TR, TL with y down.
                let offsets = [(-h, h), (h, h), (h, -h), (-h, -h)];
                for (k, (dx, dy)) in offsets.into_iter().enumerate() {
                    points.push(BoardPoint {
                        name: PointName::Corner(id, k as u8),
                        p_board: Vector3::new(cx + dx, cy + dy, 0.0),
                    });
                }
            }
        }
        Ok(Self { spec, points })
    }

    /// The description it was built from.
    pub fn spec(&self) -> &BoardSpec {
        &self.spec
    }

    /// All named points: for each tag in id order, its centre then corners 0..3.
    pub fn points(&self) -> &[BoardPoint] {
        &self.points
    }

    /// The point called `name`, if the board has it.
    pub fn point(&self, name: PointName) -> Option<&BoardPoint> {
        self.points.iter().find(|p| p.name == name)
    }

    /// The tag ids, in order.
    pub fn tag_ids(&self) -> impl Iterator<Item = u32> + '_ {
        let n = self.spec.rows * self.spec.cols;
        (0..n).map(move |i| self.spec.first_id + i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn paper_board() -> Board {
        crate::testing::paper_board()
    }

    #[test]
    fn paper_board_has_45_points_row_major_from_top_left() {
        let b = paper_board();
        assert_eq!(b.points().len(), 45);
        let c0 = b.point(PointName::Centre(0)).unwrap().p_board;
        assert_eq!(c0, Vector3::new(-0.25, -0.25, 0.0));
        let c5 = b.point(PointName::Centre(5)).unwrap().p_board;
        assert_eq!(c5, Vector3::new(0.25, 0.0, 0.0));
        let c4 = b.point(PointName::Centre(4)).unwrap().p_board;
        assert_eq!(c4, Vector3::zeros());
    }

    #[test]
    fn names_order_as_the_board_lists_its_points() {
        let b = paper_board();
        assert!(b.points().windows(2).all(|w| w[0].name < w[1].name));
        assert!(PointName::Corner(0, 3) < PointName::Centre(1));
        assert!(PointName::Centre(9) < PointName::Corner(9, 0));
        assert!(PointName::Corner(2, 255) > PointName::Corner(2, 3));
    }

    #[test]
    fn corners_follow_apriltag_order() {
        let b = paper_board();
        let corner = |k| b.point(PointName::Corner(4, k)).unwrap().p_board;
        // Bottom-left has larger y (y down) and smaller x.
        assert_eq!(corner(0), Vector3::new(-0.06, 0.06, 0.0));
        assert_eq!(corner(1), Vector3::new(0.06, 0.06, 0.0));
        assert_eq!(corner(2), Vector3::new(0.06, -0.06, 0.0));
        assert_eq!(corner(3), Vector3::new(-0.06, -0.06, 0.0));
        // Counter-clockwise on screen (y down): negative signed area in x-y.
        let area: f64 = (0..4)
            .map(|k| {
                let (a, b) = (corner(k), corner((k + 1) % 4));
                a.x * b.y - b.x * a.y
            })
            .sum();
        assert!(area < 0.0);
    }

    #[test]
    fn point_names_parse_and_print() {
        for s in ["c0", "c12", "t4k0", "t587k3"] {
            assert_eq!(s.parse::<PointName>().unwrap().to_string(), s);
        }
        for s in ["", "c", "x4", "t4k4", "t4", "c-1", "t4k"] {
            assert!(s.parse::<PointName>().is_err(), "{s}");
        }
    }

    #[test]
    fn ids_beyond_the_family_are_rejected() {
        let mut spec = paper_board().spec().clone();
        spec.first_id = 580;
        let err = Board::new(spec).unwrap_err().to_string();
        assert!(err.contains("587"), "{err}");
    }

    #[test]
    fn overlapping_tags_are_rejected() {
        let mut spec = paper_board().spec().clone();
        spec.pitch = 0.1;
        assert!(Board::new(spec).unwrap_err().to_string().contains("pitch"));
    }
}
