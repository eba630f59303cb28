"""The layout docs/architecture.md promises, checked on the source: the package root holds
packages and the CLI entry point only; the module import graph, lazy imports included, has no
circle; stages do not import the stages after them; the pipeline never imports the simulator."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "r2rdreamer"


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("r2rdreamer", *path.relative_to(PACKAGE).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere in its body (lazy imports included)."""

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + [base]).strip(".")
                targets = [f"{base}.{a.name}" for a in node.names] + [base]
            else:
                continue
            deps |= {m for t in targets if t.startswith("r2rdreamer") and (m := resolve(t)) and m != name}
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if state.get(w) == 1:
                return stack[stack.index(w):] + [w]
            if w not in state and (found := visit(w)):
                return found
        stack.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_the_package_root_holds_only_packages_and_the_entry_point():
    loose = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert loose == ["__init__.py", "cli.py"], loose


def test_the_import_graph_has_no_circle():
    graph = _imports(_modules())
    assert len(graph) > 100  # the whole package was read
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def _package_deps(graph: dict[str, set[str]], package: str) -> set[str]:
    return {d.split(".")[1] for m, deps in graph.items() if m.startswith(f"r2rdreamer.{package}") for d in deps
            if d.count(".") >= 1}


def test_stages_import_only_earlier_stages():
    graph = _imports(_modules())
    assert "projection" not in _package_deps(graph, "editing")
    assert not {"editing", "projection", "completion", "augment"} & _package_deps(graph, "scene")
    assert not {"completion", "augment"} & _package_deps(graph, "projection")
    assert "augment" not in _package_deps(graph, "completion")


def test_the_pipeline_never_imports_the_simulator_or_the_policies():
    graph = _imports(_modules())
    for package in ("core", "geometry", "io", "perception", "scene", "robot", "editing", "projection", "completion",
                    "augment", "utils"):
        assert not {"sim", "policy", "commands"} & _package_deps(graph, package), package


def _layout_sections() -> dict[str, str]:
    """docs/architecture.md's layout block split by top-level package: name -> its lines."""
    text = (PACKAGE.parents[1] / "docs" / "architecture.md").read_text()
    sections: dict[str, list[str]] = {}
    current = ""
    for line in text.split("src/r2rdreamer/", 1)[1].split("```", 1)[0].splitlines():
        match = re.match(r"^  (\w+)/", line)
        current = match.group(1) if match else current
        sections.setdefault(current, []).append(line)
    return {name: "\n".join(lines) for name, lines in sections.items()}


def test_every_module_is_named_in_the_layout():
    """docs/architecture.md names each module in its package's entry (sub-command modules and task
    modules are covered by their folder's line)."""
    sections = _layout_sections()
    unnamed = [str(rel) for rel in (p.relative_to(PACKAGE) for p in sorted(PACKAGE.rglob("*.py")))
               if len(rel.parts) > 1 and rel.name != "__init__.py" and rel.parent.name not in ("commands", "tasks")
               and rel.name not in sections.get(rel.parts[0], "")]
    assert not unnamed, f"docs/architecture.md's layout does not name {unnamed} in their package's entry"
