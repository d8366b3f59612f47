"""The job of a campaign worker: one run (a scenario as YAML text) → one flat row.

Imported by every worker process (the local pool's spawned processes, Dask workers), so
it imports only what a run needs: the mechanism registry and the simulation, no executor,
pandas or plotting. A worker keeps a memo of planned trajectories
(:data:`PLANS`, :func:`models.config.sections.planned`): the runs of a campaign that
sweeps only the controller, the sensors or the simulation share the base's robot and
trajectory, so the worker plans them once (the plan is immutable; results are identical).
"""

from __future__ import annotations

import math
import re
import signal
import time

from diagrams.closed_loop import LEG_END_TOLERANCE_M
from diagrams.mechanisms import load_scenario_file
from diagrams.simulation import simulate
from models.config.campaign import CampaignRun, format_value
from models.config.sections import ScenarioError

#: This process's memo of plans, shared by the runs it simulates.
PLANS: dict = {}

#: Metric columns of ``runs.csv`` after the parameter columns (units in the names; the
#: definitions are :func:`diagrams.simulation.compute_metrics`'s). ``reason`` says why a
#: run did not succeed (the normalized failure, or the success criterion it missed).
METRIC_COLUMNS = (
    "success", "reason", "crossings", "planned_crossings", "crossing_times_s",
    "max_joint_error_rad", "rms_joint_error_rad", "max_cartesian_error_m",
    "peak_torque_Nm", "peak_demanded_torque_Nm", "max_torque_jump_Nm",
    "final_position_error_m", "max_leg_end_error_m", "assembly_mode_estimate_errors",
    "min_inverse_condition", "simulated_time_s", "failure",
)
#: The last column: the only one that depends on the machine's load.
TIMING_COLUMN = "wall_time_s"
#: Not a column (rows carry it to the summary): the run's time in ``Simulator.AdvanceTo``.
ADVANCE_TIME = "advance_wall_time_s"


# ----------------------------------------------------------------------------- one run
def run_campaign_row(run: CampaignRun) -> dict:
    """Simulate one run (in the calling process) and return its flat row (the
    trajectory planned once per robot and trajectory section, :data:`PLANS`).

    Never raises for a bad run: an invalid scenario, an exception while building or
    simulating (including Drake's ``SystemExit`` on assertion failures) becomes
    ``success = False`` with the failure text. Values are plain Python scalars and
    strings, so the row pickles.
    """
    row = {"run_id": run.run_id, **run.parameters}
    wall_start = time.perf_counter()
    try:
        setup = load_scenario_file(text=run.scenario_yaml).validate(plans=PLANS)
        metrics = simulate(setup).metrics
        row[ADVANCE_TIME] = float(metrics["wall_time_s"])
    except ScenarioError as error:
        row.update(_failed_metrics(f"invalid scenario: {error}"))
    except (Exception, SystemExit) as error:  # a bad run is a row, never a crash
        row.update(_failed_metrics(f"{type(error).__name__}: {error}"))
    else:
        leg_errors = metrics.get("leg_end_errors_m") or [math.nan]
        row.update({
            "success": bool(metrics["success"]),
            "reason": _reason(metrics, leg_end_tolerance=LEG_END_TOLERANCE_M),
            "crossings": int(metrics["crossings"]),
            "planned_crossings": int(metrics["planned_crossings"]),
            "crossing_times_s": " ".join(format_value(float(t))
                                         for t in metrics["crossing_times"]),
            **{key: float(metrics[key]) for key in (
                "max_joint_error_rad", "rms_joint_error_rad", "max_cartesian_error_m",
                "peak_torque_Nm", "peak_demanded_torque_Nm", "max_torque_jump_Nm",
                "final_position_error_m")},
            "max_leg_end_error_m": float(max(leg_errors)),
            "assembly_mode_estimate_errors": int(metrics["assembly_mode_estimate_errors"]),
            "min_inverse_condition": float(metrics["min_inverse_condition"]),
            "simulated_time_s": float(metrics["simulated_time_s"]),
            "failure": metrics["failure"] or "",
        })
    row[TIMING_COLUMN] = time.perf_counter() - wall_start
    return row


def _failed_metrics(failure: str) -> dict:
    values = {column: math.nan for column in METRIC_COLUMNS}
    values.update(success=False, reason=normalize_failure(failure), crossings=0,
                  planned_crossings=0, crossing_times_s="", assembly_mode_estimate_errors=0,
                  simulated_time_s=0.0, failure=failure)
    return values


def _reason(metrics: dict, *, leg_end_tolerance: float) -> str:
    """Why a run did not succeed ('' if it did): its failure, else the missed criterion."""
    if metrics["success"]:
        return ""
    if metrics["failure"]:
        return normalize_failure(metrics["failure"])
    if metrics["crossings"] != metrics["planned_crossings"]:
        return (f"crossed {metrics['crossings']} times instead of "
                f"{metrics['planned_crossings']}")
    if max(metrics["leg_end_errors_m"], default=0.0) > leg_end_tolerance:
        return f"leg end error > {leg_end_tolerance * 1e3:g} mm"
    return "crossing outside its planned window"


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def normalize_failure(failure: str) -> str:
    """A failure text with its numbers replaced by ``#`` and the time prefix removed, so
    that runs failing the same way are counted together (e.g. ``torque demand # N·m
    exceeds simulation.max_torque_Nm = # N·m``, also when the Simulator wraps a monitor's
    message; whitespace runs collapsed, and dropped inside brackets, where NumPy pads
    printed arrays to the widest entry). Numbers that name something are kept."""
    text = re.sub(r"^stopped at t = \S+ s: ", "", failure.strip())
    text = re.sub(r"^Simulator stopped at time \S+ because System failed with message: ", "",
                  text).strip().strip('"')
    text = re.sub(r"\s+", " ", text)
    text = _NUMBER.sub(lambda m: m.group(0) if _inside_word(text, m) else "#", text)
    text = re.sub(r"\[ ", "[", re.sub(r" \]", "]", text))
    return text[:160]


def _inside_word(text: str, match: re.Match) -> bool:
    """A number that names something (``A11``, ``max_step``, ``Type 1``) is kept."""
    before = text[match.start() - 1] if match.start() > 0 else " "
    return before.isalpha() or before == "_" or text[:match.start()].endswith("Type ")




def prepare_worker():
    """Initializer of the local pool's workers: ignore Ctrl+C (the parent stops the
    campaign and lets the runs in progress finish). The simulation is imported with this
    module, so the first run's ``wall_time_s`` does not include it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
