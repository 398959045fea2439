"""Session CSVs: durable rows, no overwriting, resume after a torn write, failed writes."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import jsonschema
import pytest
from pydantic import ValidationError

from quadprobe.schemas import SCHEMA_DIR, render, stereo_trial_schema, trial_schema
from quadprobe.session.recording import (
    RecordingError,
    TrialWriter,
    format_row,
    read_on_disk,
    read_session,
    repair,
    session_csv_path,
    write_sidecar,
)
from quadprobe.session.records import (
    COLUMNS,
    MONOCULAR,
    STEREO,
    STEREO_COLUMNS,
    StereoTrialRecord,
    TrialRecord,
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
    # "P01\n": a pattern's `$` also matches before a final newline, and the file names had one
    for bad in ("../x", "a b", "", "é", "a_b", "-P01", "P01\n", "P01\r\n"):
        with pytest.raises(RecordingError, match="participant id"):
            session_csv_path(tmp_path, "demo", bad, 1)


def test_a_participant_id_with_a_newline_is_refused_before_anything_is_written(
    tmp_path: Path,
) -> None:
    from tests.cli_run import DEMO, run

    out = tmp_path / "data"
    code, _, err = run("simulate", str(DEMO), "--participant", "P01\n", "--out-dir", str(out),
                       "--no-draw")  # fmt: skip
    assert code == 2 and "participant id 'P01\\n' must be" in err, err
    assert not out.exists() or not any(out.iterdir())


def test_non_finite_values_are_refused() -> None:
    with pytest.raises(ValidationError, match="finite"):
        record(0, rt_s=float("inf"))


def test_sidecar_is_replaced_atomically(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    write_sidecar(path, {"status": "running", "trials": 0})
    write_sidecar(path, {"status": "finished", "trials": 3})
    assert json.loads(path.read_text()) == {"status": "finished", "trials": 3}
    assert not (tmp_path / "s.json.tmp").exists()


# -- the stereo layout ---------------------------------------------------------------------


def stereo_record(i: int, **kw) -> StereoTrialRecord:
    eyes = dict(
        left_x_px=950.25, left_y_px=540.5, right_x_px=971.75, right_y_px=540.5,
        disparity_x_px=21.5, disparity_y_px=0.0, disparity_x_arcmin=12.125,
        disparity_y_arcmin=-0.0625,
    )  # fmt: skip
    eyes.update(kw)
    return StereoTrialRecord(**{**record(i).model_dump(), **eyes})


def test_stereo_rows_round_trip_with_timestamp_last(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    with TrialWriter(path, layout=STEREO) as w:
        records = [stereo_record(i) for i in range(3)]
        for r in records:
            w.append(r)
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header) == STEREO.columns
    # the monocular columns in their order, the stereo ones inserted before timestamp_utc
    assert header[: len(COLUMNS) - 1] == list(COLUMNS[:-1]) and header[-1] == "timestamp_utc"
    assert tuple(header[len(COLUMNS) - 1 : -1]) == STEREO_COLUMNS
    on_disk = read_on_disk(path)
    assert on_disk.layout is STEREO and [r for _, r in on_disk.records] == records
    assert_valid_session(path, "stereo")
    assert (SCHEMA_DIR / "trial-stereo.schema.json").read_text() == render(stereo_trial_schema())


@pytest.mark.parametrize("layout", ["monocular", "stereo"])
def test_a_last_row_cut_at_any_byte_is_never_taken_for_a_complete_one(
    tmp_path: Path, layout: str
) -> None:
    """Every prefix of the last row (a write cut by a crash) is a torn tail, never a row."""
    make, lay = (record, MONOCULAR) if layout == "monocular" else (stereo_record, STEREO)
    path = tmp_path / "s.csv"
    with TrialWriter(path, layout=lay) as w:
        w.append(make(0))
    whole = path.read_bytes()
    last = format_row(make(1)).encode()
    for cut in range(1, len(last) - 1):  # up to the row less its newline
        path.write_bytes(whole + last[:cut])
        on_disk = read_on_disk(path)
        assert [r.trial_index for _, r in on_disk.records] == [0], cut
        assert on_disk.tail == last[:cut] and on_disk.keep_bytes == len(whole)
    path.write_bytes(whole + last[:-1])  # complete but for its newline: kept
    on_disk = read_on_disk(path)
    assert len(on_disk.records) == 2 and on_disk.newline_missing


def test_a_header_cut_short_holds_no_trials_in_either_layout(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    common = next(
        i for i, (a, b) in enumerate(zip(MONOCULAR.header, STEREO.header, strict=False)) if a != b
    )
    for cut in (1, common, common + 3):
        path.write_bytes(STEREO.header[:cut])
        on_disk = read_on_disk(path)
        assert not on_disk.has_trials and on_disk.keep_bytes == 0
        with TrialWriter(path, layout=STEREO) as w:  # a failed start's file is replaced
            w.append(stereo_record(0))
        assert read_on_disk(path).layout is STEREO


def test_layouts_are_never_mixed(tmp_path: Path) -> None:
    mono, stereo = tmp_path / "m.csv", tmp_path / "s.csv"
    with TrialWriter(mono) as w:
        w.append(record(0))
        with pytest.raises(RecordingError, match="a stereo trial record cannot go into"):
            w.append(stereo_record(1))
    with (
        TrialWriter(stereo, layout=STEREO) as w,
        pytest.raises(RecordingError, match="a monocular trial record cannot go into"),
    ):
        w.append(record(0))
    before = mono.read_bytes()
    with pytest.raises(RecordingError, match="is a monocular session file; this session writes"):
        TrialWriter(mono, on_disk=read_on_disk(mono), layout=STEREO)
    assert mono.read_bytes() == before
    with pytest.raises(
        RecordingError, match=r"line 3 is not a valid trial row \(44 cells, not 36\)"
    ):
        # a stereo row under a monocular header is damage, not a torn write
        mono.write_bytes(before + format_row(stereo_record(1)).encode() + before[-10:])
        read_on_disk(mono)


def test_a_frame_log_that_cannot_be_written_stops_with_the_disk_full_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import quadprobe.session.recording as recording

    path = tmp_path / "s_frames.tsv"
    log = recording.FrameLog(path, start=1)
    log.add(0, 0, None, "text", "left", 0.0)
    log.flush()
    before = path.read_bytes()
    assert before.splitlines()[1] == b"1\t0\t0\t\ttext\tleft\t0.0"

    def half_then_full(fd: int, data: bytes) -> None:
        os.write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(recording, "_write_all", half_then_full)
    log.add(1, 1, 0, "blank", "right", 0.0166)
    with pytest.raises(recording.DiskFullError, match=r"frame log.*completed trials are safe"):
        log.flush()
    log.close()
    assert path.read_bytes() == before  # the half-written lines are cut back
