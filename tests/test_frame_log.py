"""The frame log of a frame-sequential session: a recorded trial always has its frames (a kill
between them cannot part them), a full disk at its creation is `disk_full` and no trap for the
next start, its starts are numbered on from the log itself, and a simulation without drawing
logs the eye of every refresh."""

from __future__ import annotations

import csv
import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from quadprobe.session.recording import frame_log_path, read_session
from tests.cli_run import DEMO, run, with_stereo

ROOT = Path(__file__).resolve().parent.parent
CSV = "sub-S1_ses-1_task-demo.csv"


def _experiment(tmp_path: Path) -> Path:
    path = tmp_path / "fs.yaml"
    path.write_text(with_stereo(DEMO.read_text(), "{mode: frame_sequential, first: right}"))
    return path


def _simulate(exp: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    return run("simulate", str(exp), "--participant", "S1", "--out-dir", str(out), "--no-draw",
               *extra)  # fmt: skip


def _frames(csv_path: Path) -> list[dict[str, str]]:
    with frame_log_path(csv_path).open() as f:
        return list(csv.DictReader(f, delimiter="\t"))


#: A simulation killed (SIGKILL) as soon as the Nth row is durable, before anything else runs.
_KILLED_AFTER_ROW = """
import os, signal, sys
from quadprobe.cli import main
from quadprobe.session.recording import TrialWriter
n, calls, append = int(sys.argv[1]), [], TrialWriter.append
def killed_after(self, row):
    append(self, row)
    calls.append(row)
    if len(calls) == n:
        os.kill(os.getpid(), signal.SIGKILL)
TrialWriter.append = killed_after
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("after", [1, 5])
def test_a_kill_right_after_a_row_leaves_the_trial_with_its_frames(tmp_path, after) -> None:
    exp, out = _experiment(tmp_path), tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-c", _KILLED_AFTER_ROW, str(after), "simulate", str(exp),
         "--participant", "S1", "--out-dir", str(out), "--no-draw"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
        timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == -9, done.stderr
    rows = read_session(out / CSV)
    assert len(rows) == after
    logged = {int(f["trial_index"]) for f in _frames(out / CSV) if f["trial_index"]}
    assert {r.trial_index for r in rows} <= logged  # every recorded trial has its frames
    # the resume runs the rest; every trial then has frames, the last start's being its own
    code, _, err = _simulate(exp, out, "--resume")
    assert code == 0, err
    assert "no frames" not in err
    rows = read_session(out / CSV)
    frames = _frames(out / CSV)
    for r in rows:
        mine = [f for f in frames if f["trial_index"] == str(r.trial_index)]
        last = max(int(f["start"]) for f in mine)
        onset = min(float(f["flip_s"]) for f in mine
                    if f["start"] == str(last) and f["phase"] == "stimulus")  # fmt: skip
        assert onset == r.stimulus_onset_s, r.trial_index


def test_a_full_disk_at_the_logs_creation_is_disk_full_and_no_trap(tmp_path, monkeypatch) -> None:
    import quadprobe.session.recording as recording

    exp, out = _experiment(tmp_path), tmp_path / "out"
    write_all = recording._write_all

    def full_for_the_log(fd: int, data: bytes) -> None:
        if data.startswith(b"start\tframe"):
            os.write(fd, data[:7])  # a header cut short by the full disk
            raise OSError(errno.ENOSPC, "No space left on device")
        write_all(fd, data)

    monkeypatch.setattr(recording, "_write_all", full_for_the_log)
    code, _, err = _simulate(exp, out)
    assert code == 2 and "No space left on device" in err, err
    side = json.loads((out / CSV).with_suffix(".json").read_text())
    assert side["status"] == "disk_full"
    assert not frame_log_path(out / CSV).exists()  # no half header left to refuse later
    monkeypatch.undo()
    code, _, err = _simulate(exp, out, "--resume")
    assert code == 0, err
    assert len(read_session(out / CSV)) == 14


def test_a_header_cut_short_is_written_again(tmp_path) -> None:
    exp, out = _experiment(tmp_path), tmp_path / "out"
    out.mkdir()
    frame_log_path(out / CSV).write_bytes(b"start\tfr")  # left by an older version's full disk
    code, _, err = _simulate(exp, out)
    assert code == 0, err
    frames = _frames(out / CSV)
    assert frames and {f["start"] for f in frames} == {"1"}


def test_a_resume_without_the_sidecar_numbers_its_start_on_from_the_log(tmp_path) -> None:
    exp, out = _experiment(tmp_path), tmp_path / "out"
    code, _, err = _simulate(exp, out)
    assert code == 0, err
    lines = (out / CSV).read_bytes().splitlines(keepends=True)
    (out / CSV).write_bytes(b"".join(lines[:8]))  # seven trials kept
    (out / CSV).with_suffix(".json").unlink()
    before = len(_frames(out / CSV))
    code, _, err = _simulate(exp, out, "--resume")
    assert code == 0, err
    assert {f["start"] for f in _frames(out / CSV)[before:]} == {"2"}


def test_a_simulation_without_drawing_logs_the_eye_of_every_refresh(tmp_path) -> None:
    exp, out = _experiment(tmp_path), tmp_path / "out"
    code, _, err = _simulate(exp, out)
    assert code == 0, err
    frames = _frames(out / CSV)
    assert frames
    for f in frames:
        assert f["eye"] == ("right" if int(f["refresh"]) % 2 == 0 else "left"), f


def test_recorded_trials_without_frames_are_said_on_resume(tmp_path) -> None:
    exp, out = _experiment(tmp_path), tmp_path / "out"
    code, _, err = _simulate(exp, out)
    assert code == 0, err
    lines = (out / CSV).read_bytes().splitlines(keepends=True)
    (out / CSV).write_bytes(b"".join(lines[:8]))
    log = frame_log_path(out / CSV)
    kept = [x for x in log.read_text().splitlines(keepends=True) if x.split("\t")[3] != "3"]
    log.write_text("".join(kept))  # trial 3's frames lost (as an older version could lose them)
    code, _, err = _simulate(exp, out, "--resume")
    assert code == 0, err
    assert "frame log has no frames of recorded trial(s) 3" in err, err
    entry = json.loads((out / CSV).with_suffix(".json").read_text())["starts"][-1]
    assert entry["frame_log_missing_trials"] == [3]
