"""The run's checks and warnings: what keeps a run from being read for what it is not.

* :func:`check_state`, after every step of a run and before the event
  detectors look: a state whose positions are not finite, or whose rings
  have left any sane size (a particle farther than :data:`SANE_SIZE` times
  the outer radius ``R0 + a3`` from the start's centre), is a diverged
  integration (:class:`~mdwrinkle.errors.Diverged`: the run fails, exit 1,
  everything written so far kept), never an event.  An energy that grows
  without bound (explicit Euler above its stability limit, a temperature far
  too high) does so by the positions running away, which this catches.
* :func:`before_run_warnings`, before a run: linear stability
  (:func:`mdwrinkle.theory.stability.linear_onset`, the exact onset ``s_c``
  of the circular state) finds no onset up to ``protocol.max_strain``, so no
  wrinkle is expected; and the protocol's own warnings
  (:meth:`mdwrinkle.protocols.protocol.Protocol.warnings`: choices that
  validation accepts but that leave the model swamped or unrelaxed).
* :func:`after_run_warnings`, after it: the run reached ``max_strain``
  without a first generation although ``s_c`` lies inside the run.

Each warning is one line, printed on stderr by ``mdwrinkle run`` and kept in
``summary.json`` ``warnings``.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.errors import Diverged
from mdwrinkle.protocols.registry import get_protocol

__all__ = ["SANE_SIZE", "after_run_warnings", "before_run_warnings", "check_before_run", "check_state",
           "insanity"]

#: A sane state has every particle within this many outer radii ``R0 + a3`` of
#: the start's centre (the rings only shrink; a fold or a coil stays inside).
SANE_SIZE = 4.0


def insanity(positions: np.ndarray, system: SystemParameters) -> str | None:
    """What makes ``positions`` meaningless (non-finite, or a particle farther than
    ``SANE_SIZE (R0 + a3)`` from the origin, the start's centre), or None if sane."""
    model = system.model
    bound = SANE_SIZE * (model.R0 + model.a3)
    x, y = positions[:, 0], positions[:, 1]
    if (x * x + y * y).max() <= bound * bound:  # False for NaN: one test, after every step
        return None
    if not np.all(np.isfinite(positions)):
        return "the positions are no longer finite"
    largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", positions, positions))))
    if largest > bound:
        return (f"a particle is at {largest:.3g} from the centre, beyond {SANE_SIZE:g} (R0 + a3) = "
                f"{bound:.3g}")
    return None


def check_state(positions: np.ndarray, system: SystemParameters, strain: float) -> None:
    """Refuse a state that has no physical meaning (see the module docstring).

    Raises
    ------
    Diverged
        If :func:`insanity` finds something.
    """
    what = insanity(positions, system)
    if what is None:
        return
    advice = get_protocol(system.protocol.kind).divergence_advice
    raise Diverged(f"strain {strain:.6g}: the integration diverged ({what}); not an event: "
                   f"the state has no physical meaning. Try {advice}")


def check_before_run(system: SystemParameters) -> None:
    """Refuse, before work, a system that validation accepts but the model contradicts: each
    term of ``[model.extra]`` whose parameters define ``check_before_run(model)`` (the
    excluded volume: a range that the circle already feels, a window that misses segments in
    range) checks itself against ``[model]``.

    Raises
    ------
    ParameterError
        One line naming the field and the accepted range.
    """
    for _, parameters in system.model.extra.items():
        check = getattr(parameters, "check_before_run", None)
        if check is not None:
            check(system.model)


def before_run_warnings(system: SystemParameters, prediction: Mapping[str, Any]) -> list[str]:
    """Warnings known before any step: from the linear prediction ``{"onset_strain", "mode"}``,
    then the protocol's own (:meth:`~mdwrinkle.protocols.protocol.Protocol.warnings`)."""
    own = get_protocol(system.protocol.kind).warnings(system)
    if prediction.get("onset_strain") is not None:
        return own
    return [f"the circular state is linearly stable up to protocol.max_strain = "
            f"{system.protocol.max_strain:g} (s_c >= max_strain, or no onset at all): no wrinkle "
            "is expected in this run; raise protocol.max_strain to see one"] + own


def after_run_warnings(system: SystemParameters, prediction: Mapping[str, Any], status: str,
                       first_generation_seen: bool) -> list[str]:
    """Warnings about a finished run: it completed with no first generation past ``s_c``."""
    onset = prediction.get("onset_strain")
    if status != "completed" or first_generation_seen or onset is None:
        return []
    left = system.protocol.max_strain - onset
    return [f"no first generation although the circle goes linearly unstable at s_c = "
            f"{onset:.5g} (mode n = {prediction.get('mode')}): the run stopped at "
            f"protocol.max_strain = {system.protocol.max_strain:g}, {left:.3g} of strain past "
            "s_c, too little for the wrinkles to grow; raise protocol.max_strain"]
