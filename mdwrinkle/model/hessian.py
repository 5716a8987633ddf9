"""The Hessian of Eq. (sim) with the terms of ``[model.extra]``: the one place of its blocks.

The energy F of Eq. (sim) (section "Second Generation Wrinkling" of the
paper) is a sum of springs ``V (|d| - a)^2`` over bond vectors ``d`` (outer
and inner chains, rungs) and of bending terms ``-J t_i . t_{i+1}`` over pairs
of chords (either reading of ``model.bending``,
:data:`mdwrinkle.model.reference.CHORD_OFFSETS`); each term of
``[model.extra]`` gives the blocks of its compound terms
(:meth:`mdwrinkle.model.terms.term.Term.hessian_blocks`).  Here are

* the analytic blocks of Eq. (sim) w.r.t. each term's own vectors
  (:func:`spring_blocks`, :func:`bending_blocks`), vectorized; the mode
  Hessians of the circle (:mod:`mdwrinkle.theory.stability`) evaluate them on
  one cell;
* their assembly into the Hessian of the rings (:class:`RingHessian`): a
  sparse matrix, or the band of ``I + dt H`` in the folded cell order that the
  Newton minimizer (:mod:`mdwrinkle.protocols.quasistatic.newton`) and the
  implicit integrators (:mod:`mdwrinkle.protocols.finite_rate.integrators`)
  factor by LAPACK's banded Cholesky.

Folding.  The rings couple only neighbouring cells (the bending term reaches
``i .. i+2`` for ``"bond"`` and ``i-1 .. i+2`` for ``"neighbor"``), so ``H``
is cyclic banded.  Ordering the cells ``0, N-1, 1, N-2, 2, ...`` folds the
ring into a plain band (a neighbour at cell distance ``m`` lands within
``2 m`` places), of half-width 19 (``"bond"``) or 27 (``"neighbor"``)
degrees of freedom, wider with a term that reaches further; no fill outside
the band and no wrap-around correction.
"""

from __future__ import annotations

import numpy as np

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.model.reference import CHORD_OFFSETS
from mdwrinkle.model.terms.registry import terms_of

__all__ = ["RingHessian", "bending_blocks", "hessian", "spring_blocks"]


# ------------------------------------------------------------ term Hessians
def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, :, None] * b[:, None, :]


def spring_blocks(d: np.ndarray, V: float, rest: float) -> np.ndarray:
    """Hessians ``(M, 2, 2)`` of the springs ``V (|d| - rest)^2`` of Eq. (sim) w.r.t. ``d``.

    ``2 V [t t^T + (1 - rest/|d|) (I - t t^T)]``, ``t = d / |d|``: the axial
    stiffness plus the transverse stiffness ``tension / length`` (negative
    under compression).
    """
    length = np.linalg.norm(d, axis=1)
    t = d / length[:, None]
    axial = _outer(t, t)
    transverse = (1.0 - rest / length)[:, None, None] * (np.eye(2) - axial)
    return 2.0 * V * (axial + transverse)


def bending_blocks(u: np.ndarray, w: np.ndarray, J: float) -> np.ndarray:
    """Hessians ``(M, 4, 4)`` of the bending terms ``-J t . s`` of Eq. (sim).

    ``t = u/|u|`` and ``s = w/|w|`` are the tangents ``t_i``, ``t_{i+1}``
    (``n_{i+1} . n_i = t_{i+1} . t_i``), the chords ``u``, ``w`` of either
    reading of ``model.bending`` (:data:`mdwrinkle.model.reference.CHORD_OFFSETS`);
    rows/columns ``(u_x, u_y, w_x, w_y)``.  With ``q = t . s``, ``P_t = I - t t^T``, ``P_s = I - s s^T``,
    ``d2/du2 = J [t (P_t s)^T + (P_t s) t^T + q P_t] / |u|^2`` (and
    ``u <-> w``), ``d2/du dw = -J P_t P_s / (|u| |w|)``.
    """
    lu, lw = np.linalg.norm(u, axis=1), np.linalg.norm(w, axis=1)
    t, s = u / lu[:, None], w / lw[:, None]
    q = np.einsum("ij,ij->i", t, s)
    eye = np.eye(2)
    p_t, p_s = eye - _outer(t, t), eye - _outer(s, s)
    ts = s - q[:, None] * t  # P_t s
    st = t - q[:, None] * s  # P_s t
    q3 = q[:, None, None]
    huu = J * (_outer(t, ts) + _outer(ts, t) + q3 * p_t) / (lu * lu)[:, None, None]
    hww = J * (_outer(s, st) + _outer(st, s) + q3 * p_s) / (lw * lw)[:, None, None]
    huw = -J * np.matmul(p_t, p_s) / (lu * lw)[:, None, None]
    out = np.empty((len(u), 4, 4))
    out[:, :2, :2], out[:, 2:, 2:] = huu, hww
    out[:, :2, 2:], out[:, 2:, :2] = huw, np.swapaxes(huw, 1, 2)
    return out


# ------------------------------------------------------------ the assembly
class RingHessian:
    """The analytic Hessian of Eq. (sim) for one model, as a fixed sparse pattern.

    Every term contributes 2x2 blocks between particles ``(p, q)``; the
    pattern (which particles) is fixed by the model, the values change with
    the positions.  :meth:`values` gives them in the pattern's order,
    :meth:`matrix` the sparse matrix in the natural order of the degrees of
    freedom (``2 * particle + axis``, particles as in the ``(2N, 2)``
    positions), :meth:`banded` the upper band of ``I + dt H`` in the folded
    cell order (module docstring) for :func:`scipy.linalg.cholesky_banded`.

    Parameters
    ----------
    model : ModelParameters
    """

    def __init__(self, model: ModelParameters):
        self.model = model
        n = model.N
        lo, hi = CHORD_OFFSETS[model.bending]
        self._lo, self._hi = lo, hi
        cells = np.arange(n)
        outer, inner = cells, cells + n
        # the term blocks of :meth:`term_blocks`, raveled one after the other
        offset = {"outer": 0, "inner": 4 * n, "rungs": 8 * n, "bending": 12 * n}
        self._source_size = 28 * n
        a = np.arange(2)[None, :, None]
        b = np.arange(2)[None, None, :]
        rows, cols, sources, signs = [], [], [], []

        def add(p, q, sign, source):
            rows.append((2 * p[:, None, None] + a + 0 * b).ravel())
            cols.append((2 * q[:, None, None] + 0 * a + b).ravel())
            sources.append(source.ravel())
            signs.append(np.full(source.size, sign))

        # a spring between particles p, q with bond-vector Hessian K: [[K, -K], [-K, K]]
        for term, (p, q) in (("outer", (outer, np.roll(outer, -1))),
                             ("inner", (inner, np.roll(inner, -1))),
                             ("rungs", (outer, inner))):
            source = offset[term] + 4 * cells[:, None, None] + 2 * a + b
            for r, c, sign in ((p, p, 1.0), (q, q, 1.0), (p, q, -1.0), (q, p, -1.0)):
                add(r, c, sign, source)
        # bending term anchored at i: u = r_{i+hi} - r_{i+lo}, w = r_{i+1+hi} - r_{i+1+lo}
        slots = [((cells + hi) % n, 1.0, 0), ((cells + lo) % n, -1.0, 0),
                 ((cells + 1 + hi) % n, 1.0, 1), ((cells + 1 + lo) % n, -1.0, 1)]
        for p, cp, vp in slots:
            for q, cq, vq in slots:
                source = (offset["bending"] + 16 * cells[:, None, None]
                          + 4 * (2 * vp + a) + (2 * vq + b))
                add(p, q, cp * cq, source)
        # each compound term of [model.extra]: a (2k, 2k) block over its k particles
        self._extras = terms_of(model)
        start = self._source_size
        for term in self._extras:
            m, k = term.particles.shape
            index = np.arange(m)[:, None, None]
            for vp in range(k):
                for vq in range(k):
                    source = start + 4 * k * k * index + 2 * k * (2 * vp + a) + (2 * vq + b)
                    add(term.particles[:, vp], term.particles[:, vq], 1.0, source)
            start += 4 * k * k * m
        self._source_size = start
        self.rows, self.cols = np.concatenate(rows), np.concatenate(cols)
        self._sources, self._signs = np.concatenate(sources), np.concatenate(signs)
        self.size = 4 * n
        # folded cell order: cell c sits at place fold[c]
        half = (n + 1) // 2
        fold = np.where(cells < half, 2 * cells, 2 * (n - 1 - cells) + 1)
        particle = np.concatenate((cells, cells))
        chain = np.repeat([0, 1], n)
        place = 4 * fold[particle] + 2 * chain  # first folded dof of each particle
        folded_of_natural = (place[:, None] + np.arange(2)[None, :]).ravel()
        #: ``order[k]``: natural dof at folded place k
        self.order = np.argsort(folded_of_natural)
        pr, pc = folded_of_natural[self.rows], folded_of_natural[self.cols]
        upper = pr <= pc
        #: half-bandwidth of the folded matrix, in degrees of freedom
        self.bandwidth = kd = int(np.max(pc[upper] - pr[upper]))
        band_index = (kd + pr[upper] - pc[upper]) * self.size + pc[upper]
        # one sparse product gathers and sums the term blocks into the band
        import scipy.sparse  # here, not at the top: the linear stability needs no SciPy (its figures load fast)

        self._to_band = scipy.sparse.csr_matrix(
            (self._signs[upper], (band_index, self._sources[upper])),
            shape=((kd + 1) * self.size, self._source_size))

    def term_blocks(self, positions: np.ndarray, a2: float) -> np.ndarray:
        """Hessians of every term of Eq. (sim) w.r.t. its own vectors, raveled.

        Outer springs, inner springs, rungs (``(N, 2, 2)`` each, bond vectors
        ``r_{i+1} - r_i`` and ``r_{1,i} - r_{2,i}``), then bending ``(N, 4, 4)``
        (chords ``u_i``, ``u_{i+1}`` of :data:`mdwrinkle.model.reference.CHORD_OFFSETS`),
        then each term of ``[model.extra]``, ``(M, 2k, 2k)`` w.r.t. its ``k``
        particles' positions (:meth:`mdwrinkle.model.terms.term.Term.hessian_blocks`).
        """
        m = self.model
        x = np.asarray(positions, dtype=float)
        outer, inner = x[: m.N], x[m.N:]
        chord = np.roll(outer, -self._hi, axis=0) - np.roll(outer, -self._lo, axis=0)
        return np.concatenate((
            spring_blocks(np.roll(outer, -1, axis=0) - outer, m.V1, m.a1).ravel(),
            spring_blocks(np.roll(inner, -1, axis=0) - inner, m.V2, a2).ravel(),
            spring_blocks(outer - inner, m.V3, m.a3).ravel(),
            bending_blocks(chord, np.roll(chord, -1, axis=0), m.J).ravel(),
            *(term.hessian_blocks(x[term.particles]).ravel() for term in self._extras),
        ))

    def values(self, positions: np.ndarray, a2: float) -> np.ndarray:
        """Entries of the Hessian at ``positions``, in the order of ``rows``/``cols`` (duplicates sum)."""
        return self._signs * self.term_blocks(positions, a2)[self._sources]

    def matrix(self, positions: np.ndarray, a2: float) -> scipy.sparse.csr_matrix:
        """The Hessian ``(4N, 4N)`` of Eq. (sim), natural dof order ``2 * particle + axis``."""
        import scipy.sparse

        h = scipy.sparse.coo_matrix((self.values(positions, a2), (self.rows, self.cols)),
                                    shape=(self.size, self.size))
        return h.tocsr()

    def banded(self, positions: np.ndarray, a2: float, dt: float, trim: bool = False) -> np.ndarray:
        """Upper band ``(bandwidth + 1, 4N)`` of ``I + dt H``, folded order (LAPACK storage).

        With ``trim``, without its outer diagonals that are zero at ``positions`` (those of a
        term of ``[model.extra]`` that reaches further than Eq. (sim) where it does not act):
        the same matrix in a narrower band, whose Cholesky factor has the same entries and
        costs ``O(N bandwidth^2)``.
        """
        band = self._to_band @ self.term_blocks(positions, a2)
        band = (dt * band).reshape(self.bandwidth + 1, self.size)
        band[self.bandwidth] += 1.0
        if trim:
            return band[int(np.argmax(np.any(band != 0.0, axis=1))):]
        return band


def hessian(positions: np.ndarray, model: ModelParameters, a2: float) -> scipy.sparse.csr_matrix:
    """The analytic Hessian of Eq. (sim) at ``positions``, sparse ``(4N, 4N)``.

    Degrees of freedom in the natural order of the ``(2N, 2)`` positions,
    ``2 * particle + axis``.  The tests check it against central differences
    of :func:`mdwrinkle.model.reference.forces`.
    """
    return RingHessian(model).matrix(positions, a2)
