"""Session costs on this machine's OpenGL, in one run.

1. Per-frame cost during a trial at 1920 x 1080: blit the prepared stimulus and draw the gauge
   over it (the work of every gauge frame), median over 300 frames, on a headless context.
2. From a response to the next stimulus being ready: rendering a scene's stimulus off-screen
   (the first time; later trials of the same scene reuse it).
3. Memory over a 2,000-trial simulated session (headless window, simulated observer): resident
   set growth between trial 200 and the end, and Python's traced allocation growth.

    quadprobe bench --study session [--out DIR]
"""

from __future__ import annotations

import resource
import statistics
import time
import tracemalloc
from pathlib import Path

import numpy as np

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.config import build_experiment
from quadprobe.examples import example_path
from quadprobe.session.gauge import GaugeSetting, gauge_outline
from quadprobe.session.machine import Session
from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
from quadprobe.session.overlay import Overlay
from quadprobe.session.recording import TrialWriter
from quadprobe.session.schedule import ProbeRef, build_schedule
from quadprobe.session.windows import HeadlessWindow
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.tasks import task_of


def rss_mb() -> float:
    """Return the current resident set size in MB (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(out: Path, *, n_trials: int = 2000) -> str:
    """Measure a session's costs; write out/session.md and return its text."""
    exp, resolved = build_experiment(example_path("demo.yaml"))
    context = headless_context()
    ctx = context.ctx
    renderer = GLRenderer(ctx)
    size = (exp.camera.width, exp.camera.height)

    # 1. per-frame cost of a gauge frame
    with ctx:
        stimulus = ctx.simple_framebuffer(size, components=4)
        screen = ctx.simple_framebuffer(size, components=4)
        overlay = Overlay(ctx, exp.encoding, size)
    renderer.image(exp.scenes["egg"], exp.camera, exp.encoding, fbo=stimulus)
    probe = next(r for r in resolved if r.spec.id == "A")
    frame_ms = []
    with ctx:
        for k in range(330):
            setting = GaugeSetting(30.0 + (k % 20), 90.0 + k)
            circle, stick = gauge_outline(setting, probe.point.point, exp.camera, 30.0)
            t0 = time.perf_counter()
            ctx.copy_framebuffer(screen, stimulus)
            screen.use()
            overlay.gauge(circle, stick)
            ctx.finish()
            if k >= 30:
                frame_ms.append((time.perf_counter() - t0) * 1000.0)

    # 2. response to next stimulus: render each scene off-screen (the first time)
    prepare_ms = {}
    for scene_id, scene in exp.scenes.items():
        fresh = GLRenderer(ctx)  # no cached program: the worst case, including compilation
        t0 = time.perf_counter()
        fresh.image(scene, exp.camera, exp.encoding, fbo=stimulus)
        first = (time.perf_counter() - t0) * 1000.0
        t0 = time.perf_counter()
        fresh.image(scene, exp.camera, exp.encoding, fbo=stimulus)
        prepare_ms[scene_id] = (first, (time.perf_counter() - t0) * 1000.0)
    context.release()

    # 3. memory over a long simulated session
    trials = build_schedule([ProbeRef(r.spec.id, r.spec.scene) for r in resolved],
                            repetitions=max(1, n_trials // len(resolved)), order="random",
                            practice_trials=0, break_every=0, seed=1)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "bench_session.csv"
    csv_path.unlink(missing_ok=True)
    truths = truths_of(resolved)
    window = HeadlessWindow(
        60.0, source=ObserverDriver(SimulatedObserver(noise_deg=5, seed=2), truths)
    )
    marks: dict[int, tuple[float, int]] = {}
    tracemalloc.start()

    class Watch(TrialWriter):
        def append(self, record):  # type: ignore[no-untyped-def]
            super().append(record)
            n = len(self.completed)
            if n in (200, len(trials)):
                marks[n] = (rss_mb(), tracemalloc.get_traced_memory()[0])

    writer = Watch(csv_path)
    t0 = time.perf_counter()
    Session(exp, resolved, trials, window, writer, participant="BENCH", session=1,
            config_sha256="0" * 64, seed=1, task=task_of(exp.design.task)).run()  # fmt: skip
    elapsed = time.perf_counter() - t0
    writer.close()
    tracemalloc.stop()
    (rss_a, py_a), (rss_b, py_b) = marks[200], marks[len(trials)]

    med = statistics.median(frame_ms)
    p95 = float(np.percentile(frame_ms, 95))
    lines = [
        f"Session costs on {context.renderer} (through {context.backend}); CPU {cpu_model()}.",
        "",
        f"- Gauge frame at {size[0]} x {size[1]} (stimulus blit + gauge overlay): median "
        f"{med:.2f} ms, p95 {p95:.2f} ms over {len(frame_ms)} frames (target: median <= 2 ms).",
    ]
    for scene_id, (first, again) in prepare_ms.items():
        lines.append(
            f"- Next stimulus ready, scene {scene_id}: {first:.1f} ms the first time "
            f"(compiling its program), {again:.1f} ms with the program cached."
        )
    lines.append(
        f"- {len(trials)}-trial simulated session: {elapsed:.1f} s "
        f"({len(trials) / elapsed:.0f} trials/s); resident memory {rss_a:.1f} MB after 200 "
        f"trials, {rss_b:.1f} MB at the end (growth {rss_b - rss_a:+.1f} MB, target <= 20 MB); "
        f"traced Python allocations {(py_b - py_a) / 1e6:+.2f} MB."
    )
    text = "\n".join(lines) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "session.md").write_text(text)
    return text
