"""What detection and reporting cost beside the stepping, in runs of a system.

Two measurements, in-process, of ``system`` (default: the packaged default system):

1. **The share** (the goal's number).  ``--repeats`` pairs, in alternation, of
   a whole run (:meth:`mdwrinkle.runner.shrink_run.ShrinkRun.run`: stepping, state checks,
   detection, every reporter, checkpoints, the final outputs) and of the
   stepping alone (the same stepper advanced through the same looks, nothing
   else).  Their difference is everything that is not stepping, the slowing
   of the stepping itself by the work between its calls included; it is
   given over the stepping-alone time, as the median of the pairs' shares,
   with their range.  The dynamics do not depend on the reporting
   (tests/test_finite_rate.py), so both runs compute the same states.
2. **Where it goes.**  One more run with each part timed in place (the
   stepper's ``advance``, the detector's ``detect``, each reporter's
   ``report``, the radial displacements and the Fourier transforms, the
   defect measures, the energy by term, the state checks, the final
   outputs), each part's own time, less the time of the timed parts inside
   it, as a share of the stepping.  Timing in place costs a little itself;
   the parts then sum to the run loop's time less the stepping, up to the
   loop's own bookkeeping ("the rest").

Usage::

    python analysis/report_cost.py [SYSTEM.toml] [--set KEY=VALUE ...] [--repeats 9]
    python analysis/report_cost.py --quick      # 3 pairs
"""

from __future__ import annotations

import argparse
import collections
import statistics
import tempfile
import time

import mdwrinkle.runner.reporters as reporters_module
import mdwrinkle.runner.shrink_run as run_module
from mdwrinkle.config.overrides import apply_overrides, parse_override
from mdwrinkle.config.schema import SystemParameters, default_system, load_system
from mdwrinkle.runner.shrink_run import ShrinkRun
from mdwrinkle.detect.spectra import ChainSpectrum


def timed(spent: collections.Counter, obj, name: str, label: str,
          _open: list[float] = []) -> None:  # noqa: B006 - the timers' shared stack
    """Replace ``obj.name`` by a wrapper that adds its wall time to ``spent[label]``,
    less the time spent in other timed calls inside it (each second is counted once)."""
    function = getattr(obj, name)

    def wrapper(*args, **kwargs):
        _open.append(0.0)
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            elapsed = time.perf_counter() - start
            inner = _open.pop()
            spent[label] += elapsed - inner
            if _open:
                _open[-1] += elapsed

    setattr(obj, name, wrapper)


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
            stepper.advance(run.strain_of(step), run._kick(step))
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


def breakdown(system: SystemParameters) -> None:
    """Print measurement 2 (module docstring)."""
    spent: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as folder:
        run = ShrinkRun(system, folder)
        timed(spent, run.stepper, "advance", "stepping (advance)")
        timed(spent, run.detector, "detect", "detection")
        timed(spent, ChainSpectrum, "__init__", "radial displacements")
        timed(spent, ChainSpectrum.coefficients, "func", "Fourier transforms, one by one")
        timed(spent, reporters_module, "transform_together", "Fourier transforms of a block")
        timed(spent, reporters_module, "defect_measures", "defect measures of a block")
        timed(spent, run.stepper.engine, "energy_terms", "energy by term")
        timed(spent, run, "finish", "final outputs (finish)")
        timed(spent, run_module, "check_state", "state checks")
        for reporter in run.reporters:
            timed(spent, reporter, "report", type(reporter).__name__)
        start = time.perf_counter()
        run.run()
        total = time.perf_counter() - start
    stepping = spent.pop("stepping (advance)")
    print(f"\nwhere it goes (one run timed in place): run loop {total:.3f} s, "
          f"stepping {stepping:.3f} s")
    for label, seconds in spent.most_common():
        print(f"  {label:32s} {seconds:.3f} s  {100 * seconds / stepping:5.1f} %")
    rest = total - stepping - sum(spent.values())
    print(f"  {'the rest (the loop, the timers)':32s} {rest:.3f} s  {100 * rest / stepping:5.1f} %")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("system", nargs="?", help="system file (default: the packaged default)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--repeats", type=int, default=9, help="pairs of runs (default 9)")
    parser.add_argument("--quick", action="store_true", help="3 pairs")
    args = parser.parse_args()
    system = load_system(args.system) if args.system else default_system()
    system = apply_overrides(system, [parse_override(text) for text in args.set])
    share(system, 3 if args.quick else args.repeats)
    breakdown(system)


if __name__ == "__main__":
    main()
