"""Validation cost at the limits: the largest experiment the bounds
allow, and hostile files of about 1 MB, each validated in a fresh process.

Each case reports the time `quadprobe validate` spends after its imports (median of three runs)
and the process's peak resident memory, with its exit status.

    quadprobe bench --study validation [--out DIR]
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.config import MAX_PROBES, MAX_SCENES, MAX_SURFACES, MAX_TRIALS

CHILD = """
import json, resource, sys, time
from quadprobe.cli import main
import io
t0 = time.perf_counter()
code = main(["validate", sys.argv[1]], out=io.StringIO(), err=io.StringIO())
ms = (time.perf_counter() - t0) * 1000
print(json.dumps({"code": code, "ms": ms,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def largest_experiment() -> str:
    """Return the largest experiment the bounds allow: every count at its limit."""
    grid = [(x, y) for y in (-300, -100, 100, 300) for x in (-600, -200, 200, 600)]
    z_p = 57.0 * 1920 / 52.7
    lines = ["schema_version: 1", "name: largest", "seed: 1", "display:",
             "  resolution_px: [1920, 1080]", "  size_cm: [52.7, 29.6]",
             "  viewing_distance_cm: 57.0", "scenes:"]  # fmt: skip
    for k in range(MAX_SCENES):
        lines += [f"  - id: s{k}", "    surfaces:"]
        for x, y in grid[:MAX_SURFACES]:
            lines.append(f"      - {{type: sphere, radius_px: 80, translate_px: [{x}, {y}, 2400]}}")
    lines.append("probes:")
    for i in range(MAX_PROBES):
        x, y = grid[i % MAX_SURFACES]
        px = round(960 + x * z_p / 2400) + (i // MAX_SURFACES) % 21 - 10
        py = round(540 - y * z_p / 2400) + (i // 7) % 21 - 10
        lines.append(f"  - {{id: p{i}, scene: s{i % MAX_SCENES}, pixel: [{px}, {py}]}}")
    reps = MAX_TRIALS // MAX_PROBES
    lines += [f"design: {{repetitions: {reps}, order: random}}",
              "trial: {blank_s: 0.3, probe: {duration_s: 0.5}}"]  # fmt: skip
    return "\n".join(lines) + "\n"


def hostile(kind: str, size: int = 1_000_000) -> str:
    """Return a hostile document of about `size` bytes."""
    if kind == "aliases":
        head = "a: &a [" + ", ".join(["1"] * 100) + "]\nb: ["
        n = (size - len(head)) // 4
        return head + ", ".join(["*a"] * n) + "]\n"
    if kind == "nesting":
        one = "- " + "[" * 900 + "]" * 900 + "\n"
        return one * (size // len(one))
    if kind == "duplicate keys":
        return "".join(f"k: {i}\n" for i in range(size // 10))
    if kind == "wide list":
        return "schema_version: 1\nextra: [" + ", ".join(["1.5"] * (size // 5)) + "]\n"
    raise ValueError(kind)


def measure(path: Path, repeat: int = 3) -> dict[str, float]:
    runs = []
    for _ in range(repeat):
        done = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True,
                              text=True, check=True)  # fmt: skip
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return {"code": runs[0]["code"], "ms": statistics.median(r["ms"] for r in runs),
            "rss_mb": max(r["rss_mb"] for r in runs)}  # fmt: skip


def run(out: Path, *, quick: bool = False) -> str:
    """Time validation at the limits; write out/validation.md and return its text.

    `quick` leaves out the largest experiment (about 40 s a run) and times one run each.
    """
    cases = {} if quick else {"largest experiment the bounds allow": largest_experiment()}
    cases.update({f"1 MB hostile: {k}": hostile(k) for k in
                  ("aliases", "nesting", "duplicate keys", "wide list")})  # fmt: skip
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in cases.items():
            path = Path(tmp) / "case.yaml"
            path.write_text(text)
            print(f"{name} ({len(text.encode()) / 1e6:.2f} MB) ...", file=sys.stderr, flush=True)
            r = measure(path, repeat=1 if quick else 3)
            rows.append(f"| {name} | {len(text.encode()) / 1e6:.2f} MB | exit {r['code']} | "
                        f"{r['ms']:.0f} ms | {r['rss_mb']:.0f} MB |")  # fmt: skip
    text = "\n".join([
        f"Validation at the limits; CPU {cpu_model()}; median of {1 if quick else 3} fresh "
        "process(es), "
        "time after imports.",
        "", "| file | size | result | validate | peak memory |", "|---|---|---|---|---|", *rows, "",
    ])  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.md").write_text(text)
    return text
