//! Every control law on the committed baseline scenarios
//! (`datasets/scenarios/baselines/`), through the binary.

mod common;

use common::{assert_no_non_finite, root, vsphere};

/// Runs that lose the board on exp1's 178° rotation about the optical axis:
/// point IBVS with L̂ at the desired depths (advances) or at the current
/// ones (retreats: Chaumette 1998); the mean of the two converges.
const EXP1_FAILURES: [&str; 4] = [
    "exp1-ideal-ibvs-points",
    "exp1-ideal-ibvs-points-current",
    "exp1-ideal-ibvs-sphere",
    "exp1-ideal-ibvs-sphere-current",
];

#[test]
fn every_law_converges_on_the_ideal_experiments_but_ibvs_on_exp1() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = root().join("datasets/scenarios/baselines");
    let o = vsphere(
        &["simulate", "--all", dir.to_str().unwrap(), "--out", "runs"],
        tmp.path(),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    // Four runs lose the target, as their files declare ([sim] expect):
    // reported, not counted as failures.
    assert_eq!(o.status.code(), Some(0), "{stdout}{stderr}");
    assert!(
        stdout.contains("4 scenarios ended in the fault their file declares"),
        "{stdout}"
    );
    assert_eq!(
        stdout.matches("target-lost (expected)").count(),
        4,
        "{stdout}"
    );
    let mut seen = 0;
    for entry in std::fs::read_dir(tmp.path().join("runs")).unwrap() {
        let run = entry.unwrap().path();
        if !run.is_dir() {
            continue;
        }
        let name = run.file_name().unwrap().to_string_lossy().into_owned();
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap())
                .unwrap();
        let log = common::read_table(&run.join("log.csv"));
        let column = |c: &str| log.numbers(c);
        assert_no_non_finite(&run);
        seen += 1;
        if EXP1_FAILURES.contains(&name.as_str()) {
            assert_eq!(summary["status"], "target-lost", "{name}");
            let (t, vz) = (column("t_err_m"), column("vz"));
            if name.ends_with("-current") {
                // The camera retreat: backwards along the optical axis, ever faster.
                assert!(vz[0] < 0.0 && *t.last().unwrap() > 100.0, "{name}: {t:?}");
            } else {
                assert!(vz[0] > 0.0, "{name}: the desired-depth L̂ advances: {vz:?}");
            }
            continue;
        }
        assert_eq!(summary["converged"], true, "{name}: {summary}");
        assert!(summary["final_t_err_m"].as_f64().unwrap() < 1e-3, "{name}");
        assert!(
            summary["final_r_err_deg"].as_f64().unwrap() < 0.05,
            "{name}"
        );
        let decoupled = !name.contains("ibvs-sphere");
        if name.starts_with("exp3") && decoupled {
            // Pure translation: θu = 0 throughout, so ω = −λθu = 0 (and, for
            // ibvs-points, by the symmetry of the desired-depth L̂).
            assert!(
                summary["max_abs_w"].as_f64().unwrap() < 1e-12,
                "{name}: {summary}"
            );
        }
        if name.contains("ibvs") {
            // 2N or 3N features: the six e columns stay empty.
            assert!(log.column("e0").iter().all(String::is_empty));
        }
    }
    assert_eq!(seen, 22);
    for experiment in ["exp1", "exp2", "exp3-persp", "exp3-cata"] {
        let figure = tmp
            .path()
            .join(format!("runs/distance_to_goal_{experiment}.svg"));
        assert!(figure.is_file(), "{}", figure.display());
    }
}

#[test]
fn ibvs_points_is_refused_for_a_catadioptric_camera() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = root().join("datasets/scenarios/baselines/exp2-ideal-ibvs-sphere.toml");
    let o = vsphere(
        &[
            "simulate",
            scenario.to_str().unwrap(),
            "--out",
            "x",
            "--set",
            "stages.control.kind=ibvs-points",
        ],
        tmp.path(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("stages.control.kind") && err.contains("ibvs-sphere"),
        "{err}"
    );
}

#[test]
fn a_law_rejects_the_keys_of_another() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = root().join("datasets/scenarios/baselines/exp1-ideal-pbvs.toml");
    let o = vsphere(
        &[
            "simulate",
            scenario.to_str().unwrap(),
            "--out",
            "x",
            "--set",
            "stages.control.r_hat=0.2",
        ],
        tmp.path(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("r_hat") && !err.contains("panicked"), "{err}");
    let o = vsphere(
        &[
            "simulate",
            scenario.to_str().unwrap(),
            "--out",
            "x",
            "--set",
            "stages.control.desired_depth=-2",
        ],
        tmp.path(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("stages.control.desired_depth"), "{err}");
}

#[test]
fn the_research_law_reaches_the_goal_on_the_ideal_experiments() {
    // virtual-sphere-2d (docs/virtual-sphere-2d.md): image measurements
    // only. Its first version settled where e = 0 away from the goal
    // (1.4 m, 45° on exp1) and lost the target on exp3: the final pose
    // error is what this test holds it to.
    let tmp = tempfile::tempdir().unwrap();
    let dir = root().join("datasets/scenarios/research");
    for experiment in ["exp1", "exp2", "exp3-persp", "exp3-cata"] {
        let name = format!("{experiment}-ideal-virtual-sphere-2d");
        let scenario = dir.join(format!("{name}.toml"));
        let o = vsphere(
            &["simulate", scenario.to_str().unwrap(), "--out", &name],
            tmp.path(),
        );
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{name}: {stderr}");
        let run = tmp.path().join(&name);
        assert_no_non_finite(&run);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["converged"], true, "{name}: {summary}");
        let t = summary["final_t_err_m"].as_f64().unwrap();
        let r = summary["final_r_err_deg"].as_f64().unwrap();
        assert!(t < 1e-3 && r < 0.05, "{name}: {t} m, {r}°");
        if experiment.starts_with("exp3") {
            // Pure translation: the rotational features move only through
            // the differences of the spheres' radii, so ω stays small (the
            // paper's law: ω = 0 exactly, above).
            let w = summary["max_abs_w"].as_f64().unwrap();
            assert!(w < 0.01, "{name}: max |ω| {w}");
        }
    }
}
