"""Issue 18: a fast start (commands import only what they use), the run's results
written before its pictures, and the NumPy analytic signal against SciPy's.

The import checks look at ``sys.modules`` of a fresh interpreter, not at a
clock: they fail on a module-level import, whatever the machine's load.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from mdwrinkle.cli import SUBCOMMANDS, main, requested_subcommands
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.detect.spectra import analytic_signal
from runs import run_script, write_system

#: Libraries that take 0.2-3 s each to import on a 2-core machine.
HEAVY = ("numpy", "scipy", "scipy.signal", "scipy.optimize", "matplotlib", "openmm", "mdtraj")

#: A run of two report rows: the circle stays stable (tests/test_run.py SMALL).
TINY = {"model": {"N": 24, "R0": 3.0, "J": 0.5},
        "protocol": {"delta": 1e-3, "max_strain": 0.004, "report_every": 2, "trajectory_every": 2,
                     "checkpoint_every": 100, "platform": "Reference"}}


def imported_after(code: str) -> set[str]:
    """The :data:`HEAVY` modules loaded by ``code`` in a fresh interpreter."""
    probe = (f"import sys\n{code}\nimport json\n"
             f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.splitlines()[-1]))


def test_version_imports_no_library():
    code = "from mdwrinkle.cli import main\ntry:\n    main(['--version'])\nexcept SystemExit:\n    pass"
    assert imported_after(code) == set()


def test_the_run_module_imports_no_plotting_no_signal_and_no_optimizer():
    # scipy.optimize comes with mdwrinkle.theory.stability, imported when the run predicts
    assert imported_after("import mdwrinkle.runner.shrink_run") & {"matplotlib", "scipy.signal", "scipy.optimize"} == set()


def test_run_command_parser_loads_only_its_own_module():
    assert requested_subcommands(["run", "x.toml", "--out", "plot"]) == ("run",)
    assert requested_subcommands(["--version"]) == ()
    assert requested_subcommands(["--help"]) == requested_subcommands([]) == tuple(SUBCOMMANDS)
    assert requested_subcommands(["nonsense"]) == tuple(SUBCOMMANDS)  # argparse lists the choices
    code = ("from mdwrinkle.cli import build_parser, requested_subcommands\n"
            "build_parser(requested_subcommands(['run', '--help']))")
    assert imported_after(code) & {"matplotlib", "scipy", "numpy"} == set()


@pytest.mark.parametrize("n", [16, 17, 200])
def test_analytic_signal_is_scipys(n):
    from scipy.signal import hilbert

    u = np.random.default_rng(n).standard_normal(n)
    np.testing.assert_allclose(analytic_signal(u), hilbert(u), rtol=0, atol=1e-13)


def test_results_are_written_before_the_plots_and_no_gif_keeps_the_others(tmp_path, monkeypatch):
    import mdwrinkle.plots

    path = write_system(system_from_dict(TINY), tmp_path / "tiny.toml")
    folder = tmp_path / "run"
    seen = {}
    draw = mdwrinkle.plots.plot_run

    def plot_run(out, **options):
        seen.update({name: (folder / name).is_file() for name in ("summary.json", "final_state.npz")})
        return draw(out, **options)

    monkeypatch.setattr(mdwrinkle.plots, "plot_run", plot_run)
    assert main(["run", str(path), "--out", str(folder), "--quiet", "--no-gif"]) == 0
    assert seen["summary.json"] and seen["final_state.npz"]
    made = {p.name for p in (folder / "plots").iterdir()}
    assert "rings.gif" not in made and {"spectrogram.png", "rings.png", "observables.png"} <= made


# ------------------------------------------------ the finite-rate time step apart from the looks
#: The finite-mode reading of the default system (tests/test_finite_rate.py MODEL).
MODEL = {"N": 200, "R0": 15.0, "a3": 0.3, "V1": 50.0, "V2": 2.0, "V3": 1.0, "J": 0.01,
         "bending": "bond"}


def finite_rate(**protocol):
    return system_from_dict({"model": MODEL, "protocol": {"kind": "finite_rate", "max_strain": 0.2,
                                                          "platform": "Reference", **protocol}})


def test_each_protocol_has_its_default_delta():
    from mdwrinkle.protocols.registry import get_protocol

    assert system_from_dict({}).protocol.delta == get_protocol("quasistatic").default_delta == 1e-5
    assert finite_rate().protocol.delta == get_protocol("finite_rate").default_delta
    assert finite_rate(delta=1e-5).protocol.delta == 1e-5


def looked_at(system, strains):
    """The stepper of ``system`` after looking at each of ``strains`` in turn."""
    from mdwrinkle.model.geometry import initial_positions, seeded_noise
    from mdwrinkle.protocols import make_stepper

    start = initial_positions(system.model) + seeded_noise(2 * system.model.N, 1e-6, 0, draw=0)
    stepper = make_stepper(system, start)
    reports = [stepper.advance(s) for s in strains]
    return stepper, reports


@pytest.mark.parametrize("scheme, dt, rate, end, looks", [
    # implicit: 3 steps per 1e-3 of strain; explicit: 4000 steps to the end
    ("implicit", 1 / 9, 3e-3, 0.01, (10, 77)),
    ("explicit", 0.0023, 1e-3, 0.0092, (10, 70)),
])
def test_how_often_a_run_looks_changes_no_trajectory(scheme, dt, rate, end, looks):
    """The engine steps on its own grid: looking every delta (implicit: 2.6 looks per step;
    explicit: a look every 57.1 steps, none on a step but the last) leaves the state at a
    common step bit-identical."""
    finals = []
    for n in looks:
        system = finite_rate(scheme=scheme, dt=dt, rate=rate, delta=end / n)
        stepper, reports = looked_at(system, [end * k / n for k in range(1, n + 1)])
        assert stepper.dt == dt and stepper.strain == end
        assert sum(r.work for r in reports) == round(end / (rate * dt))
        finals.append(stepper.positions)
    np.testing.assert_array_equal(finals[0], finals[1])


def test_a_look_between_steps_interpolates_the_two_steps_around_it():
    system = finite_rate(scheme="implicit", dt=1 / 9, rate=3e-3, delta=1e-4)
    step = 3e-3 / 9  # strain per step
    stepper, _ = looked_at(system, [step, 1.25 * step])  # a step, then a quarter into the next
    behind, ahead = looked_at(system, [step])[0].positions, looked_at(system, [2 * step])[0].positions
    np.testing.assert_allclose(stepper.positions, behind + 0.25 * (ahead - behind), rtol=0, atol=1e-14)
    assert stepper.strain == 1.25 * step and stepper.a2 == system.model.a2_at(1.25 * step)


@pytest.mark.parametrize("engine", ["openmm", "reference"])
def test_the_implicit_scheme_evaluates_the_forces_once_per_step(monkeypatch, engine):
    """Every force evaluation of the run's engine is counted (both engine classes, both
    ways of asking: forces alone, or with the energy)."""
    from mdwrinkle.model import engine as engines

    calls = []
    for cls in engines.ENGINE_CLASSES.values():
        for name in ("forces", "energy_and_forces"):
            original = getattr(cls, name)
            monkeypatch.setattr(cls, name, lambda self, *a, _f=original, **k: calls.append(1) or _f(self, *a, **k))
    system = finite_rate(scheme="implicit", dt=1 / 9, rate=3e-3, delta=1e-4, engine=engine)
    _, reports = looked_at(system, [1e-4 * k for k in range(1, 31)])  # 3 looks per step
    steps = sum(r.work for r in reports)
    assert steps == 9 and len(calls) == steps + 1  # one per state: the start and each step's


def test_events_do_not_move_with_how_often_the_run_looks(tmp_path):
    """The default system at its automatic dt, looked at every 5e-4 and every 2e-4 of
    strain: the same trajectory, so its events agree within the coarser look (5e-4)."""
    from mdwrinkle.config.schema import default_system
    from mdwrinkle.runner.shrink_run import run_shrink

    events = {}
    for delta in (5e-4, 2e-4):
        system = default_system().replace(protocol={
            "delta": delta, "report_every": 10_000, "trajectory_every": 10_000,
            "checkpoint_every": 10_000})
        summary = run_shrink(system, tmp_path / str(delta))
        events[delta] = {name: summary[name]["strain"] for name in ("first_generation", "breakdown")}
    for name in ("first_generation", "breakdown"):
        assert abs(events[5e-4][name] - events[2e-4][name]) <= 5e-4 + 1e-12, events


def test_goals_script_measures_every_goal(tmp_path):
    """python -m analysis.goals --tiny: every goal's whole process runs and is tabulated."""
    text = run_script("goals", tmp_path)
    results = json.loads((tmp_path / "goals.json").read_text())
    assert {"finite", "quasistatic", "default_run"} <= set(results)
    assert [r["delta"] for r in results["finite"]["mdwrinkle"]][0] == 5e-4
    assert "rings.gif" in results["default_run"]["plots"]
    assert "| finite rate, default delta" in text and "fresh clone" in text
