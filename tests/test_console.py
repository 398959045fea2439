"""What an experimenter sees on the console and in the checkout: a session's progress and
dropped frames as it runs, a missing display named, the demo's outputs kept out of git."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.cli_run import DEMO, run


def _simulate(out: Path, *extra: str) -> tuple[int, str]:
    code, _, err = run("simulate", str(DEMO), "--participant", "P01", "--out-dir", str(out),
                       "--no-draw", *extra)  # fmt: skip
    return code, err


# --- small things an experimenter sees (issue 29, item 18) ------------------------------------


def test_a_missing_display_is_named_not_none(tmp_path: Path) -> None:
    """`Cannot connect to "None"` was all a wrong or missing DISPLAY gave."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent
    for display, said in ((None, "DISPLAY is not set"), (":77", "(DISPLAY is ':77')")):
        env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
        if display is not None:
            env["DISPLAY"] = display
        proc = subprocess.run(
            [sys.executable, "-m", "quadprobe", "run", str(DEMO), "--participant", "P01",
             "--windowed", "--out-dir", str(tmp_path / "data")],
            env={**env, "PYTHONPATH": str(root)}, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert proc.returncode == 2 and said in proc.stderr, proc.stderr
        assert '"None"' not in proc.stderr
        data = tmp_path / "data"  # the session's folder may be made (its lock), but holds nothing
        assert not data.exists() or not any(data.iterdir())


def test_the_demos_task_outputs_and_a_built_wheel_are_ignored_by_git() -> None:
    import shutil
    import subprocess

    root = Path(__file__).resolve().parent.parent
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    names = ["demo-shapes/report.md", "demo-pairs/x.csv", "demo-slant/a.png",
             "quadprobe-0.1.0-py3-none-any.whl"]  # fmt: skip
    proc = subprocess.run(["git", "-C", str(root), "check-ignore", *names],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.stdout.split() == names, proc.stdout


# --- item 17: what the console says while a session runs ------------------------------------


def test_simulate_reports_its_progress_and_each_blocks_dropped_frames(tmp_path: Path) -> None:
    """`simulate` was silent for minutes (2 min 12 s for motion.yaml)."""
    code, err = _simulate(tmp_path / "data")
    assert code == 0, err
    lines = err.splitlines()
    assert lines[0].startswith("trials 1/14 (7 %), ")
    assert any(ln.endswith("; practice done, 0 dropped in it") for ln in lines), err
    assert "trials 14/14 (100 %)" in err and "block 1 done, 0 dropped in it" in err, err


def test_the_console_report_is_paced_and_warns_of_a_trial_that_drops_frames() -> None:
    from types import SimpleNamespace

    from quadprobe.session.runner import REPORT_EVERY_S, ConsoleReport
    from quadprobe.session.schedule import Trial

    trials = [Trial(i, 1 + i // 50, False, "p", "egg", 0, False) for i in range(100)]
    said: list[str] = []
    now = [0.0]
    report = ConsoleReport(trials, 0, said.append, clock=lambda: now[0])
    for i in range(100):
        now[0] = i * 1.0  # a trial a second
        report(SimpleNamespace(trial_index=i, block=1 + i // 50, frames_dropped=5 if i == 7 else 0))
    assert REPORT_EVERY_S == 10.0
    progress = [s for s in said if s.startswith("trials ")]
    # the first trial, then every 10 s, and each block's end (trials 50 and 100), which the
    # next report counts from
    done = [int(s.split()[1].split("/")[0]) for s in progress]
    assert done == [1, 11, 21, 31, 41, 50, 60, 70, 80, 90, 100], done
    assert said[said.index(progress[0]) + 1] == (
        "warning: trial 7 dropped 5 frames (later than 1.5 refresh intervals); the row records it"
    )
    # 79 trials to go at 20 s for the 21 so far
    assert progress[2] == "trials 21/100 (21 %), 20 s, about 75 s left; 5 frame(s) dropped"
    assert progress[5].endswith("; block 1 done, 5 dropped in it")
    assert progress[-1] == (
        "trials 100/100 (100 %), 99 s, about 0 s left; 5 frame(s) dropped; block 2 done, "
        "0 dropped in it"
    )


@pytest.mark.gl
def test_preview_names_only_the_gauge_images_it_writes(tmp_path: Path) -> None:
    """A slant_2afc preview printed a `..._gauges.png` line for each of its 34 scenes, and
    wrote none (its scenes have no probes)."""
    root = Path(__file__).resolve().parent.parent
    text = (root / "experiments" / "slant.yaml").read_text()
    old = "min_deg: -12, max_deg: 12, step_deg: 1.5"
    assert old in text
    path = tmp_path / "slant.yaml"  # 2 standards and 4 comparisons each: 10 scenes
    path.write_text(text.replace(old, "min_deg: -6, max_deg: 6, step_deg: 3"))
    code, _, err = run("preview", str(path), "--out", str(tmp_path / "p"))
    assert code == 0, err
    assert "_gauges.png" not in err and not list((tmp_path / "p").glob("*_gauges.png"))
    assert err.splitlines()[-1].startswith("preview 10/10 ")
    code, _, err = run("preview", str(DEMO), "--out", str(tmp_path / "d"))
    assert code == 0, err
    named = sorted(ln.split(": ")[-1].split(" ")[0] for ln in err.splitlines() if "_gauges" in ln)
    assert named == ["egg_gauges.png", "saddle_gauges.png"]
    assert all((tmp_path / "d" / n).is_file() for n in named)


def test_the_session_clock_is_said_for_run_and_simulate(tmp_path: Path) -> None:
    """`stimulus_onset_s` was documented as the session clock, but counts from the machine's
    start in `run` and from the session's in `simulate`."""
    import json

    from quadprobe.session.recording import read_session

    root = Path(__file__).resolve().parent.parent
    schema = json.loads((root / "data_schema" / "trial.schema.json").read_text())
    for column in ("stimulus_onset_s", "response_s"):
        said = schema["properties"][column]["description"]
        assert (
            "in `run` the computer's monotonic clock" in said and "in `simulate` a virtual" in said
        )
    code, err = _simulate(tmp_path / "data")
    assert code == 0, err
    (csv_path,) = (tmp_path / "data").glob("*.csv")
    rows = read_session(csv_path)
    assert 0 < rows[0].stimulus_onset_s < 60  # the virtual clock: seconds into the session
