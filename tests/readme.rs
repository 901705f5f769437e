//! Every shell example of the README runs, as a reader would type it, in a
//! fresh folder that holds the repository's inputs (`datasets`, `calib`,
//! `scripts`, `tests/data`) and nothing else, with `vsphere` on the PATH. The blocks run
//! in order, so a later command may read what an earlier one wrote (as the
//! README's `process` example reads the frames of the `simulate` before it).
//!
//! Only the counts are made smaller, by appending a flag the command
//! already has (`--set sim.max_iterations=…`, `--poses 2`): a flag given
//! twice takes its last value, so every documented flag is still parsed and
//! checked. Lines of `make` (this test runs inside `make test`), `cargo`,
//! `sbatch` and Slurm are not run, nor the Python install line, which `make
//! python-test` runs (and whose ```python blocks `python/tests` runs); a line that is none of these and not a
//! `vsphere` command fails the test, as does a command that exits non-zero
//! or an ellipsis standing for a real argument.

mod common;

use std::path::Path;

/// The shell commands of the README's ```sh blocks, continuation lines
/// joined and comments removed, with the README line each starts on.
fn readme_commands(text: &str) -> Vec<(usize, String)> {
    let mut commands = Vec::new();
    let mut in_block = false;
    let mut pending: Option<(usize, String)> = None;
    for (i, line) in text.lines().enumerate() {
        let number = i + 1;
        if line.trim_start().starts_with("```") {
            in_block = line.trim() == "```sh";
            assert!(
                pending.is_none(),
                "README.md:{number}: a block ends in a `\\`"
            );
            continue;
        }
        if !in_block {
            continue;
        }
        let code = strip_comment(line);
        let (start, mut command) = pending.take().unwrap_or((number, String::new()));
        let continued = code.trim_end().ends_with('\\');
        command.push_str(code.trim_end().trim_end_matches('\\').trim());
        command.push(' ');
        if continued {
            pending = Some((start, command));
        } else if !command.trim().is_empty() {
            commands.push((start, command.trim().to_string()));
        }
    }
    commands
}

/// `line` without a shell comment: a `#` at the start or after white
/// space, outside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut previous = ' ';
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), _) if c == q => quote = None,
            (None, '#') if previous.is_whitespace() => return &line[..i],
            _ => {}
        }
        previous = c;
    }
    line
}

/// The flags appended to `command` to make it small: (subcommand, flags).
const SMALLER: &[(&str, &str)] = &[
    ("simulate", "--set sim.max_iterations=4"),
    ("corners", "--poses 2"),
    ("bench-loop", "--iterations 3"),
    ("sweep", "--set starts=1"),
    (
        "realism-study",
        "--poses 1 --iterations 2 --shipped-iterations 2",
    ),
];

/// Lines the test does not run, by their first word.
const NOT_RUN: &[&str] = &["make", "cargo", "sbatch", "python3"];

fn smaller(command: &str) -> String {
    let words: Vec<&str> = command.split_whitespace().collect();
    let sub = words
        .iter()
        .skip_while(|w| **w != "vsphere")
        .nth(1)
        .copied()
        .unwrap_or("");
    match SMALLER.iter().find(|(name, _)| *name == sub) {
        Some((_, flags)) => format!("{command} {flags}"),
        None => command.to_string(),
    }
}

#[test]
fn the_readme_parser_reads_commands_continuations_and_comments() {
    let text = "x\n```sh\nvsphere a --b 'c # d' # comment\nvsphere e \\\n    --f g   # h\n```\n```toml\nnot = 'run'\n```\n";
    assert_eq!(
        readme_commands(text),
        vec![
            (3, "vsphere a --b 'c # d'".to_string()),
            (4, "vsphere e --f g".to_string())
        ]
    );
    assert_eq!(
        smaller("vsphere corners s.toml --poses 50"),
        "vsphere corners s.toml --poses 50 --poses 2"
    );
}

#[test]
fn every_readme_example_runs() {
    let root = common::root();
    let text = std::fs::read_to_string(root.join("README.md")).unwrap();
    let commands = readme_commands(&text);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for input in ["datasets", "calib", "scripts", "tests/data"] {
        let link = dir.join(input);
        std::fs::create_dir_all(link.parent().unwrap()).unwrap();
        std::os::unix::fs::symlink(root.join(input), link).unwrap();
    }
    let bin = Path::new(env!("CARGO_BIN_EXE_vsphere")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    for (line, command) in &commands {
        let first = command.split_whitespace().next().unwrap_or("");
        if NOT_RUN.contains(&first) {
            continue;
        }
        assert!(
            !command.contains('…') && !command.contains("..."),
            "README.md:{line}: an ellipsis is not a command: {command}"
        );
        // An environment assignment may come first.
        let program = command
            .split_whitespace()
            .find(|w| !w.contains('='))
            .unwrap_or("");
        assert_eq!(
            program, "vsphere",
            "README.md:{line}: not a vsphere command: {command}"
        );
        let run = smaller(command);
        let output = common::run(
            std::process::Command::new("sh")
                .args(["-c", &run])
                .current_dir(dir)
                .env("PATH", &path),
        );
        assert!(
            output.status.success(),
            "README.md:{line}: `{run}` exited {:?}\n{}",
            output.status.code(),
            String::from_utf8_lossy(&output.stderr)
        );
        ran += 1;
    }
    assert!(ran >= 15, "only {ran} README commands ran");
}

/// The scenario the README shows "with every default" is a valid scenario,
/// and its defaults are the loader's.
#[test]
fn the_readme_scenario_with_every_default_is_valid() {
    let root = common::root();
    let text = std::fs::read_to_string(root.join("README.md")).unwrap();
    let start = text
        .find("A scenario file, with every default:")
        .expect("the README shows a scenario file");
    let block = &text[start..];
    let toml_start = block.find("```toml\n").unwrap() + "```toml\n".len();
    let toml = &block[toml_start..toml_start + block[toml_start..].find("```").unwrap()];
    // The README's relative paths are those of a file in datasets/scenarios.
    let tmp = tempfile::tempdir().unwrap();
    let scenarios = tmp.path().join("datasets/scenarios");
    std::fs::create_dir_all(&scenarios).unwrap();
    std::os::unix::fs::symlink(
        root.join("datasets/boards"),
        tmp.path().join("datasets/boards"),
    )
    .unwrap();
    std::os::unix::fs::symlink(root.join("calib"), tmp.path().join("calib")).unwrap();
    let path = scenarios.join("readme.toml");
    std::fs::write(&path, toml).unwrap();
    let shown = vsphere::config::Scenario::load(&path, &[]).unwrap();
    let bare = scenarios.join("bare.toml");
    std::fs::write(
        &bare,
        "name = \"exp1-ideal\"\nboard = \"../boards/paper-3x3.toml\"\n[camera]\ncalib = \"../../calib/paper-perspective.toml\"\n[poses]\ndesired_depth = 2.0\ndesired_in_start = { t = [1.0, 0.7, 0.7], theta_u_deg = [0.0, 0.0, 178.0] }\n",
    )
    .unwrap();
    let defaults = vsphere::config::Scenario::load(&bare, &[]).unwrap();
    assert_eq!(shown.desired_depth, defaults.desired_depth);
    assert_eq!(shown.sim, defaults.sim);
    assert_eq!(
        format!("{:?}", shown.stages),
        format!("{:?}", defaults.stages)
    );
    assert_eq!(
        format!("{:?}", shown.observer),
        format!("{:?}", defaults.observer)
    );
    assert_eq!(
        shown.controller_camera.config(),
        defaults.controller_camera.config()
    );
}

/// The README's figures are the ones `make figures` wrote into
/// docs/figures.md, not a hand-edited copy, and each figure there comes
/// with the command that produced it.
#[test]
fn the_readme_figures_are_the_generated_ones() {
    let root = common::root();
    let block = |text: &str| -> String {
        let a = text
            .find("<!-- figures:begin -->")
            .expect("a figures:begin marker");
        let b = text
            .find("<!-- figures:end -->")
            .expect("a figures:end marker");
        text[a..b].to_string()
    };
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let figures = std::fs::read_to_string(root.join("docs/figures.md")).unwrap();
    assert_eq!(
        block(&readme),
        block(&figures),
        "README.md's figures differ from docs/figures.md: run `make figures`"
    );
    let rows: Vec<Vec<&str>> = figures
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| section"))
        .map(|l| l.trim_matches('|').split(" | ").map(str::trim).collect())
        .collect();
    assert!(rows.len() >= 20, "only {} figures", rows.len());
    for row in &rows {
        assert_eq!(row.len(), 4, "{row:?}");
        assert!(!row[2].is_empty(), "a figure without a value: {row:?}");
        assert!(
            row[3].starts_with('`') && row[3].len() > 2,
            "a figure without its command: {row:?}"
        );
        assert!(
            block(&readme).contains(row[2]),
            "{row:?} is not in the README"
        );
    }
}
