"""What a run writes: metrics.json, the time-series log (npz and csv), the figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

#: CSV/npz columns: (column name, unit, logged signal, index in the signal's vector).
LOG_COLUMNS = (
    [("t", "s", "t", None)]
    + [(f"{n}", u, "joint_state", i) for i, (n, u) in enumerate(
        [("q11", "rad"), ("q21", "rad"), ("q11_dot", "rad/s"), ("q21_dot", "rad/s")])]
    + [(f"{n}", u, "end_effector_state", i) for i, (n, u) in enumerate(
        [("x", "m"), ("y", "m"), ("x_dot", "m/s"), ("y_dot", "m/s")])]
    + [("assembly_mode", "1", "assembly_mode", 0)]
    + [(f"measured_{n}", u, "measured_joint_state", i) for i, (n, u) in enumerate(
        [("q11", "rad"), ("q21", "rad"), ("q11_dot", "rad/s"), ("q21_dot", "rad/s")])]
    + [(f"desired_{n}", u, "desired_state", i) for i, (n, u) in enumerate(
        [("q11", "rad"), ("q21", "rad"), ("q11_dot", "rad/s"), ("q21_dot", "rad/s")])]
    + [(f"desired_{n}", "rad/s^2", "desired_acceleration", i)
       for i, n in enumerate(["q11_ddot", "q21_ddot"])]
    + [(f"desired_{n}", u, "desired_end_effector_state", i) for i, (n, u) in enumerate(
        [("x", "m"), ("y", "m"), ("x_dot", "m/s"), ("y_dot", "m/s")])]
    + [("planned_assembly_mode", "1", "planned_assembly_mode", 0)]
    + [(f"estimated_{n}", u, "estimated_end_effector_state", i) for i, (n, u) in enumerate(
        [("x", "m"), ("y", "m"), ("x_dot", "m/s"), ("y_dot", "m/s")])]
    + [("estimated_assembly_mode", "1", "estimated_assembly_mode", 0)]
    + [("tau11", "N*m", "actuation", 0), ("tau21", "N*m", "actuation", 1),
       ("demanded_tau11", "N*m", "demanded_actuation", 0),
       ("demanded_tau21", "N*m", "demanded_actuation", 1),
       ("sigma", "1", "sigma", 0), ("sigma_s", "1", "sigma_s", 0),
       ("inverse_condition", "1", "inverse_condition", 0)]
)


def log_columns(log: dict, layout=LOG_COLUMNS) -> tuple[list[str], np.ndarray]:
    """Column headers ``name [unit]`` and the samples as an (n, columns) array, for the
    columns of ``layout`` (default :data:`LOG_COLUMNS`) whose signal is in ``log``."""
    headers, columns = [], []
    for name, unit, signal, index in layout:
        if signal not in log:
            continue
        headers.append(f"{name} [{unit}]")
        columns.append(log[signal] if index is None else log[signal][:, index])
    return headers, np.column_stack(columns) if columns else np.zeros((0, 0))


def write_outputs(result, out_dir: Path, *, figures: bool = True, layout=LOG_COLUMNS,
                  figure_writer=None) -> dict:
    """Write ``metrics.json``, ``log.npz``, ``log.csv`` (columns of ``layout``) and the
    figures (``figure_writer(result, out_dir) -> paths``, default the five-bar's
    :func:`diagrams.figures.write_figures`) into ``out_dir``; returns ``{kind: path}``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"metrics": out_dir / "metrics.json", "log_npz": out_dir / "log.npz",
             "log_csv": out_dir / "log.csv"}
    metrics = {"scenario": result.scenario.name, "controller": result.scenario.controller.kind,
               **result.metrics}
    paths["metrics"].write_text(json.dumps(jsonable(metrics), indent=2) + "\n")
    np.savez_compressed(paths["log_npz"], **result.log)
    headers, table = log_columns(result.log, layout)
    np.savetxt(paths["log_csv"], table, delimiter=",", header=",".join(headers), comments="",
               fmt="%.10g")
    if figures:
        if figure_writer is None:
            from diagrams.figures import write_figures as figure_writer
        for path in figure_writer(result, out_dir):
            paths[path.stem] = path
    return paths


def jsonable(value):
    """JSON has no inf/NaN: they become null (and numpy scalars Python numbers)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
