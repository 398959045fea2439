"""The lab-display path: a real pyglet window on an X server (Xvfb), drawn by the GLSL renderer.

The window runs in a child process, as a session does: a GLX context created and destroyed in
the test process would disturb the headless contexts the other tests share.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.config import build_experiment
from stimuli.gl.context import open_context
from stimuli.gl.renderer import GLRenderer

pytestmark = pytest.mark.gl
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def xserver():
    """Start Xvfb on a free display number (the system package xvfb provides it)."""
    binary = shutil.which("Xvfb")
    assert binary, "Xvfb is not installed: apt-get install xvfb (make test installs it as root)"
    number = next(
        n for n in range(90, 140)
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists()
    )  # fmt: skip
    proc = subprocess.Popen([binary, f":{number}", "-screen", "0", "1920x1080x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    for _ in range(200):
        if Path(f"/tmp/.X11-unix/X{number}").exists():
            break
        time.sleep(0.05)
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def draw_in_window(out: str) -> None:
    """Child process: render the demo egg with a window's context, blit it, read the window."""
    import pyglet

    from stimuli.gl.context import pyglet_config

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
    window.flip()
    window.close()
    np.savez(
        out,
        frame=frame.codes,
        shown=shown,
        error=np.array(error),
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
