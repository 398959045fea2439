"""Where the figures come from: the CPU, the GL renderer, the libraries."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

from quadprobe import library_versions
from quadprobe.stimuli.gl.context import GLContext


def cpu_model() -> str:
    """Return the CPU's model name."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_facts(context: GLContext | None) -> dict[str, Any]:
    """Return where the figures come from: CPU, cores, GL renderer and version, libraries."""
    libs = library_versions(
        ("quadprobe", "numpy", "moderngl", "mpmath", "pandas", "matplotlib", "pyglet")
    )
    facts: dict[str, Any] = {
        "cpu": cpu_model(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "libraries": libs,
    }
    if context is not None:
        info = context.ctx.info
        facts["gl_renderer"] = info.get("GL_RENDERER", "unknown")
        facts["gl_version"] = info.get("GL_VERSION", "unknown")
        facts["gl_vendor"] = info.get("GL_VENDOR", "unknown")
        facts["gl_context"] = context.backend
    return facts


def machine_line(facts: dict[str, Any]) -> str:
    libs = ", ".join(f"{k} {v}" for k, v in facts["libraries"].items())
    return (
        f"CPU {facts['cpu']} ({facts['cpus']} CPUs), {facts['platform']}, Python "
        f"{facts['python']}; GL {facts.get('gl_renderer')} ({facts.get('gl_version')}, through "
        f"{facts.get('gl_context')}); {libs}"
    )


FLOOR = 1e-12  # log-axis floor for exact zeros
