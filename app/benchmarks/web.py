"""Online sessions: the browser's kernel against the engine, and the server under load.

1. Every example scene a browser can draw, in headless Chromium (Debian's, SwiftShader): its
   G-buffer at the sampled pixels against the engine's float64 values (the page's own check),
   worst relative depth and normal errors, and the draw's time.
2. `quadprobe serve` under N participants at once on the loopback address (`load_test`): the
   trials stored, lost, duplicated, and the median and 99th-percentile time to acknowledge a
   trial.
3. The drill (`quadprobe.online.drive.drill`): sessions in the browser whose trial reports are
   dropped 10 % of the time and whose tab is closed at a random trial and reopened (20; 3 with
   --quick): the trials lost and stored twice.
4. The same drill through JATOS (`quadprobe.online.standin`), the sends of result data and
   study session data dropped; the trials JATOS held, and after `import-jatos` the trials lost
   and stored twice.

    quadprobe bench --study web [--quick] [--out DIR]
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.markdown import markdown_table
from quadprobe.progress import Progress


def _browser_rows(quick: bool) -> tuple[list[list[str]], str, int]:
    from quadprobe.config import build_experiment
    from quadprobe.examples import example_files
    from quadprobe.stimuli.gl.webgl import reference_samples, web_drawable
    from quadprobe.web.browser import chromium, gbuffer_check, kernel_page

    scenes = []
    refused = 0
    for path in example_files():
        if path.suffix == ".yaml":
            exp, _ = build_experiment(path, resolve=False)
            drawable = 0
            for sid, scene in exp.scenes.items():
                if web_drawable(scene, exp.camera) is not None:
                    refused += 1
                elif not (quick and drawable):  # --quick: each example's first scene
                    scenes.append((f"{path.stem}/{sid}", exp, scene))
                    drawable += 1
    rows = []
    progress = Progress(len(scenes), sys.stderr, label="browser G-buffers")
    with chromium() as browser:
        page = kernel_page(browser)
        renderer = page.evaluate("""() => {
            const gl = document.getElementById('c').getContext('webgl2');
            const info = gl.getExtension('WEBGL_debug_renderer_info');
            const which = info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER;
            return gl.getParameter(which);
        }""")
        for label, exp, scene in scenes:
            camera = scene.camera_of(exp.camera)
            samples = reference_samples(scene, camera, count=1500)
            got = gbuffer_check(page, scene, camera, samples)
            rows.append([label, str(got["samples"]), str(got["wrong"]), f"{got['depth']:.2e}",
                         f"{got['normal']:.2e}", f"{got['ms']:.0f}"])  # fmt: skip
            progress.step(label)
    return rows, str(renderer), refused


#: The drill's experiment: the demo's egg alone, a short blank and probe (a session in seconds).
DRILL_EXPERIMENT = """schema_version: 1
name: drill
seed: 20261220
display:
  resolution_px: [1920, 1080]
  size_cm: [52.7, 29.6]
  viewing_distance_cm: 57.0
  calibration: {eotf: sRGB}
scenes:
  - id: egg
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [240, 180, 150]
        rotate_deg: [[z, 30], [x, 10]]
        translate_px: [0, 0, 2400]
probes:
  - {id: centre, scene: egg, pixel: [960, 540]}
  - {id: upper_left, scene: egg, pixel: [880, 460]}
  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}
  - {id: B, scene: egg, normal: {slant_deg: 50, tilt_deg: 200}}
design: {repetitions: 3, order: random, practice_trials: 2, break_every: 40}
trial:
  blank_s: 0.1
  probe: {blink_hz: 4.0, radius_px: 3, duration_s: 0.3}
output: {dir: data}
"""


def _browser_drill(exp_path: Path, server: Any, url_of: Any, ids: list[str], seed: int,
                   sends: tuple[str, ...]) -> tuple[dict[str, Any], float]:  # fmt: skip
    """The drill's sessions in the browser against a server in a thread (stopped after); what
    was dropped, and the seconds it took."""
    from quadprobe.config import build_experiment
    from quadprobe.online.drive import drill
    from quadprobe.web.browser import chromium

    _, probes = build_experiment(exp_path)
    t0 = time.perf_counter()
    try:
        with chromium() as browser:
            report = drill(browser, url_of, ids, probes, drop_rate=0.1, seed=seed, sends=sends)
    finally:
        server.stop()
    return report, time.perf_counter() - t0


#: The drill's trials per session (DRILL_EXPERIMENT's).
DRILL_TRIALS = 14


def _drill(work: Path, sessions: int) -> dict[str, Any]:
    """The drill's sessions against `quadprobe serve`'s application (uvicorn, in a thread)."""
    from quadprobe.online.bundle import export_bundle
    from quadprobe.online.drive import SERVE_SENDS, stored_once
    from quadprobe.online.server import Study, ThreadServer, read_links

    exp_path = work / "drill.yaml"
    exp_path.write_text(DRILL_EXPERIMENT, encoding="utf-8")
    export_bundle(exp_path, work / "drill-bundle")
    ids = [f"R{k:02d}" for k in range(sessions)]
    links = read_links(work / "drill-data", ids, 1)
    server = ThreadServer(Study(work / "drill-bundle", exp_path, work / "drill-data", links))
    report, seconds = _browser_drill(exp_path, server, server.url, ids, 11, SERVE_SENDS)
    return {**stored_once(work / "drill-data", DRILL_TRIALS), "trials": DRILL_TRIALS,
            "dropped": report["dropped"], "seconds": seconds}  # fmt: skip


def _jatos_drill(work: Path, sessions: int) -> dict[str, Any]:
    """The drill's sessions through JATOS (the stand-in on the publix routes), then
    `import-jatos` of its results."""
    from quadprobe.online.drive import JATOS_SENDS, stored_once
    from quadprobe.online.jatos import export_jatos, import_results, result_texts
    from quadprobe.online.server import ThreadServer
    from quadprobe.online.standin import JatosStandIn, make_standin_app, study_link

    exp_path = work / "drill.yaml"
    exp_path.write_text(DRILL_EXPERIMENT, encoding="utf-8")
    ids = [f"J{k:02d}" for k in range(sessions)]
    standin = JatosStandIn(export_jatos(exp_path, work / "jatos", ids, 1), work / "jatos-results")
    server = ThreadServer(app=make_standin_app(standin))
    report, seconds = _browser_drill(exp_path, server, lambda p: study_link(server.port, p),
                                     ids, 13, JATOS_SENDS)  # fmt: skip
    summary = import_results(work / "jatos-results", exp_path, work / "jatos-data")
    held = sum(json.loads(ln).get("quadprobe") == "trial" for _, text in
               result_texts(work / "jatos-results") for ln in text.splitlines())  # fmt: skip
    return {**stored_once(work / "jatos-data", DRILL_TRIALS), "trials": DRILL_TRIALS,
            "dropped": report["dropped"], "seconds": seconds, "lines_held": held,
            "repeats": sum(c["duplicate"] for c in summary.sessions.values()),
            "refused": len(summary.refused) + len(summary.conflicts)}  # fmt: skip


def run(out: Path, *, quick: bool = False) -> str:
    """Run both parts; write out/web.md; return its text."""
    from quadprobe.examples import example_path
    from quadprobe.online.bundle import export_bundle
    from quadprobe.online.load import load_test

    out.mkdir(parents=True, exist_ok=True)
    rows, renderer, refused = _browser_rows(quick)
    participants = 50 if quick else 200
    with tempfile.TemporaryDirectory(prefix="quadprobe-web-") as tmp:
        work = Path(tmp)
        demo = example_path("demo.yaml")
        export_bundle(demo, work / "bundle")
        t0 = time.perf_counter()
        load = load_test(demo, work / "bundle", work / "data", participants)
        wall = time.perf_counter() - t0
        drilled = _drill(work, 3 if quick else 20)
        jdrilled = _jatos_drill(work, 3 if quick else 20)
    worst_depth = max(float(r[3]) for r in rows)
    worst_normal = max(float(r[4]) for r in rows)
    lines: list[Any] = [
        f"CPU {cpu_model()}; the browser's WebGL2: {renderer}.",
        "",
        f"The G-buffer of {'the first scene of each example' if quick else 'every example scene'}"
        f" a browser can draw ({len(rows)}; {refused} refused, for which the lab chooses "
        "float64), at sampled pixels against the engine's float64:",
        "",
        *markdown_table(
            [
                "scene",
                "samples",
                "hit or surface differs",
                "max relative depth",
                "max normal deg",
                "draw ms",
            ],
            rows,
        ),
        "",
        f"Worst relative depth {worst_depth:.2e} (target 1e-5), worst normal "
        f"{worst_normal:.2e} deg (target 0.05).",
        "",
        f"`quadprobe serve` under {participants} participants at once on the loopback address "
        f"(each the demo's {load.scheduled // max(1, participants)} trials, every fifth sent "
        f"twice): {load.stored} trials stored of {load.scheduled}, {load.lost} lost, "
        f"{load.duplicated} stored twice, {load.repeats_acknowledged} of {load.repeats_sent} "
        f"repeats acknowledged as duplicates; a trial acknowledged in {load.median_ms:.0f} ms "
        f"(median), {load.p99_ms:.0f} ms (99th percentile); {load.wall_s:.1f} s for all, "
        f"{wall:.1f} s with the server's start."
        + (f" Errors: {'; '.join(load.errors[:5])}" if load.errors else ""),
        "",
        f"The drill: {drilled['sessions']} sessions of {drilled['trials']} trials in the browser, "
        f"10 % of the trial reports dropped ({drilled['dropped']['before']} before the server, "
        f"{drilled['dropped']['after']} with the answer lost after it), each tab closed at a "
        f"random trial and reopened: {drilled['lost']} trials lost, {drilled['duplicated']} "
        f"stored twice ({drilled['seconds']:.0f} s).",
        "",
        f"The same drill through JATOS (the stand-in on the publix routes jatos.js calls): "
        f"{jdrilled['sessions']} sessions, 10 % of the result-data and study-session-data sends "
        f"dropped ({jdrilled['dropped']['before']} before JATOS, {jdrilled['dropped']['after']} "
        f"with the answer lost after it), each tab closed and reopened (a reload of the "
        f"component). JATOS held {jdrilled['lines_held']} trial lines for "
        f"{jdrilled['sessions'] * jdrilled['trials']} trials, {jdrilled['repeats']} of them "
        f"repeats; after `import-jatos`: {jdrilled['lost']} trials lost, "
        f"{jdrilled['duplicated']} stored twice, {jdrilled['refused']} lines refused "
        f"({jdrilled['seconds']:.0f} s in the browser).",
    ]
    text = "\n".join(lines) + "\n"
    (out / "web.md").write_text(text, encoding="utf-8")
    return text
