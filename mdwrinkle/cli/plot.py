"""``mdwrinkle plot [RUN_DIR | SYSTEM.toml] [--set KEY=VALUE ...]``: (re)draw a run's figures.

The run is named either by its folder, or as ``mdwrinkle run`` names it: by
the same system file and ``--set`` options, whose run is in the folder
``mdwrinkle run`` writes by default (``runs/default__model.J_0.05`` for
``--set model.J=0.05``).  That folder must hold a run of exactly that system.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mdwrinkle.cli.system_options import (SHORTCUTS, add_set_option, add_shortcut_options,
                                          folder_name, system_from_args)
from mdwrinkle.errors import ParameterError


def first_difference(recorded: dict, wanted: dict) -> str | None:
    """``table.key: recorded vs wanted`` of the first key where two systems differ, or None."""
    for section, values in wanted.items():
        for key, value in values.items():
            held = recorded.get(section, {}).get(key)
            if held != value:
                return f"{section}.{key} = {held!r} there, {value!r} here"
    return None


def run_folder(args: argparse.Namespace) -> Path:
    """The run folder the arguments name (see the module docstring)."""
    from mdwrinkle.runner.summary import RunSummary

    target = args.target
    named = argparse.Namespace(system=target, set=args.set,
                               **{dest: getattr(args, dest, None) for dest in SHORTCUTS})
    if target is not None and not target.endswith(".toml"):
        given = [SHORTCUTS[d][0] for d in SHORTCUTS if getattr(args, d, None) is not None]
        if args.set or given:
            option = "--set" if args.set else given[0]
            raise ParameterError(f"{option}: names a run by its system, as `mdwrinkle run` does; "
                                 "give a system file or none, not a run folder")
        return Path(target)
    system, _ = system_from_args(named)
    folder = Path("runs") / folder_name(named)
    recorded = RunSummary.read(folder).parameters  # a one-line error if nothing ran there
    difference = first_difference(recorded, system.to_dict())
    if difference is not None:
        raise ParameterError(f"{folder}: holds a run of another system ({difference}); give "
                             "its folder")
    return folder


def plot_main(args: argparse.Namespace) -> int:
    """Draw every figure of the run into its ``plots/``; print what was written."""
    folder = run_folder(args)
    from mdwrinkle.errors import RunFailure, describe_os_error
    from mdwrinkle.runner.folder import PLOTS, RUN_LOCK, RunFolder
    from mdwrinkle.util.folder_lock import folder_lock
    from mdwrinkle.plots import plot_run
    from mdwrinkle.plots.run import read_summary
    from mdwrinkle.runner.summary import record_plots

    if not folder.is_dir():
        read_summary(folder)  # ParameterError naming the folder: it holds no run
    with folder_lock(folder, RUN_LOCK, advice="plot it when that run has ended"):
        RunFolder(folder).check_members()  # no file of the run is read through a link
        read_summary(folder)  # ParameterError naming the folder if it holds no run
        started = time.perf_counter()
        try:
            made = plot_run(folder)
        except OSError as exc:  # disk full, permission: the figures already there are kept
            raise RunFailure(f"plots: {describe_os_error(exc)}") from exc
        record_plots(folder, made)
    print(f"mdwrinkle plot: {len(made)} figures in {folder / PLOTS} "
          f"({time.perf_counter() - started:.1f} s): " + ", ".join(path.name for path in made))
    return 0


def add_cli(subparsers) -> None:
    from mdwrinkle.runner.folder import PLOTS, SUMMARY_FILE

    parser = subparsers.add_parser(
        "plot", help="draw the figures of an existing run folder",
        description=f"Draw the figures of a run (written by `mdwrinkle run`) into its {PLOTS}/: "
                    "spectrogram.png (log power of the outer chain's modes against strain), "
                    "rings.gif (the rings over the run, displacement magnified by a factor stated "
                    "in each frame), rings.png, spectra.png, observables.png, "
                    "inner_spectrogram.png and dispersion.png (the lowest eigenvalue against n "
                    "at the onset). Name the run by its folder, or by the "
                    "system file and --set options it was run with (its default folder).",
    )
    parser.add_argument("target", nargs="?", default=None, metavar="RUN_DIR | SYSTEM.toml",
                        help=f"run folder (holds {SUMMARY_FILE}), or the system file the run used; "
                             "default: the packaged default system")
    add_set_option(parser, help="a key the run was run with, as for mdwrinkle run "
                                "(repeatable): selects its default folder runs/<name>__<keys>")
    add_shortcut_options(parser)
    parser.set_defaults(func=plot_main)
