"""Figures of a slotted five-bar run (LPJTS case): the arch in the plane, and torque,
σ_p/σ_s, ρ and θ tracking versus time."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from models.mechanisms.slotted_five_bar import SlottedFiveBar


def plot_mechanism(robot: SlottedFiveBar, passive, *, ax, color="0.3", label=None):
    """The five-bar's links and the slot (through ``A3``) at ``passive = (θ, ρ)``."""
    theta, rho = passive
    state = robot.state((theta, rho), (0.0, 0.0))
    elbows = robot.five_bar.elbows(state.q)
    for base, elbow in zip(robot.five_bar.base_joints, elbows, strict=True):
        ax.plot([base[0], elbow[0], state.x[0]], [base[1], elbow[1], state.x[1]], "-o",
                color=color, lw=1.5, ms=3, label=label)
        label = None
    half = 0.045
    direction = np.array([np.cos(theta), np.sin(theta)])
    ends = np.array(robot.pivot) + np.outer([-half, half], direction)
    ax.plot(ends[:, 0], ends[:, 1], color="tab:orange", lw=4, alpha=0.6, solid_capstyle="round")


def plot_arch_path(robot: SlottedFiveBar, log: dict, *, trajectory=None, axes=None,
                   title=None):
    """Left: the mechanism in its workspace (Type 1 boundary, Type 2 locus) at the start,
    the crossing and the end of the arch. Right: zoom on the arch near the pivot ``A3``,
    desired and actual platform paths, the slot at a few instants. Returns the axes."""
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(11, 5))
    fb = robot.five_bar
    x_d = log["desired_end_effector_state"][:, :2]
    x = log["end_effector_state"][:, :2]
    wide, zoom = axes
    for k, line in enumerate(fb.workspace_boundary()):
        wide.plot(line[:, 0], line[:, 1], color="0.6", lw=1,
                  label="workspace boundary (Type 1)" if k == 0 else None)
    for k, line in enumerate(fb.type2_locus()):
        wide.plot(line[:, 0], line[:, 1], color="tab:red", lw=1, ls="--",
                  label="five-bar Type 2 locus" if k == 0 else None)
    if trajectory is not None:
        times = (0.0, trajectory.crossing_time, trajectory.duration)
        for t, shade in zip(times, ("0.65", "k", "0.65"), strict=True):
            plot_mechanism(robot, trajectory.passive(t)[0], ax=wide, color=shade)
    for base in fb.base_joints:
        wide.plot(*base, "^", color="k", ms=8)
    for ax in axes:
        ax.plot(x_d[:, 0], x_d[:, 1], color="tab:blue", lw=2.5, alpha=0.5, label="desired arch")
        ax.plot(x[:, 0], x[:, 1], color="k", lw=1, label="platform path")
        ax.plot(*robot.pivot, "*", color="tab:orange", ms=12, label="pivot A3 (LPJTS, ρ = 0)")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
    if trajectory is not None:
        for t in np.linspace(0.0, trajectory.duration, 7):
            theta = trajectory.passive(t)[0][0]
            direction = np.array([np.cos(theta), np.sin(theta)])
            ends = np.array(robot.pivot) + np.outer([-0.035, 0.035], direction)
            zoom.plot(ends[:, 0], ends[:, 1], color="tab:orange", lw=1, alpha=0.5)
    span = np.vstack([x_d, np.array(robot.pivot)[None, :]])
    low, high = span.min(axis=0) - 0.008, span.max(axis=0) + 0.008
    zoom.set_xlim(low[0], high[0])
    zoom.set_ylim(low[1], high[1])
    wide.set_title(title or "Slotted five-bar: mechanism and workspace")
    zoom.set_title("Arch through the pivot (slot at 7 instants)")
    wide.legend(loc="lower right", fontsize=7)
    zoom.legend(loc="lower center", fontsize=7)
    return axes


def plot_slotted_time_series(log: dict, *, crossing_times=(), axes=None, title=None):
    """Torque (applied, and demanded dashed), σ_p and σ_s, ρ and θ (desired and actual)
    versus time."""
    if axes is None:
        _, axes = plt.subplots(4, 1, figsize=(7, 9.5), sharex=True)
    t = log["t"]
    tau, demand = log["actuation"], log["demanded_actuation"]
    for i, name in enumerate(("τ11", "τ21")):
        line, = axes[0].plot(t, tau[:, i], label=name)
        if not np.allclose(demand[:, i], tau[:, i]):
            axes[0].plot(t, demand[:, i], ls="--", color=line.get_color(),
                         label=f"{name} demanded")
    axes[0].set_ylabel("torque [N·m]")
    axes[1].plot(t, log["sigma_p"][:, 0], label="σ_p")
    axes[1].plot(t, log["sigma_s"][:, 0], ls="--", label="σ_s")
    axes[1].set_ylabel("σ_p, σ_s")
    axes[1].set_ylim(-0.05, 1.05)
    passive, desired = log["passive_joint_state"], log["desired_passive_joint_state"]
    axes[2].plot(t, 1e3 * desired[:, 1], color="tab:blue", lw=2.5, alpha=0.5, label="ρ desired")
    axes[2].plot(t, 1e3 * passive[:, 1], color="k", lw=1, label="ρ")
    axes[2].set_ylabel("ρ [mm]")
    axes[3].plot(t, np.degrees(desired[:, 0]), color="tab:blue", lw=2.5, alpha=0.5,
                 label="θ desired")
    axes[3].plot(t, np.degrees(passive[:, 0]), color="k", lw=1, label="θ")
    error = axes[3].twinx()
    error.plot(t, np.degrees(desired[:, 0] - passive[:, 0]), color="tab:red", lw=0.8,
               label="θ error")
    error.set_ylabel("θ error [deg]", color="tab:red")
    axes[3].set_ylabel("θ [deg]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        for tc in crossing_times:
            ax.axvline(tc, color="tab:red", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    error.legend(loc="lower right", fontsize=8)
    axes[0].set_title(title or "Torque, σ_p/σ_s, ρ and θ tracking; dotted: ρ sign changes")
    return axes


def write_slotted_figures(result, out_dir: Path) -> list[Path]:
    """Write ``arch_path.png`` and ``time_series.png`` for a slotted five-bar result."""
    out_dir = Path(out_dir)
    scenario = result.scenario
    robot = result.setup.robot
    paths = []
    fig = Figure(figsize=(11, 5))
    axes = fig.subplots(1, 2)
    plot_arch_path(robot, result.log, trajectory=result.closed_loop.trajectory, axes=axes,
                   title=f"{scenario.name}: slotted five-bar and arch")
    paths.append(out_dir / "arch_path.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    fig = Figure(figsize=(7, 9.5))
    axes = fig.subplots(4, 1, sharex=True)
    plot_slotted_time_series(
        result.log, crossing_times=result.metrics["crossing_times"], axes=axes,
        title=f"{scenario.name} ({scenario.controller.kind}, projection "
              f"{scenario.controller.projection})")
    paths.append(out_dir / "time_series.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    return paths
