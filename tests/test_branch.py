"""The continued wrinkled branch (mdwrinkle.theory.branch) against independent checks:
every point is an equilibrium of the reference forces, the first points follow the
Landau prediction, and a point it calls stable is one the quasi-static protocol's stepper
keeps (and one it calls unstable, the stepper leaves)."""

import numpy as np
import pytest

from mdwrinkle.cli import main
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.model import reference
from mdwrinkle.protocols.registry import make_stepper
from mdwrinkle.theory.bifurcation import landau_expansion
from mdwrinkle.detect.contact import contact_or_crossing, excluded_volume_gap
from mdwrinkle.model.terms.excluded_volume import WCA_CUTOFF
from mdwrinkle.theory.branch import FORCE_TOLERANCE, continue_branch, mode_amplitude

#: A small finite-mode reading (N = 24, n_c = 10): supercritical.
SMALL = {"N": 24, "R0": 2.5, "J": 0.01, "V1": 50.0, "V2": 2.0, "V3": 1.0, "bending": "bond"}

#: The first branch points against A sqrt(s - s_c): the a^4 correction of the amplitude.
LANDAU_RTOL = 0.02


@pytest.fixture(scope="module")
def branch():
    model = system_from_dict({"model": SMALL}).model
    return model, continue_branch(model, points=40)


def test_every_point_is_an_equilibrium(branch):
    model, found = branch
    for point in found.points:
        forces = reference.forces(point.positions, model, model.a2_at(point.strain))
        assert np.max(np.abs(forces)) < 10 * FORCE_TOLERANCE
        assert point.amplitude == pytest.approx(mode_amplitude(model, point.positions,
                                                               found.expansion.mode))


def test_the_branch_starts_on_the_landau_prediction(branch):
    _, found = branch
    e = found.expansion
    for point in found.points[:3]:
        assert point.amplitude == pytest.approx(e.amplitude(point.strain), rel=LANDAU_RTOL)
    assert found.points[0].stable
    strains = [p.strain for p in found.points]
    assert strains[1] > strains[0] > e.onset_strain  # supercritical: past s_c


def test_stability_is_what_the_quasistatic_stepper_sees(branch):
    """From a stable point, a tiny shrink keeps the stepper on the branch; if the branch
    loses stability, the stepper leaves it from the first unstable point."""
    model, found = branch
    system = system_from_dict({"model": SMALL, "protocol": {
        "kind": "quasistatic", "tolerance": 1e-12, "engine": "reference", "max_strain": 0.5}})
    n = found.expansion.mode
    stable = [p for p in found.points if p.stable]
    point = stable[len(stable) // 2]
    stepper = make_stepper(system, point.positions)
    stepper.place(point.positions, point.strain)
    stepper.advance(point.strain + 1e-7)
    assert mode_amplitude(model, stepper.positions, n) == pytest.approx(point.amplitude, rel=1e-2)
    unstable = [p for p in found.points if not p.stable and p.eigenvalues[0] < -1e-4]
    assert unstable, "the branch of this system loses stability within its 40 points"
    first = unstable[0]
    grows = first.modes[0]  # the mode of the eigenvector that went negative
    loose = make_stepper(system.replace(protocol={"tolerance": 1e-9}), first.positions)
    kicked = first.positions + 1e-6 * np.random.default_rng(0).normal(size=first.positions.shape)
    loose.place(kicked, first.strain)
    loose.advance(first.strain + 1e-7)
    assert mode_amplitude(model, loose.positions, grows) > 10 * mode_amplitude(
        model, first.positions, grows) + 1e-3


def test_the_branch_is_followed_until_the_chains_cross():
    """Without a contact term the continuation ends where the chains cross: that point is
    broken, every point before it is intact, and the chains came together on the way."""
    model = system_from_dict({"model": SMALL}).model
    found = continue_branch(model, points=200)
    assert found.stopped.startswith("crossing")
    assert found.events[-1]["event"] == "crossing"
    *before, last = found.points
    assert contact_or_crossing(model, last.positions)[0] == "crossing"
    assert all(contact_or_crossing(model, p.positions)[0] is None for p in before)
    assert last.gap < 0.25 * found.points[0].gap
    assert len(found.points) < 200


#: The excluded volume of the contact test: its range 2^(1/6) sigma well below a3.
SIGMA = 0.15


def test_with_the_excluded_volume_the_branch_ends_at_contact():
    """With ``[model.extra.excluded_volume]`` the branch ends at contact: every point is
    outside the term's range, and the last is within one step of it."""
    model = system_from_dict({"model": {**SMALL, "extra": {
        "excluded_volume": {"sigma": SIGMA, "window": 3}}}}).model
    found = continue_branch(model, points=200)
    assert found.events[-1]["event"] == "contact"
    cutoff = WCA_CUTOFF * SIGMA
    gaps = [excluded_volume_gap(model, p.positions) for p in found.points]
    assert all(gap >= cutoff for gap in gaps[:-1])
    assert gaps[0] > 1.5 * cutoff
    assert gaps[-1] < 1.01 * cutoff
    for point in found.points:  # the term is part of the equilibria
        forces = reference.forces(point.positions, model, model.a2_at(point.strain))
        assert np.max(np.abs(forces)) < 10 * FORCE_TOLERANCE


def test_branch_command_writes_the_diagram(tmp_path, capsys):
    system = tmp_path / "small.toml"
    system.write_text("[model]\n" + "".join(
        f"{k} = {v!r}\n" if not isinstance(v, str) else f'{k} = "{v}"\n' for k, v in SMALL.items()))
    assert main(["branch", str(system), "--points", "5", "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "supercritical" in out and "stable: s - s_c = " in out
    for name in ("branch.csv", "branch.json", "branch.png"):
        assert (tmp_path / "b" / name).stat().st_size > 0
    rows = (tmp_path / "b" / "branch.csv").read_text().splitlines()
    assert len(rows) == 1 + 5
    assert rows[0].split(",")[-1] == "gap"
