"""From an experiment file to its domain objects: validation, the checks beyond the schema,
grids expanded, probes resolved. Every problem names the file, the line and the key path.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from quadprobe.config.domain import (
    AnaglyphSpec,
    DesignSpec,
    DisplaySettings,
    Experiment,
    GaugeSpec,
    ProbeMarkSpec,
    ProbeSpec,
    ResolvedProbe,
    StereoSpec,
    TrialSpec,
)
from quadprobe.config.identity import calibration_sections, trial_fingerprint
from quadprobe.config.limits import MAX_DISPLAY_PX, MAX_PROBES, MAX_SESSION_S, MAX_TRIALS
from quadprobe.config.locations import Lines, Loc, describe_error, format_path, read_yaml
from quadprobe.config.models import (
    AnaglyphModel,
    ContourMatchModel,
    ExperimentModel,
    GammaCalibration,
    GeneralModel,
    LutCalibration,
    MotionModel,
    SphereModel,
    TextureModel,
)
from quadprobe.config.probes import probe_specs, resolved_probes
from quadprobe.config.yaml_input import YamlInputError, read_text
from quadprobe.errors import ConfigError
from quadprobe.stimuli.cache import RENDERS
from quadprobe.stimuli.camera import Camera, CameraError
from quadprobe.stimuli.colour import CalibrationError, DisplayEncoding, load_lut
from quadprobe.stimuli.contours import Relief, contour_matched
from quadprobe.stimuli.geometry import GeometryError, Quadric, make_general, make_surface
from quadprobe.stimuli.motion import Motion, unit_axis
from quadprobe.stimuli.output import OutputFormat
from quadprobe.stimuli.scene import Light, Material, Scene, SceneSurface, Texture
from quadprobe.stimuli.stereo import (
    COMFORT_LIMIT_ARCMIN,
    HALF_WIDTH_MODES,
    half_interocular_px,
    horizontal_disparity_arcmin,
)
from quadprobe.tasks import TASKS, task_of


def read_experiment_text(path: Path) -> str:
    """Return an experiment file's text, or raise ConfigError (missing, a folder, too big)."""
    try:
        return read_text(path)
    except YamlInputError as exc:
        raise ConfigError(exc.problems) from None


def parse_experiment_text(text: str, fname: str) -> tuple[ExperimentModel, Lines]:
    """Return the validated model of an experiment's text, or raise ConfigError listing every
    problem, each with its file, line and key path."""
    data, lines = read_yaml(text, fname)
    try:
        return ExperimentModel.model_validate(data), lines
    except ValidationError as exc:
        found = []
        for err in exc.errors():
            clean, line = lines.resolve(tuple(err["loc"]))
            found.append((clean, line, len(clean) < len(err["loc"]), dict(err)))
        # of a union's members, the one that got further into the value is the one the file
        # meant (`axis: [1e308, 0, 0]` is a direction, not a misspelt 'x'): the others' errors
        # at the value itself are left out
        deeper = {c[:k] for c, _, _, _ in found for k in range(len(c))}
        problems = []
        for clean, line, in_union, details in found:
            if in_union and clean in deeper:
                continue
            where = f"{fname}:{line}" if line is not None else fname
            problems.append(f"{where}: {format_path(clean)}: {describe_error(details)}")
        raise ConfigError(problems) from None


def parse_experiment(path: Path) -> tuple[ExperimentModel, Lines]:
    """Return the validated model of an experiment file, or raise ConfigError."""
    return parse_experiment_text(read_experiment_text(path), str(path))


def _quadric(model: Any) -> Quadric:
    if isinstance(model, GeneralModel):
        clip: dict[str, tuple[float, float]] = {
            str(k): (float(v[0]), float(v[1])) for k, v in (model.clip or {}).items()
        }
        return make_general(model.coefficients.model_dump(), clip or None)
    semi = [model.radius_px] if isinstance(model, SphereModel) else list(model.semi_axes_px)
    clip = {str(k): (float(v[0]), float(v[1])) for k, v in (model.clip or {}).items()}
    return make_surface(
        model.type,
        semi_axes=semi,
        depth_scale=getattr(model, "depth_scale_px", None),
        rotate_deg=[(a, float(d)) for a, d in model.rotate_deg],
        translate=model.translate_px,
        clip=clip or None,
    )


def _resolve_contour_match(
    model: ExperimentModel, scenes: dict[str, Scene], si: int, qi: int, cm: ContourMatchModel,
    view: Camera | None, add: Any,
) -> None:  # fmt: skip
    """Replace the placeholder of a contour-matched surface by the relative it names."""
    where = ("scenes", si, "surfaces", qi, "of")
    sm = model.scenes[si]
    if isinstance(cm.of, int):
        target_scene, index = sm.id, cm.of
    else:
        name, _, number = cm.of.rpartition(".")
        target_scene, index = name, int(number)
    target_model = next((s for s in model.scenes if s.id == target_scene), None)
    if target_model is None or target_scene not in scenes or sm.id not in scenes:
        known = ", ".join(repr(s.id) for s in model.scenes)
        add(where, f"no scene {target_scene!r} (scenes: {known})")
        return
    if index >= len(target_model.surfaces):
        add(where, f"scene {target_scene!r} has {len(target_model.surfaces)} surface(s); "
                   f"index {index} is out of range")  # fmt: skip
        return
    if isinstance(target_model.surfaces[index], ContourMatchModel):
        add(where, f"{target_scene}.{index} is itself a contour match: name the surface it "
                   "matches")  # fmt: skip
        return
    if view is None or index >= len(scenes[target_scene].surfaces):
        return  # the display, or the surface itself, is already reported as wrong
    target = scenes[target_scene].surfaces[index].quadric
    camera = view.with_projection(sm.projection)
    try:
        q = contour_matched(target, camera, Relief(cm.depth_scale, cm.shear_deg))
    except GeometryError as exc:
        add(where, f"contour_match of {target_scene}.{index}: {exc}")
        return
    label = (f"{target_scene}.{index}, depth scale {cm.depth_scale:g}, shear "
             f"[{cm.shear_deg[0]:g}, {cm.shear_deg[1]:g}] deg")  # fmt: skip
    q = replace(q, params={**q.params, "contour_match": label})
    scene = scenes[sm.id]
    surfaces = list(scene.surfaces)
    surfaces[qi] = replace(surfaces[qi], quadric=q)
    scenes[sm.id] = replace(scene, surfaces=tuple(surfaces))


def _motion(
    m: MotionModel, centre: np.ndarray, where: tuple[str | int, ...], add: Any
) -> Motion | None:
    """Return a surface's (or scene's) motion, its axis a unit vector, about a point."""
    about = m.about_px if m.about_px is not None else tuple(float(v) for v in centre)
    try:
        return Motion(unit_axis(m.axis), (float(about[0]), float(about[1]), float(about[2])),
                      m.waveform, m.amplitude_deg, m.period_s, m.phase_deg,
                      m.frames_per_cycle)  # fmt: skip
    except GeometryError as exc:
        add(where, str(exc))
        return None


def _texture(m: TextureModel) -> Texture:
    radius = m.dot_radius_px if m.dot_radius_px is not None else m.size_px / 4
    return Texture(kind=m.kind, size_px=m.size_px, contrast=m.contrast, dot_radius_px=radius,
                   seed=m.seed, resample=m.resample, lifetime_s=m.lifetime_s)  # fmt: skip


def build_experiment(path: Path, *, resolve: bool = True) -> tuple[Experiment, list[ResolvedProbe]]:
    """Return the experiment of a file and its resolved probes, or raise ConfigError.

    Checks beyond the schema: unique scene and probe ids, probes naming existing scenes and
    surfaces, square pixels, surfaces that exist (real points, clip slabs keeping some of it),
    a calibration table that exists, probe, trial and session-length limits, and (with
    `resolve`) every probe having a visible point.
    """
    text = read_experiment_text(path)
    return build_experiment_text(text, source=path, base_dir=path.parent, resolve=resolve)


def build_experiment_text(
    text: str, *, source: Path, base_dir: Path, resolve: bool = True
) -> tuple[Experiment, list[ResolvedProbe]]:
    """Return the experiment of a YAML text, as `build_experiment` does for a file.

    `source` names the text in messages and in the experiment; relative paths in it (a
    calibration table) are taken from `base_dir`.
    """
    fname = str(source)
    model, lines = parse_experiment_text(text, fname)
    problems: list[str] = []

    def add(loc: Loc, msg: str) -> None:
        clean, line = lines.resolve(loc)
        where = f"{fname}:{line}" if line is not None else fname
        problems.append(f"{where}: {format_path(clean)}: {msg}")

    camera, encoding, stereo = _display(model, base_dir, add)
    # probes are given in the cyclopean view: on the display, or on an eye's half of it
    view = camera if stereo is None or camera is None else stereo.screen(camera)
    scenes = _scenes(model, stereo, view, add)
    specs = probe_specs(model, scenes, view, stereo, add)
    task = task_of(model.design.task)
    _check_task(model, scenes, specs, add)
    display_warnings = _check_display_timing_and_size(model, add)
    if not problems:
        _check_session_size(model, specs, add)
    if problems or camera is None or encoding is None:
        raise ConfigError(problems)
    records, record_warnings = _calibration_records(model, base_dir, add)
    if problems:
        raise ConfigError(problems)
    exp = _experiment(model, source, base_dir, camera, encoding, scenes, tuple(specs), stereo,
                      records)  # fmt: skip
    exp = replace(exp, warnings=exp.warnings + tuple(display_warnings) + tuple(record_warnings))
    resolved: list[ResolvedProbe] = []
    if resolve:
        resolved = resolved_probes(model, exp, task, stereo, add)
        if problems:
            raise ConfigError(problems)
    if stereo is not None:
        exp = replace(exp, warnings=exp.warnings + tuple(_comfort(exp, stereo)))
    if resolved:
        exp = replace(exp, warnings=exp.warnings + tuple(_turned_away(exp, resolved)))
    return exp, resolved


def _display(
    model: ExperimentModel, base_dir: Path, add: Any
) -> tuple[Camera | None, DisplayEncoding | None, StereoSpec | None]:
    """Return the display's camera, encoding and stereo spec (None where one is wrong: the
    problem is reported)."""
    d = model.display
    area = d.resolution_px[0] * d.resolution_px[1]
    if area > MAX_DISPLAY_PX:
        add(("display", "resolution_px"),
            f"{d.resolution_px[0]} x {d.resolution_px[1]} = {area} pixels; at most "
            f"{MAX_DISPLAY_PX} (a float64 G-buffer holds about 105 bytes a pixel)")  # fmt: skip
    camera: Camera | None = None
    try:
        camera = Camera.from_display(
            d.resolution_px, d.size_cm, d.viewing_distance_cm, d.eye_offset_px
        )
    except CameraError as exc:
        field = "viewing_distance_cm" if "viewing distance" in str(exc) else "size_cm"
        add(("display", field), str(exc))
    encoding = _encoding(d.calibration, ("display", "calibration"), base_dir,
                         d.max_luminance_cd_m2, add)  # fmt: skip
    stereo = _stereo(d, camera, encoding, base_dir, add)
    return camera, encoding, stereo


def _scenes(
    model: ExperimentModel, stereo: StereoSpec | None, view: Camera | None, add: Any
) -> dict[str, Scene]:
    """Return the scenes: surfaces, materials, textures, motions, lights; contour-matched
    surfaces resolved once every scene is built."""
    d = model.display
    scenes: dict[str, Scene] = {}
    matches: list[tuple[int, int, ContourMatchModel]] = []  # resolved once every scene is built
    for si, sm in enumerate(model.scenes):
        if sm.id in scenes:
            add(("scenes", si, "id"), f"duplicate scene id {sm.id!r}")
            continue
        surfaces = []
        for qi, surf in enumerate(sm.surfaces):
            if isinstance(surf, ContourMatchModel):
                matches.append((si, qi, surf))
                q = make_surface("sphere", semi_axes=[1.0], translate=[0.0, 0.0, 1.0])
                mat = Material(surf.material.albedo, surf.material.specular,
                               surf.material.shininess)  # fmt: skip
                surfaces.append(SceneSurface(q, mat, _texture(surf.texture)))  # replaced below
                continue
            try:
                q = _quadric(surf)
            except GeometryError as exc:
                add(("scenes", si, "surfaces", qi), str(exc))
                continue
            mat = Material(
                albedo=surf.material.albedo,
                specular=surf.material.specular,
                shininess=surf.material.shininess,
            )
            own = getattr(surf, "motion", None)
            motion = None
            if own is not None:
                motion = _motion(own, q.center, ("scenes", si, "surfaces", qi, "motion"), add)
            surfaces.append(SceneSurface(q, mat, _texture(surf.texture), motion))
        if sm.motion is not None and surfaces:
            centre = np.mean([s.quadric.center for s in surfaces], axis=0)
            shared = _motion(sm.motion, centre, ("scenes", si, "motion"), add)
            surfaces = [replace(s, motion=shared) for s in surfaces]
        lm = sm.light
        light = Light(lm.slant_deg, lm.tilt_deg, lm.ambient, lm.intensity, lm.cast_shadows,
                      lm.position_px, lm.falloff_reference_px)  # fmt: skip
        if sm.projection == "orthographic" and stereo is not None:
            add(("scenes", si, "projection"),
                "an orthographic scene has no eyes to separate: stereo needs perspective "
                "(give this scene projection: perspective, or a monocular display)")  # fmt: skip
        scenes[sm.id] = Scene(sm.id, tuple(surfaces), light, sm.antialias,
                              d.background_luminance, sm.projection)  # fmt: skip

    for si, qi, cm in matches:
        _resolve_contour_match(model, scenes, si, qi, cm, view, add)

    return scenes


#: What a display is plausibly viewed from, and its pixels' plausible size: a value outside
#: validates with a warning (most often a unit slip: metres or millimetres for centimetres).
PLAUSIBLE_VIEWING_CM = (20.0, 1000.0)
PLAUSIBLE_PIXEL_MM = (0.05, 5.0)  # a phone's pixel to an LED wall's


def _check_display_timing_and_size(model: Any, add: Any) -> list[str]:
    """Refuse a blink the display cannot show; return warnings for an implausible viewing
    distance or screen size, naming the key and its unit."""
    d, probe = model.display, model.trial.probe
    half_frames = d.refresh_hz / (2.0 * probe.blink_hz)  # frames of each half-cycle
    warnings = []
    if half_frames < 1.0:
        add(("trial", "probe", "blink_hz"),
            f"{probe.blink_hz:g} Hz: a blink needs at least one frame on and one off, so at most "
            f"half the display's refresh_hz ({d.refresh_hz / 2:g} Hz at {d.refresh_hz:g} Hz); "
            "the display would show another rate")  # fmt: skip
    elif abs(half_frames - round(half_frames)) > 1e-6:
        whole = d.refresh_hz / (2 * round(half_frames))
        warnings.append(
            f"trial.probe.blink_hz: {probe.blink_hz:g} Hz at refresh_hz {d.refresh_hz:g} is "
            f"{half_frames:.2f} frames on and as many off; frames are whole, so the halves "
            f"alternate between {math.floor(half_frames)} and {math.ceil(half_frames)} frames "
            f"(a whole number of frames: e.g. {whole:g} Hz)"
        )
    lo, hi = PLAUSIBLE_VIEWING_CM
    if not lo <= d.viewing_distance_cm <= hi:
        warnings.append(
            f"display.viewing_distance_cm: {d.viewing_distance_cm:g} cm is outside the "
            f"{lo:g} to {hi:g} cm a display is viewed from; was it given in another unit "
            "(metres, millimetres)?"
        )
    pitch_mm = 10.0 * d.size_cm[0] / d.resolution_px[0]
    lo, hi = PLAUSIBLE_PIXEL_MM
    if not lo <= pitch_mm <= hi:
        warnings.append(
            f"display.size_cm: {d.size_cm[0]:g} x {d.size_cm[1]:g} cm over "
            f"{d.resolution_px[0]} x {d.resolution_px[1]} px is {pitch_mm:.3g} mm a pixel, "
            f"outside the {lo:g} to {hi:g} mm of displays; was it given in another unit "
            "(metres, millimetres)?"
        )
    return warnings


#: Poses a cycle at which a moving probe's facing is checked (or every held pose).
FACING_SAMPLES = 64


def _turned_away(exp: Experiment, resolved: list[ResolvedProbe]) -> list[str]:
    """Return a warning per moving probe that its motion turns away from the eye for part of
    a cycle (its mark would then be drawn over the surface's far side)."""
    out = []
    for r in resolved:
        scene = exp.scenes[r.spec.scene]
        camera = scene.camera_of(exp.view_camera)
        surface = scene.surfaces[r.point.surface]
        m = surface.motion
        if m is None:
            continue
        n = m.frames_per_cycle or FACING_SAMPLES
        times = [k * m.period_s / n for k in range(n)]
        away = 0
        for t in times:
            p = m.move_points(r.point.point, t)
            normal = m.move_vectors(r.point.normal, t)
            if float(normal @ camera.sight(p)) >= 0.0:  # the eye is on its far side
                away += 1
        if away:
            out.append(
                f"probe {r.spec.id!r}: its motion turns it away from the eye at {away} of "
                f"{n} poses a cycle; its mark is drawn there over the surface's far side"
            )
    return out


def _comfort(exp: Experiment, stereo: StereoSpec) -> list[str]:
    """Return a warning per scene whose visible surface has disparities beyond comfort."""
    out = []
    for scene_id, scene in exp.scenes.items():
        g = RENDERS.reference(scene, exp.view_camera)
        pts = g.point[g.hit]
        if pts.size == 0:
            continue
        eta = horizontal_disparity_arcmin(pts, exp.view_camera, stereo.half_px)
        lo, hi = float(eta.min()), float(eta.max())
        if max(abs(lo), abs(hi)) > COMFORT_LIMIT_ARCMIN:
            out.append(
                f"scene {scene_id!r}: horizontal disparities from {lo:.1f} to {hi:.1f} arcmin "
                f"relative to the screen, beyond the {COMFORT_LIMIT_ARCMIN:g} arcmin (one degree) "
                "of comfortable viewing (Lambooij et al. 2009): fusion may fail or tire the "
                "observer"
            )
    return out


def _encoding(
    cal: Any, loc: Loc, base_dir: Path, max_cd_m2: float, add: Any
) -> DisplayEncoding | None:
    """Return the encoding of a calibration (None, with the problem added, if it is unusable)."""
    if isinstance(cal, LutCalibration):
        lut = (base_dir / cal.lut_csv).resolve()
        if not lut.is_file():
            add((*loc, "lut_csv"), f"calibration table {lut} does not exist")
            return None
        try:
            return load_lut(lut, max_cd_m2)
        except CalibrationError as exc:
            add((*loc, "lut_csv"), str(exc))
            return None
    if isinstance(cal, GammaCalibration):
        return DisplayEncoding("gamma", gamma=cal.gamma)
    return DisplayEncoding(cal.eotf)


def _stereo(
    d: Any, camera: Camera | None, encoding: DisplayEncoding | None, base_dir: Path, add: Any
) -> StereoSpec | None:
    """Return the display's binocular presentation (None when monocular or unusable)."""
    st = d.stereo
    if st is None:
        return None
    loc: Loc = ("display", "stereo")
    ok = True
    if "first" in st.model_fields_set and st.mode in (*HALF_WIDTH_MODES, "anaglyph"):
        add((*loc, "first"),
            f"mode {st.mode} decides which eye goes where: leave out 'first'")  # fmt: skip
        ok = False
    if st.anaglyph is not None and st.mode != "anaglyph":
        add((*loc, "anaglyph"), f"an anaglyph section with mode {st.mode}: use mode anaglyph")
        ok = False
    anaglyph = None
    if st.mode == "anaglyph":
        am = st.anaglyph if st.anaglyph is not None else AnaglyphModel()
        channels = []
        for name in ("red", "green", "blue"):
            cal = getattr(am.calibration, name)
            channels.append(
                encoding if cal is None else _encoding(
                    cal, (*loc, "anaglyph", "calibration", name), base_dir,
                    d.max_luminance_cd_m2, add,
                )
            )  # fmt: skip
        if all(c is not None for c in channels):
            r, g, b = channels
            assert r is not None and g is not None and b is not None
            anaglyph = AnaglyphSpec(am.glasses, am.gains, (r, g, b))
        else:
            ok = False
    if not ok or camera is None:
        return None
    half = half_interocular_px(st.interocular_cm, camera, d.size_cm)
    return StereoSpec(st.mode, st.interocular_cm, half, st.first, anaglyph, st.quad_buffer)


def _calibration_records(
    model: ExperimentModel, base_dir: Path, add: Any
) -> tuple[dict[str, Any], list[str]]:
    """Return the records the display's tables name (by key path), and a warning for each one
    older than its `max_age_days`; refuse a record that cannot be read or names another table."""
    import hashlib
    import json
    from datetime import UTC, datetime

    d = model.display
    sections: list[tuple[Loc, Any]] = [(("display", "calibration"), d.calibration)]
    if d.stereo is not None and d.stereo.anaglyph is not None:
        for name in ("red", "green", "blue"):
            sections.append((("display", "stereo", "anaglyph", "calibration", name),
                             getattr(d.stereo.anaglyph.calibration, name)))  # fmt: skip
    records: dict[str, Any] = {}
    warnings: list[str] = []
    for loc, cal in sections:
        if not isinstance(cal, LutCalibration) or cal.record is None:
            continue
        path = (base_dir / cal.record).resolve()
        try:
            data = path.read_bytes()
            rec = json.loads(data)
            tables = {Path(v["table"]).name: v["sha256"] for v in rec["channels"].values()}
            when = datetime.fromisoformat(rec["calibrated_utc"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            add((*loc, "record"), f"{path}: not a calibration record ({exc})")
            continue
        lut = (base_dir / cal.lut_csv).resolve()
        try:
            sha = hashlib.sha256(lut.read_bytes()).hexdigest()
        except OSError:
            continue  # the table's own check reports it
        if tables.get(lut.name) != sha:
            add((*loc, "record"), f"{path} is not the record of {lut} (it names "
                                  f"{', '.join(sorted(tables)) or 'no table'} with other "
                                  "contents): give the record its calibration wrote")  # fmt: skip
            continue
        age = (datetime.now(UTC) - when).total_seconds() / 86400.0
        key = ".".join(str(p) for p in loc)
        records[key] = {"record": str(path), "sha256": hashlib.sha256(data).hexdigest(),
                        "calibrated_utc": rec["calibrated_utc"], "meter": rec.get("meter"),
                        "validation": rec.get("validation")}  # fmt: skip
        if cal.max_age_days is not None and age > cal.max_age_days:
            warnings.append(f"{key}: the calibration is {age:.0f} days old, more than its "
                            f"max_age_days of {cal.max_age_days}: calibrate the display "
                            "again")  # fmt: skip
    return records, warnings


def _experiment(
    model: ExperimentModel, source: Path, base_dir: Path, camera: Camera,
    encoding: DisplayEncoding, scenes: dict[str, Scene], specs: tuple[ProbeSpec, ...],
    stereo: StereoSpec | None, records: dict[str, Any],
) -> Experiment:  # fmt: skip
    """Return the plain experiment of a validated model: nothing after this reads the model."""
    d, t = model.display, model.trial
    record = d.model_dump(mode="json")
    for cal in calibration_sections(record):  # as before calibration records existed
        for key in ("record", "max_age_days"):
            if cal.get(key, 0) is None:
                del cal[key]
    if record.get("output", 0) is None:  # as before outputs beyond 8 bits existed
        del record["output"]
    output = OutputFormat()
    if d.output is not None:
        o = d.output
        output = OutputFormat(o.mode, columns=o.columns, blue_to_red=o.blue_to_red or 128)
    display = DisplaySettings(d.refresh_hz, d.background_luminance, d.dither, stereo, output,
                              record=record, calibration_records=records)  # fmt: skip
    md = model.design
    task_spec, scenes = task_of(md.task).task_spec(model, scenes)
    design = DesignSpec(md.repetitions, md.order, md.practice_trials, md.break_every, md.task,
                        task_spec)  # fmt: skip
    p = t.probe
    probe = ProbeMarkSpec(p.blink_hz, p.radius_px, p.luminance, p.duration_s, p.outline_px,
                          p.outline_luminance)  # fmt: skip
    g = t.gauge
    gauge = GaugeSpec(g.radius_px, g.initial, g.initial_slant_deg, g.initial_tilt_deg,
                      g.luminance, g.line_width_px, g.stick_length, g.outline_px,
                      g.outline_luminance)  # fmt: skip
    return Experiment(
        name=model.name, seed=model.seed, source=source, camera=camera, encoding=encoding,
        display=display, scenes=scenes, probes=specs, design=design,
        trial=TrialSpec(t.blank_s, probe, gauge), output_dir=model.output.dir,
        fingerprint=trial_fingerprint(model, base_dir),
    )  # fmt: skip


def _check_task(
    model: ExperimentModel, scenes: dict[str, Scene], specs: list[ProbeSpec], add: Any
) -> None:
    """Refuse another task's section, and what the task cannot show (`Task.shows`: the tasks
    other than the gauge draw a monocular, still, unshadowed stimulus); then the task's own
    checks (`Task.check`)."""
    d = model.design
    task = task_of(d.task)
    for other in TASKS.values():
        sec = other.section
        if other is not task and sec is not None and getattr(d, sec.key) is not None:
            add(("design", sec.key), f"this section is the {other.name} task's; this task is "
                                     f"{d.task}")  # fmt: skip
    loc: Loc = ("design", "task")
    if model.display.stereo is not None and "stereo" not in task.shows:
        add(loc, f"task {d.task} is shown monocular: remove display.stereo, or use the gauge")
    for sid, scene in scenes.items():
        if scene.animated and "motion" not in task.shows:
            add(loc, f"task {d.task} shows still scenes; scene {sid!r} moves or its dots are "
                     "resampled")  # fmt: skip
        if scene.light.cast_shadows and "shadows" not in task.shows:
            add(loc, f"task {d.task} records no shadow columns; scene {sid!r} casts shadows "
                     "(light.cast_shadows): the gauge task records them")  # fmt: skip
    task.check(model, scenes, specs, add)


def _check_session_size(model: ExperimentModel, specs: list[ProbeSpec], add: Any) -> None:
    """Refuse probe and trial counts, and session lengths, that no real study reaches."""
    n_probes = len(specs)
    if n_probes > MAX_PROBES:
        add(("probes",), f"{n_probes} probes (grids expanded); at most {MAX_PROBES}")
        return
    d, t = model.design, model.trial
    units, what = task_of(d.task).units(model, specs)
    trials = d.practice_trials + d.repetitions * units
    if trials > MAX_TRIALS:
        add(("design", "repetitions"),
            f"{d.repetitions} repetitions of {units} {what} and {d.practice_trials} practice "
            f"trials make {trials} trials; a session has at most {MAX_TRIALS}")  # fmt: skip
        return
    least = trials * (t.blank_s + t.probe.duration_s)
    if least > MAX_SESSION_S:
        add(("design",),
            f"{trials} trials of at least {t.blank_s + t.probe.duration_s:g} s each need "
            f"{least / 3600:.1f} h before any response; a session lasts at most "
            f"{MAX_SESSION_S / 3600:g} h")  # fmt: skip
