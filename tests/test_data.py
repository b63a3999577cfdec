import re

import numpy as np
import pytest

from trafficsmooth.data.drives import (
    DataNotFoundError,
    DriveFormatError,
    data_root,
    list_drives,
    load_drive,
    load_splits,
    verify_checksums,
)

HEADER = "Time,Velocity,Acceleration"


def rows(n, t0=1000.0, kmh=36.0):
    return [f"{t0 + 0.1 * k:.1f},{kmh},0.0" for k in range(n)]


def test_good_file_units_and_positions(write_csv):
    d = load_drive(write_csv(HEADER, rows(11)))
    assert d.t[0] == 0.0 and d.t[-1] == pytest.approx(1.0)
    assert np.allclose(d.v, 10.0)  # 36 km/h
    assert d.x[0] == 0.0 and d.x[-1] == pytest.approx(10.0)  # 1 s at 10 m/s
    assert np.allclose(d.accel, 0.0)
    assert not d.v.flags.writeable


def test_missing_column(write_csv):
    path = write_csv("Time,Acceleration", ["1000.0,0.0"])
    with pytest.raises(DriveFormatError, match=r"missing required column\(s\) \['Velocity'\]") as e:
        load_drive(path)
    assert str(path) in str(e.value)


def test_text_in_number_column(write_csv):
    body = rows(5)
    body[3] = "1000.3,fast,0.0"
    with pytest.raises(DriveFormatError, match=r"column 'Velocity', row 3 \(line 5\): expected a number, got 'fast'"):
        load_drive(write_csv(HEADER, body))


def test_time_going_backwards(write_csv):
    body = rows(5)
    body[2] = "999.0,36,0.0"
    with pytest.raises(DriveFormatError, match=r"column 'Time', row 2 \(line 4\): time must increase"):
        load_drive(write_csv(HEADER, body))


def test_empty_file(write_csv, tmp_path):
    path = tmp_path / "trajectory.csv"
    path.write_text("")
    with pytest.raises(DriveFormatError, match="the file is empty"):
        load_drive(path)


def test_header_only(write_csv):
    with pytest.raises(DriveFormatError, match="no data rows"):
        load_drive(write_csv(HEADER, []))


def test_short_time_gap_is_interpolated_and_reported(write_csv):
    body = rows(10)
    del body[4:7]  # a 0.4 s hole
    d = load_drive(write_csv(HEADER, body))
    assert d.n_steps == 10
    assert any("3 missing 0.1 s step" in r for r in d.repairs)


def test_long_time_gap_is_an_error(write_csv):
    body = rows(5) + rows(5, t0=1010.0)
    with pytest.raises(DriveFormatError, match=r"row 5 \(line 7\): a hole of 9.6 s"):
        load_drive(write_csv(HEADER, body))


def test_missing_speeds_short_run_filled_long_run_error(write_csv):
    body = rows(30)
    body[5] = "1000.5,,0.0"
    d = load_drive(write_csv(HEADER, body))
    assert np.allclose(d.v, 10.0) and d.repairs
    for k in range(5, 20):
        body[k] = f"{1000 + 0.1 * k:.1f},,0.0"
    with pytest.raises(DriveFormatError, match="column 'Velocity' is empty from row 5"):
        load_drive(write_csv(HEADER, body, name="b.csv"))


def test_speed_out_of_range(write_csv):
    body = rows(5)
    body[2] = "1000.2,200,0.0"
    expected = r"row 2 \(line 4\) \(t = 0.2 s\): speed 55.56 m/s is outside \[0, 45.0\]"
    with pytest.raises(DriveFormatError, match=expected):
        load_drive(write_csv(HEADER, body))


def test_missing_data_folder_says_where_to_download(tmp_path):
    with pytest.raises(DataNotFoundError, match=re.escape("doi.org/10.5281/zenodo.6456348")):
        data_root(tmp_path / "nowhere")


def test_unknown_drive_name():
    with pytest.raises(DataNotFoundError, match="no drive named 'no-such-drive'"):
        load_drive("no-such-drive")


def test_real_drives_and_split():
    names = list_drives("west")
    assert len(names) == 55
    splits = load_splits()
    assert len(splits["train"]) == 4 and len(splits["eval"]) == 6
    assert not set(splits["train"]) & set(splits["eval"])
    assert set(splits["train"] + splits["eval"]) <= set(names)
    d = load_drive(splits["train"][0])
    assert d.n_steps == 6825 and d.repairs == ()
    assert 0 <= d.v.min() and d.v.max() <= 45


@pytest.mark.slow
def test_checksums_of_the_shared_data():
    assert verify_checksums() == []


def test_one_row_is_too_short_to_simulate(write_csv):
    with pytest.raises(DriveFormatError, match=r"1 data row.*at least 2 rows"):
        load_drive(write_csv("Time,Velocity", ["1000.0,36"]))


@pytest.mark.parametrize("relative", [False, True])
def test_missing_file_by_path_is_named(tmp_path, monkeypatch, relative):
    monkeypatch.chdir(tmp_path)
    path = "no/such/trajectory.csv" if relative else str(tmp_path / "no" / "such" / "trajectory.csv")
    with pytest.raises(DataNotFoundError, match=r"no such file or folder: .*no/such/trajectory\.csv"):
        load_drive(path)
