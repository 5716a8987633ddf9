"""One quasi-static step: shrink a2, guess the response, relax with OpenMM, check.

This is the hot path of a run (10^4 to 10^5 calls), kept free of anything the
step does not need.  The run loop (``mdwrinkle.protocol``) decides when to kick
and what to record.

Convergence: OpenMM's ``LocalEnergyMinimizer`` stops when the RMS force per
particle is below ``tolerance``; it ignores line-search failure, so after each
call the residual is measured here, the minimizer is restarted (fresh L-BFGS
memory) up to :data:`MAX_RESTARTS` times while it is above the tolerance, and
a step whose residual stays above ``max_residual`` fails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mdwrinkle.errors import RunFailure
from mdwrinkle.openmm_system import OpenMMRings
from mdwrinkle.parameters import ModelParameters

#: Fresh restarts of the minimizer when it returns above the tolerance.
MAX_RESTARTS = 3


@dataclass(frozen=True)
class StepReport:
    """What one relaxation reached."""

    a2: float
    rms_force: float
    max_force: float
    minimizer_calls: int


def residuals(forces: np.ndarray) -> tuple[float, float]:
    """``(RMS force per particle, max |F_i|)``, the two convergence measures."""
    squared = np.einsum("ij,ij->i", forces, forces)
    return float(np.sqrt(squared.mean())), float(np.sqrt(squared.max()))


class QuasiStaticRelaxer:
    """Relax the rings after each change of a2, starting from an extrapolated guess.

    The guess for step k+1 is ``x_k + (x_k - x_{k-1})``: away from an
    instability the response to a uniform shrink is linear, so the guess is
    already correct to O(delta^2) and the minimizer has almost nothing to do.

    Parameters
    ----------
    model : ModelParameters
    positions : (2N, 2) array
        Relaxed start.
    a2 : float
        Inner rest length at ``positions``.
    tolerance : float
        RMS force at which a relaxation is converged.
    max_residual : float
        RMS force above which a step fails (after the restarts).
    platform : str
        OpenMM platform name.
    max_iterations : int
        Iterations per minimizer call, 0 = unlimited.
    """

    def __init__(self, model: ModelParameters, positions: np.ndarray, a2: float, tolerance: float,
                 max_residual: float, platform: str = "CPU", max_iterations: int = 0):
        self.model = model
        self.tolerance = float(tolerance)
        self.max_residual = float(max_residual)
        self.max_iterations = int(max_iterations)
        self.rings = OpenMMRings(model, positions, a2=a2, platform=platform)
        self.current = np.array(positions, dtype=float)
        self.previous = self.current.copy()

    @property
    def a2(self) -> float:
        return self.rings.a2

    def state(self) -> dict[str, np.ndarray | float]:
        """Everything needed to continue bit for bit (for checkpoints)."""
        return {"current": self.current.copy(), "previous": self.previous.copy(), "a2": self.a2}

    def restore(self, state) -> None:
        """Continue from a :meth:`state`."""
        self.current = np.array(state["current"], dtype=float)
        self.previous = np.array(state["previous"], dtype=float)
        self.rings.set_a2(float(state["a2"]))
        self.rings.set_positions(self.current)

    def forget_history(self) -> None:
        """Make the next guess the current state itself (no extrapolation), e.g. after
        relaxing the initial noise, whose displacement is not a response to a shrink."""
        self.previous = self.current.copy()

    def relax(self, a2: float, kick: np.ndarray | None = None) -> StepReport:
        """Set a2, start from the extrapolated guess (plus ``kick``), minimize, check.

        Raises
        ------
        RunFailure
            On a NaN, or a residual force above ``max_residual``.
        """
        guess = 2.0 * self.current - self.previous
        if kick is not None:
            guess = guess + kick
        self.rings.set_a2(a2)
        self.rings.set_positions(guess)
        calls = 0
        while True:
            self.rings.minimize(self.tolerance, self.max_iterations)
            calls += 1
            rms, fmax = residuals(self.rings.forces())
            if rms <= self.tolerance or calls > MAX_RESTARTS or not np.isfinite(rms):
                break
        if not np.isfinite(rms):
            raise RunFailure(f"a2 = {a2:.10g}: the energy or forces became NaN")
        if rms > self.max_residual:
            raise RunFailure(
                f"a2 = {a2:.10g}: the minimizer stopped at RMS force {rms:.3g} "
                f"(max {fmax:.3g}), above the limit {self.max_residual:.3g}"
            )
        last_response = self.current - self.previous
        relaxed = self.rings.positions()
        # after a kick, extrapolate the previous shrink response, not the relaxed kick
        self.previous = relaxed - last_response if kick is not None else self.current
        self.current = relaxed
        return StepReport(a2=a2, rms_force=rms, max_force=fmax, minimizer_calls=calls)
