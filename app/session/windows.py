"""Session windows: the lab display (`PygletWindow`) and its headless twin (`HeadlessWindow`).

Both follow `quadprobe.session.machine.SessionWindow` and compose frames the same way
(`quadprobe.session.compositor.FrameComposer`: the stimulus rendered off screen before onset,
blitted, with the probe, the gauge or a text page drawn over it through the display's LUT).
The lab window is a pyglet window with vsync whose refresh is measured at start; its keys and
mouse drags become session events. The headless window keeps a virtual clock that advances one
refresh interval per frame (so a simulated session runs faster than real time while still
counting frames), draws off screen when given a composer, and takes its input from an event
source: a callable that sees each frame, such as the simulated observer's driver, or a queue.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from quadprobe.session.compositor import FrameComposer, frame_content
from quadprobe.session.gauge import Marks
from quadprobe.session.machine import Event, FrameSpec
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.gl.output import output_framebuffer, read_rgb
from quadprobe.stimuli.output import OutputFormat
from quadprobe.stimuli.scene import Scene, resample_kind
from quadprobe.stimuli.stereo import (
    EYES,
    ONE_EYE_AT_A_TIME,
    Eye,
)

if TYPE_CHECKING:
    import moderngl
    import numpy as np
    from numpy.typing import NDArray

    from quadprobe.config.domain import StereoSpec


def stereo_output(mode: str | None, *, quad_buffered: bool = False) -> str | None:
    """Return how a stereo window shows the eyes (the sidecar's `stereo_output`), None for a
    monocular one."""
    if mode is None:
        return None
    if mode == "frame_sequential":
        return "quad-buffered" if quad_buffered else "alternate frames"
    return "two windows" if mode == "two_windows" else "one composed frame a refresh"


def eye_of_refresh(refresh: int, first: str) -> Eye:
    """Return the eye a frame-sequential display shows at a refresh: `first` on even ones.

    Shutter glasses alternate at every refresh, so the eye follows the refresh's number (counted
    from the session's first frame), not the number of frames drawn: after a dropped frame the
    next image still goes to the eye whose shutter is open.
    """
    if refresh < 0:
        raise ValueError("a refresh is counted from 0")
    other = "right" if first == "left" else "left"
    return first if refresh % 2 == 0 else other  # type: ignore[return-value]


class VirtualClock:
    """A session clock that moves only when told to."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start

    def now(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


class HeadlessWindow:
    """A window without a display: frames advance a virtual clock; input comes from a source.

    Given a `FrameComposer` (on a headless EGL or OSMesa context) it draws every frame off
    screen, exactly as the lab window would; without one it only keeps the clock. Each frame
    takes one refresh, so in frame-sequential stereo frame n shows `eye_of_refresh(n)`
    (`last_eye` says which, drawn or not: without a composer, `stereo` gives the mode); with
    two windows each eye has its own off-screen target.
    """

    def __init__(
        self,
        refresh_hz: float,
        *,
        source: Callable[[FrameSpec], list[Event]] | None = None,
        composer: FrameComposer | None = None,
        stereo: StereoSpec | None = None,
    ) -> None:
        self.refresh_hz = refresh_hz
        self.clock = VirtualClock()
        self.source = source
        self.queue: list[Event] = []
        self.composer = composer
        st = composer.stereo if composer is not None else stereo
        self.stereo_mode = st.mode if st is not None else None
        self.first: Eye = st.first if st is not None else "left"
        #: the eye the last frame showed (frame-sequential stereo), else None (both or mono)
        self.last_eye: Eye | None = None
        self.last_refresh: int | None = None
        #: a moving scene's last frame: its render and overlay, wall time (ms)
        self.last_render_ms: float | None = None
        self.refreshes = 0  # refreshes shown: every headless frame takes one
        #: how the eyes reach the (simulated) observer, None when monocular
        self.stereo_output = stereo_output(self.stereo_mode)
        self._target: moderngl.Framebuffer | None = None
        #: one target per eye in two-window stereo (`_target` is then the first window's)
        self._targets: dict[Eye, moderngl.Framebuffer] = {}
        if composer is not None:
            with composer.ctx:
                if self.stereo_mode == "two_windows":
                    self._targets = {e: self._make_target(composer) for e in EYES}
                    self._target = self._targets[self.first]
                else:
                    self._target = self._make_target(composer)
        self._frame = FrameSpec()
        self._drawn: tuple[object, ...] | None = None  # what the target holds now
        self.frames: list[FrameSpec] = []
        self.keep_frames = False
        self.composed = 0  # frames actually drawn (a frame equal to the last is not redrawn)

    @staticmethod
    def _make_target(composer: FrameComposer) -> moderngl.Framebuffer:
        """The off-screen window: RGBA8, or as the output's window has (10 bits for rgb10)."""
        if composer.output.formatted:
            return output_framebuffer(composer.ctx, composer.output, composer.size)
        return composer.ctx.simple_framebuffer(composer.size, components=4)

    def prepare(
        self, scene_id: str, dot_seeds: tuple[int, ...] | None = None, time_s: float | None = None
    ) -> None:
        """Render a scene's stimulus once (when drawing); see `FrameComposer.prepare`."""
        if self.composer is not None:
            with self.composer.ctx:
                self.composer.prepare(scene_id, dot_seeds, time_s)

    def draw(self, frame: FrameSpec) -> float:
        """Draw (when given a composer) and return the frame's time; the clock moves on.

        The off-screen target keeps its pixels between frames (unlike a window's back buffer
        after a swap), so a frame that shows exactly what the last one showed is not drawn
        again: the target already holds it.
        """
        self._frame = frame
        if self.keep_frames:
            self.frames.append(frame)
        eye: Eye | None = None
        if self.stereo_mode == "frame_sequential":
            eye = eye_of_refresh(self.refreshes, self.first)
        self.last_eye = eye
        self.last_refresh = self.refreshes
        self.last_render_ms = None
        if self.composer is not None and self._target is not None:
            shown = (frame_content(frame), eye)
            if shown != self._drawn:
                start = time.perf_counter()
                with self.composer.ctx:
                    if self._targets:  # two windows: each eye on its own
                        for e, target in self._targets.items():
                            self.composer.compose(frame, target, e)
                    else:
                        self.composer.compose(frame, self._target, eye)
                    if frame.time_s is not None:  # a moving scene: its frame, finished
                        self.composer.ctx.finish()
                        self.last_render_ms = (time.perf_counter() - start) * 1000.0
                self._drawn = shown
                self.composed += 1
        self.refreshes += 1
        t = self.clock.now()
        self.clock.advance(1.0 / self.refresh_hz)
        return t

    @property
    def stimulus_sources(self) -> dict[str, str]:
        """Return, per scene shown, where its image came from (see `FrameComposer.prepare`)."""
        return {} if self.composer is None else dict(self.composer.source)

    def read(self, eye: Eye | None = None) -> bytes:
        """Return the last drawn frame's red channel (rows bottom-up), when drawing; with two
        windows, that of the given eye's window (default: the first window's)."""
        assert self._target is not None and self.composer is not None
        target = self._targets[eye] if eye is not None else self._target
        with self.composer.ctx:
            return bytes(target.read(components=1))

    def read_rgb(self, eye: Eye | None = None) -> NDArray[np.int64]:
        """Return the last drawn frame's (R, G, B), rows top first, as the output's device
        reads them (0..1023 for rgb10); with two windows, the given eye's window's."""
        assert self._target is not None and self.composer is not None
        target = self._targets[eye] if eye is not None else self._target
        with self.composer.ctx:
            return read_rgb(target, self.composer.output)

    def events(self) -> list[Event]:
        """Return queued events, then whatever the source makes of the last frame."""
        out, self.queue = self.queue, []
        if self.source is not None:
            out += self.source(self._frame)
        return out


#: Why a session that requires quad-buffered stereo cannot open its window.
NO_QUAD_BUFFER = (
    "display.stereo.quad_buffer is required, but this display's OpenGL offers no quad-buffered "
    "stereo configuration (a workstation card and driver with stereo enabled); set "
    "quad_buffer: auto to draw alternate frames"
)

#: Why an rgb10 output cannot open its window.
NO_DEEP_FRAMEBUFFER = (
    "display.output rgb10 needs a framebuffer of 10 bits per colour channel, and this display "
    "offers none: run X at depth 30 (e.g. DefaultDepth 30 in xorg.conf, on a card and driver "
    "that scan out 10 bits over DisplayPort or HDMI), or choose another output"
)


def _of_size(win: Any, on: int, size: tuple[int, int]) -> Any:
    """The full-screen window, if its screen has the experiment's size (else closed, and why)."""
    if (win.width, win.height) != size:
        w, h = win.width, win.height
        win.close()
        raise RuntimeError(
            f"screen {on} is {w} x {h} px but the experiment's display is "
            f"{size[0]} x {size[1]}: set display.resolution_px, or use --windowed"
        )
    return win


def colour_bits(ctx: moderngl.Context) -> tuple[int, int, int]:
    """The bits of the window's red, green and blue channels, as GL reports them. (moderngl
    asks of the window's framebuffer by attachment, which GL answers with its sizes and an
    invalid-operation flag; the flag is read off here, or the window's close would raise it.)"""
    bits = ctx.screen.bits or {}
    _ = ctx.error
    return (int(bits.get("red", 0)), int(bits.get("green", 0)), int(bits.get("blue", 0)))


def _windowed_warnings(
    shown: Any, screen: int, size: tuple[int, int], mode: str | None
) -> list[str]:
    """Return the warning of a windowed session larger than its screen (none if it fits)."""
    across = size[0] * (2 if mode == "two_windows" else 1)
    if across <= shown.width and size[1] <= shown.height:
        return []
    what = "the two windows side by side are" if mode == "two_windows" else "the window is"
    return [
        f"{what} {across} x {size[1]} px, larger than screen {screen} "
        f"({shown.width} x {shown.height}): part of the stimulus is off the screen. "
        "A windowed session is a test run; for one that fits, give a "
        "display.resolution_px within the screen"
    ]


def _second_screen(
    mode: str | None, screen: int, second: int | None, windowed: bool, screens: int
) -> int | None:
    """Return the screen of two-window stereo's second window (default: the next one), or
    raise RuntimeError for one the display lacks, the first's, or a second screen without
    that mode."""
    if mode != "two_windows":
        if second is not None:
            raise RuntimeError("--second-screen is for display.stereo mode two_windows only")
        return None
    second = screen + 1 if second is None else second
    if not windowed and not 0 <= second < screens:
        raise RuntimeError(
            f"two-window stereo needs a second screen ({second}): this display "
            f"has {screens} screen(s); give --second-screen, or --windowed for two "
            "windows side by side"
        )
    if not windowed and second == screen:
        raise RuntimeError("two-window stereo needs two different screens")
    return second


class PygletWindow:
    """The lab display: a pyglet window (full screen on a chosen screen, or windowed), vsync.

    Each scene's stimulus is rendered off-screen once, before its first onset; a frame then
    blits that image and draws the probe or the gauge over it (`quadprobe.session.overlay`), or
    a text page. At start the refresh interval is measured over `measure_frames` flips.

    Frame-sequential stereo (shutter glasses) alternates the eyes' images at every refresh:
    each frame draws the eye of the refresh it is predicted to appear at (the last flip's
    refresh, counted from the first frame at the measured rate, plus one, and always later than
    the last frame's), so that after a dropped frame the images stay in step with the glasses;
    `last_eye` and `last_refresh` say what the last frame showed, and the session's frame log
    records them. With `quad_buffer` auto or required the window asks first for a
    quad-buffered configuration (GL_BACK_LEFT and GL_BACK_RIGHT): where the GL offers one,
    every frame draws both eyes into their back buffers and the driver alternates them;
    `stereo_output` says which way was taken.

    Two-window stereo opens one window per eye: the `first` eye's on `screen`, the other's on
    `second_screen` (windowed: side by side on one screen), each with its own GL context and
    composer; a frame is drawn in both, then both are flipped.
    """

    def __init__(
        self,
        *,
        scenes: dict[str, Scene],
        camera: Camera,
        encoding: DisplayEncoding,
        background_luminance: float,
        probe_luminance: float,
        dither: bool,
        stereo: StereoSpec | None = None,
        windowed: bool = False,
        screen: int = 0,
        second_screen: int | None = None,
        measure_frames: int = 60,
        pace_hz: float | None = None,
        marks: Marks | None = None,
        output: OutputFormat | None = None,
    ) -> None:
        import pyglet

        from quadprobe.stimuli.gl.context import open_context, pyglet_config

        self._pyglet = pyglet
        self._time = time.perf_counter
        #: a display without vsync (Xvfb, some remote desktops): each swap waits for the next
        #: tick of this clock, as vsync would wait for the next refresh
        self.pace_hz = pace_hz
        self._due: float | None = None
        display = pyglet.display.get_display()
        screens = display.get_screens()
        if not 0 <= screen < len(screens):
            raise RuntimeError(f"--screen {screen}: this display has {len(screens)} screen(s)")
        size = (camera.width, camera.height)
        mode = stereo.mode if stereo is not None else None
        self.stereo_mode = mode
        #: what the console should say of the window before the session starts
        self.warnings = _windowed_warnings(screens[screen], screen, size, mode) if windowed else []
        self.first: Eye = stereo.first if stereo is not None else "left"
        self.last_eye: Eye | None = None
        self.last_refresh: int | None = None
        self.last_render_ms: float | None = None
        self._t0: float | None = None
        self._last_flip: float | None = None
        second_screen = _second_screen(mode, screen, second_screen, windowed, len(screens))

        self.output = output if output is not None else OutputFormat()
        deep = self.output.framebuffer_bits == 10

        def open_window(k: int, on: int, caption: str, quad: bool = False) -> pyglet.window.Window:
            config = pyglet_config(stereo=quad, deep=deep)
            if windowed:
                win = pyglet.window.Window(*size, config=config, vsync=True, caption=caption)
                if k:
                    win.set_location(size[0], 0)
                return win
            win = pyglet.window.Window(fullscreen=True, screen=screens[on], config=config,
                                       vsync=True, caption=caption)  # fmt: skip
            return _of_size(win, on, size)

        def make_composer(ctx: moderngl.Context, eyes: tuple[Eye, ...] = EYES) -> FrameComposer:
            return FrameComposer(
                ctx, scenes=scenes, camera=camera, encoding=encoding,
                background_luminance=background_luminance, probe_luminance=probe_luminance,
                dither=dither, stereo=stereo, eyes=eyes, marks=marks, output=self.output,
            )  # fmt: skip

        caption = "quadprobe" if mode != "two_windows" else f"quadprobe {self.first} eye"
        self.quad_buffered = False
        if mode == "frame_sequential" and stereo is not None and stereo.quad_buffer != "never":
            try:
                self.window = open_window(0, screen, caption, quad=True)
                self.quad_buffered = True
            except pyglet.window.NoSuchConfigException:
                if stereo.quad_buffer == "required":
                    raise RuntimeError(NO_QUAD_BUFFER) from None
        if not self.quad_buffered:
            try:
                self.window = open_window(0, screen, caption)
            except pyglet.window.NoSuchConfigException:
                if not deep:
                    raise
                raise RuntimeError(NO_DEEP_FRAMEBUFFER) from None
        #: how the eyes reach the observer (recorded in the sidecar), None when monocular
        self.stereo_output = stereo_output(mode, quad_buffered=self.quad_buffered)
        self.window.set_mouse_visible(False)
        if windowed and self.output.kind == 4:  # color++/c48 pair the screen's columns
            self.output = replace(self.output, screen_x0=int(self.window.get_location()[0]))
        self.context = open_context("window")
        self.ctx = self.context.ctx
        if deep and min(colour_bits(self.ctx)) < 10:
            self.window.close()
            raise RuntimeError(NO_DEEP_FRAMEBUFFER)
        #: per window: (window, its context, its composer, the eye it shows or None)
        self.outputs: list[tuple[Any, moderngl.Context, FrameComposer, Eye | None]] = []
        if mode == "two_windows":
            other: Eye = "right" if self.first == "left" else "left"
            self.composer = make_composer(self.ctx, (self.first,))
            self.outputs.append((self.window, self.ctx, self.composer, self.first))
            assert second_screen is not None
            try:
                second = open_window(1, second_screen, f"quadprobe {other} eye")
            except BaseException:
                self.window.close()
                raise
            second.set_mouse_visible(False)
            self.second_context = open_context("window")
            self.outputs.append(
                (second, self.second_context.ctx,
                 make_composer(self.second_context.ctx, (other,)), other)
            )  # fmt: skip
            self.window.switch_to()
        else:
            self.composer = make_composer(self.ctx)
            self.outputs.append((self.window, self.ctx, self.composer, None))
        if self.quad_buffered:  # each eye drawn off screen, then blitted to its back buffer
            self._eye_targets = {e: self._eye_target(size) for e in EYES}
        self._queue: list[Event] = []
        for win, *_ in self.outputs:
            self._install_handlers(win)
        self.refresh_hz = self._measure_refresh(size, measure_frames)

    def _eye_target(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        """An eye's off-screen frame (quad-buffered stereo), as deep as the output's window."""
        if self.output.formatted:
            return output_framebuffer(self.ctx, self.output, size)
        return self.ctx.simple_framebuffer(size, components=4)

    def _measure_refresh(self, size: tuple[int, int], frames: int) -> float:
        """Return the refresh rate measured with frames like a trial's: a full-screen blit,
        then a swap (with vsync the swap sets the pace; without it, as under Xvfb, the frame's
        own work does); the median interval."""
        scratch = self.ctx.simple_framebuffer(size, components=4)
        stamps = []
        for _ in range(max(2, frames)):
            self.ctx.copy_framebuffer(self.ctx.screen, scratch)
            self.ctx.screen.use()
            self._pace()
            self.window.flip()
            stamps.append(self._time())
        scratch.release()
        intervals = sorted(b - a for a, b in itertools.pairwise(stamps))
        return 1.0 / intervals[len(intervals) // 2]

    def _pace(self) -> None:
        """With `pace_hz`, wait for the next tick before a swap: the frame appears at a tick,
        a late frame at the first tick after it is ready (as a missed vsync would)."""
        if self.pace_hz is None:
            return
        period = 1.0 / self.pace_hz
        now = self._time()
        if self._due is None:
            self._due = now
        else:
            self._due += period
            if self._due < now:  # late: the next tick from now
                self._due += math.ceil((now - self._due) / period) * period
        while (left := self._due - self._time()) > 0:
            time.sleep(left - 0.001 if left > 0.002 else 0)  # sleep, then spin the last ms

    def _install_handlers(self, win: Any) -> None:
        from quadprobe.session.machine import Drag, Key

        key = self._pyglet.window.key
        names = {
            key.SPACE: "space", key.RETURN: "enter", key.ENTER: "enter", key.ESCAPE: "escape",
            key.Q: "q", key.LEFT: "left", key.RIGHT: "right", key.UP: "up", key.DOWN: "down",
            key.A: "a", key.B: "b",  # the depth pairs' answers
        }  # fmt: skip
        for k in range(1, 6):  # the tasks' answers, on the main keys and the keypad
            names[getattr(key, f"_{k}")] = names[getattr(key, f"NUM_{k}")] = str(k)
        clock = self._time
        queue = self._queue

        def on_key_press(symbol: int, modifiers: int) -> bool:
            if symbol in names:
                queue.append(Key(names[symbol], bool(modifiers & key.MOD_SHIFT), clock()))
            return True  # pyglet's default would close the window on Escape

        def on_mouse_drag(x: int, y: int, dx: int, dy: int, buttons: int, modifiers: int) -> None:
            queue.append(Drag(float(dx), float(-dy)))  # pyglet's y runs up, the image's down

        def on_close() -> bool:
            queue.append(Key("close", False, clock()))
            return True

        win.push_handlers(on_key_press=on_key_press, on_mouse_drag=on_mouse_drag, on_close=on_close)

    def prepare(
        self, scene_id: str, dot_seeds: tuple[int, ...] | None = None, time_s: float | None = None
    ) -> None:
        """Make a scene's stimulus ready off-screen, once (`FrameComposer.prepare`).

        A moving scene (or one whose dots are drawn anew at every frame) on a monocular
        display, or on a stereo display composed into one frame, is drawn at every frame
        into the window's back buffer (straight, or for a large scene by the compute shader
        and a blit: `quadprobe.stimuli.gl.renderer`), whose format differs
        from the off-screen targets' (and on a stereo display by a kernel compiled for drawing
        into part of a frame): its first pose, with a probe dot, is drawn there now too (and
        not shown: the next frame covers it), so that the GL compiles what those frames need
        before the trial, not at its first stimulus frame."""
        for win, ctx, composer, _ in self.outputs:
            win.switch_to()
            composer.prepare(scene_id, dot_seeds, time_s)
            per_frame = resample_kind(composer.scenes[scene_id]) == "frame"
            anew = time_s is not None or (dot_seeds is not None and per_frame)
            if anew and self.stereo_mode not in ONE_EYE_AT_A_TIME:
                w, h = composer.size
                composer.compose(
                    FrameSpec(scene_id=scene_id, probe_xy=(w / 2.0, h / 2.0), probe_radius_px=1.0,
                              probe_point=(0.0, 0.0, composer.camera.z_p),  # (stereo: each eye's)
                              phase="stimulus", dot_seeds=dot_seeds, time_s=time_s),
                    ctx.screen,
                )  # fmt: skip
                ctx.finish()

    @property
    def stimulus_sources(self) -> dict[str, str]:
        """Return, per scene shown, where its image came from (see `FrameComposer.prepare`)."""
        out: dict[str, str] = {}
        for _, _, composer, _ in self.outputs:
            out.update(composer.source)
        return out

    def draw(self, frame: FrameSpec) -> float:
        """Draw one frame, swap at the next refresh, and return the time after the swap."""
        eye: Eye | None = None
        if self.quad_buffered:
            return self._draw_quad_buffered(frame)
        if self.stereo_mode == "frame_sequential":
            refresh = 0
            if self._t0 is not None and self._last_flip is not None:
                refresh = round((self._last_flip - self._t0) * self.refresh_hz) + 1
                # each frame takes at least one refresh (without vsync, as under Xvfb, a flip
                # can return sooner)
                refresh = max(refresh, (self.last_refresh or 0) + 1)
            eye = eye_of_refresh(refresh, self.first)
            self.last_refresh = refresh
        start = self._time()
        for win, ctx, composer, window_eye in self.outputs:
            win.switch_to()
            composer.compose(frame, ctx.screen, window_eye or eye)
        self.last_render_ms = None
        if frame.time_s is not None:  # a moving scene: how long its frame took to draw
            for _, ctx, _, _ in self.outputs:
                ctx.finish()
            self.last_render_ms = (self._time() - start) * 1000.0
        self._pace()
        for win, *_ in self.outputs:
            win.flip()
        t = self._time()
        if self._t0 is None:
            self._t0 = t
        self._last_flip = t
        self.last_eye = eye
        return t

    def _draw_quad_buffered(self, frame: FrameSpec) -> float:
        """Draw both eyes' views into the left and right back buffers, then swap: the driver
        shows them on alternate refreshes, in step with the glasses' emitter."""
        from pyglet import gl

        self.window.switch_to()
        w, h = self.composer.size
        start = self._time()
        for eye, target in self._eye_targets.items():
            self.composer.compose(frame, target, eye)
        self.last_render_ms = None
        if frame.time_s is not None:
            self.ctx.finish()
            self.last_render_ms = (self._time() - start) * 1000.0
        for eye, target in self._eye_targets.items():
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, target.glo)
            gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, 0)
            gl.glDrawBuffer(gl.GL_BACK_LEFT if eye == "left" else gl.GL_BACK_RIGHT)
            gl.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, gl.GL_COLOR_BUFFER_BIT, gl.GL_NEAREST)
        gl.glDrawBuffer(gl.GL_BACK_LEFT)
        self.ctx.screen.use()  # moderngl's own binding again
        self._pace()
        self.window.flip()
        t = self._time()
        self.last_eye = None  # both eyes, every frame
        self.last_refresh = None
        return t

    def events(self) -> list[Event]:
        """Return the input since the last call."""
        for win, *_ in self.outputs:
            win.dispatch_events()
        out = list(self._queue)
        self._queue.clear()
        return out

    def close(self) -> None:
        """Close the window (both, with two-window stereo)."""
        for win, *_ in self.outputs:
            win.close()
