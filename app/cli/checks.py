"""`quadprobe check-output`: the display's output encoding checked on the GL that will draw it.

Like Psychtoolbox's imaging-pipeline test for its Bits++ modes, this draws all 65,536 levels
through the formatter, reads them back and compares them with the NumPy reference encoder, at
even and odd offsets, with NaN, negative and over-range values, and (bits++) the T-Lock line of
256 CLUTs. On the lab display (`--context window`, the default) the GL is the lab's own driver:
a driver that rounds, dithers or offsets the frame shows here as mismatches. What the device
does with the bytes after the cable is beyond a framebuffer's reach: a photometer tells that
(`quadprobe calibrate`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from quadprobe.cli.commands import UsageError

if TYPE_CHECKING:
    from quadprobe.stimuli.gl.output_check import OutputCheck
    from quadprobe.stimuli.output import OutputFormat


def cmd_check_output(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Check the experiment's display.output (or --output) on a GL context; 0 when exact, 3
    when a level differs (1 stays an internal failure's)."""
    from quadprobe.config import build_experiment
    from quadprobe.markdown import markdown_table
    from quadprobe.stimuli.output import OutputFormat

    exp, _ = build_experiment(Path(args.experiment), resolve=False)
    fmt = exp.display.output
    if args.output is not None:
        try:
            fmt = OutputFormat(args.output, blue_to_red=args.blue_to_red)
        except ValueError as exc:
            raise UsageError(f"--output: {exc}") from None
    if not fmt.formatted:
        raise UsageError(
            f"{args.experiment}: display.output is rgb8, which the kernel writes itself (no "
            "formatter to check); give --output MODE to check one"
        )
    found, renderer = _check(fmt, args.context, args.screen)
    rows = [[part, f"{found.pixels[part]:,}", str(n)] for part, n in found.mismatches.items()]
    print(f"output {fmt.mode} on {renderer}", file=out)
    for line in markdown_table(["part", "pixels", "mismatches"], rows):
        print(line, file=out)
    if found.exact:
        print(f"{fmt.mode}: exact: every level is the reference encoder's", file=out)
        return 0
    print(f"{fmt.mode}: NOT exact: this GL does not write the levels asked for; do not run "
          "sessions through it (a driver's dithering or colour correction on? see README, "
          "'Luminance beyond 8 bits')", file=err)  # fmt: skip
    return 3


def _check(fmt: OutputFormat, context: str, screen: int) -> tuple[OutputCheck, str]:
    """Run `check_output` on a headless context, or on a small window's (the lab's GL)."""
    from quadprobe.stimuli.gl.context import ContextError, headless_context
    from quadprobe.stimuli.gl.output_check import check_output

    if context != "window":
        try:
            ctx = headless_context(context)  # type: ignore[arg-type]
        except ContextError as exc:
            raise UsageError(str(exc)) from None
        try:
            return check_output(ctx.ctx, fmt), ctx.renderer
        finally:
            ctx.release()
    import pyglet

    from quadprobe.session.windows import NO_DEEP_FRAMEBUFFER, colour_bits
    from quadprobe.stimuli.gl.context import open_context, pyglet_config

    deep = fmt.framebuffer_bits == 10
    try:
        screens = pyglet.display.get_display().get_screens()
        if not 0 <= screen < len(screens):
            raise UsageError(f"--screen {screen}: this display has {len(screens)} screen(s)")
        win = pyglet.window.Window(64, 64, config=pyglet_config(deep=deep), screen=screens[screen],
                                   caption="quadprobe check-output")  # fmt: skip
    except pyglet.window.NoSuchConfigException:
        raise UsageError(NO_DEEP_FRAMEBUFFER) from None
    except UsageError:
        raise
    except Exception as exc:  # no X display, no GL 4.5 context
        raise UsageError(f"no window on this display ({exc}); use --context egl") from None
    try:
        window = open_context("window")
        if deep and min(colour_bits(window.ctx)) < 10:
            raise UsageError(NO_DEEP_FRAMEBUFFER)
        return check_output(window.ctx, fmt), window.renderer
    finally:
        win.close()
