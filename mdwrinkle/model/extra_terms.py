"""The old path of the ``[model.extra]`` terms, kept for one release.

The terms now live in :mod:`mdwrinkle.model.terms`: the base class
:class:`~mdwrinkle.model.terms.term.Term`, one module per term and the
registry (:mod:`mdwrinkle.model.terms.registry`).  Import from there.
"""

from __future__ import annotations

from mdwrinkle.model.terms.excluded_volume import WCA_CUTOFF, ExcludedVolume
from mdwrinkle.model.terms.quartic_rungs import QuarticRungs
from mdwrinkle.model.terms.registry import terms_of as extra_terms
from mdwrinkle.model.terms.term import HESSIAN_STEP, Term as ExtraTerm

__all__ = ["HESSIAN_STEP", "WCA_CUTOFF", "ExcludedVolume", "ExtraTerm", "QuarticRungs", "extra_terms"]
