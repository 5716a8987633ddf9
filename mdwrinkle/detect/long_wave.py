"""The long wave after a first generation: an extended second generation, or a localized fold.

The paper's second generation: "a second generation of longer-wavelength
wrinkles suddenly appears" (section "Second Generation Wrinkling").  A
longer-wavelength peak alone does not say which: the spectrum of a single
localized fold (a wrinkle collapsed into one kink, Pocivavsek et al. 2008;
Audoly 2011) is broad and its largest shape mode is often a low one too.
What tells them apart is how much of the ring takes part in the shape: the
*participation ratio* of the outer chain's radial shape ``u_i`` (modes
``n = 0, 1`` removed, :func:`shape`)

.. math::

    {\\rm PR} = \\frac{(\\sum_i u_i^2)^2}{N \\sum_i u_i^4},

which is 2/3 for a pure cosine (every particle takes part), ``1/N`` for one
particle displaced, and about ``w / N`` for a fold ``w`` particles wide.

:func:`classify` reads one state: given the first generation's mode (or the
lowest mode of its band) ``n1``, the largest shape peak at
``n2 <= (1 - mode_gap) n1`` is a **second generation** if the shape's PR is
at least :data:`PR_THRESHOLD`, and a **fold** below it.  Whether the peak is
*sudden* (the events' amplitude or prominence rule) is the caller's part
(:func:`mdwrinkle.detect.events.second_generation`); :func:`describe` gives
the event record's fields.

The threshold, 0.4: measured, a paper_cg run with the excluded volume
(J = 0.005, the lobed state, PR 0.37 -> 0.46 as it forms; J = 0.01,
0.51-0.53) lies above it once formed; a fold of the finite-rate protocol with
the same term has PR ~ 0.06; a cosine under a Gaussian envelope of width
``N / 8`` (a patch of wrinkles over about a quarter of the ring) has PR 0.21, a Gaussian dent
3 particles wide 0.05
(tests/test_long_wave.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE, ChainSpectrum, radial_displacement

__all__ = ["PR_THRESHOLD", "LongWave", "classify", "describe", "participation_ratio", "shape"]

#: Participation ratio at and above which a long wave is an extended pattern (module docstring).
PR_THRESHOLD = 0.4

#: The two verdicts of :func:`classify`.
SECOND_GENERATION, FOLD = "second_generation", "fold"


#: A shape whose RMS is below this fraction of the radius is round-off: no shape (PR 0).
ROUND_OFF_SHAPE = 1e-12


def shape(outer: np.ndarray) -> np.ndarray:
    """Radial shape of the outer chain ``(N, 2)``: its radial displacement without the modes
    ``n < FIRST_SHAPE_MODE`` (a uniform change of radius, a shift of the centre); zero where
    it is round-off (RMS below :data:`ROUND_OFF_SHAPE` of the radius)."""
    u, radius = radial_displacement(outer)
    c = np.fft.rfft(u)
    c[:FIRST_SHAPE_MODE] = 0.0
    u = np.fft.irfft(c, n=len(u))
    if np.sqrt(np.mean(u * u)) <= ROUND_OFF_SHAPE * radius:
        return np.zeros_like(u)
    return u


def participation_ratio(outer: np.ndarray) -> float:
    """``(sum u^2)^2 / (N sum u^4)`` of the radial :func:`shape` (module docstring); 0 for a circle."""
    u = shape(outer)
    quartic = float(np.sum(u ** 4))
    if quartic == 0.0:
        return 0.0
    return float(np.sum(u * u) ** 2 / (len(u) * quartic))


@dataclass(frozen=True)
class LongWave:
    """One state's verdict (:func:`classify`).

    Attributes
    ----------
    kind : {"second_generation", "fold"}
    mode : int
        The largest shape peak at ``n <= (1 - mode_gap) n1``.
    amplitude : float
        Its amplitude (a length).
    participation_ratio : float
        Of the whole radial shape.
    """

    kind: str
    mode: int
    amplitude: float
    participation_ratio: float


def classify(outer: np.ndarray, first_mode: int, mode_gap: float = 0.2,
             pr_threshold: float = PR_THRESHOLD) -> LongWave | None:
    """The long wave of the outer chain ``(N, 2)`` after a first generation at mode ``first_mode``.

    Returns None if no shape mode is allowed (``(1 - mode_gap) first_mode < 2``)
    or the state has no shape; else the largest peak at
    ``n2 <= (1 - mode_gap) first_mode``, called a second generation when the
    participation ratio is at least ``pr_threshold``, a fold below it.  It
    does not judge whether the peak is large or sudden (module docstring).

    Raises
    ------
    ValueError
        If ``mode_gap`` is not in [0, 1) or ``pr_threshold`` not in (0, 1].
    """
    if not 0.0 <= mode_gap < 1.0:
        raise ValueError(f"mode_gap: got {mode_gap!r}; accepted: 0 <= mode_gap < 1")
    if not 0.0 < pr_threshold <= 1.0:
        raise ValueError(f"pr_threshold: got {pr_threshold!r}; accepted: 0 < pr_threshold <= 1")
    longest_allowed = int(np.floor((1.0 - mode_gap) * first_mode))
    if longest_allowed < FIRST_SHAPE_MODE:
        return None
    pr = participation_ratio(outer)
    if pr == 0.0:
        return None
    peak = ChainSpectrum(outer).peak(max_mode=longest_allowed)
    kind = SECOND_GENERATION if pr >= pr_threshold else FOLD
    return LongWave(kind, int(peak.mode), float(peak.amplitude), pr)


def describe(outer: np.ndarray, pr_threshold: float = PR_THRESHOLD) -> dict:
    """The fields an event record adds: ``participation_ratio`` and ``pattern``
    (``"extended"`` at or above ``pr_threshold``, ``"fold"`` below)."""
    pr = participation_ratio(outer)
    return {"participation_ratio": pr, "pattern": "extended" if pr >= pr_threshold else "fold"}
