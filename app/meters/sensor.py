"""A light sensor on a serial port: a photodiode box that timestamps the light it sees.

The line protocol (quadprobe's; a microcontroller with a photodiode and a comparator speaks it
in a few lines of firmware): 115200 baud, 8 data bits, no parity, 1 stop bit; ASCII lines
ending in LF.

- The host sends ``T``; the box answers ``T <us>``, its clock in microseconds when the command
  arrived (a free-running counter: only differences mean anything).
- The box sends, unprompted, ``R <us>`` when the light rises above its threshold and ``F <us>``
  when it falls below.

`LightSensor.sync` estimates the offset between the box's clock and the host's from several
``T`` exchanges (the one with the shortest round trip, its midpoint: the offset's error is at
most half that round trip), and `events` returns the edges in the host's clock.
`EmulatedSensor` answers the protocol on a pseudo-terminal, its edges those of the frames a
window shows, late by the display's latency (with jitter), and with a seeded share of frames
shown one refresh late (a drop the window did not notice).
"""

from __future__ import annotations

import os
import select
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from quadprobe.meters.base import MeterError
from quadprobe.meters.port import open_port, read_until

LINE = {"baudrate": 115200, "bytesize": 8, "parity": "N", "stopbits": 1}


class LightSensor:
    """The photodiode box on a port (module docstring); `clock` is the host's clock (s)."""

    name = "light sensor"

    def __init__(self, port: str, clock: Callable[[], float], *, timeout_s: float = 1.0) -> None:
        self.port, self.clock, self.timeout = port, clock, timeout_s
        self._com: Any = open_port(port, what=self.name, timeout_s=0.02, **LINE)
        self.offset_s: float | None = None
        self.round_trip_s: float | None = None
        self._buf = b""

    def sync(self, tries: int = 8) -> float:
        """Return the box's clock minus the host's (s), from the best of `tries` exchanges."""
        best: tuple[float, float] | None = None
        for _ in range(tries):
            self._com.reset_input_buffer()
            h0 = self.clock()
            self._com.write(b"T\n")
            self._com.flush()
            line = read_until(self._com, (b"\n",), self.timeout).decode("ascii", "replace")
            h1 = self.clock()
            if not line.startswith("T "):
                continue
            try:
                device = int(line.split()[1]) / 1e6
            except (ValueError, IndexError):
                continue
            rtt = h1 - h0
            if best is None or rtt < best[1]:
                best = (device - (h0 + h1) / 2.0, rtt)
        if best is None:
            raise MeterError(f"no light sensor answers on {self.port} (its reply to T was not "
                             "'T <us>'): is it plugged in, and is this its port?")  # fmt: skip
        self.offset_s, self.round_trip_s = best
        return best[0]

    def events(self, wait_s: float = 0.2) -> list[tuple[str, float]]:
        """Return the edges received so far, ('R' or 'F', host time s), after waiting up to
        `wait_s` for the last of them."""
        if self.offset_s is None:
            raise MeterError("the light sensor's clock is not synchronised: call sync first")
        out: list[tuple[str, float]] = []
        data = self._buf + self._com.read(self._com.in_waiting)
        if wait_s > 0:
            data += read_until(self._com, (b"\x00",), wait_s)  # nothing ends a stream of edges
        *lines, self._buf = data.split(b"\n")
        for raw in lines:
            parts = raw.decode("ascii", "replace").split()
            if len(parts) == 2 and parts[0] in ("R", "F") and parts[1].isdigit():
                out.append((parts[0], int(parts[1]) / 1e6 - self.offset_s))
        return out

    def close(self) -> None:
        self._com.close()


class EmulatedSensor:
    """The box's protocol on a pseudo-terminal, watching the frames a window shows: call
    `shown(t, lit)` with each frame's flip time (host clock) and whether the patch is lit.

    The light follows a frame by `latency_s` (the display's response, the sensor's rise) plus
    Gaussian jitter of sd `jitter_s`; with probability `drop_rate` a frame is shown one refresh
    (`refresh_s`) later than its flip said. The box's clock runs `offset_s` ahead of the host's.
    """

    def __init__(self, clock: Callable[[], float], *, refresh_s: float = 1 / 60,
                 latency_s: float = 0.004, jitter_s: float = 0.0002, drop_rate: float = 0.0,
                 offset_s: float = 1234.5, seed: int = 0) -> None:  # fmt: skip
        if not 0.0 <= drop_rate <= 1.0:
            raise ValueError(f"drop rate {drop_rate}: a share of frames, from 0 to 1")
        self.clock, self.refresh_s = clock, refresh_s
        self.latency_s, self.jitter_s, self.drop_rate = latency_s, jitter_s, drop_rate
        self.offset_s = offset_s
        self._rng = np.random.default_rng(seed)
        self._lit = False
        self.dropped: list[float] = []  # the flip times of the frames shown late
        self._master, self._slave = os.openpty()
        self.port = os.ttyname(self._slave)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _device_us(self, t: float) -> int:
        return round((t + self.offset_s) * 1e6)

    def shown(self, t: float, lit: bool) -> None:
        """A frame appeared at host time t (its flip), the patch lit or not."""
        late = self.drop_rate > 0 and self._rng.uniform() < self.drop_rate
        if late:
            self.dropped.append(t)
        if lit == self._lit:
            return
        self._lit = lit
        at = t + (self.refresh_s if late else 0.0) + self.latency_s
        at += float(self._rng.normal(0.0, self.jitter_s)) if self.jitter_s > 0 else 0.0
        with self._lock:
            os.write(self._master, f"{'R' if lit else 'F'} {self._device_us(at)}\n".encode())

    def _serve(self) -> None:
        buf = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.05)
            if not ready:
                continue
            try:
                buf += os.read(self._master, 256)
            except OSError:
                return
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                if line.strip() == b"T":
                    with self._lock:
                        os.write(self._master, f"T {self._device_us(self.clock())}\n".encode())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                continue
