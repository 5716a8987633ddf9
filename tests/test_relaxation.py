"""The quasi-static step (mdwrinkle.protocols.quasistatic.relaxation): it lands on the closed-form
circular equilibrium, fails loudly when the limit cannot be met, and continues
bit for bit from a saved state."""

import numpy as np
import pytest

from mdwrinkle.model import reference
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.model.geometry import ring, seeded_noise
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer, breathe, breathing_factors
from mdwrinkle.theory.stability import circular_equilibrium, mode_eigenvalues

#: Small rings (the shape of helpers.systems.SMALL): fast, circle stable.
MODEL = ModelParameters(N=24, R0=3.0, J=0.5)
#: Reachable by OpenMM's L-BFGS here (it stalls near 1e-8 at N = 200).
TOLERANCE = 1e-7
STRAIN, DELTA = 0.02, 1e-3


def circle(model, strain):
    r1, r2 = circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


def radii(positions, n):
    """Mean distance of each chain from the common centre."""
    centred = positions - positions.mean(axis=0)
    distance = np.linalg.norm(centred, axis=1)
    return distance[:n].mean(), distance[n:].mean()


def radius_bound(model, strain, tolerance):
    """How far the radii of a state with RMS force <= tolerance can be from the circle.

    The mean radial force on a chain is at most its RMS force, at most
    sqrt(2) tolerance (the chain holds half the particles), so the
    uniform (n = 0) force on the 4 degrees of freedom of a cell is at most
    2 tolerance in norm; the n = 0 Hessian block maps radius errors to it,
    so they are at most 2 tolerance / (its lowest eigenvalue, the rotation
    removed).
    """
    return 2.0 * tolerance / mode_eigenvalues(model, strain)[0, 0]


def make_relaxer(strain=STRAIN, positions=None, **options):
    options = {"tolerance": TOLERANCE, "max_residual": 10 * TOLERANCE, "platform": "Reference", **options}
    start = circle(MODEL, strain) if positions is None else positions
    return QuasiStaticRelaxer(MODEL, start, MODEL.a2_at(strain), **options)


def test_breathing_maps_the_circle_onto_the_circle():
    factors = breathing_factors(MODEL, MODEL.a2_at(STRAIN), MODEL.a2_at(STRAIN + DELTA))
    shifted = circle(MODEL, STRAIN) + np.array([0.3, -0.2])  # where the rings drifted does not matter
    np.testing.assert_allclose(breathe(shifted, factors), circle(MODEL, STRAIN + DELTA) + [0.3, -0.2],
                               rtol=0, atol=1e-13)


def test_step_without_minimizer_lands_on_the_circular_equilibrium():
    relaxer = make_relaxer()
    report = relaxer.relax(MODEL.a2_at(STRAIN + DELTA))
    assert report.minimizer_calls == 0 and report.rms_force <= TOLERANCE
    expected = circular_equilibrium(MODEL, STRAIN + DELTA)
    np.testing.assert_allclose(radii(relaxer.current, MODEL.N), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("platform", ["Reference", "CPU"])
def test_minimized_step_lands_on_the_circular_equilibrium_within_the_tolerance_bound(platform):
    """With a small kick the minimizer must move the radii a whole step (the
    extrapolated guess is the unshrunk circle: no history) and relax the kick."""
    relaxer = make_relaxer(platform=platform)
    strain = STRAIN + DELTA
    kick = seeded_noise(2 * MODEL.N, 1e-4, seed=3)
    report = relaxer.relax(MODEL.a2_at(strain), kick=kick)
    assert report.minimizer_calls >= 1
    assert reference.rms_force(reference.forces(relaxer.current, MODEL, MODEL.a2_at(strain))) <= TOLERANCE
    error = np.subtract(radii(relaxer.current, MODEL.N), circular_equilibrium(MODEL, strain))
    bound = radius_bound(MODEL, strain, TOLERANCE)
    step = np.subtract(circular_equilibrium(MODEL, strain), circular_equilibrium(MODEL, STRAIN))
    assert np.linalg.norm(error) <= bound < 0.1 * np.linalg.norm(step)  # the bound is a sharp test


def test_unreachable_limit_raises_run_failure():
    relaxer = make_relaxer(tolerance=1e-15, max_residual=1e-14, max_iterations=20)
    before = relaxer.current.copy()
    with pytest.raises(RunFailure, match="above the limit"):
        relaxer.relax(MODEL.a2_at(STRAIN + DELTA), kick=seeded_noise(2 * MODEL.N, 1e-3, seed=1))
    np.testing.assert_array_equal(relaxer.current, before)
    # failed keeps where the minimizer stopped (the run loop looks there for crossed chains)
    assert relaxer.a2 == relaxer.rings.a2 == MODEL.a2_at(STRAIN + DELTA)
    assert np.max(np.abs(relaxer.failed - before)) > 1e-5


def test_nonpositive_rest_length_is_refused():
    with pytest.raises(ParameterError, match="a2"):
        make_relaxer().relax(0.0)


def advance(relaxer, steps, first_step=1, kick_at=()):
    """Shrink ``steps`` times (a kick at the steps in ``kick_at``); the reports."""
    reports = []
    for k in range(first_step, first_step + steps):
        kick = seeded_noise(2 * MODEL.N, 1e-4, seed=5, draw=k) if k in kick_at else None
        reports.append(relaxer.relax(MODEL.a2_at(STRAIN + k * DELTA), kick))
    return reports


@pytest.mark.parametrize("kick_next", [False, True], ids=["guess-accepted", "minimized"])
def test_state_restore_round_trip_gives_a_bitwise_identical_next_step(kick_next):
    noisy = circle(MODEL, STRAIN) + seeded_noise(2 * MODEL.N, 1e-4, seed=2)
    original = make_relaxer(positions=noisy)
    advance(original, 4, kick_at=(2,))
    saved = original.state()
    next_kick = (5,) if kick_next else ()
    expected = advance(original, 1, first_step=5, kick_at=next_kick)

    for relaxer in (original, make_relaxer(positions=circle(MODEL, 0.0))):  # same object, fresh context
        relaxer.restore(saved)
        got = advance(relaxer, 1, first_step=5, kick_at=next_kick)
        assert got == expected
        np.testing.assert_array_equal(relaxer.current, original.current)
        np.testing.assert_array_equal(relaxer.previous, original.previous)
    assert (expected[0].minimizer_calls > 0) == kick_next


def test_kick_keeps_the_shrink_response_for_the_next_guess():
    relaxer = make_relaxer(positions=circle(MODEL, STRAIN) + seeded_noise(2 * MODEL.N, 1e-4, seed=4))
    advance(relaxer, 2)
    response = relaxer.current - relaxer.previous
    advance(relaxer, 1, first_step=3, kick_at=(3,))
    np.testing.assert_allclose(relaxer.current - relaxer.previous, response, rtol=0, atol=1e-15)


def test_rings_property_holds_the_current_state():
    """After steps that never touched OpenMM the context is brought up to date on access."""
    relaxer = make_relaxer()
    reports = advance(relaxer, 3)
    assert all(r.minimizer_calls == 0 for r in reports)
    rings = relaxer.rings
    assert rings.a2 == relaxer.a2 == MODEL.a2_at(STRAIN + 3 * DELTA)
    np.testing.assert_array_equal(rings.positions(), relaxer.current)
    expected = reference.energy_terms(relaxer.current, MODEL, relaxer.a2)
    for term, value in rings.energy_terms().items():
        assert value == pytest.approx(expected[term], rel=1e-9, abs=1e-12)
