"""The package's layout, read from the source with :mod:`ast` (nothing is imported or run).

- Engine layers import nothing above them: ``io`` and the other base modules nothing of the
  task, model or chapter code; ``tasks``, ``hmm`` and ``skills`` only the base; ``support``
  tasks and hmm; ``rl`` tasks; ``primitives`` hmm; ``experiments`` any engine package; only the
  CLI the experiments' command side.
- No import circle between modules, package ``__init__`` files included: an edge ``A -> B``
  is an import of module ``B`` by ``A`` (``from P import name`` points at ``P.name`` when that
  is a module, else at ``P`` itself, i.e. its ``__init__``).
- No module over 700 lines.
- At most 10 imports of ``hrcjax`` inside functions outside the CLI, each with a comment (on
  its line or just above) that says why (keeping ``import hrcjax`` light, or an optional
  extra).
- At most 10 reaches into private names from ``tests/`` and ``benchmarks/``, each with a
  ``# private:`` comment giving the reason.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hrcjax"

#: Layer of each top-level part of the package: what it may import.
BASE = {"hrcjax", "hrcjax.tracing", "hrcjax.compile_options", "hrcjax.sharding",
        "hrcjax.distributed", "hrcjax.io"}
ALLOWED = {
    "base": {"base"},
    "tasks": {"base", "tasks"},
    "hmm": {"base", "hmm"},
    "skills": {"base", "skills"},
    "support": {"base", "tasks", "hmm", "support"},
    "rl": {"base", "tasks", "rl"},
    "primitives": {"base", "hmm", "primitives"},
    "experiments": {"base", "tasks", "hmm", "skills", "support", "rl", "primitives",
                    "experiments"},
    "cli": {"base", "tasks", "hmm", "skills", "support", "rl", "primitives", "experiments",
            "cli"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
PACKAGES = {_module_name(p) for p in PACKAGE.rglob("__init__.py")}


def _part(module: str) -> str:
    """The layer a module belongs to (a key of :data:`ALLOWED`)."""
    for base in BASE:
        if module == base or module.startswith(base + ".") and base != "hrcjax":
            return "base"
    return module.split(".")[1]


def _resolve(node: ast.AST, module: str) -> list[str]:
    """The hrcjax modules an import statement of ``module`` imports."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "hrcjax"]
    assert isinstance(node, ast.ImportFrom)
    if node.level:
        base = module.split(".")
        if module not in PACKAGES:
            base = base[:-1]
        base = base[: len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "hrcjax":
        return []
    out = []
    for a in node.names:
        sub = f"{target}.{a.name}"
        out.append(sub if sub in MODULES else target)
    return out


def _imports(module: str) -> list[tuple[str, ast.AST, bool]]:
    """(imported module, statement, inside a function) of every hrcjax import of ``module``."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    out = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import | ast.ImportFrom):
                out.extend((t, child, in_function) for t in _resolve(child, module))
            visit(child, inner)

    visit(tree, False)
    return out


GRAPH = {m: sorted({t for t, _, _ in _imports(m) if t in MODULES and t != m}) for m in MODULES}


def _cycles() -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            strong(v)
    return out


def test_the_graph_reads_the_imports():
    assert "hrcjax.experiments.ch4.engine" in GRAPH["hrcjax.experiments.ch4.units"]
    assert any(t.startswith("hrcjax.hmm") for t in GRAPH["hrcjax.support.model"])
    assert _part("hrcjax.io.units") == "base" and _part("hrcjax") == "base"
    assert _part("hrcjax.experiments.ch4.config") == "experiments"


def test_no_import_circle():
    assert _cycles() == []


def test_the_cycle_finder_finds_a_planted_circle():
    GRAPH["hrcjax.tracing"].append("hrcjax.compile_options")
    GRAPH["hrcjax.compile_options"].append("hrcjax.tracing")
    try:
        assert ["hrcjax.compile_options", "hrcjax.tracing"] in _cycles()
    finally:
        GRAPH["hrcjax.tracing"].remove("hrcjax.compile_options")
        GRAPH["hrcjax.compile_options"].remove("hrcjax.tracing")


def test_no_import_runs_up_a_layer():
    bad = []
    for m in MODULES:
        for t, node, _ in _imports(m):
            if t in MODULES or any(t.startswith(p + ".") for p in PACKAGES):
                if _part(t) not in ALLOWED[_part(m)]:
                    bad.append(f"{MODULES[m].relative_to(ROOT)}:{node.lineno} imports {t}")
    assert bad == []


def test_no_module_over_700_lines():
    sizes = {p: len(p.read_text(encoding="utf-8").splitlines()) for p in MODULES.values()}
    assert {str(p.relative_to(ROOT)): n for p, n in sizes.items() if n > 700} == {}


def _commented(lines: list[str], lineno: int) -> bool:
    """A comment on the statement's line or on one of the three lines above it."""
    return "#" in lines[lineno - 1] or any(
        line.strip().startswith("#") for line in lines[max(0, lineno - 4): lineno - 1])


def test_in_function_imports_are_few_and_say_why():
    found = []
    for m, path in MODULES.items():
        if _part(m) == "cli":
            continue
        lines = path.read_text(encoding="utf-8").splitlines()
        for _, node, inside in _imports(m):
            if inside:
                found.append((path.relative_to(ROOT), node.lineno,
                              _commented(lines, node.lineno)))
    found = sorted(set(found))
    assert len(found) <= 10, found
    assert [f for f in found if not f[2]] == []


_PRIVATE = re.compile(r"\b(?!self\b|cls\b)[A-Za-z_][A-Za-z0-9_]*\._(?!_|replace\b|asdict\b|"
                      r"fields\b|make\b)[A-Za-z]\w*")
_PRIVATE_IMPORT = re.compile(r"^\s*from\s+\S+\s+import\s+.*\b_[A-Za-z]\w*")
_PRIVATE_STRING = re.compile(r"\b(?:set|get|has|del)attr\([^,]+,\s*[\"']_[A-Za-z]")


def private_reaches(paths: list[Path]) -> list[tuple[str, int, bool]]:
    """(file, line, has a ``# private:`` reason) of every reach into a private name."""
    out = []
    for path in paths:
        lines = path.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines, 1):
            code = line.split("#", 1)[0]
            if (_PRIVATE.search(code) or _PRIVATE_IMPORT.search(code)
                    or _PRIVATE_STRING.search(code)):
                reason = "# private:" in line or lines[i - 2].strip().startswith("# private:")
                name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path.name
                out.append((str(name), i, reason))
    return out


def test_the_private_reach_finder_sees_attribute_and_import_reaches(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("x = mod._hidden(1)\nfrom a import _b  # private: why\n"
                     "y = t._replace(a=1)\nself._z = 1\n"
                     "monkeypatch.setattr(mod, \"_C\", 4)\n")
    assert private_reaches([probe]) == [("probe.py", 1, False), ("probe.py", 2, True),
                                        ("probe.py", 5, False)]


def test_tests_and_benchmarks_reach_few_private_names_and_say_why():
    paths = sorted([*(ROOT / "tests").rglob("*.py"), *(ROOT / "benchmarks").rglob("*.py")])
    paths = [p for p in paths if p.name != "test_layout.py"]
    found = private_reaches(paths)
    assert len(found) <= 10, found
    assert [f for f in found if not f[2]] == []
