"""What detection and reporting cost beside the stepping, in one run of a system.

Runs ``system`` (default: the packaged default system) in-process with
:class:`mdwrinkle.run.ShrinkRun`, timing its stepper's ``advance``, the event
detector's ``detect`` and each reporter's ``report`` separately, and prints
each as a share of the stepping time.

Usage::

    python analysis/report_cost.py [SYSTEM.toml] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import collections
import tempfile
import time

from mdwrinkle.configuration import apply_overrides, parse_override
from mdwrinkle.parameters import default_system, load_system
from mdwrinkle.run import ShrinkRun


def timed(spent: collections.Counter, obj, name: str, label: str) -> None:
    """Replace ``obj.name`` by a wrapper that adds its wall time to ``spent[label]``."""
    function = getattr(obj, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            spent[label] += time.perf_counter() - start

    setattr(obj, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("system", nargs="?", help="system file (default: the packaged default)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    system = load_system(args.system) if args.system else default_system()
    system = apply_overrides(system, [parse_override(text) for text in args.set])
    spent: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as folder:
        run = ShrinkRun(system, folder)
        timed(spent, run.stepper, "advance", "stepping (advance)")
        timed(spent, run.detector, "detect", "detection")
        for reporter in run.reporters:
            timed(spent, reporter, "report", type(reporter).__name__)
        start = time.perf_counter()
        run.run()
        total = time.perf_counter() - start
    stepping = spent.pop("stepping (advance)")
    print(f"run loop {total:.3f} s, stepping {stepping:.3f} s")
    for label, seconds in spent.most_common():
        print(f"  {label:24s} {seconds:.3f} s  {100 * seconds / stepping:5.1f} % of the stepping")
    print(f"  {'all but the stepping':24s} {total - stepping:.3f} s  "
          f"{100 * (total - stepping) / stepping:5.1f} % of the stepping")


if __name__ == "__main__":
    main()
