"""The run's reporters (mdwrinkle.runner.reporters: observables rows and spectra in blocks)
and the user's reporters in OpenMM's shape (mdwrinkle.runner.openmm_reporters)."""

import numpy as np
import pytest

import mdwrinkle
from helpers.sample_runs import EveryTen
from helpers.systems import SMALL
from mdwrinkle.runner.files import read_observables
from mdwrinkle.runner.reporters import Reporter, SpectraReporter, TrajectoryReporter
from mdwrinkle.runner.shrink_run import ShrinkRun, run_shrink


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


@pytest.mark.parametrize("kind", ["quasistatic", "finite_rate"])
def test_rows_and_spectra_computed_in_blocks_are_those_of_each_report(tmp_path, monkeypatch, kind):
    """observables.csv and spectra.npz are the same byte for byte whether each report's row
    is computed at once or in blocks of 16 (the engine is left at the rest length the
    stepper set: L-BFGS reads it back), and the file never lags more than a block."""
    from mdwrinkle.runner.reporters import ObservablesReporter, SpectraReporter

    system = SMALL.replace(protocol={"kind": kind, "report_every": 1, "checkpoint_every": 1000,
                                     "rate": 2e-3})
    lag = []

    def rows_on_disk(step):
        lines = (tmp_path / "blocks" / "observables.csv").read_text().splitlines()
        lag.append(step + 1 - (len(lines) - 2))  # header and meaning line; row 0 at step 0

    block = ObservablesReporter.block_rows
    run_shrink(system, tmp_path / "blocks", on_step=rows_on_disk)
    for reporter in (ObservablesReporter, SpectraReporter):
        monkeypatch.setattr(reporter, "block_rows", 1)
    run_shrink(system, tmp_path / "each")
    assert max(lag) == block - 1 and min(lag) == 0
    for name in ("observables.csv", "spectra.npz"):
        assert (tmp_path / "blocks" / name).read_bytes() == (tmp_path / "each" / name).read_bytes()
    assert len(read_observables(tmp_path / "blocks" / "observables.csv")["step"]) == 31


def test_a_block_of_rows_leaves_the_engine_as_the_stepper_left_it(tmp_path):
    """The rows' energies are the engine's, at each row's own rest length; after a block
    the engine holds the stepper's rest length again (L-BFGS reads it back from there)."""
    run = ShrinkRun(SMALL.replace(protocol={"report_every": 2}), tmp_path)
    kept = []

    def flush_now(step):
        before = run.stepper.engine.a2
        pending = len(run.observables.pending)
        run.observables.save()
        kept.append((pending, run.stepper.engine.a2 == before))

    run.run(max_steps=6, on_step=flush_now)
    assert [pending for pending, _ in kept] == [1, 1, 0, 1, 0, 1]  # step 1 writes the start's row
    assert all(same for _, same in kept)


@pytest.mark.parametrize("every", [1, 3, 4])
def test_a_reporter_reports_on_the_multiples_of_its_interval(every):
    reporter = Reporter(every)
    for step in range(13):
        following = reporter.next_report(step)
        assert following > step and following % every == 0
        assert not any(k % every == 0 for k in range(step + 1, following))  # none skipped


def test_the_spectra_and_frames_resume_from_their_checkpoint(tmp_path):
    """What each reporter puts in a checkpoint is what a fresh reporter resumes from: the
    same spectra rows and frame strains, and its file written again from them."""
    run = ShrinkRun(SMALL, tmp_path / "run")
    run.run(max_steps=11)
    spectra_meta, spectra_arrays = run.spectra.checkpoint()
    frames_meta, frames_arrays = run.trajectory.checkpoint()
    assert len(spectra_arrays["spectra_step"]) == len(run.spectra.step) == 1 + 11 // 4
    assert frames_meta["frames"] == len(frames_arrays["trajectory_strain"]) == 1 + 11 // 5
    (tmp_path / "run" / "spectra.npz").unlink()
    spectra = SpectraReporter(tmp_path / "run", SMALL.protocol.report_every, SMALL.model.N)
    assert spectra.resume(spectra_meta, spectra_arrays) == []
    for key, value in run.spectra.arrays().items():
        np.testing.assert_array_equal(spectra.arrays()[key], value)
    with np.load(tmp_path / "run" / "spectra.npz") as written:  # the file is back
        np.testing.assert_array_equal(written["outer"], run.spectra.arrays()["outer"])
    frames = TrajectoryReporter(tmp_path / "run", SMALL.protocol.trajectory_every)
    frames.resume(frames_meta, frames_arrays)
    assert frames.strain == run.trajectory.strain and len(frames.trajectory.frames) == frames_meta["frames"]
