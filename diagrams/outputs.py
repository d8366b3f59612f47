"""What a run writes: metrics.json, the time-series log (npz and csv), the figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from diagrams.mechanisms import mechanism_of


def log_columns(log: dict, layout) -> tuple[list[str], np.ndarray]:
    """Column headers ``name [unit]`` and the samples as an (n, columns) array, for the
    ``(name, unit, signal, index)`` rows of ``layout`` whose signal is in ``log``."""
    headers, columns = [], []
    for name, unit, signal, index in layout:
        if signal not in log:
            continue
        headers.append(f"{name} [{unit}]")
        columns.append(log[signal] if index is None else log[signal][:, index])
    return headers, np.column_stack(columns) if columns else np.zeros((0, 0))


def write_outputs(result, out_dir: Path, *, figures: bool = True, replay: bool = False) -> dict:
    """Write ``metrics.json``, ``log.npz``, ``log.csv`` (the mechanism's columns), the
    figures and, with ``replay`` and a mechanism that has one, ``replay.html`` into
    ``out_dir``; returns ``{kind: path}``."""
    mechanism = mechanism_of(result.setup)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"metrics": out_dir / "metrics.json", "log_npz": out_dir / "log.npz",
             "log_csv": out_dir / "log.csv"}
    metrics = {"scenario": result.scenario.name, "controller": result.scenario.controller.kind,
               **result.metrics}
    paths["metrics"].write_text(json.dumps(jsonable(metrics), indent=2) + "\n")
    np.savez_compressed(paths["log_npz"], **result.log)
    headers, table = log_columns(result.log, mechanism.log_columns)
    np.savetxt(paths["log_csv"], table, delimiter=",", header=",".join(headers), comments="",
               fmt="%.10g")
    if figures:
        for path in mechanism.write_figures(result, out_dir):
            paths[path.stem] = path
    if replay and mechanism.write_replay is not None:
        paths["replay"] = mechanism.write_replay(result, out_dir / "replay.html")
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
