"""`check-timing` on the emulated light sensor: the bias and spread it is given, and the frames
it drops one refresh late, found."""

from __future__ import annotations

import pytest

from quadprobe.meters.sensor import EmulatedSensor, LightSensor
from quadprobe.session.lightcheck import check_timing
from quadprobe.session.windows import HeadlessWindow


def _run(drop_rate: float, seed: int, flashes: int = 300):
    window = HeadlessWindow(60.0)
    emulator = EmulatedSensor(window.clock.now, latency_s=0.0062, jitter_s=0.0003,
                              drop_rate=drop_rate, seed=seed)  # fmt: skip
    try:
        sensor = LightSensor(emulator.port, window.clock.now)
        report = check_timing(window, sensor, flashes=flashes, watch=emulator.shown)
        sensor.close()
    finally:
        emulator.close()
    return report, emulator


def test_the_bias_is_the_displays_latency_and_the_spread_its_jitter() -> None:
    """Latency 6.2 ms, jitter sd 0.3 ms, no drops: the bias within 1 ms of 6.2 (the target),
    and within 0.1 ms (the median of 300 draws has a standard error of 1.25 x 0.3 / sqrt(300)
    = 0.022 ms: 0.1 is 4.6 of them); the spread within 20 % of 0.3 (the sd of 300 draws has a
    standard error of 4 %: 20 % is 5 of them); every flash seen, none late."""
    report, _ = _run(0.0, seed=1)
    assert report.matched == report.flashes == 300
    assert abs(report.bias_ms - 6.2) < 1.0 and report.bias_ms == pytest.approx(6.2, abs=0.1)
    assert report.spread_ms == pytest.approx(0.3, rel=0.2)
    assert report.late == []
    assert report.sync_round_trip_ms == 0.0  # the emulated clock is the window's, virtual


def test_a_drop_in_one_frame_of_a_hundred_is_found() -> None:
    """1 % of frames shown a refresh late: exactly the flashes whose first frame was late are
    reported, and the bias stays the latency's."""
    report, emulator = _run(0.01, seed=5)
    assert emulator.dropped  # drops were injected, at about 1 % of the 1800 frames
    assert 5 <= len(emulator.dropped) <= 40
    # a flash's first frame is frame 6k, shown at 6k / 60 s on the window's clock
    expected = [k for k in range(report.flashes)
                if any(abs(k * 6 / 60.0 - d) < 1e-9 for d in emulator.dropped)]  # fmt: skip
    assert expected, "no drop fell on a flash's first frame with this seed"
    assert report.late == expected
    assert report.bias_ms == pytest.approx(6.2, abs=0.1)  # as above: 4.6 standard errors


@pytest.mark.gl
def test_the_flash_is_a_full_luminance_disc_in_the_top_left_corner() -> None:
    """The composer draws the sensor's patch on a background frame: full luminance (code 255)
    over a disc of radius 54 px (a twentieth of 1080) at the corner, the background elsewhere."""
    from pathlib import Path

    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from tests.gl_frames import headless_window, shown

    exp, _ = build_experiment(Path(__file__).resolve().parent.parent / "experiments" / "demo.yaml",
                              resolve=False)  # fmt: skip
    context = headless_context()
    try:
        _, window = headless_window(context.ctx, exp)
        window.draw(FrameSpec(phase="blank", flash=True))
        lit = shown(window, exp)
        window.draw(FrameSpec(phase="blank"))
        dark = shown(window, exp)
    finally:
        context.release()
    assert lit[54, 54] == 255 and lit[10, 54] == 255  # inside the disc
    assert lit[540, 960] == dark[540, 960] == dark[54, 54]  # the background
    assert lit[130, 130] == dark[130, 130]  # outside the disc


def test_bad_check_timing_arguments_are_one_line_each() -> None:
    from tests.cli_run import DEMO, run

    for argv in (
        ("--port", "/dev/quadprobe-none"),
        (),
        ("--simulate", "--simulate-drop-rate", "2"),
    ):
        code, _, err = run("check-timing", str(DEMO), *argv)
        assert code == 2 and len(err.strip().splitlines()) == 1, err
