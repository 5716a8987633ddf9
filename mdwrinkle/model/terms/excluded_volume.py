"""``[model.extra.excluded_volume]``: the chains cannot cross.

A Weeks-Chandler-Andersen repulsion between each particle of one chain and
the segments ``(j, j+1)`` of the other chain with ``|j - i| <= window``:
``4 eps [(sigma/d)^12 - (sigma/d)^6] + eps`` for ``d < 2^(1/6) sigma``, 0
beyond, ``d`` the distance from the particle to the segment (its nearest
point, clamped to the segment's ends).  It diverges at ``d = 0``, so under a
continuous motion no particle passes through a segment of the other chain,
and (in the plane) two segments can only cross if an end passes through the
other: the chains cannot cross.

* Hessian: central differences of the analytic gradient (the default of
  :class:`~mdwrinkle.model.terms.term.Term`, step ``HESSIAN_STEP sigma``),
  only on the compound terms inside the cut-off;
* neighbour list: the particle-segment distance is 1-Lipschitz in the particle
  and in the segment's ends, so if no particle has moved more than ``D`` from a
  reference state, a distance has changed by at most ``2 D``.  The compound
  terms within ``cutoff + skin`` of the reference (:data:`SKIN` sigma) are the
  only ones that can be nonzero while ``2 D <= skin``; the list is rebuilt
  (one distance per compound term) when that fails.  The energy and gradient
  of the NumPy reference evaluate only the listed terms;
* line energy: in closed form, on the compound terms within reach of the line
  at each alpha: ``e = q - a`` and ``u = b - a`` are linear in alpha, set up
  once per line (``e + alpha de``, ``u + alpha du``), the squared distance
  ``|e - t u|^2`` at ``t = clip(e.u / u.u, 0, 1)`` (not ``e.e - (e.u)^2 / u.u``,
  which cancels near contact); only the terms within reach are evaluated:
  at ``x + alpha xi`` the distance is at least ``d_0 - |alpha| bound``, with
  the bound of the relative motion of the three particles
  (:func:`relative_bound`: a lobe that moves as a whole brings none of its
  terms within reach); a compound term with that bound beyond the cut-off is
  zero there and is not evaluated.  The search is
  made once per line, among the listed terms (valid for ``|alpha| max|xi|``
  up to the list's remaining skin), sorted by the ``|alpha|`` at which each
  comes within reach, so that an evaluation is a prefix of that order; beyond
  the list's room (a far bracket point of mnbrak), among the terms whose
  distance at the list's reference, less twice the displacement since and
  ``|alpha| (|xi_q| + max(|xi_a|, |xi_b|))``, may be inside the cut-off up to
  ``2 |alpha|`` (searched again only past that);
* the circle: with ``2^(1/6) sigma < a3`` the circular branch of Eq. (sim)
  (rung length ``R1 - R2 >= a3``) does not feel it: it adds nothing to the
  circle's equilibrium or stability (the default
  :meth:`~mdwrinkle.model.terms.term.Term.circle_response` computes that).
"""

from __future__ import annotations

import numpy as np

from mdwrinkle.model.terms.parameters import ExcludedVolumeParameters
from mdwrinkle.model.terms.term import Term

#: WCA cut-off, in units of sigma (the minimum of the Lennard-Jones potential).
WCA_CUTOFF = 2.0 ** (1.0 / 6.0)
#: Neighbour list skin, in units of sigma (module docstring): a larger skin lists more
#: terms, a smaller one is rebuilt more often; the energies do not depend on it.
SKIN = 0.5


def _distances(p: np.ndarray) -> np.ndarray:
    """Particle-segment distance of each compound term at ``p`` ``(M, 3, 2)``."""
    d = _nearest(p)[1]
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def relative_bound(de: np.ndarray, du: np.ndarray) -> np.ndarray:
    """How fast a particle-segment distance can change along a line, per unit alpha:
    ``|du| + min(|de|, |de - du|)``, with ``de``, ``du`` ``(k, 2)`` the rates of ``q - a`` and
    ``b - a``.  The distance of ``q`` to the segment is that of ``q - a`` to ``[0, b - a]``,
    1-Lipschitz in each (seen from ``b``: ``q - b`` and ``a - b``, rates ``de - du`` and
    ``-du``); a rigid motion of the three changes nothing, unlike the particles' own speeds."""
    def norm(v):
        return np.sqrt(np.einsum("ij,ij->i", v, v))

    return norm(du) + np.minimum(norm(de), norm(de - du))


def _squared_distance(e: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Squared particle-segment distance ``|e - t u|^2`` from ``e = q - a`` and ``u = b - a``
    ``(k, 2)``, at the nearest point ``t = clip(e.u / u.u, 0, 1)``."""
    t = np.clip(np.einsum("ij,ij->i", e, u) / np.einsum("ij,ij->i", u, u), 0.0, 1.0)
    d = e - t[:, None] * u
    return np.einsum("ij,ij->i", d, d)


def _nearest(p: np.ndarray):
    """``(t, d)``: the nearest point's parameter on each segment and the vector to it."""
    q, a, b = p[:, 0], p[:, 1], p[:, 2]
    u = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, u) / np.einsum("ij,ij->i", u, u), 0.0, 1.0)
    return t, q - a - t[:, None] * u


class ExcludedVolume(Term):
    """WCA repulsion between a particle of one chain and nearby segments of the other."""

    name = "excluded_volume"
    parameters_class = ExcludedVolumeParameters

    def __init__(self, model, parameters: ExcludedVolumeParameters):
        self.epsilon, self.sigma, self.window = parameters.epsilon, parameters.sigma, parameters.window
        self.cutoff = WCA_CUTOFF * self.sigma
        self.skin = SKIN * self.sigma
        super().__init__(model, parameters)
        self._reference: np.ndarray | None = None  # the neighbour list's reference state
        self._near = np.zeros(0, dtype=np.int64)   # its compound terms
        self._reference_distance = np.zeros(0)     # every compound term's distance there
        self._list_skin = self.skin
        self.list_builds = 0

    @property
    def length_scale(self) -> float:
        return self.sigma

    def make_particles(self) -> np.ndarray:
        n, w = self.model.N, self.window
        cells = np.repeat(np.arange(n), 2 * w + 1)
        segment = (cells + np.tile(np.arange(-w, w + 1), n)) % n
        inner_on_outer = np.column_stack((cells + n, segment, (segment + 1) % n))
        outer_on_inner = np.column_stack((cells, segment + n, (segment + 1) % n + n))
        return np.vstack((inner_on_outer, outer_on_inner))

    def openmm_force(self):
        import openmm

        expression = (
            f"step({self.cutoff!r} - r)*(4*{self.epsilon!r}*((({self.sigma!r})/r)^12 - "
            f"(({self.sigma!r})/r)^6) + {self.epsilon!r});"
            "r = sqrt(dx*dx + dy*dy); dx = x1 - x2 - t*ux; dy = y1 - y2 - t*uy;"
            "t = min(1, max(0, ((x1 - x2)*ux + (y1 - y2)*uy)/(ux*ux + uy*uy)));"
            "ux = x3 - x2; uy = y3 - y2"
        )
        force = openmm.CustomCompoundBondForce(3, expression)
        for row in self.particles:
            force.addBond([int(i) for i in row], [])
        return force

    def local_energy_and_gradient(self, p):
        t, d = _nearest(p)
        r = np.linalg.norm(d, axis=1)
        inside = r < self.cutoff
        x6 = np.where(inside, (self.sigma / np.where(inside, r, 1.0)) ** 6, 0.0)
        energy = np.where(inside, 4.0 * self.epsilon * (x6 * x6 - x6) + self.epsilon, 0.0)
        # dE/dr = -24 eps (2 x^12 - x^6) / r; the nearest point is a minimum over t, so
        # (envelope) dr/dq = d/r, dr/da = -(1 - t) d/r, dr/db = -t d/r
        de_dr = np.where(inside, -24.0 * self.epsilon * (2.0 * x6 * x6 - x6) / np.where(inside, r, 1.0), 0.0)
        g = (de_dr / np.where(inside, r, 1.0))[:, None] * d
        return energy, np.stack((g, -(1.0 - t)[:, None] * g, -t[:, None] * g), axis=1)

    # ------------------------------------------------------------ the neighbour list
    def _moved(self, positions: np.ndarray) -> float:
        """Largest displacement of a particle from the list's reference state."""
        step = positions - self._reference
        return float(np.sqrt(np.max(np.einsum("ij,ij->i", step, step))))

    def near_rows(self, positions: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Indices of the compound terms that may be nonzero at any state whose particles lie
        within ``margin`` of ``positions`` ``(2N, 2)`` (module docstring: the neighbour list,
        rebuilt here when its skin no longer covers it)."""
        if (self._reference is None or self._reference.shape != positions.shape
                or 2.0 * (self._moved(positions) + margin) > self._list_skin):
            self._list_skin = self.skin + 2.0 * margin
            distance = _distances(positions[self.particles])
            self._reference_distance = distance
            self._near = np.flatnonzero(distance < self.cutoff + self._list_skin)
            self._reference = np.array(positions, dtype=float)
            self.list_builds += 1
        return self._near

    def energy_and_gradient(self, positions):
        """Only the listed compound terms (:meth:`near_rows`); the others are zero."""
        gradient = np.zeros_like(positions, dtype=float)
        rows = self.particles[self.near_rows(positions)]
        if not len(rows):
            return 0.0, gradient
        energies, local = self.local_energy_and_gradient(positions[rows])
        flat = rows.ravel()
        for axis in (0, 1):
            gradient[:, axis] = np.bincount(flat, weights=local[..., axis].ravel(), minlength=len(positions))
        return float(np.sum(energies)), gradient

    def energy(self, positions):
        rows = self.particles[self.near_rows(positions)]
        return float(np.sum(self.local_energy_and_gradient(positions[rows])[0])) if len(rows) else 0.0

    def active_rows(self, p):
        """Only the compound terms inside the cut-off (the others are zero nearby)."""
        return self.local_energy_and_gradient(p)[0] > 0

    def _in_reach_order(self, p, xi, rows):
        """The compound terms ``rows`` along ``p + alpha xi``, sorted by the ``|alpha|`` from
        which each may be nonzero (``(d_0 - cutoff) / bound``; below zero: from the start).

        Returns ``(enter, e, de, u, du)``: the sorted thresholds, and for each term (sorted
        the same way) ``e = q - a``, ``u = b - a`` at ``p`` and their rates along ``xi``
        (module docstring).
        """
        tuples = self.particles[rows]
        pp, xx = p[tuples], xi[tuples]
        e, u = pp[:, 0] - pp[:, 1], pp[:, 2] - pp[:, 1]
        de, du = xx[:, 0] - xx[:, 1], xx[:, 2] - xx[:, 1]
        distance = np.sqrt(_squared_distance(e, u))
        bound = relative_bound(de, du)
        with np.errstate(divide="ignore", invalid="ignore"):
            enter = np.where(bound > 0, (distance - self.cutoff) / bound,
                             np.where(distance < self.cutoff, -np.inf, np.inf))
        order = np.argsort(enter, kind="stable")
        return enter[order], e[order], de[order], u[order], du[order]

    def energy_on_line(self, e, de, u, du, alpha: float) -> float:
        """The WCA energy of the compound terms with ``q - a = e + alpha de`` and
        ``b - a = u + alpha du`` (``(k, 2)`` each), at ``alpha``."""
        ea, ua = e + alpha * de, u + alpha * du
        t = np.einsum("ij,ij->i", ea, ua) / np.einsum("ij,ij->i", ua, ua)
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
        ea -= t[:, None] * ua
        r2 = np.einsum("ij,ij->i", ea, ea)
        x6 = self.sigma * self.sigma / r2
        x6 *= x6 * x6
        energies = x6 * x6 - x6
        energies *= 4.0 * self.epsilon
        energies += self.epsilon
        return float(np.dot(energies, r2 < self.cutoff * self.cutoff))

    def line_energy(self, p, xi):
        """The WCA energy in closed form on the compound terms within reach of the line
        (module docstring)."""
        speed = np.sqrt(np.einsum("ij,ij->i", xi, xi))
        fastest = float(np.max(speed))
        near = self.near_rows(p)
        moved = self._moved(p)
        room = 0.5 * self._list_skin - moved  # >= 0: near_rows has just checked it
        within = np.inf if fastest == 0.0 else room / fastest
        listed = self._in_reach_order(p, xi, near)
        far: dict = {}  # beyond the list's room: "reach" (|alpha| covered) and "terms"
        reference_distance = self._reference_distance

        def beyond(alpha: float):
            """The terms that may be nonzero up to ``2 |alpha|``: at ``p + alpha xi`` a distance
            is at least ``d_ref - 2 moved - |alpha| bound`` (the list's reference distances)."""
            if far.get("reach", -1.0) < abs(alpha):
                if "enter" not in far:  # over every term, the cheaper bound of the speeds
                    tuples = self.particles
                    bound = speed[tuples[:, 0]] + np.maximum(speed[tuples[:, 1]], speed[tuples[:, 2]])
                    slack = reference_distance - 2.0 * moved - self.cutoff
                    with np.errstate(divide="ignore", invalid="ignore"):
                        far["enter"] = np.where(bound > 0, slack / bound, np.where(slack < 0, -np.inf, np.inf))
                far["reach"] = 2.0 * abs(alpha)
                rows = np.flatnonzero(far["enter"] < far["reach"])
                far["terms"] = self._in_reach_order(p, xi, rows)
            return far["terms"]

        def f1dim(alpha: float) -> float:
            enter, *line = listed if abs(alpha) <= within else beyond(alpha)
            if not len(enter) or enter[0] >= abs(alpha):  # none within reach (most lines)
                return 0.0
            k = int(np.searchsorted(enter, abs(alpha), side="left"))
            return self.energy_on_line(*(v[:k] for v in line), alpha)

        return f1dim
