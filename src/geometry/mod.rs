//! Rigid motion: SO(3) and SE(3) with `exp`, `log`, `hat` and `vee`.
//!
//! Poses are nalgebra [`Isometry3`](nalgebra::Isometry3) values named
//! `dst_from_src` (see [`crate::conventions::frames`]).

pub mod se3;
pub mod so3;

/// A rigid transform, named `dst_from_src` (see [`crate::conventions::frames`]).
pub type Pose = nalgebra::Isometry3<f64>;
