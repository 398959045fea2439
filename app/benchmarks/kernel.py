"""What each step of the robust float32 kernel costs, one left out at a time.

The motion study's screen-filling ellipsoid (rotated, untextured, Lambert-shaded, 1920 x 1080)
is drawn by the kernel, by variants of its text that each leave one step out, by the textbook
solve and by the floor (a constant colour over the same rectangle), in alternation, so that a
change in the machine's load hits them alike. A variant draws a different, less exact image: it
is compiled here for measuring and nowhere else. The draws run in a child process on one
llvmpipe thread (`LP_NUM_THREADS=0`: the rasteriser works in the calling thread), because the
scheduling of its worker threads on a shared machine is the largest part of the noise; one
thread's times are longer than a frame's, and their differences are what the table states.

    quadprobe bench --study kernel [--quick] [--out DIR]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.markdown import markdown_table


def _without(anchor: str, replacement: str) -> Callable[[str], str]:
    def edit(source: str) -> str:
        if source.count(anchor) != 1:
            raise ValueError(f"the kernel's text has changed: {anchor.strip()!r} not found once")
        return source.replace(anchor, replacement, 1)

    return edit


#: Each variant: what it leaves out, and the edit of quadric.frag's text that leaves it out.
VARIANTS: dict[str, Callable[[str], str]] = {
    "the origin offset (o = e: the ray starts at the eye)": _without(
        "    o = ray_origin(pix, k);", "    o = u_e[k];"
    ),
    "the closest-point shift and the near root's recovery": _without(
        "bool shift = a * c > SHIFT_ABOVE * (b * b);", "bool shift = false;"
    ),
    "the ray's turn to the local frame (d unrotated)": _without(
        "    d = to_local(ray_direction(pix), k);", "    d = ray_direction(pix);"
    ),
    "the normal (n = d)": _without(
        "        VEC3 n = surface_normal(o_best, d_best, s_best, kb);",
        "        VEC3 n = d_best;",
    ),
    "the LUT's texel fetch": _without(
        "    vec2 v = texelFetch(u_lut, ivec2(i0, 0), 0).rg;", "    vec2 v = vec2(w, float(i0));"
    ),
    "the LUT encode (luminance written as it is)": _without(
        "    float v = encode_for_display(float(lum), frag);", "    float v = float(lum);"
    ),
    "the whole trace (luminance from the pixel's x)": _without(
        "    best = trace(pix, t, n, lum, in_shadow);", "    lum = pix.x * 0.001;"
    ),
}
KERNEL = "robust float32 kernel"
TEXTBOOK = "textbook solve (eye-frame Q, no robust steps)"
FLOOR = "floor (a constant colour)"


def _measure(rounds: int, draws: int) -> dict[str, list[float]]:
    """In this process: every variant's draw times (ms), in alternation."""
    from quadprobe.benchmarks.motion import _scenes
    from quadprobe.config import build_experiment
    from quadprobe.examples import example_path
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.program import shader_source
    from quadprobe.stimuli.gl.renderer import GLMethod, GLRenderer

    exp, _ = build_experiment(example_path("demo.yaml"), resolve=False)
    camera = Camera(1920, 1080, exp.camera.z_p)
    scene = _scenes(1.0, exp.scenes["egg"])["screen-filling"].at(0.25)
    base = shader_source("quadric.frag")
    context = headless_context()
    ctx = context.ctx
    try:
        with ctx:
            fbo = ctx.simple_framebuffer((camera.width, camera.height), components=4)
        renderers = {KERNEL: GLRenderer(ctx), TEXTBOOK: GLRenderer(ctx)}
        renderers.update({name: GLRenderer(ctx, edit(base)) for name, edit in VARIANTS.items()})
        times: dict[str, list[float]] = {name: [] for name in (FLOOR, *renderers)}

        def kernel_ms(name: str) -> float:  # the draw alone, as the floor's (`image`)
            method: GLMethod = "textbook" if name == TEXTBOOK else "robust"
            frame = renderers[name].image(scene, camera, exp.encoding, precision="fp32",
                                          method=method, fbo=fbo)  # fmt: skip
            return frame.render_ms

        for k in range(rounds + 1):  # the first round compiles and warms up: not kept
            for name in times:
                got = [
                    renderers[KERNEL].floor_ms(scene, camera, fbo) if name == FLOOR
                    else kernel_ms(name)
                    for _ in range(draws)
                ]  # fmt: skip
                if k:
                    times[name] += got
        return times
    finally:
        context.release()


def run(out: Path, *, quick: bool = False) -> str:
    """Measure in a one-thread child process; write out/kernel.md and return its text."""
    rounds, draws = (2, 3) if quick else (5, 5)
    code = (
        "import json, sys\nfrom quadprobe.benchmarks.kernel import _measure\n"
        f"json.dump(_measure({rounds}, {draws}), sys.stdout)\n"
    )
    env = {**os.environ, "LP_NUM_THREADS": "0"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=1800)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"the kernel study's child failed: {done.stderr.strip()[-500:]}")
    times = json.loads(done.stdout)
    med = {name: statistics.median(v) for name, v in times.items()}
    floor, kernel = med[FLOOR], med[KERNEL]
    rows = []
    for name in (KERNEL, TEXTBOOK, *VARIANTS):
        left = "" if name in (KERNEL, TEXTBOOK) else "without "
        saved = kernel - med[name]
        rows.append([
            f"{left}{name}", f"{med[name]:.2f}", f"{med[name] / floor:.1f}",
            "" if name == KERNEL else f"{saved:+.2f}",
            "" if name == KERNEL else f"{100.0 * saved / kernel:+.1f}%",
        ])  # fmt: skip
    rows.append([FLOOR, f"{floor:.2f}", "1.0", "", ""])
    n = len(times[KERNEL])
    text = (
        f"What each step of the robust float32 kernel costs: the screen-filling ellipsoid at "
        f"1920 x 1080 (rotated, untextured, Lambert-shaded), drawn with one llvmpipe thread; "
        f"medians of {n} draws each, every variant in alternation; CPU {cpu_model()}.\n\n"
        + "\n".join(markdown_table(["drawn", "ms", "x floor", "saves ms", "saves"], rows))
        + "\nA variant leaves one step out and draws a less exact image: measured here, "
        "never shipped. The floor on one thread is not the multi-threaded frame's floor: "
        "the ratios here are for comparing the rows, the motion study's for the frame.\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    (out / "kernel.md").write_text(text, encoding="utf-8")
    return text
