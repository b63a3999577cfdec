#!/usr/bin/env bash
# Install trafficsmooth the ordinary way into a scratch venv and import every module: pip resolves the package's
# declared dependencies (pyproject.toml) itself, no --no-deps, constrained to environment.lock's versions, so a
# package the code imports but pyproject.toml does not declare fails here. Two steps:
#   1. the package alone ([project] dependencies): the commands and everything they import load,
#      `trafficsmooth --version` and each subcommand's --help work;
#   2. the package with every extra (.[all]): every module of the package imports.
# Needs the package index (and torch 2.13.0+cpu: PIP_FIND_LINKS or PIP_EXTRA_INDEX_URL, as for make venv) and a
# few minutes (torch, ray, jupyterlab); not part of make test. Usage: scripts/check_install.sh [VENV_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
SCRATCH=$(mktemp -d /tmp/ts-check-install.XXXXXX)
VENV=${1:-$SCRATCH/venv}
PY=$VENV/bin/python
# a copy of the package's files in the working tree (tracked and untracked, not ignored): setuptools builds in
# the source folder (build/), which must not appear in the checkout
SRC=$SCRATCH/src
mkdir -p "$SRC"
git ls-files -z --cached --others --exclude-standard -- pyproject.toml lib | while IFS= read -r -d '' f; do
    if [[ -e $f ]]; then cp --parents -- "$f" "$SRC/"; fi
done
"${PYTHON_BASE:-python3}" -m venv "$VENV"
cd /tmp  # import the installed copy, never the working tree's

echo "== 1. $REPO (copied to $SRC) with its [project] dependencies into $VENV"
"$PY" -m pip install --quiet -c "$REPO/environment.lock" "$SRC"
"$PY" - <<'PY'
import importlib
for name in ["trafficsmooth", "trafficsmooth.__main__", "trafficsmooth.evaluate", "trafficsmooth.train",
             "trafficsmooth.export", "trafficsmooth.grid", "trafficsmooth.sweep", "trafficsmooth.stress",
             "trafficsmooth.data.__main__"]:
    importlib.import_module(name)
print("the commands import with the base dependencies only")
PY
"$VENV/bin/trafficsmooth" --version
for cmd in evaluate train export grid sweep stress data; do
    "$VENV/bin/trafficsmooth" "$cmd" --help >/dev/null
done

echo "== 2. $REPO[all] into $VENV"
"$PY" -m pip install --quiet -c "$REPO/environment.lock" "$SRC[all]"
"$PY" -m pip check
"$PY" - <<'PY'
import importlib
import pkgutil

import trafficsmooth

names = ["trafficsmooth"] + [m.name for m in pkgutil.walk_packages(trafficsmooth.__path__, "trafficsmooth.")]
for name in names:
    importlib.import_module(name)
print(f"all {len(names)} modules import with every extra")
PY
echo "check_install: ok ($VENV; remove $SCRATCH when done)"
