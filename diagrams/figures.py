"""Figures of a run: the paper's Fig. 4 (Cartesian path) and Fig. 5 (torques, σ, errors)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from models.control.computed_torque import wrap_angle
from models.mechanisms.five_bar import FiveBar


def plot_cartesian_path(robot: FiveBar, log: dict, *, trajectory=None, ax=None, title=None):
    """Fig. 4: desired and actual end-effector paths, the Type 2 locus and the workspace
    boundary (Type 1), with the crossing points. Returns the axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5.5))
    for k, line in enumerate(robot.workspace_boundary()):
        ax.plot(line[:, 0], line[:, 1], color="0.55", lw=1,
                label="workspace boundary (Type 1)" if k == 0 else None)
    for k, line in enumerate(robot.type2_locus()):
        ax.plot(line[:, 0], line[:, 1], color="tab:red", lw=1.2, ls="--",
                label="Type 2 locus" if k == 0 else None)
    x_d = log["desired_end_effector_state"][:, :2]
    x = log["end_effector_state"][:, :2]
    ax.plot(x_d[:, 0], x_d[:, 1], color="tab:blue", lw=2.5, alpha=0.5, label="desired path")
    ax.plot(x[:, 0], x[:, 1], color="k", lw=1, label="robot path")
    if trajectory is not None:
        for c in getattr(trajectory, "crossings", []):
            ax.plot(*c.point, "o", color="tab:red", ms=6)
        for leg in getattr(trajectory, "legs", []):
            ax.plot(*leg.start, "s", color="tab:green", ms=6)
    for base in robot.base_joints:
        ax.plot(*base, "^", color="k", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "End-effector path (paper Fig. 4)")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def plot_time_series(log: dict, *, crossing_times=(), axes=None, title=None):
    """Fig. 5: input torques, σ and σ_s, joint tracking errors versus time."""
    if axes is None:
        _, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    t = log["t"]
    tau = log["actuation"]
    axes[0].plot(t, tau[:, 0], label="τ11")
    axes[0].plot(t, tau[:, 1], label="τ21")
    axes[0].set_ylabel("input torque [N·m]")
    axes[1].plot(t, log["sigma"][:, 0], label="σ")
    axes[1].plot(t, log["sigma_s"][:, 0], ls="--", label="σ_s")
    axes[1].set_ylabel("σ, σ_s")
    axes[1].set_ylim(-0.05, 1.05)
    error = np.vectorize(wrap_angle)(log["desired_state"][:, :2] - log["joint_state"][:, :2])
    axes[2].plot(t, np.degrees(error[:, 0]), label="q11")
    axes[2].plot(t, np.degrees(error[:, 1]), label="q21")
    axes[2].set_ylabel("joint error [deg]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        for tc in crossing_times:
            ax.axvline(tc, color="tab:red", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title or "Torque, σ and tracking error (paper Fig. 5); dotted: crossings")
    return axes


def write_figures(result, out_dir: Path) -> list[Path]:
    """Write ``cartesian_path.png`` and ``time_series.png`` for a simulation result."""
    out_dir = Path(out_dir)
    robot = result.setup.robot
    paths = []
    fig = Figure(figsize=(6, 5.5))
    ax = fig.subplots()
    plot_cartesian_path(robot, result.log, trajectory=result.closed_loop.trajectory, ax=ax,
                        title=f"{result.scenario.name}: end-effector path (Fig. 4)")
    paths.append(out_dir / "cartesian_path.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    fig = Figure(figsize=(7, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    plot_time_series(result.log, crossing_times=result.metrics["crossing_times"], axes=axes,
                     title=f"{result.scenario.name} ({result.scenario.controller.kind}): "
                           "torque, σ, tracking error (Fig. 5)")
    paths.append(out_dir / "time_series.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    return paths
