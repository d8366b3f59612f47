"""What a run leaves behind, whatever happens: atomic outputs (eight concurrent runs into
one --out leave one complete result), the log kept on SIGINT and SIGTERM, a resolved
scenario that reproduces the log byte for byte, named log columns, provenance, --set
overrides, and a reason for every unsuccessful run."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from diagrams.run import main

ROOT = Path(__file__).resolve().parents[2]
FAST = ["--no-figures", "--no-replay", "--quiet"]
#: The paper's first leg only (0.7 s, one crossing): enough for every check here.
ONE_LEG = ["--scenario-text", """
name: first_leg
trajectory:
  legs:
    - start: [0.0, 0.15]
      end: [0.0, 0.02]
      duration: 0.7
      crossing: {point: [-0.048, 0.067], time: 0.35, half_window: 0.1,
                 velocity: [0.0, -0.374], acceleration: [2.0, 0.469]}
simulation: {duration: 0.7}
"""]


def _cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "diagrams.run", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kwargs)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.slow
def test_eight_concurrent_runs_into_one_out_leave_one_complete_result(tmp_path):
    out = tmp_path / "shared"
    processes = [_cli("--out", str(out), *FAST, *ONE_LEG, "--set", f"name=run{index}")
                 for index in range(8)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in processes]
    statuses = [status for status, _, _ in results]
    assert statuses.count(0) == 1, results
    for status, _, err in results:
        if status:
            assert status == 2 and ("already holds files of another run" in err
                                    or "was filled by another run meanwhile" in err), err
    metrics = json.loads((out / "metrics.json").read_text())
    scenario = yaml.safe_load((out / "scenario.yaml").read_text())
    log = np.load(out / "log.npz")
    header = (out / "log.csv").read_text().splitlines()[0]
    # Self-consistent: the metrics, the resolved scenario and the log are the same run's.
    assert metrics["scenario"] == scenario["name"]
    assert f"name={scenario['name']}" in metrics["provenance"]["command"]
    assert 0.0 <= metrics["simulated_time_s"] - log["t"][-1] <= 1e-3 + 1e-9  # last sample
    assert header.startswith("t [s],q11 [rad]")
    assert sorted(p.name for p in out.iterdir()) == ["log.csv", "log.npz", "metrics.json",
                                                      "scenario.yaml"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_run_and_keeps_its_log(signum, status, tmp_path):
    out = tmp_path / "interrupted"
    process = _cli("--out", str(out), "--no-figures", "--no-replay", "--set",
                   "simulation.duration=60")
    deadline = time.monotonic() + 60
    line = ""
    while "simulated" not in line and time.monotonic() < deadline:
        line = process.stderr.readline()  # the first progress line: the run is under way
    process.send_signal(signum)
    assert process.wait(timeout=60) == status
    assert not _alive(process.pid)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is False
    assert f"interrupted by {signal.Signals(signum).name}" in metrics["failure"]
    assert 0.0 < metrics["simulated_time_s"] < 60.0
    log = np.load(out / "log.npz")
    assert log["t"][-1] == pytest.approx(metrics["simulated_time_s"])
    assert metrics["crossings"] == 2  # the part that ran is all there


@pytest.mark.slow
def test_the_resolved_scenario_reproduces_the_log_byte_for_byte(tmp_path, capsys):
    first, second = tmp_path / "first", tmp_path / "second"
    assert main(["--out", str(first), *FAST, *ONE_LEG,
                 "--set", "controller.epsilon=0.12"]) == 0
    resolved = first / "scenario.yaml"
    text = resolved.read_text()
    assert "epsilon: 0.12" in text and "max_steps: 2000000" in text  # every default filled
    assert main(["--scenario", str(resolved), "--out", str(second), *FAST]) == 0
    assert (first / "log.npz").read_bytes() == (second / "log.npz").read_bytes()
    assert (first / "scenario.yaml").read_bytes() == (second / "scenario.yaml").read_bytes()
    capsys.readouterr()


@pytest.mark.slow
def test_the_log_names_its_columns_and_the_metrics_their_provenance(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["--out", str(out), *FAST, *ONE_LEG]) == 0
    capsys.readouterr()
    log = np.load(out / "log.npz")
    assert list(log["joint_state.columns"]) == ["q11 [rad]", "q21 [rad]", "q11_dot [rad/s]",
                                                "q21_dot [rad/s]"]
    assert list(log["actuation.columns"]) == ["tau11 [N*m]", "tau21 [N*m]"]
    for signal_name in log.files:
        if not signal_name.endswith(".columns") and signal_name != "t":
            assert log[f"{signal_name}.columns"].size == log[signal_name].shape[1]
    provenance = json.loads((out / "metrics.json").read_text())["provenance"]
    assert provenance["drake"] and provenance["numpy"] == np.__version__
    assert provenance["python"] == ".".join(map(str, sys.version_info[:3]))
    assert provenance["command"][:3] == ["python", "-m", "diagrams.run"]
    assert "--scenario-text" in provenance["command"]


@pytest.mark.slow
def test_overwrite_replaces_the_old_result_as_a_whole(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["--out", str(out), "--no-replay", "--quiet", *ONE_LEG]) == 0
    assert (out / "time_series.png").exists()
    assert main(["--out", str(out), *FAST, *ONE_LEG]) == 2
    assert main(["--out", str(out), *FAST, *ONE_LEG, "--overwrite"]) == 0
    assert not (out / "time_series.png").exists()  # no stale figure beside new metrics
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    capsys.readouterr()


@pytest.mark.slow
@pytest.mark.parametrize("overrides, failure", [
    (["simulation.duration=1.0"], "the simulation ended before leg 2 did"),
    (["controller.kind=pd"], "leg 2 ended"),
    (["controller.torque_limit=0.3"], "joint tracking error"),
])
def test_every_unsuccessful_run_says_why(overrides, failure, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--out", str(out), *FAST]
    for assignment in overrides:
        argv += ["--set", assignment]
    assert main(argv) == 1
    capsys.readouterr()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is False and failure in metrics["failure"]


@pytest.mark.slow
def test_long_runs_report_progress_unless_quiet(tmp_path):
    # Long enough to last more than diagrams.run.PROGRESS_INTERVAL (2 s) at ~10× real time.
    argv = ["--out", str(tmp_path / "a"), "--no-figures", "--no-replay", "--set",
            "simulation.duration=40"]
    loud = subprocess.run([sys.executable, "-m", "diagrams.run", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    quiet = subprocess.run([sys.executable, "-m", "diagrams.run", *argv[:1],
                            str(tmp_path / "b"), *argv[2:], "--quiet"], cwd=ROOT,
                           capture_output=True, text=True, timeout=300)
    assert loud.returncode == quiet.returncode == 0
    progress = [line for line in loud.stderr.splitlines() if "simulated" in line]
    assert progress and all("× real time, ETA" in line for line in progress)
    assert quiet.stderr == ""
