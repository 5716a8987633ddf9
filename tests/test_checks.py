"""What makes a run unable to show wrinkles (the protocols' warnings) and a run that
diverged (mdwrinkle.runner.checks.check_state): a failure, never an event."""

import numpy as np
import pytest

from helpers.scenarios import FINITE, TINY, merged, one_line, run_cli, system_file, system_warnings
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.errors import Diverged
from mdwrinkle.runner.checks import check_state
from mdwrinkle.runner.summary import RunSummary


def test_a_diverging_run_fails_and_is_never_an_event(tmp_path, capsys):
    """Scenarios 'temperature = 1e6 read as a first generation' and 'completed with an
    energy of 3e62' (stop_at_breakdown = false): exit 1, status failed, no event."""
    data = merged(FINITE, noise={"temperature": 1e6}, protocol={"stop_at_breakdown": False})
    folder = tmp_path / "hot"
    status, _, err = run_cli(["run", system_file(tmp_path, data), "--out", folder, "--quiet",
                              "--no-plots"], capsys)
    assert status == 1 and "diverged" in one_line(err)
    assert "thermal motion swamps the model" in err  # warned before
    summary = RunSummary.read(folder)
    assert summary.status == "failed" and summary.events == {} and summary.first_generation is None
    assert (folder / "checkpoint.npz").exists() and (folder / "observables.csv").exists()


def test_check_state_refuses_non_finite_and_runaway_rings():
    system = system_from_dict(TINY)
    from mdwrinkle.model.geometry import initial_positions

    good = initial_positions(system.model)
    check_state(good, system, 0.0)
    with pytest.raises(Diverged, match="no longer finite"):
        check_state(np.where(np.arange(32)[:, None] == 3, np.nan, good), system, 0.1)
    with pytest.raises(Diverged, match="beyond 4"):
        check_state(good * 1e31, system, 0.1)  # the 3e62 energy of the probe


def test_a_temperature_that_swamps_the_model_is_warned_about():
    assert system_warnings(system_from_dict(FINITE)) == []
    hot = system_from_dict(merged(FINITE, noise={"temperature": 1e6}))
    assert any("swamps" in w for w in system_warnings(hot))


def test_the_rigid_drift_of_a_long_hot_run_is_warned_about():
    slow = system_from_dict(merged(FINITE, protocol={"rate": 1e-12}, noise={"temperature": 1e-3}))
    assert any("drifts by about" in w for w in system_warnings(slow))
