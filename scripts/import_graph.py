"""The core's import graph, read from its source: every ``import`` of ``vehstab_core``, at module
level and inside functions, resolved to the module it names.

One reader for two users: ``src/vehstab_core/test/test_architecture.py`` (which fails on cycles,
upward imports and unjustified late imports) and ``scripts/architecture.py`` (which draws the
layer diagram of docs/architecture.md). Both therefore see the same graph. Standard library only.
"""
from __future__ import annotations

import ast
import functools
from dataclasses import dataclass
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "src" / "vehstab_core" / "vehstab_core"
"""The package directory of vehstab_core."""

# Lowest first. A module may import from its own subpackage and from any lower layer. The
# top-level modules (errors and the lazy __init__) are the ground floor. A new subpackage gets
# its place here (the architecture test refuses one that has none); inputs, estimation and fleet
# are reserved for coming work (docs/architecture.md).
# estimation sits above sim: identification reports how the critical steering angle
# (sim.manoeuvres.critical_steering_angle, through the analysis) moves with its priors and I_z.
LAYERS = ["errors", "numerics", "model", "inputs", "logs", "region", "analysis", "phaseplane",
          "precompute", "sim", "estimation", "fleet", "viz", "cli"]

# What may be imported inside a function: optional extras of the package (third-party packages
# that cost seconds or hundreds of MB to load, and the subpackages built on them), each with a
# one-line reason in a comment on the import's line.
OPTIONAL = {"matplotlib", "rerun", "dask", "distributed", "numba", "pyarrow", "pandas",
            "vehiclemodels",  # commonroad-vehicle-models: the independent plant (vehstab_core[plant])
            "vehstab_core.viz", "vehstab_core.fleet"}

# Imports by name at run time (``importlib.import_module``): what they load is not in the graph,
# so only these modules may make them, each with a one-line reason in a comment on the line: the
# top-level package's lazy re-exports (PEP 562) and the CLI's subcommand registry
# (cli/app.py's COMMANDS: a subcommand's module loads when it runs, so `vehstab --help` and a
# light command do not pay for scipy and the analysis). docs/architecture.md says the same.
RUN_TIME_IMPORTERS = {"vehstab_core", "vehstab_core.cli.app"}
RUN_TIME = "<run time>"
"""The target of an ``import_module`` call whose argument is not a plain string."""


@dataclass(frozen=True)
class Import:
    source: str
    """Importing module, dotted (vehstab_core.x.y)."""
    target: str
    """Imported module, dotted; for ``from pkg import name`` the submodule if it is one."""
    line: int
    late: bool
    """Inside a function (or class body), not at module level."""
    text: str


def module_name(path: Path) -> str:
    """Dotted name of the module at ``path`` (a file under :data:`CORE`)."""
    rel = path.relative_to(CORE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(dotted: str) -> bool:
    """True if ``dotted`` names a module or package of the core (not a name inside one)."""
    rel = Path(*dotted.split("."))
    return (CORE.parent / rel).with_suffix(".py").is_file() or \
        (CORE.parent / rel / "__init__.py").is_file()


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _import_module_call(node: ast.AST) -> str | None:
    """For a call ``importlib.import_module(x)`` or ``import_module(x)``: ``x`` if a plain string,
    else :data:`RUN_TIME`; None for anything else."""
    if not isinstance(node, ast.Call):
        return None
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    if name != "import_module":
        return None
    arg = node.args[0] if node.args else None
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and \
            not arg.value.startswith("."):
        return arg.value
    return RUN_TIME


def imports(path: Path) -> list[Import]:
    """Every import of the module at ``path``, module-level and late; an ``import_module`` call
    counts as a late import (of :data:`RUN_TIME` if its argument is not a plain string)."""
    module = module_name(path)
    text = path.read_text()
    lines = text.splitlines()
    tree = ast.parse(text)
    top_level = {id(n) for n in tree.body}
    # Imports under `if TYPE_CHECKING:` or try/except at module level count as module level.
    for n in tree.body:
        if isinstance(n, (ast.If, ast.Try)):
            top_level.update(id(c) for c in ast.walk(n))
    out: list[Import] = []
    for node in ast.walk(tree):
        called = _import_module_call(node)
        if called is not None:
            out.append(Import(module, called, node.lineno, True, lines[node.lineno - 1]))
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, path.name == "__init__.py", node)
            targets = []
            for a in node.names:
                sub = f"{base}.{a.name}"
                targets.append(sub if is_module(sub) else base)
        else:
            continue
        for t in targets:
            out.append(Import(module, t, node.lineno, id(node) not in top_level,
                              lines[node.lineno - 1]))
    return out


@functools.lru_cache(maxsize=1)
def all_imports() -> tuple[Import, ...]:
    """Every import of every module of the core, in file order (read once per process: the
    architecture test's checks and the diagram share it; the sources do not change meanwhile)."""
    return tuple(i for p in sorted(CORE.rglob("*.py")) for i in imports(p))


def layer(module: str) -> int | None:
    """Index in :data:`LAYERS` of a core module's subpackage; None for the top-level package."""
    parts = module.split(".")
    if parts[0] != "vehstab_core" or len(parts) == 1:
        return None  # the top-level package itself (lazy re-exports)
    return LAYERS.index(parts[1])


def subpackage_edges() -> dict[tuple[str, str], bool]:
    """(importing layer, imported layer) -> True if at least one such import is at module level
    (False: only late imports, i.e. an optional extra loaded on use). Imports inside one
    subpackage and those of the top-level package are left out."""
    edges: dict[tuple[str, str], bool] = {}
    for i in all_imports():
        if not i.target.startswith("vehstab_core.") or layer(i.source) is None:
            continue
        a, b = i.source.split(".")[1], i.target.split(".")[1]
        if a != b:
            edges[(a, b)] = edges.get((a, b), False) or not i.late
    return edges
