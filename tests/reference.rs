//! An independent reference for the ideal variants, written from the paper's
//! equations with nalgebra alone (none of vsphere's modules): true 3D points
//! instead of pixels, nalgebra's `scaled_axis` for θu, the matrix
//! exponential of the twist for the pose update. `vsphere simulate` must
//! reproduce its velocities, iteration by iteration.

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use std::path::Path;
mod common;

const LAMBDA: f64 = 0.1;
const R_HAT: f64 = 0.2;
const PITCH: f64 = 0.25;

fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// θu of a rotation with θ < π, from its skew part and trace:
/// sin θ u = vee(R − Rᵀ)/2, cos θ = (tr R − 1)/2, θ = atan2(sin θ, cos θ).
/// (nalgebra's `scaled_axis` takes acos of the trace and loses ~4% of θ at
/// θ ≈ 3e-7 rad, which is where the runs end.)
fn rotation_vector(r: &Rotation3<f64>) -> Vector3<f64> {
    let m = r.matrix();
    let a = 0.5
        * Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
    let sin = a.norm();
    if sin == 0.0 {
        return Vector3::zeros();
    }
    let theta = sin.atan2(0.5 * (m.trace() - 1.0));
    a * (theta / sin)
}

/// A tag centre of the 3×3 board, in the desired camera frame (board at depth
/// d*, row-major from the top left, x right, y down).
fn centre(id: usize, depth: f64) -> Vector3<f64> {
    let (row, col) = (id / 3, id % 3);
    Vector3::new(
        (col as f64 - 1.0) * PITCH,
        (row as f64 - 1.0) * PITCH,
        depth,
    )
}

/// (current_from_desired as 4×4, P1 id, P2 id) → the velocity rows.
fn reference_run(
    mut current_from_desired: Matrix4<f64>,
    depth: f64,
    p1: usize,
    p2: usize,
    tol: f64,
    max_iterations: usize,
) -> Vec<[f64; 6]> {
    let features = |m: &Matrix4<f64>| {
        let to_current = |p: Vector3<f64>| (m * p.push(1.0)).xyz();
        let s1 = to_current(centre(p1, depth)).normalize();
        let s2 = to_current(centre(p2, depth)).normalize();
        let r = (1.0 - s1.dot(&s2).powi(2)).sqrt(); // eq. (6)
        s1 / r
    };
    let desired_s1 = features(&Matrix4::identity());
    let mut rows = Vec::new();
    for _ in 0..max_iterations {
        let s1 = features(&current_from_desired);
        let r_cd = Rotation3::from_matrix_unchecked(
            current_from_desired.fixed_view::<3, 3>(0, 0).into_owned(),
        );
        let theta_u = rotation_vector(&r_cd.transpose()); // θu of c*Rc
        let e1 = s1 - desired_s1;
        // Eq. (16) with L̂ω⁻¹ = I, L̂v⁻¹ = −R̂ I, L_s1ω = [s1]×.
        let v = -LAMBDA * (-R_HAT * e1 + R_HAT * skew(&s1) * theta_u);
        let w = -LAMBDA * theta_u;
        rows.push([v.x, v.y, v.z, w.x, w.y, w.z]);
        let e_norm = (e1.norm_squared() + theta_u.norm_squared()).sqrt();
        if e_norm < tol {
            break;
        }
        // previous_from_next = exp([ω]×, v; 0, 0) for dt = 1.
        let mut twist = Matrix4::zeros();
        twist.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&w));
        twist.fixed_view_mut::<3, 1>(0, 3).copy_from(&v);
        let previous_from_next = twist.exp();
        current_from_desired = previous_from_next.try_inverse().unwrap() * current_from_desired;
    }
    rows
}

fn pose(t: [f64; 3], theta_u_deg: [f64; 3]) -> Matrix4<f64> {
    let r = Rotation3::from_scaled_axis(Vector3::from(theta_u_deg).map(f64::to_radians));
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r.matrix());
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&Vector3::from(t));
    m
}

/// The estimation options of the `-paper-improved` scenarios, every one on
/// (`[stages.estimation]`, the homography's angular refinement): on ideal
/// views they must not change a run.
const EVERY_OPTION: [&str; 4] = [
    "stages.estimation.desired_frames=10",
    "stages.estimation.pair_bearings=homography",
    "stages.estimation.predict_lost_pair=true",
    "stages.homography.refine_steps=3",
];

fn simulated_velocities(scenario: &str, dir: &Path) -> Vec<[f64; 6]> {
    simulated_velocities_with(scenario, dir, &[])
}

fn simulated_velocities_with(scenario: &str, dir: &Path, overrides: &[&str]) -> Vec<[f64; 6]> {
    let out = dir.join(scenario);
    let mut command = common::command(&common::root());
    command
        .args([
            "simulate",
            &format!("datasets/scenarios/{scenario}.toml"),
            "--out",
        ])
        .arg(&out);
    for o in overrides {
        command.args(["--set", o]);
    }
    let output = common::run(&mut command);
    assert!(output.status.success());
    // A blank field reads as NaN, which the comparison refuses.
    common::read_table(&out.join("log.csv"))
        .number_rows(&["vx", "vy", "vz", "wx", "wy", "wz"])
        .into_iter()
        .map(|row| [row[0], row[1], row[2], row[3], row[4], row[5]])
        .collect()
}

/// The run of `scenario` as published and with every estimation option on
/// both equal `reference` to 1e-9.
fn compare(scenario: &str, reference: Vec<[f64; 6]>) {
    let dir = tempfile::tempdir().unwrap();
    let ours = simulated_velocities(scenario, dir.path());
    // Fails on a missing row, a blank or NaN field, or a difference.
    vsphere::testing::assert_rows_close(scenario, &ours, &reference, 1e-9);
    let dir = tempfile::tempdir().unwrap();
    let improved = simulated_velocities_with(scenario, dir.path(), &EVERY_OPTION);
    let label = format!("{scenario} with every estimation option on");
    vsphere::testing::assert_rows_close(&label, &improved, &reference, 1e-9);
    if scenario.starts_with("exp3") {
        // Pure translation: ω stays 0.
        for (i, row) in improved.iter().enumerate() {
            let w = row[3].abs().max(row[4].abs()).max(row[5].abs());
            assert!(w <= 1e-12, "{label}: iteration {i}: |ω| = {w:e}");
        }
    }
}

fn inverse(m: Matrix4<f64>) -> Matrix4<f64> {
    m.try_inverse().unwrap()
}

#[test]
fn exp1_ideal_matches_the_reference() {
    let start = pose([1.0, 0.7, 0.7], [0.0, 0.0, 178.0]); // cMc*
    compare("exp1-ideal", reference_run(start, 2.0, 4, 5, 1e-4, 1000));
}

#[test]
fn exp2_ideal_matches_the_reference() {
    let start = pose([0.0, 1.0, 0.0], [0.0, 60.0, 120.0]);
    compare("exp2-ideal", reference_run(start, 0.8, 4, 5, 1e-4, 1000));
}

#[test]
fn exp3_ideal_matches_the_reference() {
    // start_in_desired is c*Mc: invert for cMc*.
    let start = inverse(pose([2.0, 1.0, -2.0], [0.0; 3]));
    compare(
        "exp3-persp-ideal",
        reference_run(start, 2.0, 4, 5, 1e-4, 1000),
    );
    let start = inverse(pose([-0.5, 2.6, -0.5], [0.0; 3]));
    compare(
        "exp3-cata-ideal",
        reference_run(start, 0.8, 4, 5, 1e-4, 1000),
    );
}

#[test]
fn exp4_ideal_matches_the_reference() {
    // Seen from the desired pose, c1, c3, c5, c7 tie as closest to c4 and
    // c0, c2, c6, c8 as farthest; ties go to the lowest id.
    let persp = pose([1.0, 0.7, 0.7], [0.0, 0.0, 178.0]);
    let cata = pose([0.0, 1.0, 0.0], [0.0, 60.0, 120.0]);
    compare(
        "exp4-persp-closest-ideal",
        reference_run(persp, 2.0, 4, 1, 1e-4, 1000),
    );
    compare(
        "exp4-persp-farthest-ideal",
        reference_run(persp, 2.0, 4, 0, 1e-4, 1000),
    );
    compare(
        "exp4-cata-closest-ideal",
        reference_run(cata, 0.8, 4, 1, 1e-4, 1000),
    );
    compare(
        "exp4-cata-farthest-ideal",
        reference_run(cata, 0.8, 4, 0, 1e-4, 1000),
    );
}

/// Regression for the audit's first finding: a `log.csv` whose velocity
/// fields are blanked (or NaN) passed the old comparison, which folded
/// differences with `f64::max`. Through `assert_rows_close` it fails, as
/// does a log one row short.
#[test]
fn a_log_with_blank_velocities_or_a_missing_row_fails_the_comparison() {
    let dir = tempfile::tempdir().unwrap();
    let good = simulated_velocities("exp3-persp-ideal", dir.path());
    let log = std::fs::read_to_string(dir.path().join("exp3-persp-ideal/log.csv")).unwrap();
    let table = common::parse_table(&log);
    let velocity = ["vx", "vy", "vz", "wx", "wy", "wz"].map(|c| table.index(c));
    for blank in ["", "NaN"] {
        let mut rows = table.rows.clone();
        for row in &mut rows {
            for &i in &velocity {
                row[i] = blank.to_string();
            }
        }
        let mut text = table.header.join(",") + "\n";
        for row in &rows {
            text.push_str(&(row.join(",") + "\n"));
        }
        let blanked: Vec<[f64; 6]> = common::parse_table(&text)
            .number_rows(&["vx", "vy", "vz", "wx", "wy", "wz"])
            .into_iter()
            .map(|r| [r[0], r[1], r[2], r[3], r[4], r[5]])
            .collect();
        // The old fold sees no difference at all: f64::max drops the NaNs.
        let old_fold = blanked
            .iter()
            .zip(&good)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        assert_eq!(old_fold, 0.0);
        let result = std::panic::catch_unwind(|| {
            vsphere::testing::assert_rows_close("blanked", &blanked, &good, 1e-9)
        });
        assert!(
            result.is_err(),
            "velocities `{blank}` passed the comparison"
        );
    }
    let short = &good[..good.len() - 1];
    let result = std::panic::catch_unwind(|| {
        vsphere::testing::assert_rows_close("short", short, &good, 1e-9)
    });
    assert!(result.is_err(), "a missing row passed the comparison");
    vsphere::testing::assert_rows_close("itself", &good, &good, 0.0);
}
