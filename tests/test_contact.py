"""Contact and crossing of the chains (mdwrinkle.detect.contact) on constructed states
whose answer is known."""

import numpy as np
import pytest

from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.detect.contact import (chain_gap, contact_or_crossing, excluded_volume_gap,
                                      inverted_rungs, segment_distances)
from mdwrinkle.model.geometry import ring

N = 24


def rings(outer=2.8, inner=2.5):
    return np.vstack((ring(outer, N), ring(inner, N)))


def model(extra=None):
    table = {"N": N, "R0": 2.5, "a3": 0.3}
    if extra:
        table["extra"] = extra
    return system_from_dict({"model": table}).model


def test_segment_distance_clamps_to_the_ends():
    start, end = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    points = np.array([[0.5, 2.0], [-3.0, 4.0], [4.0, 0.0]])
    assert segment_distances(points, start, end) == pytest.approx([2.0, 5.0, 3.0])


def test_concentric_rings_are_apart_by_the_inner_rings_distance_to_the_outer_chords():
    x = rings()
    # an inner particle's foot on the outer chord that starts above it (the chords of both
    # rings are parallel there, cos(pi/N) off the radius)
    assert chain_gap(x) == pytest.approx((2.8 - 2.5) * np.cos(np.pi / N))
    assert inverted_rungs(x).size == 0
    assert contact_or_crossing(model(), x) == (None, "")


def test_an_inner_particle_pushed_out_is_an_inverted_rung_and_a_crossing():
    x = rings()
    x[N + 5] *= 3.0 / 2.5  # beyond the outer ring
    assert list(inverted_rungs(x)) == [5]
    assert contact_or_crossing(model(), x)[0] == "crossing"
    assert chain_gap(x) < 0.2


def test_contact_needs_the_excluded_volume_and_its_range():
    sigma = 0.15
    wca = {"excluded_volume": {"sigma": sigma, "window": 3}}
    near = rings(outer=2.5 + 0.9 * 2 ** (1 / 6) * sigma / np.cos(np.pi / N))  # inside the range
    far = rings(outer=2.5 + 1.1 * 2 ** (1 / 6) * sigma / np.cos(np.pi / N))
    assert excluded_volume_gap(model(), near) is None
    assert contact_or_crossing(model(), near) == (None, "")
    assert excluded_volume_gap(model(wca), near) == pytest.approx(chain_gap(near))
    assert contact_or_crossing(model(wca), near)[0] == "contact"
    assert contact_or_crossing(model(wca), far) == (None, "")


def test_the_gap_is_that_of_every_pair():
    """The pruned search of chain_gap against every particle-segment pair, on random states."""
    rng = np.random.default_rng(1)
    for _ in range(100):
        n = int(rng.integers(5, 40))
        x = rng.normal(size=(2 * n, 2)) * rng.uniform(0.1, 3.0)
        outer, inner = x[:n], x[n:]
        every = min(segment_distances(p[:, None, :], c[None, :, :], np.roll(c, -1, axis=0)[None, :, :]).min()
                    for p, c in ((inner, outer), (outer, inner)))
        assert chain_gap(x) == pytest.approx(every, rel=1e-12)
