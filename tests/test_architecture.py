"""The layout of docs/architecture.md, read from the code: dependencies point one way (every
form of import counted), no import circles, one route (no ``general*`` twin), no file over 600
lines and no function over 100, the package's top level small."""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Iterator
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
    ("estimation", "sim"),
    ("io", "viz"),
    ("viz", "io"),
}
"""(importer, imported) pairs, by module prefix, that the layer order alone would allow but the
house plan does not: estimation and design never use a controller object or the simulator;
design may score a trajectory with estimation's fits, never the other way round; io and viz
stay independent."""
MAX_FUNCTION_LINES = 100
MAX_FILE_LINES = 600
MAX_TOP_LEVEL_MODULES = 8
ROOT_NAMES = {"__version__"}
"""What a module of the package may take from the package root (its lazy public names would
hide the layer they come from)."""


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _dotted(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(parts)


def _unit(path: Path) -> str:
    return path.relative_to(PACKAGE).with_suffix("").parts[0]


def _package_parts(path: Path) -> list[str]:
    return list(path.relative_to(PACKAGE).parent.parts)


def _from_import(node: ast.ImportFrom, pkg: list[str]) -> Iterator[str]:
    """The rassor_pin modules an ``import from`` names (an imported name that is a submodule
    counts as that submodule)."""
    if node.level == 0:
        if node.module == "rassor_pin":
            for a in node.names:
                yield f"<root>.{a.name}"
        elif node.module and node.module.startswith("rassor_pin."):
            yield node.module.removeprefix("rassor_pin.")
        return
    base = pkg[: len(pkg) - (node.level - 1)] if node.level > 1 else pkg
    mod = ".".join([*base, *([node.module] if node.module else [])])
    if not mod:
        for a in node.names:
            is_module = (PACKAGE / f"{a.name}.py").is_file() or (PACKAGE / a.name).is_dir()
            yield a.name if is_module else f"<root>.{a.name}"
    elif node.module is None:
        yield from (f"{mod}.{a.name}" for a in node.names)
    else:
        yield mod


def _string_imports(node: ast.Call, pkg: list[str]) -> Iterator[str]:
    """``importlib.import_module("rassor_pin.x")`` / ``import_module(".x", __name__)``."""
    name = ast.unparse(node.func)
    if not name.endswith("import_module") or not node.args:
        return
    arg = node.args[0]
    if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
        return
    text = arg.value
    if text.startswith("rassor_pin."):
        yield text.removeprefix("rassor_pin.")
    elif text.startswith("."):
        level = len(text) - len(text.lstrip("."))
        base = pkg[: len(pkg) - (level - 1)] if level > 1 else pkg
        yield ".".join([*base, text.lstrip(".")]).strip(".")


def imports(source: str, path: Path) -> list[str]:
    """Every rassor_pin module ``source`` (the text of ``path``) imports, dotted from the
    package: ``import rassor_pin.x.y``, ``from … import``, relative imports, names taken from
    the package root (``<root>.name``), ``importlib.import_module`` of a literal, inside
    functions and under ``if TYPE_CHECKING:`` alike (both branches)."""
    pkg = _package_parts(path)
    out: list[str] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "rassor_pin":
                    out.append("<root>")
                elif a.name.startswith("rassor_pin."):
                    out.append(a.name.removeprefix("rassor_pin."))
        elif isinstance(node, ast.ImportFrom):
            out.extend(_from_import(node, pkg))
        elif isinstance(node, ast.Call):
            out.extend(_string_imports(node, pkg))
    return [m for m in out if m]


def _problems(path: Path, mods: list[str]) -> list[str]:
    me = _unit(path)
    rel = path.relative_to(PACKAGE)
    out = []
    for mod in mods:
        if mod.startswith("<root>"):
            name = mod.removeprefix("<root>").lstrip(".")
            if me not in ("__init__", "__main__") and name not in ROOT_NAMES:
                out.append(f"{rel} takes {name or 'the package'} from the package root")
            continue
        top = mod.split(".")[0]
        if top in LAYER and LAYER[top] > LAYER[me]:
            out.append(f"{rel} ({me}) imports {mod} from a higher layer")
        for a, b in FORBIDDEN:
            if me == a and (mod == b or mod.startswith(b + ".")):
                out.append(f"{rel} imports {mod}: {a} must not use {b}")
    return out


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_dependencies_point_one_way(path: Path) -> None:
    assert not _problems(path, imports(path.read_text(encoding="utf-8"), path))


def _graph() -> dict[str, set[str]]:
    """Module → the package's modules it imports (resolved to existing modules)."""
    known = {_dotted(p) for p in _modules()}
    graph: dict[str, set[str]] = {}
    for p in _modules():
        deps = set()
        for mod in imports(p.read_text(encoding="utf-8"), p):
            while mod and mod not in known:  # `from .a import f` names module a
                mod = mod.rpartition(".")[0]
            if mod and mod != _dotted(p):
                deps.add(mod)
        graph[_dotted(p)] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of the graph, or ``None`` (packages' ``__init__`` re-exports of their
    own submodules excepted)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if m.startswith(n + ".") or (n.startswith(m + ".") and m.count(".") < n.count(".")):
                continue  # a package and its own submodules
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if state.get(m) is None:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for node in sorted(graph):
        if state.get(node) is None:
            found = visit(node)
            if found:
                return found
    return None


def test_no_import_circles() -> None:
    circle = _cycle(_graph())
    assert circle is None, " → ".join(circle or [])


def test_the_checks_see_every_form_of_import(tmp_path: Path) -> None:
    """The import reader finds what the layer and circle checks must catch."""
    fake = PACKAGE / "estimation" / "fake.py"
    src = textwrap.dedent(
        """
        import importlib
        import rassor_pin.sim.simulation
        from rassor_pin import simulate
        from typing import TYPE_CHECKING
        if TYPE_CHECKING:
            from ..viz import plots
        else:
            from ..design.excitation import x
        def f():
            importlib.import_module("rassor_pin.cli.simulate")
            return importlib.import_module("..control.controller", __name__)
        """
    )
    mods = imports(src, fake)
    assert {
        "sim.simulation",
        "<root>.simulate",
        "viz",
        "design.excitation",
        "cli.simulate",
        "control.controller",
    } <= set(mods)
    problems = " ".join(_problems(fake, mods))
    for word in (
        "sim.simulation",
        "package root",
        "viz",
        "design",
        "cli.simulate",
        "control.controller",
    ):
        assert word in problems, word
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_one_route() -> None:
    """No ``general*`` twin module and no ``General*`` class."""
    twins = [str(p.relative_to(PACKAGE)) for p in _modules() if p.stem.startswith("general")]
    classes = [
        f"{p.relative_to(PACKAGE)}:{n.name}"
        for p in _modules()
        for n in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
        if isinstance(n, ast.ClassDef) and n.name.startswith("General")
    ]
    assert not twins and not classes, twins + classes


def test_no_function_over_100_lines() -> None:
    long = []
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(PACKAGE)}:{node.name} ({n} lines)")
    assert not long, long


def test_no_file_over_600_lines() -> None:
    long = {
        str(p.relative_to(PACKAGE)): n
        for p in _modules()
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_FILE_LINES
    }
    assert not long, long


def test_top_level_is_small() -> None:
    top = [p.name for p in PACKAGE.glob("*.py")]
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top
    for name in LAYER:
        if name.startswith("__") or name in ("params", "exceptions", "_jit", "_files"):
            continue
        assert (PACKAGE / name / "__init__.py").is_file(), name
