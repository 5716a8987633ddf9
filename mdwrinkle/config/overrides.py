"""The text forms of a system: ``KEY=VALUE`` overrides and the complete resolved TOML.

* :func:`parse_assignment` reads one ``TABLE.NAME=VALUE[,VALUE...]`` text (the
  ``--set`` option of every command: ``run``, ``stability``, ``plot``,
  ``show`` take one value per key, ``sweep`` a list); :func:`parse_override`
  is the one-value form and :func:`apply_overrides` changes a system by
  dotted keys, validated like a system file.
* :func:`system_toml` writes a system as a complete TOML system file (every
  key of every table, with its meaning as a comment), which
  :func:`mdwrinkle.config.schema.load_system` reads back to the same system
  (``mdwrinkle show``).

Where a key's value comes from (:func:`mdwrinkle.config.schema.load_system`):
the ``--set`` overrides, else the system file, else the packaged default
system (``mdwrinkle/systems/default.toml``).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Iterable, Mapping

from mdwrinkle.errors import ParameterError
from mdwrinkle.config.fields import accepted_words
from mdwrinkle.config.schema import SECTIONS, SystemParameters, table_fields, table_of

__all__ = ["apply_overrides", "check_key", "format_value", "parse_assignment",
           "parse_override", "parse_value", "point_name", "system_toml"]


def parse_value(text: str) -> Any:
    """A value written as text: int, float, true/false, or else the string itself."""
    text = text.strip()
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def check_key(key: str) -> tuple[str, str]:
    """Split a dotted key into (table, name); ParameterError if it is not of that form."""
    section, dot, name = key.partition(".")
    if not dot or not name or "." in name:
        raise ParameterError(
            f"{key}: expected a dotted key TABLE.NAME with TABLE one of {', '.join(SECTIONS)} "
            "(e.g. model.J, protocol.delta)"
        )
    if section not in SECTIONS:
        raise ParameterError(f"{key}: unknown table {section!r}; accepted: {', '.join(SECTIONS)}")
    return section, name


def parse_assignment(text: str) -> tuple[str, list[Any]]:
    """``"model.J=0.01,0.1"`` -> ``("model.J", [0.01, 0.1])``.

    Raises
    ------
    ParameterError
        If the text is not ``TABLE.NAME=VALUE[,VALUE...]`` or a value is empty
        (the message quotes the text).
    """
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not values.strip():
        raise ParameterError(f"{text!r}: expected KEY=VALUE[,VALUE...], e.g. model.J=0.01,0.1")
    check_key(key)
    items = values.split(",")
    empty = [i for i, v in enumerate(items) if not v.strip()]
    if empty:
        raise ParameterError(
            f"{text!r}: value {empty[0] + 1} of {len(items)} is empty; "
            "accepted: KEY=VALUE[,VALUE...] with no empty value"
        )
    return key, [parse_value(v) for v in items]


def parse_override(text: str) -> tuple[str, Any]:
    """``"model.J=0.05"`` -> ``("model.J", 0.05)``: :func:`parse_assignment` with one value."""
    key, values = parse_assignment(text)
    if len(values) != 1:
        raise ParameterError(f"{text!r}: {len(values)} values; accepted: one value, KEY=VALUE "
                             "(lists of values are for sweeps)")
    return key, values[0]


def apply_overrides(system: SystemParameters,
                    overrides: Mapping[str, Any] | Iterable[tuple[str, Any]]) -> SystemParameters:
    """``system`` with dotted keys set (``{"model.J": 0.05}``); validated.

    Raises
    ------
    ParameterError
        For a key that is not ``TABLE.NAME``, a key given twice, an unknown
        key or a bad value (the message names the key).
    """
    items = list(overrides.items()) if isinstance(overrides, Mapping) else list(overrides)
    changes: dict[str, dict[str, Any]] = {}
    for key, value in items:
        section, name = check_key(key)
        if name in changes.get(section, {}):
            raise ParameterError(f"{key}: given twice; accepted: each key once")
        changes.setdefault(section, {})[name] = value
    return system.replace(**changes) if changes else system


def format_value(value: Any) -> str:
    """A point's value as text: plain numbers (also for NumPy scalars), ``1`` for ``1.0``."""
    if isinstance(value, bool):
        return str(value).lower()
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()  # NumPy scalar -> Python number
    if isinstance(value, float):
        return repr(value) if not value.is_integer() else f"{value:g}"
    return str(value)


def point_name(point: Mapping[str, Any]) -> str:
    """Folder name of a set of dotted keys: ``model.J_0.01__protocol.delta_0.0005``
    (a sweep's point, a run's ``--set`` overrides).

    Key and value are joined by ``_``, points by ``__``; anything but letters,
    digits and ``.+-`` becomes ``_``, so the name needs no quoting in a shell
    (no ``=``) and is safe on every file system.
    """
    if not point:
        return "base"
    name = "__".join(f"{k}_{format_value(v)}" for k, v in point.items())
    return re.sub(r"[^A-Za-z0-9._+-]", "_", name)


# ------------------------------------------------------------------ TOML out
def toml_value(value: Any) -> str:
    """One value as TOML: booleans, integers, floats (round-trip ``repr``), strings, tables
    of these (inline), lists."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as TOML")


def system_toml(system: SystemParameters, header: str = "") -> str:
    """The complete system file of ``system``: every key of every table, its meaning and
    accepted values as a comment line above it.

    :func:`mdwrinkle.config.schema.load_system` reads the text back to ``system``
    (floats are written with ``repr``, which round-trips exactly).
    """
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for section in SECTIONS:
        table = getattr(system, section)
        values = table_of(table)  # sub-tables (model.extra): the terms that are on
        lines.append(("\n" if lines else "") + f"[{section}]")
        for name, spec in table_fields(table).items():
            meta = spec.metadata
            if "doc" in meta:
                accepted = accepted_words(meta)
                lines.append(f"# {meta['doc']} ({accepted})")
            lines.append(f"{name} = {toml_value(values[name])}")
    return "\n".join(lines) + "\n"
