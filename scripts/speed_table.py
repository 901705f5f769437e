#!/usr/bin/env python3
"""The closed-loop speed of every shipped image scenario (`make speed`).

For each scenario with `[observer] kind = "images"` (datasets/scenarios and
datasets/scenarios/research) it runs, on one thread,

    vsphere bench-loop SCENARIO --iterations N

under GNU time with the scenario's own settings, and for 100 iterations
with the detector's tracking and window adaptation off (the loop before
them), and
reads from bench-loop's output the loop's median, p95 and rate, the render
and detect medians, the bare whole-image detection of the start frame and
the loop's ratio to it, and the RMS of the board points the loop used
against their true projections; from GNU time the peak resident memory,
of bench-loop and of the scenario's own run,

    vsphere simulate SCENARIO --set sim.max_iterations=N --set sim.tol=1e-12

It writes docs/speed.md: one table, then the scenarios that miss 100 Hz
or 100 MB (10⁶ bytes).

Usage: scripts/speed_table.py [--iterations N] [--out docs/speed.md]
(from the repository root, after `cargo build --release`; it needs an idle
machine).
"""

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "vsphere"

OFF = ["--set", "stages.detector.track=false", "--set", "stages.detector.adapt_window=false"]
# Iterations of the run with tracking off: its columns compare speed and
# corners, not memory.
OFF_ITERATIONS = 100


def image_scenarios():
    found = []
    for folder in ["datasets/scenarios", "datasets/scenarios/research"]:
        for path in sorted((ROOT / folder).glob("*.toml")):
            if re.search(r'^kind = "images"', path.read_text(), re.M):
                found.append(path.relative_to(ROOT))
    return found


def measure(scenario, iterations, extra):
    command = ["/usr/bin/time", "-v", str(BIN), "bench-loop", str(scenario), "--iterations", str(iterations), *extra]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "RAYON_NUM_THREADS": "1"})
    if done.returncode != 0:
        # A scenario whose loop cannot run (exp3's catadioptric start shows
        # 3 px tags): its reason, in the table.
        reason = next((l for l in done.stderr.splitlines() if l.startswith("error")), done.stderr.strip())
        return dict(failed=reason.removeprefix("error: "))
    out, err = done.stdout, done.stderr

    def find(pattern, text=out):
        m = re.search(pattern, text, re.M)
        if not m:
            sys.exit(f"{scenario}: no match for {pattern!r} in\n{text}")
        return m.groups()

    median, p95, hz = map(float, find(r"^loop: median ([\d.]+) ms, p95 ([\d.]+) ms, ([\d.]+) Hz"))
    render = float(find(r"^render\s+([\d.]+)")[0])
    detect = float(find(r"^detect\s+([\d.]+)")[0])
    bare, ratio = map(float, find(r"median ([\d.]+) ms over \d+ runs; loop / bare = ([\d.]+)"))
    rms = float(find(r"^board points in the loop: RMS ([\d.]+) px")[0])
    rss = int(find(r"Maximum resident set size \(kbytes\): (\d+)", err)[0]) * 1024 / 1e6
    return dict(median=median, p95=p95, hz=hz, render=render, detect=detect, bare=bare, ratio=ratio, rms=rms, rss=rss)


def simulate_rss(scenario, iterations):
    """Peak resident memory (MB) of the scenario's run, or its error."""
    out = ROOT / "target" / "speed-runs" / scenario.stem
    command = ["/usr/bin/time", "-v", str(BIN), "simulate", str(scenario), "--out", str(out),
               "--set", f"sim.max_iterations={iterations}", "--set", "sim.tol=1e-12"]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "RAYON_NUM_THREADS": "1"})
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)
    if not m:
        sys.exit(f"{scenario}: no peak memory in\n{done.stderr}")
    return int(m.group(1)) * 1024 / 1e6


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--out", default="docs/speed.md")
    args = parser.parse_args()
    rows = []
    scenarios = image_scenarios()
    for i, scenario in enumerate(scenarios):
        print(f"[{i + 1}/{len(scenarios)}] {scenario}", file=sys.stderr)
        on = measure(scenario, args.iterations, [])
        on["run_mb"] = simulate_rss(scenario, args.iterations)
        rows.append((scenario.stem, on, measure(scenario, OFF_ITERATIONS, OFF)))
    lines = [
        "# Closed-loop speed of the image scenarios",
        "",
        f"Regenerate: `make speed` (`scripts/speed_table.py --iterations {args.iterations}`), one rayon thread,",
        "on an idle machine. Each scenario runs `vsphere bench-loop SCENARIO",
        f"--iterations {args.iterations}` with its own settings, and `--iterations {OFF_ITERATIONS}` with the detector's",
        "tracking and window adaptation off (*off*: `--set stages.detector.track=false --set",
        "stages.detector.adapt_window=false`: every image rendered whole and searched",
        "whole). The *off* run covers only the first 100 iterations, where the board",
        "is smaller in most views than at the goal: where rendering dominates",
        "(catadioptric-radtan, the `-real` scenarios) its median is not comparable",
        "with the longer run's.",
        "*bare* is one AprilTag pass over the whole start frame at the",
        "scenario's settings (the median of 21, made between the loop's iterations",
        "and spread over the run); *RMS* is the board points the loop used against their",
        "true projections, over every iteration; *RSS* the peak resident memory (GNU",
        "time) of bench-loop, which keeps the bare pass's detector and frame beside the loop, and",
        f"*run RSS* that of the scenario's own run (`vsphere simulate SCENARIO --set sim.max_iterations={args.iterations}",
        "--set sim.tol=1e-12`), in MB of 10⁶ bytes. `vsphere` runs OpenCV's videoio and",
        "ccalib in its helper `vsphere-opencv` (src/opencv_child/), so neither run",
        "loads their shared libraries.",
        "",
        "| scenario | loop median ms | p95 ms | Hz | render ms | detect ms | bare ms | loop / bare | RMS px | RSS MB | run RSS MB | off: median ms | off: Hz | off: RMS px |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, on, off in rows:
        if "failed" in on or "failed" in off:
            run = f"{on['run_mb']:.1f}" if "run_mb" in on else ""
            lines.append(f"| {name} | {on.get('failed') or off['failed']} | | | | | | | | | {run} | | | |")
            continue
        lines.append(
            f"| {name} | {on['median']:.3f} | {on['p95']:.3f} | {on['hz']:.1f} | {on['render']:.3f} | {on['detect']:.3f} "
            f"| {on['bare']:.3f} | {on['ratio']:.3f} | {on['rms']:.4f} | {on['rss']:.1f} | {on['run_mb']:.1f} "
            f"| {off['median']:.3f} | {off['hz']:.1f} | {off['rms']:.4f} |"
        )
    slow = [name for name, on, _ in rows if "failed" not in on and on["hz"] < 100]
    heavy = [name for name, on, _ in rows if on["run_mb"] > 100]
    lines += [
        "",
        f"Below 100 Hz: {', '.join(slow) if slow else 'none'}.",
        f"Runs above 100 MB resident: {', '.join(heavy) if heavy else 'none'}.",
        "",
    ]
    (ROOT / args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
