"""The quasi-static stepper (mdwrinkle.protocols.quasistatic.stepper.QuasiStaticStepper):
its automatic tolerance, the circular branch its growing mode is read on, a state restored
that steps on bit for bit, and a strain it cannot reach refused."""

import numpy as np
import pytest

from helpers.systems import SMALL
from mdwrinkle.errors import ParameterError
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.protocols import make_stepper
from mdwrinkle.protocols.quasistatic.stepper import (
    PAPER_DELTA, TOLERANCE_FLOOR, QuasiStaticStepper, automatic_tolerance, on_circular_branch,
)
from mdwrinkle.theory.stability import circular_equilibrium


def noisy_start(system, seed):
    return initial_positions(system.model) + seeded_noise(2 * system.model.N, 1e-4, seed)


def test_the_tolerance_is_the_asked_one_or_tied_to_a_paper_sized_step():
    """An asked protocol.tolerance wins; else the force of a shrink of delta = 1e-5 on an
    inner particle times tolerance_factor, whatever delta, and never below the floor."""
    asked = SMALL.replace(protocol={"tolerance": 3e-6})
    assert automatic_tolerance(asked) == 3e-6
    m, p = SMALL.model, SMALL.protocol
    paper_step_force = 2.0 * m.V2 * PAPER_DELTA * m.a2_0
    assert paper_step_force * p.tolerance_factor > TOLERANCE_FLOOR  # the small system is above it
    assert automatic_tolerance(SMALL) == pytest.approx(p.tolerance_factor * paper_step_force, rel=1e-12)
    assert automatic_tolerance(SMALL.replace(protocol={"delta": 1e-2})) == automatic_tolerance(SMALL)
    fine = SMALL.replace(model={"N": 20_000})  # a2_0 ~ 1e-3: the bare value below the floor
    assert fine.protocol.tolerance_factor * 2.0 * fine.model.V2 * PAPER_DELTA * fine.model.a2_0 < TOLERANCE_FLOOR
    assert automatic_tolerance(fine) == TOLERANCE_FLOOR
    assert make_stepper(SMALL, initial_positions(SMALL.model)).tolerance == automatic_tolerance(SMALL)


def test_the_circular_branch_keeps_the_shape_at_the_equilibrium_radii():
    system = SMALL
    n = system.model.N
    wrinkled = noisy_start(system, seed=4) + np.array([0.5, -0.25])
    strain = 0.02
    on_branch = on_circular_branch(system, wrinkled, strain)
    for chain, radius in zip((slice(0, n), slice(n, 2 * n)), circular_equilibrium(system.model, strain)):
        centre = wrinkled[chain].mean(axis=0)
        np.testing.assert_allclose(on_branch[chain].mean(axis=0), centre, rtol=0, atol=1e-12)
        rel, rel_before = on_branch[chain] - centre, wrinkled[chain] - centre
        assert np.linalg.norm(rel, axis=1).mean() == pytest.approx(radius, rel=1e-12)
        # a scaling: every particle on its own ray from the centre, by one factor
        factor = np.linalg.norm(rel, axis=1) / np.linalg.norm(rel_before, axis=1)
        np.testing.assert_allclose(factor, factor[0], rtol=1e-12)
        cross = rel[:, 0] * rel_before[:, 1] - rel[:, 1] * rel_before[:, 0]
        np.testing.assert_allclose(cross, 0.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("minimizer", ["lbfgs", "newton"])
def test_a_restored_state_steps_on_bit_for_bit(minimizer):
    """state() then restore() into a stepper started elsewhere: the next (kicked) step is
    the same step, to the bit."""
    system = SMALL.replace(protocol={"minimizer": minimizer})
    original = make_stepper(system, noisy_start(system, seed=2))
    assert isinstance(original, QuasiStaticStepper)
    original.settle()
    for strain in (1e-3, 2e-3):
        original.advance(strain)
    saved = original.state()
    kick = seeded_noise(2 * system.model.N, 1e-4, seed=5, draw=3)
    expected = original.advance(3e-3, kick)
    assert expected.work >= 1  # the kick had to be relaxed: the minimizer ran
    fresh = make_stepper(system, noisy_start(system, seed=9))
    fresh.restore(saved)
    assert fresh.strain == 2e-3 and fresh.a2 == system.model.a2_at(2e-3)
    got = fresh.advance(3e-3, kick)
    assert got == expected
    np.testing.assert_array_equal(fresh.positions, original.positions)


def test_a_strain_with_no_inner_rest_length_left_is_refused():
    """Strain 1 leaves a2 = 0: refused (naming a2) before the rings move."""
    stepper = make_stepper(SMALL, noisy_start(SMALL, seed=3))
    stepper.advance(1e-3)
    before = stepper.positions.copy()
    with pytest.raises(ParameterError, match="a2"):
        stepper.advance(1.0)
    assert stepper.strain == 1e-3
    np.testing.assert_array_equal(stepper.positions, before)
