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
* line energy: in closed form.  ``e = q - a`` and ``u = b - a`` are linear in
  alpha, so ``e.e``, ``e.u`` and ``u.u`` are quadratics in alpha whose
  coefficients are set up once per line (:meth:`ExcludedVolume.line_setup`);
  at each alpha the squared distance is ``e.e - t (2 e.u - t u.u)`` at the
  nearest point ``t = clip(e.u / u.u, 0, 1)``: a few array operations on the
  terms within reach, whatever alpha.  That form cancels when the particles
  have moved much farther than their distance (``e.e >> d^2``: a far bracket
  point); where its round-off bound (:data:`SCREEN_ROUNDING`) could exceed
  1e-12 of the smallest squared distance, the terms inside the cut-off are
  computed from the vectors ``e + alpha de``, ``u + alpha du`` instead, as the
  engine does.
  Within reach: for ``|alpha| max|xi|`` up to the list's remaining skin the
  listed terms; beyond it (a far bracket point of mnbrak), the terms whose
  distance at the list's reference, less twice the displacement since and
  ``|alpha| (|xi_q| + max(|xi_a|, |xi_b|))``, may be inside the cut-off up to
  ``2 |alpha|`` (searched again only past that, and only among the terms that the
  fastest particle could bring there: a prefix of the list's terms sorted by
  their reference distance);
* the circle: with ``2^(1/6) sigma < a3`` the circular branch of Eq. (sim)
  (rung length ``R1 - R2 >= a3``) does not feel it: it adds nothing to the
  circle's equilibrium or stability (the default
  :meth:`~mdwrinkle.model.terms.term.Term.circle_response` computes that).
"""

from __future__ import annotations

import math

import numpy as np

from mdwrinkle.model.terms.parameters import ExcludedVolumeParameters
from mdwrinkle.model.terms.term import Term

#: WCA cut-off, in units of sigma (the minimum of the Lennard-Jones potential).
WCA_CUTOFF = 2.0 ** (1.0 / 6.0)
#: Neighbour list skin, in units of sigma (module docstring): a larger skin lists more
#: terms, a smaller one is rebuilt more often; the energies do not depend on it.
SKIN = 0.5
#: :meth:`ExcludedVolume.largest_safe_step`: the fraction of the smallest distance that one
#: discrete step may close (a step of half that per particle closes at most all of it).
SAFE_FRACTION = 0.5
#: The two coordinate offsets of a particle's row in a flattened (2N, 2) array.
AXES = np.array([0, 1])
#: The line energy's floor on a particle-segment distance, in units of sigma (a far
#: bracket point of mnbrak may reach r = 0): the energy there is (1 / CLOSEST)^12 eps.
CLOSEST = 1e-12
#: The squared distances from the quadratics in alpha have an absolute round-off below
#: ~30 ulps of (largest length)^2 (9 products and sums, 2 components); where that
#: could exceed 1e-12 of the smallest squared distance inside the cut-off (a far point,
#: moves much larger than the distance), the terms inside are computed from the vectors.
SCREEN_ROUNDING = 30 * 2.2e-16 / 1e-12


#: The entries of the Gram matrix of (e, u, de, du) (row-major, 4 x 4) that make the line's
#: quadratics of e.e, e.u, 2 e.u, u.u: alpha^0, the two halves of alpha^1, alpha^2; and
#: their factors (2 for 2 e.u).
GRAM_ENTRIES = np.array([[0, 1, 1, 5], [2, 3, 3, 7], [8, 9, 9, 13], [10, 11, 11, 15]])
GRAM_FACTORS = np.array([1.0, 1.0, 2.0, 1.0])[:, None]

#: The weights of a compound term's gradient on (particle, segment start, segment end), as
#: ``t WEIGHT_SLOPE + WEIGHT_START``: ``1, t - 1, -t`` (module docstring: the envelope).
WEIGHT_SLOPE = np.array([[0.0], [1.0], [-1.0]])
WEIGHT_START = np.array([[1.0], [-1.0], [0.0]])


def _nearest(g: np.ndarray):
    """``(t, d, r2)`` of compound terms from their coordinates ``g`` ``(2, 3, k)``
    (component, [particle, segment start, segment end], term): the nearest point's
    parameter on each segment, the vector ``d`` ``(2, k)`` to it and its squared length."""
    vectors = g[:, 0::2] - g[:, 1:2]                  # (2, [e = q - a, u = b - a], k)
    e, u = vectors[:, 0], vectors[:, 1]
    products = vectors * u[:, None]                   # (2, [e_c u_c, u_c u_c], k)
    dots = products[0] + products[1]                  # e.u, u.u
    t = np.divide(dots[0], dots[1])
    np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
    d = e - t * u
    squares = d * d
    return t, d, squares[0] + squares[1]


class LineTerms:
    """Compound terms of the excluded volume along a line ``p + alpha xi`` (``k`` of them),
    from their vectors (:meth:`ExcludedVolume.line_setup`).

    Parameters
    ----------
    vectors : array, shape (2, 4, k)
        The components of ``e = q - a``, ``u = b - a`` at ``p`` and of their rates ``de``,
        ``du`` along ``xi``.

    Attributes
    ----------
    vectors : array, shape (2, 4, k)
    coefficients : tuple of three arrays, shape (4 k,)
        The coefficients of ``alpha^0, alpha^1, alpha^2`` of ``e.e, e.u, 2 e.u, u.u``
        of each term, one block after the other.
    size, speed : float
        The longest of the vectors ``e``, ``u`` and of their rates: the squared distance's
        round-off at alpha is below ``SCREEN_ROUNDING (size + |alpha| speed)^2``.
    values, parts, nearest, squared : arrays
        Work space of :meth:`ExcludedVolume.energy_on_line`: the four products at alpha
        ``(4 k,)`` and their views ``(e.e, e.u, 2 e.u, u.u)``, ``t`` and ``r^2`` ``(k,)``.
    """

    __slots__ = ("vectors", "coefficients", "size", "speed", "values", "parts", "nearest", "squared")

    def __init__(self, vectors: np.ndarray):
        k = vectors.shape[2]
        x, y = vectors
        gram = x[:, None] * x[None] + y[:, None] * y[None]   # (4, 4, k): every dot product of the four
        # alpha^0, the two halves of alpha^1 and alpha^2 of e.e, e.u, 2 e.u, u.u
        products = np.take(gram.reshape(16, k), GRAM_ENTRIES, axis=0)
        products *= GRAM_FACTORS
        products[1] += products[2]
        self.vectors = vectors
        self.coefficients = (products[0].ravel(), products[1].ravel(), products[3].ravel())
        self.size = math.sqrt(float(products[0].max()))
        self.speed = math.sqrt(float(products[3].max()))
        self.values = np.empty(4 * k)
        self.parts = tuple(self.values.reshape(4, k))
        self.nearest, self.squared = np.empty(k), np.empty(k)


class ExcludedVolume(Term):
    """WCA repulsion between a particle of one chain and nearby segments of the other."""

    name = "excluded_volume"
    parameters_class = ExcludedVolumeParameters

    def __init__(self, model, parameters: ExcludedVolumeParameters):
        self.epsilon, self.sigma, self.window = parameters.epsilon, parameters.sigma, parameters.window
        self.cutoff = WCA_CUTOFF * self.sigma
        self.skin = SKIN * self.sigma
        super().__init__(model, parameters)
        #: the particle tuples by column, (3, M): particle, segment start, segment end
        self._columns = np.ascontiguousarray(self.particles.T)
        #: where their coordinates lie in a flattened (2N, 2) array, (2, 3, M): 2 particle + axis
        self._flat = 2 * self._columns + AXES[:, None, None]
        self._reference: np.ndarray | None = None  # the neighbour list's reference state
        self._list(np.zeros(0, dtype=np.int64))
        self._reference_distance = np.zeros(0)     # every compound term's distance there
        self._by_distance = np.zeros(0, dtype=np.int64)  # the terms by that distance
        self._sorted_distance = np.zeros(0)
        self._list_skin = self.skin
        #: the largest displacement from the list's reference at the last :meth:`near_rows`
        self.moved: float | None = None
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

    def _wca(self, t: np.ndarray, d: np.ndarray, r2: np.ndarray):
        """Energies ``(k,)`` and gradients ``(3, 2, k)`` ([particle, segment start, segment
        end], component, term) of compound terms, from their nearest point ``t``, the vector
        ``d`` ``(2, k)`` to it and its squared length ``r2``; exactly zero beyond the cut-off."""
        x6 = self.sigma * self.sigma / r2
        x6 *= x6 * x6
        # beyond the cut-off x6 < 1/2, where both the energy and its slope are exactly 0
        np.maximum(x6, 0.5, out=x6)
        energies = 4.0 * self.epsilon * x6 * (x6 - 1.0) + self.epsilon
        # dE/dr / r = -24 eps (2 x^12 - x^6) / r^2; the nearest point is a minimum over t, so
        # (envelope) dr/dq = d/r, dr/da = -(1 - t) d/r, dr/db = -t d/r
        g = (-24.0 * self.epsilon * x6 * (2.0 * x6 - 1.0) / r2) * d
        weights = t * WEIGHT_SLOPE + WEIGHT_START
        return energies, weights[:, None, :] * g[None]

    def local_energy_and_gradient(self, p):
        energies, local = self._wca(*_nearest(p.transpose(2, 1, 0)))
        return energies, local.transpose(2, 0, 1)

    # ------------------------------------------------------------ the neighbour list
    def _moved(self, positions: np.ndarray) -> float:
        """Largest displacement of a particle from the list's reference state."""
        step = positions - self._reference
        step *= step
        return math.sqrt(float(np.max(step[:, 0] + step[:, 1])))

    def _list(self, near: np.ndarray) -> None:
        """Make ``near`` the listed compound terms, with where their coordinates lie: in a
        flattened (2N, 2) array (``(2, 3, k)``, and in the order of :meth:`_wca`'s gradients
        for the bincount) and in the line's ``(p, xi)`` (:meth:`_line_coordinates`)."""
        self._near = near
        self._near_line_coordinates = self._line_coordinates(near)
        self._near_flat = self._near_line_coordinates[:, 0]
        self._near_coordinates = self._near_flat.transpose(1, 0, 2).ravel()

    def near_rows(self, positions: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Indices of the compound terms that may be nonzero at any state whose particles lie
        within ``margin`` of ``positions`` ``(2N, 2)`` (module docstring: the neighbour list,
        rebuilt here when its skin no longer covers it)."""
        self.moved = None if self._reference is None or self._reference.shape != positions.shape \
            else self._moved(positions)
        if self.moved is None or 2.0 * (self.moved + margin) > self._list_skin:
            self._list_skin = self.skin + 2.0 * margin
            distance = np.sqrt(_nearest(positions.ravel()[self._flat])[2])
            self._reference_distance = distance
            self._by_distance = np.argsort(distance, kind="stable")
            self._sorted_distance = distance[self._by_distance]
            self._list(np.flatnonzero(distance < self.cutoff + self._list_skin))
            self._reference = np.array(positions, dtype=float)
            self.moved = 0.0
            self.list_builds += 1
        return self._near

    def _nearest_listed(self, positions):
        """``(t, d, r2)`` (:func:`_nearest`) of the listed compound terms (:meth:`near_rows`) at
        ``positions``, or None if none is listed or inside the cut-off."""
        if not len(self.near_rows(positions)):
            return None
        nearest = _nearest(positions.ravel()[self._near_flat])
        return None if float(nearest[2].min()) >= self.cutoff * self.cutoff else nearest

    def _listed(self, positions):
        """``(energies, local gradients)`` (:meth:`_wca`) of the listed compound terms at
        ``positions``, or None if none is listed or inside the cut-off."""
        nearest = self._nearest_listed(positions)
        return None if nearest is None else self._wca(*nearest)

    def acts_at(self, positions):
        """From the neighbour list: a listed compound term inside the cut-off."""
        return self._nearest_listed(positions) is not None

    def energy_and_gradient(self, positions):
        """Only the listed compound terms; those beyond the cut-off add exact zeros."""
        listed = self._listed(positions)
        if listed is None:
            return 0.0, np.zeros_like(positions, dtype=float)
        energies, local = listed
        # one bincount over the coordinates (particle 2 i + axis) gathers every term's share
        gradient = np.bincount(self._near_coordinates, weights=local.ravel(), minlength=positions.size)
        return float(np.sum(energies)), gradient.reshape(positions.shape)

    def energy(self, positions):
        listed = self._listed(positions)
        return 0.0 if listed is None else float(np.sum(listed[0]))

    def active_rows(self, p):
        """Only the compound terms inside the cut-off (the others are zero nearby): their
        distance alone, not their energy."""
        return _nearest(p.transpose(2, 1, 0))[2] < self.cutoff * self.cutoff

    def largest_safe_step(self, positions):
        """:data:`SAFE_FRACTION` times half the smallest particle-segment distance ``d`` of the
        compound terms at ``positions``: a distance is 1-Lipschitz in the particle and in the
        segment's ends, so while no particle has moved more than ``D`` it has changed by at
        most ``2 D``; along the straight path of a step of at most ``D`` per particle every
        distance stays above ``(1 - SAFE_FRACTION) d > 0``, and no particle passes through a
        segment (a step may otherwise jump over the repulsion)."""
        return 0.5 * SAFE_FRACTION * math.sqrt(float(_nearest(positions.ravel()[self._flat])[2].min()))

    def _line_coordinates(self, rows: np.ndarray) -> np.ndarray:
        """Where the coordinates of the compound terms ``rows`` lie in ``(p, xi)`` flattened
        one after the other: ``(2, 2, 3, k)`` (component; p or xi; particle, segment start,
        segment end; term)."""
        flat = self._flat[:, :, rows]   # (2, 3, k) into a flat (2N, 2)
        return np.stack((flat, flat + 4 * self.model.N), axis=1)   # xi after p's 4 N numbers

    def line_setup(self, p, xi, rows, coordinates: np.ndarray | None = None) -> LineTerms:
        """The compound terms ``rows`` along ``p + alpha xi``, set up once per line
        (:class:`LineTerms`, module docstring); ``coordinates``: their
        :meth:`_line_coordinates`, if known."""
        if coordinates is None:
            coordinates = self._line_coordinates(rows)
        k = coordinates.shape[-1]
        gathered = np.concatenate((p.ravel(), xi.ravel()))[coordinates]
        # e = q - a and u = b - a and their rates, component first: (2, [e u de du], k)
        vectors = (gathered[:, :, 0::2] - gathered[:, :, 1:2]).reshape(2, 4, k)
        return LineTerms(vectors)

    def energy_on_line(self, line: LineTerms, alpha: float) -> float:
        """The WCA energy at ``alpha`` of the compound terms set up in ``line``
        (:meth:`line_setup`; module docstring)."""
        c0, c1, c2 = line.coefficients
        values = np.multiply(c2, alpha, out=line.values)
        values += c1
        values *= alpha
        values += c0
        ee, eu, twice_eu, uu = line.parts
        t = np.divide(eu, uu, out=line.nearest)
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
        r2 = np.multiply(t, uu, out=line.squared)   # e.e - t (2 e.u - t u.u)
        r2 -= twice_eu
        r2 *= t
        r2 += ee
        inside = r2 < self.cutoff * self.cutoff
        r2 = r2[inside]
        if not len(r2):
            return 0.0
        closest = float(r2.min())
        reach = line.size + abs(alpha) * line.speed
        if reach * reach * SCREEN_ROUNDING > closest:
            # cancellation could matter (a far point, moves >> the distance): as the engine
            # computes it, e - t u from e and u at alpha
            near = line.vectors[:, :, inside]
            moved = near[:, :2] + alpha * near[:, 2:]
            d = moved[:, 0] - t[inside] * moved[:, 1]
            r2 = d[0] * d[0] + d[1] * d[1]
            closest = float(r2.min())
        if closest < (CLOSEST * self.sigma) ** 2:
            # a far bracket point may put a particle on a segment (r = 0); there the
            # energy is huge and finite, (1 / CLOSEST)^12 eps, never inf or inf - inf
            r2 = np.maximum(r2, (CLOSEST * self.sigma) ** 2)
        x6 = self.sigma * self.sigma / r2
        x6 *= x6 * x6
        return 4.0 * self.epsilon * float(np.dot(x6, x6 - 1.0)) + self.epsilon * len(r2)

    def line_energy(self, p, xi):
        """The WCA energy in closed form along the line, on the compound terms that can be
        inside the cut-off there (module docstring)."""
        squares = xi * xi
        speed = np.sqrt(squares[:, 0] + squares[:, 1])
        fastest = float(np.max(speed))
        near = self.near_rows(p)
        moved = self.moved
        room = 0.5 * self._list_skin - moved  # >= 0: near_rows has just checked it
        within = np.inf if fastest == 0.0 else room / fastest
        listed = self.line_setup(p, xi, near, self._near_line_coordinates) if len(near) else None
        far: dict = {}  # beyond the list's room: "reach" (|alpha| covered) and "terms"

        def beyond(alpha: float):
            """The terms that may be nonzero up to ``2 |alpha|``: at ``p + alpha xi`` a distance
            is at least ``d_ref - 2 moved - |alpha| bound`` (the list's reference distances),
            searched among those with ``d_ref`` within ``2 |alpha|`` twice the fastest speed."""
            if far.get("reach", -1.0) < abs(alpha):
                reach = far["reach"] = 2.0 * abs(alpha)
                slack_limit = 2.0 * moved + self.cutoff
                candidates = self._by_distance[:np.searchsorted(
                    self._sorted_distance, slack_limit + 2.0 * fastest * reach, side="right")]
                tuples = self.particles[candidates]
                bound = speed[tuples[:, 0]] + np.maximum(speed[tuples[:, 1]], speed[tuples[:, 2]])
                rows = candidates[self._reference_distance[candidates] - slack_limit < reach * bound]
                far["terms"] = self.line_setup(p, xi, rows) if len(rows) else None
            return far["terms"]

        def f1dim(alpha: float) -> float:
            terms = listed if abs(alpha) <= within else beyond(alpha)
            if terms is None:  # no term within reach (the circle: most lines)
                return 0.0
            return self.energy_on_line(terms, alpha)

        return f1dim
