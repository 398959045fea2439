"""A progress bar for long work: redrawn in place on a terminal, one line per step otherwise."""

from __future__ import annotations

import time
from typing import TextIO


class Progress:
    """Reports `step` calls out of `total` to a stream (stderr by convention)."""

    def __init__(self, total: int, stream: TextIO, *, label: str = "", width: int = 30) -> None:
        self.total = max(1, total)
        self.stream = stream
        self.label = label
        self.width = width
        self.done = 0
        self.start = time.perf_counter()
        self.tty = bool(getattr(stream, "isatty", lambda: False)())

    def step(self, what: str) -> None:
        """Mark one more unit of work done, described by `what`."""
        self.done += 1
        elapsed = time.perf_counter() - self.start
        if self.tty:
            filled = round(self.width * self.done / self.total)
            bar = "#" * filled + "-" * (self.width - filled)
            end = "\n" if self.done >= self.total else ""
            line = f"{self.label} [{bar}] {self.done}/{self.total} {what} ({elapsed:.1f} s)"
            self.stream.write(f"\r{line}\033[K{end}")
        else:
            self.stream.write(f"{self.label} {self.done}/{self.total} {what} ({elapsed:.1f} s)\n")
        self.stream.flush()
