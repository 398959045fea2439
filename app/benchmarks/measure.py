"""Running a method on a scene: its G-buffer or image, timed as medians of repeated runs."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from quadprobe.benchmarks.catalogue import Method
from quadprobe.benchmarks.mesh import MeshDrawing, tessellate
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.gl.context import GLContext
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.prepare import Precision
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.tracer import render_gbuffer


def median_ms(run: Callable[[], float], repeat: int, warmup: int = 1) -> tuple[float, float]:
    """Return the median and minimum of `repeat` timed runs after `warmup` untimed ones."""
    for _ in range(warmup):
        run()
    times = [run() for _ in range(repeat)]
    return statistics.median(times), min(times)


class Bench:
    """The GL context, renderer and options of one benchmark run."""

    def __init__(self, context: GLContext, repeat: int, numpy_repeat: int) -> None:
        self.context = context
        self.gl = GLRenderer(context.ctx)
        self.repeat, self.numpy_repeat = repeat, numpy_repeat
        self.encoding = DisplayEncoding("sRGB")
        self._fbos: dict[tuple[int, int], Any] = {}

    def fbo(self, camera: Camera) -> Any:
        key = (camera.width, camera.height)
        if key not in self._fbos:
            with self.context.ctx:
                self._fbos[key] = self.context.ctx.simple_framebuffer(key, components=4)
        return self._fbos[key]

    def precision(self, method: Method, scene: Scene, camera: Camera) -> Precision:
        if method.precision == "auto":
            return choose_precision(scene, camera)[0]
        return method.precision

    def run(
        self, method: Method, scene: Scene, camera: Camera, *, time_it: bool = True
    ) -> tuple[GBuffer, float, float, int]:
        """Return (G-buffer, median ms, min ms, triangles) of a method on a scene."""
        scene = replace(scene, antialias=method.aa)
        nan = math.nan
        if method.family == "numpy":
            prec: Precision = "fp64" if method.precision == "fp64" else "fp32"

            def numpy_once() -> GBuffer:
                return render_gbuffer(scene, camera, precision=prec, method=method.solve)

            g = numpy_once()
            if not time_it:
                return g, nan, nan, 0
            times = [g.render_ms] + [numpy_once().render_ms for _ in range(self.numpy_repeat - 1)]
            return g, statistics.median(times), min(times), 0
        if method.family == "glsl":
            prec = self.precision(method, scene, camera)
            g = self.gl.gbuffer(scene, camera, precision=prec, method=method.solve)
            if not time_it:
                return g, nan, nan, 0
            fbo = self.fbo(camera)

            def glsl_once() -> float:
                return self.gl.image(
                    scene, camera, self.encoding, precision=prec, method=method.solve, fbo=fbo
                ).render_ms

            med, low = median_ms(glsl_once, self.repeat)
            return g, med, low, 0
        assert method.mesh is not None
        style, n = method.mesh
        mesh = tessellate(scene.surfaces[0].quadric, style, n)
        drawing = MeshDrawing(self.context.ctx, mesh, scene, camera)
        try:
            g = drawing.gbuffer()
            med = low = nan
            if time_it:
                med, low = median_ms(drawing.image_ms, self.repeat)
        finally:
            drawing.release()
        return g, med, low, mesh.n_triangles

    def floor(self, scene: Scene, camera: Camera) -> tuple[float, float]:
        """Return (median ms, min ms) of the renderer's floor over this scene's rectangle: a
        constant-colour shader (`GLRenderer.floor_ms`)."""
        fbo = self.fbo(camera)
        return median_ms(lambda: self.gl.floor_ms(scene, camera, fbo), self.repeat)

    def release(self) -> None:
        with self.context.ctx:
            for fbo in self._fbos.values():
                fbo.release()
