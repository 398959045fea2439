"""What a stereo session's frame costs, per presentation mode, against the monocular frame.

The demo's egg at 1920 x 1080 on a headless context: each mode's window composer draws gauge
frames (the gauge at a changing setting: what every frame of a response draws), median over
`frames` after a warm-up; a composed stereo frame draws the stimulus and the gauge once per
eye, then composes the display frame in one more pass. A frame-sequential frame draws one eye
(alternating); a two-window frame draws each eye on its own window's target (both timed here on
one context, as the headless window draws them). The last rows give the egg random dots drawn
anew at every frame (`texture.resample: frame`): the stimulus itself is rendered in each frame,
monocular and side by side.

    quadprobe bench --study stereo [--quick] [--out DIR]
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace
from pathlib import Path

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.config import build_experiment
from quadprobe.examples import example_path
from quadprobe.markdown import markdown_table
from quadprobe.session.gauge import GaugeSetting, gauge_outline
from quadprobe.session.machine import FrameSpec
from quadprobe.session.windows import SESSION_STEREO_MODES, FrameComposer
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.scene import Texture
from quadprobe.stimuli.stereo import EYES, ONE_EYE_AT_A_TIME, half_interocular_px


def run(out: Path, *, frames: int = 200) -> str:
    """Time gauge frames in every session mode; write out/stereo.md and return its text."""
    from quadprobe.config.domain import AnaglyphSpec, StereoSpec

    exp, resolved = build_experiment(example_path("demo.yaml"))
    probe = next(r for r in resolved if r.spec.id == "A")
    x, y, z = (float(v) for v in probe.point.point)
    point = (x, y, z)
    half = half_interocular_px(6.3, exp.camera, (52.7, 29.6))
    modes: list[str | None] = [None, *SESSION_STEREO_MODES, *ONE_EYE_AT_A_TIME,
                               "resampled", "resampled side_by_side"]  # fmt: skip
    dotted = replace(exp.scenes["egg"], surfaces=tuple(
        replace(sf, texture=Texture(kind="random_dots", size_px=12.0, dot_radius_px=4.0,
                                    resample="frame"))
        for sf in exp.scenes["egg"].surfaces
    ))  # fmt: skip
    context = headless_context()
    ctx = context.ctx
    rows = []
    medians: dict[str | None, float] = {}
    try:
        for mode in modes:
            anaglyph = None
            resampled = mode is not None and mode.startswith("resampled")
            geometry = "side_by_side" if mode == "resampled side_by_side" else mode
            geometry = None if mode == "resampled" else geometry
            if mode == "anaglyph":
                enc = exp.encoding
                anaglyph = AnaglyphSpec("red_cyan", (1.0, 1.0, 1.0), (enc, enc, enc))
            stereo = (
                None if geometry is None else StereoSpec(geometry, 6.3, half, "left", anaglyph)  # type: ignore[arg-type]
            )
            scene = dotted if resampled else exp.scenes["egg"]
            composer = FrameComposer(
                ctx, scenes={"egg": scene}, camera=exp.camera, encoding=exp.encoding,
                background_luminance=exp.display.background_luminance, probe_luminance=1.0,
                dither=False, stereo=stereo,
            )  # fmt: skip
            with ctx:
                size = (exp.camera.width, exp.camera.height)
                target = ctx.simple_framebuffer(size, components=4)
                target2 = ctx.simple_framebuffer(size, components=4)
                composer.prepare("egg")
            times = []
            with ctx:
                for k in range(frames + 30):
                    setting = GaugeSetting(30.0 + (k % 20), 90.0 + k)
                    circle, stick = gauge_outline(setting, probe.point.point, exp.camera, 30.0)
                    spec = FrameSpec(scene_id="egg", gauge_circle=circle, gauge_stick=stick,
                                     phase="gauge", gauge_setting=setting, probe_point=point,
                                     gauge_radius_px=30.0,
                                     dot_seeds=(k,) if resampled else None)  # fmt: skip
                    t0 = time.perf_counter()
                    if mode == "frame_sequential":
                        composer.compose(spec, target, EYES[k % 2])
                    elif mode == "two_windows":
                        composer.compose(spec, target, "left")
                        composer.compose(spec, target2, "right")
                    else:
                        composer.compose(spec, target)
                    ctx.finish()
                    if k >= 30:
                        times.append((time.perf_counter() - t0) * 1000.0)
                target.release()
                target2.release()
            medians[mode] = statistics.median(times)
    finally:
        context.release()
    base = medians[None]
    for mode in modes:
        names = {None: "monocular", "resampled": "monocular, dots resampled each frame",
                 "resampled side_by_side": "side_by_side, dots resampled each frame"}  # fmt: skip
        name = names.get(mode, mode)
        rows.append([name, f"{medians[mode]:.2f}", f"{medians[mode] / base:.2f}"])
    text = "\n".join([
        f"Gauge frames at 1920 x 1080 (the demo's egg), median of {frames} after 30, on "
        f"{context.renderer} (through {context.backend}); CPU {cpu_model()}.",
        "", *markdown_table(["mode", "frame ms", "ratio to monocular"], rows, left_columns=1),
    ]).rstrip("\n")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "stereo.md").write_text(text + "\n")
    return text
