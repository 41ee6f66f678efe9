"""The package's import graph: no cycle, no import from a lower layer to a higher one, and built-ins
that import only the public surface.

The graph is read from the source (``ast``): module-level imports and the imports inside functions
alike, so a lazy import cannot hide a cycle. Imports under ``if TYPE_CHECKING:`` are left out (they
never run), except the facade's: its ``TYPE_CHECKING`` block is the copy of its lazy map ``_LAZY``
(a test keeps them equal), so those are the imports it makes on first use of a name. An import of a
package's submodule is an edge to the submodule, not to the package.

The layers, lowest first; a module may import its own layer and the ones below:

| layer | modules | what it is |
|---|---|---|
| 0 | ``api``, ``hookspecs``, ``errors``, ``version`` | the contracts |
| 1 | ``envs``, ``sac`` | the kits a plugin builds on |
| 2 | ``builtins`` | the built-in plugins |
| 3 | ``registry``, ``store`` | plugins loaded; the run store |
| 4 | ``suite`` | YAML -> Plan |
| 5 | ``run`` | Plan -> store |
| 6 | ``report`` | store -> report |
| 7 | ``qarl_bench`` (the facade), ``cli``, ``testing``, ``scaffold`` | entry points |

The facade re-exports the contracts and the host's entry points ``resolve_file``, ``run_plan`` and
``write_report`` (layers 4 to 6), so it sits at the top: it is what a third party imports (plugins/ and
examples/ do, as docs/plugins.md says), and no module of the package imports it. A built-in imports
only the public surface below it: ``api``, ``hookspecs``, ``errors``, ``sac`` and ``envs`` (and their
submodules), and the built-ins themselves. Three built-ins register host implementations and import
them, listed in ``HOST_IMPLEMENTATIONS`` below with the reason. The registry loads the built-ins by name
(``registry.BUILTINS``), which is no import edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "qarl_bench"

LAYERS: dict[str, int] = {
    "qarl_bench.api": 0, "qarl_bench.hookspecs": 0, "qarl_bench.errors": 0, "qarl_bench.version": 0,
    "qarl_bench.envs": 1, "qarl_bench.sac": 1,
    "qarl_bench.builtins": 2,
    "qarl_bench.registry": 3, "qarl_bench.store": 3,
    "qarl_bench.suite": 4,
    "qarl_bench.run": 5,
    "qarl_bench.report": 6,
    "qarl_bench": 7, "qarl_bench.cli": 7, "qarl_bench.testing": 7, "qarl_bench.conformance": 7,
    "qarl_bench.scaffold": 7,
}

PUBLIC = ("qarl_bench.api", "qarl_bench.hookspecs", "qarl_bench.errors", "qarl_bench.version",
          "qarl_bench.sac", "qarl_bench.envs", "qarl_bench.builtins")
FACADE = "qarl_bench"
# What a third party imports (docs/plugins.md, "What you import"): plugins/ and examples/ hold to it.
THIRD_PARTY = ("qarl_bench", "qarl_bench.sac", "qarl_bench.testing")

HOST_IMPLEMENTATIONS = {  # (built-in, what it imports): why
    ("qarl_bench.builtins.executors", "qarl_bench.run.executor"): "registers the host's executors",
    ("qarl_bench.builtins.executors", "qarl_bench.run.ray_executor"): "registers the Ray executor",
    ("qarl_bench.builtins.metrics", "qarl_bench.report.aggregate"): "registers the aggregate metrics",
    ("qarl_bench.builtins.reporters", "qarl_bench.report.formats"): "registers the report writers",
}

USER_CONVENIENCES = {  # (module, what it imports upward, inside a function only): why
    ("qarl_bench.envs", "qarl_bench.registry"): "envs.load(name) of an installed or local plugin's task "
    "asks the registry; the host never calls load, it builds through the resolved plan",
}


def modules() -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, whether it is a package's ``__init__``)."""
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if package else parts)] = (path, package)
    return found


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports(name: str, path: Path, package: bool, known: dict) -> set[str]:
    """The package modules ``name`` imports anywhere in its body."""

    def owner(dotted: str) -> str | None:
        while dotted and dotted not in known:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    found: set[str | None] = set()

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:
            if _type_checking(node.test) and name != FACADE:
                for child in node.orelse:
                    self.visit(child)
            else:
                self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:
            found.update(owner(a.name) for a in node.names if a.name.split(".")[0] == "qarl_bench")

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            base = node.module or ""
            if node.level:
                anchor = name if package else name.rpartition(".")[0]
                for _ in range(node.level - 1):
                    anchor = anchor.rpartition(".")[0]
                base = f"{anchor}.{base}" if base else anchor
            if base.split(".")[0] != "qarl_bench":
                return
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in known else owner(base))

    Visitor().visit(ast.parse(path.read_text(), str(path)))
    found.discard(None)
    found.discard(name)
    return {f for f in found if f is not None}


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, package, known) for name, (path, package) in known.items()}


def within(module: str, prefix: str) -> bool:
    """``module`` is ``prefix`` or lies below it (``qarl_bench`` alone is the facade module)."""
    return module == prefix or prefix != "qarl_bench" and module.startswith(prefix + ".")


def layer(module: str) -> int | None:
    owners = [prefix for prefix in LAYERS if within(module, prefix)]
    return LAYERS[max(owners, key=len)] if owners else None


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_graph_is_read():  # the test below would pass on an empty graph
    edges = graph()
    assert "qarl_bench.api" in edges["qarl_bench.sac.params"]
    assert "qarl_bench.envs.threats" in edges["qarl_bench.registry"]  # inside add_adversary_kind()
    assert "qarl_bench.builtins.qarl" not in edges["qarl_bench.builtins.qarl.agent"]  # TYPE_CHECKING
    assert "qarl_bench.builtins.qarl.agent" not in edges["qarl_bench.builtins.qarl"]  # a build reference
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert {"qarl_bench.run.driver", "qarl_bench.report"} <= edges[FACADE]  # its lazy imports count


def _facade_copy() -> dict[str, str]:
    """Name -> module of the facade's ``if TYPE_CHECKING:`` imports."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text())
    blocks = [node for node in tree.body if isinstance(node, ast.If) and _type_checking(node.test)]
    assert len(blocks) == 1
    return {alias.asname or alias.name: node.module for node in ast.walk(blocks[0])
            if isinstance(node, ast.ImportFrom) for alias in node.names}


def test_the_facade_lazy_map_equals_its_type_checking_copy():
    """Editors and type checkers read the copy, ``import qarl_bench`` the map: the same names from
    the same modules, and each name is where the map says."""
    import importlib

    import qarl_bench

    assert _facade_copy() == qarl_bench._LAZY
    assert sorted(qarl_bench.__all__) == sorted([*qarl_bench._LAZY, "__version__"])
    for name, module in qarl_bench._LAZY.items():
        assert getattr(importlib.import_module(module), name) is getattr(qarl_bench, name), name


def test_third_party_code_imports_only_what_docs_plugins_md_offers():
    """plugins/ and examples/ are written as a third party writes a plugin: from the facade, the kit
    and the test helpers, nothing of the host's."""
    outside = []
    for path in sorted([*(PACKAGE.parent / "plugins").rglob("*.py"),
                        *(PACKAGE.parent / "examples").rglob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            outside += [f"{path.relative_to(PACKAGE.parent)}:{node.lineno} imports {n}" for n in names
                        if n.split(".")[0] == "qarl_bench" and n not in THIRD_PARTY]
    assert outside == []


def test_no_import_cycle():
    assert cycles(graph()) == []


def test_every_module_has_a_layer():
    assert [m for m in graph() if layer(m) is None] == []


def test_no_import_from_a_lower_layer_to_a_higher_one():
    upward = []
    for source, targets in graph().items():
        for target in sorted(targets):
            if (source, target) in HOST_IMPLEMENTATIONS or (source, target) in USER_CONVENIENCES:
                continue
            if layer(target) > layer(source):
                upward.append(f"{source} (layer {layer(source)}) imports {target} (layer {layer(target)})")
    assert upward == []


def test_builtins_import_only_the_public_surface():
    outside = []
    for source, targets in graph().items():
        if not source.startswith("qarl_bench.builtins"):
            continue
        for target in sorted(targets):
            public = any(within(target, p) for p in PUBLIC)
            if not public and (source, target) not in HOST_IMPLEMENTATIONS:
                outside.append(f"{source} imports {target}")
    assert outside == []


def test_every_exception_is_still_needed():
    edges = graph()
    assert [pair for pair in HOST_IMPLEMENTATIONS if pair[1] not in edges.get(pair[0], set())] == []


LIGHT = """
import contextlib, io, json, sys
from qarl_bench.cli import main
codes = []
for argv in (["validate", "suites/navigation.yaml", "suites/ablations.yaml", "suites/gym-rarl.yaml"],
             ["plan", "suites/mujoco.yaml", "--profile", "quick"], ["plugins"]):
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        codes.append(main(argv))
heavy = sorted({m.split(".")[0] for m in sys.modules} & {"torch", "matplotlib"})
print(json.dumps({"codes": codes, "heavy": heavy}))
"""


def test_validate_plan_and_plugins_import_no_torch():
    """Registration and resolving read every plugin's params but never train: no torch (10 s of a
    cold start), no matplotlib (scipy comes with dm_control's suite, which validate loads models
    from). In a fresh interpreter, since the tests import them."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent), "MUJOCO_GL": "disable"}
    out = subprocess.run([sys.executable, "-c", LIGHT], cwd=PACKAGE.parent, env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == {"codes": [0, 0, 0], "heavy": []}
