"""Small runs that several test modules read (made once per module by tests/conftest.py)."""

from pathlib import Path

import mdwrinkle
from mdwrinkle.cli import main
from mdwrinkle.config.overrides import apply_overrides

#: A small quasi-static system that wrinkles (s_c = 0.0152, first generation ~0.016); ~1 s.
TINY = ["model.N=24", "model.R0=3.0", "model.J=0.01", "model.bending=neighbor",
        "protocol.kind=quasistatic", "protocol.delta=1e-3", "protocol.max_strain=0.025",
        "protocol.report_every=5", "protocol.trajectory_every=5", "protocol.checkpoint_every=10"]


def sets(texts):
    """``--set`` options for each ``KEY=VALUE`` of ``texts``."""
    return [arg for text in texts for arg in ("--set", text)]


def wrinkling_quasistatic_run(folder: Path) -> Path:
    """:data:`TINY` run by ``mdwrinkle run`` into ``folder`` (no plots); returns ``folder``."""
    assert main(["run", *sets(TINY), "--out", str(folder), "--quiet", "--no-plots"]) == 0
    return folder


#: A small finite-rate system (the default one, smaller): s_c = 0.0592 (n = 15), a first
#: generation near s = 0.09 and a breakdown near 0.11; about 2 s.
SMALL = {"model.N": 48, "model.R0": 6.0, "protocol.max_strain": 0.12,
         "protocol.report_every": 5, "protocol.trajectory_every": 10,
         "protocol.checkpoint_every": 40}


def small_system(**more):
    """The default system with :data:`SMALL` (and ``more``) set."""
    return apply_overrides(mdwrinkle.default_system(), {**SMALL, **more})


class EveryTen:
    """A reporter in OpenMM's tuple shape, asking for the energy."""

    on_events = False

    def __init__(self):
        self.states = []

    def describeNextReport(self, run):  # noqa: N802
        return (10 - run.currentStep % 10, True, False, False, True)

    def report(self, run, state):
        self.states.append(state)


class DictShape:
    """OpenMM >= 8.1's dict shape, no energy, and reports at events too."""

    on_events = True

    def __init__(self):
        self.steps = []

    def describeNextReport(self, run):  # noqa: N802
        return {"steps": 25 - run.currentStep % 25, "energy": False}

    def report(self, run, state):
        assert state.energy is None
        self.steps.append((state.step, dict(state.events)))


def finite_rate_run_with_reporters(folder: Path):
    """:func:`small_system` run into ``folder`` with an :class:`EveryTen` and a
    :class:`DictShape` reporter; returns ``(run, every_ten, dict_shape, folder)``."""
    run = mdwrinkle.ShrinkRun(small_system(), folder)
    every_ten, dict_shape = EveryTen(), DictShape()
    run.reporters.append(every_ten)
    run.reporters += [dict_shape]
    run.run()
    return run, every_ten, dict_shape, folder
