"""The lab-display path: a real pyglet window on an X server (Xvfb), drawn by the GLSL renderer.

The window runs in a child process, as a session does: a GLX context created and destroyed in
the test process would disturb the headless contexts the other tests share.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import ImageGrab

from quadprobe.benchmarks.labwindow import start_xvfb, xdotool
from quadprobe.config import build_experiment
from quadprobe.stimuli.gl.context import open_context
from quadprobe.stimuli.gl.renderer import GLRenderer
from tests.session_schema import assert_valid_session

pytestmark = pytest.mark.gl
ROOT = Path(__file__).resolve().parent.parent


def _start_xvfb(size: str, depth: int = 24):
    """Start Xvfb on a free display number (the system package xvfb provides it)."""
    assert shutil.which("Xvfb"), "Xvfb is not installed: apt-get install xvfb (make test does)"
    return start_xvfb(size, range(90, 140), depth=depth)


@pytest.fixture(scope="module")
def xserver():
    """An X server with one 1920 x 1080 screen."""
    proc, display = _start_xvfb("1920x1080")
    yield display
    proc.terminate()
    proc.wait(timeout=10)


@pytest.fixture(scope="module")
def wide_xserver():
    """An X server whose screen holds two 1920 x 1080 windows side by side."""
    proc, display = _start_xvfb("3840x1080")
    yield display
    proc.terminate()
    proc.wait(timeout=10)


def _large_scene(exp):
    """The demo's egg grown to fill the screen: its display image is the compute shader's."""
    from dataclasses import replace

    from quadprobe.stimuli.geometry import make_surface

    egg = exp.scenes["egg"]
    big = make_surface("ellipsoid", semi_axes=[1400.0, 900.0, 700.0],
                       rotate_deg=[("z", 30.0), ("x", 10.0)], translate=[0.0, 0.0, 2400.0])  # fmt: skip
    return replace(egg, surfaces=(replace(egg.surfaces[0], quadric=big),))


def draw_in_window(out: str) -> None:
    """Child process: render the demo egg with a window's context, blit it, read the window;
    then draw a screen-filling scene straight on the window's back buffer (the compute
    shader's image blitted there, as a moving frame is drawn) and read it too."""
    import pyglet

    from quadprobe.stimuli.gl.context import pyglet_config

    exp, _ = build_experiment(ROOT / "experiments" / "demo.yaml", resolve=False)
    w, h = exp.camera.width, exp.camera.height
    window = pyglet.window.Window(w, h, config=pyglet_config(), visible=True)
    context = open_context("window")
    assert context.backend == "window" and context.ctx.version_code >= 450
    ctx = context.ctx
    fbo = ctx.simple_framebuffer((w, h), components=4)
    frame = GLRenderer(ctx).image(exp.scenes["egg"], exp.camera, exp.encoding, fbo=fbo)
    ctx.copy_framebuffer(ctx.screen, fbo)  # the display path: a blit of the prepared stimulus
    ctx.screen.use()  # bind the window's framebuffer for drawing and reading again
    error = ctx.error
    # read the window back the way pyglet does (its back buffer, before the swap)
    data = pyglet.image.get_buffer_manager().get_color_buffer().get_image_data()
    shown = np.frombuffer(data.get_data("RGBA", w * 4), dtype=np.uint8).reshape(h, w, 4)[::-1, :, 0]
    compute = GLRenderer(ctx, display="compute")
    with ctx:
        compute.draw_image(_large_scene(exp), exp.camera, exp.encoding, ctx.screen)
    ctx.screen.use()
    large_error = ctx.error
    data = pyglet.image.get_buffer_manager().get_color_buffer().get_image_data()
    large = np.frombuffer(data.get_data("RGBA", w * 4), dtype=np.uint8).reshape(h, w, 4)[::-1]
    window.flip()
    window.close()
    np.savez(
        out,
        frame=frame.codes,
        shown=shown,
        large=large,
        error=np.array(error),
        large_error=np.array(large_error),
        renderer=np.array(context.renderer),
    )


def test_window_context_draws_what_headless_draws(xserver, tmp_path: Path) -> None:
    out = tmp_path / "window.npz"
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    code = f"from tests.test_window import draw_in_window; draw_in_window({str(out)!r})"
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    got = np.load(out)
    assert str(got["error"]) == "GL_NO_ERROR"
    headless = open_context()
    exp, _ = build_experiment(ROOT / "experiments" / "demo.yaml", resolve=False)
    reference = GLRenderer(headless.ctx).image(exp.scenes["egg"], exp.camera, exp.encoding).codes
    headless.release()
    assert got["frame"].shape == reference.shape == got["shown"].shape
    assert np.abs(got["frame"].astype(int) - reference.astype(int)).max() <= 1
    assert np.abs(got["shown"].astype(int) - reference.astype(int)).max() <= 1
    # the compute shader's frame on the window: grey, opaque, and the fragment shader's codes
    assert str(got["large_error"]) == "GL_NO_ERROR"
    headless = open_context()
    fragment = GLRenderer(headless.ctx, display="fragment")
    large = fragment.image(_large_scene(exp), exp.camera, exp.encoding).codes
    headless.release()
    rgba = got["large"]
    assert (rgba[..., 0] == rgba[..., 1]).all() and (rgba[..., 0] == rgba[..., 2]).all()
    assert (rgba[..., 3] == 255).all()
    assert np.count_nonzero(large != large[0, 0]) > large.size // 2  # the surface fills most
    np.testing.assert_array_equal(rgba[..., 0], large)


def _three_trial_experiment(tmp_path: Path) -> Path:
    text = (ROOT / "experiments" / "demo.yaml").read_text()
    probes_start = text.index("probes:")
    design_start = text.index("design:")
    text = (
        text[:probes_start]
        + "probes:\n"
        + "  - {id: centre, scene: egg, pixel: [960, 540]}\n"
        + "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}\n"
        + "  - {id: saddle_centre, scene: saddle, pixel: [960, 540]}\n"
        + "design: {repetitions: 1, order: sequential, practice_trials: 0, break_every: 0}\n"
        + "trial:\n  blank_s: 0.1\n  probe: {blink_hz: 2.0, radius_px: 4, duration_s: 0.6}\n"
        + "  gauge: {radius_px: 40, initial: fixed, initial_slant_deg: 20, initial_tilt_deg: 0}\n"
        + "output: {dir: data}\n"
    )
    del design_start
    path = tmp_path / "three.yaml"
    path.write_text(text)
    return path


def _xdotool(display: str, *args: str) -> str:
    return xdotool(display, *args)


def test_run_on_a_real_window_driven_by_x_events(xserver, tmp_path: Path) -> None:
    assert shutil.which("xdotool"), "xdotool is not installed: apt-get install xdotool"
    exp = _three_trial_experiment(tmp_path)
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "run", str(exp), "--participant", "X01", "--windowed",
         "--out-dir", str(tmp_path / "data")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    data = tmp_path / "data"
    csv_path = data / "sub-X01_ses-1_task-demo.csv"

    def rows_on_disk() -> int:
        return csv_path.read_bytes().count(b"\n") - 1 if csv_path.exists() else -1

    def wait_for(condition, seconds: float = 30.0) -> None:
        deadline = time.time() + seconds
        while time.time() < deadline and not condition():
            time.sleep(0.05)

    try:
        # the sidecar is written once the window is open and the session starts
        wait_for(lambda: (data / "sub-X01_ses-1_task-demo.json").exists(), 60.0)
        win = _xdotool(xserver, "search", "--name", "quadprobe").split()[0]
        _xdotool(xserver, "windowfocus", "--sync", win)  # no window manager: focus it directly
        time.sleep(0.5)
        geometry = _xdotool(xserver, "getwindowgeometry", win)
        origin = geometry.split("Position:")[1].split()[0].split(",")
        px, py = (
            int(origin[0]) + 960,
            int(origin[1]) + 540,
        )  # probe 'centre' is at image (960.5, 540.5)
        _xdotool(xserver, "key", "space")  # instructions
        # screenshots of the probe's pixel while the first trial's probe blinks
        samples = []
        start = time.time()
        while time.time() - start < 2.0:
            grab = ImageGrab.grab(bbox=(px, py, px + 1, py + 1), xdisplay=xserver)
            samples.append(grab.convert("L").getpixel((0, 0)))
            time.sleep(0.01)
        for k in range(3):
            time.sleep(1.5 if k else 0.5)  # blank and blinking probe
            _xdotool(xserver, "mousemove", "--window", win, "900", "500")
            _xdotool(xserver, "mousedown", "1")
            _xdotool(xserver, "mousemove", "--window", win, "960", "470")
            _xdotool(xserver, "mouseup", "1")
            _xdotool(xserver, "key", "Right")
            time.sleep(0.3)
            _xdotool(xserver, "key", "space")
            wait_for(lambda k=k: rows_on_disk() >= k + 1)
        time.sleep(0.5)
        _xdotool(xserver, "key", "space")  # end screen
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    from quadprobe.session.recording import read_session

    rows = read_session(tmp_path / "data" / "sub-X01_ses-1_task-demo.csv")
    assert_valid_session(tmp_path / "data" / "sub-X01_ses-1_task-demo.csv")
    assert [r.probe_id for r in rows] == ["centre", "A", "saddle_centre"]
    for r in rows:
        # the drag and the arrow key moved the gauge away from its fixed start (20, 0)
        assert (r.response_slant_deg, r.response_tilt_deg) != pytest.approx((20.0, 0.0), abs=0.5)
        assert r.rt_s > 0
    assert "session completed" in stdout
    # the probe (luminance 1: code 255) was seen both on and off over the egg (code below 245)
    print("SAMPLES", samples)
    assert any(v >= 250 for v in samples), samples
    assert any(v < 245 for v in samples if v != samples[0]) or any(v < 245 for v in samples), (
        samples
    )


def test_a_side_by_side_stereo_session_on_a_real_window(xserver, tmp_path: Path) -> None:
    """A mirror-stereoscope session: the probe blinks where each eye sees it, one in each half
    of the window, and keys drive the trials to recorded rows."""
    from quadprobe.session.recording import read_session

    exp_path, _, spots = _stereo_experiment(tmp_path, "side_by_side", ("quadprobe",) * 2)
    caption, x, y = spots[1]
    spots[1] = (caption, x + 960, y)  # the right eye's half of the window
    csv_path, seen = _run_stereo_session(xserver, exp_path, "X02", ["quadprobe"], spots)
    rows = read_session(csv_path)
    assert [r.probe_id for r in rows] == ["centre", "A", "saddle_centre"]
    assert_valid_session(csv_path, "stereo")
    # the probe (code 255) blinked at each eye's image of its point, 15 px apart in depth
    for k in range(2):
        assert any(v >= 250 for v in seen[k]) and any(v < 245 for v in seen[k]), (k, seen[k])


def _stereo_experiment(tmp_path: Path, mode: str, captions: tuple[str, str]):
    """The three-trial experiment in a stereo mode, and where the left and the right eye see
    the first probe's point (one spot per caption, the left eye's first)."""
    from quadprobe.stimuli.stereo import disparity

    text = _three_trial_experiment(tmp_path).read_text()
    text = text.replace("  background_luminance: 0.05\n",
                        f"  background_luminance: 0.05\n  stereo: {{mode: {mode}}}\n")  # fmt: skip
    if mode.startswith("side_by_side"):  # a pixel probe on the 960 px wide eye screen
        text = text.replace("pixel: [960, 540]", "pixel: [480, 540]")
    exp_path = tmp_path / f"{mode}.yaml"
    exp_path.write_text(text)
    exp, resolved = build_experiment(exp_path)
    centre = next(r for r in resolved if r.spec.id == "centre").point.point
    d = disparity(centre, exp.view_camera, exp.display.stereo.half_px)
    assert d.x_px > 10  # the two images of the probe lie 15 px apart
    return exp_path, d, [(captions[0], *d.left_xy), (captions[1], *d.right_xy)]


def _run_stereo_session(
    display: str,
    exp_path: Path,
    participant: str,
    windows: list[str],
    spots: list[tuple[str, float, float]],
):
    """Run a stereo experiment on `display`, driven by key events; sample the given window
    pixels (caption, x, y) during the first stimulus. Return the CSV and the samples."""
    tmp_path = exp_path.parent
    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": str(ROOT)}
    data = tmp_path / "data"
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant", participant,
         "--windowed", "--out-dir", str(data)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    csv_path = data / f"sub-{participant}_ses-1_task-demo.csv"

    def wait_for(condition, seconds: float = 30.0) -> None:
        deadline = time.time() + seconds
        while time.time() < deadline and not condition():
            time.sleep(0.05)

    seen: list[list[int]] = [[] for _ in spots]
    try:
        wait_for(lambda: csv_path.with_suffix(".json").exists(), 60.0)
        time.sleep(0.5)
        ids = {}
        for caption in windows:
            found = _xdotool(display, "search", "--name", f"^{caption}$").split()
            assert found, (caption, proc.poll())
            ids[caption] = found[0]
        origins = {}
        for caption, win in ids.items():
            geometry = _xdotool(display, "getwindowgeometry", win)
            x, y = geometry.split("Position:")[1].split()[0].split(",")
            origins[caption] = (int(x), int(y))
        _xdotool(display, "windowfocus", "--sync", ids[windows[0]])
        _xdotool(display, "key", "space")  # instructions
        start = time.time()
        while time.time() - start < 2.0:
            for k, (caption, x, y) in enumerate(spots):
                ox, oy = origins[caption]
                px, py = ox + int(x), oy + int(y)
                grab = ImageGrab.grab(bbox=(px, py, px + 1, py + 1), xdisplay=display)
                seen[k].append(grab.convert("L").getpixel((0, 0)))
            time.sleep(0.01)
        for k in range(3):
            time.sleep(1.5 if k else 0.5)
            _xdotool(display, "key", "Right")
            time.sleep(0.3)
            _xdotool(display, "key", "space")
            wait_for(
                lambda k=k: csv_path.exists() and csv_path.read_bytes().count(b"\n") - 1 >= k + 1
            )
        time.sleep(0.5)
        _xdotool(display, "key", "space")  # end screen
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    assert "session completed" in stdout
    return csv_path, seen


def test_a_two_window_stereo_session_shows_each_eye_in_its_own_window(
    wide_xserver, tmp_path: Path
) -> None:
    """Two windows (two screens of a haploscope, here side by side on one X screen): the probe
    blinks in each window where its eye sees it, and keys reach the session from either."""
    from quadprobe.session.recording import read_session

    captions = ("quadprobe left eye", "quadprobe right eye")
    exp_path, d, spots = _stereo_experiment(tmp_path, "two_windows", captions)
    csv_path, seen = _run_stereo_session(wide_xserver, exp_path, "X03", list(captions), spots)
    rows = read_session(csv_path)
    assert [r.probe_id for r in rows] == ["centre", "A", "saddle_centre"]
    assert_valid_session(csv_path, "stereo")
    assert rows[0].left_x_px == d.left_xy[0]
    for k in range(2):
        assert any(v >= 250 for v in seen[k]) and any(v < 245 for v in seen[k]), (k, seen[k])


def test_a_frame_sequential_session_alternates_the_eyes_on_a_real_window(
    xserver, tmp_path: Path
) -> None:
    """Shutter-glasses stereo on a real window: the probe shows at each eye's image of its
    point in turn, and the frame log gives every frame the eye of its refresh."""
    import csv
    import json

    from quadprobe.session.recording import read_session
    from quadprobe.session.windows import eye_of_refresh

    exp_path, _, spots = _stereo_experiment(tmp_path, "frame_sequential", ("quadprobe",) * 2)
    csv_path, seen = _run_stereo_session(xserver, exp_path, "X04", ["quadprobe"], spots)
    rows = read_session(csv_path)
    assert [r.probe_id for r in rows] == ["centre", "A", "saddle_centre"]
    with csv_path.with_name(csv_path.stem + "_frames.tsv").open() as f:
        frames = list(csv.DictReader(f, delimiter="\t"))
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    assert sidecar["starts"][-1]["stereo_output"] == "alternate frames"  # no quad buffers here
    refreshes = [int(r["refresh"]) for r in frames]
    assert refreshes == sorted(set(refreshes)) and refreshes[0] == 0  # later refreshes only
    assert all(r["eye"] == eye_of_refresh(int(r["refresh"]), "left") for r in frames)
    assert {r["eye"] for r in frames} == {"left", "right"}
    for k in range(2):  # the probe seen at each eye's image of it, at some frames
        assert any(v >= 250 for v in seen[k]) and any(v < 245 for v in seen[k]), (k, seen[k])


def test_a_session_that_requires_quad_buffers_refuses_a_display_without_them(
    xserver, tmp_path: Path
) -> None:
    """Xvfb's GL offers no quad-buffered configuration: `quad_buffer: required` stops the
    session before anything is written, saying why and what to do."""
    text = (
        _three_trial_experiment(tmp_path)
        .read_text()
        .replace(
            "  background_luminance: 0.05\n",
            "  background_luminance: 0.05\n  stereo: {mode: frame_sequential, quad_buffer: required}\n",
        )
    )
    exp_path = tmp_path / "quad.yaml"
    exp_path.write_text(text)
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant", "X05",
         "--windowed", "--out-dir", str(tmp_path / "data")],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "offers no quad-buffered stereo configuration" in proc.stderr
    assert "quad_buffer: auto" in proc.stderr
    assert not list((tmp_path / "data").glob("*.csv"))


def _moving_experiment(tmp_path: Path) -> Path:
    """The three-trial experiment with two-frame apparent motion: the egg turned -20 and +20
    degrees, each held 0.6 s, its probe blinking for 3 s."""
    text = _three_trial_experiment(tmp_path).read_text().replace(
        "        texture: {kind: none}\n",
        "        texture: {kind: none}\n        motion: {axis: y, waveform: triangle, "
        "amplitude_deg: 20, period_s: 1.2, phase_deg: 90, frames_per_cycle: 2}\n", 1,
    ).replace("duration_s: 0.6}", "duration_s: 3.0}")  # fmt: skip
    path = tmp_path / "moving.yaml"
    path.write_text(text)
    return path


def test_the_probe_moves_with_the_surface_on_a_real_window(xserver, tmp_path: Path) -> None:
    """Two-frame apparent motion (the egg turned -20 and +20 degrees, each held 0.6 s): the
    probe shows at both of its images, where the motion carries its point."""
    from quadprobe.session.recording import read_session

    exp_path = _moving_experiment(tmp_path)
    exp, resolved = build_experiment(exp_path)
    centre = next(r for r in resolved if r.spec.id == "centre").point.point
    motion = exp.scenes["egg"].surfaces[0].motion
    spots = []
    for t in (0.0, 0.6):  # the two held poses: +20, then -20 degrees
        x, y = exp.camera.project(motion.move_points(centre, t))
        spots.append(("quadprobe", float(x), float(y)))
    assert abs(spots[0][1] - spots[1][1]) > 20  # the two images lie far apart
    csv_path, seen = _run_stereo_session(xserver, exp_path, "X06", ["quadprobe"], spots)
    rows = read_session(csv_path)
    assert [r.probe_id for r in rows] == ["centre", "A", "saddle_centre"]
    assert rows[0].frames_shown > 0 and rows[0].worst_frame_ms is not None
    for k in range(2):  # the probe seen at each of its places, and not all the time
        assert any(v >= 250 for v in seen[k]) and any(v < 245 for v in seen[k]), (k, seen[k])


def test_escape_then_q_while_the_probe_blinks_quits_a_motion_session(xserver, tmp_path) -> None:
    """Escape pressed while a moving probe blinks (no input is read then), Q 0.7 s later: both
    reach the session in one batch at the gauge's first frame; the pause sees the Q and the
    session ends as quit (the Q was once lost: the pause read only new input)."""
    import json

    exp_path = _moving_experiment(tmp_path)
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    data = tmp_path / "data"
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant", "X09",
         "--windowed", "--out-dir", str(data)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    sidecar = data / "sub-X09_ses-1_task-demo.json"
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not sidecar.exists():
            time.sleep(0.05)
        win = _xdotool(xserver, "search", "--name", "quadprobe").split()[0]
        _xdotool(xserver, "windowfocus", "--sync", win)
        time.sleep(0.5)
        _xdotool(xserver, "key", "space")  # the instructions
        time.sleep(0.8)  # the blank, then the blinking probe of a moving egg (3 s)
        _xdotool(xserver, "key", "Escape")
        time.sleep(0.7)
        _xdotool(xserver, "key", "q")
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    assert json.loads(sidecar.read_text())["status"] == "quit", stdout
    assert "session ended by the observer: 0 trial(s) recorded now" in stdout


def test_moving_frames_paced_at_60_hz_on_a_real_window() -> None:
    """The egg rocking for 300 frames at 1920 x 1080 on the lab window under Xvfb (no vsync), its
    swaps paced at 60 Hz: every stimulus frame is rendered live and counted, and the pacing
    holds frames back to the refresh, never faster. Only bounds that a busy machine cannot
    break are asserted (load makes frames later, not earlier); how close to 60 Hz the frames
    come, and how many are late, is `quadprobe bench --study motion`'s (1000 frames)."""
    from quadprobe.benchmarks.labwindow import PacedRun, run_paced_session

    run = run_paced_session(300)
    assert isinstance(run, PacedRun), run
    # the probe blinks for 5 s (300 frames at 60 Hz): however slow the frames come, that many
    # seconds over the slowest interval were shown (a loaded machine shows fewer than 300)
    assert run.frames_shown >= 5.0 / (run.intervals_ms["max"] / 1000.0) - 1
    assert run.render_ms["n"] == run.frames_shown  # every frame of the trial rendered live
    assert 0 < run.render_ms["median"] <= run.render_ms["max"]
    assert run.worst_frame_ms == pytest.approx(run.render_ms["max"], abs=1e-3)
    assert 0 <= run.frames_dropped < run.frames_shown
    # unpaced, Xvfb swaps as fast as frames render; paced, no interval is shorter than the
    # refresh but for the timer's jitter (0.5 ms, well above a sleep's wake-up error here)
    assert run.intervals_ms["median"] > 1000 / 60 - 0.5, run.intervals_ms
    assert 0 < run.refresh_hz < 60.0 + 1.0, run.refresh_hz


def _answer_by_keys(xserver, exp: Path, participant: str, csv_path: Path, keys, pause_s: float):
    """Run a session of `exp` on a real window and answer each trial with the next of `keys`
    after `pause_s`; return the finished process's stdout, asserting a clean exit."""
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "run", str(exp), "--participant", participant,
         "--windowed", "--out-dir", str(csv_path.parent)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip

    def rows_on_disk() -> int:
        return csv_path.read_bytes().count(b"\n") - 1 if csv_path.exists() else -1

    def wait_for(condition, seconds: float = 30.0) -> None:
        deadline = time.time() + seconds
        while time.time() < deadline and not condition():
            time.sleep(0.05)

    try:
        wait_for(lambda: csv_path.with_suffix(".json").exists(), 90.0)
        win = _xdotool(xserver, "search", "--name", "quadprobe").split()[0]
        _xdotool(xserver, "windowfocus", "--sync", win)
        time.sleep(0.5)
        _xdotool(xserver, "key", "space")  # instructions
        for k, key in enumerate(keys):
            time.sleep(pause_s)  # the trial's screens before its question
            _xdotool(xserver, "key", key)
            wait_for(lambda k=k: rows_on_disk() >= k + 1)
        time.sleep(0.5)
        _xdotool(xserver, "key", "space")  # end screen
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    assert "session completed" in stdout
    return stdout


def test_a_depth_pairs_session_answered_with_letter_and_keypad_keys(xserver, tmp_path) -> None:
    """The depth_pairs task on the lab window: each trial answered by a real key press, A on
    the letter key, then 2 on the keypad; the rows hold those answers."""
    text = (ROOT / "experiments" / "depth_pairs.yaml").read_text()
    start, end = text.index("probes:"), text.index("# `pairs")
    text = text[:start] + (
        "probes:\n  - {id: c, scene: egg, pixel: [960, 540]}\n"
        "  - {id: l, scene: egg, pixel: [860, 540]}\n"
    ) + text[end:]  # fmt: skip
    text = text.replace("practice_trials: 4", "practice_trials: 0")
    exp = tmp_path / "pairs.yaml"
    exp.write_text(text)
    csv_path = tmp_path / "data" / "sub-K01_ses-1_task-depthpairs.csv"
    _answer_by_keys(xserver, exp, "K01", csv_path, ("a", "KP_2"), 1.8)
    from quadprobe.session.recording import read_session

    assert_valid_session(csv_path, "depth_pairs")
    rows = read_session(csv_path)
    assert [r.response_closer for r in rows] == ["a", "b"]
    assert {(r.probe_a_id, r.probe_b_id) for r in rows} == {("c", "l"), ("l", "c")}
    assert all(r.rt_s > 0 for r in rows)


def test_a_slant_2afc_session_answered_on_a_real_window(xserver, tmp_path) -> None:
    """slant_2afc on the lab window: two patches in turn, then the question; each trial
    answered by a real key, 1 then 2 (main keys), 2 then 1 on the keypad."""
    text = (ROOT / "experiments" / "slant.yaml").read_text()
    start, end = text.index("  - id: slant50"), text.index("design:")
    text = text[:start] + text[end:]  # one standard
    text = text.replace("practice_trials: 4", "practice_trials: 0").replace(
        "min_deg: -12, max_deg: 12, step_deg: 1.5, procedures: 2, trials_per_procedure: 40,\n"
        "               catch_trials: 4, interval_s: 0.8, gap_s: 0.4",
        "min_deg: -3, max_deg: 3, step_deg: 1.5, procedures: 1, trials_per_procedure: 4,\n"
        "               catch_trials: 0, interval_s: 0.3, gap_s: 0.2",
    )
    assert "trials_per_procedure: 4," in text
    exp = tmp_path / "slant.yaml"
    exp.write_text(text)
    csv_path = tmp_path / "data" / "sub-K02_ses-1_task-slant.csv"
    _answer_by_keys(xserver, exp, "K02", csv_path, ("1", "2", "KP_2", "KP_1"), 1.6)
    from quadprobe.session.recording import read_session

    assert_valid_session(csv_path, "slant_2afc")
    rows = read_session(csv_path)
    assert [r.response_interval for r in rows] == [1, 2, 2, 1]
    assert [r.procedure_trial for r in rows] == [0, 1, 2, 3]


def test_a_windowed_session_larger_than_the_screen_is_warned_of(xserver, tmp_path: Path) -> None:
    """`--windowed` (which the resolution-mismatch error recommends) opened a 2560 x 1440 window
    on a 1920 x 1080 screen without a word."""
    text = (ROOT / "experiments" / "demo.yaml").read_text()
    text = text.replace("resolution_px: [1920, 1080]", "resolution_px: [2560, 1440]").replace(
        "size_cm: [52.7, 29.6]", "size_cm: [70.27, 39.47]"
    )
    text = text.replace("[960, 540]", "[1280, 720]").replace("[880, 460]", "[1200, 640]")
    exp_path = tmp_path / "big.yaml"
    exp_path.write_text(text)
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant", "X09",
         "--windowed", "--out-dir", str(tmp_path / "data")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()  # the window is open when its warning is written
    finally:
        proc.kill()
        proc.communicate()
    assert line.startswith(
        "warning: the window is 2560 x 1440 px, larger than screen 0 (1920 x 1080): part of "
        "the stimulus is off the screen"
    ), line


def test_the_shape_scale_on_a_real_window_takes_the_mouse_and_the_keys(xserver, tmp_path) -> None:
    """shape_setting on a real window: a drag of the mouse moves the marker by its pixels over
    the scale's width, Right by 0.05, Enter confirms. The start is the seed's, so the expected
    setting is known; the key's step lands on the 0.01 grid, hence the tolerance of half that."""
    from quadprobe.session.recording import read_session
    from quadprobe.session.runner import plan_session
    from quadprobe.tasks.shape_setting import Scale, start_value

    text = (ROOT / "experiments" / "shape_setting.yaml").read_text()
    text = text[: text.index("probes:")] + (
        "probes:\n"
        "  - {id: top, scene: egg, pixel: [960, 500]}\n"
        "  - {id: side, scene: egg, pixel: [1040, 560]}\n"
        "design: {task: shape_setting, order: sequential, practice_trials: 0}\n"
        "trial:\n  blank_s: 0.1\n  probe: {blink_hz: 2.0, radius_px: 4, duration_s: 0.5}\n"
        "output: {dir: data}\n"
    )
    exp_path = tmp_path / "scale.yaml"
    exp_path.write_text(text)
    plan = plan_session(exp_path, participant="X02", session=1, out_dir=str(tmp_path / "data"))
    scale = Scale(plan.exp.camera.width, plan.exp.camera.height)
    starts = [start_value(plan.seed, t.index) for t in plan.trials]
    moves = [-115 if s > 0 else 115 for s in starts]  # towards the middle: no clipping
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant", "X02",
         "--windowed", "--out-dir", str(tmp_path / "data")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    csv_path = plan.csv_path
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not csv_path.with_suffix(".json").exists():
            time.sleep(0.05)
        win = _xdotool(xserver, "search", "--name", "quadprobe").split()[0]
        _xdotool(xserver, "windowfocus", "--sync", win)
        time.sleep(0.5)
        _xdotool(xserver, "key", "space")  # instructions
        for k, dx in enumerate(moves):
            time.sleep(1.2)  # the blank and the blinking probe: then the scale
            _xdotool(xserver, "mousemove", "--window", win, "800", "700")
            _xdotool(xserver, "mousedown", "1")
            _xdotool(xserver, "mousemove", "--window", win, str(800 + dx), "700")
            _xdotool(xserver, "mouseup", "1")
            _xdotool(xserver, "key", "Right")
            time.sleep(0.3)
            _xdotool(xserver, "key", "Return")
            deadline = time.time() + 30
            while time.time() < deadline and (
                not csv_path.exists() or csv_path.read_bytes().count(b"\n") < k + 2
            ):
                time.sleep(0.05)
        time.sleep(0.5)
        _xdotool(xserver, "key", "space")  # end screen
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    assert "session completed" in stdout
    assert_valid_session(csv_path, "shape_setting")
    rows = read_session(csv_path)
    assert [r.probe_id for r in rows] == ["top", "side"]
    for r, start, dx in zip(rows, starts, moves, strict=True):
        assert r.initial_shape_index == start
        want = start + dx * scale.per_px() + 0.05
        assert r.response_shape_index == pytest.approx(want, abs=0.0051)
        assert r.shape_index_error == pytest.approx(r.response_shape_index - r.shape_index)


def _window_box(xserver: str, name: str) -> tuple[int, int, int, int]:
    """The position and size of the first window of that name on the X server."""
    win = _xdotool(xserver, "search", "--name", name).split()[0]
    geometry = _xdotool(xserver, "getwindowgeometry", win)
    x0, y0 = (int(v) for v in geometry.split("Position:")[1].split()[0].split(","))
    w, h = (int(v) for v in geometry.split("Geometry:")[1].split()[0].split("x"))
    return x0, y0, w, h


def _patch_pixels(xserver: str, child: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Run a child that opens a 640 x 360 patch window and prints 'shown'; return the screen's
    pixels at the patch's centre and near the window's corner, as X scans them out."""
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", child], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "shown"
        x0, y0, _, _ = _window_box(xserver, "quadprobe calibration")
        centre = ImageGrab.grab(bbox=(x0 + 320, y0 + 180, x0 + 321, y0 + 181), xdisplay=xserver)
        corner = ImageGrab.grab(bbox=(x0 + 10, y0 + 10, x0 + 11, y0 + 11), xdisplay=xserver)
    finally:
        _, err = proc.communicate(input="\n", timeout=30)
    assert proc.returncode == 0, err[-2000:]
    return centre.convert("RGB").getpixel((0, 0)), corner.convert("RGB").getpixel((0, 0))


def test_calibration_patches_on_a_real_window_are_the_codes_asked_for(xserver, tmp_path) -> None:
    """The patch window, in a child process on Xvfb: the screen's pixels at the patch's centre
    are its codes, those outside the background's."""
    child = (
        "import sys, time\n"
        "from quadprobe.calibration.window import PatchWindow\n"
        "w = PatchWindow(windowed=True, size=(640, 360), background=40)\n"
        "w.show((200, 100, 17))\n"
        "print('shown', flush=True)\n"
        "sys.stdin.readline()\n"
        "w.close()\n"
    )
    centre, corner = _patch_pixels(xserver, child)
    assert centre == (200, 100, 17)
    assert corner == (40, 40, 40)


def _output_experiment(tmp_path: Path, output: str) -> Path:
    text = (
        (ROOT / "experiments" / "demo.yaml")
        .read_text()
        .replace(
            "  background_luminance: 0.05\n", f"  background_luminance: 0.05\n  output: {output}\n"
        )
    )
    path = tmp_path / "output.yaml"
    path.write_text(text)
    return path


_OUTPUT_CHILD = (
    "import sys\n"
    "from pathlib import Path\n"
    "import numpy as np\n"
    "from quadprobe.config import build_experiment\n"
    "from quadprobe.session.machine import FrameSpec\n"
    "from quadprobe.session.windows import PygletWindow, colour_bits\n"
    "from quadprobe.stimuli.gl.output import read_rgb\n"
    "exp, _ = build_experiment(Path(sys.argv[1]), resolve=False)\n"
    "d = exp.display\n"
    "lab = PygletWindow(scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,\n"
    "                   background_luminance=d.background_luminance, probe_luminance=1.0,\n"
    "                   dither=False, windowed=True, output=d.output, measure_frames=2)\n"
    "lab.prepare('egg')\n"
    "frame = FrameSpec(scene_id='egg', phase='stimulus')\n"
    "with lab.ctx:\n"
    "    lab.composer.compose(frame, lab.ctx.screen)\n"
    "    np.save(sys.argv[2], read_rgb(lab.ctx.screen, d.output))\n"
    "    print('bits', colour_bits(lab.ctx)[0], flush=True)\n"
    "lab.draw(frame)\n"
    "print('shown', flush=True)\n"
    "sys.stdin.readline()\n"
    "lab.close()\n"
)


def _formatted_reference(exp) -> np.ndarray:
    """The egg's frame as the output's formatter should write it: the kernel's drive values
    (headless), through the NumPy reference encoder."""
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.output import output_encoding

    fmt = exp.display.output
    scene = exp.scenes["egg"]
    precision, _ = choose_precision(scene, exp.camera)
    context = open_context("egl")
    try:
        drive = GLRenderer(context.ctx).drive(scene, exp.camera,
                                              output_encoding(exp.encoding, fmt),
                                              precision=precision)  # fmt: skip
    finally:
        context.release()
    return fmt.encode(drive)


def test_a_mono_plus_plus_frame_on_a_real_window_is_what_the_device_reads(xserver,
                                                                          tmp_path) -> None:  # fmt: skip
    """display.output mono++ on the lab window: the pixels X scans out (grabbed from the X
    server) are the reference encoder's bytes of the kernel's drive values, every one."""
    exp_path = _output_experiment(tmp_path, "{mode: mono++}")
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", _OUTPUT_CHILD, str(exp_path),
                             str(tmp_path / "back.npy")], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().split() == ["bits", "8"], proc.stderr
        assert proc.stdout.readline().strip() == "shown"
        x0, y0, _, _ = _window_box(xserver, "quadprobe")
        grab = ImageGrab.grab(bbox=(x0, y0, x0 + 1920, y0 + 1080), xdisplay=xserver)
        shown = np.asarray(grab.convert("RGB"), dtype=np.int64)
    finally:
        _, err = proc.communicate(input="\n", timeout=60)
    assert proc.returncode == 0, err[-2000:]
    exp, _ = build_experiment(exp_path, resolve=False)
    want = _formatted_reference(exp)
    assert np.array_equal(shown, want)
    assert np.array_equal(np.load(tmp_path / "back.npy"), want)
    assert len(np.unique(want[..., 1])) > 200  # the low byte is in use: beyond 8 bits


def test_an_rgb10_frame_on_a_ten_bit_window(tmp_path) -> None:
    """On an X server of depth 30 the window gets 10 bits per channel and its frame holds the
    kernel's drive values rounded to 1023 levels; at depth 24 `run` refuses, saying why."""
    proc30, display30 = _start_xvfb("1920x1080", depth=30)
    try:
        exp_path = _output_experiment(tmp_path, "{mode: rgb10}")
        env = {**os.environ, "DISPLAY": display30, "PYTHONPATH": str(ROOT)}
        child = subprocess.run([sys.executable, "-c", _OUTPUT_CHILD, str(exp_path),
                                str(tmp_path / "back.npy")], env=env, input="\n",
                               capture_output=True, text=True, timeout=180)  # fmt: skip
    finally:
        proc30.terminate()
        proc30.wait(timeout=10)
    assert child.returncode == 0, child.stderr[-2000:]
    assert child.stdout.split()[:2] == ["bits", "10"]
    exp, _ = build_experiment(exp_path, resolve=False)
    got = np.load(tmp_path / "back.npy")
    want = _formatted_reference(exp)
    assert np.array_equal(got, want)
    assert got.max() > 255  # levels only 10 bits can hold


def test_rgb10_on_an_eight_bit_display_is_refused(xserver, tmp_path: Path) -> None:
    exp_path = _output_experiment(tmp_path, "{mode: rgb10}")
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "quadprobe", "run", str(exp_path), "--participant", "X06",
         "--windowed", "--out-dir", str(tmp_path / "data")],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "10 bits per colour channel" in proc.stderr and "depth 30" in proc.stderr
    assert not list((tmp_path / "data").glob("*.csv"))


def test_check_output_on_the_lab_displays_gl(xserver) -> None:
    """`check-output` with a window's context (the lab's GL, here Xvfb's): Mono++ exact on
    every level; rgb10 on an 8-bit display refused, saying why."""
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    demo = str(ROOT / "experiments" / "demo.yaml")
    done = subprocess.run([sys.executable, "-m", "quadprobe", "check-output", demo, "--output",
                           "mono++"], env=env, capture_output=True, text=True, timeout=180)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "mono++: exact" in done.stdout and "| ramp at (1, 1) | 65,536 | 0 |" in done.stdout
    deep = subprocess.run([sys.executable, "-m", "quadprobe", "check-output", demo, "--output",
                           "rgb10"], env=env, capture_output=True, text=True, timeout=180)  # fmt: skip
    assert deep.returncode == 2 and "depth 30" in deep.stderr


def test_calibration_patches_through_mono_plus_plus_on_a_real_window(xserver, tmp_path) -> None:
    """`calibrate --output mono++`'s patch window: the screen's pixel at the patch's centre
    holds the level's high byte in red and low byte in green (blue 0), the background its own
    level's: what a Bits# in Mono++ reads."""
    child = (
        "import sys\n"
        "from quadprobe.calibration.window import PatchWindow\n"
        "from quadprobe.stimuli.output import OutputFormat\n"
        "w = PatchWindow(windowed=True, size=(640, 360), background=40,\n"
        "                output=OutputFormat('mono++'))\n"
        "w.show_drive(12345 / 65535)\n"
        "print('shown', flush=True)\n"
        "sys.stdin.readline()\n"
        "w.close()\n"
    )
    centre, corner = _patch_pixels(xserver, child)
    assert centre == (12345 >> 8, 12345 & 255, 0)
    assert corner == (40, 40, 0)  # 40 x 257 = 10280


@pytest.mark.parametrize("output", ["rgb8", "mono++"])
def test_a_calibration_on_a_real_window_with_a_meter_watching_its_pixels(xserver, tmp_path,
                                                                         output) -> None:  # fmt: skip
    """`quadprobe calibrate --meter ls100` end to end on the lab path: the patch window on Xvfb
    (a child process, as in the lab), the LS-100's dialect on a pseudo-terminal, and behind it
    a display model whose meter reads the patch's pixels from the X server at each MES (Mono++:
    decoded as a Bits# reads them, onto its 14-bit DAC). The validation holds 0.5 % RMS."""
    from quadprobe.meters.emulator import DisplayModel, EmulatedMeter
    from quadprobe.stimuli.output import TYPICAL_DAC_BITS, OutputFormat, device_levels

    fmt = OutputFormat(output)  # type: ignore[arg-type]
    where: dict[str, int] = {}

    def grab() -> tuple[float, float, float]:
        if "x" not in where:
            x0, y0, w, h = _window_box(xserver, "quadprobe calibration")
            where.update(x=x0 + w // 2, y=y0 + h // 2)  # the patch's centre
        x, y = where["x"], where["y"]
        pixel = ImageGrab.grab(bbox=(x, y, x + 1, y + 1), xdisplay=xserver).convert("RGB")
        levels = device_levels(np.array([[pixel.getpixel((0, 0))]]), fmt)
        return tuple(float(v) for v in levels[0, 0])  # type: ignore[return-value]

    model = DisplayModel(gamma=(2.2,) * 3, noise_rel=0.002, noise_abs_cd_m2=0.002,
                         dac_bits=TYPICAL_DAC_BITS[fmt.mode], seed=5, watch=grab)  # fmt: skip
    env = {**os.environ, "DISPLAY": xserver, "PYTHONPATH": str(ROOT)}
    with EmulatedMeter(model) as meter:
        done = subprocess.run(
            [sys.executable, "-m", "quadprobe", "calibrate", "--meter", "ls100", "--port",
             meter.port, "--out", str(tmp_path / "cal"), "--windowed", "--settle-s", "0",
             "--warmup-max-s", "0", "--levels", "17", "--output", output],
            env=env, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    record = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert record["validation"]["levels"] == 33
    assert record["validation"]["rms_percent_of_max"] <= 0.5, record["validation"]
    assert sum(c.startswith("MES") for c in meter.commands) >= 33 + 17 + 2
