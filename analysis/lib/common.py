"""The command line, output folder and cached sweeps of the figure scripts of analysis/.

* :func:`parser`: the arguments every figure script takes (``--quick``, ``--tiny``,
  ``--out``, ``--update-figures``, ``--workers``, ``--scheduler``); parsing them
  points :data:`OUTPUT` at ``--out``;
* :func:`run`: a sweep cached under ``<out>/sweeps/`` through
  :func:`mdwrinkle.sweep.run_sweep` (a rerun reuses finished points, so the
  scripts share runs);
* :class:`Clock` and :func:`estimate_full`: the time a mode took, and what the
  full mode would.

Every script writes into its output folder only: ``--out DIR``, default
``$MDWRINKLE_ANALYSIS_OUT`` or ``analysis/output/`` (ignored by git).  The
committed figures in ``analysis/figures/`` (those REPORT.md shows) are
rewritten only with ``--update-figures`` (:func:`analysis.lib.plotting.save`).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from analysis.lib.paths import default_output
from mdwrinkle import sweep
from mdwrinkle.cli.sweep import format_row
from mdwrinkle.config.schema import SystemParameters

#: Output folder of the scripts: ``--out`` (:class:`AnalysisParser` sets it), default
#: ``$MDWRINKLE_ANALYSIS_OUT`` or analysis/output/.
OUTPUT = default_output()


class AnalysisParser(argparse.ArgumentParser):
    """The arguments every analysis script takes: ``--out`` and ``--update-figures``.

    :meth:`parse_args` points :data:`OUTPUT` at ``--out``, so that everything
    a script writes goes there.
    """

    def __init__(self, *args, figures: bool = True, **kwargs):
        """``figures``: the script has committed figures (then ``--update-figures`` exists)."""
        super().__init__(*args, **kwargs)
        self.add_argument("--out", type=Path, default=OUTPUT,
                          help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output/)")
        if figures:
            self.add_argument("--update-figures", action="store_true",
                              help="also rewrite the committed copies of the figures in analysis/figures/")

    def parse_args(self, args=None, namespace=None):
        global OUTPUT
        parsed = super().parse_args(args, namespace)
        if getattr(parsed, "update_figures", False) and getattr(parsed, "tiny", False):
            self.error("--update-figures: not with --tiny (its figures are test systems)")
        OUTPUT = Path(parsed.out)
        return parsed


def parser(description: str) -> AnalysisParser:
    """An :class:`AnalysisParser` with the modes (``--quick``, ``--tiny``, full) and the workers."""
    p = AnalysisParser(description=description)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true",
                      help="coarse delta, few points: a few minutes on 2 cores")
    mode.add_argument("--tiny", action="store_true", help="seconds; for the tests only")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address")
    return p


def mode_name(args) -> str:
    """The script's mode: ``"tiny"``, ``"quick"`` or ``"full"``."""
    return "tiny" if args.tiny else "quick" if args.quick else "full"


def run(name: str, base: SystemParameters, points, args) -> list[dict]:
    """A cached sweep into OUTPUT/sweeps/<name>; prints one line per point."""
    folder = OUTPUT / "sweeps" / name
    print(f"sweep {name}: {len(points)} point(s) -> {folder}", flush=True)
    return sweep.run_sweep(base, points, folder, workers=args.workers, scheduler=args.scheduler,
                           on_result=lambda i, row: print("  " + format_row(row), flush=True))


class Clock:
    """Prints the elapsed time and an estimate of the full mode at the end."""

    def __init__(self, script: str, args):
        self.script, self.args, self.started = script, args, time.perf_counter()

    def seconds(self) -> float:
        return time.perf_counter() - self.started

    def done(self, full_estimate_s: float | None, note: str = "") -> None:
        mode = mode_name(self.args)
        print(f"{self.script} ({mode} mode) took {self.seconds():.1f} s")
        if full_estimate_s is not None and mode != "full":
            print(f"estimated full mode: {full_estimate_s / 3600:.2f} h of CPU on "
                  f"{self.args.workers or os.cpu_count()} core(s) ({full_estimate_s:.0f} s){note}")


def estimate_full(rows: list[dict], full_points: int, full_delta: float,
                  workers: int | None) -> float:
    """Wall seconds of a full sweep from the quick rows.

    Seconds per step measured in the quick rows (fresh runs only) times the
    number of steps at ``full_delta`` (same strain reached), spread over the
    workers.  At delta = 1e-5 one step costs about 0.5x a coarse step
    (REPORT.md, measured), which is *not* taken into account: an upper bound.
    """
    fresh = [r for r in rows if r.get("wall_seconds") and r.get("steps")]
    if not fresh:
        return math.nan
    per_step = np.mean([r["wall_seconds"] / r["steps"] for r in fresh])
    strain = np.mean([r["final_strain"] for r in fresh])
    steps = strain / full_delta
    return float(per_step * steps * full_points / max(1, workers or os.cpu_count() or 1))
