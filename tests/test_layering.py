"""Dependencies run one way: no import cycle, and every import goes down the layers.

The imports are read from the source (AST), function-level ones included, so a lazy
``import`` inside a function counts as a dependency just like one at the top.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "grasp_planner"

#: Layers from the bottom, one entry per package (or top-level module): a module may import
#: modules of its own package, of its layer or below. docs/architecture.md lists the same
#: layers (a test checks it). A new package needs a line here.
LAYERS = [
    ["errors", "version", "resources", "files", "logs"],  # the base: errors, machine, files, logs
    ["numerics"],
    ["report"],  # the report's typed sections: analysis modules fill them
    ["geometry"],
    ["mechanics"],
    ["robot"],
    ["io"],
    ["optimize"],
    ["analysis"],
    ["search"],
    ["viz"],
    ["sim", "batch"],
    ["cli"],
    ["__init__"],
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(name: str) -> set[str]:
    """Modules of the package that ``name`` imports anywhere in its source."""
    path = MODULES[name]
    package = name.split(".")[:-1] if path.name != "__init__.py" or name == "__init__" \
        else name.split(".")
    if name == "__init__":
        package = []
    out: set[str] = set()

    def add(dotted: str) -> None:
        if dotted in MODULES:
            out.add(dotted)
        elif dotted.rsplit(".", 1)[0] in MODULES:  # "from pkg import name": name not a module
            out.add(dotted.rsplit(".", 1)[0])

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("grasp_planner."):
                    add(alias.name.removeprefix("grasp_planner."))
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if not (node.module or "").startswith("grasp_planner"):
                    continue
                base = (node.module or "").split(".")[1:]
            else:
                base = package[:len(package) - (node.level - 1)] + (
                    node.module.split(".") if node.module else [])
            for alias in node.names:
                target = ".".join([*base, alias.name])
                if target in MODULES:
                    out.add(target)
                elif base:
                    add(".".join(base))
                else:  # "from . import name" of a non-module name: the package itself
                    out.add("__init__")
    out.discard(name)
    return out


GRAPH = {name: imports(name) for name in MODULES}


def rank(name: str) -> int:
    top = name.split(".")[0]
    if top not in RANK:
        pytest.fail(f"grasp_planner.{name} has no layer: add it to LAYERS in {__file__}")
    return RANK[top]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as a list of nodes (first = last), or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_import_reader_sees_lazy_and_relative_imports():
    # known edges of the real package: a function-level import and a parent-relative one
    assert "optimize.cvxpy_backend" in GRAPH["optimize.optimizer"]  # inside a method
    assert "mechanics.grasp" in GRAPH["optimize.spec"]
    assert "optimize.checks" in GRAPH["optimize.optimizer"]  # a module from its package
    assert "analysis.kinematics" in GRAPH["analysis.planner"]
    assert {"mechanics.slip", "analysis.disturbances", "mechanics.stiffness",
            "analysis.kinematics"} <= GRAPH["__init__"]


def test_no_import_cycle():
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_imports_go_down_the_layers():
    upward = [f"{name} (layer {rank(name)}) imports {dep} (layer {rank(dep)})"
              for name, deps in sorted(GRAPH.items()) for dep in sorted(deps)
              if rank(dep) > rank(name)]
    assert not upward, "; ".join(upward)


def test_grasp_is_data_below_its_construction():
    assert GRAPH["mechanics.grasp"] <= {"mechanics.contact", "geometry.frames", "errors"}
    users = {name for name, deps in GRAPH.items()
             if "robot.hand" in deps and "io.object_file" in deps}
    # one place resolves robot and scene; placement names Hand and Scene in its annotations
    # only (a TYPE_CHECKING import)
    assert users <= {"analysis.kinematics", "search.placement", "__init__"}, users


def test_heavy_libraries_are_imported_where_used():
    code = ("import sys, grasp_planner; "
            "print(*(m in sys.modules for m in ('cvxpy', 'matplotlib', 'rich', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120, check=True)
    assert out.stdout.split() == ["False"] * 4


def test_default_cli_run_imports_no_scipy(tmp_path):
    """The default ``plan-grasp`` run (disturbances and the stiffness redistribution) needs no
    scipy: importing it would cost more CPU than the whole analysis."""
    report = tmp_path / "report.json"
    example = ROOT / "robots" / "allegro_sphere.yaml"
    argv = ["allegro_right_hand", str(example), "--json", str(report)]
    code = ("import sys; from grasp_planner import cli; "
            f"code = cli.main({argv!r}); print('RESULT', code, 'scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, check=True)
    assert out.stdout.splitlines()[-1] == "RESULT 0 False"
    stiffness = json.loads(report.read_text(encoding="utf-8"))["stiffness"]
    assert stiffness["improved"]  # the redistribution ran, and did something
    assert stiffness["after"]["alpha_max"] < stiffness["before"]["alpha_max"]


def test_architecture_page_lists_the_layers_and_their_modules():
    """docs/architecture.md's table names every layer's packages, bottom first, and each
    package's modules."""
    import re

    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    layers: dict[int, set[str]] = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or not cells[0].isdigit():
            continue
        names = re.findall(r"`([a-z_0-9]+)/?`", cells[1])
        layers.setdefault(int(cells[0]), set()).update(names)
        if cells[1].endswith("/`"):  # a package: the third column lists its modules
            (package,) = names
            modules = set(re.findall(r"`([a-z_0-9]+)`", cells[2]))
            actual = {m.split(".", 1)[1] for m in MODULES
                      if m.startswith(package + ".") and not m.endswith("__main__")}
            assert modules == actual, (package, sorted(modules ^ actual))
    assert [layers[i] for i in sorted(layers)] == [set(x) for x in LAYERS[:-1]], layers
