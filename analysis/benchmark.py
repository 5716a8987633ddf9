"""The three benchmarks of mdwrinkle in one report.

* :mod:`analysis.bench_steps_vs_scipy`: the quasi-static shrink step against NumPy/SciPy loops;
* :mod:`analysis.bench_whole_runs_vs_lammps`: whole quasi-static runs against LAMMPS CG;
* :mod:`analysis.bench_finite_rate_vs_lammps`: the finite-rate shrink against LAMMPS
  ``fix brownian``.

Each runs alone too (``python -m analysis.NAME``, its own report); this one
runs the parts asked for on the same machine state and writes their sections
into one report.  Two more benchmarks run alone: ``python -m
analysis.paper_cg_benchmark`` (the paper_cg protocol against LAMMPS ``minimize``
with an energy rule) and ``python -m analysis.goals`` (the project's goals,
whole processes against LAMMPS).

Usage, from the repository root::

    .venv/bin/python -m analysis.benchmark --quick        # every part, small sizes
    .venv/bin/python -m analysis.benchmark --tiny         # the test's: every table, in seconds
    .venv/bin/python -m analysis.benchmark                # every part, full sizes
    .venv/bin/python -m analysis.benchmark --parts finite-rate,whole-runs

Writes ``<out>/benchmark.md`` (the tables) and ``<out>/benchmark.json`` (the
raw numbers); ``--out`` defaults to ``$MDWRINKLE_ANALYSIS_OUT`` or
analysis/output.  Timings are wall clock on whatever else the machine runs
(its load average is recorded).
"""

from __future__ import annotations

import analysis.lib.single_thread_blas  # noqa: F401  (before NumPy)

import argparse
import sys
from pathlib import Path

from analysis import bench_finite_rate_vs_lammps, bench_steps_vs_scipy, bench_whole_runs_vs_lammps
from analysis.lib import benchmark_report
from analysis.lib.paths import default_output

#: The parts, in the order they run and are reported.
PARTS = ("steps", "whole-runs", "finite-rate")
TITLE = "Benchmark: quasi-static shrink steps and the finite-rate shrink"


def parts(text: str) -> tuple[str, ...]:
    """``--parts``: comma-separated names of :data:`PARTS`."""
    chosen = tuple(p.strip() for p in text.split(",") if p.strip())
    wrong = [p for p in chosen if p not in PARTS]
    if wrong or not chosen:
        raise argparse.ArgumentTypeError(f"--parts: got {text!r}; accepted: a comma-separated subset of "
                                         + ", ".join(PARTS))
    return chosen


def run(chosen: tuple[str, ...], quick: bool, out: Path, command: str, repeats: int | None = None,
        tiny: bool = False) -> dict:
    """Measure the ``chosen`` parts, write ``out/benchmark.md`` and ``out/benchmark.json``.

    ``tiny``: each part's ``TINY`` settings (the smallest that fill every table; the
    finite-rate part's are its ``QUICK`` ones, a few seconds already)."""
    quick = quick or tiny
    results = benchmark_report.start(command)
    lines = benchmark_report.header(results, TITLE)
    if "steps" in chosen:
        results.update(bench_steps_vs_scipy.measure(bench_steps_vs_scipy.settings_for(quick, repeats, tiny),
                                                    results["platforms"]))
        lines += bench_steps_vs_scipy.markdown_lines(results)
    if "whole-runs" in chosen:
        results["whole_run"] = bench_whole_runs_vs_lammps.measure(
            bench_whole_runs_vs_lammps.TINY if tiny else
            bench_whole_runs_vs_lammps.QUICK if quick else bench_whole_runs_vs_lammps.FULL)
        lines += bench_whole_runs_vs_lammps.markdown_lines(results["whole_run"])
    if "finite-rate" in chosen:
        results["finite_rate"] = bench_finite_rate_vs_lammps.measure(
            bench_finite_rate_vs_lammps.QUICK if quick else bench_finite_rate_vs_lammps.FULL,
            bench_finite_rate_vs_lammps.cpu_platforms(results["platforms"]))
        lines += bench_finite_rate_vs_lammps.markdown_lines(results["finite_rate"])
    benchmark_report.write(results, out, "benchmark", lines)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="every part at its small sizes")
    parser.add_argument("--tiny", action="store_true",
                        help="every part at its smallest sizes: every table filled in seconds (the test's)")
    parser.add_argument("--out", type=Path, default=default_output(),
                        help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output)")
    parser.add_argument("--repeats", type=int, default=None, help="repetitions of each step case")
    parser.add_argument("--parts", type=parts, default=PARTS,
                        help="comma-separated parts to run (default: all): " + ", ".join(PARTS))
    args = parser.parse_args(argv)
    command = "python -m analysis.benchmark " + " ".join(sys.argv[1:] if argv is None else argv)
    run(args.parts, args.quick, args.out, command.strip(), args.repeats, args.tiny)
    return 0


if __name__ == "__main__":
    sys.exit(main())
