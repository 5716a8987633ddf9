"""Quasi-static minimization with ``[model.extra.excluded_volume]``: no discrete step jumps
a particle through a segment of the other chain (mdwrinkle.protocols.quasistatic.safe_step).

The repulsion keeps the chains apart only under a continuous motion; these tests build
states from which an unconstrained step lands crossed and check, with mdwrinkle's own
crossing check (:func:`mdwrinkle.detect.contact.contact_or_crossing`), that the relaxer
does not cross, and that Newton's and the L-BFGS fallback's every trial state lies within
the term's safe step of a state evaluated before it."""

import math

import numpy as np
import pytest

from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.detect.contact import chain_gap, contact_or_crossing
from mdwrinkle.model.engine import ReferenceEngine
from mdwrinkle.model.geometry import ring
from mdwrinkle.model.terms.registry import terms_of
from mdwrinkle.protocols.quasistatic.newton import MAX_ITERATIONS, MAX_ITERATIONS_CAPPED, NewtonMinimizer
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer
from mdwrinkle.protocols.quasistatic.safe_step import largest_safe_step, limit_step, safe_terms
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance
from mdwrinkle.theory.stability import circular_equilibrium

N = 48
TABLE = {"N": N, "R0": 4.0, "a3": 0.3, "J": 0.005, "V1": 50.0, "V2": 2.0, "V3": 1.0,
         "bending": "bond"}
SYSTEM = system_from_dict({"model": {**TABLE, "extra": {"excluded_volume": {}}}})
MODEL = SYSTEM.model
PLAIN = system_from_dict({"model": TABLE}).model
TOLERANCE = automatic_tolerance(SYSTEM)


def circle(model, strain):
    r1, r2 = circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


class Recording(ReferenceEngine):
    """The reference engine, keeping every state it evaluates."""

    def __init__(self, model):
        super().__init__(model)
        self.states = []

    def energy_and_forces(self, positions, a2):
        self.states.append(np.array(positions, dtype=float))
        return super().energy_and_forces(positions, a2)


def largest_move(a, b) -> float:
    return float(np.sqrt(np.max(np.sum((a - b) ** 2, axis=1))))


def assert_each_within_a_safe_step(states, model=MODEL):
    """Every state but the first lies within the term's safe step of some earlier one
    (Newton: its base state; L-BFGS-B: its box's centre)."""
    terms = safe_terms(model)
    safe = [largest_safe_step(terms, x) for x in states]
    for k in range(1, len(states)):
        assert any(largest_move(states[k], states[j]) <= safe[j] * (1 + 1e-9)
                   for j in range(k - 1, -1, -1)), f"state {k} jumped farther than a safe step"


def test_the_safe_step_is_a_quarter_of_the_smallest_distance_and_none_without_the_term():
    x = circle(MODEL, 0.0)
    (term,) = terms_of(MODEL)
    assert term.largest_safe_step(x) == pytest.approx(0.25 * chain_gap(x))
    assert safe_terms(PLAIN) == ()
    assert largest_safe_step(safe_terms(PLAIN), x) == math.inf
    y = x + 1.0
    assert limit_step(x, y, math.inf) is y
    assert largest_move(limit_step(x, y, 0.1), x) == pytest.approx(0.1)
    # capped steps need more of them: Newton's default limit follows the term
    assert NewtonMinimizer(MODEL).max_iterations == MAX_ITERATIONS_CAPPED > MAX_ITERATIONS
    assert NewtonMinimizer(PLAIN).max_iterations == MAX_ITERATIONS


def test_an_extrapolated_guess_through_the_other_chain_does_not_cross():
    """The J = 0.01 crossing of the quick map: after a step that moved the rings far, the
    extrapolated guess 2 x_k - x_{k-1} put particles beyond the other chain, and the
    minimizer started there, crossed (here with the run's kick, so that the guess is
    minimized as it stands)."""
    strain = 0.01
    current = circle(MODEL, strain)
    previous = current.copy()
    outward = current[N + 5] / np.linalg.norm(current[N + 5])
    previous[N + 5] -= 0.5 * outward  # the extrapolation carries it 0.5 outward, past the outer chain
    kick = 3e-4 * np.random.default_rng(1).standard_normal(current.shape)
    assert contact_or_crossing(MODEL, 2.0 * current - previous + kick)[0] == "crossing"
    for minimizer in ("newton", "lbfgs"):
        relaxer = QuasiStaticRelaxer(MODEL, current, MODEL.a2_at(strain), TOLERANCE, 10 * TOLERANCE,
                                     minimizer=minimizer, engine=ReferenceEngine(MODEL))
        relaxer.restore({"current": current, "previous": previous, "a2": MODEL.a2_at(strain)})
        report = relaxer.relax(MODEL.a2_at(strain + 1e-4), kick)
        assert report.rms_force <= TOLERANCE
        assert contact_or_crossing(MODEL, relaxer.current)[0] is None, minimizer


def test_newton_never_steps_farther_than_the_safe_step():
    """The collapse from the unstable circle (s = 0.09, s_c = 0.065) into contact: every trial
    state lies within a safe step of an earlier one (without the cap, steps reach 0.3)."""
    strain = 0.09
    start = circle(MODEL, strain) + 1e-4 * np.random.default_rng(0).standard_normal((2 * N, 2))
    engine = Recording(MODEL)
    result = NewtonMinimizer(MODEL, engine=engine).minimize(start, MODEL.a2_at(strain), TOLERANCE)
    assert result.converged
    assert contact_or_crossing(MODEL, result.positions)[0] == "contact"
    assert largest_move(result.positions, start) > 4 * largest_safe_step(safe_terms(MODEL), start)
    assert_each_within_a_safe_step(engine.states)


def oval(amplitude=0.5):
    """The circle of s = 0 with both chains pushed out by ``amplitude cos 2 phi``: it relaxes
    back by several safe steps (0.075 here)."""
    x = circle(MODEL, 0.0)
    phi = np.arctan2(x[:, 1], x[:, 0])
    return x * (1.0 + amplitude * np.cos(2.0 * phi) / np.linalg.norm(x, axis=1))[:, None]


def test_the_lbfgs_fallback_stays_in_boxes_of_the_safe_step():
    """The first 300 iterations of one L-BFGS call from the oval (L-BFGS needs about 20 000 to
    converge on its soft mode): they move it by several safe steps, one box at a time."""
    engine = Recording(MODEL)
    start = oval()
    relaxer = QuasiStaticRelaxer(MODEL, start, MODEL.a2_0, TOLERANCE, 10 * TOLERANCE,
                                 max_iterations=300, minimizer="lbfgs", engine=engine)
    x, _ = relaxer._lbfgs(start)
    assert largest_move(x, start) > 2 * largest_safe_step(safe_terms(MODEL), start)
    assert_each_within_a_safe_step(engine.states)
