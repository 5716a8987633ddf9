"""The paper's relaxation as a stepper (mdwrinkle.protocols.paper_cg.stepper.PaperCGStepper):
a loose ftol warned about, a state restored that steps on bit for bit, a step at itmax
that stops the run where the CG stopped."""

import numpy as np
import pytest

from helpers.scenarios import TINY, merged, system_warnings
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.errors import RunFailure
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.protocols import make_stepper
from mdwrinkle.protocols.paper_cg.stepper import PaperCGStepper
from mdwrinkle.runner.shrink_run import run_shrink


def paper_cg(**protocol):
    """TINY (N = 16) under paper_cg on the Reference platform."""
    return system_from_dict(merged(TINY, protocol={"kind": "paper_cg", "platform": "Reference",
                                                   **protocol}))


def noisy_start(system, seed=1):
    """The stress-free rings with noise the CG has to relax."""
    return initial_positions(system.model) + seeded_noise(2 * system.model.N, 1e-3, seed)


def test_a_loose_ftol_is_warned_about_and_does_not_relax(tmp_path):
    """Scenario 'paper_cg with ftol = 1: one iteration per step, a residual of 0.02,
    completed': warned; and the warning's reason holds (sanity.FTOL_LOOSE)."""
    from mdwrinkle.runner.files import read_observables
    from mdwrinkle.protocols.paper_cg import FTOL_LOOSE

    data = merged(TINY, protocol={"kind": "paper_cg", "ftol": 1.0})
    assert any("ftol = 1 is too loose" in w for w in system_warnings(system_from_dict(data)))
    assert system_warnings(system_from_dict(merged(TINY, protocol={"kind": "paper_cg"}))) == []
    rows = {}
    for ftol in (1e-10, 10 * FTOL_LOOSE):
        folder = tmp_path / f"ftol{ftol:g}"
        run_shrink(system_from_dict(merged(data, protocol={"ftol": ftol})), folder)
        rows[ftol] = read_observables(folder / "observables.csv")
    loose, tight = rows[10 * FTOL_LOOSE], rows[1e-10]
    assert np.all(loose["work"][1:] == 1)  # one CG iteration per step
    assert loose["rms_force"][-1] > 100 * tight["rms_force"][-1]


def test_a_restored_state_steps_on_bit_for_bit():
    """state() then restore() into a stepper started elsewhere: the next step is the same
    step (positions to the bit, the same iterations), and so are the itmax counts."""
    system = paper_cg()
    original = make_stepper(system, noisy_start(system))
    assert isinstance(original, PaperCGStepper)
    original.settle()
    for strain in (1e-3, 2e-3):
        original.advance(strain)
    saved = original.state()
    expected = original.advance(3e-3)
    assert expected.work > 0
    fresh = make_stepper(system, noisy_start(system, seed=7))
    fresh.restore(saved)
    assert fresh.strain == 2e-3
    got = fresh.advance(3e-3)
    assert got == expected
    np.testing.assert_array_equal(fresh.positions, original.positions)
    counts = ("steps_at_itmax", "most_iterations_in_a_step", "total_iterations")
    assert {k: fresh.describe()[k] for k in counts} == {k: original.describe()[k] for k in counts}


def test_a_step_at_itmax_stops_where_the_cg_stopped_or_goes_on():
    """at_itmax = "stop": the step raises a RunFailure carrying its report, and the stepper
    holds where the CG stopped; "continue": the same step is taken and counted."""
    stop = make_stepper(paper_cg(itmax=2, ftol=1e-14, at_itmax="stop"), noisy_start(paper_cg()))
    stop.settle()  # the settling at s = 0 goes on at itmax whatever at_itmax says
    assert stop.describe()["steps_at_itmax"] == 1 and stop.describe()["first_strain_at_itmax"] == 0.0
    before = stop.positions.copy()
    with pytest.raises(RunFailure, match="itmax = 2") as info:
        stop.advance(1e-3)
    assert info.value.step_report.work == 2 and info.value.step_report.strain == 1e-3
    np.testing.assert_array_equal(stop.failed_positions(), stop.positions)
    assert stop.strain == 1e-3 and not np.array_equal(stop.positions, before)
    going = make_stepper(paper_cg(itmax=2, ftol=1e-14, at_itmax="continue"), noisy_start(paper_cg()))
    going.settle()
    report = going.advance(1e-3)
    assert report == info.value.step_report
    np.testing.assert_array_equal(going.positions, stop.positions)
    assert going.describe()["steps_at_itmax"] == 2 and going.describe()["total_iterations"] == 4
