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
* line energy: the term's own NumPy energy on the compound terms within reach
  of the line at each alpha: the particle-segment distance is 1-Lipschitz in
  the particle and in the segment's ends, so at ``x + alpha xi`` it is at least
  ``d_0 - |alpha| (|xi_q| + max(|xi_a|, |xi_b|))``; a compound term with that
  bound beyond the cut-off is zero there and is not evaluated;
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
        super().__init__(model, parameters)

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

    def active_rows(self, p):
        """Only the compound terms inside the cut-off (the others are zero nearby)."""
        return self.local_energy_and_gradient(p)[0] > 0

    def line_energy(self, p, xi):
        """The own NumPy energy on the compound terms within reach of the line (module docstring)."""
        distance = np.linalg.norm(_nearest(p[self.particles])[1], axis=1)
        speed = np.linalg.norm(xi[self.particles], axis=2)
        bound = speed[:, 0] + np.maximum(speed[:, 1], speed[:, 2])
        cutoff = self.cutoff

        def reach(alpha: float) -> np.ndarray:
            return distance - abs(alpha) * bound < cutoff

        return self.energy_along(p, xi, reach)
