"""The shape_setting task: the shape index set on a scale from cup to cap, by the keys or the
mouse, against the engine's exact shape index; its observer, resume, analysis and demo."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from quadprobe.config import build_experiment
from quadprobe.session.machine import Drag, Key, Session
from quadprobe.session.recording import TrialWriter, read_session
from quadprobe.session.runner import plan_session
from quadprobe.session.windows import HeadlessWindow
from quadprobe.stimuli.curvature import category_of, shape_at
from quadprobe.tasks.shape_setting import FINE_STEP, STEP, Scale, start_value
from tests.cli_run import run
from tests.session_schema import assert_valid_session

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "experiments" / "shape_setting.yaml"


def _simulate(out: Path, *extra: str, participant: str = "S0") -> Path:
    code, _, err = run("simulate", str(EXAMPLE), "--participant", participant, "--out-dir",
                       str(out), "--no-draw", *extra)  # fmt: skip
    assert code == 0, err
    return out / f"sub-{participant}_ses-1_task-shape_setting.csv"


def test_a_noiseless_setting_is_the_engines_shape_index_at_every_probe(tmp_path) -> None:
    """Each row's truth is the engine's shape index at the probe (recomputed here from the
    quadric), the marker started where the seed says, and a noiseless observer's setting is
    the truth to rounding (a drag of the difference in pixels, back to scale units)."""
    csv_path = _simulate(tmp_path)
    assert_valid_session(csv_path, "shape_setting")
    exp, resolved = build_experiment(EXAMPLE)
    by_id = {r.spec.id: r for r in resolved}
    plan = plan_session(EXAMPLE, participant="S0", session=1, out_dir=str(tmp_path / "p"))
    rows = read_session(csv_path)
    assert len([r for r in rows if not r.practice]) == len(resolved)
    for r in rows:
        p = by_id[r.probe_id].point
        q = exp.scenes[r.scene_id].surfaces[p.surface].quadric
        assert r.shape_index == pytest.approx(shape_at(q, p.point, p.normal).shape_index,
                                              abs=1e-12)  # fmt: skip
        assert r.initial_shape_index == start_value(plan.seed, r.trial_index)
        # float64 arithmetic of a drag over about 1150 px: a few ulps of the value
        assert abs(r.shape_index_error) < 1e-12
        assert r.response_category == category_of(r.response_shape_index)
    assert len({r.initial_shape_index for r in rows}) > len(rows) // 2  # the starts vary
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    assert sidecar["layout"]["groups"] == ["base", "probe", "shape_setting", "timing", "stamp"]


def test_keys_move_the_marker_by_their_steps_and_the_mouse_with_the_pointer(tmp_path) -> None:
    """Right twice, Shift+Left once, a 57 px drag left, then Enter: the setting is the start
    plus 2 x 0.05 - 0.01 - 57 px x (2 / the scale's width), each key step on the 0.01 grid."""
    plan = plan_session(EXAMPLE, participant="K1", session=1, out_dir=str(tmp_path))
    scale = Scale(plan.exp.camera.width, plan.exp.camera.height)
    script = [[Key("right")], [Key("right"), Key("left", shift=True)], [Drag(-57.0, 3.0)],
              [Key("enter")]]  # fmt: skip
    state = {"step": 0, "trials": 0, "frames": 0}

    def source(frame):
        state["frames"] += 1
        if state["frames"] > 20_000:  # a lost key would loop for ever: close the window
            return [Key("close")]
        if frame.phase == "text":
            return [Key("space")]
        if frame.phase != "response":
            return []
        if state["trials"] >= 2:  # two trials scripted; then pause and quit
            return [Key("escape"), Key("q")]
        events = script[state["step"]]
        state["step"] += 1
        if state["step"] == len(script):
            state["step"], state["trials"] = 0, state["trials"] + 1
        return events

    window = HeadlessWindow(60.0, source=source)
    with TrialWriter(plan.csv_path, layout=plan.task.layout(plan.exp)) as writer:
        result = Session(plan.exp, plan.probes, plan.trials, window, writer,
                         participant=plan.participant, session=plan.session,
                         config_sha256=plan.config_sha256, seed=plan.seed,
                         task=plan.task).run()  # fmt: skip
    assert result.status == "quit"
    rows = read_session(plan.csv_path)
    assert len(rows) == 2
    for r in rows:
        keyed = round((r.initial_shape_index + STEP) / FINE_STEP) * FINE_STEP
        keyed = round((keyed + STEP) / FINE_STEP) * FINE_STEP
        keyed = round((keyed - FINE_STEP) / FINE_STEP) * FINE_STEP
        want = min(1.0, max(-1.0, keyed - 57.0 * scale.per_px()))
        assert r.response_shape_index == pytest.approx(want, abs=1e-12)


def test_a_noisy_observer_errs_by_its_noise_and_the_analysis_says_so(tmp_path) -> None:
    """Settings with Gaussian noise of sd 0.1: on the probes whose truth is within 0.6 of 0
    (where clipping at +-1 has probability below 1e-4) the RMS error lies in the chi-square
    interval of that sd (99.9 %). The analysis's figures are the rows' own, recomputed here."""
    sd = 0.1
    csv_path = _simulate(tmp_path, "--shape-noise", str(sd))
    rows = [r for r in read_session(csv_path) if not r.practice]
    inner = np.array([r.shape_index_error for r in rows if abs(r.shape_index) < 0.6])
    n = len(inner)
    assert n >= 15
    lo, hi = (sd * math.sqrt(chi2.ppf(q, n) / n) for q in (0.0005, 0.9995))
    assert lo < math.sqrt(float(np.mean(inner**2))) < hi
    out = tmp_path / "analysis"
    code, stdout, err = run("analyze", str(csv_path), "--out", str(out))
    assert code == 0, err
    with (out / "summary.csv").open() as f:
        (summary,) = list(csv.DictReader(f))
    errors = np.array([r.shape_index_error for r in rows])
    true = np.array([r.shape_index for r in rows])
    setting = np.array([r.response_shape_index for r in rows])
    assert int(summary["n_trials"]) == len(rows)
    assert float(summary["rms_error"]) == pytest.approx(np.sqrt(np.mean(errors**2)), rel=1e-5)
    assert float(summary["mean_error"]) == pytest.approx(errors.mean(), abs=1e-6)
    assert float(summary["pearson_r"]) == pytest.approx(np.corrcoef(true, setting)[0, 1],
                                                        rel=1e-5)  # fmt: skip
    slope = np.polyfit(true, setting, 1)[0]
    assert float(summary["slope"]) == pytest.approx(slope, rel=1e-5)
    assert (out / "settings_S0.png").stat().st_size > 5000
    assert "RMS error" in stdout


def test_a_cut_session_resumes_to_the_rows_of_one_that_ran_on(tmp_path) -> None:
    """The last rows removed, then --resume: the file equals an uninterrupted session's in
    every column but the times (the starts and the noise come from the seed and trial index)."""
    whole = _simulate(tmp_path / "a", "--shape-noise", "0.2")
    cut = _simulate(tmp_path / "b", "--shape-noise", "0.2")
    lines = cut.read_bytes().splitlines(keepends=True)
    cut.write_bytes(b"".join(lines[:-10]))
    code, _, err = run("simulate", str(EXAMPLE), "--participant", "S0", "--out-dir",
                       str(tmp_path / "b"), "--no-draw", "--shape-noise", "0.2", "--resume")  # fmt: skip
    assert code == 0, err
    times = {"rt_s", "stimulus_onset_s", "response_s", "timestamp_utc"}

    def cells(path):
        with path.open() as f:
            return [{k: v for k, v in r.items() if k not in times} for r in csv.DictReader(f)]

    assert cells(cut) == cells(whole)


def test_the_demo_runs_the_fifth_task(tmp_path) -> None:
    code, out, err = run("demo", "--task", "shape_setting", "--out", str(tmp_path))
    assert code == 0, err
    assert (tmp_path / "analysis" / "settings_SIM01.png").stat().st_size > 5000
    assert "demo: report" in out
