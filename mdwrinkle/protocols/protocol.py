"""The protocol contract: what a protocol declares, in one place.

A protocol (``protocol.kind``) is how the rings follow the shrink from one
strain to the next.  Each one is a package ``mdwrinkle/protocols/KIND/`` whose
``__init__`` defines ``PROTOCOL``, an instance of a :class:`Protocol`
subclass, registered by one line of :data:`mdwrinkle.protocols.registry.PROTOCOLS`
(or at run time with :func:`mdwrinkle.protocols.registry.register`).  Every
code path that needs to know something about a protocol asks it here; none
switches on its name:

* the system file's ``[protocol]`` table accepts the common keys of
  :class:`mdwrinkle.config.schema.ProtocolParameters` plus the fields of
  :attr:`Protocol.options` (a frozen dataclass of checked fields,
  :mod:`mdwrinkle.config.fields`), read as ``system.protocol.options``;
* ``protocol.delta = 0`` means :attr:`Protocol.default_delta`;
* :meth:`Protocol.make_stepper` builds its :class:`~mdwrinkle.protocols.stepper.Stepper`;
* :meth:`Protocol.check_before_work` refuses, before any step, what validation
  of the keys cannot see; :meth:`Protocol.warnings` names accepted choices that
  leave the model swamped or unrelaxed;
* :meth:`Protocol.title` (figures), :meth:`Protocol.describe_step` (the run's
  header), :attr:`Protocol.divergence_advice` (a diverged state's message) and
  :attr:`Protocol.figures` (figures of its own, drawn with the run's);
* :meth:`Protocol.refined_options`: the ``[protocol]`` keys of the refined
  rerun of ``mdwrinkle run --verify`` (its numerical setting made finer: the
  time step, the stopping rule, the shrink step), whose shift of each event
  is that event's numerical uncertainty (:mod:`mdwrinkle.runner.verification`).

This module imports nothing heavy: the system's validation reads it.
"""

from __future__ import annotations

import importlib
from typing import Any, ClassVar, Mapping

__all__ = ["Protocol", "import_target"]


def import_target(target: str):
    """The object named by ``"package.module:name"``, imported on first use."""
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


class Protocol:
    """Base of every protocol's declaration (subclass it; see the module docstring).

    Attributes
    ----------
    kind : str
        The value of ``protocol.kind``.
    options : type
        Frozen dataclass of the protocol's own ``[protocol]`` keys
        (:class:`mdwrinkle.config.fields.CheckedOnBuild`, section ``"protocol"``).
    default_delta : float
        The strain per run step when ``protocol.delta = 0``.
    stepper : str
        ``"module:callable"`` making the stepper from ``(system, start)``,
        imported on first use.
    divergence_advice : str
        What to change when a state of this protocol diverges.
    figures : tuple of str
        ``"module:function"`` of figures of this protocol, each
        ``function(folder, out=None) -> Figure``, drawn into ``plots/`` with the
        run's own (:func:`mdwrinkle.plots.run.plot_run`).
    """

    kind: ClassVar[str]
    options: ClassVar[type]
    default_delta: ClassVar[float]
    stepper: ClassVar[str]
    divergence_advice: ClassVar[str] = "a smaller protocol.delta or noise amplitude"
    figures: ClassVar[tuple[str, ...]] = ()

    def make_stepper(self, system: "mdwrinkle.config.schema.SystemParameters", start: "numpy.ndarray") -> "mdwrinkle.protocols.stepper.Stepper":
        """The stepper of this protocol, started from ``start`` at zero strain."""
        return import_target(self.stepper)(system, start)

    def check_before_work(self, system: "mdwrinkle.config.schema.SystemParameters") -> None:
        """Refuse (:class:`~mdwrinkle.errors.ParameterError`) what cannot run, before any
        step; default: nothing beyond the validation of the keys."""

    def warnings(self, system: "mdwrinkle.config.schema.SystemParameters") -> list[str]:
        """One line per accepted choice that leaves the model swamped or unrelaxed."""
        return []

    def title(self, table: Mapping[str, Any]) -> str:
        """One line naming the protocol, from its ``[protocol]`` table (a run's
        ``parameters.json``), for figure titles."""
        return self.kind

    def describe_step(self, system: "mdwrinkle.config.schema.SystemParameters", stepper: Mapping[str, Any]) -> str:
        """The run header's step, from the system and the stepper's :meth:`describe`: the
        strain between looks (``protocol.delta``; words of docs/glossary.md)."""
        return f"strain between looks = {system.protocol.delta:g}"

    def refined_options(self, system: "mdwrinkle.config.schema.SystemParameters",
                        stepper: Mapping[str, Any]) -> dict[str, Any]:
        """``{key: value}`` of ``[protocol]`` for the verification rerun of ``system``
        (``mdwrinkle run --verify``): the protocol's numerical setting made finer, from
        the system and the stepper's :meth:`describe` as the run recorded it (an
        automatic setting is refined from the value it took).  Default: empty, the
        protocol declares no refinement, and ``--verify`` refuses it."""
        return {}
