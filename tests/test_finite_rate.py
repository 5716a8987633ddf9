"""The finite-rate protocol end to end: the shrink of a2, its convergence in dt, its trend
with the rate, events that do not move with the looks, and bit-identical resume (its
steppers alone: tests/test_finite_rate_stepper.py)."""

import json

import numpy as np
import pytest

from helpers.systems import finite_rate
from mdwrinkle.cli import main
from runs import kill_after_first_checkpoint
from mdwrinkle.model.geometry import initial_positions
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.theory.stability import linear_onset
from mdwrinkle.protocols.finite_rate.explicit_stepper import automatic_time_step

#: Halving dt moves the first-generation strain by less than this (the accuracy asked of
#: the finite-rate protocol).
DT_STRAIN_SHIFT = 0.002


def test_integrator_shrinks_a2_exactly_and_stays_in_the_plane(tmp_path):
    system = finite_rate(max_strain=0.01)
    summary = run_shrink(system, tmp_path)
    assert summary["status"] == "completed" and summary["steps"] == 10
    with np.load(tmp_path / "final_state.npz") as final:
        assert float(final["a2"]) == pytest.approx(system.model.a2_at(0.01), rel=1e-13)
        assert final["positions"].shape == (400, 2)
    assert summary["stepper"]["dt"] == automatic_time_step(system.model)


#: The rate series: a decade of rates, and the middle one at half the time step.
#: Measured (explicit, automatic dt = 0.0025, delta 1e-3, seed 0): first
#: generation at s = 0.263 (n = 96; 3e-3), 0.184 (n = 85; 1e-3; 0.183, n = 98
#: at dt/2), 0.143 (n = 91; 3e-4); its life (to the breakdown) 0.096 at 1e-3
#: and 0.042 at 3e-4.  (The decade below, 1e-3 to 1e-4: the same trend, first
#: generation at 0.124, n = 63, life 0.023 at 1e-4; that one run cost more
#: than all of these together.)
RATES = (3e-3, 1e-3, 3e-4)
#: Where each run of the series stops (or at its breakdown): past the fastest
#: rate's first generation, past the others' breakdowns.
SERIES_MAX_STRAIN = {3e-3: 0.28, 1e-3: 0.3, 3e-4: 0.25}
#: The run at half the time step goes past its first generation only.
HALF_DT_MAX_STRAIN = 0.2


@pytest.fixture(scope="module")
def rate_series(tmp_path_factory):
    """``rate_series(rate, dt)``: the summary of the run at ``rate`` with the automatic
    time step (``dt = "auto"``) or half of it (``"half"``), each run made once per
    module and only when a test asks for it (under pytest-xdist each worker runs only
    those of its own tests)."""
    out = tmp_path_factory.mktemp("rates")
    runs = {}

    def run(rate, dt="auto"):
        if (rate, dt) not in runs:
            step = automatic_time_step(finite_rate().model) / 2 if dt == "half" else 0.0
            system = finite_rate(rate=rate, dt=step,
                                 max_strain=HALF_DT_MAX_STRAIN if dt == "half" else SERIES_MAX_STRAIN[rate],
                                 report_every=1000, trajectory_every=1000, checkpoint_every=1000)
            runs[(rate, dt)] = run_shrink(system, out / f"{rate}_{dt}")
        return runs[(rate, dt)]

    return run


@pytest.mark.slow
def test_halving_dt_moves_the_first_generation_by_little(rate_series):
    coarse, fine = rate_series(1e-3, "auto"), rate_series(1e-3, "half")
    assert coarse["first_generation"] is not None and fine["first_generation"] is not None
    shift = abs(coarse["first_generation"]["strain"] - fine["first_generation"]["strain"])
    assert shift < DT_STRAIN_SHIFT


@pytest.mark.slow
def test_slower_shrink_starts_earlier_closer_to_the_linear_onset(rate_series):
    """Onsets fall toward s_c as the rate falls, and the first generation lives shorter
    (toward the quasi-static collapse at onset)."""
    s_c = linear_onset(finite_rate().model, max_strain=0.2).onset_strain
    onsets = [rate_series(rate)["first_generation"]["strain"] for rate in RATES]
    assert all(s > s_c for s in onsets)
    assert onsets[0] > onsets[1] > onsets[2]
    lives = [rate_series(rate)["first_generation_life"] for rate in RATES[1:]]
    assert None not in lives and lives[0] > lives[1]


def test_killed_finite_rate_run_resumes_bit_identically(tmp_path):
    system = finite_rate(max_strain=0.06, checkpoint_every=5, rate=3e-3)
    assert main(kill_after_first_checkpoint(system, tmp_path / "killed", tmp_path)) == 0
    whole = run_shrink(system, tmp_path / "whole")
    for name in ("final_state.npz", "spectra.npz"):
        with np.load(tmp_path / "whole" / name) as a, np.load(tmp_path / "killed" / name) as b:
            assert a.files == b.files
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key])
    assert (tmp_path / "whole" / "observables.csv").read_bytes() == \
        (tmp_path / "killed" / "observables.csv").read_bytes()
    killed = json.loads((tmp_path / "killed" / "summary.json").read_text())
    assert killed["events"] == whole["events"] and killed["finished"]


def test_how_often_a_run_reports_does_not_change_its_dynamics(tmp_path):
    finals = []
    for every in (1, 3, 1000):
        system = finite_rate(max_strain=0.01, rate=3e-3, report_every=every, trajectory_every=every)
        run_shrink(system, tmp_path / str(every))
        with np.load(tmp_path / str(every) / "final_state.npz") as final:
            finals.append(final["positions"])
    for other in finals[1:]:
        np.testing.assert_array_equal(finals[0], other)


def test_auto_scheme_is_the_implicit_one_and_resumes_bit_identically(tmp_path):
    from mdwrinkle.protocols.finite_rate.implicit_stepper import ImplicitFiniteRateStepper

    system = finite_rate(scheme="auto", rate=3e-3, max_strain=0.05, checkpoint_every=7)
    whole = run_shrink(system, tmp_path / "whole")
    assert whole["stepper"]["scheme"] == "implicit"
    assert whole["stepper"]["dt"] > 5 * automatic_time_step(system.model)  # the explicit limit
    run_shrink(system, tmp_path / "split", max_steps=17)
    split = run_shrink(system, tmp_path / "split")
    assert split["events"] == whole["events"]
    for name in ("final_state.npz", "spectra.npz"):
        with np.load(tmp_path / "whole" / name) as a, np.load(tmp_path / "split" / name) as b:
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key])
    assert (tmp_path / "whole" / "observables.csv").read_bytes() == \
        (tmp_path / "split" / "observables.csv").read_bytes()
    from mdwrinkle.protocols import make_stepper
    assert isinstance(make_stepper(system, initial_positions(system.model)), ImplicitFiniteRateStepper)


def test_implicit_step_is_halved_where_a_fold_outgrows_it(tmp_path, monkeypatch):
    """Where I + dt H stops being positive definite the interval is redone with dt/2,
    and the run resumes bit-identically across such a reduction."""
    from mdwrinkle.protocols.finite_rate import integrators as implicit
    from mdwrinkle.errors import RunFailure

    system = finite_rate(scheme="implicit", rate=3e-3, max_strain=0.03, checkpoint_every=4)
    real = implicit.LinearlyImplicitStepper._factorize
    refused = {"done": False}

    def refuse_once_past(self, x, step):
        strain = self.strain_offset + self.rate * self.dt * step
        if strain > 0.0125 and self.dt > 0.02 and not refused["done"]:
            refused["done"] = True
            raise RunFailure("protocol.dt: I + dt H is not positive definite (planted)")
        return real(self, x, step)

    monkeypatch.setattr(implicit.LinearlyImplicitStepper, "_factorize", refuse_once_past)
    whole = run_shrink(system, tmp_path / "whole")
    reductions = whole["stepper"]["dt_reductions"]
    assert len(reductions) == 1
    start = reductions[0]["strain"]  # the start of the interval that failed: a grid point
    assert 0.012 <= start <= 0.014 and start == pytest.approx(round(start / 1e-3) * 1e-3, abs=1e-12)
    assert whole["stepper"]["dt"] == pytest.approx(reductions[0]["dt"])
    assert whole["status"] == "completed" and whole["final_strain"] == pytest.approx(0.03)
    refused["done"] = False
    run_shrink(system, tmp_path / "split", max_steps=20)
    split = run_shrink(system, tmp_path / "split")
    assert split["stepper"]["dt_reductions"] == reductions
    with np.load(tmp_path / "whole" / "final_state.npz") as a, np.load(tmp_path / "split" / "final_state.npz") as b:
        np.testing.assert_array_equal(a["positions"], b["positions"])


def test_events_do_not_move_with_how_often_the_run_looks(tmp_path):
    """The default system at its automatic dt, looked at every 5e-4 and every 2e-4 of
    strain: the same trajectory, so its events agree within the coarser look (5e-4)."""
    from mdwrinkle.config.schema import default_system
    from mdwrinkle.runner.shrink_run import run_shrink

    events = {}
    for delta in (5e-4, 2e-4):
        system = default_system().replace(protocol={
            "delta": delta, "report_every": 10_000, "trajectory_every": 10_000,
            "checkpoint_every": 10_000})
        summary = run_shrink(system, tmp_path / str(delta))
        events[delta] = {name: summary[name]["strain"] for name in ("first_generation", "breakdown")}
    for name in ("first_generation", "breakdown"):
        assert abs(events[5e-4][name] - events[2e-4][name]) <= 5e-4 + 1e-12, events
