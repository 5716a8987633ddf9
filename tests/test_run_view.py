"""The seam between the run loop and its reporters: a reporter sees a RunView, the loop
writes the checkpoints, the Reporter interface holds every call, the folder's names are
written once."""

import ast
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mdwrinkle
from mdwrinkle.config.overrides import apply_overrides
from mdwrinkle.detect.spectra import StateSpectra
from mdwrinkle.errors import Interrupted
from mdwrinkle.runner import folder as run_folder
from mdwrinkle.runner.files import read_observables
from mdwrinkle.runner.reporters import Reporter
from mdwrinkle.runner.shrink_run import ShrinkRun
from mdwrinkle.runner.view import RunView
from helpers.timeouts import SAFETY_NET_S

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "mdwrinkle"

#: A small finite-rate system (the default one, smaller): a first generation near
#: s = 0.09 and a breakdown near 0.11, so that events fire during the run.
SMALL = {"model.N": 48, "model.R0": 6.0, "protocol.max_strain": 0.12,
         "protocol.report_every": 5, "protocol.trajectory_every": 10,
         "protocol.checkpoint_every": 40}

#: A quasi-static system whose circle stays stable: 30 steps, nothing fires.
QUIET = {"model.N": 24, "model.R0": 3.0, "model.J": 0.5, "protocol.kind": "quasistatic",
         "protocol.delta": 1e-3, "protocol.max_strain": 0.03, "protocol.report_every": 4,
         "protocol.trajectory_every": 5, "protocol.checkpoint_every": 7,
         "protocol.platform": "Reference"}


def system(overrides, **more):
    return apply_overrides(mdwrinkle.default_system(), {**overrides, **more})


def protocol_members() -> set[str]:
    """The names a RunView declares."""
    return {name for name in vars(RunView) if not name.startswith("_")}


# ---------------------------------------------------------------- a reporter on a RunView
class ViewReporter(Reporter):
    """A run's own kind of reporter that reads only what RunView declares: every 3 steps
    and at events, it keeps a copy of each member."""

    name = "view_probe"

    def __init__(self):
        super().__init__(3)
        self.started, self.seen = [], []

    def start(self, run: RunView) -> None:
        self.started.append(run.step)

    def report(self, run: RunView, step_report) -> None:
        spectra = run.state_spectra()
        self.seen.append({
            "view": run, "step": run.step, "currentStep": run.currentStep,
            "strain": run.strain, "a2": run.a2, "time": run.time,
            "positions": run.positions, "system": run.system, "folder": run.folder,
            "events": {k: dict(v) for k, v in run.events.items()},
            "energy": sum(run.energy_terms().values()), "spectra": spectra,
            "engine_energy": self.engine_energy(run),
        })

    @staticmethod
    def engine_energy(run: RunView) -> float:
        """The state's energy from the view's engine, which is left at the rest length it had."""
        engine = run.engine
        a2 = engine.a2
        try:
            return sum(engine.energy_terms(run.positions, run.a2).values())
        finally:
            engine.set_a2(a2)


class OpenMMShape:
    """A user reporter in OpenMM's shape, reading only RunView members of ``run``."""

    on_events = True

    def __init__(self):
        self.asked, self.reported = [], []

    def describeNextReport(self, run):  # noqa: N802
        self.asked.append(run)
        return (4 - run.currentStep % 4, False, False, False, True)

    def report(self, run, state):
        self.reported.append((run.step, run.strain, state.step, state.energy,
                              dict(run.events), run.folder))


@pytest.fixture(scope="module")
def viewed_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view") / "run"
    run = ShrinkRun(system(SMALL), folder)
    probe, user = ViewReporter(), OpenMMShape()
    run.reporters += [probe, user]
    run.run()
    return run, probe, user, folder


def test_the_view_a_reporter_gets_is_the_protocol_and_no_more(viewed_run):
    run, probe, user, _ = viewed_run
    views = {id(s["view"]) for s in probe.seen} | {id(r) for r in user.asked}
    assert views == {id(run.view)}  # one view, handed to every reporter
    view = run.view
    assert isinstance(view, RunView) and not isinstance(view, ShrinkRun)
    exposed = {name for name in dir(type(view)) if not name.startswith("_")}
    assert exposed == protocol_members()
    assert not hasattr(view, "stepper") and not hasattr(view, "write_checkpoint")
    with pytest.raises(AttributeError):
        view.step = 3  # read only


def test_a_reporter_written_against_the_view_alone_works_on_a_real_run(viewed_run):
    run, probe, user, folder = viewed_run
    small = system(SMALL)
    assert probe.started == []  # appended after the start: the loop starts its own
    steps = [s["step"] for s in probe.seen]
    events = run.summary.events
    event_steps = {e["step"] for e in events.values()}
    assert set(range(3, run.step + 1, 3)) <= set(steps) and event_steps <= set(steps)
    assert set(steps) <= set(range(0, run.step + 1, 3)) | event_steps | {0}
    obs = read_observables(folder / run_folder.OBSERVABLES_FILE)
    rows = {int(step): i for i, step in enumerate(obs["step"])}
    with np.load(folder / run_folder.SPECTRA_FILE) as spectra:
        spectrum_rows = {int(step): spectra["outer"][i] for i, step in enumerate(spectra["step"])}
    compared = 0
    for seen in probe.seen:
        assert seen["currentStep"] == seen["step"]
        assert seen["strain"] == pytest.approx(seen["step"] * small.protocol.delta, abs=1e-12)
        assert seen["a2"] == pytest.approx(small.model.a2_at(seen["strain"]), rel=1e-12)
        assert seen["time"] == pytest.approx(seen["strain"] / small.protocol.options.rate, rel=1e-9)
        assert seen["positions"].shape == (2 * small.model.N, 2)
        assert seen["system"] == small and seen["folder"] == folder
        assert seen["engine_energy"] == pytest.approx(seen["energy"], rel=1e-12)
        assert set(seen["events"]) == {k for k, e in events.items() if e["step"] <= seen["step"]}
        assert isinstance(seen["spectra"], StateSpectra)
        np.testing.assert_array_equal(seen["spectra"].positions, seen["positions"])
        if seen["step"] in rows:  # the same state as the observables' row and the spectra's
            compared += 1
            assert seen["energy"] == pytest.approx(obs["energy"][rows[seen["step"]]], rel=1e-12)
            np.testing.assert_allclose(seen["spectra"].of("outer")[1],
                                       spectrum_rows[seen["step"]], rtol=1e-12, atol=0)
    assert compared >= 3
    with np.load(folder / run_folder.FINAL_STATE_FILE) as final:
        np.testing.assert_array_equal(probe.seen[-1]["positions"], final["positions"])
    # the OpenMM-shaped reporter: every 4 steps and at events, its state that of the view
    user_steps = [r[0] for r in user.reported]
    assert set(range(4, run.step + 1, 4)) <= set(user_steps) and event_steps <= set(user_steps)
    for step, strain, state_step, energy, seen_events, seen_folder in user.reported:
        assert state_step == step and seen_folder == folder
        assert np.isfinite(energy)  # asked for, the start's report included
        if step in rows:
            assert energy == pytest.approx(obs["energy"][rows[step]], rel=1e-12)
    assert set(user.reported[-1][4]) == set(events)


def run_with(system, folder, *extra) -> ShrinkRun:
    """A run whose own reporters include ``extra`` (as :meth:`ShrinkRun.make_reporters`
    would add a new output)."""

    class Run(ShrinkRun):
        def make_reporters(self):
            return super().make_reporters() + list(extra)

    return Run(system, folder)


def test_start_is_called_by_the_loop_on_a_fresh_run_only(tmp_path):
    quiet = system(QUIET)
    first, second = ViewReporter(), ViewReporter()
    run_with(quiet, tmp_path, first).run(max_steps=5)
    assert first.started == [0]  # before any report
    assert first.seen[0]["step"] == 0  # the start's report
    run_with(quiet, tmp_path, second).run()  # a resume: resume(), not start()
    assert second.started == []
    assert second.seen[0]["step"] == 6


# ---------------------------------------------------------------- checkpoints: the loop's
class MetaReporter(Reporter):
    """Counts its checkpoints; its meta and arrays say at which step each was taken."""

    name = "meta_probe"
    on_events = False

    def __init__(self):
        super().__init__(1)
        self.step, self.checkpoints, self.resumed = 0, [], []

    def report(self, run, step_report) -> None:
        self.step = run.step

    def checkpoint(self):
        self.checkpoints.append(self.step)
        return ({"step": self.step, "count": len(self.checkpoints)},
                {"meta_probe_steps": np.array(self.checkpoints, dtype=np.int64)})

    def resume(self, meta, arrays):
        self.resumed.append((meta, arrays["meta_probe_steps"].tolist()))
        self.checkpoints = arrays["meta_probe_steps"].tolist()
        return []


def checkpoint_on_disk(folder: Path) -> tuple[dict | None, dict]:
    """``(meta, arrays)`` of the folder's checkpoint; ``(None, {})`` if there is none."""
    if not (folder / run_folder.CHECKPOINT_FILE).exists():
        return None, {}
    with np.load(folder / run_folder.CHECKPOINT_FILE) as data:
        arrays = {k: data[k] for k in data.files}
    return json.loads(str(arrays.pop("meta"))), arrays


def test_the_loop_writes_each_checkpoint_with_every_reporters_part(tmp_path):
    quiet = system(QUIET)  # 30 steps, a checkpoint every 7
    probe = MetaReporter()
    run = run_with(quiet, tmp_path, probe)
    run.reporters.append(OpenMMShape())
    on_disk = []

    def look(step):
        meta, _ = checkpoint_on_disk(tmp_path)
        on_disk.append(None if meta is None else meta["step"])

    run.run(max_steps=10, on_step=look)
    assert probe.checkpoints == [7, 10]  # every 7 steps, and where the call ends
    assert on_disk == [None] * 6 + [7, 7, 7, 7]  # written within step 7; step 10's after it
    meta, arrays = checkpoint_on_disk(tmp_path)
    assert meta["step"] == 10 and not meta["finished"]
    assert set(meta["reporters"]) == {"observables", "spectra", "trajectory", "meta_probe", "user1"}
    assert meta["reporters"]["meta_probe"] == {"step": 10, "count": 2}
    assert meta["reporters"]["observables"]["rows"] == len(
        read_observables(tmp_path / run_folder.OBSERVABLES_FILE)["step"])
    assert arrays["meta_probe_steps"].tolist() == [7, 10]

    probe = MetaReporter()
    run = run_with(quiet, tmp_path, probe)  # a resume: each reporter gets its part back
    run.reporters.append(OpenMMShape())
    assert probe.resumed == [({"step": 10, "count": 2}, [7, 10])]
    run.run()
    assert probe.checkpoints == [7, 10, 14, 21, 28, 30]  # the schedule goes on; the end
    meta, arrays = checkpoint_on_disk(tmp_path)
    assert meta["step"] == 30 and meta["finished"] and meta["status"] == "completed"
    assert meta["reporters"]["meta_probe"] == {"step": 30, "count": 6}


def test_a_signal_makes_the_loop_checkpoint_the_step_under_way(tmp_path):
    probe = MetaReporter()
    run = run_with(system(QUIET), tmp_path, probe)

    def interrupt(step):
        if step == 9:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted, match="at step 9"):
        run.run(on_step=interrupt)
    assert probe.checkpoints == [7, 9]
    meta, _ = checkpoint_on_disk(tmp_path)
    assert meta["step"] == 9 and meta["reporters"]["meta_probe"] == {"step": 9, "count": 2}


# ---------------------------------------------------------------- the Reporter interface
def calls_on(path: Path, variable_names: set[str]) -> set[str]:
    """Methods ``path`` calls on a variable of one of ``variable_names``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name) and node.func.value.id in variable_names):
            found.add(node.func.attr)
    return found


def test_every_call_of_the_loop_on_a_reporter_is_on_the_interface_documented():
    called = calls_on(PACKAGE / "runner" / "shrink_run.py", {"reporter", "r"})
    assert {"start", "report", "next_report", "checkpoint", "resume", "save", "close"} <= called
    for name in called:
        method = getattr(Reporter, name, None)
        assert callable(method), f"the run calls reporter.{name}(), which Reporter does not define"
        assert method.__doc__ and method.__doc__.strip(), f"Reporter.{name} has no docstring"
    Reporter(5).start(None)  # a default that does nothing


def test_the_interface_check_can_fail(tmp_path):
    loop = tmp_path / "loop.py"
    loop.write_text("for reporter in reporters:\n    reporter.begin(run)\n")
    assert calls_on(loop, {"reporter"}) == {"begin"} and not hasattr(Reporter, "begin")


# ---------------------------------------------------------------- no import of the run
REPORTER_MODULES = ["runner/reporters.py", "runner/openmm_reporters.py", "runner/view.py"]

#: The module of the run loop, and the names it is reachable by.
RUN_MODULES = {"mdwrinkle.runner.shrink_run", "mdwrinkle.run"}


def imported_modules(source: str, package: str) -> set[str]:
    """Every module ``source`` imports anywhere (module level, functions, ``if TYPE_CHECKING:``),
    ``from a import b`` counted as both ``a`` and ``a.b``; relative imports resolved in
    ``package``."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


@pytest.mark.parametrize("module", REPORTER_MODULES)
def test_no_reporter_module_imports_the_run(module):
    imports = imported_modules((PACKAGE / module).read_text(), "mdwrinkle.runner")
    assert imports & RUN_MODULES == set()
    assert not any(name.startswith("mdwrinkle.runner.shrink_run") for name in imports)


def test_the_import_check_can_fail():
    sources = ["if TYPE_CHECKING:\n    from mdwrinkle.runner.shrink_run import ShrinkRun\n",
               "def f():\n    from .shrink_run import ShrinkRun\n",
               "from mdwrinkle.runner import shrink_run\n",
               "import mdwrinkle.runner.shrink_run as loop\n"]
    for source in sources:
        assert imported_modules(source, "mdwrinkle.runner") & RUN_MODULES, source


def test_importing_the_reporters_loads_no_run_loop():
    code = ("import sys\nimport mdwrinkle.runner.openmm_reporters, mdwrinkle.runner.reporters\n"
            "print([m for m in ('mdwrinkle.runner.shrink_run', 'mdwrinkle.run') if m in sys.modules])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=SAFETY_NET_S,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


# ---------------------------------------------------------------- the folder's names, once
def folder_names() -> list[str]:
    """The run folder's file names, from the one module that defines them."""
    names = [*run_folder.RUN_OUTPUTS, run_folder.RUN_LOCK]
    assert len(set(names)) == len(names) and all("." in name for name in names)
    return names


def docstring_nodes(tree: ast.AST) -> set[int]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                found.add(id(body[0].value))
    return found


def name_literals(source: str) -> list[tuple[int, str]]:
    """``(line, text)`` of each string in ``source`` (f-strings' parts too, not the
    docstrings) that spells a run folder's file name, or the figures' folder in a path
    (``folder / "plots"``, ``"plots/..."``)."""
    tree = ast.parse(source)
    docstrings, names, plots = docstring_nodes(tree), folder_names(), run_folder.PLOTS
    in_paths = {id(side) for node in ast.walk(tree)
                if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)
                for side in (node.left, node.right)}
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                and id(node) not in docstrings):
            text = node.value
            if (any(name in text for name in names) or f"{plots}/" in text
                    or (text == plots and id(node) in in_paths)):
                found.append((node.lineno, text))
    return found


def test_the_folder_file_names_are_written_only_in_the_folder_module():
    defining = PACKAGE / "runner" / "folder.py"
    found = [f"{path.relative_to(ROOT)}:{line}: {text!r}"
             for path in sorted(PACKAGE.rglob("*.py")) if path != defining
             for line, text in name_literals(path.read_text())]
    assert found == []
    defined = [text for _, text in name_literals(defining.read_text())]
    for name in folder_names():  # each written there once
        assert sum(name in text for text in defined) == 1, name


def test_the_file_name_check_can_fail():
    source = ('"""Writes observables.csv (a docstring: not counted)."""\n'
              'PATH = folder / "summary.json"\n'
              'message = f"{out}: trajectory.dcd has {n} frames"\n'
              'figures = folder / "plots"\n'
              'key = data["plots"]\n')
    assert sorted(line for line, _ in name_literals(source)) == [2, 3, 4]
