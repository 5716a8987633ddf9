"""``protocol.kind = "paper_cg"``: the paper's own relaxation.

"After each step, the particle positions ... are adjusted to minimize the
energy, Eq. (sim), using the conjugate gradient method [Numerical Recipes]"
(section "Second Generation Wrinkling").  Here: a shrink of ``delta a2_0``,
then the reference Polak-Ribiere conjugate gradients
(:func:`mdwrinkle.reference.conjugate_gradient`, NumPy only) started from the
previous state and stopped by Numerical Recipes' ``frprmn`` rule on the
energy, ``2 |F_new - F_old| <= ftol (|F_new| + |F_old| + 1e-10)``
(``protocol.ftol``).

That rule stops when one line minimization lowers the energy by less than
``ftol`` relative; near a saddle (the circle past its onset) the energy
changes by ``|lambda| epsilon^2``, far below any ``ftol`` for a round-off
amplitude epsilon, so a loose ``ftol`` leaves the rings short of the minimum
after each step: the paper's relaxation was, in effect, a finite rate.  How
many iterations a step takes is in the ``work`` column of observables.csv.

Default ``ftol = 1e-10``: about 100 ulps of the energy (|F| ~ N J), the
tightest value at which the energy difference is still above its round-off,
i.e. the closest to full relaxation that this rule allows; Numerical Recipes'
own examples use ``ftol`` = 1e-6 .. 1e-8 (looser: fewer iterations).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mdwrinkle import reference
from mdwrinkle.errors import RunFailure
from mdwrinkle.parameters import SystemParameters
from mdwrinkle.steppers.base import StepReport, Stepper, residuals

#: CG iterations allowed per shrink step before the step counts as failed.
MAX_ITERATIONS_PER_STEP = 100_000


class PaperCGStepper(Stepper):
    """Shrink, then Polak-Ribiere CG (NumPy) stopped by ``frprmn``'s rule ``protocol.ftol``."""

    kind = "paper_cg"
    work_unit = "CG iterations"

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        self.ftol = system.protocol.ftol
        self._positions = np.array(start, dtype=float)
        self._failed = self._positions
        self._strain = 0.0

    @property
    def positions(self) -> np.ndarray:
        return self._positions

    @property
    def strain(self) -> float:
        return self._strain

    def energy_terms(self) -> dict[str, float]:
        return reference.energy_terms(self._positions, self.model, self.a2)

    def _relax(self, start: np.ndarray, strain: float) -> StepReport:
        result = reference.conjugate_gradient(start, self.model, self.model.a2_at(strain),
                                              max_iterations=MAX_ITERATIONS_PER_STEP, ftol=self.ftol)
        if not np.all(np.isfinite(result.positions)) or not np.isfinite(result.energy):
            self._failed = result.positions
            raise RunFailure(f"strain {strain:.6g}: the energy or positions became NaN")
        if not result.converged:
            self._failed = result.positions
            raise RunFailure(f"strain {strain:.6g}: CG did not meet ftol = {self.ftol:g} in "
                             f"{MAX_ITERATIONS_PER_STEP} iterations")
        self._positions, self._strain = result.positions, float(strain)
        rms, fmax = residuals(reference.forces(result.positions, self.model, self.a2))
        return StepReport(strain=self._strain, rms_force=rms, max_force=fmax,
                          work=result.iterations)

    def settle(self) -> None:
        """Relax the initial noise at zero strain."""
        self._relax(self._positions, 0.0)

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        start = self._positions if kick is None else self._positions + kick
        return self._relax(start, strain)

    def place(self, positions, strain, previous=None) -> None:
        self._positions, self._strain = np.array(positions, dtype=float), float(strain)

    def failed_positions(self) -> np.ndarray:
        return self._failed

    def state(self) -> dict[str, np.ndarray]:
        return {"positions": self._positions.copy(), "strain": np.array(self._strain)}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self._positions = np.array(state["positions"], dtype=float)
        self._strain = float(state["strain"])

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "ftol": self.ftol,
                "minimizer": "Polak-Ribiere CG (NumPy), Numerical Recipes frprmn stopping rule"}
