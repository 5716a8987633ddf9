"""``protocol.kind = "paper_cg"``: the paper's own relaxation, Numerical Recipes' ``frprmn``.

"After each step, the particle positions ... are adjusted to minimize the
energy, Eq. (sim), using the conjugate gradient method [Numerical Recipes]"
(section "Second Generation Wrinkling").  Here: a shrink of ``delta a2_0``,
then the book's ``frprmn`` (:mod:`mdwrinkle.protocols.paper_cg.numerical_recipes`, a
transcription routine by routine) started from the previous state: Polak-Ribiere
directions, one line minimization along each, stopped by the energy rule
``2 |F_new - F_old| <= ftol (|F_new| + |F_old| + 1e-10)`` (``protocol.ftol``).
Energies and gradients come from the run's engine; along a line, the energy
is by default the closed form of :mod:`mdwrinkle.model.line_energy` (the same
function of the step length to round-off, at a fraction of the cost).

The choices, all keys of ``[protocol]``:

``line_search = "linmin"`` (default) or ``"dlinmin"``
    The book's ``frprmn`` listing calls ``linmin`` (``mnbrak`` + ``brent``,
    energies only, ``TOL = 2e-4``); ``dlinmin`` (``dbrent``, with the
    directional derivative) is offered beside it as "a variant" one swaps in
    by hand.  A paper that cites the book for "the conjugate gradient
    method" most likely ran the routine as printed: ``linmin``.
``itmax = 200`` and ``at_itmax = "continue"`` (defaults)
    The book's ``ITMAX = 200``; past it the book calls ``nrerror`` (stop).
    The paper's runs went on past their collapses, so either its ``ITMAX``
    was larger or its loop went on; ``"continue"`` starts the next shrink
    step where the CG stopped (a collapse is then spread over several
    steps), ``"stop"`` fails the run at that step.  Either way the step's
    iterations are its ``work`` in observables.csv (a stopped step gets its
    row; ``report_every = 1`` records every step), and the summary's
    ``stepper`` counts the steps that reached ``itmax``, the most iterations
    of a step and the total.
no symmetry-breaking kicks (``noise.symmetry_breaking = "auto"`` means ``"initial"`` here)
    The paper perturbs nothing beyond its start and round-off; ``"kick"``
    remains available and is then stated in the summary's ``conventions``.

That stopping rule ends when one line minimization lowers the energy by
less than ``ftol`` relative; near a saddle (the circle past its onset) the
energy changes by ``|lambda| epsilon^2``, far below any ``ftol`` for a
round-off amplitude epsilon, so a loose ``ftol`` leaves the rings short of
the minimum after each step: the paper's relaxation was, in effect, a finite
rate.  Default ``ftol = 1e-10``: about 100 ulps of the energy (|F| ~ N J),
the tightest value at which the energy difference is still above its
round-off; the book's own examples use 1e-6 .. 1e-8 (looser: fewer iterations).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mdwrinkle.errors import RunFailure
from mdwrinkle.protocols.paper_cg.numerical_recipes import LineSearchError, frprmn
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.model.line_energy import RingLine
from mdwrinkle.protocols.stepper import StepReport, Stepper, residuals


class PaperCGStepper(Stepper):
    """Shrink, then the book's ``frprmn`` (``protocol.line_search``, ``ftol``, ``itmax``)."""

    kind = "paper_cg"
    work_unit = "CG iterations"
    default_symmetry_breaking = "initial"

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        p = system.protocol
        self.ftol, self.itmax, self.at_itmax = p.ftol, p.itmax, p.at_itmax
        self.line_search, self.line_energy = p.line_search, p.line_energy
        self._positions = np.array(start, dtype=float)
        self._failed = self._positions
        self._strain = 0.0
        self.steps_at_itmax = 0
        self.first_strain_at_itmax: float | None = None
        self.most_iterations = 0
        self.total_iterations = 0

    @property
    def positions(self) -> np.ndarray:
        return self._positions

    @property
    def strain(self) -> float:
        return self._strain

    def energy_terms(self) -> dict[str, float]:
        return self.engine.energy_terms(self._positions, self.a2)

    def _minimize(self, start: np.ndarray, a2: float):
        """``frprmn`` from ``start`` at inner rest length ``a2``."""
        engine = self.engine

        def func(x):
            return engine.energy(x, a2)

        def dfunc(x):
            return -engine.forces(x, a2)

        energy, forces = engine.energy_and_forces(start, a2)
        line = RingLine(self.model, a2).line(dfunc) if self.line_energy == "closed_form" else None
        return frprmn(start, func, dfunc, self.ftol, itmax=self.itmax,
                      line_search=self.line_search, line=line, start=(energy, -forces))

    def _relax(self, start: np.ndarray, strain: float, may_stop: bool = True) -> StepReport:
        a2 = self.model.a2_at(strain)
        try:
            result = self._minimize(start, a2)
        except LineSearchError as exc:
            self._failed = start
            raise RunFailure(f"strain {strain:.6g}: {exc}") from exc
        if not np.all(np.isfinite(result.p)) or not np.isfinite(result.fret):
            self._failed = result.p
            raise RunFailure(f"strain {strain:.6g}: the energy or positions became NaN")
        rms, fmax = residuals(self.engine.forces(result.p, a2))
        report = StepReport(strain=float(strain), rms_force=rms, max_force=fmax,
                            work=result.iterations)
        self.most_iterations = max(self.most_iterations, result.iterations)
        self.total_iterations += result.iterations
        if not result.converged:
            self.steps_at_itmax += 1
            if self.first_strain_at_itmax is None:
                self.first_strain_at_itmax = float(strain)
        self._positions, self._strain = result.p, float(strain)
        if not result.converged and self.at_itmax == "stop" and may_stop:
            # the run ends here, holding where the CG stopped (its observables row says so)
            self._failed = result.p
            raise RunFailure(f"strain {strain:.6g}: frprmn reached itmax = {self.itmax} "
                             f"iterations without meeting ftol = {self.ftol:g} "
                             "(protocol.at_itmax = 'stop')", step_report=report)
        return report

    def settle(self) -> None:
        """Relax the initial noise at zero strain (goes on at ``itmax`` whatever ``at_itmax``
        says: it is no shrink step)."""
        self._relax(self._positions, 0.0, may_stop=False)

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        start = self._positions if kick is None else self._positions + kick
        return self._relax(start, strain)

    def place(self, positions, strain, previous=None) -> None:
        self._positions, self._strain = np.array(positions, dtype=float), float(strain)

    def failed_positions(self) -> np.ndarray:
        return self._failed

    def state(self) -> dict[str, np.ndarray]:
        return {"positions": self._positions.copy(), "strain": np.array(self._strain),
                "itmax_counts": np.array([self.steps_at_itmax, self.most_iterations,
                                          self.total_iterations]),
                "first_strain_at_itmax": np.array(np.nan if self.first_strain_at_itmax is None
                                                  else self.first_strain_at_itmax)}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self._positions = np.array(state["positions"], dtype=float)
        self._strain = float(state["strain"])
        if "itmax_counts" in state:
            self.steps_at_itmax, self.most_iterations, self.total_iterations = (
                int(v) for v in state["itmax_counts"])
            first = float(state["first_strain_at_itmax"])
            self.first_strain_at_itmax = None if np.isnan(first) else first

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), **self.engine.describe(), "ftol": self.ftol, "line_search": self.line_search,
                "line_energy": self.line_energy,
                "itmax": self.itmax, "at_itmax": self.at_itmax,
                "steps_at_itmax": self.steps_at_itmax,
                "first_strain_at_itmax": self.first_strain_at_itmax,
                "most_iterations_in_a_step": self.most_iterations,
                "total_iterations": self.total_iterations,
                "minimizer": f"Numerical Recipes frprmn (Polak-Ribiere) with {self.line_search} "
                             "(mdwrinkle.protocols.paper_cg.numerical_recipes)"}
