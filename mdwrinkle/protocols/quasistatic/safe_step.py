"""How far one discrete step of the quasi-static minimizers may move a particle.

A term of ``[model.extra]`` may hold only under a continuous motion: the
excluded volume keeps the chains apart because its repulsion diverges where a
particle meets a segment of the other chain, but a discrete step (a Newton
step, an L-BFGS line-search point, a starting guess) can jump over the barrier
and land, crossed, at a lower energy.  Each term states the largest
per-particle displacement from a state that keeps its guarantee
(:meth:`mdwrinkle.model.terms.term.Term.largest_safe_step`); the minimizers
take the smallest over the model's terms (:func:`largest_safe_step`) and never
move a particle farther in one step:

* Newton (:mod:`mdwrinkle.protocols.quasistatic.newton`): its trust radius,
  the saddle escape included, is capped by it at every iteration;
* the L-BFGS fallback (:mod:`mdwrinkle.protocols.quasistatic.relaxation`):
  SciPy's L-BFGS-B inside the box of that half-width per coordinate about its
  start (every point it evaluates lies in the box), restarted from where it
  reaches the box's edge;
* the starting guesses and the kick: the displacement from the current state
  is scaled down to it (:func:`limit_step`).

Without such a term the limit is ``inf`` and nothing changes.
"""

from __future__ import annotations

import math

import numpy as np

from mdwrinkle.model.terms.registry import shared_terms_of

__all__ = ["largest_safe_step", "limit_step", "safe_terms"]


def safe_terms(model) -> tuple:
    """The terms of ``model`` that limit a discrete step (those overriding
    :meth:`~mdwrinkle.model.terms.term.Term.largest_safe_step`); empty without one."""
    from mdwrinkle.model.terms.term import Term

    return tuple(t for t in shared_terms_of(model)
                 if type(t).largest_safe_step is not Term.largest_safe_step)


def largest_safe_step(terms, positions: np.ndarray) -> float:
    """The smallest of the ``terms``' :meth:`~mdwrinkle.model.terms.term.Term.largest_safe_step`
    at ``positions`` (``inf`` for no term)."""
    return min((t.largest_safe_step(positions) for t in terms), default=math.inf)


def limit_step(start: np.ndarray, end: np.ndarray, bound: float) -> np.ndarray:
    """``end``, or the point of the segment from ``start`` towards it where the largest
    per-particle displacement is ``bound`` (``end`` itself when it is within ``bound``)."""
    step = end - start
    largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", step, step))))
    if largest <= bound:
        return end
    return start + step * (bound / largest)
