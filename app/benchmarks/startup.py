"""What starting a command costs: whole processes, against `python -c "import numpy"`.

Each command runs in a fresh process `repeat` times, one after another, side by side in one
run; the report gives the medians and each command's ratio to importing NumPy alone (the
target for `--help` and `validate` is at most 2).

    quadprobe bench --study startup [--out DIR]
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.examples import example_path
from quadprobe.markdown import markdown_table


def _wall_ms(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, timeout=300)
    return (time.perf_counter() - t0) * 1000.0


def run(out: Path, *, repeat: int = 5) -> str:
    """Time the commands; write out/startup.md and return its text."""
    demo = str(example_path("demo.yaml"))
    commands = {
        'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
        "quadprobe --help": [sys.executable, "-m", "quadprobe", "--help"],
        "quadprobe validate demo.yaml": [sys.executable, "-m", "quadprobe", "validate", demo],
    }
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(repeat):  # interleaved, so a change in the machine's load hits every command
        for name, argv in commands.items():
            times[name].append(_wall_ms(argv))
    base = statistics.median(times['python -c "import numpy"'])
    rows = [[name, f"{statistics.median(t):.0f}", f"{min(t):.0f}",
             f"{statistics.median(t) / base:.2f}"] for name, t in times.items()]  # fmt: skip
    text = "\n".join([
        f"Command start-up, whole processes, median of {repeat} (interleaved); CPU {cpu_model()}.",
        "", *markdown_table(["command", "median ms", "min ms", "ratio to numpy"], rows),
    ])  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "startup.md").write_text(text)
    return text
