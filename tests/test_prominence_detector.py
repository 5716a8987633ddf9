"""The paper's detector (``events.detector = "prominence"``): pronounced and sudden peaks.

Constructed spectra with known answers (a prominent residue that jumps and
falls back, a band that grows in every interval, a long wave that takes over),
the spectra every event records, and a small paper_cg run whose incomplete
relaxation leaves a residue far more prominent than the threshold on a circle
that is linearly stable throughout: no event may fire there.
"""

import json

import numpy as np
import pytest

from mdwrinkle.detect.events import EventDetector, prominence_of, rose_suddenly
from mdwrinkle.config.schema import default_system
from mdwrinkle.runner.shrink_run import ShrinkRun

N = 240
PHI = 2 * np.pi * np.arange(N) / N
BACKGROUND = np.random.default_rng(5).normal(scale=1e-9, size=N)  # round-off floor of every mode


def rings(modes: dict[int, float]):
    """Concentric rings whose outer radius carries ``A_n cos(n phi)`` for each ``n: A_n``."""
    radial = BACKGROUND + sum(a * np.cos(n * PHI + 0.3 * n) for n, a in modes.items())
    outer = (15.3 + radial)[:, None] * np.column_stack((np.cos(PHI), np.sin(PHI)))
    inner = (15.0 + radial)[:, None] * np.column_stack((np.cos(PHI), np.sin(PHI)))
    return np.vstack((outer, inner))


def detector(kind="prominence", **events):
    """A detector whose interval is one step (rise_interval = delta), looking from the start."""
    system = default_system().replace(model={"N": N, "R0": 15.0, "a3": 0.3},
                                      protocol={"delta": 1e-4},
                                      events={"detector": kind, "rise_interval": 1e-4,
                                              "prominence_from": 0.0, **events})
    return EventDetector(system)


def feed(det, states):
    """detect() each state in turn; {event: index of the state where it fired}."""
    fired = {}
    for step, modes in enumerate(states, start=1):
        for name in det.detect(rings(modes), 1e-4 * step, step, 0.4):
            fired[name] = step
    return fired


def test_prominence_and_suddenness_measures():
    power = np.full(20, 1e-10)
    power[7] = 1e-4
    assert prominence_of(power, 7) == pytest.approx(1e6)
    assert rose_suddenly([1.0, 3.0, 9.0, 27.0], 3.0)
    assert not rose_suddenly([1.0, 30.0, 3.0, 27.0], 3.0)  # a jump that falls back
    assert not rose_suddenly([1.0], 3.0)


def test_a_prominent_residue_that_jumps_and_falls_back_fires_nothing():
    # amplitude 1e-5 at n = 6..8 over a 1e-9 floor (prominence ~1e8), its power
    # jumping x40 and falling back, its mode wandering: paper_cg's residue
    amplitudes = [1e-6, 6e-6, 1e-6, 6e-6, 2e-6, 1.2e-5, 2e-6, 1.2e-5] * 3
    states = [{6 + (k // 5) % 3: a} for k, a in enumerate(amplitudes)]
    det = detector()
    assert feed(det, states) == {}
    _, last_power = det.history.before(10 ** 9)  # the last state's spectrum
    assert prominence_of(last_power, 7) > 1e6 * det.criteria.prominence


def test_a_band_growing_in_every_interval_fires_at_its_fourth_rise():
    growth = [1e-7 * 2.0 ** k for k in range(8)]  # power x4 per interval
    states = [{40: a, 7: 3e-7} for a in growth]  # beside a steady residue
    fired = feed(det := detector(), states)
    # the band leads the steady residue from state 3 on; state 5 is the first with 4 intervals behind it
    assert fired == {"first_generation": 5}
    event = det.events["first_generation"]
    assert event["mode"] == 40 and event["detector"] == "prominence"
    before, after = np.array(event["spectrum_before"]), np.array(event["spectrum_after"])
    assert event["power_ratio"] == pytest.approx(after[40] / before[40], rel=1e-12)
    assert event["power_ratio"] == pytest.approx(4.0, rel=1e-3)
    # the amplitude detector sees nothing of it: 1.6e-6 is far below 0.01 a3
    assert feed(detector("amplitude"), states) == {}
    # nor does the prominence rule before prominence_from (the start's relaxation)
    assert feed(detector(prominence_from=1e-4 * len(states) + 1e-9), states) == {}
    assert feed(detector(prominence_from=1e-4 * 6), states) == {"first_generation": 6}


def test_a_long_wave_that_takes_over_suddenly_is_the_second_generation():
    states = [{40: 1e-7 * 2.0 ** k} for k in range(6)]  # first generation at state 5
    # a long wave grows under the band (x9 per interval in power), then takes over in one interval
    states += [{40: 3.2e-6, 12: a} for a in (1e-8, 3e-8, 1e-7, 3e-7, 1e-6, 1e-3)]
    det = detector()
    fired = feed(det, states)
    assert fired == {"first_generation": 5, "second_generation": 12}
    event = det.events["second_generation"]
    assert event["mode"] == 12 and event["peak_mode_before"] == 40
    # the inset's ratio: the long wave's power after over the first generation's peak before
    assert event["power_ratio"] == pytest.approx((1e-3 / 3.2e-6) ** 2, rel=1e-3)


def small_residue_run(tmp_path, max_strain=0.015, **events):
    system = default_system().replace(
        model={"N": 64, "R0": 5.0, "J": 0.02, "V1": 50.0, "V2": 2.0, "V3": 1.0, "bending": "bond"},
        protocol={"kind": "paper_cg", "delta": 1e-5, "max_strain": max_strain, "report_every": 100,
                  "checkpoint_every": 100_000, "trajectory_every": 100_000},
        events={"detector": "prominence", "prominence_from": 0.0, **events})
    summary = ShrinkRun(system, tmp_path).run()
    with np.load(tmp_path / "spectra.npz") as data:
        outer = data["outer"]
    return summary, outer


def test_paper_cg_residue_on_a_stable_circle_is_no_wrinkle(tmp_path):
    """The suddenness rule alone (looking from s = 0, no prominence_from guard)."""
    summary, outer = small_residue_run(tmp_path)
    assert summary["linear_stability"]["onset_strain"] is None  # stable up to max_strain
    shape = outer[:, 2:]
    prominence = shape.max(axis=1) / np.median(shape, axis=1)
    threshold = summary["parameters"]["events"]["prominence"]
    assert prominence.max() > 1e4 * threshold  # the residue stands out far above the threshold
    jumps = shape.max(axis=1)[1:] / shape.max(axis=1)[:-1]
    assert jumps.max() > summary["parameters"]["events"]["rise_factor"]  # and jumps by more than it
    assert summary["first_generation"] is None and summary["breakdown"] is None
    # without the suddenness rule (rise_factor just above 1, one interval) it would fire
    loose, _ = small_residue_run(tmp_path / "loose", 0.004, rise_factor=1.0001, rise_reports=1)
    assert loose["first_generation"] is not None
    assert json.loads((tmp_path / "loose" / "summary.json").read_text())[
        "events"]["first_generation"]["detector"] == "prominence"
