"""Online sessions: the browser's kernel against the engine, and the server under load.

1. Every example scene a browser can draw, in headless Chromium (Debian's, SwiftShader): its
   G-buffer at the sampled pixels against the engine's float64 values (the page's own check),
   worst relative depth and normal errors, and the draw's time.
2. `quadprobe serve` under N participants at once on the loopback address (`load_test`): the
   trials stored, lost, duplicated, and the median and 99th-percentile time to acknowledge a
   trial.

    quadprobe bench --study web [--quick] [--out DIR]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.markdown import markdown_table
from quadprobe.progress import Progress

CHECK = """([vert, frag, unis, w, h, samples]) => {
    const gl = document.getElementById('c').getContext('webgl2');
    const K = window.QuadprobeKernel;
    const prog = K.program(gl, vert, frag);
    K.setUniforms(gl, prog, unis);
    K.setScale(gl, prog, 1, w, h);
    const t0 = performance.now();
    const words = K.drawGBuffer(gl, prog, w, h);
    const ms = performance.now() - t0;
    gl.deleteProgram(prog);
    return Object.assign(K.compareSamples(words, w, h, samples), {ms});
}"""


def _browser_rows(quick: bool) -> tuple[list[list[str]], str, int]:
    from quadprobe.config import build_experiment
    from quadprobe.examples import example_files
    from quadprobe.online.bundle import web_file
    from quadprobe.stimuli.gl.webgl import (
        reference_samples,
        web_drawable,
        web_features,
        web_fragment_source,
        web_uniforms,
        web_vertex_source,
    )
    from quadprobe.web.browser import chromium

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
        page = browser.new_page()
        page.set_content("<canvas id=c></canvas>")
        page.add_script_tag(content=web_file("kernel.js").decode())
        renderer = page.evaluate("document.getElementById('c').getContext('webgl2')"
                                 ".getParameter(0x1F01)")  # fmt: skip
        for label, exp, scene in scenes:
            camera = scene.camera_of(exp.camera)
            samples = reference_samples(scene, camera, count=1500)
            got = page.evaluate(CHECK, [web_vertex_source(),
                                        web_fragment_source(web_features(scene, gbuffer=True)),
                                        web_uniforms(scene, camera), camera.width, camera.height,
                                        samples])  # fmt: skip
            rows.append([label, str(got["samples"]), str(got["wrong"]), f"{got['depth']:.2e}",
                         f"{got['normal']:.2e}", f"{got['ms']:.0f}"])  # fmt: skip
            progress.step(label)
    return rows, str(renderer), refused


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
    ]
    text = "\n".join(lines) + "\n"
    (out / "web.md").write_text(text, encoding="utf-8")
    return text
