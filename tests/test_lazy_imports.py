"""A fast start: each command imports only what it uses.

The checks look at ``sys.modules`` of a fresh interpreter, not at a clock: they
fail on a module-level import, whatever the machine's load.
"""

import json
import subprocess
import sys

from mdwrinkle.cli import SUBCOMMANDS, requested_subcommands
from helpers.timeouts import SAFETY_NET_S


#: Libraries that take 0.2-3 s each to import on a 2-core machine.
HEAVY = ("numpy", "scipy", "scipy.signal", "scipy.optimize", "matplotlib", "openmm", "mdtraj")


def imported_after(code: str) -> set[str]:
    """The :data:`HEAVY` modules loaded by ``code`` in a fresh interpreter."""
    probe = (f"import sys\n{code}\nimport json\n"
             f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=SAFETY_NET_S)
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

