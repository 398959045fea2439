"""slant_2afc: the comparison patches' geometry, the QUEST+ procedures and their resume, the
psychometric fit, and the simulated JND study the issue asks for."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from quadprobe import psychometric as pm
from quadprobe.config import build_experiment
from quadprobe.session.recording import read_session
from quadprobe.stimuli import patches
from quadprobe.tasks.slant_2afc import SLANT_2AFC, spec_of
from tests.cli_run import run
from tests.session_schema import assert_valid_session

ROOT = Path(__file__).resolve().parent.parent
SLANT = ROOT / "experiments" / "slant.yaml"


def small(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    """slant.yaml with short procedures: 2 standards x (2 x 6 + 2) = 28 trials."""
    text = SLANT.read_text().replace("trials_per_procedure: 40", "trials_per_procedure: 6")
    text = text.replace("catch_trials: 4,", "catch_trials: 2,").replace(
        "practice_trials: 4", "practice_trials: 0"
    )
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "slant.yaml"
    path.write_text(text)
    return path


def test_a_comparison_is_the_patch_turned_about_its_centre_keeping_its_tilt() -> None:
    exp, _ = build_experiment(SLANT, resolve=False)
    for standard in ("slant30", "slant50"):
        q = exp.scenes[standard].surfaces[0].quadric
        patch = patches.patch_of(q)
        # hand-derived: the planes are made with slant 30 about x and 50 about y through
        # (0, 0, 2400), so at the centre the view slant is exactly that
        assert patch.slant_deg == pytest.approx(float(standard[5:]), abs=1e-9)
        assert np.allclose(patch.centre, [0, 0, 2400], atol=1e-9)
        for delta in (-12.0, -1.5, 1.5, 7.5, 12.0):
            other = exp.scenes[spec_of(exp).comparisons[(standard, delta)]]
            p = patches.patch_of(other.surfaces[0].quadric)
            assert p.slant_deg == pytest.approx(patch.slant_deg + delta, abs=1e-9)
            assert p.tilt_deg == pytest.approx(patch.tilt_deg, abs=1e-9)
            assert np.allclose(p.centre, patch.centre, atol=1e-9)
            assert other.surfaces[0].quadric.clip is not None
            assert np.array_equal(other.surfaces[0].quadric.clip.lo, q.clip.lo)
    assert list(pm.domain(-12, 12, 1.5)) == [-12 + 1.5 * k for k in range(17)]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("slant_2afc: {min_deg: -12", "slant_2afc: {min_deg: -35"), "keep them within 0.5 to 89"),
        (("step_deg: 1.5", "step_deg: 30"), "wider than the domain"),
        (("task: slant_2afc", "task: gauge"), "this section is the slant_2afc task's"),
        (("design:", "probes:\n  - {id: c, scene: slant30, pixel: [960, 540]}\ndesign:"),
         "its trials have no probes"),
        (("      - type: general  # a plane through (0, 0, 2400), slanted 30 deg\n",
          "      - type: sphere\n        radius_px: 150\n        translate_px: [0, 0, 2400]\n"
          "      - type: general  # a plane through (0, 0, 2400), slanted 30 deg\n"),
         "not a plane"),
        (("  - id: slant50", "  - id: slant30.dp1.50"), "reserved for the comparisons"),
    ],
)  # fmt: skip
def test_what_slant_2afc_cannot_turn_is_refused_at_its_line(tmp_path, edit, message) -> None:
    code, _, err = run("validate", str(small(tmp_path, edit)))
    assert code != 0 and message in err, err
    assert "slant.yaml:" in err


def test_the_fit_recovers_a_known_function_within_its_standard_errors() -> None:
    """Ground truth: 6000 choices drawn from mu 1, sigma 3, lapse 0.04 at fixed differences;
    the estimates are within 4 standard errors, and the JND's standard error is the one the
    expected Fisher information of the three parameters predicts for that design (to 15 %:
    the observed information of one sample of 6000 scatters about the expected by a few %,
    and the Hessian is by finite differences)."""
    rng = np.random.default_rng(11)
    d = np.repeat(np.linspace(-9, 9, 13), 460)
    p = pm.probability(d, 1.0, 3.0, 0.04)
    y = rng.uniform(size=d.size) < p
    fit = pm.fit_psychometric(d, y)
    assert abs(fit.pse_deg - 1.0) < 4 * fit.pse_se_deg
    assert abs(fit.jnd_deg - pm.JND_PER_SIGMA * 3.0) < 4 * fit.jnd_se_deg
    assert abs(fit.lapse - 0.04) < 4 * fit.lapse_se
    info = pm.fisher_per_trial(d, 1.0, 3.0, 0.04, with_lapse=True).sum(axis=0)
    predicted = pm.JND_PER_SIGMA * math.sqrt(np.linalg.inv(info)[1, 1])
    assert fit.jnd_se_deg == pytest.approx(predicted, rel=0.15)
    assert fit.lapse_se == pytest.approx(math.sqrt(np.linalg.inv(info)[2, 2]), rel=0.15)


def test_a_noiseless_session_and_its_rows(tmp_path) -> None:
    path = small(tmp_path)
    code, _, err = run("simulate", str(path), "--participant", "N1", "--out-dir",
                         str(tmp_path / "d"), "--no-draw")  # fmt: skip
    assert code == 0, err
    csv_path = tmp_path / "d" / "sub-N1_ses-1_task-slant.csv"
    assert_valid_session(csv_path, SLANT_2AFC.name)
    rows = read_session(csv_path)
    assert len(rows) == 28
    for r in rows:
        assert r.comparison_slant_deg == pytest.approx(r.standard_slant_deg + r.difference_deg)
        if r.difference_deg != 0:
            assert r.correct  # a noiseless observer always sees which is more slanted
        else:
            assert r.correct is None
        assert r.chose_comparison == ((r.response_interval == 1) == r.comparison_first)
        if r.catch:
            assert abs(r.difference_deg) == 12.0 and r.posterior_pse_deg is None
        else:
            assert r.posterior_sigma_deg is not None and r.procedure_trial is not None
    per = {}
    for r in sorted(rows, key=lambda r: r.trial_index):
        if not r.catch:
            assert r.procedure_trial == per.get(r.procedure_id, 0)
            per[r.procedure_id] = r.procedure_trial + 1
    assert per == {f"{s}.q{k}": 6 for s in ("slant30", "slant50") for k in (1, 2)}
    assert sum(r.catch for r in rows) == 4


def _deterministic(frame):
    """An observer whose answer depends on the screen alone: the more slanted, 1 on a tie."""
    from quadprobe.session.machine import Key

    if frame.phase == "text":
        return [Key("space")]
    if frame.phase == "response" and frame.slants_deg is not None:
        a, b = frame.slants_deg
        return [Key("1" if a >= b else "2")]
    return []


def _session(plan, source, writer):
    from quadprobe.session.machine import Session
    from quadprobe.session.windows import HeadlessWindow

    return Session(plan.exp, plan.probes, plan.trials, HeadlessWindow(60.0, source=source),
                   writer, participant=plan.participant, session=plan.session,
                   config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip


def test_a_resumed_session_continues_each_procedure_exactly(tmp_path) -> None:
    """Quit after 9 trials and resume: the rows are those of the same session run without a
    break (every difference the procedures chose, every estimate); a row whose difference was
    edited is refused, naming the line."""
    from quadprobe.session.machine import PAUSE_TEXT, Key
    from quadprobe.session.recording import TrialWriter
    from quadprobe.session.runner import decide_start, open_writer, plan_session

    path = small(tmp_path)
    whole = plan_session(path, participant="W1", session=1, out_dir=str(tmp_path / "a"))
    with TrialWriter(whole.csv_path, layout=SLANT_2AFC) as w:
        assert _session(whole, _deterministic, w).status == "completed"
    broken = plan_session(path, participant="W1", session=1, out_dir=str(tmp_path / "b"))
    answered = {"n": 0}

    def quitter(frame):
        if frame.phase == "response":
            answered["n"] += 1
            if answered["n"] == 10:  # the tenth trial: pause, then quit
                return [Key("escape")]
        if frame.text == PAUSE_TEXT:
            return [Key("q")]
        return _deterministic(frame)

    with TrialWriter(broken.csv_path, layout=SLANT_2AFC) as w:
        assert _session(broken, quitter, w).status == "quit"
    assert len(read_session(broken.csv_path)) == 9
    state = decide_start(broken, resume=True)
    writer, _ = open_writer(broken, state)
    with writer:
        assert _session(broken, _deterministic, writer).status == "completed"

    def content(p):
        df = pd.read_csv(p)
        return df.drop(columns=["rt_s", "stimulus_onset_s", "response_s", "timestamp_utc"])

    pd.testing.assert_frame_equal(content(whole.csv_path), content(broken.csv_path))
    # an edited difference: the replay of its procedure does not choose it
    lines = broken.csv_path.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    k = header.index("difference_deg")
    row = next(i for i, line in enumerate(lines[1:], 1)
               if line.split(",")[header.index("catch")] == "false")  # fmt: skip
    cells = lines[row].rstrip("\n").split(",")
    step = 1.5 if float(cells[k]) < 12 else -1.5
    edited = list(cells)
    edited[k] = repr(float(cells[k]) + step)
    lines[row] = ",".join(edited) + "\n"
    broken.csv_path.write_text("".join(lines[:-2]))
    code, _, err = run("simulate", str(path), "--participant", "W1", "--out-dir",
                       str(tmp_path / "b"), "--no-draw", "--resume")  # fmt: skip
    assert code != 0 and f":{row + 1}: procedure 'slant" in err, err  # slants disagree
    # the slant columns and the row's own `correct` edited to agree: the procedure's replay
    # still finds it
    c = header.index("comparison_slant_deg")
    edited[c] = repr(float(cells[c]) + step)
    d, chose = float(edited[k]), cells[header.index("chose_comparison")] == "true"
    edited[header.index("correct")] = "" if d == 0 else str(chose == (d > 0)).lower()
    lines[row] = ",".join(edited) + "\n"
    broken.csv_path.write_text("".join(lines[:-2]))
    before = broken.csv_path.read_bytes()
    code, _, err = run("simulate", str(path), "--participant", "W1", "--out-dir",
                       str(tmp_path / "b"), "--no-draw", "--resume")  # fmt: skip
    assert code != 0 and f":{row + 1}: difference_deg" in err and "chooses" in err, err
    assert broken.csv_path.read_bytes() == before


def test_the_analysis_fits_each_standard(tmp_path) -> None:
    path = small(tmp_path, ("trials_per_procedure: 6", "trials_per_procedure: 30"))
    code, _, err = run("simulate", str(path), "--participant", "F1", "--out-dir",
                       str(tmp_path / "d"), "--no-draw", "--slant-jnd-deg", "3")  # fmt: skip
    assert code == 0, err
    code, out, err = run("analyze", str(tmp_path / "d" / "sub-F1_ses-1_task-slant.csv"),
                         "--out", str(tmp_path / "an"))  # fmt: skip
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "an" / "summary.csv")
    assert list(summary["scene_id"]) == ["slant30", "slant50"]
    assert (summary["n_trials"] == 62).all()
    assert ((summary["jnd_deg"] > 0.5) & (summary["jnd_deg"] < 12)).all()
    assert (summary["jnd_se_deg"] > 0).all()
    assert (tmp_path / "an" / "psychometric_F1_slant30.png").stat().st_size > 5000
    assert "JND" in out


@pytest.mark.slow
def test_the_fitted_jnd_is_within_a_quarter_of_the_observers_in_most_runs() -> None:
    """The issue's check, at a fifth of its size: 40 simulated runs of 150 trials (one QUEST+
    procedure, the example's domain), an observer with a JND of 2.5 deg and no lapse. The
    issue's figure (within 25 % of 2.5 in at least 80 % of 200 runs) is `quadprobe bench
    --study slant`'s: 88.5 % there. At 40 runs the share's binomial standard error is 0.05, so
    the bound here is 75 %, 2.7 standard errors under 88.5 %: a procedure as precise as the
    bench's fails it about once in 220 seeds, one that fell to 70 % fails it 7 times in 10.
    The distribution and the trials the Fisher information says that precision needs are
    printed (pytest -s)."""
    spec = SimpleNamespace(min_deg=-12.0, max_deg=12.0, step_deg=1.5)
    r = pm.simulate_runs(runs=40, trials=150, jnd_deg=2.5, spec=spec, seed=2026)
    print(
        f"\nJND within 25 %: {r.within:.1%} of {len(r.fitted_jnd_deg)} runs; fitted / true "
        f"percentiles {r.percentiles()}; trials needed for 80 % within 25 % (Fisher): "
        f"{r.trials_needed} (lapse known)"
    )
    assert r.within >= 0.75
    # and not biased: the median's standard error at 40 runs is about 0.03 (the bench's spread)
    assert 0.85 < r.percentiles()["median"] < 1.15
