"""quadprobe's runner: configuration, sessions, recording, analysis, previews, benchmark, CLI."""

__version__ = "0.1.0"
