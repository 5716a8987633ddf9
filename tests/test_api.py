"""The Python API (issue 19): lazy top-level names, user reporters in OpenMM's shape, events
as attributes, load_run, library errors in library words, and the example script."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mdwrinkle
from mdwrinkle.config.overrides import apply_overrides
from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS

ROOT = Path(__file__).resolve().parent.parent

#: A small finite-rate system (the default one, smaller): s_c = 0.0592 (n = 15), a first
#: generation near s = 0.09 and a breakdown near 0.11; about 2 s.
SMALL = {"model.N": 48, "model.R0": 6.0, "protocol.max_strain": 0.12,
         "protocol.report_every": 5, "protocol.trajectory_every": 10,
         "protocol.checkpoint_every": 40}


def small_system(**more):
    return apply_overrides(mdwrinkle.default_system(), {**SMALL, **more})


def test_import_is_light_and_lists_the_api():
    code = ("import sys, mdwrinkle; heavy = ('numpy', 'openmm', 'pandas', 'mdtraj', 'matplotlib',"
            " 'scipy'); print(sorted({m.split('.')[0] for m in sys.modules} & set(heavy)))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stdout + done.stderr
    names = set(dir(mdwrinkle))
    for name in ("load_system", "default_system", "ShrinkRun", "load_run", "RunResult",
                 "Reporter", "RunState", "ParameterError"):
        assert name in names and getattr(mdwrinkle, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        mdwrinkle.nothing  # noqa: B018


class EveryTen:
    """A reporter in OpenMM's tuple shape, asking for the energy."""

    on_events = False

    def __init__(self):
        self.states = []

    def describeNextReport(self, run):  # noqa: N802
        return (10 - run.currentStep % 10, True, False, False, True)

    def report(self, run, state):
        self.states.append(state)


class DictShape:
    """OpenMM >= 8.1's dict shape, no energy, and reports at events too."""

    on_events = True

    def __init__(self):
        self.steps = []

    def describeNextReport(self, run):  # noqa: N802
        return {"steps": 25 - run.currentStep % 25, "energy": False}

    def report(self, run, state):
        assert state.energy is None
        self.steps.append((state.step, dict(state.events)))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("api") / "run"
    run = mdwrinkle.ShrinkRun(small_system(), folder)
    every_ten, dict_shape = EveryTen(), DictShape()
    run.reporters.append(every_ten)
    run.reporters += [dict_shape]
    run.run()
    return run, every_ten, dict_shape, folder


def test_user_reporters_get_the_runs_state_on_their_schedule(small_run):
    run, every_ten, dict_shape, folder = small_run
    assert [s.step for s in every_ten.states] == list(range(10, run.step + 1, 10))
    # the state handed over is the run's: its energy is the one observables.csv records
    obs = mdwrinkle.load_run(folder).observables.set_index("step")
    for state in every_ten.states:
        assert state.strain == pytest.approx(obs.loc[state.step, "strain"], abs=1e-12)
        assert state.energy == obs.loc[state.step, "energy"]  # same evaluation, same digits
        assert state.positions.shape == (2 * 48, 2)
    # the dict shape: every 25 steps, and at each event (on_events = True)
    steps = [step for step, _ in dict_shape.steps]
    events = run.summary.events
    assert set(range(25, run.step + 1, 25)) <= set(steps)
    assert {e["step"] for e in events.values()} <= set(steps)
    last_events = dict_shape.steps[-1][1]
    assert set(last_events) == set(events)


def test_a_reporter_must_have_the_shape():
    run = mdwrinkle.ShrinkRun.__new__(mdwrinkle.ShrinkRun)
    from mdwrinkle.runner.openmm_reporters import ReporterList

    reporters = ReporterList(run)
    with pytest.raises(TypeError, match="describeNextReport"):
        reporters.append(object())

    class Zero(EveryTen):
        def describeNextReport(self, run):  # noqa: N802
            return (0,)

    reporters.append(Zero())
    with pytest.raises(ValueError, match="integer >= 1"):
        reporters[0].next_report(3)


def test_events_are_attributes_of_the_run_and_of_the_result(small_run):
    run, _, _, folder = small_run
    result = mdwrinkle.load_run(folder)
    assert run.first_generation is not None and run.breakdown is not None
    assert run.first_generation == result.first_generation == result.summary.first_generation
    assert run.breakdown == result.breakdown
    assert result.first_generation.strain > result.summary.linear_stability["onset_strain"]
    assert result.system == small_system()
    assert "first generation: s = " in repr(result)
    # a finite-rate run with a breakdown satisfies the schema too (tests/test_outputs.py)
    import jsonschema

    from mdwrinkle.runner.summary import schema

    jsonschema.validate(result.as_dict(), schema(), cls=jsonschema.Draft202012Validator)


def test_load_run_reads_every_file(small_run):
    run, _, _, folder = small_run
    result = mdwrinkle.load_run(folder)
    obs = result.observables
    assert list(obs.columns) == list(OBSERVABLE_COLUMNS)
    assert obs.attrs["meanings"]["strain"] == OBSERVABLE_COLUMNS["strain"]
    assert obs.attrs["units"]["energy"] == "E"
    with np.load(folder / "spectra.npz") as data:
        assert np.array_equal(result.spectra["outer"], data["outer"])
        assert len(obs) == len(data["strain"])  # one spectra row per observables row
    traj = result.trajectory
    assert traj.n_frames == len(result.frame_strain) > 2
    assert np.array_equal(traj.time, result.frame_strain)
    # the frame at the breakdown is the final state (float32 Angstrom in the DCD: ~1e-6 nm)
    assert traj.time[-1] == pytest.approx(run.summary.breakdown.strain)
    final = result.final_state["positions"]
    assert np.max(np.abs(traj.xyz[-1, :, :2] - final)) < 1e-5
    assert np.all(traj.xyz[:, :, 2] == 0)


def test_load_run_of_a_folder_without_a_run(tmp_path):
    with pytest.raises(ParameterError, match=f"{tmp_path}: holds no summary.json"):
        mdwrinkle.load_run(tmp_path)


def test_library_errors_use_library_words(tmp_path):
    """No command-line option in what the library raises (the CLI names its options)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ParameterError) as info:
        mdwrinkle.ShrinkRun(small_system(), blocker)
    assert "--" not in str(info.value) and str(blocker) in str(info.value)
    from mdwrinkle import sweep

    with pytest.raises(ParameterError) as info:
        sweep.run_sweep(small_system(), [{"model.J": 0.01}], blocker, workers=0)
    assert "--" not in str(info.value) and "workers" in str(info.value)
    from mdwrinkle.cli import in_cli_words

    assert in_cli_words("refused; start afresh (overwrite=True)") == "refused; start afresh (--overwrite)"


def test_quickstart_example_runs(tmp_path):
    out = tmp_path / "quickstart"
    sets = [arg for key, value in SMALL.items() if key != "protocol.checkpoint_every"
            for arg in ("--set", f"{key}={value}")]
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), "--out",
                           str(out), *sets, "--set", "model.J=0.01"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = [line for line in done.stdout.splitlines() if line.startswith("  step ")]
    assert len(lines) >= 5 and f"reports made by our reporter: {len(lines)}" in done.stdout
    assert (out / "quickstart.png").stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["first_generation"] is not None
    assert f"first generation EventBrief(strain={summary['first_generation']['strain']}" in \
        done.stdout
