"""Campaign schema: many scenarios of any mechanism from one base, a grid and random draws.

A campaign file is read like every configuration file (:mod:`models.config.loading`:
strict YAML, typed conversion, messages naming the key path) and resolved into a
:class:`Campaign`: its base scenarios (of any registered mechanism), controller kinds, a
grid and random distributions over **scenario keys**. :func:`expand_campaign` turns it,
deterministically, into runs: a run id, the full scenario as YAML text and the run's
parameters, which is all a worker process needs (``diagrams.campaign`` runs them).
Nothing here builds a Drake system, and nothing here knows the mechanisms: the function
that turns a parsed scenario mapping into its mechanism's schema is passed in by the
caller (``diagrams.campaign.load_campaign`` passes the registry's
``diagrams.mechanisms.scenario_from_mapping``; ``models`` may not import ``diagrams``).

A campaign file (see ``models/scenarios/campaigns/``)::

    name: paper_robustness
    seed: 2017
    runs: 100                          # random samples (perturbation draws)
    base_scenario_file: paper.yaml     # any mechanism's scenario file
    base_scenario:                     # optional overrides, merged onto the file's
      simulation: {duration: 0.7}
    kinds: [robust, classical, pd]     # every kind runs on the SAME samples
    grid:                              # cartesian product, every sample at every point
      controller.epsilon: [0.05, 0.1]  # first axis slowest
    random:                            # one draw per sample and parameter
      robot.end_effector_mass: {normal: [0.537, 0.02]}
      robot.base_joints[0][0]: {uniform: [-0.0592, -0.0588]}
      sensors.delay_samples: {choices: [0, 1]}

Parameters are **key paths** of the base scenario: dotted section and key names, list
entries by index (``robot.proximal_lengths[1]``, ``trajectory.legs[0].crossing.velocity[1]``,
``robot.five_bar.base_joints[0][0]`` for the slotted five-bar). Each is checked at load
against every base scenario's schema: an unknown key, an index out of range, a key that is
not a number, a value of the wrong type (``0.5`` for an integer key) is refused, naming the
key. Distributions: ``uniform: [low, high]``, ``normal: [mean, std]``, ``choices: [v1,
...]`` (equally likely); for an integer key, choices must be integers and ``uniform``
draws integers in ``[low, high]``.

Short names (:data:`ALIASES`) stand for key paths and keep the shipped campaigns working:

=================================== ==================================================
``inertia_scale``                   ``controller.model_scale.inertia[0]`` and ``[1]``
``inertia_scale_1``, ``_2``         ``controller.model_scale.inertia[0]``, ``[1]``
``mass_scale``                      ``controller.model_scale.mass``
``friction_scale``                  ``controller.model_scale.friction``
``link_mass_scale``                 ``controller.model_scale.link_mass`` (links' m1, m2, I2)
``center_of_mass_scale``            ``controller.model_scale.center_of_mass`` (d1, d2)
``slot_inertia_scale``              ``controller.model_scale.slot_inertia`` (slotted)
``slider_mass_scale``               ``controller.model_scale.slider_mass`` (slotted)
``encoder_counts_per_revolution``   ``sensors.encoder_counts_per_revolution``
``slot_counts_per_revolution``      ``sensors.slot_counts_per_revolution`` (slotted)
``delay_samples``                   ``sensors.delay_samples`` (control periods)
``period``                          ``controller.period`` [s]
``epsilon``, ``epsilon_s``          ``controller.epsilon``, ``controller.epsilon_s``
``epsilon_p``                       ``controller.epsilon_p`` (slotted) [m]
``epsilon_both``                    ``controller.epsilon`` and ``controller.epsilon_s``
``epsilon_p_both``                  ``controller.epsilon_p`` and ``controller.epsilon_s`` (slotted)
``natural_frequency``               ``controller.natural_frequency`` [rad/s]
``damping_ratio``                   ``controller.damping_ratio``
=================================== ==================================================

Two parameters that set the same key are refused. The row of every run carries the values
of the single-key aliases its scenario has (:func:`scenario_parameter_values`), plus a
column per campaign parameter that is not one of them.

Run order (and run ids, ``0000``, ``0001``, ...): for each sample, for each base
scenario, for each grid point (first axis slowest), for each kind. The runs of one sample
are therefore contiguous, so an interrupted campaign keeps complete paired comparisons.

Reproducibility: the value of random parameter ``name`` (as written in the file) for
sample ``k`` is drawn from ``numpy.random.default_rng([seed, k, crc32(name)])``. It
depends only on the seed, the sample index, the parameter's name and its distribution:
not on the number of runs (``runs: 10`` gives the first 10 samples of ``runs: 100``), not
on the other parameters, not on workers or their order. Two campaigns with the same seed
and the same ``random`` section see the same perturbations.

Scenario values are not validated here beyond their types: a grid value that makes a
scenario invalid is a run whose row records the scenario's error (a campaign is data; one
bad point must not lose the others). The campaign's own values are: ``name`` (it names
the output folder: no ``/``, ``..`` or control characters), ``seed``, ``runs``, kinds
(each base mechanism's ``controller.KINDS``) and the total number of runs
(:data:`MAX_RUNS` unless the caller raises it).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
import types
import typing
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from models.config.loading import (
    ConfigError,
    parse_yaml_mapping,
    read_yaml_mapping,
    typed_from_data,
)
from models.config.scenario import SCENARIO_DIRECTORY

CAMPAIGN_DIRECTORY = SCENARIO_DIRECTORY / "campaigns"
#: The base scenario file of a campaign that names none.
DEFAULT_BASE_SCENARIO_FILE = "paper.yaml"
#: Default budget of runs per campaign (raise it with ``max_runs`` / ``--max-runs``).
MAX_RUNS = 100_000

#: ``(parsed scenario mapping, source=...) -> scenario`` of whichever mechanism it names.
ScenarioFromMapping = Callable[..., Any]


class CampaignError(ConfigError):
    """A campaign that cannot be expanded; raised before anything is simulated."""


# ----------------------------------------------------------------------------- schema
@dataclass
class Distribution:
    """A random parameter's distribution: exactly one of ``uniform: [low, high]``,
    ``normal: [mean, std]`` and ``choices: [v1, v2, ...]`` (equally likely). Bounds or
    choices that are Python ``int`` draw integers (an integer key's are converted)."""

    uniform: list[float] | None = None
    normal: list[float] | None = None
    choices: list[float] | None = None

    def given(self) -> dict:
        return {name: getattr(self, name) for name in ("uniform", "normal", "choices")
                if getattr(self, name) is not None}


@dataclass
class CampaignFile:
    """The keys of a campaign file besides ``base_scenario`` and ``scenarios`` (whose
    schema is their mechanism's, known once the base is read).

    Base scenario, one of:
      - ``base_scenario_file`` (default ``paper.yaml``, unless ``base_scenario`` names a
        mechanism and is then a full scenario) and/or ``base_scenario`` (keys merged
        onto the file's scenario);
      - ``scenario_files``: several files, each a base (``base_scenario`` applies to each);
      - ``scenarios``: a list of inline scenarios (used as given).
    Relative file names are looked up next to the campaign file, then in
    ``models/scenarios``.
    """

    name: str = "campaign"
    seed: int = 0
    runs: int = 1
    base_scenario_file: str | None = None
    scenario_files: list[str] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    grid: dict[str, list[float]] = field(default_factory=dict)
    random: dict[str, Distribution] = field(default_factory=dict)


@dataclass
class Campaign:
    """A resolved campaign: base ``scenarios`` (scenario objects of any registered
    mechanism) × ``grid`` × ``runs`` random samples × controller ``kinds`` (empty: the
    base's kind). ``grid`` maps a key path or alias to its values, ``random`` to its
    :class:`Distribution`, both in the file's order."""

    name: str = "campaign"
    seed: int = 0
    runs: int = 1
    scenarios: list = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    grid: dict[str, list] = field(default_factory=dict)
    random: dict[str, Distribution] = field(default_factory=dict)

    def to_yaml(self) -> str:
        """The campaign as a self-contained file (base scenarios inline), which
        :func:`load_campaign` reads back to an equal campaign."""
        content = {
            "name": self.name, "seed": self.seed, "runs": self.runs,
            "kinds": list(self.kinds),
            "grid": {name: list(values) for name, values in self.grid.items()},
            "random": {name: distribution.given()
                       for name, distribution in self.random.items()},
            "scenarios": [parse_yaml_mapping(s.to_yaml()) for s in self.scenarios],
        }
        return yaml.safe_dump(content, sort_keys=False, allow_unicode=True, width=100)


@dataclass
class CampaignRun:
    """One run of a campaign: what a worker needs (``scenario_yaml``) and the row's
    identity columns (``parameters``: sample, kind, base scenario, grid point, the values
    of the scenario's aliases, and the campaign's other parameters)."""

    run_id: str
    scenario_yaml: str
    parameters: dict


# ----------------------------------------------------------------------------- key paths
#: Short parameter names → the key paths they set. The single-key ones are also the
#: value columns of a run's row, in this order (those the scenario's schema has).
ALIASES: dict[str, tuple[str, ...]] = {
    "inertia_scale_1": ("controller.model_scale.inertia[0]",),
    "inertia_scale_2": ("controller.model_scale.inertia[1]",),
    "mass_scale": ("controller.model_scale.mass",),
    "friction_scale": ("controller.model_scale.friction",),
    "slot_inertia_scale": ("controller.model_scale.slot_inertia",),
    "slider_mass_scale": ("controller.model_scale.slider_mass",),
    "encoder_counts_per_revolution": ("sensors.encoder_counts_per_revolution",),
    "slot_counts_per_revolution": ("sensors.slot_counts_per_revolution",),
    "delay_samples": ("sensors.delay_samples",),
    "period": ("controller.period",),
    "epsilon": ("controller.epsilon",),
    "epsilon_p": ("controller.epsilon_p",),
    "epsilon_s": ("controller.epsilon_s",),
    "natural_frequency": ("controller.natural_frequency",),
    "damping_ratio": ("controller.damping_ratio",),
    "link_mass_scale": ("controller.model_scale.link_mass",),
    "center_of_mass_scale": ("controller.model_scale.center_of_mass",),
    "inertia_scale": ("controller.model_scale.inertia[0]",
                      "controller.model_scale.inertia[1]"),
    "epsilon_both": ("controller.epsilon", "controller.epsilon_s"),
    "epsilon_p_both": ("controller.epsilon_p", "controller.epsilon_s"),
}
#: Aliases of the robot-with-massive-links scales: a column only in the campaigns that
#: vary them (the five-bar schema always has the keys).
_OPTIONAL_COLUMNS = ("link_mass_scale", "center_of_mass_scale")
VALUE_COLUMN_ALIASES = tuple(name for name, paths in ALIASES.items()
                             if len(paths) == 1 and name not in _OPTIONAL_COLUMNS)
IDENTITY_COLUMNS = ("run_id", "sample", "kind", "base_scenario", "grid_point")

_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


@dataclass(frozen=True)
class KeyTarget:
    """A scalar key of a scenario: its path, parsed steps (names and list indices) and
    its type (``float`` or ``int``)."""

    path: str
    steps: tuple
    type: type


def parse_key_path(path: str) -> tuple:
    """``"robot.base_joints[0][1]"`` → ``("robot", "base_joints", 0, 1)``."""
    steps = []
    for part in path.split("."):
        match = _STEP.fullmatch(part)
        if not match:
            raise CampaignError(f"{path!r} is not a key path (dotted names, list entries "
                                "as [index], e.g. robot.proximal_lengths[1])")
        steps.append(match.group(1))
        steps.extend(int(index) for index in re.findall(r"\[(\d+)\]", match.group(2)))
    return tuple(steps)


@functools.cache
def _field_types(schema: type) -> dict:
    return typing.get_type_hints(schema)


def _non_null(annotation):
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(options) == 1:
            return options[0]
    return annotation


def resolve_key(scenario, path: str) -> KeyTarget:
    """The scalar key ``path`` of ``scenario`` (checked against its schema and its
    values: list lengths, sections that are null); :class:`CampaignError` otherwise."""
    steps = parse_key_path(path)
    value, annotation, where = scenario, type(scenario), ""
    for position, step in enumerate(steps):
        if isinstance(step, str):
            if not dataclasses.is_dataclass(value):
                raise CampaignError(f"{where or 'the scenario'} has no keys (it is "
                                    f"{_describe(value)}), so {path} does not exist")
            known = [f.name for f in dataclasses.fields(value) if f.init]
            if step not in known:
                raise CampaignError(f"unknown key {step!r} in {path} (known keys of "
                                    f"{where or 'the scenario'}: {', '.join(known)})")
            annotation = _non_null(_field_types(type(value))[step])
            value = getattr(value, step)
            where = f"{where}.{step}" if where else step
        else:
            if not isinstance(value, list):
                raise CampaignError(f"{where} is {_describe(value)}, not a list, so {path} "
                                    "does not exist")
            if step >= len(value):
                raise CampaignError(f"index {step} out of range ({where} has "
                                    f"{len(value)} entries in the base scenario)")
            annotation = _non_null(typing.get_args(annotation)[0])
            value = value[step]
            where = f"{where}[{step}]"
        if value is None and position < len(steps) - 1:
            raise CampaignError(f"{where} is null in the base scenario; set it in "
                                "base_scenario first")
    if annotation not in (float, int):
        hint = (f" (give list entries by index, e.g. {path}[0])"
                if isinstance(value, list) else "")
        raise CampaignError(f"{path} is {_describe(value)}, not a number: campaigns set "
                            f"numbers{hint}")
    return KeyTarget(path=path, steps=steps, type=annotation)


def _describe(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if dataclasses.is_dataclass(value):
        return "a section"
    return f"the value {value!r}"


def parameter_targets(name: str, scenario) -> tuple[KeyTarget, ...]:
    """The keys campaign parameter ``name`` (an alias or a key path) sets in
    ``scenario``."""
    paths = ALIASES.get(name, (name,))
    try:
        return tuple(resolve_key(scenario, path) for path in paths)
    except CampaignError as error:
        alias = f" (alias of {' and '.join(paths)})" if name in ALIASES else ""
        raise CampaignError(f"{name}{alias}: {error}") from None


def get_key(scenario, target: KeyTarget):
    value = scenario
    for step in target.steps:
        value = getattr(value, step) if isinstance(step, str) else value[step]
    return value


def set_key(scenario, target: KeyTarget, value) -> None:
    """Set ``target`` in ``scenario`` (in place) to ``value`` converted to its type."""
    *parents, leaf = target.steps
    container = scenario
    for step in parents:
        container = getattr(container, step) if isinstance(step, str) else container[step]
    value = convert_value(value, target.type, target.path)
    if isinstance(leaf, str):
        setattr(container, leaf, value)
    else:
        container[leaf] = value


def convert_value(value, kind: type, label: str):
    """``value`` as ``kind`` (``int``: only integral values; ``float``: any number)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise CampaignError(f"{label} = {value!r} must be a number")
    if kind is int:
        if isinstance(value, int | np.integer):
            return int(value)
        if not (math.isfinite(value) and float(value).is_integer()):
            raise CampaignError(f"{label} = {value!r} must be an integer (the key is an "
                                "integer)")
        return int(value)
    return float(value)


# ----------------------------------------------------------------------------- rows
def scenario_parameter_values(scenario) -> dict:
    """The values of the single-key aliases ``scenario`` has (one column each in the
    campaign table, in :data:`VALUE_COLUMN_ALIASES` order; ``period`` in s,
    ``natural_frequency`` in rad/s)."""
    values = {}
    for name in _value_aliases(type(scenario), scenario):
        target = resolve_key(scenario, ALIASES[name][0])
        values[name] = target.type(get_key(scenario, target))
    return values


def _value_aliases(schema, scenario) -> tuple[str, ...]:
    present = []
    for name in VALUE_COLUMN_ALIASES:
        try:
            resolve_key(scenario, ALIASES[name][0])
        except CampaignError:
            continue
        present.append(name)
    return tuple(present)


def apply_parameters(scenario, parameters: dict):
    """A copy of ``scenario`` with the named campaign parameters set (no validation of
    the scenario's values)."""
    result = copy.deepcopy(scenario)
    for name, value in parameters.items():
        for target in parameter_targets(name, result):
            set_key(result, target, value)
    return result


def draw_random_parameters(random: dict, *, seed: int, sample: int) -> dict:
    """Sample ``sample``'s random parameter values, each from its own generator
    ``default_rng([seed, sample, crc32(name)])`` (see the module docstring)."""
    values = {}
    for name, distribution in random.items():
        generator = np.random.default_rng([seed, sample, zlib.crc32(name.encode())])
        if distribution.uniform is not None:
            low, high = distribution.uniform
            if isinstance(low, int) and isinstance(high, int):
                values[name] = int(generator.integers(low, high + 1))
            else:
                values[name] = float(low + (high - low) * generator.random())
        elif distribution.normal is not None:
            mean, std = distribution.normal
            values[name] = float(mean + std * generator.standard_normal())
        else:
            choices = distribution.choices
            choice = choices[int(generator.integers(len(choices)))]
            values[name] = int(choice) if isinstance(choice, int) else float(choice)
    return values


def grid_points(grid: dict) -> list[dict]:
    """The cartesian product of the grid's axes (first axis slowest); ``[{}]`` if none."""
    points = [{}]
    for name, values in grid.items():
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
_UNSAFE_NAME = re.compile(r"[/\\\x00-\x1f\x7f]")


def check_name(name) -> str:
    """A campaign name usable as a folder name and a scenario name prefix."""
    if not isinstance(name, str) or not name.strip():
        raise CampaignError(f"name = {name!r} must be a non-empty string")
    if _UNSAFE_NAME.search(name) or ".." in name or name.startswith(".") \
            or name != name.strip():
        raise CampaignError(f"name = {name!r} must not contain '/', '\\', '..', control "
                            "characters or surrounding spaces, nor start with '.' (it names "
                            "the output folder)")
    return name


def count_runs(campaign: Campaign, *, runs: int | None = None) -> int:
    """The number of runs of ``campaign`` (``runs`` overriding its samples)."""
    samples = campaign.runs if runs is None else int(runs)
    points = math.prod(len(values) for values in campaign.grid.values())
    return samples * max(1, len(campaign.scenarios)) * points * max(1, len(campaign.kinds))


def check_budget(campaign: Campaign, *, runs: int | None = None,
                 max_runs: int = MAX_RUNS) -> int:
    """The number of runs, refused above ``max_runs`` (naming the keys that make it)."""
    total = count_runs(campaign, runs=runs)
    if total > max_runs:
        samples = campaign.runs if runs is None else int(runs)
        points = math.prod(len(values) for values in campaign.grid.values())
        raise CampaignError(
            f"runs = {samples} gives {total} runs ({samples} samples × "
            f"{max(1, len(campaign.scenarios))} base(s) × {points} grid point(s) × "
            f"{max(1, len(campaign.kinds))} kind(s)), over the limit of {max_runs} runs "
            "(raise it with --max-runs)")
    return total


def validate_campaign(campaign: Campaign) -> None:
    """Check the campaign's own values and its parameters against every base scenario
    (each message names the key, the value and the limit). Scenario values are checked
    per run, by the worker."""
    check_name(campaign.name)
    if isinstance(campaign.seed, bool) or not isinstance(campaign.seed, int) \
            or campaign.seed < 0:
        raise CampaignError(f"seed = {campaign.seed!r} must be a non-negative integer")
    if isinstance(campaign.runs, bool) or not isinstance(campaign.runs, int) \
            or campaign.runs < 1:
        raise CampaignError(f"runs = {campaign.runs!r} must be an integer ≥ 1 (random "
                            "samples)")
    if not campaign.scenarios:
        raise CampaignError("the campaign has no base scenario")
    names = [base.name for base in campaign.scenarios]
    if len(set(names)) != len(names):
        raise CampaignError(f"base scenarios need distinct names, got {names}")
    for base in campaign.scenarios:
        kinds = tuple(getattr(base.controller, "KINDS", ()))
        for kind in campaign.kinds:
            if kind not in kinds:
                raise CampaignError(f"kinds: {kind!r} is not one of {kinds} (the "
                                    f"controller kinds of {base.mechanism}, base scenario "
                                    f"{base.name!r})")
    if len(set(campaign.kinds)) != len(campaign.kinds):
        raise CampaignError(f"kinds = {campaign.kinds} lists a kind twice")
    for name in campaign.grid:
        if name in campaign.random:
            raise CampaignError(f"{name} is both a grid axis and a random parameter")
    for base in campaign.scenarios:
        owners: dict[str, str] = {}
        for section, parameters in (("grid", campaign.grid), ("random", campaign.random)):
            for name, spec in parameters.items():
                label = f"{section}.{name}"
                try:
                    targets = parameter_targets(name, base)
                except CampaignError as error:
                    raise CampaignError(f"{section}.{error}") from None
                for target in targets:
                    other = owners.setdefault(target.path, label)
                    if other != label:
                        raise CampaignError(f"{other} and {label} both set {target.path}: "
                                            "give one of them")
                kind = targets[0].type
                if section == "grid":
                    _check_grid_values(label, spec, kind)
                else:
                    _check_distribution(label, spec, kind)


def _check_grid_values(label: str, values, kind: type) -> list:
    if not isinstance(values, list) or not values:
        raise CampaignError(f"{label} is empty: give at least one value")
    return [convert_value(v, kind, f"{label}[{i}]") for i, v in enumerate(values)]


def _check_distribution(label: str, distribution, kind: type) -> Distribution:
    """``distribution`` checked for a key of type ``kind``, with its values converted."""
    if not isinstance(distribution, Distribution):
        raise CampaignError(f"{label} must be a distribution (uniform, normal or choices)")
    given = distribution.given()
    if len(given) != 1:
        raise CampaignError(f"{label}: give exactly one of uniform: [low, high], normal: "
                            "[mean, std] and choices: [values]")
    (form, values), = given.items()
    if form == "choices":
        if not values:
            raise CampaignError(f"{label}.choices is empty: give at least one value")
        return Distribution(choices=[convert_value(v, kind, f"{label}.choices[{i}]")
                                     for i, v in enumerate(values)])
    if len(values) != 2 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                   and math.isfinite(v) for v in values):
        what = "[low, high]" if form == "uniform" else "[mean, std]"
        raise CampaignError(f"{label}.{form} = {values} must be {what}, two finite numbers")
    if form == "uniform":
        if values[0] > values[1]:
            raise CampaignError(f"{label}.uniform = {values} must be [low, high] with "
                                "low ≤ high")
        bounds = [convert_value(v, kind, f"{label}.uniform[{i}]")
                  for i, v in enumerate(values)]
        return Distribution(uniform=bounds)
    if kind is int:
        raise CampaignError(f"{label}.normal: the key is an integer; give choices or "
                            "uniform: [low, high] (integers)")
    if values[1] < 0:
        raise CampaignError(f"{label}.normal = {values}: std must be ≥ 0")
    return Distribution(normal=[float(v) for v in values])


def _normalized(campaign: Campaign) -> Campaign:
    """``campaign`` with its grid values and distributions converted to their keys'
    types (the first base scenario's)."""
    base = campaign.scenarios[0]
    grid = {name: _check_grid_values(f"grid.{name}", values,
                                     parameter_targets(name, base)[0].type)
            for name, values in campaign.grid.items()}
    random = {name: _check_distribution(f"random.{name}", distribution,
                                        parameter_targets(name, base)[0].type)
              for name, distribution in campaign.random.items()}
    return dataclasses.replace(campaign, grid=grid, random=random)


# ----------------------------------------------------------------------------- loading
def load_campaign(filename: str | Path | None = None, *, data: str | None = None,
                  directory: str | Path | None = None,
                  scenario_from_mapping: ScenarioFromMapping) -> Campaign:
    """Load and resolve a campaign from a YAML file or text.

    ``scenario_from_mapping(content, source=...)`` turns a parsed scenario mapping into
    its mechanism's scenario (the registry's, passed by ``diagrams.campaign``). The
    result is normalized: base scenarios resolved into ``scenarios`` (files read,
    ``base_scenario`` merged with key-path messages), parameters checked against them and
    their values converted to their keys' types, so ``campaign.to_yaml()`` is
    self-contained and loads back to the same campaign. ``directory``: where relative
    scenario files are looked up first (default: the campaign file's folder; for
    ``data``, the current directory), then ``models/scenarios``. Raises
    :class:`CampaignError` naming the file and the problem.
    """
    if (filename is None) == (data is None):
        raise CampaignError("give exactly one of a campaign file name and data")
    source = str(filename) if filename is not None else "<text>"
    try:
        if filename is not None:
            content = read_yaml_mapping(filename)
            if directory is None:
                directory = Path(filename).resolve().parent
        else:
            content = parse_yaml_mapping(data, source=source)
        if not content:
            raise CampaignError("the campaign is empty: give at least its name and a "
                                "random or grid section")
        content = dict(content)
        overrides = content.pop("base_scenario", None)
        inline = content.pop("scenarios", None)
        if overrides is not None and not isinstance(overrides, dict):
            raise CampaignError(f"base_scenario = {overrides!r} must be a mapping of "
                                "scenario keys")
        if inline is not None and (not isinstance(inline, list)
                                   or not all(isinstance(s, dict) for s in inline)):
            raise CampaignError("scenarios must be a list of scenario mappings")
        spec = typed_from_data(CampaignFile, content)
        check_name(spec.name)
        bases = _resolve_bases(spec, overrides, inline, Path(directory or Path.cwd()),
                               scenario_from_mapping)
        campaign = Campaign(name=spec.name, seed=spec.seed, runs=spec.runs, scenarios=bases,
                            kinds=list(spec.kinds), grid=dict(spec.grid),
                            random=dict(spec.random))
        validate_campaign(campaign)
        return _normalized(campaign)
    except ConfigError as error:
        message = str(error)
        prefix = "" if message.startswith(source) else f"{source}: "
        raise CampaignError(f"{prefix}{message}") from None


def resolve_scenario_file(name: str, *, directory: Path) -> Path:
    """``name`` if absolute, else next to the campaign, else in ``models/scenarios``."""
    path = Path(name)
    candidates = [path] if path.is_absolute() else [directory / path, SCENARIO_DIRECTORY / path]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise CampaignError(f"scenario file {name!r} not found (looked in "
                        f"{', '.join(str(c.parent) for c in candidates)})")


def _resolve_bases(spec: CampaignFile, overrides: dict | None, inline: list | None,
                   directory: Path, scenario_from_mapping) -> list:
    if inline is not None:
        if overrides is not None or spec.base_scenario_file is not None or spec.scenario_files:
            raise CampaignError("scenarios (inline) are used as given: do not combine them "
                                "with base_scenario_file, base_scenario or scenario_files")
        return [scenario_from_mapping(s, source=f"scenarios[{i}]") for i, s in enumerate(inline)]
    if spec.base_scenario_file is not None and spec.scenario_files:
        raise CampaignError("give base_scenario_file or scenario_files, not both "
                            "(base_scenario overrides apply to each of scenario_files)")
    files = spec.scenario_files or (
        [spec.base_scenario_file] if spec.base_scenario_file is not None else [])
    if not files:
        if overrides is not None and "mechanism" in overrides:
            # A full scenario of the mechanism it names (its schema's defaults elsewhere).
            return [scenario_from_mapping(overrides, source="base_scenario")]
        files = [DEFAULT_BASE_SCENARIO_FILE]
    bases = []
    for name in files:
        path = resolve_scenario_file(name, directory=directory)
        scenario = scenario_from_mapping(read_yaml_mapping(path), source=str(path))
        if overrides is not None:
            mechanism = overrides.get("mechanism", scenario.mechanism)
            if mechanism != scenario.mechanism:
                raise CampaignError(f"base_scenario.mechanism = {mechanism!r} differs from "
                                    f"{path.name}'s mechanism {scenario.mechanism!r}")
            scenario = typed_from_data(type(scenario), overrides, path="base_scenario",
                                       defaults=scenario)
        bases.append(scenario)
    return bases


# ----------------------------------------------------------------------------- expansion
def expand_campaign(campaign: Campaign, *, runs: int | None = None,
                    max_runs: int = MAX_RUNS) -> list[CampaignRun]:
    """Every run of the campaign, in run-id order, deterministically from its seed.

    ``runs`` overrides the number of random samples (the first ``runs`` samples of the
    full campaign). The scenario of each run is the base with the grid point and the
    sample's random values applied (``controller.kind`` from ``kinds``) and
    ``name = "<campaign>-<run id>"``. Its validity is not checked here. More than
    ``max_runs`` runs are refused before anything is expanded.
    """
    validate_campaign(campaign)
    samples = campaign.runs if runs is None else runs
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise CampaignError(f"runs = {samples!r} must be an integer ≥ 1")
    total = check_budget(campaign, runs=samples, max_runs=max_runs)
    bases = campaign.scenarios
    points = grid_points(campaign.grid)
    kinds = campaign.kinds or [None]
    axis_names = list(campaign.grid) + list(campaign.random)
    value_columns = set()
    for base in bases:
        value_columns.update(_value_aliases(type(base), base))
    extra_columns = [name for name in axis_names if name not in value_columns]
    width = max(4, len(str(total - 1)))
    expanded = []
    for sample in range(samples):
        drawn = draw_random_parameters(campaign.random, seed=campaign.seed, sample=sample)
        for base in bases:
            base_label = base.name if len(bases) > 1 else None
            for point in points:
                values = {**point, **drawn}
                scenario = apply_parameters(base, values)
                label = grid_point_label(point, base_label=base_label)
                for kind in kinds:
                    run_id = f"{len(expanded):0{width}d}"
                    run_scenario = copy.deepcopy(scenario)
                    if kind is not None:
                        run_scenario.controller.kind = kind
                    run_scenario.name = f"{campaign.name}-{run_id}"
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
