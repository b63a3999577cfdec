"""notebooks.mk's lists come from one declaration per output ($(call output,...)): check them against what is in
figures/ and notebooks/, through make itself."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "figures"

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")


def make_var(name: str) -> list[str]:
    out = subprocess.run(["make", "-s", "--no-print-directory", f"print-{name}"], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=120)
    return out.stdout.split()


def _covered(filename: str, stems: list[str]) -> bool:
    stem = filename.split(".", 1)[0]
    return any(stem == s or stem.startswith(f"{s}_") for s in stems)


def test_every_file_in_figures_is_declared_by_a_rule():
    """A committed output no rule declares would be neither remade by `make figures` nor removed by
    `make clean-figures`."""
    stems = make_var("GENERATED_STEMS") + make_var("KEPT_STEMS")
    files = [p.name for p in FIGURES.iterdir() if p.is_file() and not p.name.startswith(".")]
    assert files, "figures/ is empty"
    orphans = sorted(f for f in files if not _covered(f, stems))
    assert not orphans, f"files in figures/ that no $(call output,...) in notebooks.mk declares: {orphans}"


def test_every_declared_stem_and_target_exists():
    """A declaration without its files is stale (a renamed output, or a rule that no longer writes it)."""
    files = [p.name for p in FIGURES.iterdir() if p.is_file()]
    for stem in make_var("GENERATED_STEMS") + make_var("KEPT_STEMS"):
        assert any(f.split(".", 1)[0] == stem for f in files), f"declared stem {stem!r} has no file in figures/"
    for target in make_var("FIGURE_TARGETS"):
        assert (ROOT / target).is_file(), f"declared target {target} does not exist"


def test_every_notebook_has_its_own_rule():
    """Only a notebook a user adds falls to the generic rule (run with its defaults); the project's own are
    declared, and each declared notebook exists."""
    own = set(make_var("OWN_NOTEBOOKS"))
    notebooks = {p.stem for p in (ROOT / "notebooks").glob("*.ipynb")}
    assert notebooks - own == set(), "notebooks without a rule in notebooks.mk"
    assert own - notebooks == set(), "notebooks.mk declares notebooks that do not exist"
    assert make_var("OTHER_NOTEBOOKS") == []


def test_clean_figures_keeps_the_calibration_and_what_is_not_generated():
    """`make -n clean-figures` removes every file of each generated stem and no file of a kept stem (the globs
    are matched against the files in figures/, so a stem that is a prefix of a kept one would be caught)."""
    import fnmatch
    import shlex

    out = subprocess.run(["make", "-n", "-s", "--no-print-directory", "clean-figures"], cwd=ROOT,
                         capture_output=True, text=True, check=True, timeout=120).stdout
    globs = [g for line in out.splitlines() if line.startswith("rm -f") for g in shlex.split(line)[2:]]
    assert globs and not any(g.startswith(("data", "models")) for g in globs)
    files = [f"figures/{p.name}" for p in FIGURES.iterdir() if p.is_file()]
    removed = {f for f in files if any(fnmatch.fnmatch(f, g) for g in globs)}
    generated, kept = make_var("GENERATED_STEMS"), make_var("KEPT_STEMS")
    for f in files:
        name = f.split("/", 1)[1]
        if _covered(name, kept) and not _covered(name, generated):
            assert f not in removed, f"clean-figures would remove {f}, a file of a kept stem"
        elif _covered(name, generated):
            assert f in removed, f"clean-figures would leave {f} behind"


def _dry_run(target: str) -> list[str]:
    """The commands ``make -n <target>`` would run (nothing is run; a missing venv adds its own lines first)."""
    out = subprocess.run(["make", "-n", "-s", "--no-print-directory", target], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=120)
    return out.stdout.splitlines()


def _positions(lines: list[str], commands: list[str]) -> list[int]:
    found = []
    for command in commands:
        at = [i for i, line in enumerate(lines) if command in line]
        assert at, f"no {command!r} among the commands: {lines}"
        found.append(at[0])
    return found


LINTERS = ["-m ruff check lib tests scripts notebooks", "-m mypy", "/lint-imports"]


def test_lint_runs_ruff_then_mypy_then_the_layer_contracts():
    at = _positions(_dry_run("lint"), LINTERS)
    assert at == sorted(at), at


def test_make_test_lints_before_the_tests():
    """`make test` runs `make lint`'s checks, mypy included, and only then pytest."""
    at = _positions(_dry_run("test"), [*LINTERS, "-m pytest"])
    assert at == sorted(at), at
