"""``mdwrinkle show [SYSTEM.toml] [--set KEY=VALUE ...] [--out FILE]``: the complete resolved system as TOML.

Every key of every table, with the value the system holds after the file
(keys it leaves out: the packaged default system's) and the ``--set``
overrides, and its meaning as a comment: a complete system file to save and
edit (``mdwrinkle show --set model.J=0.05 --out j005.toml``, or ``> j005.toml``),
which loads back to the same system (tests/test_configuration.py).
"""

from __future__ import annotations

import argparse

from pathlib import Path

from mdwrinkle.cli.system_options import add_out_option, add_system_arguments, system_from_args
from mdwrinkle.config.overrides import system_toml


def show_main(args: argparse.Namespace) -> int:
    """Print the resolved system; returns the exit status."""
    system, name = system_from_args(args)
    sets = "".join(f" --set {text}" for text in args.set or ())
    header = (f"mdwrinkle show {name}{sets}\n"
              "the complete system: every key, its value, and (above it) its meaning and range")
    text = system_toml(system, header=header)
    if args.out is None:
        print(text, end="")
        return 0
    from mdwrinkle.util.atomic_files import atomic_path

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


def add_cli(subparsers) -> None:
    """Add ``mdwrinkle show``."""
    parser = subparsers.add_parser(
        "show", help="print the complete resolved system (TOML) of a file and --set overrides",
        description="Print the complete system that `mdwrinkle run` with the same SYSTEM and "
                    "--set options would use: every key of every table, keys the file leaves "
                    "out filled in from the packaged default system. The output is a system "
                    "file: save it, edit it, run it.",
    )
    add_system_arguments(parser)
    add_out_option(parser, metavar="FILE",
                   help="write the system file to FILE (its folder created) instead of printing it")
    parser.set_defaults(func=show_main)
