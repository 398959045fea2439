"""Times the GLSL renderer at 1920 x 1080 beside the float64 NumPy reference, in one run.

For each scene: the NumPy float64 G-buffer (median of --numpy-repeat), and the GLSL display image
(median of --repeat, after a warm-up draw that includes compiling the program) in float32, in
float64, and in float32 with every optional feature compiled in (the same image, checked), so the
cost of what specialisation leaves out is a measured ratio.

    PYTHONPATH=. python bench/glsl.py [--repeat 20] [--numpy-repeat 5] [--out bench-output/glsl.md]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

import numpy as np

from bench.reference import cpu_model
from stimuli.camera import Camera
from stimuli.colour import DisplayEncoding
from stimuli.geometry import make_surface
from stimuli.gl.context import headless_context
from stimuli.gl.renderer import GLRenderer
from stimuli.reference import render_gbuffer
from stimuli.scene import Material, Scene, SceneSurface, Texture

CAMERA = Camera.from_display((1920, 1080), (52.7, 29.6), 57.0)


def scenes() -> dict[str, Scene]:
    """Return the benchmark scenes: two sizes of ellipsoid, the textured saddle, a full screen."""
    small = make_surface(
        "ellipsoid", semi_axes=[100, 90, 80], rotate_deg=[("z", 30)], translate=[0, 0, 2400]
    )
    egg = make_surface(
        "ellipsoid", semi_axes=[240, 180, 150], rotate_deg=[("z", 30), ("x", 10)],
        translate=[0, 0, 2400],
    )  # fmt: skip
    saddle = make_surface(
        "hyperbolic_paraboloid", semi_axes=[200, 200], depth_scale=150, rotate_deg=[("x", -60)],
        translate=[0, 0, 2400], clip={"u": (-260, 260), "v": (-260, 260)},
    )  # fmt: skip
    sphere = make_surface("sphere", semi_axes=[5000], translate=[0, 0, 6000])
    textured = SceneSurface(saddle, Material(0.75, 0.2, 30), Texture("checker", 40, 0.3))
    return {
        "200 px ellipsoid": Scene("e", (SceneSurface(small),)),
        "demo egg (480 px)": Scene("egg", (SceneSurface(egg),)),
        "demo saddle (checker, highlight, 2x2 AA)": Scene("saddle", (textured,), antialias=2),
        "full-screen sphere": Scene("s", (SceneSurface(sphere),)),
    }


def _median_ms(
    renderer: GLRenderer,
    scene: Scene,
    enc: DisplayEncoding,
    fbo: object,
    repeat: int,
    *,
    precision: str,
    all_features: bool = False,
) -> float:
    """Return the median draw time after one warm-up draw (which compiles the program)."""

    def once() -> float:
        return renderer.image(
            scene,
            CAMERA,
            enc,
            fbo=fbo,
            precision=precision,
            all_features=all_features,  # type: ignore[arg-type]
        ).render_ms

    once()
    return statistics.median(once() for _ in range(repeat))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--numpy-repeat", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path("bench-output/glsl.md"))
    args = ap.parse_args()
    context = headless_context()
    renderer = GLRenderer(context.ctx)
    enc = DisplayEncoding("sRGB")
    with context.ctx:
        fbo = context.ctx.simple_framebuffer((CAMERA.width, CAMERA.height), components=4)
    rows = []
    for name, scene in scenes().items():
        print(f"{name} ...", file=sys.stderr, flush=True)
        numpy_ms = statistics.median(
            render_gbuffer(scene, CAMERA).render_ms for _ in range(args.numpy_repeat)
        )
        fp32 = _median_ms(renderer, scene, enc, fbo, args.repeat, precision="fp32")
        fp64 = _median_ms(renderer, scene, enc, fbo, args.repeat, precision="fp64")
        full = _median_ms(
            renderer, scene, enc, fbo, args.repeat, precision="fp32", all_features=True
        )
        lean_img = renderer.image(scene, CAMERA, enc, fbo=fbo).codes.copy()
        full_img = renderer.image(scene, CAMERA, enc, fbo=fbo, all_features=True).codes
        assert np.array_equal(lean_img, full_img), (
            f"{name}: the all-features program drew another image"
        )
        rows.append((name, numpy_ms, fp32, fp64, full))
    head = (
        f"GLSL display image vs NumPy float64 G-buffer, 1920 x 1080; GLSL median of {args.repeat} "
        f"(after a warm-up draw), NumPy median of {args.numpy_repeat}.\n"
        f"Renderer: {context.renderer} (through {context.backend}); CPU {cpu_model()} "
        f"({os.cpu_count()} CPUs), numpy {np.__version__}."
    )
    lines = [
        head,
        "",
        "| scene | NumPy fp64 ms | GLSL fp32 ms | speed-up | GLSL fp64 ms | fp64 / fp32 "
        "| all-features fp32 ms | all / specialised |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, np_ms, fp32, fp64, full in rows:
        lines.append(
            f"| {name} | {np_ms:.1f} | {fp32:.2f} | {np_ms / fp32:.0f}x | {fp64:.2f} "
            f"| {fp64 / fp32:.2f} | {full:.2f} | {full / fp32:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    fbo.release()
    context.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
