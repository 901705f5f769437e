#!/usr/bin/env python3
"""A visual-servoing loop closed in Python around vsphere's stages.

vsphere builds the stages (lift, homography on the sphere, decomposition,
the virtual-sphere features and the 2½D law of eq. 16) on a scenario's
desired view; this script owns everything else: it projects the board
through the scenario's true camera, hands the pixels to
``Pipeline.step`` and moves the camera by the commanded screw with its own
SE(3) exponential, until ‖e‖ < tol. On an ideal scenario the trajectory is
the one ``vsphere simulate`` computes.

    python examples/servo_loop.py [SCENARIO] [--plot servo_loop.png]

matplotlib, when installed, draws ‖e‖, the pose error and the screw.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Dict

import numpy as np

import vsphere

DEFAULT = Path(__file__).resolve().parent.parent / "datasets" / "scenarios" / "exp1-ideal.toml"


def hat(w: np.ndarray) -> np.ndarray:
    """The skew matrix [w]× with [w]× x = w × x."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def se3_exp(twist: np.ndarray) -> np.ndarray:
    """exp of the twist (v, ω) as a 4 × 4 pose: the rotation by Rodrigues'
    formula, the translation J(ω) v with J the left Jacobian of SO(3)."""
    v, w = twist[:3], twist[3:]
    theta = float(np.linalg.norm(w))
    W = hat(w)
    if theta < 1e-8:
        # Series to second order: exact to rounding at these angles.
        rotation = np.eye(3) + W + W @ W / 2.0
        jacobian = np.eye(3) + W / 2.0 + W @ W / 6.0
    else:
        a = np.sin(theta) / theta
        b = (1.0 - np.cos(theta)) / theta**2
        c = (theta - np.sin(theta)) / theta**3
        rotation = np.eye(3) + a * W + b * W @ W
        jacobian = np.eye(3) + b * W + c * W @ W
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = jacobian @ v
    return pose


def rotation_angle_deg(rotation: np.ndarray) -> float:
    """The angle of a rotation, from sin and cos both (accurate near 0)."""
    skew = rotation - rotation.T
    sin = np.linalg.norm([skew[2, 1], skew[0, 2], skew[1, 0]]) / 2.0
    cos = (np.trace(rotation) - 1.0) / 2.0
    return float(np.degrees(np.arctan2(sin, cos)))


def servo(scenario: Path) -> Dict[str, np.ndarray]:
    """Run the loop; one entry per iteration: ‖e‖, the screw, the pose error."""
    info = vsphere.load_scenario(scenario)
    pipeline = vsphere.Pipeline.from_scenario(scenario)
    camera = info["true_camera"]
    names = list(info["board_points"])
    board = np.array([info["board_points"][n] for n in names])
    desired_from_board = info["desired_from_board"]
    desired_from_current = info["desired_from_start"]
    log = {"e_norm": [], "velocity": [], "t_err_m": [], "r_err_deg": []}
    for _ in range(info["max_iterations"]):
        current_from_board = np.linalg.inv(desired_from_current) @ desired_from_board
        points = board @ current_from_board[:3, :3].T + current_from_board[:3, 3]
        pixels = camera.project(points)
        inside = (
            np.isfinite(pixels).all(axis=1)
            & (pixels[:, 0] >= -0.5)
            & (pixels[:, 0] <= camera.width - 0.5)
            & (pixels[:, 1] >= -0.5)
            & (pixels[:, 1] <= camera.height - 0.5)
        )
        observation = {n: tuple(p) for n, p, seen in zip(names, pixels, inside) if seen}
        step = pipeline.step(observation)
        log["e_norm"].append(step["e_norm"])
        log["velocity"].append(step["velocity"])
        log["t_err_m"].append(float(np.linalg.norm(desired_from_current[:3, 3])))
        log["r_err_deg"].append(rotation_angle_deg(desired_from_current[:3, :3]))
        if step["e_norm"] < info["tol"]:
            break
        desired_from_current = desired_from_current @ se3_exp(step["velocity"] * info["dt"])
    return {key: np.array(values) for key, values in log.items()}


def plot(log: Dict[str, np.ndarray], path: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    iterations = np.arange(len(log["e_norm"]))
    figure, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    axes[0].semilogy(iterations, log["e_norm"])
    axes[0].set(title="‖e‖", xlabel="iteration")
    axes[1].semilogy(iterations, log["t_err_m"], label="‖c*tc‖ (m)")
    axes[1].semilogy(iterations, log["r_err_deg"], label="angle of c*Rc (°)")
    axes[1].set(title="pose error", xlabel="iteration")
    axes[1].legend()
    for i, label in enumerate(["vx", "vy", "vz", "ωx", "ωy", "ωz"]):
        axes[2].plot(iterations, log["velocity"][:, i], label=label)
    axes[2].set(title="screw (m/s, rad/s)", xlabel="iteration")
    axes[2].legend(ncol=2, fontsize="small")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", type=Path, default=DEFAULT)
    parser.add_argument("--plot", type=Path, default=Path("servo_loop.png"))
    args = parser.parse_args()
    clock = time.perf_counter()
    try:
        log = servo(args.scenario)
    except vsphere.VsphereError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    seconds = time.perf_counter() - clock
    n = len(log["e_norm"])
    print(
        f"{args.scenario.name}: {n} iterations in {seconds:.3f} s ({seconds / n * 1e3:.3f} ms each); "
        f"‖e‖ = {log['e_norm'][-1]:.3e}, translation error {log['t_err_m'][-1]:.3e} m, "
        f"rotation error {log['r_err_deg'][-1]:.3e}°"
    )
    if plot(log, args.plot):
        print(f"figure: {args.plot}")
    else:
        print("(matplotlib is not installed: no figure)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
