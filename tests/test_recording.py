"""Session CSVs: durable rows, no overwriting, resume after a torn write, failed writes."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import jsonschema
import pytest
from pydantic import ValidationError

from quadprobe.schemas import SCHEMA_DIR, render, trial_schema
from quadprobe.session.recording import (
    COLUMNS,
    RecordingError,
    TrialRecord,
    TrialWriter,
    read_on_disk,
    read_session,
    repair,
    session_csv_path,
    write_sidecar,
)
from tests.session_schema import assert_valid_session

SHA = "ab" * 32


def record(i: int, **kw) -> TrialRecord:
    base = dict(
        participant="P01", session=1, experiment="demo", config_sha256=SHA, trial_index=i, block=1,
        practice=False, scene_id="egg", probe_id=f"p{i}", probe_x_px=960.5, probe_y_px=540.5,
        true_point_x_px=0.0, true_point_y_px=0.0, true_point_z_px=2400.0,
        true_normal_x=0.0, true_normal_y=0.5, true_normal_z=-0.8660254037844386, true_slant_deg=30.0,
        true_tilt_deg=90.0, true_slant_axis_deg=30.0, true_tilt_axis_deg=90.0, response_normal_x=0.0,
        response_normal_y=0.0, response_normal_z=-1.0, response_slant_deg=0.0, response_tilt_deg=None,
        response_slant_axis_deg=0.0, response_tilt_axis_deg=None, angular_error_deg=30.0,
        gauge_initial_slant_deg=20.0, gauge_initial_tilt_deg=45.0, rt_s=1.25, stimulus_onset_s=10.0 + i,
        response_s=11.5 + i, frames_dropped=0, timestamp_utc="2026-12-13T15:00:00.000+00:00",
    )  # fmt: skip
    base.update(kw)
    return TrialRecord(**base)


def test_rows_round_trip_in_column_order(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    w = TrialWriter(path)
    records = [record(i) for i in range(3)]
    for r in records:
        w.append(r)
    w.close()
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    assert read_session(path) == records
    # undefined tilts are empty cells, not 'nan'
    assert ",," in path.read_text().splitlines()[1]


def test_every_row_validates_against_the_trial_schema(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    w = TrialWriter(path)
    for i in range(3):
        w.append(record(i, practice=i == 0, block=0 if i == 0 else 1))
    w.close()
    schema = json.loads((SCHEMA_DIR / "trial.schema.json").read_text())
    for r in read_session(path):
        jsonschema.validate(r.model_dump(mode="json"), schema)


def test_trial_schema_file_is_current() -> None:
    assert (SCHEMA_DIR / "trial.schema.json").read_text() == render(trial_schema())
    # its properties list the columns in CSV order
    assert (
        tuple(json.loads((SCHEMA_DIR / "trial.schema.json").read_text())["properties"]) == COLUMNS
    )


def test_an_existing_session_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    with TrialWriter(path) as w:
        w.append(record(0))
    before = path.read_bytes()
    with pytest.raises(RecordingError, match=r"already exists.*--resume"):
        TrialWriter(path)
    assert path.read_bytes() == before


def test_resume_repairs_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    w = TrialWriter(path)
    w.append(record(0))
    w.append(record(1))
    w.close()
    torn = "P01,1,demo," + SHA + ",2,1,fal"
    with path.open("a") as f:  # a crash in the middle of writing trial 2
        f.write(torn)
    on_disk = read_on_disk(path)
    assert on_disk.tail == torn.encode() and on_disk.tail_line == 4
    fixed = repair(path, on_disk)
    assert fixed is not None and fixed.removed_bytes == len(torn) and fixed.line == 4
    assert fixed.saved_to is not None and fixed.saved_to.read_bytes() == torn.encode()
    w = TrialWriter(path, on_disk=read_on_disk(path))
    assert [r.trial_index for r in w.completed] == [0, 1]
    w.append(record(2))
    w.close()
    assert [r.trial_index for r in read_session(path)] == [0, 1, 2]
    assert_valid_session(path)


def test_a_failed_write_stops_with_a_clear_message_and_keeps_earlier_rows(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    calls = {"n": 0}

    def fsync(fd: int) -> None:
        calls["n"] += 1
        if calls["n"] > 3:  # header, trial 0, trial 1 succeed; then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")

    w = TrialWriter(path, fsync=fsync)
    w.append(record(0))
    w.append(record(1))
    with pytest.raises(
        RecordingError, match=r"No space left on device.*2 trial\(s\) before it are safe"
    ):
        w.append(record(2))
    w.close()
    assert [r.trial_index for r in read_session(path)][:2] == [0, 1]


def test_unwritable_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(RecordingError, match="cannot create"):
        TrialWriter(blocker / "s.csv")


def test_participant_ids_are_file_safe(tmp_path: Path) -> None:
    assert session_csv_path(tmp_path, "demo", "P01", 2).name == "sub-P01_ses-2_task-demo.csv"
    for bad in ("../x", "a b", "", "é", "a_b", "-P01"):
        with pytest.raises(RecordingError, match="participant id"):
            session_csv_path(tmp_path, "demo", bad, 1)


def test_non_finite_values_are_refused() -> None:
    with pytest.raises(ValidationError, match="finite"):
        record(0, rt_s=float("inf"))


def test_sidecar_is_replaced_atomically(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    write_sidecar(path, {"status": "running", "trials": 0})
    write_sidecar(path, {"status": "finished", "trials": 3})
    assert json.loads(path.read_text()) == {"status": "finished", "trials": 3}
    assert not (tmp_path / "s.json.tmp").exists()
