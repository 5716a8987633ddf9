"""The wrinkled branch of Eq. (sim): continuation of equilibria from the first bifurcation.

From the onset ``(s_c, n_c)`` the branch of wrinkled equilibria is followed in
the plane (strain, state) by pseudo-arclength continuation (Keller's method),
which passes the folds where the strain turns back.  The unknowns are the
positions ``x`` (2N x 2) and the strain ``s``; the equations are the
equilibrium of Eq. (sim) (the reference forces, ``[model.extra]`` terms
included) and the arclength condition ``t . (y - y_prev) = step`` along the
secant ``t`` of the last two points, ``y`` weighted as (positions,
:data:`STRAIN_WEIGHT` strain): near the onset, where ``ds/da -> 0``, the step is
one in amplitude.  The step adapts (:func:`_adapted`): longer after a Newton of
at most :data:`FAST_NEWTON` iterations, shorter after a slow one, halved (down to
the first step) when Newton fails or lands farther than :data:`OFF_PREDICTOR`
steps from the predictor.  The branch is symmetric under the
mirror through the rung of particle 0, so each point is solved by Newton's
method in the subspace of mirror-symmetric displacements (which leaves out
the rotation, the pattern's phase and every antisymmetric mode), with the
x-translation pinned by a Lagrange multiplier and the analytic Hessian of
:mod:`mdwrinkle.model.hessian` (its ``[model.extra]`` blocks included), sparse,
the bordered system solved by a sparse LU.  Where Newton lands far from the
predictor even at the shortest step, next to a secondary bifurcation, it has gone
onto the branch that crosses there; the continuation follows it and records a
``branch switch``.

The branch starts from the weakly nonlinear prediction of
:mod:`mdwrinkle.theory.bifurcation` (two points at small amplitude, on the
side of ``s_c`` where the branch exists).  At every point the lowest
eigenvalues of the Hessian (rigid motions projected out), every negative one
among them, say whether the equilibrium is stable (none negative); they are
computed in the Hessian's mirror-symmetric and antisymmetric blocks apart
(dense, on one BLAS thread).  The pattern's *phase mode* (its
sliding along the ring, the quadrature partner of the critical mode, a
Goldstone mode of the continuum whose curvature the lattice makes tiny) is
recognised by its overlap with that partner and reported apart.  Where the
count of the other negative eigenvalues changes, the branch meets a secondary
bifurcation, and the eigenvector that
crossed zero is named by its dominant mode of the outer chain's radial
displacement (a long wave, period doubling ``n_c / 2``, or a localized
pattern of many modes).  The continuation ends where the chains meet:
**contact** (with ``[model.extra.excluded_volume]``, a particle entering the
term's range) or **crossing** (the chains broken, or a rung inverted),
:func:`mdwrinkle.detect.contact.contact_or_crossing`; a contact term's stiffness
jumps at its range, so Newton may stop one step short of it, and the event is
then read on the predictor.  It also stops at a target strain or amplitude, or
after a number of points.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.detect.contact import chain_gap, contact_or_crossing
from mdwrinkle.errors import ParameterError
from mdwrinkle.model import reference
from mdwrinkle.model.hessian import RingHessian
from mdwrinkle.util.blas_threads import one_blas_thread
from mdwrinkle.theory.bifurcation import LandauExpansion, circular_state, critical_mode, landau_expansion

__all__ = ["Branch", "BranchPoint", "continue_branch", "dominant_mode", "mode_amplitude"]

#: Newton's tolerance on the largest residual force of a branch point.
FORCE_TOLERANCE = 1e-9

#: Newton iterations allowed per point before the step is halved.
NEWTON_ITERATIONS = 12

#: The lowest eigenvalues kept per point, beyond the negative ones (all kept).
EIGENVALUES = 6

#: Weight of the strain in the arclength (strain is ~1e-4 where amplitudes are ~1e-2).
STRAIN_WEIGHT = 100.0

#: The longest step, in units of ``a3 sqrt(N)`` (a change of about a3 / 20 in the amplitude).
MAX_STEP = 0.2

#: The shortest step, relative to the first.
MIN_STEP = 1.0

#: A step whose Newton converged in at most this many iterations is followed by a longer one.
FAST_NEWTON = 3

#: ... in at least this many, by a shorter one.
SLOW_NEWTON = 7

#: The factor of a step's growth or shrinkage.
GROWTH = 1.5

#: A corrected point farther than this many step lengths from its predictor is refused
#: (the step halved): a sharp turn of the branch, or Newton drawn onto a crossing branch.
OFF_PREDICTOR = 1.0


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
    gap : float
        The smallest distance between a particle of one chain and a segment of the other
        (:func:`mdwrinkle.detect.contact.chain_gap`).
    """

    strain: float
    amplitude: float
    energy: float
    eigenvalues: tuple[float, ...]
    modes: tuple[int, ...]
    phase_eigenvalue: float
    stable: bool
    positions: np.ndarray = field(repr=False, compare=False)
    gap: float = math.nan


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
                 "lowest_mode": p.modes[0], "phase_eigenvalue": p.phase_eigenvalue,
                 "gap": p.gap}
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


def _mirror_bases(n: int) -> tuple[scipy.sparse.csr_matrix, scipy.sparse.csr_matrix]:
    """Orthonormal bases ``(4N, d)`` of the displacements symmetric and antisymmetric under
    the mirror through the rung of particle 0 (particle ``j`` to ``-j``, ``y`` to ``-y``,
    both chains), sparse, columns ordered by cell (so ``B^T H B`` stays banded)."""
    columns: dict[bool, list[tuple[tuple[int, ...], tuple[float, ...]]]] = {True: [], False: []}
    for j in range(n // 2 + 1):
        partner = (-j) % n
        for chain in (0, n):
            a, b = 2 * (chain + j), 2 * (chain + partner)
            if partner == j:  # on the mirror: x symmetric, y antisymmetric
                columns[True].append(((a,), (1.0,)))
                columns[False].append(((a + 1,), (1.0,)))
                continue
            r = 1.0 / math.sqrt(2.0)
            columns[True] += [((a, b), (r, r)), ((a + 1, b + 1), (r, -r))]
            columns[False] += [((a, b), (r, -r)), ((a + 1, b + 1), (r, r))]
    bases = []
    for symmetric in (True, False):
        rows, cols, values = [], [], []
        for k, (dofs, weights) in enumerate(columns[symmetric]):
            rows += dofs
            cols += [k] * len(dofs)
            values += weights
        bases.append(scipy.sparse.csr_matrix((values, (rows, cols)),
                                             shape=(4 * n, len(columns[symmetric]))))
    return bases[0], bases[1]


def _lowest(matrix: np.ndarray, rigid: np.ndarray, count: int):
    """The ``count`` lowest eigenpairs of the symmetric ``matrix`` on the complement of
    the columns of ``rigid``: those are projected out and lifted above the whole
    spectrum (a shift beyond Gershgorin's bound), so that the rest is exact."""
    q, _ = np.linalg.qr(rigid)
    hq = matrix @ q
    projected = (matrix - q @ hq.T - hq @ q.T + q @ (q.T @ hq) @ q.T)
    lift = 2.0 * float(np.max(np.sum(np.abs(matrix), axis=1))) + 1.0
    projected += lift * (q @ q.T)
    projected = 0.5 * (projected + projected.T)
    return scipy.linalg.eigh(projected, subset_by_index=[0, count - 1])


class _System:
    """The bordered equilibrium system of one model (see the module docstring), solved in
    the mirror-symmetric subspace where the branch lies: the rotation, the pattern's phase
    and every antisymmetric mode are out of it, so that an antisymmetric eigenvalue crossing
    zero (half of a degenerate pair) leaves Newton's matrix regular.  The Hessian is sparse
    throughout; its mirror blocks are dense only for the eigenvalues."""

    def __init__(self, model: ModelParameters, mode: int):
        self.model = model
        n = model.N
        phi = 2.0 * np.pi * np.arange(n) / n
        self.symmetric, self.antisymmetric = _mirror_bases(n)
        # the x-translation is the one rigid motion (gauge) left in the symmetric subspace
        gauge = np.zeros((2 * n, 2))
        gauge[:, 0] = 1.0
        reduced = self.symmetric.T @ gauge.ravel()
        self.gauge = (reduced / np.linalg.norm(reduced))[None, :]
        radial = np.column_stack((np.cos(phi), np.sin(phi)))
        self.phase_probe = np.zeros((2 * n, 2))
        self.phase_probe[:n] = np.sin(mode * phi)[:, None] * radial
        self.rings = RingHessian(model)
        self._counts = [EIGENVALUES, EIGENVALUES + 1]  # eigenpairs sought per mirror block

    def forces(self, x: np.ndarray, strain: float) -> np.ndarray:
        return reference.forces(x.reshape(-1, 2), self.model, self.model.a2_at(strain)).ravel()

    def hessian(self, x: np.ndarray, strain: float) -> scipy.sparse.csr_matrix:
        """The analytic Hessian of Eq. (sim) and its terms (:mod:`mdwrinkle.model.hessian`), sparse."""
        return self.rings.matrix(x.reshape(-1, 2), self.model.a2_at(strain))

    def force_slope(self, x: np.ndarray, strain: float) -> np.ndarray:
        """``d(-F)/ds`` at fixed positions."""
        ds = 1e-7
        return -(self.forces(x, strain + ds) - self.forces(x, strain - ds)) / (2 * ds)

    def spectrum(self, x: np.ndarray, strain: float, phase: np.ndarray):
        """The lowest eigenvalues and eigenvectors of the Hessian without the rigid motions
        (every negative one and the next :data:`EIGENVALUES`, at least), and the eigenvalue
        of the one most like ``phase`` (the phase mode), apart.

        The Hessian of a mirror-symmetric state splits into its symmetric and
        antisymmetric blocks; the x-translation lies in the first, the
        y-translation, the rotation and the phase mode in the second."""
        hessian = self.hessian(x, strain)
        positions = x.reshape(-1, 2)
        rigid = np.zeros((3,) + positions.shape)
        rigid[0, :, 0] = 1.0
        rigid[1, :, 1] = 1.0
        rigid[2] = np.column_stack((-positions[:, 1], positions[:, 0]))  # the rotation z x r
        rigid = rigid.reshape(3, -1).T
        found_values, found_vectors = [], []
        for side, (basis, motions, extra) in enumerate(((self.symmetric, rigid[:, :1], 0),
                                                        (self.antisymmetric, rigid[:, 1:], 1))):
            block = (basis.T @ hessian @ basis).toarray()
            count = self._counts[side]  # as many as the last point needed
            while True:  # until the block's negative eigenvalues are all among those found
                values, vectors = _lowest(block, basis.T @ motions, min(count, block.shape[0]))
                wanted = int(np.sum(values < 0.0)) + EIGENVALUES + extra
                if wanted <= count or count >= block.shape[0]:
                    break
                count = max(2 * count, wanted + 2)
            self._counts[side] = max(EIGENVALUES + extra, wanted + 2)
            found_values.append(values)
            found_vectors.append((basis @ vectors).T)
        values = np.concatenate(found_values)
        vectors = np.vstack(found_vectors)
        order = np.argsort(values)
        values, vectors = values[order], vectors[order]
        overlap = np.abs(vectors @ (phase / np.linalg.norm(phase)))
        k = int(np.argmax(overlap))
        others = [i for i in range(len(values)) if i != k]
        keep = max(EIGENVALUES, int(np.sum(values[others] < 0.0)) + 1)
        others = others[:keep]
        return values[others], vectors[others], float(values[k])


def _solve_point(system: _System, y_guess: np.ndarray, reference_x: np.ndarray,
                 tangent: np.ndarray | None, anchor: np.ndarray | None, step: float,
                 amplitude_row: np.ndarray | None = None, amplitude: float = 0.0):
    """Newton on the bordered system; ``y = (x, s)``.  With ``tangent``: the arclength
    condition; else the amplitude condition ``amplitude_row . (x - x_circle) = amplitude``.
    Returns the solution and the number of Newton iterations it took."""
    y = y_guess.copy()
    # onto the mirror-symmetric states: Newton moves only in them, and an antisymmetric
    # round-off carried from point to point by the predictor would grow into a residual
    # force it cannot remove
    y[:-1] = system.symmetric @ (system.symmetric.T @ y[:-1])
    size = y.size - 1
    weights = np.ones(y.size)
    weights[-1] = STRAIN_WEIGHT
    basis = system.symmetric
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a diverging Newton
        return _newton(system, y, reference_x, tangent, anchor, step, amplitude_row, amplitude,
                       basis, size, weights)


def _newton(system, y, reference_x, tangent, anchor, step, amplitude_row, amplitude, basis,
            size, weights):
    for iteration in range(NEWTON_ITERATIONS + 1):
        x, s = y[:-1], float(y[-1])
        force = system.forces(x, s)
        if not np.all(np.isfinite(force)):
            break
        gauge_residual = system.gauge @ (basis.T @ (x - reference_x))
        if tangent is not None:
            extra = float(tangent @ (weights * (y - anchor))) - step
            extra_row = tangent * weights
        else:
            circle = circular_state(system.model, s).ravel()
            extra = float(amplitude_row @ (x - circle)) - amplitude
            ds = 1e-7
            slope = -(amplitude_row @ (circular_state(system.model, s + ds).ravel()
                                       - circular_state(system.model, s - ds).ravel())) / (2 * ds)
            extra_row = np.concatenate((amplitude_row, [slope]))
        if (np.max(np.abs(force)) < FORCE_TOLERANCE and np.max(np.abs(gauge_residual)) < 1e-12
                and abs(extra) < 1e-12):
            return y, iteration
        if iteration == NEWTON_ITERATIONS or not np.all(np.isfinite(y)):
            break
        block = basis.T @ system.hessian(x, s) @ basis
        slope_column = basis.T @ system.force_slope(x, s)
        matrix = scipy.sparse.bmat([
            [block, slope_column[:, None], system.gauge.T],
            [(basis.T @ extra_row[:size])[None, :], np.array([[extra_row[size]]]), None],
            [system.gauge, None, None]], format="csc")
        rhs = np.concatenate((basis.T @ force, [-extra], -gauge_residual))
        with warnings.catch_warnings():
            warnings.simplefilter("error", scipy.sparse.linalg.MatrixRankWarning)
            try:
                solution = scipy.sparse.linalg.splu(matrix, permc_spec="MMD_AT_PLUS_A").solve(rhs)
            except (scipy.sparse.linalg.MatrixRankWarning, RuntimeError) as error:
                raise np.linalg.LinAlgError("singular Newton matrix") from error
        d = block.shape[0]
        y = y + np.concatenate((basis @ solution[:d], [solution[d]]))
    raise ArithmeticError("Newton did not converge")


def _point(system: _System, y: np.ndarray, n: int, phase_field: np.ndarray) -> BranchPoint:
    """The branch point at ``y = (x, s)``: amplitude, energy, spectrum, gap."""
    model = system.model
    x, s = y[:-1].reshape(-1, 2), float(y[-1])
    values, vectors, phase_value = system.spectrum(y[:-1], s, phase_field)
    floor = 1e-8 * max(1.0, float(np.max(np.abs(values))))
    return BranchPoint(
        strain=s, amplitude=mode_amplitude(model, x, n),
        energy=float(reference.energy(x, model, model.a2_at(s))
                     - reference.energy(circular_state(model, s), model, model.a2_at(s))),
        eigenvalues=tuple(float(e) for e in values),
        modes=tuple(dominant_mode(model, w.reshape(-1, 2)) for w in vectors),
        phase_eigenvalue=phase_value, stable=bool(values[0] > -floor), positions=x,
        gap=chain_gap(x))


def _unstable_count(point: BranchPoint) -> int:
    floor = 1e-8 * max(1.0, max(abs(e) for e in point.eigenvalues))
    return sum(e < -floor for e in point.eigenvalues)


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
        Stop past this strain or amplitude (default: neither; the branch ends at
        contact or crossing, :func:`mdwrinkle.detect.contact.contact_or_crossing`).
    points : int
        Most branch points.
    first_amplitude : float, optional
        Amplitude of the first point (default ``a3 / 100``).
    step : float, optional
        First arclength of a step in (positions, STRAIN_WEIGHT strain) (default
        ``a3 / 100``); it then adapts between ``step / 64`` and :data:`MAX_STEP`
        ``a3 sqrt(N)`` (:func:`_adapted`).

    Raises
    ------
    ParameterError
        If the bifurcation cannot be expanded (:func:`~mdwrinkle.theory.bifurcation.landau_expansion`).
    """
    expansion = landau_expansion(model) if expansion is None else expansion
    with one_blas_thread():  # dense blocks of a few hundred: BLAS threads only spin
        return _continue(model, expansion, max_strain, max_amplitude, points, first_amplitude, step)


def _continue(model, expansion, max_strain, max_amplitude, points, first_amplitude, step) -> Branch:
    if expansion.kind in ("undecided", "transcritical") or expansion.quadratic_slope >= 0:
        raise ParameterError(f"the bifurcation is {expansion.kind}: no branch to start from")
    if 2 * expansion.mode == model.N:
        raise ParameterError(f"mode {expansion.mode} = N/2: the zigzag has no phase to pin and "
                             "is not continued here")
    first = model.a3 / 100.0 if first_amplitude is None else first_amplitude
    step = model.a3 / 100.0 if step is None else step
    shortest, longest = step * MIN_STEP, MAX_STEP * model.a3 * math.sqrt(model.N)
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

    events: list[dict] = []
    for _ in range(4):  # the Landau guess is good at small amplitude: smaller if Newton fails
        try:
            ys = []
            for a in (first, 1.5 * first):
                s = strain_at(a)
                guess = np.concatenate(((circular_state(model, s) + a * v).ravel(), [s]))
                reference_x = guess[:-1].copy()
                ys.append(_solve_point(system, guess, reference_x, None, None, 0.0, row, a)[0])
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
    found = [_point(system, y_prev, n, phase_field)]
    candidates = [y]
    while True:
        for y_point in candidates:
            point = _point(system, y_point, n, phase_field)
            previous = found[-1]
            before, now = _unstable_count(previous), _unstable_count(point)
            if now != before:  # the eigenvalue that crossed zero, by its place in the order
                place = min(before, now)
                crossed = point.modes[place] if now > before else previous.modes[place]
                # where it crossed: linear in the arclength between the two points
                old_value, new_value = previous.eigenvalues[place], point.eigenvalues[place]
                t = old_value / (old_value - new_value) if old_value != new_value else 0.5
                t = min(max(t, 0.0), 1.0)
                events.append({"event": "secondary bifurcation",
                               "strain": previous.strain + t * (point.strain - previous.strain),
                               "amplitude": previous.amplitude + t * (point.amplitude - previous.amplitude),
                               "mode": crossed, "change": int(now - before)})
            if len(found) >= 2 and (point.strain - previous.strain) * (previous.strain - found[-2].strain) < 0:
                events.append({"event": "fold", "strain": previous.strain,
                               "amplitude": previous.amplitude})
            found.append(point)
        candidates = []
        last = found[-1]
        met, why = contact_or_crossing(model, last.positions)
        if met is not None:
            events.append({"event": met, "strain": last.strain, "amplitude": last.amplitude,
                           "gap": last.gap, "why": why})
            stopped = f"{met}: {why}"
            break
        if max_amplitude is not None and last.amplitude >= max_amplitude:
            stopped = f"amplitude {max_amplitude:g} reached"
            break
        if max_strain is not None and last.strain >= max_strain:
            stopped = f"strain {max_strain:g} reached"
            break
        if len(found) >= points:
            break
        secant = weights * (y - y_prev)
        tangent = secant / np.linalg.norm(secant)
        # Newton from the secant's predictor; a step Newton fails or lands far off the
        # predictor from (a fold's turn, or a branch crossing this one) is halved
        first_try = step
        while True:
            y_next, off, iterations, guess = _step(system, y, tangent, weights, reference_x, step)
            if off <= OFF_PREDICTOR:
                step = _adapted(step, iterations, longest)
                break
            if step / 2.0 < shortest:
                break
            step /= 2.0
        met, why = (None, "") if y_next is not None else contact_or_crossing(model, guess[:-1].reshape(-1, 2))
        if y_next is None and met is None:
            # a singular point (a branch point) where Newton fails at every shorter step:
            # longer steps pass it
            for length in (2.0 * first_try, 4.0 * first_try):
                y_next, off, iterations, _ = _step(system, y, tangent, weights, reference_x, length)
                if y_next is not None:
                    step = length
                    break
        if y_next is None:
            # a contact term switching on (its stiffness jumps at its range) or the chains
            # crossing just past the last point: the branch's end, met one step on
            if met is not None:
                events.append({"event": met, "strain": last.strain, "amplitude": last.amplitude,
                               "gap": last.gap, "why": f"{why}, one step on (Newton stops there)"})
                stopped = f"{met}: {why}, one step on"
            else:
                stopped = f"Newton failed down to the step {step:.3g}"
            break
        if off > OFF_PREDICTOR:  # at the shortest step: Newton has gone onto another branch
            events.append({"event": "branch switch", "strain": float(y_next[-1]),
                           "amplitude": mode_amplitude(model, y_next[:-1].reshape(-1, 2), n)})
        y_prev, y = y, y_next
        candidates = [y]
    return Branch(expansion=expansion, points=tuple(found), events=tuple(events), stopped=stopped)


def _step(system: _System, y: np.ndarray, tangent: np.ndarray, weights: np.ndarray,
          reference_x: np.ndarray, length: float):
    """One predictor-corrector step of ``length`` along ``tangent`` from ``y``:
    ``(y_next or None, distance from the predictor in steps, Newton's iterations, predictor)``."""
    guess = y + length * tangent / weights
    try:
        y_next, iterations = _solve_point(system, guess, reference_x, tangent, y, length)
    except (ArithmeticError, np.linalg.LinAlgError):
        return None, math.inf, 0, guess
    return y_next, float(np.linalg.norm(weights * (y_next - guess))) / length, iterations, guess


def _adapted(step: float, iterations: int, longest: float) -> float:
    """The next step: longer after a quick Newton (at most :data:`FAST_NEWTON` iterations),
    shorter after a slow one (at least :data:`SLOW_NEWTON`), at most ``longest``."""
    if iterations <= FAST_NEWTON:
        return min(GROWTH * step, longest)
    if iterations >= SLOW_NEWTON:
        return step / GROWTH
    return step
