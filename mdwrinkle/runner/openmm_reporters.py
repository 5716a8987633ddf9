"""Reporters that users append to a run, in the shape of OpenMM's ``app`` reporters.

A run's :attr:`mdwrinkle.runner.shrink_run.ShrinkRun.reporters` is a :class:`ReporterList`:
besides the run's own :class:`~mdwrinkle.runner.reporters.Reporter` objects it takes
any object with OpenMM's two methods::

    class StrainPrinter:
        def describeNextReport(self, run):
            # steps until the next report; more entries (OpenMM's positions,
            # velocities, forces, energy flags) are allowed; energy is the 5th
            steps = 10 - run.currentStep % 10
            return (steps, True, False, False, True)

        def report(self, run, state):
            print(state.step, state.strain, state.energy)

    run = mdwrinkle.ShrinkRun(system, "runs/mine")
    run.reporters.append(StrainPrinter())
    run.run()

Such an object is wrapped in a :class:`OpenMMStyleReporter` when it is added.
Its ``run`` argument is the run's :class:`~mdwrinkle.runner.view.RunView`
(``currentStep``, ``strain``, ``positions``, ``system``, ``events``, ...),
as OpenMM hands its reporters the ``Simulation``; at each report it also
receives a :class:`RunState`.  OpenMM >= 8.1's dict form of
``describeNextReport`` (``{"steps": 10, "energy": True, ...}``) is accepted
too.  A user reporter reports on its schedule only; with an attribute
``on_events = True`` also at each step where an event fired.  It is not
checkpointed: after a resume it is asked again for its next report.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from mdwrinkle.runner.reporters import Reporter

if TYPE_CHECKING:  # pragma: no cover
    from mdwrinkle.runner.view import RunView

__all__ = ["OpenMMStyleReporter", "ReporterList", "RunState"]

#: Index of the energy flag in OpenMM's tuple form of ``describeNextReport``
#: (steps, positions, velocities, forces, energy, ...).
ENERGY_FLAG = 4


@dataclass(frozen=True)
class RunState:
    """The state of a run handed to a user reporter (OpenMM's ``State``, for the rings).

    Attributes
    ----------
    step : int
        Run step k (strain k delta).
    strain : float
        s = 1 - a2/a2_0.
    a2 : float
        Rest length of the inner springs.
    time : float
        finite_rate: time since zero strain; nan for the other protocols.
    positions : ndarray, shape (2N, 2)
        Outer chain first (paper's dimensionless units).
    energy : float or None
        Total energy F of Eq. (sim), paper's convention; None unless the
        reporter asked for it (see :class:`OpenMMStyleReporter`).
    energy_terms : dict or None
        Its terms (bending, outer_springs, inner_springs, rungs), with ``energy``.
    events : dict
        The events fired so far, ``{name: strain}``.
    """

    step: int
    strain: float
    a2: float
    time: float
    positions: np.ndarray
    energy: float | None = None
    energy_terms: dict[str, float] | None = None
    events: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of(cls, run: "RunView", with_energy: bool) -> "RunState":
        """The state ``run`` holds now (its energy evaluated only if ``with_energy``)."""
        terms = run.energy_terms() if with_energy else None
        return cls(step=run.step, strain=run.strain, a2=run.a2, time=float(run.time),
                   positions=run.positions,
                   energy=None if terms is None else float(sum(terms.values())),
                   energy_terms=terms,
                   events={k: v["strain"] for k, v in run.events.items()})


def _describe(description: Any) -> tuple[int, bool]:
    """``(steps, wants energy)`` of OpenMM's tuple or dict form of ``describeNextReport``."""
    if isinstance(description, dict):
        steps, energy = description.get("steps"), bool(description.get("energy", False))
    else:
        items = tuple(description) if isinstance(description, (tuple, list)) else (description,)
        steps = items[0] if items else None
        energy = len(items) > ENERGY_FLAG and bool(items[ENERGY_FLAG])
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"describeNextReport: steps until the next report must be an integer "
                         f">= 1, got {steps!r}")
    return int(steps), energy


class OpenMMStyleReporter(Reporter):
    """A :class:`~mdwrinkle.runner.reporters.Reporter` made of an object with OpenMM's
    ``describeNextReport(run)`` and ``report(run, state)``; ``run`` is the
    :class:`~mdwrinkle.runner.view.RunView` it is asked about."""

    name = "user"
    on_events = False

    def __init__(self, target: Any, run: "RunView", index: int):
        super().__init__(1)
        self.target, self.run = target, run
        self.name = f"user{index}"
        self.on_events = bool(getattr(target, "on_events", False))
        self._energy = False

    def next_report(self, step: int) -> int:
        steps, self._energy = _describe(self.target.describeNextReport(self.run))
        return step + steps

    def report(self, run, step_report) -> None:
        self.target.report(run, RunState.of(run, self._energy))


class ReporterList(list):
    """The reporters of a run: :class:`~mdwrinkle.runner.reporters.Reporter` objects as they are,
    other objects wrapped in an :class:`OpenMMStyleReporter` when added, each asked
    about ``run`` (the run's :class:`~mdwrinkle.runner.view.RunView`).

    Raises
    ------
    TypeError
        For an object that is neither a Reporter nor has ``describeNextReport``
        and ``report``.
    """

    def __init__(self, run: "RunView", reporters: Iterable = ()):
        super().__init__()
        self.run = run
        self._added = 0
        self.extend(reporters)

    def _wrap(self, reporter: Any) -> Reporter:
        if isinstance(reporter, Reporter):
            return reporter
        if not (callable(getattr(reporter, "describeNextReport", None))
                and callable(getattr(reporter, "report", None))):
            raise TypeError(f"{type(reporter).__name__} is not a reporter: it needs "
                            "describeNextReport(run) and report(run, state) (OpenMM's shape), "
                            "or to be a mdwrinkle.runner.reporters.Reporter")
        self._added += 1
        return OpenMMStyleReporter(reporter, self.run, self._added)

    def append(self, reporter: Any) -> None:
        super().append(self._wrap(reporter))

    def insert(self, index: int, reporter: Any) -> None:
        super().insert(index, self._wrap(reporter))

    def extend(self, reporters: Iterable) -> None:
        super().extend(self._wrap(r) for r in reporters)

    def __iadd__(self, reporters: Iterable) -> "ReporterList":
        self.extend(reporters)
        return self

    def __setitem__(self, index, value) -> None:
        if isinstance(index, slice):
            super().__setitem__(index, [self._wrap(r) for r in value])
        else:
            super().__setitem__(index, self._wrap(value))
