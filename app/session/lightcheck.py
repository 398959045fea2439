"""`quadprobe check-timing`: when the stimulus really appears, by a light sensor on the screen.

The window flashes the sensor's patch (a disc in the top-left corner) for `on_frames` frames,
then shows `off_frames` of background, `flashes` times. Each flash's first frame has the flip
time the window reports, as a session records its stimulus onsets; the sensor gives the time
the light rose. Their difference is the display's latency: its median is the bias, its spread
the standard deviation about it. A flash whose light rose more than half a refresh after the
bias was shown a refresh late: a dropped frame the window's own times did not show.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from typing import Any

from quadprobe.meters.sensor import LightSensor
from quadprobe.session.machine import FrameSpec


@dataclass
class TimingReport:
    """What a light-sensor check found (times in ms)."""

    flashes: int
    matched: int
    refresh_hz: float
    bias_ms: float
    spread_ms: float
    late: list[int] = field(default_factory=list)  # the flashes shown a refresh late
    latencies_ms: list[float] = field(default_factory=list)
    sync_round_trip_ms: float = math.nan

    def lines(self) -> list[str]:
        return [
            f"{self.matched} of {self.flashes} flashes seen by the sensor; refresh "
            f"{self.refresh_hz:.2f} Hz",
            f"onset bias {self.bias_ms:.3f} ms (the light after the recorded flip), spread "
            f"{self.spread_ms:.3f} ms (sd)",
            f"late flashes (a frame dropped after the flip): {len(self.late)}"
            + (f" (flashes {', '.join(map(str, self.late[:20]))})" if self.late else ""),
            f"the sensor's clock synchronised to within {self.sync_round_trip_ms / 2:.3f} ms",
        ]


def check_timing(window: Any, sensor: LightSensor, *, flashes: int = 100, on_frames: int = 3,
                 off_frames: int = 3, watch: Any = None) -> TimingReport:  # fmt: skip
    """Run the check on a window (module docstring). `watch`, for an emulated sensor, is told
    of every frame shown (`EmulatedSensor.shown`)."""
    if flashes < 2 or on_frames < 1 or off_frames < 1:
        raise ValueError("two flashes at least, each of a frame on and a frame off at least")
    sensor.sync()
    refresh = 1.0 / window.refresh_hz
    onsets_flip: list[float] = []
    rises: list[float] = []
    for _ in range(flashes):
        for f in range(on_frames + off_frames):
            lit = f < on_frames
            t = window.draw(FrameSpec(phase="blank", flash=lit))
            if watch is not None:
                watch(t, lit)
            if f == 0:
                onsets_flip.append(t)
        rises += [t for kind, t in sensor.events(0.0) if kind == "R"]
    rises += [t for kind, t in sensor.events(0.3) if kind == "R"]
    latencies: list[float | None] = []
    for flip in onsets_flip:  # the first rise within (flip - a refresh, flip + 4 refreshes)
        near = [r - flip for r in rises if -refresh < r - flip < 4 * refresh]
        latencies.append(min(near) if near else None)
    seen = [x for x in latencies if x is not None]
    if len(seen) < 2:
        raise RuntimeError(f"the sensor saw {len(seen)} of {flashes} flashes: is it on the "
                           "screen's top-left corner, its threshold below the "
                           "patch?")  # fmt: skip
    bias = statistics.median(seen)
    late = [k for k, x in enumerate(latencies) if x is not None and x - bias > refresh / 2]
    on_time = [x for k, x in enumerate(latencies) if x is not None and k not in late]
    bias = statistics.median(on_time)  # the late ones left out
    spread = statistics.stdev(on_time) if len(on_time) > 1 else math.nan
    return TimingReport(flashes, len(seen), window.refresh_hz, bias * 1e3, spread * 1e3, late,
                        [x * 1e3 for x in seen],
                        math.nan if sensor.round_trip_s is None
                        else sensor.round_trip_s * 1e3)  # fmt: skip


def run_check(
    exp: Any, *, port: str | None, simulate: bool = False, drop_rate: float = 0.0,
    latency_ms: float = 6.0, flashes: int = 100, windowed: bool = False, screen: int = 0,
) -> TimingReport:  # fmt: skip
    """Run the check for an experiment's display: on the lab window with the sensor on `port`,
    or (`simulate`) on a headless window at its refresh rate with the emulated sensor."""
    if simulate:
        from quadprobe.meters.sensor import EmulatedSensor
        from quadprobe.session.windows import HeadlessWindow

        window = HeadlessWindow(exp.display.refresh_hz)
        emulator = EmulatedSensor(window.clock.now, refresh_s=1.0 / exp.display.refresh_hz,
                                  latency_s=latency_ms / 1e3, drop_rate=drop_rate)  # fmt: skip
        try:
            sensor = LightSensor(emulator.port, window.clock.now)
            try:
                return check_timing(window, sensor, flashes=flashes, watch=emulator.shown)
            finally:
                sensor.close()
        finally:
            emulator.close()
    if port is None:
        raise ValueError("give --port (the light sensor's serial port), or --simulate")
    import time

    from quadprobe.session.windows import PygletWindow

    sensor = LightSensor(port, time.perf_counter)
    lab = PygletWindow(scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                       background_luminance=exp.display.background_luminance,
                       probe_luminance=1.0, dither=exp.display.dither, windowed=windowed,
                       screen=screen, output=exp.display.output)  # fmt: skip
    try:
        return check_timing(lab, sensor, flashes=flashes)
    finally:
        lab.close()
        sensor.close()
