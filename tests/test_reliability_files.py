"""Issue 29, items 1-3 and 7: a run deletes and overwrites only what it wrote (its
manifest), follows no link in its folder, is the one writer of its folder also within a
process, and writes the same bytes for the same computation; a reporter cannot change it.

Each test reproduces a scenario of the issue (its name in the docstring) and asserts the
documented end: a correct result, or one line with exit status 2, and nothing the user
owns lost or changed.
"""

import json
import operator
import os
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

from helpers.scenarios import FINITE, TINY, merged, one_line, outputs_of, run_cli, system_file
import mdwrinkle
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.errors import FolderLocked, ParameterError
from mdwrinkle.runner.files import DCD_REMARK, DCD_TITLE_BLOCK, NPZ_DATE
from mdwrinkle.runner.folder import (COMPANION_FILES, MANIFEST_FILE, RUN_LOCK, RUN_OUTPUTS,
                                     RunFolder, source_tree_refusal)
from mdwrinkle.runner.shrink_run import ShrinkRun, run_shrink
from mdwrinkle.util.atomic_files import write_json
from mdwrinkle.util.folder_lock import FolderLock

PACKAGE = Path(mdwrinkle.__file__).resolve().parent
VICTIM_TEXT = b"the user's own file, which no command of mdwrinkle may touch\n"


@pytest.fixture
def system_toml(tmp_path):
    """TINY as a system file outside every run folder of the test."""
    (tmp_path / "systems").mkdir()
    return system_file(tmp_path / "systems", TINY)


@pytest.fixture
def victim(tmp_path):
    path = tmp_path / "home" / "victim.txt"
    path.parent.mkdir()
    path.write_bytes(VICTIM_TEXT)
    return path


@pytest.fixture
def finished(tmp_path):
    """A finished TINY run (no figures)."""
    folder = tmp_path / "F"
    run_shrink(system_from_dict(TINY), folder)
    return folder


def manifest(folder: Path) -> set[str]:
    return set(json.loads((folder / MANIFEST_FILE).read_text())["outputs"])


# ------------------------------------------------------------------ 1. the manifest
def test_a_users_plots_subfolder_is_refused_without_overwrite_and_kept_with_it(
        tmp_path, system_toml, capsys):
    """Scenario 'mkdir -p p/plots/thesis; echo x > p/plots/thesis/fig1.svg; mdwrinkle run
    --out p --max-strain 0.001 --no-plots: rc 0, and the user's plots/ is gone'."""
    p = tmp_path / "p"
    (p / "plots" / "thesis").mkdir(parents=True)
    (p / "plots" / "thesis" / "fig1.svg").write_text("x\n")
    args = ["run", system_toml, "--out", p, "--max-strain", "0.001", "--no-plots", "--quiet"]
    status, _, err = run_cli(args, capsys)
    assert status == 2 and "plots/thesis/fig1.svg" in one_line(err) and "--overwrite" in err
    assert set(outputs_of(p)) == {"plots/thesis/fig1.svg"}  # nothing written, nothing removed
    status, _, err = run_cli([*args, "--overwrite"], capsys)
    assert status == 0, err
    assert (p / "plots" / "thesis" / "fig1.svg").read_text() == "x\n"
    assert manifest(p) == set(RUN_OUTPUTS)
    # figures beside the user's, then a fresh start removes the figures only
    status, _, err = run_cli(["plot", p], capsys)
    assert status == 0, err
    assert "plots/rings.png" in manifest(p) and (p / "plots" / "rings.png").exists()
    assert "plots" not in manifest(p)  # the user's folder, never removed
    status, _, err = run_cli([*args, "--overwrite"], capsys)
    assert status == 0, err
    assert not (p / "plots" / "rings.png").exists()
    assert (p / "plots" / "thesis" / "fig1.svg").read_text() == "x\n"


def test_only_the_outputs_a_manifest_names_are_removed(finished, system_toml, capsys):
    """Scenario 'clear_outputs() removes any plots/ subfolder, recursively, and any file
    bearing an output's name'."""
    (finished / "notes.txt").write_text("mine")
    (finished / "data").mkdir()
    (finished / "data" / "summary.json").write_text("mine too")
    status, _, err = run_cli(["run", system_toml, "--out", finished, "--quiet", "--no-plots",
                              "--overwrite", "--set", "model.J=0.03"], capsys)
    assert status == 0, err
    assert (finished / "notes.txt").read_text() == "mine"
    assert (finished / "data" / "summary.json").read_text() == "mine too"
    assert json.loads((finished / "summary.json").read_text())["parameters"]["model"]["J"] == 0.03
    # and a folder with those files and no checkpoint: refused without --overwrite, naming one
    (finished / "checkpoint.npz").unlink()
    status, _, err = run_cli(["run", system_toml, "--out", finished, "--quiet", "--no-plots"],
                             capsys)
    assert status == 2 and "data/summary.json" in one_line(err)


@pytest.mark.parametrize("name", ["summary.json", "observables.csv", "checkpoint.npz"])
def test_a_users_file_where_an_output_goes_is_never_overwritten(tmp_path, system_toml, capsys,
                                                                name):
    """Scenario 'any file bearing an output's name' (without a manifest naming it)."""
    p = tmp_path / "p"
    p.mkdir()
    (p / name).write_bytes(VICTIM_TEXT)
    for more in ([], ["--overwrite"]):
        status, _, err = run_cli(["run", system_toml, "--out", p, "--quiet", "--no-plots", *more],
                                 capsys)
        assert status == 2, err
        assert name in one_line(err) or not more  # a checkpoint: resumed first, refused
        assert (p / name).read_bytes() == VICTIM_TEXT


def test_a_manifest_cannot_name_anything_but_a_runs_outputs(finished, victim, system_toml,
                                                            capsys):
    """A run folder is untrusted: a manifest naming ``../home/victim.txt`` or a user's file
    is refused in one line, and nothing is removed."""
    for hostile in (["../home/victim.txt"], ["notes.txt"], "abc", [["summary.json"]]):
        (finished / MANIFEST_FILE).write_text(json.dumps({"outputs": hostile}))
        before = outputs_of(finished)
        status, _, err = run_cli(["run", system_toml, "--out", finished, "--quiet", "--no-plots",
                                  "--overwrite"], capsys)
        assert status == 2 and MANIFEST_FILE in one_line(err)
        assert outputs_of(finished) == before and victim.read_bytes() == VICTIM_TEXT


def test_a_folder_inside_the_package_or_a_source_tree_is_refused(tmp_path, system_toml, capsys):
    """Scenario 'mdwrinkle run --out <clone>/mdwrinkle deleted the package's own
    mdwrinkle/plots/ sources, then crashed with a traceback'."""
    clone = tmp_path / "clone"
    (clone / "mdwrinkle" / "plots").mkdir(parents=True)
    (clone / "pyproject.toml").write_text("[project]\nname = 'mdwrinkle'\n")
    (clone / "mdwrinkle" / "__init__.py").write_text("")
    (clone / "mdwrinkle" / "plots" / "run.py").write_text("# sources\n")
    sources = outputs_of(clone)
    package_plots = outputs_of(PACKAGE / "plots")
    for out in (clone / "mdwrinkle", clone / "mdwrinkle" / "new", clone, PACKAGE,
                PACKAGE / "plots", PACKAGE / "new_folder"):
        for more in ([], ["--overwrite"]):
            status, _, err = run_cli(["run", system_toml, "--out", out, "--quiet", "--no-plots",
                                      *more], capsys)
            assert status == 2 and "source tree" in one_line(err) or "package" in one_line(err)
    assert outputs_of(clone) == sources and outputs_of(PACKAGE / "plots") == package_plots
    assert not (clone / "mdwrinkle" / "new").exists() and not (PACKAGE / "new_folder").exists()
    assert source_tree_refusal(clone / "runs" / "x") is None  # runs/ in a clone: the default


# ------------------------------------------------------------------ 2. no link followed
def test_a_planted_lock_link_is_refused_and_its_target_untouched(finished, victim, capsys):
    """Scenario 'ln -s ~/victim.txt F/run.lock; mdwrinkle plot F: rc 0, and the victim now
    holds the lock's JSON'; the same with a hard link, and for the sweep's point lock."""
    from mdwrinkle.sweep import LOCK_FILE, point_lock

    for plant in (os.symlink, os.link):
        for lock in (finished / RUN_LOCK, finished / LOCK_FILE):
            plant(victim, lock)
            if lock.name == RUN_LOCK:
                status, _, err = run_cli(["plot", finished], capsys)
                assert status == 2 and RUN_LOCK in one_line(err), err
            else:
                with pytest.raises(ParameterError, match="link"), point_lock(finished):
                    pass
            assert victim.read_bytes() == VICTIM_TEXT and os.path.lexists(lock)
            lock.unlink()
    assert LOCK_FILE in COMPANION_FILES


@pytest.mark.parametrize("name", ["summary.json", "checkpoint.npz", "observables.csv",
                                  "trajectory.dcd", "manifest.json", "plots", "plots/rings.png"])
def test_a_link_where_an_output_should_be_is_refused_in_one_line(finished, victim, system_toml,
                                                                capsys, name):
    """Item 2: outputs, figures and checkpoints are never followed as links (the run that
    resumes, or finds its folder complete, and ``plot``)."""
    target = victim.parent if name == "plots" else victim
    (finished / "plots").mkdir(exist_ok=True)
    if (finished / name).is_dir():
        (finished / name).rmdir()
    elif os.path.lexists(finished / name):
        (finished / name).unlink()
    os.symlink(target, finished / name)
    for command in (["run", system_toml, "--out", finished, "--quiet", "--no-plots"],
                    ["plot", finished]):
        status, _, err = run_cli(command, capsys)
        if name == "plots/rings.png" and command[0] == "run":
            continue  # the run draws no figure (--no-plots)
        assert status == 2, (command, err)
        assert "symbolic link" in one_line(err) and name.split("/")[-1] in err
    assert victim.read_bytes() == VICTIM_TEXT and sorted(victim.parent.iterdir()) == [victim]


def test_an_atomic_write_never_follows_a_planted_temporary_name(tmp_path, victim):
    """The temporary file of an atomic write is created afresh (no name can be planted),
    and a link at the destination is refused before anything is written."""
    folder = tmp_path / "F"
    folder.mkdir()
    for pattern in (".summary.json.{pid}.tmp.json", ".summary.json.{pid}.tmp"):
        os.symlink(victim, folder / pattern.format(pid=os.getpid()))
    write_json(folder / "summary.json", {"a": 1})
    assert json.loads((folder / "summary.json").read_text()) == {"a": 1}
    os.symlink(victim, folder / "other.json")
    with pytest.raises(ParameterError, match="symbolic link"):
        write_json(folder / "other.json", {"a": 2})
    assert victim.read_bytes() == VICTIM_TEXT


# ------------------------------------------------------------------ 3. one writer per folder
def test_two_locks_of_one_folder_in_one_process_are_refused(tmp_path):
    first = FolderLock(tmp_path, RUN_LOCK).acquire()
    assert first.acquire() is first  # the holder itself: nothing to do
    with pytest.raises(FolderLocked, match="this process"):
        FolderLock(tmp_path, RUN_LOCK).acquire()
    errors = []
    thread = threading.Thread(target=lambda: errors.append(
        pytest.raises(FolderLocked, FolderLock(tmp_path, RUN_LOCK).acquire)))
    thread.start()
    thread.join()
    assert len(errors) == 1
    first.release()
    assert not (tmp_path / RUN_LOCK).exists()
    with FolderLock(tmp_path, RUN_LOCK):  # free again
        pass


def test_two_shrink_runs_on_one_folder_in_threads_are_refused(tmp_path):
    """Scenario 'two ShrinkRun objects on one folder, the second with overwrite=True, run in
    threads: both complete, and the folder mixes J = 0.02 and J = 0.03 files'."""
    folder = tmp_path / "F"
    system = system_from_dict(merged(TINY, model={"J": 0.02}))
    first = ShrinkRun(system, folder)
    outcome = {}

    def second():
        try:
            ShrinkRun(system.replace(model={"J": 0.03}), folder, overwrite=True).run()
            outcome["second"] = "ran"
        except FolderLocked as exc:
            outcome["second"] = str(exc)

    thread = threading.Thread(target=second)
    thread.start()
    first.run()
    thread.join()
    assert "this process" in outcome["second"] and "\n" not in outcome["second"]
    # in the same thread too, while a run holds the folder (until its end, close() or with)
    with ShrinkRun(system, folder), pytest.raises(FolderLocked, match="close"):
        ShrinkRun(system.replace(model={"J": 0.03}), folder, overwrite=True)
    ShrinkRun(system, folder).close()  # free again
    saved = json.loads((folder / "parameters.json").read_text())["parameters"]["model"]["J"]
    summary = json.loads((folder / "summary.json").read_text())["parameters"]["model"]["J"]
    assert saved == summary == 0.02


def test_racing_threads_leave_a_folder_of_one_run(tmp_path):
    """Two threads start a run of other parameters on one folder at once: each either ran
    alone or was refused, and the folder holds the files of one run."""
    folder = tmp_path / "F"
    barrier, outcome = threading.Barrier(2), {}

    def start(j):
        system = system_from_dict(merged(TINY, model={"J": j}))
        barrier.wait()
        try:
            run_shrink(system, folder, overwrite=True)
            outcome[j] = "ran"
        except FolderLocked:
            outcome[j] = "refused"

    threads = [threading.Thread(target=start, args=(j,)) for j in (0.02, 0.03)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert "ran" in outcome.values() and set(outcome) == {0.02, 0.03}
    saved = json.loads((folder / "parameters.json").read_text())["parameters"]["model"]["J"]
    summary = json.loads((folder / "summary.json").read_text())["parameters"]["model"]["J"]
    assert saved == summary and outcome[saved] == "ran"


# ------------------------------------------------------------------ 7. the same bytes
@pytest.mark.parametrize("kind", ["quasistatic", "finite_rate"])
def test_two_identical_runs_write_the_same_bytes(tmp_path, kind):
    """Scenario 'trajectory.dcd differs byte for byte between identical runs: a timestamp
    and uninitialized header bytes'; and every other output of the computation."""
    system = system_from_dict(TINY if kind == "quasistatic" else FINITE)
    for name in ("a", "b"):
        run_shrink(system, tmp_path / name)
    a, b = outputs_of(tmp_path / "a"), outputs_of(tmp_path / "b")
    timed = {"summary.json", "parameters.json"}  # wall times; the folder's path
    for name in set(RUN_OUTPUTS) - timed:
        assert a[name] == b[name], name
    dcd = a["trajectory.dcd"]
    remark = dcd[DCD_TITLE_BLOCK + 88:DCD_TITLE_BLOCK + 168]
    assert remark == DCD_REMARK.ljust(80, b"\0") and b"Created" not in remark
    for name in ("final_state.npz", "spectra.npz", "checkpoint.npz"):
        with zipfile.ZipFile(tmp_path / "a" / name) as archive:
            assert {info.date_time for info in archive.infolist()} == {NPZ_DATE}
    traj = mdwrinkle.load_run(tmp_path / "a").trajectory  # still a DCD that mdtraj reads
    assert traj.n_frames >= 2


class Meddler:
    """A user reporter that tries to change the run through what it is handed."""

    def __init__(self):
        self.refused = []

    def describeNextReport(self, run):  # noqa: N802 - OpenMM's name
        return (1, True, False, False, True)

    def report(self, run, state):
        attempts = {
            "state.positions": lambda: state.positions.__setitem__((0, 0), 99.0),
            "run.positions": lambda: run.positions.__setitem__((0, 0), 99.0),
            "flag": lambda: setattr(run.positions.base.flags if run.positions.base is not None
                                    else run.positions.flags, "writeable", True),
            "spectra": lambda: run.state_spectra().positions.__setitem__((0, 0), 99.0),
            "events": lambda: operator.setitem(run.events, "first_generation", {}),
        }
        for name, attempt in attempts.items():
            try:
                attempt()
            except (ValueError, TypeError):
                self.refused.append(name)
        if "first_generation" in run.events:
            try:
                run.events["first_generation"]["strain"] = 0.0
            except TypeError:
                self.refused.append("event record")
        state.positions.flags.writeable = True  # its own copy: allowed, and harmless
        state.positions[:] = 0.0


def test_a_reporter_cannot_change_the_run(tmp_path):
    """Scenario 'a user reporter can write into state.positions and change the run'."""
    system = system_from_dict(TINY)
    plain = ShrinkRun(system, tmp_path / "plain")
    plain.run()
    run = ShrinkRun(system, tmp_path / "meddled")
    meddler = Meddler()
    run.reporters.append(meddler)
    run.run()
    assert {"state.positions", "run.positions", "spectra", "events"} <= set(meddler.refused)
    for name in ("final_state.npz", "observables.csv", "trajectory.dcd"):
        assert ((tmp_path / "plain" / name).read_bytes()
                == (tmp_path / "meddled" / name).read_bytes()), name
    np.testing.assert_array_equal(plain.stepper.positions, run.stepper.positions)


# ------------------------------------------------------------------ the edges of the manifest
def test_a_run_folder_of_an_earlier_version_adopts_its_outputs(finished, system_toml, capsys):
    """A folder without a manifest but with a run's checkpoint and parameters (written
    before the manifest existed): its run's files are its outputs, the user's are not."""
    (finished / MANIFEST_FILE).unlink()
    (finished / "notes.txt").write_text("mine")
    status, _, err = run_cli(["run", system_toml, "--out", finished, "--quiet", "--no-plots",
                              "--overwrite", "--set", "model.J=0.03"], capsys)
    assert status == 0, err
    assert (finished / "notes.txt").read_text() == "mine" and manifest(finished) == set(RUN_OUTPUTS)
    # a user's checkpoint.npz beside no parameters of mdwrinkle is not adopted
    folder = finished.parent / "users"
    folder.mkdir()
    (folder / "checkpoint.npz").write_bytes(VICTIM_TEXT)
    (folder / "parameters.json").write_text('{"mine": 1}')
    assert RunFolder(folder).outputs() == frozenset()


def test_a_sweeps_files_in_a_point_folder_are_not_a_users(tmp_path):
    """The sweep's own files of a point (its lock, its note) do not block the point's run,
    and a fresh start keeps them."""
    from mdwrinkle.sweep import LOCK_FILE, POINT_FILE

    folder = tmp_path / "point"
    folder.mkdir()
    (folder / POINT_FILE).write_text('{"wall_seconds": 1.0}')
    run_shrink(system_from_dict(TINY), folder)
    assert (folder / POINT_FILE).exists() and {LOCK_FILE, POINT_FILE} <= set(COMPANION_FILES)


def test_a_lock_handed_to_a_run_must_be_its_folders_and_held(tmp_path):
    system = system_from_dict(TINY)
    other = RunFolder(tmp_path / "other").lock()
    with pytest.raises(ValueError, match="not the held lock"):
        ShrinkRun(system, tmp_path / "F", lock=other)  # not held
    with other, pytest.raises(ValueError, match="not the held lock"):
        ShrinkRun(system, tmp_path / "F", lock=other)  # another folder's
    with RunFolder(tmp_path / "F").lock() as lock:
        ShrinkRun(system, tmp_path / "F", lock=lock).run()
        assert lock.held  # the caller's, released by the caller
    assert not (tmp_path / "F" / RUN_LOCK).exists()


def test_a_run_continued_after_another_wrote_its_folder_is_refused(tmp_path):
    """Between two calls of ``run(max_steps=...)`` the lock is free; a run that took the
    folder meanwhile is not overwritten by the first one's stale state."""
    folder = tmp_path / "F"
    system = system_from_dict(TINY)
    first = ShrinkRun(system, folder)
    first.run(max_steps=3)
    run_shrink(system.replace(model={"J": 0.03}), folder, overwrite=True)
    before = outputs_of(folder)
    with pytest.raises(FolderLocked, match="another run"):
        first.run()
    assert outputs_of(folder) == before and not (folder / RUN_LOCK).exists()
    # and a run left alone continues as before
    alone = ShrinkRun(system, tmp_path / "G")
    alone.run(max_steps=3)
    alone.run()
    assert alone.finished
