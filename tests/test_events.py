"""Event detectors and spectral measures on constructed configurations with known answers."""

import numpy as np
import pytest

from mdwrinkle.config.schema import EventParameters
from mdwrinkle.detect.events import OnsetCriteria, chains_cross, first_generation, second_generation
from mdwrinkle.detect.spectra import defect_measure, dominant_mode, local_mode_number, power_spectrum

N = 240
PHI = 2 * np.pi * np.arange(N) / N


def chain(radial, radius=15.0, centre=(0.3, -0.2)):
    r = radius + radial
    return np.column_stack((r * np.cos(PHI), r * np.sin(PHI))) + np.array(centre)


def rings(outer_radial, inner_radial=None, gap=0.3):
    inner_radial = outer_radial if inner_radial is None else inner_radial
    return np.vstack((chain(outer_radial, 15.0 + gap), chain(inner_radial, 15.0)))


CRITERIA = OnsetCriteria(threshold=3e-3)


def test_power_spectrum_normalization_gives_the_amplitude_back():
    peak, power = dominant_mode(chain(0.02 * np.cos(27 * PHI + 0.4)))
    assert peak.mode == 27
    assert peak.amplitude == pytest.approx(0.02, rel=1e-3)  # centroid radius, not exact cosine
    assert peak.wavelength == pytest.approx(2 * np.pi * 15.0 / 27, rel=1e-3)
    u = np.cos(2 * np.pi * 5 * np.arange(64) / 64)
    assert power_spectrum(u)[5] == pytest.approx(0.25)


def test_zigzag_mode_amplitude():
    peak, _ = dominant_mode(chain(0.01 * (-1.0) ** np.arange(N)))
    assert peak.mode == N // 2 and peak.amplitude == pytest.approx(0.01, rel=1e-3)


@pytest.mark.parametrize("amplitude, expected", [(1e-2, True), (1e-3, False)])
def test_first_generation_fires_above_the_threshold_only(amplitude, expected):
    peak, _ = dominant_mode(chain(amplitude * np.cos(40 * PHI)))
    assert first_generation(peak, CRITERIA) is expected and peak.mode == 40


def test_uniform_shrink_and_translation_are_not_wrinkles():
    peak, _ = dominant_mode(chain(np.zeros(N), radius=14.0, centre=(3.0, 1.0)))
    assert not first_generation(peak, CRITERIA)


def test_second_generation_needs_a_longer_wave_that_overtakes_the_first():
    first = 0.02 * np.cos(40 * PHI)
    assert second_generation(chain(first), 40, CRITERIA) is None
    weak_long = first + 0.01 * np.cos(12 * PHI)
    assert second_generation(chain(weak_long), 40, CRITERIA) is None
    strong_long = first + 0.05 * np.cos(12 * PHI)
    found = second_generation(chain(strong_long), 40, CRITERIA)
    assert found is not None and found.mode == 12
    # a neighbour of the first generation is not a second generation (mode gap)
    assert second_generation(chain(first + 0.05 * np.cos(36 * PHI)), 40, CRITERIA) is None


def test_chains_cross_detects_a_particle_pushed_through():
    positions = rings(0.05 * np.cos(30 * PHI))
    assert not chains_cross(positions) and not chains_cross(positions, window=3)
    crossed = positions.copy()
    crossed[N + 10] *= (15.3 + 0.2) / 15.0  # inner particle 10 beyond the outer chain
    assert chains_cross(crossed) and chains_cross(crossed, window=3)


def test_a_crossing_far_from_the_rungs_is_seen_by_the_default_all_pairs_check():
    """A ring collapsed across: inner particle 0 pushed out beyond the opposite side of the
    outer chain.  Its two segments cross outer segments about N / 2 indices away: the
    windowed check misses it, the default (events.crossing_window = 0: every pair) sees it."""
    positions = rings(0.05 * np.cos(30 * PHI))
    far = positions.copy()
    far[N] = positions[N // 2] * 1.03   # beyond the outer chain, on the far side
    assert not chains_cross(positions)
    assert chains_cross(far) and not chains_cross(far, window=3)
    assert EventParameters().crossing_window == 0


def test_crossing_window_agrees_with_the_full_check_on_wrinkled_rings():
    rng = np.random.default_rng(2)
    for _ in range(20):
        outer = 0.2 * np.cos(25 * PHI + rng.uniform(0, 6))
        positions = rings(outer, outer + rng.normal(scale=0.15, size=N))
        assert chains_cross(positions, window=3) == chains_cross(positions)


def test_local_mode_number_of_a_uniform_pattern():
    local = local_mode_number(chain(0.01 * np.cos(30 * PHI)))
    assert np.allclose(local, 30, atol=1e-6)
    assert defect_measure(chain(0.01 * np.cos(30 * PHI))) < 1e-6


def test_defect_measure_sees_segments_of_other_wavelengths():
    """Fig. 3(b): segments of the optimal wavelength separated by a region of another."""
    phase = np.where(PHI < np.pi, 30 * PHI, 30 * np.pi + 18 * (PHI - np.pi))  # 30 then 18 per turn
    phase = phase * (24.0 * 2 * np.pi) / phase[-1] / (1 + 1 / N)  # close the ring: 24 waves
    mixed = defect_measure(chain(0.01 * np.cos(phase)))
    uniform = defect_measure(chain(0.01 * np.cos(24 * PHI)))
    assert mixed > 0.1 > 1e3 * uniform


def test_circle_shortcut_never_hides_a_crossing():
    """chains_cross's O(N) early exit against a brute-force test of every segment pair."""
    from mdwrinkle.detect.events import _segments_cross

    rng = np.random.default_rng(5)
    for trial in range(40):
        amplitude = rng.uniform(0.0, 0.4)
        outer = amplitude * np.cos(rng.integers(2, 40) * PHI + rng.uniform(0, 6))
        positions = rings(outer, outer + rng.normal(scale=rng.uniform(0.01, 0.3), size=N))
        o, i = positions[:N], positions[N:]
        brute = any(
            _segments_cross(i, np.roll(i, -1, axis=0), np.roll(o, -k, axis=0), np.roll(o, -k - 1, axis=0)).any()
            for k in range(N))
        assert chains_cross(positions) == brute


def test_a_peak_hopping_inside_the_first_band_is_no_second_generation():
    """Under dynamics the first generation is a band of modes (here 70..110 at its onset);
    its peak hopping from 95 to 71 stays the first generation, a longer wave does not."""
    from mdwrinkle.detect.events import EventDetector, band_edges
    from mdwrinkle.config.schema import system_from_dict

    system = system_from_dict({"model": {"N": N, "R0": 15.0, "a3": 0.3}})
    detector = EventDetector(system)
    band = sum(np.exp(-((n - 95) / 12.0) ** 2) * np.cos(n * PHI + 0.3 * n) for n in range(60, 121))
    onset = rings(0.004 * band)  # peak mode amplitude 0.004 > 0.01 a3
    assert detector.detect(onset, 0.10, 1, 1.0) == ["first_generation"]
    lo, hi = band_edges(dominant_mode(onset[:N])[1], N, detector.events["first_generation"]["mode"], 0.1)
    assert detector.band_edge == lo and lo < 80 < 100 < hi
    hopped = rings(0.001 * band + 0.02 * np.cos(71 * PHI))
    assert detector.detect(hopped, 0.11, 2, 1.0) == []
    longer = rings(0.001 * band + 0.02 * np.cos(71 * PHI) + 0.05 * np.cos(20 * PHI))
    assert detector.detect(longer, 0.12, 3, 1.0) == ["second_generation"]
    assert detector.events["second_generation"]["mode"] == 20
    assert detector.events["second_generation"]["first_generation_life"] == pytest.approx(0.02)


def test_turning_number_tells_a_ring_from_a_coil():
    from mdwrinkle.detect.events import broken, turning_number

    assert turning_number(chain(np.zeros(N))) == 1
    assert turning_number(chain(np.zeros(N))[::-1]) == -1
    assert turning_number(chain(0.02 * np.cos(40 * PHI))) == 1
    coil = np.column_stack((np.cos(4 * PHI), np.sin(4 * PHI))) * (3.0 + 0.01 * PHI)[:, None]
    assert turning_number(coil) == 4
    # both rings coiled four times, radial rungs: no crossing, but no ring either
    inner = np.column_stack((np.cos(4 * PHI), np.sin(4 * PHI))) * (2.7 + 0.01 * PHI)[:, None]
    coiled = np.vstack((coil, inner))
    assert broken(coiled, window=3) == "winding"
    assert broken(rings(0.02 * np.cos(40 * PHI))) is None


def test_a_breakdown_without_a_first_generation_records_both():
    from mdwrinkle.detect.events import EventDetector
    from mdwrinkle.config.schema import system_from_dict

    detector = EventDetector(system_from_dict({"model": {"N": N, "R0": 15.0, "a3": 0.3}}))
    coil = np.column_stack((np.cos(4 * PHI), np.sin(4 * PHI))) * (3.0 + 0.01 * PHI)[:, None]
    inner = np.column_stack((np.cos(4 * PHI), np.sin(4 * PHI))) * (2.7 + 0.01 * PHI)[:, None]
    fired = detector.detect(np.vstack((coil, inner)), 0.12, 7, 1.0)
    assert fired == ["first_generation", "breakdown"]
    assert detector.events["first_generation"]["at_breakdown"] is True
    assert detector.events["breakdown"]["kind"] == "winding"
