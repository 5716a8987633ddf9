"""Warnings about a run that cannot show what it is run for.

Two silent outcomes are turned into one-line warnings (printed on stderr by
``mdwrinkle run`` and kept in ``summary.json`` ``warnings``):

* before the run: linear stability (:func:`mdwrinkle.stability.linear_onset`,
  the exact onset ``s_c`` of the circular state of Eq. sim) finds no onset up
  to ``protocol.max_strain``: ``s_c >= max_strain`` or the circle never goes
  unstable, so no wrinkle is expected;
* after it: the run reached ``max_strain`` without a first generation
  although ``s_c`` lies inside the run (the wrinkles had too little strain
  to grow, e.g. ``s_c = 0.19976`` against ``max_strain = 0.2``).
"""

from __future__ import annotations

from typing import Any, Mapping

from mdwrinkle.parameters import SystemParameters

__all__ = ["after_run_warnings", "before_run_warnings"]


def before_run_warnings(system: SystemParameters, prediction: Mapping[str, Any]) -> list[str]:
    """Warnings known before any step, from the linear prediction ``{"onset_strain", "mode"}``."""
    if prediction.get("onset_strain") is not None:
        return []
    return [f"the circular state is linearly stable up to protocol.max_strain = "
            f"{system.protocol.max_strain:g} (s_c >= max_strain, or no onset at all): no wrinkle "
            "is expected in this run; raise protocol.max_strain to see one"]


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
