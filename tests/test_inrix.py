"""Reading and validating INRIX folders (trafficsmooth.data.inrix)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trafficsmooth.data.drives import DataNotFoundError, load_splits
from trafficsmooth.data.inrix import (
    InrixFormatError,
    InrixNotFoundError,
    SegmentSpeeds,
    has_inrix,
    load_inrix,
)

NAME = "tiny_drive"
HEADER = "time, 0, 1, 2\n"
SPEEDS = "-100,30,20,10\n-40,31,21,11\n20,32,22,12\n"


def write_folder(root: Path, segments=(0.0, 1000.0, 2500.0), speed=HEADER + SPEEDS, confidence=True,
                 cvalue=True) -> Path:
    folder = root / "inrix" / NAME
    folder.mkdir(parents=True, exist_ok=True)
    if segments is not None:
        (folder / "segments.json").write_text(segments if isinstance(segments, str) else json.dumps(list(segments)))
    if speed is not None:
        (folder / "speed.csv").write_text(speed)
    if confidence:
        (folder / "confidence.csv").write_text(HEADER + "-100,30,30,30\n-40,30,20,30\n20,30,30,10\n")
    if cvalue:
        (folder / "cvalue.csv").write_text(HEADER + "-100,100,90,80\n-40,100,90,80\n20,100,100,100\n")
    return folder


def test_load_valid_folder(tmp_path):
    folder = write_folder(tmp_path)
    seg = load_inrix(NAME, root=tmp_path)
    np.testing.assert_array_equal(seg.segment_starts, [0, 1000, 2500])
    np.testing.assert_array_equal(seg.update_times, [-100, -40, 20])
    assert seg.speeds.shape == (3, 3)
    assert seg.speeds[1, 2] == 11
    assert seg.confidence[2, 2] == 10 and seg.cvalue[0, 1] == 90
    # The last segment's end is unknown: last start + median length (median of 1000, 1500 = 1250).
    np.testing.assert_allclose(seg.segment_ends, [1000, 2500, 3750])
    np.testing.assert_allclose(seg.segment_centres, [500, 1750, 3125])
    assert set(seg.sha256) == {f"inrix/{NAME}/{f}" for f in ("segments.json", "speed.csv", "confidence.csv",
                                                             "cvalue.csv")}
    assert all(len(v) == 64 for v in seg.sha256.values())
    with pytest.raises(ValueError):
        seg.speeds[0, 0] = 1.0
    # Also by folder path, and companions are optional.
    (folder / "cvalue.csv").unlink()
    seg2 = load_inrix(folder)
    assert seg2.cvalue is None and seg2.confidence is not None
    assert has_inrix(NAME, root=tmp_path) and has_inrix(folder)
    assert not has_inrix("other", root=tmp_path)


def test_speed_at_is_piecewise_constant_latest_update(tmp_path):
    write_folder(tmp_path)
    seg = load_inrix(NAME, root=tmp_path)
    # Before the first update: fill; at an update time exactly: that update.
    assert np.isnan(seg.speed_at(-100.001, 10.0))
    assert seg.speed_at(-100.0, 10.0) == 30
    assert seg.speed_at(-40.0 - 1e-6, 999.0) == 30
    assert seg.speed_at(-40.0, 1000.0) == 21
    assert seg.speed_at(1e6, 3700.0) == 12
    assert np.isnan(seg.speed_at(0.0, 3750.0)) and np.isnan(seg.speed_at(0.0, -0.1))
    out = seg.speed_at(np.array([[-50.0], [30.0]]), np.array([0.0, 1500.0, 3000.0]))
    np.testing.assert_array_equal(out, [[30, 20, 10], [32, 22, 12]])


def test_missing_folder_and_files(tmp_path):
    with pytest.raises(InrixNotFoundError, match="no INRIX folder") as err:
        load_inrix("nothing_here", root=tmp_path)
    assert isinstance(err.value, DataNotFoundError)
    write_folder(tmp_path, speed=None)
    with pytest.raises(InrixFormatError, match=r"speed\.csv: missing file"):
        load_inrix(NAME, root=tmp_path)
    assert not has_inrix(NAME, root=tmp_path)
    write_folder(tmp_path, segments=None)
    (tmp_path / "inrix" / NAME / "segments.json").unlink()
    write_folder(tmp_path, segments=None)
    with pytest.raises(InrixFormatError, match=r"segments\.json: missing file"):
        load_inrix(NAME, root=tmp_path)


def test_text_in_a_number_cell(tmp_path):
    write_folder(tmp_path, speed=HEADER + "-100,30,20,10\n-40,31,fast,11\n")
    with pytest.raises(InrixFormatError) as err:
        load_inrix(NAME, root=tmp_path)
    msg = str(err.value)
    assert "speed.csv" in msg and "column '1'" in msg and "row 1 (line 3)" in msg and "'fast'" in msg
    assert "expected a finite number" in msg


def test_empty_cell(tmp_path):
    write_folder(tmp_path, speed=HEADER + "-100,30,20,10\n-40,31,,11\n")
    with pytest.raises(InrixFormatError, match=r"column '1', row 1 \(line 3\).*empty cell"):
        load_inrix(NAME, root=tmp_path)


def test_times_going_backwards(tmp_path):
    write_folder(tmp_path, speed=HEADER + "-100,30,20,10\n-40,31,21,11\n-50,32,22,12\n")
    with pytest.raises(InrixFormatError) as err:
        load_inrix(NAME, root=tmp_path)
    msg = str(err.value)
    assert "speed.csv" in msg and "'time'" in msg and "row 2 (line 4)" in msg
    assert "increase strictly" in msg and "from -40 to -50 s" in msg


def test_wrong_column_count(tmp_path):
    write_folder(tmp_path, speed="time, 0, 1\n-100,30,20\n")
    with pytest.raises(InrixFormatError) as err:
        load_inrix(NAME, root=tmp_path)
    msg = str(err.value)
    assert "speed.csv" in msg and "2 segment column(s)" in msg and "segments.json lists 3 segment(s)" in msg


def test_ragged_rows(tmp_path):
    write_folder(tmp_path, speed=HEADER + "-100,30,20,10\n-40,31,21,11,9\n")
    with pytest.raises(InrixFormatError, match=r"speed\.csv: cannot be parsed as CSV .*line 3, saw 5.*expected 4"):
        load_inrix(NAME, root=tmp_path)
    write_folder(tmp_path, speed=HEADER + "-100,30,20,10\n-40,31,21\n")
    with pytest.raises(InrixFormatError, match=r"column '2', row 1 \(line 3\).*empty cell \(or a short row\)"):
        load_inrix(NAME, root=tmp_path)


def test_misnamed_columns(tmp_path):
    write_folder(tmp_path, speed="time, 0, 2, 1\n-100,30,20,10\n")
    with pytest.raises(InrixFormatError, match=r"segment column 1 is named '2'; expected .* 0\.\.2 in order"):
        load_inrix(NAME, root=tmp_path)


def test_segment_starts_not_increasing(tmp_path):
    write_folder(tmp_path, segments=(0.0, 1000.0, 900.0))
    with pytest.raises(InrixFormatError) as err:
        load_inrix(NAME, root=tmp_path)
    msg = str(err.value)
    assert "segments.json" in msg and "entry 2" in msg and "increase strictly" in msg
    write_folder(tmp_path, segments='[0, "a", 3]')
    with pytest.raises(InrixFormatError, match=r"entry 1: expected a finite number .* got 'a'"):
        load_inrix(NAME, root=tmp_path)
    write_folder(tmp_path, segments="{not json")
    with pytest.raises(InrixFormatError, match="not valid JSON"):
        load_inrix(NAME, root=tmp_path)


def test_speed_out_of_range(tmp_path):
    write_folder(tmp_path, speed=HEADER + "-100,30,20,10\n-40,31,21,50\n")
    with pytest.raises(InrixFormatError) as err:
        load_inrix(NAME, root=tmp_path)
    msg = str(err.value)
    assert "column '2'" in msg and "row 1 (line 3)" in msg and "speed (m/s) 50 is outside [0, 45]" in msg


def test_companion_file_disagrees(tmp_path):
    folder = write_folder(tmp_path)
    (folder / "confidence.csv").write_text(HEADER + "-100,30,30,30\n-41,30,20,30\n20,30,30,10\n")
    with pytest.raises(InrixFormatError, match=r"confidence\.csv: its 'time' column"):
        load_inrix(NAME, root=tmp_path)
    (folder / "confidence.csv").unlink()
    (folder / "cvalue.csv").write_text(HEADER + "-100,100,90,80\n-40,100,190,80\n20,100,100,100\n")
    with pytest.raises(InrixFormatError, match=r"cvalue\.csv: column '1', row 1 \(line 3\).*c-value 190"):
        load_inrix(NAME, root=tmp_path)


def test_segment_speeds_checks_shapes():
    with pytest.raises(ValueError, match="speeds must have shape"):
        SegmentSpeeds([0.0, 1.0], [0.0], [[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="strictly increasing"):
        SegmentSpeeds([0.0, 1.0], [1.0, 0.0], np.ones((2, 2)))
    with pytest.raises(ValueError, match="road_end"):
        SegmentSpeeds([0.0, 1.0], [0.0], [[1.0, 2.0]], road_end=0.5)


def test_real_inrix_of_the_evaluation_drives():
    pytest.importorskip("pandas")
    try:
        names = load_splits()["eval"]
        present = [n for n in names if has_inrix(n)]
    except DataNotFoundError:
        pytest.skip("I-24 data not available")
    assert present == names  # every evaluation drive has real INRIX
    seg = load_inrix(names[3])
    assert seg.n_segments == 21 and seg.n_updates >= 10
    assert np.all(np.diff(seg.update_times) > 59) and seg.update_times[0] < 0
    assert 0 < seg.speeds.min() and seg.speeds.max() < 35
