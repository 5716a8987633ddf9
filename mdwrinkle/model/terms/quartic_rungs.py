"""``[model.extra.quartic_rungs]``: a stiffening rung ``V4 (|r_{1,i} - r_{2,i}| - a3)^4``.

Added on top of the harmonic ``V3`` rung of Eq. (sim), one compound term per
rung ``(i, N + i)``.

* Hessian: analytic, ``f'' t t^T + (f'/r) (I - t t^T)`` per rung, with
  ``f = V4 (r - a3)^4``;
* line energy: closed form, ``|d + alpha w|^2`` is a quadratic in alpha
  (as the springs of :mod:`mdwrinkle.model.line_energy`);
* the circle: the rung stretch ``d = R1 - R2 - a3 > 0`` of the circular
  equilibrium of Eq. (sim) gets the tension ``4 V4 d^3`` on top of
  ``2 V3 d``, and the radial stiffness ``12 V4 d^2`` (the default
  :meth:`~mdwrinkle.model.terms.term.Term.circle_response`, from these analytic blocks).
"""

from __future__ import annotations

import numpy as np

from mdwrinkle.model.terms.parameters import QuarticRungParameters
from mdwrinkle.model.terms.term import Term


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, :, None] * b[:, None, :]


class QuarticRungs(Term):
    """``V4 (|r_{1,i} - r_{2,i}| - a3)^4`` on each rung (module docstring)."""

    name = "quartic_rungs"
    parameters_class = QuarticRungParameters

    def __init__(self, model, parameters: QuarticRungParameters):
        self.V4 = parameters.V4
        super().__init__(model, parameters)

    def make_particles(self) -> np.ndarray:
        cells = np.arange(self.model.N)
        return np.column_stack((cells, cells + self.model.N))

    def openmm_force(self):
        import openmm

        force = openmm.CustomBondForce(f"{self.V4!r}*(r - {self.model.a3!r})^4")
        for i, j in self.particles:
            force.addBond(int(i), int(j), [])
        return force

    def _stretch(self, p):
        d = p[:, 0] - p[:, 1]
        r = np.linalg.norm(d, axis=1)
        return d, r, r - self.model.a3

    def local_energy_and_gradient(self, p):
        d, r, s = self._stretch(p)
        g = (4.0 * self.V4 * s ** 3 / r)[:, None] * d
        return self.V4 * s ** 4, np.stack((g, -g), axis=1)

    def hessian_blocks(self, p):
        d, r, s = self._stretch(p)
        t = d / r[:, None]
        axial = _outer(t, t)
        k = ((12.0 * self.V4 * s * s)[:, None, None] * axial
             + (4.0 * self.V4 * s ** 3 / r)[:, None, None] * (np.eye(2) - axial))
        return np.block([[k, -k], [-k, k]])

    def line_energy(self, p, xi):
        """Closed form: ``V4 sum_i (sqrt(|d_i|^2 + alpha (2 d_i.w_i + alpha |w_i|^2)) - a3)^4``."""
        n = self.model.N
        d, w = p[:n] - p[n:], xi[:n] - xi[n:]
        c0 = np.einsum("ij,ij->i", d, d)
        c1 = 2.0 * np.einsum("ij,ij->i", d, w)
        c2 = np.einsum("ij,ij->i", w, w)
        V4, a3 = self.V4, self.model.a3

        def f1dim(alpha: float) -> float:
            s = np.sqrt(c0 + alpha * (c1 + alpha * c2)) - a3
            s2 = s * s
            return V4 * float(np.dot(s2, s2))

        return f1dim
