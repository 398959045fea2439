"""Bad and hostile input to every command: exit 2 with one line per problem, never a traceback.

The named breaches each have a case; a fuzz test mutates experiment documents and argument
lists and requires every run to end with 0 or 2. Where `validate` says a mutated file is
valid, `simulate` of it must run to the end.
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from quadprobe.config import MAX_PROBES, MAX_SESSION_S, MAX_TRIALS
from quadprobe.config.yaml_input import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES
from tests.cli_run import edited_demo, run

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "experiments" / "demo.yaml"


def _refused(path: Path, message: str) -> str:
    code, _, err = run("validate", str(path))
    assert code == 2, err
    assert message in err, err
    assert "Traceback" not in err
    for line in err.strip().splitlines():
        assert line.startswith(str(path)), line
    return err


EGG = "semi_axes_px: [240, 180, 150]\n        rotate_deg: [[z, 30], [x, 10]]\n        translate_px: [0, 0, 2400]"
PROBE_A = "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}"

NON_FINITE_AND_BOUNDS = [
    (EGG, EGG.replace("[z, 30]", "[z, .nan]"), "scenes[0].surfaces[0].rotate_deg[0][1]: Input should be a finite number"),
    (EGG, EGG.replace("[x, 10]", "[x, -.inf]"), "scenes[0].surfaces[0].rotate_deg[1][1]: Input should be a finite number"),
    (EGG, EGG.replace("[0, 0, 2400]", "[0, 0, 1.0e+308]"), "translate_px[2]: Input should be less than or equal to 1000000000"),
    ("  probe: {blink_hz: 2.0, radius_px: 3}", "  blank_s: .inf\n  probe: {blink_hz: 2.0, radius_px: 3}",
     "trial.blank_s: Input should be a finite number"),
    ("  probe: {blink_hz: 2.0, radius_px: 3}", "  probe: {blink_hz: 2.0, radius_px: 3, duration_s: .inf}",
     "trial.probe.duration_s: Input should be a finite number"),
    ("  probe: {blink_hz: 2.0, radius_px: 3}", "  probe: {blink_hz: 2.0, radius_px: 3, duration_s: 61}",
     "trial.probe.duration_s: Input should be less than or equal to 60"),
    (PROBE_A, "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: .nan}}", "probes[2].normal.tilt_deg: Input should be a finite number"),
    (PROBE_A, "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: .inf}}", "probes[2].normal.tilt_deg: Input should be a finite number"),
    (PROBE_A, "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}, near_px: [.nan, 3]}",
     "probes[2].near_px[0]: Input should be a finite number"),
    ("ambient: 0.1, intensity: 0.9", "ambient: 0.1, intensity: .inf", "scenes[0].light.intensity: Input should be a finite number"),
    ("  gauge: {radius_px: 30}", "  gauge: {radius_px: true}", "trial.gauge.radius_px: Input should be a valid number"),
    ("  refresh_hz: 60", "  refresh_hz: 1.0e+308", "display.refresh_hz: Input should be less than or equal to 1000"),
    ("  refresh_hz: 60", "  refresh_hz: yes", "display.refresh_hz: Input should be a valid number"),
    ("  background_luminance: 0.05", "  background_luminance: 0.05\n  dither: 1",
     "display.dither: Input should be a valid boolean"),
    ("design: {repetitions: 2,", "design: {repetitions: 1.0e+9,", "design.repetitions: Input should be a valid integer"),
    ("design: {repetitions: 2,", "design: {repetitions: 1000000000,", "design.repetitions: Input should be less than or equal to 10000"),
    ("  resolution_px: [1920, 1080]", "  resolution_px: [16384, 16384]", "display.resolution_px: 16384 x 16384 = 268435456 pixels"),
    ("seed: 20261213", "seed: 1.5", "seed: Input should be a valid integer"),
    ("schema_version: 1", "schema_version: true", "schema_version"),
    (PROBE_A, "  - {id: A, scene: egg, grid: {spacing_px: 1}}", f"an experiment has at most {MAX_PROBES} probes"),
    # a direction of 1e308 normalised to (0, 0, 0): the surface would never move
    (EGG, EGG + "\n        motion: {axis: [1.0e+308, 1.0e+308, 0], amplitude_deg: 10, period_s: 2}",
     "scenes[0].surfaces[0].motion.axis[0]: Input should be less than or equal to 1000000000"),
    (EGG, EGG + "\n        motion: {axis: [1.0e-300, 0, 0], amplitude_deg: 10, period_s: 2}",
     "axis [1e-300, 0, 0] has no direction: its length is below 1e-09"),
    # a point light at 1e308 px: every probe's light angle recorded as 90 deg
    ("light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9}",
     "light: {position_px: [1.0e+308, 0, 0], ambient: 0.1, intensity: 0.9}",
     "scenes[0].light.position_px[0]: Input should be less than or equal to 1000000000"),
]  # fmt: skip

FORMULAS = [
    "=cmd|' /C calc'!A0",
    "+1+2",
    "-2+3",
    "@SUM(A1)",
    "\tx",
    "\rx",
    "a b",
    "a,b",
    'a"b',
    "x" * 65,
]


@pytest.mark.parametrize(
    ("old", "new", "message"),
    NON_FINITE_AND_BOUNDS,
    ids=[m[:60] for _, _, m in NON_FINITE_AND_BOUNDS],
)
def test_non_finite_booleans_and_out_of_bounds_are_refused_with_the_key(tmp_path: Path, old: str, new: str,
                                                                         message: str) -> None:  # fmt: skip
    _refused(edited_demo(tmp_path, old, new), message)


def test_too_many_trials_are_refused_before_the_schedule(tmp_path: Path) -> None:
    path = edited_demo(tmp_path, PROBE_A, "  - {id: A, scene: egg, grid: {spacing_px: 20}}")
    path.write_text(
        path.read_text().replace("design: {repetitions: 2,", "design: {repetitions: 400,")
    )
    err = _refused(path, f"trials; a session has at most {MAX_TRIALS}")
    assert "design.repetitions: 400 repetitions of" in err


def test_a_session_longer_than_a_day_is_refused_before_any_work(tmp_path: Path) -> None:
    path = edited_demo(tmp_path, "design: {repetitions: 2,", "design: {repetitions: 2000,")
    path.write_text(path.read_text().replace("  probe: {blink_hz: 2.0, radius_px: 3}",
                                             "  blank_s: 30\n  probe: {blink_hz: 2.0, radius_px: 3}"))  # fmt: skip
    _refused(path, f"a session lasts at most {MAX_SESSION_S / 3600:g} h")


def test_yaml_12_floats_are_numbers(tmp_path: Path) -> None:
    path = edited_demo(tmp_path, "  gauge: {radius_px: 30}", "  gauge: {radius_px: 3e1}")
    code, _out, err = run("validate", str(path))
    assert code == 0, err
    from quadprobe.config import build_experiment

    assert build_experiment(path, resolve=False)[0].trial.gauge.radius_px == 30.0


@pytest.mark.parametrize("bad", FORMULAS)
@pytest.mark.parametrize("key", ["probe", "scene", "name"])
def test_ids_that_a_spreadsheet_would_run_are_refused(tmp_path: Path, key: str, bad: str) -> None:
    quoted = yaml.safe_dump(bad, default_style='"').strip()
    if key == "probe":
        path = edited_demo(tmp_path, "{id: centre, scene: egg", f"{{id: {quoted}, scene: egg")
        where = "probes[0].id"
    elif key == "scene":
        path = edited_demo(tmp_path, "  - id: egg", f"  - id: {quoted}")
        where = "scenes[0].id"
    else:
        path = edited_demo(tmp_path, "name: demo", f"name: {quoted}")
        where = "name"
    _refused(path, f"{where}: String should match pattern")


# --- hostile YAML ---------------------------------------------------------------------------


def _alias_bomb(levels: int = 9) -> str:
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


HOSTILE = {
    "alias bomb (9 levels of 9)": (_alias_bomb(), f"more than {MAX_NODES} nodes"),
    "nested 500 deep": (DEMO.read_text() + "extra: " + "[" * 500 + "]" * 500 + "\n", f"nested more than {MAX_DEPTH} levels deep"),
    "nested 5000 deep": (DEMO.read_text() + "extra: " + "[" * 5000 + "]" * 5000 + "\n", "exceeded maximum nesting depth"),
    "block nesting 100 deep": ("".join(" " * i + f"k{i}:\n" for i in range(100)) + " " * 100 + "v: 1\n", "levels deep"),
    "cyclic alias": (DEMO.read_text() + "extra: &a [1, *a]\n", "a cycle"),
    "cyclic mapping alias": ("a: &a {b: *a}\n", "a cycle"),
    "tens of megabytes": (DEMO.read_text() + "# " + "x" * 30_000_000 + "\n", f"an experiment file is at most {MAX_FILE_BYTES} bytes"),
    "not UTF-8": (None, "cannot read"),
    "a YAML list": ("- 1\n- 2\n", "must be a YAML mapping (key: value), not a list"),
    "an empty file": ("", "the file is empty (or holds only comments)"),
    "only comments": ("# nothing yet\n", "the file is empty (or holds only comments)"),
    "an unknown tag": ("a: !!python/object:os.system {}\n", "not valid YAML"),
    "a bad timestamp": ("a: 2026-13-45\n", "not valid YAML"),
}  # fmt: skip


@pytest.mark.parametrize("kind", list(HOSTILE))
def test_hostile_yaml_is_refused_before_it_is_expanded(tmp_path: Path, kind: str) -> None:
    """Each message names the bound that stopped the reader (nodes, depth, bytes) before the
    document was expanded; how long a refusal takes is `quadprobe bench --study validation`'s
    (1 MB hostile files, in milliseconds), not a test's."""
    text, message = HOSTILE[kind]
    path = tmp_path / "hostile.yaml"
    if text is None:
        path.write_bytes(b"name: \xff\xfe\n")
    else:
        path.write_text(text)
    _refused(path, message)


YAML11_NUMBERS = [
    ("translate_px: [0, 0, 2400]", "translate_px: [0, 0, 02400]",
     "scenes[0].surfaces[0].translate_px[2]: '02400' is octal (1280) in YAML 1.1 and decimal (2400) in YAML 1.2"),
    ("seed: 20261213", "seed: 0042", "seed: '0042' is octal (34) in YAML 1.1 and decimal (42)"),
    ("blink_hz: 2.0", "blink_hz: 1:30", "trial.probe.blink_hz: '1:30' is base 60 (90) in YAML 1.1 and text in YAML 1.2"),
    ("seed: 20261213", "seed: 20_261_213", "seed: '20_261_213' is 20261213 in YAML 1.1 and text"),
    ("seed: 20261213", "seed: 0b101", "seed: '0b101' is binary (5) in YAML 1.1"),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "message"), YAML11_NUMBERS)
def test_numbers_that_yaml_1_1_and_1_2_read_differently_are_refused(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    """PyYAML reads YAML 1.1: a plain 02400 would place the egg at 1280 px, `seed: 0042` would
    seed 34. Such numbers are refused with both readings, at their line and key."""
    err = _refused(edited_demo(tmp_path, old, new), message)
    assert "or quote it as text" in err


def test_numbers_both_versions_read_alike_are_taken(tmp_path: Path) -> None:
    path = edited_demo(tmp_path, "translate_px: [0, 0, 2400]", "translate_px: [0x0, 007, 2.4e3]")
    code, _, err = run("validate", str(path))
    assert code == 0, err
    quoted = edited_demo(tmp_path, "  - id: egg", "  - id: '0042'")
    code, _, err = run("validate", str(quoted))
    assert code == 2 and "(scenes: '0042', 'saddle')" in err  # a quoted id is text, as it was


CONTOURS = ROOT / "experiments" / "contours.yaml"
STRICT_EDITS = [
    # Python's negative index: of: -2 resolved to a surface counted from the end
    ("of: egg.0, depth_scale: 0.5", "of: -2, depth_scale: 0.5",
     "scenes[1].surfaces[0].of: Input should be greater than or equal to 0"),
    ("falloff_reference_px: 1300, cast_shadows: true", "falloff_reference_px: 1300, cast_shadows: 1",
     "scenes[0].light.cast_shadows: Input should be a valid boolean"),
    ("falloff_reference_px: 1300, cast_shadows: true", "falloff_reference_px: 1300, cast_shadows: \"true\"",
     "scenes[0].light.cast_shadows: Input should be a valid boolean"),
    ("margin_px: 20, pattern: hex}, surface: 0,\n     allow_shadow: true}",
     "margin_px: 20, pattern: hex}, surface: 0,\n     allow_shadow: \"true\"}",
     "probes[0].grid.allow_shadow: Input should be a valid boolean"),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "message"), STRICT_EDITS)
def test_indices_and_flags_are_strict(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = CONTOURS.read_text()
    assert old in text, old
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    _refused(path, message)


@pytest.mark.parametrize("blink", ["200", "31"])
def test_a_blink_faster_than_half_the_refresh_is_refused(tmp_path: Path, blink: str) -> None:
    """At 60 Hz a 200 Hz blink was shown at 30 Hz, silently: a blink needs a frame on and one
    off."""
    path = edited_demo(tmp_path, "blink_hz: 2.0", f"blink_hz: {blink}")
    _refused(path, f"trial.probe.blink_hz: {blink} Hz: a blink needs at least one frame on and "
             "one off, so at most half the display's refresh_hz (30 Hz at 60 Hz)")  # fmt: skip


@pytest.mark.parametrize(
    ("old", "new", "warning"),
    [
        ("blink_hz: 2.0", "blink_hz: 30", None),  # one frame on, one off: exact
        ("blink_hz: 2.0", "blink_hz: 7", "trial.probe.blink_hz: 7 Hz at refresh_hz 60 is 4.29 frames on"),
        ("viewing_distance_cm: 57.0", "viewing_distance_cm: 0.57",
         "display.viewing_distance_cm: 0.57 cm is outside the 20 to 1000 cm"),
        ("size_cm: [52.7, 29.6]", "size_cm: [0.527, 0.296]",
         "display.size_cm: 0.527 x 0.296 cm over 1920 x 1080 px is 0.00274 mm a pixel"),
    ],
)  # fmt: skip
def test_implausible_displays_validate_with_a_warning_naming_the_key_and_unit(
    tmp_path: Path, old: str, new: str, warning: str | None
) -> None:
    path = edited_demo(tmp_path, old, new)
    text = path.read_text()  # the probes that still resolve on such a display: the centres
    probes = text[text.index("probes:\n") : text.index("design:")]
    kept = [ln for ln in probes.splitlines(keepends=True) if "pixel: [960, 540]" in ln]
    path.write_text(text.replace(probes, "probes:\n" + "".join(kept)))
    code, out, err = run("validate", str(path))
    assert code == 0, err
    warnings = [ln.strip() for ln in out.splitlines() if ln.strip().startswith("warning:")]
    assert warnings == ([] if warning is None else [w for w in warnings if warning in w]), out
    assert len(warnings) == (warning is not None), out


# --- command-line output paths and analysis input -----------------------------------------


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [("--png", "{tmp}", "is a folder"), ("--png", "{tmp}/x.jpgg", "must end in .png"),
     ("--png", "{tmp}/x", "must end in .png"), ("--gbuffer", "{tmp}", "is a folder"),
     ("--gbuffer", "{tmp}/g.txt", "must end in .npz"), ("--repeat", "0", "is not from 1 to 10000"),
     ("--repeat", "1e400", "is not a whole number")],
)  # fmt: skip
def test_render_refuses_bad_outputs_before_rendering(
    tmp_path: Path, flag: str, value: str, message: str
) -> None:
    code, _, err = run("render", str(DEMO), "--scene", "egg", flag, value.format(tmp=tmp_path))
    assert code == 2 and message in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def session_csv(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("session")
    code, _, err = run(
        "simulate", str(DEMO), "--participant", "A01", "--out-dir", str(out), "--no-draw"
    )
    assert code == 0, err
    return out / "sub-A01_ses-1_task-demo.csv"


def _variant(session_csv: Path, tmp_path: Path, edit) -> Path:
    df = pd.read_csv(session_csv, dtype=str, keep_default_na=False)
    df = edit(df)
    path = tmp_path / "variant.csv"
    df.to_csv(path, index=False)
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda df: df.iloc[:0], "holds no trials (only its header)"),
        (lambda df: df.assign(practice="true"), "every trial is a practice trial"),
        (lambda df: df.assign(true_slant_deg=["abc", *df["true_slant_deg"][1:]]), "variant.csv:2: true_slant_deg: 'abc' is not a finite number"),
        (lambda df: df.assign(response_normal_z=[*df["response_normal_z"][:3], "inf", *df["response_normal_z"][4:]]),
         "variant.csv:5: response_normal_z: 'inf' is not a finite number"),
        (lambda df: df.assign(practice=["maybe", *df["practice"][1:]]), "variant.csv:2: practice: 'maybe' is not true or false"),
        (lambda df: df.assign(probe_id=[*df["probe_id"][:2], "=cmd|' /C calc'!A0", *df["probe_id"][3:]]),
         "variant.csv:4: probe_id: \"=cmd|' /C calc'!A0\" is not an id quadprobe writes"),
    ],
)  # fmt: skip
def test_analyze_refuses_files_it_cannot_use(
    session_csv: Path, tmp_path: Path, edit, message: str
) -> None:
    path = _variant(session_csv, tmp_path, edit)
    code, _, err = run("analyze", str(path), "--out", str(tmp_path / "out"))
    assert code == 2 and message in err and "Traceback" not in err, err


def test_analyze_counts_a_file_given_twice_once_and_refuses_a_copy(
    session_csv: Path, tmp_path: Path
) -> None:
    code, _, err = run("analyze", str(session_csv), str(session_csv), "--out", str(tmp_path / "a"))
    assert code == 0 and "given twice: its trials are counted once" in err, err
    trials = pd.read_csv(tmp_path / "a" / "trials.csv")
    assert len(trials) == len(pd.read_csv(session_csv))
    copy_path = tmp_path / "copy.csv"
    copy_path.write_bytes(session_csv.read_bytes())
    code, _, err = run("analyze", str(session_csv), str(copy_path), "--out", str(tmp_path / "b"))
    assert code == 2 and "both hold session 1 of participant A01" in err, err


# --- fuzz: mutated documents and argument lists -------------------------------------------

BASE = yaml.safe_load(DEMO.read_text())
ODD_VALUES = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0, -1, 1, 5e-324, 10**30, True, False, None, "",
              "=cmd", "x" * 300, [], {}, [1, 2], [1, 2, 3], {"a": 1}, "egg", 1920, 0.5, 90, "1e3"]  # fmt: skip


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


def _set(doc: Any, path: tuple, value: Any, *, delete: bool = False) -> Any:
    if not path:
        return value
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    elif delete and isinstance(parent, list):
        parent.pop(path[-1])
    else:
        parent[path[-1]] = value
    return doc


@st.composite
def mutated_documents(draw) -> Any:
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if op == "replace":
            doc = _set(doc, path, copy.deepcopy(draw(st.sampled_from(ODD_VALUES))))
        elif op == "delete" and path:
            doc = _set(doc, path, None, delete=True)
        elif op == "add" and isinstance(_get(doc, path), dict):
            _get(doc, path)[
                draw(st.sampled_from(["extra", "id", "type", "grid", "clip", "pixel"]))
            ] = copy.deepcopy(draw(st.sampled_from(ODD_VALUES)))
    return doc


def _get(doc: Any, path: tuple) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def _small_enough_to_simulate(path: Path) -> bool:
    """Whether a valid file's session is short enough to simulate here (frames, not trials)."""
    from quadprobe.config import build_experiment

    exp, resolved = build_experiment(path)
    d, t = exp.design, exp.trial
    trials = d.practice_trials + d.repetitions * len(resolved)
    frames = trials * (t.blank_s + t.probe.duration_s + 0.1) * exp.display.refresh_hz
    return trials > 0 and frames < 20_000


# no deadline: an example's time follows the machine's load, and what each must do (end with 0 or
# 2) is asserted
FUZZ = settings(deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])  # fmt: skip


@settings(FUZZ, max_examples=60)
@given(doc=mutated_documents())
def test_mutated_experiments_end_with_0_or_2(tmp_path: Path, doc: Any) -> None:
    path = tmp_path / "fuzz.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    code, _, err = run("validate", str(path))
    assert code in (0, 2), err
    assert "Traceback" not in err
    event(f"validate exit {code}")
    if code == 0 and _small_enough_to_simulate(path):
        event("simulated")
        out = tmp_path / f"data{time.monotonic_ns()}"
        code, _, err = run(
            "simulate", str(path), "--participant", "F01", "--out-dir", str(out), "--no-draw"
        )
        assert code == 0, err  # valid means it runs to the end


VALUES = ["egg", "saddle", "nope", "numpy", "fp32", "fp64", "fp16", "auto", "0", "1", "2", "-1", "nan",
          "inf", "1e400", "", "x", "P01", "P_1", "=cmd", "-5", "egl"]  # fmt: skip
FLAGS = {
    "validate": [],
    "render": ["--scene", "--backend", "--precision", "--png", "--gbuffer", "--repeat"],
    "probes": ["--out"],
    "simulate": ["--participant", "--session", "--noise-deg", "--slant-gain", "--seed", "--resume"],
    "analyze": ["--out", "--experiment"],
}


@st.composite
def argument_lists(draw, tmp: Path) -> list[str]:
    """A command with mostly well-formed flags and odd values; sometimes any tokens at all."""
    files = [str(DEMO), str(tmp), str(tmp / "missing.yaml"), str(tmp / "o.png"), str(tmp / "o.npz"),
             str(tmp / "o.csv"), str(tmp / "sub" / "x.png")]  # fmt: skip
    command = draw(st.sampled_from([*FLAGS, "frobnicate"]))
    argv = [command, draw(st.sampled_from(files[:1] * 4 + files[1:]))]
    for flag in draw(
        st.lists(st.sampled_from([*FLAGS.get(command, ["--x"]), "--help", "--bogus"]), max_size=5)
    ):
        argv.append(flag)
        if flag not in ("--resume", "--help", "--bogus"):
            argv.append(draw(st.sampled_from(VALUES + files)))
    if draw(st.booleans()):
        argv += draw(st.lists(st.sampled_from(VALUES + files + ["--", "-h"]), max_size=3))
    if command == "simulate":
        argv += ["--no-draw", "--out-dir", str(tmp / "sim")]
    return argv


@settings(FUZZ, max_examples=80)
@given(data=st.data())
def test_mutated_argument_lists_end_with_0_or_2(tmp_path: Path, data: st.DataObject,
                                                monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)  # default outputs (probes.csv) land in the test's folder
    argv = data.draw(argument_lists(tmp_path))
    code, _, err = run(*argv)
    event(f"{argv[0] if argv else '(none)'} exit {code}")
    assert code in (0, 2), (argv, err)
    assert "Traceback" not in err


@pytest.mark.gl
@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_a_scene_with_the_most_surfaces_renders(tmp_path: Path, precision: str) -> None:
    """The surface bound is one the shader holds: MAX_SURFACES spheres compile and draw."""
    from quadprobe.config import MAX_SURFACES, build_experiment
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer
    from quadprobe.stimuli.tracer import render_gbuffer

    doc = copy.deepcopy(BASE)
    doc["scenes"][0]["surfaces"] = [
        {
            "type": "sphere",
            "radius_px": 60,
            "translate_px": [-700 + 200 * (k % 8), 250 - 500 * (k // 8), 2400],
        }
        for k in range(MAX_SURFACES)
    ]
    doc["probes"] = []
    path = tmp_path / "most.yaml"
    path.write_text(yaml.safe_dump(doc))
    exp, _ = build_experiment(path, resolve=False)
    scene = exp.scenes["egg"]
    assert len(scene.surfaces) == MAX_SURFACES
    context = headless_context()
    try:
        g = GLRenderer(context.ctx).gbuffer(scene, exp.camera, precision=precision)
    finally:
        context.release()
    ref = render_gbuffer(scene, exp.camera)
    # only silhouette pixels (grazing rays) may be classified differently in float32
    assert (g.full("surface") == ref.full("surface")).mean() > 0.9999
    assert set(np.unique(ref.full("surface"))) == {-1, *range(MAX_SURFACES)}


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["demo", "--out", "{file}"], "cannot use it: Not a directory"),
     (["simulate", str(DEMO), "--participant", "P01", "--no-draw", "--out-dir", "{file}/x"],
      "cannot create the output folder"),
     (["probes", str(DEMO), "--out", "/dev/full"], "No space left on device"),
     (["analyze", "{tmp}", "--out", "{tmp}/a"], "is a folder, not a trial CSV")],
)  # fmt: skip
def test_outputs_that_cannot_be_written_are_one_line(
    tmp_path: Path, argv: list[str], message: str
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = run(*[a.format(file=blocker, tmp=tmp_path) for a in argv])
    assert code == 2 and message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1
