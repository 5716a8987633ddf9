"""How localized a wrinkle is: the participation ratio and the envelope's spread of the
outer chain's shape.

An extended wrinkle (the paper's picture of a generation) has a participation
ratio near 2/3 and an envelope above half its maximum almost everywhere; a fold
or a train of folds has both small.  ``analysis.finite_rate_explore`` judges
second generations with it, ``analysis.extensions`` the systems with extra terms.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import hilbert

from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE, radial_displacement
from mdwrinkle.model.geometry import split_chains


def shape(positions: np.ndarray) -> np.ndarray:
    """Outer-chain radial displacement with modes n = 0, 1 removed."""
    u, _ = radial_displacement(split_chains(positions)[0])
    c = np.fft.rfft(u)
    c[:FIRST_SHAPE_MODE] = 0.0
    return np.fft.irfft(c, n=len(u))


def localization(positions: np.ndarray) -> dict:
    """``pr`` (participation ratio), ``spread`` (envelope above half max), ``ptp``."""
    u = shape(positions)
    pr = float(np.sum(u ** 2) ** 2 / (len(u) * np.sum(u ** 4)))
    envelope = np.abs(hilbert(u))
    spread = float(np.mean(envelope > 0.5 * envelope.max()))
    return {"pr": pr, "spread": spread, "ptp": float(np.ptp(u))}
