//! The estimation options end to end: the accuracy study's must-show (the
//! improved settings halve the paper's final error on paired seeds), a lost
//! pair point predicted through the homography, and bad options refused.

use std::path::Path;
mod common;

use common::{root, vsphere};

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    assert!(n > 0);
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn p95(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[(0.95 * v.len() as f64).ceil() as usize - 1]
}

/// The final errors (m, deg) of `variant` on `experiment` in geometry,
/// seed by seed, from runs.csv.
fn final_errors(dir: &Path, experiment: &str, variant: &str) -> (Vec<f64>, Vec<f64>) {
    let table = common::read_table(&dir.join("runs.csv"));
    let experiments = table.column("experiment");
    let settings = table.column("setting");
    let variants = table.column("variant");
    let seeds = table.column("seed");
    let rows = table.number_rows(&["t_err_m", "r_err_deg"]);
    let mut picked: Vec<(u64, f64, f64)> = (0..rows.len())
        .filter(|&i| {
            experiments[i] == experiment && settings[i] == "geometry" && variants[i] == variant
        })
        .map(|i| (seeds[i].parse().unwrap(), rows[i][0], rows[i][1]))
        .collect();
    picked.sort_by_key(|p| p.0);
    assert_eq!(
        picked.iter().map(|p| p.0).collect::<Vec<_>>(),
        (1..=20).collect::<Vec<_>>(),
        "{experiment} {variant}: seeds 1..=20, each once"
    );
    picked.into_iter().map(|p| (p.1, p.2)).unzip()
}

#[test]
fn every_option_on_halves_the_papers_final_error_of_exp1_and_exp2_on_paired_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &[
            "accuracy-study",
            "--seeds",
            "20",
            "--out",
            "study",
            "--report",
            "accuracy.md",
            "--scenarios",
            &root().join("datasets/scenarios").to_string_lossy(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = tmp.path().join("study");
    // 4 experiments × 7 variants × 20 seeds, every one finished.
    assert_eq!(
        common::read_table(&dir.join("runs.csv"))
            .column("stop")
            .len(),
        560
    );
    for experiment in ["exp1", "exp2"] {
        let (t_paper, r_paper) = final_errors(&dir, experiment, "paper");
        let (t_all, r_all) = final_errors(&dir, experiment, "all-options");
        let t_ratio = median(&t_all) / median(&t_paper);
        let r_ratio = median(&r_all) / median(&r_paper);
        assert!(t_ratio <= 0.5, "{experiment}: translation {t_ratio:.3}×");
        assert!(r_ratio <= 0.5, "{experiment}: rotation {r_ratio:.3}×");
        assert!(p95(&t_all) < p95(&t_paper), "{experiment}: translation p95");
        assert!(p95(&r_all) < p95(&r_paper), "{experiment}: rotation p95");
    }
    let report = std::fs::read_to_string(tmp.path().join("accuracy.md")).unwrap();
    assert!(
        report.contains("| exp1 | all-options | 20/20 |"),
        "{report}"
    );
    for figure in [
        "accuracy_geometry_translation",
        "accuracy_geometry_rotation",
    ] {
        assert!(
            report.contains(&format!("![{figure}](study/{figure}.png)")),
            "{report}"
        );
        assert!(dir.join(format!("{figure}.svg")).is_file());
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_pair_point_out_of_view_is_predicted_through_the_homography_and_counted() {
    // Shifted 1.3 m sideways, the start view loses the board's right
    // column (30 of 45 points stay): with P1 = c8 the paper's law stops.
    let tmp = tempfile::tempdir().unwrap();
    let args = |out: &'static str| {
        vec![
            "simulate".to_string(),
            root()
                .join("datasets/scenarios/exp1-ideal.toml")
                .to_string_lossy()
                .into_owned(),
            "--out".into(),
            out.into(),
            "--set".into(),
            "poses.desired_in_start={t = [1.3, 0.3, 0.0], theta_u_deg = [0.0, 0.0, 0.0]}".into(),
            "--set".into(),
            "stages.control.pair={p1 = \"c8\", p2 = \"c5\"}".into(),
        ]
    };
    let paper: Vec<String> = args("paper");
    let o = vsphere(
        &paper.iter().map(String::as_str).collect::<Vec<_>>(),
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("virtual-sphere point `c8` left the view"),
        "{stderr}"
    );

    let mut predicted = args("predicted");
    predicted.extend([
        "--set".into(),
        "stages.estimation.predict_lost_pair=true".into(),
    ]);
    let o = vsphere(
        &predicted.iter().map(String::as_str).collect::<Vec<_>>(),
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&tmp.path().join("predicted"));
    assert_eq!(s["status"], "converged", "{s}");
    let count = s["pair_predicted_iterations"].as_u64().unwrap();
    assert!((1..=10).contains(&count), "{s}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!("in {count} iterations P1 or P2 was not seen")),
        "{stdout}"
    );
    // The log's first row has no c8 in the image, yet a velocity.
    let points = common::read_table(&tmp.path().join("predicted/points.csv"));
    let first: Vec<String> = points
        .column("iter")
        .iter()
        .zip(points.column("point"))
        .filter(|(i, _)| i.as_str() == "0")
        .map(|(_, p)| p)
        .collect();
    assert!(
        !first.is_empty() && !first.iter().any(|p| p == "c8"),
        "{first:?}"
    );
}

#[test]
fn zero_desired_frames_is_a_config_error_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &[
            "simulate",
            &root()
                .join("datasets/scenarios/exp1-paper.toml")
                .to_string_lossy(),
            "--out",
            "run",
            "--set",
            "stages.estimation.desired_frames=0",
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("stages.estimation.desired_frames"),
        "{stderr}"
    );
    assert!(stderr.contains("at least 1 frame"), "{stderr}");
}
