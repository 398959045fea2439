"""The calibration's patches in the lab window: a central square at the codes asked for, on a
background of one code, full screen with vsync (or windowed for a test run).

A patch is drawn by clearing the back buffer to the background and a scissored square to the
patch's codes (exact 8-bit values: a clear colour of c / 255 is stored as c), then swapped in
twice, so that it is on the screen when `show` returns; `settle_s` more of waiting is the
calibration's own. Through an output beyond 8 bits (`output`) the two clears are drive values
in a float32 frame, formatted onto the window as a session's frames are (Mono++ bytes for a
Bits#, pairs of columns for Color++...); for bits++ the patch is index 1 of an identity CLUT
whose entry 1 holds the patch's level.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from quadprobe.stimuli.output import OutputFormat, quantize


class PatchWindow:
    """A pyglet window showing calibration patches (module docstring). `fraction` is the
    patch's side over the screen's height; `background` the code around it."""

    def __init__(
        self, *, screen: int = 0, windowed: bool = False, size: tuple[int, int] = (1920, 1080),
        fraction: float = 0.3, background: int = 0, output: OutputFormat | None = None,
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
        self.output = output if output is not None else OutputFormat()
        config = pyglet_config(deep=self.output.framebuffer_bits == 10)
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
        self.formatter: Any = None
        if self.output.formatted:
            from quadprobe.stimuli.gl.output import OutputFormatter, drive_texture

            self.formatter = OutputFormatter(self.ctx, self.output)
            self.drive = self.ctx.framebuffer(color_attachments=[drive_texture(self.ctx, (w, h))])

    def show(self, rgb: tuple[int, int, int]) -> None:
        if self.formatter is not None:
            if len(set(rgb)) != 1:
                raise ValueError("an output beyond 8 bits draws grey patches only")
            self.show_drive(rgb[0] / 255.0)
            return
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

    def show_drive(self, drive: float) -> None:
        """Show a grey patch at a drive value, through the output's formatter."""
        if self.formatter is None:
            raise ValueError("drive values beyond 8 bits need an output beyond 8 bits")
        b, v = self.background / 255.0, float(drive)
        if self.output.mode == "bits++":  # identity CLUT but for the patch's own index
            clut = np.arange(256) * 257
            index = 1 if self.background != 1 else 2
            clut[index] = int(quantize(np.array([v]), 65535)[0])
            self.formatter.set_clut(clut)
            v = index / 255.0
        for _ in range(2):  # into both buffers: on the screen after the second swap
            self.window.dispatch_events()
            self.drive.use()
            whole = (0, 0, *self.drive.size)
            self.drive.scissor = whole
            self.drive.clear(b, b, b, 1.0)
            self.drive.scissor = self.rect
            self.drive.clear(v, v, v, 1.0)
            self.drive.scissor = whole
            self.formatter.draw(self.drive.color_attachments[0], self.ctx.screen)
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
