"""One dependency list: pyproject.toml declares every third-party package lib/ imports (the always-imported
modules' top-level imports in ``[project] dependencies``, the rest in an extra), and environment.lock pins
every declared package. Read from the source (ast), so nothing here depends on what this venv has installed.

The install itself, pip resolving the declared dependencies into a fresh venv, is ``scripts/check_install.sh``
(minutes: torch, ray and jupyterlab are installed), not a test."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lib" / "trafficsmooth"
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]

DISTRIBUTIONS = {
    "yaml": "pyyaml",
    "sklearn": "scikit-learn",
    "PIL": "pillow",
    "stable_baselines3": "stable-baselines3",
    "sumo": "eclipse-sumo",
}
"""Import name -> distribution where they differ (names compared after PEP 503 normalisation)."""

FALLBACKS = {"tabulate": "common/outputs.py: pandas' to_markdown when present, its own markdown table otherwise"}
"""Optional imports with a fallback in the code, deliberately neither declared nor locked."""

COMMAND_MODULES = ["trafficsmooth.evaluate", "trafficsmooth.train", "trafficsmooth.export", "trafficsmooth.grid",
                   "trafficsmooth.sweep", "trafficsmooth.stress", "trafficsmooth.data.__main__",
                   "trafficsmooth.__main__", "trafficsmooth"]
"""What ``import trafficsmooth`` and the commands import: their closure is the always-imported part."""


def normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _guarded(tree: ast.Module) -> set[int]:
    """ids of the import nodes inside ``try: ... except ImportError``."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any("ImportError" in ast.unparse(h.type or ast.Name("BaseException"))
                                             for h in node.handlers):
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt) if isinstance(n, ast.Import | ast.ImportFrom)}
    return out


def imports(name: str, top_level_only: bool) -> list[tuple[str, bool]]:
    """(absolute module imported, guarded by except ImportError) for each import of module ``name``; only those run
    at import time (module level, not in a function or under TYPE_CHECKING) when ``top_level_only``."""
    tree = ast.parse(MODULES[name].read_text())
    guarded = _guarded(tree)
    package = name if MODULES[name].name == "__init__.py" else name.rpartition(".")[0]
    nodes: list[ast.AST] = []
    if top_level_only:
        todo = list(tree.body)
        while todo:
            node = todo.pop()
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef) or _is_type_checking(node):
                continue
            nodes.append(node)
            todo += [c for c in ast.iter_child_nodes(node) if isinstance(c, ast.stmt | ast.excepthandler)]
    else:
        nodes = list(ast.walk(tree))
    out = []
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(a.name, id(node) in guarded) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module
            out.append((target, id(node) in guarded))
            out += [(f"{target}.{a.name}", id(node) in guarded) for a in node.names
                    if f"{target}.{a.name}" in MODULES]  # from . import submodule
    return out


def third_party(module: str) -> str | None:
    top = module.split(".")[0]
    return None if top in sys.stdlib_module_names or top in ("trafficsmooth", "__future__") else top


def declared() -> dict[str, set[str]]:
    """Normalised distribution names: ``base`` and each extra (self-references to trafficsmooth[...] expanded)."""
    groups = {"base": [Requirement(r) for r in PROJECT["dependencies"]]}
    groups |= {extra: [Requirement(r) for r in reqs] for extra, reqs in PROJECT["optional-dependencies"].items()}

    def names(group: str) -> set[str]:
        out = set()
        for r in groups[group]:
            out |= set().union(*(names(e) for e in r.extras)) if r.name == "trafficsmooth" else {normalise(r.name)}
        return out

    return {g: names(g) for g in groups}


def lock() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "environment.lock").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"environment.lock: {line!r} is not name==version"
            pins[normalise(name.split("[")[0])] = version
    return pins


def always_imported() -> set[str]:
    """The trafficsmooth modules the commands and ``import trafficsmooth`` import (with their packages)."""
    seen, todo = set(), list(COMMAND_MODULES)
    while todo:
        name = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            parent = ".".join(parts[:i])
            if parent in MODULES and parent not in seen:
                seen.add(parent)
                todo += [m for m, _ in imports(parent, top_level_only=True) if m.split(".")[0] == "trafficsmooth"]
    return seen


def test_the_closure_is_the_command_part_of_the_package():
    modules = always_imported()
    assert {"trafficsmooth.sim.simulator", "trafficsmooth.rl.env", "trafficsmooth.evaluation.evaluate",
            "trafficsmooth.data.drives", "trafficsmooth.studies.sweep"} <= modules
    assert "trafficsmooth.viz.plots" not in modules and "trafficsmooth.notebook.preamble" not in modules


def test_the_always_imported_modules_need_only_the_base_dependencies():
    base = declared()["base"]
    missing = {f"{name}: {module}" for name in always_imported() for module, guarded in
               imports(name, top_level_only=True)
               if (top := third_party(module)) and not guarded and normalise(DISTRIBUTIONS.get(top, top)) not in base}
    assert not missing, f"imported when the package is, but not in [project] dependencies: {sorted(missing)}"


def test_every_third_party_import_is_declared():
    everything = set().union(*declared().values())
    missing, fallbacks = set(), set()
    for name in MODULES:
        for module, guarded in imports(name, top_level_only=False):
            top = third_party(module)
            if top in FALLBACKS:
                assert guarded, f"{name} imports {top} without a fallback: declare it"
                fallbacks.add(top)
            elif top and normalise(DISTRIBUTIONS.get(top, top)) not in everything:
                missing.add(f"{name}: {top}")
    assert not missing, f"imported by lib/ but in neither [project] dependencies nor an extra: {sorted(missing)}"
    assert fallbacks == set(FALLBACKS), "a fallback is no longer imported: drop it from FALLBACKS"


@pytest.mark.parametrize("top", ["numba", "onnx", "onnxruntime", "ray", "scipy", "matplotlib"])
def test_the_optional_parts_are_extras(top):
    groups = declared()
    assert normalise(DISTRIBUTIONS.get(top, top)) in set().union(*(v for k, v in groups.items() if k != "base"))


def test_every_declared_dependency_is_pinned_in_the_lock():
    pins = lock()
    requirements = [Requirement(r) for r in PROJECT["dependencies"]]
    requirements += [Requirement(r) for reqs in PROJECT["optional-dependencies"].values() for r in reqs]
    for r in requirements:
        if r.name == "trafficsmooth":
            assert set(r.extras) <= set(PROJECT["optional-dependencies"]), r
            continue
        version = pins.get(normalise(r.name))
        assert version, f"{r.name} is declared in pyproject.toml but not pinned in environment.lock"
        assert r.specifier.contains(version, prereleases=True), f"{r}: environment.lock pins {version}"


def test_all_is_every_extra_and_requirements_in_installs_it():
    extras = set(PROJECT["optional-dependencies"]) - {"all"}
    [everything] = PROJECT["optional-dependencies"]["all"]
    assert set(Requirement(everything).extras) == extras
    lines = [ln.strip() for ln in (ROOT / "requirements.in").read_text().splitlines()
             if ln.strip() and not ln.startswith("#")]
    assert ".[all]" in lines
    torch = [ln for ln in lines if ln.startswith("torch==")]
    assert torch == [f"torch=={lock()['torch']}"]


def test_nothing_declared_is_unused():
    """A declared package that no module of lib/ imports is a leftover (as seaborn was), unless it is a tool or a
    notebook's."""
    tools = {"papermill", "jupytext", "jupyterlab", "ipykernel", "pytest", "hypothesis", "ruff", "import-linter",
             "mypy", "pandas-stubs", "types-tqdm", "types-pyyaml",  # make typecheck: mypy and the stubs it reads
             "pyarrow",  # pyarrow: pandas' parquet engine (evaluate --emissions x.parquet)
             "sumolib", "traci"}  # the sumo extra's SUMO tools: traci is libsumo's own dependency, sumolib reads
    # SUMO's files; trafficsmooth.sumo drives SUMO through libsumo only
    used = {normalise(DISTRIBUTIONS.get(top, top)) for name in MODULES
            for module, _ in imports(name, top_level_only=False) if (top := third_party(module))}
    unused = set().union(*declared().values()) - used - tools
    assert not unused, f"declared in pyproject.toml but imported nowhere in lib/: {sorted(unused)}"


def test_the_settings_checkpoints_sidecars_and_policy_do_not_import_the_training_loop():
    """Issue 37: TrainSettings lives in rl/settings.py, so no cycle checkpoints/sidecars/policy <-> train, and the CPU
    description in common/cpu.py, so none outputs <-> portable (type-checking imports left out)."""
    import grimp

    graph = grimp.build_graph("trafficsmooth", exclude_type_checking_imports=True)
    for low in ("rl.settings", "rl.checkpoints", "rl.sidecars", "rl.policy"):
        assert not graph.chain_exists(importer=f"trafficsmooth.{low}", imported="trafficsmooth.rl.train"), low
    assert not graph.chain_exists(importer="trafficsmooth.common.portable", imported="trafficsmooth.common.outputs")


def test_no_module_of_the_package_is_over_500_lines():
    """Small modules with one job (issue 37): a module past 500 lines is split."""
    root = Path(__file__).resolve().parents[1] / "lib" / "trafficsmooth"
    long = {str(p.relative_to(root)): n for p in root.rglob("*.py") if (n := len(p.read_text().splitlines())) > 500}
    assert not long, f"modules over 500 lines: {long}"
