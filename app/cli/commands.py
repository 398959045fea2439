"""The handlers of the ``quadprobe`` commands, one `cmd_<name>` each (wiring only: docs/design.md
section 5). Each imports what it uses when it runs.
"""

from __future__ import annotations

import argparse
import io
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

# Each command imports what it uses when it runs, so `quadprobe --help` and a bad argument
# cost no more than the interpreter's start (tests/test_startup.py lists what --help loads).
if TYPE_CHECKING:
    from quadprobe.config import Experiment
    from quadprobe.session.machine import SessionWindow
    from quadprobe.session.runner import SessionPlan
    from quadprobe.stimuli.prepare import Precision


def _kernel_precision(value: str) -> Precision:
    """Return a concrete kernel precision (``auto`` has been resolved before this)."""
    if value == "fp32":
        return "fp32"
    if value == "fp64":
        return "fp64"
    raise UsageError(f"--precision {value!r} is not a kernel precision")


class UsageError(Exception):
    """A problem with the command's arguments, its output paths or the machine (exit 2)."""


def _output_file(value: str, suffix: str, flag: str) -> Path:
    """Return an output file's path after checking its name (before any work is done)."""
    path = Path(value)
    if path.is_dir():
        raise UsageError(f"{flag} {value}: is a folder; give a file name ending in {suffix}")
    if path.suffix.lower() != suffix:
        raise UsageError(f"{flag} {value}: the file name must end in {suffix}")
    return path


def _open_for_writing(path: Path) -> Path:
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; give a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{path}: cannot create its folder: {exc.strerror}") from None
    return path


def _grid_note(exp: Experiment) -> str:
    """Return ' (N from grids a, b)' when some probes were expanded from grids."""
    grids = list(dict.fromkeys(p.grid for p in exp.probes if p.grid is not None))
    if not grids:
        return ""
    n = sum(p.grid is not None for p in exp.probes)
    return f" ({n} from grid(s) {', '.join(grids)})"


def cmd_validate(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.config import build_experiment
    from quadprobe.tasks import task_of

    exp, resolved = build_experiment(Path(args.experiment))
    print(
        f"{args.experiment}: valid: experiment {exp.name!r}, "
        f"{len(exp.scenes)} scene(s), {len(exp.probes)} probe(s){_grid_note(exp)}",
        file=out,
    )
    print(
        f"  display {exp.camera.width} x {exp.camera.height} px, z_p = {exp.camera.z_p:.2f} px, "
        f"calibration {exp.encoding.eotf}",
        file=out,
    )
    st = exp.display.stereo
    if st is not None:
        screen = exp.view_camera
        print(
            f"  stereo {st.mode}: interocular {st.interocular_cm:g} cm = {2 * st.half_px:.2f} px; "
            f"each eye's screen {screen.width} x {screen.height} px",
            file=out,
        )
    for warning in exp.warnings:
        print(f"  warning: {warning}", file=out)
    task = task_of(exp.design.task)
    for line in task.describe(exp):
        print(f"  {line}", file=out)
    comparisons = task.added_scenes(exp)
    for scene in exp.scenes.values():
        if scene.id in comparisons:
            continue
        kinds = []
        for s in scene.surfaces:
            q = s.quadric
            if "classified_as" in q.params:
                axes = q.params.get("semi_axes_px")
                extra = ""
                if isinstance(axes, list):
                    extra = f", semi-axes {', '.join(f'{v:.4g}' for v in axes)} px"
                what = "general"
                if "contour_match" in q.params:
                    what = f"contour match of {q.params['contour_match']}"
                kinds.append(f"{what} (classified as {q.kind}{extra})")
            else:
                kinds.append(q.kind)
        seen = ", orthographic" if scene.projection == "orthographic" else ""
        seen += task.describe_scene(exp, scene.id)
        print(f"  scene {scene.id}: {'; '.join(kinds)}{seen}", file=out)
    for r in resolved:
        p = r.point
        print(
            f"  probe {r.spec.id} ({r.spec.scene}): "
            f"image ({p.image_xy[0]:.2f}, {p.image_xy[1]:.2f}), "
            f"slant {p.slant_deg:.2f}, tilt {p.tilt_deg:.2f} (view); surface {p.surface}",
            file=out,
        )
    return 0


def cmd_render(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    import numpy as np

    from quadprobe.api import RenderError, render_scene
    from quadprobe.config import build_experiment
    from quadprobe.stimuli.gl.context import ContextError

    exp, _ = build_experiment(Path(args.experiment), resolve=False)
    if args.scene not in exp.scenes:
        raise UsageError(f"--scene {args.scene!r}: no such scene (scenes: {', '.join(exp.scenes)})")
    gbuffer_path = _output_file(args.gbuffer, ".npz", "--gbuffer") if args.gbuffer else None
    png_path = _output_file(args.png, ".png", "--png") if args.png else None
    precision = args.precision or ("fp64" if args.backend == "numpy" else "auto")
    if args.backend == "numpy" and precision == "auto":
        raise UsageError("--precision auto chooses between the GLSL kernels; use --backend glsl")
    if args.context and args.backend != "glsl":
        raise UsageError("--context applies to --backend glsl")
    st = exp.display.stereo
    if args.eye is not None and st is None:
        raise UsageError(f"--eye: {args.experiment} is monocular (its display has no stereo)")
    if args.time_s is not None and not 0.0 <= args.time_s <= 1e6:
        raise UsageError(f"--time-s {args.time_s:g}: give a time from 0 to 1000000 s")
    if st is not None and args.eye is None:
        if args.gbuffer:
            raise UsageError("--gbuffer: a stereo scene has one G-buffer per eye: give --eye")
        if not args.png:
            raise UsageError(
                "a stereo scene: give --eye left|right, or --png for the display frame"
            )
    try:
        done = render_scene(exp, args.scene, backend=args.backend,
                            precision=_kernel_precision(precision) if precision != "auto"
                            else "auto", eye=args.eye, time_s=args.time_s,
                            codes=bool(args.png), gbuffer=bool(args.gbuffer),
                            repeat=args.repeat, context=args.context)  # fmt: skip
    except RenderError as exc:  # "the eye": --eye left or --eye right
        flag = {"time_s": "--time-s", "scene": "--scene"}.get(exc.about, "--png")
        text = str(exc).replace("name the eye", "give --eye left or --eye right")
        raise UsageError(f"{flag}: {text}") from None
    except ContextError as exc:
        raise UsageError(str(exc)) from None
    gbuf = done.gbuffer
    if args.gbuffer:
        assert gbuf is not None and gbuffer_path is not None
        path = _open_for_writing(gbuffer_path)
        try:
            np.savez_compressed(path, **gbuf.arrays())  # type: ignore[arg-type]
        except OSError as exc:
            raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    if args.png:
        from PIL import Image

        codes = done.codes
        assert codes is not None and png_path is not None
        path = _open_for_writing(png_path)
        try:
            Image.fromarray(codes, mode="RGB" if codes.ndim == 3 else "L").save(path)
        except OSError as exc:
            raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    hit = int(gbuf.hit.sum()) if gbuf is not None else None
    times = done.times_ms
    if args.repeat > 1:
        from statistics import median

        row = {"scene": args.scene, "backend": args.backend, "precision": done.precision,
               "repeat": args.repeat, "median_ms": round(median(times), 3),
               "min_ms": round(min(times), 3), "pixels_hit": hit}  # fmt: skip
        print(json.dumps(row), file=out)
    else:
        hits = f"; {hit} pixels hit" if hit is not None else ""
        each = " + ".join(f"{t:.1f}" for t in times)
        print(f"rendered scene {args.scene} ({args.backend}, {done.precision}{done.what}) "
              f"in {each} ms{hits}{done.note}", file=out)  # fmt: skip
    return 0


def cmd_preview(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.config import build_experiment
    from quadprobe.preview import run_preview
    from quadprobe.stimuli.gl.context import ContextError

    exp, resolved = build_experiment(Path(args.experiment))
    out_dir = Path(args.out)
    try:
        reports, renderer = run_preview(exp, resolved, out_dir, backend=args.context, progress=err)
    except ContextError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    worst = max(r.normal_err_max_deg for r in reports)
    each = "" if exp.display.stereo is None else " (each eye, and the display frame)"
    print(
        f"wrote {len(exp.scenes)} scene preview(s){each}, contact_sheet.png, probes.csv, "
        f"report.md and report.csv to {out_dir}; worst GLSL normal error {worst:.2g} deg; "
        f"{renderer}",
        file=out,
    )
    return 0


def _session(
    args: argparse.Namespace,
    out: TextIO,
    err: TextIO,
    make_window: Callable[[SessionPlan], SessionWindow],
    describe: Callable[[SessionPlan], dict[str, object]],
) -> int:
    """Plan, lock, start and run a session; print how it ended and what is safe."""
    from quadprobe.session.lock import SessionLock
    from quadprobe.session.recording import RecordingError
    from quadprobe.session.runner import (
        SessionSetupError,
        decide_start,
        plan_session,
        run_session,
        session_path,
    )

    where = {"participant": args.participant, "session": args.session, "out_dir": args.out_dir}
    try:
        # lock first (from the file's name alone), so a second process stops before any work
        with SessionLock(session_path(Path(args.experiment), **where)) as lock:
            plan = plan_session(Path(args.experiment), **where)
            if plan.csv_path != lock.csv_path:
                raise SessionSetupError(f"{args.experiment} changed while it was being read")
            state = decide_start(plan, resume=args.resume)
            outcome = run_session(
                plan,
                state,
                make_window,
                describe,
                notify=lambda line: print(line, file=err),
                started=getattr(args, "started", None),
            )
    except (SessionSetupError, RecordingError) as exc:
        raise UsageError(str(exc)) from None
    print(outcome.summary(), file=out if outcome.exit_code == 0 else err)
    return outcome.exit_code


def _headless_qa(exp: Experiment) -> dict[str, object] | str:
    """Return the stimulus QA of the experiment through a headless context, or why not."""
    from quadprobe.preview import stimulus_qa
    from quadprobe.stimuli.gl.context import ContextError, headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer

    try:
        context = headless_context()
    except ContextError as exc:
        return f"not measured: {exc}"
    try:
        return {"renderer": context.renderer, "scenes": stimulus_qa(exp, GLRenderer(context.ctx))}
    finally:
        context.release()


def cmd_simulate(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.session.gauge import Marks
    from quadprobe.session.windows import HeadlessWindow

    def make_window(plan: SessionPlan) -> HeadlessWindow:
        seed = args.seed if args.seed is not None else plan.seed
        options = {name: getattr(args, name) for name in plan.task.observer_options
                   if getattr(args, name) is not None}  # fmt: skip
        try:
            source = plan.task.simulated_source(plan.exp, plan.probes, options, seed)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        composer = None
        if not args.no_draw:
            from quadprobe.session.compositor import FrameComposer
            from quadprobe.stimuli.gl.context import ContextError, headless_context

            try:
                context = headless_context()
            except ContextError as exc:
                raise UsageError(f"{exc}; use --no-draw to simulate without drawing") from None
            exp = plan.exp
            composer = FrameComposer(
                context.ctx, scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                background_luminance=exp.display.background_luminance,
                probe_luminance=exp.trial.probe.luminance, dither=exp.display.dither,
                stereo=exp.display.stereo, marks=Marks.of(exp.trial), output=exp.display.output,
            )  # fmt: skip
        return HeadlessWindow(plan.exp.display.refresh_hz, source=source, composer=composer,
                              stereo=plan.exp.display.stereo)  # fmt: skip

    def describe(plan: SessionPlan) -> dict[str, object]:
        observer: dict[str, object] = {"kind": "simulated", "seed": args.seed}
        observer.update({name: getattr(args, name) for name in plan.task.observer_options
                         if getattr(args, name) is not None})  # fmt: skip
        window = "headless, virtual clock, " + (
            "not drawing" if args.no_draw else "drawn off screen"
        )
        return {"window": window, "observer": observer, "stimulus_qa": _headless_qa(plan.exp),
                "marks": Marks.of(plan.exp.trial).record()}  # fmt: skip

    return _session(args, out, err, make_window, describe)


def cmd_run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.session.gauge import Marks
    from quadprobe.session.windows import PygletWindow

    def make_window(plan: SessionPlan) -> PygletWindow:
        exp = plan.exp
        if args.pace_hz is not None and not 1.0 <= args.pace_hz <= 1000.0:
            raise UsageError(f"--pace-hz {args.pace_hz:g}: give a rate from 1 to 1000")
        try:
            window = PygletWindow(
                scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                background_luminance=exp.display.background_luminance,
                probe_luminance=exp.trial.probe.luminance, dither=exp.display.dither,
                stereo=exp.display.stereo, windowed=args.windowed, screen=args.screen,
                second_screen=args.second_screen, pace_hz=args.pace_hz, marks=Marks.of(exp.trial),
                output=exp.display.output,
            )  # fmt: skip
        except Exception as exc:  # no display, no GL 4.5 context, wrong screen size
            why = str(exc)
            if type(exc).__name__ == "NoSuchDisplayException":  # pyglet's, naming no display
                shown = os.environ.get("DISPLAY")
                why = (f"no X display can be reached (DISPLAY is {shown!r}); run on the lab "
                       "display's desktop, or set DISPLAY to its display (often :0)"
                       if shown else "DISPLAY is not set, so there is no X display to open; "
                       "run on the lab display's desktop, or set DISPLAY (often :0)")  # fmt: skip
            raise UsageError(
                f"cannot open the session window: {why}; nothing was written"
            ) from None
        for warning in window.warnings:
            print(f"warning: {warning}", file=err)
        measured, configured = window.refresh_hz, exp.display.refresh_hz
        if abs(measured / configured - 1) > 0.05:
            print(
                f"warning: the display refreshes at {measured:.1f} Hz, not the configured "
                f"{configured:g} Hz (recorded in the sidecar)",
                file=err,
            )
        return window

    def describe(plan: SessionPlan) -> dict[str, object]:
        # the QA runs on its own headless context (the same driver), before the window opens
        return {
            "window": ("windowed" if args.windowed else f"full screen {args.screen}")
            + (f", swaps paced at {args.pace_hz:g} Hz (no vsync)" if args.pace_hz else ""),
            "observer": {"kind": "human"},
            "stimulus_qa": _headless_qa(plan.exp),
            "marks": Marks.of(plan.exp.trial).record(),
        }

    return _session(args, out, err, make_window, describe)


def cmd_analyze(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.analysis import AnalysisError, analyze

    out_dir = Path(args.out)
    experiment = Path(args.experiment) if args.experiment else None
    try:
        result = analyze([Path(p) for p in args.csv], out_dir, experiment)
    except AnalysisError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    for note in result.notes:
        print(f"note: {note}", file=err)
    for line in result.lines:
        print(line, file=out)
    print(f"wrote {len(result.files)} files in {out_dir}/: {result.outputs}", file=out)
    return 0


def cmd_export_bids(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.bids import BidsError, export_bids
    from quadprobe.bids_dataset import DatasetError, DatasetMeta, check_meta, read_meta_file

    try:
        meta = read_meta_file(Path(args.dataset_meta)) if args.dataset_meta else DatasetMeta()
        given = {"Name": args.dataset_name, "Authors": args.author, "License": args.license,
                 "InstitutionName": args.institution,
                 "InstitutionAddress": args.institution_address,
                 "InstitutionalDepartmentName": args.department}  # fmt: skip
        given = {k: v for k, v in given.items() if v is not None}
        meta = meta.updated(check_meta(given, "options"))
        done = export_bids([Path(p) for p in args.csv], Path(args.out), meta)
    except (BidsError, DatasetError) as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"{args.out}: cannot write: {exc.strerror or exc}") from None
    for note in done.notes:
        print(f"note: {note}", file=err)
    print(f"wrote a BIDS dataset of {len(args.csv)} session(s) in {done.root}/ "
          f"({len(done.files)} files)", file=out)  # fmt: skip
    return 0


def cmd_demo(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """validate, preview, simulate and analyze the bundled grid experiment."""
    from quadprobe.config import parse_experiment
    from quadprobe.examples import example_path
    from quadprobe.session.recording import session_csv_path
    from quadprobe.tasks import task_of

    try:
        task = task_of(args.task)
    except ValueError as exc:
        raise UsageError(f"--task: {exc}") from None
    exp_path = Path(args.experiment) if args.experiment else example_path(task.demo_example)
    if not exp_path.is_file():
        raise UsageError(f"--experiment {exp_path}: no such file")
    base = Path(args.out)
    model = parse_experiment(exp_path)[0]  # the steps below validate and resolve it
    if model.design.task != args.task:
        raise UsageError(f"--experiment {exp_path} is a {model.design.task} experiment, not "
                         f"--task {args.task}")  # fmt: skip
    participant = "SIM01"
    data = base / "data"
    csv_path = session_csv_path(data, model.name, participant, 1)
    observer = [cell for name in task.demo_options
                for cell in (f"--{name.replace('_', '-')}", str(getattr(args, name)))]  # fmt: skip
    steps = [
        ["validate", str(exp_path)],
        ["preview", str(exp_path), "--out", str(base / "preview")],
        ["simulate", str(exp_path), "--participant", participant, "--out-dir", str(data),
         *observer],
    ]  # fmt: skip
    analysed = [csv_path]
    if task.demo_compared_with is not None and not args.experiment:
        # a gauge session of the same scenes, which the task's analysis compares with
        other = example_path(task.demo_compared_with)
        analysed.append(session_csv_path(data, parse_experiment(other)[0].name, participant, 1))
        gauge = task_of("gauge")
        steps.append(["simulate", str(other), "--participant", participant, "--out-dir",
                      str(data), *(cell for name in gauge.demo_options
                                   for cell in (f"--{name.replace('_', '-')}",
                                                str(getattr(args, name)))),
                      "--no-draw"])  # fmt: skip
    steps.append(["analyze", *map(str, analysed), "--out", str(base / "analysis")])
    # a fresh simulated session each time: the demo owns its output folder
    for path in [p for c in analysed for p in (c, c.with_suffix(".json"))]:
        try:
            path.unlink(missing_ok=True)
        except OSError as exc:
            raise UsageError(f"--out {base}: cannot use it: {exc.strerror or exc}") from None
    quiet = io.StringIO()
    for step in steps:
        print(f"quadprobe {' '.join(step)}", file=err)
        code = int(args.run(step, out=quiet if step[0] == "validate" else out, err=err))
        if code != 0:
            return code
    print(f"\ndemo: report {base / 'analysis' / 'report.md'}", file=out)
    print(f"      plots   {base / 'analysis'}/*.png ({task.demo_plots})", file=out)
    print(f"      preview {base / 'preview' / 'report.md'}", file=out)
    print(f"      data    {csv_path} (+ .json sidecar)", file=out)
    return 0


def cmd_examples(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """List the bundled example experiments, or copy them into a folder to edit."""
    from quadprobe.examples import ExamplesError, copy_examples, example_files

    if args.copy is None:
        for path in example_files():
            print(path, file=out)
        print("copy them to edit with: quadprobe examples --copy DIR", file=err)
        return 0
    try:
        copied = copy_examples(Path(args.copy))
    except ExamplesError as exc:
        raise UsageError(str(exc)) from None
    print(f"copied {', '.join(p.name for p in copied)} into {args.copy}", file=out)
    return 0


#: The studies of `quadprobe bench`, in the order `--study all` runs them.
STUDIES = ("accuracy", "reference", "session", "validation", "startup", "stereo", "motion",
           "kernel", "shadows", "slant", "output", "web")  # fmt: skip


def cmd_bench(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.stimuli.gl.context import ContextError

    readme = Path(args.update_readme) if args.update_readme else None
    if readme is not None and not readme.is_file():
        raise UsageError(f"--update-readme {readme}: no such file")
    if readme is not None and args.study != "accuracy":
        raise UsageError("--update-readme applies to --study accuracy")
    studies = list(STUDIES) if args.study == "all" else [args.study]
    out_dir = Path(args.out)
    try:
        for study in studies:
            print(f"quadprobe bench: {study}", file=err)
            print(_run_study(study, args, out_dir, readme, err), file=out)
    except ContextError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:  # README without the bench markers
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    return 0


def _run_study(
    study: str, args: argparse.Namespace, out_dir: Path, readme: Path | None, err: TextIO
) -> str:
    """Run one benchmark study into out_dir; return what it prints."""
    if study == "accuracy":
        from quadprobe.benchmarks.accuracy import Options, run_bench

        opts = Options(
            out=out_dir, quick=args.quick, repeat=args.repeat,
            numpy_repeat=args.numpy_repeat, context=args.context, update_readme=readme,
        )  # fmt: skip
        result = run_bench(opts, err)
        return f"{result.summary}\n\nwrote {', '.join(result.files)} in {out_dir}/"
    if study == "reference":
        from quadprobe.benchmarks import reference

        return reference.run(out_dir, repeat=3 if args.quick else 10)
    if study == "session":
        from quadprobe.benchmarks import session

        return session.run(out_dir, n_trials=400 if args.quick else 2000)
    if study == "startup":
        from quadprobe.benchmarks import startup

        return startup.run(out_dir, repeat=3 if args.quick else 5)
    if study == "web":
        from quadprobe.benchmarks import web

        return web.run(out_dir, quick=args.quick)
    if study == "output":
        from quadprobe.benchmarks import output

        return output.run(out_dir, quick=args.quick)
    if study == "stereo":
        from quadprobe.benchmarks import stereo

        return stereo.run(out_dir, frames=40 if args.quick else 200)
    if study == "motion":
        from quadprobe.benchmarks import motion

        return motion.run(out_dir, frames=100 if args.quick else 1000)
    if study == "kernel":
        from quadprobe.benchmarks import kernel

        return kernel.run(out_dir, quick=args.quick)
    if study == "shadows":
        from quadprobe.benchmarks import shadows

        return shadows.run(out_dir, repeat=8 if args.quick else 40)
    if study == "slant":
        from quadprobe.benchmarks import slant

        return slant.run(out_dir, quick=args.quick)
    from quadprobe.benchmarks import validation

    return validation.run(out_dir, quick=args.quick)


def cmd_probes(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from quadprobe.config import build_experiment
    from quadprobe.probe_table import write_probes_csv

    exp, resolved = build_experiment(Path(args.experiment))
    path = _open_for_writing(Path(args.out))
    try:
        with path.open("w", encoding="utf-8", newline="") as f:
            write_probes_csv(resolved, f, exp)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    print(f"wrote {len(resolved)} probe(s) to {path}", file=out)
    return 0


def cmd_calibrate(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Measure the display with a meter (or the emulator) and write its tables."""
    from quadprobe.calibration.log import LogError
    from quadprobe.calibration.run import EmulatedPatches, PatchDisplay, Settings, calibrate
    from quadprobe.meters import Meter, MeterError, open_meter
    from quadprobe.stimuli.output import TYPICAL_DAC_BITS, OutputFormat

    try:
        output = OutputFormat(args.output, blue_to_red=args.blue_to_red)
    except ValueError as exc:
        raise UsageError(f"--output: {exc}") from None
    settings = Settings(levels=args.levels, validation=args.validation,
                        white_every=args.white_every, seed=args.seed, settle_s=args.settle_s,
                        warmup_max_s=args.warmup_max_s, output=output)  # fmt: skip
    closers: list[Any] = []
    try:
        meter: Meter
        display: PatchDisplay
        if args.simulate:
            from quadprobe.meters.emulator import DisplayModel, EmulatedMeter
            from quadprobe.meters.minolta import Minolta

            model = DisplayModel(gamma=(args.simulate_gamma,) * 3, drift=args.simulate_drift,
                                 noise_rel=0.002, noise_abs_cd_m2=0.002, seed=args.seed,
                                 dac_bits=TYPICAL_DAC_BITS[output.mode])  # fmt: skip
            emulator = EmulatedMeter(model)
            closers.append(emulator)
            meter, display = Minolta(emulator.port), EmulatedPatches(model, output)
        else:
            if args.meter is None:
                raise UsageError("give --meter KIND (with --port), or --simulate")
            import sys

            meter = open_meter(args.meter, args.port, inp=sys.stdin, out=err)
            from quadprobe.calibration.window import PatchWindow

            display = PatchWindow(screen=args.screen, windowed=args.windowed,
                                  background=args.background_code, output=output)  # fmt: skip
            closers.append(display)
        closers.append(meter)
        outcome = calibrate(meter, display, Path(args.out), settings,
                            say=lambda line: print(line, file=err, flush=True))  # fmt: skip
    except ValueError as exc:  # a simulated display the model does not take
        raise UsageError(f"--simulate: {exc}") from None
    except (MeterError, LogError, RuntimeError, OSError) as exc:
        raise UsageError(f"{exc} (the readings so far are kept in {args.out}; run the same "
                         "command again to resume)") from None  # fmt: skip
    finally:
        for c in reversed(closers):
            c.close()
    for channel, fits in outcome.fits.items():
        print(f"{channel}: {fits[0].model} (cross-validated relative RMS "
              f"{fits[0].cv_rms_relative:.4f}) -> {Path(args.out) / (channel + '.csv')}",
              file=out)  # fmt: skip
    v = outcome.validation
    print(f"validation: {v['levels']:.0f} held-out levels, RMS {v['rms_percent_of_max']:.3f} % "
          f"of the maximum, max {v['max_percent_of_max']:.3f} %; record "
          f"{Path(args.out) / 'calibration.json'}", file=out)  # fmt: skip
    for note in outcome.notes:
        print(f"note: {note}", file=out)
    return 0


def cmd_check_timing(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Flash the light sensor's patch; report the onset bias, spread and late frames."""
    from quadprobe.config import build_experiment
    from quadprobe.meters import MeterError
    from quadprobe.session.lightcheck import run_check

    exp, _ = build_experiment(Path(args.experiment), resolve=False)
    try:
        report = run_check(exp, port=args.port, simulate=args.simulate,
                           drop_rate=args.simulate_drop_rate, flashes=args.flashes,
                           windowed=args.windowed, screen=args.screen)  # fmt: skip
    except (MeterError, RuntimeError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    for line in report.lines():
        print(line, file=out)
    return 0
