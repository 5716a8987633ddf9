"""The package's structure keeps its promises (docs/architecture.md)."""

import ast
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from mdwrinkle.config.fields import CheckedOnBuild, integer_at_least, param
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.errors import ParameterError
from mdwrinkle.protocols import registry
from mdwrinkle.protocols.protocol import Protocol
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.runner.summary import RunSummary

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "mdwrinkle"


def test_protocol_kinds_are_the_registry():
    assert registry.protocol_kinds() == tuple(registry.PROTOCOLS)
    for kind in registry.protocol_kinds():
        protocol = registry.get_protocol(kind)
        assert protocol.kind == kind and dataclasses.is_dataclass(protocol.options)
        assert protocol.default_delta > 0
        assert system_from_dict({"protocol": {"kind": kind}}).protocol.options == protocol.options()


@dataclass(frozen=True)
class PrescribedOptions(CheckedOnBuild):
    section: ClassVar[str] = "protocol"

    wrinkle_mode: int = param(7, integer_at_least(2), "prescribed: the mode of the wrinkle")


class Prescribed(Protocol):
    kind = "prescribed"
    options = PrescribedOptions
    default_delta = 1e-3
    stepper = "helpers.toy_stepper:PrescribedWrinkleStepper"

    def title(self, table):
        return f"prescribed wrinkle n = {table.get('wrinkle_mode')}"


@pytest.fixture
def prescribed():
    registry.register(Prescribed())
    yield
    registry.unregister("prescribed")


def test_a_protocol_is_a_package_plus_one_registry_line(tmp_path, prescribed):
    """A new kind, declared only through the contract, gets its keys validated, and events,
    outputs, checkpoints, resume, the summary and the figures' title from the run machinery."""
    from helpers import toy_stepper

    system = system_from_dict({"model": {"N": 40, "R0": 5.0},
                               "protocol": {"kind": "prescribed", "wrinkle_mode": toy_stepper.MODE,
                                            "max_strain": 0.02, "report_every": 3,
                                            "trajectory_every": 4, "checkpoint_every": 5,
                                            "platform": "Reference"}})
    assert system.protocol.delta == Prescribed.default_delta  # delta = 0: the protocol's own
    assert system.protocol.options == PrescribedOptions(wrinkle_mode=toy_stepper.MODE)
    with pytest.raises(ParameterError, match="protocol.wrinkle_mode: got 1; accepted: an integer >= 2"):
        system.replace(protocol={"wrinkle_mode": 1})
    threshold = system.events.onset_fraction * system.model.a3
    expected = next(k for k in range(1, 21) if toy_stepper.amplitude(k * 1e-3) > threshold)
    run_shrink(system, tmp_path / "split", max_steps=9)
    summary = RunSummary.from_json(run_shrink(system, tmp_path / "split"))
    whole = RunSummary.from_json(run_shrink(system, tmp_path / "whole"))
    assert summary.first_generation.mode == toy_stepper.MODE
    assert summary.events["first_generation"]["step"] == expected
    assert summary.stepper["kind"] == "prescribed" and summary.status == "completed"
    assert summary.events == whole.events
    assert (tmp_path / "split" / "observables.csv").read_bytes() == \
        (tmp_path / "whole" / "observables.csv").read_bytes()
    with np.load(tmp_path / "split" / "spectra.npz") as spectra:
        assert sorted(spectra["step"]) == sorted({0, 3, 6, 9, 12, 15, 18, expected})
    from mdwrinkle.plots.run import protocol_title

    assert protocol_title({"parameters": system.to_dict()}).startswith(
        f"prescribed wrinkle n = {toy_stepper.MODE}")


def test_a_kind_unknown_to_the_registry_is_refused_with_the_list():
    with pytest.raises(ParameterError, match="protocol.kind: got 'prescribed'; accepted: one of "
                                             "'quasistatic', 'finite_rate', 'paper_cg'"):
        system_from_dict({"protocol": {"kind": "prescribed"}})


def test_no_protocol_is_named_outside_its_package():
    """``kind == "..."`` switches live nowhere: every code path asks the protocol's contract."""
    kinds = set(registry.protocol_kinds())
    found = []
    for path in PACKAGE.rglob("*.py"):
        if path.is_relative_to(PACKAGE / "protocols"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare) and any(
                    isinstance(side, ast.Constant) and side.value in kinds
                    for side in [node.left, *node.comparators]):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert found == []


def test_the_package_has_at_most_twelve_top_level_modules():
    assert len(list(PACKAGE.glob("*.py"))) <= 12


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def module_level_imports(path: Path) -> set[str]:
    """The mdwrinkle modules ``path`` imports when it is imported (not those imported inside
    functions), ``if TYPE_CHECKING:`` blocks included."""
    found = set()
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]

    def visit(statements):
        for node in statements:
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.startswith("mdwrinkle"))
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1]
                                    + ([base] if base else []))
                if base.startswith("mdwrinkle"):
                    for alias in node.names:
                        candidate = f"{base}.{alias.name}"
                        found.add(candidate if (PACKAGE.parent / (candidate.replace(".", "/") + ".py")).exists()
                                  or (PACKAGE.parent / candidate.replace(".", "/")).is_dir() else base)
            elif isinstance(node, (ast.If, ast.Try)):
                visit(node.body)
                visit(getattr(node, "orelse", []))
                for handler in getattr(node, "handlers", []):
                    visit(handler.body)
    visit(ast.parse(path.read_text()).body)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        graph[name] = {m for m in module_level_imports(path) if m in modules and m != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph`` (one path each; Tarjan's strongly connected components)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def test_there_is_no_import_circle():
    assert cycles(import_graph()) == []


def test_the_circle_check_can_fail():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


#: The layers, lowest first: a module imports (at module level) only from its own layer or
#: those below it.  A protocol's declaration (its package ``__init__`` and its options) sits
#: low, so that the parameters can read it; its stepper and algorithms sit above the model.
LAYERS = [
    ("foundations", ["mdwrinkle", "mdwrinkle.errors", "mdwrinkle.version", "mdwrinkle.util"]),
    ("fields", ["mdwrinkle.config.fields", "mdwrinkle.config.text_files"]),
    ("declarations", ["mdwrinkle.protocols.protocol", "mdwrinkle.protocols.registry",
                      "mdwrinkle.protocols.*.options", "mdwrinkle.protocols.*",
                      "mdwrinkle.model.terms.parameters", "mdwrinkle.model.terms.registry"]),
    ("parameters", ["mdwrinkle.config"]),
    ("model", ["mdwrinkle.model"]),
    ("theory and detection", ["mdwrinkle.theory", "mdwrinkle.detect"]),
    ("protocols", ["mdwrinkle.protocols"]),
    ("the run", ["mdwrinkle.runner"]),
    ("many runs and pictures", ["mdwrinkle.sweep", "mdwrinkle.plots"]),
    ("commands", ["mdwrinkle.cli"]),
    ("old paths", ["mdwrinkle.run", "mdwrinkle.reporters", "mdwrinkle.parameters",
                   "mdwrinkle.stability"]),
]


def layer_of(module: str) -> int:
    """The layer of ``module``: the most specific pattern that matches it."""
    best, best_length = None, -1
    for number, (_, patterns) in enumerate(LAYERS):
        for pattern in patterns:
            parts, mine = pattern.split("."), module.split(".")
            if "*" in parts:  # a protocol's package (its __init__) or one of its modules
                star = parts.index("*")
                tail = parts[star + 1:]
                ok = (mine[:star] == parts[:star] and len(mine) == len(parts)
                      and mine[star + 1:] == tail and mine[star] not in ("protocol", "registry", "stepper"))
            else:
                ok = mine[:len(parts)] == parts and (pattern != "mdwrinkle" or module == "mdwrinkle")
            if ok and len(parts) > best_length:
                best, best_length = number, len(parts)
    assert best is not None, f"{module} is in no layer of LAYERS"
    return best


def test_every_module_imports_only_from_its_layer_or_below():
    graph = import_graph()
    wrong = [f"{module} ({LAYERS[layer_of(module)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})"
             for module, targets in sorted(graph.items()) for target in sorted(targets)
             if layer_of(target) > layer_of(module)]
    assert wrong == []


#: The packages whose private names no analysis script may take.
PUBLIC_ONLY = ("mdwrinkle", "analysis")


def _private_uses(path: Path) -> list[str]:
    """Names starting with ``_`` that ``path`` takes from the mdwrinkle package or from the
    analysis package (another script, analysis.lib)."""
    tree = ast.parse(path.read_text())
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(PUBLIC_ONLY):
            for alias in node.names:
                if alias.name.startswith("_"):
                    found.append(f"{node.module}.{alias.name}")
                else:
                    modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith(PUBLIC_ONLY):
                    modules.add((alias.asname or alias.name).split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in modules:
                found.append(f"{base.id}...{node.attr}")
    return found


ANALYSIS_FILES = sorted((ROOT / "analysis").glob("**/*.py"))


@pytest.mark.parametrize("path", ANALYSIS_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_analysis_uses_only_public_names(path):
    assert _private_uses(path) == []


def test_the_analysis_checks_cover_the_package():
    names = {str(p.relative_to(ROOT / "analysis")) for p in ANALYSIS_FILES}
    assert {"__init__.py", "lib/__init__.py", "lib/common.py", "benchmark.py"} <= names


def _script_imports(path: Path) -> list[str]:
    """What ``path`` does that a module of the analysis package must not: edit ``sys.path``,
    or import another script (a module of analysis/ that is not analysis.lib)."""
    tree = ast.parse(path.read_text())
    scripts = {p.stem for p in (ROOT / "analysis").glob("*.py")} - {"__init__"}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr == "path" and \
                isinstance(node.value, ast.Name) and node.value.id == "sys":
            found.append(f"sys.path (line {node.lineno})")
        elif isinstance(node, ast.Import):
            found += [alias.name for alias in node.names if alias.name.split(".")[0] in scripts]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            parts = node.module.split(".")
            if parts[0] in scripts:
                found.append(node.module)
            elif parts[0] == "analysis" and len(parts) > 1 and parts[1] in scripts and \
                    path.parent.name == "lib":
                found.append(node.module)  # analysis.lib depends on no script
    return found


@pytest.mark.parametrize("path", ANALYSIS_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_analysis_scripts_do_not_edit_sys_path_or_import_scripts_bare(path):
    assert _script_imports(path) == []


def test_the_script_import_check_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import sys\nsys.path.insert(0, '.')\nimport fig5\nfrom goals import markdown\n")
    assert len(_script_imports(bad)) == 3


def test_the_private_name_check_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from mdwrinkle.sweep import _cell\nfrom mdwrinkle import reference\n"
                   "reference._rungs(1, 2, 3, 4, 5)\n")
    assert len(_private_uses(bad)) == 2


def test_the_fast_subset_names_existing_test_modules():
    from conftest import FAST_MODULES

    missing = sorted(name for name in FAST_MODULES if not (ROOT / "tests" / f"{name}.py").is_file())
    assert missing == []
