"""A hand-written relaxation loop on NumPy and SciPy: the baseline of ``analysis.bench_steps_vs_scipy``.

What a user without OpenMM would write for the shrink protocol of Eq. (sim):
the vectorized NumPy energy and forces of :mod:`mdwrinkle.model.reference`
(:func:`~mdwrinkle.model.reference.forces` with a round-off-free energy by default,
or :func:`~mdwrinkle.model.reference.energy_and_forces` in one pass: see "Precise
energy"), ``scipy.optimize.minimize(..., jac=True)`` with L-BFGS-B or CG (or the
reference's Polak-Ribiere CG, :func:`~mdwrinkle.model.reference.conjugate_gradient`,
the paper's minimizer), and a starting guess per step.  :class:`BaselineRelaxer`
has the step API of :class:`mdwrinkle.protocols.quasistatic.relaxation.QuasiStaticRelaxer`
(``relax``, ``state``, ``restore``, ``forget_history``, ``current``,
``previous``, ``a2``), so that both run under the same benchmark loop.

Fair chance, same final convergence.  A step is converged when the RMS force
per particle (:func:`mdwrinkle.model.reference.rms_force`, OpenMM's measure) is at
most ``tolerance``.  SciPy's own stopping tests measure something else (the
largest gradient component, the relative decrease of the energy), so they are
switched off (``gtol = 0``, and ``ftol = 0`` for L-BFGS-B) and the objective
itself ends the minimization at the first point it evaluates whose RMS force
is within the tolerance, the starting point included (a converged guess costs
one evaluation).  A minimization that ends above the tolerance (SciPy's line
search loses precision near the minimum, as OpenMM's does) is restarted from
where it ended, up to :data:`MAX_RESTARTS` times, like the OpenMM loop.

Precise energy.  The energy of :func:`~mdwrinkle.model.reference.energy_and_forces`
carries the bending term as ``-J sum t_{i+1} . t_i ~ -N J``, whose round-off
(~1e-12 at N = 10^4) is as large as the energy changes of the last line
searches before the tolerance: SciPy's L-BFGS-B then stops for lack of
decrease above the tolerance (measured: RMS 6e-7 against 9.4e-8 at
N = 10^4).  So by default (``precise_energy=True``) the objective's energy is
the same up to the constant ``N J``: the bending term written as
``J/2 sum |t_{i+1} - t_i|^2`` (:func:`precise_energy`, what OpenMM's system
does with its constant ``J`` per term), the springs from
:func:`~mdwrinkle.model.reference.energy_terms`; the forces are
:func:`~mdwrinkle.model.reference.forces`.

Guess policies (``guess``):

* ``"extrapolated"``: ``2 x_k - x_{k-1}``, the linear extrapolation of the
  last response (what mdwrinkle's OpenMM loop used before the breathing
  guess), the minimizer started from it;
* ``"breathing"``: mdwrinkle's present policy (:mod:`mdwrinkle.protocols.quasistatic.relaxation`):
  the breathing guess, then the extrapolated one, each accepted as it stands
  if converged, else the minimizer from the extrapolated one;
* ``"previous"``: the naive guess ``x_k``.

After a kick the relaxed kick is not extrapolated (as in the OpenMM loop).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from mdwrinkle.model import reference
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.protocols.quasistatic.relaxation import MAX_RESTARTS, StepReport, starting_guesses
from mdwrinkle.protocols.stepper import residuals

#: Minimizers of :class:`BaselineRelaxer`.
METHODS = ("L-BFGS-B", "CG", "reference-CG")

#: Starting-guess policies of :class:`BaselineRelaxer`.
GUESSES = ("extrapolated", "breathing", "previous")


def precise_energy(positions: np.ndarray, model: ModelParameters, a2: float) -> float:
    """Energy of Eq. (sim) plus ``N J``, without the round-off of the constant.

    ``-J t_{i+1} . t_i = J/2 |t_{i+1} - t_i|^2 - J`` for unit tangents, so the
    bending term is summed as small non-negative numbers; the springs are
    those of :func:`mdwrinkle.model.reference.energy_terms`.
    """
    lo, hi = reference.CHORD_OFFSETS[model.bending]
    outer = np.asarray(positions[: model.N], dtype=float)
    chords = np.roll(outer, -hi, axis=0) - np.roll(outer, -lo, axis=0)
    tangents = chords / np.linalg.norm(chords, axis=1)[:, None]
    turn = np.roll(tangents, -1, axis=0) - tangents
    terms = reference.energy_terms(positions, model, a2)
    bending = 0.5 * model.J * float(np.einsum("ij,ij->", turn, turn))
    return bending + terms["outer_springs"] + terms["inner_springs"] + terms["rungs"]


class _Converged(Exception):
    """Raised by the objective at the first point within the tolerance."""

    def __init__(self, x: np.ndarray, forces: np.ndarray):
        super().__init__()
        self.x, self.forces = x, forces


class BaselineRelaxer:
    """The quasi-static step on NumPy forces and a SciPy (or the reference) minimizer.

    Parameters
    ----------
    model : ModelParameters
    positions : (2N, 2) array
        Relaxed start.
    a2 : float
        Inner rest length at ``positions``.
    tolerance : float
        RMS force per particle at which a relaxation is converged.
    max_residual : float
        RMS force above which a step fails (after the restarts).
    method : str
        One of :data:`METHODS`.
    guess : str
        One of :data:`GUESSES`.
    max_iterations : int
        Iterations per minimizer call (0 = SciPy's default, 100000 for the
        reference CG).
    precise_energy : bool
        Give SciPy :func:`precise_energy` (default) instead of the energy of
        :func:`~mdwrinkle.model.reference.energy_and_forces`.

    Attributes
    ----------
    evaluations : int
        Energy-and-force evaluations so far (all of them, guesses included).
    """

    def __init__(self, model: ModelParameters, positions: np.ndarray, a2: float, tolerance: float,
                 max_residual: float, method: str = "L-BFGS-B", guess: str = "extrapolated",
                 max_iterations: int = 0, precise_energy: bool = True):
        if method not in METHODS:
            raise ParameterError(f"method: got {method!r}; accepted: {', '.join(METHODS)}")
        if guess not in GUESSES:
            raise ParameterError(f"guess: got {guess!r}; accepted: {', '.join(GUESSES)}")
        self.model, self.method, self.guess = model, method, guess
        self.tolerance = float(tolerance)
        self.max_residual = float(max_residual)
        self.max_iterations = int(max_iterations)
        self.precise_energy = bool(precise_energy)
        self.a2 = float(a2)
        self.current = np.array(positions, dtype=float)
        self.previous = self.current.copy()
        self.evaluations = 0

    # ------------------------------------------------------------ the step API
    def state(self) -> dict[str, np.ndarray | float]:
        """Everything needed to continue bit for bit."""
        return {"current": self.current.copy(), "previous": self.previous.copy(), "a2": self.a2}

    def restore(self, state) -> None:
        """Continue from a :meth:`state`."""
        self.current = np.array(state["current"], dtype=float)
        self.previous = np.array(state["previous"], dtype=float)
        self.a2 = float(state["a2"])

    def forget_history(self) -> None:
        """Make the extrapolated guess the current state itself."""
        self.previous = self.current.copy()

    def relax(self, a2: float, kick: np.ndarray | None = None) -> StepReport:
        """Shrink to ``a2``, start from the policy's guess (plus ``kick``), minimize, check.

        Raises
        ------
        RunFailure
            On a NaN, or a residual force above ``max_residual``.
        """
        a2_before, self.a2 = self.a2, float(a2)
        guesses = starting_guesses(self.model, self.current, self.previous, a2_before, self.a2)
        start, result = guesses[-1], None  # the extrapolated guess
        if kick is not None:
            start = start + kick
        elif self.guess == "previous":
            start = self.current
        elif self.guess == "breathing":
            result = self._first_converged(guesses)
        relaxed, forces, calls = (result[0], result[1], 0) if result is not None else self._minimize(start)
        rms, fmax = residuals(forces)
        if not np.isfinite(rms):
            raise RunFailure(f"a2 = {a2:.10g}: the energy or forces became NaN")
        if rms > self.max_residual:
            raise RunFailure(f"a2 = {a2:.10g}: {self.method} stopped at RMS force {rms:.3g} "
                             f"(max {fmax:.3g}), above the limit {self.max_residual:.3g}")
        self.previous = relaxed - (self.current - self.previous) if kick is not None else self.current
        self.current = relaxed
        return StepReport(a2=self.a2, rms_force=rms, max_force=fmax, minimizer_calls=calls)

    # ------------------------------------------------------------ internals
    def _forces(self, x: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        return reference.forces(x, self.model, self.a2)

    def _first_converged(self, guesses):
        """``(x, forces)`` of the first converged guess, or None."""
        for x in guesses:
            forces = self._forces(x)
            if reference.rms_force(forces) <= self.tolerance:
                return x, forces
        return None

    def _objective(self, shape):
        """``fun(v) -> (energy, gradient)`` for SciPy; raises :class:`_Converged` when done."""
        model, a2, tolerance, precise = self.model, self.a2, self.tolerance, self.precise_energy

        def fun(v: np.ndarray):
            self.evaluations += 1
            x = v.reshape(shape)
            if precise:
                forces = reference.forces(x, model, a2)
            else:
                energy, forces = reference.energy_and_forces(x, model, a2)
            if reference.rms_force(forces) <= tolerance:
                raise _Converged(x.copy(), forces)
            if precise:
                energy = precise_energy(x, model, a2)
            return energy, -forces.ravel()

        return fun

    def _minimize_once(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One minimizer call from ``x``; ``(positions, forces)`` where it ended."""
        if self.method == "reference-CG":
            result = reference.conjugate_gradient(x, self.model, self.a2, self.tolerance,
                                                  self.max_iterations or 100_000)
            self.evaluations += result.evaluations
            return result.positions, self._forces(result.positions)
        options = {"gtol": 0.0}
        if self.method == "L-BFGS-B":
            options["ftol"] = 0.0
        if self.max_iterations:
            options["maxiter"] = self.max_iterations
        try:
            result = minimize(self._objective(x.shape), x.ravel(), jac=True, method=self.method,
                              options=options)
        except _Converged as done:
            return done.x, done.forces
        end = result.x.reshape(x.shape)
        return end, self._forces(end)

    def _minimize(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Minimize with restarts; ``(positions, forces, calls)``."""
        calls = 0
        while True:
            x, forces = self._minimize_once(x)
            calls += 1
            rms = reference.rms_force(forces)
            if rms <= self.tolerance or calls > MAX_RESTARTS or not np.isfinite(rms):
                return x, forces, calls
