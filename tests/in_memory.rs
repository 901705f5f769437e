//! `sim::run_in_memory` (what the Python package's `simulate` returns)
//! against the files `write_run` writes for the same scenario: the same
//! rows, read back from `log.csv`, and the same summary but for the
//! figures, on a converging, a settling, a faulting and a short run.

use vsphere::config::Scenario;
use vsphere::sim::{run_in_memory, write_run, LogRow, RunOptions};

mod common;

fn check(name: &str, overrides: &[&str]) {
    let path = common::root().join("datasets/scenarios").join(name);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = Scenario::load(&path, &overrides).expect("the scenario loads");
    let dir = tempfile::tempdir().expect("a temporary folder");
    let written = write_run(
        &scenario,
        dir.path(),
        &indicatif::ProgressBar::hidden(),
        RunOptions::default(),
    )
    .expect("the run writes its files");
    let memory = run_in_memory(&scenario, None);
    let rows: Vec<LogRow> =
        vsphere::rows::read_csv(&dir.path().join("log.csv")).expect("log.csv reads back");
    assert_eq!(rows.len(), written.iterations as usize, "{name}");
    // Exact: the CSV writer prints each f64 so that it reads back as itself.
    assert_eq!(memory.log, rows, "{name}: rows differ from log.csv");
    let file: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("summary.json")).expect("summary.json"),
    )
    .expect("summary.json parses");
    assert!(
        !written.figures.is_empty(),
        "{name}: write_run draws figures"
    );
    assert!(memory.summary.figures.is_empty());
    let mut expected = file;
    expected["figures"] = serde_json::json!([]);
    assert_eq!(
        serde_json::to_value(&memory.summary).expect("the summary serialises"),
        expected,
        "{name}: summary differs from summary.json"
    );
}

#[test]
fn a_converging_run_in_memory_is_the_written_one() {
    check("exp1-ideal.toml", &[]);
}

#[test]
fn a_settling_noisy_run_in_memory_is_the_written_one() {
    check("exp2-paper.toml", &[]);
}

#[test]
fn a_run_that_loses_its_target_at_once_in_memory_is_the_written_one() {
    // exp3's catadioptric start: tags too small to detect, target lost at iteration 0.
    check("exp3-cata-images-ideal.toml", &[]);
}

#[test]
fn a_short_run_in_memory_is_the_written_one() {
    check("exp1-images-ideal.toml", &["sim.max_iterations=3"]);
}
