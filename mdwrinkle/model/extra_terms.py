"""Terms added to Eq. (sim) by the system file's ``[model.extra]`` table.

Each term is a sum of small *compound terms* over fixed tuples of particles
(an OpenMM compound bond), with four faces that are kept together here:

* the OpenMM force (:meth:`ExtraTerm.openmm_force`, added to the system by
  :func:`mdwrinkle.model.openmm_system.build_system` in its own force group);
* the NumPy energy and gradient (:meth:`ExtraTerm.local_energy_and_gradient`),
  an independent computation that the parity tests hold the OpenMM force to
  (tests/test_extra_terms.py) and that :mod:`mdwrinkle.model.reference` adds to
  Eq. (sim);
* the Hessian blocks of each compound term (:meth:`ExtraTerm.hessian_blocks`)
  that the banded Hessian of the Newton and implicit steps
  (:class:`mdwrinkle.protocols.finite_rate.integrators.RingHessian`) adds to its band.

The terms:

``quartic_rungs`` (:class:`QuarticRungs`)
    A stiffening rung, ``V4 (|r_{1,i} - r_{2,i}| - a3)^4`` on top of the
    harmonic ``V3`` rung of Eq. (sim).  Hessian: analytic,
    ``f'' t t^T + (f'/r) (I - t t^T)`` per rung.
``excluded_volume`` (:class:`ExcludedVolume`)
    A Weeks-Chandler-Andersen repulsion between each particle of one chain
    and the segments ``(j, j+1)`` of the other chain with ``|j - i| <=
    window``: ``4 eps [(sigma/d)^12 - (sigma/d)^6] + eps`` for
    ``d < 2^(1/6) sigma``, 0 beyond, ``d`` the distance from the particle to
    the segment (its nearest point, clamped to the segment's ends).  It
    diverges at ``d = 0``, so under a continuous motion no particle passes
    through a segment of the other chain, and (in the plane) two segments
    can only cross if an end passes through the other: the chains cannot
    cross.  With ``2^(1/6) sigma < a3`` it vanishes on the circle.  Hessian:
    central differences of the analytic NumPy gradient of each compound term
    (:data:`HESSIAN_STEP`), 12 vectorized gradient evaluations for all terms
    at once; exact enough for a Newton or implicit Jacobian (it is not the
    force, only the linear solve's matrix).

Both terms are ``>= 0`` (mdwrinkle.protocols.quasistatic.newton bounds the round-off of an energy
with that).  The linear stability of the circle (mdwrinkle.theory.stability) is that
of Eq. (sim) alone: on the circle the excluded volume vanishes, the quartic
rung changes the circle's stiffness by ``12 V4 (r - a3)^2``, second order in
the rung's stretch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from mdwrinkle.config.schema import ExcludedVolumeParameters, ModelParameters, QuarticRungParameters

#: Central-difference step of the excluded volume's Hessian, relative to sigma.
HESSIAN_STEP = 1e-5

#: WCA cut-off, in units of sigma (the minimum of the Lennard-Jones potential).
WCA_CUTOFF = 2.0 ** (1.0 / 6.0)


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, :, None] * b[:, None, :]


class ExtraTerm(ABC):
    """One term of ``[model.extra]``: compound terms over :attr:`particles`.

    Attributes
    ----------
    name : str
        The sub-table's name, also the energy term's name.
    particles : (M, k) int array
        Particle indices (into the ``(2N, 2)`` positions) of each compound term.
    """

    name: str

    def __init__(self, model: ModelParameters):
        self.model = model
        self.particles = self.make_particles()

    @abstractmethod
    def make_particles(self) -> np.ndarray:
        """The ``(M, k)`` particle tuples."""

    @abstractmethod
    def openmm_force(self):
        """The OpenMM force of this term (one compound bond per row of :attr:`particles`)."""

    @abstractmethod
    def local_energy_and_gradient(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Energies ``(M,)`` and gradients ``(M, k, 2)`` of the compound terms at ``p`` ``(M, k, 2)``."""

    @abstractmethod
    def hessian_blocks(self, p: np.ndarray) -> np.ndarray:
        """Hessians ``(M, 2k, 2k)`` (rows ``(x_0, y_0, x_1, y_1, ...)``) of the compound terms."""

    @property
    def reach(self) -> int:
        """Largest index distance around a chain between two coupled particles."""
        cells = self.particles % self.model.N
        spread = np.abs(cells[:, :, None] - cells[:, None, :])
        return int(np.max(np.minimum(spread, self.model.N - spread)))

    def energy_and_gradient(self, positions: np.ndarray) -> tuple[float, np.ndarray]:
        """Total energy and gradient ``(2N, 2)`` of the term."""
        energies, local = self.local_energy_and_gradient(positions[self.particles])
        gradient = np.empty_like(positions)
        flat = self.particles.ravel()
        for axis in (0, 1):
            gradient[:, axis] = np.bincount(flat, weights=local[..., axis].ravel(),
                                            minlength=len(positions))
        return float(np.sum(energies)), gradient


class QuarticRungs(ExtraTerm):
    """``V4 (|r_{1,i} - r_{2,i}| - a3)^4`` on each rung (module docstring)."""

    name = "quartic_rungs"

    def __init__(self, model: ModelParameters, parameters: QuarticRungParameters):
        self.V4 = parameters.V4
        super().__init__(model)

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


class ExcludedVolume(ExtraTerm):
    """WCA repulsion between a particle of one chain and nearby segments of the other."""

    name = "excluded_volume"

    def __init__(self, model: ModelParameters, parameters: ExcludedVolumeParameters):
        self.epsilon, self.sigma, self.window = parameters.epsilon, parameters.sigma, parameters.window
        self.cutoff = WCA_CUTOFF * self.sigma
        super().__init__(model)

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
        q, a, b = p[:, 0], p[:, 1], p[:, 2]
        u = b - a
        t = np.clip(np.einsum("ij,ij->i", q - a, u) / np.einsum("ij,ij->i", u, u), 0.0, 1.0)
        d = q - a - t[:, None] * u
        r = np.linalg.norm(d, axis=1)
        inside = r < self.cutoff
        x6 = np.where(inside, (self.sigma / np.where(inside, r, 1.0)) ** 6, 0.0)
        energy = np.where(inside, 4.0 * self.epsilon * (x6 * x6 - x6) + self.epsilon, 0.0)
        # dE/dr = -24 eps (2 x^12 - x^6) / r; the nearest point is a minimum over t, so
        # (envelope) dr/dq = d/r, dr/da = -(1 - t) d/r, dr/db = -t d/r
        de_dr = np.where(inside, -24.0 * self.epsilon * (2.0 * x6 * x6 - x6) / np.where(inside, r, 1.0), 0.0)
        g = (de_dr / np.where(inside, r, 1.0))[:, None] * d
        return energy, np.stack((g, -(1.0 - t)[:, None] * g, -t[:, None] * g), axis=1)

    def hessian_blocks(self, p):
        m, k = p.shape[0], p.shape[1]
        h = HESSIAN_STEP * self.sigma
        blocks = np.zeros((m, 2 * k, 2 * k))
        near = self.local_energy_and_gradient(p)[0] > 0  # only terms within the cut-off
        if not np.any(near):
            return blocks
        pn = p[near]
        columns = np.empty((len(pn), 2 * k, 2 * k))
        for column in range(2 * k):
            step = np.zeros((k, 2))
            step.flat[column] = h
            plus = self.local_energy_and_gradient(pn + step)[1].reshape(len(pn), 2 * k)
            minus = self.local_energy_and_gradient(pn - step)[1].reshape(len(pn), 2 * k)
            columns[:, :, column] = (plus - minus) / (2.0 * h)
        blocks[near] = 0.5 * (columns + np.swapaxes(columns, 1, 2))
        return blocks


#: Sub-table of ``[model.extra]`` -> the term class.
TERM_CLASSES = {"excluded_volume": ExcludedVolume, "quartic_rungs": QuarticRungs}


def extra_terms(model: ModelParameters) -> list[ExtraTerm]:
    """The terms ``model.extra`` switches on, in :data:`TERM_CLASSES` order."""
    return [cls(model, getattr(model.extra, name)) for name, cls in TERM_CLASSES.items()
            if getattr(model.extra, name) is not None]
