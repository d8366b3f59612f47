"""Reading configuration files: strict YAML, then typed dataclasses, with messages that
name the key.

Every configuration file of the project (scenarios of every mechanism, campaigns) is read
through :func:`read_yaml_mapping` and :func:`typed_from_data`:

- the file is read **once**, as UTF-8 text, and parsed **once** by a strict YAML loader:
  one document, a mapping at the root, no duplicate keys (the last one would silently
  win), no tags that construct Python objects, no binary file;
- the parsed mapping is converted into the schema's dataclasses by :func:`typed_from_data`,
  which follows the dataclass annotations (``float``, ``int``, ``str``, ``bool``,
  ``list[T]``, ``T | None``, ``dict[str, T]`` and nested dataclasses). Keys absent from the
  file keep the dataclass defaults; an unknown key, a value of the wrong type (a string
  where a number is expected, a scalar where a list is expected, ``null`` where a value is
  required) raises :class:`ConfigError` naming the dotted key path, the value and what
  was expected. With ``defaults=`` (an instance of the schema) the mapping is merged onto
  it instead (nested sections key by key, lists replaced): a campaign's ``base_scenario``
  overrides on a scenario file, with the same key-path messages.

This is the same contract as Drake's ``pydrake.common.yaml.yaml_load_typed`` (which the
project used before), with two differences a user sees: the messages name the key path
(``controller.natural_frequency = 'fast' must be a number``), and integers are accepted
where floats are expected but floats are never truncated into integers. The dataclasses
stay ``yaml_dump_typed``-compatible, so a resolved scenario written with Drake's dumper
reads back to the same object.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import types
import typing
from pathlib import Path

import yaml

#: Largest configuration file read [bytes]: a scenario is a few hundred bytes.
MAX_CONFIG_BYTES = 1 << 20


class ConfigError(ValueError):
    """A configuration that cannot be used: raised before anything is simulated, with a
    message naming the key, the value and the limit."""


class _StrictLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """``SafeLoader`` that refuses duplicate keys (PyYAML keeps the last one silently). On
    libyaml's parser when PyYAML has it (a scenario parses in 0.6 ms instead of 8: a
    campaign parses one per run); the constructors, and so every check, are the same."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    mapping = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if not isinstance(key, str):
            raise ConfigError(f"line {key_node.start_mark.line + 1}: key {key!r} must be a "
                              "string")
        if key in mapping:
            raise ConfigError(f"line {key_node.start_mark.line + 1}: duplicate key {key!r} "
                              "(each key may appear once in a mapping)")
        mapping[key] = loader.construct_object(value_node, deep=deep)
    return mapping


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                              _construct_mapping)
# YAML 1.2 floats: PyYAML (YAML 1.1) reads ``1e-7`` (no dot) as a string.
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def read_config_text(path: str | Path) -> str:
    """The text of a configuration file, refused with a :class:`ConfigError` when it is
    missing, a directory, too large, binary or not UTF-8."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path} is a directory, not a YAML file")
    if not path.exists():
        raise ConfigError(f"{path} does not exist")
    try:
        size = path.stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{path} is {size} bytes; a configuration file is at most "
                              f"{MAX_CONFIG_BYTES} bytes")
        raw = path.read_bytes()
    except OSError as error:
        raise ConfigError(f"{path} cannot be read: {error.strerror or error}") from None
    if b"\0" in raw:
        raise ConfigError(f"{path} is a binary file, not YAML text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path} is not UTF-8 text (byte {error.start})") from None


def parse_yaml_mapping(text: str, *, source: str = "<text>") -> dict:
    """Parse YAML ``text`` strictly into a mapping (see the module docstring); an empty
    document is an empty mapping."""
    try:
        documents = list(yaml.load_all(text, Loader=_StrictLoader))
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        if "could not determine a constructor" in str(error):
            problem = "tags (such as !!python/...) are not allowed"
        raise ConfigError(f"{source}: invalid YAML: {where}{problem}") from None
    if len(documents) > 1:
        raise ConfigError(f"{source}: {len(documents)} YAML documents; a configuration file "
                          "holds exactly one")
    content = documents[0] if documents else None
    if content is None:
        return {}
    if not isinstance(content, dict):
        raise ConfigError(f"{source}: the file must be a mapping of keys (such as "
                          f"'controller:'), got a {_kind(content)}")
    return content


def read_yaml_mapping(path: str | Path) -> dict:
    """:func:`read_config_text` then :func:`parse_yaml_mapping`."""
    return parse_yaml_mapping(read_config_text(path), source=str(path))


def apply_override(content: dict, assignment: str, *, flag: str = "--set") -> dict:
    """Set one key of a parsed mapping from ``"dotted.key=value"`` (the value is YAML:
    ``0.05``, ``[1.1, 1.1]``, ``robust``, ``{mass: 0.9}``), creating the mappings on the
    way; list entries are addressed as ``legs[0]`` and must exist in the file. The result
    is validated like the file itself. Raises :class:`ConfigError` naming the flag."""
    key, separator, text = assignment.partition("=")
    key = key.strip()
    if not separator or not key:
        raise ConfigError(f"{flag} {assignment!r} must be KEY=VALUE (e.g. "
                          "controller.epsilon=0.05)")
    try:
        value = yaml.load(text, Loader=_StrictLoader) if text.strip() else None
    except (ConfigError, yaml.YAMLError) as error:
        raise ConfigError(f"{flag} {key}: the value {text!r} is not YAML ({error})") from None
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", key)
    if not parts or "".join(p if p.startswith("[") else "." + p for p in parts).lstrip(".") \
            != key:
        raise ConfigError(f"{flag} {key!r} is not a dotted key such as controller.epsilon or "
                          "trajectory.legs[0].duration")
    target = content
    for index, part in enumerate(parts):
        last = index == len(parts) - 1
        if part.startswith("["):
            position = int(part[1:-1])
            if not isinstance(target, list) or position >= len(target):
                raise ConfigError(f"{flag} {key}: there is no entry {part} here (list "
                                  "entries must exist in the file)")
            if last:
                target[position] = value
            else:
                target = target[position]
            continue
        if not isinstance(target, dict):
            raise ConfigError(f"{flag} {key}: {part!r} is inside a value that is not a "
                              "mapping")
        if last:
            target[part] = value
        else:
            if target.get(part) is None:
                target[part] = {}
            target = target[part]
    return content


def _show(value) -> str:
    """A value as the user wrote it (``null`` for None)."""
    return "null" if value is None else repr(value)


def _kind(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "list"
    if isinstance(value, dict):
        return "mapping"
    return type(value).__name__


def _type_name(annotation) -> str:
    origin = typing.get_origin(annotation)
    if annotation is float:
        return "a number"
    if annotation is int:
        return "an integer"
    if annotation is str:
        return "a string"
    if annotation is bool:
        return "true or false"
    if origin is list:
        (item,) = typing.get_args(annotation)
        return f"a list of {_type_name(item).removeprefix('a ').removeprefix('an ')}s"
    if origin is dict:
        return "a mapping"
    if dataclasses.is_dataclass(annotation):
        return "a mapping"
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a)
                           for a in typing.get_args(annotation))
    return str(annotation)


def typed_from_data(schema, data, *, path: str = "", defaults=None):
    """An instance of dataclass ``schema`` from the parsed mapping ``data`` (absent keys
    keep the defaults). Raises :class:`ConfigError` naming the dotted key ``path``.

    ``defaults``: an instance of ``schema`` the keys of ``data`` are merged onto (it is
    not modified): a nested mapping onto a nested dataclass merges key by key, anything
    else (a scalar, a list, a mapping onto a section that is ``null``) replaces the value.
    This is how a campaign's ``base_scenario`` overrides a scenario file."""
    if defaults is None:
        return _convert(schema, data, path)
    if not isinstance(defaults, schema):
        raise ConfigError(f"{path or 'the file'}: defaults must be a {schema.__name__}, got "
                          f"a {type(defaults).__name__}")
    return _merge(copy.deepcopy(defaults), data, path)


def _merge(target, value, path: str):
    """``target`` (a dataclass instance, modified in place) with mapping ``value`` merged
    onto it (see :func:`typed_from_data`)."""
    annotation = type(target)
    hints = _check_keys(annotation, value, path)
    for name, item in value.items():
        child = f"{path}.{name}" if path else name
        current = getattr(target, name)
        if isinstance(item, dict) and dataclasses.is_dataclass(current) \
                and not isinstance(current, type):
            _merge(current, item, child)
        else:
            setattr(target, name, _convert(hints[name], item, child))
    return target


def _check_keys(annotation, value, path: str) -> dict:
    """The type hints of dataclass ``annotation``, after checking that ``value`` is a
    mapping of its keys only."""
    label = path or "the file"
    if not isinstance(value, dict):
        raise ConfigError(f"{label} = {_show(value)} must be a mapping of keys, got a "
                          f"{_kind(value)}")
    hints = typing.get_type_hints(annotation)
    known = {f.name for f in dataclasses.fields(annotation) if f.init}
    unknown = sorted(set(value) - known)
    if unknown:
        where = f"{path}." if path else ""
        raise ConfigError(f"unknown key {where}{unknown[0]} (known keys"
                          f"{' of ' + path if path else ''}: {', '.join(sorted(known))})")
    return hints


def _convert(annotation, value, path: str):
    label = path or "the file"
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(annotation)
        if value is None and type(None) in options:
            return None
        non_null = [a for a in options if a is not type(None)]
        if len(non_null) == 1:
            return _convert(non_null[0], value, path)
        raise ConfigError(f"{label}: unsupported schema annotation {annotation}")
    if dataclasses.is_dataclass(annotation):
        hints = _check_keys(annotation, value, path)
        arguments = {name: _convert(hints[name], item, f"{path}.{name}" if path else name)
                     for name, item in value.items()}
        return annotation(**arguments)
    if origin is list:
        (item_type,) = typing.get_args(annotation)
        if not isinstance(value, list):
            raise ConfigError(f"{label} = {_show(value)} must be {_type_name(annotation)}, got a "
                              f"{_kind(value)}")
        return [_convert(item_type, item, f"{path}[{index}]")
                for index, item in enumerate(value)]
    if origin is dict:
        key_type, item_type = typing.get_args(annotation)
        if not isinstance(value, dict):
            raise ConfigError(f"{label} = {_show(value)} must be a mapping, got a {_kind(value)}")
        return {str(key): _convert(item_type, item, f"{path}.{key}")
                for key, item in value.items()}
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{label} = {_show(value)} must be a number, got a {_kind(value)}")
        return float(value)
    if annotation is int:
        if isinstance(value, float) and value.is_integer() and math.isfinite(value) \
                and abs(value) < 2**53:
            return int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{label} = {_show(value)} must be an integer, got a {_kind(value)}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{label} = {_show(value)} must be a string, got a {_kind(value)}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{label} = {_show(value)} must be true or false, got a "
                              f"{_kind(value)}")
        return value
    raise ConfigError(f"{label}: unsupported schema annotation {annotation}")
