"""The softest modes of a configuration, from the engine's forces alone (Lanczos).

Used to name the mode that goes unstable at a simulated onset independently
of the linear-stability theory (``mdwrinkle.theory.stability``): the lowest
eigenvectors of the Hessian of Eq. (sim) at the state where the circle is
left.  The Hessian is assembled from central differences of the run's
engine's forces (:mod:`mdwrinkle.model.engine`: OpenMM, or the NumPy reference)
(sparse: each force responds only to particles a few indices away) and
diagonalized densely for small systems, by shift-invert Lanczos otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mdwrinkle.model.engine import Engine
from mdwrinkle.model.geometry import split_chains
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE, mode_amplitudes, power_spectrum

#: Finite-difference step of the Hessian-vector products (along a unit vector
#: of the 4N coordinates): truncation ~ h^2 |F'''|, round-off ~ eps |F| / h.
HESSIAN_STEP = 1e-5

#: Eigenpairs computed: the three rigid-body zero modes plus a few soft ones.
EIGENPAIRS = 6


@dataclass(frozen=True)
class SoftMode:
    """A Hessian eigenpair and the dominant shape mode of its outer-chain radial part."""

    eigenvalue: float
    mode: int
    radial_fraction: float


def _radial_mode(positions: np.ndarray, vector: np.ndarray) -> tuple[int, float]:
    """Dominant Fourier mode (n >= 2) of the outer chain's radial component of ``vector``,
    and the fraction of the vector's norm that lies in shape modes n >= 2 of that component."""
    outer, _ = split_chains(positions)
    direction = outer - outer.mean(axis=0)
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    radial = np.einsum("ij,ij->i", split_chains(vector)[0], direction)
    amplitudes = mode_amplitudes(power_spectrum(radial), len(radial))
    mode = FIRST_SHAPE_MODE + int(np.argmax(amplitudes[FIRST_SHAPE_MODE:]))
    shape_power = float(np.sum(power_spectrum(radial)[FIRST_SHAPE_MODE:])) * len(radial)
    return mode, float(np.sqrt(shape_power / max(np.vdot(vector, vector), 1e-300)))


#: Reach of the couplings of Eq. (sim) in particle index: the 4-body
#: "neighbor" term couples particles up to 3 apart (the rungs couple i to i).
COUPLING_REACH = 3


def coupling_reach(model) -> int:
    """Reach in particle index of the couplings of ``model``: :data:`COUPLING_REACH`,
    or more where a term of ``[model.extra]`` reaches further (mdwrinkle.model.terms)."""
    from mdwrinkle.model.terms.registry import terms_of

    return max([COUPLING_REACH, *(term.reach for term in terms_of(model))])


def _column_groups(n: int, reach: int = COUPLING_REACH) -> list[np.ndarray]:
    """Particle indices of one chain split into groups whose members are more
    than ``2 * reach`` apart around the ring, so that no Hessian row
    couples to two members of a group (a distance-2 colouring of the ring)."""
    period = 2 * reach + 1
    full = (n // period) * period
    if full < period * 2:  # small rings: one particle per group
        return [np.array([i]) for i in range(n)]
    groups = [np.arange(r, full, period) for r in range(period)]
    return groups + [np.array([i]) for i in range(full, n)]


def sparse_hessian(engine: Engine, positions: np.ndarray, a2: float):
    """The Hessian of Eq. (sim) at ``positions`` and ``a2`` (4N x 4N, sparse, symmetrized).

    Built from central differences of the engine's forces, one pair of force
    evaluations per group of :func:`_column_groups` and coordinate (about
    2 x 2 x 7 pairs whatever N), since a force component responds only to
    particles within ``COUPLING_REACH``.
    """
    from scipy.sparse import coo_matrix

    x = np.asarray(positions, dtype=float)
    n = len(x) // 2
    reach = coupling_reach(engine.model)
    rows, cols, values = [], [], []
    particle_index = np.arange(2 * n) % n
    for chain in (0, 1):
        for members in _column_groups(n, reach):
            owner = np.full(n, -1)
            for k in range(-reach, reach + 1):
                owner[(members + k) % n] = members
            coupled = owner[particle_index]  # member each row particle couples to (or -1)
            row_particles = np.nonzero(coupled >= 0)[0]
            for component in (0, 1):
                displacement = np.zeros_like(x)
                displacement[chain * n + members, component] = HESSIAN_STEP
                plus = engine.forces(x + displacement, a2)
                minus = engine.forces(x - displacement, a2)
                response = -(plus - minus) / (2 * HESSIAN_STEP)
                column = 2 * (chain * n + coupled[row_particles]) + component
                for row_component in (0, 1):
                    rows.append(2 * row_particles + row_component)
                    cols.append(column)
                    values.append(response[row_particles, row_component])
    size = 4 * n
    h = coo_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(size, size)).tocsc()
    return 0.5 * (h + h.T)


#: Below this many coordinates the eigenproblem is solved densely.
DENSE_LIMIT = 3000


def softest_modes(engine: Engine, positions: np.ndarray, a2: float) -> list[SoftMode]:
    """The lowest Hessian eigenpairs at ``positions``, lowest first (see :func:`sparse_hessian`)."""
    x = np.asarray(positions, dtype=float)
    h = sparse_hessian(engine, x, a2)
    if h.shape[0] <= DENSE_LIMIT:
        values, vectors = np.linalg.eigh(h.toarray())
        values, vectors = values[:EIGENPAIRS], vectors[:, :EIGENPAIRS]
    else:  # shift-invert just below zero: the rigid-body and the (nearly) unstable modes
        from scipy.sparse.linalg import eigsh

        shift = -1e-6 * abs(h).max()
        values, vectors = eigsh(h, k=EIGENPAIRS, sigma=shift, which="LM")
    modes = []
    for value, vector in sorted(zip(values, vectors.T), key=lambda pair: pair[0]):
        mode, fraction = _radial_mode(x, vector.reshape(x.shape))
        modes.append(SoftMode(eigenvalue=float(value), mode=mode, radial_fraction=fraction))
    return modes


def unstable_mode(engine: Engine, positions: np.ndarray, a2: float,
                  min_radial_fraction: float = 0.1) -> SoftMode | None:
    """The softest eigenpair that is a shape mode (not a rigid-body zero mode).

    Rigid rotations have no radial component and translations only n = 1,
    so they carry (almost) no weight in radial modes n >= 2; eigenvectors
    with less than ``min_radial_fraction`` of their norm there are skipped.
    """
    for soft in softest_modes(engine, positions, a2):
        if soft.radial_fraction >= min_radial_fraction:
            return soft
    return None
