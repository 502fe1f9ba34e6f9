"""The layout of docs/architecture.md, read from the code: dependencies point one way, no
function is over 100 lines, the package's top level stays small."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "rassor_pin"
LAYER = {
    "params": 0,
    "exceptions": 0,
    "_jit": 0,
    "_files": 0,
    "model": 1,
    "dynamics": 2,
    "control": 3,
    "estimation": 4,
    "design": 4,
    "sim": 5,
    "io": 6,
    "viz": 6,
    "cli": 7,
    "__init__": 8,
    "__main__": 8,
}
"""Layer of each top-level module or subpackage (higher stands on lower)."""
FORBIDDEN = {
    ("estimation", "control.controller"),
    ("design", "control.controller"),
    ("estimation", "design"),
    ("io", "viz"),
    ("viz", "io"),
}
"""(importer, imported) pairs that the layer order alone would allow but the house plan does
not: estimation and design never use a controller object; design may score a trajectory
with estimation's fits, never the other way round; io and viz stay independent."""
MAX_FUNCTION_LINES = 100
MAX_TOP_LEVEL_MODULES = 8


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _unit(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    return rel.parts[0]


def _imports(path: Path) -> list[str]:
    """Modules of rassor_pin imported by ``path``, dotted from the package (lazy imports
    inside functions included; ``if TYPE_CHECKING`` blocks excluded)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = list(path.relative_to(PACKAGE).parent.parts)
    out: list[str] = []
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    for node in ast.walk(tree):
        if id(node) in skip or not isinstance(node, ast.ImportFrom):
            continue
        if node.level == 0:
            if node.module and node.module.startswith("rassor_pin."):
                out.append(node.module.removeprefix("rassor_pin."))
            continue
        base = pkg[: len(pkg) - (node.level - 1)] if node.level > 1 else pkg
        mod = ".".join([*base, *([node.module] if node.module else [])])
        if node.module is None:
            out.extend(f"{mod}.{a.name}".strip(".") for a in node.names)
        else:
            out.append(mod)
    return [m for m in out if m]


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_dependencies_point_one_way(path: Path) -> None:
    me = _unit(path)
    for mod in _imports(path):
        top = mod.split(".")[0]
        if top not in LAYER:  # a submodule imported from the package root, e.g. "__version__"
            continue
        assert LAYER[top] <= LAYER[me], f"{path.name} ({me}) imports {mod} from a higher layer"
        for a, b in FORBIDDEN:
            assert not (me == a and (mod == b or mod.startswith(b + "."))), (
                f"{path.relative_to(PACKAGE)} imports {mod}: {a} must not use {b}"
            )


def test_no_function_over_100_lines() -> None:
    long = []
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(PACKAGE)}:{node.name} ({n} lines)")
    assert not long, long


def test_top_level_is_small() -> None:
    top = [p.name for p in PACKAGE.glob("*.py")]
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top
    for name in LAYER:
        if name.startswith("__") or name in ("params", "exceptions", "_jit", "_files"):
            continue
        assert (PACKAGE / name / "__init__.py").is_file(), name
