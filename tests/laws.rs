//! The baseline laws (`pbvs`, `classic-2.5d`) on the committed baseline
//! scenarios, through the binary: every run converges; under the pure
//! translation of exp3 neither commands any rotation.

mod common;

use common::{assert_no_non_finite, root, vsphere};

#[test]
fn baseline_laws_converge_on_the_ideal_experiments() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = root().join("datasets/scenarios/baselines");
    let o = vsphere(
        &["simulate", "--all", dir.to_str().unwrap(), "--out", "runs"],
        tmp.path(),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut seen = 0;
    for entry in std::fs::read_dir(tmp.path().join("runs")).unwrap() {
        let run = entry.unwrap().path();
        let name = run.file_name().unwrap().to_string_lossy().into_owned();
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["converged"], true, "{name}: {summary}");
        assert!(summary["final_t_err_m"].as_f64().unwrap() < 1e-3, "{name}");
        assert!(
            summary["final_r_err_deg"].as_f64().unwrap() < 0.05,
            "{name}"
        );
        assert_eq!(summary["board_always_in_view"], true, "{name}");
        if name.starts_with("exp3") {
            // Pure translation: θu = 0 throughout, so ω = −λθu = 0.
            assert!(
                summary["max_abs_w"].as_f64().unwrap() < 1e-12,
                "{name}: {summary}"
            );
        }
        // Neither law has a virtual sphere: the r column is empty.
        let log = std::fs::read_to_string(run.join("log.csv")).unwrap();
        let r_column = log
            .lines()
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == "r")
            .unwrap();
        assert!(log
            .lines()
            .skip(1)
            .all(|l| l.split(',').nth(r_column) == Some("")));
        assert_no_non_finite(&run);
        seen += 1;
    }
    assert_eq!(seen, 8);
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
