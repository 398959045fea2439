"""Crash-safe session data: one CSV row per completed trial, and a JSON sidecar per session.

Each row is written, flushed and fsynced before the next trial starts, so a crash, a power cut
or a kill loses at most the trial in progress. An existing session file is never overwritten.
On resume, `read_on_disk` sorts a file into its complete rows and a torn tail (the bytes after
the last complete, valid row: a write cut by a crash); only that tail is removed, and it is
saved beside the CSV first. A complete last row that lost only its newline is kept.

The columns are the fields of `TrialRecord`, in order; `data_schema/trial.schema.json` is
generated from it. A stereo session's file has the layout `STEREO`: the same columns with each
eye's image of the probe and its disparities (`STEREO_COLUMNS`) before `timestamp_utc`, which
stays last so that a row cut anywhere cannot pass as complete
(`data_schema/trial-stereo.schema.json`). A file's header says which layout it has. Angles are
degrees; a tilt is empty (null) where the slant is 0 and no tilt exists. Ids in the data follow
`SAFE_ID`, so no cell can start a spreadsheet formula.

The tasks other than the gauge write their own layouts (`SHAPE_INDEX`, `DEPTH_PAIRS`): rows
that begin with `RecordBase` and end with the timing columns and `timestamp_utc`
(`quadprobe.tasks`).

File names follow BIDS's entities: ``sub-<participant>_ses-<session>_task-<experiment>.csv``.
A participant id has no ``_`` and a session is a number, so every (experiment, participant,
session) triple has its own name.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import math
import os
import re
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from quadprobe.ids import PARTICIPANT_PATTERN, ROW_ID, SAFE_ID
from quadprobe.nofollow import open_fd
from quadprobe.stimuli.stereo import disparity

if TYPE_CHECKING:
    from quadprobe.config import Experiment

#: Signals that wait while a row is written (they would otherwise cut the count of safe rows).
_DEFERRED_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
#: `timestamp_utc` as written (milliseconds, UTC): a row cut inside it cannot pass as complete.
TIMESTAMP_PATTERN = r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}\+00:00$"


#: The storage refuses more bytes: no space, a quota, a file-size limit.
_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


#: What the session's times count from: only differences within one session mean anything.
SESSION_CLOCK = (
    "s on the session's clock: in `run` the computer's monotonic clock (on Linux, seconds since "
    "it started), in `simulate` a virtual clock from 0 at the start"
)


class RecordingError(RuntimeError):
    """Session data cannot be written or resumed; the message says what is safe on disk."""


class DiskFullError(RecordingError):
    """A row could not be written because the disk (or the quota) is full."""


class RecordBase(BaseModel):
    """What every row of every task begins with: whose trial it is, and where in the session."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    participant: str = Field(pattern=PARTICIPANT_PATTERN)
    session: int = Field(ge=1)
    experiment: str = Field(pattern=SAFE_ID)
    config_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    trial_index: int = Field(ge=0, description="position in the session, from 0")
    block: int = Field(ge=0, description="0: practice; main blocks from 1")
    practice: bool
    scene_id: str = Field(pattern=SAFE_ID)


class ProbeRecord(RecordBase):
    """A row about one probe: its image position and the engine's truth there."""

    probe_id: str = Field(pattern=ROW_ID)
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


class TrialRecord(ProbeRecord):
    """One completed trial: a row of the session CSV (fields in column order)."""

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
    stimulus_onset_s: float = Field(
        description=f"{SESSION_CLOCK}, at the first frame of the stimulus"
    )
    response_s: float = Field(description=f"{SESSION_CLOCK}, at the confirming key")
    frames_dropped: int = Field(ge=0, description="frames later than 1.5 refresh intervals")
    timestamp_utc: str = Field(
        pattern=TIMESTAMP_PATTERN, description="ISO 8601 (UTC, milliseconds), when the row was made"
    )


class StereoTrialRecord(TrialRecord):
    """One completed trial of a stereo session: `TrialRecord` and each eye's image of the probe.

    Images are on each eye's screen (image pixels, x right, y down; `quadprobe.stimuli.stereo`);
    disparities are right minus left: a positive horizontal one is uncrossed (behind the screen).
    """

    left_x_px: float = Field(description="the probe point's image on the left eye's screen")
    left_y_px: float
    right_x_px: float = Field(description="the probe point's image on the right eye's screen")
    right_y_px: float
    disparity_x_px: float = Field(description="horizontal disparity, right minus left (px)")
    disparity_y_px: float = Field(description="vertical disparity, right minus left (px)")
    disparity_x_arcmin: float = Field(description="horizontal disparity, relative to the screen")
    disparity_y_arcmin: float = Field(description="vertical disparity (arcmin)")


class _MotionColumns(BaseModel):
    """What a session with moving scenes adds to each trial: how its frames went."""

    frames_shown: int = Field(ge=0, description="frames of the stimulus and the gauge")
    worst_frame_ms: float | None = Field(
        ge=0,
        description="the slowest of those frames' render and overlay, wall time (ms); empty "
        "for a scene that does not move",
    )


class MotionTrialRecord(TrialRecord, _MotionColumns):
    """One completed trial of a session with moving scenes."""


class StereoMotionTrialRecord(StereoTrialRecord, _MotionColumns):
    """One completed trial of a stereo session with moving scenes."""


class _ShadowColumns(BaseModel):
    """What a session whose scenes cast shadows adds to each trial: the probe point's light."""

    probe_in_shadow: bool = Field(
        description="the probe point is in cast shadow (at the reference pose): the ray from "
        "it towards the light meets a surface of the scene first"
    )
    probe_light_angle_deg: float = Field(
        ge=0.0, le=180.0,
        description="angle between the probe's normal and the direction to the light (deg): "
        "below 90 on the lit side, 90 on the terminator, above 90 turned away from the light",
    )  # fmt: skip


class ShadowTrialRecord(TrialRecord, _ShadowColumns):
    """One completed trial of a session whose scenes cast shadows."""


class StereoShadowTrialRecord(StereoTrialRecord, _ShadowColumns):
    """One completed trial of a stereo session whose scenes cast shadows."""


class MotionShadowTrialRecord(MotionTrialRecord, _ShadowColumns):
    """One completed trial of a session with moving scenes that cast shadows."""


class StereoMotionShadowTrialRecord(StereoMotionTrialRecord, _ShadowColumns):
    """One completed trial of a stereo session with moving scenes that cast shadows."""


Category = Literal["cup", "rut", "saddle", "ridge", "cap"]


class _Timing(BaseModel):
    """How the response went, and when the row was made (`timestamp_utc` stays last)."""

    rt_s: float = Field(ge=0, description="from the response screen's first frame to the key")
    stimulus_onset_s: float = Field(
        description=f"{SESSION_CLOCK}, at the first frame of the stimulus"
    )
    response_s: float = Field(description=f"{SESSION_CLOCK}, at the response key")
    frames_dropped: int = Field(ge=0, description="frames later than 1.5 refresh intervals")
    timestamp_utc: str = Field(
        pattern=TIMESTAMP_PATTERN, description="ISO 8601 (UTC, milliseconds), when the row was made"
    )


class ShapeTrialRecord(ProbeRecord, _Timing):
    """One trial of the shape_index task: the shape category chosen for the surface at the
    probe, and the engine's exact curvatures there (`quadprobe.stimuli.curvature`)."""

    k1_per_px: float = Field(
        description="the larger principal curvature, signed by the side "
        "the eye sees: positive bending away from the eye (1/px)"
    )
    k2_per_px: float = Field(description="the smaller principal curvature (1/px)")
    shape_index: float = Field(
        ge=-1.0,
        le=1.0,
        description="(2/pi) atan2(k1 + k2, k1 - k2): 1 cap, 0.5 ridge, 0 saddle, -0.5 rut, -1 cup",
    )
    curvedness_per_px: float = Field(ge=0.0, description="sqrt((k1^2 + k2^2) / 2) (1/px)")
    true_category: Category = Field(description="the category of the true shape index")
    response_category: Category = Field(description="the category the observer chose")
    correct: bool = Field(description="response_category is true_category")


class DepthPairTrialRecord(RecordBase, _Timing):
    """One trial of the depth_pairs task: which of two points of a scene looked closer.

    Depth is the point's z in the eye frame (px, along the optical axis from the eye's plane);
    the closer point is the one of smaller depth."""

    probe_a_id: str = Field(pattern=ROW_ID, description="the point labelled A (blinks first)")
    probe_b_id: str = Field(pattern=ROW_ID, description="the point labelled B")
    a_x_px: float = Field(description="image x of A; the screen's left edge is 0")
    a_y_px: float = Field(description="image y of A; the screen's top edge is 0")
    b_x_px: float
    b_y_px: float
    a_point_x_px: float = Field(description="A's surface point, eye frame (px)")
    a_point_y_px: float
    a_point_z_px: float = Field(description="A's depth (px)")
    b_point_x_px: float
    b_point_y_px: float
    b_point_z_px: float = Field(description="B's depth (px)")
    depth_difference_px: float = Field(
        description="B's depth minus A's: positive where A is closer"
    )
    true_closer: Literal["a", "b"] | None = Field(
        description="the closer point; empty where both are at one depth (to 1e-9 px)"
    )
    response_closer: Literal["a", "b"] = Field(description="the point the observer chose")
    correct: bool | None = Field(
        description="response_closer is true_closer (empty: no true answer)"
    )


class SlantTrialRecord(RecordBase, _Timing):
    """One trial of the slant_2afc task: the standard and a comparison patch, one after the
    other; which looked more slanted. `scene_id` is the standard's scene; slants and tilts are
    the patches' at their centres (view convention)."""

    procedure_id: str = Field(
        pattern=ROW_ID,
        description="<standard>.q<k>: the k-th QUEST+ "
        "procedure of the standard; <standard>.catch: a catch trial",
    )
    procedure_trial: int | None = Field(
        ge=0, description="the trial's place in its procedure, from 0 (empty: catch or practice)"
    )
    catch: bool = Field(
        description="a catch or practice trial: the largest difference, of "
        "random sign, informing no procedure"
    )
    standard_slant_deg: float = Field(ge=0.0, lt=90.0)
    standard_tilt_deg: float
    difference_deg: float = Field(description="the comparison's slant minus the standard's")
    comparison_slant_deg: float = Field(ge=0.0, lt=90.0)
    comparison_first: bool = Field(description="the comparison was shown in the first interval")
    response_interval: int = Field(
        ge=1, le=2, description="the interval (1 or 2) chosen as more slanted"
    )
    chose_comparison: bool = Field(description="the comparison was chosen as more slanted")
    correct: bool | None = Field(
        description="the more slanted patch was chosen (empty: equal slants)"
    )
    posterior_pse_deg: float | None = Field(
        description="the procedure's posterior mean of the point of subjective equality after "
        "this trial (empty: catch or practice)"
    )
    posterior_sigma_deg: float | None = Field(
        gt=0.0, description="the procedure's posterior mean of sigma (the JND is 0.674 sigma)"
    )


#: The columns a stereo session adds (the same names as the probes table's).
STEREO_COLUMNS: tuple[str, ...] = tuple(
    c for c in StereoTrialRecord.model_fields if c not in TrialRecord.model_fields
)


def stereo_values(exp: Experiment, point: NDArray[np.float64]) -> dict[str, float]:
    """Return `STEREO_COLUMNS` for a point of a stereo experiment: each eye's image of it on
    that eye's screen and the disparities (`quadprobe.stimuli.stereo`: right minus left;
    positive = uncrossed, behind the screen). The probes table and the trial CSV share it."""
    stereo = exp.display.stereo
    if stereo is None:
        raise ValueError(f"experiment {exp.name!r} has no stereo display")
    d = disparity(point, exp.view_camera, stereo.half_px)
    values = (*d.left_xy, *d.right_xy, d.x_px, d.y_px, d.x_arcmin, d.y_arcmin)
    return dict(zip(STEREO_COLUMNS, (float(v) for v in values), strict=True))


#: The columns a session with moving scenes adds.
MOTION_COLUMNS: tuple[str, ...] = tuple(_MotionColumns.model_fields)
#: The columns a session whose scenes cast shadows adds.
SHADOW_COLUMNS: tuple[str, ...] = tuple(_ShadowColumns.model_fields)


@dataclass(frozen=True)
class Layout:
    """The columns of a session file, and the record type of its rows."""

    name: str
    record: type[RecordBase]
    columns: tuple[str, ...]

    @property
    def header(self) -> bytes:
        return (",".join(self.columns) + "\n").encode("ascii")

    def has(self, columns: tuple[str, ...]) -> bool:
        """Whether this layout holds these columns (`STEREO_COLUMNS`, `MOTION_COLUMNS`,
        `SHADOW_COLUMNS`)."""
        return set(columns) <= set(self.columns)


COLUMNS: tuple[str, ...] = tuple(TrialRecord.model_fields)
HEADER = (",".join(COLUMNS) + "\n").encode("ascii")
MONOCULAR = Layout("monocular", TrialRecord, COLUMNS)
STEREO = Layout("stereo", StereoTrialRecord, (*COLUMNS[:-1], *STEREO_COLUMNS, COLUMNS[-1]))
MOTION = Layout("motion", MotionTrialRecord, (*COLUMNS[:-1], *MOTION_COLUMNS, COLUMNS[-1]))
STEREO_MOTION = Layout(
    "stereo-motion",
    StereoMotionTrialRecord,
    (*COLUMNS[:-1], *STEREO_COLUMNS, *MOTION_COLUMNS, COLUMNS[-1]),
)


def _with_shadows(layout: Layout, record: type[TrialRecord]) -> Layout:
    name = "shadow" if layout is MONOCULAR else f"{layout.name}-shadow"
    return Layout(name, record, (*layout.columns[:-1], *SHADOW_COLUMNS, layout.columns[-1]))


SHADOW = _with_shadows(MONOCULAR, ShadowTrialRecord)
STEREO_SHADOW = _with_shadows(STEREO, StereoShadowTrialRecord)
MOTION_SHADOW = _with_shadows(MOTION, MotionShadowTrialRecord)
STEREO_MOTION_SHADOW = _with_shadows(STEREO_MOTION, StereoMotionShadowTrialRecord)


def _task_layout(name: str, record: type[RecordBase]) -> Layout:
    timing = tuple(_Timing.model_fields)
    own = tuple(c for c in record.model_fields if c not in timing)
    return Layout(name, record, (*own, *timing))


#: The tasks other than the gauge, one layout each (monocular, still scenes).
SHAPE_INDEX = _task_layout("shape_index", ShapeTrialRecord)
DEPTH_PAIRS = _task_layout("depth_pairs", DepthPairTrialRecord)
SLANT_2AFC = _task_layout("slant_2afc", SlantTrialRecord)
TASK_LAYOUTS = {"shape_index": SHAPE_INDEX, "depth_pairs": DEPTH_PAIRS, "slant_2afc": SLANT_2AFC}
LAYOUTS = (MONOCULAR, STEREO, MOTION, STEREO_MOTION, SHADOW, STEREO_SHADOW, MOTION_SHADOW,
           STEREO_MOTION_SHADOW, SHAPE_INDEX, DEPTH_PAIRS, SLANT_2AFC)  # fmt: skip


def layout_of(record: RecordBase) -> Layout:
    """Return the layout a record is written in."""
    return next(lay for lay in LAYOUTS if type(record) is lay.record)


def layout_for(*, stereo: bool, motion: bool, shadows: bool = False) -> Layout:
    """Return the layout of a session: stereo columns for a stereo display, motion columns when
    any scene moves, shadow columns when any scene casts shadows (in that order, before
    timestamp_utc)."""
    base = {(False, False): MONOCULAR, (True, False): STEREO, (False, True): MOTION,
            (True, True): STEREO_MOTION}[(stereo, motion)]  # fmt: skip
    if not shadows:
        return base
    return next(lay for lay in LAYOUTS if lay.name == ("shadow" if base is MONOCULAR
                                                       else f"{base.name}-shadow"))  # fmt: skip


def utc_timestamp() -> str:
    """Return the current time as `timestamp_utc` writes it."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


@dataclass(frozen=True, slots=True)
class CompletedTrial:
    """What a writer remembers of a trial on disk (the row itself stays on disk only)."""

    trial_index: int
    practice: bool
    angular_error_deg: float | None  # the gauge's
    correct: bool | None = None  # the other tasks' (None: no true answer)

    @classmethod
    def of(cls, record: RecordBase) -> CompletedTrial:
        return cls(record.trial_index, record.practice, getattr(record, "angular_error_deg", None),
                   getattr(record, "correct", None))  # fmt: skip


def session_csv_path(out_dir: Path, experiment: str, participant: str, session: int) -> Path:
    """Return `<out_dir>/sub-<participant>_ses-<session>_task-<experiment>.csv`."""
    if not re.fullmatch(PARTICIPANT_PATTERN, participant):  # `$` alone lets "P01\n" through
        raise RecordingError(
            f"participant id {participant!r} must be 1-64 letters, digits or '-', starting with "
            "a letter or digit (it names files; '_' separates the parts of the name)"
        )
    if session < 1:
        raise RecordingError("the session number must be 1 or more")
    return out_dir / f"sub-{participant}_ses-{session}_task-{experiment}.csv"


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


def format_row(record: RecordBase) -> str:
    """Return one CSV line (with its newline) for a record, in its layout's column order."""
    buf = io.StringIO()
    columns = layout_of(record).columns
    csv.writer(buf, lineterminator="\n").writerow([_cell(getattr(record, c)) for c in columns])
    return buf.getvalue()


def parse_row(line: str, layout: Layout = MONOCULAR) -> RecordBase:
    """Return the record of one CSV line (without its newline), or raise ValueError saying why."""
    try:
        rows = list(csv.reader(io.StringIO(line)))
    except csv.Error as exc:  # a cell over the field limit (128 KiB), a NUL byte
        raise ValueError(f"not a CSV row ({exc})") from None
    if len(rows) != 1:
        raise ValueError("not one CSV row")
    row = rows[0]
    columns = layout.columns
    if len(row) != len(columns):
        raise ValueError(f"{len(row)} cells, not {len(columns)}")
    data: dict[str, Any] = {c: (None if v == "" else v) for c, v in zip(columns, row, strict=True)}
    try:
        return layout.record.model_validate(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise ValueError(f"{where}: {e['msg']}") from None


@dataclass(frozen=True)
class OnDisk:
    """What a session CSV holds.

    Attributes
    ----------
    records
        The complete, valid rows with their line numbers (the header is line 1).
    keep_bytes
        Length of the part to keep: the header and every complete row.
    tail
        The bytes after `keep_bytes` that are not a complete, valid row (a torn write).
    tail_line
        The line on which `tail` starts.
    newline_missing
        The last row is complete and valid but lacks its newline (it is kept; one is added).
    layout
        The file's columns, from its header (None: the header itself is incomplete).
    """

    records: list[tuple[int, RecordBase]]
    keep_bytes: int
    tail: bytes
    tail_line: int
    newline_missing: bool
    layout: Layout | None = MONOCULAR

    @property
    def has_trials(self) -> bool:
        return bool(self.records)


def read_on_disk(path: Path) -> OnDisk:
    """Return what a session CSV holds, or raise RecordingError for a file that is not one.

    An empty file, or a header cut short (a crash while creating the file), holds no trials.
    A line before the last that is not a valid row is not a torn write but damage or an edit:
    refused, with its line number, never removed.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from None
    layout = next((lay for lay in LAYOUTS if data.startswith(lay.header)), None)
    if layout is None:
        if any(len(data) < len(lay.header) and lay.header.startswith(data) for lay in LAYOUTS):
            # cut while being created
            return OnDisk([], 0, data, 1, newline_missing=False, layout=None)
        raise RecordingError(
            f"{path}: line 1 is not the header of a quadprobe session file; nothing was changed"
        )
    if data == layout.header:
        return OnDisk([], len(data), b"", 2, newline_missing=False, layout=layout)
    records: list[tuple[int, RecordBase]] = []
    pos = len(layout.header)
    line_no = 2
    while pos < len(data):
        end = data.find(b"\n", pos)
        last = end < 0
        chunk = data[pos:] if last else data[pos:end]
        try:
            record = parse_row(chunk.decode("utf-8"), layout)
        except (ValueError, UnicodeDecodeError) as exc:
            if last:  # a torn write: removed on resume, saved beside the file
                return OnDisk(records, pos, data[pos:], line_no, False, layout)
            raise RecordingError(
                f"{path}: line {line_no} is not a valid trial row ({exc}); nothing was changed. "
                "Restore the file from a backup, or start a new --session"
            ) from None
        records.append((line_no, record))
        if last:
            return OnDisk(records, len(data), b"", line_no + 1, True, layout)
        pos = end + 1
        line_no += 1
    return OnDisk(records, len(data), b"", line_no, False, layout)


def read_session(path: Path) -> list[RecordBase]:
    """Return the trials recorded in a session CSV (a torn last line is left out)."""
    return [r for _, r in read_on_disk(path).records]


@dataclass(frozen=True)
class Repair:
    """What a resume changed in a session file before appending to it."""

    removed_bytes: int
    line: int
    saved_to: Path | None
    newline_added: bool

    def describe(self, path: Path) -> str:
        """Return one line for the console."""
        if self.removed_bytes:
            return (
                f"removed {self.removed_bytes} byte(s) of an incomplete row at line {self.line} "
                f"of {path} (a write cut short); they are saved in {self.saved_to}"
            )
        return f"added the missing newline after line {self.line - 1} of {path}"

    def as_json(self) -> dict[str, Any]:
        return {
            "removed_bytes": self.removed_bytes,
            "line": self.line,
            "saved_to": self.saved_to.name if self.saved_to else None,
            "newline_added": self.newline_added,
        }


def save_torn_tail(path: Path, on_disk: OnDisk) -> Path:
    """Save the bytes of a torn row beside the session file (a new file, made exclusively)."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S%fZ")
    saved = path.with_name(f"{path.name}.torn-line{on_disk.tail_line}-{stamp}")
    with saved.open("xb") as f:
        f.write(on_disk.tail)
        f.flush()
        os.fsync(f.fileno())
    _fsync_dir(path.parent)
    return saved


def repair(path: Path, on_disk: OnDisk) -> Repair | None:
    """Remove a torn tail (saved beside the file first) or add a missing newline."""
    if not on_disk.tail and not on_disk.newline_missing:
        return None
    saved: Path | None = None
    try:
        if on_disk.tail:
            saved = save_torn_tail(path, on_disk)
        with os.fdopen(open_fd(path, os.O_RDWR), "r+b") as f:
            if on_disk.tail:
                f.truncate(on_disk.keep_bytes)
            else:
                f.seek(0, os.SEEK_END)
                f.write(b"\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise RecordingError(
            f"cannot repair {path}: {exc.strerror or exc}; the file is as it was"
        ) from None
    return Repair(len(on_disk.tail), on_disk.tail_line, saved, on_disk.newline_missing)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


class TrialWriter:
    """Appends trial rows to a session CSV, each written and fsynced before `append` returns.

    Parameters
    ----------
    path
        The session CSV. Without `on_disk` it is created with its header; an existing file
        holding no trials (an empty file or a bare header, left by a failed start) is replaced,
        any other existing file is refused.
    on_disk
        Continue this file, as read by `read_on_disk` (repaired by `repair` before).
    layout
        The columns of a new file (a continued one keeps its own); every row appended must be
        of this layout's record type.
    fsync
        Called with the file descriptor after each row (injected by tests).
    write
        Writes bytes to the file descriptor (injected by tests).

    A failed write truncates the file back to its last complete row, so the file on disk is
    always a header and whole rows.
    """

    def __init__(
        self,
        path: Path,
        *,
        on_disk: OnDisk | None = None,
        layout: Layout = MONOCULAR,
        fsync: Callable[[int], None] = os.fsync,
        write: Callable[[int, bytes], None] = _write_all,
    ) -> None:
        self.path = path
        if on_disk is not None:
            if on_disk.layout is None:
                raise RecordingError(f"{path}: its header is incomplete; nothing to continue")
            if on_disk.layout is not layout:
                raise RecordingError(
                    f"{path} is a {on_disk.layout.name} session file; this session writes "
                    f"{layout.name} rows. Nothing was changed; start a new --session"
                )
        self.layout = layout
        self._fsync = fsync
        self._write_bytes = write
        self.completed: list[CompletedTrial] = []
        self._fd: int | None = None
        #: a torn first row's bytes, saved beside the file before it was started anew
        self.set_aside: Repair | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if on_disk is not None:
                self.completed = [CompletedTrial.of(r) for _, r in on_disk.records]
                self._fd = open_fd(path, os.O_WRONLY | os.O_APPEND)
                self._size = os.fstat(self._fd).st_size
                return
            if path.exists():
                before = read_on_disk(path)
                if before.has_trials:
                    raise RecordingError(
                        f"{path} already exists: this participant and session have data. "
                        "Use --resume to continue it, or another --session number; "
                        "nothing was changed."
                    )
                if before.layout is not None and before.tail:  # a first row cut short: its
                    saved = save_torn_tail(path, before)  # bytes kept, as a resume keeps them
                    self.set_aside = Repair(len(before.tail), before.tail_line, saved, False)
                self._fd = open_fd(path, os.O_WRONLY | os.O_TRUNC)
            else:
                self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            self._size = 0
            self._write(layout.header)
            _fsync_dir(path.parent)
        except OSError as exc:
            self.close()
            raise RecordingError(f"cannot create {path}: {exc.strerror or exc}") from None

    def _write(self, data: bytes) -> None:
        assert self._fd is not None
        try:
            self._write_bytes(self._fd, data)
            self._fsync(self._fd)
        except OSError:
            # leave whole rows only: cut the part of this row that reached the file
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self._size)
            raise
        self._size += len(data)

    def append(self, record: RecordBase) -> None:
        """Write one trial and make it durable, or raise RecordingError saying what is safe."""
        if layout_of(record) is not self.layout:
            raise RecordingError(
                f"a {layout_of(record).name} trial record cannot go into {self.path}, "
                f"a {self.layout.name} session file"
            )
        line = format_row(record).encode("utf-8")
        try:
            with _signals_deferred():
                self._write(line)
                self.completed.append(CompletedTrial.of(record))
        except OSError as exc:
            done = len(self.completed)
            full = exc.errno in _FULL
            what = f"the disk is full ({exc.strerror})" if full else (exc.strerror or str(exc))
            cls = DiskFullError if full else RecordingError
            raise cls(
                f"cannot write trial {record.trial_index} to {self.path}: {what}. "
                f"The session stops here; the {done} trial(s) before it are safe in that file "
                "(continue later with --resume)"
            ) from None

    def close(self) -> None:
        """Close the file (every row is already durable; closing cannot lose one)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            with suppress(OSError):
                os.close(fd)

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: Columns of a frame log (tab-separated): the start (1 for the first, 2 for the first resume,
#: ...), the frame within that start, its refresh (counted from the start's first frame), the
#: trial it belongs to (empty between trials), the session's phase, the eye it showed, and the
#: session-clock time of its flip.
FRAME_COLUMNS = ("start", "frame", "refresh", "trial_index", "phase", "eye", "flip_s")


def frame_log_path(csv_path: Path) -> Path:
    """Return the frame log beside a session CSV: `<stem>_frames.tsv`."""
    return csv_path.with_name(f"{csv_path.stem}_frames.tsv")


class FrameLog:
    """A session's log of every frame and the eye it showed (frame-sequential stereo).

    Frames are collected in memory and appended to the file with `flush`, which the session
    calls before each trial's row is written and when it ends: a trial whose row is on disk
    has its frames on disk too, whenever the process dies. (A kill between the two leaves the
    frames of a trial without a row; the resume shows that trial again, so a recorded trial's
    frames are those of the last start that logged it.) The log is written the way rows are
    (whole lines, fsynced, signals held), and a write it cannot make stops the session with the
    same errors as a row's; after one, nothing more is appended from this start.

    A resume appends to the log; bytes after its last complete line (a write cut by a crash)
    are saved beside it, as a CSV's torn tail is, and removed first. Its starts are numbered on
    from the log's own last one, with or without a sidecar. A log that is no more than a header
    cut short (a full disk when it was made) holds no frame and is written again; a log this
    start could not make is removed, not left to be refused by the next.
    """

    def __init__(self, path: Path, start: int) -> None:
        self.path = path
        self.start = start
        self._lines: list[str] = []
        self._fd: int | None = None
        self.written = 0  # frames on disk from this start
        self.failed = False  # a write failed: the log ends at its last durable line
        #: the trials that the log held frames of when it was opened
        self.logged_trials: set[int] = set()
        header = ("\t".join(FRAME_COLUMNS) + "\n").encode("ascii")
        made = False
        try:
            if path.exists() and header.startswith(path.read_bytes()):
                path.unlink()  # empty, or a header cut short: no frame to keep
            if path.exists():
                data = path.read_bytes()
                keep = data.rfind(b"\n") + 1
                if not data.startswith(header):
                    raise RecordingError(
                        f"{path}: line 1 is not the header of a quadprobe frame log; nothing "
                        "was changed"
                    )
                self._read_starts(data[len(header) : keep])
                if keep < len(data):
                    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S%fZ")
                    saved = path.with_name(f"{path.name}.torn-{stamp}")
                    with saved.open("xb") as f:
                        f.write(data[keep:])
                        f.flush()
                        os.fsync(f.fileno())
                    with os.fdopen(open_fd(path, os.O_RDWR), "r+b") as f:
                        f.truncate(keep)
                        os.fsync(f.fileno())
                self._fd = open_fd(path, os.O_WRONLY | os.O_APPEND)
            else:
                self._fd = open_fd(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
                made = True
                _write_all(self._fd, header)
                os.fsync(self._fd)
                _fsync_dir(path.parent)
        except OSError as exc:
            self.close()
            if made:  # a header cut short would refuse every later start
                with suppress(OSError):
                    path.unlink()
            full = exc.errno in _FULL
            raise (DiskFullError if full else RecordingError)(
                f"cannot open {path}: {exc.strerror or exc}"
            ) from None

    def _read_starts(self, lines: bytes) -> None:
        """Number this start on from the log's last, and note the trials it logged."""
        last = 0
        for line in lines.split(b"\n"):
            cells = line.split(b"\t")
            if len(cells) != len(FRAME_COLUMNS):
                continue
            if cells[0].isdigit():
                last = max(last, int(cells[0]))
            if cells[3].isdigit():
                self.logged_trials.add(int(cells[3]))
        self.start = max(self.start, last + 1)

    def add(
        self,
        frame: int,
        refresh: int | None,
        trial_index: int | None,
        phase: str,
        eye: str | None,
        flip_s: float,
    ) -> None:
        """Remember one frame (written by the next `flush`)."""
        cells = (
            self.start, frame, "" if refresh is None else refresh,
            "" if trial_index is None else trial_index, phase, eye or "", repr(flip_s),
        )  # fmt: skip
        self._lines.append("\t".join(str(c) for c in cells) + "\n")

    def flush(self) -> None:
        """Append the frames collected so far to the file, durably."""
        if not self._lines or self._fd is None or self.failed:
            return
        data = "".join(self._lines).encode("ascii")
        size = os.fstat(self._fd).st_size
        try:
            with _signals_deferred():
                _write_all(self._fd, data)
                os.fsync(self._fd)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, size)
            self.failed = True
            full = exc.errno in _FULL
            raise (DiskFullError if full else RecordingError)(
                f"cannot write the frame log {self.path}: {exc.strerror or exc}. The session "
                "stops here; its completed trials are safe in the CSV"
            ) from None
        self.written += len(self._lines)
        self._lines.clear()

    def close(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            with suppress(OSError):
                os.close(fd)


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until a row is durable and counted, so the count is exact."""
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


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
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.unlink(missing_ok=True)  # a crash's leftover, or a planted link (itself removed)
        fd = open_fd(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2, sort_keys=True, default=str)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        full = exc.errno in _FULL
        raise (DiskFullError if full else RecordingError)(
            f"cannot write {path}: {exc.strerror or exc}"
        ) from None


def read_sidecar(path: Path) -> dict[str, Any] | None:
    """Return a session's sidecar, None when there is none; raise RecordingError if unreadable."""
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordingError(
            f"{path}: the session's sidecar cannot be read ({exc}); nothing was changed. "
            "Restore it from a backup, or move it aside to resume from the CSV alone"
        ) from None
    if not isinstance(data, dict):
        raise RecordingError(f"{path}: the session's sidecar is not a JSON object")
    return data
