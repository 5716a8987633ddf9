"""The options that name a system on the command line: ``[SYSTEM]`` and ``--set KEY=VALUE``.

``run``, ``stability`` and ``show`` take them from :func:`add_system_arguments`;
``plot`` takes the same to find the run they name (:func:`folder_name`, the
folder ``run`` writes by default); ``sweep`` takes lists (``--set KEY=V1,V2``).  Every ``--set`` text is read by
:func:`mdwrinkle.config.overrides.parse_assignment`, one parser for all.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable, TypeVar

from mdwrinkle.config.overrides import apply_overrides, parse_assignment, parse_override, point_name
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.schema import DEFAULT_SYSTEM, SystemParameters, default_system, load_system

__all__ = ["SET_HELP", "add_set_option", "add_system_arguments", "folder_name", "parse_set",
           "system_from_args"]

#: Help text of ``--set`` (one value per key).
SET_HELP = ("set one key, e.g. --set model.J=0.05 (repeatable); it wins over the system file "
            "and the command's other options")

T = TypeVar("T")


def parse_set(texts: list[str] | None, parse: Callable[[str], T] = parse_override) -> list[T]:
    """Each ``--set`` text read by ``parse``; an error names the option."""
    parsed = []
    for text in texts or ():
        try:
            parsed.append(parse(text))
        except ParameterError as exc:
            raise ParameterError(f"--set {exc}") from None
    return parsed


def add_set_option(parser: argparse.ArgumentParser, help: str = SET_HELP) -> None:
    """``--set KEY=VALUE``, repeatable."""
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", default=None, help=help)


def add_system_arguments(parser: argparse.ArgumentParser) -> None:
    """The optional ``SYSTEM`` file and ``--set``."""
    parser.add_argument("system", nargs="?", default=None,
                        help="system file (TOML); keys it leaves out take the values of the "
                             "packaged default system (mdwrinkle/systems/default.toml), which "
                             "is also the system when none is given")
    add_set_option(parser)


def system_from_args(args: argparse.Namespace, **changes: Any) -> tuple[SystemParameters, str]:
    """The system the options name, and a name for it (the file's, or ``default``).

    ``changes`` are dotted keys set by a command's own options (``--max-strain``
    ...) when given (None values are skipped); ``--set`` comes last and wins.
    """
    overrides = parse_set(args.set)
    system = default_system() if args.system is None else load_system(args.system)
    name = str(DEFAULT_SYSTEM) if args.system is None else str(args.system)
    given = [(key, value) for key, value in changes.items() if value is not None]
    system = apply_overrides(system, given)
    try:
        system = apply_overrides(system, overrides)
    except ParameterError as exc:
        raise ParameterError(f"--set {exc}") from None
    return system, name


def folder_name(args: argparse.Namespace) -> str:
    """A default run folder name for the options: the system file's stem (``default``
    without one), then the ``--set`` overrides (``default__model.J_0.05``)."""
    stem = "default" if args.system is None else Path(args.system).stem
    overrides = parse_set(args.set)
    return stem + ("__" + point_name(dict(overrides)) if overrides else "")


def parse_sweep_set(texts: list[str]) -> list[tuple[str, list[Any]]]:
    """``sweep``'s ``--set KEY=V1,V2`` lists."""
    return parse_set(texts, parse_assignment)
