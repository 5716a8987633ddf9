"""The linearly implicit finite-rate stepper (mdwrinkle.protocols.finite_rate.integrators).

* the analytic sparse Hessian of Eq. (sim) equals central differences of
  the reference forces, both bending definitions;
* one small step agrees with explicit Euler to O(dt^2), with the known
  leading term ``-dt^2 H F``;
* at a fixed strain past the onset (rate 0) the unstable mode grows at minus
  its eigenvalue from mdwrinkle.theory.stability, and per step by exactly
  ``1 / (1 - dt sigma)`` (the scheme's own amplification) at a large dt;
* same seed, same run; state()/restore() (also through an .npz) continue
  bit for bit; a dt beyond ``1 / sigma`` fails loudly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mdwrinkle.model import reference
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.model.geometry import initial_positions, ring
from mdwrinkle.protocols.finite_rate.integrators import (ACCURACY, HORIZON_FACTOR, ExplicitEulerStepper,
                                 LinearlyImplicitStepper, RingHessian, automatic_time_step, hessian,
                                 time_step_horizon)
from mdwrinkle.config.schema import ModelParameters
from helpers.parity import finite_difference_hessian
from mdwrinkle.theory.stability import circular_equilibrium, dispersion, linear_onset, lowest_mode

#: The finite-mode reading of the default system (onset s_c = 0.089, n = 33).
FINITE_MODE = dict(N=200, R0=15.0, a3=0.3, V1=50.0, V2=2.0, V3=1.0, J=0.01, bending="bond")


def small_model(bending: str) -> ModelParameters:
    return ModelParameters(N=12, R0=3.0, a3=0.3, V1=50.0, V2=2.0, V3=1.0, J=0.3, bending=bending)


def perturbed(model: ModelParameters, scale: float, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return initial_positions(model) + rng.normal(scale=scale, size=(2 * model.N, 2))


@pytest.mark.parametrize("bending", ["bond", "neighbor"])
def test_hessian_matches_finite_differences(bending):
    model = small_model(bending)
    x = perturbed(model, 0.05)  # far from the circle: every term curved, springs stretched
    a2 = model.a2_at(0.1)
    h = hessian(x, model, a2).toarray()
    fd = finite_difference_hessian(x, model, a2, step=1e-5)
    # central differences: truncation ~ step^2 |F'''| and round-off ~ eps |F| / step,
    # both ~1e-10 of the entries; measured 3.4e-9 absolute on entries up to 187 (1.8e-11)
    assert np.max(np.abs(h - fd)) <= 1e-9 * np.max(np.abs(h))
    assert np.max(np.abs(h - h.T)) <= 1e-13 * np.max(np.abs(h))


@pytest.mark.parametrize("bending, width", [("bond", 2), ("neighbor", 3)])
def test_folded_band_is_narrow(bending, width):
    """Folding the ring puts a neighbour at cell distance m within 2 m places."""
    model = ModelParameters(**{**FINITE_MODE, "bending": bending})
    assert RingHessian(model).bandwidth == 4 * 2 * width + 3 - 2  # measured 17 and 25


def test_one_small_step_agrees_with_explicit_euler_to_second_order():
    model = ModelParameters(**FINITE_MODE)
    x = perturbed(model, 0.01)
    a2 = model.a2_0
    f = reference.forces(x, model, a2)
    hf = (hessian(x, model, a2) @ f.ravel()).reshape(f.shape)
    gaps = []
    for dt in (1e-5, 5e-6):
        steppers = [cls(model, x, rate=2e-4, dt=dt, temperature=0.0, seed=0)
                    for cls in (LinearlyImplicitStepper, ExplicitEulerStepper)]
        for s in steppers:
            s.advance(1)
        gap = steppers[0].positions - steppers[1].positions
        # implicit - explicit = -dt^2 H F + O(dt^3 |H|^2 |F|), |H| dt <= 4e-3 here
        np.testing.assert_allclose(gap, -dt**2 * hf, rtol=0, atol=1e-2 * dt**2 * np.abs(hf).max())
        gaps.append(np.abs(gap).max())
    assert gaps[0] / gaps[1] == pytest.approx(4.0, rel=0.02)


def mode_state(model: ModelParameters, strain: float, n: int, amplitude: float):
    """Circular equilibrium plus ``amplitude`` times the lowest eigenvector of mode n (Cartesian)."""
    r1, r2 = circular_equilibrium(model, strain)
    circle = np.vstack((ring(r1, model.N), ring(r2, model.N)))
    _, v = lowest_mode(model, strain, n)
    phi = 2 * np.pi * np.arange(model.N) / model.N
    wave = np.exp(1j * n * phi)
    e_r = np.column_stack((np.cos(phi), np.sin(phi)))
    e_t = np.column_stack((-np.sin(phi), np.cos(phi)))
    shape = np.vstack([np.real(v[2 * c] * wave)[:, None] * e_r + np.real(v[2 * c + 1] * wave)[:, None] * e_t
                       for c in (0, 1)])
    shape /= np.linalg.norm(shape)
    return circle, shape, circle + amplitude * shape


def test_unstable_mode_grows_at_minus_the_stability_eigenvalue():
    model = ModelParameters(**FINITE_MODE)
    onset = linear_onset(model, 0.5).onset_strain
    strain = 0.12
    assert strain > onset
    n = int(np.nanargmin(dispersion(model, strain)))
    sigma = -lowest_mode(model, strain, n)[0]
    assert sigma > 0.05  # unstable, growing over a few tens of time units
    amplitude = 1e-8  # nonlinear corrections ~ amplitude relative: negligible
    circle, shape, x0 = mode_state(model, strain, n, amplitude)
    for dt, steps, expected, tolerance in (
        # small dt: the scheme's bias in the rate is dt sigma / 2 = 6.2e-4 relative (measured
        # 6.2e-4); the finite-rate protocol is asked for 2 %
        (0.01, 1600, sigma, 2e-3),
        # large dt: the per-step factor of linearly implicit Euler, 1 / (1 - dt sigma),
        # exact for the linearized flow (measured 5e-9 relative: the amplitude's nonlinearity)
        (2.0, 8, -math.log(1.0 - 2.0 * sigma) / 2.0, 1e-6),
    ):
        stepper = LinearlyImplicitStepper(model, x0, rate=0.0, dt=dt, temperature=0.0, seed=0,
                                          strain_offset=strain)
        stepper.advance(steps)
        grown = float(np.vdot(stepper.positions - circle, shape))
        rate = math.log(grown / amplitude) / (dt * steps)
        assert rate == pytest.approx(expected, rel=tolerance), (dt, rate, expected, sigma)


def noisy_stepper(model, **changes):
    kwargs = dict(rate=2e-4, dt=0.3, temperature=1e-6, seed=7, jacobian_every=1)
    kwargs.update(changes)
    return LinearlyImplicitStepper(model, initial_positions(model), **kwargs)


@pytest.mark.parametrize("jacobian_every", [1, 3])
def test_same_seed_same_run_and_restore_is_bit_identical(tmp_path, jacobian_every):
    model = ModelParameters(**{**FINITE_MODE, "N": 40, "R0": 3.0})
    whole = noisy_stepper(model, jacobian_every=jacobian_every)
    whole.advance(25)
    again = noisy_stepper(model, jacobian_every=jacobian_every)
    again.advance(25)
    assert np.array_equal(whole.positions, again.positions)
    other = noisy_stepper(model, jacobian_every=jacobian_every, seed=8)
    other.advance(25)
    assert not np.array_equal(whole.positions, other.positions)

    first = noisy_stepper(model, jacobian_every=jacobian_every)
    first.advance(10)  # 10 = mid-window of the lagged Hessian for jacobian_every = 3
    np.savez(tmp_path / "state.npz", **first.state())
    with np.load(tmp_path / "state.npz", allow_pickle=False) as saved:
        state = dict(saved)
    resumed = noisy_stepper(model, jacobian_every=jacobian_every)
    resumed.restore(state)
    assert resumed.step == 10 and resumed.strain == first.strain
    resumed.advance(15)
    assert resumed.step == whole.step == 25
    assert np.array_equal(resumed.positions, whole.positions)
    assert resumed.a2 == whole.a2 == model.a2_0 * (1 - 2e-4 * 0.3 * 25)


def test_restore_refuses_other_parameters():
    model = ModelParameters(**{**FINITE_MODE, "N": 40, "R0": 3.0})
    state = noisy_stepper(model).state()
    with pytest.raises(ParameterError, match="protocol.dt"):
        noisy_stepper(model, dt=0.2).restore(state)


def test_too_large_a_step_fails_loudly():
    """Past dt sigma = 1 linearly implicit Euler would damp the unstable mode: refused."""
    model = ModelParameters(**FINITE_MODE)
    strain = 0.17
    sigma = -float(np.nanmin(dispersion(model, strain)))
    circle, _, _ = mode_state(model, strain, 2, 0.0)
    ok = LinearlyImplicitStepper(model, circle, rate=0.0, dt=0.9 / sigma, temperature=0.0, seed=0,
                                 strain_offset=strain)
    ok.advance(1)
    bad = LinearlyImplicitStepper(model, circle, rate=0.0, dt=1.1 / sigma, temperature=0.0, seed=0,
                                  strain_offset=strain)
    with pytest.raises(RunFailure, match="protocol.dt"):
        bad.advance(1)


@pytest.mark.parametrize("key, value", [("dt", 0.0), ("rate", -1.0), ("temperature", float("nan")),
                                        ("jacobian_every", 0), ("step", -1)])
def test_bad_parameters_name_the_key(key, value):
    model = ModelParameters(**{**FINITE_MODE, "N": 40, "R0": 3.0})
    with pytest.raises(ParameterError, match=key):
        noisy_stepper(model, **{key: value})


def test_automatic_time_step_is_set_by_the_fastest_growth_rate_at_twice_the_onset():
    model = ModelParameters(**FINITE_MODE)
    onset = linear_onset(model).onset_strain
    assert time_step_horizon(model) == pytest.approx(HORIZON_FACTOR * onset, rel=1e-12)
    sigma = -float(np.nanmin(dispersion(model, HORIZON_FACTOR * onset)))
    dt = automatic_time_step(model, rate=2e-4)
    assert dt == pytest.approx(ACCURACY / sigma, rel=1e-12)
    assert 0.25 < dt < 0.3  # 0.274 here: 55x the explicit stability limit 2 / lambda_max = 0.005
    # a slow rate: the growth rate sets it, whatever the rate; a fast one: the strain per step
    assert automatic_time_step(model, rate=1e-5) == dt
    assert automatic_time_step(model, rate=1e-2) == pytest.approx(1e-4 / 1e-2)
    # a circle stable over the whole range (stiff bending): the strain per step caps it
    stiff = ModelParameters(**{**FINITE_MODE, "J": 1e4})
    assert time_step_horizon(stiff) is None
    assert automatic_time_step(stiff, rate=2e-4) == pytest.approx(1e-4 / 2e-4)
    with pytest.raises(ParameterError, match="protocol.rate"):
        automatic_time_step(model, rate=0.0)
