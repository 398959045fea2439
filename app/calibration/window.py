"""The calibration's patches in the lab window: a central square at the codes asked for, on a
background of one code, full screen with vsync (or windowed for a test run).

A patch is drawn by clearing the back buffer to the background and a scissored square to the
patch's codes (exact 8-bit values: a clear colour of c / 255 is stored as c), then swapped in
twice, so that it is on the screen when `show` returns; `settle_s` more of waiting is the
calibration's own.
"""

from __future__ import annotations

import time
from typing import Any


class PatchWindow:
    """A pyglet window showing calibration patches (module docstring). `fraction` is the
    patch's side over the screen's height; `background` the code around it."""

    def __init__(
        self, *, screen: int = 0, windowed: bool = False, size: tuple[int, int] = (1920, 1080),
        fraction: float = 0.3, background: int = 0,
    ) -> None:  # fmt: skip
        import pyglet

        from quadprobe.stimuli.gl.context import open_context, pyglet_config

        if not 0.02 <= fraction <= 1.0:
            raise ValueError(f"patch fraction {fraction}: from 0.02 to 1")
        if not 0 <= background <= 255:
            raise ValueError(f"background code {background}: from 0 to 255")
        screens = pyglet.display.get_display().get_screens()
        if not 0 <= screen < len(screens):
            raise RuntimeError(f"--screen {screen}: this display has {len(screens)} screen(s)")
        config = pyglet_config()
        if windowed:
            self.window: Any = pyglet.window.Window(*size, config=config, vsync=True,
                                                    caption="quadprobe calibration")  # fmt: skip
        else:
            self.window = pyglet.window.Window(fullscreen=True, screen=screens[screen],
                                               config=config, vsync=True,
                                               caption="quadprobe calibration")  # fmt: skip
        self.window.set_mouse_visible(False)
        self.context = open_context("window")
        self.ctx = self.context.ctx
        self.background = background
        w, h = self.window.get_framebuffer_size()
        side = round(fraction * h)
        self.rect = ((w - side) // 2, (h - side) // 2, side, side)
        self._start = time.monotonic()

    def show(self, rgb: tuple[int, int, int]) -> None:
        b = self.background / 255.0
        for _ in range(2):  # into both buffers: on the screen after the second swap
            self.window.dispatch_events()
            self.ctx.screen.use()
            self.ctx.scissor = None
            self.ctx.clear(b, b, b, 1.0)
            self.ctx.scissor = self.rect
            self.ctx.clear(rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0, 1.0)
            self.ctx.scissor = None
            self.window.flip()

    def wait(self, seconds: float) -> None:
        end = time.monotonic() + max(0.0, seconds)
        while (left := end - time.monotonic()) > 0:
            self.window.dispatch_events()
            time.sleep(min(left, 0.05))

    def clock(self) -> float:
        return time.monotonic() - self._start

    def close(self) -> None:
        self.context.release()
        self.window.close()
