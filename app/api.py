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

from pathlib import Path
from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

from quadprobe.config import Experiment, ResolvedProbe, build_experiment, resolve_probes
from quadprobe.examples import example_path
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.prepare import Precision
from quadprobe.stimuli.probes import ProbeError
from quadprobe.stimuli.scene import with_dot_seeds
from quadprobe.stimuli.stereo import Eye, eye_view
from quadprobe.stimuli.tracer import render_gbuffer

Backend = Literal["numpy", "glsl"]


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
    s, camera = exp.scenes[scene], exp.camera
    if dot_seeds is not None:
        s = with_dot_seeds(s, tuple(int(k) for k in dot_seeds))
    st = exp.display.stereo
    view = None
    if st is not None:
        if eye is None:
            raise ValueError(f"{exp.name} is a stereo experiment: pass eye='left' or eye='right'")
        view = eye_view(s, st.screen(exp.camera), eye, st.half_px)
        s, camera = view.scene, view.camera
    elif eye is not None:
        raise ValueError(f"eye={eye!r}: {exp.name} is monocular (its display has no stereo)")
    if backend == "numpy":
        g = render_gbuffer(s, camera, precision="fp64" if precision == "auto" else precision)
        if output == "gbuffer":
            return g if view is None else view.gbuffer_in_cyclopean_frame(g)
        lum = g.full("luminance").astype(np.float64)
        return lum if output == "luminance" else exp.encoding.to_8bit(lum)
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer

    kernel: Precision = choose_precision(s, camera)[0] if precision == "auto" else precision
    context = headless_context()
    try:
        renderer = GLRenderer(context.ctx)
        if output == "codes":
            frame = renderer.image(s, camera, exp.encoding, precision=kernel,
                                   dither=exp.display.dither)  # fmt: skip
            return frame.codes
        g = renderer.gbuffer(s, camera, precision=kernel)
        if output == "gbuffer":
            return g if view is None else view.gbuffer_in_cyclopean_frame(g)
        return g.full("luminance").astype(np.float64)
    finally:
        context.release()
