//! Robustness study (issue #6): 1000 seeded random start poses around the
//! desired pose of exp1, geometry only, with the paper's noise (uniform,
//! 2 px²) and +10% model error. Prints the table; asserts that no run
//! produced a non-finite value and that the convergence rate is high.
//!
//! Range: rotation angle uniform in [0°, 90°] about a uniform random axis,
//! translation uniform in a ball of 1 m around the desired camera, kept when
//! the whole board is in the start image and in front of the camera.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use vsphere::config::Scenario;
use vsphere::sim::{Simulation, Stop};

const RUNS: usize = 1000;
/// A run converged when, after its 300 iterations, the pose is this close
/// (the noise floor of exp1-paper is ≈ 7 cm and 2°).
const CONVERGED_T_M: f64 = 0.15;
const CONVERGED_R_DEG: f64 = 5.0;

#[test]
fn random_start_poses_converge_without_nan() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios/exp1-paper.toml");
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut converged, mut lost, mut degenerate, mut stalled, mut non_finite) = (0, 0, 0, 0, 0);
    let mut done = 0;
    let mut stalled_runs = Vec::new();
    while done < RUNS {
        let axis = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let Some(axis) = axis.try_normalize(1e-3) else {
            continue;
        };
        let angle = rng.random_range(0.0..90.0f64);
        let t = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        if t.norm() > 1.0 {
            continue;
        }
        let theta_u = axis * angle;
        let set = format!(
            "poses.desired_in_start={{ t = [{}, {}, {}], theta_u_deg = [{}, {}, {}] }}",
            t.x, t.y, t.z, theta_u.x, theta_u.y, theta_u.z
        );
        let scenario = Scenario::load(&path, &[set, format!("observer.seed={done}")]).unwrap();
        // Keep only starts that see the whole board.
        let start_from_board =
            scenario.desired_from_start.inverse() * scenario.desired_from_board();
        let size = scenario.true_camera.size();
        let in_view = scenario.board.points().iter().all(|p| {
            scenario
                .true_camera
                .project(&(start_from_board * nalgebra::Point3::from(p.p_board)).coords)
                .is_ok_and(|px| size.contains(&px))
        });
        if !in_view {
            continue;
        }
        done += 1;
        let mut sim = Simulation::new(&scenario).unwrap();
        let mut last = None;
        let mut finite = true;
        let stop = sim
            .run(|r| {
                finite &= r
                    .report
                    .law
                    .velocity
                    .iter()
                    .chain(r.report.law.error.iter())
                    .all(|x| x.is_finite());
                last = Some((r.t_err_m, r.r_err_deg));
                Ok::<(), ()>(())
            })
            .unwrap();
        non_finite += usize::from(!finite);
        match stop {
            Stop::TargetLost { .. } => lost += 1,
            Stop::Failed { message, .. } if message.contains("degenerate") => degenerate += 1,
            Stop::Failed { message, .. } => panic!("unexpected failure: {message}"),
            Stop::Interrupted { .. } => unreachable!("nothing interrupts this run"),
            Stop::DesiredUnusable { message } => {
                unreachable!("Simulation::run starts from a usable desired view: {message}")
            }
            Stop::Converged | Stop::Settled { .. } | Stop::MaxIterations => match last {
                Some((t, r)) if t < CONVERGED_T_M && r < CONVERGED_R_DEG => converged += 1,
                _ => {
                    stalled += 1;
                    stalled_runs.push((angle, t.norm(), last));
                }
            },
        }
    }
    let rate = converged as f64 / RUNS as f64;
    println!("robustness: {RUNS} random starts (rotation ≤ 90°, |t| ≤ 1 m, board in view), exp1-paper noise and model error");
    println!("converged {converged} ({:.1}%), target lost {lost}, degenerate {degenerate}, no convergence {stalled}, non-finite {non_finite}", 100.0 * rate);
    for (angle, t, last) in &stalled_runs {
        println!("  no convergence: start rotation {angle:.1}°, |t| {t:.2} m, final (t_err m, r_err deg) {last:?}");
    }
    assert_eq!(non_finite, 0);
    assert!(rate >= 0.9, "convergence rate {rate}");
}
