"""quadprobe's runner: configuration, command line, and (later) sessions and analysis."""

__version__ = "0.1.0"
