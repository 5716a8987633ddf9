"""The wrinkled branch of Eq. (sim): continuation of equilibria from the first bifurcation.

From the onset ``(s_c, n_c)`` the branch of wrinkled equilibria is followed in
the plane (strain, state) by pseudo-arclength continuation (Keller's method),
which passes the folds where the strain turns back.  The unknowns are the
positions ``x`` (2N x 2) and the strain ``s``; the equations are the
equilibrium of Eq. (sim) (the reference forces, ``[model.extra]`` terms
included) and the arclength condition ``t . (y - y_prev) = step`` along the
secant ``t`` of the last two points.  The branch is symmetric under the
mirror through the rung of particle 0, so each point is solved by Newton's
method in the subspace of mirror-symmetric displacements (which leaves out
the rotation, the pattern's phase and every antisymmetric mode), with the
x-translation pinned by a Lagrange multiplier and the analytic Hessian of
:mod:`mdwrinkle.model.hessian` (its ``[model.extra]`` blocks included), dense:
meant for N of a few hundred.  Where Newton lands far from the predictor,
next to a secondary bifurcation, it has gone onto the branch that crosses
there; the continuation follows it and records a ``branch switch``.

The branch starts from the weakly nonlinear prediction of
:mod:`mdwrinkle.theory.bifurcation` (two points at small amplitude, on the
side of ``s_c`` where the branch exists).  At every point the lowest
eigenvalues of the Hessian (rigid motions projected out) say whether the
equilibrium is stable (none negative); the pattern's *phase mode* (its
sliding along the ring, the quadrature partner of the critical mode, a
Goldstone mode of the continuum whose curvature the lattice makes tiny) is
recognised by its overlap with that partner and reported apart.  Where the
count of the other negative eigenvalues changes, the branch meets a secondary
bifurcation, and the eigenvector that
crossed zero is named by its dominant mode of the outer chain's radial
displacement (a long wave, period doubling ``n_c / 2``, or a localized
pattern of many modes).  The continuation stops at a target strain, an
amplitude, or where the chains cross (:func:`mdwrinkle.detect.events.broken`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.errors import ParameterError
from mdwrinkle.model import reference
from mdwrinkle.model.hessian import RingHessian
from mdwrinkle.theory.bifurcation import LandauExpansion, circular_state, critical_mode, landau_expansion

__all__ = ["Branch", "BranchPoint", "continue_branch", "dominant_mode", "mode_amplitude"]

#: Newton's tolerance on the largest residual force of a branch point.
FORCE_TOLERANCE = 1e-9

#: Newton iterations allowed per point before the step is halved.
NEWTON_ITERATIONS = 12

#: The lowest eigenvalues kept per point.
EIGENVALUES = 6

#: Weight of the strain in the arclength (strain is ~1e-4 where amplitudes are ~1e-2).
STRAIN_WEIGHT = 100.0


def _outer_radial(model: ModelParameters, displacement_or_positions: np.ndarray,
                  centre: bool) -> np.ndarray:
    outer = displacement_or_positions[:model.N]
    phi = 2.0 * np.pi * np.arange(model.N) / model.N
    radial = np.column_stack((np.cos(phi), np.sin(phi)))
    if centre:
        outer = outer - outer.mean(axis=0)
        return np.linalg.norm(outer, axis=1)
    return np.einsum("ij,ij->i", outer, radial)


def mode_amplitude(model: ModelParameters, positions: np.ndarray, mode: int) -> float:
    """Amplitude of mode ``mode`` of the outer chain's radius about its centroid
    (the convention of :data:`mdwrinkle.theory.bifurcation.AMPLITUDE_CONVENTION`)."""
    r = _outer_radial(model, positions, centre=True)
    return float(2.0 * np.abs(np.fft.rfft(r)[mode]) / model.N)


def dominant_mode(model: ModelParameters, vector: np.ndarray) -> int:
    """The dominant mode ``n >= 1`` of the outer chain's radial part of a displacement field."""
    power = np.abs(np.fft.rfft(_outer_radial(model, vector, centre=False))) ** 2
    power[0] = 0.0
    return int(np.argmax(power))


@dataclass(frozen=True)
class BranchPoint:
    """One equilibrium of the branch.

    Attributes
    ----------
    strain, amplitude, energy : float
        ``s``, the amplitude of mode ``n_c`` (:func:`mode_amplitude`) and ``E - E_circle(s)``.
    eigenvalues : tuple of float
        The lowest eigenvalues of the Hessian, rigid motions and the phase mode projected out.
    modes : tuple of int
        The dominant mode of each of their eigenvectors (:func:`dominant_mode`).
    phase_eigenvalue : float
        The curvature of the phase mode (the pattern sliding along the ring).
    stable : bool
        No negative eigenvalue among :attr:`eigenvalues` (beyond round-off).
    positions : (2N, 2) array
    """

    strain: float
    amplitude: float
    energy: float
    eigenvalues: tuple[float, ...]
    modes: tuple[int, ...]
    phase_eigenvalue: float
    stable: bool
    positions: np.ndarray = field(repr=False, compare=False)


@dataclass(frozen=True)
class Branch:
    """A continued branch: its points, the events met, and why it stopped."""

    expansion: LandauExpansion
    points: tuple[BranchPoint, ...]
    events: tuple[dict, ...]
    stopped: str

    def table(self) -> list[dict]:
        """One row per point (for ``branch.csv``)."""
        return [{"strain": p.strain, "amplitude": p.amplitude, "energy": p.energy,
                 "stable": p.stable, "lowest_eigenvalue": p.eigenvalues[0],
                 "lowest_mode": p.modes[0], "phase_eigenvalue": p.phase_eigenvalue}
                for p in self.points]

    def stable_range(self) -> tuple[float, float] | None:
        """``(s_first, s_last)`` of the stable points reached from the onset without a
        break, or None if the first point is already unstable."""
        stable = []
        for point in self.points:
            if not point.stable:
                break
            stable.append(point.strain)
        return (min(stable), max(stable)) if stable else None


def _mirror_basis(n: int) -> np.ndarray:
    """Orthonormal basis ``(4N, d)`` of the displacements symmetric under the mirror through
    the rung of particle 0 (particle ``j`` to ``-j``, ``y`` to ``-y``, both chains)."""
    columns = []
    for chain in (0, n):
        for j in range(n // 2 + 1):
            partner = (-j) % n
            a, b = 2 * (chain + j), 2 * (chain + partner)
            column = np.zeros(4 * n)
            column[a] += 1.0
            column[b] += 1.0
            columns.append(column / np.linalg.norm(column))
            if partner != j:
                column = np.zeros(4 * n)
                column[a + 1], column[b + 1] = 1.0, -1.0
                columns.append(column / np.sqrt(2.0))
    return np.array(columns).T


class _System:
    """The bordered equilibrium system of one model (see the module docstring), solved in
    the mirror-symmetric subspace where the branch lies: the rotation, the pattern's phase
    and every antisymmetric mode are out of it, so that an antisymmetric eigenvalue crossing
    zero (half of a degenerate pair) leaves Newton's matrix regular."""

    def __init__(self, model: ModelParameters, mode: int):
        self.model = model
        n = model.N
        phi = 2.0 * np.pi * np.arange(n) / n
        tangential = np.column_stack((-np.sin(phi), np.cos(phi)))
        gauge = np.zeros((4, 2 * n, 2))
        gauge[0, :, 0] = 1.0
        gauge[1, :, 1] = 1.0
        gauge[2] = np.vstack((tangential, tangential))
        # the pattern's phase: no sin(n_c phi) in the outer radial displacement.  The branch is
        # mirror-symmetric (through the rung of particle 0), so its multiplier is zero there;
        # it keeps Newton off the nearly free phase mode
        radial = np.column_stack((np.cos(phi), np.sin(phi)))
        gauge[3, :n] = np.sin(mode * phi)[:, None] * radial
        gauge = gauge.reshape(4, -1)
        self.symmetric = _mirror_basis(n)
        reduced = gauge @ self.symmetric  # the gauges left in the mirror-symmetric subspace
        keep = np.linalg.norm(reduced, axis=1) > 1e-8
        self.gauge = reduced[keep] / np.linalg.norm(reduced[keep], axis=1)[:, None]
        self.rings = RingHessian(model)

    def forces(self, x: np.ndarray, strain: float) -> np.ndarray:
        return reference.forces(x.reshape(-1, 2), self.model, self.model.a2_at(strain)).ravel()

    def hessian(self, x: np.ndarray, strain: float) -> np.ndarray:
        """The analytic Hessian of Eq. (sim) and its terms (:mod:`mdwrinkle.model.hessian`), dense."""
        return self.rings.matrix(x.reshape(-1, 2), self.model.a2_at(strain)).toarray()

    def force_slope(self, x: np.ndarray, strain: float) -> np.ndarray:
        """``d(-F)/ds`` at fixed positions."""
        ds = 1e-7
        return -(self.forces(x, strain + ds) - self.forces(x, strain - ds)) / (2 * ds)

    def spectrum(self, x: np.ndarray, strain: float, phase: np.ndarray):
        """The lowest eigenvalues and eigenvectors of the Hessian without the rigid motions,
        and the eigenvalue of the one most like ``phase`` (the phase mode), apart."""
        hessian = self.hessian(x, strain)
        positions = x.reshape(-1, 2)
        rigid = np.zeros((3,) + positions.shape)
        rigid[0, :, 0] = 1.0
        rigid[1, :, 1] = 1.0
        rigid[2] = np.column_stack((-positions[:, 1], positions[:, 0]))  # the rotation z x r
        q, _ = np.linalg.qr(rigid.reshape(3, -1).T, mode="complete")
        basis = q[:, 3:]  # the complement of the exact rigid motions of this state
        values, vectors = np.linalg.eigh(basis.T @ hessian @ basis)
        vectors = (basis @ vectors[:, :EIGENVALUES + 1]).T
        values = values[:EIGENVALUES + 1]
        overlap = np.abs(vectors @ (phase / np.linalg.norm(phase)))
        k = int(np.argmax(overlap))
        others = [i for i in range(len(values)) if i != k][:EIGENVALUES]
        return values[others], vectors[others], float(values[k])


def _solve_point(system: _System, y_guess: np.ndarray, reference_x: np.ndarray,
                 tangent: np.ndarray | None, anchor: np.ndarray | None, step: float,
                 amplitude_row: np.ndarray | None = None, amplitude: float = 0.0):
    """Newton on the bordered system; ``y = (x, s)``.  With ``tangent``: the arclength
    condition; else the amplitude condition ``amplitude_row . (x - x_circle) = amplitude``."""
    y = y_guess.copy()
    size = y.size - 1
    weights = np.ones(y.size)
    weights[-1] = STRAIN_WEIGHT
    for _ in range(NEWTON_ITERATIONS):
        x, s = y[:-1], float(y[-1])
        force = system.forces(x, s)
        gauge_residual = system.gauge @ (system.symmetric.T @ (x - reference_x))
        if tangent is not None:
            extra = float(tangent @ (weights * (y - anchor))) - step
            extra_row = np.concatenate((tangent[:-1] * weights[:-1], [tangent[-1] * weights[-1]]))
        else:
            circle = circular_state(system.model, s).ravel()
            extra = float(amplitude_row @ (x - circle)) - amplitude
            ds = 1e-7
            slope = -(amplitude_row @ (circular_state(system.model, s + ds).ravel()
                                       - circular_state(system.model, s - ds).ravel())) / (2 * ds)
            extra_row = np.concatenate((amplitude_row, [slope]))
        if (np.max(np.abs(force)) < FORCE_TOLERANCE and np.max(np.abs(gauge_residual)) < 1e-12
                and abs(extra) < 1e-12):
            return y
        hessian = system.hessian(x, s)
        basis = system.symmetric
        d, k = basis.shape[1], len(system.gauge)
        matrix = np.zeros((d + 1 + k, d + 1 + k))
        matrix[:d, :d] = basis.T @ hessian @ basis
        matrix[:d, d] = basis.T @ system.force_slope(x, s)
        matrix[:d, d + 1:] = system.gauge.T
        matrix[d + 1:, :d] = system.gauge
        matrix[d, :d] = extra_row[:size] @ basis
        matrix[d, d] = extra_row[size]
        rhs = np.concatenate((basis.T @ force, [-extra], -gauge_residual))
        solution = np.linalg.solve(matrix, rhs)
        y = y + np.concatenate((basis @ solution[:d], [solution[d]]))
    raise ArithmeticError("Newton did not converge")


def continue_branch(model: ModelParameters, expansion: LandauExpansion | None = None,
                    max_strain: float | None = None, max_amplitude: float | None = None,
                    points: int = 200, first_amplitude: float | None = None,
                    step: float | None = None) -> Branch:
    """Follow the wrinkled branch from the first bifurcation (see the module docstring).

    Parameters
    ----------
    model : ModelParameters
    expansion : LandauExpansion, optional
        The weakly nonlinear expansion (computed if not given).
    max_strain, max_amplitude : float, optional
        Stop past this strain or amplitude (default amplitude: the rung length a3).
    points : int
        Most branch points.
    first_amplitude : float, optional
        Amplitude of the first point (default ``a3 / 100``).
    step : float, optional
        Arclength of a step in (amplitude, STRAIN_WEIGHT strain) (default ``a3 / 100``).

    Raises
    ------
    ParameterError
        If the bifurcation cannot be expanded (:func:`~mdwrinkle.theory.bifurcation.landau_expansion`).
    """
    from mdwrinkle.detect.events import broken

    expansion = landau_expansion(model) if expansion is None else expansion
    if expansion.kind in ("undecided", "transcritical") or expansion.quadratic_slope >= 0:
        raise ParameterError(f"the bifurcation is {expansion.kind}: no branch to start from")
    if 2 * expansion.mode == model.N:
        raise ParameterError(f"mode {expansion.mode} = N/2: the zigzag has no phase to pin and "
                             "is not continued here")
    max_amplitude = model.a3 if max_amplitude is None else max_amplitude
    first = model.a3 / 100.0 if first_amplitude is None else first_amplitude
    step = model.a3 / 100.0 if step is None else step
    s_c, n = expansion.onset_strain, expansion.mode
    system = _System(model, n)
    v = critical_mode(model, s_c, n)
    phase_field = critical_mode(model, s_c, n, quadrature=True).ravel()
    phi = 2.0 * np.pi * np.arange(model.N) / model.N
    row = np.zeros((2 * model.N, 2))
    row[:model.N] = (2.0 / model.N) * np.cos(n * phi)[:, None] * np.column_stack((np.cos(phi), np.sin(phi)))
    row = row.ravel()

    def strain_at(a):  # the Landau branch: q'(s - s_c) a^2 + C4 a^4 stationary in a
        return s_c - 2.0 * expansion.quartic * a * a / expansion.quadratic_slope

    found: list[BranchPoint] = []
    events: list[dict] = []
    for _ in range(4):  # the Landau guess is good at small amplitude: smaller if Newton fails
        try:
            ys = []
            for a in (first, 1.5 * first):
                s = strain_at(a)
                guess = np.concatenate(((circular_state(model, s) + a * v).ravel(), [s]))
                reference_x = guess[:-1].copy()
                ys.append(_solve_point(system, guess, reference_x, None, None, 0.0, row, a))
            break
        except (ArithmeticError, np.linalg.LinAlgError):
            first /= 3.0
    else:
        raise ArithmeticError(f"Newton found no branch point near the Landau prediction down to "
                              f"amplitude {first:.3g}")
    reference_x = ys[0][:-1].copy()
    weights = np.ones(ys[0].size)
    weights[-1] = STRAIN_WEIGHT
    stopped = f"{points} points"
    y_prev, y = ys
    candidates = [y_prev, y]
    while True:
        for y_point in candidates:
            x, s = y_point[:-1].reshape(-1, 2), float(y_point[-1])
            values, vectors, phase_value = system.spectrum(y_point[:-1], s, phase_field)
            floor = 1e-8 * max(1.0, float(np.max(np.abs(values))))
            point = BranchPoint(
                strain=s, amplitude=mode_amplitude(model, x, n),
                energy=float(reference.energy(x, model, model.a2_at(s))
                             - reference.energy(circular_state(model, s), model, model.a2_at(s))),
                eigenvalues=tuple(float(e) for e in values),
                modes=tuple(dominant_mode(model, w.reshape(-1, 2)) for w in vectors),
                phase_eigenvalue=phase_value, stable=bool(values[0] > -floor), positions=x)
            if found:
                previous = found[-1]
                before = sum(e < -floor for e in previous.eigenvalues)
                now = sum(e < -floor for e in point.eigenvalues)
                if now != before:  # the eigenvalue that crossed zero, by its place in the order
                    crossed = point.modes[before] if now > before else previous.modes[now]
                    events.append({"event": "secondary bifurcation", "strain": 0.5 * (s + previous.strain),
                                   "amplitude": 0.5 * (point.amplitude + previous.amplitude),
                                   "mode": crossed, "change": int(now - before)})
                if len(found) >= 2 and (s - previous.strain) * (previous.strain - found[-2].strain) < 0:
                    events.append({"event": "fold", "strain": previous.strain,
                                   "amplitude": previous.amplitude})
            found.append(point)
        candidates = []
        last = found[-1]
        if broken(last.positions) is not None:
            events.append({"event": "crossing", "strain": last.strain, "amplitude": last.amplitude})
            stopped = "the chains cross"
            break
        if last.amplitude >= max_amplitude:
            stopped = f"amplitude {max_amplitude:g} reached"
            break
        if max_strain is not None and last.strain >= max_strain:
            stopped = f"strain {max_strain:g} reached"
            break
        if len(found) >= points:
            break
        secant = weights * (y - y_prev)
        tangent = secant / np.linalg.norm(secant)
        # the step, then smaller ones (a fold), then larger ones: a branch point (an eigenvalue
        # pair crossing zero) leaves the Jacobian singular nearby, and a longer step passes it
        for length in step * np.array([1.0, 0.5, 0.25, 0.125, 2.0, 4.0]):
            guess = y + length * tangent / weights
            try:
                y_next = _solve_point(system, guess, reference_x, tangent, y, length)
            except (ArithmeticError, np.linalg.LinAlgError):
                continue
            # far off the predictor, Newton has gone onto a branch that crosses this one
            moved = weights * (y_next - y)
            switched = np.linalg.norm(moved - length * tangent) > 0.5 * length
            break
        else:
            stopped = "Newton failed at every step length"
            break
        if switched:
            events.append({"event": "branch switch", "strain": float(y_next[-1]),
                           "amplitude": mode_amplitude(model, y_next[:-1].reshape(-1, 2), n)})
        y_prev, y = y, y_next
        candidates = [y]
    return Branch(expansion=expansion, points=tuple(found), events=tuple(events), stopped=stopped)
