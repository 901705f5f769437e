//! Which two points define the virtual sphere (paper §IV-D, experiment 4).

use super::FeatureError;
use crate::board::{Board, PointName};
use crate::lift::SphereView;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Angles (rad) closer than this count as a tie, which goes to the lowest id.
pub const TIE_TOLERANCE: f64 = 1e-9;

/// How P2 is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairRule {
    /// An explicit point.
    Named(PointName),
    /// The tag centre nearest to P1 on the sphere.
    Closest,
    /// The tag centre farthest from P1 on the sphere.
    Farthest,
}

impl fmt::Display for PairRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PairRule::Named(name) => write!(f, "{name}"),
            PairRule::Closest => f.write_str("closest"),
            PairRule::Farthest => f.write_str("farthest"),
        }
    }
}

impl FromStr for PairRule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "closest" => Ok(PairRule::Closest),
            "farthest" => Ok(PairRule::Farthest),
            name => name.parse().map(PairRule::Named).map_err(|e| {
                format!("{e}; or `closest` / `farthest` for the nearest / farthest tag centre")
            }),
        }
    }
}

impl Serialize for PairRule {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for PairRule {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The configured pair: P1 by name, P2 by rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairSpec {
    /// The sphere centre P1 (default `c4`).
    #[serde(default = "default_p1")]
    pub p1: PointName,
    /// The point P2 or the rule that picks it (default `c5`).
    #[serde(default = "default_p2")]
    pub p2: PairRule,
}

fn default_p1() -> PointName {
    PointName::Centre(4)
}

fn default_p2() -> PairRule {
    PairRule::Named(PointName::Centre(5))
}

impl Default for PairSpec {
    fn default() -> Self {
        Self {
            p1: default_p1(),
            p2: default_p2(),
        }
    }
}

/// The pair (P1, P2) named by `spec`, resolved once on the desired view.
/// `closest` and `farthest` range over the tag centres of `board` seen in
/// `desired` other than P1, by angle on the sphere; ties within
/// [`TIE_TOLERANCE`] go to the lowest id.
pub fn resolve_pair(
    spec: &PairSpec,
    board: &Board,
    desired: &SphereView,
) -> Result<(PointName, PointName), FeatureError> {
    let seen = |name: PointName| -> Result<_, FeatureError> {
        if board.point(name).is_none() {
            return Err(FeatureError::MissingPoint {
                name: name.to_string(),
                reason: "on the board",
            });
        }
        desired
            .get(&name)
            .copied()
            .ok_or(FeatureError::MissingPoint {
                name: name.to_string(),
                reason: "in the desired view",
            })
    };
    let s1 = seen(spec.p1)?;
    let p2 = match spec.p2 {
        PairRule::Named(name) => {
            seen(name)?;
            name
        }
        rule => {
            let farthest = rule == PairRule::Farthest;
            let mut best: Option<(f64, PointName)> = None;
            for id in board.tag_ids() {
                let name = PointName::Centre(id);
                let Some(s) = desired.get(&name) else {
                    continue;
                };
                if name == spec.p1 {
                    continue;
                }
                let angle = s1.cross(s).norm().atan2(s1.dot(s));
                let key = if farthest { -angle } else { angle };
                // Ids are visited in increasing order: only a strictly better
                // key (beyond the tie tolerance) replaces the best so far.
                if best.is_none_or(|(k, _)| key < k - TIE_TOLERANCE) {
                    best = Some((key, name));
                }
            }
            best.map(|(_, name)| name)
                .ok_or(FeatureError::MissingPoint {
                    name: format!("{rule} tag centre"),
                    reason: "in the desired view",
                })?
        }
    };
    Ok((spec.p1, p2))
}

#[cfg(test)]
mod tests {
    use super::*;

    use nalgebra::Vector3;

    fn fronto_parallel_view(depth: f64) -> SphereView {
        crate::testing::paper_board()
            .points()
            .iter()
            .map(|p| {
                (
                    p.name,
                    (p.p_board + Vector3::new(0.0, 0.0, depth)).normalize(),
                )
            })
            .collect()
    }

    #[test]
    fn closest_and_farthest_break_ties_to_lowest_id() {
        let view = fronto_parallel_view(2.0);
        let spec = |p2| PairSpec {
            p1: PointName::Centre(4),
            p2,
        };
        // c1, c3, c5, c7 tie for closest; c0, c2, c6, c8 for farthest.
        let (_, closest) = resolve_pair(
            &spec(PairRule::Closest),
            &crate::testing::paper_board(),
            &view,
        )
        .unwrap();
        assert_eq!(closest, PointName::Centre(1));
        let (_, farthest) = resolve_pair(
            &spec(PairRule::Farthest),
            &crate::testing::paper_board(),
            &view,
        )
        .unwrap();
        assert_eq!(farthest, PointName::Centre(0));
    }

    #[test]
    fn closest_from_a_corner_tag() {
        let view = fronto_parallel_view(2.0);
        let spec = PairSpec {
            p1: PointName::Centre(8),
            p2: PairRule::Closest,
        };
        assert_eq!(
            resolve_pair(&spec, &crate::testing::paper_board(), &view)
                .unwrap()
                .1,
            PointName::Centre(5)
        );
        let spec = PairSpec {
            p2: PairRule::Farthest,
            ..spec
        };
        assert_eq!(
            resolve_pair(&spec, &crate::testing::paper_board(), &view)
                .unwrap()
                .1,
            PointName::Centre(0)
        );
    }

    #[test]
    fn unknown_points_are_reported() {
        let view = fronto_parallel_view(2.0);
        let spec = PairSpec {
            p1: PointName::Centre(40),
            p2: PairRule::Closest,
        };
        let err = resolve_pair(&spec, &crate::testing::paper_board(), &view)
            .unwrap_err()
            .to_string();
        assert!(err.contains("c40") && err.contains("on the board"), "{err}");
    }

    #[test]
    fn rules_parse() {
        assert_eq!("closest".parse::<PairRule>().unwrap(), PairRule::Closest);
        assert_eq!(
            "t3k2".parse::<PairRule>().unwrap(),
            PairRule::Named(PointName::Corner(3, 2))
        );
        assert!("nearest"
            .parse::<PairRule>()
            .unwrap_err()
            .contains("closest"));
    }
}
