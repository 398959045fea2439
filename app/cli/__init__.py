"""The ``quadprobe`` command line: wiring only (docs/design.md section 5). `parser` holds the
arguments of every command, `commands` their handlers.

Exit codes: 0 success; 2 bad input (one line per problem, no traceback); 1 internal failure.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Sequence
from typing import TextIO

from quadprobe.cli.commands import UsageError
from quadprobe.cli.parser import build_parser
from quadprobe.errors import ConfigError

__all__ = ["UsageError", "build_parser", "main"]


def main(
    argv: Sequence[str] | None = None, out: TextIO | None = None, err: TextIO | None = None
) -> int:
    """Run the command line; returns the exit status."""
    started = time.time()  # sessions record their time to the first stimulus from here
    stdout = out if out is not None else sys.stdout
    stderr = err if err is not None else sys.stderr
    parser = build_parser()
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed its message
        return int(exc.code) if isinstance(exc.code, int) else 2
    args.started = started
    args.run = main  # `demo` runs the other commands through it
    try:
        return int(args.func(args, stdout, stderr))
    except ConfigError as exc:
        for line in exc.problems:
            print(line, file=stderr)
        return 2
    except UsageError as exc:
        print(f"quadprobe {args.command}: {exc}", file=stderr)
        return 2
    except KeyboardInterrupt:
        print("quadprobe: interrupted", file=stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`quadprobe validate x.yaml | head`): say nothing
        # more, and keep the interpreter's final flush from raising again
        if stdout is sys.stdout:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a process that a closed pipe stopped
