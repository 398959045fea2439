"""`quadprobe export-web`: an experiment as a static study for the participant's browser.

The bundle is four files: ``index.html``, the page's scripts ``kernel.js`` and ``runner.js``
(package data of `quadprobe.web`), and ``study.json``, everything the engine computed for the
page: per scene the WebGL2 kernel (display image and G-buffer, from quadric.frag: webgl.py),
its uniforms and the sampled pixels the page checks its G-buffer against; the display's LUT;
the grey codes of the background and the marks; the design's geometry; the trial's timing and
marks; the task's page runner and settings; the instructions. The schedule and every truth
stay with the server (`serve`), which gives the page each trial's scene, probe and what the
task adds (`Task.web_trial`); in a JATOS study (`quadprobe.online.jatos`) the study file
carries each participant's schedule instead, and the truths stay with the engine all the same.

What a browser runs: the tasks the registry gives a page runner (`web_tasks`), on a monocular
display, with still scenes drawn in float32 at the rgb8 output. Anything else is refused at
export, saying which and why.
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path
from typing import Any

from quadprobe.nofollow import replace_file

#: The study file's format, read by runner.js.
STUDY_FORMAT = "quadprobe-web-study"
STUDY_VERSION = 1
#: Sampled pixels per scene that the page checks its G-buffer against.
CHECK_SAMPLES = 600

INDEX_HTML = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Study</title>
<style>
  html, body { margin: 0; height: 100%; background: rgb(0, 0, 0); color: rgb(230, 230, 230);
               font: 18px/1.5 sans-serif; overflow: hidden; }
  #page { position: absolute; inset: 0; display: flex; align-items: center;
          justify-content: center; text-align: center; white-space: pre-line; padding: 2em; }
  canvas { position: absolute; left: 0; top: 0; }
</style>
</head>
<body>
<canvas id="stage"></canvas>
<canvas id="marks"></canvas>
<div id="page">Loading the study...</div>
{jatos}<script src="kernel.js"></script>
<script src="runner.js"></script>
</body>
</html>
"""


def index_html(*, jatos: bool = False) -> str:
    """The page; in a JATOS study it loads ``jatos.js`` first (JATOS serves it beside the
    component), and runner.js then talks to JATOS instead of `quadprobe serve`."""
    return INDEX_HTML.replace("{jatos}", '<script src="jatos.js"></script>\n' if jatos else "")


class ExportError(ValueError):
    """An experiment a browser cannot run, and why."""


def web_file(name: str) -> bytes:
    return resources.files("quadprobe.web").joinpath(name).read_bytes()


def study_of(source: Path) -> dict[str, Any]:
    """The study file's content for an experiment (module docstring); ExportError lists every
    part a browser cannot run."""
    import numpy as np

    from quadprobe.config import build_experiment
    from quadprobe.stimuli.gl.webgl import (
        DEPTH_TOLERANCE,
        NORMAL_TOLERANCE_DEG,
        reference_samples,
        web_drawable,
        web_features,
        web_fragment_source,
        web_uniforms,
        web_vertex_source,
    )
    from quadprobe.tasks import task_of

    exp, _ = build_experiment(source)
    problems = []
    task = task_of(exp.design.task)
    if task.web_runner is None:
        problems.append(f"design.task {exp.design.task}: {task.web_refusal} (a browser runs "
                        f"{', '.join(web_tasks())})")  # fmt: skip
    if exp.display.stereo is not None:
        problems.append("display.stereo: a browser shows one image (a monocular display)")
    if exp.display.output.formatted:
        problems.append(f"display.output {exp.display.output.mode}: a browser has 8-bit output")
    scenes: dict[str, Any] = {}
    for sid, scene in exp.scenes.items():
        if scene.projection == "orthographic":
            problems.append(f"scene {sid}: orthographic scenes are not run in a browser")
            continue
        if any(s.motion is not None for s in scene.surfaces):
            problems.append(f"scene {sid}: moving scenes are not run in a browser")
            continue
        if any(s.texture.kind == "random_dots" and s.texture.resample != "never"
               for s in scene.surfaces):  # fmt: skip
            problems.append(f"scene {sid}: resampled random dots are not run in a browser")
            continue
        why = web_drawable(scene, exp.camera)
        if why is not None:
            problems.append(f"scene {sid}: {why}")
            continue
        camera = scene.camera_of(exp.camera)
        scenes[sid] = {
            "display": web_fragment_source(web_features(scene, gbuffer=False)),
            "gbuffer": web_fragment_source(web_features(scene, gbuffer=True)),
            "uniforms": web_uniforms(scene, camera),
            "samples": reference_samples(scene, camera, count=CHECK_SAMPLES),
            "background_code": _code(exp, scene.background_luminance),
        }
    if problems:
        raise ExportError("; ".join(problems))
    t, cam = exp.trial, exp.camera
    marks = {
        "probe_code": _code(exp, t.probe.luminance),
        "probe_outline_code": _code(exp, t.probe.outline_luminance),
        "gauge_code": _code(exp, t.gauge.luminance),
        "gauge_outline_code": _code(exp, t.gauge.outline_luminance),
        "text_code": _code(exp, 0.9),
    }
    return {
        "format": STUDY_FORMAT, "version": STUDY_VERSION, "experiment": exp.name,
        "task": {"name": exp.design.task, **task.web_settings(exp)}, "runner": task.web_runner,
        # the page pauses only at the schedule's breaks (a browser's Escape leaves full screen)
        "instructions": task.instructions.replace("Escape pauses. ", ""),
        "design": {"width": cam.width, "height": cam.height, "z_p": cam.z_p,
                   "axis": list(cam.axis_px), "refresh_hz": exp.display.refresh_hz,
                   "background_code": _code(exp, exp.display.background_luminance)},
        "trial": {"blank_s": t.blank_s, "probe": {
            "blink_hz": t.probe.blink_hz, "radius_px": t.probe.radius_px,
            "duration_s": t.probe.duration_s, "outline_px": t.probe.outline_px},
            "gauge": {"radius_px": t.gauge.radius_px, "line_width_px": t.gauge.line_width_px,
                      "stick_length": t.gauge.stick_length, "outline_px": t.gauge.outline_px}},
        "marks": marks, "vertex": web_vertex_source(), "scenes": scenes,
        "lut": [float(v) for v in exp.encoding.lut().astype(np.float64)],
        "tolerances": {"depth": DEPTH_TOLERANCE, "normal_deg": NORMAL_TOLERANCE_DEG},
    }  # fmt: skip


def web_tasks() -> list[str]:
    """The tasks a browser runs: those the registry gives a page runner."""
    from quadprobe.tasks import TASKS

    return [n for n, t in TASKS.items() if t.web_runner is not None]


def _code(exp: Any, luminance: float) -> int:
    """The 8-bit code the lab's kernel writes for a relative luminance."""
    import numpy as np

    return int(exp.encoding.shader_code(np.array([luminance]))[0])


def export_bundle(source: Path, out: Path) -> dict[str, str]:
    """Write the bundle into `out` (each file replaced in, never through a link); return each
    file's sha256."""
    study = study_of(source)
    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out}: is a file; give a folder")
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "index.html": index_html().encode(),
        "kernel.js": web_file("kernel.js"),
        "runner.js": web_file("runner.js"),
        "study.json": (json.dumps(study, separators=(",", ":")) + "\n").encode(),
    }
    for name, data in files.items():
        replace_file(out / name, data)
    return {name: hashlib.sha256(data).hexdigest() for name, data in files.items()}
