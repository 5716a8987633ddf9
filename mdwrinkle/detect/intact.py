"""A cheap proof that the rings are intact: no crossing, each chain winding once.

The breakdown detector (:func:`mdwrinkle.detect.events.broken`) runs after every
look of a run, and its full checks (segment intersections, turning numbers)
cost more than the rest of the detection.  Most states are far from a
breakdown, and for them a sufficient condition, O(N) and a few NumPy
operations, settles it (:func:`intact_margins`):

* about a centre ``c``, the polar angle of each chain increases strictly
  from each particle to the next and goes round once: each chain is then a
  simple counter-clockwise polygon (star-shaped about ``c``), whose turning
  number is +1 (Hopf's Umlaufsatz);
* the chains are separated by a circle about ``c``: every inner particle lies
  within ``r_in`` of ``c``, and every outer segment stays farther than that (a
  chord of length ``l`` between points at distance >= ``r_out`` stays at
  distance >= ``sqrt(r_out^2 - l^2 / 4)`` from ``c``; an inner segment stays in
  the disk of its farthest point).

The conditions hold with margins, and :class:`IntactCertificate` keeps the
last state that met them: a later state whose particles have each moved less
than the displacement those margins tolerate (:meth:`Margins.tolerated_displacement`)
is intact too, proved by one subtraction and one maximum.  When neither
proof works, the full checks decide.  So the detector's answers are those of
the full checks, at a fifth of their cost (tests/test_intact.py checks both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Fraction of the tolerated displacement that :class:`IntactCertificate` uses:
#: the margins are computed in floating point, and a factor 2 is far above
#: their relative rounding (1e-15).
SAFETY = 0.5


def separated(r_out_sq: float, half_chord_sq: float, r_in_sq: float) -> bool:
    """Whether a circle about the centre separates the chains (module docstring): from
    the smallest squared distance of an outer particle, the largest squared half
    outer bond and the largest squared distance of an inner particle."""
    return bool(r_out_sq > half_chord_sq and r_in_sq < r_out_sq - half_chord_sq)


@dataclass(frozen=True)
class Margins:
    """How far a state is from failing the conditions of :func:`intact_margins`.

    Attributes
    ----------
    centre : (2,) array
        The centre ``c`` the conditions were checked about.
    min_cross : float
        Smallest ``(p_i - c) x (p_{i+1} - c)`` over both chains (> 0).
    max_radius : float
        Largest ``|p_i - c|`` over both chains.
    r_out, half_chord, r_in : float
        Smallest outer ``|p_i - c|``, largest outer half bond, largest inner ``|p_i - c|``.
    """

    centre: np.ndarray
    min_cross: float
    max_radius: float
    r_out: float
    half_chord: float
    r_in: float

    def tolerated_displacement(self) -> float:
        """The largest ``delta`` such that moving every particle by less than ``delta``
        keeps both conditions about the same centre.

        Each ``p_i - c`` changes by less than ``delta``, so a cross product
        changes by less than ``delta (|a| + |b|) + delta^2 <= 2 rho delta +
        delta^2`` (``rho`` the largest radius): the angles stay increasing,
        all along the straight path between the two states, so each chain
        still goes round once.  ``r_out`` shrinks, ``half_chord`` and
        ``r_in`` grow by less than ``delta``, and the circle still separates
        while ``(r_out - h - 2 delta)(r_out + h) > (r_in + delta)^2``.
        """
        rho = self.max_radius
        turning = math.sqrt(rho * rho + self.min_cross) - rho
        r_out, h, r_in = self.r_out, self.half_chord, self.r_in
        span = r_in + r_out + h
        gap = r_out * r_out - h * h - r_in * r_in
        separating = math.sqrt(span * span + gap) - span if gap > 0 else 0.0
        return max(0.0, min(turning, separating, 0.5 * (r_out - h)))


def intact_margins(positions: np.ndarray, centre: np.ndarray | None = None) -> Margins | None:
    """The margins of ``positions`` (``(2N, 2)``, outer chain first) if both chains are
    star-shaped about ``centre`` (default: the outer chain's centroid) and separated
    by a circle about it (module docstring), else None (the full checks must decide)."""
    n = len(positions) // 2
    x, y = positions[:, 0], positions[:, 1]
    if centre is None:
        centre = np.array([x[:n].sum() / n, y[:n].sum() / n])
    x = x - centre[0]
    y = y - centre[1]
    x_next = np.concatenate((x[1:n], x[:1], x[n + 1:], x[n:n + 1]))
    y_next = np.concatenate((y[1:n], y[:1], y[n + 1:], y[n:n + 1]))
    cross = x * y_next - y * x_next
    min_cross = float(cross.min())
    if not min_cross > 0.0:
        return None
    # with the angle increasing by less than pi a step, a chain goes round once
    # when it passes once from the lower half-plane (y < 0) to the upper one
    passes = (y < 0.0) & (y_next >= 0.0)
    if np.count_nonzero(passes[:n]) != 1 or np.count_nonzero(passes[n:]) != 1:
        return None
    radius_sq = x * x + y * y
    bond_x, bond_y = x_next[:n] - x[:n], y_next[:n] - y[:n]
    r_out_sq, r_in_sq = float(radius_sq[:n].min()), float(radius_sq[n:].max())
    half_chord_sq = 0.25 * float((bond_x * bond_x + bond_y * bond_y).max())
    if not separated(r_out_sq, half_chord_sq, r_in_sq):
        return None
    return Margins(centre=centre, min_cross=min_cross, max_radius=math.sqrt(radius_sq.max()),
                   r_out=math.sqrt(r_out_sq), half_chord=math.sqrt(half_chord_sq),
                   r_in=math.sqrt(r_in_sq))


class IntactCertificate:
    """The last state proved intact by :func:`intact_margins`, and how far later states
    may move from it and stay proved (module docstring)."""

    def __init__(self):
        self.reference: np.ndarray | None = None
        self.tolerance_sq = 0.0

    def holds(self, positions: np.ndarray) -> bool:
        """True if ``positions`` are proved intact (no crossing, turning numbers +1);
        False if not proved (they may still be: the full checks decide)."""
        if self.reference is not None and self.reference.shape == positions.shape:
            moved = positions - self.reference
            moved_x, moved_y = moved[:, 0], moved[:, 1]
            if (moved_x * moved_x + moved_y * moved_y).max() < self.tolerance_sq:
                return True
        margins = intact_margins(positions)
        if margins is None:
            self.reference = None
            return False
        self.reference = np.array(positions, copy=True)
        self.tolerance_sq = (SAFETY * margins.tolerated_displacement()) ** 2
        return True
