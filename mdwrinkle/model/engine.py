"""The one engine of a run: energies and forces of Eq. (sim), wherever a stepper needs them.

Every protocol (``mdwrinkle.protocols``) asks one :class:`Engine` for the
energy and forces of a state ``(positions, a2)``; which engine it is, is the
system's choice, ``protocol.engine``:

``"openmm"`` (default): :class:`OpenMMEngine`
    One OpenMM ``Context`` per run (:class:`mdwrinkle.model.openmm_system.OpenMMRings`)
    on ``protocol.platform``.  The context is the one owner of a2: its
    parameter :data:`~mdwrinkle.model.openmm_system.A2_PARAMETER` of the inner
    springs, set only when a call asks for another value.  One call of
    :meth:`Engine.energy_and_forces` is one ``getState(getEnergy, getForces)``,
    one force evaluation; of the force groups of the terms of ``[model.extra]``
    only those that act at the state
    (:meth:`~mdwrinkle.model.terms.term.Term.acts_at`: the others are exactly zero
    there, the excluded volume away from contact).
``"reference"``: :class:`ReferenceEngine`
    The NumPy reference of :mod:`mdwrinkle.model.reference`, the independent
    computation that validates the OpenMM one (tests/test_engine.py).

Energies are in the paper's convention (the bending term ``-J n_{i+1} . n_i``,
Eq. sim); positions are ``(2N, 2)`` arrays, outer chain first; forces are
``-dF/dr``, ``(2N, 2)``.
"""

from __future__ import annotations

import contextlib
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from mdwrinkle.model import reference
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.schema import ENGINES, ModelParameters, SystemParameters


class Engine(ABC):
    """Energy and forces of Eq. (sim) at a state ``(positions, a2)``.

    Attributes
    ----------
    model : ModelParameters
    name : str
        ``protocol.engine`` of this engine.
    platform : str
        Where it computes (an OpenMM platform name, or ``"NumPy"``).
    """

    name: str
    platform: str

    def __init__(self, model: ModelParameters):
        self.model = model

    @property
    @abstractmethod
    def a2(self) -> float:
        """The inner rest length of the last state evaluated (or :meth:`set_a2`)."""

    @abstractmethod
    def set_a2(self, a2: float) -> None:
        """Hold ``a2`` (the OpenMM engine: its context's parameter, the one owner)."""

    @abstractmethod
    def energy_and_forces(self, positions: np.ndarray, a2: float) -> tuple[float, np.ndarray]:
        """``(F, -dF/dr)`` from one force evaluation."""

    @abstractmethod
    def forces(self, positions: np.ndarray, a2: float) -> np.ndarray:
        """Forces ``-dF/dr``, ``(2N, 2)``."""

    @abstractmethod
    def energy_terms(self, positions: np.ndarray, a2: float) -> dict[str, float]:
        """Energy by term of Eq. (sim) (``reference.TERMS``), paper's convention."""

    def energy(self, positions: np.ndarray, a2: float) -> float:
        """Total energy F of Eq. (sim), paper's convention."""
        return self.energy_and_forces(positions, a2)[0]

    def describe(self) -> dict[str, Any]:
        """The engine and its platform, for the run's header and summary."""
        return {"engine": self.name, "platform": self.platform}


class ReferenceEngine(Engine):
    """The NumPy reference (:mod:`mdwrinkle.model.reference`) as an engine."""

    name = "reference"
    platform = "NumPy"

    def __init__(self, model: ModelParameters, a2: float | None = None):
        super().__init__(model)
        self._a2 = model.a2_0 if a2 is None else float(a2)

    @property
    def a2(self) -> float:
        return self._a2

    def set_a2(self, a2: float) -> None:
        if not a2 > 0:
            raise ParameterError(f"a2: got {a2!r}; accepted: a2 > 0")
        self._a2 = float(a2)

    def energy_and_forces(self, positions, a2):
        self._a2 = a2
        return reference.energy_and_forces(positions, self.model, a2)

    def forces(self, positions, a2):
        self._a2 = a2
        return reference.forces(positions, self.model, a2)

    def energy_terms(self, positions, a2):
        self._a2 = a2
        return reference.energy_terms(positions, self.model, a2)

    def energy(self, positions, a2):
        self._a2 = a2
        return reference.energy(positions, self.model, a2)


class OpenMMEngine(Engine):
    """One OpenMM context on the rings (:class:`~mdwrinkle.model.openmm_system.OpenMMRings`).

    Parameters
    ----------
    model : ModelParameters
    platform : str
        OpenMM platform name (``protocol.platform``).
    integrator : openmm.Integrator, optional
        The context's integrator (the finite-rate ``CustomIntegrator``); by
        default one that is never stepped.
    positions : (2N, 2) array, optional
        Initial positions of the context (default: the stress-free start).
    a2 : float, optional
        Initial inner rest length (default ``model.a2_0``).

    Attributes
    ----------
    rings : OpenMMRings
        The context, for what only OpenMM does (``LocalEnergyMinimizer``,
        stepping the integrator, checkpoints).

    Notes
    -----
    An energy query of a context whose integrator draws random numbers is
    not free of side effects: ``getState(getEnergy=True)`` evaluates the
    integrator's kinetic energy, and OpenMM's reference ``CustomIntegrator``
    draws a uniform and a Gaussian number per degree of freedom for every
    per-dof evaluation, used or not, shifting the noise stream of the next
    steps (a run would then depend on how often it reports).  With an
    integrator given, each energy query is therefore bracketed by
    ``createCheckpoint``/``loadCheckpoint`` (positions, parameters,
    integrator globals and random-number state), which puts the stream back:
    tests/test_finite_rate.py checks that the dynamics do not depend on the
    reporting interval.  Force-only queries draw nothing and are not bracketed.
    """

    name = "openmm"

    def __init__(self, model: ModelParameters, platform: str = "Reference", integrator=None,
                 positions: np.ndarray | None = None, a2: float | None = None):
        super().__init__(model)
        from mdwrinkle.model.geometry import initial_positions
        from mdwrinkle.model.openmm_system import OpenMMRings

        start = initial_positions(model) if positions is None else positions
        self.rings = OpenMMRings(model, start, a2=a2, platform=platform, integrator=integrator)
        self.platform = platform
        self._steps_an_integrator = integrator is not None
        from mdwrinkle.model.openmm_system import force_group
        from mdwrinkle.model.terms.registry import shared_terms_of

        #: each term of [model.extra] and the bit of its force group
        self._term_groups = [(term, 1 << force_group(term.name)) for term in shared_terms_of(model)]

    def _groups(self, positions: np.ndarray) -> int:
        """The force groups to evaluate at ``positions``: all but those of the terms that do
        not act there (module docstring)."""
        groups = -1
        for term, bit in self._term_groups:
            if not term.acts_at(positions):
                groups &= ~bit
        return groups

    @contextlib.contextmanager
    def _random_stream_kept(self):
        """Leave the integrator's random-number stream as it was (class Notes)."""
        if not self._steps_an_integrator:
            yield
            return
        context = self.rings.context
        checkpoint = context.createCheckpoint()
        try:
            yield
        finally:
            context.loadCheckpoint(checkpoint)

    @property
    def a2(self) -> float:
        return self.rings.a2

    def set_a2(self, a2: float) -> None:
        if a2 != self.rings.a2:
            self.rings.set_a2(a2)

    def load(self, positions: np.ndarray, a2: float) -> None:
        """Put the state into the context (a2 only if it changed: the context owns it)."""
        self.set_a2(a2)
        self.rings.set_positions(positions)

    def energy_and_forces(self, positions, a2):
        with self._random_stream_kept():
            self.load(positions, a2)
            return self.rings.energy_and_forces(self._groups(positions))

    def forces(self, positions, a2):
        self.load(positions, a2)
        return self.rings.forces(self._groups(positions))

    def energy_terms(self, positions, a2):
        with self._random_stream_kept():
            self.load(positions, a2)
            return self.rings.energy_terms()

    def energy(self, positions, a2):
        with self._random_stream_kept():
            self.load(positions, a2)
            return self.rings.energy(self._groups(positions))


#: ``protocol.engine`` -> the class that implements it.
ENGINE_CLASSES = {"openmm": OpenMMEngine, "reference": ReferenceEngine}
assert set(ENGINE_CLASSES) == set(ENGINES)


def make_engine(system: SystemParameters, integrator=None, positions: np.ndarray | None = None,
                a2: float | None = None) -> Engine:
    """The engine ``system.protocol.engine`` names, for ``system.model``.

    Parameters
    ----------
    system : SystemParameters
    integrator : openmm.Integrator, optional
        For ``"openmm"``: the integrator of its context (see :class:`OpenMMEngine`).
    positions, a2 : optional
        For ``"openmm"``: the context's initial state.

    Raises
    ------
    ParameterError
        If an integrator is given to the reference engine (which cannot step one).
    """
    kind = system.protocol.engine
    if kind == "openmm":
        return OpenMMEngine(system.model, system.protocol.platform, integrator=integrator,
                            positions=positions, a2=a2)
    if integrator is not None:
        raise ParameterError("protocol.engine: 'reference' cannot run an OpenMM integrator; "
                             "accepted: 'openmm'")
    return ReferenceEngine(system.model, a2)
