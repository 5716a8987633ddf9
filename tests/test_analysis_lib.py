"""analysis.lib and analysis.report_cost in-process: the one table writer, the attribution of
profiled time to parts, the platform probe, and the stepping alone of report_cost."""

from __future__ import annotations

import cProfile
import math
import pstats
import time

import numpy as np
import pytest

from runs import ROOT  # noqa: F401

from analysis import report_cost
from analysis.lib.openmm_platforms import usable_platforms
from analysis.lib.profile_parts import exclusive_times, key_of
from analysis.lib.tables import fmt, fmt_spec, markdown_table
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.shrink_run import ShrinkRun


def test_markdown_table_lines_and_a_row_of_the_wrong_length():
    lines = markdown_table(["a", "b"], [[1, "x"], [2.5, ""]])
    assert lines == ["| a | b |", "|---|---|", "| 1 | x |", "| 2.5 |  |"]
    with pytest.raises(ValueError, match="3 cells, the header 2"):
        markdown_table(["a", "b"], [[1, 2, 3]])


def test_number_formats_mark_what_is_missing():
    assert fmt(math.nan) == fmt(None) == fmt(math.inf) == "n/a" and fmt(1234.5, 2) == "1.2e+03"
    assert fmt_spec(None, ".2f") == fmt_spec(math.nan, ".2f") == "-" and fmt_spec(0.5, ".2f") == "0.50"
    assert fmt_spec(None, "d", missing="None") == "None"


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def inner() -> None:
    _spin(0.02)


def outer() -> None:
    _spin(0.02)
    inner()


def root() -> None:
    outer()
    inner()
    _spin(0.01)


def test_exclusive_times_hand_each_second_to_the_innermost_part():
    """One profile of root -> outer -> inner and root -> inner: with the parts outer and inner,
    inner gets both its calls (its own time, its spinning), outer only its own spinning; with
    root alone as a part, root gets all the profiled time under it."""
    profiler = cProfile.Profile()
    profiler.runcall(root)
    stats = pstats.Stats(profiler).stats
    spent = exclusive_times(stats, {key_of(outer): "outer", key_of(inner): "inner"})
    assert set(spent) == {"outer", "inner"}
    # independently: cumulative times of the two functions, from the same profile
    cumulative = {name: stats[key_of(f)][3] for name, f in (("outer", outer), ("inner", inner))}
    inner_under_outer = stats[key_of(inner)][4][key_of(outer)][3]
    assert spent["inner"] == pytest.approx(cumulative["inner"], rel=1e-9)
    assert spent["outer"] == pytest.approx(cumulative["outer"] - inner_under_outer, rel=1e-9)
    assert spent["inner"] > spent["outer"] > 0
    total = exclusive_times(stats, {key_of(root): "root"})["root"]
    assert total == pytest.approx(stats[key_of(root)][3], rel=1e-9)


def test_usable_platforms_says_why_a_platform_is_not():
    found, skipped = usable_platforms(("Reference", "NoSuchPlatform"))
    assert found == ["Reference"] and skipped == {"NoSuchPlatform": "not installed"}


def test_report_cost_steps_alone_through_the_runs_own_kicks(tmp_path):
    """The stepping alone of report_cost, with its kicks from the public kick_every and
    seeded_noise, reaches the state of the whole run (the dynamics do not depend on the
    reporting); without the kicks it does not."""
    system = system_from_dict({
        "model": {"N": 24, "R0": 3.0, "J": 0.5}, "noise": {"kick_interval": 2e-3},
        "protocol": {"delta": 1e-3, "max_strain": 0.03, "report_every": 4, "trajectory_every": 5,
                     "checkpoint_every": 7, "platform": "Reference"}})
    whole = ShrinkRun(system, tmp_path / "whole")
    whole.run()
    assert whole.kick_every == 2 and whole.step == 30

    def alone(kicks: bool) -> np.ndarray:
        run = ShrinkRun(system, tmp_path / f"alone_{kicks}")
        run.stepper.settle()
        for step in range(1, whole.step + 1):
            run.stepper.advance(run.strain_of(step), report_cost.kick(run, step) if kicks else None)
        return run.stepper.positions

    assert np.array_equal(alone(True), whole.stepper.positions)  # the same operations in the same order
    assert not np.allclose(alone(False), whole.stepper.positions, rtol=0, atol=1e-6)
