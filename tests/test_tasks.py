"""The tasks other than the gauge: shape_index and depth_pairs, from the experiment file to the
analysis (configuration, schedule, trials, simulated observer, resume, drawing, analysis)."""

from __future__ import annotations

import csv
import math
import typing
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadprobe.config import build_experiment
from quadprobe.config.domain import pair_count
from quadprobe.config.models import TASKS, DesignModel
from quadprobe.session.recording import read_session
from quadprobe.session.schedule import ProbeRef, pair_refs
from quadprobe.stimuli.curvature import category_of
from quadprobe.tasks.depth_pairs import DEPTH_PAIRS
from quadprobe.tasks.shape_index import SHAPE_INDEX
from tests.cli_run import run
from tests.session_schema import assert_valid_session

ROOT = Path(__file__).resolve().parent.parent
SHAPES = ROOT / "experiments" / "shapes.yaml"
PAIRS = ROOT / "experiments" / "depth_pairs.yaml"
GRID = ROOT / "experiments" / "grid.yaml"


def edited(tmp_path: Path, source: Path, *edits: tuple[str, str]) -> Path:
    text = source.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / source.name
    path.write_text(text)
    return path


def small_pairs(tmp_path: Path, *more: tuple[str, str]) -> Path:
    """depth_pairs.yaml with four pixel probes of the egg: 6 pairs, 12 trials."""
    text = PAIRS.read_text()
    start, end = text.index("probes:"), text.index("# `pairs")
    text = (
        text[:start]
        + (
            "probes:\n"
            "  - {id: c, scene: egg, pixel: [960, 540]}\n"
            "  - {id: l, scene: egg, pixel: [860, 540]}\n"
            "  - {id: u, scene: egg, pixel: [960, 440]}\n"
            "  - {id: r, scene: egg, pixel: [1060, 600]}\n"
        )
        + text[end:]
    )
    text = text.replace("practice_trials: 4", "practice_trials: 0")
    for old, new in more:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "pairs.yaml"
    path.write_text(text)
    return path


def test_the_task_names_agree_everywhere() -> None:
    """The schema's choices of design.task are the registry's, and the demo refuses others
    with the list."""
    from quadprobe.tasks import TASKS as REGISTRY

    literal = typing.get_args(DesignModel.model_fields["task"].annotation)
    assert literal == TASKS == tuple(REGISTRY)
    code, _, err = run("demo", "--task", "gauge_figure")
    assert code == 2 and "no task 'gauge_figure'; the tasks are gauge, depth_pairs" in err
    for name, task in REGISTRY.items():  # each task's demo runs one of the bundled examples
        assert task.name == name
        assert (ROOT / "experiments" / task.demo_example).is_file(), name


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("design: {task: depth_pairs,", "design: {task: gauge, pairs: {sample: 2},"),
         "this section is the depth_pairs task's"),
        (("design: {task: depth_pairs,", "design: {task: shape_index,"), "no shape category"),
        (("light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9}",
          "light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9, cast_shadows: true}"),
         "records no shadow columns"),
        (("        material: {albedo: 0.8}",
          "        material: {albedo: 0.8}\n        motion: {axis: y, amplitude_deg: 5, period_s: 2}"),
         "shows still scenes"),
        (("  background_luminance: 0.05",
          "  background_luminance: 0.05\n  stereo: {mode: side_by_side, interocular_cm: 6.3}"),
         "is shown monocular"),
        (("  - {id: l, scene: egg, pixel: [860, 540]}\n  - {id: u, scene: egg, pixel: [960, 440]}\n"
          "  - {id: r, scene: egg, pixel: [1060, 600]}\n", ""), "has 1 probe"),
    ],
)  # fmt: skip
def test_what_a_task_cannot_show_is_refused_at_its_line(tmp_path, edit, message) -> None:
    path = small_pairs(tmp_path, edit)
    if message == "no shape category":  # a plane under the probe
        text = path.read_text().replace(
            "      - type: ellipsoid\n        semi_axes_px: [240, 180, 150]\n"
            "        rotate_deg: [[z, 30], [x, 10]]\n        translate_px: [0, 0, 2400]\n",
            "      - type: general  # the plane z = 2400, facing the eye\n"
            "        coefficients: {a11: 0, a22: 0, a33: 0, a12: 0, a13: 0, a23: 0, a14: 0,\n"
            "                       a24: 0, a34: 0.5, a44: -2400}\n"
            "        clip: {x: [-400, 400], y: [-400, 400]}\n",
        )
        path.write_text(text)
    code, _, err = run("validate", str(path))
    assert code != 0
    assert message in err, err
    assert "pairs.yaml:" in err  # located in the file


def test_pairs_are_every_pair_of_a_scene_in_both_orders() -> None:
    refs = [ProbeRef(p, s) for p, s in [("a", "s1"), ("b", "s1"), ("c", "s1"), ("d", "s2"),
                                         ("e", "s2")]]  # fmt: skip
    pairs = pair_refs(refs, sample=None, seed=1)
    got = {(p.probe_id, p.second) for p in pairs}
    want = {("a", "b"), ("b", "a"), ("a", "c"), ("c", "a"), ("b", "c"), ("c", "b"), ("d", "e"),
            ("e", "d")}  # fmt: skip
    assert got == want and len(pairs) == 8
    assert all(p.scene_id == ("s2" if p.probe_id in "de" else "s1") for p in pairs)
    sampled = pair_refs(refs, sample=2, seed=7)
    assert len(sampled) == 2 * (2 + 1)  # two of s1's three pairs, s2's only pair
    assert sampled == pair_refs(refs, sample=2, seed=7)  # the experiment's seed fixes the draw
    unordered = {frozenset((p.probe_id, p.second)) for p in sampled}
    assert all(any(q.probe_id == b and q.second == a for q in sampled)
               for a, b in (tuple(u) for u in unordered))  # fmt: skip
    assert pair_count(17, None) == 136 and pair_count(17, 10) == 10 and pair_count(2, 5) == 1


def test_a_noiseless_shape_session_names_every_probe_as_the_engine_does(tmp_path) -> None:
    """Every probe of the example: the row's true category is the engine's classification of
    the exact shape index (the probes table's too), and a noiseless observer chooses it."""
    code, out, err = run("simulate", str(SHAPES), "--participant", "S0", "--out-dir",
                         str(tmp_path), "--no-draw")  # fmt: skip
    assert code == 0, err
    csv_path = tmp_path / "sub-S0_ses-1_task-shapes.csv"
    assert_valid_session(csv_path, SHAPE_INDEX.name)
    rows = read_session(csv_path)
    _exp, resolved = build_experiment(SHAPES)
    assert len([r for r in rows if not r.practice]) == len(resolved)
    assert run("probes", str(SHAPES), "--out", str(tmp_path / "probes.csv"))[0] == 0
    with (tmp_path / "probes.csv").open() as f:
        table = {r["probe_id"]: r for r in csv.DictReader(f)}
    seen = set()
    for r in rows:
        assert r.true_category == category_of(r.shape_index) == table[r.probe_id]["shape_category"]
        assert r.response_category == r.true_category and r.correct
        seen.add(r.true_category)
    assert seen == {"cup", "rut", "saddle", "ridge", "cap"}  # the example shows each shape
    # a cylinder bends one way only: shape index exactly +-0.5 (hand-derived: k2 = 0)
    for r in rows:
        if r.scene_id in ("column", "trough"):
            assert r.shape_index == pytest.approx(0.5 if r.scene_id == "column" else -0.5,
                                                  abs=1e-9)  # fmt: skip
    assert "100.0% correct" in out


def test_a_noisy_shape_observer_and_its_confusion_matrix(tmp_path) -> None:
    code, _, err = run("simulate", str(SHAPES), "--participant", "S1", "--out-dir",
                       str(tmp_path), "--no-draw", "--shape-noise", "0.3")  # fmt: skip
    assert code == 0, err
    csv_path = tmp_path / "sub-S1_ses-1_task-shapes.csv"
    rows = [r for r in read_session(csv_path) if not r.practice]
    code, out, err = run("analyze", str(csv_path), "--out", str(tmp_path / "an"))
    assert code == 0, err
    table = pd.read_csv(tmp_path / "an" / "confusion.csv")
    assert table["count"].sum() == len(rows)
    for _, c in table.iterrows():  # each cell counts the rows of its (true, chosen) pair
        want = sum(r.true_category == c["true_category"]
                   and r.response_category == c["response_category"] for r in rows)  # fmt: skip
        assert c["count"] == want
    summary = pd.read_csv(tmp_path / "an" / "summary.csv")
    share = sum(r.correct for r in rows) / len(rows)
    assert summary["proportion_correct"].iloc[0] == pytest.approx(share)
    assert 0.3 < share < 1.0  # noise of 0.3 in the shape index confuses neighbours only
    assert (tmp_path / "an" / "confusion_S1.png").stat().st_size > 5000
    assert "kappa" in out


def test_cohen_kappa_by_hand() -> None:
    from quadprobe.tasks.shape_index import cohen_kappa

    # two categories: 20 and 15 agreements, 5 and 10 disagreements (n = 50):
    # po = 0.7, pe = (25 * 30 + 25 * 20) / 2500 = 0.5, kappa = 0.4
    table = pd.DataFrame([[20, 5], [10, 15]])
    assert cohen_kappa(table) == pytest.approx(0.4, abs=1e-12)


def test_triads_and_scales_by_hand() -> None:
    from quadprobe.tasks.depth_pairs import bradley_terry, circular_triads, thurstone_scale

    cycle = np.array([[0, 2, 0], [0, 0, 2], [2, 0, 0]], dtype=float)  # a > b > c > a
    assert circular_triads(cycle) == 1
    order = np.array([[0, 2, 2], [0, 0, 2], [0, 0, 0]], dtype=float)  # a > b > c
    assert circular_triads(order) == 0
    # Thurstone V: proportions made from the scale (0.5, 0, -0.5) with 1000 trials a pair
    # come back to it (the least squares of a consistent complete design is exact)
    from scipy.stats import norm

    s = np.array([0.5, 0.0, -0.5])
    wins = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            if i != j:
                wins[i, j] = 1000 * norm.cdf(s[i] - s[j])
    assert np.allclose(thurstone_scale(wins), s, atol=1e-12)
    bt = bradley_terry(np.round(wins))
    assert list(np.argsort(-bt)) == [0, 1, 2]


def test_a_noiseless_depth_observer_gives_the_true_order(tmp_path) -> None:
    code, _, err = run("simulate", str(PAIRS), "--participant", "S0", "--out-dir",
                         str(tmp_path), "--no-draw")  # fmt: skip
    assert code == 0, err
    csv_path = tmp_path / "sub-S0_ses-1_task-depthpairs.csv"
    assert_valid_session(csv_path, DEPTH_PAIRS.name)
    rows = read_session(csv_path)
    main = [r for r in rows if not r.practice]
    _exp, resolved = build_experiment(PAIRS)
    n = len(resolved)
    assert len(main) == n * (n - 1)  # every pair, both orders
    assert {(r.probe_a_id, r.probe_b_id) for r in main} == {
        (a.spec.id, b.spec.id) for a in resolved for b in resolved if a is not b
    }
    z = {r.spec.id: float(r.point.point[2]) for r in resolved}
    for r in main:
        assert r.depth_difference_px == pytest.approx(z[r.probe_b_id] - z[r.probe_a_id], abs=0)
        assert r.correct and r.response_closer == r.true_closer
    code, _out, err = run("analyze", str(csv_path), "--out", str(tmp_path / "an"))
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "an" / "summary.csv")
    assert bool(summary["order_exact"].iloc[0])
    assert summary["kendall_tau_true"].iloc[0] == pytest.approx(1.0)
    assert summary["intransitive_triads"].iloc[0] == 0
    scales = pd.read_csv(tmp_path / "an" / "depth_scales.csv")
    assert list(scales.sort_values("bt_scale", ascending=False)["id"]) == sorted(z, key=z.get)


@pytest.mark.slow
def test_depth_choices_against_a_gauge_reconstruction_of_the_same_egg(tmp_path) -> None:
    """The demo's pairing: depth pairs with noise, and grid.yaml's gauge settings of the same
    egg; the analysis compares the choices' order with the affine-corrected reconstruction."""
    code, _out, err = run("demo", "--task", "depth_pairs", "--out", str(tmp_path))
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "analysis" / "summary.csv")
    row = summary.iloc[0]
    assert 0.6 < row["kendall_tau_true"] < 1.0  # 3 px of depth noise: a few pairs swapped
    assert 0.6 < row["kendall_tau_gauge"] <= 1.0  # the gauge's egg is this egg
    assert 0.6 < row["gauge_kendall_tau_true"] <= 1.0
    scales = pd.read_csv(tmp_path / "analysis" / "depth_scales.csv")
    assert scales["gauge_depth_px"].notna().all()  # every pair point inside the gauge's grid
    assert (tmp_path / "analysis" / "depth_SIM01_egg.png").is_file()


def test_a_gauge_session_of_another_scene_is_not_compared(tmp_path) -> None:
    pairs = small_pairs(tmp_path)
    grid = edited(
        tmp_path, GRID, ("semi_axes_px: [240, 180, 150]", "semi_axes_px: [240, 180, 100]")
    )
    for exp in (pairs, grid):
        code, _, err = run("simulate", str(exp), "--participant", "S2", "--out-dir",
                           str(tmp_path / "d"), "--no-draw")  # fmt: skip
        assert code == 0, err
    code, _out, err = run("analyze", str(tmp_path / "d" / "sub-S2_ses-1_task-depthpairs.csv"),
                         str(tmp_path / "d" / "sub-S2_ses-1_task-grid.csv"), "--out",
                         str(tmp_path / "an"))  # fmt: skip
    assert code == 0, err
    assert "is not this one" in err
    assert math.isnan(pd.read_csv(tmp_path / "an" / "summary.csv")["kendall_tau_gauge"].iloc[0])


def test_shape_and_gauge_sessions_are_not_analysed_together(tmp_path) -> None:
    for exp in (SHAPES, GRID):
        assert run("simulate", str(exp), "--participant", "S3", "--out-dir", str(tmp_path),
                   "--no-draw")[0] == 0  # fmt: skip
    code, _, err = run(
        "analyze",
        str(tmp_path / "sub-S3_ses-1_task-shapes.csv"),
        str(tmp_path / "sub-S3_ses-1_task-grid.csv"),
        "--out",
        str(tmp_path / "a"),
    )
    assert code != 0 and "analyse each task's sessions on their own" in err


def test_a_quit_task_session_resumes_and_an_edited_truth_is_refused(tmp_path) -> None:
    from quadprobe.session.machine import PAUSE_TEXT, Key, Session
    from quadprobe.session.observer import TaskDriver, TaskObserver, task_truths
    from quadprobe.session.recording import TrialWriter
    from quadprobe.session.records import layout_for
    from quadprobe.session.runner import plan_session
    from quadprobe.session.windows import HeadlessWindow

    path = small_pairs(tmp_path)
    plan = plan_session(path, participant="R1", session=1, out_dir=str(tmp_path / "d"))
    assert plan.task.layout(plan.exp) is DEPTH_PAIRS is not layout_for(stereo=False, motion=False)
    driver = TaskDriver(TaskObserver(), task_truths(plan.exp, plan.probes), plan.task.keys)
    answered = {"n": 0}

    def source(frame):
        if frame.phase == "response" and frame is not driver._answered:
            answered["n"] += 1
            if answered["n"] == 5:  # the fifth trial: pause, then quit
                return [Key("escape")]
        if frame.text == PAUSE_TEXT:
            return [Key("q")]
        return driver(frame)

    window = HeadlessWindow(60.0, source=source)
    with TrialWriter(plan.csv_path, layout=DEPTH_PAIRS) as writer:
        result = Session(plan.exp, plan.probes, plan.trials, window, writer, participant="R1",
                         session=1, config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip
    assert result.status == "quit" and result.recorded == 4
    code, _out, err = run("simulate", str(path), "--participant", "R1", "--out-dir",
                         str(tmp_path / "d"), "--no-draw", "--resume")  # fmt: skip
    assert code == 0, err
    rows = read_session(plan.csv_path)
    assert sorted(r.trial_index for r in rows) == list(range(len(plan.trials))) == list(range(12))
    assert [(r.probe_a_id, r.probe_b_id) for r in sorted(rows, key=lambda r: r.trial_index)] == [
        (t.probe_id, t.second_probe_id) for t in plan.trials
    ]
    # an edited truth cell: the resume names it and changes nothing
    text = plan.csv_path.read_text().splitlines(keepends=True)
    header = text[0].rstrip("\n").split(",")
    cells = text[1].rstrip("\n").split(",")
    k = header.index("b_point_z_px")
    cells[k] = repr(float(cells[k]) + 1.0)
    text[1] = ",".join(cells) + "\n"
    text = text[:-3]  # and the last rows gone, so there is something to resume
    plan.csv_path.write_text("".join(text))
    before = plan.csv_path.read_bytes()
    code, _, err = run("simulate", str(path), "--participant", "R1", "--out-dir",
                       str(tmp_path / "d"), "--no-draw", "--resume")  # fmt: skip
    assert code != 0 and "b_point_z_px" in err and ":2:" in err, err
    assert plan.csv_path.read_bytes() == before


@pytest.mark.gl
def test_the_response_screens_draw_their_labels_and_question() -> None:
    """A depth pair's response screen: both dots, a label box beside each, the question at the
    bottom; a shape screen: the dot and the five keys at the bottom."""
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.tasks.depth_pairs import PROMPT as PAIR_PROMPT
    from quadprobe.tasks.shape_index import PROMPT as SHAPE_PROMPT

    exp, _ = build_experiment(PAIRS, resolve=False)
    context = headless_context()
    composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera,
                             encoding=exp.encoding, background_luminance=0.05,
                             probe_luminance=1.0, dither=False)  # fmt: skip
    window = HeadlessWindow(60.0, composer=composer)
    w, h = exp.camera.width, exp.camera.height

    def shown(frame: FrameSpec) -> np.ndarray:
        window.draw(frame)
        return np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1].astype(int)

    window.prepare("egg")
    a, b = (900.5, 500.5), (1020.5, 600.5)
    bare = shown(FrameSpec(scene_id="egg", phase="response", probe_radius_px=4))
    pair = shown(FrameSpec(scene_id="egg", phase="response", probe_radius_px=4, probe_xy=a,
                           extra_probes=(b,), labels=(("A", *a), ("B", *b)),
                           prompt=PAIR_PROMPT))  # fmt: skip
    for x, y in (a, b):
        assert pair[int(y), int(x)] == 255  # each dot
        box = pair[int(y) - 40 : int(y) - 4, int(x) + 6 : int(x) + 40]  # upper right of it
        assert (box == 0).sum() > 100 and (box == 255).sum() > 10  # black box, white letter
    bottom = pair[h - 80 :, :]
    changed = np.argwhere(bottom != bare[h - 80 :, :])
    assert len(changed) > 500
    centre = changed[:, 1].mean()
    assert abs(centre - w / 2) < 30  # the question is centred
    shape = shown(FrameSpec(scene_id="egg", phase="response", probe_radius_px=4, probe_xy=a,
                            prompt=SHAPE_PROMPT))  # fmt: skip
    assert (shape[h - 80 :, :] != pair[h - 80 :, :]).sum() > 100  # another question
    assert (
        shape[int(b[1]) - 40 : int(b[1]) + 5, int(b[0]) - 5 : int(b[0]) + 40]
        == bare[int(b[1]) - 40 : int(b[1]) + 5, int(b[0]) - 5 : int(b[0]) + 40]
    ).all()
    context.release()


@pytest.mark.slow
@pytest.mark.parametrize("task", ["shape_index", "slant_2afc"])
def test_the_demo_runs_each_task_end_to_end(tmp_path, task) -> None:
    code, out, err = run("demo", "--task", task, "--out", str(tmp_path))
    assert code == 0, err
    assert (tmp_path / "analysis" / "report.md").is_file()
    assert (tmp_path / "preview" / "contact_sheet.png").is_file()
    plots = {"shape_index": "confusion_SIM01.png", "slant_2afc": "psychometric_SIM01_slant30.png"}
    assert (tmp_path / "analysis" / plots[task]).stat().st_size > 5000
    assert "demo: report" in out


def test_a_torn_task_row_is_set_aside_and_the_session_resumed(tmp_path) -> None:
    """A shape session cut by a crash in the middle of a row: the resume saves the torn bytes
    beside the file, removes them, and records every remaining trial once."""
    path = edited(tmp_path, SHAPES, ("practice_trials: 3", "practice_trials: 0"))
    out_dir = tmp_path / "d"
    assert run("simulate", str(path), "--participant", "T1", "--out-dir", str(out_dir),
               "--no-draw")[0] == 0  # fmt: skip
    csv_path = out_dir / "sub-T1_ses-1_task-shapes.csv"
    data = csv_path.read_bytes()
    lines = data.splitlines(keepends=True)
    kept = b"".join(lines[:41])  # the header and 40 rows
    torn = lines[41][: len(lines[41]) // 2]
    csv_path.write_bytes(kept + torn)
    code, _, err = run("simulate", str(path), "--participant", "T1", "--out-dir", str(out_dir),
                       "--no-draw", "--resume")  # fmt: skip
    assert code == 0, err
    assert "removed" in err and "incomplete row" in err
    saved = list(out_dir.glob("*.torn-line42-*"))
    assert len(saved) == 1 and saved[0].read_bytes() == torn
    rows = read_session(csv_path)
    assert sorted(r.trial_index for r in rows) == list(range(len(lines) - 1))
    assert csv_path.read_bytes().startswith(kept)  # the rows before it untouched


def test_bad_task_inputs_are_refused_in_one_line(tmp_path) -> None:
    for flag, value, message in (("--slant-jnd-deg", "-1", "the slant JND must be"),
                                 ("--lapse", "2", "the lapse rate must be"),
                                 ("--depth-noise-px", "-3", "the depth noise must be"),
                                 ("--shape-noise", "-0.1", "the shape noise must be")):  # fmt: skip
        code, _, err = run("simulate", str(SHAPES), "--participant", "B1", "--out-dir",
                           str(tmp_path / "d"), "--no-draw", flag, value)  # fmt: skip
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not list((tmp_path / "d").glob("*.csv"))  # nothing was written
    # a task file whose header was cut as it was made, and a file of another task's columns
    code, _, err = run("simulate", str(PAIRS), "--participant", "B2", "--out-dir",
                       str(tmp_path / "e"), "--no-draw")  # fmt: skip
    assert code == 0, err
    full = (tmp_path / "e" / "sub-B2_ses-1_task-depthpairs.csv").read_bytes()
    cut = tmp_path / "cut.csv"
    cut.write_bytes(full[:200])
    code, _, err = run("analyze", str(cut), "--out", str(tmp_path / "a"))
    assert code == 2 and "its header is cut short" in err
    code, _, err = run("demo", "--task", "shape_index", "--experiment", str(PAIRS), "--out",
                       str(tmp_path / "f"))  # fmt: skip
    assert code == 2 and "is a depth_pairs experiment, not --task shape_index" in err
