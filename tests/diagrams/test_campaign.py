"""Campaigns: deterministic expansion from the seed, parameters as scenario key paths, the
same rows for any backend and number of workers (local pool, Dask), failing runs
(invalid scenario, blow-up, dead worker) kept as rows, and the campaign's own
reliability: Ctrl+C, SIGTERM, budgets, refused outputs and files."""

import csv
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import matplotlib
import numpy as np
import psutil
import pytest
from distributed import Client

from diagrams.campaign import (
    METRIC_COLUMNS,
    TIMING_COLUMN,
    load_campaign,
    main,
    normalize_failure,
    read_campaign,
    read_campaign_rows,
    run_campaign,
    run_campaign_row,
)
from diagrams.campaign_worker import PLANS
from diagrams.mechanisms import load_scenario_file
from models.config.campaign import (
    CAMPAIGN_DIRECTORY,
    MAX_RUNS,
    Campaign,
    CampaignError,
    CampaignRun,
    Distribution,
    draw_random_parameters,
    expand_campaign,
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

#: Shipped campaign → (samples, grid points, kinds, mechanism).
SHIPPED_EXPECTED = {
    "smoke": (5, 2, ["robust", "classical"], "five_bar"),
    "paper_robustness": (100, 1, ["robust", "classical", "pd"], "five_bar"),
    "epsilon_sweep": (20, 14, ["robust"], "five_bar"),
    "controller_comparison": (100, 1, ["robust", "tvlqr", "pd", "classical"], "five_bar"),
    "lpjts_robustness": (30, 1, ["robust", "classical", "robust_tracking"],
                         "slotted_five_bar"),
    "calibration_robustness": (100, 1, ["robust"], "five_bar"),
    "crossing_validation": (30, 8, ["robust"], "five_bar"),  # 2 bases × 2 ε × 2 ω
    "crossing_replan": (30, 8, ["robust"], "five_bar"),  # the same runs, reaction: replan
    "calibration_validation": (30, 8, ["robust"], "five_bar"),
    "second_crossing_robustness": (100, 1, ["robust", "robust_tracking"], "five_bar"),
    "second_crossing_epsilon_sweep": (20, 14, ["robust"], "five_bar"),
    "lpjts_epsilon_sweep": (20, 9, ["robust"], "slotted_five_bar"),
}


# ----------------------------------------------------------------------------- expansion
def test_every_shipped_campaign_is_documented_here():
    assert {path.stem for path in SHIPPED} == set(SHIPPED_EXPECTED)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_campaigns_load_and_expand_as_documented(path):
    campaign = load_campaign(path)
    expanded = expand_campaign(campaign)
    samples, points, expected_kinds, mechanism = SHIPPED_EXPECTED[path.stem]
    assert campaign.runs == samples and campaign.kinds == expected_kinds
    assert len(expanded) == samples * points * max(1, len(expected_kinds))
    assert [run.run_id for run in expanded] == [f"{i:04d}" for i in range(len(expanded))]
    nominal = load_scenario().robot
    for run in expanded:
        scenario = load_scenario_file(text=run.scenario_yaml)
        assert scenario.mechanism == mechanism
        if run.parameters["sample"] == 0:
            scenario.validate()  # valid at every grid point and kind (planning: ~50 ms)
        assert scenario.controller.kind == run.parameters["kind"]
        assert scenario.name == f"{campaign.name}-{run.run_id}"
        scale = scenario.controller.model_scale
        if path.stem in ("calibration_robustness", "calibration_validation"):
            robot = scenario.robot
            actual = [*robot.base_joints[0], *robot.base_joints[1], *robot.proximal_lengths,
                      *robot.distal_lengths]
            paper = [*nominal.base_joints[0], *nominal.base_joints[1],
                     *nominal.proximal_lengths, *nominal.distal_lengths]
            errors = [a - b for a, b in zip(actual, paper, strict=True)]
            assert max(abs(e) for e in errors) <= 2e-4 + 1e-12 and any(errors)
            assert max(abs(o) for o in scenario.sensors.encoder_offsets) <= math.radians(0.05)
            assert scenario.controller.model_robot == nominal  # the controller's geometry
            declared = scenario.controller.uncertainty  # the bounds drawn within, told
            assert (declared.geometry, declared.encoder_offset) == (2e-4, 0.000872665)
            if path.stem == "calibration_robustness":
                continue
        assert all(0.9 <= s <= 1.1 for s in (*scale.inertia, scale.mass))
        assert 0.8 <= scale.friction <= 1.2
        assert scenario.sensors.encoder_counts_per_revolution == 2**17
        assert scenario.sensors.delay_samples in (0, 1)
        if mechanism == "slotted_five_bar":
            assert 0.8 <= scale.slot_inertia <= 1.2 and 0.8 <= scale.slider_mass <= 1.2
            assert scenario.sensors.slot_counts_per_revolution in (4096, 16384, 65536)
            assert run.parameters["slot_counts_per_revolution"] == \
                scenario.sensors.slot_counts_per_revolution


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


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_resolved_campaign_round_trips_through_yaml(path):
    campaign = load_campaign(path)
    two_bases = ("crossing_validation", "crossing_replan",  # paper, torque-limited
                 "calibration_validation")
    assert len(campaign.scenarios) == (2 if path.stem in two_bases else 1)
    again = load_campaign(data=campaign.to_yaml())
    assert again == campaign
    assert [r.scenario_yaml for r in expand_campaign(again, runs=2)] == \
           [r.scenario_yaml for r in expand_campaign(campaign, runs=2)]


def test_smoke_base_is_paper_yaml_with_the_overrides_merged():
    base = load_campaign(SMOKE).scenarios[0]
    assert len(base.trajectory.legs) == 1 and base.simulation.duration == 0.7
    expected = load_scenario()
    expected.trajectory.legs = expected.trajectory.legs[:1]
    expected.simulation.duration = 0.7
    assert base == expected  # everything else is paper.yaml's


def test_campaign_built_in_python_uses_its_base_scenario():
    base = load_scenario(data="name: slow\ncontroller: {natural_frequency: 12.0}")
    runs = expand_campaign(Campaign(name="py", scenarios=[base], kinds=["pd"]))
    assert len(runs) == 1 and runs[0].parameters["base_scenario"] == "slow"
    scenario = load_scenario(data=runs[0].scenario_yaml)
    assert scenario.controller.natural_frequency == 12.0 and scenario.controller.kind == "pd"
    with pytest.raises(CampaignError, match="no base scenario"):
        expand_campaign(Campaign(name="py"))


def test_a_campaign_without_base_file_runs_the_paper_scenario():
    (run,) = expand_campaign(load_campaign(data="name: py"))
    paper = load_scenario_file(text=run.scenario_yaml)
    paper.name = "paper"
    assert paper == load_scenario()


def _set_item(path):
    def edit(scenario, value):
        *parents, leaf = path
        target = scenario
        for step in parents:
            target = getattr(target, step) if isinstance(step, str) else target[step]
        if isinstance(leaf, str):
            setattr(target, leaf, value)
        else:
            target[leaf] = value
    return edit


@pytest.mark.parametrize("key, value, paths, column", [
    ("robot.base_joints[0][0]", -0.0591, [("robot", "base_joints", 0, 0)], None),
    ("robot.proximal_lengths[1]", 0.0902, [("robot", "proximal_lengths", 1)], None),
    ("robot.end_effector_mass", 0.55, [("robot", "end_effector_mass")], None),
    ("robot.coulomb_friction[0]", 0.3, [("robot", "coulomb_friction", 0)], None),
    ("trajectory.legs[0].crossing.velocity[1]", -0.38,
     [("trajectory", "legs", 0, "crossing", "velocity", 1)], None),
    ("trajectory.legs[1].crossing.time", 0.44, [("trajectory", "legs", 1, "crossing", "time")],
     None),
    ("controller.epsilon", 0.15, [("controller", "epsilon")], "epsilon"),
    ("epsilon_both", 0.15, [("controller", "epsilon"), ("controller", "epsilon_s")],
     "epsilon_s"),
    ("inertia_scale", 1.05, [("controller", "model_scale", "inertia", 0),
                             ("controller", "model_scale", "inertia", 1)], "inertia_scale_2"),
    ("mass_scale", 0.95, [("controller", "model_scale", "mass")], "mass_scale"),
    ("sensors.delay_samples", 2, [("sensors", "delay_samples")], "delay_samples"),
    ("sensors.encoder_offsets[1]", 1e-3, [("sensors", "encoder_offsets", 1)], None),
])
def test_a_grid_key_sets_what_editing_the_scenario_by_hand_sets(key, value, paths, column):
    """Oracle: the same scenario edited in Python, attribute by attribute."""
    (run,) = expand_campaign(load_campaign(data=f"name: k\ngrid:\n  {key}: [{value}]\n"))
    expected = load_scenario()
    for path in paths:
        _set_item(path)(expected, value)
    expected.name = "k-0000"
    assert load_scenario_file(text=run.scenario_yaml) == expected
    assert run.parameters[column or key] == value
    assert run.parameters["grid_point"] == f"{key}={value!r}"


def test_slotted_campaign_keys_are_its_schema():
    campaign = load_campaign(data=(
        "name: s\nbase_scenario_file: lpjts_arch.yaml\nbase_scenario:\n"
        "  controller: {epsilon_p: 0.004}\ngrid:\n  robot.five_bar.proximal_lengths[0]: "
        "[0.0901]\n  slot_inertia_scale: [1.1]\n"))
    (run,) = expand_campaign(campaign)
    scenario = load_scenario_file(text=run.scenario_yaml)
    assert scenario.mechanism == "slotted_five_bar"
    assert scenario.controller.epsilon_p == 0.004  # merged onto lpjts_arch.yaml
    assert scenario.controller.epsilon_s == 0.005 and scenario.trajectory.duration == 0.6
    assert scenario.robot.five_bar.proximal_lengths == [0.0901, 0.09]
    assert scenario.controller.model_scale.slot_inertia == 1.1
    assert run.parameters["slot_inertia_scale"] == 1.1 and "epsilon" not in run.parameters
    assert run.parameters["epsilon_p"] == 0.004


def test_random_draws_follow_their_distributions():
    random = {"mass_scale": Distribution(uniform=[0.9, 1.1]),
              "epsilon": Distribution(choices=[0.05, 0.2]),
              "delay_samples": Distribution(choices=[0, 1, 2]),
              "robot.end_effector_mass": Distribution(normal=[0.537, 0.02]),
              "sensors.delay_samples": Distribution(uniform=[0, 3])}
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
    normal = np.array([d["robot.end_effector_mass"] for d in draws])
    assert normal.mean() == pytest.approx(0.537, abs=0.0012)   # 3σ of the mean ≈ 0.0011
    assert np.std(normal) == pytest.approx(0.02, rel=0.05)
    integers = [d["sensors.delay_samples"] for d in draws]
    assert set(integers) == {0, 1, 2, 3} and all(isinstance(d, int) for d in integers)
    # One parameter's stream does not depend on which other parameters are drawn.
    alone = {"mass_scale": Distribution(uniform=[0.9, 1.1])}
    assert draw_random_parameters(alone, seed=5, sample=17)["mass_scale"] == mass[17]


def test_the_draws_of_the_shipped_names_are_those_of_crc32_of_the_name():
    """The generator of a parameter is ``default_rng([seed, sample, crc32(name)])``:
    recomputed here from the documented formula (the shipped files' runs.csv depend on
    it staying so)."""
    campaign = load_campaign(CAMPAIGN_DIRECTORY / "paper_robustness.yaml")
    runs = expand_campaign(campaign, runs=3)
    for run in runs[::3]:
        k = run.parameters["sample"]
        rng = np.random.default_rng([2017, k, zlib.crc32(b"mass_scale")])
        assert run.parameters["mass_scale"] == 0.9 + (1.1 - 0.9) * rng.random()
        rng = np.random.default_rng([2017, k, zlib.crc32(b"delay_samples")])
        assert run.parameters["delay_samples"] == [0, 1][int(rng.integers(2))]


# ----------------------------------------------------------------------------- bad files
@pytest.mark.parametrize("text, message", [
    ("name: x\nrunz: 3", r"unknown key runz"),
    ("name: x\nrandom: {mass: {uniform: [0.9, 1.1]}}", r"random\.mass: unknown key 'mass'"),
    ("name: x\nrandom: {mass_scale: {uniform: [0.9, 1.1], low: 1}}",
     r"unknown key random\.mass_scale\.low"),
    ("name: x\ngrid: {epsilon_bothh: [0.1]}", r"grid\.epsilon_bothh: unknown key"),
    ("name: x\nbase_scenario: {controler: {kind: pd}}", r"unknown key base_scenario\.controler"),
    ("name: x\nbase_scenario: {controller: {epsilon: fast}}",
     r"base_scenario\.controller\.epsilon = 'fast' must be a number"),
    ("name: x\nruns: 0", r"runs = 0 must be an integer ≥ 1"),
    ("name: x\nruns: 2.5", r"runs = 2\.5 must be an integer"),
    ("name: x\nseed: -1", r"seed = -1 must be a non-negative integer"),
    ("name: x\nkinds: [robust, fancy]", r"kinds: 'fancy' is not one of"),
    ("name: x\nbase_scenario_file: lpjts_arch.yaml\nkinds: [pd]",
     r"kinds: 'pd' is not one of \('robust', 'classical', 'robust_tracking'\) \(the "
     r"controller kinds of slotted_five_bar"),
    ("name: x\nbase_scenario_file: lpjts_arch.yaml\ngrid: {epsilon: [0.1]}",
     r"grid\.epsilon \(alias of controller\.epsilon\): unknown key 'epsilon'"),
    ("name: x\nrandom: {mass_scale: {uniform: [1.1, 0.9]}}",
     r"random\.mass_scale\.uniform = \[1\.1, 0\.9\] must be \[low, high\]"),
    ("name: x\nrandom: {mass_scale: {uniform: [0.9, 1.0, 1.1]}}",
     r"random\.mass_scale\.uniform = .* must be \[low, high\]"),
    ("name: x\nrandom: {mass_scale: {uniform: [0.9, 1.1], choices: [1.0]}}",
     r"random\.mass_scale: give exactly one of uniform"),
    ("name: x\nrandom: {mass_scale: {normal: [1.0, -0.1]}}", r"std must be ≥ 0"),
    ("name: x\nrandom: {delay_samples: {normal: [1.0, 0.1]}}",
     r"random\.delay_samples\.normal: the key is an integer"),
    ("name: x\nrandom: {delay_samples: {choices: []}}", r"random\.delay_samples\.choices is empty"),
    ("name: x\nrandom: {delay_samples: {choices: [1, 1.5]}}",
     r"random\.delay_samples\.choices\[1\] = 1\.5 must be an integer"),
    ("name: x\ngrid: {epsilon: []}", r"grid\.epsilon is empty"),
    ("name: x\ngrid: {epsilon: [0.1]}\nrandom: {epsilon: {choices: [0.1]}}",
     r"epsilon is both a grid axis and a random parameter"),
    ("name: x\ngrid: {epsilon_both: [0.1]}\nrandom: {epsilon_s: {choices: [0.1]}}",
     r"grid\.epsilon_both and random\.epsilon_s both set controller\.epsilon_s"),
    ("name: x\ngrid: {epsilon: [0.1], controller.epsilon: [0.2]}",
     r"grid\.epsilon and grid\.controller\.epsilon both set controller\.epsilon"),
    ("name: x\ngrid: {delay_samples: [0.5]}",
     r"grid\.delay_samples\[0\] = 0\.5 must be an integer"),
    ("name: x\ngrid: {epsilon: [fast]}", r"grid\.epsilon\[0\] = 'fast' must be a number"),
    ("name: x\ngrid:\n  robot.proximal_lengths[2]: [0.1]",
     r"robot\.proximal_lengths\[2\]: index 2 out of range"),
    ("name: x\ngrid:\n  robot.proximal_lengths: [0.1]",
     r"robot\.proximal_lengths is a list of 2, not a number"),
    ("name: x\ngrid:\n  robot.base_joint[0][0]: [0.1]", r"unknown key 'base_joint'"),
    ("name: x\ngrid:\n  controller.kind: [1]", r"controller\.kind is the value 'robust', not a"),
    ("name: x\ngrid:\n  robot..mass: [1]", r"'robot\.\.mass' is not a key path"),
    ("name: x\nbase_scenario_file: nowhere.yaml", r"scenario file 'nowhere\.yaml' not found"),
    ("name: x\nbase_scenario_file: paper.yaml\nscenario_files: [paper.yaml]",
     r"give base_scenario_file or scenario_files, not both"),
    ("name: x\nscenarios: [{name: a}]\nbase_scenario: {name: b}",
     r"scenarios \(inline\) are used as given"),
    ("name: x\nscenarios: [{name: a}, {name: a}]", r"base scenarios need distinct names"),
    ("name: x\nbase_scenario_file: lpjts_arch.yaml\nbase_scenario: {mechanism: five_bar}",
     r"base_scenario\.mechanism = 'five_bar' differs"),
    ("name: a/b", r"name = 'a/b' must not contain '/'"),
    ("name: ..", r"name = '\.\.' must not contain"),
    ("name: ../../etc", r"name = '\.\./\.\./etc' must not contain"),
    ('name: "tab\\there"', r"must not contain .* control characters"),
    ("name: ''", r"name = '' must be a non-empty string"),
    ("", r"the campaign is empty"),
    ("name: x\nname: y", r"duplicate key 'name'"),
    ("name: !!python/object/apply:os.system [echo]", r"tags \(such as !!python/\.\.\.\) are not"),
    ("name: [x", r"invalid YAML"),
])
def test_bad_campaigns_are_refused_naming_the_problem(text, message):
    with pytest.raises(CampaignError, match=message):
        load_campaign(data=text)


def test_bad_campaign_file_is_named_and_the_cli_exits_2(tmp_path, capsys):
    path = tmp_path / "typo.yaml"
    path.write_text("name: typo\nkindz: [robust]\n")
    with pytest.raises(CampaignError, match=r"typo\.yaml: unknown key kindz"):
        load_campaign(path)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 2
    assert "invalid campaign" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(CampaignError, match="does not exist"):
        load_campaign(tmp_path / "missing.yaml")


@pytest.mark.parametrize("content, message", [
    ("name: broken\nruns: [1\n", "invalid YAML"),
    ("name: a\nname: b\n", "duplicate key 'name'"),
    ("name: !!python/object/apply:os.system [echo hi]\n", "tags (such as !!python/...)"),
    ("", "the campaign is empty"),
    (None, "is a directory"),
    ("name: big\nruns: 100000000\n",
     f"runs = 100000000 gives 100000000 runs (100000000 samples × 1 base(s) × 1 grid point(s) "
     f"× 1 kind(s)), over the limit of {MAX_RUNS} runs (raise it with --max-runs)"),
    ("name: ../escape\n", "name = '../escape' must not contain '/'"),
    ("name: x\ngrid:\n  robot.proximal_lengths[7]: [0.1]\n", "index 7 out of range"),
], ids=["yaml", "duplicate", "python-tag", "empty", "directory", "budget", "name", "key"])
def test_cli_refuses_bad_files_with_one_line_and_status_2(tmp_path, content, message):
    """Through the real command line (a subprocess): status 2, one line on stderr naming
    the problem, no traceback, nothing written."""
    path = tmp_path / "campaign.yaml"
    if content is None:
        path.mkdir()
    else:
        path.write_text(content)
    result = subprocess.run([sys.executable, "-m", "diagrams.campaign", str(path), "--out",
                             str(tmp_path / "out")], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, message", [
    (["--max-runs", "19"], "gives 20 runs"),
    (["--runs", "0"], "runs = 0 must be an integer ≥ 1"),
    (["--runs", "10000000"], "over the limit of 100000 runs"),
    (["--workers", "0"], "--workers = 0 must be ≥ 1"),
    (["--workers", "two"], "invalid int value"),
    (["--scheduler", "udp:x"], "--scheduler 'udp:x' must be local"),
    (["--scheduler", "local:zero"], "N of local:N must be an integer"),
])
def test_cli_refuses_bad_options_with_status_2(tmp_path, capsys, argv, message):
    try:
        status = main([str(SMOKE), "--out", str(tmp_path / "out"), "--quiet", *argv])
    except SystemExit as exit_:  # argparse's own errors
        status = exit_.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "out" / "runs.csv").exists()


@pytest.mark.slow
def test_rerun_into_a_finished_output_is_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("run_id\n0000\n")
    assert main([str(SMOKE), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "already holds a campaign's runs.csv" in err and "--overwrite" in err
    assert (out / "runs.csv").read_text() == "run_id\n0000\n"
    campaign = load_campaign(data=TRIVIAL)
    with pytest.raises(CampaignError, match="already holds"):
        run_campaign(campaign, out_dir=out, progress=False, run_function=_fake_row)
    run_campaign(campaign, out_dir=out, progress=False, run_function=_fake_row,
                 overwrite=True, figures=False)
    assert len(read_campaign_rows(out / "runs.csv")) == 6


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
    ("stopped at t = 0.88 s: Type 1 singularity (workspace boundary) at x = [-0.0053  0.17 ] m",
     "Type 1 singularity (workspace boundary) at x = [# #] m"),  # NumPy's padding dropped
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


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def dask_scheduler(tmp_path):
    """A Dask scheduler and two single-threaded workers started from the shell, as on a
    cluster (``dask scheduler``, ``dask worker tcp://…``), on 127.0.0.1 only."""
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = (tmp_path / "dask.log").open("w")
    processes = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port",
                                   str(port), "--no-dashboard"], stdout=log, stderr=log)]
    try:
        for _ in range(2):
            processes.append(subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--host",
                 "127.0.0.1", "--no-dashboard"], stdout=log, stderr=log))
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(2, timeout=60)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield address
    finally:
        for process in processes[::-1]:
            process.terminate()
        for process in processes:
            process.wait(timeout=30)
        log.close()


@pytest.mark.slow
def test_twenty_run_campaign_gives_the_same_rows_for_every_backend_and_worker_count(
        tmp_path, dask_scheduler):
    """Local pool with 1 and 2 workers, and a Dask cluster of two workers started from the
    shell reached through the CLI's --scheduler: byte for byte the same runs.csv except
    the last column (wall_time_s, the only timing-dependent one)."""
    campaign = load_campaign(SMOKE)
    backend_before = matplotlib.get_backend()
    two = run_campaign(campaign, out_dir=tmp_path / "two", workers=2, progress=False)
    one = run_campaign(campaign, out_dir=tmp_path / "one", workers=1, progress=False)
    assert main([str(SMOKE), "--out", str(tmp_path / "dask"), "--scheduler", dask_scheduler,
                 "--quiet"]) == 0
    dask = tmp_path / "dask" / "runs.csv"
    assert _strip_timing(two.read_text()) == _strip_timing(one.read_text())
    assert _strip_timing(dask.read_text()) == _strip_timing(one.read_text())
    summary = json.loads((tmp_path / "dask" / "summary.json").read_text())
    assert summary["backend"] == "dask" and summary["workers"] == 2
    assert json.loads((tmp_path / "one" / "summary.json").read_text())["workers"] == 1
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
    assert 0.0 < summary["share_outside_advance"] < 1.0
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
    # One call loads the table as a DataFrame; crossing times are a list column.
    frame = read_campaign(tmp_path / "two")
    assert list(frame.columns) == list(rows[0]) and len(frame) == 20
    assert frame["success"].dtype == bool and frame["run_id"].tolist() == \
        [row["run_id"] for row in rows]
    for times, row in zip(frame["crossing_times_s"], rows, strict=True):
        assert times == [float(t) for t in row["crossing_times_s"].split()]
    assert all(len(times) == 1 for times in frame.loc[frame["kind"] == "robust",
                                                       "crossing_times_s"])
    # Figures, without touching pyplot's backend.
    for name in ("success_rate.png", "distributions.png", "grid.png"):
        assert (tmp_path / "two" / name).read_bytes()[:4] == b"\x89PNG"
    assert matplotlib.get_backend() == backend_before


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


def _without(row: dict, *keys) -> dict:
    return {k: v for k, v in row.items() if k not in keys}


@pytest.mark.slow
def test_a_worker_plans_a_trajectory_once_and_the_rows_do_not_change():
    """The memo of plans (keyed on the robot and trajectory sections) is shared by the
    runs of one sample; rows with the memo equal rows planned from scratch."""
    runs = expand_campaign(load_campaign(SMOKE), runs=1)  # 4 runs: 2 ε × 2 kinds
    fresh = []
    for run in runs:
        PLANS.clear()
        fresh.append(run_campaign_row(run))
    PLANS.clear()
    memoized = [run_campaign_row(run) for run in runs]
    assert len(PLANS) == 1
    timing = (TIMING_COLUMN, "advance_wall_time_s")
    assert [_without(r, *timing) for r in memoized] == [_without(r, *timing) for r in fresh]
    plans = {}
    first, second = (load_scenario_file(text=run.scenario_yaml).validate(plans=plans)
                     for run in runs[:2])
    assert first.trajectory is second.trajectory and first.law is not second.law
    robot_changed = load_scenario_file(text=runs[0].scenario_yaml)
    robot_changed.robot.proximal_lengths = [0.0901, 0.09]
    assert robot_changed.validate(plans=plans).trajectory is not first.trajectory
    assert len(plans) == 2


@pytest.mark.slow
def test_a_slotted_campaign_run_is_a_row_like_the_five_bars():
    run = expand_campaign(load_campaign(CAMPAIGN_DIRECTORY / "lpjts_robustness.yaml"),
                          runs=1)[0]
    row = run_campaign_row(run)
    assert row["kind"] == "robust" and row["success"], row["failure"]
    assert row["crossings"] == row["planned_crossings"] == 1
    assert set(METRIC_COLUMNS) <= set(row)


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


#: The campaign process the test job interrupts (a Dask worker's parent is its nanny).
PARENT_PID = "SINGULARITY_CROSSING_TEST_CAMPAIGN_PID"


def interrupt_parent_on_run_two(run: CampaignRun) -> dict:
    if run.run_id == "0002":
        os.kill(int(os.environ.get(PARENT_PID) or os.getppid()), signal.SIGINT)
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
@pytest.mark.parametrize("scheduler", [None, "local:1"], ids=["local-pool", "dask-local"])
def test_interrupted_campaign_keeps_its_finished_rows(tmp_path, monkeypatch, scheduler):
    monkeypatch.setenv(PARENT_PID, str(os.getpid()))
    campaign = load_campaign(data=TRIVIAL)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, out_dir=tmp_path, workers=1, progress=False,
                     run_function=interrupt_parent_on_run_two, scheduler=scheduler)
    with (tmp_path / "runs.csv").open(newline="") as stream:
        kept = [row["run_id"] for row in csv.DictReader(stream)]
    # No run starts after Ctrl+C; the one in progress finishes and is kept.
    assert kept == ["0000", "0001", "0002"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] and summary["finished_runs"] == len(kept)
    assert summary["planned_runs"] == 6 and summary["stopped_by"] == "SIGINT"
    assert "INTERRUPTED" in Path(tmp_path / "summary.txt").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("scheduler", [None, "local:2"], ids=["local-pool", "dask-local"])
def test_sigterm_stops_the_workers_and_writes_the_sorted_rows(tmp_path, scheduler):
    """SIGTERM to ``python -m diagrams.campaign``: every process it started is gone
    (checked by process id), the rows it finished are in runs.csv, sorted, and the
    summary says it was terminated; exit status 143."""
    out = tmp_path / "out"
    command = [sys.executable, "-m", "diagrams.campaign",
               str(CAMPAIGN_DIRECTORY / "paper_robustness.yaml"), "--out", str(out),
               "--runs", "4", "--workers", "2", "--quiet"]
    if scheduler:
        command += ["--scheduler", scheduler]
    campaign = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    parent = psutil.Process(campaign.pid)
    deadline = time.monotonic() + 120
    descendants: dict[int, psutil.Process] = {}
    while time.monotonic() < deadline:
        descendants.update({p.pid: p for p in parent.children(recursive=True)})
        csv_path = out / "runs.csv"
        if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    else:
        campaign.kill()
        pytest.fail("no run finished in time")
    descendants.update({p.pid: p for p in parent.children(recursive=True)})
    workers = [p for p in descendants.values() if p.is_running()]
    assert len(workers) >= 2
    campaign.send_signal(signal.SIGTERM)
    try:
        _, err = campaign.communicate(timeout=60)
    finally:
        if campaign.poll() is None:
            campaign.kill()
            campaign.wait()
    assert campaign.returncode == 143, err
    gone, alive = psutil.wait_procs(list(descendants.values()), timeout=15)
    assert not alive, f"left running: {[(p.pid, p.name()) for p in alive]}"
    rows = read_campaign_rows(out / "runs.csv")
    ids = [row["run_id"] for row in rows]
    assert 1 <= len(rows) < 12 and ids == sorted(ids)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_by"] == "SIGTERM" and summary["finished_runs"] == len(rows)
    assert summary["planned_runs"] == 12
    assert "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("workers, runs", [(64, 3), (1, 4), (64, 40)])
def test_workers_are_capped_at_the_runs_and_the_cpus(tmp_path, workers, runs):
    campaign = load_campaign(data=f"name: cap\nruns: {runs}\n"
                                  "random: {mass_scale: {uniform: [0.9, 1.1]}}\n")
    run_campaign(campaign, out_dir=tmp_path, workers=workers, progress=False,
                 run_function=_fake_row, figures=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["workers"] == min(workers, runs, os.cpu_count())
    assert summary["finished_runs"] == runs


def test_progress_reports_runs_done_failures_and_time_left(tmp_path, capsys):
    campaign = load_campaign(data=TRIVIAL)
    with ThreadPoolExecutor(max_workers=2) as pool:
        run_campaign(campaign, out_dir=tmp_path, workers=2, executor=pool,
                     run_function=_fake_row, figures=False)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 6
    assert lines[-1].startswith("[6/6, 0 failed,") and "s left]" in lines[-1]
    run_campaign(campaign, out_dir=tmp_path / "quiet", progress=False, run_function=_fake_row,
                 figures=False)
    assert capsys.readouterr().err == ""


@pytest.mark.slow
@pytest.mark.parametrize("scheduler", [None, "local:2"], ids=["local-pool", "dask-local"])
def test_ctrl_c_in_a_terminal_lets_the_runs_in_progress_finish(tmp_path, scheduler):
    """Ctrl+C in a terminal signals the whole process group (the campaign and every
    worker it started): the workers must ignore it, the runs in progress finish as real
    rows (no cancelled or killed-worker rows), nothing new starts, exit status 130."""
    out = tmp_path / "out"
    command = [sys.executable, "-m", "diagrams.campaign",
               str(CAMPAIGN_DIRECTORY / "paper_robustness.yaml"), "--out", str(out),
               "--runs", "4", "--workers", "2", "--quiet"]
    if scheduler:
        command += ["--scheduler", scheduler]
    campaign = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
    csv_path = out / "runs.csv"
    deadline = time.monotonic() + 120
    while not (csv_path.exists() and len(csv_path.read_text().splitlines()) >= 2):
        if time.monotonic() > deadline:
            campaign.kill()
            pytest.fail("no run finished in time")
        time.sleep(0.05)
    seen = len(csv_path.read_text().splitlines()) - 1
    os.killpg(campaign.pid, signal.SIGINT)  # what the terminal does on Ctrl+C
    try:
        _, err = campaign.communicate(timeout=120)
    finally:
        if campaign.poll() is None:  # hung: do not leave it (or its group) behind
            os.killpg(campaign.pid, signal.SIGKILL)
            campaign.wait()
    assert campaign.returncode == 130, err
    rows = read_campaign_rows(csv_path)
    assert seen <= len(rows) < 12
    assert [row["run_id"] for row in rows] == [f"{i:04d}" for i in range(len(rows))]
    for row in rows:  # every kept row is a simulated run, not a casualty of the signal
        assert row["simulated_time_s"] > 0.2, row["failure"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_by"] == "SIGINT" and summary["finished_runs"] == len(rows)
