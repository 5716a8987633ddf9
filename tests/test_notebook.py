"""examples/quickstart.ipynb: executed with nbclient on a small system, in a kernel of the
interpreter that runs the tests; its figures come back inline, and its committed copy
carries no outputs."""

import json
import sys
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

from helpers.sample_runs import SMALL
from helpers.timeouts import SAFETY_NET_S

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "quickstart.ipynb"
KERNEL = "mdwrinkle-tests"


def this_interpreter(tmp_path: Path) -> KernelManager:
    """A kernel manager whose kernel is ``sys.executable -m ipykernel_launcher``."""
    spec = tmp_path / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "tests", "language": "python"}))
    specs = KernelSpecManager(kernel_dirs=[str(tmp_path / "kernels")], ensure_native_kernel=False)
    return KernelManager(kernel_name=KERNEL, kernel_spec_manager=specs)


def parameters_cell(notebook) -> int:
    tagged = [i for i, cell in enumerate(notebook.cells) if "parameters" in cell.metadata.get("tags", [])]
    assert len(tagged) == 1, "the notebook has one cell tagged 'parameters'"
    return tagged[0]


def test_committed_notebook_has_no_outputs():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(notebook)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code and all(not cell.outputs and cell.execution_count is None for cell in code)


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("notebook")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    settings = {key: value for key, value in SMALL.items() if key != "protocol.checkpoint_every"}
    settings["model.J"] = 0.01
    notebook.cells[parameters_cell(notebook)].source = (
        f"OUT = {str(tmp_path / 'quickstart')!r}\nSETTINGS = {settings!r}")
    client = NotebookClient(notebook, km=this_interpreter(tmp_path), timeout=SAFETY_NET_S,
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    return notebook, tmp_path / "quickstart"


def test_notebook_runs_the_quickstart_with_figures_inline(executed):
    notebook, out = executed
    outputs = [output for cell in notebook.cells if cell.cell_type == "code" for output in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["first_generation"] is not None
    assert f"first generation EventBrief(strain={summary['first_generation']['strain']}" in text
    steps = [line for line in text.splitlines() if line.startswith("  step ")]
    assert len(steps) >= 5 and f"reports made by our reporter: {len(steps)}" in text
    images = [o for o in outputs if o.output_type in ("display_data", "execute_result")
              and "image/png" in o.get("data", {})]
    assert len(images) >= 2, "both figures are shown inline"
    tables = [o for o in outputs if o.output_type == "execute_result" and "text/html" in o.get("data", {})]
    assert tables and "outer_amplitude" in tables[0]["data"]["text/html"]
    assert (out / "quickstart.png").stat().st_size > 0
