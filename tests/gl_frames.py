"""Helpers for tests that compare what the session window draws with the kernel's own image."""

from __future__ import annotations

import numpy as np

from quadprobe.config import Experiment
from quadprobe.session.compositor import FrameComposer
from quadprobe.session.windows import HeadlessWindow
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.scene import Scene


def headless_window(ctx, exp: Experiment) -> tuple[FrameComposer, HeadlessWindow]:
    """A monocular composer for the experiment's scenes and a headless window drawing with it."""
    composer = FrameComposer(ctx, scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                             background_luminance=0.05, probe_luminance=1.0,
                             dither=exp.display.dither)  # fmt: skip
    return composer, HeadlessWindow(60.0, composer=composer)


def shown(window: HeadlessWindow, exp: Experiment) -> np.ndarray:
    """The last frame the window drew, as code values, row 0 at the top."""
    w, h = exp.camera.width, exp.camera.height
    return np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]


def kernel_image(ctx, scene: Scene, exp: Experiment) -> np.ndarray:
    """The scene's display image from the GLSL kernel, at the precision `auto` picks."""
    precision, _ = choose_precision(scene, exp.camera)
    return GLRenderer(ctx).image(scene, exp.camera, exp.encoding, precision=precision).codes
