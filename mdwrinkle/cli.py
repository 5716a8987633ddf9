"""The ``mdwrinkle`` command line: ``run``, ``stability`` and ``metrology``.

Each subcommand lives in the module that does its work; that module exposes
``add_cli(subparsers)``, which adds its parser and sets ``func`` to a callable
taking the parsed arguments and returning an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from mdwrinkle import __version__

#: Modules that contribute a subcommand, in the order ``--help`` lists them.
SUBCOMMAND_MODULES = (
    "mdwrinkle.run_command",
    "mdwrinkle.stability",
    "mdwrinkle.metrology",
    "mdwrinkle.sweep",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mdwrinkle",
        description="Wrinkling of a bilayer membrane (Concha et al.): simulation and theory.",
    )
    parser.add_argument("--version", action="version", version=f"mdwrinkle {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name != name:
                raise
            continue
        module.add_cli(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    from mdwrinkle.errors import MdwrinkleError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except MdwrinkleError as exc:
        print(f"mdwrinkle {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
