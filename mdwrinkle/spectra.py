"""Fourier analysis of the rings: radial displacements, power spectra, modes, defects.

The paper identifies the wrinkling onsets by "the sudden appearance of
pronounced peaks in the Fourier power spectrum of the particle displacements"
(section "Second Generation Wrinkling", inset of Fig. 5).  Here the
displacement of particle i of a chain is its radial distance from the chain's
centroid minus the mean radius, and the spectrum is taken over the particle
index (N samples around the ring), so mode n has n wavelengths around the ring
and wavelength ``2 pi R / n``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Modes that a uniform shrink (n = 0) and a rigid translation (n = 1) excite;
#: a spectral peak is looked for among n >= FIRST_SHAPE_MODE.
FIRST_SHAPE_MODE = 2


def radial_displacement(chain: np.ndarray) -> tuple[np.ndarray, float]:
    """``(u_i, R)``: radial distance of each particle from the centroid minus the mean ``R``."""
    radius = np.linalg.norm(chain - chain.mean(axis=0), axis=1)
    mean = float(radius.mean())
    return radius - mean, mean


def power_spectrum(displacement: np.ndarray) -> np.ndarray:
    """One-sided power ``|u_n|^2`` for n = 0 .. N//2, normalized so that a pure mode
    ``u_i = A cos(2 pi n i / N)`` (0 < n < N/2) has power ``A^2 / 4`` in that bin
    and an amplitude ``2 sqrt(P)`` = A."""
    coefficients = np.fft.rfft(displacement) / len(displacement)
    return np.abs(coefficients) ** 2


def mode_amplitudes(power: np.ndarray, n_particles: int) -> np.ndarray:
    """Amplitude A of each mode of a one-sided spectrum (inverse of :func:`power_spectrum`)."""
    amplitude = 2.0 * np.sqrt(power)
    amplitude[0] /= 2.0
    if n_particles % 2 == 0:
        amplitude[-1] /= 2.0  # the zigzag n = N/2 has a single real coefficient
    return amplitude


@dataclass(frozen=True)
class Peak:
    """The dominant shape mode of a chain."""

    mode: int
    amplitude: float
    wavelength: float
    radius: float


def dominant_mode(chain: np.ndarray, max_mode: int | None = None) -> tuple[Peak, np.ndarray]:
    """The largest peak among modes n >= 2 (up to ``max_mode``), and the power spectrum."""
    u, radius = radial_displacement(chain)
    power = power_spectrum(u)
    amplitudes = mode_amplitudes(power, len(chain))
    stop = len(power) if max_mode is None else min(len(power), max_mode + 1)
    n = FIRST_SHAPE_MODE + int(np.argmax(amplitudes[FIRST_SHAPE_MODE:stop]))
    return Peak(mode=n, amplitude=float(amplitudes[n]), wavelength=2 * np.pi * radius / n,
                radius=radius), power


def analytic_signal(u: np.ndarray, lowest_mode: int = 0) -> np.ndarray:
    """The analytic signal ``u + i H[u]`` of a real periodic sequence (H: the Hilbert transform).

    The FFT construction of :func:`scipy.signal.hilbert` (positive frequencies
    doubled, negative ones dropped, 0 and Nyquist kept), in NumPy: importing
    :mod:`scipy.signal` costs 2-3 s of every run's start-up, this function
    microseconds.  ``tests/test_events.py`` checks it against SciPy's.
    ``lowest_mode`` > 0 gives the analytic signal of ``u`` without its modes
    below it (their positive-frequency weights are zero, as the negative ones are).
    """
    n = len(u)
    weights = np.zeros(n)
    weights[0] = 1.0
    weights[1:(n + 1) // 2] = 2.0
    if n % 2 == 0:
        weights[n // 2] = 1.0
    weights[:lowest_mode] = 0.0
    return np.fft.ifft(np.fft.fft(u) * weights)


def local_mode_number(chain: np.ndarray) -> np.ndarray:
    """Local wavenumber along the ring, in modes per circumference, from the analytic signal.

    The phase of the analytic signal (:func:`analytic_signal`) of the radial
    displacement advances by ``2 pi n / N`` per particle in a region with
    wrinkles of mode n, so ``N / (2 pi) d(phase)/di`` is the local mode number.
    The shrink's mean (n = 0) and the centroid drift (n = 1) are removed first.
    """
    u, _ = radial_displacement(chain)
    phase = np.unwrap(np.angle(analytic_signal(u, lowest_mode=FIRST_SHAPE_MODE)))
    n = len(u)
    step = np.diff(np.concatenate((phase, [phase[0] + (phase[-1] - phase[0]) * n / (n - 1)])))
    return step * n / (2 * np.pi)


def defect_measure(chain: np.ndarray) -> float:
    """Spread of the local wavelength: std / mean of ``N / local mode number``.

    Zero for a uniform pattern; a pattern with segments of the optimal
    wavelength separated by regions of other wavelengths (Fig. 3b) gives a
    large value.  Particles where the local mode number is not positive (phase
    slips) count with the largest wavelength, the whole ring.
    """
    local = local_mode_number(chain)
    n = len(chain)
    wavelength = np.where(local > 1.0, n / np.maximum(local, 1.0), float(n))
    return float(np.std(wavelength) / np.mean(wavelength))


class StateSpectra:
    """The dominant peak and power spectrum of both chains of one state, each computed
    once, on first use (several reporters read them at the same step).

    Parameters
    ----------
    positions : (2N, 2) array
        Outer chain first; not copied (a stepper replaces its positions, never
        changes them in place).
    """

    def __init__(self, positions: np.ndarray):
        self.positions = positions
        self._chains: dict[str, tuple[Peak, np.ndarray]] = {}

    def of(self, chain: str) -> tuple[Peak, np.ndarray]:
        """``(peak, power)`` of ``"outer"`` or ``"inner"`` (:func:`dominant_mode`)."""
        if chain not in self._chains:
            n = len(self.positions) // 2
            part = self.positions[:n] if chain == "outer" else self.positions[n:]
            self._chains[chain] = dominant_mode(part)
        return self._chains[chain]
