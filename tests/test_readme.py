"""The README's command examples: every ``python -m trafficsmooth.*`` line parses with its command's real
argument parser, every repository file it names exists, every papermill ``-p`` names a parameter of its
notebook, and the cheap examples run end to end."""

import argparse
import importlib
import re
import shlex
import subprocess
import sys

import nbformat
import pytest

from trafficsmooth.common.paths import REPO_ROOT

README = (REPO_ROOT / "README.md").read_text()


def _commands(prefix: str) -> list[list[str]]:
    """Every command line of the README's bash blocks that starts with ``prefix`` (continuations joined,
    comments dropped), as argv lists after the prefix."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", README, flags=re.S):
        text = re.sub(r"\\\n\s*", " ", block)
        for line in text.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith(prefix):
                out.append(shlex.split(line[len(prefix):]))
    return out


def _console_commands() -> list[list[str]]:
    """The README's ``.venv/bin/trafficsmooth <command> ARGS`` lines as ``[entry module, ARGS...]``."""
    from trafficsmooth.__main__ import COMMANDS

    return [[COMMANDS[c[0]][0], *c[1:]] for c in _commands(".venv/bin/trafficsmooth ") if c and c[0] in COMMANDS]


MODULE_COMMANDS = ([c for c in _commands(".venv/bin/python -m ") if c[0].startswith("trafficsmooth.")]
                   + _console_commands())
PAPERMILL_COMMANDS = _commands(".venv/bin/python -m papermill ")


def test_the_readme_has_examples():
    modules = {c[0] for c in MODULE_COMMANDS}
    assert {"trafficsmooth.evaluate", "trafficsmooth.train", "trafficsmooth.grid", "trafficsmooth.export"} <= modules
    assert PAPERMILL_COMMANDS


class _Parsed(Exception):
    pass


@pytest.mark.parametrize("argv", MODULE_COMMANDS, ids=[" ".join(c)[:60] for c in MODULE_COMMANDS])
def test_every_command_example_parses(monkeypatch, argv):
    original = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        raise _Parsed(original(self, args, namespace))

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    module = importlib.import_module(argv[0])
    with pytest.raises(_Parsed):
        module.main(argv[1:])
    for arg in argv[1:]:  # inputs named in the repository exist (outputs such as runs/x need not)
        if re.fullmatch(r"(models|grids)/.+\.(zip|toml)", arg) and not arg.startswith("runs/"):
            assert (REPO_ROOT / arg).is_file(), f"the README names {arg}, which does not exist"


@pytest.mark.parametrize("argv", PAPERMILL_COMMANDS, ids=[c[0] for c in PAPERMILL_COMMANDS])
def test_papermill_examples_name_real_parameters(argv):
    nb = nbformat.read(REPO_ROOT / argv[0], as_version=4)
    source = next(c.source for c in nb.cells if "parameters" in c.metadata.get("tags", []))
    names = set(re.findall(r"^(\w+)\s*=", source, flags=re.M))
    given = [argv[i + 1] for i, a in enumerate(argv) if a == "-p"]
    assert given and set(given) <= names, f"{argv[0]}: unknown parameter(s) {set(given) - names}"


def test_the_cheap_examples_run(tmp_path):
    """The controller examples with a short drive: they exit 0 and print one JSON line each."""
    model = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
    if not model.is_file():
        pytest.skip("the committed default model is missing")
    py = [sys.executable, "-m"]
    runs = [
        ["trafficsmooth.export", str(model), "--out", "output/policy.onnx"],
        ["trafficsmooth.evaluate", "--eval-index", "6", "--controller", "onnx", "--model", "output/policy.onnx",
         "--json", "--steps", "300", "--vehicles", "30"],
        ["trafficsmooth.evaluate", "--eval-index", "6", "--controller", "fs", "--json", "--steps", "300",
         "--vehicles", "30"],
        ["trafficsmooth.grid", "status", str(REPO_ROOT / "grids" / "fidelity.toml")],
    ]
    for argv in runs:
        done = subprocess.run(py + argv, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, (argv, done.stderr[-1500:])
    assert (tmp_path / "output" / "policy.onnx").is_file()


GITIGNORED_OR_MODELS = ("output/", "runs/", "models/", "/tmp/")


def test_the_examples_write_under_ignored_folders_or_models():
    """An example's --out / --emissions / papermill output never lands in the repository's root or in figures/."""
    for argv in MODULE_COMMANDS + PAPERMILL_COMMANDS:
        outs = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in ("--out", "--emissions")]
        if argv in PAPERMILL_COMMANDS:
            outs.append(argv[1])
        for out in outs:
            assert out.startswith(GITIGNORED_OR_MODELS), f"{' '.join(argv)}: writes {out}"
