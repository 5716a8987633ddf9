"""analysis/paper_cg_contact_verdict.py in its --tiny mode (the tests' saved collapse state,
N = 48): the CG's state, the CG continued and Newton with the term, measured."""

import re

from analysis import paper_cg_contact_verdict


def test_the_contact_verdict_relaxes_the_saved_collapse_to_a_minimum(capsys):
    assert paper_cg_contact_verdict.main(["--tiny"]) == 0
    text = capsys.readouterr().out
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in text.splitlines()
            if line.startswith("| ") and not line.startswith("| state")}
    assert set(rows) == {"paper_cg's state", "CG continued", "Newton + term"}
    newton = rows["Newton + term"]
    assert float(newton[0]) <= 1e-8 and "converged True" in newton[-1]
    # three rigid motions near zero, then positive: a minimum, not the CG's saddle
    lowest = [float(v) for v in newton[3].split(",")]
    assert all(abs(v) < 1e-8 for v in lowest[:3]) and lowest[3] > 0
    assert float(rows["paper_cg's state"][3].split(",")[0]) < 0
    assert newton[7].strip() == "none"  # no crossing
    assert re.search(r"\d+ iterations, (ftol met|at itmax)", rows["CG continued"][-1])


def test_the_iteration_cost_table_has_each_configuration(capsys):
    from analysis import paper_cg_iteration_cost

    assert paper_cg_iteration_cost.main(["--steps", "2", "--repeats", "1", "--no-lammps"]) == 0
    rows = [line.split("|")[1:-1] for line in capsys.readouterr().out.splitlines()
            if line.startswith("| ") and "configuration" not in line]
    assert [r[0].strip() for r in rows] == ["openmm, Eq. (sim) alone", "reference, Eq. (sim) alone",
                                            "openmm, + excluded volume", "reference, + excluded volume"]
    assert all(float(r[1]) > 0 and float(r[3]) >= 1 for r in rows)


def test_count_steps_for_an_instruction_count_runs_those_shrink_steps(tmp_path, capsys):
    """--count-steps K (what valgrind counts): K steps of the NumPy engine + excluded volume
    from the given state, their iterations printed (none at K = 0); refused without a state."""
    import numpy as np
    import pytest

    from analysis import paper_cg_iteration_cost
    from mdwrinkle.config.schema import load_system
    from mdwrinkle.model.geometry import initial_positions

    model = load_system(paper_cg_iteration_cost.SYSTEM).model
    state = tmp_path / "state.npz"
    np.savez(state, positions=initial_positions(model), strain=0.01)
    assert paper_cg_iteration_cost.main(["--count-steps", "1", "--contact", str(state)]) == 0
    assert int(capsys.readouterr().out.split(":")[1]) >= 1
    assert paper_cg_iteration_cost.main(["--count-steps", "1", "--contact", str(state), "--alone"]) == 0
    assert int(capsys.readouterr().out.split(":")[1]) >= 1
    assert paper_cg_iteration_cost.main(["--count-steps", "0", "--contact", str(state)]) == 0
    assert int(capsys.readouterr().out.split(":")[1]) == 0
    with pytest.raises(SystemExit, match="--contact"):
        paper_cg_iteration_cost.main(["--count-steps", "1"])


def test_the_verdict_carries_newtons_state_on_in_strain(capsys):
    """--continue-steps: Newton's minimum at s = 0.09 followed two quasi-static steps of 1e-3,
    each converged, no crossing, the strain of each step in its row."""
    assert paper_cg_contact_verdict.main(["--tiny", "--continue-steps", "2", "--continue-delta", "1e-3"]) == 0
    text = capsys.readouterr().out
    rows = [line.split("|")[1:-1] for line in text.splitlines() if line.startswith("| continued")]
    assert [r[0].strip() for r in rows] == ["continued, s = 0.09100", "continued, s = 0.09200"]
    for r in rows:
        assert float(r[1]) <= 1e-8 and "converged True" in r[-1]
        assert r[8].strip() == "none"
        assert float(r[4].split(",")[3]) > 0  # past the three rigid motions: a minimum


def test_the_continuation_refuses_a_bad_delta(capsys):
    import pytest

    with pytest.raises(SystemExit) as stop:
        paper_cg_contact_verdict.main(["--tiny", "--continue-delta", "0.5"])
    assert stop.value.code == 2
    assert "--continue-delta: got 0.5; accepted: 0 < delta < 0.1" in capsys.readouterr().err
