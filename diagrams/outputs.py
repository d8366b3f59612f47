"""What a run writes, and how: atomically, into a directory that holds one run only.

A run's outputs (``metrics.json``, ``scenario.yaml``, ``log.npz``, ``log.csv``, the
figures, ``replay.html``) are written into a fresh staging directory beside ``--out``
(:func:`prepare_output_directory`, which also proves the location writable before
anything is simulated) and renamed into place as a whole at the end
(:func:`publish_output_directory`). So a reader never sees a half-written result, two
runs into the same ``--out`` never mix their files (the second is refused, or with
``overwrite`` replaces the first as a whole), and stale figures of an older run are never
left beside new metrics.

``scenario.yaml`` is the resolved scenario (every default filled in): running it again
reproduces ``log.npz`` byte for byte (the archive is written with fixed timestamps).
``metrics.json`` carries, beside the metrics, the ``provenance`` of the run: package,
Drake, NumPy, SciPy and Python versions, the git commit when the package runs from a
checkout, and the command line. ``log.npz`` holds, for every logged signal, an array
``<signal>.columns`` naming its columns with their units.
"""

from __future__ import annotations

import importlib.metadata
import io
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pydrake
from pydrake.common.yaml import yaml_dump_typed

from diagrams.mechanisms import mechanism_of
from models.config.loading import ConfigError

PACKAGE = "singularity-crossing"
#: Fixed timestamp of the archive members of ``log.npz`` (reproducible bytes).
_ARCHIVE_TIME = (1980, 1, 1, 0, 0, 0)


class OutputError(ConfigError):
    """The output location cannot be used (refused before the run, exit status 2)."""


# ----------------------------------------------------------------------------- location
def prepare_output_directory(out_dir, *, overwrite: bool = False) -> Path:
    """Check ``out_dir`` and return a fresh, empty staging directory beside it.

    Refused (:class:`OutputError` naming the flag and the value): an empty path, an
    existing file, an existing non-empty directory unless ``overwrite``, a location whose
    parent cannot be created or written."""
    if out_dir is None or str(out_dir).strip() in ("", "."):
        raise OutputError(f"--out = {str(out_dir or '')!r} must name a directory (not the "
                          "working directory itself)")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"--out = {str(out_dir)!r} is an existing file, not a directory")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        raise OutputError(f"--out = {str(out_dir)!r} already holds files of another run; "
                          "choose a new directory or pass --overwrite to replace it")
    parent = out_dir.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.staging-", dir=parent))
        umask = os.umask(0)
        os.umask(umask)
        staging.chmod(0o777 & ~umask)  # mkdtemp's 0700 would become the result's mode
        probe = staging / ".probe"
        probe.write_bytes(b"ok")
        probe.unlink()
    except OSError as error:
        raise OutputError(f"--out = {str(out_dir)!r} cannot be written: "
                          f"{error.strerror or error}") from None
    return staging


def publish_output_directory(staging: Path, out_dir, *, overwrite: bool = False) -> Path:
    """Rename ``staging`` into place as ``out_dir``. An existing empty directory is
    replaced; a non-empty one is replaced as a whole with ``overwrite``, else the staging
    directory is removed and :class:`OutputError` raised (another run wrote there
    first)."""
    out_dir = Path(out_dir)
    try:
        os.rename(staging, out_dir)
        return out_dir
    except OSError:
        pass
    if not overwrite:
        shutil.rmtree(staging, ignore_errors=True)
        raise OutputError(f"--out = {str(out_dir)!r} was filled by another run meanwhile; "
                          "this run's outputs were discarded")
    retired = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.replaced-", dir=staging.parent))
    try:
        os.rename(out_dir, retired / "old")
        os.rename(staging, out_dir)
    except OSError as error:
        shutil.rmtree(staging, ignore_errors=True)
        raise OutputError(f"--out = {str(out_dir)!r} could not be replaced: "
                          f"{error.strerror or error}") from None
    finally:
        shutil.rmtree(retired, ignore_errors=True)
    return out_dir


def discard_staging(staging: Path | None) -> None:
    if staging is not None:
        shutil.rmtree(staging, ignore_errors=True)


# ----------------------------------------------------------------------------- files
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


def signal_column_names(layout) -> dict[str, np.ndarray]:
    """``{signal: ["name [unit]", ...]}`` of a log-column layout (one entry per vector
    entry of the signal, in order)."""
    names: dict[str, dict[int, str]] = {}
    for name, unit, signal, index in layout:
        names.setdefault(signal, {})[0 if index is None else index] = f"{name} [{unit}]"
    return {signal: np.array([entries[i] for i in sorted(entries)])
            for signal, entries in names.items()}


def write_npz(path: Path, arrays: dict) -> None:
    """``numpy.savez_compressed`` with fixed member timestamps: same arrays, same bytes."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ARCHIVE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, buffer.getvalue())


def write_outputs(result, out_dir: Path, *, figures: bool = True, replay: bool = False,
                  command: list[str] | None = None) -> dict:
    """Write ``metrics.json`` (with ``provenance``), ``scenario.yaml`` (resolved),
    ``log.npz`` (with column names), ``log.csv`` (the mechanism's columns), the figures
    and, with ``replay`` and a mechanism that has one, ``replay.html`` into ``out_dir``
    (a staging directory: see :func:`prepare_output_directory`); returns
    ``{kind: path}``."""
    mechanism = mechanism_of(result.setup)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"metrics": out_dir / "metrics.json", "scenario": out_dir / "scenario.yaml",
             "log_npz": out_dir / "log.npz", "log_csv": out_dir / "log.csv"}
    metrics = {"scenario": result.scenario.name, "controller": result.scenario.controller.kind,
               **result.metrics, "provenance": provenance(command)}
    paths["metrics"].write_text(json.dumps(jsonable(metrics), indent=2) + "\n")
    paths["scenario"].write_text(yaml_dump_typed(result.scenario))
    names = signal_column_names(mechanism.log_columns)
    arrays = dict(result.log)
    arrays.update({f"{signal}.columns": names[signal] for signal in result.log
                   if signal in names})
    write_npz(paths["log_npz"], arrays)
    headers, table = log_columns(result.log, mechanism.log_columns)
    np.savetxt(paths["log_csv"], table, delimiter=",", header=",".join(headers), comments="",
               fmt="%.10g")
    if figures:
        for path in mechanism.write_figures(result, out_dir):
            paths[path.stem] = path
    if replay and mechanism.write_replay is not None:
        paths["replay"] = mechanism.write_replay(result, out_dir / "replay.html")
    return paths


def provenance(command: list[str] | None = None) -> dict:
    """Versions and origin of a run (what reproducing it needs)."""
    def version(name: str):
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return None

    return {
        "package": PACKAGE, "package_version": version(PACKAGE),
        "drake": version("drake") or getattr(pydrake, "__version__", None),
        "numpy": np.__version__, "scipy": version("scipy"),
        "python": platform.python_version(), "git_commit": _git_commit(),
        "command": list(command) if command is not None else list(sys.argv),
    }


def _git_commit() -> str | None:
    """The commit of the checkout this package runs from, if it is one (``None`` for an
    installed package or without git)."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return None
    try:
        completed = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                                   capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    commit = completed.stdout.strip()
    return commit if completed.returncode == 0 and commit else None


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
