"""Every ``python -m trafficsmooth.*`` command: ``error: <message>`` on stderr and status 2 for bad input,
the traceback only with --debug."""

import subprocess
import sys

import pytest

from trafficsmooth.common import cli
from trafficsmooth.data import drives as data
from trafficsmooth.evaluation import command
from trafficsmooth.rl import train
from trafficsmooth.studies import grid

BAD_CALLS = [
    (command.main, ["--eval-index", "9", "--controller", "idm"], "evaluation drive index must be in 1..6"),
    (command.main, ["--drive", "/abs/path/that/does/not/exist/trajectory.csv"], "no such file or folder"),
    (command.main, ["--drive", "no-such-drive-name"], "no drive named 'no-such-drive-name'"),
    (command.main, ["--eval-index", "1", "--controller", "rl", "--model", "/no/model.zip"], "no trained model"),
    (train.main, ["--out", "/tmp/never-written", "--iterations", "0"], "(--iterations) must be an integer >= 1"),
    (grid.main, ["status", "/no/grid.toml"], "no grid file"),
    (data.main, ["--root", "/no/data/folder", "check"], "zenodo"),
]


@pytest.mark.parametrize(("main", "argv", "words"), BAD_CALLS, ids=[" ".join(a) for _, a, _ in BAD_CALLS])
def test_bad_input_is_one_error_line_and_status_2(capsys, main, argv, words):
    assert cli.run(main, argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err


def test_a_boolean_flag_takes_only_true_or_false(capsys):
    assert [cli.parse_bool(w) for w in ("true", "False", " yes", "0", "ON")] == [True, False, True, False, True]
    with pytest.raises(SystemExit) as e:
        train.main(["--out", "/tmp/never-written", "--speed-planner", "maybe"])
    assert e.value.code == 2
    assert "--speed-planner: expected true or false, got 'maybe'" in capsys.readouterr().err


def test_debug_shows_the_traceback():
    with pytest.raises(ValueError, match="evaluation drive index"):
        cli.run(command.main, ["--eval-index", "9", "--debug"])


def test_truncated_model_file(tmp_path, capsys):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"PK\x03\x04 truncated")
    assert cli.run(command.main, ["--eval-index", "1", "--controller", "rl", "--model", str(bad),
                                   "--steps", "20"]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_usage_error_from_the_shell():
    out = subprocess.run([sys.executable, "-m", "trafficsmooth.evaluate", "--vehicles", "many"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "invalid int value" in out.stderr and "Traceback" not in out.stderr


def test_evaluate_passes_its_data_root_to_the_policy(monkeypatch, capsys):
    """The planner of an RL controller reads INRIX from --data-root, not from the default folder."""
    from trafficsmooth.data.drives import data_root

    seen = {}

    def fake_make_controller(name, model=None, **kwargs):
        seen.update(kwargs)
        raise ValueError("stop here")

    from trafficsmooth.evaluation import jobs

    monkeypatch.setattr(jobs, "make_controller", fake_make_controller)  # the engine builds the command's controller
    root = str(data_root())
    assert cli.run(command.main, ["--eval-index", "1", "--controller", "rl", "--model", "m.zip",
                                   "--data-root", root]) == 2
    assert seen == {"data_root": root}


@pytest.mark.parametrize("module", ["evaluate", "train", "grid", "data", "stress", "export", "sweep"])
def test_every_command_has_help(module, capsys):
    import importlib

    entry = f"trafficsmooth.{module}" + (".__main__" if module == "data" else "")  # data is a package
    main = importlib.import_module(entry).main
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: python -m trafficsmooth.{module} [")


@pytest.mark.parametrize("fails", [False, True])
def test_the_invoked_name_holds_only_while_run_runs(fails, capsys):
    seen = []

    def main(argv):
        seen.append(cli.prog_name("trafficsmooth.x"))
        if fails:
            raise ValueError("bad input")
        return 0

    assert cli.prog_name("trafficsmooth.x") == "python -m trafficsmooth.x"
    assert cli.run(main, [], invoked_as="trafficsmooth x") == (2 if fails else 0)
    assert seen == ["trafficsmooth x"]
    assert cli.prog_name("trafficsmooth.x") == "python -m trafficsmooth.x"
    assert cli.run(main, []) == (2 if fails else 0)
    assert seen == ["trafficsmooth x", "python -m trafficsmooth.x"]
