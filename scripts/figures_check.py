"""Rerun every notebook in a scratch checkout of HEAD and say, per committed output, whether it comes out the same.

    python scripts/figures_check.py [--jobs 2] [--scratch DIR] [--keep]     # or: make figures-check
    python scripts/figures_check.py --compare-only DIR/tree                 # compare a finished scratch run again

The scratch checkout (a git worktree of HEAD, detached, under ``--scratch``, default a new temporary folder) runs
``make clean-figures`` and ``make -j JOBS figures`` with this checkout's virtual environment (its package imported
from the scratch tree: ``PYTHONPATH``) and the same ``I24_DATA``, exactly as a fresh clone would, with the committed
models. Then every output under ``figures/`` and the generated data files (:data:`GENERATED_SOURCES`) is compared
with its committed version: ``identical``, or what differs (columns, rows and the largest change of a table; the
entries of a record, leaving out its time, commit and host; the bytes of a figure). Exit status 1 if anything
differs or a notebook failed, 0 if every output is identical, 2 for bad arguments. It takes as long as ``make
figures`` (about 45 minutes on 2 cores), so it is not part of ``make test``: the row spot checks
(tests/spot_checks) are its cheap stand-in there.

It checks HEAD, the committed code: uncommitted changes are not in the scratch checkout (it says so).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trafficsmooth.common.output_diff import diff_file
from trafficsmooth.common.outputs import GENERATED_SOURCES

REPO = Path(__file__).resolve().parents[1]

OUTPUT_ROOTS = ("figures",)
"""Folders of generated outputs compared whole (``figures/variants``, never committed, is left out)."""


def git(*args: str, cwd: Path = REPO, binary: bool = False) -> str | bytes:
    done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, check=True)
    return done.stdout if binary else done.stdout.decode()


def committed_outputs(tree: Path) -> list[str]:
    """The committed output files of HEAD (relative paths)."""
    listed = str(git("ls-tree", "-r", "--name-only", "HEAD", "--", *OUTPUT_ROOTS, *GENERATED_SOURCES, cwd=tree))
    return [p for p in listed.splitlines() if "/variants/" not in f"/{p}"]


def made_outputs(tree: Path) -> list[str]:
    """The output files in the scratch tree now (relative paths)."""
    found = [str(p.relative_to(tree)) for root in OUTPUT_ROOTS for p in (tree / root).rglob("*") if p.is_file()]
    found += [p for p in GENERATED_SOURCES if (tree / p).is_file()]
    return [p for p in found if "/variants/" not in f"/{p}"]


def compare(tree: Path) -> int:
    """Print, per output, ``identical`` or what differs; return the number of outputs that differ."""
    names = sorted(set(committed_outputs(tree)) | set(made_outputs(tree)))
    differing = 0
    for name in names:
        try:
            old = git("show", f"HEAD:{name}", cwd=tree, binary=True)
        except subprocess.CalledProcessError:
            old = None
        path = tree / name
        new = path.read_bytes() if path.is_file() else None
        lines = diff_file(name, old if isinstance(old, bytes) else None, new)
        if lines:
            differing += 1
            print(f"{name}: differs")
            for line in lines:
                print(f"    {line}")
        else:
            print(f"{name}: identical")
    print(f"figures-check: {len(names) - differing} of {len(names)} outputs identical, {differing} differ "
          "(records compared without their time, commit and host)")
    return differing


def run_figures(tree: Path, scratch: Path, jobs: int) -> int:
    """``make clean-figures`` then ``make -j jobs figures`` in ``tree``; the exit status of make."""
    venv = REPO / ".venv"
    stamp = scratch / "venv.stamp"
    stamp.touch()  # newer than the checkout's lock file: make uses this venv as it is, installs nothing
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(tree / "lib"), os.environ.get("PYTHONPATH")]))}
    data = os.environ.get("I24_DATA") or str((REPO.parent / "shared" / "data" / "i24").resolve())
    common = [f"VENV={venv}", f"STAMP={stamp}", f"I24_DATA={data}"]
    log = scratch / "make.log"
    print(f"figures-check: make figures in {tree} (log {log})", flush=True)
    with log.open("w") as out:
        for target in (["clean-figures"], [f"-j{jobs}", "figures"]):
            t0 = time.time()
            done = subprocess.run(["make", "-C", str(tree), *common, *target], env=env, stdout=out,
                                  stderr=subprocess.STDOUT)
            print(f"figures-check: make {' '.join(target)}: exit {done.returncode} in {time.time() - t0:.0f} s",
                  flush=True)
            if done.returncode:
                return done.returncode
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=2, help="make's parallel jobs (default 2)")
    parser.add_argument("--scratch", type=Path, help="folder for the scratch checkout (default: a new temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch checkout afterwards")
    parser.add_argument("--compare-only", type=Path, metavar="TREE",
                        help="compare the outputs of an existing scratch checkout; make nothing")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    if args.compare_only is not None:
        if not (args.compare_only / ".git").exists():
            parser.error(f"--compare-only {args.compare_only}: not a checkout (no .git)")
        return 1 if compare(args.compare_only.resolve()) else 0
    if not (REPO / ".venv" / "bin" / "python").is_file():
        parser.error(f"{REPO / '.venv'} is missing: run `make venv` first")
    if str(git("status", "--porcelain", "--untracked-files=no")).strip():
        print("figures-check: the working tree has uncommitted changes; this checks HEAD, without them",
              flush=True)
    scratch = (args.scratch or Path(tempfile.mkdtemp(prefix="figures-check-"))).resolve()
    tree = scratch / "tree"
    if tree.exists():
        parser.error(f"--scratch {scratch}: {tree} exists already (remove it or choose another folder)")
    scratch.mkdir(parents=True, exist_ok=True)
    git("worktree", "add", "--detach", str(tree), "HEAD")
    try:
        status = run_figures(tree, scratch, args.jobs)
        differing = compare(tree)
        if status:
            print(f"figures-check: make figures failed (exit {status}); see {scratch / 'make.log'}")
        return 1 if status or differing else 0
    finally:
        if args.keep:
            print(f"figures-check: the scratch checkout stays in {tree} (git worktree remove --force {tree})")
        else:
            git("worktree", "remove", "--force", str(tree))


if __name__ == "__main__":
    sys.exit(main())
