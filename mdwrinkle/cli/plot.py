"""``mdwrinkle plot RUN_DIR``: draw (or redraw) the figures of an existing run folder."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def plot_main(args: argparse.Namespace) -> int:
    """Draw every figure of ``args.run_dir`` into its ``plots/``; print what was written."""
    from mdwrinkle.errors import RunFailure, describe_os_error
    from mdwrinkle.folder_lock import RUN_LOCK, folder_lock
    from mdwrinkle.plots import plot_run
    from mdwrinkle.plots.run import read_summary
    from mdwrinkle.summary import record_plots

    folder = Path(args.run_dir)
    if not folder.is_dir():
        read_summary(folder)  # ParameterError naming the folder: it holds no run
    with folder_lock(folder, RUN_LOCK, advice="plot it when that run has ended"):
        read_summary(folder)  # ParameterError naming the folder if it holds no run
        started = time.perf_counter()
        try:
            made = plot_run(folder)
        except OSError as exc:  # disk full, permission: the figures already there are kept
            raise RunFailure(f"plots: {describe_os_error(exc)}") from exc
        record_plots(folder, made)
    print(f"mdwrinkle plot: {len(made)} figures in {folder / 'plots'} "
          f"({time.perf_counter() - started:.1f} s): " + ", ".join(path.name for path in made))
    return 0


def add_cli(subparsers) -> None:
    parser = subparsers.add_parser(
        "plot", help="draw the figures of an existing run folder",
        description="Draw the figures of a run folder (written by `mdwrinkle run`) into its plots/: "
                    "spectrogram.png (log power of the outer chain's modes against strain), "
                    "rings.gif (the rings over the run, displacement magnified), rings.png, "
                    "spectra.png and observables.png.",
    )
    parser.add_argument("run_dir", metavar="RUN_DIR", help="run folder (holds summary.json)")
    parser.set_defaults(func=plot_main)
