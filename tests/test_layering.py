"""The layering rules of docs/architecture.md, checked on the source (every import, function-level too)."""

from __future__ import annotations

import ast
import functools
import graphlib
from pathlib import Path

import pytest

from tests.helpers import REPO

LIBRARY = REPO / "capreq"

# Which parts of capreq each part may import (a part is a top-level module or subpackage of capreq).
# Arrows point down only; the ground modules may import each other (acyclically).
GROUND = {"errors", "status", "config", "io", "environment", "model", "space", "artifacts"}
ALLOWED: dict[str, set[str]] = {
    **{name: GROUND for name in GROUND},
    "trials": GROUND,
    "sim": GROUND | {"trials"},
    "learn": GROUND,
    "allocate": GROUND,
    "pipeline": GROUND,
    "export": GROUND | {"allocate"},
    "viz": GROUND | {"trials", "learn", "allocate"},
    "experiment": GROUND | {"trials", "sim", "learn", "allocate", "pipeline", "viz"},
    "bench": GROUND | {"trials", "sim", "learn", "allocate", "pipeline", "experiment"},
    "commands": GROUND
    | {"trials", "sim", "learn", "allocate", "experiment", "pipeline", "viz", "bench", "export"},
    "cli": GROUND | {"commands"},
}
# Only these parts draw; the solvers and learners never import a plotting or logging stack.
DRAWING = ("rerun", "matplotlib")
MAY_DRAW = {"viz"}


def module_name(path: Path, root: Path = REPO) -> str:
    """capreq/learn/_stage.py -> capreq.learn._stage; a package's __init__ is the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def library_modules(root: Path = REPO) -> dict[str, Path]:
    """Every module of the capreq package under `root`, by name."""
    return {module_name(p, root): p for p in sorted((root / "capreq").rglob("*.py"))}


def imports_of(path: Path, known: set[str], root: Path = REPO) -> set[str]:
    """Every module a file imports anywhere in it (function bodies and TYPE_CHECKING blocks too)."""
    found: set[str] = set()
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against the importing package
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in known)
    return found


def part_of(module: str) -> str:
    """The part a capreq module belongs to: capreq.learn.negatives._fit -> learn."""
    return module.split(".")[1] if module.count(".") else ""


def graph(root: Path = REPO) -> dict[str, set[str]]:
    """Module -> the capreq modules its import runs (packages whose __init__ runs included)."""
    modules = library_modules(root)
    known = set(modules)
    edges: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets = set()
        for imported in imports_of(path, known, root):
            if not (imported == "capreq" or imported.startswith("capreq.")):
                continue
            parts = imported.split(".")
            # importing capreq.a.b runs capreq.a's __init__ first, unless the importer is inside it
            for depth in range(2, len(parts) + 1):
                prefix = ".".join(parts[:depth])
                if prefix in known and not (name == prefix or name.startswith(prefix + ".")):
                    targets.add(prefix)
        edges[name] = targets
    return edges


@functools.cache
def repo_imports() -> dict[str, set[str]]:
    """Every module of this repository's capreq and what it imports (read once per session)."""
    modules = library_modules()
    return {name: imports_of(path, set(modules)) for name, path in modules.items()}


@functools.cache
def repo_graph() -> dict[str, set[str]]:
    """The import graph of this repository's capreq (read once per session)."""
    return graph()


def cycle(edges: dict[str, set[str]]) -> list[str]:
    """One import cycle of the graph, or []."""
    try:
        graphlib.TopologicalSorter(edges).prepare()
    except graphlib.CycleError as exc:
        return list(exc.args[1])
    return []


def test_there_is_no_import_cycle_in_capreq() -> None:
    assert cycle(repo_graph()) == []


@pytest.mark.parametrize("forbidden", ["prefect", "tasks", "flows", "dask", "distributed"])
def test_the_library_never_imports_orchestration(forbidden: str) -> None:
    offenders = [
        name
        for name, imported in repo_imports().items()
        if any(m == forbidden or m.startswith(forbidden + ".") for m in imported)
    ]
    assert offenders == [], f"{forbidden} imported by {offenders}"


def test_every_part_imports_only_the_parts_below_it() -> None:
    parts_seen = {part_of(name) for name in library_modules()} - {""}
    assert parts_seen <= set(ALLOWED), f"parts without a rule: {sorted(parts_seen - set(ALLOWED))}"
    violations = []
    for name, targets in repo_graph().items():
        part = part_of(name)
        if not part:
            continue  # the lazy capreq/__init__ names the public API of every part
        for target in targets:
            other = part_of(target)
            if other and other != part and other not in ALLOWED[part]:
                violations.append(f"{name} imports {target}")
    assert violations == []


def test_the_simulator_knows_nothing_of_learning_or_planning() -> None:
    offenders = sorted(
        f"{name} -> {target}"
        for name, targets in repo_graph().items()
        if part_of(name) == "sim"
        for target in targets
        if part_of(target) in ("learn", "allocate")
    )
    assert offenders == []


def test_only_the_viewing_package_draws() -> None:
    offenders = sorted(
        name
        for name, imports in repo_imports().items()
        if part_of(name) not in MAY_DRAW
        for imported in imports
        if imported.split(".")[0] in DRAWING
    )
    assert offenders == []


# Packages whose modules are public on purpose: one module per benchmark, each its own API.
PUBLIC_MODULES = {"bench"}


def test_private_modules_start_with_an_underscore_and_packages_name_their_api() -> None:
    for package in sorted(p.parent for p in LIBRARY.rglob("__init__.py") if p.parent != LIBRARY):
        init = ast.parse((package / "__init__.py").read_text())
        exported = [
            n for n in init.body if isinstance(n, ast.Assign) and ast.unparse(n.targets[0]) == "__all__"
        ]
        assert exported, f"{package.relative_to(REPO)}/__init__.py has no __all__"
        if package.name not in PUBLIC_MODULES:
            public = sorted(p.name for p in package.glob("*.py") if not p.name.startswith("_"))
            assert public == [], f"{package.relative_to(REPO)}: modules behind the API must be private"
    top_level = [p.stem for p in LIBRARY.glob("*.py") if p.stem != "__init__"]
    prefixes = [stem.split("_")[0] for stem in top_level]
    families = sorted({prefix for prefix in prefixes if prefixes.count(prefix) > 1})
    assert families == [], f"prefix families at capreq/'s top level (make them a subpackage): {families}"
    assert len(top_level) <= 15


def test_the_checks_see_a_cycle_closed_by_a_function_level_import(tmp_path: Path) -> None:
    package = tmp_path / "capreq"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from capreq.sub import g\n")
    (package / "sub" / "__init__.py").write_text("from capreq.sub._b import g\n")
    (package / "sub" / "_b.py").write_text("def g():\n    from capreq.a import f\n")
    edges = graph(tmp_path)
    assert edges["capreq.a"] == {"capreq.sub"} and edges["capreq.sub._b"] == {"capreq.a"}
    assert set(cycle(edges)) == {"capreq.a", "capreq.sub", "capreq.sub._b"}
    (package / "sub" / "_b.py").write_text("def g():\n    pass\n")
    assert cycle(graph(tmp_path)) == []


# The parts that read or write an experiment folder's files by the names of capreq.artifacts
# (capreq.commands joins them once the command layer is rewritten).
NAMED_BY_ARTIFACTS = ("viz", "experiment", "bench", "export", "commands", "sim", "trials", "pipeline")


def test_experiment_files_are_named_by_the_artifact_table() -> None:
    """No string literal in those parts spells a file name of capreq.artifacts (docstrings aside)."""
    from capreq import artifacts

    names = {rel.rstrip("/") for rel in artifacts.ARTIFACTS.values()}
    names |= {v for k, v in vars(artifacts).items() if k.isupper() and isinstance(v, str)}
    names |= set(artifacts.RECORDING_FILES.values()) | set(artifacts.EVALUATION_FILES.values())
    names = {n for n in names if "." in n}  # "traces", "runs", "report": also column names and keys
    found = []
    for name, path in library_modules().items():
        if part_of(name) not in NAMED_BY_ARTIFACTS:
            continue
        tree = ast.parse(path.read_text())
        docstrings = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and node.body
            and isinstance(node.body[0], ast.Expr)
            and isinstance(node.body[0].value, ast.Constant)
        }
        found += [
            f"{name}:{node.lineno}: {node.value!r}"
            for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and node.value in names and id(node) not in docstrings
        ]
    assert found == [], "spell these with capreq.artifacts:\n" + "\n".join(found)
