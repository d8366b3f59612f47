"""Figures of a campaign, from its rows (``matplotlib.figure.Figure``; the global pyplot
backend is never touched, so this works in workers, tests and notebooks alike).

- ``success_rate.png``: success rate per group (controller kind × grid point);
- ``distributions.png``: the max joint tracking error of the completed runs and the peak
  torque demand of every run, per group (box plots, torque on a log scale);
- ``grid.png`` (campaigns with a grid): for one axis, per kind, the success rate and the
  median tracking error with its 5-95 % band over the axis, axis values where some run
  failed shaded (e.g. the ε sweep); for two or more axes, the success rate as a map over
  the first two (the others pooled).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

FIGURE_NAMES = ("success_rate.png", "distributions.png", "grid.png")


def _groups(rows: list[dict]) -> dict[tuple[str, str], list[dict]]:
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in sorted(rows, key=lambda r: int(r["run_id"])):
        groups.setdefault((row.get("kind", ""), row.get("grid_point", "")), []).append(row)
    return groups


def _label(kind: str, point: str) -> str:
    return f"{kind}\n{point}" if point else kind


def _finite(values) -> np.ndarray:
    array = np.asarray([float(v) for v in values], dtype=float)
    return array[np.isfinite(array)]


def write_campaign_figures(rows: list[dict], out_dir: str | Path, *,
                           grid_axes: list[str] | tuple = ()) -> list[Path]:
    """Write the figures of ``rows`` into ``out_dir``; returns their paths (``grid.png``
    only when ``grid_axes`` names the grid's axes, the rows' columns)."""
    out_dir = Path(out_dir)
    if not rows:
        return []
    groups = _groups(rows)
    labels = [_label(kind, point) for kind, point in groups]
    paths = []

    figure = Figure(figsize=(max(6.0, 0.9 * len(groups) + 2), 3.8), layout="constrained")
    axes = figure.add_subplot()
    rates = [100 * np.mean([bool(r["success"]) for r in members]) for members in groups.values()]
    bars = axes.bar(range(len(groups)), rates, color="tab:green")
    for bar, members in zip(bars, groups.values(), strict=True):
        axes.annotate(f"{sum(bool(r['success']) for r in members)}/{len(members)}",
                      (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                      ha="center", va="bottom", fontsize=8)
    axes.set_xticks(range(len(groups)), labels, fontsize=8)
    axes.set_ylim(0, 110)
    axes.set_ylabel("success [%]")
    axes.set_title("success rate per group")
    paths.append(_save(figure, out_dir / "success_rate.png"))

    figure = Figure(figsize=(max(8.0, 1.2 * len(groups) + 4), 4.0), layout="constrained")
    error_axes, torque_axes = figure.subplots(1, 2)
    errors = [_finite(r["max_joint_error_rad"] * 1e3 for r in members if not r["failure"])
              for members in groups.values()]
    torques = [_finite(max(float(r["peak_demanded_torque_Nm"]), 1e-6) for r in members)
               for members in groups.values()]
    for axes, data, ylabel, title in (
            (error_axes, errors, "max |q_d − q| [mrad]", "tracking error (completed runs)"),
            (torque_axes, torques, "peak demanded |τ| [N·m]", "torque peaks (all runs)")):
        positions = [i for i, values in enumerate(data) if values.size]
        if positions:
            axes.boxplot([data[i] for i in positions], positions=positions, widths=0.6,
                         showfliers=True)
        axes.set_xticks(range(len(groups)), labels, fontsize=8)
        axes.set_ylabel(ylabel)
        axes.set_title(title)
        axes.grid(alpha=0.3)
    torque_axes.set_yscale("log")
    paths.append(_save(figure, out_dir / "distributions.png"))

    if grid_axes:
        paths.append(_grid_figure(rows, list(grid_axes), out_dir / "grid.png"))
    return paths


def _grid_figure(rows: list[dict], axes_names: list[str], path: Path) -> Path:
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    first = axes_names[0]
    if len(axes_names) == 1:
        figure = Figure(figsize=(11, 4), layout="constrained")
        rate_axes, error_axes = figure.subplots(1, 2)
        for kind in kinds:
            values = sorted({r[first] for r in rows if r["kind"] == kind})
            rate, median, low, high, failing = [], [], [], [], []
            for value in values:
                members = [r for r in rows if r["kind"] == kind and r[first] == value]
                rate.append(100 * np.mean([bool(r["success"]) for r in members]))
                done = _finite(r["max_joint_error_rad"] * 1e3 for r in members
                               if not r["failure"])
                stats = (np.percentile(done, [50, 5, 95]) if done.size
                         else (math.nan,) * 3)
                median.append(stats[0])
                low.append(stats[1])
                high.append(stats[2])
                failing.append(rate[-1] < 100)
            (line,) = rate_axes.plot(values, rate, "o-", label=kind)
            error_axes.plot(values, median, "o-", color=line.get_color(),
                            label=f"{kind}: median")
            error_axes.fill_between(values, low, high, color=line.get_color(), alpha=0.2,
                                    label=f"{kind}: 5-95 %")
            for value, bad in zip(values, failing, strict=True):
                if bad:
                    rate_axes.axvspan(*_span(values, value), color=line.get_color(),
                                      alpha=0.08)
        rate_axes.set_ylabel("success [%]")
        rate_axes.set_ylim(-5, 105)
        rate_axes.set_title("success (shaded: some runs failed)")
        error_axes.set_ylabel("max |q_d − q| [mrad], completed runs")
        error_axes.set_title("tracking error over the grid")
        for axes in (rate_axes, error_axes):
            axes.set_xlabel(first)
            axes.grid(alpha=0.3)
            axes.legend(fontsize=8)
        return _save(figure, path)
    second = axes_names[1]
    figure = Figure(figsize=(5 * len(kinds), 4), layout="constrained")
    for index, kind in enumerate(kinds):
        axes = figure.add_subplot(1, len(kinds), index + 1)
        xs = sorted({r[first] for r in rows})
        ys = sorted({r[second] for r in rows})
        rate = np.full((len(ys), len(xs)), np.nan)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                members = [r for r in rows
                           if r["kind"] == kind and r[first] == x and r[second] == y]
                if members:
                    rate[i, j] = 100 * np.mean([bool(r["success"]) for r in members])
        image = axes.imshow(rate, origin="lower", vmin=0, vmax=100, cmap="RdYlGn",
                            aspect="auto")
        axes.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], fontsize=8)
        axes.set_yticks(range(len(ys)), [f"{y:g}" for y in ys], fontsize=8)
        axes.set_xlabel(first)
        axes.set_ylabel(second)
        axes.set_title(f"{kind}: success [%]")
        figure.colorbar(image, ax=axes)
    return _save(figure, path)


def _span(values: list, value) -> tuple[float, float]:
    """The band around ``value`` halfway to its neighbours on the axis."""
    index = values.index(value)
    left = values[index - 1] if index > 0 else value
    right = values[index + 1] if index + 1 < len(values) else value
    return (value + left) / 2 if left != value else value, \
        (value + right) / 2 if right != value else value


def _save(figure: Figure, path: Path) -> Path:
    figure.savefig(path, dpi=110)
    return path
