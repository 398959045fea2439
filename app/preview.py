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
from typing import TextIO

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from quadprobe.config import Experiment, ResolvedProbe
from quadprobe.markdown import markdown_table
from quadprobe.probe_table import write_probes_csv
from quadprobe.progress import Progress
from quadprobe.stimuli.cache import RENDERS
from quadprobe.stimuli.comparison import gbuffer_errors
from quadprobe.stimuli.gl.context import Backend, headless_context
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.renderer import GLRenderer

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


def mark_probes(codes: np.ndarray, probes: list[ResolvedProbe], radius: float) -> Image.Image:
    """Return the image in colour with each probe circled and labelled.

    A grid's points are labelled by their number k only (probe id `<grid>_<k>`), smaller, with
    the grid's id once beside its first point, so that dense grids stay legible.
    """
    img = Image.fromarray(codes, mode="L").convert("RGB")
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=18)
    small = ImageFont.load_default(size=11)
    r = max(6.0, 3.0 * radius)
    named: set[str] = set()
    for p in probes:
        x, y = p.point.image_xy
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
    """Write the previews of every scene into out_dir; return the reports and the renderer."""
    out_dir.mkdir(parents=True, exist_ok=True)
    context = headless_context(backend)
    try:
        renderer = GLRenderer(context.ctx)
        bar = Progress(len(exp.scenes), progress, label="preview")
        reports: list[SceneReport] = []
        images: dict[str, Image.Image] = {}
        dither = exp.display.dither
        radius = exp.trial.probe.radius_px
        for scene_id, scene in exp.scenes.items():
            precision, bound = choose_precision(scene, exp.camera)
            # the first draw of a program includes its compilation (llvmpipe compiles lazily);
            # the second is the frame time an observer would see
            for _ in range(2):
                frame = renderer.image(
                    scene, exp.camera, exp.encoding, precision=precision, dither=dither
                )
            got = renderer.gbuffer(scene, exp.camera, precision=precision)
            ref = RENDERS.reference(scene, exp.camera)
            e = gbuffer_errors(got, ref)
            probes = [r for r in resolved if r.spec.scene == scene_id]
            img = mark_probes(frame.codes, probes, radius)
            img.save(out_dir / f"{scene_id}.png")
            images[scene_id] = img
            reports.append(
                SceneReport(
                    scene_id,
                    precision,
                    bound,
                    frame.render_ms,
                    ref.render_ms,
                    e.normal_max_deg,
                    e.normal_p99_deg,
                    e.t_rel_max,
                    e.hit_mismatch,
                    int(ref.hit.sum()),
                )
            )
            bar.step(f"{scene_id} ({precision}, {frame.render_ms:.1f} ms)")
        contact_sheet(images).save(out_dir / "contact_sheet.png")
        with (out_dir / "probes.csv").open("w", encoding="utf-8", newline="") as f:
            write_probes_csv(resolved, f)
        write_reports(reports, out_dir, exp, context.renderer, context.backend)
        return reports, context.renderer
    finally:
        context.release()


def write_reports(
    reports: list[SceneReport], out_dir: Path, exp: Experiment, renderer: str, backend: str
) -> None:
    """Write report.csv and report.md."""
    rows = [[r.scene_id, r.precision, f"{r.fp32_bound_deg:.3g}", f"{r.glsl_ms:.2f}",
             f"{r.reference_ms:.1f}", f"{r.normal_err_max_deg:.3g}", f"{r.normal_err_p99_deg:.3g}",
             f"{r.t_rel_err_max:.3g}", r.hit_mismatch, r.pixels_hit] for r in reports]  # fmt: skip
    with (out_dir / "report.csv").open("w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(REPORT_COLUMNS)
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
            "pixels hit"]  # fmt: skip
    lines += [*markdown_table(head, rows, left_columns=2), "![scenes](contact_sheet.png)", ""]
    (out_dir / "report.md").write_text("\n".join(lines), encoding="utf-8")


def stimulus_qa(exp: Experiment, renderer: GLRenderer) -> dict[str, dict[str, float | str | int]]:
    """Return, per scene, the GLSL render time and its error against the float64 reference."""
    out: dict[str, dict[str, float | str | int]] = {}
    dither = exp.display.dither
    for scene_id, scene in exp.scenes.items():
        precision, bound = choose_precision(scene, exp.camera)
        args = (scene, exp.camera, exp.encoding)
        renderer.image(*args, precision=precision, dither=dither)  # compile and warm up
        frame = renderer.image(*args, precision=precision, dither=dither)
        # the session window shows this very image (the render cache hands it over)
        key = RENDERS.image_key(scene, exp.camera, exp.encoding, precision, dither)
        RENDERS.put_image(key, frame.codes)
        got = renderer.gbuffer(scene, exp.camera, precision=precision)
        e = gbuffer_errors(got, RENDERS.reference(scene, exp.camera))
        out[scene_id] = {
            "precision": precision, "fp32_bound_deg": bound, "render_ms": frame.render_ms,
            "normal_err_max_deg": e.normal_max_deg, "normal_err_p99_deg": e.normal_p99_deg,
            "t_rel_err_max": e.t_rel_max, "hit_mismatch": e.hit_mismatch, "dither": dither,
            "image_sha256": hashlib.sha256(frame.codes.tobytes()).hexdigest(),
        }  # fmt: skip
    return out
