"""The finite-rate protocol: its dynamics against the exact linear stability, its
convergence in dt, its trend with the rate, and bit-identical resume."""

import json
import math

import numpy as np
import openmm
import pytest

from mdwrinkle.cli import main
from runs import kill_after_first_checkpoint
from mdwrinkle.model.geometry import ring
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.theory.stability import circular_equilibrium, dispersion, linear_onset, lowest_mode
from mdwrinkle.protocols.finite_rate.explicit_stepper import FiniteRateStepper, automatic_time_step, requested_time_step

#: The finite-mode reading of issue 9 (bond normals, soft rungs): linear onset
#: s_c = 0.089 at n_c = 33; under the finite rate a first generation n ~ 70.
MODEL = {"N": 200, "R0": 15.0, "a3": 0.3, "V1": 50.0, "V2": 2.0, "V3": 1.0, "J": 0.01,
         "bending": "bond"}

#: Growth rate of the unstable mode measured in the dynamics vs minus the
#: Hessian eigenvalue: explicit Euler multiplies the mode by (1 - dt lambda)
#: per step, a relative error |dt lambda| / 2 ~ 1e-4 here, and the nonlinearity
#: at amplitude <= 1e-6 is ~1e-6 relative.  Seen (s = 0.11, n = 67, lambda =
#: -0.05609): 0.0565 over the first interval (+0.7 %: the start's small stable
#: components, from the local-frame mapping, decay in it) and 0.05613 over the
#: second (+0.08 %).  The issue asks 2 %.
GROWTH_RATE_RTOL = 0.02

#: Halving dt moves the first-generation strain by less than this (issue 9).
DT_STRAIN_SHIFT = 0.002


def finite_rate(**protocol):
    return system_from_dict({
        "model": MODEL,
        "protocol": {"kind": "finite_rate", "scheme": "explicit", "rate": 1e-3, "delta": 1e-3,
                     "max_strain": 0.2,
                     "report_every": 5, "trajectory_every": 20, "checkpoint_every": 25,
                     "platform": "Reference", **protocol},
    })


def mode_shape(model, strain, n):
    """Lowest eigenpair of mode n as a (2N, 2) Cartesian displacement (stability's local frames)."""
    eigenvalue, v = lowest_mode(model, strain, n)
    phi = 2 * np.pi * np.arange(model.N) / model.N
    e_r = np.column_stack((np.cos(phi), np.sin(phi)))
    e_t = np.column_stack((-np.sin(phi), np.cos(phi)))
    phase = np.exp(1j * n * phi)
    chains = [np.real(v[2 * c] * phase)[:, None] * e_r + np.real(v[2 * c + 1] * phase)[:, None] * e_t
              for c in (0, 1)]
    shape = np.vstack(chains)
    return eigenvalue, shape / np.linalg.norm(shape)


def test_growth_rate_of_the_unstable_mode_is_minus_its_eigenvalue():
    system = finite_rate(dt=0.0).replace(noise={"temperature": 0.0})
    model = system.model
    strain = 0.11  # past s_c = 0.089
    n = int(np.nanargmin(dispersion(model, strain)))
    eigenvalue, shape = mode_shape(model, strain, n)
    assert eigenvalue < 0
    r1, r2 = circular_equilibrium(model, strain)
    circle = np.vstack((ring(r1, model.N), ring(r2, model.N)))
    stepper = FiniteRateStepper(system, circle + 1e-9 * shape)
    # hold the strain: a2 = a2_0' (1 - 0 * nstep)
    stepper.integrator.setGlobalVariableByName("a2_0", model.a2_at(strain))
    stepper.integrator.setGlobalVariableByName("rate_dt", 0.0)
    stepper.rings.set_a2(model.a2_at(strain))
    growth_time = 4.0 / abs(eigenvalue)
    steps = int(growth_time / 2 / stepper.dt)
    amplitudes = []
    for _ in range(3):
        amplitudes.append(float(np.vdot(stepper.rings.positions() - circle, shape)))
        stepper.integrator.step(steps)
    rates = np.diff(np.log(amplitudes)) / (steps * stepper.dt)
    np.testing.assert_allclose(rates, -eigenvalue, rtol=GROWTH_RATE_RTOL)
    assert amplitudes[-1] > 20 * amplitudes[0]  # it grew, as exp(4)


def test_automatic_time_step_is_stable_and_set_by_the_springs_alone():
    system = finite_rate(dt=0.0)
    dt = FiniteRateStepper(system, _start(system)).dt
    assert dt == automatic_time_step(system.model)
    # the look interval is not a whole number of steps, and dt does not depend on it
    assert FiniteRateStepper(finite_rate(dt=0.0, delta=7e-4), _start(system)).dt == dt
    # k = 2 V1 = 100 springs: lambda_max ~ 4 k = 400, dt ~ 1 / 400
    assert 0.002 < dt < 0.003
    assert requested_time_step(finite_rate(dt=0.001)) == 0.001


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
#: generation at s = 0.124 (n = 63; 1e-4), 0.143 (n = 91; 3e-4), 0.184 (n = 85;
#: 1e-3; 0.183, n = 98 at dt/2); its life (to the breakdown) 0.023 at 1e-4 and
#: 0.042 at 3e-4; nothing after it up to 0.2 at 1e-3.
RATES = (1e-3, 3e-4, 1e-4)


@pytest.fixture(scope="module")
def rate_series(tmp_path_factory):
    out = tmp_path_factory.mktemp("rates")
    runs = {}
    for rate, dt in [(rate, "auto") for rate in RATES] + [(1e-3, "half")]:
        step = automatic_time_step(finite_rate().model) / 2 if dt == "half" else 0.0
        system = finite_rate(rate=rate, dt=step, max_strain=0.2 if rate == 1e-3 else 0.25,
                             report_every=1000, trajectory_every=1000, checkpoint_every=1000)
        runs[(rate, dt)] = run_shrink(system, out / f"{rate}_{dt}")
    return runs


@pytest.mark.slow
def test_halving_dt_moves_the_first_generation_by_little(rate_series):
    coarse, fine = rate_series[(1e-3, "auto")], rate_series[(1e-3, "half")]
    assert coarse["first_generation"] is not None and fine["first_generation"] is not None
    shift = abs(coarse["first_generation"]["strain"] - fine["first_generation"]["strain"])
    assert shift < DT_STRAIN_SHIFT


@pytest.mark.slow
def test_slower_shrink_starts_earlier_closer_to_the_linear_onset(rate_series):
    """Onsets fall toward s_c as the rate falls, and the first generation lives shorter
    (toward the quasi-static collapse at onset)."""
    s_c = linear_onset(finite_rate().model, max_strain=0.2).onset_strain
    onsets = [rate_series[(rate, "auto")]["first_generation"]["strain"] for rate in RATES]
    assert all(s > s_c for s in onsets)
    assert onsets[0] > onsets[1] > onsets[2]
    lives = [rate_series[(rate, "auto")]["first_generation_life"] for rate in RATES[1:]]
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


def test_same_seed_same_platform_is_bit_identical_and_another_seed_is_not(tmp_path):
    """One stepper after the other, as runs are (OpenMM's Reference platform draws
    from one generator per process, seeded when a context is made)."""
    system = finite_rate(max_strain=0.01)
    finals = []
    for seed in (0, 0, 1):
        stepper = FiniteRateStepper(system.replace(noise={"seed": seed}), _start(system))
        stepper.advance(0.01)
        finals.append(stepper.positions)
        del stepper
    np.testing.assert_array_equal(finals[0], finals[1])
    assert not np.array_equal(finals[0], finals[2])


def _start(system):
    from mdwrinkle.model.geometry import initial_positions

    return initial_positions(system.model)


@pytest.mark.parametrize("platform", ["CPU"])
def test_other_platforms_run_the_same_dynamics(platform):
    if platform not in [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]:
        pytest.skip(f"no {platform} platform")
    reference = FiniteRateStepper(finite_rate(max_strain=0.01), _start(finite_rate()))
    other = FiniteRateStepper(finite_rate(max_strain=0.01, platform=platform), _start(finite_rate()))
    for stepper in (reference, other):
        stepper.advance(0.005)
    # the same equation, other noise streams (kT 1.7e-16: RMS 1e-9 per step) and round-off
    assert np.max(np.abs(reference.positions - other.positions)) < 1e-6
    assert math.isclose(reference.a2, other.a2, rel_tol=1e-14)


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
    assert isinstance(make_stepper(system, _start(system)), ImplicitFiniteRateStepper)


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
