"""What each step of the robust float32 kernel costs, one left out at a time.

The motion study's screen-filling ellipsoid (rotated, untextured, Lambert-shaded, 1920 x 1080)
is drawn by the kernel, by variants of its text that each leave one step out, by the textbook
solve and by the floor (a constant colour over the same rectangle), in alternation, so that a
change in the machine's load hits them alike. A variant draws a different, less exact image: it
is compiled here for measuring and nowhere else. The draws run in a child process on one
llvmpipe thread (`LP_NUM_THREADS=0`: the rasteriser works in the calling thread), because the
scheduling of its worker threads on a shared machine is the largest part of the noise; one
thread's times are longer than a frame's, and their differences are what the table states.

Three more shaders go in place of the whole trace, as yardsticks rather than steps: a lean
textbook shader (`LEAN`: the eye-frame Q, the near root from the stable formula, the normal,
Lambert shading and the same LUT encode, and nothing else: no surface loop, no clipping, no
origin offset or shift), and two sums of the same 96 multiply-adds, once as one chain of
dependent steps and once as four independent chains. The chains show what llvmpipe's fragment
cost follows: each group of pixels runs the shader as one sequence of vector instructions, so a
kernel costs the length of its longest chain of dependent steps more than its count of
operations. A second child, with llvmpipe's own threads (a frame's conditions), times the floor,
the kernel, the textbook solve and the lean shader again.

Every shader of kernel text is drawn as the display image is, by the compute shader (several
pixels of a row per invocation, `quadprobe.stimuli.gl.renderer.DISPLAY_PIXELS`), and the kernel
and the lean shader once more by the fragment shader (one pixel per invocation, as the display
image was drawn before): the two paths' difference is what running independent pixels side by
side saves.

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
from typing import TYPE_CHECKING

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.markdown import markdown_table

if TYPE_CHECKING:
    from quadprobe.stimuli.gl.renderer import DisplayPath, GLMethod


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
        "        VEC3 n = surface_normal(o_best, d_best, s_best, kb, g, scale);",
        "        VEC3 n = d_best;\n        g = d_best;\n        scale = ONE;",
    ),
    "the LUT's texel fetch": _without(
        "    vec2 v = texelFetch(u_lut, ivec2(i0, 0), 0).rg;", "    vec2 v = vec2(w, float(i0));"
    ),
    "the LUT encode (luminance written as it is)": _without(
        "    return encode_for_display(float(lum), frag);", "    return float(lum);"
    ),
    "the whole trace (luminance from the pixel's x)": _without(
        "    best = trace(design_point(pix), t, n, lum, in_shadow);", "    lum = pix.x * 0.001;"
    ),
}
KERNEL = "robust float32 kernel"
KERNEL_FRAGMENT = "robust float32 kernel, drawn by the fragment shader"
TEXTBOOK = "textbook solve (eye-frame Q, no robust steps)"
FLOOR = "floor (a constant colour)"
LEAN = "lean textbook shader (one surface: the near root, normal, Lambert, LUT; nothing else)"
LEAN_FRAGMENT = "lean textbook shader, drawn by the fragment shader"
#: The rows drawn by the fragment shader (`GLRenderer(display="fragment")`); every other row
#: of kernel text is drawn as the display image is, by the compute shader.
FRAGMENT = {KERNEL_FRAGMENT: KERNEL, LEAN_FRAGMENT: LEAN}
CHAIN = "96 dependent multiply-adds, in place of the trace"
CHAINS = "the same 96 in four independent chains, in place of the trace"

#: The line of quadric.frag's main() that the yardsticks replace: the whole trace.
TRACE_LINE = "    best = trace(design_point(pix), t, n, lum, in_shadow);"

#: A lean textbook shader: for one unclipped, untextured surface under a distant light seen
#: from outside, the textbook's eye-frame Q (uniforms u_tb_*), the near root from the stable
#: formula s = c / q, the unit gradient facing the eye, Lambert shading; the kernel's own LUT
#: encode follows it in main(). The same image as the textbook solve's on such a scene (tested).
LEAN_TRACE = """    {
        VEC3 d = ray_direction(pix);
        REAL a = dot(d, u_tb_A[0] * d);
        REAL b = dot(d, u_tb_b[0]);
        REAL c = u_tb_c[0];
        REAL disc = b * b - a * c;
        lum = REAL(u_background);
        if (disc >= ZERO) {
            REAL root = sqrt(disc);
            REAL q = -(b + (b < ZERO ? -root : root));
            VEC3 g = normalize(u_tb_A[0] * ((c / q) * d) + u_tb_b[0]);
            g = dot(g, d) > ZERO ? -g : g;
            REAL lit = max(dot(g, u_light), ZERO);
            lum = clamp(u_albedo[0] * (u_ambient + u_intensity * lit), ZERO, ONE);
            best = 0;
        }
    }"""

_STEP = "x * 0.99991 + 0.00013"
#: 96 multiply-adds on one value, each waiting for the one before.
CHAIN_TRACE = f"""    {{
        float x = pix.x * 0.001;
        for (int i = 0; i < 96; ++i) {{ x = {_STEP}; }}
        lum = x;
    }}"""
#: The same 96 multiply-adds on four values, 24 each, independent until the last line.
CHAINS_TRACE = f"""    {{
        float x0 = pix.x * 0.001, x1 = pix.y * 0.001, x2 = x0 + 0.5, x3 = x1 + 0.25;
        for (int i = 0; i < 24; ++i) {{
            x0 = {_STEP.replace("x", "x0")}; x1 = {_STEP.replace("x", "x1")};
            x2 = {_STEP.replace("x", "x2")}; x3 = {_STEP.replace("x", "x3")};
        }}
        lum = (x0 + x1) * (x2 + x3);
    }}"""

#: Each yardstick: its GLSL in place of the trace, and the method whose uniforms it reads.
YARDSTICKS: dict[str, tuple[str, GLMethod]] = {
    LEAN: (LEAN_TRACE, "textbook"),
    CHAIN: (CHAIN_TRACE, "robust"),
    CHAINS: (CHAINS_TRACE, "robust"),
}
#: What the second child times with llvmpipe's own threads.
THREADED = (KERNEL, KERNEL_FRAGMENT, TEXTBOOK, LEAN, LEAN_FRAGMENT)


def yardstick_source(base: str, name: str) -> str:
    """Return quadric.frag's text with a yardstick in place of the trace."""
    return _without(TRACE_LINE, YARDSTICKS[name][0])(base)


def _measure(rounds: int, draws: int, names: list[str] | None = None) -> dict[str, list[float]]:
    """In this process: the draw times (ms) of the named shaders (all by default, the floor
    always), in alternation."""
    from quadprobe.benchmarks.moving_scenes import moving_scenes
    from quadprobe.config import build_experiment
    from quadprobe.examples import example_path
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.program import shader_source
    from quadprobe.stimuli.gl.renderer import GLRenderer

    exp, _ = build_experiment(example_path("demo.yaml"), resolve=False)
    camera = Camera(1920, 1080, exp.camera.z_p)
    scene = moving_scenes(1.0, exp.scenes["egg"])["screen-filling"].at(0.25)
    base = shader_source("quadric.frag")
    wanted = ([KERNEL, KERNEL_FRAGMENT, TEXTBOOK, *YARDSTICKS, LEAN_FRAGMENT, *VARIANTS]
              if names is None else names)  # fmt: skip
    context = headless_context()
    ctx = context.ctx
    try:
        with ctx:
            fbo = ctx.simple_framebuffer((camera.width, camera.height), components=4)
        renderers: dict[str, tuple[GLRenderer, GLMethod]] = {}
        for name in wanted:
            display: DisplayPath = "fragment" if name in FRAGMENT else "compute"
            shown = FRAGMENT.get(name, name)
            if shown in (KERNEL, TEXTBOOK):
                renderers[name] = (GLRenderer(ctx, display=display),
                                   "textbook" if shown == TEXTBOOK else "robust")  # fmt: skip
            elif shown in YARDSTICKS:
                renderers[name] = (GLRenderer(ctx, yardstick_source(base, shown), display=display),
                                   YARDSTICKS[shown][1])  # fmt: skip
            else:
                renderers[name] = (GLRenderer(ctx, VARIANTS[name](base), display=display),
                                   "robust")  # fmt: skip
        times: dict[str, list[float]] = {name: [] for name in (FLOOR, *renderers)}
        floor_renderer = next(iter(renderers.values()))[0]

        def draw_ms(name: str) -> float:  # the draw alone, as the floor's (`image`)
            if name == FLOOR:
                return floor_renderer.floor_ms(scene, camera, fbo)
            renderer, method = renderers[name]
            frame = renderer.image(scene, camera, exp.encoding, precision="fp32",
                                   method=method, fbo=fbo)  # fmt: skip
            return frame.render_ms

        for k in range(rounds + 1):  # the first round compiles and warms up: not kept
            for name in times:
                got = [draw_ms(name) for _ in range(draws)]
                if k:
                    times[name] += got
        return times
    finally:
        context.release()


def _child(
    rounds: int, draws: int, names: list[str] | None, one_thread: bool
) -> tuple[dict[str, float], int]:
    """Run `_measure` in a child process; return each shader's median ms."""
    code = (
        "import json, sys\nfrom quadprobe.benchmarks.kernel import _measure\n"
        f"json.dump(_measure({rounds}, {draws}, {names!r}), sys.stdout)\n"
    )
    env = dict(os.environ)
    env.pop("LP_NUM_THREADS", None)
    if one_thread:
        env["LP_NUM_THREADS"] = "0"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=1800)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"the kernel study's child failed: {done.stderr.strip()[-500:]}")
    times = json.loads(done.stdout)
    return {name: statistics.median(v) for name, v in times.items()}, len(times[KERNEL])


def run(out: Path, *, quick: bool = False) -> str:
    """Measure in a one-thread child process, then the frame's shaders in a threaded one; write
    out/kernel.md and return its text."""
    from quadprobe.stimuli.gl.renderer import DISPLAY_PIXELS

    rounds, draws = (2, 3) if quick else (5, 5)
    med, n = _child(rounds, draws, None, one_thread=True)
    floor, kernel = med[FLOOR], med[KERNEL]
    rows = []
    for name in (KERNEL, KERNEL_FRAGMENT, TEXTBOOK, *VARIANTS, *YARDSTICKS, LEAN_FRAGMENT):
        left = "without " if name in VARIANTS else ""
        saved = kernel - med[name]
        rows.append([
            f"{left}{name}", f"{med[name]:.2f}", f"{med[name] / floor:.1f}",
            "" if name == KERNEL else f"{saved:+.2f}",
            "" if name == KERNEL else f"{100.0 * saved / kernel:+.1f}%",
        ])  # fmt: skip
    rows.append([FLOOR, f"{floor:.2f}", "1.0", "", ""])
    threaded, m = _child(rounds, draws, list(THREADED), one_thread=False)
    # each against the lean shader drawn the same way: what the robust steps cost
    lean_of = {name: LEAN_FRAGMENT if name in FRAGMENT else LEAN for name in THREADED}
    rows2 = [[name, f"{threaded[name]:.2f}", f"{threaded[name] / threaded[FLOOR]:.1f}",
              f"{threaded[name] / threaded[lean_of[name]]:.2f}"]
             for name in THREADED]  # fmt: skip
    rows2.append([FLOOR, f"{threaded[FLOOR]:.2f}", "1.0", ""])
    text = (
        f"What each step of the robust float32 kernel costs: the screen-filling ellipsoid at "
        f"1920 x 1080 (rotated, untextured, Lambert-shaded), drawn with one llvmpipe thread; "
        f"medians of {n} draws each, every variant in alternation; CPU {cpu_model()}.\n\n"
        + "\n".join(markdown_table(["drawn", "ms", "x floor", "saves ms", "saves"], rows))
        + "\nEvery row of kernel text is drawn as the display image is, by the compute shader "
        f"({DISPLAY_PIXELS} pixels of a row per invocation, then a blit of the rectangle), "
        "except the two drawn by the fragment shader, one pixel per invocation, as before. A "
        "variant leaves one step out and draws a less exact image: measured here, never "
        "shipped. The yardsticks replace the whole trace: a lean textbook shader, and the same "
        "96 multiply-adds as one chain of dependent steps and as four independent chains "
        "(llvmpipe's cost follows a shader's longest chain of dependent steps). The floor on "
        "one thread is not the multi-threaded frame's floor: the ratios here are for comparing "
        "the rows, the motion study's for the frame.\n\n"
        f"The same scene with llvmpipe's own threads (a frame's conditions; medians of {m} "
        "draws each, in alternation):\n\n"
        + "\n".join(markdown_table(["drawn", "ms", "x floor", "x lean textbook"], rows2))
        + '\n"x lean textbook" divides by the lean shader drawn the same way (compute or '
        "fragment shader): it is what the robust steps cost.\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    (out / "kernel.md").write_text(text, encoding="utf-8")
    return text
