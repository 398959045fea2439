"""What a moving scene's frame costs: each frame rendered at its pose, then the overlay.

For the demo's egg (about 400 x 340 px at 1920 x 1080) and a screen-filling ellipsoid, each
rocking 20 degrees about the vertical axis, at 1280 x 720 and 1920 x 1080 (the same display,
the scenes scaled with it): the renderer's floor (a constant colour over the kernel's
rectangle), the robust float32 kernel's draw alone (the frame's clear finished before it, as the
floor has none), its ratio to the floor, the kernel study's lean textbook shader over the same
pixels (`quadprobe.benchmarks.kernel.LEAN`: no robust steps, drawn the same way) and the
kernel's ratio to it, and the kernel drawn by the fragment shader (one pixel per invocation, as
every frame was before large ones went to the compute shader), the four drawn in alternation;
then whole
gauge frames through the session window's composer
(pose, then the gauge), timed with glFinish, wall time. The egg at 1920 x 1080 runs `frames`
frames (1000 by default), the others a fifth of that; the table gives the median, p99 and worst
frame and the share of frames within the 60, 120 and 144 Hz budgets. Then the same egg for
`frames` frames in the lab window under Xvfb, its swaps paced at 60 Hz
(`quadprobe.benchmarks.labwindow`): the frames the session counted as dropped.

The floor is one pass of writes over the frame's memory; the kernel and the lean shader are
arithmetic. On a shared machine the floor's time can double from one run to the next while
theirs hardly moves, so "x floor" moves with it; "x lean textbook" compares two arithmetic
shaders and stays put.

    quadprobe bench --study motion [--quick] [--out DIR]
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from quadprobe.benchmarks.kernel import LEAN, yardstick_source
from quadprobe.benchmarks.machine import cpu_model
from quadprobe.benchmarks.moving_scenes import moving_scenes
from quadprobe.config import build_experiment
from quadprobe.examples import example_path
from quadprobe.markdown import markdown_table
from quadprobe.session.compositor import FrameComposer
from quadprobe.session.gauge import GaugeSetting, normal_outline
from quadprobe.session.machine import FrameSpec
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.program import shader_source
from quadprobe.stimuli.gl.renderer import COMPUTE_FROM_RAYS, GLRenderer

#: Refresh rates whose frame budgets the table checks.
BUDGETS_HZ = (60, 120, 144)
#: Resolutions of the same display (52.7 cm wide at 57 cm): 1280 x 720 and 1920 x 1080.
SIZES = ((1280, 720), (1920, 1080))


def run(out: Path, *, frames: int = 1000) -> str:
    """Time moving frames; write out/motion.md and return its text."""
    exp, resolved = build_experiment(example_path("demo.yaml"))
    probe = next(r for r in resolved if r.spec.id == "centre")
    context = headless_context()
    ctx = context.ctx
    rows = []
    summary = []
    try:
        renderer = GLRenderer(ctx)
        by_fragment = GLRenderer(ctx, display="fragment")
        lean = GLRenderer(ctx, yardstick_source(shader_source("quadric.frag"), LEAN))
        for w, h in SIZES:
            scale = w / 1920.0
            camera = Camera(w, h, exp.camera.z_p * scale)
            for name, scene in moving_scenes(scale, exp.scenes["egg"]).items():
                n = frames if (name, w) == ("egg", 1920) else max(20, frames // 5)
                with ctx:
                    fbo = ctx.simple_framebuffer((w, h), components=4)
                pose = scene.at(0.25)
                precision, _ = choose_precision(pose, camera)
                # in alternation, so that a change in the machine's load hits all four alike;
                # the kernel alone (its frame's clear finished first), as the floor has none
                draws = [
                    (renderer.floor_ms(pose, camera, fbo),
                     renderer.draw_image(pose, camera, exp.encoding, fbo, precision=precision,
                                         settle=True),
                     lean.image(pose, camera, exp.encoding, method="textbook", fbo=fbo).render_ms,
                     by_fragment.draw_image(pose, camera, exp.encoding, fbo, precision=precision,
                                            settle=True))
                    for _ in range(25)
                ][5:]  # fmt: skip
                floor, kernel, yardstick, fragment = (statistics.median(d[i] for d in draws)
                                                      for i in range(4))  # fmt: skip
                composer = FrameComposer(
                    ctx, scenes={name: scene}, camera=camera, encoding=exp.encoding,
                    background_luminance=0.05, probe_luminance=1.0, dither=False,
                )  # fmt: skip
                with ctx:
                    target = ctx.simple_framebuffer((w, h), components=4)
                composer.prepare(name, None, 0.0)
                motion = scene.surfaces[0].motion
                assert motion is not None
                p0 = probe.point.point * scale
                times = []
                for k in range(n + 10):
                    tau = k / 60.0
                    p = motion.move_points(p0, tau)
                    normal = motion.move_vectors(GaugeSetting(30.0, 90.0 + k).normal(p0), tau)
                    circle, stick = normal_outline(normal, p, camera, 30.0 * scale)
                    at = (float(p[0]), float(p[1]), float(p[2]))
                    turned = (float(normal[0]), float(normal[1]), float(normal[2]))
                    spec = FrameSpec(scene_id=name, phase="gauge", gauge_circle=circle,
                                     gauge_stick=stick, gauge_setting=GaugeSetting(30.0, 90.0),
                                     probe_point=at, time_s=tau, gauge_normal=turned)  # fmt: skip
                    start = time.perf_counter()
                    with ctx:
                        composer.compose(spec, target)
                        ctx.finish()
                    if k >= 10:  # after a warm-up
                        times.append((time.perf_counter() - start) * 1000.0)
                with ctx:
                    target.release()
                    fbo.release()
                t = np.array(times)
                fits = [f"{100.0 * float(np.mean(t <= 1000.0 / hz)):.1f}%" for hz in BUDGETS_HZ]
                rows.append([
                    name, f"{w} x {h}", f"{floor:.2f}", f"{kernel:.2f}", f"{kernel / floor:.1f}",
                    f"{yardstick:.2f}", f"{kernel / yardstick:.2f}", f"{fragment:.2f}",
                    f"{fragment / floor:.1f}", str(n), f"{np.median(t):.2f}",
                    f"{np.percentile(t, 99):.2f}", f"{t.max():.2f}", *fits,
                ])  # fmt: skip
                if (name, w) == ("egg", 1920):
                    over = int(np.sum(t > 1000.0 / 60))
                    summary.append(
                        f"The egg at 1920 x 1080: {over} of {n} frames over the 60 Hz budget "
                        f"(16.67 ms); worst {t.max():.2f} ms."
                    )
    finally:
        context.release()
    from quadprobe.benchmarks.labwindow import PacedRun, run_paced_session

    for stereo in (None, "side_by_side"):
        paced = run_paced_session(frames, stereo)
        shown = "" if stereo is None else f", a {stereo.replace('_', '-')} stereo display"
        if isinstance(paced, PacedRun):
            r, iv = paced.render_ms, paced.intervals_ms
            summary.append(
                f"The lab window under Xvfb (1920 x 1080{shown}, swaps paced at 60 Hz, measured "
                f"{paced.refresh_hz:.2f} Hz): the egg's trial showed {paced.frames_shown} "
                f"frames, {paced.frames_dropped} dropped (later than 1.5 intervals); render and "
                f"overlay median {r['median']:.2f} ms, p99 {r['p99']:.2f}, worst "
                f"{r['max']:.2f}; frame intervals median {iv['median']:.2f} ms, p99 "
                f"{iv['p99']:.2f}, worst {iv['max']:.2f}."
            )
        else:
            summary.append(f"The lab window under Xvfb{shown}: {paced}.")
    head = ["scene", "resolution", "floor ms", "kernel ms", "kernel x floor", "lean textbook ms",
            "kernel x lean textbook", "fragment-shader kernel ms", "its x floor", "frames",
            "frame ms median", "p99", "worst",
            *(f"within {hz} Hz" for hz in BUDGETS_HZ)]  # fmt: skip
    text = "\n".join([
        f"Moving scenes, every frame rendered at its pose, then the gauge; on {context.renderer} "
        f"(through {context.backend}); CPU {cpu_model()}.",
        "", *markdown_table(head, rows, left_columns=2),
        "The floor is a pass of writes over memory, the kernel and the lean textbook shader "
        "arithmetic: the floor's time can double from one run to the next on a shared machine "
        "while theirs hardly moves, so \"x floor\" moves with it and \"x lean textbook\" "
        "does not. The kernel and the lean shader are drawn as a frame draws them: by the "
        f"compute shader from {COMPUTE_FROM_RAYS} rays of the surfaces' rectangle up (here "
        "the screen-filling scene), by the fragment shader below (the egg). The "
        "fragment-shader kernel is the same kernel drawn one pixel per invocation, as every "
        "frame was before.", *summary,
    ]).rstrip("\n")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "motion.md").write_text(text + "\n")
    return text
