"""The package's layers import one way, and no modules import each other.

Every ``import`` and ``from ... import`` of ``manyquad`` (module-level, function-level and type-checking ones alike)
in ``src/manyquad``, ``kernels/`` (installed as ``manyquad.kernels``) and ``assets_usd/`` (``manyquad.assets``) is
read with ``ast``. A module may import its own layer and the layers below it, in the order

    kernels < control < robots, sim < envs < policy < training, evaluation < cli

(``robots`` and ``sim`` share a layer; ``training`` and ``evaluation`` do not import each other), and every layer may
import the base modules (``manyquad.errors``, ``manyquad.files``, ``manyquad.plotting``, ``manyquad.assets``), which
import no layer.
The import graph must have no cycle.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {
    "manyquad": ROOT / "src" / "manyquad",
    "manyquad.kernels": ROOT / "kernels",
    "manyquad.assets": ROOT / "assets_usd",
}
"""Module prefix -> the folder installed under it (pyproject's package-dir)."""

LAYERS: dict[str, int] = {
    "kernels": 1,
    "control": 2,
    "robots": 3,
    "sim": 3,
    "envs": 4,
    "policy": 5,
    "training": 6,
    "evaluation": 6,
    "cli": 7,
}
"""Each subpackage's layer; a module may import layers at or below its own."""
BASE = {"manyquad", "manyquad.errors", "manyquad.files", "manyquad.plotting", "manyquad.assets"}
"""Modules every layer may import (layer 0); they import no layer."""
APART = {frozenset({"training", "evaluation"})}
"""Packages of one layer that may not import each other."""


def module_files() -> dict[str, Path]:
    """Module name -> its file, for every module of the package."""
    files = {}
    for prefix, folder in SOURCES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            files[".".join((prefix, *parts))] = path
    return files


def imports_of(name: str, path: Path, modules: Iterable[str]) -> set[str]:
    """The package modules ``name`` (its file ``path``) imports anywhere in its source, each resolved to the most
    specific module (``from manyquad.kernels import cpg`` imports ``manyquad.kernels.cpg``)."""
    known = set(modules)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # ``import manyquad.x.y`` of a name inside a module
                target = target.rpartition(".")[0]
            if target.startswith("manyquad") and target != name:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    files = module_files()
    return {name: imports_of(name, path, files) for name, path in files.items()}


def layer_of(module: str) -> tuple[int, str]:
    """(layer, subpackage) of a module; the base modules are layer 0."""
    if module in BASE or module.startswith("manyquad.assets."):
        return 0, ""
    package = module.split(".")[1]
    assert package in LAYERS, f"{module}: in no layer (add its package to LAYERS or its module to BASE)"
    return LAYERS[package], package


def layer_violations(graph: Mapping[str, Iterable[str]]) -> list[str]:
    """Each import of a higher layer, or of a package of the same layer it must stay apart from."""
    found = []
    for module, targets in sorted(graph.items()):
        layer, package = layer_of(module)
        for target in sorted(targets):
            target_layer, target_package = layer_of(target)
            if target_layer > layer:
                found.append(f"{module} (layer {package or 'base'}) imports {target} (layer {target_package})")
            elif frozenset({package, target_package}) in APART:
                found.append(f"{module} imports {target}: {package} and {target_package} stay apart")
    return found


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The import cycles: each strongly connected set of more than one module (Tarjan), and self-imports."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1 or node in graph.get(node, ()):
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_every_module_sits_in_a_layer_and_the_graph_is_read():
    graph = import_graph()
    assert {"manyquad.kernels.cpg", "manyquad.control.numpy_control", "manyquad.policy.deploy"} <= set(graph)
    for module in graph:
        layer_of(module)
    # Function-level and relative imports count: the CLI imports its work inside its handlers.
    assert "manyquad.evaluation.play" in graph["manyquad.cli.training"]
    assert "manyquad.kernels.constants" in graph["manyquad.kernels.cpg"]


def test_no_layer_imports_a_higher_one():
    violations = layer_violations(import_graph())
    assert not violations, "\n".join(violations)


def test_no_modules_import_each_other():
    found = cycles(import_graph())
    assert not found, "\n".join(" <-> ".join(cycle) for cycle in found)


def test_the_checks_catch_an_upward_import_and_a_cycle():
    """The checks themselves, on a made-up graph: a kernel importing the control layer, training importing
    evaluation, and two modules importing each other."""
    graph = {
        "manyquad.kernels.cpg": {"manyquad.control.constants"},
        "manyquad.control.constants": set(),
        "manyquad.training.train": {"manyquad.evaluation.play", "manyquad.policy.config"},
        "manyquad.evaluation.play": {"manyquad.policy.config"},
        "manyquad.policy.config": {"manyquad.policy.phases", "manyquad.errors"},
        "manyquad.policy.phases": {"manyquad.policy.config"},
    }
    assert layer_violations(graph) == [
        "manyquad.kernels.cpg (layer kernels) imports manyquad.control.constants (layer control)",
        "manyquad.training.train imports manyquad.evaluation.play: training and evaluation stay apart",
    ]
    assert cycles(graph) == [["manyquad.policy.config", "manyquad.policy.phases"]]
