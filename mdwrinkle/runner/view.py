"""What a reporter sees of a run: the :class:`RunView` protocol.

As OpenMM's ``app`` reporters see a ``Simulation`` only through the two calls
``describeNextReport(simulation)`` and ``report(simulation, state)``, the
reporters of a run (:mod:`mdwrinkle.runner.reporters`, and the OpenMM-shaped
ones of :mod:`mdwrinkle.runner.openmm_reporters`) see it only through a
:class:`RunView`: the step, the state of the rings (strain, a2, positions,
its energy by term of Eq. (sim), both chains' spectra), the parameters, the
folder and the events so far.  They neither drive the run nor call back into
it: the run loop (:mod:`mdwrinkle.runner.shrink_run`) decides when each
reporter reports and when a checkpoint is written, and the reporters
modules import nothing of it.

A view is live: each member reads the run as it is when it is read.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Protocol, runtime_checkable

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from mdwrinkle.config.schema import SystemParameters
    from mdwrinkle.detect.spectra import StateSpectra
    from mdwrinkle.model.engine import Engine

__all__ = ["RunView"]


@runtime_checkable
class RunView(Protocol):
    """A run as its reporters see it (read only).

    Attributes
    ----------
    step : int
        Steps done, k: the state is at strain ``k * protocol.delta``.
    currentStep : int
        :attr:`step`, under OpenMM's name (``Simulation.currentStep``), for
        reporters written for OpenMM.
    strain : float
        Strain ``s = 1 - a2/a2_0`` of the state now held.
    a2 : float
        Rest length of the inner springs (V2 of Eq. (sim)) of that state.
    time : float
        finite_rate: time since zero strain (s / rate); nan for the other
        protocols.
    positions : ndarray, shape (2N, 2)
        The state: outer chain first, the paper's dimensionless units.  It is
        replaced at each step, never changed in place; do not change it.
    system : SystemParameters
        The run's parameters (``model``, ``protocol``, ``noise``, ``events``).
    folder : Path
        The run folder (its files: :mod:`mdwrinkle.runner.folder`).
    events : Mapping
        The events fired so far, ``{name: record}``; each record has at least
        ``strain``, ``step``, ``a2`` and its uncertainty from the looks,
        ``look_bracket`` and ``look_resolution``; a pattern event its ``mode``,
        the first generation its band's ``band_centroid`` and ``band_width``
        (:class:`mdwrinkle.detect.events.EventDetector`).
    engine : Engine
        The run's one engine of Eq. (sim) (:mod:`mdwrinkle.model.engine`), for a
        reporter that evaluates energies of states it kept; it must leave the
        engine at the rest length it found (``engine.set_a2``).
    """

    @property
    def step(self) -> int: ...

    @property
    def currentStep(self) -> int: ...  # noqa: N802 - OpenMM's name

    @property
    def strain(self) -> float: ...

    @property
    def a2(self) -> float: ...

    @property
    def time(self) -> float: ...

    @property
    def positions(self) -> "np.ndarray": ...

    @property
    def system(self) -> "SystemParameters": ...

    @property
    def folder(self) -> Path: ...

    @property
    def events(self) -> Mapping[str, Mapping[str, Any]]: ...

    @property
    def engine(self) -> "Engine": ...

    def energy_terms(self) -> dict[str, float]:
        """Energy by term of Eq. (sim) at :attr:`positions` and :attr:`a2` (bending,
        outer_springs, inner_springs, rungs and any ``[model.extra]`` term)."""
        ...

    def state_spectra(self) -> "StateSpectra":
        """Both chains' spectra of :attr:`positions`, computed once per state for all
        the reporters (:class:`mdwrinkle.detect.spectra.StateSpectra`)."""
        ...
