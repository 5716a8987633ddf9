"""Contact and crossing of the two chains, for one equilibrium at a time.

Along a continued branch (:mod:`mdwrinkle.theory.branch`) the wrinkles grow
until the chains meet.  Two events end a branch of Eq. (sim):

* **contact**: with ``[model.extra.excluded_volume]`` configured, a particle of
  one chain enters the repulsion's range ``2^(1/6) sigma`` of a segment of the
  other chain that the term pairs it with (:func:`excluded_volume_gap`): from
  there on the term acts, the chains touch.  Without the term nothing keeps
  the chains apart, and touching is the crossing itself;
* **crossing**: the chains pass through each other or a chain no longer winds
  once (:func:`mdwrinkle.detect.events.broken`), or a rung is inverted
  (:func:`inverted_rungs`: the inner end of a rung lies on the outer side of
  the outer chain's local tangent, the first sign of a chain folding through
  the other).

:func:`chain_gap` (the smallest distance from a particle of one chain to a
segment of the other, every pair) is tabulated along the branch: it starts
at about the rung length ``a3`` on the circle and falls to zero where the
chains meet.
"""

from __future__ import annotations

import numpy as np
import scipy.spatial.distance

from mdwrinkle.detect.events import broken
from mdwrinkle.model.terms.excluded_volume import WCA_CUTOFF
from mdwrinkle.model.terms.registry import terms_of

__all__ = ["chain_gap", "contact_or_crossing", "excluded_volume_gap", "inverted_rungs",
           "segment_distances"]


def segment_distances(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distances from ``points`` to the segments ``(starts, ends)``, broadcast over the
    leading axes (the nearest point clamped to the segment's ends)."""
    u = ends - starts
    t = np.clip(np.sum((points - starts) * u, axis=-1) / np.sum(u * u, axis=-1), 0.0, 1.0)
    return np.linalg.norm(points - starts - t[..., None] * u, axis=-1)


def chain_gap(positions: np.ndarray) -> float:
    """The smallest distance from a particle of one chain to a segment of the other
    (``positions`` ``(2N, 2)``, outer chain first), over every pair.

    The nearest point of a segment lies within half its length of one of its ends, so
    a segment whose ends are both farther than the nearest particle of the other chain
    plus that half length is passed over; the rest are measured exactly."""
    n = len(positions) // 2
    outer, inner = positions[:n], positions[n:]
    gaps = []
    for points, chain in ((inner, outer), (outer, inner)):
        ends = np.roll(chain, -1, axis=0)
        distance = scipy.spatial.distance.cdist(points, chain)
        half = 0.5 * np.linalg.norm(ends - chain, axis=1)
        lower = np.minimum(distance, np.roll(distance, -1, axis=1)) - half[None, :]
        i, j = np.nonzero(lower <= distance.min())
        gaps.append(segment_distances(points[i], chain[j], ends[j]).min())
    return float(min(gaps))


def excluded_volume_gap(model, positions: np.ndarray) -> float | None:
    """The smallest particle-segment distance among the pairs that
    ``[model.extra.excluded_volume]`` couples, or None without the term."""
    if model.extra.excluded_volume is None:
        return None
    term = next(t for t in terms_of(model) if t.name == "excluded_volume")
    p = positions[term.particles]
    return float(segment_distances(p[:, 0], p[:, 1], p[:, 2]).min())


def inverted_rungs(positions: np.ndarray) -> np.ndarray:
    """Indices of the rungs whose inner end lies on the outer side of the outer chain's
    local tangent (the rung against the outward normal ``(t_y, -t_x)``, ``t`` the chord
    from the particle before to the one after, chains counter-clockwise)."""
    n = len(positions) // 2
    outer, inner = positions[:n], positions[n:]
    tangent = np.roll(outer, -1, axis=0) - np.roll(outer, 1, axis=0)
    normal = np.column_stack((tangent[:, 1], -tangent[:, 0]))
    return np.flatnonzero(np.einsum("ij,ij->i", outer - inner, normal) <= 0.0)


def contact_or_crossing(model, positions: np.ndarray) -> tuple[str | None, str]:
    """``("crossing", why)``, ``("contact", why)`` or ``(None, "")`` for one state
    (module docstring); crossing is checked first."""
    why = broken(positions)
    if why is not None:
        return "crossing", f"chains broken ({why})"
    rungs = inverted_rungs(positions)
    if rungs.size:
        return "crossing", f"rung {int(rungs[0])} inverted ({rungs.size} rungs)"
    gap = excluded_volume_gap(model, positions)
    if gap is not None:
        cutoff = WCA_CUTOFF * model.extra.excluded_volume.sigma
        if gap < cutoff:
            return "contact", f"particle-segment distance {gap:.4g} < 2^(1/6) sigma = {cutoff:.4g}"
    return None, ""
