"""What every protocol offers the run loop (``mdwrinkle.runner.shrink_run``).

A *stepper* owns the state of the rings: their positions and the inner rest
length a2 (or the strain ``s = 1 - a2/a2_0``).  The run owns the schedule:
it asks the stepper to :meth:`Stepper.advance` to the next strain of its
grid (``k * protocol.delta``), then reads :attr:`Stepper.positions` for the
event detector and the reporters.  Nothing else holds a copy of a2.

A new protocol's stepper is a subclass in its protocol's package, named by its
:class:`~mdwrinkle.protocols.protocol.Protocol` (see ``docs/architecture.md``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mdwrinkle.model.engine import Engine, make_engine
from mdwrinkle.config.schema import SystemParameters


@dataclass(frozen=True)
class StepReport:
    """What one :meth:`Stepper.advance` reached.

    Attributes
    ----------
    strain : float
        Strain of the state now held.
    rms_force, max_force : float
        Residual force of that state (RMS per particle, largest); for
        dynamics, the force at the end of the interval (not a residual:
        the rings are not meant to be relaxed), interpolated like the
        positions where the interval ends between two time steps.
    work : int
        Cost of the step in the protocol's own unit (:attr:`Stepper.work_unit`):
        minimizer calls, time steps, CG iterations.
    """

    strain: float
    rms_force: float
    max_force: float
    work: int


def residuals(forces: np.ndarray) -> tuple[float, float]:
    """``(RMS force per particle, max |F_i|)``, the two convergence measures."""
    squared = np.einsum("ij,ij->i", forces, forces)
    return float(np.sqrt(squared.mean())), float(np.sqrt(squared.max()))


class Stepper(ABC):
    """A protocol: how the rings follow the shrink from one strain to the next.

    Parameters
    ----------
    system : SystemParameters
    start : (2N, 2) array
        Positions at zero strain (the stress-free circle plus the initial noise).
    engine : mdwrinkle.model.engine.Engine, optional
        Where every energy and force of the protocol comes from; by default
        :func:`mdwrinkle.model.engine.make_engine` of the system (``protocol.engine``).
    """

    #: ``protocol.kind`` of this stepper.
    kind: ClassVar[str]
    #: Unit of :attr:`StepReport.work`.
    work_unit: ClassVar[str]
    #: Whether the run's symmetry-breaking kicks (``noise.symmetry_breaking``)
    #: apply; dynamics with a temperature needs none.
    takes_kicks: ClassVar[bool] = True
    #: What ``noise.symmetry_breaking = "auto"`` means for this protocol.
    default_symmetry_breaking: ClassVar[str] = "kick"

    def __init__(self, system: SystemParameters, start: np.ndarray, engine: Engine | None = None):
        self.system = system
        self.model = system.model
        #: The run's one engine (:mod:`mdwrinkle.model.engine`).
        self.engine = make_engine(system) if engine is None else engine

    # ------------------------------------------------------------ the state
    @property
    @abstractmethod
    def positions(self) -> np.ndarray:
        """The ``(2N, 2)`` positions now held (do not modify; replaced, never changed in place)."""

    @property
    @abstractmethod
    def strain(self) -> float:
        """Strain ``s = 1 - a2/a2_0`` of :attr:`positions`."""

    @property
    def a2(self) -> float:
        """Inner rest length, ``a2_0 (1 - s)``."""
        return self.model.a2_at(self.strain)

    def energy_terms(self) -> dict[str, float]:
        """Energy by term of Eq. (sim) at :attr:`positions` and :attr:`a2`, from the engine."""
        return self.engine.energy_terms(self.positions, self.a2)

    # ------------------------------------------------------------ moving on
    def settle(self) -> None:
        """Prepare the start at zero strain (e.g. relax the initial noise); default: nothing."""

    @abstractmethod
    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        """Bring the rings to ``strain`` (the next point of the run's grid).

        Raises
        ------
        mdwrinkle.errors.RunFailure
            On a NaN or a failed relaxation; :attr:`positions` then still
            holds the last good state, :meth:`failed_positions` where it failed.
        """

    def place(self, positions: np.ndarray, strain: float, previous: np.ndarray | None = None) -> None:
        """Hold ``positions`` at ``strain`` (a state prepared elsewhere: what-if studies,
        benchmarks); ``previous`` is the state one step before, where the protocol
        extrapolates from it."""
        raise NotImplementedError(f"protocol {self.kind!r} cannot be placed at a state")

    def failed_positions(self) -> np.ndarray:
        """Where the last failed :meth:`advance` stopped (default: :attr:`positions`)."""
        return self.positions

    def recover(self) -> None:
        """After a failed :meth:`advance` the run ends there: bring whatever engine
        the stepper drives back to :attr:`positions` (default: nothing to do)."""

    def growing_mode(self, before: np.ndarray) -> Any:
        """The mode that went unstable in the last step, if the protocol can tell
        more than the relaxed state shows (a :class:`~mdwrinkle.protocols.quasistatic.softmode.SoftMode`),
        else None.  ``before`` is the state before that step."""
        return None

    # ------------------------------------------------------------ checkpoints
    @abstractmethod
    def state(self) -> dict[str, np.ndarray]:
        """Everything needed to continue bit for bit (arrays only: it goes into an .npz)."""

    @abstractmethod
    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a :meth:`state`."""

    def describe(self) -> dict[str, Any]:
        """The choices this stepper made (tolerances, time step, ...) and its engine, for the summary."""
        return {"kind": self.kind, "work_unit": self.work_unit, **self.engine.describe()}
