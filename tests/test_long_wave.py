"""The long-wave detector (mdwrinkle.detect.long_wave) on constructed shapes: an extended
low mode is a second generation, a localized fold of the same ring is a fold, and the
participation ratio has its known values."""

import numpy as np
import pytest

from mdwrinkle.detect import long_wave
from mdwrinkle.detect.events import EventDetector
from mdwrinkle.config.schema import system_from_dict

N, R = 200, 15.0


def ring_with(u: np.ndarray) -> np.ndarray:
    """An outer chain of N particles at radius R + u_i."""
    phi = 2.0 * np.pi * np.arange(len(u)) / len(u)
    return np.column_stack(((R + u) * np.cos(phi), (R + u) * np.sin(phi)))


def cosine(n: int, amplitude: float = 0.3) -> np.ndarray:
    return amplitude * np.cos(2.0 * np.pi * n * np.arange(N) / N)


def fold(width: float, depth: float = 1.0) -> np.ndarray:
    """A single inward kink: a Gaussian dent ``width`` particles wide at particle N / 3."""
    i = np.arange(N)
    return -depth * np.exp(-0.5 * ((i - N / 3) / width) ** 2)


def test_participation_ratio_has_its_known_values():
    assert long_wave.participation_ratio(ring_with(cosine(5))) == pytest.approx(2.0 / 3.0, rel=1e-9)
    assert long_wave.participation_ratio(ring_with(cosine(44))) == pytest.approx(2.0 / 3.0, rel=1e-9)
    # one particle displaced: 1/N once the uniform part (n = 0, 1) is removed, to O(1/N)
    spike = np.zeros(N)
    spike[7] = 0.1
    assert long_wave.participation_ratio(ring_with(spike)) < 3.0 / N
    assert long_wave.participation_ratio(ring_with(np.zeros(N))) == 0.0
    # the radius and the centre do not count
    shifted = ring_with(cosine(5)) + np.array([0.7, -0.2])
    assert long_wave.participation_ratio(shifted) == pytest.approx(2.0 / 3.0, rel=1e-3)


def test_an_extended_low_mode_is_a_second_generation():
    outer = ring_with(cosine(5, 0.5) + cosine(44, 0.01))
    verdict = long_wave.classify(outer, first_mode=44, mode_gap=0.2)
    assert verdict.kind == "second_generation"
    assert verdict.mode == 5 and verdict.amplitude == pytest.approx(0.5, rel=1e-6)
    assert verdict.participation_ratio >= long_wave.PR_THRESHOLD


def test_a_localized_fold_is_a_fold():
    outer = ring_with(fold(width=3.0) + cosine(44, 0.01))
    verdict = long_wave.classify(outer, first_mode=44, mode_gap=0.2)
    assert verdict.kind == "fold"
    assert verdict.mode <= 35
    assert verdict.participation_ratio < 0.1  # the finite rate's folds: PR ~ 0.06


def test_a_patch_of_wrinkles_is_below_the_threshold_and_the_threshold_is_the_callers():
    """A cosine of n = 5 under a Gaussian envelope of width N / 8: PR 0.21."""
    i = np.arange(N)
    patch = cosine(5, 0.5) * np.exp(-0.5 * ((i - N / 2) / (N / 8)) ** 2)
    pr = long_wave.participation_ratio(ring_with(patch))
    assert 0.15 < pr < long_wave.PR_THRESHOLD
    assert long_wave.classify(ring_with(patch), 44).kind == "fold"
    assert long_wave.classify(ring_with(patch), 44, pr_threshold=0.9 * pr).kind == "second_generation"


def test_no_long_wave_without_an_allowed_mode_or_a_shape():
    assert long_wave.classify(ring_with(cosine(2)), first_mode=2) is None  # 0.8 * 2 < 2
    assert long_wave.classify(ring_with(np.zeros(N)), first_mode=44) is None
    with pytest.raises(ValueError, match=r"^mode_gap: got 1.0; accepted: 0 <= mode_gap < 1$"):
        long_wave.classify(ring_with(cosine(5)), 44, mode_gap=1.0)
    with pytest.raises(ValueError, match=r"^pr_threshold: got 0.0; accepted"):
        long_wave.classify(ring_with(cosine(5)), 44, pr_threshold=0.0)


@pytest.mark.parametrize("second, pattern", [(cosine(5, 0.5), "extended"), (fold(3.0), "fold")])
def test_the_events_record_the_pattern_of_a_second_generation(second, pattern):
    """The amplitude detector fires a second generation on both; the record says which."""
    system = system_from_dict({"model": {"N": N, "R0": R}})
    detector = EventDetector(system)
    inner = lambda outer: outer * (R - system.model.a3) / R  # noqa: E731
    states = [ring_with(cosine(44, 0.2)), ring_with(cosine(44, 0.01) + second)]
    for step, outer in enumerate(states, start=1):
        detector.detect(np.vstack((outer, inner(outer))), 0.1 + 1e-3 * step, step, 1.0)
    record = detector.events["second_generation"]
    assert record["pattern"] == pattern
    assert record["participation_ratio"] == pytest.approx(long_wave.participation_ratio(states[1]), rel=1e-12)
