"""Reference implementation of Eq. (sim): energy by term, analytic forces, and CG.

Standard library and NumPy only: this module is the independent computation
against which the OpenMM system (``mdwrinkle.model.openmm_system``) is validated.
The terms of ``[model.extra]`` are added from their NumPy form in
:mod:`mdwrinkle.model.terms`.

The energy of Eq. (sim) is, with chain 1 the outer and chain 2 the inner chain,

.. math::

    F = -J \\sum_i \\hat n_{i+1}\\cdot\\hat n_i
        + \\sum_{j=1}^{2}\\sum_i V_j (|r_{j,i+1} - r_{j,i}| - a_j)^2
        + \\sum_i V_3 (|r_{1,i} - r_{2,i}| - a_3)^2 .

The unit normal :math:`\\hat n_i` is the tangent :math:`\\hat t_i` turned by
90 degrees, so :math:`\\hat n_{i+1}\\cdot\\hat n_i = \\hat t_{i+1}\\cdot\\hat t_i`.
Two definitions of the tangent (see ``model.bending``):

* ``"neighbor"``: :math:`\\hat t_i \\propto r_{i+1} - r_{i-1}`, the normal "to the
  line connecting the particle's two nearest neighbours" (4-body term
  ``i-1, i, i+1, i+2``).  The even and odd sublattices enter only through
  chords of the *other* sublattice, so a zigzag (mode N/2) that moves the two
  sublattices radially apart costs no bending energy.
* ``"bond"``: :math:`\\hat t_i \\propto r_{i+1} - r_i`, the bond normal (3-body
  term ``i, i+1, i+2``, the usual discrete bending angle).

For a perfect N-gon both give ``-N J cos(2 pi / N)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from mdwrinkle.model.terms.registry import shared_terms_of
from mdwrinkle.model.geometry import split_chains
from mdwrinkle.config.schema import ModelParameters

#: Energy terms, in the order of the OpenMM force groups.
TERMS = ("bending", "outer_springs", "inner_springs", "rungs")

#: (lo, hi) index offsets of the chord that defines tangent i: r_{i+hi} - r_{i+lo}.
CHORD_OFFSETS = {"neighbor": (-1, 1), "bond": (0, 1)}


# The terms below hold positions component first, ``(2, n)``: row 0 the x, row 1 the y
# coordinates, so that every NumPy operation runs along a row of n numbers.

def _shift(a: np.ndarray, k: int) -> np.ndarray:
    """``a[:, (i + k) % n]`` column by column (``np.roll(a, -k, axis=1)``, without its overhead)."""
    return np.concatenate((a[:, k:], a[:, :k]), axis=1) if k else a


def _norms(u: np.ndarray) -> np.ndarray:
    """Lengths of the columns of ``u`` ``(2, n)``."""
    return np.sqrt(u[0] * u[0] + u[1] * u[1])


def _dots(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Column-by-column dot products of ``u`` and ``v`` ``(2, n)``."""
    return u[0] * v[0] + u[1] * v[1]


def _chords(chain: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Chord ``i`` = ``chain[:, i + hi] - chain[:, i + lo]`` on the closed chain."""
    return _shift(chain, hi) - _shift(chain, lo)


def _bending(outer: np.ndarray, J: float, bending: str, with_gradient: bool):
    lo, hi = CHORD_OFFSETS[bending]
    u = _chords(outer, lo, hi)
    length = _norms(u)
    t = u / length
    t_next = _shift(t, 1)
    energy = -J * float(np.sum(_dots(t_next, t)))
    if not with_gradient:
        return energy, None
    # dE/du_i = -J [s_i - (s_i . t_i) t_i] / |u_i|, with s_i = t_{i+1} + t_{i-1}
    s = t_next + _shift(t, -1)
    g = -J * (s - _dots(s, t) * t) / length
    # u_i = r_{i+hi} - r_{i+lo}  =>  dE/dr_k = g_{k-hi} - g_{k-lo}
    return energy, _shift(g, -hi) - _shift(g, -lo)


def _spring_chain(chain: np.ndarray, V: float, rest: float, with_gradient: bool):
    d = _shift(chain, 1) - chain
    length = _norms(d)
    stretch = length - rest
    energy = V * float(np.dot(stretch, stretch))
    if not with_gradient:
        return energy, None
    h = (2.0 * V * stretch / length) * d  # dE/d(d_i)
    return energy, _shift(h, -1) - h  # d_i = r_{i+1} - r_i


def _rungs(outer: np.ndarray, inner: np.ndarray, V: float, rest: float, with_gradient: bool):
    d = outer - inner
    length = _norms(d)
    stretch = length - rest
    energy = V * float(np.dot(stretch, stretch))
    if not with_gradient:
        return energy, None
    h = (2.0 * V * stretch / length) * d
    return energy, (h, -h)


def _evaluate(positions: np.ndarray, model: ModelParameters, a2: float, with_gradient: bool):
    positions = np.asarray(positions, dtype=float)
    n = model.N
    both = np.ascontiguousarray(positions.T)   # component first (2, 2N)
    outer, inner = both[:, :n], both[:, n:]
    e_bend, g_bend = _bending(outer, model.J, model.bending, with_gradient)
    e_outer, g_outer = _spring_chain(outer, model.V1, model.a1, with_gradient)
    e_inner, g_inner = _spring_chain(inner, model.V2, a2, with_gradient)
    e_rung, g_rung = _rungs(outer, inner, model.V3, model.a3, with_gradient)
    energies = dict(zip(TERMS, (e_bend, e_outer, e_inner, e_rung)))
    extras = shared_terms_of(model)
    if not with_gradient:
        for term in extras:
            energies[term.name] = term.energy(positions)
        return energies, None
    gradient = np.empty_like(both)
    np.add(g_bend, g_outer, out=gradient[:, :n])
    gradient[:, :n] += g_rung[0]
    np.add(g_inner, g_rung[1], out=gradient[:, n:])
    gradient = np.ascontiguousarray(gradient.T)
    for term in extras:
        energies[term.name], g_extra = term.energy_and_gradient(positions)
        gradient += g_extra
    return energies, gradient


def energy_terms(positions: np.ndarray, model: ModelParameters, a2: float) -> dict[str, float]:
    """Energy of Eq. (sim) split by term, in the paper's convention.

    Parameters
    ----------
    positions : (2N, 2) array
        Outer chain first, then inner chain.
    model : ModelParameters
    a2 : float
        Current rest length of the inner springs.

    Returns
    -------
    dict
        ``bending``, ``outer_springs``, ``inner_springs``, ``rungs``, then the
        terms of ``model.extra`` by name (:mod:`mdwrinkle.model.terms`).
    """
    return _evaluate(positions, model, a2, with_gradient=False)[0]


def energy(positions: np.ndarray, model: ModelParameters, a2: float) -> float:
    """Total energy F of Eq. (sim)."""
    return sum(energy_terms(positions, model, a2).values())


def forces(positions: np.ndarray, model: ModelParameters, a2: float) -> np.ndarray:
    """Analytic forces ``-dF/dr`` of Eq. (sim), shape ``(2N, 2)``."""
    return -_evaluate(positions, model, a2, with_gradient=True)[1]


def energy_and_forces(positions: np.ndarray, model: ModelParameters, a2: float):
    """``(total energy, forces)`` in one pass."""
    energies, gradient = _evaluate(positions, model, a2, with_gradient=True)
    return sum(energies.values()), -gradient


def perfect_ring_bending_energy(model: ModelParameters) -> float:
    """Bending energy of a perfect N-gon, ``-N J cos(2 pi / N)``, for both definitions."""
    return -model.N * model.J * np.cos(2.0 * np.pi / model.N)


# ----------------------------------------------------------------- the minimizer
@dataclass(frozen=True)
class MinimizationResult:
    """Outcome of :func:`conjugate_gradient`.

    ``converged`` is True when the RMS force per particle fell to the tolerance.
    """

    positions: np.ndarray
    energy: float
    rms_force: float
    max_force: float
    iterations: int
    evaluations: int
    converged: bool


def rms_force(f: np.ndarray) -> float:
    """``sqrt(mean over particles of |F_i|^2)``, OpenMM's convergence measure."""
    return float(np.sqrt(np.mean(np.sum(f * f, axis=1))))


def _line_minimum(slope: Callable[[float], float], slope_at_zero: float, step: float,
                  max_evaluations: int) -> tuple[float, int]:
    """Find a zero of the directional derivative along the search direction.

    ``slope(alpha)`` is ``d F(x + alpha d) / d alpha``; ``slope_at_zero < 0``.
    A bracket ``[a, b]`` with ``slope(a) < 0 < slope(b)`` is grown from
    ``step`` and refined by safeguarded secant (regula falsi) steps, the
    derivative-using line search of Numerical Recipes (``dlinmin``/``dbrent``).
    Only slopes are used: near a minimum the energy changes by about
    ``|F|^2 / k``, far below the round-off of the energy itself, while the
    slope stays accurate.  Returns ``(alpha, evaluations)``, stopping once the
    slope's magnitude is at most ``1e-3 |slope_at_zero|`` (a near-exact line
    search, which conjugate gradients needs to keep its directions conjugate).
    """
    a, ga = 0.0, slope_at_zero
    b, gb = step, slope(step)
    evaluations = 1
    while gb < 0 and evaluations < max_evaluations:  # expand the bracket
        a, ga = b, gb
        b *= 2.0
        gb = slope(b)
        evaluations += 1
    if gb < 0:
        return b, evaluations
    best_alpha, best_slope = (a, ga) if abs(ga) < abs(gb) else (b, gb)
    while evaluations < max_evaluations and abs(best_slope) > 1e-3 * abs(slope_at_zero):
        c = a - ga * (b - a) / (gb - ga)
        if not (a + 0.05 * (b - a) < c < b - 0.05 * (b - a)):
            c = 0.5 * (a + b)
        gc = slope(c)
        evaluations += 1
        if abs(gc) < abs(best_slope):
            best_alpha, best_slope = c, gc
        if gc < 0:
            a, ga = c, gc
        else:
            b, gb = c, gc
    return best_alpha, evaluations


#: Numerical Recipes' ``EPS`` in the ``frprmn`` stopping rule (guards F ~ 0).
FRPRMN_EPS = 1e-10


def frprmn_converged(e_new: float, e_old: float, ftol: float) -> bool:
    """Numerical Recipes' ``frprmn`` test: ``2|F_new - F_old| <= ftol (|F_new| + |F_old| + EPS)``."""
    return 2.0 * abs(e_new - e_old) <= ftol * (abs(e_new) + abs(e_old) + FRPRMN_EPS)


def conjugate_gradient(
    positions: np.ndarray,
    model: ModelParameters,
    a2: float,
    tolerance: float = 1e-8,
    max_iterations: int = 100_000,
    ftol: float | None = None,
) -> MinimizationResult:
    """Relax the rings by nonlinear conjugate gradients (Polak-Ribiere).

    This is the minimizer the paper names (Numerical Recipes' ``frprmn`` with a
    derivative line search), with the Polak-Ribiere-plus update and a restart
    along the steepest descent whenever the direction is not a descent one.

    Convergence criterion: the RMS force per particle (see :func:`rms_force`)
    is at most ``tolerance``, the same measure as OpenMM's
    ``LocalEnergyMinimizer``, so both minimizers can be asked for the same
    final convergence.

    Parameters
    ----------
    positions : (2N, 2) array
        Start; not modified.
    model, a2
        The energy (Eq. sim) to minimize.
    tolerance : float
        RMS force at which to stop.
    max_iterations : int
        CG iterations allowed before giving up (``converged`` is then False).
    ftol : float, optional
        If given, stop instead by Numerical Recipes' rule on the energy of
        Eq. (sim) after each line minimization (:func:`frprmn_converged`), as
        the paper's ``frprmn`` did; ``converged`` is then whether that rule
        fired.  The energy is in the paper's convention (the bending term
        ``-J n.n`` makes ``|F| ~ N J``), which sets the scale ``ftol`` is
        relative to.
    """
    x = np.array(positions, dtype=float)
    f = forces(x, model, a2)
    evaluations = 1
    direction = f.copy()
    f_dot_f = float(np.vdot(f, f))
    step = 1e-3
    iterations = 0
    e_old = energy(x, model, a2) if ftol is not None else None
    stopped_by_ftol = False
    while iterations < max_iterations and (ftol is not None or rms_force(f) > tolerance):
        if not np.any(f):  # an exact stationary point (frprmn's gg == 0)
            stopped_by_ftol = True
            break
        slope0 = -float(np.vdot(f, direction))
        if slope0 >= 0:  # not a descent direction: restart along the force
            direction, slope0 = f.copy(), -f_dot_f
        d_norm = np.sqrt(float(np.vdot(direction, direction)))

        def slope(alpha, x=x, direction=direction):
            return -float(np.vdot(forces(x + alpha * direction, model, a2), direction))

        alpha, used = _line_minimum(slope, slope0, step / d_norm, max_evaluations=40)
        evaluations += used
        x = x + alpha * direction
        f_new = forces(x, model, a2)
        evaluations += 1
        step = max(alpha * d_norm, 1e-14)
        beta = max(0.0, float(np.vdot(f_new, f_new - f)) / f_dot_f)  # Polak-Ribiere+
        direction = f_new + beta * direction
        f, f_dot_f = f_new, float(np.vdot(f_new, f_new))
        iterations += 1
        if ftol is not None:
            e_new = energy(x, model, a2)
            if frprmn_converged(e_new, e_old, ftol):
                stopped_by_ftol = True
                break
            e_old = e_new
    residual = rms_force(f)
    return MinimizationResult(
        positions=x,
        energy=energy(x, model, a2),
        rms_force=residual,
        max_force=float(np.max(np.linalg.norm(f, axis=1))),
        iterations=iterations,
        evaluations=evaluations,
        converged=stopped_by_ftol if ftol is not None else residual <= tolerance,
    )
