"""What a stereo session's frame costs, per presentation mode, against the monocular frame.

The demo's egg at 1920 x 1080 on a headless context: each mode's window composer draws gauge
frames (the gauge at a changing setting: what every frame of a response draws), median over
`frames` after a warm-up; a composed stereo frame draws the stimulus and the gauge once per
eye, then composes the display frame in one more pass. A frame-sequential frame draws one eye
(alternating); a two-window frame draws each eye on its own window's target (both timed here on
one context, as the headless window draws them). Then the egg with random dots drawn anew at
every frame (`texture.resample: frame`): the stimulus itself is rendered in each frame,
monocular and side by side. The last rows rock the egg (20 degrees about the vertical, 2 s a
cycle) with the probe's point and the gauge moving with it: every frame renders each eye's
image at its pose, which a composed stereo display draws straight in its place on the display
frame (nothing to compose).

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
from quadprobe.session.compositor import SESSION_STEREO_MODES, FrameComposer
from quadprobe.session.gauge import GaugeSetting, normal_outline
from quadprobe.session.machine import FrameSpec
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.motion import Motion
from quadprobe.stimuli.scene import Texture
from quadprobe.stimuli.stereo import EYES, ONE_EYE_AT_A_TIME, half_interocular_px


def run(out: Path, *, frames: int = 200) -> str:
    """Time gauge frames in every session mode; write out/stereo.md and return its text."""
    from quadprobe.config.domain import AnaglyphSpec, StereoSpec

    exp, resolved = build_experiment(example_path("demo.yaml"))
    probe = next(r for r in resolved if r.spec.id == "A")
    half = half_interocular_px(6.3, exp.camera, (52.7, 29.6))
    composed = list(SESSION_STEREO_MODES)
    modes: list[str | None] = [None, *composed, *ONE_EYE_AT_A_TIME, "resampled",
                               "resampled side_by_side", "moving",
                               *(f"moving {m}" for m in composed)]  # fmt: skip
    rock = Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2400.0), "sine", 20.0, 2.0)
    rocking = replace(exp.scenes["egg"], surfaces=tuple(
        replace(sf, motion=rock) for sf in exp.scenes["egg"].surfaces))  # fmt: skip
    p0 = probe.point.point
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
            moving = mode is not None and mode.startswith("moving")
            geometry = mode.split(" ")[-1] if mode is not None else None
            geometry = None if geometry in ("resampled", "moving") else geometry
            if geometry == "anaglyph":
                enc = exp.encoding
                anaglyph = AnaglyphSpec("red_cyan", (1.0, 1.0, 1.0), (enc, enc, enc))
            stereo = (
                None if geometry is None else StereoSpec(geometry, 6.3, half, "left", anaglyph)  # type: ignore[arg-type]
            )
            scene = dotted if resampled else rocking if moving else exp.scenes["egg"]
            composer = FrameComposer(
                ctx, scenes={"egg": scene}, camera=exp.camera, encoding=exp.encoding,
                background_luminance=exp.display.background_luminance, probe_luminance=1.0,
                dither=False, stereo=stereo,
            )  # fmt: skip
            with ctx:
                size = (exp.camera.width, exp.camera.height)
                target = ctx.simple_framebuffer(size, components=4)
                target2 = ctx.simple_framebuffer(size, components=4)
                composer.prepare("egg", None, 0.0 if moving else None)
            times = []
            with ctx:
                for k in range(frames + 30):
                    setting = GaugeSetting(30.0 + (k % 20), 90.0 + k)
                    tau = k / 60.0
                    at, normal = p0, setting.normal(exp.camera.sight(p0))
                    if moving:  # the probe's point and the gauge turn with the surface
                        at, normal = rock.move_points(p0, tau), rock.move_vectors(normal, tau)
                    circle, stick = normal_outline(normal, at, exp.camera, 30.0)
                    spec = FrameSpec(scene_id="egg", gauge_circle=circle, gauge_stick=stick,
                                     phase="gauge", gauge_setting=setting,
                                     probe_point=(float(at[0]), float(at[1]), float(at[2])),
                                     gauge_radius_px=30.0,
                                     gauge_normal=(float(normal[0]), float(normal[1]),
                                                   float(normal[2])) if moving else None,
                                     dot_seeds=(k,) if resampled else None,
                                     time_s=tau if moving else None)  # fmt: skip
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
                 "resampled side_by_side": "side_by_side, dots resampled each frame",
                 "moving": "monocular, moving"}  # fmt: skip
        name = names.get(mode, mode)
        if mode is not None and mode.startswith("moving "):
            name = f"{mode.split(' ')[1]}, moving"
        rows.append([name, f"{medians[mode]:.2f}", f"{medians[mode] / base:.2f}"])
    text = "\n".join([
        f"Gauge frames at 1920 x 1080 (the demo's egg), median of {frames} after 30, on "
        f"{context.renderer} (through {context.backend}); CPU {cpu_model()}.",
        "", *markdown_table(["mode", "frame ms", "ratio to monocular"], rows, left_columns=1),
    ]).rstrip("\n")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "stereo.md").write_text(text + "\n")
    return text
