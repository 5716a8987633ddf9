"""The finite-rate steppers (mdwrinkle.protocols.finite_rate: explicit_stepper, implicit_stepper):
the unstable mode's growth against the exact linear stability, the time step (automatic,
asked, refused), the looks apart from the steps, seeds and platforms."""

import math

import numpy as np
import openmm
import pytest

from helpers.scenarios import FINITE, merged, one_line, run_cli, system_file
from helpers.systems import finite_rate, finite_rate_defaults
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.errors import ParameterError
from mdwrinkle.model.geometry import ring
from mdwrinkle.protocols import make_stepper
from mdwrinkle.protocols.finite_rate.explicit_stepper import (
    FiniteRateStepper, automatic_time_step, requested_time_step,
)
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.theory.stability import circular_equilibrium, dispersion, lowest_mode


#: Growth rate of the unstable mode measured in the dynamics vs minus the
#: Hessian eigenvalue: explicit Euler multiplies the mode by (1 - dt lambda)
#: per step, a relative error |dt lambda| / 2 ~ 1e-4 here, and the nonlinearity
#: at amplitude <= 1e-6 is ~1e-6 relative.  Seen (s = 0.11, n = 67, lambda =
#: -0.05609): 0.0565 over the first interval (+0.7 %: the start's small stable
#: components, from the local-frame mapping, decay in it) and 0.05613 over the
#: second (+0.08 %).  The finite-rate protocol is asked for 2 %.
GROWTH_RATE_RTOL = 0.02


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


@pytest.mark.parametrize("dt", [10.0, 0.006 * 3])
def test_explicit_dt_above_the_stability_limit_is_refused_before_any_work(tmp_path, capsys, dt):
    """Scenarios 'dt = 10 silently cut to 0.25' and 'dt just over the limit'."""
    system = system_from_dict(merged(FINITE, protocol={"dt": dt}))
    with pytest.raises(ParameterError, match=r"protocol\.dt: .*stability limit .*2 / lambda_max"):
        make_stepper(system, np.zeros((32, 2)))
    folder = tmp_path / "run"
    status, _, err = run_cli(["run", system_file(tmp_path, system.to_dict()), "--out", folder,
                              "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.dt" in one_line(err) and "stability limit" in err
    assert not (folder / "observables.csv").exists()


def test_just_over_the_limit_is_refused_and_just_under_runs(tmp_path):
    """Scenario 'dt = 0.006, just over the limit 0.005': the limit is the stepper's own."""
    system = system_from_dict(FINITE)
    limit = 2.0 / make_stepper(system, np.zeros((32, 2))).lambda_max
    over = system.replace(protocol={"dt": limit * 1.2})
    with pytest.raises(ParameterError, match=f"{limit:.4g}"):
        make_stepper(over, np.zeros((32, 2)))
    under = system.replace(protocol={"dt": limit * 0.5})
    summary = run_shrink(under, tmp_path / "under")
    assert summary["status"] == "completed"


def test_the_dt_asked_is_the_dt_used_and_stated(tmp_path, capsys):
    """Scenario 'dt silently cut': the time step is apart from delta, so a dt
    that puts no whole number of steps in a delta runs as asked; summary.json and the
    header say so."""
    system = system_from_dict(FINITE)
    limit = 2.0 / make_stepper(system, np.zeros((32, 2))).lambda_max
    asked = limit * 0.45  # not a whole number of steps per delta
    path = system_file(tmp_path, system.replace(protocol={"dt": asked}).to_dict())
    status, out, _ = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    stepper = RunSummary.read(tmp_path / "run").stepper
    assert status == 0 and stepper["dt_requested"] == asked == stepper["dt"]
    assert f"time step dt = {asked:.4g}, strain between looks = " in out and "(asked" not in out


def test_a_rate_that_needs_too_many_steps_is_refused(tmp_path, capsys):
    """Scenario 'rate = 1e-300' (explicit Euler: too many time steps)."""
    path = system_file(tmp_path, merged(FINITE, protocol={"rate": 1e-300}))
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.rate: got 1e-300" in one_line(err)


def test_a_vanishing_rate_with_the_implicit_scheme_is_refused(tmp_path, capsys):
    """Scenario 'rate = 1e-300' (implicit Euler).  A circle that goes unstable: the growth
    rates set the automatic step whatever the rate, and the run would need too many steps;
    a circle stable over the whole range (stiff bending): the strain per step sets it, 1e296
    time units, where round-off makes I + dt H indefinite."""
    path = system_file(tmp_path, merged(FINITE, protocol={"rate": 1e-300, "scheme": "implicit"}))
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.rate: got 1e-300" in one_line(err) and "time steps" in err
    stiff = merged(FINITE, model={"J": 1e4}, protocol={"rate": 1e-300, "scheme": "implicit"})
    path = system_file(tmp_path, stiff, "stiff.toml")
    status, _, err = run_cli(["run", path, "--out", tmp_path / "stiff", "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.rate: got 1e-300" in one_line(err) and "round-off" in err
    system = system_from_dict(merged(FINITE, protocol={"rate": 1e-3, "scheme": "implicit"}))
    assert run_shrink(system, tmp_path / "slow")["status"] == "completed"  # slow, not vanishing


def looked_at(system, strains):
    """The stepper of ``system`` after looking at each of ``strains`` in turn."""
    from mdwrinkle.model.geometry import initial_positions, seeded_noise
    from mdwrinkle.protocols import make_stepper

    start = initial_positions(system.model) + seeded_noise(2 * system.model.N, 1e-6, 0, draw=0)
    stepper = make_stepper(system, start)
    reports = [stepper.advance(s) for s in strains]
    return stepper, reports


@pytest.mark.parametrize("scheme, dt, rate, end, looks", [
    # implicit: 3 steps per 1e-3 of strain; explicit: 4000 steps to the end
    ("implicit", 1 / 9, 3e-3, 0.01, (10, 77)),
    ("explicit", 0.0023, 1e-3, 0.0092, (10, 70)),
])
def test_how_often_a_run_looks_changes_no_trajectory(scheme, dt, rate, end, looks):
    """The engine steps on its own grid: looking every delta (implicit: 2.6 looks per step;
    explicit: a look every 57.1 steps, none on a step but the last) leaves the state at a
    common step bit-identical."""
    finals = []
    for n in looks:
        system = finite_rate_defaults(scheme=scheme, dt=dt, rate=rate, delta=end / n)
        stepper, reports = looked_at(system, [end * k / n for k in range(1, n + 1)])
        assert stepper.dt == dt and stepper.strain == end
        assert sum(r.work for r in reports) == round(end / (rate * dt))
        finals.append(stepper.positions)
    np.testing.assert_array_equal(finals[0], finals[1])


def test_a_look_between_steps_interpolates_the_two_steps_around_it():
    system = finite_rate_defaults(scheme="implicit", dt=1 / 9, rate=3e-3, delta=1e-4)
    step = 3e-3 / 9  # strain per step
    stepper, _ = looked_at(system, [step, 1.25 * step])  # a step, then a quarter into the next
    behind, ahead = looked_at(system, [step])[0].positions, looked_at(system, [2 * step])[0].positions
    np.testing.assert_allclose(stepper.positions, behind + 0.25 * (ahead - behind), rtol=0, atol=1e-14)
    assert stepper.strain == 1.25 * step and stepper.a2 == system.model.a2_at(1.25 * step)


@pytest.mark.parametrize("engine", ["openmm", "reference"])
def test_the_implicit_scheme_evaluates_the_forces_once_per_step(monkeypatch, engine):
    """Every force evaluation of the run's engine is counted (both engine classes, both
    ways of asking: forces alone, or with the energy)."""
    from mdwrinkle.model import engine as engines

    calls = []
    for cls in engines.ENGINE_CLASSES.values():
        for name in ("forces", "energy_and_forces"):
            original = getattr(cls, name)
            monkeypatch.setattr(cls, name, lambda self, *a, _f=original, **k: calls.append(1) or _f(self, *a, **k))
    system = finite_rate_defaults(scheme="implicit", dt=1 / 9, rate=3e-3, delta=1e-4, engine=engine)
    _, reports = looked_at(system, [1e-4 * k for k in range(1, 31)])  # 3 looks per step
    steps = sum(r.work for r in reports)
    assert steps == 9 and len(calls) == steps + 1  # one per state: the start and each step's
