"""What starting costs: whole commands against importing NumPy and against POV-Ray, the time
from `simulate` to the first trial, and the GLSL G-buffer's read-back against the reference.

1. Commands, each in a fresh process `repeat` times, interleaved (a change in the machine's load
   hits every command alike), after one untimed run each (so Python's bytecode cache exists, as
   for an installed package): `python -c "import numpy"`, NumPy, PyYAML and pydantic imported
   (the libraries validating a file needs: the floor under its time), `quadprobe --help`,
   `quadprobe validate` of the demo and of a wrong copy of it (both through the pydantic
   models), a one-image `quadprobe render --backend glsl --png` of the demo's egg, and POV-Ray
   rendering the same ellipsoid at the same resolution (when `povray` is installed;
   `quadprobe.benchmarks.povray` writes its scene, and the outlines are compared pixel by
   pixel). Medians; ratios to importing NumPy (targets: at most 1 for --help, at most 4 for
   validate) and of the render to POV-Ray's (target: at most 1).
2. Time to the first trial: `quadprobe simulate grid.yaml` in fresh processes, from starting the
   process to its first stimulus frame (the sidecar's `startup.first_stimulus_utc`).
3. In one process: per scene of grid.yaml, the NumPy reference G-buffer against the GLSL
   kernel's, split into the draw and the rest (preparation, read-back and decoding).

    quadprobe bench --study startup [--quick] [--out DIR]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.examples import example_path
from quadprobe.markdown import markdown_table

#: The children's environment: Python may write its bytecode cache (as an installed package
#: has it), whatever this process was told.
_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _wall_ms(argv: list[str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, timeout=600, env=_ENV)
    ms = (time.perf_counter() - t0) * 1000.0
    wrong = argv[-1].endswith("wrong.yaml")
    if done.returncode != (2 if wrong else 0):
        raise RuntimeError(f"{' '.join(argv)} exited {done.returncode}: {done.stderr[-2000:]!r}")
    return ms


def _quadprobe(*args: str) -> list[str]:
    return [sys.executable, "-m", "quadprobe", *args]


#: The libraries `validate` cannot do without: the floor under its time.
LIBRARIES = "python: import numpy, yaml, pydantic"
#: Targets, as ratios to importing NumPy.
HELP_TARGET = 1.0
VALIDATE_TARGET = 4.0


#: The demo with one wrong value: `validate` exits 2 listing it, through the pydantic models.
WRONG = "quadprobe validate wrong.yaml (the demo, one value out of bounds)"


def _wrong_demo(work: Path) -> Path:
    text = example_path("demo.yaml").read_text(encoding="utf-8")
    wrong = text.replace("viewing_distance_cm: ", "viewing_distance_cm: -", 1)
    assert wrong != text
    path = work / "wrong.yaml"
    path.write_text(wrong, encoding="utf-8")
    return path


def _commands(work: Path, povray_argv: list[str] | None) -> dict[str, list[str]]:
    demo = str(example_path("demo.yaml"))
    commands = {
        'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
        LIBRARIES: [sys.executable, "-c", "import numpy, yaml, pydantic"],
        "quadprobe --help": _quadprobe("--help"),
        "quadprobe validate demo.yaml": _quadprobe("validate", demo),
        WRONG: _quadprobe("validate", str(_wrong_demo(work))),
        "quadprobe render demo.yaml --scene egg --backend glsl --png": _quadprobe(
            "render", demo, "--scene", "egg", "--backend", "glsl", "--png", str(work / "egg.png")
        ),
    }
    if povray_argv is not None:
        commands["povray, the same ellipsoid (1920 x 1080)"] = povray_argv
    return commands


def _povray(work: Path) -> tuple[list[str] | None, str]:
    """Return POV-Ray's command for the demo egg and a line on how its image compares."""
    from quadprobe.benchmarks.povray import (
        ellipsoid_scene,
        povray_binary,
        povray_command,
    )
    from quadprobe.config import build_experiment

    binary = povray_binary()
    if binary is None:
        return None, "POV-Ray is not installed (Debian: apt-get install povray): not compared."
    exp, _ = build_experiment(example_path("demo.yaml"), resolve=False)
    scene_file = work / "egg.pov"
    scene_file.write_text(ellipsoid_scene(exp.scenes["egg"], exp.camera))
    argv = povray_command(scene_file, work / "povray.png", exp.camera, binary)
    version = subprocess.run([binary, "--version"], capture_output=True, text=True, timeout=60)
    named = [ln for ln in (version.stdout + version.stderr).splitlines() if "POV-Ray 3" in ln]
    return argv, f"{named[0].strip() if named else binary}, {binary}."


def _compare_outlines(work: Path) -> str:
    """Return how POV-Ray's egg and quadprobe's GLSL egg (both written by the runs) compare."""
    import numpy as np
    from PIL import Image

    pov = np.asarray(Image.open(work / "povray.png").convert("L")).astype(int)
    ours = np.asarray(Image.open(work / "egg.png").convert("L")).astype(int)
    mask = pov > 0  # POV-Ray's background is black; the egg's ambient term is not
    from quadprobe.config import build_experiment
    from quadprobe.stimuli.cache import RENDERS

    exp, _ = build_experiment(example_path("demo.yaml"), resolve=False)
    hit = RENDERS.reference(exp.scenes["egg"], exp.camera).full("hit").astype(bool)
    diff = np.abs(pov - ours)[hit]
    return (
        f"Same surface: POV-Ray's outline differs from quadprobe's hit mask at "
        f"{int((mask != hit).sum())} of {int(hit.sum())} pixels; on the surface the 8-bit codes "
        f"differ by at most {int(diff.max())} ({100 * float(np.mean(diff > 0)):.3f} % of pixels)."
    )


def _first_trial_s(work: Path, k: int) -> tuple[float, float]:
    """Run simulate on grid.yaml in a fresh process; return the seconds from starting it to
    its first stimulus frame, and the process's own count from its command's start."""
    out = work / f"sim{k}"
    argv = _quadprobe("simulate", str(example_path("grid.yaml")), "--participant", f"BENCH{k}",
                      "--out-dir", str(out))  # fmt: skip
    t0 = time.time()
    subprocess.run(argv, check=True, capture_output=True, timeout=600, env=_ENV)
    (sidecar,) = out.glob("*.json")
    startup = json.loads(sidecar.read_text())["starts"][-1]["startup"]
    first = datetime.fromisoformat(startup["first_stimulus_utc"]).timestamp()
    return first - t0, float(startup["s_to_first_stimulus"])


READBACK_HEAD = ["scene", "pixels traced", "precision", "reference ms", "GLSL draw ms",
                 "the rest ms (prepare, read back, decode)", "the rest / reference"]  # fmt: skip


def _readback_rows(repeat: int) -> list[list[str]]:
    """Per scene of grid.yaml: the reference's time and the GLSL G-buffer's draw and read-back."""
    from quadprobe.config import build_experiment
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer
    from quadprobe.stimuli.tracer import render_gbuffer

    exp, _ = build_experiment(example_path("grid.yaml"), resolve=False)
    context = headless_context()
    rows = []
    try:
        renderer = GLRenderer(context.ctx)
        for scene_id, scene in exp.scenes.items():
            precision, _ = choose_precision(scene, exp.camera)
            renderer.gbuffer(scene, exp.camera, precision=precision)  # compile
            ref_ms, draw_ms, rest_ms = [], [], []
            for _ in range(repeat):
                ref_ms.append(render_gbuffer(scene, exp.camera).render_ms)
                g = renderer.gbuffer(scene, exp.camera, precision=precision)
                assert g.draw_ms is not None
                draw_ms.append(g.draw_ms)
                rest_ms.append(g.render_ms - g.draw_ms)
            ref, draw, rest = (statistics.median(v) for v in (ref_ms, draw_ms, rest_ms))
            i_lo, i_hi, j_lo, j_hi = g.window
            rows.append([scene_id, f"{(i_hi - i_lo) * (j_hi - j_lo):,}", precision,
                         f"{ref:.1f}", f"{draw:.1f}", f"{rest:.1f}",
                         f"{rest / ref:.2f}"])  # fmt: skip
    finally:
        context.release()
    return rows


def run(out: Path, *, repeat: int = 5) -> str:
    """Run the three parts; write out/startup.md and return its text."""
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadprobe-startup-") as tmp:
        work = Path(tmp)
        povray_argv, pov_line = _povray(work)
        commands = _commands(work, povray_argv)
        times: dict[str, list[float]] = {name: [] for name in commands}
        for argv in commands.values():  # untimed: Python's bytecode cache is written
            _wall_ms(argv)
        for _ in range(repeat):
            for name, argv in commands.items():
                times[name].append(_wall_ms(argv))
        if povray_argv is not None:
            pov_line += " " + _compare_outlines(work)
        first = [_first_trial_s(work, k) for k in range(repeat)]
    med = {name: statistics.median(t) for name, t in times.items()}
    base = med['python -c "import numpy"']
    rows = [[name, f"{med[name]:.0f}", f"{min(t):.0f}", f"{med[name] / base:.2f}"]
            for name, t in times.items()]  # fmt: skip
    render = med["quadprobe render demo.yaml --scene egg --backend glsl --png"]
    lines = [
        f"Whole processes, median of {repeat} (interleaved, after one untimed run of each "
        f"so Python's bytecode cache is written); CPU {cpu_model()}.",
        "",
        *markdown_table(["command", "median ms", "min ms", "ratio to numpy"], rows),
        "",
        f"`quadprobe --help` takes {med['quadprobe --help'] / base:.2f} times NumPy's import "
        f"(target: at most {HELP_TARGET:g}); `validate` of the demo takes "
        f"{med['quadprobe validate demo.yaml'] / base:.2f} (target: at most "
        f"{VALIDATE_TARGET:g}), of which the libraries it needs (NumPy, PyYAML, pydantic) take "
        f"{med[LIBRARIES] / base:.2f}; the rest is quadprobe's own modules, the models' schema "
        f"built and the file read and checked. A wrong file's problems are listed in "
        f"{med[WRONG] / base:.2f}.",
        pov_line,
    ]
    pov_name = "povray, the same ellipsoid (1920 x 1080)"
    if pov_name in med:
        lines.append(
            f"One-image render against POV-Ray: {render:.0f} ms / {med[pov_name]:.0f} ms = "
            f"{render / med[pov_name]:.2f} (target: at most 1)."
        )
    outside = statistics.median(f for f, _ in first)
    inside = statistics.median(s for _, s in first)
    from quadprobe.config import build_experiment

    grid, probes = build_experiment(example_path("grid.yaml"))
    lines += [
        "",
        f"Time to the first trial, `quadprobe simulate grid.yaml` ({len(grid.scenes)} scenes, "
        f"{len(probes)} probes from grids), "
        f"median of {repeat}: {outside:.2f} s from starting the process to the first stimulus "
        f"frame ({inside:.2f} s of it after the command line began; the rest is Python's own "
        "start).",
        "",
        "The GLSL G-buffer of grid.yaml's scenes (in one process, median of "
        f"{repeat}) against the NumPy reference: the draw (with the clear of the traced "
        "window), and the rest: the surfaces' float64 preparation and upload, reading the "
        "targets back over the traced window and decoding them.",
        "",
        *markdown_table(READBACK_HEAD, _readback_rows(repeat)),
    ]
    text = "\n".join(lines).rstrip("\n")
    (out / "startup.md").write_text(text + "\n")
    return text
