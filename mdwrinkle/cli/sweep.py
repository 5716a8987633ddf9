"""``mdwrinkle sweep SYSTEM.toml --set KEY=V1,V2 ... --out DIR``: a grid of shrink runs.

The cartesian product of the ``--set`` lists, each point run into its own
subfolder of ``--out`` by :func:`mdwrinkle.sweep.run_sweep` (locally, or on a
Dask scheduler), gathered into ``OUT/sweep.csv`` and drawn into ``OUT/sweep.png`` (the onsets against
the first swept key, :func:`mdwrinkle.plots.sweep.plot_sweep`).  Rerunning skips finished
points.  Exit status 1 if a point failed or was held by another process.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from mdwrinkle.cli.system_options import add_shortcut_options, parse_sweep_set, shortcut_overrides
from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.folder import PLOTS
from mdwrinkle.config.overrides import apply_overrides
from mdwrinkle.config.schema import default_system, load_system
from mdwrinkle.sweep import (
    LOCKED,
    check_out_folder,
    format_value,
    grid,
    prepare,
    read_table,
    run_sweep,
)

__all__ = ["add_cli", "format_row", "sweep_main"]


def format_row(row: dict) -> str:
    """One point's result as printed by ``mdwrinkle sweep`` (and analysis/common.py)."""
    point = ", ".join(f"{k} = {format_value(v)}" for k, v in row["point"].items()) or "base"

    def num(value, fmt):
        return "-" if value is None else format(value, fmt)

    text = (f"[{row['index']}] {point}: {row['status']}; first {num(row['first_strain'], '.5f')}"
            f" n = {num(row['first_mode'], 'd')} (growing {num(row['first_growing_mode'], 'd')}),"
            f" second {num(row['second_strain'], '.5f')} n = {num(row['second_mode'], 'd')},"
            f" breakdown {num(row['breakdown_strain'], '.5f')}; linear"
            f" {num(row['linear_onset_strain'], '.5f')} n = {num(row['linear_mode'], 'd')};"
            f" {num(row['wall_seconds'], '.1f')} s{' (reused)' if row['reused'] else ''}")
    if row.get("message"):
        text += f"\n    {row['message']}"
    return text


def sweep_main(args: argparse.Namespace) -> int:
    """Run ``mdwrinkle sweep``; returns the exit status."""
    base = default_system() if args.system is None else load_system(args.system)
    base = apply_overrides(base, shortcut_overrides(args))
    if not args.set:
        raise ParameterError("give at least one --set KEY=VALUES (e.g. --set model.J=0.01,0.1,1)")
    points = grid(parse_sweep_set(args.set))
    prepare(base, points)  # validate everything before anything runs
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers: got {args.workers}; accepted: an integer >= 1")
    try:
        check_out_folder(args.out)
    except ParameterError as exc:
        raise ParameterError(f"--out {exc}") from None
    where = (f"Dask scheduler {args.scheduler}" if args.scheduler
             else f"{min(args.workers or os.cpu_count() or 1, len(points))} local worker(s)")
    print(f"mdwrinkle sweep: {len(points)} point(s) of {args.system or 'the default system'} -> "
          f"{args.out} ({where})",
          flush=True)
    started = time.perf_counter()
    rows = run_sweep(base, points, args.out, workers=args.workers, scheduler=args.scheduler,
                     on_result=lambda i, row: print(format_row(row), flush=True))
    failed = sum(row["status"] == "failed" for row in rows)
    locked = sum(row["status"] == LOCKED for row in rows)
    table = Path(args.out) / "sweep.csv"
    print(f"table: {table} ({len(rows)} rows, {failed} failed, "
          f"{locked} held by another process, {time.perf_counter() - started:.1f} s)")
    if not args.no_plot:
        from mdwrinkle.plots.sweep import plot_sweep

        keys = list(points[0])
        written = table.with_suffix(".png")
        plot_sweep(read_table(table), keys[0], written, keys=keys)
        print(f"figure: {written} (onsets against {keys[0]})")
        drawn = draw_point_figures(rows)
        if drawn:
            print(f"each point's figures (without the animation): {drawn} point(s), in "
                  f"<point folder>/{PLOTS}/")
    return 1 if failed or locked else 0


def draw_point_figures(rows) -> int:
    """Draw the figures of each point that finished and has none yet
    (:func:`mdwrinkle.plots.run.plot_run` without ``rings.gif``, as ``mdwrinkle run
    --no-gif``); returns how many points were drawn."""
    from mdwrinkle.plots.run import plot_run
    from mdwrinkle.runner.folder import PLOTS, SUMMARY_FILE
    from mdwrinkle.runner.summary import record_plots

    drawn = 0
    for row in rows:
        folder = Path(row["folder"]) if row.get("folder") else None
        if (folder is None or row.get("status") in ("failed", LOCKED)
                or not (folder / SUMMARY_FILE).is_file() or (folder / PLOTS).is_dir()):
            continue
        try:
            record_plots(folder, plot_run(folder, gif=False))
        except ParameterError:  # a point without rows to draw: its row says why
            continue
        drawn += 1
    return drawn


def add_cli(subparsers) -> None:
    """Add the ``sweep`` subcommand to the ``mdwrinkle`` command line."""
    parser = subparsers.add_parser(
        "sweep", help="run a system over a grid of parameter values and tabulate the events",
        description="Run SYSTEM.toml for every combination of the --set lists (cartesian "
                    "product), each point into its own subfolder of --out, and gather first/"
                    "second generation, breakdown and the linear-stability prediction into "
                    "OUT/sweep.csv. Rerunning skips finished points.",
    )
    parser.add_argument("system", nargs="?", default=None,
                        help="base system file (TOML); default: the packaged default system")
    parser.add_argument("--set", action="append", nargs="+", metavar="KEY=V1 [V2 ...]",
                        help="a dotted key and its values, space-separated (e.g. --set model.J=0.01 "
                             "0.1 1; commas also separate them); repeatable")
    add_shortcut_options(parser)
    parser.add_argument("--out", required=True, help="sweep folder")
    parser.add_argument("--workers", type=int,
                        help="local worker processes (default: the number of cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="Dask distributed scheduler address (e.g. tcp://host:8786) to run on")
    parser.add_argument("--no-plot", action="store_true",
                        help="do not draw OUT/sweep.png (the onsets against the first key) nor "
                             f"each point's figures (its {PLOTS}/, without the animation)")
    parser.set_defaults(func=sweep_main)
