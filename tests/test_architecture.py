"""The layout of ``cosim/`` by role (docs/architecture.md): every import between folders points
down the layers, no two folders import each other, and every concept of the layout has one home
(``docs/where_defined.py``).

The imports are read from the source with ``ast`` (module level and inside functions, plus
``importlib.import_module("cosim....")`` with a literal name), not by importing, so lazy imports
count as much as eager ones.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cosim"

#: Layers from the bottom up; a module may import its own layer's folders sideways and any
#: layer below. ``isolation.py`` (the child process of ``cosim run``) sits with ``cosim/batch/``,
#: whose row processes it shares.
LAYERS = [
    {"base": ["errors", "names", "units", "results", "cache_file", "fmu_archive",
              "kept_description", "fmu_build", "native_build", "fmi3_model_description",
              "package_data", "provenance", "literature", "run_facts", "summary_columns",
              "rows_ignore_ctrl_c", "iso14839", "toml_compat", "resolved"]},
    {"slaves": ["slaves"]},
    {"master": ["master"]},
    {"design": ["design"]},
    {"controllers": ["controllers"], "sources": ["sources"]},
    {"metrics": ["metrics", "sensitivity"]},
    {"interop": ["interop"]},
    {"report": ["report", "export"]},
    {"scenario": ["scenario"], "ssp": ["ssp"]},
    {"batch": ["batch", "isolation"]},
    {"front": ["__init__", "__main__", "__version__", "api", "cli", "amb_calibration",
               "flywheel_runs", "design_commands"]},
]

#: Imports against the layers that are still there, each with the reason and where it goes.
#: The test fails when one of them disappears, so the list stays true.
KNOWN: dict = {}

GROUP = {unit: group for layer in LAYERS for group, units in layer.items() for unit in units}
RANK = {group: rank for rank, layer in enumerate(LAYERS) for group in layer}


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1] if len(parts) > 2 else parts
    return ".".join(parts)


def _imports(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            if node.module == "cosim":
                for alias in node.names:
                    yield node.lineno, f"cosim.{alias.name}"
            else:
                yield node.lineno, node.module
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            yield node.lineno, node.args[0].value


def folder_edges() -> dict[tuple[str, str], list[str]]:
    """``{(importing group, imported group): ["file:line", ...]}`` over the whole package."""
    edges: dict[tuple[str, str], list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        source = _unit(_module_name(path))
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for line, target in _imports(tree):
            if target != "cosim" and not target.startswith("cosim."):
                continue
            pair = (GROUP.get(source, source), GROUP.get(_unit(target), _unit(target)))
            if pair[0] != pair[1]:
                edges.setdefault(pair, []).append(f"{path.relative_to(ROOT)}:{line}")
    return edges


def test_every_module_has_a_place_in_the_layers():
    units = {_unit(_module_name(p)) for p in PACKAGE.rglob("*.py")}
    assert sorted(units - set(GROUP)) == [], "add new modules/folders to LAYERS"


def test_imports_point_down_the_layers():
    upward = {pair: where for pair, where in folder_edges().items()
              if RANK[pair[1]] > RANK[pair[0]] and pair not in KNOWN}
    assert upward == {}


def test_no_two_folders_import_each_other():
    edges = folder_edges()
    cycles = {tuple(sorted(pair)) for pair in edges if pair[::-1] in edges}
    known = {tuple(sorted(pair)) for pair in KNOWN}
    assert sorted(cycles - known) == []


def test_the_known_exceptions_are_still_there():
    """A fixed exception must leave KNOWN (and docs/architecture.md)."""
    edges = folder_edges()
    assert [pair for pair in KNOWN if pair not in edges] == []


def test_every_concept_has_one_home():
    out = subprocess.run([sys.executable, str(ROOT / "docs" / "where_defined.py")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "one home each" in out.stdout


#: Modules of about 500 lines or more start with a "# Over 500 lines" line saying why; a new
#: long module without one fails the test.
LONG_LIMIT = 520


def test_long_modules_say_why():
    unexplained = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        name = str(path.relative_to(ROOT))
        if text.count("\n") > LONG_LIMIT and not text.startswith("# Over 500 lines"):
            unexplained.append(f"{name}: {text.count(chr(10))} lines")
    assert unexplained == []


def _eager_module_imports() -> dict[str, set[str]]:
    """``{module: cosim modules it imports at its top level}`` (what runs on import; lazy
    imports inside functions are left out: they cannot deadlock a partial import)."""
    paths = {_module_name(p) if p.name != "__init__.py" else ".".join(
        p.relative_to(ROOT).parent.parts): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in paths.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        found = set()
        for node in tree.body:
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                found.add(node.module)
                found.update(f"{node.module}.{a.name}" for a in node.names)
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def test_no_module_imports_itself_back_at_import_time():
    """No cycle of top-level imports between modules (inside a folder as well as between)."""
    graph = _eager_module_imports()
    state: dict[str, int] = {}
    cycles = []

    def visit(module: str, stack: list[str]) -> None:
        state[module] = 1
        for dep in sorted(graph[module]):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack + [dep])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert cycles == []
