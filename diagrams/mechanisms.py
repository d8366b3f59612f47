"""The mechanism registry: one table from a mechanism's name to everything the spine needs
of it.

A scenario file names its mechanism with a top-level ``mechanism:`` key (default
``five_bar``). :func:`load_scenario_file` reads the file once, parses it once
(:mod:`models.config.loading`), looks the name up in :data:`MECHANISMS` and converts the
mapping into that mechanism's schema. Everything downstream (``python -m diagrams.run``,
``python -m diagrams.campaign``, :func:`diagrams.simulation.simulate`, the outputs) goes
through the :class:`Mechanism` entry, never through the mechanism's name.

Adding a mechanism (see README, "Adding a mechanism") is one entry here plus its own
files: a schema in ``models/config/`` whose ``validate()`` returns a
:class:`~models.config.sections.ScenarioSetup`, a builder returning a
:class:`~diagrams.closed_loop.ClosedLoop`, a metrics function, log columns and figures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from diagrams.closed_loop import ClosedLoop, ClosedLoopRun
from diagrams.figures import write_figures
from diagrams.five_bar_diagram import LOG_COLUMNS, build_five_bar_diagram, five_bar_metrics
from diagrams.replay import write_run_replay, write_slotted_run_replay
from diagrams.slotted_figures import write_slotted_figures
from diagrams.slotted_five_bar_diagram import (
    LOG_COLUMNS_SLOTTED,
    build_slotted_five_bar_diagram,
    slotted_metrics,
)
from models.config import scenario as five_bar_scenario
from models.config import slotted_scenario
from models.config.loading import (
    ConfigError,
    apply_override,
    parse_yaml_mapping,
    read_config_text,
    typed_from_data,
)
from models.config.sections import ScenarioError, ScenarioSetup

#: The mechanism of a file without a ``mechanism:`` key.
DEFAULT_MECHANISM = five_bar_scenario.MECHANISM


@dataclass(frozen=True)
class Mechanism:
    """What the spine needs of one mechanism.

    ``schema``: the scenario dataclass (its ``validate()`` returns a
    :class:`ScenarioSetup`); ``default_scenario``: the shipped file used when none is
    given; ``build(setup) -> ClosedLoop``; ``metrics(closed_loop, log, run) -> dict`` (the
    common keys of :func:`diagrams.closed_loop.common_metrics` plus its own);
    ``log_columns``: ``(name, unit, signal, index)`` rows of ``log.csv``/``log.npz``;
    ``write_figures(result, out_dir) -> [paths]``; ``write_replay(result, path)`` or
    ``None`` when the mechanism has no Meshcat scene.
    """

    name: str
    schema: type
    default_scenario: Path
    build: Callable[[ScenarioSetup], ClosedLoop]
    metrics: Callable[[ClosedLoop, dict, ClosedLoopRun], dict]
    log_columns: tuple
    write_figures: Callable
    write_replay: Callable | None = None


MECHANISMS: dict[str, Mechanism] = {
    entry.name: entry for entry in (
        Mechanism(name=five_bar_scenario.MECHANISM, schema=five_bar_scenario.Scenario,
                  default_scenario=five_bar_scenario.PAPER_SCENARIO,
                  build=build_five_bar_diagram, metrics=five_bar_metrics,
                  log_columns=tuple(LOG_COLUMNS), write_figures=write_figures,
                  write_replay=write_run_replay),
        Mechanism(name=slotted_scenario.MECHANISM, schema=slotted_scenario.SlottedScenario,
                  default_scenario=slotted_scenario.LPJTS_SCENARIO,
                  build=build_slotted_five_bar_diagram, metrics=slotted_metrics,
                  log_columns=tuple(LOG_COLUMNS_SLOTTED),
                  write_figures=write_slotted_figures, write_replay=write_slotted_run_replay),
    )
}


def mechanism_named(name) -> Mechanism:
    """The registry entry of ``name``, refused with the known names."""
    if not isinstance(name, str) or name not in MECHANISMS:
        raise ScenarioError(f"mechanism = {name!r} is not one of {tuple(MECHANISMS)}")
    return MECHANISMS[name]


def mechanism_of(scenario_or_setup) -> Mechanism:
    """The registry entry of a scenario or setup."""
    return mechanism_named(scenario_or_setup.mechanism)


def scenario_from_mapping(content: dict, *, source: str = "<text>"):
    """A scenario of whichever mechanism ``content`` (a parsed YAML mapping) names."""
    entry = mechanism_named(content.get("mechanism", DEFAULT_MECHANISM))
    try:
        return typed_from_data(entry.schema, content)
    except ConfigError as error:
        raise ScenarioError(f"{source}: {error}") from None


def load_scenario_file(path: str | Path | None = None, *, text: str | None = None,
                       overrides: list[str] = ()):
    """Read (once) and parse (once) a scenario file or text into its mechanism's schema;
    with neither, the paper's scenario. ``overrides``: ``"dotted.key=value"`` assignments
    applied to the parsed mapping before conversion (``--set``), so they are checked like
    the file. Raises :class:`ScenarioError` naming the file, the key and the problem; an
    empty file is refused (an empty ``text`` is the mechanism's defaults)."""
    if path is None and text is None:
        path = MECHANISMS[DEFAULT_MECHANISM].default_scenario
    source = str(path) if path is not None else "<text>"
    if path is not None:
        text = read_config_text(path)
        if not text.strip():
            raise ScenarioError(f"{source} is empty: a scenario file states at least its "
                                "name (every other key has a default)")
    content = parse_yaml_mapping(text, source=source)
    for assignment in overrides:
        apply_override(content, assignment)
    return scenario_from_mapping(content, source=source)
