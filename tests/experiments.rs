//! The paper's experiments 1–4, run through the library on the committed
//! geometry scenario files (observer `projection`); the image-in-the-loop
//! variants (`*-images-*`) are in `tests/images.rs`.

use std::path::{Path, PathBuf};
use vsphere::config::Scenario;
use vsphere::sim::{IterationRecord, Simulation, Stop};

fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios")
}

fn scenarios(variant: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(scenario_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.to_string_lossy();
            name.ends_with(&format!("-{variant}.toml")) && !name.contains("-images-")
        })
        .collect();
    out.sort();
    out
}

fn run(path: &Path, overrides: &[&str]) -> (Stop, Vec<IterationRecord>) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = Scenario::load(path, &overrides).unwrap();
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut trace = Vec::new();
    let stop = sim
        .run(|r| {
            trace.push(r.clone());
            Ok::<(), ()>(())
        })
        .unwrap();
    (stop, trace)
}

#[test]
fn every_paper_experiment_has_an_ideal_and_a_paper_variant() {
    let experiments = |variant| -> Vec<PathBuf> {
        scenarios(variant)
            .into_iter()
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("exp"))
            })
            .collect()
    };
    let (ideal, paper) = (experiments("ideal"), experiments("paper"));
    // exp1, exp2, exp3 × 2 cameras, exp4 × 2 cameras × 2 pairings.
    assert_eq!(ideal.len(), 8, "{ideal:?}");
    assert_eq!(paper.len(), 8, "{paper:?}");
}

#[test]
fn ideal_variants_converge_to_the_desired_pose() {
    for path in scenarios("ideal") {
        let (stop, trace) = run(&path, &["sim.tol=1e-8"]);
        let last = trace.last().unwrap();
        assert_eq!(stop, Stop::Converged, "{}", path.display());
        assert!(
            last.t_err_m < 1e-6 && last.r_err_deg < 1e-6,
            "{}: t_err {:e} m, r_err {:e} deg",
            path.display(),
            last.t_err_m,
            last.r_err_deg
        );
        assert!(
            trace.iter().all(|r| r.observation.hidden == 0),
            "{}: the board left the view",
            path.display()
        );
    }
}

#[test]
fn pure_translation_commands_no_rotation() {
    // Experiment 3: the decoupling claim of §III.
    for name in ["exp3-persp-ideal.toml", "exp3-cata-ideal.toml"] {
        let (stop, trace) = run(&scenario_dir().join(name), &[]);
        assert_eq!(stop, Stop::Converged);
        for r in &trace {
            let w = r.report.law.velocity.fixed_rows::<3>(3).norm();
            assert!(
                w < 1e-12,
                "{name}: |ω| = {w:e} at iteration {}",
                r.iteration
            );
        }
        // …while the translation really moved the camera.
        assert!(trace[0].t_err_m > 1.0 && trace.last().unwrap().t_err_m < 1e-3);
    }
}

#[test]
fn rotation_error_decays_geometrically_whatever_the_translation() {
    // ω = −λθu held for dt gives θu_{k+1} = (1 − λ dt) θu_k exactly (L_ω θu
    // = θu), independently of the translation: the decoupling of eq. (16).
    let (_, trace) = run(&scenario_dir().join("exp1-ideal.toml"), &[]);
    for pair in trace.windows(2).take(60) {
        let ratio = pair[1].r_err_deg / pair[0].r_err_deg;
        assert!((ratio - 0.9).abs() < 1e-9, "ratio {ratio}");
    }
}

#[test]
fn closest_pairing_has_a_higher_translational_gain_than_farthest() {
    // Experiment 4: v scales with 1/R, and R grows with the distance between
    // the paired points. Same first point (c4), so ω is unchanged.
    for camera in ["persp", "cata"] {
        let (_, closest) = run(
            &scenario_dir().join(format!("exp4-{camera}-closest-ideal.toml")),
            &[],
        );
        let (_, farthest) = run(
            &scenario_dir().join(format!("exp4-{camera}-farthest-ideal.toml")),
            &[],
        );
        let v0 = |t: &[IterationRecord]| t[0].report.law.velocity.fixed_rows::<3>(0).norm();
        assert!(v0(&closest) > v0(&farthest), "{camera}");
        let w = |t: &[IterationRecord]| t[0].report.law.velocity.fixed_rows::<3>(3).into_owned();
        assert!((w(&closest) - w(&farthest)).norm() < 1e-12, "{camera}");
    }
}

#[test]
fn paper_variants_stay_in_view_and_end_near_the_goal() {
    for path in scenarios("paper") {
        let (stop, trace) = run(&path, &[]);
        assert!(!stop.is_fault(), "{}: {stop:?}", path.display());
        let last = trace.last().unwrap();
        assert!(
            trace.iter().all(|r| r.observation.hidden == 0),
            "{}: the board left the view",
            path.display()
        );
        // Noise of variance 2 px² keeps ‖e‖ from vanishing; the pose must
        // still be close to the goal after the run's horizon.
        assert!(
            last.t_err_m < 0.1 && last.r_err_deg < 5.0,
            "{}: t_err {} m, r_err {} deg",
            path.display(),
            last.t_err_m,
            last.r_err_deg
        );
    }
}

#[test]
fn noise_free_calibration_error_still_converges_exactly() {
    // s* is measured through the same erroneous model, so the image — and the
    // pose — still converge; calibration error only bends the path.
    let (stop, trace) = run(
        &scenario_dir().join("exp2-paper.toml"),
        &[
            "observer.noise_variance_px2=0",
            "sim.max_iterations=2000",
            "sim.tol=1e-8",
        ],
    );
    assert_eq!(stop, Stop::Converged);
    let last = trace.last().unwrap();
    assert!(
        last.t_err_m < 1e-6 && last.r_err_deg < 1e-5,
        "{} {}",
        last.t_err_m,
        last.r_err_deg
    );
}
