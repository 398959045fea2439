"""The argument parser of the ``quadprobe`` command: one function per command's arguments.

Importing it loads no heavy library (`quadprobe --help` costs no more than the interpreter's
start): each command's handler (`quadprobe.cli.commands`) imports what it uses when it runs.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

from quadprobe import __version__
from quadprobe.cli.commands import (
    STUDIES,
    cmd_analyze,
    cmd_bench,
    cmd_calibrate,
    cmd_check_timing,
    cmd_demo,
    cmd_examples,
    cmd_export_bids,
    cmd_preview,
    cmd_probes,
    cmd_render,
    cmd_run,
    cmd_simulate,
    cmd_validate,
)


def _finite(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _bounded(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer from lo to hi."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is not from {lo} to {hi}")
        return value

    return parse


def _session_arguments(p: argparse.ArgumentParser) -> None:
    """Add the arguments every session command takes."""
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--participant", required=True, metavar="ID")
    p.add_argument("--session", type=_bounded(1, 999_999), default=1, metavar="N")
    p.add_argument("--out-dir", default=None, metavar="DIR", help="instead of output.dir")
    p.add_argument("--resume", action="store_true", help="continue an interrupted session")


def _add_validate(sub: Any) -> None:
    """The `validate` command's arguments."""
    p = sub.add_parser("validate", help="check an experiment file and resolve its probes")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.set_defaults(func=cmd_validate)


def _add_render(sub: Any) -> None:
    """The `render` command's arguments."""
    p = sub.add_parser("render", help="render one scene's G-buffer and image")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--scene", required=True, metavar="ID")
    p.add_argument(
        "--backend",
        choices=["numpy", "glsl"],
        default="numpy",
        help="numpy: the float64 reference (default); glsl: the shader observers see",
    )
    p.add_argument(
        "--precision",
        choices=["fp64", "fp32", "auto"],
        default=None,
        help="default fp64 for numpy, auto for glsl (float32 where it holds 0.01 deg)",
    )
    p.add_argument(
        "--context",
        choices=["egl", "osmesa"],
        default=None,
        help="headless OpenGL for --backend glsl (default: EGL, else OSMesa)",
    )
    p.add_argument("--gbuffer", metavar="F.npz", help="write the G-buffer arrays")
    p.add_argument("--png", metavar="F.png", help="write the image, encoded for the display")
    p.add_argument(
        "--eye",
        choices=["left", "right"],
        default=None,
        help="a stereo experiment: that eye's view (its G-buffer in the cyclopean frame)",
    )
    p.add_argument(
        "--time-s",
        type=_finite,
        default=None,
        metavar="T",
        help="a moving scene (or dots with a lifetime): its pose and its dots T seconds after "
        "the motion starts (default: the reference pose, angle 0)",
    )
    p.add_argument(
        "--repeat",
        type=_bounded(1, 10_000),
        default=1,
        metavar="N",
        help="render N times; print the median as JSON",
    )
    p.set_defaults(func=cmd_render)


def _add_probes(sub: Any) -> None:
    """The `probes` command's arguments."""
    p = sub.add_parser("probes", help="write the probe table (points, normals, slant and tilt)")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--out", default="probes.csv", metavar="F.csv")
    p.set_defaults(func=cmd_probes)


def _add_run(sub: Any) -> None:
    """The `run` command's arguments."""
    p = sub.add_parser("run", help="run a session on the lab display")
    _session_arguments(p)
    p.add_argument("--windowed", action="store_true", help="a window at the display's resolution")
    p.add_argument(
        "--screen", type=_bounded(0, 63), default=0, metavar="K", help="full screen on screen K"
    )
    p.add_argument(
        "--second-screen", type=_bounded(0, 63), default=None, metavar="K",
        help="two-window stereo: the other eye's window on screen K (default: --screen + 1)",
    )  # fmt: skip
    p.add_argument(
        "--pace-hz", type=_finite, default=None, metavar="HZ",
        help="a display without vsync (Xvfb, a remote desktop): swap at HZ ticks a second, "
        "as vsync would; not for a lab display",
    )  # fmt: skip
    p.set_defaults(func=cmd_run)


def _add_simulate(sub: Any) -> None:
    """The `simulate` command's arguments."""
    p = sub.add_parser("simulate", help="run a whole session headless with a simulated observer")
    _session_arguments(p)
    p.add_argument(
        "--noise-deg",
        type=_finite,
        default=0.0,
        metavar="X",
        help="angular spread of the von Mises-Fisher noise (default 0)",
    )
    p.add_argument(
        "--slant-gain",
        type=_finite,
        default=1.0,
        metavar="G",
        help="perceived slant = G x true slant (default 1)",
    )
    p.add_argument(
        "--pointer-scale",
        type=_finite,
        default=None,
        metavar="S",
        help="gauge: the observer's mouse moves in whole pixels of a screen drawn S times the "
        "design's size, as an online participant's (default: exact drags)",
    )
    p.add_argument(
        "--depth-noise-px",
        type=_finite,
        default=0.0,
        metavar="D",
        help="depth_pairs: sd of each point's perceived depth, px (default 0)",
    )
    p.add_argument(
        "--shape-noise",
        type=_finite,
        default=0.0,
        metavar="S",
        help="shape_index: sd of the perceived shape index (default 0)",
    )
    p.add_argument(
        "--slant-jnd-deg",
        type=_finite,
        default=0.0,
        metavar="J",
        help="slant_2afc: the slant difference chosen right 75%% of the time (default 0)",
    )
    p.add_argument(
        "--lapse",
        type=_finite,
        default=0.0,
        metavar="L",
        help="slant_2afc: the share of trials answered by a coin toss (default 0)",
    )
    p.add_argument(
        "--seed",
        type=_bounded(0, 2**63 - 1),
        default=None,
        metavar="S",
        help="the observer's noise seed (default: the session's)",
    )
    p.add_argument(
        "--no-draw",
        action="store_true",
        help="keep the session clock only: do not draw the frames off screen",
    )
    p.set_defaults(func=cmd_simulate)


def _add_preview(sub: Any) -> None:
    """The `preview` command's arguments."""
    p = sub.add_parser("preview", help="render every scene headless with its probes marked, and QA")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--context", choices=["egl", "osmesa"], default=None)
    p.set_defaults(func=cmd_preview)


def _add_analyze(sub: Any) -> None:
    """The `analyze` command's arguments."""
    p = sub.add_parser("analyze", help="errors, summaries, plots and reconstructions of sessions")
    p.add_argument("csv", nargs="+", metavar="CSV", help="session CSVs (sidecars beside them)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument(
        "--experiment",
        metavar="EXP.yaml",
        default=None,
        help="the experiment of the sessions (default: from each CSV's .json sidecar)",
    )
    p.set_defaults(func=cmd_analyze)


def _add_export_bids(sub: Any) -> None:
    """The `export-bids` command's arguments."""
    p = sub.add_parser("export-bids", help="write sessions as a BIDS dataset (behavioural data)")
    p.add_argument("csv", nargs="+", metavar="CSV", help="session CSVs (sidecars beside them)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="the dataset's folder: new, empty, or a dataset to add to")  # fmt: skip
    p.add_argument("--dataset-meta", metavar="FILE.yaml", default=None,
                   help="the dataset's own metadata: a YAML or JSON mapping of BIDS keys "
                   "(Name, Authors, License, Acknowledgements, HowToAcknowledge, Funding, "
                   "EthicsApprovals, ReferencesAndLinks, DatasetDOI, InstitutionName, "
                   "InstitutionAddress, InstitutionalDepartmentName)")  # fmt: skip
    p.add_argument("--author", action="append", default=None, metavar="NAME",
                   help="an author of the dataset (repeat for each; sets Authors)")  # fmt: skip
    p.add_argument("--license", default=None, metavar="ID", help="the dataset's licence (CC0)")
    p.add_argument("--dataset-name", default=None, metavar="TEXT", help="the dataset's Name")
    p.add_argument("--institution", default=None, metavar="NAME",
                   help="InstitutionName of every _beh.json written")  # fmt: skip
    p.add_argument("--institution-address", default=None, metavar="TEXT",
                   help="InstitutionAddress of every _beh.json written")  # fmt: skip
    p.add_argument("--department", default=None, metavar="NAME",
                   help="InstitutionalDepartmentName of every _beh.json written")  # fmt: skip
    p.set_defaults(func=cmd_export_bids)


def _add_demo(sub: Any) -> None:
    """The `demo` command's arguments."""
    p = sub.add_parser("demo", help="validate, preview, simulate and analyze the grid demo")
    p.add_argument("--out", default="demo-output", metavar="DIR", help="default demo-output/")
    p.add_argument("--experiment", default=None, metavar="EXP.yaml",
                   help="instead of experiments/grid.yaml")  # fmt: skip
    p.add_argument(
        "--task",
        default="gauge",
        metavar="TASK",
        help="the task whose bundled example runs (default gauge: grid.yaml); a value of "
        "design.task (an unknown one is refused with the list)",
    )
    p.add_argument(
        "--depth-noise-px",
        type=_finite,
        default=3.0,
        metavar="D",
        help="depth_pairs: the simulated observer's depth noise (default 3 px)",
    )
    p.add_argument(
        "--shape-noise",
        type=_finite,
        default=0.15,
        metavar="S",
        help="shape_index: the simulated observer's shape-index noise (default 0.15)",
    )
    p.add_argument(
        "--slant-jnd-deg",
        type=_finite,
        default=2.5,
        metavar="J",
        help="slant_2afc: the simulated observer's JND (default 2.5 deg)",
    )
    p.add_argument(
        "--lapse",
        type=_finite,
        default=0.02,
        metavar="L",
        help="slant_2afc: the simulated observer's lapse rate (default 0.02)",
    )
    p.add_argument("--noise-deg", type=_finite, default=8.0, metavar="X",
                   help="the simulated observer's spread (default 8)")  # fmt: skip
    p.add_argument("--slant-gain", type=_finite, default=0.8, metavar="G",
                   help="the simulated observer's slant gain (default 0.8)")  # fmt: skip
    p.set_defaults(func=cmd_demo)


def _add_examples(sub: Any) -> None:
    """The `examples` command's arguments."""
    p = sub.add_parser("examples", help="list the bundled example experiments, or copy them")
    p.add_argument("--copy", metavar="DIR", default=None, help="copy them into DIR to edit")
    p.set_defaults(func=cmd_examples)


def _add_bench(sub: Any) -> None:
    """The `bench` command's arguments."""
    p = sub.add_parser("bench", help="error against run time of every method; stiff-case table")
    p.add_argument("--out", default="bench-output", metavar="DIR", help="default bench-output/")
    p.add_argument(
        "--study",
        choices=[*STUDIES, "all"],
        default="accuracy",
        help="accuracy: every method's error and time (default); reference: the NumPy "
        "renderer's cost; session: frame, preparation and memory costs; validation: "
        "validation at the input limits; startup: command start-up against importing NumPy "
        "and POV-Ray; stereo: each stereo mode's frame against the monocular one; motion: "
        "moving frames against the refresh budgets; kernel: what each step of the robust "
        "kernel costs, one left out at a time; shadows: frames with and without cast "
        "shadows; slant: the JND that slant_2afc's procedures measure in simulated runs; output: "
        "every output encoding checked on EGL and OSMesa, its levels and its cost; web: the "
        "browser's kernel against the engine, and serve under 200 participants; all: "
        "each in turn",
    )
    p.add_argument("--quick", action="store_true", help="fewer scenes and repeats (about a minute)")
    p.add_argument("--repeat", type=_bounded(1, 10_000), default=20, metavar="N",
                   help="GLSL and mesh draws")  # fmt: skip
    p.add_argument("--numpy-repeat", type=_bounded(1, 1_000), default=5, metavar="N",
                   help="NumPy renders")  # fmt: skip
    p.add_argument("--context", choices=["egl", "osmesa"], default=None)
    p.add_argument(
        "--update-readme",
        metavar="README.md",
        default=None,
        help="replace the README's generated 'Accuracy and speed' tables with this run's",
    )
    p.set_defaults(func=cmd_bench)


def _add_calibrate(sub: Any) -> None:
    """The `calibrate` command's arguments."""
    p = sub.add_parser("calibrate", help="measure the display with a meter; write its tables")
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="the calibration's folder (readings, tables, record); again to resume",
    )
    p.add_argument(
        "--meter",
        choices=["ls100", "ls110", "cs100a", "colorcal", "manual"],
        help="Konica Minolta LS-100/LS-110/CS-100A, CRS ColorCAL MKII, or typed",
    )
    p.add_argument("--port", metavar="PORT", help="the meter's serial port (/dev/ttyUSB0)")
    p.add_argument(
        "--simulate",
        action="store_true",
        help="an emulated display and LS-100 instead of the lab's",
    )
    p.add_argument(
        "--simulate-gamma",
        type=_finite,
        default=2.2,
        metavar="G",
        help="--simulate: the display's gamma (default 2.2)",
    )
    p.add_argument(
        "--simulate-drift",
        type=_finite,
        default=0.0,
        metavar="D",
        help="--simulate: warm-up, luminance short by D at switch-on (default 0)",
    )
    p.add_argument(
        "--output", metavar="MODE", default="rgb8",
        help="measure through this output encoding (as display.output): rgb8 (default), rgb10, "
        "pseudo_gray, mono++, m16, color++, c48, bits++ or videoswitcher; beyond 8 bits the "
        "gray ramp alone, validated at the output's depth",
    )  # fmt: skip
    p.add_argument("--blue-to-red", type=_bounded(1, 255), default=128, metavar="R",
                   help="--output videoswitcher: the box's ratio (default 128)")  # fmt: skip
    p.add_argument(
        "--levels",
        type=_bounded(17, 256),
        default=17,
        metavar="N",
        help="codes per channel, 0 and 255 among them (default 17)",
    )
    p.add_argument(
        "--validation",
        type=_bounded(33, 256),
        default=33,
        metavar="N",
        help="held-out gray levels measured through the table (default 33)",
    )
    p.add_argument(
        "--white-every",
        type=_bounded(1, 1000),
        default=10,
        metavar="K",
        help="white measured again every K readings, for the drift (default 10)",
    )
    p.add_argument(
        "--seed",
        type=_bounded(0, 2**31 - 1),
        default=0,
        metavar="S",
        help="the order of the measurements (default 0)",
    )
    p.add_argument(
        "--settle-s",
        type=_finite,
        default=0.5,
        metavar="T",
        help="wait after a patch appears before it is measured (default 0.5 s)",
    )
    p.add_argument(
        "--warmup-max-s",
        type=_finite,
        default=3600.0,
        metavar="T",
        help="the warm-up gate's limit (default 3600 s)",
    )
    p.add_argument("--screen", type=_bounded(0, 63), default=0, metavar="K")
    p.add_argument("--windowed", action="store_true", help="a window (a test run)")
    p.add_argument(
        "--background-code",
        type=_bounded(0, 255),
        default=0,
        metavar="C",
        help="the code around the patch (default 0)",
    )
    p.set_defaults(func=cmd_calibrate)


def _add_check_timing(sub: Any) -> None:
    """The `check-timing` command's arguments."""
    p = sub.add_parser("check-timing", help="when the stimulus really appears: a light sensor")
    p.add_argument("experiment", metavar="EXP.yaml", help="its display is checked")
    p.add_argument("--port", metavar="PORT", help="the light sensor's serial port")
    p.add_argument(
        "--simulate",
        action="store_true",
        help="a headless window and an emulated sensor (6 ms latency)",
    )
    p.add_argument(
        "--simulate-drop-rate",
        type=_finite,
        default=0.0,
        metavar="R",
        help="--simulate: the share of frames shown a refresh late (default 0)",
    )
    p.add_argument("--flashes", type=_bounded(2, 100_000), default=100, metavar="N")
    p.add_argument("--windowed", action="store_true", help="a window (a test run)")
    p.add_argument("--screen", type=_bounded(0, 63), default=0, metavar="K")
    p.set_defaults(func=cmd_check_timing)


def _add_check_output(sub: Any) -> None:
    """The `check-output` command's arguments."""
    p = sub.add_parser("check-output", help="every level of the output encoding, on this GL")
    p.add_argument("experiment", metavar="EXP.yaml", help="its display.output is checked")
    p.add_argument(
        "--output", metavar="MODE", default=None,
        help="check this output instead of the experiment's: rgb10, pseudo_gray, mono++, m16, "
        "color++, c48, bits++ or videoswitcher",
    )  # fmt: skip
    p.add_argument("--blue-to-red", type=_bounded(1, 255), default=128, metavar="R",
                   help="--output videoswitcher: the box's ratio (default 128)")  # fmt: skip
    p.add_argument(
        "--context",
        choices=["window", "egl", "osmesa"],
        default="window",
        help="window: the lab display's GL (default); egl, osmesa: headless",
    )
    p.add_argument("--screen", type=_bounded(0, 63), default=0, metavar="K")
    p.set_defaults(func=_check_output)


def _check_output(args: argparse.Namespace, out: Any, err: Any) -> int:
    from quadprobe.cli.checks import cmd_check_output

    return cmd_check_output(args, out, err)


def _add_online(sub: Any) -> None:
    """The `export-web`, `import-jatos` and `serve` commands' arguments."""
    p = sub.add_parser("export-web", help="the experiment as a study for the browser")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--out", required=True, metavar="DIR", help="the bundle's folder")
    p.add_argument("--jatos", action="store_true", help="write a JATOS study archive (.jzip) "
                   "into DIR instead, carrying each participant's schedule")  # fmt: skip
    p.add_argument("--participants", metavar="ID[,ID...]",
                   help="--jatos: the participants the study runs (each study link names one "
                   "with ?participant=ID)")  # fmt: skip
    p.add_argument("--session", type=_bounded(1, 10_000), default=1, metavar="N",
                   help="--jatos: the session the study runs (default 1)")  # fmt: skip
    p.set_defaults(func=_online("cmd_export_web"))
    p = sub.add_parser("import-jatos", help="JATOS's result data as the lab's session files")
    p.add_argument("results", metavar="RESULTS", help="JATOS's results archive (.zip, .jrzip), "
                   "its unpacked folder, or the plain-text export")  # fmt: skip
    p.add_argument("--experiment", required=True, metavar="EXP.yaml",
                   help="the experiment the study was exported from")  # fmt: skip
    p.add_argument("--out-dir", required=True, metavar="DIR", help="where the sessions go")
    p.set_defaults(func=_online("cmd_import_jatos"))
    p = sub.add_parser("serve", help="serve an exported study; record each participant's session")
    p.add_argument("experiment", metavar="EXP.yaml", help="the experiment it was exported from")
    p.add_argument("--bundle", required=True, metavar="DIR", help="export-web's folder")
    p.add_argument("--participants", required=True, metavar="ID[,ID...]",
                   help="one link each (kept in OUT_DIR/links.json)")  # fmt: skip
    p.add_argument("--session", type=_bounded(1, 10_000), default=1, metavar="N")
    p.add_argument("--out-dir", required=True, metavar="DIR", help="where the sessions go")
    p.add_argument("--host", default="127.0.0.1", help="the address to listen on (default: this "
                   "machine only)")  # fmt: skip
    p.add_argument("--port", type=_bounded(1, 65535), default=8000)
    p.set_defaults(func=_online("cmd_serve"))


def _online(name: str) -> Callable[..., int]:
    def run(args: argparse.Namespace, out: Any, err: Any) -> int:
        from quadprobe.cli import online

        return int(getattr(online, name)(args, out, err))

    return run


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``quadprobe`` command."""
    parser = argparse.ArgumentParser(
        prog="quadprobe", description="Experiments on the perception of curved surfaces."
    )
    parser.add_argument("--version", action="version", version=f"quadprobe {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _add_validate(sub)
    _add_render(sub)
    _add_probes(sub)
    _add_calibrate(sub)
    _add_check_timing(sub)
    _add_check_output(sub)
    _add_online(sub)
    _add_run(sub)
    _add_simulate(sub)
    _add_preview(sub)
    _add_analyze(sub)
    _add_export_bids(sub)
    _add_demo(sub)
    _add_examples(sub)
    _add_bench(sub)
    return parser
