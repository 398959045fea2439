"""The lab window on an X server without a display (Xvfb), driven by key events: a moving
scene's session frames at a paced 60 Hz, counted and timed by the session itself.

Needs the Debian packages xvfb and xdotool (`make test` installs them as root); without them
`run_paced_session` says why it measured nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadprobe.examples import example_path


@dataclass(frozen=True)
class PacedRun:
    """What one paced session recorded of its one trial."""

    frames_shown: int
    frames_dropped: int
    worst_frame_ms: float
    refresh_hz: float
    render_ms: dict[str, Any]
    intervals_ms: dict[str, Any]


def moving_egg_experiment(frames: int, stereo: str | None = None) -> str:
    """The demo's egg rocking 20 degrees (sine, 2 s), one trial of `frames` stimulus frames at
    60 Hz, probed at the screen's centre (the eye screen's, with `stereo`: a display's stereo
    mode)."""
    text = example_path("demo.yaml").read_text()
    if stereo is not None:
        line = "  background_luminance: 0.05\n"
        text = text.replace(line, f"{line}  stereo: {{mode: {stereo}}}\n", 1)
    centre = [480, 540] if stereo in ("side_by_side", "side_by_side_crossed") else [960, 540]
    text = text.replace(
        "        texture: {kind: none}\n",
        "        texture: {kind: none}\n"
        "        motion: {axis: y, waveform: sine, amplitude_deg: 20, period_s: 2.0}\n", 1,
    )  # fmt: skip
    head = text[: text.index("probes:")]
    return (
        head + f"probes:\n  - {{id: centre, scene: egg, pixel: {centre}}}\n"
        "design: {repetitions: 1, order: sequential, practice_trials: 0, break_every: 0}\n"
        f"trial:\n  blank_s: 0.1\n  probe: {{blink_hz: 2.0, radius_px: 4, "
        f"duration_s: {frames / 60.0:.4f}}}\n"
        "  gauge: {radius_px: 40, initial: fixed, initial_slant_deg: 20, initial_tilt_deg: 0}\n"
        "output: {dir: data}\n"
    )


def xdotool(display: str, *args: str) -> str:
    """Run xdotool on an X display; return what it printed."""
    done = subprocess.run(["xdotool", *args], env={**os.environ, "DISPLAY": display},
                          capture_output=True, text=True, timeout=20)  # fmt: skip
    return done.stdout


def start_xvfb(size: str = "1920x1080", numbers: range = range(150, 250),
               depth: int = 24) -> tuple[Any, str]:  # fmt: skip
    """Start Xvfb with one screen of `size` and colour `depth` (24; 30 for 10 bits a channel)
    on a free display number; return the process and the display name (":N"), once its socket
    exists."""
    binary = shutil.which("Xvfb")
    if not binary:
        raise RuntimeError("Xvfb is not installed (apt-get install xvfb)")
    number = next(
        n for n in numbers
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists()
    )  # fmt: skip
    command = [binary, f":{number}", "-screen", "0", f"{size}x{depth}", "-nolisten", "tcp"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(200):
        if Path(f"/tmp/.X11-unix/X{number}").exists():
            break
        time.sleep(0.05)
    return proc, f":{number}"


def run_paced_session(frames: int = 1000, stereo: str | None = None) -> PacedRun | str:
    """Run the moving egg for `frames` frames in a 1920 x 1080 lab window under Xvfb, its swaps
    paced at 60 Hz (on a stereo display of that mode, with `stereo`); return what the session
    recorded, or why nothing was measured."""
    if not shutil.which("Xvfb") or not shutil.which("xdotool"):
        return "not measured: Xvfb and xdotool are not installed (apt-get install xvfb xdotool)"
    server, display = start_xvfb()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            exp_path = folder / "paced.yaml"
            exp_path.write_text(moving_egg_experiment(frames, stereo))
            csv_path = folder / "data" / "sub-PACE01_ses-1_task-demo.csv"
            env = {**os.environ, "DISPLAY": display}
            proc = subprocess.Popen(
                [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant",
                 "PACE01", "--windowed", "--pace-hz", "60", "--out-dir", str(folder / "data")],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
            try:
                deadline = time.time() + 60
                while time.time() < deadline and not csv_path.with_suffix(".json").exists():
                    time.sleep(0.05)
                time.sleep(0.5)
                found = xdotool(display, "search", "--name", "^quadprobe$").split()
                if not found:
                    return f"not measured: the window did not open ({proc.poll()})"
                xdotool(display, "windowfocus", "--sync", found[0])
                xdotool(display, "key", "space")  # instructions
                time.sleep(frames / 60.0 + 2.0)
                xdotool(display, "key", "space")  # confirm the gauge
                deadline = time.time() + 30
                while time.time() < deadline and not (
                    csv_path.exists() and csv_path.read_bytes().count(b"\n") >= 2
                ):
                    time.sleep(0.1)
                time.sleep(0.3)
                xdotool(display, "key", "space")  # end screen
                _, stderr = proc.communicate(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
            if proc.returncode != 0:
                return f"not measured: the session failed ({stderr.strip()[-300:]})"
            from quadprobe.session.recording import read_session
            from quadprobe.session.records import MOTION_GROUP, layout_of

            (record,) = read_session(csv_path)
            assert layout_of(record).has(MOTION_GROUP)
            row: Any = record
            entry = json.loads(csv_path.with_suffix(".json").read_text())["starts"][-1]
            return PacedRun(
                frames_shown=row.frames_shown, frames_dropped=row.frames_dropped,
                worst_frame_ms=float(row.worst_frame_ms or 0.0),
                refresh_hz=float(entry["refresh_hz_measured"]),
                render_ms=entry["moving_frame_render_ms"],
                intervals_ms=entry["frame_intervals_ms"],
            )  # fmt: skip
    finally:
        server.terminate()
        server.wait(timeout=10)
