"""Detectors of the events of a run: the two wrinkling onsets and the breakdown.

All detectors look at one relaxed configuration at a time and are tested on
constructed configurations where the answer is known (tests/test_events.py).

* **First-generation onset** (section "Second Generation Wrinkling"): "the
  sudden appearance of a pronounced spectral peak".  Fires at the first state
  whose dominant shape mode (n >= 2) of the outer chain has an amplitude above
  ``threshold`` (a length, by default ``onset_fraction * a3``).  Below the
  onset the relaxed circular state has shape modes at the round-off or
  residual-force level, orders of magnitude below.
* **Second-generation onset**: "a second generation of longer-wavelength
  wrinkles suddenly appears".  Fires at the first state after the first onset
  whose dominant mode n2 is at a longer wavelength than the first generation
  (``n2 <= (1 - mode_gap) * n1``) with an amplitude above the first
  generation's peak amplitude, i.e. the long wave has taken over.
* **Breakdown**: "the inner chain passes through the outer chain".  Fires when
  an inner-chain segment intersects an outer-chain segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mdwrinkle.geometry import split_chains
from mdwrinkle.spectra import Peak, dominant_mode


@dataclass(frozen=True)
class OnsetCriteria:
    """Thresholds of the onset detectors (see module docstring)."""

    threshold: float
    mode_gap: float = 0.2


def first_generation(peak: Peak, criteria: OnsetCriteria) -> bool:
    """Whether the dominant peak is a pronounced wrinkle (first-generation onset)."""
    return peak.amplitude > criteria.threshold


def second_generation(outer: np.ndarray, first_mode: int, criteria: OnsetCriteria) -> Peak | None:
    """The longer-wavelength peak that has overtaken the first generation, if any."""
    longest_allowed = int(np.floor((1.0 - criteria.mode_gap) * first_mode))
    if longest_allowed < 2:
        return None
    long_peak, power = dominant_mode(outer, max_mode=longest_allowed)
    first_peak_amplitude = 2.0 * np.sqrt(power[first_mode])
    if long_peak.amplitude > max(first_peak_amplitude, criteria.threshold):
        return long_peak
    return None


def _segments_cross(p, p2, q, q2) -> np.ndarray:
    """Proper intersection of segments p-p2 and q-q2 (arrays of shape (M, 2))."""

    def orient(a, b, c):
        return np.sign((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))

    return (orient(p, p2, q) * orient(p, p2, q2) < 0) & (orient(q, q2, p) * orient(q, q2, p2) < 0)


def _separated_by_a_circle(outer: np.ndarray, inner: np.ndarray) -> bool:
    """A sufficient condition for no crossing, O(N) and cheap: about the outer
    centroid, every inner point lies within a radius that every outer segment
    stays beyond (a chord of length l between points at radius >= r stays at
    distance >= sqrt(r^2 - l^2/4) from the centre; the inner chain's segments
    stay within the disk of its farthest point)."""
    centre = outer.mean(axis=0)
    r_outer = np.sqrt(np.min(np.einsum("ij,ij->i", outer - centre, outer - centre)))
    chords = np.roll(outer, -1, axis=0) - outer
    half_chord_sq = 0.25 * np.max(np.einsum("ij,ij->i", chords, chords))
    r_inner = np.sqrt(np.max(np.einsum("ij,ij->i", inner - centre, inner - centre)))
    return r_outer * r_outer > half_chord_sq and r_inner < np.sqrt(r_outer * r_outer - half_chord_sq)


def chains_cross(positions: np.ndarray, window: int | None = None) -> bool:
    """Whether any inner-chain segment crosses an outer-chain segment.

    Parameters
    ----------
    positions : (2N, 2) array
    window : int, optional
        Only segments whose indices differ by at most ``window`` are compared
        (O(N window) work; the rungs keep a crossing local).  ``None``
        compares all pairs (O(N^2), for tests and final checks).
    """
    outer, inner = split_chains(positions)
    if _separated_by_a_circle(outer, inner):
        return False
    n = len(outer)
    offsets = range(n) if window is None or 2 * window + 1 >= n else range(-window, window + 1)
    p, p2 = inner, np.roll(inner, -1, axis=0)
    for k in offsets:
        q = np.roll(outer, -k, axis=0)
        if _segments_cross(p, p2, q, np.roll(q, -1, axis=0)).any():
            return True
    return False
