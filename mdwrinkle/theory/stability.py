"""Exact linear stability of the circular state of Eq. (sim), mode by mode.

The two rings of Eq. (sim) (section "Second Generation Wrinkling" of the paper)

.. math::

    F = -J \\sum_i \\hat n_{i+1}\\cdot\\hat n_i
        + \\sum_{j=1}^{2}\\sum_i V_j (|r_{j,i+1} - r_{j,i}| - a_j)^2
        + \\sum_i V_3 (|r_{1,i} - r_{2,i}| - a_3)^2

have, at every strain ``s = 1 - a2/a2_0``, a circular equilibrium: two
concentric regular N-gons of radii ``R1`` (outer chain 1) and ``R2`` (inner
chain 2), rungs radial (:func:`circular_equilibrium`).  The rotation by
``2 pi / N`` maps it onto itself, so in the local radial/tangential frame of
each unit cell (4 degrees of freedom per cell, in the order of
:data:`DOF_LABELS`) the Hessian of Eq. (sim) is block-circulant and the
Fourier modes ``u_j = v exp(i 2 pi n j / N)`` decouple:

.. math::

    H(n) = \\sum_m H_{0,m}\\, e^{i 2\\pi n m / N},

a 4x4 Hermitian matrix per mode (:func:`mode_hessians`).  The blocks
``H_{0,m}`` (:func:`coupling_blocks`) reach ``|m| <= 3`` (the 4-body
``"neighbor"`` bending term spans cells ``i-1 .. i+2``), further where a term
of ``[model.extra]`` does (:func:`block_offsets`).  They come from the
*analytic* Hessian of each term of Eq. (sim) (the blocks of
:mod:`mdwrinkle.model.hessian`), exact to round-off; the tests check them
against central finite differences of :func:`mdwrinkle.model.reference.forces`.

The terms of ``[model.extra]`` are included: each gives its force and its
Hessian row on the circle (:meth:`mdwrinkle.model.terms.term.Term.circle_response`),
which move the circular equilibrium (:func:`circular_equilibrium`) and add to
the blocks ``H_{0,m}``; a term that vanishes on the circle (the excluded
volume with ``2^(1/6) sigma < a3``) changes nothing.

The full spectrum of the ``4N x 4N`` Hessian is the union of the spectra of
``H(n)``, ``n = 0 .. N-1``; ``H(N - n) = conj(H(n))``, so modes
``n = 0 .. N//2`` suffice, each ``0 < n < N/2`` counting twice and ``n = 0``
and (even N) ``n = N/2`` (where ``H`` is real) once.  The true zero modes,
the rigid rotation (``n = 0``) and the two translations (one complex
eigenvector of ``H(1)``), are projected out exactly
(:func:`zero_mode_vector`); the circular state becomes unstable when the
lowest remaining eigenvalue (:func:`dispersion`) crosses zero
(:func:`linear_onset`).

This module only computes; its figures are in :mod:`mdwrinkle.plots.stability`
and its command (``mdwrinkle stability``) in :mod:`mdwrinkle.cli.stability`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from mdwrinkle.model import reference
from mdwrinkle.errors import ParameterError
from mdwrinkle.model.geometry import ring
from mdwrinkle.config.schema import ModelParameters, section_from_dict
from mdwrinkle.model.hessian import bending_blocks, spring_blocks
from mdwrinkle.model.reference import CHORD_OFFSETS, TERMS
from mdwrinkle.model.terms.registry import terms_of

#: The 4 degrees of freedom of a unit cell, in the order of every 4x4 block.
DOF_LABELS = ("outer radial", "outer tangential", "inner radial", "inner tangential")

#: Cells (relative to the anchor cell 0) that a term anchored at cell 0 touches:
#: the "neighbor" bending term t_0 . t_1 uses r_{-1}, r_0, r_1, r_2.
WINDOW = (-1, 0, 1, 2)

#: Block offsets m of H_{0,m} of Eq. (sim): every pair of cells of the window
#: (:func:`block_offsets`: wider where a term of ``[model.extra]`` reaches further).
OFFSETS = tuple(range(WINDOW[0] - WINDOW[-1], WINDOW[-1] - WINDOW[0] + 1))

#: :func:`circular_equilibrium` with terms: Newton on the radii stops when a step is
#: below this fraction of R0, or no longer shrinks (round-off) ...
EQUILIBRIUM_XTOL = 1e-13
#: ... within this many iterations.
EQUILIBRIUM_ITERATIONS = 60

#: A term whose tangential force on the circle exceeds this fraction of its radial force
#: (plus the rung scale V3 a3) breaks the mirror symmetry the mode Hessians rely on.
CHIRAL_TOLERANCE = 1e-9

#: Chains, as indices of a cell's local degrees of freedom (2 per chain).
OUTER, INNER = 0, 1

#: Phases D of the local degrees of freedom that make every H(n) real
#: (see :func:`real_mode_hessians`).
MIRROR_PHASES = np.array([1.0, 1.0j, 1.0, 1.0j])

#: Relative scale below which the lowest eigenvalue counts as zero (round-off
#: of the Fourier sum, relative to the largest block entry).
ZERO_TOLERANCE = 1e-11


# ------------------------------------------------------------- the circular state
@functools.lru_cache(maxsize=16)
def extra_terms_of(model: ModelParameters) -> tuple:
    """The terms of ``model.extra``, built once per model (:func:`mdwrinkle.model.terms.registry.terms_of`)."""
    return tuple(terms_of(model))


def circular_equilibrium(model: ModelParameters, strain: float) -> tuple[float, float]:
    """Radii ``(R1, R2)`` of the symmetric circular equilibrium of Eq. (sim) and its terms.

    Without a term of ``[model.extra]``, or with terms that exert no force on
    the circle of Eq. (sim) alone, that circle (:func:`eq_sim_circle`, closed
    form).  Otherwise Newton's method on the two radii from it: the radial
    force per cell of Eq. (sim) plus each term's
    (:meth:`~mdwrinkle.model.terms.term.Term.circle_response`) vanishes, the
    Jacobian the radial entries of the mode ``n = 0`` Hessian.

    Raises
    ------
    ParameterError
        As :func:`eq_sim_circle`; or if Newton does not converge
        (:data:`EQUILIBRIUM_ITERATIONS`) or leaves ``R1 > R2 > 0``.
    """
    r1, r2 = eq_sim_circle(model, strain)
    terms = extra_terms_of(model)
    if not terms:
        return r1, r2
    c = 2.0 * math.sin(math.pi / model.N)
    a2 = model.a2_at(strain)
    base = np.array([[2.0 * model.V1 * c * c + 2.0 * model.V3, -2.0 * model.V3],
                     [-2.0 * model.V3, 2.0 * model.V2 * c * c + 2.0 * model.V3]])
    radial, last = [0, 2], math.inf
    for iteration in range(EQUILIBRIUM_ITERATIONS):
        gradient, jacobian = np.zeros(2), base.copy()
        for term in terms:
            g, blocks = term.circle_response(r1, r2)
            if iteration == 0 and abs(g[1]) + abs(g[3]) > CHIRAL_TOLERANCE * (abs(g[0]) + abs(g[2]) + model.V3 * model.a3):
                raise ParameterError(
                    f"model.extra.{term.name}: the term exerts a tangential force on the circle "
                    "(it is not symmetric under the mirror through a rung); accepted for the linear "
                    "stability: terms with that symmetry")
            gradient += g[radial]
            for block in blocks.values():
                jacobian += block[np.ix_(radial, radial)]
        if iteration == 0 and not np.any(gradient):
            return r1, r2  # the terms exert no force on the circle of Eq. (sim)
        stretch = r1 - r2 - model.a3
        gradient += [2.0 * model.V1 * c * (c * r1 - model.a1) + 2.0 * model.V3 * stretch,
                     2.0 * model.V2 * c * (c * r2 - a2) - 2.0 * model.V3 * stretch]
        step = np.linalg.solve(jacobian, -gradient)
        r1, r2 = r1 + float(step[0]), r2 + float(step[1])
        if not (r1 > r2 > 0.0):
            break
        size = float(np.max(np.abs(step)))
        if size <= EQUILIBRIUM_XTOL * model.R0 or (iteration > 2 and size >= last):
            return r1, r2
        last = size
    raise ParameterError(
        f"strain: at s = {strain!r} no circular equilibrium with the terms "
        f"{', '.join(model.extra.names)} (Newton on the radii reached R1 = {r1:.6g}, "
        f"R2 = {r2:.6g}); accepted: strains where R1 > R2 > 0")


def eq_sim_circle(model: ModelParameters, strain: float) -> tuple[float, float]:
    """Radii ``(R1, R2)`` of the symmetric circular equilibrium of Eq. (sim) alone.

    For two concentric regular N-gons with radial rungs the bending energy is
    ``-N J cos(2 pi / N)`` whatever the radii, the bonds are ``c R_j`` with
    ``c = 2 sin(pi / N)`` and the rungs ``R1 - R2``, so per cell

    .. math:: V_1 (c R_1 - a_1)^2 + V_2 (c R_2 - a_2)^2 + V_3 (R_1 - R_2 - a_3)^2

    is quadratic in ``(R1, R2)``; its stationarity is a 2x2 linear system.
    That matrix is nearly singular for large N (condition ~ V3 / (V c^2)), so
    it is solved in closed form through the rung stretch
    ``d = R1 - R2 - a3``:

    .. math::

        d = \\frac{c^2 R_0 s}{c^2 + V_3 (1/V_1 + 1/V_2)}, \\quad
        R_2 = R_0 (1 - s) + \\frac{V_3 R_0 s}{V_2 (c^2 + V_3 (1/V_1 + 1/V_2))},
        \\quad R_1 = R_2 + a_3 + d .

    For ``0 <= s < 1``, ``d >= 0``, hence ``R1 - R2 >= a3 > 0`` and ``R2 > 0``:
    the rings never cross on the circular branch.  Only an expansion
    (``s < 0``) can bring ``R1 - R2`` to zero (at ``d = -a3``); the quadratic
    form above assumes ``R1 > R2`` (otherwise the rung length is
    ``|R1 - R2|`` and the rings have passed through each other), so that
    case is refused.

    Parameters
    ----------
    model : ModelParameters
    strain : float
        ``s = 1 - a2/a2_0`` of the inner chain, ``s < 1``.

    Returns
    -------
    (R1, R2) : tuple of float
        Outer and inner radius.

    Raises
    ------
    ParameterError
        If ``s >= 1`` (``a2 <= 0``) or the solution has ``R1 <= R2`` or
        ``R2 <= 0``.
    """
    strain = float(strain)
    if not (math.isfinite(strain) and strain < 1.0):
        raise ParameterError(f"strain: got {strain!r}; accepted: a finite number < 1")
    c2 = (2.0 * math.sin(math.pi / model.N)) ** 2
    g = c2 + model.V3 * (1.0 / model.V1 + 1.0 / model.V2)
    stretch = c2 * model.R0 * strain / g
    r2 = model.R0 * (1.0 - strain) + model.V3 * model.R0 * strain / (model.V2 * g)
    r1 = r2 + model.a3 + stretch
    if not (r1 > r2 > 0.0):
        raise ParameterError(
            f"strain: at s = {strain!r} the circular solution has R1 = {r1:.6g}, "
            f"R2 = {r2:.6g}; accepted: strains where R1 > R2 > 0 (the rings do not cross)"
        )
    return r1, r2


# --------------------------------------------------------- one cell's terms
def _cell_positions(model: ModelParameters, strain: float) -> dict[tuple[int, int], np.ndarray]:
    """Positions ``{(cell, chain): r}`` of the window cells, cell 0 on the x axis."""
    radii = circular_equilibrium(model, strain)
    positions = {}
    for cell in WINDOW:
        phi = 2.0 * math.pi * cell / model.N
        for chain, radius in zip((OUTER, INNER), radii):
            positions[(cell, chain)] = radius * np.array([math.cos(phi), math.sin(phi)])
    return positions


def _local_frame(model: ModelParameters, cell: int) -> np.ndarray:
    """Columns ``(e_r, e_t)`` of cell ``cell``: Cartesian = frame @ (radial, tangential)."""
    phi = 2.0 * math.pi * cell / model.N
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def _selector(model: ModelParameters, vectors: Sequence[Sequence[tuple[int, int, float]]]):
    """Matrix ``B`` mapping the window's local displacements to the terms' vectors.

    ``vectors[k]`` lists ``(cell, chain, coefficient)``: vector k is
    ``sum coefficient * r_{chain, cell}``.  Returns ``(2K, 4 len(WINDOW))``.
    """
    b = np.zeros((2 * len(vectors), 4 * len(WINDOW)))
    for k, combination in enumerate(vectors):
        for cell, chain, coefficient in combination:
            column = 4 * WINDOW.index(cell) + 2 * chain
            b[2 * k : 2 * k + 2, column : column + 2] += coefficient * _local_frame(model, cell)
    return b


def _term_vectors(model: ModelParameters) -> dict[str, list[list[tuple[int, int, float]]]]:
    """The vectors each term anchored at cell 0 depends on, as in :func:`_selector`."""
    lo, hi = CHORD_OFFSETS[model.bending]
    return {
        "bending": [
            [(hi, OUTER, 1.0), (lo, OUTER, -1.0)],  # chord of t_0
            [(1 + hi, OUTER, 1.0), (1 + lo, OUTER, -1.0)],  # chord of t_1
        ],
        "outer_springs": [[(1, OUTER, 1.0), (0, OUTER, -1.0)]],
        "inner_springs": [[(1, INNER, 1.0), (0, INNER, -1.0)]],
        "rungs": [[(0, OUTER, 1.0), (0, INNER, -1.0)]],
    }


def _term_hessian(model: ModelParameters, strain: float, term: str, vectors,
                  positions) -> np.ndarray:
    """Hessian of one term w.r.t. its own vectors (Eq. sim), at ``positions``."""
    values = [sum(coef * positions[(cell, chain)] for cell, chain, coef in v) for v in vectors]
    if term == "bending":
        return bending_blocks(values[0][None], values[1][None], model.J)[0]
    constant, rest = {
        "outer_springs": (model.V1, model.a1),
        "inner_springs": (model.V2, model.a2_at(strain)),
        "rungs": (model.V3, model.a3),
    }[term]
    return spring_blocks(values[0][None], constant, rest)[0]


def _check_terms(model: ModelParameters, terms: Sequence[str] | None) -> tuple[str, ...]:
    accepted = (*TERMS, *model.extra.names)
    if terms is None:
        return accepted
    unknown = [t for t in terms if t not in accepted]
    if unknown:
        raise ParameterError(f"terms: unknown {unknown[0]!r}; accepted: {', '.join(accepted)}")
    return tuple(terms)


def block_offsets(model: ModelParameters) -> tuple[int, ...]:
    """Offsets ``m`` of the blocks ``H_{0,m}``: :data:`OFFSETS`, widened to the reach of
    the terms of ``model.extra`` (:attr:`~mdwrinkle.model.terms.term.Term.reach`)."""
    reach = max([OFFSETS[-1], *(term.reach for term in extra_terms_of(model))])
    return tuple(range(-reach, reach + 1))


def cell_hessian(model: ModelParameters, strain: float, terms: Sequence[str] = TERMS) -> np.ndarray:
    """Hessian of the terms of Eq. (sim) anchored at cell 0, in local frames.

    Parameters
    ----------
    model : ModelParameters
    strain : float
    terms : sequence of str
        Subset of :data:`mdwrinkle.model.reference.TERMS` to include (the
        terms of Eq. sim; those of ``[model.extra]`` are added by
        :func:`coupling_blocks`).

    Returns
    -------
    (W, 4, W, 4) array, ``W = len(WINDOW)``
        ``T[p, a, p', b]``: second derivative w.r.t. local degree of freedom
        ``a`` of window cell ``WINDOW[p]`` and ``b`` of ``WINDOW[p']``.
    """
    terms = _check_terms(model, terms)
    positions = _cell_positions(model, strain)
    size = 4 * len(WINDOW)
    total = np.zeros((size, size))
    for term, vectors in _term_vectors(model).items():
        if term in terms:
            b = _selector(model, vectors)
            total += b.T @ _term_hessian(model, strain, term, vectors, positions) @ b
    return total.reshape(len(WINDOW), 4, len(WINDOW), 4)


def coupling_blocks(
    model: ModelParameters, strain: float, terms: Sequence[str] | None = None
) -> np.ndarray:
    """The 4x4 blocks ``H_{0,m}`` of the Hessian of Eq. (sim) and its terms in local frames.

    ``H_{0,m} = sum_k T[-k, m-k]`` over the anchors k of :func:`cell_hessian`
    (every cell carries the same terms, by rotational symmetry), plus the
    blocks of each term of ``model.extra`` on the circle
    (:meth:`~mdwrinkle.model.terms.term.Term.circle_response`).

    Parameters
    ----------
    terms : sequence of str, optional
        Names of the terms to include, among :data:`mdwrinkle.model.reference.TERMS`
        and ``model.extra.names``; default: all of them.

    Returns
    -------
    (len(block_offsets(model)), 4, 4) array
        Block ``m = block_offsets(model)[i]`` at index ``i``; ``H_{0,-m} = H_{0,m}^T``.
    """
    terms = _check_terms(model, terms)
    offsets = block_offsets(model)
    t = cell_hessian(model, strain, [term for term in terms if term in TERMS])
    blocks = np.zeros((len(offsets), 4, 4))
    for p, cell in enumerate(WINDOW):
        for q, other in enumerate(WINDOW):
            blocks[offsets.index(other - cell)] += t[p, :, q, :]
    extras = [term for term in extra_terms_of(model) if term.name in terms]
    if extras:
        r1, r2 = circular_equilibrium(model, strain)
        for term in extras:
            for m, block in term.circle_response(r1, r2)[1].items():
                blocks[offsets.index(m)] += block
    return blocks


def finite_difference_blocks(
    model: ModelParameters, strain: float, step: float = 1e-6
) -> np.ndarray:
    """``H_{0,m}`` by central differences of :func:`mdwrinkle.model.reference.forces` (Eq. sim).

    The independent check of :func:`coupling_blocks`: each local degree of
    freedom of cell 0 is moved by ``+-step * R0`` and the force change on the
    cells ``m`` in :data:`OFFSETS` is read in their local frames (8 force
    evaluations, O(N) each).  The error is the truncation ``O(step^2)``: at
    ``step = 1e-6`` about 5e-10 of the largest entry, which moves the onset
    strain by about 7e-7 for the "neighbor" zigzag (docs/stability.md).
    Needs ``N >= 7`` so that the offsets ``-3 .. 3`` (:func:`block_offsets`) are distinct cells.

    Returns
    -------
    (len(block_offsets(model)), 4, 4) array
    """
    offsets = block_offsets(model)
    if model.N < len(offsets):
        raise ParameterError(f"model.N: got {model.N}; accepted: N >= {len(offsets)} here")
    r1, r2 = circular_equilibrium(model, strain)
    x = np.vstack((ring(r1, model.N), ring(r2, model.N)))
    h = step * model.R0
    blocks = np.zeros((len(offsets), 4, 4))
    # cell 0 lies on the x axis: its radial and tangential directions are x and y
    for a, (particle, axis) in enumerate(((0, 0), (0, 1), (model.N, 0), (model.N, 1))):
        shifted = []
        for sign in (1.0, -1.0):
            y = x.copy()
            y[particle, axis] += sign * h
            shifted.append(reference.forces(y, model, model.a2_at(strain)))
        column = -(shifted[0] - shifted[1]) / (2.0 * h)
        for i, m in enumerate(offsets):
            j = m % model.N
            frame = _local_frame(model, m)
            blocks[i, a] = np.concatenate([frame.T @ column[j], frame.T @ column[model.N + j]])
    return blocks


def mode_hessians(
    model: ModelParameters, strain: float, terms: Sequence[str] | None = None
) -> np.ndarray:
    """The 4x4 Hermitian Hessians ``H(n) = sum_m H_{0,m} exp(i 2 pi n m / N)`` (Eq. sim).

    The energy of the mode ``u_j = Re(v exp(i 2 pi n j / N))`` (local frames,
    :data:`DOF_LABELS`) is, to second order, ``(N/4) v^H H(n) v`` for
    ``0 < n < N/2`` and ``(N/2) v^H H(n) v`` for real ``v`` at ``n = 0, N/2``.

    Parameters
    ----------
    model : ModelParameters
    strain : float
        ``s = 1 - a2/a2_0``.
    terms : sequence of str, optional
        Terms of Eq. (sim) and of ``model.extra`` to include (default: all).

    Returns
    -------
    (N//2 + 1, 4, 4) complex array
        ``H(n)`` for ``n = 0 .. N//2``; ``H(0)`` and (even N) ``H(N/2)`` are real.
    """
    return fourier_sum(coupling_blocks(model, strain, terms), model.N)


def fourier_sum(blocks: np.ndarray, N: int) -> np.ndarray:
    """``H(n) = sum_m H_{0,m} exp(i 2 pi n m / N)`` for ``n = 0 .. N//2``, vectorized.

    Parameters
    ----------
    blocks : (2 M + 1, 4, 4) array
        ``H_{0,m}`` for ``m = -M .. M`` (:data:`OFFSETS` or :func:`block_offsets`;
        from :func:`coupling_blocks` or any other estimate, e.g. finite differences).
    N : int
        Cells per ring.

    Returns
    -------
    (N//2 + 1, 4, 4) complex array
        Hermitian by construction; ``H(0)`` and, for even N, ``H(N/2)`` (the
        zigzag, phases ``exp(i pi m) = (-1)^m``) are exactly real.
    """
    reach = (len(blocks) - 1) // 2
    offsets = np.arange(-reach, reach + 1)
    m = offsets[offsets > 0]
    plus, minus = blocks[np.searchsorted(offsets, m)], blocks[np.searchsorted(offsets, -m)]
    angles = 2.0 * np.pi * np.outer(np.arange(N // 2 + 1), m) / N
    cos, sin = np.cos(angles), np.sin(angles)
    if N % 2 == 0:  # the zigzag: exp(i pi m) = (-1)^m exactly
        cos[-1], sin[-1] = (-1.0) ** m, 0.0
    real = blocks[np.searchsorted(offsets, 0)] + np.tensordot(cos, plus + minus, axes=(1, 0))
    imag = np.tensordot(sin, plus - minus, axes=(1, 0))
    hessians = real + 1j * imag
    return 0.5 * (hessians + np.conj(np.swapaxes(hessians, 1, 2)))


def real_mode_hessians(model: ModelParameters, strain: float) -> np.ndarray:
    """``K(n) = D^H H(n) D`` with ``D = diag(MIRROR_PHASES)``: real symmetric (Eq. sim).

    The circular state is symmetric under the mirror through a rung, which
    maps cell ``j`` to ``-j``, keeps radial and flips tangential displacements;
    hence radial-radial and tangential-tangential entries of ``H(n)`` are real
    and radial-tangential ones imaginary, and multiplying the tangential
    amplitudes by ``i`` makes ``H(n)`` real.  Same eigenvalues, eigenvectors
    ``v = D y``.

    Returns
    -------
    (N//2 + 1, 4, 4) float array
    """
    hessians = mode_hessians(model, strain)
    return (np.conj(MIRROR_PHASES)[:, None] * hessians * MIRROR_PHASES[None, :]).real


# ------------------------------------------------------------- the zero modes
def _real_zero_mode(model: ModelParameters, strain: float, n: int) -> np.ndarray | None:
    """The zero mode of ``K(n)`` (:func:`real_mode_hessians`), unit norm, or None."""
    if n == 0:
        r1, r2 = circular_equilibrium(model, strain)
        y = np.array([0.0, r1, 0.0, r2])
    elif n == 1:
        y = np.ones(4)
    else:
        return None
    return y / np.linalg.norm(y)


def zero_mode_vector(model: ModelParameters, strain: float, n: int) -> np.ndarray | None:
    """The exact zero mode of ``H(n)`` (Eq. sim), or None if mode ``n`` has none.

    * ``n = 0``: the rigid rotation, tangential displacements ``R1, R2``:
      ``v = i (0, R1, 0, R2)`` (the phase ``i`` is that of :data:`MIRROR_PHASES`).
    * ``n = 1``: the translations, ``e_x = cos(phi) e_r - sin(phi) e_t =
      Re[(1, i) exp(i phi)]`` on both chains (``e_y`` is ``-i`` times it):
      ``v = (1, i, 1, i)``.

    Returns
    -------
    (4,) complex array, unit norm, or None
    """
    y = _real_zero_mode(model, strain, n)
    return None if y is None else MIRROR_PHASES * y


def _complement(y: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(4, 3)`` of the real vectors orthogonal to ``y``."""
    _, _, vh = np.linalg.svd(y[None, :])
    return vh[1:].T


def mode_eigenvalues(model: ModelParameters, strain: float) -> np.ndarray:
    """Eigenvalues of ``H(n)``, ascending, with the true zero modes removed (Eq. sim).

    Returns
    -------
    (N//2 + 1, 4) array
        Row ``n``; for ``n = 0`` and ``n = 1`` the zero mode of
        :func:`zero_mode_vector` is projected out exactly (the remaining
        3x3 block is diagonalized) and the last entry is NaN.
    """
    hessians = real_mode_hessians(model, strain)
    values = np.linalg.eigvalsh(hessians)
    for n in (0, 1):
        basis = _complement(_real_zero_mode(model, strain, n))
        values[n, :3] = np.linalg.eigvalsh(basis.T @ hessians[n] @ basis)
        values[n, 3] = np.nan
    return values


def dispersion(model: ModelParameters, strain: float) -> np.ndarray:
    """Lowest eigenvalue of ``H(n)`` per mode ``n = 0 .. N//2``, zero modes excluded (Eq. sim).

    Returns
    -------
    (N//2 + 1,) array
        Negative where the circular state is unstable to mode ``n``.
    """
    return mode_eigenvalues(model, strain)[:, 0]


def lowest_mode(model: ModelParameters, strain: float, n: int) -> tuple[float, np.ndarray]:
    """Lowest eigenvalue of ``H(n)`` (zero mode excluded) and its unit eigenvector ``v``.

    ``v`` is complex, in the local frames of :data:`DOF_LABELS`; the real
    displacement of cell ``j`` is ``Re(v exp(i 2 pi n j / N))``.
    """
    hessian = real_mode_hessians(model, strain)[n]
    zero = _real_zero_mode(model, strain, n)
    basis = np.eye(4) if zero is None else _complement(zero)
    values, vectors = np.linalg.eigh(basis.T @ hessian @ basis)
    return float(values[0]), MIRROR_PHASES * (basis @ vectors[:, 0])


# ---------------------------------------------------------------- the onset
@dataclass(frozen=True)
class OnsetPrediction:
    """Where the circular state of Eq. (sim) first becomes linearly unstable.

    Attributes
    ----------
    onset_strain : float or None
        ``s_c``: the smallest strain at which the lowest eigenvalue over modes
        ``n = 0 .. N//2`` (zero modes excluded) reaches zero; None if it stays
        positive up to ``max_strain``.
    mode : int or None
        ``n_c``: the mode that goes first.
    max_strain : float
        Upper end of the search.
    model : ModelParameters
    radii : (float, float) or None
        ``(R1, R2)`` at the onset.
    wavelength : float or None
        ``2 pi R1 / n_c``, along the outer chain.
    polarization : tuple of 4 float or None
        ``|v_a|^2`` of the unstable eigenvector, in the order of :data:`DOF_LABELS`.
    """

    onset_strain: float | None
    mode: int | None
    max_strain: float
    model: ModelParameters
    radii: tuple[float, float] | None = None
    wavelength: float | None = None
    polarization: tuple[float, float, float, float] | None = None

    def as_json(self) -> dict:
        """``{"onset_strain": float or None, "mode": int or None}``."""
        return {"onset_strain": self.onset_strain, "mode": self.mode}


def _scan_strains(max_strain: float, points: int) -> np.ndarray:
    """Scan grid of (0, max_strain]: geometric from 1e-6 max_strain plus uniform."""
    grid = np.concatenate((np.geomspace(1e-6, 1.0, points), np.linspace(0.0, 1.0, points)[1:]))
    return max_strain * np.unique(grid)


def _lowest(model: ModelParameters, strain: float) -> float:
    """Lowest eigenvalue over all modes, zero modes excluded."""
    return float(np.nanmin(dispersion(model, strain)))


def _zero_scale(model: ModelParameters, strain: float) -> float:
    """Round-off level of the eigenvalues: ZERO_TOLERANCE times the largest block entry."""
    return ZERO_TOLERANCE * float(np.max(np.abs(coupling_blocks(model, strain))))


def linear_onset(
    model: ModelParameters, max_strain: float = 0.99, scan_points: int = 61
) -> OnsetPrediction:
    """The strain ``s_c`` and mode ``n_c`` at which the circular state first goes unstable.

    The lowest eigenvalue over modes ``n = 0 .. N//2`` (:func:`dispersion`,
    zero modes excluded) is scanned on a grid of ``(0, max_strain]``
    (geometric from ``1e-6 max_strain``, plus uniform; ``scan_points`` each).
    At the first grid strain where it is negative beyond round-off (below
    ``-ZERO_TOLERANCE`` times the largest block entry), the zero crossing is
    located by :func:`scipy.optimize.brentq` (``xtol = 1e-14``) between that
    strain and the last grid strain where it was still >= 0.  ``n_c`` is the
    mode with the lowest eigenvalue at ``s_c``.  A dip below zero narrower
    than one scan interval (about 15 % of the strain) would be missed.

    Parameters
    ----------
    model : ModelParameters
    max_strain : float
        Upper end of the search, ``0 < max_strain < 1`` (the run protocol's
        ``protocol.max_strain``).
    scan_points : int
        Points of each of the two scan grids.

    Returns
    -------
    OnsetPrediction
        ``onset_strain`` and ``mode`` are None if the circular state stays
        stable up to ``max_strain``.
    """
    max_strain = float(max_strain)
    if not (0.0 < max_strain < 1.0):
        raise ParameterError(f"max_strain: got {max_strain!r}; accepted: 0 < max_strain < 1")
    stable, stable_value = 0.0, _lowest(model, 0.0)
    for strain in _scan_strains(max_strain, scan_points):
        value = _lowest(model, strain)
        if value >= 0.0:
            stable, stable_value = strain, value
        elif value < -_zero_scale(model, strain):
            if stable_value <= 0.0:  # unstable from the start (round-off at s = 0)
                return _prediction(model, stable, max_strain)
            from scipy.optimize import brentq  # only where an onset is bracketed (a slow import)

            onset = brentq(lambda s: _lowest(model, s), stable, strain, xtol=1e-14)
            return _prediction(model, onset, max_strain)
    return OnsetPrediction(None, None, max_strain, model)


def _prediction(model: ModelParameters, onset: float, max_strain: float) -> OnsetPrediction:
    mode = int(np.nanargmin(dispersion(model, onset)))
    radii = circular_equilibrium(model, onset)
    _, vector = lowest_mode(model, onset, mode)
    return OnsetPrediction(
        onset_strain=float(onset),
        mode=mode,
        max_strain=max_strain,
        model=model,
        radii=radii,
        wavelength=2.0 * math.pi * radii[0] / mode if mode else math.inf,
        polarization=tuple(float(x) for x in np.abs(vector) ** 2),
    )


def with_J(model: ModelParameters, J: float) -> ModelParameters:
    """A validated copy of ``model`` with bending constant ``J``."""
    return section_from_dict("model", {**asdict(model), "J": J})


def onset_map(
    model: ModelParameters, J_values: Sequence[float], max_strain: float = 0.99
) -> tuple[OnsetPrediction, ...]:
    """:func:`linear_onset` for each bending constant in ``J_values``."""
    return tuple(linear_onset(with_J(model, J), max_strain) for J in J_values)


def power_law_exponent(x: Sequence[float], y: Sequence[float]) -> tuple[float, float]:
    """Least-squares fit ``y = A x^beta`` on log scales; returns ``(beta, A)``."""
    slope, intercept = np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)
    return float(slope), float(np.exp(intercept))


def dispersion_strains(prediction: OnsetPrediction) -> tuple[float, ...]:
    """A few strains around the onset (or up to ``max_strain`` if there is none)."""
    if prediction.onset_strain is None:
        return tuple(prediction.max_strain * f for f in (0.25, 0.5, 1.0))
    return tuple(
        min(prediction.onset_strain * f, 0.5 * (1.0 + prediction.onset_strain))
        for f in (0.5, 0.9, 1.0, 1.1)
    )
