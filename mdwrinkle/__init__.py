"""mdwrinkle: simulation and theory of the wrinkling of a bilayer membrane.

Reproduces and extends Concha et al., "Wrinkling of a bilayer membrane": the
two-chain discrete model of Eq. (sim) in OpenMM, shrunk quasi-statically or at
a finite rate, a NumPy reference implementation that validates it, the
paper's continuum theory (Eqs. 1-13) and the exact linear stability of the
discrete rings.

The Python API (``docs/api.md``), in the style of ``openmm.app.Simulation``::

    import mdwrinkle

    system = mdwrinkle.default_system().replace(model={"J": 0.05})
    run = mdwrinkle.ShrinkRun(system, "runs/j005")   # the run object
    run.reporters.append(my_reporter)                # describeNextReport / report
    run.run()
    run.first_generation                             # events as attributes
    r = mdwrinkle.load_run("runs/j005")              # .summary .observables .spectra .trajectory

The names below are imported when first used (``import mdwrinkle`` itself
loads nothing heavy).
"""

import importlib as _importlib

__version__ = "0.2.0"

#: The top-level names and the module that defines each (imported on first use).
API = {
    "load_system": "mdwrinkle.config.schema",
    "default_system": "mdwrinkle.config.schema",
    "SystemParameters": "mdwrinkle.config.schema",
    "apply_overrides": "mdwrinkle.config.overrides",
    "system_toml": "mdwrinkle.config.overrides",
    "ShrinkRun": "mdwrinkle.runner.shrink_run",
    "run_shrink": "mdwrinkle.runner.shrink_run",
    "Reporter": "mdwrinkle.runner.reporters",
    "RunState": "mdwrinkle.runner.openmm_reporters",
    "load_run": "mdwrinkle.runner.results",
    "RunResult": "mdwrinkle.runner.results",
    "RunSummary": "mdwrinkle.runner.summary",
    "linear_onset": "mdwrinkle.theory.stability",
    "MdwrinkleError": "mdwrinkle.errors",
    "ParameterError": "mdwrinkle.errors",
    "RunFailure": "mdwrinkle.errors",
}

__all__ = ["__version__", *API]


def __getattr__(name):
    if name in API:
        value = getattr(_importlib.import_module(API[name]), name)
        globals()[name] = value  # imported once
        return value
    raise AttributeError(f"module 'mdwrinkle' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(API))
