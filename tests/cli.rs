//! The `vsphere` binary as a user drives it: outputs, overrides, exit codes
//! and error messages. Each test runs in a temporary folder.

use std::path::Path;
use std::process::{Command, Output};

mod common;

use common::{assert_no_non_finite, root, vsphere};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn scenario(name: &str) -> String {
    root()
        .join("datasets/scenarios")
        .join(format!("{name}.toml"))
        .to_string_lossy()
        .into_owned()
}

/// A copy of exp1-ideal with `edit` applied to its text, in `dir`.
fn edited_scenario(dir: &Path, edit: impl Fn(String) -> String) -> String {
    edited(dir, "exp1-ideal", "edited.toml", edit)
}

fn assert_clean_failure(o: &Output, code: i32, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected `{n}` in: {err}");
    }
}

#[test]
fn simulate_writes_logs_summary_and_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &["simulate", &scenario("exp1-paper"), "--out", "run"],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("run"), "{}", stdout(&o));
    let dir = tmp.path().join("run");
    let log = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    assert!(log.starts_with("iter,e0,e1,e2,e3,e4,e5,vx,vy,vz,wx,wy,wz,t_err_m,r_err_deg,r"));
    let rows: Vec<&str> = log.lines().skip(1).collect();
    assert_eq!(rows.len(), 300); // the paper variant's fixed horizon
    assert!(!log.to_lowercase().contains("nan") && !log.contains("inf"));
    let points = std::fs::read_to_string(dir.join("points.csv")).unwrap();
    assert!(points.starts_with("iter,point,u,v\n0,c0,"));
    assert_eq!(points.lines().count(), 1 + 300 * 45);

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "converged",
        "iterations",
        "final_t_err_m",
        "final_r_err_deg",
        "max_abs_w",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["iterations"], 300);
    assert_eq!(summary["board_always_seen"], true);
    // The paper's 178° rotation: |ω| starts at λ·178° in rad.
    let max_w = summary["max_abs_w"].as_f64().unwrap();
    assert!((max_w - 0.1 * 178f64.to_radians()).abs() < 0.02, "{max_w}");
    // The summary's running figures agree with the log, row by row.
    let table = common::parse_table(&log);
    let column = |name: &str| table.numbers(name);
    let max_abs = |names: &[&str]| {
        names
            .iter()
            .flat_map(|n| column(n))
            .fold(0f64, |m, x| vsphere::finite::max_or_nan(m, x.abs()))
    };
    // (serde_json reads floats to within an ulp, not exactly.)
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-14 * b.abs();
    assert!(same(max_w, max_abs(&["wx", "wy", "wz"])));
    let max_v = summary["max_abs_v"].as_f64().unwrap();
    assert!(same(max_v, max_abs(&["vx", "vy", "vz"])));
    for (key, name) in [
        ("final_t_err_m", "t_err_m"),
        ("final_r_err_deg", "r_err_deg"),
        ("final_e_norm", "e_norm"),
    ] {
        let last = *column(name).last().unwrap();
        assert!(same(summary[key].as_f64().unwrap(), last), "{key}");
    }

    for stem in [
        "image_trajectories",
        "errors",
        "translational_velocity",
        "rotational_velocity",
        "camera_trajectory",
    ] {
        let png = image::open(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!((png.width(), png.height()), (800, 600));
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("polyline"),
            "{stem}.svg"
        );
    }
    assert_no_non_finite(&dir);
}

#[test]
fn overrides_change_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &[
            "simulate",
            &scenario("exp1-ideal"),
            "--out",
            "a",
            "--set",
            "sim.max_iterations=7",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let log = std::fs::read_to_string(tmp.path().join("a/log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 7);
}

#[test]
fn all_runs_every_scenario_and_prints_one_table() {
    let tmp = tempfile::tempdir().unwrap();
    let scenarios = tmp.path().join("scenarios");
    std::fs::create_dir(&scenarios).unwrap();
    for name in ["exp1-ideal", "exp3-cata-ideal"] {
        let text = std::fs::read_to_string(scenario(name))
            .unwrap()
            .replace(
                "../boards/",
                &format!("{}/datasets/boards/", root().display()),
            )
            .replace("../../calib/", &format!("{}/calib/", root().display()));
        std::fs::write(scenarios.join(format!("{name}.toml")), text).unwrap();
    }
    let o = vsphere(
        &["simulate", "--all", "scenarios", "--out", "runs"],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let table: Vec<&str> = out.lines().filter(|l| l.contains("converged")).collect();
    assert_eq!(table.len(), 2, "{out}");
    assert!(tmp.path().join("runs/exp1-ideal/summary.json").exists());
    assert!(tmp.path().join("runs/exp3-cata-ideal/log.csv").exists());
}

#[test]
fn unknown_key_names_the_key_and_suggests_the_nearest() {
    let tmp = tempfile::tempdir().unwrap();
    let path = edited_scenario(tmp.path(), |t| t.replace("lambda = 0.1", "lamda = 0.1"));
    let o = vsphere(&["simulate", &path, "--out", "x"], tmp.path());
    assert_clean_failure(&o, 2, &["edited.toml", "lamda", "did you mean `lambda`"]);
}

#[test]
fn unknown_stage_name_lists_the_valid_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &[
            "simulate",
            &scenario("exp1-ideal"),
            "--out",
            "x",
            "--set",
            "stages.homography.kind=ransac",
        ],
        tmp.path(),
    );
    assert_clean_failure(&o, 2, &["ransac", "sphere-dlt"]);
}

#[test]
fn out_of_range_values_name_the_field_and_the_range() {
    let tmp = tempfile::tempdir().unwrap();
    for (set, needles) in [
        (
            "stages.control.lambda=0",
            vec!["stages.control.lambda", "λ > 0"],
        ),
        (
            "stages.control.r_hat=-0.2",
            vec!["stages.control.r_hat", "R̂ > 0"],
        ),
        ("sim.tol=0", vec!["sim.tol", "> 0"]),
        (
            "sim.max_iterations=0",
            vec!["sim.max_iterations", "at least 1"],
        ),
        ("sim.dt=nan", vec!["sim.dt", "NaN"]),
        (
            "observer.noise_variance_px2=-1",
            vec!["observer.noise_variance_px2"],
        ),
        ("model_error.fu=inf", vec!["model_error.fu"]),
        ("poses.desired_depth=0", vec!["poses.desired_depth"]),
        (
            "stages.control.pair.p2=c4",
            vec!["stages.control.pair", "two distinct points"],
        ),
        (
            "stages.control.pair.p2=c99",
            vec!["stages.control.pair.p2", "c99", "a point of the board"],
        ),
        ("stages.control.pair.p2=nearest", vec!["nearest", "closest"]),
    ] {
        let o = vsphere(
            &[
                "simulate",
                &scenario("exp1-ideal"),
                "--out",
                "x",
                "--set",
                set,
            ],
            tmp.path(),
        );
        assert_clean_failure(&o, 2, &needles);
    }
}

#[test]
fn invalid_calibration_names_the_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let calib = std::fs::read_to_string(root().join("calib/paper-perspective.toml"))
        .unwrap()
        .replace("xi = 0.0", "xi = -0.5");
    std::fs::write(tmp.path().join("bad.toml"), calib).unwrap();
    let path = edited_scenario(tmp.path(), |t| {
        t.replace(
            &format!("{}/calib/paper-perspective.toml", root().display()),
            &tmp.path().join("bad.toml").display().to_string(),
        )
    });
    let o = vsphere(&["simulate", &path, "--out", "x"], tmp.path());
    assert_clean_failure(&o, 2, &["bad.toml", "`xi` = -0.5", "ξ ≥ 0"]);
}

#[test]
fn both_or_neither_start_pose_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let both = edited_scenario(tmp.path(), |t| {
        t.replace(
            "desired_in_start =",
            "start_in_desired = { t = [0.0, 0.0, 0.0], theta_u_deg = [0.0, 0.0, 0.0] }\ndesired_in_start =",
        )
    });
    let o = vsphere(&["simulate", &both, "--out", "x"], tmp.path());
    assert_clean_failure(
        &o,
        2,
        &["both desired_in_start and start_in_desired", "exactly one"],
    );
    let neither = edited_scenario(tmp.path(), |t| {
        t.lines()
            .filter(|l| !l.starts_with("desired_in_start"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    let o = vsphere(&["simulate", &neither, "--out", "x"], tmp.path());
    assert_clean_failure(&o, 2, &["neither", "exactly one"]);
}

#[test]
fn missing_files_and_bad_usage_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(&["simulate", "nope.toml", "--out", "x"], tmp.path());
    assert_clean_failure(&o, 2, &["nope.toml"]);
    let o = vsphere(&["simulate", "--out", "x"], tmp.path());
    assert_clean_failure(&o, 2, &[]);
    let o = vsphere(
        &[
            "simulate",
            &scenario("exp1-ideal"),
            "--out",
            "x",
            "--set",
            "novalue",
        ],
        tmp.path(),
    );
    assert_clean_failure(&o, 2, &["--set novalue", "key=value"]);
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = vsphere(&["simulate", "--all", "empty", "--out", "x"], tmp.path());
    assert_clean_failure(&o, 2, &["no scenario files"]);
}

#[test]
fn losing_the_target_mid_run_keeps_the_logs_and_exits_1() {
    // A gain of 1.9 over-rotates the camera on the first step (ω dt = −1.9 θu),
    // turning the board out of the perspective camera's view.
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &[
            "simulate",
            &scenario("exp1-ideal"),
            "--out",
            "lost",
            "--set",
            "stages.control.lambda=1.9",
        ],
        tmp.path(),
    );
    assert_clean_failure(&o, 1, &["target lost at iteration", "lost"]);
    let log = std::fs::read_to_string(tmp.path().join("lost/log.csv")).unwrap();
    assert!(
        log.lines().count() >= 2,
        "the rows before the loss are kept"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("lost/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["status"], "target-lost");
    assert_eq!(summary["converged"], false);
    assert!(summary["iteration"].as_u64().unwrap() >= 1);
    assert_no_non_finite(&tmp.path().join("lost"));
}

#[test]
fn bench_loop_times_every_stage_and_ends_with_the_loop_line() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &[
            "bench-loop",
            &scenario("exp1-images-ideal"),
            "--iterations",
            "5",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for stage in [
        "render",
        "detect",
        "refine",
        "lift",
        "homography",
        "decompose",
        "control",
    ] {
        assert!(
            out.lines().any(|l| l.starts_with(stage)),
            "no {stage} row in {out}"
        );
    }
    let last = out.lines().last().unwrap();
    let re = |l: &str| {
        let rest = l.strip_prefix("loop: median ")?;
        let (median, rest) = rest.split_once(" ms, p95 ")?;
        let (p95, rest) = rest.split_once(" ms, ")?;
        let hz = rest.strip_suffix(" Hz")?;
        Some((
            median.parse::<f64>().ok()?,
            p95.parse::<f64>().ok()?,
            hz.parse::<f64>().ok()?,
        ))
    };
    let (median, p95, hz) = re(last).unwrap_or_else(|| panic!("last line: {last}"));
    assert!(median > 0.0 && p95 >= median && (hz - 1e3 / median).abs() < 0.1 * hz);
    // The baseline: one bare AprilTag pass over the start frame, and the
    // loop's ratio to it.
    let bare = out
        .lines()
        .find_map(|l| {
            l.strip_prefix(
                "bare whole-image detection of the start frame at the scenario's settings: median ",
            )
        })
        .unwrap_or_else(|| panic!("no bare-detection line in {out}"));
    let (bare_ms, rest) = bare.split_once(" ms over 21 runs; loop / bare = ").unwrap();
    let (bare_ms, ratio): (f64, f64) = (bare_ms.parse().unwrap(), rest.parse().unwrap());
    assert!(
        bare_ms > 0.0 && (ratio - median / bare_ms).abs() <= 1e-3 + 0.01 * ratio,
        "{bare}"
    );
    // The corners the loop used, against the truth: a fraction of a pixel.
    let rms: f64 = out
        .lines()
        .find_map(|l| l.strip_prefix("board points in the loop: RMS "))
        .and_then(|r| r.split_once(" px")?.0.parse().ok())
        .unwrap_or_else(|| panic!("no corner line in {out}"));
    assert!(rms > 0.0 && rms < 0.5, "RMS {rms} px");
    let o = vsphere(
        &[
            "bench-loop",
            &scenario("exp1-images-ideal"),
            "--iterations",
            "0",
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn sigint_stops_a_run_with_whole_rows_and_an_interrupted_summary() {
    let tmp = tempfile::tempdir().unwrap();
    // An image run that cannot converge (a tolerance no run reaches) and
    // runs for many seconds, however fast the loop becomes.
    let child = Command::new(env!("CARGO_BIN_EXE_vsphere"))
        .current_dir(tmp.path())
        .args([
            "simulate",
            &scenario("exp1-images-paper"),
            "--out",
            "run",
            "--set",
            "sim.max_iterations=2000",
            "--set",
            "sim.tol=1e-300",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let log = tmp.path().join("run/log.csv");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&log)
        .map(|l| l.lines().count())
        .unwrap_or(0)
        < 4
    {
        assert!(started.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted after iteration"), "{err}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("run/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["status"], "interrupted");
    assert_no_non_finite(&tmp.path().join("run"));
    let text = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows.len() >= 4 && rows.len() < 2001);
    // The csv reader refuses a row of another width than the header.
    assert_eq!(
        common::parse_table(&text).rows.len(),
        rows.len() - 1,
        "a half-written row"
    );
    assert_eq!(
        summary["iterations"].as_u64().unwrap() as usize,
        rows.len() - 1
    );
}

#[test]
fn unwritable_outputs_are_runtime_errors() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("a_file"), "x").unwrap();
    // A folder under a regular file cannot be created, even by root.
    let o = vsphere(
        &["simulate", &scenario("exp1-ideal"), "--out", "a_file/run"],
        tmp.path(),
    );
    assert_clean_failure(&o, 1, &["a_file/run"]);
    // A full disk: /dev/full refuses every write.
    if !Path::new("/dev/full").exists() {
        vsphere::testing::cannot_run("a full disk: no /dev/full on this machine");
    } else {
        let seq = root().join("datasets/sequences/exp1-perspective");
        let frames = seq.join("00000*.png");
        let o = vsphere(
            &[
                "process",
                "--calib",
                root()
                    .join("calib/paper-perspective.toml")
                    .to_str()
                    .unwrap(),
                "--board",
                root()
                    .join("datasets/boards/paper-3x3.toml")
                    .to_str()
                    .unwrap(),
                "--desired",
                seq.join("desired.png").to_str().unwrap(),
                "--frames",
                frames.to_str().unwrap(),
                "--out",
                "/dev/full",
            ],
            tmp.path(),
        );
        assert_clean_failure(&o, 1, &["/dev/full", "No space left"]);
    }
}

/// Run `script` with `sh` in a private mount namespace (as root, or as a
/// user where user namespaces are allowed). None where neither works.
fn in_mount_namespace(script: &str) -> Option<Output> {
    for flags in [["-m"].as_slice(), ["-r", "-m"].as_slice()] {
        let probe = Command::new("unshare")
            .args(flags)
            .args(["sh", "-c", "mount -t tmpfs -o size=4k tmpfs /mnt"])
            .output();
        if probe.is_ok_and(|o| o.status.success()) {
            return Command::new("unshare")
                .args(flags)
                .args(["sh", "-c", script])
                .output()
                .ok();
        }
    }
    None
}

#[test]
fn a_disk_full_mid_run_keeps_whole_rows_and_exits_1() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::create_dir(dir.join("tiny")).unwrap();
    // A 64 KiB tmpfs fills up after a few dozen iterations of exp1; what
    // was written is copied out before the namespace goes.
    let script = format!(
        "mount -t tmpfs -o size=64k tmpfs {d}/tiny && \
         {bin} simulate {scenario} --out {d}/tiny/run 2> {d}/stderr; \
         echo $? > {d}/rc; cp -r {d}/tiny/run {d}/copy",
        d = dir.display(),
        bin = env!("CARGO_BIN_EXE_vsphere"),
        scenario = scenario("exp1-ideal"),
    );
    let Some(o) = in_mount_namespace(&script) else {
        return vsphere::testing::cannot_run("this machine cannot mount a tmpfs in a namespace");
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let rc = std::fs::read_to_string(dir.join("rc")).unwrap();
    let err = std::fs::read_to_string(dir.join("stderr")).unwrap();
    assert_eq!(rc.trim(), "1", "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let copy = dir.join("copy");
    let log = std::fs::read_to_string(copy.join("log.csv")).unwrap();
    let points = std::fs::read_to_string(copy.join("points.csv")).unwrap();
    for (name, text) in [("log.csv", &log), ("points.csv", &points)] {
        assert!(text.ends_with('\n'), "{name} ends mid-row");
        // The csv reader refuses a row of another width than the header.
        let table = common::parse_table(text);
        assert_eq!(
            table.rows.len(),
            text.lines().count() - 1,
            "{name} has a partial row"
        );
        assert!(!text.contains("NaN") && !text.contains("inf"), "{name}");
    }
    let last_iteration = |text: &str| common::parse_table(text).column("iter").pop().unwrap();
    let rows = log.lines().count() - 1;
    assert!(rows >= 5, "only {rows} rows before the disk filled");
    // Both files end at the same iteration.
    assert_eq!(last_iteration(&log), last_iteration(&points));
    assert!(!copy.join("summary.json.partial").exists());
    assert_no_non_finite(&copy);
}

/// The scenario `name` with `edit` applied to its text, written as `file`
/// in `dir` with absolute board and calibration paths.
fn edited(dir: &Path, name: &str, file: &str, edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(scenario(name)).unwrap();
    let text = text
        .replace(
            "../boards/",
            &format!("{}/datasets/boards/", root().display()),
        )
        .replace("../../calib/", &format!("{}/calib/", root().display()));
    let path = dir.join(file);
    std::fs::write(&path, edit(text)).unwrap();
    path.to_string_lossy().into_owned()
}

fn summary_of(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn an_unusable_desired_view_writes_a_summary_naming_the_depth_and_the_pair() {
    // The paper board at d* = 0.3 m through the f = 900 camera: most of it
    // falls outside the image.
    let tmp = tempfile::tempdir().unwrap();
    let path = edited(tmp.path(), "exp1-ideal", "near.toml", |t| {
        t.replace("desired_depth = 2.0", "desired_depth = 0.3")
    });
    let o = vsphere(&["simulate", &path, "--out", "near"], tmp.path());
    assert_clean_failure(
        &o,
        1,
        &[
            "poses.desired_depth = 0.3",
            "(c4, c5)",
            "increase poses.desired_depth",
        ],
    );
    let summary = summary_of(&tmp.path().join("near"));
    assert_eq!(summary["status"], "desired-unusable", "{summary}");
    assert_eq!(summary["iterations"], 0);
    // Nothing was logged: no claim about what was seen.
    assert!(summary.get("board_always_seen").is_none(), "{summary}");
    assert!(summary.get("final_t_err_m").is_none(), "{summary}");

    // Under --all it is in the table, and an undeclared fault exits 1.
    let all = tmp.path().join("all");
    std::fs::create_dir(&all).unwrap();
    std::fs::rename(&path, all.join("near.toml")).unwrap();
    let o = vsphere(
        &["simulate", "--all", all.to_str().unwrap(), "--out", "runs"],
        tmp.path(),
    );
    assert_clean_failure(
        &o,
        1,
        &["1 of 1 scenarios stopped on a fault they do not declare"],
    );
    assert!(stdout(&o).contains("desired-unusable"), "{}", stdout(&o));
    // Declared, the same fault is reported and exits 0.
    let text = std::fs::read_to_string(all.join("near.toml")).unwrap();
    std::fs::write(
        all.join("near.toml"),
        text.replace("tol = 1e-4", "tol = 1e-4\nexpect = \"desired-unusable\""),
    )
    .unwrap();
    let o = vsphere(
        &["simulate", "--all", all.to_str().unwrap(), "--out", "runs"],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("desired-unusable (expected)"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn tags_too_small_to_detect_are_not_said_to_have_left_the_view() {
    // A 640×480, f = 160, ξ = 1 camera with the whole board in the middle
    // of the image at the start: every tag is in view, none is detected.
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("small.toml"),
        "model = \"unified\"\nfu = 160.0\nfv = 160.0\nskew = 0.0\nu0 = 320.0\nv0 = 240.0\nxi = 1.0\nwidth = 640\nheight = 480\n",
    )
    .unwrap();
    let calib = tmp.path().join("small.toml");
    let path = edited(tmp.path(), "exp3-cata-images-ideal", "s.toml", |t| {
        t.replace(
            &format!("{}/calib/paper-catadioptric.toml", root().display()),
            calib.to_str().unwrap(),
        )
        .replace("expect = \"target-lost\"", "")
    });
    // Some tags detected, the pair's centre tag not; then none at all.
    for (start, says) in [
        ("t = [0.4, 0.0, -0.2]", "virtual-sphere point `c4` is in the image but was not detected (10 of 45 board points detected, 45 in the image"),
        ("t = [0.0, 0.0, -1.5]", "(0 tags; 0 of 45 board points detected, 45 in the image"),
    ] {
        let text = std::fs::read_to_string(&path).unwrap();
        let moved = tmp.path().join("moved.toml");
        std::fs::write(&moved, text.replace("t = [-0.5, 2.6, -0.5]", start)).unwrap();
        let o = vsphere(&["simulate", moved.to_str().unwrap(), "--out", "small"], tmp.path());
        assert_clean_failure(&o, 1, &[says, "AprilTag needs about 10 px"]);
        assert!(!stderr(&o).contains("left the view"), "{}", stderr(&o));
    }
}

#[test]
fn render_past_the_end_of_a_run_says_so_in_words() {
    let tmp = tempfile::tempdir().unwrap();
    let path = edited(tmp.path(), "exp1-images-ideal", "r.toml", |t| t);
    let o = vsphere(
        &[
            "render",
            &path,
            "--pose",
            "iter:5",
            "--set",
            "sim.max_iterations=2",
            "--out",
            "x.png",
        ],
        tmp.path(),
    );
    assert_clean_failure(&o, 1, &["ended before iteration 5 (max-iterations)"]);
    let err = stderr(&o);
    assert!(
        !err.contains("MaxIterations") && !err.contains('{'),
        "{err}"
    );
}

#[test]
fn process_reads_neither_desired_as_a_frame_nor_misnames_a_scenario_field() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = root().join("datasets/sequences/exp1-perspective");
    let run = |desired: &Path, config: &str, out: &str| {
        common::process(
            tmp.path(),
            desired,
            seq.to_str().unwrap(),
            Path::new(config),
            &["--out", out],
        )
    };
    // desired.png sits in the folder: 40 frames, not 41.
    let o = run(
        &seq.join("desired.png"),
        &scenario("exp1-images-ideal"),
        "v.csv",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("40 frames:"), "{}", stdout(&o));
    let frames = common::read_table(&tmp.path().join("v.csv")).column("frame");
    assert!(!frames.contains(&"desired.png".to_string()));
    assert_eq!(frames.len(), 40);
    // A missing --desired is a usage error, like a missing --frames.
    let o = run(
        &tmp.path().join("nope.png"),
        &scenario("exp1-images-ideal"),
        "w.csv",
    );
    assert_clean_failure(&o, 2, &["--desired", "nope.png"]);
    // A scenario as --config: the field is named as the file spells it.
    let path = edited(tmp.path(), "exp1-images-ideal", "bad.toml", |t| {
        t.replace("p1 = \"c4\"", "p1 = \"c44\"")
    });
    let o = run(&seq.join("desired.png"), &path, "x.csv");
    assert_clean_failure(&o, 2, &["stages.control.pair.p1"]);
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The noise floor of the paper's experiment 1 (2 px² noise, 10% model
/// error): `settled`, exit 0, with the floor recomputed here from
/// `log.csv` (the median ‖e‖ of the last 50 iterations fell by less than
/// 30% from the 50 before) and printed as the demo prints it. The same run
/// cut short while ‖e‖ still falls ends `max-iterations`; an ideal run
/// still ends `converged`.
#[test]
fn exp1_paper_settles_at_its_noise_floor_and_says_where() {
    let tmp = tempfile::tempdir().unwrap();
    let o = vsphere(
        &["simulate", &scenario("exp1-paper"), "--out", "run"],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = summary_of(&tmp.path().join("run"));
    assert_eq!(summary["status"], "settled", "{summary}");
    assert_eq!(summary["converged"], false);
    let log = common::read_table(&tmp.path().join("run/log.csv"));
    let e: Vec<Vec<f64>> = (0..6).map(|i| log.numbers(&format!("e{i}"))).collect();
    let norms: Vec<f64> = (0..e[0].len())
        .map(|row| (0..6).map(|i| e[i][row].powi(2)).sum::<f64>().sqrt())
        .collect();
    assert_eq!(norms.len(), 300);
    let (last, before) = (median(&norms[250..]), median(&norms[200..250]));
    assert!(last >= 0.7 * before, "{last} vs {before}");
    let floor = &summary["floor"];
    assert_eq!(floor["window"], 50);
    let e_floor = floor["e_norm_median"].as_f64().unwrap();
    assert!(
        (e_floor - last).abs() <= 1e-12 * last,
        "{e_floor} vs {last}"
    );
    let t = log.numbers("t_err_m");
    let t_mean = t[250..].iter().sum::<f64>() / 50.0;
    let t_floor = floor["t_err_m_mean"].as_f64().unwrap();
    assert!((t_floor - t_mean).abs() <= 1e-12, "{t_floor} vs {t_mean}");
    // The paper's setting rests centimetres and degrees from the goal.
    assert!((0.01..0.15).contains(&t_floor), "{t_floor}");
    let r_floor = floor["r_err_deg_mean"].as_f64().unwrap();
    assert!((0.2..5.0).contains(&r_floor), "{r_floor}");
    let out = stdout(&o);
    assert!(
        out.contains("exp1-paper: settled at its noise floor after 300 iterations"),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "floor over the last 50 iterations: median ‖e‖ = {e_floor:.3e}"
        )),
        "{out}"
    );

    // Cut at 120 iterations, the error is still falling (the median of
    // iterations 70–119 is below 0.7 of 20–69).
    let o = vsphere(
        &[
            "simulate",
            &scenario("exp1-paper"),
            "--set",
            "sim.max_iterations=120",
            "--out",
            "short",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let short = summary_of(&tmp.path().join("short"));
    assert!(
        median(&norms[70..120]) < 0.7 * median(&norms[20..70]),
        "the fixture must still be falling at 120"
    );
    assert_eq!(short["status"], "max-iterations", "{short}");
    assert!(short.get("floor").is_none());

    let o = vsphere(
        &["simulate", &scenario("exp1-ideal"), "--out", "ideal"],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let ideal = summary_of(&tmp.path().join("ideal"));
    assert_eq!(ideal["status"], "converged");
}

#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_the_run_quietly_after_its_files() {
    // `vsphere simulate … | head -0`: the reader is gone before the
    // summary is printed. The run ends on SIGPIPE, as Unix tools do, not
    // with a panic, and its files are whole.
    use std::os::unix::process::ExitStatusExt;
    let tmp = tempfile::tempdir().unwrap();
    let mut child = common::command(tmp.path())
        .args(["simulate", &scenario("exp1-ideal"), "--out", "run"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    let err = stderr(&output);
    assert!(!err.contains("panicked"), "{err}");
    // SIGPIPE is 13 on every Unix.
    assert_eq!(output.status.signal(), Some(13), "{:?}", output.status);
    let summary = summary_of(&tmp.path().join("run"));
    assert_eq!(summary["status"], "converged", "{summary}");
}

/// Realistic-render options out of range, a missing environment map and
/// distractors that do not fit are configuration errors (exit 2) naming
/// the field, the value and what was expected; never a panic.
#[test]
fn bad_realism_options_are_config_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 7] = [
        (
            "observer.renderer.sensor.gain=-1",
            &["sensor.gain", "-1", "grey levels per electron"],
        ),
        (
            "observer.renderer.sensor.bit_depth=20",
            &["sensor.bit_depth", "20", "1..=16"],
        ),
        (
            "observer.renderer.sensor.jpeg_quality=0",
            &["sensor.jpeg_quality", "1..=100"],
        ),
        (
            "observer.renderer.motion.exposure=nan",
            &["motion.exposure", "NaN"],
        ),
        (
            "observer.renderer.optics.field_of_view_deg=400",
            &["optics.field_of_view_deg", "400"],
        ),
        (
            "observer.renderer.scene={kind = \"environment-map\", image = \"nowhere.png\"}",
            &[
                "observer.renderer.scene.image",
                "nowhere.png",
                "equirectangular",
            ],
        ),
        (
            "observer.renderer.distractors={tags = 24, tag_size = 0.3}",
            &["observer.renderer.distractors", "fit beside the board"],
        ),
    ];
    for (set, needles) in cases {
        let o = vsphere(
            &[
                "render",
                &scenario("exp1-images-ideal"),
                "--out",
                "x.png",
                "--set",
                set,
            ],
            tmp.path(),
        );
        assert_clean_failure(&o, 2, needles);
    }
    let o = vsphere(
        &[
            "render",
            &scenario("exp1-images-ideal"),
            "--out",
            "x.png",
            "--moving-with",
            "1,2,3",
        ],
        tmp.path(),
    );
    assert_clean_failure(&o, 2, &["--moving-with"]);
}
