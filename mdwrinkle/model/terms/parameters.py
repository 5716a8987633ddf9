"""Parameters of the packaged terms of ``[model.extra]`` (one sub-table each).

Light on purpose: checked fields (:mod:`mdwrinkle.config.fields`) and no NumPy,
so that :mod:`mdwrinkle.config.schema` builds ``[model.extra]`` from the
registry (:mod:`mdwrinkle.model.terms.registry`) without loading a term's
arithmetic.  A parameters dataclass may define ``check_with(model)``, a check
that needs the rest of ``[model]`` (called when the model is built).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from mdwrinkle.config.fields import CONSTANT, LENGTH, CheckedOnBuild, check, param
from mdwrinkle.errors import ParameterError

__all__ = ["ExcludedVolumeParameters", "QuarticRungParameters"]


@dataclass(frozen=True)
class ExcludedVolumeParameters(CheckedOnBuild):
    """``[model.extra.excluded_volume]``: WCA repulsion between each particle of one chain
    and the segments of the other chain near it
    (:class:`mdwrinkle.model.terms.excluded_volume.ExcludedVolume`)."""

    section: ClassVar[str] = "model.extra.excluded_volume"

    epsilon: float = param(1.0, CONSTANT, "strength of the WCA repulsion 4 eps [(sigma/d)^12 - "
                            "(sigma/d)^6] + eps, d the particle-segment distance")
    sigma: float = param(0.15, LENGTH, "range: the repulsion acts for d < 2^(1/6) sigma (keep "
                          "below a3 so that the circle does not feel it)")
    window: int = param(3, check(int, "an integer >= 1", lambda v: v >= 1),
                         "particle i meets the segments (j, j+1) of the other chain with |j - i| <= window")

    def check_with(self, model) -> None:
        """The window must fit the ring: ``window <= (N - 2) // 2``."""
        if self.window > (model.N - 2) // 2:
            raise ParameterError(
                f"model.extra.excluded_volume.window: got {self.window} with N = {model.N}; "
                f"accepted: 1 <= window <= (N - 2) // 2 = {(model.N - 2) // 2}")

    def check_before_run(self, model) -> None:
        """Against the model, before a run (a term built by hand, e.g. to
        test a contact, is not refused): the circle does not feel the repulsion (its range
        ``2^(1/6) sigma`` below the rest distance ``a3`` between the chains), and the window
        reaches every segment within that range (``window min(a1, a2) >= 2^(1/6) sigma``,
        the rest distances along the chains)."""
        import math

        reach = 2.0 ** (1.0 / 6.0) * self.sigma
        if reach >= model.a3:
            raise ParameterError(
                f"model.extra.excluded_volume.sigma: got {self.sigma!r}, whose range 2^(1/6) sigma "
                f"= {reach:.4g} reaches the rest distance between the chains a3 = {model.a3:g}: the "
                f"circle itself would feel the repulsion; accepted: 0 < sigma < a3 / 2^(1/6) = "
                f"{model.a3 / 2.0 ** (1.0 / 6.0):.4g}")
        along = min(model.a1, model.a2_0)
        if self.window * along < reach:
            raise ParameterError(
                f"model.extra.excluded_volume.window: got {self.window}, whose segments span "
                f"window min(a1, a2) = {self.window * along:.4g} along the other chain, less than "
                f"the range 2^(1/6) sigma = {reach:.4g}: a segment within range is not watched; "
                f"accepted: window >= {math.ceil(reach / along)} (and <= (N - 2) // 2)")


@dataclass(frozen=True)
class QuarticRungParameters(CheckedOnBuild):
    """``[model.extra.quartic_rungs]``: a stiffening rung ``V4 (r - a3)^4`` on top of V3
    (:class:`mdwrinkle.model.terms.quartic_rungs.QuarticRungs`)."""

    section: ClassVar[str] = "model.extra.quartic_rungs"

    V4: float = param(10.0, CONSTANT, "quartic rung constant: V4 (|r_1i - r_2i| - a3)^4 added to "
                       "each rung")
