"""The OpenMM system of Eq. (sim) and a thin wrapper to drive it.

The outer springs and the rungs are ``HarmonicBondForce`` terms; OpenMM writes
``k/2 (r - r0)^2``, so the paper's ``V (r - a)^2`` becomes ``k = 2 V``.  The
inner springs are a ``CustomBondForce`` ``V2 (r - a2)^2`` whose rest length is
the global context parameter :data:`A2_PARAMETER`: the context is the one
owner of a2, a shrink is one ``setParameter`` call, and an integrator can
shrink a2 itself (``mdwrinkle.protocols.finite_rate.explicit_stepper``).  The normal-alignment bending
term is a ``CustomCompoundBondForce`` (4 particles for ``bending="neighbor"``,
3 for ``"bond"``) written as ``J (1 - t_i . t_{i+1})``: the constant ``J`` per
term keeps the group's energy near zero for precision and is subtracted again
(:attr:`OpenMMRings.bending_offset`) so that reported energies follow the
paper's convention ``-J n_{i+1} . n_i``.

The terms of ``[model.extra]`` (:mod:`mdwrinkle.model.terms`) are added as
their own forces.  Each term has its own force group, :func:`force_group`,
looked up by the term's name (never by position).  Units: OpenMM's nm and kJ/mol carry the
paper's dimensionless lengths and energies one to one; masses are 1 (they do
not enter an energy minimization).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import openmm
from openmm import unit

from mdwrinkle.errors import ParameterError
from mdwrinkle.util import stop_flag
from mdwrinkle.model.terms.registry import term_names, terms_of
from mdwrinkle.model.geometry import to_xyz
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.model.reference import TERMS

#: OpenMM's units, which carry the paper's dimensionless ones 1 to 1 (made once: a
#: unit built at each query costs more than the force evaluation of a spring term).
LENGTH_UNIT = unit.nanometer
ENERGY_UNIT = unit.kilojoule_per_mole
FORCE_UNIT = unit.kilojoule_per_mole / unit.nanometer

#: Force group of each term of Eq. (sim), then of each packaged term of ``[model.extra]``
#: (:func:`force_group` gives one to a term registered later).
FORCE_GROUPS = {term: group for group, term in enumerate((*TERMS, *term_names()))}


def force_group(term: str) -> int:
    """The force group of ``term``: :data:`FORCE_GROUPS`, or for a term registered after
    this module was imported its place in the registry after the terms of Eq. (sim)."""
    if term in FORCE_GROUPS:
        return FORCE_GROUPS[term]
    return len(TERMS) + term_names().index(term)

#: Name of the context parameter that holds the inner rest length a2.
A2_PARAMETER = "a2"

#: For each bending definition: particle offsets (relative to i) of one term
#: and, as 1-based indices into them, the two chords whose unit vectors are
#: t_i and t_{i+1} (see mdwrinkle.model.reference.CHORD_OFFSETS).
BENDING_TERMS = {
    "neighbor": {"offsets": (-1, 0, 1, 2), "chords": ((1, 3), (2, 4))},
    "bond": {"offsets": (0, 1, 2), "chords": ((1, 2), (2, 3))},
}


def bending_expression(bending: str) -> str:
    """Energy expression of one bending term, ``J (1 - t_i . t_{i+1})`` (Eq. sim)."""
    (a, b), (c, d) = BENDING_TERMS[bending]["chords"]
    return (
        "J*(1 - (ux*vx + uy*vy)/sqrt((ux*ux + uy*uy)*(vx*vx + vy*vy)));"
        f"ux = x{b} - x{a}; uy = y{b} - y{a}; vx = x{d} - x{c}; vy = y{d} - y{c}"
    )


def available_platforms() -> list[str]:
    """Names of the OpenMM platforms installed here."""
    return [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]


def get_platform(name: str) -> openmm.Platform:
    """The OpenMM platform called ``name``; a clear error lists the ones that exist."""
    names = available_platforms()
    if name not in names:
        raise ParameterError(f"protocol.platform: no OpenMM platform {name!r}; available: {', '.join(names)}")
    return openmm.Platform.getPlatformByName(name)


@dataclass(frozen=True)
class BuiltForces:
    """An ``openmm.System`` for Eq. (sim) with its forces by term name."""

    system: openmm.System
    forces: dict[str, openmm.Force]
    model: ModelParameters


def build_system(model: ModelParameters, a2: float | None = None) -> BuiltForces:
    """Build the OpenMM system of Eq. (sim).

    Parameters
    ----------
    model : ModelParameters
    a2 : float, optional
        Rest length of the inner springs; defaults to ``model.a2_0``.

    Notes
    -----
    Particles ``0..N-1`` are the outer chain, ``N..2N-1`` the inner chain.
    """
    n = model.N
    a2 = model.a2_0 if a2 is None else a2
    system = openmm.System()
    for _ in range(2 * n):
        system.addParticle(1.0)

    def chain_springs(first: int, rest: float, v: float) -> openmm.HarmonicBondForce:
        force = openmm.HarmonicBondForce()
        for i in range(n):
            force.addBond(first + i, first + (i + 1) % n, rest, 2.0 * v)
        return force

    inner = openmm.CustomBondForce(f"{model.V2!r}*(r - {A2_PARAMETER})^2")
    inner.addGlobalParameter(A2_PARAMETER, a2)
    for i in range(n):
        inner.addBond(n + i, n + (i + 1) % n, [])
    rungs = openmm.HarmonicBondForce()
    for i in range(n):
        rungs.addBond(i, n + i, model.a3, 2.0 * model.V3)

    spec = BENDING_TERMS[model.bending]
    bending = openmm.CustomCompoundBondForce(len(spec["offsets"]), bending_expression(model.bending))
    bending.addGlobalParameter("J", model.J)
    for i in range(n):
        bending.addBond([(i + k) % n for k in spec["offsets"]], [])

    forces = {"bending": bending, "outer_springs": chain_springs(0, model.a1, model.V1),
              "inner_springs": inner, "rungs": rungs}
    for term in terms_of(model):
        forces[term.name] = term.openmm_force()
    for term in sorted(forces, key=force_group):
        forces[term].setForceGroup(force_group(term))
        system.addForce(forces[term])
    return BuiltForces(system=system, forces=forces, model=model)


class StopOnSignal(openmm.MinimizationReporter):
    """Ends OpenMM's L-BFGS after the iteration in which a signal raised the stop flag
    (:mod:`mdwrinkle.util.stop_flag`); one look at a flag per iteration."""

    def report(self, iteration, x, grad, args):  # noqa: D102 - OpenMM's interface
        return stop_flag.requested()


_STOP_ON_SIGNAL = StopOnSignal()


class OpenMMRings:
    """An OpenMM ``Context`` on the rings, in the plane, in the paper's units.

    Positions go in and come out as ``(2N, 2)`` arrays (outer chain first).

    Parameters
    ----------
    model : ModelParameters
    positions : (2N, 2) array
    a2 : float, optional
        Initial inner rest length (default ``model.a2_0``).
    platform : str
        OpenMM platform name ("CPU" by default; "Reference", "CUDA", ...).
    integrator : openmm.Integrator, optional
        The integrator of the context (e.g. the overdamped one of
        :mod:`mdwrinkle.protocols.finite_rate.explicit_stepper`); by default one that is never
        stepped (minimization only).
    """

    def __init__(self, model: ModelParameters, positions: np.ndarray, a2: float | None = None,
                 platform: str = "CPU", integrator: openmm.Integrator | None = None):
        self.model = model
        self.built = build_system(model, a2)
        self.platform_name = platform
        self._integrator = (openmm.VerletIntegrator(1e-3) if integrator is None  # never stepped
                            else integrator)
        self.context = openmm.Context(self.built.system, self._integrator, get_platform(platform))
        self._xyz = to_xyz(np.asarray(positions, dtype=float))  # z stays 0; OpenMM copies it
        self.set_positions(positions)

    @property
    def integrator(self) -> openmm.Integrator:
        """The context's integrator (a never-stepped Verlet one unless given)."""
        return self._integrator

    @property
    def a2(self) -> float:
        """Inner rest length, read from the context (its one owner)."""
        return self.context.getParameter(A2_PARAMETER)

    @property
    def bending_offset(self) -> float:
        """The constant ``N J`` added inside OpenMM to the bending term."""
        return self.model.N * self.model.J

    # ------------------------------------------------------------------ state in
    def set_positions(self, positions: np.ndarray) -> None:
        """Set the ``(2N, 2)`` positions (z = 0)."""
        self._xyz[:, :2] = positions
        self.context.setPositions(self._xyz)

    def set_a2(self, a2: float) -> None:
        """Change the rest length of every inner spring in the context (one parameter)."""
        if not a2 > 0:
            raise ParameterError(f"a2: got {a2!r}; accepted: a2 > 0")
        self.context.setParameter(A2_PARAMETER, float(a2))

    # ------------------------------------------------------------------ state out
    def _state(self, **what) -> openmm.State:
        return self.context.getState(**what)

    def positions(self) -> np.ndarray:
        """Current ``(2N, 2)`` positions, double precision."""
        xyz = self._state(getPositions=True).getPositions(asNumpy=True).value_in_unit(LENGTH_UNIT)
        return np.asarray(xyz)[:, :2].copy()

    def forces(self, groups: int = -1) -> np.ndarray:
        """Current ``(2N, 2)`` forces (of the force groups ``groups``, a bit mask: all by default)."""
        f = self._state(getForces=True, groups=groups).getForces(asNumpy=True)
        return np.asarray(f.value_in_unit(FORCE_UNIT))[:, :2].copy()

    def positions_and_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`positions` and :meth:`forces` from one ``getState`` (one force evaluation)."""
        state = self._state(getPositions=True, getForces=True)
        xyz = state.getPositions(asNumpy=True).value_in_unit(LENGTH_UNIT)
        f = state.getForces(asNumpy=True).value_in_unit(FORCE_UNIT)
        return np.asarray(xyz)[:, :2].copy(), np.asarray(f)[:, :2].copy()

    def energy_and_forces(self, groups: int = -1) -> tuple[float, np.ndarray]:
        """Total energy (paper's convention) and ``(2N, 2)`` forces from one ``getState``
        (one force evaluation; of the force groups ``groups``: all by default)."""
        state = self._state(getEnergy=True, getForces=True, groups=groups)
        energy = state.getPotentialEnergy().value_in_unit(ENERGY_UNIT)
        f = state.getForces(asNumpy=True).value_in_unit(FORCE_UNIT)
        return energy - self.bending_offset, np.asarray(f)[:, :2].copy()

    def energy_terms(self) -> dict[str, float]:
        """Energy by term of Eq. (sim), in the paper's convention (see module docstring)."""
        terms = {}
        for term, force in self.built.forces.items():
            state = self._state(getEnergy=True, groups=1 << force.getForceGroup())
            terms[term] = state.getPotentialEnergy().value_in_unit(ENERGY_UNIT)
        terms["bending"] -= self.bending_offset
        return terms

    def energy(self, groups: int = -1) -> float:
        """Total energy of Eq. (sim) (paper's convention; of the force groups ``groups``)."""
        e = self._state(getEnergy=True, groups=groups).getPotentialEnergy().value_in_unit(ENERGY_UNIT)
        return e - self.bending_offset

    # ------------------------------------------------------------------ relaxing
    def minimize(self, tolerance: float, max_iterations: int = 0) -> None:
        """Relax with OpenMM's L-BFGS ``LocalEnergyMinimizer``.

        ``tolerance`` is the RMS force (kJ/mol/nm, i.e. the paper's units) at
        which OpenMM stops; it ignores line-search failure, so check
        :meth:`forces` afterwards.

        A signal stops it between two iterations (:class:`StopOnSignal`); then
        :class:`~mdwrinkle.util.stop_flag.StopRequested` is raised.
        """
        openmm.LocalEnergyMinimizer.minimize(self.context, tolerance, max_iterations, _STOP_ON_SIGNAL)
        stop_flag.check()
