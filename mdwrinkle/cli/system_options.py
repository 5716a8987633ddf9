"""The options that name a system on the command line: ``[SYSTEM]``, ``--set KEY=VALUE``
and the shortcuts ``--max-strain`` and ``--platform``.

One grammar for every command: ``run``, ``stability``, ``branch`` and ``show``
take them from :func:`add_system_arguments`; ``plot`` takes the same to find
the run they name (:func:`folder_name`, the folder ``run`` writes by default);
``sweep`` takes the same system and shortcuts, and lists (``--set KEY=V1,V2``).
A shortcut is ``--set`` of its key (:data:`SHORTCUTS`), and ``--set`` wins over
it; both are overrides, so the default run folder names both.  Every ``--set``
text is read by :func:`mdwrinkle.config.overrides.parse_assignment`, one
parser for all.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable, TypeVar

from mdwrinkle.config.overrides import apply_overrides, parse_assignment, parse_override, point_name
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.schema import DEFAULT_SYSTEM, SystemParameters, default_system, load_system

__all__ = ["SET_HELP", "SHORTCUTS", "add_out_option", "add_set_option", "add_shortcut_options",
           "add_system_arguments", "folder_name", "overrides_of", "parse_set", "shortcut_overrides",
           "system_from_args"]

#: The shortcut options: ``--max-strain S`` is ``--set protocol.max_strain=S``, etc.
SHORTCUTS = {"max_strain": ("--max-strain", "protocol.max_strain", float,
                            "stop at this strain (--set protocol.max_strain)"),
             "platform": ("--platform", "protocol.platform", str,
                          "OpenMM platform, e.g. Reference, CPU, CUDA (--set protocol.platform)")}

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


def add_shortcut_options(parser: argparse.ArgumentParser) -> None:
    """``--max-strain`` and ``--platform`` (:data:`SHORTCUTS`)."""
    for dest, (option, _, kind, help) in SHORTCUTS.items():
        parser.add_argument(option, dest=dest, type=kind, default=None, help=help)


def add_out_option(parser: argparse.ArgumentParser, help: str, default: str | None = None,
                   metavar: str = "DIR") -> None:
    """``--out``: where a command writes (a folder for ``run``, ``sweep``, ``branch``,
    ``stability`` and ``metrology``; the system file for ``show``)."""
    parser.add_argument("--out", default=default, metavar=metavar, help=help)


def add_system_arguments(parser: argparse.ArgumentParser) -> None:
    """The optional ``SYSTEM`` file, ``--set`` and the shortcuts."""
    parser.add_argument("system", nargs="?", default=None,
                        help="system file (TOML); keys it leaves out take the values of the "
                             "packaged default system (mdwrinkle/systems/default.toml), which "
                             "is also the system when none is given")
    add_set_option(parser)
    add_shortcut_options(parser)


def shortcut_overrides(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """The shortcuts given, as ``(dotted key, value)``."""
    return [(key, getattr(args, dest)) for dest, (_, key, _, _) in SHORTCUTS.items()
            if getattr(args, dest, None) is not None]


def overrides_of(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """Every override the options give: the shortcuts, then ``--set`` (which wins)."""
    return shortcut_overrides(args) + parse_set(args.set)


def system_from_args(args: argparse.Namespace) -> tuple[SystemParameters, str]:
    """The system the options name, and a name for it (the file's, or ``default``): the
    file (or the packaged default), the shortcuts, then ``--set``."""
    overrides = parse_set(args.set)
    system = default_system() if args.system is None else load_system(args.system)
    name = str(DEFAULT_SYSTEM) if args.system is None else str(args.system)
    system = apply_overrides(system, shortcut_overrides(args))
    try:
        system = apply_overrides(system, overrides)
    except ParameterError as exc:
        raise ParameterError(f"--set {exc}") from None
    return system, name


def folder_name(args: argparse.Namespace) -> str:
    """A default run folder name for the options: the system file's stem (``default``
    without one), then every override, shortcuts included
    (``default__protocol.max_strain_0.3__model.J_0.05``)."""
    stem = "default" if args.system is None else Path(args.system).stem
    overrides = dict(overrides_of(args))
    return stem + ("__" + point_name(overrides) if overrides else "")


def parse_sweep_set(texts: list[str | list[str]]) -> list[tuple[str, list[Any]]]:
    """``sweep``'s ``--set KEY=V1 V2 ...`` lists (each option's words, space- or
    comma-separated values)."""
    joined = [",".join(words) if isinstance(words, list) else words for words in texts]
    return parse_set(joined, parse_assignment)
