"""The GLSL renderer: a scene's specialised program drawn over the rectangle it can cover.

Uniforms come from `quadprobe.stimuli.prepare.prepare_surface`, the same float64 preparation
the NumPy kernel uses, so the two kernels differ only in the per-pixel arithmetic. Two outputs:

* the G-buffer: exact bits of t, the surface index and the normal in unsigned-integer targets
  (float64 through `unpackDouble2x32`), decoded into the `GBuffer` of the NumPy reference;
* the display image: luminance encoded through the display's LUT, 8 bits per pixel.

A large display image is drawn by the kernel compiled as a compute shader (`COMPUTE`): each
invocation computes `DISPLAY_PIXELS` neighbouring pixels of a row, each with the same arithmetic
as the fragment shader, and stores them in an image the size of the target; the rectangle the
surfaces can cover is then blitted into the target. On llvmpipe that draws the same codes 20 to
25% sooner than the fragment shader on a screen-filling scene (`quadprobe bench --study
kernel`), because the pixels' independent chains of steps run side by side; below
`COMPUTE_FROM_RAYS` rays the dispatch's and blit's fixed cost outweighs that, and the fragment
shader draws. A placed image (a stereo display's eye, drawn straight on the display frame, rows
or columns interleaved) keeps the fragment shader. `GLRenderer(ctx, display="compute")` or
`"fragment"` fixes the path for every display image.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal

import moderngl
import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.gbuffer import GBuffer, ViewGeometry
from quadprobe.stimuli.gl.program import Features, ProgramCache, scene_features, versioned
from quadprobe.stimuli.gl.uniforms import BY_NAME as UNIFORMS_BY_NAME
from quadprobe.stimuli.prepare import Precision, PreparedSurface, prepare_surface
from quadprobe.stimuli.reference import textbook_matrix
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.shading import light_direction
from quadprobe.stimuli.tracer import union_bounds

GLMethod = Literal["robust", "textbook"]
DisplayPath = Literal["auto", "compute", "fragment"]
#: A compiled kernel: the fragment shader's program, or the display image's compute shader.
AnyProgram = moderngl.Program | moderngl.ComputeShader

#: Pixels of a row per invocation of the display image's compute shader (1 to 4).
DISPLAY_PIXELS = 4
#: The compute shader's workgroup, in invocations (quadric.frag's local size).
WORKGROUP = (8, 8)
#: With `display="auto"`, the compute shader draws rectangles of at least this many rays
#: (pixels times the rays per pixel); smaller ones keep the fragment shader. The compute
#: shader's dispatch and blit cost about 0.3 ms on llvmpipe here whatever the size, and it saves
#: about a fifth of the fragment shader's time: the two break even near a 1920 x 1080 frame's
#: egg (about 136,000 pixels, 1.8 to 2.0 ms either way; `quadprobe bench --study motion`).
COMPUTE_FROM_RAYS = 1 << 18

#: Stand-ins for an unclipped axis: beyond any coordinate a scene can produce in each precision.
_NO_CLIP = {"fp32": 3.0e38, "fp64": 1.0e300}
_TEXTURE_KIND = {"none": 0, "checker": 1, "dots": 2, "random_dots": 3}


def _colmajor(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return a 3x3 matrix's entries in GLSL's column-major order."""
    return np.asarray(M, dtype=np.float64).T.ravel()


@dataclass(frozen=True)
class Frame:
    """A rendered display image and what it took."""

    codes: NDArray[np.uint8]  # H x W code values, row 0 = top
    #: the kernel's draw over its rectangle, ms (the frame's clear finished before it starts,
    #: as the floor's draw has none: `floor_ms`)
    render_ms: float
    features: Features


@dataclass(frozen=True)
class Placement:
    """Where a display image goes in a larger target: its pixel (0, 0) at `origin` (target
    pixels, GL rows from the bottom), and with `interleave` 1 (2) only its rows (columns) of
    `parity`, counted from the image's top (left). A stereo display's eye image is drawn so,
    straight on the display frame; the image's own pixels are computed as they would be alone.
    """

    origin: tuple[int, int] = (0, 0)
    interleave: int = 0
    parity: int = 0


class GLRenderer:
    """Renders scenes with the GLSL kernel on one moderngl context."""

    def __init__(
        self, ctx: moderngl.Context, kernel: str | None = None, *,
        display: DisplayPath = "auto",
    ) -> None:  # fmt: skip
        if display not in ("auto", "compute", "fragment"):
            raise ValueError(f"display path {display!r}: use 'auto', 'compute' or 'fragment'")
        self.ctx = ctx
        #: how the display image is drawn: by the compute shader, by the fragment shader, or
        #: ("auto") by the compute shader from `COMPUTE_FROM_RAYS` rays up
        self.display: DisplayPath = display
        #: `kernel`: a variant of quadric.frag's text, for the bench's step costs only
        self.programs = ProgramCache(ctx, kernel)
        #: the compute shader's image, with a framebuffer to blit from, per target size
        self._display_targets: dict[
            tuple[int, int, int], tuple[moderngl.Texture, moderngl.Framebuffer]
        ] = {}
        self._vao: dict[int, moderngl.VertexArray] = {}
        self._lut: dict[tuple[object, ...], moderngl.Texture] = {}
        self._targets: dict[
            tuple[int, int], tuple[moderngl.Framebuffer, list[moderngl.Texture]]
        ] = {}
        self._floor: moderngl.Program | None = None

    # -- uniforms --------------------------------------------------------------------------

    def _set(self, prog: AnyProgram, name: str, values: object, dtype: str) -> None:
        if name not in UNIFORMS_BY_NAME:
            raise KeyError(f"{name!r} is not a uniform of the kernel (stimuli/gl/uniforms.py)")
        if name not in prog:  # compiled out in this specialisation
            return
        uniform = prog[name]
        assert isinstance(uniform, moderngl.Uniform), name
        uniform.write(np.asarray(values, dtype=dtype).tobytes())

    def _upload(
        self, prog: AnyProgram, scene: Scene, camera: Camera, prepared: list[PreparedSurface],
        precision: Precision,
    ) -> None:  # fmt: skip
        def put(name: str, values: object, dtype: str) -> None:
            self._set(prog, name, values, dtype)

        upload_uniforms(put, scene, camera, prepared, precision, textbook="u_tb_A" in prog)

    def _draw(self, prog: AnyProgram, fbo: moderngl.Framebuffer, camera: Camera,
              window: tuple[int, int, int, int], origin: tuple[int, int] = (0, 0),
              timed: bool = True) -> float:  # fmt: skip
        vao = self._vao.get(id(prog))
        if vao is None:
            vao = self.ctx.vertex_array(prog, [])
            self._vao[id(prog)] = vao
        i_lo, i_hi, j_lo, j_hi = window
        fbo.use()
        # GL's scissor box counts rows from the bottom
        fbo.scissor = (origin[0] + i_lo, origin[1] + camera.height - j_hi, i_hi - i_lo, j_hi - j_lo)
        start = time.perf_counter()
        if i_lo < i_hi and j_lo < j_hi:
            vao.render(moderngl.TRIANGLES, vertices=3)
        if timed:
            self.ctx.finish()
        elapsed = (time.perf_counter() - start) * 1000.0
        # the scissor test also limits clears and blits: leave the whole frame enabled
        fbo.scissor = (0, 0, fbo.width, fbo.height)
        fbo.use()
        return elapsed

    # -- outputs ---------------------------------------------------------------------------

    def gbuffer(
        self,
        scene: Scene,
        camera: Camera,
        *,
        precision: Precision = "fp64",
        method: GLMethod = "robust",
    ) -> GBuffer:
        """Return the G-buffer of a scene from the GLSL kernel, in the NumPy reference's terms.

        `method="textbook"` solves with the textbook formula instead (for error studies).
        """
        with self.ctx:  # make this context current: others may have been used since
            return self._gbuffer(scene, camera, precision, method)

    def _gbuffer(
        self, scene: Scene, camera: Camera, precision: Precision, method: GLMethod
    ) -> GBuffer:
        start = time.perf_counter()
        camera = scene.camera_of(camera)
        prepared = [prepare_surface(s.quadric, camera) for s in scene.surfaces]
        features = scene_features(scene, fp64=precision == "fp64", gbuffer=True)
        features = replace(features, TEXTBOOK=method == "textbook")
        if features.TEXTBOOK and (features.SHADOWS or features.POINT_LIGHT):
            raise ValueError(
                "the textbook method is kept for error studies of a distant light without "
                "shadows; use the robust method for shadows and point lights"
            )
        prog = self.programs.get(features)
        self._upload(prog, scene, camera, prepared, precision)
        fbo, _ = self._gbuffer_targets((camera.width, camera.height))
        fbo.use()
        window = union_bounds([p.bounds for p in prepared])
        i_lo, i_hi, j_lo, j_hi = window
        # clear every target (surface word 0 = miss) over the window only: nothing else is read
        fbo.scissor = (i_lo, camera.height - j_hi, i_hi - i_lo, j_hi - j_lo)
        fbo.clear(0, 0, 0, 0)
        fbo.scissor = (0, 0, fbo.width, fbo.height)
        draw_ms = self._draw(prog, fbo, camera, window)
        h, w = j_hi - j_lo, i_hi - i_lo
        # read the window only (GL rows run bottom-up); float32 needs no third target
        words = [
            np.frombuffer(
                fbo.read(viewport=(i_lo, camera.height - j_hi, w, h), components=4,
                         attachment=k, dtype="u4"),
                dtype=np.uint32,
            ).reshape(h, w, 4)[::-1]
            for k in range(3 if precision == "fp64" else 2)
        ]  # fmt: skip
        out0, out1 = words[0], words[1]
        word = out0[..., 2]
        shadowed = (word >> np.uint32(31)).astype(bool) if scene.light.cast_shadows else None
        surface = (word & np.uint32(0x7FFFFFFF)).astype(np.int64)
        surface -= 1
        hit = surface >= 0
        if precision == "fp64":
            out2 = words[2]
            t = _doubles(out0[..., 0], out0[..., 1])
            normal = np.stack(
                [_doubles(out1[..., 0], out1[..., 1]), _doubles(out1[..., 2], out1[..., 3]),
                 _doubles(out2[..., 0], out2[..., 1])], axis=-1)  # fmt: skip
        else:  # a view of 32-bit words as float32 needs no copy, whatever the strides
            t = out0[..., 0].view(np.float32).astype(np.float64)
            normal = out1[..., :3].view(np.float32).astype(np.float64)
        lum = out0[..., 3].view(np.float32).astype(np.float64)
        # outside the hits: the reference's conventions (NaN geometry; no normal at an apex)
        miss = ~hit
        np.copyto(t, np.nan, where=miss)
        miss |= (normal[..., 0] == 0.0) & (normal[..., 1] == 0.0) & (normal[..., 2] == 0.0)
        np.copyto(normal, np.nan, where=miss[..., None])

        def derive() -> ViewGeometry:  # on first use: a comparison of t and normals skips it
            jj, ii = np.mgrid[j_lo:j_hi, i_lo:i_hi]
            origins = camera.ray_origins(ii, jj) if camera.orthographic else None
            return ViewGeometry.of(t, normal, camera.ray_directions(ii, jj), origins)

        return GBuffer(
            width=camera.width, height=camera.height, window=window, hit=hit, surface=surface,
            t=t, normal=normal, luminance=lum, background_luminance=scene.background_luminance,
            render_ms=(time.perf_counter() - start) * 1000.0, derive=derive, draw_ms=draw_ms,
            shadowed=shadowed,
        )  # fmt: skip

    def _gbuffer_targets(
        self, size: tuple[int, int]
    ) -> tuple[moderngl.Framebuffer, list[moderngl.Texture]]:
        """Return the G-buffer's three unsigned-integer targets of a screen size, made once
        (allocating 3 x 33 MB at 1920 x 1080 costs more than reading a window back)."""
        held = self._targets.get(size)
        if held is None:
            for fbo, targets in self._targets.values():  # one size at a time is kept
                fbo.release()
                for tex in targets:
                    tex.release()
            self._targets.clear()
            targets = [self.ctx.texture(size, 4, dtype="u4") for _ in range(3)]
            held = (self.ctx.framebuffer(color_attachments=targets), targets)
            self._targets[size] = held
        return held

    def lut_texture(self, encoding: DisplayEncoding) -> moderngl.Texture:
        """Return (building once) the LUT texture of a display encoding: texel i holds entries
        i and i + 1 (the last entry twice), the two that the kernel interpolates between."""
        key = encoding.curve_key()  # a drive-value encoding reads the same table
        tex = self._lut.get(key)
        if tex is None:
            table = encoding.lut().astype(np.float32)
            pairs = np.stack([table, np.append(table[1:], table[-1:])], axis=-1)
            tex = self.ctx.texture((table.size, 1), 2, pairs.tobytes(), dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._lut[key] = tex
        return tex

    def image(
        self,
        scene: Scene,
        camera: Camera,
        encoding: DisplayEncoding,
        *,
        precision: Precision = "fp32",
        dither: bool = False,
        fbo: moderngl.Framebuffer | None = None,
        all_features: bool = False,
        method: GLMethod = "robust",
        cull: bool = True,
    ) -> Frame:
        """Return the display image of a scene: 8-bit code values through the display's LUT.

        The background outside the scene's rectangle gets the same code as inside it.
        `all_features` compiles every optional feature in (for measuring what leaving them out
        saves); with neutral uniforms it draws the same image. `method="textbook"` uses the
        textbook solve (error studies); `cull=False` draws every pixel of the screen instead of
        the surfaces' bounds rectangle (for measuring what bounds culling saves).
        """
        with self.ctx:  # make this context current: others may have been used since
            return self._image(
                scene, camera, encoding, precision, dither, fbo, all_features, method, cull
            )

    def drive(
        self, scene: Scene, camera: Camera, encoding: DisplayEncoding, *,
        precision: Precision = "fp32",
    ) -> NDArray[np.float32]:  # fmt: skip
        """Return the display image of a scene in drive values (rows top first): what the
        kernel's final step gives an output formatter, for an encoding with `drive` set."""
        if not encoding.drive:
            raise ValueError("GLRenderer.drive needs an encoding with drive=True")
        with self.ctx:
            camera = scene.camera_of(camera)
            tex = self.ctx.texture((camera.width, camera.height), 4, dtype="f4")
            fbo = self.ctx.framebuffer(color_attachments=[tex])
            try:
                self._render(scene, camera, encoding, precision, False, fbo, False, "robust", True)
                raw = fbo.read(components=1, dtype="f4")
            finally:
                fbo.release()
                tex.release()
        img = np.frombuffer(raw, dtype=np.float32).reshape(camera.height, camera.width)
        return np.ascontiguousarray(img[::-1])

    def floor_ms(self, scene: Scene, camera: Camera, fbo: moderngl.Framebuffer) -> float:
        """Return the milliseconds of a constant-colour shader over the rectangle `image`
        draws for this scene (`stimuli/shaders/floor.frag`): the renderer's floor, against
        which the bench states each kernel's cost."""
        with self.ctx:
            if self._floor is None:
                self._floor = self.ctx.program(vertex_shader=versioned("fullscreen.vert"),
                                               fragment_shader=versioned("floor.frag"))  # fmt: skip
            self._floor["u_level"].value = 0.5  # type: ignore[union-attr]
            camera = scene.camera_of(camera)
            window = union_bounds([prepare_surface(s.quadric, camera).bounds
                                   for s in scene.surfaces])  # fmt: skip
            return self._draw(self._floor, fbo, camera, window)

    def draw_image(
        self,
        scene: Scene,
        camera: Camera,
        encoding: DisplayEncoding,
        fbo: moderngl.Framebuffer,
        *,
        precision: Precision = "fp32",
        dither: bool = False,
        settle: bool = False,
    ) -> float:
        """Draw the display image of a scene into `fbo` as `image` does, without reading it
        back (a session frame that shows it at once); return the draw's milliseconds.

        The frame's clear (the background outside the kernel's rectangle) is queued with the
        draw, so a session frame pays for one pass over the frame, and the time includes it.
        `settle=True` finishes the clear first, so that the time is the kernel's alone, over
        its rectangle, as `floor_ms` times the floor's (the bench's kernel against floor)."""
        with self.ctx:
            ms, _ = self._render(
                scene, camera, encoding, precision, dither, fbo, False, "robust", True, settle
            )
            return ms

    def draw_placed(
        self,
        scene: Scene,
        camera: Camera,
        encoding: DisplayEncoding,
        fbo: moderngl.Framebuffer,
        placement: Placement,
        *,
        precision: Precision = "fp32",
        dither: bool = False,
    ) -> None:
        """Draw the display image of a scene into part of `fbo` (`Placement`): the pixels the
        surfaces can cover, each as `image` computes it; nothing else is touched (no clear:
        the caller clears the frame once, with the background). The draw is queued, not
        waited for. The target's colour mask applies (an anaglyph's channel). The caller makes
        the context current (`with ctx:`) around all of a frame's draws: leaving one here would
        leave no context current for the rest of the frame."""
        self._render(scene, camera, encoding, precision, dither, fbo, False, "robust", True,
                     placement=placement)  # fmt: skip

    def _image(
        self,
        scene: Scene,
        camera: Camera,
        encoding: DisplayEncoding,
        precision: Precision,
        dither: bool,
        fbo: moderngl.Framebuffer | None,
        all_features: bool,
        method: GLMethod,
        cull: bool,
    ) -> Frame:
        own = fbo is None
        if fbo is None:
            fbo = self.ctx.simple_framebuffer((camera.width, camera.height), components=4)
        ms, features = self._render(
            scene, camera, encoding, precision, dither, fbo, all_features, method, cull, True
        )
        if encoding.drive:
            raise ValueError("a drive-value encoding's image is read with GLRenderer.drive")
        raw = fbo.read(components=1)
        codes = np.frombuffer(raw, dtype=np.uint8).reshape(camera.height, -1)[::-1, : camera.width]
        if own:
            fbo.release()
        return Frame(codes=np.ascontiguousarray(codes), render_ms=ms, features=features)

    def _render(
        self,
        scene: Scene,
        camera: Camera,
        encoding: DisplayEncoding,
        precision: Precision,
        dither: bool,
        fbo: moderngl.Framebuffer,
        all_features: bool,
        method: GLMethod,
        cull: bool,
        settle: bool = False,
        placement: Placement | None = None,
    ) -> tuple[float, Features]:
        camera = scene.camera_of(camera)
        prepared = [prepare_surface(s.quadric, camera) for s in scene.surfaces]
        features = scene_features(scene, fp64=precision == "fp64", gbuffer=False, dither=dither,
                                  drive=encoding.drive)  # fmt: skip
        window = union_bounds([p.bounds for p in prepared])
        if not cull:
            window = (0, camera.width, 0, camera.height)
        if placement is not None:
            features = replace(features, PLACED=True)
        elif self._computes(window, scene.antialias):
            features = replace(features, COMPUTE=DISPLAY_PIXELS)
        if all_features:
            features = replace(
                features,
                ROTATED=True,
                FULL_A=True,
                CLIP=True,
                TEX_CHECKER=True,
                TEX_DOTS=True,
                TEX_RANDOM_DOTS=True,
                TEX_DOT_LIFETIME=True,
                SPECULAR=True,
            )
        features = replace(features, TEXTBOOK=method == "textbook")
        if features.TEXTBOOK and (features.SHADOWS or features.POINT_LIGHT):
            raise ValueError(
                "the textbook method is kept for error studies of a distant light without "
                "shadows; use the robust method for shadows and point lights"
            )
        prog = self.programs.get(features)
        self._upload(prog, scene, camera, prepared, precision)
        lut = self.lut_texture(encoding)
        lut.use(location=0)
        self._set(prog, "u_lut", [0], "i4")
        self._set(prog, "u_lut_size", [lut.width], "i4")
        if placement is not None:
            self._set(prog, "u_origin", placement.origin, "f4")
            self._set(prog, "u_interleave", [placement.interleave, placement.parity], "i4")
            self._draw(prog, fbo, camera, window, placement.origin, timed=False)
            return float("nan"), features  # queued with the rest of its frame: not timed
        fbo.use()
        fbo.scissor = (0, 0, camera.width, camera.height)
        bg = float(encoding.shader_value(np.array([scene.background_luminance]))[0])
        fbo.clear(bg, bg, bg, 1.0)
        if settle:  # the clear done before the timed draw: the time is the kernel's alone
            self.ctx.finish()
        if features.COMPUTE:
            assert isinstance(prog, moderngl.ComputeShader)
            return self._dispatch(prog, fbo, camera, window, encoding.drive), features
        return self._draw(prog, fbo, camera, window), features

    def _computes(self, window: tuple[int, int, int, int], antialias: int) -> bool:
        """Whether the display image over `window` is drawn by the compute shader."""
        if self.display != "auto":
            return self.display == "compute"
        i_lo, i_hi, j_lo, j_hi = window
        return (i_hi - i_lo) * (j_hi - j_lo) * antialias**2 >= COMPUTE_FROM_RAYS

    def _dispatch(self, prog: moderngl.ComputeShader, fbo: moderngl.Framebuffer, camera: Camera,
                  window: tuple[int, int, int, int], drive: bool = False) -> float:  # fmt: skip
        """Compute the display image's pixels over `window` into an image the size of `fbo`,
        then blit that rectangle into `fbo`; return the milliseconds of both."""
        target, source = self._display_target(fbo.size, drive)
        i_lo, i_hi, j_lo, j_hi = window
        self._set(prog, "u_target", [1], "i4")
        target.bind_to_image(1, read=False, write=True)
        # GL's rows count from the bottom: the rectangle's first row there is H - j_hi
        self._set(prog, "u_base", [i_lo, camera.height - j_hi], "i4")
        per_group = DISPLAY_PIXELS * WORKGROUP[0]
        groups = (-(-(i_hi - i_lo) // per_group), -(-(j_hi - j_lo) // WORKGROUP[1]))
        start = time.perf_counter()
        if i_lo < i_hi and j_lo < j_hi:
            prog.run(groups[0], groups[1], 1)
            # the image's stores seen by the blit that reads it
            self.ctx.memory_barrier(moderngl.FRAMEBUFFER_BARRIER_BIT)
            fbo.use()
            # the scissor limits the blit to the rectangle: the rest of fbo keeps its clear
            fbo.scissor = (i_lo, camera.height - j_hi, i_hi - i_lo, j_hi - j_lo)
            self.ctx.copy_framebuffer(fbo, source)
        self.ctx.finish()
        elapsed = (time.perf_counter() - start) * 1000.0
        fbo.scissor = (0, 0, fbo.width, fbo.height)
        fbo.use()
        return elapsed

    def _display_target(
        self, size: tuple[int, int], drive: bool = False
    ) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        """Return the compute shader's image of a target size (RGBA8, or float32 RGBA for
        drive values), with a framebuffer that reads it, made once (one kind of target at a
        time is kept)."""
        held = self._display_targets.get((*size, int(drive)))
        if held is None:
            for tex, fb in self._display_targets.values():
                fb.release()
                tex.release()
            self._display_targets.clear()
            tex = self.ctx.texture(size, 4, dtype="f4" if drive else "f1")
            held = (tex, self.ctx.framebuffer(color_attachments=[tex]))
            self._display_targets[(*size, int(drive))] = held
        return held


def upload_uniforms(
put: Callable[[str, object, str], None], scene: Scene, camera: Camera,
prepared: list[PreparedSurface], precision: Precision, *, textbook: bool = False,
) -> None:  # fmt: skip
    """Give `put(name, values, dtype)` every uniform of the kernel for a scene: the one
    preparation of the uniforms, for a moderngl program (`GLRenderer`) and for a WebGL2 page
    (`uniform_values`)."""
    real = "f8" if precision == "fp64" else "f4"
    cx, cy = camera.axis_px
    put("u_screen", [camera.width, camera.height], "f4")
    put("u_camera", [cx, cy, camera.z_p], real)
    put("u_bounds", [p.bounds for p in prepared], "f4")
    put("u_to_local", [_colmajor(p.rotation.T) for p in prepared], real)
    put("u_to_eye", [_colmajor(p.rotation) for p in prepared], real)
    put("u_A", [_colmajor(p.A) for p in prepared], real)
    put("u_h1", [p.h1 for p in prepared], real)
    put("u_f1", [p.f1 for p in prepared], real)
    put("u_t0", [p.t0 for p in prepared], real)
    put("u_p0", [p.pixel0 for p in prepared], real)
    put("u_e", [p.e_local for p in prepared], real)
    put("u_u1", [p.u1 for p in prepared], real)
    big = _NO_CLIP[precision]
    lo = [
        np.full(3, -big) if p.quadric.clip is None else np.maximum(p.quadric.clip.lo, -big)
        for p in prepared
    ]
    hi = [
        np.full(3, big) if p.quadric.clip is None else np.minimum(p.quadric.clip.hi, big)
        for p in prepared
    ]
    if textbook:  # the textbook variant
        _upload_textbook(put, prepared, real)
    put("u_clip_matrix", [_colmajor(p.clip_matrix) for p in prepared], real)
    put("u_clip_offset", [p.clip_offset for p in prepared], real)
    put("u_clip_lo", lo, real)
    put("u_clip_hi", hi, real)
    light = scene.light
    towards = light_direction(light)
    put("u_light", towards, real)
    put("u_light_local", [p.rotation.T @ towards for p in prepared], real)
    put("u_x1", [p.x1 for p in prepared], real)
    if light.position_px is not None:
        pos = np.asarray(light.position_px, dtype=np.float64)
        put("u_light_pos", pos, real)
        put("u_light_pos_local", [p.rotation.T @ (pos - p.x1) for p in prepared],
                  real)  # fmt: skip
        ref = light.falloff_reference_px
        put("u_falloff", [0.0 if ref is None else ref * ref], real)
    put("u_ambient", [light.ambient], real)
    put("u_intensity", [light.intensity], real)
    put("u_background", [scene.background_luminance], "f4")
    surfs = scene.surfaces
    put("u_albedo", [s.material.albedo for s in surfs], real)
    put("u_specular", [s.material.specular for s in surfs], real)
    put("u_shininess", [s.material.shininess for s in surfs], "f4")
    put("u_tex_kind", [_TEXTURE_KIND[s.texture.kind] for s in surfs], "i4")
    put("u_tex_size", [s.texture.size_px for s in surfs], real)
    put("u_tex_contrast", [s.texture.contrast for s in surfs], real)
    put("u_dot_radius", [s.texture.dot_radius_px for s in surfs], real)
    put("u_tex_seed", [s.texture.seed for s in surfs], "u4")
    ticks = [s.texture.dot_ticks() for s in surfs]
    put("u_tex_aging", [int(t is not None) for t in ticks], "i4")
    put("u_tex_ticks", [t or 0 for t in ticks], "u4")


def _upload_textbook(
    put: Callable[[str, object, str], None], prepared: list[PreparedSurface], real: str
) -> None:
    """Upload the textbook method's eye-frame Q, as `intersect_textbook` scales it."""
    Qs = [textbook_matrix(p.quadric) for p in prepared]
    put("u_tb_A", [_colmajor(Q[:3, :3]) for Q in Qs], real)
    put("u_tb_b", [Q[:3, 3] for Q in Qs], real)
    put("u_tb_c", [Q[3, 3] for Q in Qs], real)
    local = [p.quadric.rotation.T for p in prepared]
    put("u_tb_local", [_colmajor(M) for M in local], real)
    offsets = [-(M @ p.quadric.center) for M, p in zip(local, prepared, strict=True)]
    put("u_tb_local_offset", offsets, real)
    eye = [p.quadric.clip is not None and p.quadric.clip.frame == "eye" for p in prepared]
    clip = [np.eye(3) if e else M for e, M in zip(eye, local, strict=True)]
    clip_off = [np.zeros(3) if e else o for e, o in zip(eye, offsets, strict=True)]
    put("u_tb_clip", [_colmajor(M) for M in clip], real)
    put("u_tb_clip_offset", clip_off, real)


def uniform_values(scene: Scene, camera: Camera,
                   precision: Precision = "fp32") -> dict[str, NDArray[Any]]:  # fmt: skip
    """Every uniform the kernel's upload sets for a scene, by name (flat arrays: matrices
    column-major, per-surface values surface after surface), as a program receives them: what
    a WebGL2 page sets (`quadprobe.stimuli.gl.webgl`). No GL context is needed."""
    camera = scene.camera_of(camera)
    prepared = [prepare_surface(s.quadric, camera) for s in scene.surfaces]
    values: dict[str, NDArray[Any]] = {}

    def put(name: str, v: object, dtype: str) -> None:
        if name not in UNIFORMS_BY_NAME:
            raise KeyError(f"{name!r} is not a uniform of the kernel (stimuli/gl/uniforms.py)")
        values[name] = np.asarray(v, dtype=dtype).ravel()

    upload_uniforms(put, scene, camera, prepared, precision)
    return values


def _doubles(lo: NDArray[np.uint32], hi: NDArray[np.uint32]) -> NDArray[np.float64]:
    """Return the float64 values whose low and high 32-bit words are given."""
    bits = (hi.astype(np.uint64) << np.uint64(32)) | lo.astype(np.uint64)
    out: NDArray[np.float64] = bits.view(np.float64)
    return out
