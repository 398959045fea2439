"""What cast shadows cost a frame: each scene drawn with and without them, side by side.

The four scenes of `experiments/contours.yaml` (an ellipsoid or a contour-matched relative
over a floor, a point light) and the same scenes lit by a distant light, at 1920 x 1080,
through the robust float32 kernel's display image (the session's path): the draw's median
over `repeat` draws after a warm-up, with shadows and with `cast_shadows: false`, interleaved
so that the two columns are measured under the same load. A shadowed frame traces one shadow
ray per pixel against every surface (its own by a division, the others by a full solve).

    quadprobe bench --study shadows [--quick] [--out DIR]
"""

from __future__ import annotations

import statistics
from dataclasses import replace
from pathlib import Path

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.config import build_experiment
from quadprobe.examples import example_path
from quadprobe.markdown import markdown_table
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.scene import Light, Scene


def _variants(scene: Scene) -> dict[str, Scene]:
    """The scene under its point light and under a distant light, each with shadows."""
    distant = Light(slant_deg=45.0, tilt_deg=120.0, ambient=scene.light.ambient,
                    intensity=scene.light.intensity, cast_shadows=True)  # fmt: skip
    return {"point light": scene, "distant light": replace(scene, light=distant)}


def run(out: Path, *, repeat: int = 40) -> str:
    """Time each scene with and without shadows; write out/shadows.md and return its text."""
    exp, _ = build_experiment(example_path("contours.yaml"), resolve=False)
    context = headless_context()
    ctx = context.ctx
    rows = []
    ratios = []
    try:
        renderer = GLRenderer(ctx)
        camera = exp.camera
        with ctx:
            fbo = ctx.simple_framebuffer((camera.width, camera.height), components=4)
        for sid, base in exp.scenes.items():
            for light_name, lit in _variants(base).items():
                plain = replace(lit, light=replace(lit.light, cast_shadows=False))
                precision, _ = choose_precision(lit, camera)
                pair = {"with": lit, "without": plain}
                times: dict[str, list[float]] = {k: [] for k in pair}
                for k in range(repeat + 5):
                    for name, scene in pair.items():
                        ms = renderer.draw_image(scene, camera, exp.encoding, fbo,
                                                 precision=precision)  # fmt: skip
                        if k >= 5:  # after the programs are compiled and warm
                            times[name].append(ms)
                shadowed = int(renderer.gbuffer(lit, camera, precision="fp32").full(
                    "shadowed").sum())  # fmt: skip
                w, wo = (statistics.median(times[n]) for n in ("with", "without"))
                ratios.append(w / wo)
                rows.append([sid, light_name, precision, str(shadowed), f"{wo:.2f}", f"{w:.2f}",
                             f"{w - wo:+.2f}", f"{w / wo:.2f}"])  # fmt: skip
        with ctx:
            fbo.release()
        renderer_name = f"{context.renderer} (through {context.backend})"
    finally:
        context.release()
    header = ["scene", "light", "precision", "shadowed px", "without ms", "with ms",
              "cost ms", "ratio"]  # fmt: skip
    text = "\n".join(
        [
            "# Cast shadows: frame cost",
            "",
            f"`experiments/contours.yaml`'s scenes at {exp.camera.width} x {exp.camera.height}, "
            f"each drawn {repeat} times with and without `cast_shadows` (interleaved; median draw "
            f"ms, glFinish); on {renderer_name}; CPU {cpu_model()}.",
            "",
            *markdown_table(header, rows, left_columns=3),
            f"Shadows multiply a frame's draw by {min(ratios):.2f} to {max(ratios):.2f} on these "
            "scenes (two surfaces each: every pixel's shadow ray is solved against both).",
        ]
    )
    out.mkdir(parents=True, exist_ok=True)
    (out / "shadows.md").write_text(text + "\n", encoding="utf-8")
    return text
