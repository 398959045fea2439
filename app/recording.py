"""Crash-safe session data: one CSV row per completed trial, and a JSON sidecar per session.

Each row is written, flushed and fsynced before the next trial starts, so a crash, a power cut
or a kill loses at most the trial in progress. An existing session file is never overwritten;
resuming repairs a torn last line and reports which trials are already on disk. The columns are
the fields of `TrialRecord`, in order; `data_schema/trial.schema.json` is generated from it.
Angles are degrees; a tilt is empty (null) where the slant is 0 and no tilt exists.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

#: Participant ids become part of file names: letters, digits, '-' and '_' only.
PARTICIPANT_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"


class RecordingError(RuntimeError):
    """Session data cannot be written or resumed; the message says what is safe on disk."""


class TrialRecord(BaseModel):
    """One completed trial: a row of the session CSV (fields in column order)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    participant: str = Field(pattern=PARTICIPANT_PATTERN)
    session: int = Field(ge=1)
    experiment: str
    config_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    trial_index: int = Field(ge=0, description="position in the session, from 0")
    block: int = Field(ge=0, description="0: practice; main blocks from 1")
    practice: bool
    scene_id: str
    probe_id: str
    probe_x_px: float = Field(description="image x of the probe; the screen's left edge is 0")
    probe_y_px: float = Field(description="image y of the probe; the screen's top edge is 0")
    true_point_x_px: float = Field(description="the probed surface point, eye frame (px)")
    true_point_y_px: float
    true_point_z_px: float = Field(description="depth along the line of sight (px)")
    true_normal_x: float
    true_normal_y: float
    true_normal_z: float
    true_slant_deg: float
    true_tilt_deg: float | None
    true_slant_axis_deg: float
    true_tilt_axis_deg: float | None
    response_normal_x: float
    response_normal_y: float
    response_normal_z: float
    response_slant_deg: float
    response_tilt_deg: float | None
    response_slant_axis_deg: float
    response_tilt_axis_deg: float | None
    angular_error_deg: float = Field(ge=0, le=180)
    gauge_initial_slant_deg: float = Field(description="view convention")
    gauge_initial_tilt_deg: float | None = Field(description="view convention")
    rt_s: float = Field(ge=0, description="from the gauge's appearance to the confirming key")
    stimulus_onset_s: float = Field(description="session clock, at the first frame of the stimulus")
    response_s: float = Field(description="session clock, at the confirming key")
    frames_dropped: int = Field(ge=0, description="frames later than 1.5 refresh intervals")
    timestamp_utc: str = Field(description="ISO 8601, when the row was written")


COLUMNS: tuple[str, ...] = tuple(TrialRecord.model_fields)


@dataclass(frozen=True, slots=True)
class CompletedTrial:
    """What a writer remembers of a trial on disk (the row itself stays on disk only)."""

    trial_index: int
    practice: bool
    angular_error_deg: float

    @classmethod
    def of(cls, record: TrialRecord) -> CompletedTrial:
        return cls(record.trial_index, record.practice, record.angular_error_deg)


def session_csv_path(out_dir: Path, experiment: str, participant: str, session: int) -> Path:
    """Return `<out_dir>/<experiment>_<participant>_ses-<session>.csv`."""
    if not re.match(PARTICIPANT_PATTERN, participant):
        raise RecordingError(
            f"participant id {participant!r} must be letters, digits, '-' or '_' (it names files)"
        )
    return out_dir / f"{experiment}_{participant}_ses-{session}.csv"


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise RecordingError(f"non-finite value {value!r} in a trial record")
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def format_row(record: TrialRecord) -> str:
    """Return one CSV line (with its newline) for a record."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(getattr(record, c)) for c in COLUMNS])
    return buf.getvalue()


def parse_rows(text: str, source: str) -> list[TrialRecord]:
    """Return the records of a session CSV's text (header first)."""
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(rows[0]) != COLUMNS:
        raise RecordingError(f"{source}: not a quadprobe session file (its header differs)")
    out = []
    for n, row in enumerate(rows[1:], start=2):
        data: dict[str, Any] = {
            c: (None if v == "" else v) for c, v in zip(COLUMNS, row, strict=False)
        }
        try:
            out.append(TrialRecord.model_validate(data))
        except ValidationError as exc:
            raise RecordingError(
                f"{source}: line {n} is not a valid trial: {exc.errors()[0]['msg']}"
            ) from None
    return out


def read_session(path: Path) -> list[TrialRecord]:
    """Return the trials recorded in a session CSV."""
    return parse_rows(path.read_text(encoding="utf-8"), str(path))


class TrialWriter:
    """Appends trial rows to a session CSV, each flushed and fsynced before returning.

    Parameters
    ----------
    path
        The session CSV. It must not exist, unless `resume` is true.
    resume
        Continue an existing file: a torn last line (a crash mid-write) is cut off, and
        `completed` holds the trial indices already on disk.
    fsync
        Called with the file descriptor after each row (injected by tests).
    """

    def __init__(
        self, path: Path, *, resume: bool = False, fsync: Callable[[int], None] = os.fsync
    ) -> None:
        self.path = path
        self._fsync = fsync
        self.completed: list[CompletedTrial] = []
        if path.exists() and not resume:
            raise RecordingError(
                f"{path} already exists: this participant and session have data. "
                "Use --resume to continue it, or another --session number; nothing was changed."
            )
        if resume and not path.exists():
            raise RecordingError(f"{path} does not exist: there is no session to resume")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if resume:
                self.repaired_bytes = self._repair()
                self.completed = [CompletedTrial.of(r) for r in read_session(path)]
                self._file = path.open("a", encoding="utf-8", newline="")
            else:
                self.repaired_bytes = 0
                self._file = path.open("x", encoding="utf-8", newline="")
                self._write(",".join(COLUMNS) + "\n")
                _fsync_dir(path.parent)
        except OSError as exc:
            raise RecordingError(f"cannot open {path}: {exc.strerror or exc}") from None

    def _repair(self) -> int:
        """Cut a torn last line; return how many bytes were removed."""
        data = self.path.read_bytes()
        if not data or data.endswith(b"\n"):
            return 0
        keep = data.rfind(b"\n") + 1
        with self.path.open("r+b") as f:
            f.truncate(keep)
            f.flush()
            os.fsync(f.fileno())
        return len(data) - keep

    def _write(self, text: str) -> None:
        self._file.write(text)
        self._file.flush()
        self._fsync(self._file.fileno())

    def append(self, record: TrialRecord) -> None:
        """Write one trial and make it durable, or raise RecordingError saying what is safe."""
        line = format_row(record)
        try:
            self._write(line)
        except OSError as exc:
            done = len(self.completed)
            raise RecordingError(
                f"cannot write trial {record.trial_index} to {self.path}: {exc.strerror or exc}. "
                f"The session stops here; the {done} trial(s) before it are on disk "
                "(continue later with --resume)."
            ) from None
        self.completed.append(CompletedTrial.of(record))

    def close(self) -> None:
        """Close the file (every row is already durable)."""
        self._file.close()

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fsync_dir(path: Path) -> None:
    """Make a new file's directory entry durable (POSIX)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_sidecar(path: Path, data: dict[str, Any]) -> None:
    """Write the session's JSON sidecar atomically (a temporary file renamed over the old one)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        with tmp.open("w", encoding="utf-8") as f:
            json.dump(data, f, indent=2, sort_keys=True, default=str)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        raise RecordingError(f"cannot write {path}: {exc.strerror or exc}") from None
