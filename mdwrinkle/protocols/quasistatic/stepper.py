"""``protocol.kind = "quasistatic"``: shrink a2 by ``delta a2_0``, then minimize.

The paper's loop (section "Second Generation Wrinkling": "after each step,
the particle positions ... are adjusted to minimize the energy, Eq. (sim)"),
relaxed to a stated residual force by damped Newton or L-BFGS
(:class:`mdwrinkle.protocols.quasistatic.relaxation.QuasiStaticRelaxer`) on the run's engine
(:mod:`mdwrinkle.model.engine`).  This is the limit of
zero shrink rate: every state is a local minimum of Eq. (sim).

Tolerance.  A circular state that has become unstable sits on a saddle; a
minimizer started on it feels a force ``|lambda| epsilon`` along the unstable
mode, which must exceed the tolerance before it follows the mode.  So the
automatic tolerance (:func:`automatic_tolerance`) is tied to the force of a
paper-sized step, not to ``delta``, and the run's kicks
(``noise.symmetry_breaking = "kick"``) give the unstable mode an amplitude
that makes the run leave the saddle within one kick interval.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer
from mdwrinkle.protocols.quasistatic.softmode import SoftMode, unstable_mode
from mdwrinkle.theory.stability import circular_equilibrium
from mdwrinkle.protocols.stepper import StepReport, Stepper

#: The paper's typical shrink step, delta a2 / a2_0 = 1e-5.
PAPER_DELTA = 1e-5

#: Lowest automatic tolerance (RMS force): OpenMM's L-BFGS, whose line search
#: works on energies, stalls at RMS forces of 1.3e-8 .. 3.4e-8 for N = 200 ..
#: 10^4 with the Fig. 5 constants (analysis/BENCHMARK.md).
TOLERANCE_FLOOR = 5e-8


def automatic_tolerance(system: SystemParameters) -> float:
    """RMS-force tolerance of a step (``protocol.tolerance``, or automatic).

    Automatic: ``tolerance_factor`` times ``2 V2 a2_0 * 1e-5``, the force that a
    shrink step of the paper's size (delta = 1e-5) applies to an inner
    particle.  It does not grow with delta: a looser tolerance would also let
    an unstable circular state sit longer on its saddle (the force along the
    unstable mode must exceed the tolerance before the minimizer follows it).
    It is never below :data:`TOLERANCE_FLOOR`: a2_0 falls as 1/N, and the
    bare value drops below what OpenMM's L-BFGS reaches from N ~ 2000 on.
    """
    p, m = system.protocol, system.model
    if p.tolerance > 0:
        return p.tolerance
    return max(TOLERANCE_FLOOR, p.tolerance_factor * 2.0 * m.V2 * PAPER_DELTA * m.a2_0)


def on_circular_branch(system: SystemParameters, positions: np.ndarray, strain: float) -> np.ndarray:
    """``positions`` with each chain scaled about its centroid to the radius of the
    circular equilibrium at ``strain`` (closed form,
    :func:`mdwrinkle.theory.stability.circular_equilibrium`): a state near equilibrium
    on the circular branch that keeps the shape of ``positions``.  (The Hessian
    of a state far from equilibrium says nothing of its stability.)"""
    radii = circular_equilibrium(system.model, strain)
    scaled = positions.copy()
    n = system.model.N
    for chain, radius in zip((slice(0, n), slice(n, 2 * n)), radii):
        centre = positions[chain].mean(axis=0)
        rel = positions[chain] - centre
        scaled[chain] = centre + rel * radius / np.linalg.norm(rel, axis=1).mean()
    return scaled


class QuasiStaticStepper(Stepper):
    """Shrink, then relax (``protocol.minimizer``) to :func:`automatic_tolerance`."""

    kind = "quasistatic"
    work_unit = "minimizer calls"

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        p = system.protocol
        self.tolerance = automatic_tolerance(system)
        self.relaxer = QuasiStaticRelaxer(
            system.model, start, a2=system.model.a2_0, tolerance=self.tolerance,
            max_residual=p.max_residual_factor * self.tolerance, platform=p.platform,
            max_iterations=p.max_iterations, minimizer=p.minimizer, engine=self.engine,
        )
        self._strain = 0.0

    @property
    def positions(self) -> np.ndarray:
        return self.relaxer.current

    @property
    def strain(self) -> float:
        return self._strain

    @property
    def a2(self) -> float:
        return self.relaxer.a2

    @property
    def rings(self):
        """The OpenMM context holding :attr:`positions` (the OpenMM engine only)."""
        return self.relaxer.rings

    def settle(self) -> None:
        """Relax the initial noise at zero strain; it is not a response to a shrink."""
        self.relaxer.relax(self.model.a2_0)
        self.relaxer.forget_history()

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        report = self.relaxer.relax(self.model.a2_at(strain), kick)
        self._strain = float(strain)
        return StepReport(strain=self._strain, rms_force=report.rms_force,
                          max_force=report.max_force, work=report.minimizer_calls)

    def place(self, positions, strain, previous=None) -> None:
        positions = np.array(positions, dtype=float)
        self.relaxer.restore({"current": positions,
                              "previous": positions if previous is None else np.array(previous, dtype=float),
                              "a2": self.model.a2_at(strain)})
        self._strain = float(strain)

    def failed_positions(self) -> np.ndarray:
        return self.relaxer.failed

    def growing_mode(self, before: np.ndarray) -> SoftMode | None:
        """The softest Hessian eigenvector at the circular state of this step's strain.

        A subcritical instability jumps within one step from the circle to a
        large-amplitude state whose dominant mode need not be the one that
        went unstable.  So the lowest Hessian eigenvectors are computed (from
        the engine's forces: :mod:`mdwrinkle.protocols.quasistatic.softmode`) at the state before the
        step brought onto the circular branch of this step's strain
        (:func:`on_circular_branch`), and the softest with a radial shape part
        is returned.
        """
        return unstable_mode(self.engine, on_circular_branch(self.system, before, self.strain),
                             self.a2)

    def state(self) -> dict[str, np.ndarray]:
        relaxer = self.relaxer.state()
        return {"current": relaxer["current"], "previous": relaxer["previous"],
                "a2": np.array(relaxer["a2"]), "strain": np.array(self._strain)}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.relaxer.restore({"current": state["current"], "previous": state["previous"],
                              "a2": float(state["a2"])})
        self._strain = float(state["strain"])

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "tolerance": self.tolerance,
                "max_residual": self.relaxer.max_residual,
                "minimizer": {"lbfgs": "OpenMM LocalEnergyMinimizer (L-BFGS)",
                              "newton": "damped Newton, banded Hessian (mdwrinkle.protocols.quasistatic.newton), "
                                        "L-BFGS fallback"}[self.system.protocol.minimizer]}
