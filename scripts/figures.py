#!/usr/bin/env python3
"""Regenerate every figure the README quotes (`make figures`).

Runs the commands, reads what they wrote (summary.json, corners.csv,
report.json, criterion's medians, bench-loop's last line, GNU time's peak
RSS) and writes

- docs/figures.md: one row per figure, with its value and the command that
  produced it, then the summary that the README shows;
- README.md: that summary, between the markers
  `<!-- figures:begin -->` and `<!-- figures:end -->`.

Nothing here is typed in by hand: a figure that changes changes in both
files at the next `make figures`. `--no-speed` skips the timings (criterion,
bench-loop, memory), which need an idle machine, and keeps the speed rows
docs/figures.md already has.

Usage: scripts/figures.py [--no-speed]   (from the repository root, after
`cargo build --release`).
"""

import csv
import json
import math
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "vsphere"
OUT = ROOT / "runs" / "figures"
BEGIN, END = "<!-- figures:begin -->", "<!-- figures:end -->"

rows = []  # (section, figure, value, command)


def run(command, env=None, check=True):
    """Run `command` (a list; its first word `vsphere` means the built
    binary) from the repository root; return its stdout."""
    argv = [str(BIN) if command[0] == "vsphere" else command[0], *command[1:]]
    print("+", " ".join(command), file=sys.stderr, flush=True)
    result = subprocess.run(
        argv, cwd=ROOT, capture_output=True, text=True, env={**os.environ, **(env or {})}
    )
    if check and result.returncode != 0:
        sys.exit(f"figures: `{' '.join(command)}` exited {result.returncode}:\n{result.stderr}")
    return result


def shown(command, env=None):
    prefix = " ".join(f"{k}={v}" for k, v in (env or {}).items())
    return (prefix + " " if prefix else "") + " ".join(command)


def add(section, figure, value, command):
    rows.append((section, figure, value, command))


def summary(folder):
    return json.loads((folder / "summary.json").read_text())


def sci(x, digits=1):
    return f"{x:.{digits}e}"


def scenarios(pattern):
    return sorted(p.stem for p in (ROOT / "datasets/scenarios").glob(pattern))


def geometry():
    # The paper's experiments; the other cameras' scenarios are in models().
    ideal = [s for s in scenarios("exp*-ideal.toml") if "images" not in s]
    its, t, r, w_exp3 = [], [], [], []
    for name in ideal:
        out = OUT / "tol" / name
        cmd = ["vsphere", "simulate", f"datasets/scenarios/{name}.toml", "--out", str(out.relative_to(ROOT)), "--set", "sim.tol=1e-8"]
        run(cmd)
        s = summary(out)
        assert s["status"] == "converged", (name, s["status"])
        its.append(s["iterations"])
        t.append(s["final_t_err_m"])
        r.append(s["final_r_err_deg"])
        if name.startswith("exp3"):
            w_exp3.append(s["max_abs_w"])
    cmd = "vsphere simulate datasets/scenarios/<exp>-ideal.toml --out runs/x --set sim.tol=1e-8"
    add("geometry", f"ideal geometry variants converged (of {len(ideal)})", str(len(ideal)), cmd)
    add("geometry", "iterations to ‖e‖ < 1e-8", f"{min(its)}–{max(its)}", cmd)
    add("geometry", "final translation error (m), largest", sci(max(t)), cmd)
    add("geometry", "final rotation error (deg), largest", sci(max(r)), cmd)
    add("geometry", "exp3 (pure translation): largest |ω| over the run (rad/s)", sci(max(w_exp3)), cmd)

    paper = [s for s in scenarios("exp*-paper.toml") if "images" not in s]
    t, r, its, settled = [], [], [], []
    for name in paper:
        out = OUT / "paper" / name
        run(["vsphere", "simulate", f"datasets/scenarios/{name}.toml", "--out", str(out.relative_to(ROOT))])
        s = summary(out)
        if s["status"] == "settled":
            settled.append(name)
        if name == "exp1-paper":
            floor = s["floor"]
        t.append(s["final_t_err_m"])
        r.append(s["final_r_err_deg"])
        its.append(s["iterations"])
        assert s.get("board_always_seen") is True, name
    cmd = "vsphere simulate datasets/scenarios/<exp>-paper.toml --out runs/x"
    add("geometry", f"paper variants (2 px² noise, +10% model): final translation error after {max(its)} iterations (m)", f"{min(t):.3f}–{max(t):.3f}", cmd)
    add("geometry", "paper variants: final rotation error (deg)", f"{min(r):.2f}–{max(r):.2f}", cmd)
    add("geometry", f"paper variants that end settled at their noise floor (of {len(paper)})", str(len(settled)), cmd)
    add("geometry", "exp1-paper (make demo): floor, mean pose error over the last 50 iterations", f"{floor['t_err_m_mean'] * 1e3:.1f} mm, {floor['r_err_deg_mean']:.2f}° (median ‖e‖ {floor['e_norm_median']:.3f})", "make demo")


def images():
    out = OUT / "all"
    cmd = ["vsphere", "simulate", "--all", "datasets/scenarios", "--out", str(out.relative_to(ROOT))]
    run(cmd)
    c = "vsphere simulate --all datasets/scenarios --out runs"
    ideal = [n for n in scenarios("exp*-images-ideal.toml")]
    paper = [n for n in scenarios("exp*-images-paper.toml")]
    converged = [n for n in ideal if summary(out / n)["status"] == "converged"]
    budget = [n for n in ideal if summary(out / n)["status"] in ("max-iterations", "settled")]
    expected = [n for n in ideal + paper if summary(out / n)["status"] == "target-lost"]
    add("images", f"image-in-the-loop ideal variants that converge (of {len(ideal)})", str(len(converged)), c)
    for n in budget:
        s = summary(out / n)
        add("images", f"{n}: ends at its budget of {s['iterations']} iterations ({s['status']})", f"{s['final_t_err_m'] * 1e3:.2f} mm, {s['final_r_err_deg']:.3f}°", c)
    fast = summary(out / "exp1-images-fast")
    add("images", f"exp1-images-fast (decimate 2, no refinement): after its {fast['iterations']} iterations", f"{fast['final_t_err_m'] * 1e3:.2f} mm, {fast['final_r_err_deg']:.3f}°", c)
    kept = [n for n in paper if n not in expected]
    t = [summary(out / n)["final_t_err_m"] for n in kept]
    r = [summary(out / n)["final_r_err_deg"] for n in kept]
    add("images", f"image-in-the-loop paper variants: final error ({len(kept)} runs)", f"≤ {max(t) * 1e3:.2f} mm, ≤ {max(r):.3f}°", c)
    add("images", "scenarios that end in their declared fault ([sim] expect)", ", ".join(expected) or "none", c)


def corners():
    for camera, scenario in [("perspective", "exp1-images-ideal"), ("catadioptric", "exp2-images-ideal")]:
        out = OUT / "corners" / camera
        cmd = ["vsphere", "corners", f"datasets/scenarios/{scenario}.toml", "--poses", "50", "--out", str(out.relative_to(ROOT))]
        run(cmd)
        by = {}
        large = {}
        with open(out / "corners.csv", newline="") as f:
            for row in csv.DictReader(f):
                key = (float(row["noise_sigma"]), row["refine"])
                e = float(row["error_px"])
                by.setdefault(key, []).append(e)
                if row["large_tags"] == "true":
                    large.setdefault(key, []).append(e)
        rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v))
        c = f"vsphere corners datasets/scenarios/{scenario}.toml --poses 50 --out runs/corners"
        for sigma in (0.0, 2.0):
            raw, refined = rms(by[(sigma, "None")]), rms(by[(sigma, "GreatCircle")])
            add("corners", f"{camera}, σ = {sigma:g}: corner RMS refined (raw), px", f"{refined:.3f} ({raw:.3f})", c)
        if (0.0, "GreatCircle") in large and (0.0, "None") in large:
            gain = rms(large[(0.0, "None")]) / rms(large[(0.0, "GreatCircle")])
            add("corners", f"{camera}, σ = 0, frames whose tags all exceed 30 px: raw RMS / refined RMS", f"{gain:.2f}×", c)


def models():
    """The cameras the paper does not model: their scenarios' outcomes, from
    the `simulate --all` run of images()."""
    out = OUT / "all"
    c = "vsphere simulate --all datasets/scenarios --out runs"
    names = [n for n in scenarios("*.toml") if not n.startswith("exp")]
    for n in names:
        s = summary(out / n)
        seen = "every point seen" if s.get("board_always_seen") else "**points lost**"
        add("models", f"{n}: {s['status']} after {s['iterations']} iterations", f"{s['final_t_err_m'] * 1e3:.3f} mm, {s['final_r_err_deg']:.4f}°, {seen}", c)


def calibration():
    cameras = [
        ("perspective", "exp1-images-ideal"),
        ("catadioptric", "exp2-images-ideal"),
        ("unified-radtan", "catadioptric-radtan-images-ideal"),
        ("pinhole-radtan", "wide-pinhole-radtan-images-ideal"),
        ("kannala-brandt", "fisheye-kb4-images-ideal"),
        ("double-sphere", "fisheye-ds-images-ideal"),
        ("eucm", "fisheye-eucm-images-ideal"),
    ]
    for camera, scenario in cameras:
        out = OUT / "check" / camera
        cmd = ["vsphere", "check-calibration", f"datasets/scenarios/{scenario}.toml", "--views", "20", "--out", str(out.relative_to(ROOT))]
        # A missed target exits 1 and is reported, not hidden.
        run(cmd, check=False)
        report = json.loads((out / "report.json").read_text())
        errors = {p["name"]: p for p in report["parameters"]}
        c = " ".join(cmd).replace(str(out.relative_to(ROOT)), f"runs/check-{camera}")
        f_err = max(abs(errors[k]["vsphere_error"]) for k in ("fu", "fv") if k in errors)
        pp_err = max(abs(errors[k]["vsphere_error"]) for k in ("u0", "v0") if k in errors)
        add("calibration", f"{camera} (20 views, σ = 2): largest fu, fv error (%)", f"{100 * f_err:.4f}", c)
        add("calibration", f"{camera}: largest u0, v0 error (px)", f"{pp_err:.3f}", c)
        if "xi" in errors and camera in ("catadioptric", "unified-radtan"):
            add("calibration", f"{camera}: |Δξ|", sci(abs(errors["xi"]["vsphere_error"])), c)
        others = [p for p in report["parameters"] if p["name"] not in ("fu", "fv", "u0", "v0") and not (p["name"] == "xi" and camera in ("catadioptric", "unified-radtan"))]
        if others:
            worst = max(abs(p["vsphere_error"]) / p["std_dev"] for p in others)
            add("calibration", f"{camera}: other parameters, largest error in σ", f"{worst:.2f}", c)
        opencv = [abs(p["opencv"] - p["vsphere"]) / max(abs(p["vsphere"]), 1.0) for p in report["parameters"] if "opencv" in p]
        if opencv:
            add("calibration", f"{camera}: OpenCV on the same corners, largest relative difference", sci(max(opencv)), c)
        add("calibration", f"{camera}: every target met", "yes" if report["passed"] else "no", c)
        add("calibration", f"{camera}: servo with the calibrated model", report["servo"]["status"], c)


def robustness():
    cmd = ["cargo", "test", "--release", "--locked", "--test", "robustness", "--", "--nocapture"]
    text = run(cmd).stdout
    m = re.search(r"converged (\d+) \(([\d.]+)%\), target lost (\d+), degenerate (\d+), no convergence (\d+), non-finite (\d+)", text)
    runs = re.search(r"robustness: (\d+) random starts", text)
    add("robustness", f"random starts (≤ 90°, ≤ 1 m) that converge with the paper's noise, of {runs.group(1)}", m.group(1), " ".join(cmd))
    add("robustness", "runs with a non-finite value", m.group(6), " ".join(cmd))


def basin():
    table = ROOT / "docs/basin/table.csv"
    rates = {}
    with open(table, newline="") as f:
        for r in csv.DictReader(f):
            rates.setdefault(r["law"], []).append(100 * float(r["success_rate"]))
    c = "vsphere sweep datasets/sweeps/basin.toml --out runs/basin   (its table.csv is docs/basin/table.csv)"
    for law, values in rates.items():
        add("basin", f"{law}: converged starts (%), both cameras, 2000 starts up to 180°", f"{min(values):.1f}–{max(values):.1f}", c)
    rates = {}
    with open(ROOT / "docs/basin-images/table.csv", newline="") as f:
        for r in csv.DictReader(f):
            rates.setdefault(r["law"], []).append(100 * float(r["success_rate"]))
    c = "vsphere sweep datasets/sweeps/basin-images.toml --out runs/basin-images   (its table.csv is docs/basin-images/table.csv)"
    for law, values in rates.items():
        add("basin", f"{law}, images in the loop (σ = 2 grey levels): converged starts (%), both cameras, the same 2000 starts", f"{min(values):.1f}–{max(values):.1f}", c)


def accuracy():
    """The estimation options' study (docs/accuracy/table.csv, written by
    `make accuracy`) and the basin of the improved setting
    (datasets/sweeps/basin-improved.toml, run here: about 40 s)."""
    table = ROOT / "docs/accuracy/table.csv"
    c = "make accuracy   (its table.csv is docs/accuracy/table.csv)"
    with open(table, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["setting"] == "geometry"]
    for r in rows:
        if r["experiment"] in ("exp1", "exp2") and r["variant"] in ("paper", "all-options"):
            t, tp = 1e3 * float(r["t_median_m"]), 1e3 * float(r["t_p95_m"])
            a, ap = float(r["r_median_deg"]), float(r["r_p95_deg"])
            value = f"{t:.1f} mm (p95 {tp:.1f}), {a:.2f}° (p95 {ap:.2f})"
            if r["variant"] != "paper":
                value += f"; {float(r['t_median_vs_paper']):.2f}× and {float(r['r_median_vs_paper']):.2f}× the paper's"
            add("accuracy", f"{r['experiment']}, {r['variant']}: median final pose error of {r['finished']} seeds", value, c)
    cmd = ["vsphere", "sweep", "datasets/sweeps/basin-improved.toml", "--out", str(OUT / "basin-improved")]
    run(cmd)
    with open(OUT / "basin-improved" / "table.csv", newline="") as f:
        rates = [100 * float(r["success_rate"]) for r in csv.DictReader(f)]
    add("accuracy", "virtual-sphere, every estimation option on: converged starts (%), both cameras, the basin's 2000 starts", f"{min(rates):.1f}–{max(rates):.1f}", " ".join(cmd[:3]) + " --out runs/basin-improved")


def speed():
    run(["cargo", "bench", "--locked"])
    home = Path(os.environ.get("CRITERION_HOME") or Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "criterion")
    table = json.loads((home / "vsphere-summary.json").read_text())
    fmt = lambda ns: f"{ns:.0f} ns" if ns < 1e3 else (f"{ns / 1e3:.2f} µs" if ns < 1e6 else f"{ns / 1e6:.2f} ms")
    for row in table:
        value = fmt(row["median_ns"])
        if "ratio" in row:
            value += f" ({row['ratio']:.2f}× {row['baseline']})"
        add("speed", f"make bench: {row['stage']} (target {row['target']})", value, "make bench")
    for threads in ("1", "2"):
        env = {"RAYON_NUM_THREADS": threads}
        cmd = ["vsphere", "bench-loop", "datasets/scenarios/exp1-images-fast.toml", "--iterations", "500"]
        last = run(cmd, env=env).stdout.strip().splitlines()[-1]
        add("speed", f"exp1-images-fast closed loop, {threads} thread(s)", last.removeprefix("loop: "), shown(cmd, env))
    for track in ("true", "false"):
        env = {"RAYON_NUM_THREADS": "1"}
        cmd = ["vsphere", "bench-loop", "datasets/scenarios/exp2-images-ideal.toml", "--iterations", "300",
               "--set", "stages.detector.refine=none", "--set", f"stages.detector.track={track}"]
        last = run(cmd, env=env).stdout.strip().splitlines()[-1]
        add("speed", f"exp2-images-ideal closed loop, 1 thread, no refinement, track = {track}", last.removeprefix("loop: "), shown(cmd, env))
    cmd = ["/usr/bin/time", "-v", "vsphere", "simulate", "datasets/scenarios/exp1-images-fast.toml",
           "--out", "runs/figures/rss", "--set", "sim.max_iterations=500", "--set", "sim.tol=1e-12"]
    err = subprocess.run(["/usr/bin/time", "-v", str(BIN), *cmd[3:]], cwd=ROOT, capture_output=True, text=True).stderr
    kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", err).group(1))
    add("speed", "exp1-images-fast, 500 iterations: peak resident memory", f"{kb / 1024:.0f} MiB", " ".join(cmd))


def summary_text(rows):
    """The README's bullets: one line per figure, grouped, each with its command."""
    names = {
        "geometry": "Geometry",
        "images": "Images in the loop",
        "models": "Cameras the paper does not model (exp2's or exp1's motion)",
        "corners": "Corners",
        "calibration": "Calibration (`check-calibration`)",
        "robustness": "Robustness",
        "basin": "Basins",
        "accuracy": "Accuracy under noise, estimation options (`docs/accuracy.md`)",
        "speed": "Speed and memory (2 cores; ratios against an in-process baseline in the same run)",
    }
    out = []
    for section, title in names.items():
        mine = [r for r in rows if r[0] == section]
        if not mine:
            continue
        out.append(f"**{title}**\n")
        for _, figure, value, command in mine:
            out.append(f"- {figure}: **{value}** — `{command}`")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def main():
    speed_too = "--no-speed" not in sys.argv[1:]
    if not BIN.exists():
        sys.exit(f"figures: {BIN} not found: run `cargo build --release --locked` first")
    OUT.mkdir(parents=True, exist_ok=True)
    geometry()
    images()
    models()
    corners()
    calibration()
    robustness()
    basin()
    accuracy()
    doc = ROOT / "docs/figures.md"
    if speed_too:
        speed()
    elif doc.exists():
        # Keep the speed rows measured last time.
        for line in doc.read_text().splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) == 4 and cells[0] == "speed":
                rows.append((cells[0], cells[1], cells[2], cells[3].strip("`")))
    table = ["| section | figure | value | command |", "|---|---|---|---|"]
    table += [f"| {s} | {f} | {v} | `{c}` |" for s, f, v, c in rows]
    text = summary_text(rows)
    doc.write_text(
        "# Figures\n\n"
        "Every figure the README quotes, with the command that produced it. Written by\n"
        "`make figures` (scripts/figures.py); do not edit by hand.\n\n"
        + "\n".join(table)
        + "\n\n## Summary (the README's copy)\n\n"
        + BEGIN + "\n" + text + END + "\n"
    )
    readme = ROOT / "README.md"
    s = readme.read_text()
    a, b = s.index(BEGIN), s.index(END)
    readme.write_text(s[:a] + BEGIN + "\n" + text + s[b:])
    print(f"wrote {doc.relative_to(ROOT)} and the README's figures ({len(rows)} rows)")


if __name__ == "__main__":
    main()
