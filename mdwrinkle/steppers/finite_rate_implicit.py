"""``protocol.kind = "finite_rate"`` with ``protocol.scheme = "implicit"`` (or ``"auto"``).

The same overdamped flow as :mod:`mdwrinkle.steppers.finite_rate`, stepped
by linearly implicit Euler (:class:`mdwrinkle.implicit.LinearlyImplicitStepper`,
NumPy/SciPy: a banded Cholesky of ``I + dt H`` per step), whose step is set
by the growth rates of the wrinkles, not by the stiff springs: ``dt = 0``
picks :func:`mdwrinkle.implicit.automatic_time_step` (``dt sigma_max = 0.3``),
shortened so that a whole number of steps spans each ``delta`` of strain.
That automatic step is set by the fastest growth rate of the circle at
``max_strain``, so two runs that differ only in ``max_strain`` take different
steps (and noise realizations): set ``protocol.dt`` to compare them step for
step.
Its noise stream is NumPy's (``PCG64(noise.seed)``), not OpenMM's, so the
two schemes give different realizations of the same physics.

Shorter steps where the wrinkles outgrow the step.  The automatic step is set
by the circle's growth rates; a fold after the first generation can grow
faster, until ``dt`` times its rate reaches 1 and ``I + dt H`` stops being
positive definite.  The interval of strain where that happens is then redone
from its start with half the step (and the rest of the run keeps it), up to
:data:`MAX_HALVINGS` times; ``summary.json`` ``stepper.dt_reductions`` lists
where.  The noise stream continues, so the run stays reproducible and a
resumed run is bit-identical.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from mdwrinkle import implicit, reference
from mdwrinkle.errors import RunFailure
from mdwrinkle.parameters import SystemParameters
from mdwrinkle.steppers.base import StepReport, Stepper, residuals
from mdwrinkle.steppers.finite_rate import (
    FiniteRateStepper, OverdampedStepper, requested_time_step, time_grid,
)


#: Refactor ``I + dt H`` every this many steps: measured to move no event by more
#: than 0.0002 of strain against every step, at about half the cost per step
#: (analysis/BENCHMARK.md, issue 12).
JACOBIAN_EVERY = 5

#: Times the step may be halved where ``I + dt H`` loses positive definiteness.
MAX_HALVINGS = 8


class ImplicitFiniteRateStepper(OverdampedStepper):
    """Linearly implicit Euler for the finite-rate shrink (see the module docstring)."""

    scheme = "implicit"
    integrator_name = "linearly implicit Euler (NumPy/SciPy banded Cholesky)"

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        wanted = requested_time_step(system)
        dt, steps_per_delta = time_grid(system, wanted)
        self.dt_reductions: list[dict[str, float]] = []
        self._segment(0.0, dt, steps_per_delta, start, rng_state=None)

    def _segment(self, strain: float, dt: float, steps_per_delta: int, positions: np.ndarray,
                 rng_state) -> None:
        """Start an engine at ``strain`` (a point of the run's grid) with step ``dt``."""
        p = self.system.protocol
        self.dt, self.steps_per_delta = dt, int(steps_per_delta)
        self.rate_dt = p.delta / self.steps_per_delta
        self.segment_start = float(strain)
        self.engine = implicit.LinearlyImplicitStepper(
            self.model, positions, rate=p.rate, dt=dt, temperature=self.system.noise.temperature,
            seed=self.system.noise.seed, jacobian_every=JACOBIAN_EVERY, strain_offset=strain)
        if rng_state is not None:
            state = self.engine.state()
            state["rng_state"] = rng_state
            self.engine.restore(state)
        self._positions = self.engine.positions

    @property
    def positions(self) -> np.ndarray:
        return self._positions

    @property
    def strain(self) -> float:
        return self.engine.strain

    @property
    def time(self) -> float:
        return self.strain / self.system.protocol.rate

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        self.refuse_kick(kick)
        before, work = self.engine.state(), 0
        while True:
            steps = max(0, int(round((strain - self.segment_start) / self.rate_dt)) - self.engine.step)
            try:
                self.engine.advance(steps)
                work += steps
                break
            except RunFailure:
                if len(self.dt_reductions) >= MAX_HALVINGS:
                    raise
                start = self.strain_of(before)
                self.dt_reductions.append({"strain": start, "dt": self.dt / 2})
                self._segment(start, self.dt / 2, 2 * self.steps_per_delta,
                              np.array(before["positions"]), before["rng_state"])
                before = self.engine.state()
        self._positions = self.engine.positions
        rms, fmax = residuals(reference.forces(self._positions, self.model, self.a2))
        return StepReport(strain=self.strain, rms_force=rms, max_force=fmax, work=work)

    def strain_of(self, state: dict[str, np.ndarray]) -> float:
        """Strain of an engine state of the current segment."""
        return self.segment_start + self.rate_dt * int(state["step"])

    def place(self, positions, strain, previous=None) -> None:
        self._segment(float(strain), self.dt, self.steps_per_delta, np.array(positions, dtype=float),
                      self.engine.state()["rng_state"])

    def state(self) -> dict[str, np.ndarray]:
        return {**self.engine.state(),
                "segment": np.array([self.segment_start, self.dt, self.steps_per_delta]),
                "dt_reductions": np.array(json.dumps(self.dt_reductions))}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        start, dt, steps_per_delta = (float(v) for v in state["segment"])
        self.dt_reductions = json.loads(str(state["dt_reductions"]))
        self._segment(start, dt, int(steps_per_delta), np.array(state["positions"]), None)
        self.engine.restore({k: v for k, v in state.items() if k not in ("segment", "dt_reductions")})
        self._positions = self.engine.positions

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "jacobian_every": JACOBIAN_EVERY,
                "dt_reductions": self.dt_reductions}


def finite_rate_stepper(system: SystemParameters, start: np.ndarray) -> Stepper:
    """The finite-rate stepper of ``protocol.scheme``: explicit (OpenMM) or implicit."""
    if system.protocol.scheme in ("implicit", "auto"):
        return ImplicitFiniteRateStepper(system, start)
    return FiniteRateStepper(system, start)
