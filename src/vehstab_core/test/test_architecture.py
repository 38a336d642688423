"""The core's architecture, read from its import graph (docs/architecture.md).

New subpackages get their place in ``LAYERS`` (scripts/import_graph.py).

Every ``import`` of the core, at module level and inside functions, is resolved to the module it
names. The test fails on an import cycle between modules, on an import that points up the layers,
on a function-level import of the core's own modules or of a cheap library (only optional extras
may be imported late, each with a reason on the line), and on a ``vehstab_core.region`` or
``vehstab_core.logs`` that loads the analysis, continuation, matplotlib or rerun.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

# The graph reader is shared with scripts/architecture.py, which draws the diagram of
# docs/architecture.md from the same graph (scripts/ is on pytest's pythonpath).
from architecture import render_block, stored_block
from import_graph import (CORE, LAYERS, OPTIONAL, RUN_TIME, RUN_TIME_IMPORTERS, all_imports,
                          imports, layer)

ROOT = CORE.parents[2]


def test_every_subpackage_has_alayer():
    found = {p.name for p in CORE.iterdir() if (p / "__init__.py").is_file()}
    found |= {p.stem for p in CORE.glob("*.py") if p.stem != "__init__"}
    assert found <= set(LAYERS), f"place {sorted(found - set(LAYERS))} in LAYERS"


def test_imports_point_down_the_layers():
    bad = []
    for i in all_imports():
        if not i.target.startswith("vehstab_core.") or layer(i.source) is None:
            continue
        src, dst = layer(i.source), layer(i.target)
        if dst > src or (dst == src and i.source.split(".")[1] != i.target.split(".")[1]):
            bad.append(f"{i.source}:{i.line} imports {i.target}")
    assert not bad, "imports pointing up the layers:\n" + "\n".join(bad)


def test_no_import_cycles_between_modules():
    graph: dict[str, set[str]] = {}
    for i in all_imports():
        if i.target.startswith("vehstab_core") and i.target != "vehstab_core":
            graph.setdefault(i.source, set()).add(i.target)
    # Tarjan's strongly connected components; any component of more than one module is a cycle.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_function_level_imports_are_optional_extras_with_a_reason():
    bad = []
    for i in all_imports():
        if not i.late:
            continue
        parts = i.target.split(".")
        if i.target == RUN_TIME:
            allowed = i.source in RUN_TIME_IMPORTERS
        else:
            allowed = bool({parts[0], ".".join(parts[:2])} & OPTIONAL)
        if not allowed or "#" not in i.text:
            bad.append(f"{i.source}:{i.line}: {i.text.strip()}")
    assert not bad, ("function-level imports of a non-optional module, imports by name at run "
                     "time outside RUN_TIME_IMPORTERS, or either without a '# reason' "
                     "comment:\n" + "\n".join(bad))


@pytest.mark.parametrize("package", ["vehstab_core.region", "vehstab_core.logs"])
def test_online_packages_load_no_analysis_and_no_extras(package: str):
    code = (f"import sys, {package}; "
            "print(' '.join(m for m in sys.modules if m.split('.')[0] in "
            "('matplotlib', 'rerun', 'dask', 'numba') or m.startswith(("
            "'vehstab_core.analysis', 'vehstab_core.numerics', 'vehstab_core.phaseplane', "
            "'vehstab_core.precompute'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == []


def test_the_graph_reader_sees_late_and_relative_imports(tmp_path: Path):
    """The reader itself: a relative import inside a function is resolved and marked late."""
    found = imports(CORE / "region" / "table.py")
    assert any(i.target == "vehstab_core.region.file" and not i.late for i in found)
    assert any(i.target == "vehstab_core.model.params" for i in found)


def test_the_graph_reader_sees_imports_by_name_at_run_time(tmp_path: Path, monkeypatch):
    """``import_module`` calls are late imports: of the module a plain string names, else of
    RUN_TIME (the CLI registry's is one); so one outside RUN_TIME_IMPORTERS fails the rule."""
    import import_graph

    registry = [i for i in imports(CORE / "cli" / "app.py") if i.target == RUN_TIME]
    assert len(registry) == 1 and registry[0].late and "#" in registry[0].text
    pkg = tmp_path / "vehstab_core"
    (pkg / "region").mkdir(parents=True)
    (pkg / "region" / "sneaky.py").write_text(
        "import importlib\n\n\ndef f(name):\n"
        "    importlib.import_module('vehstab_core.analysis')\n"
        "    return importlib.import_module(name)\n")
    monkeypatch.setattr(import_graph, "CORE", pkg)
    found = imports(pkg / "region" / "sneaky.py")
    assert [(i.target, i.late, i.line) for i in found if i.target != "importlib"] == \
        [("vehstab_core.analysis", True, 5), (RUN_TIME, True, 6)]


def test_the_committed_diagram_is_the_current_graph():
    """docs/architecture.md's layer diagram is what scripts/architecture.py draws from the graph
    today (run ``python scripts/architecture.py`` after changing the imports)."""
    doc = (ROOT / "docs" / "architecture.md").read_text()
    assert stored_block(doc) == render_block(), \
        "docs/architecture.md is out of date: run python scripts/architecture.py"


# -- No god functions (issue 10) -----------------------------------------------------------------
# Every function of the core and of the ROS nodes fits on a screen: at most MAX_FUNCTION_LINES
# lines (def to last line, docstring included), unless its docstring says why it "cannot be split".
MAX_FUNCTION_LINES = 80
PACKAGES = [CORE, CORE.parents[1] / "vehstab_ros" / "vehstab_ros"]


def _long_functions(root: Path, limit: int = MAX_FUNCTION_LINES) -> dict[str, int]:
    """'relative/path.py:name' -> length in lines of every function over ``limit`` lines whose
    docstring does not say why it cannot be split."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            length = node.end_lineno - node.lineno + 1
            doc = " ".join((ast.get_docstring(node) or "").split()).lower()
            if length > limit and "cannot be split" not in doc:
                out[f"{path.relative_to(root).as_posix()}:{node.name}"] = length
    return out


def test_no_function_over_80_lines_without_a_reason():
    long = {f"{root.name}/{k}": n for root in PACKAGES
            for k, n in _long_functions(root).items()}
    assert not long, (f"functions over {MAX_FUNCTION_LINES} lines (split them into named steps, "
                      f"or say in the docstring why one cannot be split): {long}")


def test_the_length_check_sees_long_functions_and_reasons(tmp_path: Path):
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    (tmp_path / "m.py").write_text(
        f"def long():\n{body}\n\ndef excused():\n"
        f'    """One step: it cannot be split\n    (a generated table)."""\n{body}\n\n'
        f"def short():\n    return 1\n")
    assert _long_functions(tmp_path) == {"m.py:long": MAX_FUNCTION_LINES + 1}
