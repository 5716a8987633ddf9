"""The weakly nonlinear expansion of the first bifurcation (mdwrinkle.theory.bifurcation).

Three independent checks of the Landau coefficient ``C4``: the critical mode is a null
vector of the Hessian (finite differences of the reference forces); the energy with the
critical amplitude held fixed and every other degree of freedom minimized (Newton on the
constraints' complement) is ``C4 a^4`` at the onset; and where the bifurcation is
supercritical, the quasi-static protocol's own stepper, started near the circle, follows
``a(s) = A sqrt(s - s_c)``.
"""

import json
import math

import numpy as np
import pytest

from mdwrinkle.cli import main
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.model import reference
from mdwrinkle.protocols.registry import make_stepper
from mdwrinkle.theory import bifurcation
from mdwrinkle.theory.stability import linear_onset

#: A small finite-mode reading (N = 48, n_c = 14): supercritical.
SMALL = {"N": 48, "R0": 5.0, "J": 0.01, "V1": 50.0, "V2": 2.0, "V3": 1.0, "bending": "bond"}
#: Larger rings with a stiff strip (N = 100, J = 1, n_c = 6): subcritical.
STIFF = {**SMALL, "N": 100, "R0": 10.0, "J": 1.0}

#: Relative agreement of C4 with the constrained minimizations: their energies carry the
#: a^6 term, (a / a_branch)^2 of C4 at the amplitudes used.
CONSTRAINED_RTOL = 5e-3

#: The amplitude along the quasi-static branch against A sqrt(s - s_c) (the issue's 5 %).
BRANCH_RTOL = 0.05


def model_of(values):
    return system_from_dict({"model": values}).model


@pytest.fixture(scope="module")
def small():
    model = model_of(SMALL)
    return model, bifurcation.landau_expansion(model)


def test_the_critical_mode_is_a_null_vector_of_the_hessian_at_the_onset(small):
    model, expansion = small
    s_c, n = expansion.onset_strain, expansion.mode
    x0 = bifurcation.circular_state(model, s_c)
    v = bifurcation.critical_mode(model, s_c, n)
    h = 1e-6
    hv = -(reference.forces(x0 + h * v, model, model.a2_at(s_c))
           - reference.forces(x0 - h * v, model, model.a2_at(s_c))) / (2 * h)
    scale = -(reference.forces(x0 + h * x0, model, model.a2_at(s_c))
              - reference.forces(x0 - h * x0, model, model.a2_at(s_c))) / (2 * h)
    assert np.linalg.norm(hv) < 1e-6 * np.linalg.norm(scale)
    # the convention: the outer chain's radial displacement is cos(n phi)
    phi = 2 * np.pi * np.arange(model.N) / model.N
    radial = np.einsum("ij,ij->i", v[:model.N], np.column_stack((np.cos(phi), np.sin(phi))))
    assert np.allclose(radial, np.cos(n * phi), atol=1e-12)


def test_the_quartic_coefficient_is_the_constrained_minimum(small):
    model, expansion = small
    assert expansion.kind == "supercritical" and expansion.quartic > 0
    assert expansion.quartic_uncertainty < 1e-2 * expansion.quartic
    assert abs(expansion.cubic) < 1e-6 * expansion.quartic  # no cubic term: 3 n_c != N
    for a in (0.004, 0.008):
        energy, _ = bifurcation.constrained_energy(model, expansion.onset_strain, expansion.mode, a)
        assert energy / a ** 4 == pytest.approx(expansion.quartic, rel=CONSTRAINED_RTOL)


def test_a_stiff_strip_is_subcritical_and_the_constrained_energy_agrees():
    model = model_of(STIFF)
    expansion = bifurcation.landau_expansion(model)
    assert expansion.kind == "subcritical" and expansion.amplitude_prefactor is None
    energy, _ = bifurcation.constrained_energy(model, expansion.onset_strain, expansion.mode, 0.01)
    assert energy < 0
    assert energy / 0.01 ** 4 == pytest.approx(expansion.quartic, rel=CONSTRAINED_RTOL)
    with pytest.raises(ValueError, match="subcritical"):
        expansion.amplitude(expansion.onset_strain + 1e-3)


def test_the_quasistatic_protocol_follows_the_predicted_branch(small):
    """The quasi-static stepper (Newton, tight tolerance), placed on the circle with a tiny
    displacement along the critical mode just past s_c, finds the branch by itself."""
    model, expansion = small
    system = system_from_dict({"model": SMALL, "protocol": {
        "kind": "quasistatic", "tolerance": 1e-12, "engine": "reference", "max_strain": 0.5}})
    s_c, n = expansion.onset_strain, expansion.mode
    start = s_c + 2e-6
    x = bifurcation.circular_state(model, start) + 1e-5 * bifurcation.critical_mode(model, start, n)
    stepper = make_stepper(system, x)
    stepper.place(x, start)
    phi = 2 * np.pi * np.arange(model.N) / model.N
    checked = 0
    for k in range(1, 16):
        strain = start + 4e-6 * k
        stepper.advance(strain)
        outer = stepper.positions[:model.N]
        r = np.linalg.norm(outer - outer.mean(axis=0), axis=1)
        amplitude = math.hypot(2 / model.N * np.sum(r * np.cos(n * phi)),
                               2 / model.N * np.sum(r * np.sin(n * phi)))
        if strain - s_c >= 1.5e-5:
            assert amplitude == pytest.approx(expansion.amplitude(strain), rel=BRANCH_RTOL)
            checked += 1
    assert checked >= 10


def test_stability_nonlinear_prints_the_coefficient_and_the_kind(tmp_path, capsys):
    system = tmp_path / "small.toml"
    system.write_text("[model]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in SMALL.items()))
    assert main(["stability", str(system), "--nonlinear"]) == 0
    out = capsys.readouterr().out
    assert "supercritical" in out and "a(s) = " in out and "C4 = " in out
    assert main(["stability", str(system), "--nonlinear", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    model = model_of(SMALL)
    assert data["mode"] == linear_onset(model, data["nonlinear"]["onset_strain"] + 0.1).mode
    assert data["nonlinear"]["kind"] == "supercritical"
    # the command searches the onset on its own grid (up to the default max_strain): the same
    # s_c to brentq's 1e-14, hence C4 to the finite differences' round-off
    assert data["nonlinear"]["quartic"] == pytest.approx(
        bifurcation.landau_expansion(model).quartic, rel=1e-6)
