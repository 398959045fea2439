"""quadprobe's Python interface, for building experiments in another runner or a notebook.

Three calls cover what another program needs of quadprobe: an experiment file validated into
plain objects, a scene rendered to an array by either backend, and the probe points with their
true surface geometry.

>>> import quadprobe
>>> exp = quadprobe.load_experiment(quadprobe.example("demo.yaml"))
>>> sorted(exp.scenes)
['egg', 'saddle']
>>> g = quadprobe.render(exp, "egg", output="gbuffer")
>>> round(float(g.full("slant_deg")[540, 960]), 2)
3.89
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal, overload

import numpy as np
from numpy.typing import NDArray

from quadprobe.config import Experiment, ResolvedProbe, build_experiment, resolve_probes
from quadprobe.examples import example_path
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.prepare import Precision
from quadprobe.stimuli.probes import ProbeError
from quadprobe.stimuli.scene import Scene, with_dot_seeds
from quadprobe.stimuli.stereo import Eye, eye_view
from quadprobe.stimuli.tracer import render_gbuffer

if TYPE_CHECKING:
    from quadprobe.stimuli.gl.context import Backend as ContextBackend

Backend = Literal["numpy", "glsl"]


class RenderError(ValueError):
    """What a render cannot do as asked (no such scene, an eye a monocular display lacks, a
    stereo frame with no single image, a pose of a still scene); the message says what to give
    instead, and `about` names the argument at fault (``scene``, ``eye`` or ``time_s``)."""

    def __init__(self, message: str, about: str) -> None:
        super().__init__(message)
        self.about = about


@dataclass
class Rendering:
    """One scene rendered (`render_scene`): what was asked for, and how it went."""

    #: display code values (H x W, or H x W x 3 for an anaglyph frame), row 0 at the top
    codes: NDArray[np.uint8] | None
    #: the G-buffer (a stereo eye's points in the cyclopean frame)
    gbuffer: GBuffer | None
    #: each repetition's render time (ms); a composed stereo frame's, eye by eye
    times_ms: list[float] = field(default_factory=list)
    #: the kernel's arithmetic, as chosen
    precision: str = "fp64"
    #: how it was drawn: the precision `auto` chose, the GL renderer and its context
    note: str = ""
    #: what was drawn besides the scene: its pose's time, the eye, the display frame
    what: str = ""


def render_scene(
    exp: Experiment,
    scene: str,
    *,
    backend: Backend = "numpy",
    precision: Precision | Literal["auto"] = "auto",
    eye: Eye | None = None,
    time_s: float | None = None,
    dot_seeds: tuple[int, ...] | None = None,
    codes: bool = True,
    gbuffer: bool = False,
    repeat: int = 1,
    context: ContextBackend | None = None,
) -> Rendering:
    """Render one scene: its display codes and/or its G-buffer, `repeat` times (the last kept).

    A stereo experiment draws the view of `eye`; without one, its codes are the display frame
    of both eyes composed as the display shows them (an anaglyph's in RGB), which modes that
    show one eye at a time do not have. `time_s` poses a moving scene at that time; `context`
    names the GL context for the GLSL backend (``egl`` or ``osmesa``; default: the first that
    works). Raises RenderError for what cannot be drawn as asked, and
    `quadprobe.stimuli.gl.context.ContextError` when no GL context opens.
    """
    if scene not in exp.scenes:
        raise RenderError(f"no scene {scene!r} (scenes: {', '.join(exp.scenes)})", "scene")
    if backend == "numpy" and precision == "auto":
        precision = "fp64"
    s = exp.scenes[scene]
    what = ""
    if dot_seeds is not None:
        s = with_dot_seeds(s, tuple(int(k) for k in dot_seeds))
    if time_s is not None:
        if not s.animated:
            raise RenderError(f"scene {scene!r} does not change over time (no motion, no dot "
                              "lifetime)", "time_s")  # fmt: skip
        s = s.at(time_s)
        what = f", pose at {time_s:g} s"
    st = exp.display.stereo
    if st is None:
        if eye is not None:
            raise RenderError(f"{exp.name} is monocular (its display has no stereo)", "eye")
        out = _render_view(exp, s, exp.camera, backend, precision, codes, gbuffer, repeat,
                           context)  # fmt: skip
    elif eye is not None:
        view = eye_view(s, st.screen(exp.camera), eye, st.half_px)
        out = _render_view(exp, view.scene, view.camera, backend, precision, codes, gbuffer,
                           repeat, context)  # fmt: skip
        if out.gbuffer is not None:
            out.gbuffer = view.gbuffer_in_cyclopean_frame(out.gbuffer)
        what += f", {eye} eye"
    else:
        if gbuffer or not codes:
            raise RenderError("a stereo scene has one G-buffer per eye: name the eye", "eye")
        out = _composed_frame(exp, s, backend, precision, repeat, context)
        what += f", {st.mode} display frame of both eyes"
    out.what = what
    return out


def _render_view(
    exp: Experiment, scene: Scene, camera: Camera, backend: Backend,
    precision: Precision | Literal["auto"], codes: bool, gbuffer: bool, repeat: int,
    context: ContextBackend | None,
) -> Rendering:  # fmt: skip
    """Render one view (the monocular one, or one eye's) with the chosen backend."""
    if backend == "numpy":
        assert precision != "auto"
        times: list[float] = []
        g: GBuffer | None = None
        for _ in range(repeat):
            g = render_gbuffer(scene, camera, precision=precision)
            times.append(g.render_ms)
        assert g is not None
        image = exp.encoding.to_8bit(g.full("luminance").astype(np.float64)) if codes else None
        return Rendering(image, g, times, precision)
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer

    note = ""
    if precision == "auto":
        precision, bound = choose_precision(scene, camera)
        note = f"; auto chose {precision} (predicted float32 normal error {bound:.2g} deg)"
    ctx = headless_context(context)
    times = []
    g = None
    image = None
    try:
        renderer = GLRenderer(ctx.ctx)
        dither = exp.display.dither
        for _ in range(repeat):
            if gbuffer or not codes:
                g = renderer.gbuffer(scene, camera, precision=precision)
                times.append(g.render_ms)
            else:
                frame = renderer.image(scene, camera, exp.encoding, precision=precision,
                                       dither=dither)  # fmt: skip
                times.append(frame.render_ms)
                image = frame.codes
        if codes and image is None:
            image = renderer.image(scene, camera, exp.encoding, precision=precision,
                                   dither=dither).codes  # fmt: skip
        note = f"{note}; {ctx.renderer} through {ctx.backend}"
    finally:
        ctx.release()
    return Rendering(image, g, times, precision, note)


def _composed_frame(
    exp: Experiment, scene: Scene, backend: Backend, precision: Precision | Literal["auto"],
    repeat: int, context: ContextBackend | None,
) -> Rendering:  # fmt: skip
    """Render both eyes of a stereo scene and compose the display frame (codes; RGB for an
    anaglyph)."""
    from quadprobe.stimuli.stereo import EYES, ONE_EYE_AT_A_TIME

    st = exp.display.stereo
    assert st is not None
    if st.mode in ONE_EYE_AT_A_TIME:
        raise RenderError(f"mode {st.mode} shows one eye at a time, so there is no single "
                          "display frame: name the eye", "eye")  # fmt: skip
    screen = st.screen(exp.camera)
    times: list[float] = []
    images: list[NDArray[np.uint8]] = []
    lums: list[NDArray[np.float64]] = []
    last = Rendering(None, None)
    for eye in EYES:
        view = eye_view(scene, screen, eye, st.half_px)
        anaglyph = st.mode == "anaglyph"
        last = _render_view(exp, view.scene, view.camera, backend, precision, not anaglyph,
                            anaglyph, repeat, context)  # fmt: skip
        times += last.times_ms
        if anaglyph:
            assert last.gbuffer is not None
            lums.append(last.gbuffer.full("luminance").astype(np.float64))
        else:
            assert last.codes is not None
            images.append(last.codes)
    frame = st.display_frame(exp.camera, exp.encoding, scene.background_luminance, images, lums)
    return Rendering(frame, None, times, last.precision, last.note)


def load_experiment(path: str | Path) -> Experiment:
    """Return a validated experiment; raise `quadprobe.ConfigError` (its `problems`) if not valid.

    Probes are not resolved here (see `find_probes`).
    """
    return build_experiment(Path(path), resolve=False)[0]


def example(name: str) -> Path:
    """Return the path of a bundled example experiment (`demo.yaml`, `grid.yaml`, ...)."""
    return example_path(name)


def find_probes(exp: Experiment) -> list[ResolvedProbe]:
    """Return every probe of an experiment (grids expanded) with its point, normal, slant, tilt.

    Each `ResolvedProbe` has `spec` (id, scene) and `point` (image position `image_xy`, the eye-
    frame `point` and visible-side `normal`, `slant_deg`/`tilt_deg` in the view convention and
    `slant_axis_deg`/`tilt_axis_deg` in the axis convention), all from the float64 reference.
    """
    out = []
    for spec, point in resolve_probes(exp):
        if isinstance(point, ProbeError):
            raise point
        out.append(ResolvedProbe(spec, point))
    return out


@overload
def render(
    exp: Experiment,
    scene: str,
    *,
    output: Literal["gbuffer"],
    backend: Backend = ...,
    precision: Precision | Literal["auto"] = ...,
    eye: Eye | None = ...,
    dot_seeds: tuple[int, ...] | None = ...,
) -> GBuffer: ...
@overload
def render(
    exp: Experiment,
    scene: str,
    *,
    output: Literal["codes"] = ...,
    backend: Backend = ...,
    precision: Precision | Literal["auto"] = ...,
    eye: Eye | None = ...,
    dot_seeds: tuple[int, ...] | None = ...,
) -> NDArray[np.uint8]: ...
@overload
def render(
    exp: Experiment,
    scene: str,
    *,
    output: Literal["luminance"],
    backend: Backend = ...,
    precision: Precision | Literal["auto"] = ...,
    eye: Eye | None = ...,
    dot_seeds: tuple[int, ...] | None = ...,
) -> NDArray[np.float64]: ...
def render(
    exp: Experiment,
    scene: str,
    *,
    output: Literal["codes", "luminance", "gbuffer"] = "codes",
    backend: Backend = "numpy",
    precision: Precision | Literal["auto"] = "auto",
    eye: Eye | None = None,
    dot_seeds: tuple[int, ...] | None = None,
) -> NDArray[np.uint8] | NDArray[np.float64] | GBuffer:
    """Return one scene rendered: display codes, linear luminance, or the G-buffer.

    Parameters
    ----------
    output
        ``codes``: H x W uint8 display code values (through the display's calibration), row 0
        at the top; ``luminance``: H x W linear relative luminance (0..1); ``gbuffer``: every
        per-pixel quantity (`GBuffer`: hit, surface, t, point, normal, slant and tilt).
    backend
        ``numpy``: the float64 reference; ``glsl``: the shader observers see (a headless EGL or
        OSMesa context is opened and released).
    precision
        The kernel's arithmetic; ``auto`` is float64 for NumPy, and for GLSL float32 where its
        predicted normal error is below 0.01 degrees.
    eye
        For an experiment with ``display.stereo``: the eye whose view is drawn (required), on
        that eye's screen; a G-buffer's points are in the cyclopean frame, t along that eye's
        rays (`quadprobe.stimuli.stereo`).
    dot_seeds
        One texture seed per surface, for the pattern a session showed in a trial or frame of
        a scene whose random dots are resampled (`quadprobe.stimuli.scene.dot_seeds`).
    """
    if scene not in exp.scenes:
        raise KeyError(f"no scene {scene!r} (scenes: {', '.join(exp.scenes)})")
    if exp.display.stereo is not None and eye is None:
        raise ValueError(f"{exp.name} is a stereo experiment: pass eye='left' or eye='right'")
    if exp.display.stereo is None and eye is not None:
        raise ValueError(f"eye={eye!r}: {exp.name} is monocular (its display has no stereo)")
    done = render_scene(exp, scene, backend=backend, precision=precision, eye=eye,
                        dot_seeds=dot_seeds, codes=output == "codes",
                        gbuffer=output != "codes")  # fmt: skip
    if output == "codes":
        assert done.codes is not None
        return done.codes
    assert done.gbuffer is not None
    return (
        done.gbuffer if output == "gbuffer" else done.gbuffer.full("luminance").astype(np.float64)
    )
