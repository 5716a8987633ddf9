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
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mdwrinkle import implicit, reference
from mdwrinkle.parameters import SystemParameters
from mdwrinkle.steppers.base import StepReport, Stepper, residuals
from mdwrinkle.steppers.finite_rate import FiniteRateStepper, time_grid


#: Refactor ``I + dt H`` every this many steps: measured to move no event by more
#: than 0.0002 of strain against every step, at about half the cost per step
#: (analysis/BENCHMARK.md, issue 12).
JACOBIAN_EVERY = 5


class ImplicitFiniteRateStepper(Stepper):
    """Linearly implicit Euler for the finite-rate shrink (see the module docstring)."""

    kind = "finite_rate"
    work_unit = "time steps"
    takes_kicks = False

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        p = system.protocol
        wanted = p.dt if p.dt > 0 else implicit.automatic_time_step(system.model, p.rate, p.max_strain)
        self.dt, self.steps_per_delta = time_grid(system, wanted)
        self.rate_dt = p.delta / self.steps_per_delta
        self.engine = implicit.LinearlyImplicitStepper(
            system.model, start, rate=p.rate, dt=self.dt, temperature=system.noise.temperature,
            seed=system.noise.seed, jacobian_every=JACOBIAN_EVERY)
        self._positions = self.engine.positions

    @property
    def positions(self) -> np.ndarray:
        return self._positions

    @property
    def strain(self) -> float:
        return self.engine.strain

    @property
    def time(self) -> float:
        return self.engine.step * self.dt

    def energy_terms(self) -> dict[str, float]:
        return reference.energy_terms(self._positions, self.model, self.a2)

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        if kick is not None:
            raise ValueError("finite_rate takes no kicks: its noise is noise.temperature")
        steps = int(round(strain / self.rate_dt)) - self.engine.step
        self.engine.advance(max(0, steps))
        self._positions = self.engine.positions
        rms, fmax = residuals(reference.forces(self._positions, self.model, self.a2))
        return StepReport(strain=self.strain, rms_force=rms, max_force=fmax, work=max(0, steps))

    def place(self, positions, strain, previous=None) -> None:
        state = {k: v for k, v in self.engine.state().items()
                 if k not in ("factor_positions", "factor_step")}  # refactor at the new state
        state["positions"] = np.array(positions, dtype=float)
        state["step"] = np.array(int(round(strain / self.rate_dt)), dtype=np.int64)
        self.engine.restore(state)
        self._positions = self.engine.positions

    def state(self) -> dict[str, np.ndarray]:
        return self.engine.state()

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.engine.restore(state)
        self._positions = self.engine.positions

    def describe(self) -> dict[str, Any]:
        p = self.system.protocol
        return {**super().describe(), "scheme": "implicit", "dt": self.dt,
                "dt_requested": p.dt if p.dt > 0 else "automatic",
                "steps_per_delta": self.steps_per_delta, "rate": p.rate,
                "temperature": self.system.noise.temperature,
                "jacobian_every": JACOBIAN_EVERY,
                "integrator": "linearly implicit Euler (NumPy/SciPy banded Cholesky)"}


def finite_rate_stepper(system: SystemParameters, start: np.ndarray) -> Stepper:
    """The finite-rate stepper of ``protocol.scheme``: explicit (OpenMM) or implicit."""
    if system.protocol.scheme in ("implicit", "auto"):
        return ImplicitFiniteRateStepper(system, start)
    return FiniteRateStepper(system, start)
