"""Composing a session's frames: the stimulus rendered off screen before onset, blitted, with
the probe, the gauge or a text page drawn over it through the display's LUT; on a stereo
display, each eye's image composed into the display frame as its mode asks.

The lab window and the headless window (`quadprobe.session.windows`) both draw through a
`FrameComposer`, so a simulated session draws exactly what the lab display shows.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from quadprobe.session.gauge import Marks, normal_outline
from quadprobe.session.machine import FrameSpec
from quadprobe.stimuli.cache import RENDERS
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.gl.output import OutputFormatter
from quadprobe.stimuli.gl.precision import choose_precision, choose_precision_moving
from quadprobe.stimuli.gl.program import GLSL_VERSION, shader_source, versioned
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.output import OutputFormat, bits_clut, output_encoding
from quadprobe.stimuli.prepare import Precision
from quadprobe.stimuli.scene import Scene, resample_kind, with_dot_seeds
from quadprobe.stimuli.stereo import (
    EYES,
    GLASSES,
    ONE_EYE_AT_A_TIME,
    SESSION_MODES,
    Eye,
    channel_encodings,
    eye_camera,
    eye_view,
    eye_x,
)

if TYPE_CHECKING:
    import moderngl

    from quadprobe.config.domain import StereoSpec
    from quadprobe.session.overlay import Overlay


#: The stereo modes composed into one display frame a refresh from the eyes' images
#: (`quadprobe.stimuli.stereo.COMPOSED_MODES`, all of them), each by the kind of composition
#: stereo_compose.frag is compiled for: 0 regions, 1 interleaved rows, 2 columns, 3 anaglyph.
SESSION_STEREO_MODES = {
    "side_by_side": 0, "side_by_side_crossed": 0, "top_bottom": 0, "interleaved_rows": 1,
    "interleaved_columns": 2, "anaglyph": 3,
}  # fmt: skip


class FrameComposer:
    """Prepares stimuli off-screen and composes session frames on a target framebuffer.

    A frame is the cached stimulus (one blit) with the probe dot or the gauge drawn over it, a
    text page, or the background; every grey level goes through the display's LUT.

    With a stereo display (`stereo`, one of `SESSION_STEREO_MODES`) each eye has its own
    stimulus, drawn on its screen from its own position; each frame is drawn once per eye, the
    probe dot where that eye sees the probe's point and the gauge's disc and stick projected
    from that eye (so both sit on the surface in depth), and a text page whole in each eye;
    then `stimuli/shaders/stereo_compose.frag` composes the display frame from the two, pixel
    for pixel as `quadprobe.stimuli.stereo.compose` does. An anaglyph is drawn once per colour
    channel, through that channel's encoding, and composed as `anaglyph` does. A static scene's
    composition is made once and each frame recomposes only around its marks
    (`_compose_stereo`); a frame whose images are new at every frame draws each eye straight in
    its place on the display frame instead (`_compose_placed`).

    In the modes that show one eye at a time (frame-sequential, two windows) each eye's view
    fills the display and `compose` draws the eye it is given straight on the target; `eyes`
    limits the composer to some eyes (a two-window display has one composer per window, each
    on its window's context).
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        *,
        scenes: dict[str, Scene],
        camera: Camera,
        encoding: DisplayEncoding,
        background_luminance: float,
        probe_luminance: float,
        dither: bool,
        stereo: StereoSpec | None = None,
        eyes: tuple[Eye, ...] = EYES,
        marks: Marks | None = None,
        output: OutputFormat | None = None,
    ) -> None:
        from quadprobe.session.overlay import Overlay

        self.ctx = ctx
        self.renderer = GLRenderer(ctx)
        self.size = (camera.width, camera.height)
        #: the display's output: beyond 8 bits, frames are composed in drive values (the
        #: stimuli, marks and pages alike) and formatted for it at the end of each frame
        self.output = output if output is not None else OutputFormat()
        self.formatter: OutputFormatter | None = None
        #: the display's calibration (a bits++ CLUT's entries come from it)
        self.calibration = encoding
        if self.output.formatted:
            if stereo is not None and stereo.anaglyph is not None:
                raise ValueError("an anaglyph is drawn at 8 bits (output rgb8)")
            encoding = output_encoding(encoding, self.output)
        self.scenes, self.camera, self.encoding = scenes, camera, encoding
        self.background = background_luminance
        self.probe_luminance = probe_luminance
        self.marks = marks or Marks()
        self.dither = dither
        self.stereo = stereo
        self.stimuli: dict[str, moderngl.Framebuffer] = {}
        self.render_ms: dict[str, float] = {}
        self._precisions: dict[str, Precision] = {}
        #: per resampled or moving scene, the texture seeds and motion time its targets hold now
        self.variants: dict[str, tuple[tuple[int, ...] | None, float | None]] = {}
        self.redrawn = 0  # stimuli drawn for resampled dots or a moving scene
        #: per scene (per scene and eye, `egg/left`, and channel, `egg/right/green`): "checked
        #: image" (the stimulus QA's image, uploaded) or "rendered" (here)
        self.source: dict[str, str] = {}
        with ctx:  # current while its programs are built, whichever context was used last
            self.overlay = Overlay(ctx, encoding, self.size)
            if self.output.formatted:
                self.formatter = OutputFormatter(ctx, self.output)
                if self.output.mode == "bits++":
                    self.formatter.set_clut(bits_clut(self.calibration))
                self.drive = self._framebuffer(self.size)
            if stereo is not None:
                if stereo.mode not in SESSION_MODES:
                    raise ValueError(f"a session window cannot draw stereo mode {stereo.mode}")
                if eyes != EYES and stereo.mode not in ONE_EYE_AT_A_TIME:
                    raise ValueError(f"stereo mode {stereo.mode} draws both eyes in one frame")
                if (stereo.mode == "anaglyph") != (stereo.anaglyph is not None):
                    raise ValueError(
                        "an anaglyph needs its channels, and only an anaglyph has them"
                    )
                screen = stereo.screen(camera)
                self.eye_size = (screen.width, screen.height)
                self.eye_cameras = [eye_camera(screen, eye, stereo.half_px) for eye in EYES]
                self.eye_positions = [np.array([eye_x(e, stereo.half_px), 0.0, 0.0]) for e in EYES]
                # what each drawing unit shows: an eye, through an encoding; an anaglyph has one
                # unit per channel (red, green, blue), each through that channel's gained
                # encoding, carrying the eye its glasses give it (or nothing)
                self.units: list[tuple[int, DisplayEncoding, str]] = []
                if stereo.anaglyph is not None:
                    a = stereo.anaglyph
                    encs = channel_encodings(a.gains, a.encodings)
                    for c, name in enumerate(("red", "green", "blue")):
                        eye = 0 if c in GLASSES[a.glasses][0] else 1
                        self.units.append((eye, encs[c], name))
                    self.channels = tuple(
                        int(c in GLASSES[a.glasses][0] + GLASSES[a.glasses][1]) for c in range(3)
                    )
                else:
                    self.units = [(EYES.index(e), encoding, "") for e in eyes]
                    self.channels = (1, 1, 1)
                self.eye_overlays = [Overlay(ctx, enc, self.eye_size) for _, enc, _ in self.units]
                self.eye_textures = [self._texture(self.eye_size) for _ in self.units]
                self.eye_fbos = [ctx.framebuffer(color_attachments=[t]) for t in self.eye_textures]
                if stereo.mode in ONE_EYE_AT_A_TIME:
                    return  # each eye is drawn straight on its target: nothing to compose
                kind = SESSION_STEREO_MODES[stereo.mode]
                channels = zip("RGB", self.channels, strict=True)
                defines = f"#define MODE {kind}\n" + "".join(
                    f"#define CH_{c} {on}\n" for c, on in channels
                )
                self.compose_prog = ctx.program(
                    vertex_shader=versioned("fullscreen.vert"),
                    fragment_shader=f"{GLSL_VERSION}\n{defines}{shader_source('stereo_compose.frag')}",
                )
                self.compose_vao = ctx.vertex_array(self.compose_prog, [])
                self.regions = _eye_regions(stereo.mode, stereo.first, self.size, self.eye_size)
                #: per static scene, its display frame composed from the eyes' stimuli (each
                #: frame starts from it and recomposes only where marks were drawn); `_fresh`:
                #: the scenes whose composed frame shows their stimuli as they are now, `_calm`:
                #: those whose stimuli were not drawn anew since their last frame
                self.composed: dict[str, moderngl.Framebuffer] = {}
                self._fresh: set[str] = set()
                self._calm: set[str] = set()

    def _stimulus(
        self, label: str, scene: Scene, camera: Camera, encoding: DisplayEncoding | None = None
    ) -> moderngl.Framebuffer:
        """Return a framebuffer holding a view's stimulus: the QA's checked image when the
        render cache has it (uploaded), otherwise rendered here with the same settings."""
        encoding = self.encoding if encoding is None else encoding
        precision, _ = choose_precision(scene, camera)
        key = RENDERS.image_key(scene, camera, encoding, precision, self.dither)
        codes = None if encoding.drive else RENDERS.image(key)  # the cache holds 8-bit codes
        size = (camera.width, camera.height)
        if codes is not None and codes.shape == (size[1], size[0]):
            rgba = np.empty((*codes.shape, 4), dtype=np.uint8)
            rgba[..., :3] = codes[::-1, :, None]  # GL rows run bottom-up
            rgba[..., 3] = 255
            texture = self.ctx.texture(size, 4, rgba.tobytes())
            self.source[label] = "checked image"
            return self.ctx.framebuffer(color_attachments=[texture])
        fbo = self._framebuffer(size)
        if encoding.drive:
            self.render_ms[label] = self.renderer.draw_image(scene, camera, encoding, fbo,
                                                             precision=precision)  # fmt: skip
            self.source[label] = "rendered"
            return fbo
        frame = self.renderer.image(scene, camera, encoding, precision=precision,
                                    dither=self.dither, fbo=fbo)  # fmt: skip
        RENDERS.put_image(key, frame.codes)
        self.render_ms[label] = frame.render_ms
        self.source[label] = "rendered"
        return fbo

    def prepare(
        self, scene_id: str, dot_seeds: tuple[int, ...] | None = None, time_s: float | None = None
    ) -> None:
        """Make a scene's stimulus (each eye's, on a stereo display) ready off-screen, once.

        The image is the one the stimulus QA rendered and checked when it is in the process's
        render cache (the same scene, camera, encoding, precision and dithering): it is
        uploaded, so what the observer sees is exactly the image that was checked. Otherwise it
        is rendered here with the same settings (the precision `choose_precision` picks, the
        display's dithering).

        With `dot_seeds` (a scene whose random dots are resampled: one texture seed per surface,
        `quadprobe.stimuli.scene.dot_seeds`) the scene is drawn with those seeds into the
        scene's targets, replacing the pattern shown before; the same seeds again draw nothing.
        With `time_s` (a moving scene) the pose at that motion time is drawn the same way (the
        first frame's pose, before onset: its program is compiled then, not in the trial).
        """
        if dot_seeds is not None or time_s is not None:
            self._prepare_variant(scene_id, dot_seeds, time_s)
            return
        if not (scene_id in self.stimuli or self._prepared(scene_id)):
            for label, scene, camera, encoding in self._views(scene_id):
                with self.ctx:  # a render leaves no context current: make ours current for each
                    self.stimuli[label] = self._stimulus(label, scene, camera, encoding)
        if self._composes():
            with self.ctx:
                self._composed_stimulus(scene_id)  # (its stimuli may have been drawn anew)

    def _views(self, scene_id: str) -> list[tuple[str, Scene, Camera, DisplayEncoding]]:
        """Return what draws a scene: (label, scene, camera, encoding) per drawing unit, the
        scene itself on a monocular display, each eye's view (`scene/eye`, an anaglyph's
        channels `scene/eye/channel`) on a stereo one."""
        scene = self.scenes[scene_id]
        if self.stereo is None:
            return [(scene_id, scene, self.camera, self.encoding)]
        screen = self.stereo.screen(self.camera)
        views = []
        for eye_index, encoding, channel in self.units:
            eye = EYES[eye_index]
            view = eye_view(scene, screen, eye, self.stereo.half_px)
            label = f"{scene_id}/{eye}" + (f"/{channel}" if channel else "")
            views.append((label, view.scene, view.camera, encoding))
        return views

    def _prepare_variant(
        self,
        scene_id: str,
        seeds: tuple[int, ...] | None,
        time_s: float | None,
        into: moderngl.Framebuffer | None = None,
    ) -> None:
        """Draw a scene with these texture seeds, or in its pose at this motion time, into its
        targets (see `prepare`), or straight into `into` (a monocular frame's target); the same
        seeds and time again draw nothing."""
        variant = (seeds, time_s)
        if into is None and self.variants.get(scene_id) == variant:
            return
        for label, view_scene, camera, encoding, precision in self._variant_views(
            scene_id, seeds, time_s
        ):
            with self.ctx:
                fbo = self.stimuli.get(label) if into is None else into
                if fbo is None:
                    fbo = self._framebuffer((camera.width, camera.height))
                    self.stimuli[label] = fbo
                self.render_ms[label] = self.renderer.draw_image(
                    view_scene, camera, encoding, fbo, precision=precision, dither=self.dither
                )
            self.source[label] = "rendered, moving" if time_s is not None else (
                "rendered, dots resampled")  # fmt: skip
        if into is None:  # drawn straight on a frame's target, they hold what they held
            self.variants[scene_id] = variant
            if self._composes():  # the eyes' stimuli changed
                self._fresh.discard(scene_id)
                self._calm.discard(scene_id)
        self.redrawn += 1

    def _variant_views(
        self, scene_id: str, seeds: tuple[int, ...] | None, time_s: float | None
    ) -> list[tuple[str, Scene, Camera, DisplayEncoding, Precision]]:
        """Return `_views` with each view's scene given these seeds and its pose at this time,
        and the kernel's precision, chosen once for every pose and pattern the view takes."""
        out = []
        for label, view_scene, camera, encoding in self._views(scene_id):
            precision = self._precisions.get(label)
            if precision is None:
                precision = choose_precision_moving(view_scene, camera)[0]
                self._precisions[label] = precision
            if seeds is not None:
                view_scene = with_dot_seeds(view_scene, seeds)
            if time_s is not None:
                view_scene = view_scene.at(time_s)
            out.append((label, view_scene, camera, encoding, precision))
        return out

    def _prepared(self, scene_id: str) -> bool:
        return any(label.startswith(f"{scene_id}/") for label in self.stimuli)

    def _composes(self) -> bool:
        """Whether this composer draws stereo frames composed from the eyes' images."""
        return self.stereo is not None and self.stereo.mode not in ONE_EYE_AT_A_TIME

    def _unit_label(self, scene_id: str, k: int) -> str:
        eye_index, _, channel = self.units[k]
        return f"{scene_id}/{EYES[eye_index]}" + (f"/{channel}" if channel else "")

    def _composed_stimulus(self, scene_id: str) -> moderngl.Framebuffer:
        """Return a scene's display frame composed from its eyes' stimuli as they are now
        (composed again only after they were drawn anew; one framebuffer per scene)."""
        fbo = self.composed.get(scene_id)
        if fbo is None:
            fbo = self._framebuffer(self.size)
            self.composed[scene_id] = fbo
        if scene_id not in self._fresh:
            for k in range(len(self.units)):
                _blit(self.ctx, self.eye_fbos[k], self.stimuli[self._unit_label(scene_id, k)])
            self._compose_eyes(fbo)
            self._fresh.add(scene_id)
        self._calm.add(scene_id)
        return fbo

    def _texture(self, size: tuple[int, int]) -> moderngl.Texture:
        """A colour target of the frame's kind: RGBA8 code values, or float32 drive values."""
        return self.ctx.texture(size, 4, dtype="f4" if self.output.formatted else "f1")

    def _framebuffer(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        return self.ctx.framebuffer(color_attachments=[self._texture(size)])

    def compose(
        self, frame: FrameSpec, target: moderngl.Framebuffer, eye: Eye | None = None
    ) -> None:
        """Draw one frame on the target framebuffer (in a one-eye-at-a-time mode: that eye's);
        beyond 8 bits, composed in drive values and then formatted onto the target."""
        if self.formatter is None:
            self._compose_frame(frame, target, eye)
            return
        self._compose_frame(frame, self.drive, eye)
        with self.ctx:
            self.formatter.draw(self.drive.color_attachments[0], target)  # type: ignore[arg-type]

    def _compose_frame(
        self, frame: FrameSpec, target: moderngl.Framebuffer, eye: Eye | None
    ) -> None:
        if frame.scene_id is not None and (frame.dot_seeds is not None or frame.time_s is not None):
            # a new pattern, or a new pose: a frame whose image is new at every frame (a moving
            # scene, dots drawn anew each frame) is drawn straight on the target, then its
            # overlay (on a composed stereo display, each eye in its place); a trial's pattern
            # is drawn into the scene's stimuli, once
            anew = frame.text is None and (frame.time_s is not None or resample_kind(
                self.scenes[frame.scene_id]) == "frame")  # fmt: skip
            direct = self.stereo is None and anew
            if self._composes() and anew:
                self._compose_placed(frame, target)
                return
            self._prepare_variant(frame.scene_id, frame.dot_seeds, frame.time_s,
                                  into=target if direct else None)  # fmt: skip
            with self.ctx:  # a render leaves no context current
                self._compose(frame, target, eye, drawn=direct)
        else:
            self._compose(frame, target, eye)

    def _compose(
        self, frame: FrameSpec, target: moderngl.Framebuffer, eye: Eye | None, drawn: bool = False
    ) -> None:
        if self.stereo is not None and self.stereo.mode in ONE_EYE_AT_A_TIME:
            if eye is None:
                raise ValueError(f"stereo mode {self.stereo.mode} draws one eye a frame: name it")
            k = next((k for k, u in enumerate(self.units) if EYES[u[0]] == eye), None)
            if k is None:
                raise ValueError(f"this composer draws {[EYES[u[0]] for u in self.units]} only")
            self._draw_unit(k, frame, target)
        elif self.stereo is not None:
            self._compose_stereo(frame, target)
        elif frame.text is not None:
            target.use()
            self.overlay.text(frame.text, self.background)
        elif frame.scene_id is not None:
            if not drawn:  # the prepared stimulus (a moving frame's pose is drawn already)
                self.ctx.copy_framebuffer(target, self.stimuli[frame.scene_id])
            target.use()
            if frame.probe_xy is not None:
                self.overlay.probe(frame.probe_xy, frame.probe_radius_px, self.probe_luminance,
                                   self.marks)  # fmt: skip
            for xy in frame.extra_probes:
                self.overlay.probe(xy, frame.probe_radius_px, self.probe_luminance, self.marks)
            if frame.gauge_circle is not None and frame.gauge_stick is not None:
                self.overlay.gauge(frame.gauge_circle, frame.gauge_stick, self.marks)
            self._task_text(frame)
        else:
            target.use()
            c = self.overlay.code(self.background)
            target.clear(c, c, c, 1.0)
            self._task_text(frame)  # a question on the background (slant_2afc)
            if frame.flash:  # a light-sensor check's patch (`quadprobe check-timing`)
                self.overlay.flash(self.size)

    def _task_text(self, frame: FrameSpec) -> None:
        """Draw a frame's labels beside their marks and its prompt (the tasks' response
        screens): the probe's luminance on a box of its outline's, so they read anywhere."""
        fg, bg = self.probe_luminance, self.marks.probe_outline_luminance
        beside = frame.probe_radius_px + self.marks.probe_outline_px
        for text, x, y in frame.labels:
            self.overlay.label(text, (x, y), fg, bg, beside_px=beside)
        if frame.prompt is not None:
            self.overlay.label(frame.prompt, (self.size[0] / 2.0, 0.0), fg, bg)

    def _draw_marks(self, k: int, frame: FrameSpec, overlay: Overlay) -> None:
        """Draw a frame's probe dot and gauge as drawing unit k's eye sees them, with
        `overlay`, on the framebuffer in use: the dot where that eye sees the probe's point, the
        gauge's disc and stick at the point projected from that eye."""
        assert frame.scene_id is not None
        if frame.probe_point is None:
            return
        eye_index = self.units[k][0]
        camera = self.scenes[frame.scene_id].camera_of(self.eye_cameras[eye_index])
        position = self.eye_positions[eye_index]
        point = np.asarray(frame.probe_point)
        if frame.probe_xy is not None:
            x, y = camera.project(point - position)
            overlay.probe((float(x), float(y)), frame.probe_radius_px, self.probe_luminance,
                          self.marks)  # fmt: skip
        if frame.gauge_setting is not None:
            # the same disc for both eyes (turned with a moving surface)
            n = (np.asarray(frame.gauge_normal) if frame.gauge_normal is not None
                 else frame.gauge_setting.normal(camera.sight(point)))  # fmt: skip
            circle, stick = normal_outline(n, point - position, camera, frame.gauge_radius_px,
                                           stick_length=self.marks.stick_length)  # fmt: skip
            overlay.gauge(circle, stick, self.marks)

    def _draw_unit(self, k: int, frame: FrameSpec, fbo: moderngl.Framebuffer) -> None:
        """Draw drawing unit k's view of a frame (an eye, or an anaglyph's channel) on fbo."""
        eye_index, _, channel = self.units[k]
        eye = EYES[eye_index]
        overlay = self.eye_overlays[k]
        if frame.text is not None:
            fbo.use()
            overlay.text(frame.text, self.background)
        elif frame.scene_id is not None:
            label = f"{frame.scene_id}/{eye}" + (f"/{channel}" if channel else "")
            _blit(self.ctx, fbo, self.stimuli[label])
            self._draw_marks(k, frame, overlay)
        else:
            fbo.use()
            c = overlay.code(self.background)
            fbo.clear(c, c, c, 1.0)

    def _compose_stereo(self, frame: FrameSpec, target: moderngl.Framebuffer) -> None:
        """Draw each eye's view of a frame, then compose the display frame from them.

        A frame of a static scene starts from the scene's composed stimulus (one blit) and
        recomposes only the rectangle holding the marks drawn in the eyes' views: outside it
        each eye's view is its stimulus, so the display frame is the same pixel for pixel as
        composing the whole of it, at a small part of the cost. A trial's new dots are drawn
        into the eyes' stimuli before this (`_prepare_variant`): that frame is composed whole,
        and the scene's composed stimulus made again at the next frame that shows the same dots
        (dots drawn anew at every frame go to `_compose_placed` instead)."""
        assert self.stereo is not None
        sid = frame.scene_id
        static = sid is not None and frame.text is None and frame.time_s is None and (
            sid in self._fresh or sid in self._calm)  # fmt: skip
        if sid is not None and not static:
            self._calm.add(sid)
        if not static:
            for k in range(len(self.units)):
                self._draw_unit(k, frame, self.eye_fbos[k])
            self._compose_eyes(target)
            return
        assert frame.scene_id is not None
        _blit(self.ctx, target, self._composed_stimulus(frame.scene_id))
        box: tuple[int, int, int, int] | None = None
        for k in range(len(self.units)):
            self.eye_overlays[k].touched = None
            self._draw_unit(k, frame, self.eye_fbos[k])
            box = _union(box, self._display_box(k, self.eye_overlays[k].touched))
        if box is not None:
            self._compose_eyes(target, box)

    def _compose_placed(self, frame: FrameSpec, target: moderngl.Framebuffer) -> None:
        """Draw a stereo frame whose images are new at every frame (a moving scene's pose, dots
        drawn anew each frame): each eye's image (each channel's, in an anaglyph) straight on
        the display frame, in its place (`Placement`: its region, its rows or columns, its
        colour channel), then its marks there; nothing to compose.

        Every pixel is computed as in that eye's own image (the kernel and the marks take the
        image's own pixel coordinates), so the frame is `compose` (or `anaglyph`) of the eyes'
        images; the eyes' stimuli are left as they are, as a monocular moving frame leaves its
        scene's."""
        from quadprobe.stimuli.gl.renderer import Placement

        assert self.stereo is not None and frame.scene_id is not None
        w, h = self.size
        ew, eh = self.eye_size
        anaglyph = self.stereo.mode == "anaglyph"
        interleave = {"interleaved_rows": 1, "interleaved_columns": 2}.get(self.stereo.mode, 0)
        first = EYES.index(self.stereo.first)
        views = self._variant_views(frame.scene_id, frame.dot_seeds, frame.time_s)
        with self.ctx:
            target.use()
            target.scissor = None  # type: ignore[assignment]  # the whole frame
            if anaglyph:  # a channel that carries no eye stays black
                r, g, b = (self.eye_overlays[k].code(self.background) if on else 0.0
                           for k, on in enumerate(self.channels))  # fmt: skip
                target.clear(r, g, b, 1.0)
            else:
                c = self.overlay.code(self.background)
                target.clear(c, c, c, 1.0)
            for k, (label, scene, camera, encoding, precision) in enumerate(views):
                if anaglyph and not self.channels[k]:
                    continue
                eye_index = self.units[k][0]
                origin = self.regions[k] if self.regions else (0, 0)
                parity = int(eye_index != first) if interleave else 0
                if anaglyph:
                    target.color_mask = (k == 0, k == 1, k == 2, False)
                self.renderer.draw_placed(scene, camera, encoding, target,
                                          Placement(origin, interleave, parity),
                                          precision=precision, dither=self.dither)  # fmt: skip
                self.source[label] = "rendered, moving" if frame.time_s is not None else (
                    "rendered, dots resampled")  # fmt: skip
                overlay = self.eye_overlays[k]
                overlay.origin, overlay.interleave = (float(origin[0]), float(origin[1])), (
                    interleave, parity)  # fmt: skip
                target.viewport = (origin[0], origin[1], ew, eh)
                target.use()
                try:
                    self._draw_marks(k, frame, overlay)
                finally:
                    overlay.origin, overlay.interleave = (0.0, 0.0), (0, 0)
                    target.viewport = (0, 0, w, h)
            target.color_mask = (True, True, True, True)
            target.use()
        self.redrawn += 1

    def _display_box(
        self, k: int, touched: tuple[float, float, float, float] | None
    ) -> tuple[int, int, int, int] | None:
        """Return the display's pixels (x, y, width, height; GL rows, from the bottom) showing
        the part `touched` (eye image pixels, y down) of drawing unit k's image, a pixel wider
        on every side."""
        if touched is None:
            return None
        ew, eh = self.eye_size
        i0, i1 = max(0, math.floor(touched[0]) - 1), min(ew, math.ceil(touched[2]) + 1)
        j0, j1 = max(0, math.floor(touched[1]) - 1), min(eh, math.ceil(touched[3]) + 1)
        if i0 >= i1 or j0 >= j1:
            return None
        x, y = self.regions[k] if self.regions else (0, 0)  # an image's corner on the display
        return (x + i0, y + eh - j1, i1 - i0, j1 - j0)

    def _compose_eyes(
        self, target: moderngl.Framebuffer, box: tuple[int, int, int, int] | None = None
    ) -> None:
        """Compose the display frame on `target` from the eye framebuffers' images, over the
        whole frame or over `box` (x, y, width, height; GL rows) only."""
        import moderngl

        assert self.stereo is not None
        w, h = self.size
        box = (0, 0, w, h) if box is None else box
        prog = self.compose_prog
        target.use()
        if self.regions:  # each eye's image translated into its region
            ew, eh = self.eye_size
            if len(self.regions) * ew * eh < w * h:  # pixels no eye image covers
                target.scissor = box
                c = self.overlay.code(self.background)
                target.clear(c, c, c, 1.0)
            for k, (x, y) in enumerate(self.regions):
                part = _intersection(box, (x, y, ew, eh))
                if part is None:
                    continue
                target.scissor = part
                self.eye_textures[k].use(location=0)
                prog["u_image"].value = 0  # type: ignore[union-attr]
                prog["u_offset"].value = (x, y)  # type: ignore[union-attr]
                self.compose_vao.render(moderngl.TRIANGLES, vertices=3)
        else:
            if self.stereo.mode == "anaglyph":
                names = ["u_red", "u_green", "u_blue"]
            else:  # interleaved: row (column) 0 from the eye shown first
                first = EYES.index(self.stereo.first)
                names = ["u_even", "u_odd"] if first == 0 else ["u_odd", "u_even"]
            for k, name in enumerate(names):
                self.eye_textures[k].use(location=k)
                if name in prog:
                    prog[name].value = k  # type: ignore[union-attr]
            if "u_height" in prog:
                prog["u_height"].value = h  # type: ignore[union-attr]
            target.scissor = box
            self.compose_vao.render(moderngl.TRIANGLES, vertices=3)
        target.scissor = None  # type: ignore[assignment]  # the whole frame


def _blit(ctx: moderngl.Context, dst: moderngl.Framebuffer, src: moderngl.Framebuffer) -> None:
    """Copy src onto dst whole, and leave dst bound: a copy obeys the scissor box in force,
    which the last framebuffer used may have left smaller than dst."""
    dst.use()
    dst.scissor = None  # type: ignore[assignment]  # the whole frame
    ctx.copy_framebuffer(dst, src)
    dst.use()


def _eye_regions(
    mode: str, first: Eye, display: tuple[int, int], eye: tuple[int, int]
) -> list[tuple[int, int]]:
    """Return where each eye's image sits on the display in the modes that translate them
    (side by side, crossed, top and bottom): its lower-left corner (GL rows) per eye, in
    `EYES` order, as `quadprobe.stimuli.stereo.compose` places them; [] in the other modes."""
    h = display[1]
    ew, eh = eye
    if mode in ("side_by_side", "side_by_side_crossed"):
        left_x = 0 if mode == "side_by_side" else ew
        return [(left_x, h - eh), (ew - left_x, h - eh)]
    if mode == "top_bottom":  # `first` on top: rows counted from the top start at 0
        top, below = (h - eh, h - 2 * eh)
        return [(0, top), (0, below)] if first == "left" else [(0, below), (0, top)]
    return []


def _intersection(
    a: tuple[int, int, int, int], b: tuple[int, int, int, int]
) -> tuple[int, int, int, int] | None:
    """Return the overlap of two rectangles (x, y, width, height), None when empty."""
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    return (x0, y0, x1 - x0, y1 - y0) if x0 < x1 and y0 < y1 else None


def _union(
    a: tuple[int, int, int, int] | None, b: tuple[int, int, int, int] | None
) -> tuple[int, int, int, int] | None:
    """Return the smallest rectangle (x, y, width, height) holding both (None: nothing)."""
    if a is None or b is None:
        return b if a is None else a
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
    return (x0, y0, x1 - x0, y1 - y0)


def frame_content(frame: FrameSpec) -> tuple[object, ...]:
    """Return what a frame puts on the screen (two frames with equal content look the same)."""
    circle = None if frame.gauge_circle is None else frame.gauge_circle.tobytes()
    stick = None if frame.gauge_stick is None else frame.gauge_stick.tobytes()
    if frame.text is not None:
        return ("text", frame.text)
    if frame.scene_id is None:
        return ("background", frame.prompt, frame.flash)
    # a stereo window draws the gauge from its setting (or turned normal), at the probe's point
    return ("scene", frame.scene_id, frame.probe_xy, frame.probe_radius_px, circle, stick,
            frame.dot_seeds, frame.time_s, frame.probe_point, frame.extra_probes, frame.labels,
            frame.prompt, frame.gauge_setting, frame.gauge_normal,
            frame.gauge_radius_px)  # fmt: skip
