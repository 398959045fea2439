"""One writer per session: an exclusive operating-system lock held for the session's whole life.

The lock is `flock(2)` on a small file beside the session CSV (``<csv name>.lock``), taken
without waiting. The kernel drops it when its process ends, however it ends, so a lock left by
a killed process never blocks a resume: the file may remain, but nobody holds it. The file
names the holder (process id, host, command, start time), so a refused second process can say
who has the session. On release the file is removed while still locked; a process that opened
it just before finds, once it has the lock, that the path no longer names its file, and tries
again, so two processes can never both believe they hold one session.

POSIX only (Linux, macOS). On a network file system the lock is as good as its lock daemon.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType

from quadprobe.nofollow import open_fd
from quadprobe.session.recording import RecordingError


class SessionBusyError(RecordingError):
    """Another process holds the session."""


def lock_path_of(csv_path: Path) -> Path:
    """Return the lock file of a session CSV."""
    return csv_path.with_name(csv_path.name + ".lock")


def holder_of(csv_path: Path) -> str | None:
    """Return who holds a session's lock now (as the lock file names them), or None.

    Asks by taking a shared lock without waiting and letting it go at once; a session that
    starts in that instant is refused as busy and says so, and loses nothing."""
    path = lock_path_of(csv_path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None  # no lock file (or a link planted there): nobody holds the session
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                try:
                    owner = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
                    return f"process {owner['pid']} on {owner['host']}, since {owner['since_utc']}"
                except (OSError, ValueError, KeyError, TypeError):
                    return "another process"
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


class SessionLock:
    """An exclusive lock on one session; use as a context manager or call `release`."""

    def __init__(self, csv_path: Path) -> None:
        self.csv_path = csv_path
        self.path = lock_path_of(csv_path)
        self._fd: int | None = None

    def acquire(self) -> SessionLock:
        """Take the lock now or raise SessionBusyError naming the holder."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(
                f"cannot create the output folder {self.path.parent}: {exc.strerror or exc}"
            ) from None
        for _ in range(100):  # each retry means a holder released the lock just then
            try:
                fd = open_fd(self.path, os.O_RDWR | os.O_CREAT)
            except OSError as exc:
                raise RecordingError(
                    f"cannot lock the session {self.csv_path}: {exc.strerror or exc} "
                    f"(creating {self.path.name})"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise SessionBusyError(self._busy_message()) from None
                raise RecordingError(
                    f"cannot lock the session {self.csv_path}: {exc.strerror or exc} "
                    "(the file system may not support locks)"
                ) from None
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                self._write_owner()
                return self
            os.close(fd)  # the holder removed the file after we opened it: try the new one
        raise RecordingError(
            f"cannot lock the session {self.csv_path}: the lock file keeps changing"
        )

    def _write_owner(self) -> None:
        assert self._fd is not None
        owner = {
            "pid": os.getpid(),
            "host": platform.node(),
            "command": " ".join(
                os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv)
            ),
            "since_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        data = (json.dumps(owner) + "\n").encode("utf-8")
        try:
            os.ftruncate(self._fd, 0)
            os.pwrite(self._fd, data, 0)
        except OSError:
            pass  # the lock holds without the note; a refused process then names no holder

    def _busy_message(self) -> str:
        who = "another process"
        try:
            owner = json.loads(self.path.read_text(encoding="utf-8"))
            who = (
                f"process {owner['pid']} on {owner['host']} ({owner['command']}, "
                f"since {owner['since_utc']})"
            )
        except (OSError, ValueError, KeyError, TypeError):
            pass
        return (
            f"{self.csv_path} is in use by {who}: one process at a time records a session. "
            "Nothing was changed; wait for that process to end (or end it), then --resume"
        )

    def release(self) -> None:
        """Remove the lock file and let the lock go."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(fd)

    def __enter__(self) -> SessionLock:
        return self.acquire()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()
