"""The one command ``trafficsmooth <command> ...`` (lib/trafficsmooth/__main__.py, the console script of
pyproject.toml): the same ``main(argv)`` as ``python -m trafficsmooth.<command>``, under the same conventions."""

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import trafficsmooth
from trafficsmooth import __main__ as command

ROOT = Path(__file__).resolve().parents[1]
ENTRY_MODULES = ["evaluate", "train", "export", "grid", "sweep", "stress", "data", "sumo"]


def test_every_entry_module_is_a_subcommand():
    assert list(command.COMMANDS) == ENTRY_MODULES
    for name, (module, _) in command.COMMANDS.items():
        entry = f"trafficsmooth.{name}" + (".__main__" if name in ("data", "sumo") else "")
        assert module == entry


def test_the_console_script_is_the_dispatcher():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["scripts"] == {"trafficsmooth": "trafficsmooth.__main__:main"}
    assert project["version"] == trafficsmooth.__version__


def test_version(capsys):
    assert command.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"trafficsmooth {trafficsmooth.__version__}"


def test_help_lists_every_subcommand_with_one_line(capsys):
    assert command.main(["--help"]) == 0
    out = capsys.readouterr().out
    listed = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ") and not
              line.lstrip().startswith("-")}
    assert list(listed) == ENTRY_MODULES
    controllers = ", ".join(command.controller_names())
    for name, (_, text) in command.COMMANDS.items():
        assert text.format(controllers=controllers) in listed[name]
    assert "acc" in command.controller_names() and f"({controllers})" in listed["evaluate"]  # from the registry


def test_no_command_shows_the_help_and_status_2(capsys):
    assert command.main([]) == 2
    assert "evaluate" in capsys.readouterr().err


@pytest.mark.parametrize("word", ["evalute", "--verbose"])
def test_an_unknown_command_is_one_error_line(capsys, word):
    assert command.main([word]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: unknown ") and repr(word) in err[0], err


BAD_CALLS = [
    (["evaluate", "--eval-index", "9", "--controller", "idm"], "evaluation drive index must be in 1..6"),
    (["train", "--out", "/tmp/never-written", "--iterations", "0"], "(--iterations) must be an integer >= 1"),
    (["grid", "status", "/no/grid.toml"], "no grid file"),
    (["data", "--root", "/no/data/folder", "check"], "zenodo"),
]


@pytest.mark.parametrize(("argv", "words"), BAD_CALLS, ids=[" ".join(a) for a, _ in BAD_CALLS])
def test_bad_input_through_the_dispatcher_is_one_error_line_and_status_2(capsys, argv, words):
    assert command.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err


def test_debug_reaches_the_subcommand():
    with pytest.raises(ValueError, match="evaluation drive index"):
        command.main(["evaluate", "--eval-index", "9", "--debug"])


def _usage(capsys, argv: list[str], **kwargs) -> str:
    """The usage line ``command.main(argv, **kwargs)`` prints for a ``--help`` in argv (it exits 0)."""
    with pytest.raises(SystemExit) as done:
        command.main(argv, **kwargs)
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: "), out
    return out.splitlines()[0]


@pytest.mark.parametrize("name", ENTRY_MODULES)
def test_every_subcommand_has_help(name, capsys):
    assert name in _usage(capsys, [name, "--help"])


@pytest.mark.parametrize("name", ENTRY_MODULES)
def test_a_subcommands_usage_names_it_as_it_was_invoked(name, capsys):
    """``trafficsmooth train --help`` says ``usage: trafficsmooth train``, ``python -m trafficsmooth train --help``
    says ``usage: python -m trafficsmooth train``, and afterwards the entry module says its own name again."""
    assert _usage(capsys, [name, "--help"]).startswith(f"usage: trafficsmooth {name} [")
    assert _usage(capsys, [name, "--help"], prog="python -m trafficsmooth").startswith(
        f"usage: python -m trafficsmooth {name} [")
    entry = importlib.import_module(command.COMMANDS[name][0])
    with pytest.raises(SystemExit):
        entry.main(["--help"])
    module = command.COMMANDS[name][0].removesuffix(".__main__")  # a package's command names the package
    assert capsys.readouterr().out.startswith(f"usage: python -m {module} [")


def test_a_data_subcommands_usage_names_the_whole_invocation(capsys):
    assert _usage(capsys, ["data", "check", "--help"]).startswith("usage: trafficsmooth data check [")


SCRIPT = Path(sys.executable).with_name("trafficsmooth")
"""The console script, beside the venv's python."""
INVOCATIONS = {"trafficsmooth stress": [str(SCRIPT), "stress"],
               "python -m trafficsmooth stress": [sys.executable, "-m", "trafficsmooth", "stress"],
               "python -m trafficsmooth.stress": [sys.executable, "-m", "trafficsmooth.stress"]}


@pytest.mark.parametrize("typed", list(INVOCATIONS))
def test_the_usage_line_from_the_shell(typed):
    """The three ways to run a command, as separate processes: each usage line is the command line typed."""
    if typed.startswith("trafficsmooth") and not SCRIPT.is_file():
        pytest.skip(f"no console script at {SCRIPT} (pip install -e . installs it)")
    out = subprocess.run([*INVOCATIONS[typed], "--help"], capture_output=True, text=True, timeout=120)
    expected = f"usage: {typed} ["
    assert out.returncode == 0 and out.stdout.startswith(expected), out


@pytest.mark.parametrize("name", ENTRY_MODULES)
def test_a_subcommand_calls_the_entry_modules_main(monkeypatch, name):
    """The dispatcher runs the very function ``python -m trafficsmooth.<name>`` runs, with the rest of argv."""
    seen = []
    entry = importlib.import_module(command.COMMANDS[name][0])
    monkeypatch.setattr(entry, "main", lambda argv: seen.append(argv) or 0)
    assert command.main([name, "--x", "y"]) == 0
    assert seen == [["--x", "y"]]


def test_python_dash_m_trafficsmooth():
    out = subprocess.run([sys.executable, "-m", "trafficsmooth", "--version"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"trafficsmooth {trafficsmooth.__version__}", out


def test_the_readmes_trafficsmooth_examples_parse(monkeypatch):
    """Each ``.venv/bin/trafficsmooth ...`` line of the README parses with its subcommand's real parser."""
    import argparse
    import re
    import shlex

    readme = re.sub(r"\\\n\s*", " ", (ROOT / "README.md").read_text())  # continuation lines joined
    lines = [shlex.split(m, comments=True) for m in re.findall(r"\.venv/bin/trafficsmooth ([^`\n]+)", readme)]
    assert {argv[0] for argv in lines} >= {"evaluate", "train"}
    original = argparse.ArgumentParser.parse_args

    class Parsed(Exception):
        pass

    def parse_then_stop(self, args=None, namespace=None):
        raise Parsed(original(self, args, namespace))

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    for argv in lines:
        with pytest.raises(Parsed):
            command.main(argv)
