"""Session windows. `HeadlessWindow`: the same protocol as the lab display, off screen.

It keeps a virtual clock that advances one refresh interval per frame (so a simulated session
runs much faster than real time while the session still counts frames), prepares each scene's
stimulus with the GLSL renderer when one is given, and takes its input from an event source:
a callable that sees each frame, such as the simulated observer's driver, or a queue.
"""

from __future__ import annotations

from collections.abc import Callable

from app.session import Event, FrameSpec
from stimuli.camera import Camera
from stimuli.colour import DisplayEncoding
from stimuli.gl.renderer import GLRenderer
from stimuli.scene import Scene


class VirtualClock:
    """A session clock that moves only when told to."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start

    def now(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


class HeadlessWindow:
    """A window without a display: frames advance a virtual clock; input comes from a source."""

    def __init__(
        self,
        refresh_hz: float,
        *,
        source: Callable[[FrameSpec], list[Event]] | None = None,
        renderer: GLRenderer | None = None,
        scenes: dict[str, Scene] | None = None,
        camera: Camera | None = None,
        encoding: DisplayEncoding | None = None,
    ) -> None:
        self.refresh_hz = refresh_hz
        self.clock = VirtualClock()
        self.source = source
        self.queue: list[Event] = []
        self.renderer = renderer
        self.scenes = scenes or {}
        self.camera = camera
        self.encoding = encoding
        self.prepared: dict[str, float] = {}  # scene id -> render ms
        self._frame = FrameSpec()
        self.frames: list[FrameSpec] = []
        self.keep_frames = False

    def prepare(self, scene_id: str) -> None:
        """Render a scene's stimulus once (with the GLSL renderer, if one was given)."""
        if scene_id in self.prepared:
            return
        ms = 0.0
        if self.renderer is not None and self.camera is not None and self.encoding is not None:
            ms = self.renderer.image(self.scenes[scene_id], self.camera, self.encoding).render_ms
        self.prepared[scene_id] = ms

    def draw(self, frame: FrameSpec) -> float:
        """Record the frame and return its time; the clock then moves on by one refresh."""
        self._frame = frame
        if self.keep_frames:
            self.frames.append(frame)
        t = self.clock.now()
        self.clock.advance(1.0 / self.refresh_hz)
        return t

    def events(self) -> list[Event]:
        """Return queued events, then whatever the source makes of the last frame."""
        out, self.queue = self.queue, []
        if self.source is not None:
            out += self.source(self._frame)
        return out
