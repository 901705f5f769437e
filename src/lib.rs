//! # vsphere
//!
//! Decoupled visual servoing from the spherical projection of a set of
//! points: an implementation of Hadj-Abdelkader, Mezouar and Martinet's
//! virtual-sphere 2½D scheme for any central camera of the unified model.
//!
//! The modules mirror the pipeline:
//!
//! | stage | module | paper |
//! |---|---|---|
//! | camera model | [`camera`] | §II-A, eqs. (1)–(3) |
//! | observation | [`observe`] | §IV (noise model) |
//! | lift | [`lift`] | eqs. (2)–(3) |
//! | homography | [`homography`] | §III |
//! | decomposition | [`decompose`] | §III |
//! | estimation options | [`estimation`] | (beyond the paper) |
//! | features | [`features`] | eqs. (5)–(14) |
//! | control | [`control`] | eqs. (7), (15)–(16) |
//! | closed loop | [`sim`] | §IV |
//!
//! [`pipeline`] chains the stages; [`config`] builds them from files by name.
//! The conventions every module relies on are written once, in
//! [`conventions`].

#![deny(missing_docs)]

pub mod accuracy;
pub mod baseline;
pub mod board;
pub mod calibrate;
pub mod camera;
pub mod config;
pub mod control;
pub mod conventions;
pub mod decompose;
pub mod detect;
pub mod errors;
pub mod estimation;
pub mod features;
pub mod finite;
pub mod frames;
pub mod geometry;
pub mod homography;
pub mod jpeg;
pub mod lift;
pub mod memo;
pub mod observe;
pub mod opencv_child;
pub mod pipeline;
pub mod plot;
pub mod realism;
pub mod render;
pub mod ros2;
pub mod rows;
pub mod sequence;
pub mod shots;
pub mod sim;
pub mod sink;
pub mod source;
pub mod study;
pub mod sweep;
pub mod testing;
