"""Damped Newton minimization of Eq. (sim) with the analytic banded Hessian.

The quasi-static step (:mod:`mdwrinkle.protocols.quasistatic.relaxation`) must bring the rings to a
local minimum of the energy F of Eq. (sim) (section "Second Generation
Wrinkling": "after each step, the particle positions ... are adjusted to
minimize the energy").  L-BFGS needs thousands of force evaluations where the
Hessian has soft modes (a relaxing kick, a wrinkled state past the onset).
Here every iteration solves

.. math::

    (H(x) + \\mu I)\\, \\Delta x = F(x),

with ``H`` the analytic Hessian of Eq. (sim) and ``F = -grad`` the forces
(:class:`mdwrinkle.model.hessian.RingHessian`: the ring folded into a band of
half-width 17 (bond normals) or 25 (neighbour normals) degrees of freedom,
factored by LAPACK's banded Cholesky in ``O(N)``).  The shift ``mu`` is a
Levenberg-Marquardt damping: raised (x10) until the Cholesky factorization
exists (``H + mu I`` positive definite, so ``Delta x`` is a descent
direction even on a saddle, where it points down the unstable mode) and
until the step lowers the energy; lowered (/10) after every accepted step,
down to :data:`MU_FLOOR` times the largest diagonal entry of ``H``, so near
a minimum the iteration is Newton's and converges quadratically.  Each step
is also capped at :data:`TRUST_MAX` of the shortest rest length per
particle (a trust region: a step never jumps through the chains), and by the
largest safe step of the model's terms at the current state
(:mod:`mdwrinkle.protocols.quasistatic.safe_step`: with the excluded volume,
a quarter of the smallest particle-segment distance, so that no step carries
a particle through a segment of the other chain over the repulsion).

An accepted step that cut the RMS force by at least :data:`LAG_CONTRACTION`
keeps its factorization for the next iteration (a lagged, or chord, Newton
step: one force evaluation and one banded solve, no new Hessian); a relaxing
kick then costs two Hessians and about four force evaluations.

Energies and forces come from the run's engine (:mod:`mdwrinkle.model.engine`:
one OpenMM context, or the NumPy reference), one evaluation per trial state;
the Hessian is the analytic NumPy one whatever the engine.
Convergence is the relaxer's, RMS force per particle at most the tolerance,
and a state must also be a minimum:
at a state within the tolerance, ``H + mu_floor I`` is factored once more,
and if that fails the state is a saddle (the circle just past the onset, where
the force along the unstable mode, ``|lambda| epsilon``, is still below the
tolerance, so a residual test alone would accept it and a run would sit on
the unstable branch).  Then the shift is brought down towards
``-lambda_min`` and inverse iteration with that factor gives the unstable
mode; the state moves along it, downhill, by the trust radius, and Newton
goes on from there.  Only if no such step lowers the energy beyond
round-off is the saddle accepted (``saddle = True``), as L-BFGS would
accept it.  A minimization that does not get there in ``max_iterations``
iterations, or whose shift exceeds :data:`MU_CEILING` times the diagonal
scale, returns ``converged = False`` with the lowest-energy state it
reached; the relaxer then falls back to L-BFGS from there.

Its iteration counts and costs per step are measured in analysis/BENCHMARK.md
("Quasi-static whole runs").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mdwrinkle.errors import ParameterError
from mdwrinkle.util import stop_flag
from mdwrinkle.util.blas_threads import one_blas_thread  # LAPACK's banded Cholesky is sequential
from mdwrinkle.model.hessian import RingHessian
from mdwrinkle.protocols.quasistatic.safe_step import largest_safe_step, safe_terms
from mdwrinkle.config.schema import ModelParameters


#: Smallest shift, relative to the largest diagonal entry of H: keeps the
#: factorization defined on the exact zero modes (translations, rotation).
MU_FLOOR = 1e-12

#: Shift tried first after a failed factorization or a rejected step, relative to the diagonal scale.
MU_RESTART = 1e-8

#: Give up (fall back) when the shift exceeds this, relative to the diagonal scale.
MU_CEILING = 1e3

#: Trust radius: the largest displacement of a particle in one iteration, as a fraction of
#: min(a1, a2, a3), at the start of a minimization, and the most it may grow to.
TRUST_START = 0.1
TRUST_MAX = 1.0

#: On a saddle, give up escaping when the trust radius fell below this fraction of min(a1, a2, a3).
SADDLE_GIVE_UP = 1e-6

#: An accepted Newton step whose residual fell by at least this factor keeps its
#: factorization for the next iteration (no new Hessian: a lagged, chord Newton step).
LAG_CONTRACTION = 0.25

#: On a saddle: halvings of the shift toward -lambda_min, and inverse iterations for the unstable mode.
TIGHTEN_STEPS = 4
INVERSE_ITERATIONS = 30

#: Iterations of one minimization (each: one Hessian, one or more factorizations, one force evaluation).
#: A collapse from the circle into contact (the default system with the excluded volume, at
#: s = 0.0900) takes about 1 350; L-BFGS, the fallback past this limit, took minutes there.
MAX_ITERATIONS = 5000

#: The same with a term that caps each step (:mod:`mdwrinkle.protocols.quasistatic.safe_step`):
#: with the excluded volume's cap a collapse into contact takes up to about 5 100 (the default
#: system, J = 0.002, delta 2e-4, s = 0.040 and 0.042), and the L-BFGS fallback, confined to
#: boxes of the safe step, failed there after 550 s.
MAX_ITERATIONS_CAPPED = 20000



@dataclass(frozen=True)
class NewtonResult:
    """What one Newton minimization reached.

    Attributes
    ----------
    positions : (2N, 2) array
        The converged state, or the lowest-energy state reached.
    rms_force, max_force : float
        Its residual (the engine's forces).
    iterations : int
        Accepted and rejected iterations (each one Hessian or one refactorization).
    factorizations : int
        Banded Cholesky factorizations, failed ones included.
    converged : bool
        ``rms_force <= tolerance``.
    saddle : bool
        Converged, but ``H`` has a negative eigenvalue there and no step
        along it lowered the energy beyond round-off (accepted as L-BFGS
        would accept it).
    """

    positions: np.ndarray
    rms_force: float
    max_force: float
    iterations: int
    factorizations: int
    converged: bool
    saddle: bool = False


def _factor(band: np.ndarray, kd: int, mu: float):
    """Banded Cholesky factor of ``H + mu I`` (upper band ``band`` of H), or None if not positive definite."""
    shifted = band.copy()
    shifted[kd] += mu
    try:
        return scipy.linalg.cholesky_banded(shifted, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        return None


def _unstable_direction(factor, forces: np.ndarray) -> np.ndarray:
    """Inverse iteration with the factor of ``H + mu I`` (``mu`` just above ``-lambda_min``).

    Converges to the eigenvectors of H's most negative eigenvalues (the unstable mode,
    with its degenerate partner), started from the forces plus a fixed vector (so that
    a force without an unstable part still finds it); the sign is that of the forces,
    so the direction goes downhill.  Folded order, unit norm.
    """
    seed = np.random.default_rng(0).standard_normal(forces.size)
    v = forces / (np.linalg.norm(forces) or 1.0) + 1e-6 * seed / np.linalg.norm(seed)
    for _ in range(INVERSE_ITERATIONS):
        v = scipy.linalg.cho_solve_banded((factor, False), v, check_finite=False)
        v /= np.linalg.norm(v)
    return v if float(np.dot(v, forces)) >= 0.0 else -v


def _residuals(forces: np.ndarray) -> tuple[float, float]:
    squared = np.einsum("ij,ij->i", forces, forces)
    return float(np.sqrt(squared.mean())), float(np.sqrt(squared.max()))


class NewtonMinimizer:
    """Damped (Levenberg-Marquardt) Newton minimization of Eq. (sim) (module docstring).

    Parameters
    ----------
    model : ModelParameters
    max_iterations : int, optional
        Iterations per :meth:`minimize`, ``>= 1``; by default :data:`MAX_ITERATIONS`, or
        :data:`MAX_ITERATIONS_CAPPED` where a term of the model caps the steps.
    engine : mdwrinkle.model.engine.Engine, optional
        Where energies and forces come from (the run's engine); by default
        the NumPy reference.

    Raises
    ------
    ParameterError
        If ``max_iterations < 1``.
    """

    def __init__(self, model: ModelParameters, max_iterations: int | None = None, engine=None):
        self._safe_terms = safe_terms(model)
        if max_iterations is None:
            max_iterations = MAX_ITERATIONS_CAPPED if self._safe_terms else MAX_ITERATIONS
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise ParameterError(f"max_iterations: got {max_iterations!r}; accepted: an integer >= 1")
        if engine is None:
            from mdwrinkle.model.engine import ReferenceEngine

            engine = ReferenceEngine(model)
        self.engine = engine
        self.model = model
        self.max_iterations = int(max_iterations)
        self.hessian = RingHessian(model)
        self._kd = self.hessian.bandwidth

    def _tighten(self, band: np.ndarray, factor, mu: float):
        """Halve ``mu`` while ``H + mu I`` stays positive definite (up to :data:`TIGHTEN_STEPS` times).

        On a saddle the first positive definite shift lies in ``(|lambda_min|, 10 |lambda_min|]``;
        bringing it closer to ``|lambda_min|`` makes inverse iteration pick the unstable mode fast.
        Returns ``(factor, mu, factorizations)``.
        """
        kd, tried = band.shape[0] - 1, 0
        for _ in range(TIGHTEN_STEPS):
            tried += 1
            closer = _factor(band, kd, 0.5 * mu)
            if closer is None:
                break
            factor, mu = closer, 0.5 * mu
        return factor, mu, tried

    def _energy_noise(self, energy: float) -> float:
        """Round-off of an energy of Eq. (sim): 64 eps times a bound on the sum of the terms'
        magnitudes plus ``N J``.  Every term but the bending is ``>= 0`` and the bending
        lies in ``[-N J, N J]``, so that sum is at most ``|F| + 2 N J``; known from the
        total energy alone (no second evaluation by term)."""
        return 64.0 * np.finfo(float).eps * (abs(energy) + 3.0 * self.model.N * abs(self.model.J))

    def minimize(self, start: np.ndarray, a2: float, tolerance: float) -> NewtonResult:
        """Minimize from ``start`` at inner rest length ``a2`` to RMS force ``<= tolerance``.

        Returns
        -------
        NewtonResult
            ``converged`` False (never an exception) when the iteration limit
            or the shift ceiling is reached, or the state stops being finite;
            ``positions`` is then the lowest-energy finite state reached.
        """
        with one_blas_thread():
            return self._minimize(np.array(start, dtype=float), float(a2), float(tolerance))

    def _minimize(self, x: np.ndarray, a2: float, tolerance: float) -> NewtonResult:
        model, rings, kd = self.model, self.hessian, self._kd
        order, shape = rings.order, x.shape
        shortest = min(model.a1, a2, model.a3)
        radius, radius_max = TRUST_START * shortest, TRUST_MAX * shortest
        evaluate = self.engine.energy_and_forces
        energy, forces = evaluate(x, a2)
        rms, fmax = _residuals(forces)
        safe = largest_safe_step(self._safe_terms, x)  # the terms' cap on a step from x
        noise = self._energy_noise(energy)
        iterations = factorizations = hessians = 0
        mu, band, scale, saddle = None, None, 1.0, False
        fresh = False  # band is the Hessian at x
        factor, lagged = None, False  # lagged: factor is of an earlier state's Hessian
        while iterations < self.max_iterations and np.isfinite(rms):
            stop_flag.check()  # a signal leaves between two iterations (mdwrinkle.util.stop_flag)
            if rms <= tolerance or factor is None:
                if not fresh:  # the Hessian at the current state
                    # trimmed: without the outer diagonals that are zero here (a term that
                    # does not act), the same matrix in a narrower band
                    band = rings.banded(x, a2, 1.0, trim=True)
                    kd = band.shape[0] - 1
                    band[kd] -= 1.0  # banded() gives I + dt H; keep H
                    scale = float(np.max(band[kd]))
                    mu = MU_FLOOR * scale if mu is None else max(mu, MU_FLOOR * scale)
                    fresh, hessians = True, hessians + 1
            if rms <= tolerance:  # converged, unless this is a saddle (module docstring)
                factorizations += 1
                if _factor(band, kd, MU_FLOOR * scale) is not None:
                    saddle = False
                    break
                saddle, factor = True, None
                if radius < SADDLE_GIVE_UP * shortest:
                    break
            iterations += 1
            while factor is None and mu <= MU_CEILING * scale:
                factorizations += 1
                factor, lagged = _factor(band, kd, mu), False
                if factor is None:
                    mu = max(10.0 * mu, MU_RESTART * scale)
            if factor is None:
                break
            if saddle:
                factor, mu, extra = self._tighten(band, factor, mu)
                factorizations += extra
                folded = _unstable_direction(factor, forces.reshape(-1)[order])
            else:
                folded = scipy.linalg.cho_solve_banded((factor, False), forces.reshape(-1)[order],
                                                       check_finite=False)
            step = np.empty(x.size)
            step[order] = folded
            step = step.reshape(shape)
            largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", step, step))))
            limit = min(radius, safe)
            capped = saddle or largest > limit
            if capped and largest > 0:
                step *= limit / largest  # on a saddle: out to the trust radius
            trial = x + step
            trial_energy, trial_forces = evaluate(trial, a2)
            trial_rms, trial_max = _residuals(trial_forces)
            accepted = np.isfinite(trial_rms) and (
                trial_energy < energy - noise
                or (not saddle and trial_energy <= energy + noise and trial_rms < rms))
            if accepted:
                # keep the factorization while it contracts the residual fast (a lagged Newton step)
                keep = not saddle and not capped and trial_rms <= LAG_CONTRACTION * rms
                x, energy, forces, rms, fmax = trial, trial_energy, trial_forces, trial_rms, trial_max
                safe = largest_safe_step(self._safe_terms, x)
                fresh, saddle = False, False  # left the saddle (or moved on)
                if keep:
                    lagged = True
                else:
                    factor, mu = None, mu / 10.0
                if capped:
                    radius = min(2.0 * radius, radius_max)
            elif lagged:  # first refresh the Hessian
                factor = None
            elif capped:
                factor, radius = None, limit / 4.0
            else:
                factor, mu = None, max(10.0 * mu, MU_RESTART * scale)
        return NewtonResult(positions=x, rms_force=rms, max_force=fmax, iterations=iterations,
                            factorizations=factorizations, converged=bool(rms <= tolerance),
                            saddle=saddle)
