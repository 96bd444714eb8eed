"""The package's shape: an acyclic import graph, and layers that only import downwards.

docs/architecture.md draws the same layers; this test is what keeps the drawing true.
Imports inside functions count (they are the lazy ones), so a cycle cannot hide
behind a deferred import.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cdr_design"

#: Lowest first.  A module may import its own layer's other modules and any lower layer.
LAYERS = [
    {"cdr_design.errors"},
    {"cdr_design.rules", "cdr_design.files", "cdr_design.threads", "cdr_design.versions", "cdr_design.vocabulary"},
    {"cdr_design.spec"},
    {"cdr_design.synthesis"},
    {"cdr_design.gains"},
    {"cdr_design.certify"},
    {"cdr_design.proof"},
    {"cdr_design.simulation"},
    {"cdr_design.interop", "cdr_design.report"},
    {"cdr_design.pipeline"},
    {"cdr_design.api"},
    {"cdr_design.sweep"},
    {"cdr_design.cli"},
]


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, name: str) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("cdr_design"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("cdr_design"):
                found.add(mod)
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        targets = set()
        for imp in _imports(path, name):
            # "from cdr_design.spec import X" names the package; keep the deepest module
            while imp not in modules and "." in imp:
                imp = imp.rsplit(".", 1)[0]
            if imp in modules and imp != name:
                targets.add(imp)
        graph[name] = targets
    return graph


def _layer(module: str) -> int:
    for k, layer in enumerate(LAYERS):
        if any(module == top or module.startswith(top + ".") for top in layer):
            return k
    if module == "cdr_design":
        return len(LAYERS)
    raise AssertionError(f"{module} is in no layer of docs/architecture.md")


def test_every_module_has_a_layer():
    for module in _graph():
        _layer(module)


def test_import_graph_is_acyclic():
    graph = _graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = path[path.index(nxt):] + [nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


def test_layers_only_import_downwards():
    bad = []
    for module, targets in _graph().items():
        for target in targets:
            if module == "cdr_design" or target.startswith(module + "."):
                continue  # a package's __init__ re-exporting its own modules
            if _layer(target) > _layer(module):
                bad.append(f"{module} imports {target}")
    assert not bad, "; ".join(sorted(bad))


def test_the_judge_does_not_import_the_solver():
    """certify/ must be able to judge a solver: no cvxpy import anywhere in it."""
    for path in (PACKAGE / "certify").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split(".")[0] == "cvxpy" for n in names), path


ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"


def _section(text: str, title: str) -> str:
    return text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_architecture_md_lists_every_module_and_no_other():
    import re

    listed = set(re.findall(r"`(cdr_design/[\w/]+\.py)`", _section(ARCHITECTURE.read_text(), "Modules")))
    files = {str(p.relative_to(PACKAGE.parent)) for p in PACKAGE.rglob("*.py") if p.name != "__init__.py"}
    assert not files - listed, f"modules missing from docs/architecture.md: {sorted(files - listed)}"
    assert not listed - files, f"docs/architecture.md lists modules that do not exist: {sorted(listed - files)}"


def test_architecture_md_draws_these_layers_with_whole_numbers():
    import re

    rows = re.findall(r"^\| (\S+) \| (.+?) \| .+ \|$", _section(ARCHITECTURE.read_text(), "Layers"), flags=re.M)
    rows = [(k, cell) for k, cell in rows if k != "layer" and not k.startswith("-")]
    assert [k for k, _ in rows] == [str(n) for n in range(len(LAYERS))]
    for (k, cell), layer in zip(rows, LAYERS):
        names = {"cdr_design." + name.rstrip("/").removesuffix(".py").replace("/", ".")
                 for name in re.findall(r"`([\w/.]+)`", cell)}
        assert names == layer, f"layer {k}: docs/architecture.md has {sorted(names)}, the test {sorted(layer)}"


def test_no_module_is_over_500_lines():
    long = {str(p.relative_to(PACKAGE.parent)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 500}
    assert not long, f"split these by idea: {long}"
