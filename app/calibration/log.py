"""Every reading of a calibration, on disk as it arrives: one CSV line, flushed and fsynced,
so that a calibration killed at any moment loses no reading and resumes at the next step.

The file starts with comment lines naming the plan (its sizes and seed) and the meter; a
resume refuses a file of another plan or meter, and a row that is not the plan's step at its
place. A last line cut short by the kill is removed (it holds no complete reading). The file
is never written through a link.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from quadprobe.nofollow import LinkRefusedError, open_fd

COLUMNS = ("step", "kind", "code", "luminance_cd_m2", "X", "Y", "Z", "clock_s", "utc")


class LogError(RuntimeError):
    """The readings file cannot be used (another plan, another meter, damage)."""


@dataclass(frozen=True)
class Logged:
    """One reading as the file holds it (NaN: no XYZ; luminance NaN: below the meter's range)."""

    step: int
    kind: str
    code: int
    luminance_cd_m2: float
    xyz: tuple[float, float, float] | None
    clock_s: float


def _header(plan_id: str, meter: str) -> str:
    return (f"# quadprobe calibration readings\n# plan: {plan_id}\n# meter: {meter}\n"
            + ",".join(COLUMNS) + "\n")  # fmt: skip


class ReadingLog:
    """The readings file of one calibration: `read` what it holds, `append` one reading."""

    def __init__(self, path: Path, *, plan_id: str, meter: str) -> None:
        self.path, self.plan_id, self.meter = path, plan_id, meter
        self.rows: list[Logged] = []
        self.removed_tail = b""
        if path.is_symlink():
            raise LinkRefusedError(f"{path} is a symbolic link: the readings are not written "
                                   "through one; remove it")  # fmt: skip
        if path.exists():
            self._read()
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._write(_header(plan_id, meter).encode("ascii"), create=True)

    def _read(self) -> None:
        data = self.path.read_bytes()
        want = _header(self.plan_id, self.meter).encode("ascii")
        if not data.startswith(want):
            head = data.split(b"\n")[:3]
            raise LogError(
                f"{self.path} holds the readings of another calibration ({b' / '.join(head)!r}); "
                f"this one is plan {self.plan_id!r} with meter {self.meter!r}: give another --out"
            )
        *lines, tail = data[len(want) :].split(b"\n")
        for line in lines:
            cells = line.decode("ascii", "replace").split(",")
            try:
                step, kind, code = int(cells[0]), cells[1], int(cells[2])
                lum, x, y, z, clock = (float(c) for c in cells[3:8])
            except (ValueError, IndexError):
                raise LogError(f"{self.path}: line {len(self.rows) + 5} is not a reading: "
                               f"{line[:80]!r}; nothing was changed") from None  # fmt: skip
            if step != len(self.rows):
                raise LogError(f"{self.path}: reading {step} where {len(self.rows)} was due")
            xyz = None if math.isnan(x) else (x, y, z)
            self.rows.append(Logged(step, kind, code, lum, xyz, clock))
        if tail:  # a reading cut short by the kill: removed
            self.removed_tail = tail
            fd = open_fd(self.path, os.O_WRONLY)
            try:
                os.ftruncate(fd, len(data) - len(tail))
                os.fsync(fd)
            finally:
                os.close(fd)

    def _write(self, data: bytes, create: bool = False) -> None:
        flags = os.O_WRONLY | os.O_APPEND | (os.O_CREAT | os.O_EXCL if create else 0)
        fd = open_fd(self.path, flags)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)

    def append(self, kind: str, code: int, luminance: float,
               xyz: tuple[float, float, float] | None, clock_s: float) -> Logged:  # fmt: skip
        """Write one reading (fsynced before this returns) and return it."""
        row = Logged(len(self.rows), kind, code, luminance, xyz, clock_s)
        x, y, z = xyz if xyz is not None else (math.nan, math.nan, math.nan)
        utc = datetime.now(UTC).isoformat(timespec="milliseconds")
        cells = [str(row.step), kind, str(code), repr(luminance), repr(x), repr(y), repr(z),
                 repr(clock_s), utc]  # fmt: skip
        self._write((",".join(cells) + "\n").encode("ascii"))
        self.rows.append(row)
        return row
