"""Campaigns: deterministic expansion from the seed, the same CSV for any number of worker
processes, failing runs (invalid scenario, blow-up, dead worker, Ctrl+C) kept as rows."""

import csv
import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from diagrams.campaign import (
    METRIC_COLUMNS,
    TIMING_COLUMN,
    main,
    normalize_failure,
    read_campaign_rows,
    run_campaign,
    run_campaign_row,
)
from models.config.campaign import (
    CAMPAIGN_DIRECTORY,
    Campaign,
    CampaignError,
    CampaignRun,
    Distribution,
    IntegerChoices,
    RandomParameters,
    draw_random_parameters,
    expand_campaign,
    load_campaign,
)
from models.config.scenario import load_scenario

SMOKE = CAMPAIGN_DIRECTORY / "smoke.yaml"
SHIPPED = sorted(CAMPAIGN_DIRECTORY.glob("*.yaml"))

#: The smoke campaign's base: the paper's first leg only (one crossing, 0.7 s).
FIRST_LEG_BASE = """
base_scenario:
  trajectory:
    legs:
      - start: [0.0, 0.15]
        end: [0.0, 0.02]
        duration: 0.7
        crossing: {point: [-0.048, 0.067], time: 0.35, half_window: 0.1,
                   velocity: [0.0, -0.374], acceleration: [2.0, 0.469]}
  simulation: {duration: 0.7}
"""


# ----------------------------------------------------------------------------- expansion
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_campaigns_load_and_expand_as_documented(path):
    campaign = load_campaign(path)
    expanded = expand_campaign(campaign)
    kinds = campaign.kinds
    expected = {"smoke": (5, 2, ["robust", "classical"]),
                "paper_robustness": (100, 1, ["robust", "classical", "pd"]),
                "controller_comparison": (100, 1, ["robust", "tvlqr", "pd", "classical"]),
                "epsilon_sweep": (20, 10, ["robust"]),
                "second_crossing_robustness": (100, 1, ["robust", "robust_tracking"]),
                "second_crossing_epsilon_sweep": (20, 10, ["robust"])}[path.stem]
    samples, points, expected_kinds = expected
    assert campaign.runs == samples and kinds == expected_kinds
    assert len(expanded) == samples * points * len(kinds)
    assert [run.run_id for run in expanded] == [f"{i:04d}" for i in range(len(expanded))]
    for run in expanded:
        scenario = load_scenario(data=run.scenario_yaml)
        if run.parameters["sample"] == 0:
            scenario.validate()  # valid at every grid point and kind (planning: ~50 ms)
        assert scenario.controller.kind == run.parameters["kind"]
        assert scenario.name == f"{campaign.name}-{run.run_id}"
        scale = scenario.controller.model_scale
        assert all(0.9 <= s <= 1.1 for s in (*scale.inertia, scale.mass))
        assert 0.8 <= scale.friction <= 1.2
        assert scenario.sensors.encoder_counts_per_revolution == 2**17
        assert scenario.sensors.delay_samples in (0, 1)


def test_the_robustness_and_sweep_campaigns_see_the_same_perturbations():
    robustness = expand_campaign(load_campaign(CAMPAIGN_DIRECTORY / "paper_robustness.yaml"))
    sweep = expand_campaign(load_campaign(CAMPAIGN_DIRECTORY / "epsilon_sweep.yaml"))
    keys = ("inertia_scale_1", "inertia_scale_2", "mass_scale", "friction_scale",
            "delay_samples")

    def by_sample(runs):
        table = {}
        for run in runs:
            values = tuple(run.parameters[k] for k in keys)
            assert table.setdefault(run.parameters["sample"], values) == values
        return table

    robustness_samples, sweep_samples = by_sample(robustness), by_sample(sweep)
    assert len(robustness_samples) == 100 and len(sweep_samples) == 20
    for sample, values in sweep_samples.items():
        assert robustness_samples[sample] == values
    # ... and the draws do vary from sample to sample.
    assert len({values[0] for values in robustness_samples.values()}) == 100
    assert {values[-1] for values in robustness_samples.values()} == {0, 1}


def test_expansion_is_deterministic_and_a_prefix_for_fewer_runs():
    campaign = load_campaign(SMOKE)
    first, second = expand_campaign(campaign), expand_campaign(load_campaign(SMOKE))
    assert [(r.run_id, r.scenario_yaml, r.parameters) for r in first] == \
           [(r.run_id, r.scenario_yaml, r.parameters) for r in second]
    fewer = expand_campaign(campaign, runs=2)
    assert len(fewer) == 8
    assert [(r.scenario_yaml, r.parameters) for r in fewer] == \
           [(r.scenario_yaml, r.parameters) for r in first[:8]]
    # Kinds and grid points of one sample share its perturbation.
    sample_zero = [r.parameters for r in first if r.parameters["sample"] == 0]
    assert len(sample_zero) == 4
    assert len({p["mass_scale"] for p in sample_zero}) == 1
    assert {(p["kind"], p["epsilon"], p["epsilon_s"]) for p in sample_zero} == {
        ("robust", 0.1, 0.1), ("classical", 0.1, 0.1),
        ("robust", 0.2, 0.2), ("classical", 0.2, 0.2)}
    # A different seed gives different draws.
    campaign.seed += 1
    assert expand_campaign(campaign)[0].parameters["mass_scale"] != \
        first[0].parameters["mass_scale"]


def test_resolved_campaign_round_trips_through_yaml():
    campaign = load_campaign(SMOKE)
    assert len(campaign.scenarios) == 1
    base = campaign.scenarios[0]
    assert len(base.trajectory.legs) == 1 and base.simulation.duration == 0.7
    assert base.controller.natural_frequency == 30.0  # the rest is paper.yaml's
    again = load_campaign(data=campaign.to_yaml())
    assert again == campaign
    assert [r.scenario_yaml for r in expand_campaign(again)] == \
           [r.scenario_yaml for r in expand_campaign(campaign)]


def test_campaign_built_in_python_uses_its_base_scenario():
    base = load_scenario(data="name: slow\ncontroller: {natural_frequency: 12.0}")
    runs = expand_campaign(Campaign(name="py", base_scenario=base, kinds=["pd"]))
    assert len(runs) == 1 and runs[0].parameters["base_scenario"] == "slow"
    scenario = load_scenario(data=runs[0].scenario_yaml)
    assert scenario.controller.natural_frequency == 12.0 and scenario.controller.kind == "pd"
    paper = load_scenario(data=expand_campaign(Campaign(name="py"))[0].scenario_yaml)
    paper.name = "paper"
    assert paper == load_scenario()
    with pytest.raises(CampaignError, match="need the YAML text"):
        expand_campaign(Campaign(base_scenario=base, base_scenario_file="paper.yaml"))


def test_random_draws_follow_their_distributions():
    random = RandomParameters(mass_scale=Distribution(uniform=[0.9, 1.1]),
                              epsilon=Distribution(choices=[0.05, 0.2]),
                              delay_samples=IntegerChoices(choices=[0, 1, 2]))
    draws = [draw_random_parameters(random, seed=5, sample=k) for k in range(3000)]
    mass = np.array([d["mass_scale"] for d in draws])
    assert mass.min() >= 0.9 and mass.max() <= 1.1
    assert mass.mean() == pytest.approx(1.0, abs=0.005)        # 3σ of the mean ≈ 0.0032
    assert np.std(mass) == pytest.approx(0.2 / math.sqrt(12), rel=0.05)
    epsilon = [d["epsilon"] for d in draws]
    assert set(epsilon) == {0.05, 0.2}
    assert epsilon.count(0.05) / len(epsilon) == pytest.approx(0.5, abs=0.05)
    delays = [d["delay_samples"] for d in draws]
    assert set(delays) == {0, 1, 2} and all(isinstance(d, int) for d in delays)
    # One parameter's stream does not depend on which other parameters are drawn.
    alone = RandomParameters(mass_scale=Distribution(uniform=[0.9, 1.1]))
    assert draw_random_parameters(alone, seed=5, sample=17)["mass_scale"] == mass[17]


# ----------------------------------------------------------------------------- bad files
@pytest.mark.parametrize("text, message", [
    ("name: x\nrunz: 3", r"\['runz'\] were unknown"),
    ("name: x\nrandom: {mass: {uniform: [0.9, 1.1]}}", r"\['mass'\] were unknown"),
    ("name: x\nrandom: {mass_scale: {uniform: [0.9, 1.1], low: 1}}", r"\['low'\] were unknown"),
    ("name: x\ngrid: {epsilon_bothh: [0.1]}", r"\['epsilon_bothh'\] were unknown"),
    ("name: x\nbase_scenario: {controler: {kind: pd}}", r"\['controler'\] were unknown"),
    ("name: x\nruns: 0", r"runs = 0 must be ≥ 1"),
    ("name: x\nseed: -1", r"seed = -1 must be a non-negative integer"),
    ("name: x\nkinds: [robust, fancy]", r"kinds: 'fancy' is not one of"),
    ("name: x\nrandom: {mass_scale: {uniform: [1.1, 0.9]}}",
     r"random\.mass_scale\.uniform = \[1\.1, 0\.9\] must be \[low, high\]"),
    ("name: x\nrandom: {mass_scale: {uniform: [0.9, 1.0, 1.1]}}",
     r"random\.mass_scale\.uniform = .* must be \[low, high\]"),
    ("name: x\nrandom: {mass_scale: {uniform: [0.9, 1.1], choices: [1.0]}}",
     r"random\.mass_scale: give exactly one of uniform"),
    ("name: x\nrandom: {delay_samples: {choices: []}}", r"random\.delay_samples\.choices is empty"),
    ("name: x\ngrid: {epsilon: []}", r"grid\.epsilon is empty"),
    ("name: x\ngrid: {epsilon: [0.1]}\nrandom: {epsilon: {choices: [0.1]}}",
     r"epsilon is both a grid axis and a random parameter"),
    ("name: x\ngrid: {epsilon_both: [0.1]}\nrandom: {epsilon_s: {choices: [0.1]}}",
     r"epsilon_both sets epsilon and epsilon_s; do not also give epsilon_s"),
    ("name: x\nbase_scenario_file: nowhere.yaml", r"scenario file 'nowhere\.yaml' not found"),
    ("name: x\nbase_scenario_file: paper.yaml\nscenario_files: [paper.yaml]",
     r"give base_scenario_file or scenario_files, not both"),
    ("name: x\nscenarios: [{name: a}]\nbase_scenario: {name: b}",
     r"scenarios \(inline\) are used as given"),
    ("name: x\nscenarios: [{name: a}, {name: a}]", r"base scenarios need distinct names"),
    ("name: x\ngrid: {delay_samples: [0.5]}", r"Expected a <class 'int'> value .*\(0\.5\)"),
])
def test_bad_campaigns_are_refused_naming_the_problem(text, message):
    with pytest.raises(CampaignError, match=message):
        load_campaign(data=text)


def test_bad_campaign_file_is_named_and_the_cli_exits_2(tmp_path, capsys):
    path = tmp_path / "typo.yaml"
    path.write_text("name: typo\nkindz: [robust]\n")
    with pytest.raises(CampaignError, match=r"typo\.yaml: .*\['kindz'\] were unknown"):
        load_campaign(path)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 2
    assert "invalid campaign" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(CampaignError, match="does not exist"):
        load_campaign(tmp_path / "missing.yaml")


@pytest.mark.parametrize("failure, reason", [
    ("stopped at t = 0.3512 s: torque demand 1.2e+03 N·m exceeds "
     "simulation.max_torque_Nm = 1e+03 N·m",
     "torque demand # N·m exceeds simulation.max_torque_Nm = # N·m"),
    ('stopped at t = 0.3461 s: Simulator stopped at time 0.34611490510129816 because System '
     'failed with message: "torque demand 1.3e+03 N·m exceeds simulation.max_torque_Nm = '
     '1e+03 N·m"', "torque demand # N·m exceeds simulation.max_torque_Nm = # N·m"),
    ("stopped at t = 1.1 s: point x = (3.9e+21, -1.4e+22) m is out of reach of arm 1: its "
     "distance 1.4e+22 m to A11 lies outside",
     "point x = (#, #) m is out of reach of arm #: its distance # m to A11 lies outside"),
    ("stopped at t = 0.35 s: Type 1 singularity (workspace boundary) at x = [0.01    0.2] m",
     "Type 1 singularity (workspace boundary) at x = [# #] m"),
    ("invalid scenario: controller.epsilon = 0.6 must be in (0, 0.5)",
     "invalid scenario: controller.epsilon = # must be in (#, #)"),
])
def test_failures_are_normalized_to_count_them_together(failure, reason):
    assert normalize_failure(failure) == reason


# ----------------------------------------------------------------------------- running
def _strip_timing(text: str) -> str:
    lines = text.splitlines()
    assert lines[0].endswith("," + TIMING_COLUMN)
    return "\n".join(line.rsplit(",", 1)[0] for line in lines)


@pytest.mark.slow
def test_twenty_run_campaign_gives_the_same_csv_for_one_and_two_workers(tmp_path):
    campaign = load_campaign(SMOKE)
    two = run_campaign(campaign, out_dir=tmp_path / "two", workers=2, progress=False)
    one = run_campaign(campaign, out_dir=tmp_path / "one", workers=1, progress=False)
    # Byte for byte, except the last column (wall_time_s, the only timing-dependent one).
    assert _strip_timing(two.read_text()) == _strip_timing(one.read_text())
    rows = read_campaign_rows(two)
    assert [row["run_id"] for row in rows] == [f"{i:04d}" for i in range(20)]
    assert list(rows[0])[-1] == TIMING_COLUMN
    assert all(row[TIMING_COLUMN] > 0 for row in rows)
    assert set(METRIC_COLUMNS) <= set(rows[0])
    robust = [row for row in rows if row["kind"] == "robust"]
    classical = [row for row in rows if row["kind"] == "classical"]
    # The paper's claim on this leg: the robust controller crosses despite the model
    # errors, with bounded torque; the classical one cannot be trusted at the crossing.
    assert len(robust) == 10 and all(row["success"] for row in robust)
    assert all(row["crossings"] == 1 and row["failure"] == "" for row in robust)
    assert max(row["peak_torque_Nm"] for row in robust) < 5.0
    assert min(row["peak_demanded_torque_Nm"] for row in classical) > 20.0
    assert all(row["failure"] for row in rows if not row["success"])  # each says why
    stopped = [row for row in classical if row["failure"].startswith("stopped at")]
    assert stopped, "expected classical runs to be stopped at the crossing"
    for row in stopped:
        assert not row["success"] and row["reason"]
        assert 0.25 < row["simulated_time_s"] < 0.45  # inside the crossing window
    # The summary counts what the table says.
    summary = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert summary["finished_runs"] == 20 and not summary["interrupted"]
    for group in summary["groups"]:
        members = [row for row in rows if row["kind"] == group["kind"]
                   and row["grid_point"] == group["grid_point"]]
        assert group["runs"] == len(members) == 5
        assert group["successes"] == sum(row["success"] for row in members)
        completed = [row["max_joint_error_rad"] for row in members if not row["failure"]]
        reported = group["max_joint_error_rad_completed"]["max"]
        if completed:
            assert reported == pytest.approx(max(completed))
        else:  # every run of the group stopped early: no completed-run statistic
            assert reported is None or math.isnan(reported)
        assert sum(r["runs"] for r in group["reasons"]) <= group["runs"] - group["successes"]


@pytest.mark.slow
def test_invalid_grid_value_is_a_row_with_its_failure(tmp_path):
    campaign = load_campaign(data="name: invalid_point\nkinds: [robust]\n"
                                  "grid: {epsilon_both: [0.1, 0.6]}\n" + FIRST_LEG_BASE)
    rows = read_campaign_rows(run_campaign(campaign, out_dir=tmp_path, progress=False))
    assert [row["epsilon_both"] for row in rows] == [0.1, 0.6]
    good, bad = rows
    assert good["success"] and good["failure"] == ""
    assert not bad["success"]
    assert bad["failure"].startswith("invalid scenario: controller.epsilon = 0.6")
    assert bad["reason"].startswith("invalid scenario: controller.epsilon = #")
    assert math.isnan(bad["max_joint_error_rad"])


def test_run_that_raises_is_a_row_not_an_exception():
    run = CampaignRun(run_id="0007", scenario_yaml="controller: {kind: robust}\nbogus: 1\n",
                      parameters={"sample": 0, "kind": "robust"})
    row = run_campaign_row(run)
    assert row["run_id"] == "0007" and row["success"] is False
    assert "invalid scenario" in row["failure"] and "bogus" in row["failure"]


# Worker jobs for the tests below: module-level, so that spawned workers can import them.
def _fake_row(run: CampaignRun) -> dict:
    row = {"run_id": run.run_id, **run.parameters,
           **{column: 0.0 for column in METRIC_COLUMNS}}
    row.update(success=True, reason="", failure="", crossing_times_s="")
    row[TIMING_COLUMN] = 0.0
    return row


def die_on_run_one(run: CampaignRun) -> dict:
    if run.run_id == "0001":
        os._exit(3)  # as a segmentation fault inside Drake would
    time.sleep(0.2)
    return _fake_row(run)


def interrupt_parent_on_run_two(run: CampaignRun) -> dict:
    if run.run_id == "0002":
        os.kill(os.getppid(), signal.SIGINT)
        time.sleep(0.3)  # the parent lets the run in progress finish and keeps it
    return _fake_row(run)


TRIVIAL = "name: trivial\nruns: 6\nrandom: {mass_scale: {uniform: [0.9, 1.1]}}\n"


@pytest.mark.slow
def test_dead_worker_process_is_a_row_and_the_others_go_on(tmp_path):
    campaign = load_campaign(data=TRIVIAL)
    path = run_campaign(campaign, out_dir=tmp_path, workers=2, progress=False,
                        run_function=die_on_run_one)
    rows = read_campaign_rows(path)
    assert [row["run_id"] for row in rows] == [f"{i:04d}" for i in range(6)]
    dead = rows[1]
    assert not dead["success"] and "worker process died" in dead["failure"]
    assert all(row["success"] for i, row in enumerate(rows) if i != 1)


@pytest.mark.slow
def test_interrupted_campaign_keeps_its_finished_rows(tmp_path):
    campaign = load_campaign(data=TRIVIAL)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, out_dir=tmp_path, workers=1, progress=False,
                     run_function=interrupt_parent_on_run_two)
    with (tmp_path / "runs.csv").open(newline="") as stream:
        kept = [row["run_id"] for row in csv.DictReader(stream)]
    # No run starts after Ctrl+C; the one in progress finishes and is kept.
    assert kept == ["0000", "0001", "0002"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] and summary["finished_runs"] == len(kept)
    assert summary["planned_runs"] == 6
    assert "INTERRUPTED" in Path(tmp_path / "summary.txt").read_text()
