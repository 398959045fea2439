"""The ``quadprobe`` command line: wiring only (DESIGN section 5).

Exit codes: 0 success; 2 bad input (one line per problem, no traceback); 1 internal failure.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from app import __version__
from app.config import (
    ConfigError,
    Experiment,
    GammaCalibration,
    LutCalibration,
    ResolvedProbe,
    build_experiment,
)
from stimuli.colour import CalibrationError, DisplayEncoding, load_lut
from stimuli.reference import GBuffer, render_gbuffer

PROBE_COLUMNS = (
    "probe_id",
    "scene_id",
    "pixel_x",
    "pixel_y",
    "point_x",
    "point_y",
    "point_z",
    "normal_x",
    "normal_y",
    "normal_z",
    "slant_deg",
    "tilt_deg",
    "slant_axis_deg",
    "tilt_axis_deg",
    "surface",
)


class UsageError(Exception):
    """A problem with the command's arguments or its output paths (exit 2)."""


def _encoding(exp: Experiment) -> DisplayEncoding:
    cal = exp.model.display.calibration
    if isinstance(cal, LutCalibration):
        try:
            return load_lut(exp.source.parent / cal.lut_csv)
        except CalibrationError as exc:
            raise ConfigError([f"{exp.source}: display.calibration.lut_csv: {exc}"]) from None
    if isinstance(cal, GammaCalibration):
        return DisplayEncoding("gamma", gamma=cal.gamma)
    return DisplayEncoding(cal.eotf)


def _open_for_writing(path: Path) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{path}: cannot create its folder: {exc.strerror}") from None
    return path


def cmd_validate(args: argparse.Namespace, out: TextIO) -> int:
    exp, resolved = build_experiment(Path(args.experiment))
    m = exp.model
    print(
        f"{args.experiment}: valid: experiment {m.name!r}, "
        f"{len(m.scenes)} scene(s), {len(m.probes)} probe(s)",
        file=out,
    )
    print(
        f"  display {exp.camera.width} x {exp.camera.height} px, z_p = {exp.camera.z_p:.2f} px",
        file=out,
    )
    for scene in exp.scenes.values():
        kinds = []
        for s in scene.surfaces:
            q = s.quadric
            if "classified_as" in q.params:
                axes = q.params.get("semi_axes_px")
                extra = (
                    f", semi-axes {', '.join(f'{v:.4g}' for v in axes)} px"
                    if isinstance(axes, list)
                    else ""
                )
                kinds.append(f"general (classified as {q.kind}{extra})")
            else:
                kinds.append(q.kind)
        print(f"  scene {scene.id}: {'; '.join(kinds)}", file=out)
    for r in resolved:
        p = r.point
        print(
            f"  probe {r.spec.id} ({r.spec.scene}): "
            f"image ({p.image_xy[0]:.2f}, {p.image_xy[1]:.2f}), "
            f"slant {p.slant_deg:.2f}, tilt {p.tilt_deg:.2f} (view); surface {p.surface}",
            file=out,
        )
    return 0


def cmd_render(args: argparse.Namespace, out: TextIO) -> int:
    exp, _ = build_experiment(Path(args.experiment), resolve=False)
    if args.scene not in exp.scenes:
        raise UsageError(f"--scene {args.scene!r}: no such scene (scenes: {', '.join(exp.scenes)})")
    if args.repeat < 1:
        raise UsageError("--repeat must be at least 1")
    scene = exp.scenes[args.scene]
    times = []
    gbuf: GBuffer | None = None
    for _ in range(args.repeat):
        gbuf = render_gbuffer(scene, exp.camera, precision=args.precision)
        times.append(gbuf.render_ms)
    assert gbuf is not None
    if args.gbuffer:
        path = _open_for_writing(Path(args.gbuffer))
        try:
            np.savez_compressed(path, **gbuf.arrays())  # type: ignore[arg-type]
        except OSError as exc:
            raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    if args.png:
        from PIL import Image

        path = _open_for_writing(Path(args.png))
        codes = _encoding(exp).to_8bit(gbuf.full("luminance").astype(np.float64))
        try:
            Image.fromarray(codes, mode="L").save(path)
        except OSError as exc:
            raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    if args.repeat > 1:
        print(
            json.dumps(
                {
                    "scene": args.scene,
                    "backend": args.backend,
                    "precision": args.precision,
                    "repeat": args.repeat,
                    "median_ms": round(statistics.median(times), 3),
                    "min_ms": round(min(times), 3),
                    "pixels_hit": int(gbuf.hit.sum()),
                }
            ),
            file=out,
        )
    else:
        print(
            f"rendered scene {args.scene} ({args.backend}, {args.precision}) "
            f"in {times[0]:.1f} ms; {int(gbuf.hit.sum())} pixels hit",
            file=out,
        )
    return 0


def write_probes_csv(resolved: Sequence[ResolvedProbe], stream: TextIO) -> None:
    """Write the probes table (DESIGN section 5) to a text stream."""
    w = csv.writer(stream, lineterminator="\n")
    w.writerow(PROBE_COLUMNS)
    for r in resolved:
        p = r.point
        w.writerow(
            [
                r.spec.id,
                r.spec.scene,
                repr(p.image_xy[0]),
                repr(p.image_xy[1]),
                *(repr(float(v)) for v in p.point),
                *(repr(float(v)) for v in p.normal),
                repr(p.slant_deg),
                repr(p.tilt_deg),
                repr(p.slant_axis_deg),
                repr(p.tilt_axis_deg),
                p.surface,
            ]
        )


def cmd_probes(args: argparse.Namespace, out: TextIO) -> int:
    _, resolved = build_experiment(Path(args.experiment))
    path = _open_for_writing(Path(args.out))
    try:
        with path.open("w", encoding="utf-8", newline="") as f:
            write_probes_csv(resolved, f)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    print(f"wrote {len(resolved)} probe(s) to {path}", file=out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``quadprobe`` command."""
    parser = argparse.ArgumentParser(
        prog="quadprobe", description=__doc__.splitlines()[0] if __doc__ else None
    )
    parser.add_argument("--version", action="version", version=f"quadprobe {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check an experiment file and resolve its probes")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("render", help="render one scene's G-buffer and image")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--scene", required=True, metavar="ID")
    p.add_argument(
        "--backend",
        choices=["numpy"],
        default="numpy",
        help="renderer (default: numpy, the float64 reference)",
    )
    p.add_argument("--precision", choices=["fp64", "fp32"], default="fp64")
    p.add_argument("--gbuffer", metavar="F.npz", help="write the G-buffer arrays")
    p.add_argument(
        "--png", metavar="F.png", help="write the image, encoded for the display's calibration"
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="render N times and print the median time as JSON",
    )
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("probes", help="write the probe table (points, normals, slant and tilt)")
    p.add_argument("experiment", metavar="EXP.yaml")
    p.add_argument("--out", default="probes.csv", metavar="F.csv")
    p.set_defaults(func=cmd_probes)
    return parser


def main(
    argv: Sequence[str] | None = None, out: TextIO | None = None, err: TextIO | None = None
) -> int:
    """Run the command line; returns the exit status."""
    stdout = out if out is not None else sys.stdout
    stderr = err if err is not None else sys.stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed its message
        return int(exc.code) if isinstance(exc.code, int) else 2
    try:
        return int(args.func(args, stdout))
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
