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

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Modes that a uniform shrink (n = 0) and a rigid translation (n = 1) excite;
#: a spectral peak is looked for among n >= FIRST_SHAPE_MODE.
FIRST_SHAPE_MODE = 2


def radial_displacement(chain: np.ndarray) -> tuple[np.ndarray, float]:
    """``(u_i, R)``: radial distance of each particle from the centroid minus the mean ``R``."""
    x, y = chain[:, 0], chain[:, 1]
    n = len(chain)
    radius = np.hypot(x - x.sum() / n, y - y.sum() / n)
    mean = float(radius.sum() / len(radius))
    return radius - mean, mean


def fourier_coefficients(displacement: np.ndarray) -> np.ndarray:
    """One-sided Fourier coefficients ``u_n = (1/N) sum_i u_i exp(-2 pi i n i / N)``, n = 0 .. N//2
    (along the last axis)."""
    return np.fft.rfft(displacement, axis=-1) / displacement.shape[-1]


def power_spectrum(displacement: np.ndarray) -> np.ndarray:
    """One-sided power ``|u_n|^2`` for n = 0 .. N//2, normalized so that a pure mode
    ``u_i = A cos(2 pi n i / N)`` (0 < n < N/2) has power ``A^2 / 4`` in that bin
    and an amplitude ``2 sqrt(P)`` = A."""
    return _power_of(fourier_coefficients(displacement))


def _power_of(coefficients: np.ndarray) -> np.ndarray:
    """``|u_n|^2`` of Fourier coefficients."""
    return coefficients.real ** 2 + coefficients.imag ** 2


def mode_amplitudes(power: np.ndarray, n_particles: int) -> np.ndarray:
    """Amplitude A of each mode of a one-sided spectrum (inverse of :func:`power_spectrum`)."""
    amplitude = 2.0 * np.sqrt(power)
    amplitude[0] /= 2.0
    if n_particles % 2 == 0:
        amplitude[-1] /= 2.0  # the zigzag n = N/2 has a single real coefficient
    return amplitude


@dataclass(frozen=True)
class Band:
    """A band of modes read as one pattern (the first generation: a finite rate grows a
    whole band of unstable modes, and its argmax may hop inside it).

    Attributes
    ----------
    peak : int
        The mode of largest power in the band.
    lowest, highest : int
        The band's edges, inclusive.
    centroid : float
        The power-weighted mean mode, ``sum_n n P_n / sum_n P_n`` over the band.
    width : float
        The power-weighted standard deviation of the mode over the band,
        ``sqrt(sum_n (n - centroid)^2 P_n / sum_n P_n)`` (0 for a single mode).
    """

    peak: int
    lowest: int
    highest: int
    centroid: float
    width: float


def band_moments(power: np.ndarray, lowest: int, highest: int) -> Band:
    """The :class:`Band` of the modes ``lowest .. highest`` (inclusive) of a one-sided
    power spectrum: its peak, power-weighted centroid and width.

    A band of zero power (a state at round-off) has its centroid at the middle of
    the band and its width that of a flat band."""
    if not FIRST_SHAPE_MODE <= lowest <= highest < len(power):
        raise ValueError(f"band {lowest} .. {highest}: needs {FIRST_SHAPE_MODE} <= lowest <= "
                         f"highest <= {len(power) - 1}")
    modes = np.arange(lowest, highest + 1, dtype=float)
    weights = np.asarray(power[lowest:highest + 1], dtype=float)
    total = float(weights.sum())
    if not total > 0:
        weights, total = np.ones_like(modes), float(len(modes))
    centroid = float(np.dot(modes, weights) / total)
    width = float(np.sqrt(max(np.dot((modes - centroid) ** 2, weights) / total, 0.0)))
    return Band(peak=lowest + int(np.argmax(weights)), lowest=int(lowest), highest=int(highest),
                centroid=centroid, width=width)


@dataclass(frozen=True)
class Peak:
    """The dominant shape mode of a chain."""

    mode: int
    amplitude: float
    wavelength: float
    radius: float


def _largest_shape_mode(power: np.ndarray, n_particles: int, stop: int) -> int:
    """The mode n in ``[FIRST_SHAPE_MODE, stop)`` of largest amplitude (:func:`mode_amplitudes`),
    found on the power (amplitude is 2 sqrt(P), but sqrt(P) at the zigzag n = N/2)."""
    shape = power[FIRST_SHAPE_MODE:stop]
    if n_particles % 2 == 0 and stop == len(power) and len(shape):
        shape = shape.copy()
        shape[-1] *= 0.25
    return FIRST_SHAPE_MODE + int(np.argmax(shape))


class ChainSpectrum:
    """The Fourier analysis of one chain: radial displacement, coefficients, power;
    its dominant peak and defect measure from them, with no second transform.
    The transform is made when first needed (a detector may need only
    :attr:`amplitude_bound`).

    Parameters
    ----------
    chain : (M, 2) array
    """

    def __init__(self, chain: np.ndarray):
        self.n_particles = len(chain)
        self.displacement, self.radius = radial_displacement(chain)

    @functools.cached_property
    def coefficients(self) -> np.ndarray:
        """:func:`fourier_coefficients` of the radial displacement (computed once, when read)."""
        return fourier_coefficients(self.displacement)

    @functools.cached_property
    def power(self) -> np.ndarray:
        """:func:`power_spectrum` of the radial displacement (computed once, when read)."""
        return _power_of(self.coefficients)

    @property
    def amplitude_bound(self) -> float:
        """An upper bound on every shape mode's amplitude, with no transform:
        ``sqrt(2 mean(u^2))`` (Parseval: ``2 |u_n|^2 <= mean(u^2)`` for 0 < n < N/2,
        whose amplitude is ``2 |u_n|``; the zigzag's is ``|u_n|``)."""
        u = self.displacement
        return float(np.sqrt(2.0 * np.dot(u, u) / self.n_particles))

    @functools.cached_property
    def dominant(self) -> Peak:
        """:meth:`peak` over all modes (computed once)."""
        return self.peak()

    def peak(self, max_mode: int | None = None) -> Peak:
        """The largest peak among modes n >= 2 (up to ``max_mode``)."""
        power = self.power
        stop = len(power) if max_mode is None else min(len(power), max_mode + 1)
        n = _largest_shape_mode(power, self.n_particles, stop)
        amplitude = np.sqrt(power[n]) * (1.0 if 2 * n == self.n_particles else 2.0)
        return Peak(mode=n, amplitude=float(amplitude), wavelength=2 * np.pi * self.radius / n,
                    radius=self.radius)

    def analytic_signal(self, lowest_mode: int = 0) -> np.ndarray:
        """:func:`analytic_signal` of the radial displacement, from the coefficients held."""
        return _analytic_from_coefficients(self.coefficients, self.n_particles, lowest_mode)

    def local_mode_number(self) -> np.ndarray:
        """:func:`local_mode_number` of the chain."""
        return _local_mode_numbers(self.coefficients, self.n_particles)

    def defect(self) -> float:
        """:func:`defect_measure` of the chain."""
        return float(_defects(self.coefficients, self.n_particles))


def _local_mode_numbers(coefficients: np.ndarray, n: int) -> np.ndarray:
    """:func:`local_mode_number` of the chains whose coefficients are the rows (last axis)."""
    signal = _analytic_from_coefficients(coefficients, n, FIRST_SHAPE_MODE)
    # the phase advance from each particle to the next, wrapped to (-pi, pi]
    # (np.unwrap of the phase, then np.diff, gives the same)
    advance = np.empty(signal.shape)
    advance[..., :-1] = np.angle(signal[..., 1:] * np.conj(signal[..., :-1]))
    advance[..., -1] = advance[..., :-1].sum(axis=-1) / (n - 1)  # the last's: the mean of the others
    advance *= n / (2 * np.pi)
    return advance


def _defects(coefficients: np.ndarray, n: int) -> np.ndarray:
    """:func:`defect_measure` of the chains whose coefficients are the rows (last axis)."""
    local = _local_mode_numbers(coefficients, n)
    wavelength = np.where(local > 1.0, n / np.maximum(local, 1.0), float(n))
    mean = wavelength.sum(axis=-1) / n
    spread = wavelength - mean[..., None]
    return np.sqrt((spread * spread).sum(axis=-1) / n) / mean


def transform_together(spectra: Sequence[ChainSpectrum]) -> None:
    """Make the transforms of many chain analyses of equal length in one FFT (each
    :attr:`ChainSpectrum.coefficients` then holds its row; those made already are kept)."""
    waiting = [spectrum for spectrum in spectra if "coefficients" not in vars(spectrum)]
    if waiting:
        rows = fourier_coefficients(np.stack([spectrum.displacement for spectrum in waiting]))
        for spectrum, row in zip(waiting, rows):
            vars(spectrum)["coefficients"] = row  # the cached_property's own slot


def defect_measures(spectra: Sequence[ChainSpectrum]) -> np.ndarray:
    """:meth:`ChainSpectrum.defect` of many chain analyses of equal length, in one pass."""
    if not spectra:
        return np.zeros(0)
    transform_together(spectra)
    return _defects(np.stack([spectrum.coefficients for spectrum in spectra]),
                    spectra[0].n_particles)


def dominant_mode(chain: np.ndarray, max_mode: int | None = None) -> tuple[Peak, np.ndarray]:
    """The largest peak among modes n >= 2 (up to ``max_mode``), and the power spectrum."""
    spectrum = ChainSpectrum(chain)
    return (spectrum.dominant if max_mode is None else spectrum.peak(max_mode)), spectrum.power


def _analytic_from_coefficients(coefficients: np.ndarray, n: int, lowest_mode: int) -> np.ndarray:
    """The analytic signal of the real sequence of length ``n`` whose one-sided
    coefficients (:func:`fourier_coefficients`, last axis) are given: zero below ``lowest_mode``."""
    positive = np.zeros(coefficients.shape[:-1] + (n,), dtype=complex)
    top = (n + 1) // 2  # modes 1 .. top - 1 have a negative-frequency twin
    positive[..., :top] = 2.0 * coefficients[..., :top]
    positive[..., 0] = coefficients[..., 0]
    if n % 2 == 0:
        positive[..., n // 2] = coefficients[..., n // 2]
    positive[..., :lowest_mode] = 0.0
    return np.fft.ifft(positive, axis=-1) * n


def analytic_signal(u: np.ndarray, lowest_mode: int = 0) -> np.ndarray:
    """The analytic signal ``u + i H[u]`` of a real periodic sequence (H: the Hilbert transform).

    The FFT construction of :func:`scipy.signal.hilbert` (positive frequencies
    doubled, negative ones dropped, 0 and Nyquist kept), in NumPy: importing
    :mod:`scipy.signal` would slow every run's start-up, and this needs only one FFT.  ``tests/test_events.py`` checks it against SciPy's.
    ``lowest_mode`` > 0 gives the analytic signal of ``u`` without its modes
    below it (their positive-frequency weights are zero, as the negative ones are).
    """
    return _analytic_from_coefficients(fourier_coefficients(u), len(u), lowest_mode)


def local_mode_number(chain: np.ndarray) -> np.ndarray:
    """Local wavenumber along the ring, in modes per circumference, from the analytic signal.

    The phase of the analytic signal (:func:`analytic_signal`) of the radial
    displacement advances by ``2 pi n / N`` per particle in a region with
    wrinkles of mode n, so ``N / (2 pi) d(phase)/di`` is the local mode number
    (the last particle's advance, to the first, is taken as the mean of the others).
    The shrink's mean (n = 0) and the centroid drift (n = 1) are removed first.
    """
    return ChainSpectrum(chain).local_mode_number()


def defect_measure(chain: np.ndarray) -> float:
    """Spread of the local wavelength: std / mean of ``N / local mode number``.

    Zero for a uniform pattern; a pattern with segments of the optimal
    wavelength separated by regions of other wavelengths (Fig. 3b) gives a
    large value.  Particles where the local mode number is not positive (phase
    slips) count with the largest wavelength, the whole ring.
    """
    return ChainSpectrum(chain).defect()


class StateSpectra:
    """The Fourier analysis (:class:`ChainSpectrum`) of both chains of one state, each
    computed once, on first use (the detector and several reporters read them at the same step).

    Parameters
    ----------
    positions : (2N, 2) array
        Outer chain first; not copied (a stepper replaces its positions, never
        changes them in place).
    """

    def __init__(self, positions: np.ndarray):
        self.positions = positions
        self._chains: dict[str, ChainSpectrum] = {}

    def analysis(self, chain: str) -> ChainSpectrum:
        """The :class:`ChainSpectrum` of ``"outer"`` or ``"inner"``."""
        if chain not in self._chains:
            n = len(self.positions) // 2
            self._chains[chain] = ChainSpectrum(self.positions[:n] if chain == "outer"
                                                else self.positions[n:])
        return self._chains[chain]

    def of(self, chain: str) -> tuple[Peak, np.ndarray]:
        """``(peak, power)`` of ``"outer"`` or ``"inner"`` (:func:`dominant_mode`)."""
        spectrum = self.analysis(chain)
        return spectrum.dominant, spectrum.power

    def defect(self, chain: str) -> float:
        """:func:`defect_measure` of ``"outer"`` or ``"inner"``."""
        return self.analysis(chain).defect()
