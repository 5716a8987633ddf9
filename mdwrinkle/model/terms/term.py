"""The contract of a ``[model.extra]`` term: the base class :class:`Term`.

A term is a sum of small *compound terms* over fixed tuples of particles (an
OpenMM compound bond), added to the energy F of Eq. (sim).  Every part of the
package that needs the energy asks the term for its own face of it:

:meth:`Term.make_particles`
    the ``(M, k)`` particle tuples (all of them);
:meth:`Term.openmm_force`
    the OpenMM force (:mod:`mdwrinkle.model.openmm_system`, its own force group);
:meth:`Term.local_energy_and_gradient`
    energies and gradients of the compound terms (:mod:`mdwrinkle.model.reference`,
    the independent computation the parity tests hold the OpenMM force to);
:meth:`Term.hessian_blocks`
    their ``(2k, 2k)`` Hessians (:class:`mdwrinkle.model.hessian.RingHessian`: the
    Newton minimizer and the implicit integrators);
:meth:`Term.line_energy`
    ``alpha -> E(x + alpha xi)`` (:class:`mdwrinkle.model.line_energy.RingLine`:
    paper_cg's line minimizations);
:meth:`Term.circle_response`
    its force and Hessian row on the circle (:mod:`mdwrinkle.theory.stability`:
    the circular equilibrium and the mode Hessians);
:meth:`Term.largest_safe_step`
    the largest per-particle displacement of one discrete step that keeps its
    guarantee (:mod:`mdwrinkle.protocols.quasistatic.safe_step`: the quasi-static
    minimizers' steps and guesses);
:meth:`Term.acts_at`
    whether it may be nonzero at a state (False only where it is exactly zero:
    the OpenMM engine then leaves its force group out, the banded Hessians their
    zero outer diagonals, and the implicit flow keeps its lagged Hessian).

To subclass
-----------
Set :attr:`Term.name` (the sub-table ``[model.extra.NAME]``) and
:attr:`Term.parameters_class` (a frozen dataclass of checked fields from
:mod:`mdwrinkle.config.fields`, ``section = "model.extra.NAME"``, in a module
without NumPy), and implement the three abstract methods
:meth:`~Term.make_particles`, :meth:`~Term.openmm_force` and
:meth:`~Term.local_energy_and_gradient`.  The others have defaults built on
those: :meth:`~Term.hessian_blocks` by central differences of the analytic
gradient, :meth:`~Term.circle_response` from the gradient and the Hessian
blocks on the circle; override them with closed forms where they exist.
:meth:`~Term.line_energy` has no default (``None``: paper_cg then refuses
``line_energy = "closed_form"`` naming the term); :meth:`~Term.energy_along`
gives the term's own NumPy energy on the line, for a term without a closed
form.  Then register the class (:func:`mdwrinkle.model.terms.registry.register`,
or one line in :data:`mdwrinkle.model.terms.registry.TERMS`).

A term must be invariant under rotations and translations of the plane (the
linear stability projects out the rigid motions as zero modes), the same on
every cell (the circle's Hessian is block-circulant) and symmetric under the
mirror through a rung (the circle stays an equilibrium with radial rungs and
the mode Hessians real, :func:`mdwrinkle.theory.stability.real_mode_hessians`;
:func:`~mdwrinkle.theory.stability.circular_equilibrium` refuses a term that
pushes the circle tangentially).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Callable, ClassVar

import numpy as np

__all__ = ["HESSIAN_STEP", "Term", "circle_positions"]

#: Central-difference step of the default :meth:`Term.hessian_blocks`, relative to
#: :attr:`Term.length_scale`.
HESSIAN_STEP = 1e-5


def circle_positions(n: int, r1: float, r2: float) -> np.ndarray:
    """Two concentric regular n-gons, outer radius ``r1`` then inner ``r2``, cell 0 on the x axis."""
    phi = 2.0 * np.pi * np.arange(n) / n
    unit = np.column_stack((np.cos(phi), np.sin(phi)))
    return np.vstack((r1 * unit, r2 * unit))


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


class Term(ABC):
    """One term of ``[model.extra]``: compound terms over :attr:`particles` (module docstring).

    Parameters
    ----------
    model : mdwrinkle.config.schema.ModelParameters
        The model the term is added to (its ``N`` and lengths).
    parameters : dataclass instance
        The term's sub-table, an instance of :attr:`parameters_class`.

    Attributes
    ----------
    name : str
        The sub-table's name, also the energy term's name (class attribute).
    parameters_class : type
        The dataclass of ``[model.extra.NAME]`` (class attribute).
    model, parameters
        As given.
    particles : (M, k) int array
        Particle indices (into the ``(2N, 2)`` positions: outer chain
        ``0 .. N-1``, inner ``N .. 2N-1``) of each compound term.
    """

    name: ClassVar[str]
    parameters_class: ClassVar[type]

    def __init__(self, model, parameters):
        self.model = model
        self.parameters = parameters
        self.particles = np.asarray(self.make_particles(), dtype=np.int64)

    # ------------------------------------------------------------ to implement
    @abstractmethod
    def make_particles(self) -> np.ndarray:
        """The ``(M, k)`` particle tuples, one row per compound term."""

    @abstractmethod
    def openmm_force(self):
        """The OpenMM force of this term: one (compound) bond per row of :attr:`particles`,
        the same energy as :meth:`local_energy_and_gradient` (the parity tests hold them to it)."""

    @abstractmethod
    def local_energy_and_gradient(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Energies ``(M,)`` and gradients ``(M, k, 2)`` of the compound terms at ``p`` ``(M, k, 2)``."""

    # ------------------------------------------------------------ with defaults
    @property
    def length_scale(self) -> float:
        """The term's length (the step of the default :meth:`hessian_blocks` is
        :data:`HESSIAN_STEP` times it); ``model.a3`` unless overridden."""
        return self.model.a3

    def hessian_blocks(self, p: np.ndarray) -> np.ndarray:
        """Hessians ``(M, 2k, 2k)`` of the compound terms at ``p`` ``(M, k, 2)``, rows
        ``(x_0, y_0, x_1, y_1, ...)``.

        Default: central differences of the analytic gradient, step
        ``HESSIAN_STEP * length_scale``, symmetrized, only on the compound
        terms whose energy or gradient is not zero (``4k`` vectorized gradient
        evaluations) on the compound terms of :meth:`active_rows`; exact enough
        for a Newton or implicit Jacobian.
        """
        m, k = p.shape[0], p.shape[1]
        blocks = np.zeros((m, 2 * k, 2 * k))
        live = self.active_rows(p)
        if not np.any(live):
            return blocks
        pn, h = p[live], HESSIAN_STEP * self.length_scale
        columns = np.empty((len(pn), 2 * k, 2 * k))
        for column in range(2 * k):
            step = np.zeros((k, 2))
            step.flat[column] = h
            plus = self.local_energy_and_gradient(pn + step)[1].reshape(len(pn), 2 * k)
            minus = self.local_energy_and_gradient(pn - step)[1].reshape(len(pn), 2 * k)
            columns[:, :, column] = (plus - minus) / (2.0 * h)
        blocks[live] = 0.5 * (columns + np.swapaxes(columns, 1, 2))
        return blocks

    def active_rows(self, p: np.ndarray) -> np.ndarray:
        """Mask ``(M,)`` of the compound terms at ``p`` ``(M, k, 2)`` whose Hessian may be
        nonzero (the others are left zero by the default :meth:`hessian_blocks`); all here."""
        return np.ones(p.shape[0], dtype=bool)

    def acts_at(self, positions: np.ndarray) -> bool:
        """Whether the term may be nonzero at ``positions`` ``(2N, 2)``.

        False only where its energy, forces and Hessian are all exactly zero, so that
        an engine may leave it out there (the OpenMM engine's force groups,
        :meth:`mdwrinkle.model.hessian.RingHessian.banded` with ``trim``).  Default:
        any of :meth:`active_rows`.
        """
        return bool(np.any(self.active_rows(positions[self.particles])))

    def largest_safe_step(self, positions: np.ndarray) -> float:
        """The largest displacement of any one particle in a discrete step from ``positions``
        ``(2N, 2)`` (a minimizer's step, a starting guess) that keeps what the term ensures
        only under a continuous motion (the excluded volume: no particle passes through a
        segment of the other chain, whose repulsion a jump could step over); the quasi-static
        minimizers cap their steps by it (mdwrinkle.protocols.quasistatic.safe_step).
        ``math.inf`` here: no limit."""
        return math.inf

    def line_energy(self, p: np.ndarray, xi: np.ndarray) -> Callable[[float], float] | None:
        """``alpha -> E(p + alpha xi)``, the term's energy along a line of paper_cg's
        line minimizations (``p``, ``xi``: ``(2N, 2)``), set up once per line.

        Returns None here: a term that provides no line energy, for which
        paper_cg refuses ``protocol.line_energy = "closed_form"`` (naming the
        term).  Override it with a closed form in alpha, or with
        :meth:`energy_along`.
        """
        return None

    @classmethod
    def provides_line_energy(cls) -> bool:
        """Whether the class overrides :meth:`line_energy`."""
        return cls.line_energy is not Term.line_energy

    def energy_along(self, p: np.ndarray, xi: np.ndarray,
                     reach: Callable[[float], np.ndarray] | None = None) -> Callable[[float], float]:
        """The term's own NumPy energy at ``p + alpha xi``, as a line energy.

        Parameters
        ----------
        reach : callable, optional
            ``alpha -> bool mask (M,)`` of the compound terms that may be
            nonzero at ``alpha`` (a sound bound: the others are zero there);
            only those are evaluated.  Default: all.
        """
        pp, xx = p[self.particles], xi[self.particles]

        def f1dim(alpha: float) -> float:
            if reach is None:
                return float(np.sum(self.local_energy_and_gradient(pp + alpha * xx)[0]))
            rows = reach(alpha)
            if not np.any(rows):
                return 0.0
            return float(np.sum(self.local_energy_and_gradient(pp[rows] + alpha * xx[rows])[0]))

        return f1dim

    def circle_response(self, r1: float, r2: float) -> tuple[np.ndarray, dict[int, np.ndarray]]:
        """What the term adds to the linear stability of the circle of radii ``(r1, r2)``.

        Two concentric regular N-gons (:func:`circle_positions`), cell 0 on
        the x axis; local frames (radial, tangential) per cell, degrees of
        freedom ``(outer radial, outer tangential, inner radial, inner
        tangential)`` as :data:`mdwrinkle.theory.stability.DOF_LABELS`.

        Returns
        -------
        gradient : (4,) array
            ``dE/du_0``: the term's force on cell 0, negated (its radial
            entries move the circular equilibrium).
        blocks : dict int -> (4, 4) array
            ``H_{0,m} = d2E / du_0 du_m`` for the signed cell offsets ``m``
            the term couples (``|m| <= reach``), to be added to the blocks of
            Eq. (sim) before the Fourier sum of the mode Hessians.

        Default: from :meth:`local_energy_and_gradient` and
        :meth:`hessian_blocks` of the compound terms that touch cell 0.
        """
        n = self.model.N
        anchored = np.any((self.particles == 0) | (self.particles == n), axis=1)
        rows = self.particles[anchored]
        p = circle_positions(n, r1, r2)[rows]
        _, gradients = self.local_energy_and_gradient(p)
        hessians = self.hessian_blocks(p)
        gradient = np.zeros(4)
        blocks: dict[int, np.ndarray] = {}
        k = rows.shape[1]
        # only the compound terms that act here (a repulsion out of range adds nothing)
        acting = np.flatnonzero(np.any(gradients != 0.0, axis=(1, 2)) | np.any(hessians != 0.0, axis=(1, 2)))
        for r in acting:
            for vp in range(k):
                if rows[r, vp] % n != 0:
                    continue
                a = rows[r, vp] // n
                gradient[2 * a:2 * a + 2] += gradients[r, vp]  # the frame of cell 0 is the identity
                for vq in range(k):
                    cell, b = rows[r, vq] % n, rows[r, vq] // n
                    m = cell if cell <= n // 2 else cell - n
                    block = blocks.setdefault(m, np.zeros((4, 4)))
                    block[2 * a:2 * a + 2, 2 * b:2 * b + 2] += (
                        hessians[r, 2 * vp:2 * vp + 2, 2 * vq:2 * vq + 2] @ _rotation(2 * math.pi * m / n))
        return gradient, blocks

    # ------------------------------------------------------------ derived
    @property
    def reach(self) -> int:
        """Largest index distance around a chain between two coupled particles."""
        cells = self.particles % self.model.N
        spread = np.abs(cells[:, :, None] - cells[:, None, :])
        return int(np.max(np.minimum(spread, self.model.N - spread)))

    def energy_and_gradient(self, positions: np.ndarray) -> tuple[float, np.ndarray]:
        """Total energy and gradient ``(2N, 2)`` of the term at ``positions`` ``(2N, 2)``."""
        energies, local = self.local_energy_and_gradient(positions[self.particles])
        gradient = np.empty_like(positions)
        flat = self.particles.ravel()
        for axis in (0, 1):
            gradient[:, axis] = np.bincount(flat, weights=local[..., axis].ravel(),
                                            minlength=len(positions))
        return float(np.sum(energies)), gradient

    def energy(self, positions: np.ndarray) -> float:
        """Total energy of the term at ``positions`` ``(2N, 2)``."""
        return float(np.sum(self.local_energy_and_gradient(positions[self.particles])[0]))
