"""Print, for make, the library files each notebook depends on: ``LIB_<notebook> := <files>``.

A notebook depends on the trafficsmooth modules it imports and, transitively, on what those import
(imports inside functions included: they run when the function does), plus the package's JSON data files.
notebooks.mk includes the output (``output/notebook_deps.mk``, regenerated when a notebook or a library
file changes), so that a figure is redone when the code it runs changes and not when any file of the
package does.

    .venv/bin/python scripts/notebook_deps.py notebooks/*.py > output/notebook_deps.mk
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "trafficsmooth"
LIB = REPO / "lib" / PACKAGE


def module_file(module: str) -> Path | None:
    """The file of ``trafficsmooth.<module>`` ("" is the package), or None if it is not a module."""
    base = LIB.joinpath(*module.split(".")) if module else LIB
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def imported_modules(path: Path, package: str) -> set[str]:
    """trafficsmooth modules (dotted, relative to the package) that the file ``path`` imports; ``package``
    is the dotted package the file belongs to ("" for the top level or a notebook)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".") if package else []
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            elif node.module == PACKAGE or (node.module or "").startswith(PACKAGE + "."):
                base = node.module[len(PACKAGE):].lstrip(".")
            else:
                continue
            found.add(base)
            found |= {f"{base}.{a.name}" if base else a.name for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name[len(PACKAGE) + 1:] for a in node.names if a.name.startswith(PACKAGE + ".")}
    return {m for m in found if module_file(m) is not None}


def library_files(notebook: Path) -> list[Path]:
    """Every library file the notebook's code can run, sorted."""
    seen: dict[str, Path] = {}
    todo = [(notebook, "")]
    while todo:
        path, package = todo.pop()
        for module in imported_modules(path, package):
            if module in seen:
                continue
            f = seen[module] = module_file(module)
            todo.append((f, module if f.name == "__init__.py" else module.rpartition(".")[0]))
            parent = module.rpartition(".")[0]
            while parent and parent not in seen:  # importing a.b runs a/__init__.py first
                seen[parent] = module_file(parent)
                todo.append((seen[parent], parent))
                parent = parent.rpartition(".")[0]
    files = set(seen.values()) | {LIB / "__init__.py"} | set(LIB.rglob("*.json"))
    return sorted(files)


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    for arg in argv:
        nb = Path(arg)
        if not nb.is_file():
            print(f"{arg}: no such notebook script", file=sys.stderr)
            return 1
        files = " ".join(p.relative_to(REPO).as_posix() for p in library_files(nb))
        print(f"LIB_{nb.stem} := {files}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
