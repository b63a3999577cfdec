"""What make figures-check says of an output that differs from its committed version (common/output_diff)."""

from __future__ import annotations

import json

from trafficsmooth.common.output_diff import diff_file


def test_identical_files_of_any_kind_are_the_same():
    for name, data in (("t.csv", b"a,b\n1,2\n"), ("r.json", b"{}"), ("f.png", b"\x89PNG")):
        assert diff_file(name, data, data) == []


def test_a_table_names_the_added_column_and_the_largest_change():
    old = b"drive,x,y\nd1,1.5,a\nd2,-0.5244,b\n"
    new = b"drive,x,y,z\nd1,1.5,a,0\nd2,-0.5184,b,0\n"
    lines = diff_file("t.csv", old, new)
    assert lines[0] == "columns added: ['z']"
    assert lines[1].startswith("column x: 1 of 2 rows differ (first row 1: '-0.5244' -> '-0.5184'")
    assert lines[1].endswith("largest change 0.006)")
    assert diff_file("t.csv", old, old + b"d3,2,c\n") == ["rows: 2 -> 3"]


def test_a_record_leaves_out_its_time_commit_and_host_and_names_what_else_moved():
    old = {"created_utc": "2026-12-18", "git_commit": "abc", "platform": {"cpu": "x"}, "values": [1.0, 2.0]}
    new = {"created_utc": "2026-12-24", "git_commit": "def", "platform": {"cpu": "y"}, "values": [1.0, 2.5]}
    same_but_volatile = {**old, "created_utc": "2027-01-01", "git_commit": "fff"}
    assert diff_file("r.json", json.dumps(old).encode(), json.dumps(same_but_volatile).encode()) == []
    assert diff_file("r.json", json.dumps(old).encode(), json.dumps(new).encode()) == [
        "/values[1]: 2.0 -> 2.5 (by 0.5)"]
    nan = b'{"v": NaN}'
    assert diff_file("r.json", nan, nan + b" ") == []  # NaN equals NaN here, other bytes alone are no change


def test_missing_new_and_binary_files():
    assert diff_file("f.png", None, b"x") == ["new file (not committed)"]
    assert diff_file("f.png", b"x", None) == ["missing (committed, not made)"]
    assert diff_file("f.png", b"xy", b"xz") == ["bytes differ (2 -> 2 bytes)"]
    assert diff_file("t.md", b"| a |\n| 1 |\n", b"| a |\n| 2 |\n") == [
        "1 of 2 lines differ (first, line 2: '| 1 |' -> '| 2 |')"]


def _figures_check():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "figures_check.py"
    spec = importlib.util.spec_from_file_location("figures_check", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_figures_check_compares_a_checkout_with_its_head(tmp_path, capsys):
    """A scratch checkout where one table moved, one figure is the same and one committed output was not made."""
    import subprocess

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "t.csv").write_text("a\n1\n")
    (tmp_path / "figures" / "f.png").write_bytes(b"png")
    (tmp_path / "figures" / "gone.md").write_text("x\n")
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "outputs")
    (tmp_path / "figures" / "t.csv").write_text("a\n2\n")
    (tmp_path / "figures" / "gone.md").unlink()
    check = _figures_check()
    assert check.main(["--compare-only", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "figures/f.png: identical" in out
    assert "figures/t.csv: differs\n    column a: 1 of 1 rows differ" in out
    assert "figures/gone.md: differs\n    missing (committed, not made)" in out
    assert out.rstrip().endswith("figures-check: 1 of 3 outputs identical, 2 differ (records compared without "
                                 "their time, commit and host)")
    git("checkout", "-q", ".")
    assert check.main(["--compare-only", str(tmp_path)]) == 0


def test_figures_check_refuses_bad_arguments(tmp_path, capsys):
    import pytest

    check = _figures_check()
    for args in (["--jobs", "0"], ["--compare-only", str(tmp_path)]):
        with pytest.raises(SystemExit) as stop:
            check.main(args)
        assert stop.value.code == 2
    assert "not a checkout" in capsys.readouterr().err
