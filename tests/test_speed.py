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
from mdwrinkle.parameters import system_from_dict
from mdwrinkle.spectra import analytic_signal
from runs import write_system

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
    # scipy.optimize comes with mdwrinkle.stability, imported when the run predicts
    assert imported_after("import mdwrinkle.run") & {"matplotlib", "scipy.signal", "scipy.optimize"} == set()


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
