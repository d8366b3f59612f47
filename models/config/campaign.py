"""Campaign schema: many five-bar scenarios from one base, a grid and random perturbations.

Plain dataclasses read by ``pydrake.common.yaml.yaml_load_typed`` (unknown keys are
refused), and the deterministic expansion of a campaign into runs. Nothing here builds a
Drake system: :func:`expand_campaign` produces, for every run, a run id, the full scenario
as YAML text and the parameters of that run, which is all a worker process needs
(``diagrams.campaign`` runs them; nothing Drake pickles, DESIGN.md §7).

A campaign file (see ``models/scenarios/campaigns/``)::

    name: paper_robustness
    seed: 2017
    runs: 100                          # random samples (perturbation draws)
    base_scenario_file: paper.yaml     # default: the paper's scenario
    base_scenario:                     # optional overrides, on top of the file
      simulation: {duration: 0.7}
    kinds: [robust, classical, pd]     # every kind runs on the SAME samples
    grid:                              # cartesian product, every sample at every point
      epsilon_both: [0.05, 0.1]        # sets epsilon and epsilon_s together
    random:                            # one draw per sample and parameter
      inertia_scale_1: {uniform: [0.9, 1.1]}
      delay_samples: {choices: [0, 1]}

Run order (and run ids, ``0000``, ``0001``, ...): for each sample, for each base
scenario, for each grid point (first axis slowest), for each kind. The runs of one sample
are therefore contiguous, so an interrupted campaign keeps complete paired comparisons.

Reproducibility: the value of random parameter ``name`` for sample ``k`` is drawn from
``numpy.random.default_rng([seed, k, crc32(name)])``. It depends only on the seed, the
sample index, the parameter's name and its distribution: not on the number of runs
(``runs: 10`` gives the first 10 samples of ``runs: 100``), not on the other parameters,
not on workers or their order. Two campaigns with the same seed and the same ``random``
section see the same perturbations.

Parameters (names shared by ``grid`` and ``random``; scales multiply the controller's
model, not the simulated robot):

=============================== =================================================
``inertia_scale``               ``controller.model_scale.inertia`` (both joints)
``inertia_scale_1``, ``_2``     ``controller.model_scale.inertia[0]``, ``[1]``
``mass_scale``                  ``controller.model_scale.mass``
``friction_scale``              ``controller.model_scale.friction``
``link_mass_scale``             ``controller.model_scale.link_mass`` (links' m1, m2, I2)
``center_of_mass_scale``        ``controller.model_scale.center_of_mass`` (d1, d2)
``encoder_counts_per_revolution`` ``sensors.encoder_counts_per_revolution`` (integer)
``delay_samples``               ``sensors.delay_samples`` (integer, control periods)
``period``                      ``controller.period`` [s]
``epsilon``, ``epsilon_s``      ``controller.epsilon``, ``controller.epsilon_s``
``epsilon_both``                both of the above, tied
``natural_frequency``           ``controller.natural_frequency`` [rad/s]
``damping_ratio``               ``controller.damping_ratio``
=============================== =================================================

Values are not validated here beyond their types: a grid value that makes a scenario
invalid is a run whose row records the :class:`models.config.scenario.ScenarioError` (a
campaign is data; one bad point must not lose the others).
"""
# No ``from __future__ import annotations``: yaml_load_typed needs real annotations.

import copy
import math
import zlib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from models.config.scenario import (
    CONTROLLER_KINDS,
    SCENARIO_DIRECTORY,
    Scenario,
    ScenarioError,
    load_scenario,
)

CAMPAIGN_DIRECTORY = SCENARIO_DIRECTORY / "campaigns"


class CampaignError(ValueError):
    """A campaign file that cannot be expanded; raised before anything is simulated."""


# ----------------------------------------------------------------------------- schema
@dataclass
class Distribution:
    """A real parameter's distribution: exactly one of ``uniform: [low, high]`` or
    ``choices: [v1, v2, ...]`` (drawn with equal probability)."""

    uniform: list[float] | None = None
    choices: list[float] | None = None


@dataclass
class IntegerChoices:
    """An integer parameter's distribution: ``choices: [n1, n2, ...]``, equally likely."""

    choices: list[int] = field(default_factory=list)


@dataclass
class RandomParameters:
    """Distributions of the parameters drawn once per sample (absent = the base's value).
    The model scales multiply the controller's model (``controller.model_scale``)."""

    inertia_scale: Distribution | None = None
    inertia_scale_1: Distribution | None = None
    inertia_scale_2: Distribution | None = None
    mass_scale: Distribution | None = None
    friction_scale: Distribution | None = None
    link_mass_scale: Distribution | None = None
    center_of_mass_scale: Distribution | None = None
    encoder_counts_per_revolution: IntegerChoices | None = None
    delay_samples: IntegerChoices | None = None
    period: Distribution | None = None
    epsilon: Distribution | None = None
    epsilon_s: Distribution | None = None
    epsilon_both: Distribution | None = None
    natural_frequency: Distribution | None = None
    damping_ratio: Distribution | None = None


@dataclass
class GridAxes:
    """Lists of values; the campaign runs the cartesian product of the given axes, in this
    field order (first axis slowest)."""

    inertia_scale: list[float] | None = None
    inertia_scale_1: list[float] | None = None
    inertia_scale_2: list[float] | None = None
    mass_scale: list[float] | None = None
    friction_scale: list[float] | None = None
    link_mass_scale: list[float] | None = None
    center_of_mass_scale: list[float] | None = None
    encoder_counts_per_revolution: list[int] | None = None
    delay_samples: list[int] | None = None
    period: list[float] | None = None
    epsilon: list[float] | None = None
    epsilon_s: list[float] | None = None
    epsilon_both: list[float] | None = None
    natural_frequency: list[float] | None = None
    damping_ratio: list[float] | None = None


@dataclass
class Campaign:
    """A campaign: base scenario(s) × grid × random samples × controller kinds.

    Base scenario, one of:
      - ``base_scenario_file`` (default the paper's ``paper.yaml``) and/or
        ``base_scenario`` (a nested scenario whose keys override the file's);
      - ``scenario_files``: several files, each a base (``base_scenario`` overrides apply
        to each);
      - ``scenarios``: a list of inline scenarios (used as given).
    Relative file names are looked up next to the campaign file, then in
    ``models/scenarios``.

    ``seed``: non-negative integer. ``runs``: number of random samples (≥ 1; with no
    ``random`` section every sample is the same scenario). ``kinds``: controller kinds run
    on the same samples (empty: the base scenario's kind).
    """

    name: str = "campaign"
    seed: int = 0
    runs: int = 1
    base_scenario_file: str | None = None
    base_scenario: Scenario | None = None
    scenario_files: list[str] = field(default_factory=list)
    scenarios: list[Scenario] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    grid: GridAxes = field(default_factory=GridAxes)
    random: RandomParameters = field(default_factory=RandomParameters)

    def to_yaml(self) -> str:
        return yaml_dump_typed(self)


@dataclass
class CampaignRun:
    """One run of a campaign: what a worker needs (``scenario_yaml``) and the row's
    identity columns (``parameters``: sample, kind, base scenario, grid point, every
    tunable value of the scenario, and the campaign's axis values)."""

    run_id: str
    scenario_yaml: str
    parameters: dict


# ----------------------------------------------------------------------------- parameters
def _set_inertia_both(scenario, value):
    scenario.controller.model_scale.inertia = [float(value), float(value)]


def _set_inertia(index):
    def setter(scenario, value):
        inertia = list(scenario.controller.model_scale.inertia)
        inertia[index] = float(value)
        scenario.controller.model_scale.inertia = inertia
    return setter


def _set_attribute(path, convert):
    *parents, leaf = path.split(".")

    def setter(scenario, value):
        target = scenario
        for name in parents:
            target = getattr(target, name)
        setattr(target, leaf, convert(value))
    return setter


def _set_epsilon_both(scenario, value):
    scenario.controller.epsilon = float(value)
    scenario.controller.epsilon_s = float(value)


PARAMETER_SETTERS = {
    "inertia_scale": _set_inertia_both,
    "inertia_scale_1": _set_inertia(0),
    "inertia_scale_2": _set_inertia(1),
    "mass_scale": _set_attribute("controller.model_scale.mass", float),
    "friction_scale": _set_attribute("controller.model_scale.friction", float),
    "link_mass_scale": _set_attribute("controller.model_scale.link_mass", float),
    "center_of_mass_scale": _set_attribute("controller.model_scale.center_of_mass", float),
    "encoder_counts_per_revolution": _set_attribute("sensors.encoder_counts_per_revolution",
                                                    int),
    "delay_samples": _set_attribute("sensors.delay_samples", int),
    "period": _set_attribute("controller.period", float),
    "epsilon": _set_attribute("controller.epsilon", float),
    "epsilon_s": _set_attribute("controller.epsilon_s", float),
    "epsilon_both": _set_epsilon_both,
    "natural_frequency": _set_attribute("controller.natural_frequency", float),
    "damping_ratio": _set_attribute("controller.damping_ratio", float),
}
"""Campaign parameter name → function ``(scenario, value)`` that sets it in place."""

#: Parameters that set several scenario values (or one of several), in conflict with others.
_CONFLICTS = {
    "inertia_scale": ("inertia_scale_1", "inertia_scale_2"),
    "epsilon_both": ("epsilon", "epsilon_s"),
}


def scenario_parameter_values(scenario: Scenario) -> dict:
    """The tunable values of a scenario, by the campaign's parameter names (one column
    each in the campaign table; ``period`` in s, ``natural_frequency`` in rad/s)."""
    c, s = scenario.controller, scenario.sensors
    inertia = list(c.model_scale.inertia) + [math.nan, math.nan]
    return {
        "inertia_scale_1": float(inertia[0]),
        "inertia_scale_2": float(inertia[1]),
        "mass_scale": float(c.model_scale.mass),
        "friction_scale": float(c.model_scale.friction),
        "link_mass_scale": float(c.model_scale.link_mass),
        "center_of_mass_scale": float(c.model_scale.center_of_mass),
        "encoder_counts_per_revolution": int(s.encoder_counts_per_revolution),
        "delay_samples": int(s.delay_samples),
        "period": float(c.period),
        "epsilon": float(c.epsilon),
        "epsilon_s": float(c.epsilon_s),
        "natural_frequency": float(c.natural_frequency),
        "damping_ratio": float(c.damping_ratio),
    }


SCENARIO_VALUE_COLUMNS = tuple(scenario_parameter_values(Scenario()))
IDENTITY_COLUMNS = ("run_id", "sample", "kind", "base_scenario", "grid_point")


def apply_parameters(scenario: Scenario, parameters: dict) -> Scenario:
    """A copy of ``scenario`` with the named campaign parameters set (no validation)."""
    result = copy.deepcopy(scenario)
    for name, value in parameters.items():
        try:
            setter = PARAMETER_SETTERS[name]
        except KeyError:
            raise CampaignError(f"unknown campaign parameter {name!r}; known: "
                                f"{sorted(PARAMETER_SETTERS)}") from None
        setter(result, value)
    return result


def _given(section) -> dict:
    """The fields of a grid or random section that are set, in schema order."""
    return {f.name: getattr(section, f.name) for f in fields(section)
            if getattr(section, f.name) is not None}


def draw_random_parameters(random: RandomParameters, *, seed: int, sample: int) -> dict:
    """Sample ``sample``'s random parameter values, each from its own generator
    ``default_rng([seed, sample, crc32(name)])`` (see the module docstring)."""
    values = {}
    for name, distribution in _given(random).items():
        generator = np.random.default_rng([seed, sample, zlib.crc32(name.encode())])
        if isinstance(distribution, IntegerChoices):
            choices = distribution.choices
            values[name] = int(choices[int(generator.integers(len(choices)))])
        elif distribution.uniform is not None:
            low, high = distribution.uniform
            values[name] = float(low + (high - low) * generator.random())
        else:
            choices = distribution.choices
            values[name] = float(choices[int(generator.integers(len(choices)))])
    return values


def grid_points(grid: GridAxes) -> list[dict]:
    """The cartesian product of the grid's axes (first axis slowest); ``[{}]`` if none."""
    points = [{}]
    for name, values in _given(grid).items():
        points = [{**point, name: value} for point in points for value in values]
    return points


def format_value(value) -> str:
    """Shortest text that reads back to the same value (floats by ``repr``)."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def grid_point_label(point: dict, *, base_label: str | None = None) -> str:
    """``"epsilon_both=0.05, period=0.001"`` (prefixed by ``scenario=NAME`` when the
    campaign has several bases); empty for a campaign without grid."""
    items = ([f"scenario={base_label}"] if base_label is not None else []) + [
        f"{name}={format_value(value)}" for name, value in point.items()]
    return ", ".join(items)


# ----------------------------------------------------------------------------- validation
def validate_campaign(campaign: Campaign) -> None:
    """Check the campaign's own values (each message names the key, the value and the
    limit). Scenario values are checked per run, by the worker."""
    if not campaign.name or not campaign.name.strip():
        raise CampaignError("name must be a non-empty string")
    if isinstance(campaign.seed, bool) or not isinstance(campaign.seed, int) \
            or campaign.seed < 0:
        raise CampaignError(f"seed = {campaign.seed!r} must be a non-negative integer")
    if campaign.runs < 1:
        raise CampaignError(f"runs = {campaign.runs} must be ≥ 1 (random samples)")
    for kind in campaign.kinds:
        if kind not in CONTROLLER_KINDS:
            raise CampaignError(f"kinds: {kind!r} is not one of {CONTROLLER_KINDS}")
    if len(set(campaign.kinds)) != len(campaign.kinds):
        raise CampaignError(f"kinds = {campaign.kinds} lists a kind twice")
    file_or_overrides = (campaign.base_scenario_file is not None
                         or campaign.base_scenario is not None)
    if campaign.scenarios and (file_or_overrides or campaign.scenario_files):
        raise CampaignError("scenarios (inline) are used as given: do not combine them with "
                            "base_scenario_file, base_scenario or scenario_files")
    if campaign.base_scenario_file is not None and campaign.scenario_files:
        raise CampaignError("give base_scenario_file or scenario_files, not both "
                            "(base_scenario overrides apply to each of scenario_files)")
    grid, random = _given(campaign.grid), _given(campaign.random)
    for name, values in grid.items():
        if not values:
            raise CampaignError(f"grid.{name} is empty: give at least one value")
    for name in sorted(set(grid) & set(random)):
        raise CampaignError(f"{name} is both a grid axis and a random parameter")
    names = set(grid) | set(random)
    for combined, parts in _CONFLICTS.items():
        for part in parts:
            if combined in names and part in names:
                raise CampaignError(f"{combined} sets {' and '.join(parts)}; do not also "
                                    f"give {part}")
    for name, distribution in random.items():
        label = f"random.{name}"
        if isinstance(distribution, IntegerChoices):
            if not distribution.choices:
                raise CampaignError(f"{label}.choices is empty: give at least one value")
            continue
        if (distribution.uniform is None) == (distribution.choices is None):
            raise CampaignError(f"{label}: give exactly one of uniform: [low, high] and "
                                "choices: [values]")
        if distribution.uniform is not None:
            bounds = distribution.uniform
            if len(bounds) != 2 or not all(math.isfinite(b) for b in bounds) \
                    or bounds[0] > bounds[1]:
                raise CampaignError(f"{label}.uniform = {bounds} must be [low, high] with "
                                    "finite low ≤ high")
        elif not distribution.choices:
            raise CampaignError(f"{label}.choices is empty: give at least one value")


# ----------------------------------------------------------------------------- loading
def load_campaign(filename: str | Path | None = None, *, data: str | None = None,
                  directory: str | Path | None = None) -> Campaign:
    """Load and resolve a campaign from a YAML file or text.

    The result is normalized: its base scenarios are resolved into ``scenarios`` (files
    read, ``base_scenario`` overrides merged), so ``campaign.to_yaml()`` is
    self-contained and loads back to the same runs. ``directory`` is where relative
    scenario files are looked up first (default: the campaign file's folder; for
    ``data``, the current directory), then ``models/scenarios``.
    Raises :class:`CampaignError` naming the file and the problem.
    """
    if (filename is None) == (data is None):
        raise CampaignError("give exactly one of a campaign file name and data")
    source = str(filename) if filename is not None else "<text>"
    try:
        if filename is not None:
            if not Path(filename).is_file():
                raise CampaignError(f"campaign file {source} does not exist")
            data = Path(filename).read_text()
            if directory is None:
                directory = Path(filename).resolve().parent
        campaign = yaml_load_typed(schema=Campaign, data=data)
        validate_campaign(campaign)
        bases = _resolve_bases(campaign, data, Path(directory or Path.cwd()))
    except CampaignError as error:
        raise CampaignError(f"{source}: {error}") from None
    except (RuntimeError, ValueError, TypeError) as error:
        raise CampaignError(f"{source}: {error}") from None
    names = [base.name for base in bases]
    if len(set(names)) != len(names):
        raise CampaignError(f"{source}: base scenarios need distinct names, got {names}")
    return Campaign(name=campaign.name, seed=campaign.seed, runs=campaign.runs,
                    scenarios=bases, kinds=list(campaign.kinds), grid=campaign.grid,
                    random=campaign.random)


def resolve_scenario_file(name: str, *, directory: Path) -> Path:
    """``name`` if absolute, else next to the campaign, else in ``models/scenarios``."""
    path = Path(name)
    candidates = [path] if path.is_absolute() else [directory / path, SCENARIO_DIRECTORY / path]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise CampaignError(f"scenario file {name!r} not found (looked in "
                        f"{', '.join(str(c.parent) for c in candidates)})")


def _resolve_bases(campaign: Campaign, text: str, directory: Path) -> list[Scenario]:
    if campaign.scenarios:
        return [copy.deepcopy(s) for s in campaign.scenarios]
    files = campaign.scenario_files or [campaign.base_scenario_file or "paper.yaml"]
    bases = []
    for name in files:
        path = resolve_scenario_file(name, directory=directory)
        try:
            scenario = load_scenario(path)
        except ScenarioError as error:
            raise CampaignError(f"base scenario: {error}") from None
        if campaign.base_scenario is not None:
            # Merge only the keys the campaign gives onto the file's scenario.
            scenario = yaml_load_typed(schema=Scenario, data=text, child_name="base_scenario",
                                       defaults=scenario)
        bases.append(scenario)
    return bases


# ----------------------------------------------------------------------------- expansion
def campaign_base_scenarios(campaign: Campaign) -> list[Scenario]:
    """The base scenarios of a campaign: ``scenarios`` if given (a campaign returned by
    :func:`load_campaign` always has them); else, for a campaign built in Python,
    ``base_scenario`` as a full scenario, or the scenario files (relative names looked up
    in the current directory, then ``models/scenarios``); else the paper's."""
    if campaign.scenarios:
        return list(campaign.scenarios)
    if campaign.base_scenario is not None:
        if campaign.base_scenario_file is not None or campaign.scenario_files:
            raise CampaignError("base_scenario overrides on top of scenario files need the "
                                "YAML text: use load_campaign, or give a full base_scenario")
        return [campaign.base_scenario]
    files = campaign.scenario_files or [campaign.base_scenario_file or "paper.yaml"]
    bases = []
    for name in files:
        try:
            bases.append(load_scenario(resolve_scenario_file(name, directory=Path.cwd())))
        except ScenarioError as error:
            raise CampaignError(f"base scenario: {error}") from None
    return bases


def expand_campaign(campaign: Campaign, *, runs: int | None = None) -> list[CampaignRun]:
    """Every run of the campaign, in run-id order, deterministically from its seed.

    ``runs`` overrides the number of random samples (the first ``runs`` samples of the
    full campaign). The scenario of each run is the base with the grid point and the
    sample's random values applied (``controller.kind`` from ``kinds``) and
    ``name = "<campaign>-<run id>"``. Its validity is not checked here.
    """
    validate_campaign(campaign)
    samples = campaign.runs if runs is None else int(runs)
    if samples < 1:
        raise CampaignError(f"runs = {samples} must be ≥ 1")
    bases = campaign_base_scenarios(campaign)
    points = grid_points(campaign.grid)
    kinds = campaign.kinds or [None]
    axis_names = list(_given(campaign.grid)) + list(_given(campaign.random))
    extra_columns = [name for name in axis_names if name not in SCENARIO_VALUE_COLUMNS]
    total = samples * len(bases) * len(points) * len(kinds)
    width = max(4, len(str(total - 1)))
    expanded = []
    for sample in range(samples):
        drawn = draw_random_parameters(campaign.random, seed=campaign.seed, sample=sample)
        for base in bases:
            base_label = base.name if len(bases) > 1 else None
            for point in points:
                scenario = apply_parameters(base, {**point, **drawn})
                label = grid_point_label(point, base_label=base_label)
                for kind in kinds:
                    run_id = f"{len(expanded):0{width}d}"
                    run_scenario = copy.deepcopy(scenario)
                    if kind is not None:
                        run_scenario.controller.kind = kind
                    run_scenario.name = f"{campaign.name}-{run_id}"
                    values = {**point, **drawn}
                    parameters = {
                        "sample": sample, "kind": run_scenario.controller.kind,
                        "base_scenario": base.name, "grid_point": label,
                        **{name: values[name] for name in extra_columns},
                        **scenario_parameter_values(run_scenario),
                    }
                    expanded.append(CampaignRun(run_id=run_id,
                                                scenario_yaml=run_scenario.to_yaml(),
                                                parameters=parameters))
    return expanded
