"""One quasi-static step: shrink a2, guess the response, relax with OpenMM, check.

This is the hot path of a run (10^4 to 10^5 calls), kept free of anything the
step does not need.  The run loop (``mdwrinkle.runner.shrink_run``) decides when to kick
and what to record.

The starting guesses.  On the circular branch of Eq. (sim) the equilibrium
radii ``R1(s), R2(s)`` are linear in the strain and known in closed form
(:func:`mdwrinkle.theory.stability.circular_equilibrium`), so the response of a
(nearly) circular state to a shrink is a breathing of each ring about the
common centre by ``R_j(s') / R_j(s)`` (:func:`breathe`).  That guess needs no
history and is exact up to the residual the state already carries: the
shrink adds no force to it.  The extrapolation of the last response,
``2 x_k - x_{k-1}``, is the second guess; it carries the last relaxation's
error twice (``2 e_k - e_{k-1}``, the minimizer stops just below the
tolerance), so on the circular branch it is rarely converged as it stands,
but it follows a wrinkle pattern that grows, which breathing does not.

Convergence.  A state is converged when its RMS force per particle is at most
``tolerance``.  Without a kick the breathing guess is checked, then the
extrapolated one; the first converged one is the step's result, with no
minimizer call.  Otherwise OpenMM's ``LocalEnergyMinimizer`` relaxes the
extrapolated guess (with a kick: the extrapolated guess plus the kick), asked
for ``tolerance``.  It ignores line-search failure, so the residual is
measured after each call; the minimizer is restarted (fresh L-BFGS memory) up
to :data:`MAX_RESTARTS` times while it is above the tolerance, and a step
whose residual stays above ``max_residual`` fails.

The minimizer.  ``minimizer = "lbfgs"`` (the default here) is OpenMM's
L-BFGS as above.  ``minimizer = "newton"`` is a damped Newton iteration with
the analytic banded Hessian of Eq. (sim) (:mod:`mdwrinkle.protocols.quasistatic.newton`), on the
same NumPy forces and the same convergence rule, that also refuses to stop
on a saddle (the unstable circle); when it does not converge it hands the
state it reached to L-BFGS (then the restarts and the failure rule above
apply).  How the two compare in speed is measured in analysis/BENCHMARK.md
("Quasi-static whole runs").

Where the forces come from.  Every force and energy of a step (the guesses,
Newton's trial states, the residual) comes from the run's one engine
(:mod:`mdwrinkle.model.engine`, ``protocol.engine``): one OpenMM context on
``protocol.platform``, whose ``LocalEnergyMinimizer`` is the L-BFGS, or the
NumPy reference, whose L-BFGS is SciPy's ``L-BFGS-B`` on the same energies,
stopped (its callback) at the same rule, RMS force per particle at most
``tolerance``, or where its line search fails.  a2 has one owner, the
engine (the context's parameter :data:`mdwrinkle.model.openmm_system.A2_PARAMETER`),
set at every step; the context is brought to the accepted positions only
when it is read (:attr:`QuasiStaticRelaxer.rings`).
``analysis/BENCHMARK.md`` has the measurements behind these choices.

Discrete steps and the terms.  A term of ``[model.extra]`` that holds only
under a continuous motion (the excluded volume) limits how far one discrete
step may move a particle (:mod:`mdwrinkle.protocols.quasistatic.safe_step`).
With such a term, each starting guess and the kicked start are scaled towards
the current state to that limit (the extrapolation after a step that
reorganized the rings would otherwise jump the chains through each other),
Newton caps its steps by it, and the L-BFGS fallback is SciPy's L-BFGS-B on
the engine's energies (whatever the engine) inside the box of that half-width
about where it starts, moved on each time an iterate has gone half-way to
its edge.  Without one every step is as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mdwrinkle.model.engine import Engine, OpenMMEngine
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.util import stop_flag
from mdwrinkle.protocols.quasistatic.newton import NewtonMinimizer
from mdwrinkle.protocols.quasistatic.safe_step import largest_safe_step, limit_step, safe_terms
from mdwrinkle.model.openmm_system import OpenMMRings
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.theory.stability import circular_equilibrium
from mdwrinkle.protocols.stepper import residuals

#: Fresh restarts of the minimizer when it returns above the tolerance.
MAX_RESTARTS = 3

#: The minimizers of :class:`QuasiStaticRelaxer` (``minimizer``).
MINIMIZERS = ("lbfgs", "newton")


@dataclass(frozen=True)
class StepReport:
    """What one relaxation reached.

    Attributes
    ----------
    a2 : float
        Inner rest length of the step.
    rms_force, max_force : float
        Residual of the accepted state (the engine's forces).
    minimizer_calls : int
        Minimizer calls: of ``LocalEnergyMinimizer``, plus one for a Newton
        minimization (0: a starting guess was converged).
    newton_iterations : int
        Iterations of the Newton minimizer (0 with ``minimizer = "lbfgs"``).
    """

    a2: float
    rms_force: float
    max_force: float
    minimizer_calls: int
    newton_iterations: int = 0




def breathing_factors(model: ModelParameters, a2_from: float, a2_to: float) -> tuple[float, float]:
    """Radius ratios of the circular equilibrium between two inner rest lengths (Eq. sim).

    Parameters
    ----------
    model : ModelParameters
    a2_from, a2_to : float
        Inner rest lengths before and after the shrink.

    Returns
    -------
    (float, float)
        ``R1(s') / R1(s)`` and ``R2(s') / R2(s)`` with ``s = 1 - a2_from / a2_0``,
        ``s' = 1 - a2_to / a2_0`` (:func:`mdwrinkle.theory.stability.circular_equilibrium`);
        ``(1, 1)`` where the circular solution does not exist (an expansion so
        large that the rings would cross), the guess is then the state itself.
    """
    try:
        before = circular_equilibrium(model, 1.0 - a2_from / model.a2_0)
        after = circular_equilibrium(model, 1.0 - a2_to / model.a2_0)
    except ParameterError:
        return 1.0, 1.0
    return after[0] / before[0], after[1] / before[1]


def breathe(positions: np.ndarray, factors: tuple[float, float]) -> np.ndarray:
    """Scale the outer and the inner chain about the common centre.

    Parameters
    ----------
    positions : (2N, 2) array
        Outer chain first.
    factors : (float, float)
        Scale of the outer and of the inner chain (:func:`breathing_factors`).

    Returns
    -------
    (2N, 2) array
        The scaled positions.  The centre is the mean of all ``2N``
        positions, so the guess does not depend on where the rings drifted
        (translations cost no energy).
    """
    n = len(positions) // 2
    centre = positions.mean(axis=0)
    scaled = np.empty_like(positions)
    np.multiply(positions[:n] - centre, factors[0], out=scaled[:n])
    np.multiply(positions[n:] - centre, factors[1], out=scaled[n:])
    scaled += centre
    return scaled


def starting_guesses(model: ModelParameters, current: np.ndarray, previous: np.ndarray,
                     a2_from: float, a2_to: float) -> tuple[np.ndarray, np.ndarray]:
    """The two guesses of a step, in the order they are tried (module docstring).

    Returns
    -------
    (breathing, extrapolated) : tuple of (2N, 2) arrays
        ``current`` breathed from ``a2_from`` to ``a2_to`` (:func:`breathe`), and
        ``2 current - previous``.
    """
    return breathe(current, breathing_factors(model, a2_from, a2_to)), 2.0 * current - previous


class QuasiStaticRelaxer:
    """Relax the rings after each change of a2, accepting a converged guess as it stands.

    See the module docstring for the guesses and the convergence rule.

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
        Iterations per L-BFGS call, 0 = unlimited.
    minimizer : str
        ``"lbfgs"``: OpenMM's ``LocalEnergyMinimizer`` (SciPy's L-BFGS-B with
        the reference engine); ``"newton"``: damped Newton with the analytic
        banded Hessian (:class:`mdwrinkle.protocols.quasistatic.newton.NewtonMinimizer`), falling
        back to L-BFGS from the state it reached when it does not converge.
        Same convergence rule (RMS force <= ``tolerance``) either way.
    engine : mdwrinkle.model.engine.Engine, optional
        The run's engine; by default an OpenMM one on ``platform``.

    Attributes
    ----------
    current : (2N, 2) array
        The last accepted state.  ``current`` and ``previous`` are replaced by
        new arrays at each step, never modified in place, so a caller may
        hold a reference to one across a step (the run loop does).
    previous : (2N, 2) array
        The state one shrink response before it: ``2 current - previous`` is
        the extrapolated guess of the next step (after a kick, the response
        before the kick is kept).
    """

    def __init__(self, model: ModelParameters, positions: np.ndarray, a2: float, tolerance: float,
                 max_residual: float, platform: str = "CPU", max_iterations: int = 0,
                 minimizer: str = "lbfgs", engine: Engine | None = None):
        if minimizer not in MINIMIZERS:
            raise ParameterError(f"minimizer: got {minimizer!r}; accepted: one of "
                                 + ", ".join(repr(m) for m in MINIMIZERS))
        self.model = model
        self.minimizer = minimizer
        self.engine = (OpenMMEngine(model, platform, positions=positions, a2=a2) if engine is None
                       else engine)
        self.engine.set_a2(float(a2))
        self._newton = NewtonMinimizer(model, engine=self.engine) if minimizer == "newton" else None
        self._safe_terms = safe_terms(model)  # terms that cap a discrete step (safe_step)
        self.tolerance = float(tolerance)
        self.max_residual = float(max_residual)
        self.max_iterations = int(max_iterations)
        self._context_stale = True  # True while the context may not hold current
        self.current = np.array(positions, dtype=float)
        self.previous = self.current.copy()
        #: Where the last failed :meth:`relax` stopped.
        self.failed = self.current

    @property
    def a2(self) -> float:
        """Inner rest length of :attr:`current` (held by the engine, its one owner)."""
        return self.engine.a2

    @property
    def rings(self) -> OpenMMRings:
        """The OpenMM engine's context, holding :attr:`current` at :attr:`a2` (synced on access).

        Raises
        ------
        ParameterError
            With the reference engine, which has no context.
        """
        if not isinstance(self.engine, OpenMMEngine):
            raise ParameterError("protocol.engine: 'reference' has no OpenMM context; "
                                 "accepted: 'openmm'")
        if self._context_stale:
            self.engine.rings.set_positions(self.current)
            self._context_stale = False
        return self.engine.rings

    def state(self) -> dict[str, np.ndarray | float]:
        """Everything needed to continue bit for bit (for checkpoints)."""
        return {"current": self.current.copy(), "previous": self.previous.copy(), "a2": self.a2}

    def restore(self, state) -> None:
        """Continue from a :meth:`state`."""
        self.current = np.array(state["current"], dtype=float)
        self.previous = np.array(state["previous"], dtype=float)
        self.engine.set_a2(float(state["a2"]))
        self._context_stale = True

    def forget_history(self) -> None:
        """Make the extrapolated guess the current state itself, e.g. after relaxing
        the initial noise, whose displacement is not a response to a shrink."""
        self.previous = self.current.copy()

    def _guess_residuals(self, guess: np.ndarray) -> tuple[float, float]:
        """Residual of a guess at the relaxer's a2, from the engine's forces."""
        self._context_stale = True
        return residuals(self.engine.forces(guess, self.a2))

    def _minimize(self, start: np.ndarray) -> tuple[np.ndarray, float, float, int, int]:
        """Minimize from ``start``; ``(positions, rms, max, calls, newton iterations)``.

        Newton first (``minimizer = "newton"``): accepted when converged (the
        context is then stale); otherwise L-BFGS continues from the state it
        reached (or from ``start`` if that is not finite).
        """
        calls, iterations = 0, 0
        if self._newton is not None:
            newton = self._newton.minimize(start, self.a2, self.tolerance)
            calls, iterations = 1, newton.iterations
            if newton.converged:
                self._context_stale = True
                return newton.positions, newton.rms_force, newton.max_force, calls, iterations
            if np.all(np.isfinite(newton.positions)):
                start = newton.positions
        relaxed, rms, fmax, lbfgs_calls = self._minimize_lbfgs(start)
        return relaxed, rms, fmax, calls + lbfgs_calls, iterations

    def _minimize_lbfgs(self, start: np.ndarray) -> tuple[np.ndarray, float, float, int]:
        """Minimize from ``start`` by L-BFGS, restarted while above the tolerance;
        ``(positions, rms, max, calls)``."""
        calls, relaxed = 0, start
        while True:
            relaxed, forces = self._lbfgs(relaxed)
            calls += 1
            rms, fmax = residuals(forces)
            if rms <= self.tolerance or calls > MAX_RESTARTS or not np.isfinite(rms):
                return relaxed, rms, fmax, calls

    def _lbfgs(self, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One L-BFGS call from ``start`` on the engine (module docstring); ``(positions, forces)``."""
        if self._safe_terms:
            return self._lbfgs_in_boxes(start)
        if isinstance(self.engine, OpenMMEngine):
            rings = self.engine.rings
            rings.set_positions(start)
            rings.minimize(self.tolerance, self.max_iterations)
            self._context_stale = True
            return rings.positions_and_forces()
        return self._scipy_lbfgs(start, self.max_iterations or 100_000)[:2]

    def _lbfgs_in_boxes(self, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L-BFGS-B from ``start`` in boxes of the terms' safe step (module docstring): each
        box has half-width ``largest_safe_step / sqrt(2)`` per coordinate about its centre, so
        no point in it is farther than the safe step from the centre; a new box is centred
        where an iterate has gone half-way to the edge.  ``(positions, forces)``."""
        x, left = start, self.max_iterations or 100_000
        while True:
            half = largest_safe_step(self._safe_terms, x) / np.sqrt(2.0)
            x, forces, iterations, at_edge = self._scipy_lbfgs(x, left, half)
            left -= iterations
            self._context_stale = True
            if not at_edge or left <= 0 or residuals(forces)[0] <= self.tolerance:
                return x, forces

    def _scipy_lbfgs(self, start: np.ndarray, max_iterations: int, half: float | None = None):
        """SciPy's L-BFGS-B from ``start`` on the engine's energies, stopped at the tolerance
        (or where its line search fails), and, with ``half``, inside the box of that half-width
        per coordinate about ``start``, stopped where an iterate has gone half-way to its edge.
        ``(positions, forces, iterations, stopped at the half-way mark)``."""
        import scipy.optimize

        a2, shape = self.a2, start.shape
        last, seen = {}, {"iterations": 0, "at_edge": False}
        centre = start.ravel()
        bounds = None if half is None else scipy.optimize.Bounds(centre - half, centre + half)

        def energy_and_gradient(flat):
            energy, forces = self.engine.energy_and_forces(flat.reshape(shape), a2)
            last[flat.tobytes()] = forces
            return energy, -forces.ravel()

        def stop_at_tolerance(intermediate_result):
            stop_flag.check()  # a signal leaves between two iterations
            seen["iterations"] += 1
            forces = last.pop(intermediate_result.x.tobytes(), None)
            last.clear()
            if forces is not None and residuals(forces)[0] <= self.tolerance:
                raise StopIteration
            if half is not None and np.max(np.abs(intermediate_result.x - centre)) >= 0.5 * half:
                seen["at_edge"] = True
                raise StopIteration

        options = {"gtol": 0.0, "ftol": 0.0, "maxiter": max_iterations, "maxfun": 10**7}
        result = scipy.optimize.minimize(energy_and_gradient, centre, jac=True,
                                         method="L-BFGS-B", options=options, bounds=bounds,
                                         callback=stop_at_tolerance)
        relaxed = result.x.reshape(shape)
        return relaxed, self.engine.forces(relaxed, a2), seen["iterations"], seen["at_edge"]

    def relax(self, a2: float, kick: np.ndarray | None = None) -> StepReport:
        """Set a2, check the guesses, minimize if neither is converged, check.

        With a ``kick`` the minimizer starts from the extrapolated guess plus
        the kick (a kick is never converged as it stands).

        Returns
        -------
        StepReport

        Raises
        ------
        ParameterError
            If ``a2 <= 0``.
        RunFailure
            On a NaN, or a residual force above ``max_residual``.
        """
        if not a2 > 0:
            raise ParameterError(f"a2: got {a2!r}; accepted: a2 > 0")
        a2_before = self.a2
        self.engine.set_a2(float(a2))
        guesses = starting_guesses(self.model, self.current, self.previous, a2_before, float(a2))
        if kick is not None:
            guesses = [guesses[-1] + kick]  # the kicked start, minimized as it stands
        if self._safe_terms:  # no start jumps farther than the terms allow (module docstring)
            bound = largest_safe_step(self._safe_terms, self.current)
            guesses = [limit_step(self.current, g, bound) for g in guesses]
        extrapolated, result = guesses[-1], None
        if kick is None:
            for guess in guesses:
                rms, fmax = self._guess_residuals(guess)
                if rms <= self.tolerance:
                    result = guess, rms, fmax, 0, 0
                    self._context_stale = True
                    break
        try:
            relaxed, rms, fmax, calls, iterations = (self._minimize(extrapolated) if result is None
                                                     else result)
        except stop_flag.StopRequested:  # a signal: the state stays the last relaxed one
            self.engine.set_a2(a2_before)
            self._context_stale = True
            raise
        if not np.isfinite(rms):
            self.failed = relaxed
            raise RunFailure(f"a2 = {a2:.10g}: the energy or forces became NaN")
        if rms > self.max_residual:
            self.failed = relaxed
            raise RunFailure(
                f"a2 = {a2:.10g}: the minimizer stopped at RMS force {rms:.3g} "
                f"(max {fmax:.3g}), above the limit {self.max_residual:.3g}"
            )
        # after a kick, extrapolate the previous shrink response, not the relaxed kick
        self.previous = relaxed - (self.current - self.previous) if kick is not None else self.current
        self.current = relaxed
        return StepReport(a2=a2, rms_force=rms, max_force=fmax, minimizer_calls=calls,
                          newton_iterations=iterations)
