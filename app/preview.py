"""Headless previews: each scene through the GLSL kernel, its probes marked, and its QA figures.

For every scene: a PNG of the display image (encoded for the display's calibration) with the
probes circled and labelled, and the shader-versus-reference error (the same scene through the
float64 NumPy kernel). Also a contact sheet of all scenes, probes.csv, and report.md/report.csv.
"""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from quadprobe.config import Experiment, ResolvedProbe
from quadprobe.markdown import markdown_table
from quadprobe.probe_table import write_probes_csv
from quadprobe.progress import Progress
from quadprobe.stimuli.cache import RENDERS
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.comparison import gbuffer_errors
from quadprobe.stimuli.gl.context import Backend, headless_context
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.stereo import (
    EYES,
    GLASSES,
    ONE_EYE_AT_A_TIME,
    channel_encodings,
    eye_image_xy,
    eye_view,
)

REPORT_COLUMNS = (
    "scene_id", "precision", "fp32_bound_deg", "glsl_ms", "reference_ms", "normal_err_max_deg",
    "normal_err_p99_deg", "t_rel_err_max", "hit_mismatch", "pixels_hit",
)  # fmt: skip


@dataclass(frozen=True)
class SceneReport:
    """The QA figures of one scene."""

    scene_id: str
    precision: str
    fp32_bound_deg: float
    glsl_ms: float
    reference_ms: float
    normal_err_max_deg: float
    normal_err_p99_deg: float
    t_rel_err_max: float
    hit_mismatch: int
    pixels_hit: int
    eye: str = ""  # a stereo display's eye ("left" or "right"); empty for a monocular one


def mark_probes(
    codes: np.ndarray,
    probes: list[ResolvedProbe],
    radius: float,
    positions: list[tuple[float, float]] | None = None,
) -> Image.Image:
    """Return the image in colour with each probe circled and labelled.

    A grid's points are labelled by their number k only (probe id `<grid>_<k>`), smaller, with
    the grid's id once beside its first point, so that dense grids stay legible. `positions`
    are where the probes appear in this image (default: their cyclopean image positions).
    """
    img = Image.fromarray(codes, mode="L").convert("RGB")
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=18)
    small = ImageFont.load_default(size=11)
    r = max(6.0, 3.0 * radius)
    named: set[str] = set()
    where = positions if positions is not None else [p.point.image_xy for p in probes]
    for p, (x, y) in zip(probes, where, strict=True):
        draw.ellipse((x - r, y - r, x + r, y + r), outline=(230, 40, 40), width=2)
        grid = p.spec.grid
        if grid is None:
            draw.text((x + r + 3, y - r - 3), p.spec.id, fill=(255, 220, 60), font=font,
                      stroke_width=2, stroke_fill=(0, 0, 0))  # fmt: skip
            continue
        k = p.spec.id.removeprefix(f"{grid}_")
        draw.text((x + r + 1, y - r - 1), k, fill=(255, 220, 60), font=small, stroke_width=1,
                  stroke_fill=(0, 0, 0))  # fmt: skip
        if grid not in named:
            named.add(grid)
            draw.text((x - r, y - r - 26), f"{grid}_<k>", fill=(255, 220, 60),
                      font=font, stroke_width=2, stroke_fill=(0, 0, 0))  # fmt: skip
    return img


def contact_sheet(images: dict[str, Image.Image], width: int = 480) -> Image.Image:
    """Return the scenes side by side as thumbnails, labelled, in a grid of up to 3 columns."""
    thumbs = []
    font = ImageFont.load_default(size=18)
    for name, img in images.items():
        t = img.resize((width, round(img.height * width / img.width)), Image.Resampling.LANCZOS)
        ImageDraw.Draw(t).text((8, 6), name, fill=(255, 255, 255), font=font, stroke_width=2,
                               stroke_fill=(0, 0, 0))  # fmt: skip
        thumbs.append(t)
    cols = min(3, len(thumbs))
    rows = math.ceil(len(thumbs) / cols)
    h = max(t.height for t in thumbs)
    sheet = Image.new(
        "RGB", (cols * width + (cols + 1) * 8, rows * h + (rows + 1) * 8), (30, 30, 30)
    )
    for k, t in enumerate(thumbs):
        sheet.paste(t, (8 + (k % cols) * (width + 8), 8 + (k // cols) * (h + 8)))
    return sheet


def run_preview(
    exp: Experiment,
    resolved: list[ResolvedProbe],
    out_dir: Path,
    *,
    backend: Backend | None,
    progress: TextIO,
) -> tuple[list[SceneReport], str]:
    """Write the previews of every scene into out_dir; return the reports and the renderer.

    A stereo display's scene is previewed per eye (`<scene>_left.png`, `<scene>_right.png`,
    each eye's view on its screen with the probes where that eye sees them, and its QA row) and
    as the display frame the modes with one (`<scene>.png`, unmarked) compose. A moving scene
    is previewed in its reference pose, and over one cycle (`write_motion_preview`).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    context = headless_context(backend)
    try:
        renderer = GLRenderer(context.ctx)
        st = exp.display.stereo
        views = len(exp.scenes) * (1 if st is None else 2)
        views += sum(scene.animated for scene in exp.scenes.values())  # their motion previews
        probed = {r.spec.scene for r in resolved}  # a gauge preview of each probed scene
        views += len(probed) if st is None else 0
        bar = Progress(views, progress, label="preview")
        reports: list[SceneReport] = []
        images: dict[str, Image.Image] = {}
        for scene_id, scene in exp.scenes.items():
            probes = [r for r in resolved if r.spec.scene == scene_id]
            if st is None:
                report, img, _, _ = _preview_view(exp, renderer, scene_id, scene, exp.camera,
                                                  probes, None)  # fmt: skip
                img.save(out_dir / f"{scene_id}.png")
                images[scene_id] = img
                reports.append(report)
                bar.step(f"{scene_id} ({report.precision}, {report.glsl_ms:.1f} ms)")
                continue
            eye_codes, eye_lums = [], []
            for eye in EYES:
                view = eye_view(scene, exp.view_camera, eye, st.half_px)
                xy = [tuple(eye_image_xy(r.point.point, exp.view_camera, eye, st.half_px))
                      for r in probes]  # fmt: skip
                report, img, codes, lum = _preview_view(
                    exp, renderer, scene_id, view.scene, view.camera, probes, xy, eye=eye
                )
                img.save(out_dir / f"{scene_id}_{eye}.png")
                reports.append(report)
                eye_codes.append(codes)
                eye_lums.append(lum)
                bar.step(f"{scene_id}, {eye} eye ({report.precision}, {report.glsl_ms:.1f} ms)")
            frame = _stereo_frame(exp, scene, eye_codes, eye_lums)
            if frame is not None:
                frame.save(out_dir / f"{scene_id}.png")
            images[scene_id] = frame if frame is not None else Image.open(
                out_dir / f"{scene_id}_left.png"
            )  # fmt: skip
        for scene_id, scene in exp.scenes.items():
            if scene.animated:
                write_motion_preview(exp, renderer, scene_id, scene, out_dir)
                bar.step(f"{scene_id}: {scene_id}_motion.png and {scene_id}_motion.gif")
        if st is None:
            for scene_id in exp.scenes:
                probes = [r for r in resolved if r.spec.scene == scene_id]
                if probes:  # a scene without probes (slant_2afc's comparisons) has no gauge
                    write_gauge_preview(exp, context.ctx, scene_id, probes, out_dir)
                    bar.step(f"{scene_id}: {scene_id}_gauges.png")
        contact_sheet(images).save(out_dir / "contact_sheet.png")
        with (out_dir / "probes.csv").open("w", encoding="utf-8", newline="") as f:
            write_probes_csv(resolved, f, exp)
        write_reports(reports, out_dir, exp, context.renderer, context.backend)
        return reports, context.renderer
    finally:
        context.release()


#: The settings the gauge preview shows, (slant, tilt) in the view convention: facing the
#: eye, and three turned ones.
GAUGE_PREVIEW_SETTINGS = ((0.0, 0.0), (35.0, 90.0), (60.0, 210.0), (75.0, 330.0))


def write_gauge_preview(
    exp: Experiment, ctx: Any, scene_id: str, probes: list[ResolvedProbe], out_dir: Path
) -> Path:
    """Write `<scene>_gauges.png`: the scene as a session shows it, the probe dot and the
    gauge drawn by the session's own overlay with the experiment's marks (`trial.probe`,
    `trial.gauge`), at `GAUGE_PREVIEW_SETTINGS` on up to four probes spread over the scene
    (its true setting on a fifth), cropped to the probes' neighbourhood."""
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.gauge import GaugeSetting, Marks, gauge_outline
    from quadprobe.session.machine import FrameSpec

    scene = exp.scenes[scene_id]
    camera = scene.camera_of(exp.camera)
    marks = Marks.of(exp.trial)
    composer = FrameComposer(
        ctx, scenes={scene_id: scene}, camera=exp.camera, encoding=exp.encoding,
        background_luminance=exp.display.background_luminance,
        probe_luminance=exp.trial.probe.luminance, dither=exp.display.dither, marks=marks,
    )  # fmt: skip
    radius = exp.trial.gauge.radius_px
    picks = [probes[round(k * (len(probes) - 1) / 4)] for k in range(min(5, len(probes)))]
    with ctx:
        target = ctx.simple_framebuffer((camera.width, camera.height), components=4)
    composer.prepare(scene_id)
    with ctx:  # current again: a render's `with` leaves none current
        composer.compose(FrameSpec(scene_id=scene_id, phase="stimulus"), target)
        target.use()
        for k, r in enumerate(picks):
            p = r.point
            if k < len(GAUGE_PREVIEW_SETTINGS):
                setting = GaugeSetting(*GAUGE_PREVIEW_SETTINGS[k])
            else:  # the probe's own true setting
                tilt = 0.0 if math.isnan(p.tilt_deg) else p.tilt_deg
                setting = GaugeSetting(p.slant_deg, tilt)
            circle, stick = gauge_outline(setting, p.point, camera, radius,
                                          stick_length=marks.stick_length)  # fmt: skip
            composer.overlay.gauge(circle, stick, marks)
            composer.overlay.probe(p.image_xy, exp.trial.probe.radius_px,
                                   exp.trial.probe.luminance, marks)  # fmt: skip
        raw = target.read(components=1)
        target.release()
    codes = np.frombuffer(raw, dtype=np.uint8).reshape(camera.height, -1)[::-1, : camera.width]
    xy = np.array([r.point.image_xy for r in picks])
    pad = 3 * radius
    x0, x1 = max(0, int(xy[:, 0].min() - pad)), min(camera.width, int(xy[:, 0].max() + pad))
    y0, y1 = max(0, int(xy[:, 1].min() - pad)), min(camera.height, int(xy[:, 1].max() + pad))
    path = out_dir / f"{scene_id}_gauges.png"
    Image.fromarray(np.ascontiguousarray(codes[y0:y1, x0:x1]), mode="L").save(path)
    return path


#: A motion preview: the poses in its strip, the animation's frame rate and frames at most,
#: and the width its images are scaled to.
STRIP_POSES = 8
ANIMATION_FPS = 20
ANIMATION_MAX_FRAMES = 120
MOTION_PREVIEW_WIDTH = 480


def motion_poses(scene: Scene) -> tuple[list[float], list[float]]:
    """Return the times of a moving scene's strip (one cycle of its slowest surface: its held
    poses, at most 16, or `STRIP_POSES` evenly spaced) and of its animation (that cycle at
    `ANIMATION_FPS`, at most `ANIMATION_MAX_FRAMES` frames)."""
    motions = [s.motion for s in scene.surfaces if s.motion is not None]
    lifetimes = [s.texture.lifetime_s for s in scene.surfaces if s.texture.lifetime_s]
    if not motions and not lifetimes:
        raise ValueError(f"scene {scene.id!r} does not change over time")
    if motions:
        slowest = max(motions, key=lambda m: m.period_s)
        period, n = slowest.period_s, slowest.frames_per_cycle
    else:  # dots that age on a still surface: two of the longest lifetimes
        period, n = 2.0 * max(lifetimes), None
    strip_n = n if n is not None and n <= 16 else STRIP_POSES
    strip = [k * period / strip_n for k in range(strip_n)]
    frames = max(2, min(ANIMATION_MAX_FRAMES, round(period * ANIMATION_FPS)))
    return strip, [k * period / frames for k in range(frames)]


def write_motion_preview(
    exp: Experiment, renderer: GLRenderer, scene_id: str, scene: Scene, out_dir: Path
) -> tuple[Path, Path]:
    """Write a moving scene's poses over one cycle as a strip (`<scene>_motion.png`, each pose
    labelled with its time and angle) and an animation (`<scene>_motion.gif`), through the
    GLSL kernel, in the cyclopean view (an eye's screen on a stereo display)."""
    camera = exp.view_camera
    strip_times, anim_times = motion_poses(scene)
    scale = min(1.0, MOTION_PREVIEW_WIDTH / camera.width)
    size = (max(1, round(camera.width * scale)), max(1, round(camera.height * scale)))
    motion = next((s.motion for s in scene.surfaces if s.motion is not None), None)

    def pose(t: float) -> Image.Image:
        at = scene.at(t)
        precision, _ = choose_precision(at, camera)
        codes = renderer.image(at, camera, exp.encoding, precision=precision,
                               dither=exp.display.dither).codes  # fmt: skip
        return Image.fromarray(codes, mode="L").resize(size, Image.Resampling.BILINEAR)

    tiles = []
    for t in strip_times:
        img = pose(t).convert("RGB")
        label = f"t {t:.3f} s" + (f", {motion.angle_deg(t):+.2f} deg" if motion else "")
        ImageDraw.Draw(img).text((6, 6), label, fill=(255, 200, 0))
        tiles.append(img)
    strip = Image.new("RGB", (size[0] * len(tiles), size[1]))
    for k, tile in enumerate(tiles):
        strip.paste(tile, (k * size[0], 0))
    strip_path = out_dir / f"{scene_id}_motion.png"
    strip.save(strip_path)
    frames = [pose(t) for t in anim_times]
    gif_path = out_dir / f"{scene_id}_motion.gif"
    step_ms = round(1000.0 * (anim_times[1] - anim_times[0]))
    frames[0].save(gif_path, save_all=True, append_images=frames[1:], duration=step_ms, loop=0)
    return strip_path, gif_path


def _preview_view(
    exp: Experiment, renderer: GLRenderer, scene_id: str, scene: Scene, camera: Camera,
    probes: list[ResolvedProbe], positions: list[tuple[float, float]] | None, eye: str = "",
) -> tuple[SceneReport, Image.Image, NDArray[np.uint8], NDArray[np.float64]]:  # fmt: skip
    """Render one view (monocular, or an eye's) both ways; return its QA, marked image, codes
    and luminance."""
    precision, bound = choose_precision(scene, camera)
    # the first draw of a program includes its compilation (llvmpipe compiles lazily); the
    # second is the frame time an observer would see
    for _ in range(2):
        frame = renderer.image(scene, camera, exp.encoding, precision=precision,
                               dither=exp.display.dither)  # fmt: skip
    got = renderer.gbuffer(scene, camera, precision=precision)
    ref = RENDERS.reference(scene, camera)
    e = gbuffer_errors(got, ref)
    img = mark_probes(frame.codes, probes, exp.trial.probe.radius_px, positions)
    report = SceneReport(
        scene_id, precision, bound, frame.render_ms, ref.render_ms, e.normal_max_deg,
        e.normal_p99_deg, e.t_rel_max, e.hit_mismatch, int(ref.hit.sum()), eye,
    )  # fmt: skip
    return report, img, frame.codes, got.full("luminance").astype(np.float64)


def _stereo_frame(
    exp: Experiment, scene: Scene, codes: list[NDArray[np.uint8]], lums: list[NDArray[np.float64]]
) -> Image.Image | None:
    """Return a stereo scene's display frame, or None for the modes that show one eye at a time."""
    st = exp.display.stereo
    assert st is not None
    if st.mode in ONE_EYE_AT_A_TIME:
        return None
    frame = st.display_frame(exp.camera, exp.encoding, scene.background_luminance, codes, lums)
    return Image.fromarray(frame, mode="RGB" if frame.ndim == 3 else "L").convert("RGB")


def write_reports(
    reports: list[SceneReport], out_dir: Path, exp: Experiment, renderer: str, backend: str
) -> None:
    """Write report.csv and report.md."""
    stereo = exp.display.stereo is not None
    rows = [[r.scene_id, r.precision, f"{r.fp32_bound_deg:.3g}", f"{r.glsl_ms:.2f}",
             f"{r.reference_ms:.1f}", f"{r.normal_err_max_deg:.3g}", f"{r.normal_err_p99_deg:.3g}",
             f"{r.t_rel_err_max:.3g}", r.hit_mismatch, r.pixels_hit] for r in reports]  # fmt: skip
    if stereo:
        for row, r in zip(rows, reports, strict=True):
            row.append(r.eye)
    with (out_dir / "report.csv").open("w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(REPORT_COLUMNS + (("eye",) if stereo else ()))
        w.writerows(rows)
    lines = [
        f"# Preview of {exp.name}",
        "",
        f"Renderer: {renderer} (through {backend}). "
        f"Display {exp.camera.width} x {exp.camera.height} px, z_p = {exp.camera.z_p:.2f} px, "
        f"calibration {exp.encoding.eotf}.",
        "",
        "Errors are the GLSL kernel against the float64 NumPy reference, over the pixels both hit. "
        "`auto` precision uses float32 where its predicted normal error is below 0.01 degrees.",
        "",
    ]
    head = ["scene", "precision", "predicted fp32 error (deg)", "GLSL ms", "reference ms",
            "normal error max (deg)", "p99 (deg)", "t rel. error max", "hit/miss mismatches",
            "pixels hit"] + (["eye"] if stereo else [])  # fmt: skip
    lines += [*markdown_table(head, rows, left_columns=2), "![scenes](contact_sheet.png)", ""]
    (out_dir / "report.md").write_text("\n".join(lines), encoding="utf-8")


def stimulus_qa(exp: Experiment, renderer: GLRenderer) -> dict[str, dict[str, float | str | int]]:
    """Return, per scene (per scene and eye, `egg/left`, on a stereo display), the GLSL render
    time and its error against the float64 reference; each checked image goes in the render
    cache, for the session window to show."""
    out: dict[str, dict[str, float | str | int]] = {}
    dither = exp.display.dither
    st = exp.display.stereo
    views: list[tuple[str, Scene, Camera]] = []
    for scene_id, scene in exp.scenes.items():
        if st is None:
            views.append((scene_id, scene, exp.camera))
            continue
        for eye in EYES:
            view = eye_view(scene, exp.view_camera, eye, st.half_px)
            views.append((f"{scene_id}/{eye}", view.scene, view.camera))
    for label, scene, camera in views:
        precision, bound = choose_precision(scene, camera)
        args = (scene, camera, exp.encoding)
        renderer.image(*args, precision=precision, dither=dither)  # compile and warm up
        frame = renderer.image(*args, precision=precision, dither=dither)
        # the session window shows this very image (the render cache hands it over)
        key = RENDERS.image_key(scene, camera, exp.encoding, precision, dither)
        RENDERS.put_image(key, frame.codes)
        got = renderer.gbuffer(scene, camera, precision=precision)
        e = gbuffer_errors(got, RENDERS.reference(scene, camera))
        if st is not None and st.anaglyph is not None:  # each channel's image of this eye
            a = st.anaglyph
            eye_channels = GLASSES[a.glasses][0 if label.endswith("/left") else 1]
            encodings = channel_encodings(a.gains, a.encodings)
            for c in eye_channels:
                image = renderer.image(scene, camera, encodings[c], precision=precision,
                                       dither=dither)  # fmt: skip
                key = RENDERS.image_key(scene, camera, encodings[c], precision, dither)
                RENDERS.put_image(key, image.codes)
        out[label] = {
            "precision": precision, "fp32_bound_deg": bound, "render_ms": frame.render_ms,
            "normal_err_max_deg": e.normal_max_deg, "normal_err_p99_deg": e.normal_p99_deg,
            "t_rel_err_max": e.t_rel_max, "hit_mismatch": e.hit_mismatch, "dither": dither,
            "image_sha256": hashlib.sha256(frame.codes.tobytes()).hexdigest(),
        }  # fmt: skip
    return out
