"""The cheap proof of intact rings (mdwrinkle/intact.py) against the full checks.

The proof may only say "intact" where the full checks (every segment pair,
turning numbers) say so; it must say it for ordinary rings (else it saves
nothing); and a state within the tolerated displacement of a proved one is
intact, also when the moves are chosen to break it.
"""

import numpy as np
import pytest

from mdwrinkle.detect.events import broken, chains_cross, turning_numbers
from mdwrinkle.model.geometry import initial_positions
from mdwrinkle.detect.intact import SAFETY, IntactCertificate, intact_margins
from mdwrinkle.config.schema import default_system

MODEL = default_system().model  # N = 200, R0 = 15, a3 = 0.3: the rings of the default run
N = MODEL.N


def full_checks_say_intact(positions: np.ndarray) -> bool:
    """The answer of the full checks alone: no pair of segments crosses, both turning numbers +-1."""
    return (not chains_cross(positions, window=None)
            and bool(np.all(np.abs(turning_numbers(positions.reshape(2, -1, 2))) == 1)))


def wrinkled(amplitude: float, mode: int = 40, seed: int = 0, noise: float = 0.0) -> np.ndarray:
    """The stress-free rings with the outer chain wrinkled radially, plus Gaussian noise."""
    positions = initial_positions(MODEL)
    angle = np.arctan2(positions[:N, 1], positions[:N, 0])
    positions[:N] *= (1.0 + amplitude * np.cos(mode * angle) / (MODEL.R0 + MODEL.a3))[:, None]
    return positions + np.random.default_rng(seed).normal(scale=noise, size=positions.shape)


def crossed(positions: np.ndarray, particle: int = 17) -> np.ndarray:
    """Inner particle ``particle`` pushed out through the outer chain."""
    out = positions.copy()
    out[N + particle] *= (MODEL.R0 + 2.0 * MODEL.a3) / MODEL.R0
    return out


def coiled() -> np.ndarray:
    """Both chains winding twice around the centre: no crossing between them, turning number 2."""
    positions = initial_positions(MODEL)
    angle = 4.0 * np.pi * np.arange(N) / N
    for chain, radius in ((0, MODEL.R0 + MODEL.a3), (1, MODEL.R0)):
        positions[chain * N:(chain + 1) * N] = radius * np.column_stack((np.cos(angle), np.sin(angle)))
    return positions


def test_ordinary_rings_are_proved_intact():
    for amplitude in (0.0, 0.01, 0.05, 0.1):
        positions = wrinkled(amplitude, noise=1e-3)
        assert full_checks_say_intact(positions)
        assert intact_margins(positions) is not None, amplitude


@pytest.mark.parametrize("positions", [crossed(wrinkled(0.0)), crossed(wrinkled(0.1), 3), coiled(),
                                       wrinkled(0.0)[::-1].copy()],
                         ids=["crossed", "crossed wrinkled", "coiled", "reversed order"])
def test_what_the_proof_refuses(positions):
    # the crossed and coiled rings are broken; the reversed rings (clockwise) are not, but
    # the proof is for counter-clockwise chains only: the full checks decide them
    assert intact_margins(positions) is None
    certificate = IntactCertificate()
    assert not certificate.holds(positions)
    assert (broken(positions) is None) == full_checks_say_intact(positions)


def test_the_proof_never_contradicts_the_full_checks():
    """Rings wrinkled ever more strongly, with noise, to folds that cross: wherever the
    proof answers, the full checks agree; and the proof answers for most."""
    answered = 0
    for k, amplitude in enumerate(np.linspace(0.0, 0.6, 25)):
        positions = wrinkled(amplitude, mode=30, seed=k, noise=0.02)
        if intact_margins(positions) is not None:
            answered += 1
            assert full_checks_say_intact(positions), amplitude
    assert 5 <= answered < 25  # it decides the mild ones, not the folds


def adversarial_moves(positions: np.ndarray, size: float) -> list[np.ndarray]:
    """Displacements of at most ``size`` per particle that push towards a breakdown: every
    inner particle outwards and every outer one inwards; neighbours moved apart along
    the chains, or together; and random directions."""
    radial = positions / np.linalg.norm(positions, axis=1)[:, None]
    tangent = np.column_stack((-radial[:, 1], radial[:, 0]))
    towards = np.vstack((-radial[:N], radial[N:]))
    alternating = tangent * np.where(np.arange(2 * N) % 2, 1.0, -1.0)[:, None]
    random = np.random.default_rng(7).normal(size=positions.shape)
    random /= np.linalg.norm(random, axis=1)[:, None]
    return [size * move for move in (towards, alternating, -alternating, random)]


@pytest.mark.parametrize("amplitude", [0.0, 0.05, 0.15])
def test_moves_within_the_tolerance_keep_the_rings_intact(amplitude):
    start = wrinkled(amplitude, noise=1e-3)
    margins = intact_margins(start)
    tolerance = margins.tolerated_displacement()
    assert tolerance > 0.0
    for move in adversarial_moves(start, 0.999 * tolerance):
        assert full_checks_say_intact(start + move)
        certificate = IntactCertificate()
        assert certificate.holds(start)
        assert certificate.holds(start + SAFETY * move)  # within what it uses: proved without a recheck


def test_the_tolerance_is_of_the_size_of_the_smallest_breaking_move():
    """One particle moved by a little more than the gap between the chains breaks the rings;
    the tolerance is below that gap, and not so far below that the proof is seldom reused."""
    start = wrinkled(0.0)
    tolerance = intact_margins(start).tolerated_displacement()
    gap = MODEL.a3  # the rungs' rest length: what separates the chains
    assert not full_checks_say_intact(crossed(start))  # inner particle moved out by 2 a3
    assert gap / 10 < tolerance < gap


def test_the_certificate_rechecks_a_state_that_moved_too_far():
    start = wrinkled(0.05)
    certificate = IntactCertificate()
    assert certificate.holds(start)
    reference, tolerance = certificate.reference.copy(), np.sqrt(certificate.tolerance_sq)
    broken_state = crossed(start)  # one particle moved by a3 = 0.3: far beyond the tolerance
    assert np.max(np.linalg.norm(broken_state - reference, axis=1)) > tolerance
    assert not certificate.holds(broken_state) and certificate.reference is None
    assert not certificate.holds(np.full_like(start, np.nan))
    assert certificate.holds(start)  # and proves the rings again once they are intact


def test_a_run_finds_the_same_events_with_and_without_the_proof(tmp_path, monkeypatch):
    """The default system to its breakdown (337 looks): the proof answers at most looks,
    and the events are those of the full checks at every look, to the last digit."""
    from mdwrinkle.detect import events as events_module
    from mdwrinkle.runner.shrink_run import ShrinkRun

    system = default_system()
    proved = ShrinkRun(system, tmp_path / "proved")
    proved.run()
    monkeypatch.setattr(events_module.IntactCertificate, "holds", lambda self, positions: False)
    monkeypatch.setattr(events_module, "intact_margins", lambda positions: None)  # inside broken()
    checked = ShrinkRun(system, tmp_path / "checked")
    checked.run()
    assert set(proved.detector.events) == set(checked.detector.events) == {"first_generation",
                                                                            "breakdown"}
    for name, record in proved.detector.events.items():
        assert record == checked.detector.events[name], name
