"""Check or tidy the notebook pairs of notebooks/: X.py (jupytext percent format, the source) and X.ipynb.

    python scripts/notebook_pairs.py check [notebooks/*.ipynb]   # exit 1 if a pair differs or has outputs
    python scripts/notebook_pairs.py clear [notebooks/*.ipynb]   # clear outputs where there are any

``check`` compares each X.ipynb's cells (type, source, tags) with its X.py, and fails on outputs or execution
counts: ``make figures`` runs it first, so that a stale .ipynb is never executed in place of an edited .py.
``clear`` rewrites only the notebooks that have outputs (``make notebooks``), so that the others keep their
modification times and make does not redo their figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jupytext
import nbformat

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"


def cells(nb) -> list[tuple[str, str, list[str]]]:
    return [(c.cell_type, c.source, list(c.metadata.get("tags", []))) for c in nb.cells]


def has_outputs(nb) -> bool:
    return any(c.cell_type == "code" and (c.get("outputs") or c.get("execution_count") is not None)
               for c in nb.cells)


def problems(path: Path) -> list[str]:
    """What is wrong with the pair of ``path`` (an .ipynb): [] when nothing is."""
    nb = nbformat.read(path, as_version=4)
    script = path.with_suffix(".py")
    out = []
    if not script.is_file():
        out.append(f"{path.name} has no {script.name}")
    elif cells(nb) != cells(jupytext.read(script)):
        out.append(f"{path.name} and {script.name} differ")
    if has_outputs(nb):
        out.append(f"{path.name} has outputs")
    return out


def clear(path: Path) -> bool:
    """Remove the outputs and execution counts of ``path``; returns whether it had any (else it is untouched)."""
    nb = nbformat.read(path, as_version=4)
    if not has_outputs(nb):
        return False
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs, c.execution_count = [], None
    nbformat.write(nb, path)
    return True


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("check", "clear"):
        print(__doc__, file=sys.stderr)
        return 2
    paths = [Path(a) for a in argv[1:]] or sorted(NB_DIR.glob("*.ipynb"))
    if argv[0] == "clear":
        for p in paths:
            if clear(p):
                print(f"cleared the outputs of {p}")
        return 0
    found = [msg for p in paths for msg in problems(p)]
    for msg in found:
        print(f"notebooks/{msg}: run make notebooks", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
