"""Per-crossing records of the crossing validator, from a run's logs (``metrics.json``).

The loop decides from encoders and the commanded torque only
(:class:`blocks.crossing_validator.CrossingValidator`); the plant's true assembly mode
enters here, in the records, to be compared, never in the loop.
"""

from __future__ import annotations

import numpy as np


def crossing_validation_records(trajectory, log: dict) -> list[dict]:
    """One record per planned crossing: ``crossing`` (index), ``window_s``,
    ``planned_mode`` (after the window), ``validated_mode`` (the validator's decision,
    None if it took none before the next window ended or the run stopped),
    ``true_mode`` (the plant's ``sign det A`` at the decision), ``kinematic_mode`` (the
    estimator's branch then), ``confidence``, ``detection_time_s``, ``latency_s`` (after
    the window's end; negative for a failure declared before it, ``early``) and
    ``validated`` (the validated mode is the planned one)."""
    if "crossing_validated" not in log or not len(log["t"]):
        return []
    t = log["t"]
    verdict = log["crossing_validated"][:, 0]
    confidence = log["validation_confidence"][:, 0]
    window = log["verdict_window"][:, 0] if "verdict_window" in log else None
    step = t[1] - t[0] if len(t) > 1 else 0.0
    crossings = list(getattr(trajectory, "crossings", []))
    records = []
    for k, crossing in enumerate(crossings):
        start, end = crossing.window
        planned = int(trajectory.assembly_mode(end))
        limit = crossings[k + 1].window[1] if k + 1 < len(crossings) else np.inf
        # The log samples the validator's state before that tick's update: a decision
        # taken at the tick t shows in the sample of t + T, whose time is reported.
        # An early failure shows during the window, with the window's index.
        after = (t > end + 0.5 * step) if window is None else (t > start) & (window == k)
        candidates = np.nonzero(after & (t < limit + 0.5 * step) & (verdict != 0))[0]
        record = {"crossing": k, "window_s": [float(start), float(end)],
                  "planned_mode": planned, "validated_mode": None, "true_mode": None,
                  "kinematic_mode": None, "confidence": None, "detection_time_s": None,
                  "latency_s": None, "validated": None, "early": None}
        if candidates.size:
            i = int(candidates[0])
            record.update(
                validated_mode=planned if verdict[i] > 0 else -planned,
                true_mode=int(log["assembly_mode"][i, 0]),
                kinematic_mode=int(log["estimated_assembly_mode"][i, 0]),
                confidence=float(confidence[i]), detection_time_s=float(t[i]),
                latency_s=float(t[i] - end), validated=bool(verdict[i] > 0),
                early=bool(t[i] <= end + 0.5 * step))
        records.append(record)
    return records


def undecided_since(log: dict) -> float | None:
    """The time [s] from which the validator's mode stays undecided (0) to the end of the
    run, None if it ends decided (or the loop has no validator). After a restart near the
    locus the joints can tell the branches apart only once the robot moves away: a robot
    stopped there is in a mode nobody knows."""
    modes = log.get("validated_assembly_mode")
    if modes is None or not len(modes) or modes[-1, 0] != 0.0:
        return None
    decided = np.nonzero(modes[:, 0] != 0.0)[0]
    return float(log["t"][decided[-1] + 1 if decided.size else 0])


def retry_record(supervisor, log: dict) -> dict | None:
    """What the ``replan`` reaction's second attempt did, from the log's last
    ``supervisor_state`` (:class:`blocks.crossing_supervisor.CrossingSupervisor`; None
    when no attempt was made): ``crossing`` (the failed planned crossing, 0-based),
    ``outcome`` (``crossed``: every window of the retry validated; ``failed``: found
    bounced back again, then held; ``refused``: the planner refused it, held;
    ``unfinished``: the run ended before its last window's verdict), ``start_time_s``,
    ``start`` [m], ``time_scale``, ``windows_s`` (absolute), ``validated`` (windows
    validated), ``verdict_time_s`` (the last), ``validated_mode`` (the mode the joints
    gave then), ``true_mode_at_verdict`` (the plant's ``sign det A`` there, for
    comparison), ``planner_message`` (when refused) and ``peak_torque_Nm`` since its
    start. (The five-bar's metrics add ``epsilon``, ``epsilon_s`` and ``natural_frequency``
    of the law the retries ran.)"""
    states = log.get("supervisor_state")
    if supervisor is None or states is None or not len(states) or states[-1, 11] < 0.5:
        return None
    state = states[-1]
    record = {"crossing": int(state[13]), "attempts": int(state[11]),
              "time_scale": supervisor.retry_time_scale, "start_time_s": None, "start": None,
              "windows_s": [], "validated": 0, "verdict_time_s": None,
              "validated_mode": None, "true_mode_at_verdict": None, "planner_message": None,
              "peak_torque_Nm": None}
    if np.isnan(state[12]):
        message = supervisor.retry_plan(state)
        return {**record, "outcome": "refused",
                "planner_message": message if isinstance(message, str) else None}
    t, start_time = log["t"], float(state[12])
    # The state at the retry's start names its plan (x_r); later rows may hold a new
    # detection point.
    first = states[np.searchsorted(t, start_time, side="right")]
    plan = supervisor.retry_plan(first)
    windows = [[start_time + a, start_time + b] for a, b in (c.window for c in plan.crossings)]
    validated = int(state[14])
    if state[0] > 1.5:
        outcome = "crossed" if validated == len(windows) else "unfinished"
        mode = (int(plan.assembly_mode(windows[validated - 1][1] - start_time)) if validated
                else None)
    else:
        outcome, mode = "failed", int(state[4])
    verdict = None if np.isnan(state[15]) else float(state[15])
    after = t >= start_time
    true_mode = (None if verdict is None else
                 int(log["assembly_mode"][min(np.searchsorted(t, verdict), len(t) - 1), 0]))
    return {**record, "outcome": outcome, "start_time_s": start_time,
            "start": [float(first[2]), float(first[3])], "windows_s": windows,
            "validated": validated, "verdict_time_s": verdict, "validated_mode": mode,
            "true_mode_at_verdict": true_mode,
            "peak_torque_Nm": float(np.abs(log["actuation"][after]).max())}


def validation_failure(records: list[dict], log: dict, retry: dict | None = None) -> str | None:
    """The text of the first crossing found failed, with the supervisor's reaction (None
    when every decided crossing was validated); ``retry`` the :func:`retry_record`."""
    for record in records:
        if record["validated"] is False:
            when = (f"{-record['latency_s'] * 1e3:.0f} ms before its window's end (the "
                    "joints could no longer reach the locus in it)" if record["early"]
                    else f"{record['latency_s'] * 1e3:.0f} ms after its window")
            text = (f"crossing {record['crossing'] + 1} not validated at t = "
                    f"{record['detection_time_s']:.4f} s ({when}): the joints say assembly mode "
                    f"{record['validated_mode']:+d}, planned {record['planned_mode']:+d} "
                    f"(confidence {record['confidence']:.4f})")
            state = log.get("supervisor_state")
            if retry is not None:
                text += "; " + _retry_text(retry, state[-1])
            elif state is not None and len(state) and state[-1, 0] > 0.5:
                text += (f"; supervisor held the end-effector at ({state[-1, 2]:.4f}, "
                         f"{state[-1, 3]:.4f}) m from t = {state[-1, 1]:.4f} s")
                since = undecided_since(log)
                if since is not None:
                    text += (f"; from t = {since:.4f} s to the end the joints cannot tell "
                             "the assembly mode (the robot came back near the locus during "
                             "the hold): its end-effector position is not known")
            else:
                text += "; no reaction (supervisor.reaction = none): the plan was tracked"
            return text
    return None


def _retry_text(retry: dict, state) -> str:
    """The ``replan`` reaction's part of ``failure``."""
    head = f"supervisor stopped the robot and attempted crossing {retry['crossing'] + 1} again"
    if retry["outcome"] == "refused":
        return f"{head}: {retry['planner_message']}; the end-effector is held where it stopped"
    head += (f" from ({retry['start'][0]:.4f}, {retry['start'][1]:.4f}) m at t = "
             f"{retry['start_time_s']:.4f} s, {retry['time_scale']:g} times slower")
    count = len(retry["windows_s"])
    if retry["outcome"] == "crossed":
        return (f"{head}: its {count} crossing(s) validated (the last at t = "
                f"{retry['verdict_time_s']:.4f} s), peak torque {retry['peak_torque_Nm']:.3f} "
                "N·m since")
    if retry["outcome"] == "failed":
        return (f"{head}: not validated at t = {retry['verdict_time_s']:.4f} s (mode "
                f"{int(state[4]):+d} again); the end-effector is held at ({state[2]:.4f}, "
                f"{state[3]:.4f}) m")
    return (f"{head}: {retry['validated']} of its {count} crossing(s) validated when the run "
            "ended (simulation.duration too short for the slower retry)")
