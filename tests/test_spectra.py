"""The Fourier analysis of a chain (mdwrinkle/spectra.py): the bound that spares a transform,
the transform made only when read, the same numbers as NumPy's FFT of the radial displacement,
and the analytic signal against SciPy's."""

import numpy as np
import pytest

from mdwrinkle.detect.spectra import (
    ChainSpectrum, StateSpectra, analytic_signal, mode_amplitudes, radial_displacement,
)

N = 64
ANGLE = 2 * np.pi * np.arange(N) / N


def chain(radial: np.ndarray, centre=(0.3, -0.2)) -> np.ndarray:
    radius = 5.0 + radial
    return np.column_stack((radius * np.cos(ANGLE), radius * np.sin(ANGLE))) + np.asarray(centre)


@pytest.mark.parametrize("mode", [2, 7, N // 2 - 1])
def test_the_amplitude_bound_is_reached_by_a_pure_mode(mode):
    spectrum = ChainSpectrum(chain(0.01 * np.cos(mode * ANGLE + 0.4)))
    assert spectrum.amplitude_bound == pytest.approx(spectrum.dominant.amplitude, rel=1e-3)
    assert spectrum.dominant.mode == mode


def test_the_amplitude_bound_bounds_every_mode():
    rng = np.random.default_rng(3)
    for k in range(20):
        spectrum = ChainSpectrum(chain(rng.normal(scale=10.0 ** -rng.uniform(1, 6), size=N)))
        amplitudes = mode_amplitudes(spectrum.power, N)
        assert amplitudes[2:].max() <= spectrum.amplitude_bound * (1 + 1e-12)
    zigzag = ChainSpectrum(chain(0.01 * np.cos(N // 2 * ANGLE)))  # amplitude |u_n| at n = N/2
    assert zigzag.dominant.mode == N // 2 and zigzag.amplitude_bound >= zigzag.dominant.amplitude


def test_the_transform_is_made_only_when_read_and_only_once():
    spectrum = ChainSpectrum(chain(0.01 * np.cos(5 * ANGLE)))
    spectrum.amplitude_bound  # no transform needed
    assert "coefficients" not in vars(spectrum) and "power" not in vars(spectrum)
    power = spectrum.power
    assert spectrum.power is power and spectrum.dominant is spectrum.dominant
    u, _ = radial_displacement(chain(0.01 * np.cos(5 * ANGLE)))
    np.testing.assert_allclose(power, np.abs(np.fft.rfft(u) / N) ** 2, rtol=1e-12, atol=1e-30)


def test_state_spectra_share_one_analysis_per_chain():
    positions = np.vstack((chain(0.01 * np.cos(9 * ANGLE)), chain(0.002 * np.cos(4 * ANGLE) - 0.3)))
    spectra = StateSpectra(positions)
    assert spectra.analysis("outer") is spectra.analysis("outer")
    assert spectra.of("outer")[0].mode == 9 and spectra.of("inner")[0].mode == 4
    assert spectra.defect("outer") == pytest.approx(0.0, abs=1e-6)  # one wavelength all round


def test_the_detector_transforms_nothing_below_the_threshold():
    from mdwrinkle.detect.events import EventDetector
    from mdwrinkle.config.schema import default_system

    system = default_system()
    detector = EventDetector(system)
    from mdwrinkle.model.geometry import initial_positions

    positions = initial_positions(system.model)
    outer = StateSpectra(positions).analysis("outer")
    assert detector.detect(positions, 0.01, 20, system.model.a2_at(0.01), outer_spectrum=outer) == []
    assert "power" not in vars(outer)  # a circle: no mode can be near the threshold


def test_analyses_made_together_equal_those_made_one_by_one():
    from mdwrinkle.detect.spectra import defect_measures, transform_together

    rng = np.random.default_rng(5)
    chains = [chain(0.01 * np.cos(m * ANGLE + 0.3 * np.sin(3 * ANGLE)) + 1e-3 * rng.normal(size=N))
              for m in (3, 8, 13, 20)]
    alone = [ChainSpectrum(c) for c in chains]
    together = [ChainSpectrum(c) for c in chains]
    together[1].power  # one transformed already: kept as it is
    transform_together(together)
    for one, many in zip(alone, together):
        np.testing.assert_allclose(many.coefficients, one.coefficients, rtol=0, atol=1e-15)
    defects = defect_measures(together)
    np.testing.assert_allclose(defects, [one.defect() for one in alone], rtol=1e-12)
    assert defects[0] > 0.3 > 0.1 > defects[3]  # frequency modulation weighs more on long waves
    assert defect_measures([]).shape == (0,)


@pytest.mark.parametrize("n", [16, 17, 200])
def test_analytic_signal_is_scipys(n):
    from scipy.signal import hilbert

    u = np.random.default_rng(n).standard_normal(n)
    np.testing.assert_allclose(analytic_signal(u), hilbert(u), rtol=0, atol=1e-13)
