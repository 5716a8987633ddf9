"""The Newton minimizer (mdwrinkle.protocols.quasistatic.newton) and the relaxer's ``minimizer = "newton"``:
the same minimum as OpenMM's L-BFGS on a kicked circle and past the onset, no stop on a
saddle, and clean failure (fallback to L-BFGS, then RunFailure) where it cannot converge."""

import numpy as np
import pytest
import scipy.sparse.linalg

from mdwrinkle.model import reference
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.model.geometry import ring, seeded_noise
from mdwrinkle.protocols.finite_rate.integrators import hessian
from mdwrinkle.protocols.quasistatic.newton import NewtonMinimizer
from mdwrinkle.model.openmm_system import OpenMMRings
from mdwrinkle.config.schema import ModelParameters, SystemParameters
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset, mode_eigenvalues
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance

#: tests/test_run.py::ONSET_SYSTEMS["finite_mode"]: s_c = 0.119, n_c = 44.
MODEL = ModelParameters(N=200, J=0.1, V1=50.0, V2=50.0, V3=30.0, bending="bond")
#: The run's automatic tolerance for it (2.36e-6).
TOLERANCE = automatic_tolerance(SystemParameters(model=MODEL))
KICK = 3e-4  # the run's kick_amplitude
BELOW, PAST = 0.05, 0.12  # strains below and just past the onset
#: |H e| = |F_lbfgs| + O(|e|^2): the quadratic remainder measured here is <= 1.5 % of the
#: tolerance (3.3e-8 on the kicked circle), so 5 % is a sharp bound on "the same minimum".
SAME_MINIMUM = 1.05


def circle(model, strain):
    r1, r2 = circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


def lbfgs(start, a2, tolerance=TOLERANCE, model=MODEL):
    """OpenMM's L-BFGS from ``start``, restarted while above the tolerance (as the relaxer does)."""
    rings = OpenMMRings(model, start, a2=a2, platform="Reference")
    for _ in range(4):
        rings.minimize(tolerance, 0)
        x = rings.positions()
        if reference.rms_force(reference.forces(x, model, a2)) <= tolerance:
            return x
    raise AssertionError("L-BFGS did not converge")


def assert_same_minimum(newton_x, lbfgs_x, a2, model=MODEL, tolerance=TOLERANCE):
    """``e = x_L - x_N`` must be what the residual forces explain: ``F(x_L) = F(x_N) - H e + O(e^2)``,
    so ``rms(H(x_N) e) <= rms F(x_N) + rms F(x_L)`` (+ the quadratic remainder, SAME_MINIMUM).

    (Rigid motions, which cost no energy, are in the kernel of H and drop out.)
    A different minimum gives ``|H e|`` of the order of the springs, far above.
    """
    rms_n = reference.rms_force(reference.forces(newton_x, model, a2))
    rms_l = reference.rms_force(reference.forces(lbfgs_x, model, a2))
    assert rms_n <= tolerance and rms_l <= tolerance
    e = (lbfgs_x - newton_x).reshape(-1)
    h_e = (hessian(newton_x, model, a2) @ e).reshape(-1, 2)
    assert reference.rms_force(h_e) <= SAME_MINIMUM * (rms_n + rms_l)


def lowest_eigenvalues(positions, a2, k=4, model=MODEL):
    h = hessian(positions, model, a2)
    return np.sort(scipy.sparse.linalg.eigsh(h, k=k, sigma=-0.05, which="LM", return_eigenvectors=False))


def test_kicked_circle_converges_quadratically_to_the_lbfgs_minimum():
    a2 = MODEL.a2_at(BELOW)
    start = circle(MODEL, BELOW) + seeded_noise(2 * MODEL.N, KICK, seed=7)
    result = NewtonMinimizer(MODEL).minimize(start, a2, TOLERANCE)
    assert result.converged and not result.saddle
    assert result.iterations <= 6  # quadratic convergence from a kick: 3 here
    assert_same_minimum(result.positions, lbfgs(start, a2), a2)
    # and it is the circular equilibrium (the only minimum below the onset), within the bound
    # of tests/test_relaxation.py: 2 tolerance / (lowest n = 0 eigenvalue, rotation removed)
    centred = result.positions - result.positions.mean(axis=0)
    radii = np.linalg.norm(centred, axis=1)
    error = np.subtract([radii[:MODEL.N].mean(), radii[MODEL.N:].mean()], circular_equilibrium(MODEL, BELOW))
    assert np.linalg.norm(error) <= 2.0 * TOLERANCE / mode_eigenvalues(MODEL, BELOW)[0, 0]


@pytest.fixture(scope="module")
def post_onset_state():
    """A minimum past the onset: the kicked circle at s = 0.12 relaxed by Newton (the collapse)."""
    assert linear_onset(MODEL, max_strain=0.5).onset_strain < PAST
    result = NewtonMinimizer(MODEL).minimize(circle(MODEL, PAST) + seeded_noise(2 * MODEL.N, KICK, seed=7),
                                             MODEL.a2_at(PAST), TOLERANCE)
    assert result.converged and not result.saddle
    return result.positions


def test_post_onset_step_converges_to_the_lbfgs_minimum(post_onset_state):
    """The next shrink step (delta = 5e-4) with a kick, from the same start for both minimizers."""
    strain = PAST + 5e-4
    a2 = MODEL.a2_at(strain)
    start = post_onset_state + seeded_noise(2 * MODEL.N, KICK, seed=8)
    result = NewtonMinimizer(MODEL).minimize(start, a2, TOLERANCE)
    assert result.converged and not result.saddle
    assert_same_minimum(result.positions, lbfgs(start, a2), a2)
    assert lowest_eigenvalues(result.positions, a2)[2] > 0  # a minimum: H >= 0 up to rigid motions


def test_newton_does_not_stop_on_the_unstable_circle():
    """Past the onset the circle is a saddle (lowest eigenvalue -0.011).  With a kick of 1e-9
    its RMS force is below the tolerance, so a residual test alone would accept it;
    Newton must leave it for a minimum of lower energy."""
    a2 = MODEL.a2_at(PAST)
    start = circle(MODEL, PAST) + seeded_noise(2 * MODEL.N, 1e-9, seed=7)
    assert lowest_eigenvalues(start, a2)[0] < -1e-3
    assert reference.rms_force(reference.forces(start, MODEL, a2)) <= TOLERANCE
    result = NewtonMinimizer(MODEL).minimize(start, a2, TOLERANCE)
    assert result.converged and not result.saddle
    assert reference.energy(result.positions, MODEL, a2) < reference.energy(start, MODEL, a2) - 1.0
    assert lowest_eigenvalues(result.positions, a2)[2] > 0


def test_iteration_limit_returns_unconverged_without_raising():
    a2 = MODEL.a2_at(PAST)
    start = circle(MODEL, PAST) + seeded_noise(2 * MODEL.N, KICK, seed=7)
    result = NewtonMinimizer(MODEL, max_iterations=2).minimize(start, a2, TOLERANCE)
    assert not result.converged and result.iterations == 2
    assert np.all(np.isfinite(result.positions))
    assert reference.energy(result.positions, MODEL, a2) < reference.energy(start, MODEL, a2)


def test_not_finite_start_is_unconverged():
    start = circle(MODEL, BELOW)
    start[3] = np.nan
    result = NewtonMinimizer(MODEL).minimize(start, MODEL.a2_at(BELOW), TOLERANCE)
    assert not result.converged and result.iterations == 0


def test_bad_iteration_count_is_refused():
    with pytest.raises(ParameterError, match="max_iterations"):
        NewtonMinimizer(MODEL, max_iterations=0)


# ------------------------------------------------------------ through the relaxer
SMALL = ModelParameters(N=24, R0=3.0, J=0.5)  # tests/test_relaxation.py's model (neighbour normals)


def make_relaxer(model=SMALL, strain=0.02, tolerance=1e-7, **options):
    options = {"max_residual": 10 * tolerance, "platform": "Reference", "minimizer": "newton", **options}
    return QuasiStaticRelaxer(model, circle(model, strain), model.a2_at(strain), tolerance, **options)


def test_relaxer_newton_step_matches_the_lbfgs_step():
    kick = seeded_noise(2 * SMALL.N, 1e-4, seed=3)
    a2 = SMALL.a2_at(0.021)
    reports, states = [], []
    for minimizer in ("newton", "lbfgs"):
        relaxer = make_relaxer(minimizer=minimizer)
        reports.append(relaxer.relax(a2, kick=kick))
        states.append(relaxer.current)
    assert reports[0].minimizer_calls == 1 and reports[0].newton_iterations >= 1
    assert reports[1].newton_iterations == 0
    assert_same_minimum(states[0], states[1], a2, model=SMALL, tolerance=1e-7)
    relaxer = make_relaxer()
    relaxer.relax(a2, kick=kick)
    rings = relaxer.rings  # the context is brought to the Newton result on access
    np.testing.assert_array_equal(rings.positions(), relaxer.current)


def test_relaxer_restore_is_bitwise_with_newton():
    relaxer = make_relaxer()
    relaxer.relax(SMALL.a2_at(0.021), kick=seeded_noise(2 * SMALL.N, 1e-4, seed=3))
    saved = relaxer.state()
    kick = seeded_noise(2 * SMALL.N, 1e-4, seed=4)
    expected = relaxer.relax(SMALL.a2_at(0.022), kick=kick)
    again = make_relaxer(strain=0.0)
    again.restore(saved)
    assert again.relax(SMALL.a2_at(0.022), kick=kick) == expected
    np.testing.assert_array_equal(again.current, relaxer.current)


def test_relaxer_falls_back_to_lbfgs_and_fails_cleanly():
    """A tolerance below round-off: Newton cannot reach it, L-BFGS takes over from where
    Newton stopped, and the step fails with RunFailure, ``current`` unchanged."""
    relaxer = make_relaxer(tolerance=1e-15, max_residual=1e-14, max_iterations=20)
    before = relaxer.current.copy()
    with pytest.raises(RunFailure, match="above the limit"):
        relaxer.relax(SMALL.a2_at(0.021), kick=seeded_noise(2 * SMALL.N, 1e-3, seed=1))
    np.testing.assert_array_equal(relaxer.current, before)


def test_unknown_minimizer_is_refused():
    with pytest.raises(ParameterError, match="minimizer"):
        make_relaxer(minimizer="bfgs")
