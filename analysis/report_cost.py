"""What detection and reporting cost beside the stepping, in runs of a system.

Two measurements, in-process, of ``system`` (default: the packaged default system),
through the package's public API only (nothing of mdwrinkle is replaced or patched):

1. **The share** (the goal's number).  ``--repeats`` pairs, in alternation, of
   a whole run (:meth:`mdwrinkle.runner.shrink_run.ShrinkRun.run`: stepping, state checks,
   detection, every reporter, checkpoints, the final outputs) and of the
   stepping alone (the same run's stepper advanced through the same looks with
   the same kicks, :func:`kick`, nothing else).  Their difference is everything
   that is not stepping, the slowing of the stepping itself by the work between
   its calls included; it is given over the stepping-alone time, as the median
   of the pairs' shares, with their range.  The dynamics do not depend on the
   reporting (tests/test_finite_rate.py), so both runs compute the same states.
2. **Where it goes.**  One more whole run under :mod:`cProfile`; the time is
   attributed by function (:func:`analysis.lib.profile_parts.exclusive_times`)
   to the parts (the stepper's ``advance``, the detector's ``detect``, each
   reporter's ``report``, the radial displacements and the Fourier transforms,
   the defect measures, the energy by term, the state checks, the final
   outputs), each part's own time, less the time of the parts inside it, as a
   share of the stepping.  The profiler costs time itself, more in Python than
   in compiled code, so the shares of measurement 2 are of the profiled run; the
   parts then sum to the run loop's time less the stepping, up to the loop's own
   bookkeeping ("the rest").

Usage, from the repository root::

    python -m analysis.report_cost [SYSTEM.toml] [--set KEY=VALUE ...] [--repeats 9]
    python -m analysis.report_cost --quick      # 3 pairs
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import tempfile
import time

import numpy as np

from analysis.lib.profile_parts import exclusive_times, key_of
from mdwrinkle.config.overrides import apply_overrides, parse_override
from mdwrinkle.config.schema import SystemParameters, default_system, load_system
from mdwrinkle.detect.spectra import ChainSpectrum, defect_measures, transform_together
from mdwrinkle.model.geometry import seeded_noise
from mdwrinkle.runner.checks import check_state
from mdwrinkle.runner.shrink_run import ShrinkRun

#: The label of the stepping among the parts.
STEPPING = "stepping (advance)"


def kick(run: ShrinkRun, step: int) -> np.ndarray | None:
    """The kick the run gives at ``step``: every ``run.kick_every`` steps (None: the run takes
    none), ``noise.kick_amplitude`` RMS, draw ``step`` of ``noise.seed``."""
    if run.kick_every is None or step % run.kick_every:
        return None
    noise = run.system.noise
    return seeded_noise(2 * run.system.model.N, noise.kick_amplitude, noise.seed, draw=step)


def whole_run(system: SystemParameters) -> tuple[float, int]:
    """Wall time of :meth:`ShrinkRun.run` in a fresh folder, and the steps it took."""
    with tempfile.TemporaryDirectory() as folder:
        run = ShrinkRun(system, folder)
        start = time.perf_counter()
        run.run()
        return time.perf_counter() - start, run.step


def stepping_alone(system: SystemParameters, steps: int) -> float:
    """Wall time of the same run's stepper advanced through ``steps`` looks, nothing else."""
    with tempfile.TemporaryDirectory() as folder:
        run = ShrinkRun(system, folder)
        stepper = run.stepper
        start = time.perf_counter()
        stepper.settle()  # as ShrinkRun.run does first
        for step in range(1, steps + 1):
            stepper.advance(run.strain_of(step), kick(run, step))
        return time.perf_counter() - start


def share(system: SystemParameters, repeats: int) -> None:
    """Print measurement 1 (module docstring)."""
    wholes, alones = [], []
    for _ in range(repeats):
        whole, steps = whole_run(system)
        wholes.append(whole)
        alones.append(stepping_alone(system, steps))
    shares = sorted(100 * (w - a) / a for w, a in zip(wholes, alones))
    fastest = 100 * (min(wholes) - min(alones)) / min(alones)
    print(f"{repeats} pairs of {steps} looks: whole run {statistics.median(wholes):.3f} s, "
          f"stepping alone {statistics.median(alones):.3f} s (medians)")
    print(f"detection and reporting: {statistics.median(shares):.1f} % of the stepping "
          f"(median of the pairs; range {shares[0]:.1f} .. {shares[-1]:.1f} %); "
          f"{fastest:.1f} % between the fastest of each")


def parts_of(run: ShrinkRun) -> dict:
    """The parts of measurement 2: pstats key -> label."""
    parts = {key_of(type(run.stepper).advance): STEPPING,
             key_of(type(run.detector).detect): "detection",
             key_of(ChainSpectrum.__init__): "radial displacements",
             key_of(ChainSpectrum.__dict__["coefficients"]): "Fourier transforms, one by one",
             key_of(transform_together): "Fourier transforms of a block",
             key_of(defect_measures): "defect measures of a block",
             key_of(type(run.stepper.engine).energy_terms): "energy by term",
             key_of(ShrinkRun.finish): "final outputs (finish)",
             key_of(check_state): "state checks"}
    for reporter in run.reporters:
        parts.setdefault(key_of(type(reporter).report), type(reporter).__name__)
    return parts


def breakdown(system: SystemParameters) -> None:
    """Print measurement 2 (module docstring)."""
    with tempfile.TemporaryDirectory() as folder:
        run = ShrinkRun(system, folder)
        parts = parts_of(run)
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.runcall(run.run)
        total = time.perf_counter() - start
    spent = exclusive_times(pstats.Stats(profiler).stats, parts)
    stepping = spent.pop(STEPPING, 0.0)
    print(f"\nwhere it goes (one run under cProfile): run loop {total:.3f} s, "
          f"stepping {stepping:.3f} s")
    for label, seconds in sorted(spent.items(), key=lambda item: -item[1]):
        print(f"  {label:32s} {seconds:.3f} s  {100 * seconds / stepping:5.1f} %")
    rest = total - stepping - sum(spent.values())
    print(f"  {'the rest (loop, profiler)':32s} {rest:.3f} s  {100 * rest / stepping:5.1f} %")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("system", nargs="?", help="system file (default: the packaged default)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--repeats", type=int, default=9, help="pairs of runs (default 9)")
    parser.add_argument("--quick", action="store_true", help="3 pairs")
    args = parser.parse_args(argv)
    system = load_system(args.system) if args.system else default_system()
    system = apply_overrides(system, [parse_override(text) for text in args.set])
    share(system, 3 if args.quick else args.repeats)
    breakdown(system)


if __name__ == "__main__":
    main()
