//! `vsphere sweep` and `sweep-merge` on `datasets/sweeps/smoke.toml`: the
//! shards merge into exactly the single run's files, whatever the thread
//! count, and bad shards or incomplete merges are clear errors.

mod common;

use common::{assert_no_non_finite, root, vsphere};
use std::path::Path;
use std::process::Output;

fn sweep(out: &Path, extra: &[&str], threads: Option<&str>) -> Output {
    let file = root().join("datasets/sweeps/smoke.toml");
    let mut command = common::command(&root());
    command
        .args([
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra);
    if let Some(n) = threads {
        command.env("RAYON_NUM_THREADS", n);
    }
    common::run(&mut command)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn shards_merge_into_the_single_run_whatever_the_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let whole = sweep(&dir.join("whole"), &[], Some("2"));
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    let runs = read(&dir.join("whole/runs.csv"));
    let rows = runs.lines().count() - 1;
    assert!(rows > 0 && rows <= 60, "smoke has {rows} runs");
    assert_no_non_finite(&dir.join("whole"));
    for file in [
        "table.csv",
        "table.md",
        "success_by_rotation.png",
        "straightness.svg",
        "sweep.json",
    ] {
        assert!(dir.join("whole").join(file).is_file(), "{file}");
    }
    // Every run moved the camera; converged runs took at least one step.
    let table = common::parse_table(&runs);
    let (iterations, path) = (table.numbers("iterations"), table.numbers("path_m"));
    let (outcome, final_t) = (table.column("outcome"), table.numbers("final_t_m"));
    assert!(!outcome.is_empty());
    for k in 0..outcome.len() {
        assert!(iterations[k] >= 1.0 && path[k] > 0.0, "run {k}");
        if outcome[k] == "converged" {
            assert!(final_t[k] < 0.15, "run {k}: {}", final_t[k]);
        }
    }
    // The table names the law first, one row per law and camera.
    let table = read(&dir.join("whole/table.csv"));
    assert!(table.starts_with("law,camera,runs,"));
    assert_eq!(table.lines().count(), 1 + 3 * 2, "{table}");

    let single_thread = sweep(&dir.join("one"), &[], Some("1"));
    assert!(single_thread.status.success());
    assert_eq!(
        read(&dir.join("one/runs.csv")),
        runs,
        "thread count changed the runs"
    );

    for (i, threads) in [(0, "1"), (1, "2"), (2, "2")] {
        let shard = format!("{i}/3");
        let o = sweep(
            &dir.join(format!("shard{i}")),
            &["--shard", &shard],
            Some(threads),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let shard_rows: usize = (0..3)
        .map(|i| {
            read(&dir.join(format!("shard{i}/runs.csv")))
                .lines()
                .count()
                - 1
        })
        .sum();
    assert_eq!(shard_rows, rows);
    let merged = dir.join("merged");
    let o = vsphere(
        &[
            "sweep-merge",
            dir.join("shard2").to_str().unwrap(),
            dir.join("shard0").to_str().unwrap(),
            dir.join("shard1").to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for file in ["runs.csv", "table.csv", "table.md"] {
        assert_eq!(
            read(&merged.join(file)),
            read(&dir.join("whole").join(file)),
            "{file}"
        );
    }

    // A missing shard, or one given twice, is refused.
    let o = vsphere(
        &[
            "sweep-merge",
            dir.join("shard0").to_str().unwrap(),
            dir.join("shard1").to_str().unwrap(),
            "--out",
            dir.join("bad").to_str().unwrap(),
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("a shard is missing"));
    let o = vsphere(
        &[
            "sweep-merge",
            dir.join("shard0").to_str().unwrap(),
            dir.join("shard0").to_str().unwrap(),
            "--out",
            dir.join("bad").to_str().unwrap(),
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("more than one folder"));
}

#[test]
fn bad_shards_and_sweep_files_are_usage_errors() {
    let tmp = tempfile::tempdir().unwrap();
    for shard in ["3/3", "x", "1/0"] {
        let o = sweep(&tmp.path().join("x"), &["--shard", shard], None);
        assert_eq!(o.status.code(), Some(2), "{shard}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("expected i/N"));
    }
    let text = read(&root().join("datasets/sweeps/smoke.toml"))
        .replace(
            "../scenarios/",
            &format!("{}/datasets/scenarios/", root().display()),
        )
        .replace("rotation_deg = [0.0, 90.0]", "rotation_deg = [0.0, 190.0]");
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let o = vsphere(&["sweep", bad.to_str().unwrap(), "--out", "x"], tmp.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("rotation_deg") && err.contains("hi ≤ 180"),
        "{err}"
    );
}

/// A sweep whose bases observe through images runs them as images: the
/// `observer` column says so, the rows are the same whatever the thread
/// count and sharding, and a law's rows are those of a sweep of that law
/// alone (whose whole-image searches are its own, not read back from the
/// other law's runs of the same start), the runs stop once they stayed
/// within the bounds, and a point-noise level with an image base is refused.
#[test]
fn image_bases_run_as_images_deterministically() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let scenarios = root().join("datasets/scenarios");
    let file = dir.join("images.toml");
    let write = |noise: &str, laws: &[&str]| {
        let laws: String = laws
            .iter()
            .map(|law| format!("\n[[laws]]\nkind = \"{law}\"\n"))
            .collect();
        std::fs::write(
            &file,
            format!(
                "name = \"images\"\nbases = [\"{}\", \"{}\"]\nseed = 3\nstarts = 2\nrotation_deg = [0.0, 30.0]\ntranslation_m = [0.0, 0.2]\nnoise_variance_px2 = [{noise}]\nmodel_error = [1.1]\nmax_iterations = 120\nstop_within_bounds_for = 5\n{laws}",
                scenarios.join("exp1-images-paper.toml").display(),
                scenarios.join("exp2-images-paper.toml").display()
            ),
        )
        .unwrap();
    };
    write("0.0", &["pbvs"]);
    let run = |out: &str, extra: &[&str], threads: &str| {
        let mut command = common::command(&root());
        command
            .args(["sweep", file.to_str().unwrap(), "--out"])
            .arg(dir.join(out))
            .args(extra)
            .env("RAYON_NUM_THREADS", threads);
        let o = common::run(&mut command);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        read(&dir.join(out).join("runs.csv"))
    };
    // Every row but its run number.
    let rows = |runs: &str, law: &str| -> Vec<String> {
        runs.lines()
            .skip(1)
            .filter(|l| l.split(',').nth(2) == Some(law))
            .map(|l| l.split_once(',').unwrap().1.to_string())
            .collect()
    };
    let pbvs_alone = rows(&run("pbvs", &[], "2"), "pbvs");
    assert_eq!(pbvs_alone.len(), 4);
    write("0.0", &["virtual-sphere", "pbvs"]);
    let whole = run("whole", &[], "2");
    assert_eq!(
        rows(&whole, "pbvs"),
        pbvs_alone,
        "the other law changed pbvs's runs"
    );
    let table = common::parse_table(&whole);
    assert_eq!(table.column("observer"), vec!["images"; 8], "{whole}");
    assert_eq!(table.column("outcome"), vec!["converged"; 8], "{whole}");
    // Stopped 5 iterations after entering the bounds, well before 120.
    for (k, n) in table.numbers("iterations").iter().enumerate() {
        assert!((1.0..60.0).contains(n), "run {k}: {n} iterations");
    }
    assert_eq!(run("one", &[], "1"), whole, "thread count changed the runs");
    let shards: Vec<String> = (0..2)
        .map(|i| run(&format!("shard{i}"), &["--shard", &format!("{i}/2")], "1"))
        .collect();
    let mut lines: Vec<&str> = shards.iter().flat_map(|s| s.lines().skip(1)).collect();
    lines.sort_by_key(|l| l.split(',').next().unwrap().parse::<usize>().unwrap());
    assert_eq!(lines, whole.lines().skip(1).collect::<Vec<_>>());

    write("2.0", &["virtual-sphere"]);
    let mut command = common::command(&root());
    command
        .args(["sweep", file.to_str().unwrap(), "--out"])
        .arg(dir.join("bad"));
    let o = common::run(&mut command);
    assert_eq!(o.status.code(), Some(2));
    let message = String::from_utf8_lossy(&o.stderr);
    assert!(
        message.contains("noise_variance_px2") && message.contains("noise_sigma"),
        "{message}"
    );
}
