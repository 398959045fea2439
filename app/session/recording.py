"""Crash-safe session data: one CSV row per completed trial, and a JSON sidecar per session.

Each row is written, flushed and fsynced before the next trial starts, so a crash, a power cut
or a kill loses at most the trial in progress. An existing session file is never overwritten.
On resume, `read_on_disk` sorts a file into its complete rows and a torn tail (the bytes after
the last complete, valid row: a write cut by a crash); only that tail is removed, and it is
saved beside the CSV first. A complete last row that lost only its newline is kept.

The rows and their layouts are `quadprobe.session.records`; a file's header says which layout
it has, among the layouts composed (`quadprobe.tasks` composes every task's).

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
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from quadprobe.ids import PARTICIPANT_PATTERN
from quadprobe.nofollow import open_fd
from quadprobe.session.records import MONOCULAR, Layout, RecordBase, known_layouts, layout_of

#: Signals that wait while a row is written (they would otherwise cut the count of safe rows).
_DEFERRED_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
#: The storage refuses more bytes: no space, a quota, a file-size limit.
_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class RecordingError(RuntimeError):
    """Session data cannot be written or resumed; the message says what is safe on disk."""


class DiskFullError(RecordingError):
    """A row could not be written because the disk (or the quota) is full."""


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


def read_on_disk(path: Path, layouts: Sequence[Layout] | None = None) -> OnDisk:
    """Return what a session CSV holds, or raise RecordingError for a file that is not one.

    Its header is looked up among `layouts` (default: every layout composed so far; a reader
    above the tasks passes `quadprobe.tasks.LAYOUTS`, every task's).

    An empty file, or a header cut short (a crash while creating the file), holds no trials.
    A line before the last that is not a valid row is not a torn write but damage or an edit:
    refused, with its line number, never removed.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from None
    layouts = known_layouts() if layouts is None else layouts
    layout = next((lay for lay in layouts if data.startswith(lay.header)), None)
    if layout is None:
        if any(len(data) < len(lay.header) and lay.header.startswith(data) for lay in layouts):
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
        self.failed = False  # a write failed: the log ends at its last durable line
        #: the trials that the log held frames of when it was opened
        self.logged_trials: set[int] = set()
        header = ("\t".join(FRAME_COLUMNS) + "\n").encode("ascii")
        made = False
        try:
            data = path.read_bytes() if path.exists() else None
            if data is not None and header.startswith(data):
                path.unlink()  # empty, or a header cut short: no frame to keep
                data = None
            if data is not None:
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
