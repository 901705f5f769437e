"""Runs from Python against the command line's files: simulate, process,
and a loop closed in Python (examples/servo_loop.py)."""

import csv
import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import vsphere
from conftest import BOARD, CALIB, ROOT, SCENARIOS

IDEAL = sorted(SCENARIOS.glob("*-ideal.toml"))


def read_log(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        columns = next(reader)
        rows = [dict(zip(columns, cells)) for cells in reader]
    return columns, rows


def assert_log_equal(log, path, tol=1e-12):
    """Every column and row of `log.csv` at `path` equals `log`: same
    columns in the same order, same length, empty cells where `log` has NaN,
    numbers to `tol` (relative above 1). NaN never passes as a number."""
    columns, rows = read_log(path)
    assert list(log) == columns
    for name in columns:
        values = log[name]
        assert len(values) == len(rows), f"{name}: {len(values)} values, {len(rows)} rows in {path}"
        for i, (value, row) in enumerate(zip(values, rows)):
            cell = row[name]
            if cell == "":
                assert math.isnan(value), f"{name}[{i}]: {value} where the file is empty"
                continue
            expected = float(cell)
            assert not math.isnan(value), f"{name}[{i}]: NaN where the file has {cell}"
            assert abs(value - expected) <= tol * max(1.0, abs(expected)), (
                f"{name}[{i}]: {value!r} != {cell}"
            )


@pytest.mark.parametrize("scenario", IDEAL, ids=lambda p: p.stem)
def test_simulate_equals_the_command_lines_log(scenario, cli, tmp_path):
    # The command line runs in its own process while Python runs the same
    # scenario (the GIL is released: both cores work).
    command = subprocess.Popen(
        [cli, "simulate", scenario, "--out", tmp_path],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    run = vsphere.simulate(scenario)
    _, stderr = command.communicate()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert command.returncode in (0, 1), stderr
    assert_log_equal(run.log, tmp_path / "log.csv")
    # Same summary but for the figures, which only the command line draws.
    assert run.summary["figures"] == []
    summary["figures"] = []
    assert run.summary == summary
    assert run.summary["iterations"] == len(run.log["iter"])


def test_simulate_takes_overrides_and_writes_files_when_asked(tmp_path):
    scenario = SCENARIOS / "exp1-ideal.toml"
    short = vsphere.simulate(scenario, out=tmp_path, sim__max_iterations=7)
    assert short.status in ("max-iterations", "settled")
    assert len(short.log["iter"]) == 7
    assert_log_equal(short.log, tmp_path / "log.csv")
    assert (tmp_path / "errors.png").is_file()
    assert "errors.png" in short.summary["figures"]
    dotted = vsphere.simulate(scenario, overrides={"sim.max_iterations": 7})
    np.testing.assert_array_equal(dotted.log["e_norm"], short.log["e_norm"])
    frame = short.to_pandas()
    assert list(frame.columns) == list(short.log)
    assert len(frame) == 7


def test_simulate_reports_a_fault_in_its_summary():
    run = vsphere.simulate(SCENARIOS / "exp3-cata-images-ideal.toml")
    assert run.status == "target-lost"
    assert run.summary["iterations"] == 0
    assert all(len(column) == 0 for column in run.log.values())


def test_simulate_releases_the_gil():
    scenario = SCENARIOS / "exp1-images-ideal.toml"
    window = {}

    def work():
        window["start"] = time.perf_counter()
        vsphere.simulate(scenario, sim__max_iterations=40)
        window["end"] = time.perf_counter()

    thread = threading.Thread(target=work)
    ticks = []
    thread.start()
    while thread.is_alive():
        ticks.append(time.perf_counter())
    thread.join()
    inside = [t for t in ticks if window["start"] < t < window["end"]]
    duration = window["end"] - window["start"]
    assert duration > 0.2, f"the run took {duration:.3f} s: too short to tell"
    # Holding the GIL, simulate would let this thread run only at its
    # start and end; released, this thread ticks all along.
    covered = (inside[-1] - inside[0]) / duration if len(inside) > 1 else 0.0
    assert len(inside) > 1000 and covered > 0.9, (len(inside), covered)


def test_process_equals_the_command_lines_jsonl(cli, tmp_path):
    folder = ROOT / "datasets" / "sequences" / "exp1-perspective"
    stages = SCENARIOS / "exp1-images-ideal.toml"
    out = tmp_path / "rows.jsonl"
    subprocess.run(
        [cli, "process", "--calib", CALIB / "paper-perspective.toml", "--board", BOARD,
         "--desired", folder / "desired.png", "--frames", folder, "--config", stages,
         "--out", out, "--jsonl"],
        check=True, capture_output=True,
    )
    expected = [json.loads(line) for line in out.read_text().splitlines()]
    frames = vsphere.process(
        CALIB / "paper-perspective.toml", BOARD, folder / "desired.png", folder, stages
    )
    assert len(frames) == 40
    got = list(frames)
    assert got == expected
    # And the velocities are the simulator's (datasets/sequences/README.md).
    with open(folder / "simulated.csv", newline="") as f:
        simulated = list(csv.DictReader(f))
    assert len(simulated) == len(got)
    for row, frame in zip(simulated, got):
        screw = [float(row[k]) for k in ("vx", "vy", "vz", "wx", "wy", "wz")]
        np.testing.assert_allclose(frame["velocity"], screw, rtol=0, atol=1e-9)


def test_process_errors_carry_the_command_lines_message(tmp_path):
    folder = ROOT / "datasets" / "sequences" / "exp1-perspective"
    with pytest.raises(vsphere.ConfigError, match="no frames found"):
        vsphere.process(CALIB / "paper-perspective.toml", BOARD, folder / "desired.png", tmp_path)
    with pytest.raises(vsphere.ConfigError, match="--desired"):
        vsphere.process(CALIB / "paper-perspective.toml", BOARD, tmp_path / "none.png", folder)


def load_example():
    spec = importlib.util.spec_from_file_location("servo_loop", ROOT / "examples" / "servo_loop.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_example_loop_in_python_follows_the_simulators_trajectory():
    example = load_example()
    scenario = SCENARIOS / "exp1-ideal.toml"
    log = example.servo(scenario)
    run = vsphere.simulate(scenario)
    assert len(log["e_norm"]) == len(run.log["iter"])
    # Python's SE(3) exponential rounds differently from nalgebra's: the
    # two trajectories agree to rounding growth, far below the errors.
    np.testing.assert_allclose(log["e_norm"], run.log["e_norm"], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(log["t_err_m"], run.log["t_err_m"], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(log["r_err_deg"], run.log["r_err_deg"], rtol=1e-6, atol=1e-9)
    screw = np.column_stack([run.log[k] for k in ("vx", "vy", "vz", "wx", "wy", "wz")])
    np.testing.assert_allclose(log["velocity"], screw, rtol=1e-8, atol=1e-12)


def test_the_example_runs_as_a_script(tmp_path):
    result = subprocess.run(
        [sys.executable, ROOT / "examples" / "servo_loop.py", "--plot", tmp_path / "loop.png"],
        capture_output=True, text=True, check=True,
    )
    assert "exp1-ideal.toml: 131 iterations" in result.stdout


def test_ctrl_c_stops_a_run_and_keeps_its_files(tmp_path):
    scenario = SCENARIOS / "exp1-images-ideal.toml"
    # A tolerance no run reaches and a budget of minutes: however fast the
    # loop becomes, the run is still going when the signal comes.
    budget = 100_000
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    clock = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        vsphere.simulate(scenario, out=tmp_path, sim__tol=1e-300, sim__max_iterations=budget)
    elapsed = time.perf_counter() - clock
    timer.join()
    # It stopped at the iteration under way, not at the end of its budget.
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert elapsed < 1.5, elapsed
    columns, rows = read_log(tmp_path / "log.csv")
    assert 0 < len(rows) == summary["iterations"] < budget


@pytest.mark.parametrize(
    "arguments, keywords",
    [
        (["simulate", "missing.toml", "--out", "x"], {"path": "missing.toml"}),
        (["simulate", str(SCENARIOS / "exp1-ideal.toml"), "--out", "x", "--set", "sim.tol=-1"],
         {"path": SCENARIOS / "exp1-ideal.toml", "sim__tol": -1}),
        (["simulate", str(SCENARIOS / "exp1-ideal.toml"), "--out", "x", "--set", "stages.control.kind=\"nope\""],
         {"path": SCENARIOS / "exp1-ideal.toml", "stages__control__kind": "nope"}),
    ],
)
def test_errors_carry_the_command_lines_message(arguments, keywords, cli, tmp_path):
    result = subprocess.run([cli, *arguments], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2
    message = result.stderr.strip().removeprefix("error: ")
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        with pytest.raises(vsphere.ConfigError) as raised:
            vsphere.simulate(**keywords)
    finally:
        os.chdir(here)
    assert str(raised.value) == message


def test_detect_equals_the_command_line_on_apriltags_test_photos(cli, tmp_path):
    photos = sorted((ROOT / "tests" / "data" / "apriltag").glob("*.jpg"))
    options = ROOT / "tests" / "data" / "apriltag" / "test-options.toml"
    assert len(photos) == 3
    settings = {"decimate": 1.0, "quad_sigma": 0.0, "refine_edges": False,
                "max_hamming": 2, "retry_full_resolution": False}
    for photo in photos:
        out = subprocess.run([cli, "detect", photo, "--config", options],
                             capture_output=True, text=True, check=True).stdout
        expected = [json.loads(line) for line in out.splitlines()]
        tags = vsphere.detect(vsphere.read_image(photo), settings)
        assert len(tags) == len(expected) > 0
        for tag, line in zip(tags, expected):
            assert tag["id"] == line["id"] and tag["hamming"] == line["hamming"]
            np.testing.assert_array_equal(tag["corners"], np.array(line["corners"]))
            np.testing.assert_array_equal(tag["centre"], np.array(line["centre"]))
