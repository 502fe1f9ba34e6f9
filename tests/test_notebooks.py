"""Every notebook in notebooks/ runs top to bottom, headless, within its time budget."""

from __future__ import annotations

import ast
import importlib
import time
from pathlib import Path

import pytest
from replay_files import meshcat_servers

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
BUDGET_S = 120.0
"""Longest a notebook may take [s] (01, 02, 05, 06 run in 20–30 s on an idle 2-core machine,
45–95 s when it is loaded by other jobs)."""


def test_there_are_notebooks() -> None:
    names = {p.name for p in NOTEBOOKS}
    assert {"01_reproduce_paper.ipynb", "02_custom_urdf.ipynb", "03_meshcat.ipynb"} <= names


def _package_imports(path: Path) -> list[tuple[str, str | None]]:
    """(module, name or None) of every ``rassor_pin`` import in the notebook's code cells."""
    book = nbformat.read(path, as_version=4)
    out: list[tuple[str, str | None]] = []
    for cell in book.cells:
        if cell.cell_type != "code":
            continue
        source = "\n".join(line for line in cell.source.splitlines() if not line.startswith("%"))
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rassor_pin"):
                out += [(node.module, alias.name) for alias in node.names]  # type: ignore[misc]
            elif isinstance(node, ast.Import):
                out += [(a.name, None) for a in node.names if a.name.startswith("rassor_pin")]
    return out


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_imports_exist(path: Path) -> None:
    """Every module and name a notebook imports from the package exists (found without running
    the notebook: a renamed or deleted module shows here in a second)."""
    missing = []
    for module, name in _package_imports(path):
        try:
            found = importlib.import_module(module)
        except ImportError:
            missing.append(module)
            continue
        if name is not None and not hasattr(found, name):
            try:  # a submodule imported by name
                importlib.import_module(f"{module}.{name}")
            except ImportError:
                missing.append(f"{module}.{name}")
    assert not missing, f"{path.name} imports what the package does not have: {missing}"


FIGURE_NOTEBOOKS = ("01_reproduce_paper", "02_custom_urdf", "04_excitation", "06_dig_haul_dump")
"""Notebooks whose committed outputs must hold figures (PNG), for a reader on GitHub."""


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_executed(path: Path) -> None:
    """Committed with its outputs: every code cell run once, in order, without an error."""
    book = nbformat.read(path, as_version=4)
    code = [c for c in book.cells if c.cell_type == "code"]
    counts = [c.execution_count for c in code]
    assert counts == list(range(1, len(code) + 1)), f"{path.name}: {counts=}; run it top to bottom"
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"], f"{path.name} has errors"
    if path.stem in FIGURE_NOTEBOOKS:
        pngs = sum("image/png" in o.get("data", {}) for o in outputs)
        assert pngs > 0, f"{path.name}: no figure in its committed outputs"


@pytest.mark.slow  # minutes; the fast suite keeps the import and committed-outputs checks
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_headless(path: Path, tmp_path: Path) -> None:
    """A copy of the notebook, read into memory, executes; the committed file is not touched."""
    before_bytes = path.read_bytes()
    book = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        book,
        timeout=BUDGET_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    before = meshcat_servers()
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError on the first failing cell
    elapsed = time.perf_counter() - start
    assert elapsed < BUDGET_S, f"{path.name} took {elapsed:.0f} s"
    errors = [
        o for c in book.cells if c.cell_type == "code" for o in c.outputs
        if o.output_type == "error"
    ]  # fmt: skip
    assert not errors
    deadline = time.monotonic() + 5.0
    while meshcat_servers() - before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert meshcat_servers() - before == set(), f"{path.name} left a meshcat server running"
    assert path.read_bytes() == before_bytes, f"{path.name} was rewritten by its execution"
