"""Invariance, as tested properties: on every protocol, the trajectory and the events
up to a strain s depend on none of the settings that are not physics.

Not physics: where the run stops (``max_strain``, which also sets no automatic time step),
how often it writes (``report_every``, ``trajectory_every``, ``checkpoint_every``), whether
the command draws figures (``--no-plots``, ``--no-gif``), and a kill and resume at a step.
(``delta``, how often a finite-rate run looks: tests/test_finite_rate_stepper.py.)  The
arithmetic of a step is the same in every variant, so the files are compared bit for bit:
the rows of ``observables.csv`` (by line), the spectra, the final state and the events.

Each protocol runs a small system that goes through a first generation and a breakdown
in one or two seconds (N = 24 or 48).
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mdwrinkle
from mdwrinkle.cli import main
from mdwrinkle.config.overrides import apply_overrides
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.runner.shrink_run import run_shrink
from runs import write_system
from helpers.timeouts import SAFETY_NET_S

#: What the runs write, often (so that every variant crosses several of each).
OUTPUTS = {"protocol.report_every": 2, "protocol.trajectory_every": 3,
           "protocol.checkpoint_every": 5, "protocol.platform": "Reference"}

#: Per protocol: the system (over the default one), and a shorter max_strain between its
#: first generation and its breakdown.  Measured: quasistatic first generation 0.016,
#: breakdown 0.028; finite_rate (automatic implicit dt) 0.09 and 0.115; paper_cg 0.074
#: and 0.076.
SYSTEMS = {
    "quasistatic": ({"model.N": 24, "model.R0": 3.0, "model.J": 0.01, "model.bending": "neighbor",
                     "protocol.kind": "quasistatic", "protocol.delta": 1e-3,
                     "protocol.max_strain": 0.03}, 0.02),
    "finite_rate": ({"model.N": 48, "model.R0": 6.0, "protocol.delta": 1e-3,
                     "protocol.max_strain": 0.12}, 0.1),
    "paper_cg": ({"model.N": 48, "model.R0": 4.0, "model.J": 0.005, "protocol.kind": "paper_cg",
                  "protocol.delta": 2e-3, "protocol.ftol": 1e-8, "protocol.max_strain": 0.09,
                  "noise.symmetry_breaking": "kick"}, 0.075),
}


def system_of(protocol: str, **more) -> SystemParameters:
    """The small system of ``protocol`` with :data:`OUTPUTS` and ``more`` (``KEY=value``)."""
    return apply_overrides(mdwrinkle.default_system(), {**SYSTEMS[protocol][0], **OUTPUTS, **more})


def rows(folder: Path) -> dict[int, str]:
    """The lines of ``observables.csv`` by their step (the header and its comment by -1)."""
    lines = (folder / "observables.csv").read_text().splitlines()
    head = [line for line in lines if line.startswith("#") or line.startswith("step,")]
    return {-1: "\n".join(head), **{int(line.split(",")[0]): line for line in lines
                                    if line not in head}}


def arrays(folder: Path, name: str) -> dict[str, np.ndarray]:
    with np.load(folder / name) as data:
        return {key: data[key] for key in data.files}


def frames_by_strain(folder: Path) -> dict[float, np.ndarray]:
    """The frames of ``trajectory.dcd`` by their strain."""
    import mdtraj

    xyz = mdtraj.load(str(folder / "trajectory.dcd"), top=str(folder / "topology.pdb")).xyz
    strains = np.load(folder / "trajectory_strain.npy")
    assert len(strains) == len(xyz)
    return dict(zip(strains.tolist(), xyz))


def events(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())["events"]


def assert_same_files(a: Path, b: Path) -> None:
    """The two run folders hold the same trajectory and events, bit for bit."""
    assert (a / "observables.csv").read_bytes() == (b / "observables.csv").read_bytes()
    for name in ("spectra.npz", "final_state.npz"):
        first, second = arrays(a, name), arrays(b, name)
        assert first.keys() == second.keys(), name
        for key in first:
            np.testing.assert_array_equal(first[key], second[key], err_msg=f"{name}: {key}")
    assert events(a) == events(b)


@pytest.fixture(scope="module", params=list(SYSTEMS))
def base(request, tmp_path_factory):
    """``(protocol, system, folder, summary)`` of the whole run of each protocol."""
    protocol = request.param
    system = system_of(protocol)
    folder = tmp_path_factory.mktemp(protocol) / "base"
    summary = run_shrink(system, folder)
    assert summary["first_generation"] is not None and summary["breakdown"] is not None, summary
    return protocol, system, folder, summary


def test_where_the_run_stops_changes_nothing_before_it(base, tmp_path):
    protocol, system, folder, summary = base
    short = SYSTEMS[protocol][1]
    assert summary["first_generation"]["strain"] < short < summary["breakdown"]["strain"]
    cut = run_shrink(system.replace(protocol={"max_strain": short}), tmp_path)
    assert cut["stepper"].get("dt") == summary["stepper"].get("dt")  # the automatic dt too
    whole, part = rows(folder), rows(tmp_path)
    last = max(part)
    assert [s for s in whole if s <= last] == [s for s in part if s in whole]
    assert all(part[s] == whole[s] for s in part if s in whole)
    assert len([s for s in part if s not in whole]) <= 1  # at most the row of the last step
    # the events up to the shorter end: the same, bit for bit (strains, modes, amplitudes)
    before = {name: event for name, event in events(folder).items() if event["step"] <= last}
    assert events(tmp_path) == before and "first_generation" in before
    spectra_whole, spectra_part = arrays(folder, "spectra.npz"), arrays(tmp_path, "spectra.npz")
    common = np.isin(spectra_whole["step"], spectra_part["step"])
    mine = np.isin(spectra_part["step"], spectra_whole["step"])
    for key in spectra_part:
        if len(spectra_part[key]) == len(spectra_part["step"]):  # one per row (not "mode")
            np.testing.assert_array_equal(spectra_part[key][mine], spectra_whole[key][common])


def test_how_often_the_run_writes_changes_nothing(base, tmp_path):
    protocol, system, folder, summary = base
    # the trajectory and checkpoints: the same files, bit for bit
    other = system.replace(protocol={"trajectory_every": 7, "checkpoint_every": 3})
    run_shrink(other, tmp_path / "written")
    assert_same_files(folder, tmp_path / "written")
    frames, written = frames_by_strain(folder), frames_by_strain(tmp_path / "written")
    common = frames.keys() & written.keys()
    assert len(common) >= 3
    for strain in common:
        np.testing.assert_array_equal(frames[strain], written[strain])
    # a row at every step: every row of the base run among them, bit for bit
    run_shrink(system.replace(protocol={"report_every": 1}), tmp_path / "every")
    whole, every = rows(folder), rows(tmp_path / "every")
    assert set(whole) <= set(every) and all(every[s] == whole[s] for s in whole)
    assert len(every) > len(whole)
    assert events(tmp_path / "every") == events(folder)
    first, second = arrays(folder, "final_state.npz"), arrays(tmp_path / "every", "final_state.npz")
    for key in first:
        np.testing.assert_array_equal(first[key], second[key])


def test_drawing_the_figures_changes_no_result(base, tmp_path):
    """``mdwrinkle run`` drawing its figures (and, on one protocol, the GIF: 7 s) writes the
    files of a run without any (``--no-plots`` is that run: :func:`run_shrink`)."""
    protocol, system, folder, summary = base
    path = write_system(system, tmp_path / "system.toml")
    gif = [] if protocol == "quasistatic" else ["--no-gif"]
    assert main(["run", str(path), "--out", str(tmp_path / "drawn"), "--quiet", *gif]) == 0
    assert (tmp_path / "drawn" / "plots").is_dir()
    assert any((tmp_path / "drawn" / "plots").glob("*.gif")) == (not gif)
    assert_same_files(folder, tmp_path / "drawn")


KILL = """
import os, sys
from mdwrinkle.config.schema import load_system
from mdwrinkle.runner.shrink_run import run_shrink
at = int(sys.argv[3])
run_shrink(load_system(sys.argv[1]), sys.argv[2], on_step=lambda step: os._exit(9) if step == at else None)
"""


def test_a_kill_at_a_step_resumes_to_the_same_files(base, tmp_path):
    """Killed (``os._exit`` at a step: nothing flushed or checkpointed there) at the step of
    the first generation, between two checkpoints: the rerun resumes to the files of the
    uninterrupted run, bit for bit (a call stopped at a step, ``max_steps``:
    tests/test_run.py, tests/test_finite_rate.py)."""
    protocol, system, folder, summary = base
    at = summary["events"]["first_generation"]["step"]
    at += 1 if at % 5 == 0 else 0  # not a checkpoint
    assert at < summary["events"]["breakdown"]["step"]
    path = write_system(system, tmp_path / "system.toml")
    done = subprocess.run([sys.executable, "-c", KILL, str(path), str(tmp_path / "killed"), str(at)],
                          capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert done.returncode == 9, done.stderr
    with np.load(tmp_path / "killed" / "checkpoint.npz") as data:
        meta = json.loads(str(data["meta"]))
    assert not meta["finished"] and at - 5 < meta["step"] < at  # the last checkpoint before it
    run_shrink(system, tmp_path / "killed")
    assert_same_files(folder, tmp_path / "killed")
