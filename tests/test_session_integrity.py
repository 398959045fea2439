"""Session data under every mishap: a changed experiment, a second writer, a torn or damaged
file, a failed start, a signal, a full disk. One test (or more) per class of failure."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadprobe.ids import PARTICIPANT_PATTERN, SAFE_ID
from quadprobe.session.lock import SessionBusyError, SessionLock, lock_path_of
from quadprobe.session.recording import (
    RecordingError,
    TrialWriter,
    read_on_disk,
    read_session,
    session_csv_path,
)
from quadprobe.session.records import COLUMNS
from tests.cli_run import run
from tests.session_schema import assert_valid_session

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "experiments" / "demo.yaml"
DESIGN = "design: {repetitions: 2, order: random, practice_trials: 2, break_every: 40}"


def experiment(tmp_path: Path, *, repetitions: int = 2, edit: tuple[str, str] | None = None,
               name: str = "exp.yaml", newline: str = "\n") -> Path:  # fmt: skip
    text = DEMO.read_text().replace(
        DESIGN,
        f"design: {{repetitions: {repetitions}, order: random, practice_trials: 2, break_every: 40}}",
    )
    if edit is not None:
        assert edit[0] in text
        text = text.replace(*edit)
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def simulate(exp: Path, out: Path, *extra: str, participant: str = "P01") -> tuple[int, str, str]:
    return run(
        "simulate",
        str(exp),
        "--participant",
        participant,
        "--out-dir",
        str(out),
        "--no-draw",
        *extra,
    )


def csv_of(out: Path, participant: str = "P01") -> Path:
    return session_csv_path(out, "demo", participant, 1)


def cut_to(path: Path, rows: int) -> None:
    """Keep the header and the first `rows` rows (an interrupted session)."""
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[: rows + 1]))


def interrupted_session(tmp_path: Path, rows: int = 5, **kw) -> tuple[Path, Path]:
    exp = experiment(tmp_path, **kw)
    out = tmp_path / "data"
    code, _, err = simulate(exp, out)
    assert code == 0, err
    cut_to(csv_of(out), rows)
    return exp, csv_of(out)


# --- 1. resume identity -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "listed"),
    [
        ("seed: 20261213", "seed: 1", "seed: 20261213 -> 1"),
        ("semi_axes_px: [240, 180, 150]", "semi_axes_px: [240, 180, 151]",
         "scene egg: surfaces[0].semi_axes_px: [240.0, 180.0, 150.0] -> [240.0, 180.0, 151.0]"),
        ("refresh_hz: 60", "refresh_hz: 75", "display.refresh_hz: 60.0 -> 75.0"),
        ("{id: A, scene: egg, normal: {slant_deg: 30,", "{id: A, scene: egg, normal: {slant_deg: 31,",
         "probe A: normal.slant_deg: 30.0 -> 31.0"),
        ("gauge: {radius_px: 30}", "gauge: {radius_px: 40}", "trial.gauge.radius_px: 30.0 -> 40.0"),
    ],
)  # fmt: skip
def test_a_changed_experiment_is_not_resumed(
    tmp_path: Path, old: str, new: str, listed: str
) -> None:
    exp, csv_path = interrupted_session(tmp_path)
    before = csv_path.read_bytes(), csv_path.with_suffix(".json").read_bytes()
    exp.write_text(exp.read_text().replace(old, new))
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 2, err
    assert listed in err, err
    assert "start a new --session" in err and "Traceback" not in err
    assert (csv_path.read_bytes(), csv_path.with_suffix(".json").read_bytes()) == before


def test_comments_and_layout_may_change_and_the_session_keeps_its_configuration(
    tmp_path: Path,
) -> None:
    exp, csv_path = interrupted_session(tmp_path)
    sha = json.loads(csv_path.with_suffix(".json").read_text())["config_sha256"]
    text = exp.read_text().replace("# The bundled demo", "# Edited comment; the bundled demo")
    exp.write_text(text.replace("seed: 20261213", "seed:    20261213   # same seed"))
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 0, err
    assert "only in comments or layout" in err
    rows = read_session(csv_path)
    assert len(rows) == 14 and {r.config_sha256 for r in rows} == {sha}
    side = json.loads(csv_path.with_suffix(".json").read_text())
    assert side["config_sha256"] == sha
    assert hashlib.sha256(side["config"].encode()).hexdigest() == sha
    assert side["starts"][-1]["config_file_sha256"] == hashlib.sha256(exp.read_bytes()).hexdigest()


def _edit_row(csv_path: Path, line: int, column: str, value: str) -> None:
    lines = csv_path.read_text().splitlines(keepends=True)
    cells = lines[line - 1].rstrip("\n").split(",")
    cells[COLUMNS.index(column)] = value
    lines[line - 1] = ",".join(cells) + "\n"
    csv_path.write_text("".join(lines))


@pytest.mark.parametrize(
    ("line", "column", "value", "message"),
    [
        (3, "participant", "P02", "P01_ses-1_task-demo.csv:3: not this session's row: participant 'P02'"),
        (4, "config_sha256", "cd" * 32, ":4: not this session's row: config_sha256"),
        (2, "experiment", "other", ":2: not this session's row: experiment 'other'"),
        (5, "session", "2", ":5: not this session's row: session 2"),
        (6, "trial_index", "999", ":6: trial_index 999 is outside the schedule (0 to 13)"),
        (6, "trial_index", "1", ":6: trial 1 is recorded twice (also on line 3)"),
        (4, "true_point_z_px", "2000.0", ":4: probe"),
    ],
)  # fmt: skip
def test_rows_that_do_not_belong_are_refused_by_line(tmp_path: Path, line: int, column: str, value: str,
                                                     message: str) -> None:  # fmt: skip
    exp, csv_path = interrupted_session(tmp_path)
    _edit_row(csv_path, line, column, value)
    before = csv_path.read_bytes()
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 2 and message in err, err
    assert csv_path.read_bytes() == before


def test_a_row_from_another_schedule_is_refused(tmp_path: Path) -> None:
    """Rows recorded under another seed, written into this file, are named by line."""
    exp, csv_path = interrupted_session(tmp_path)
    other_exp = experiment(tmp_path, edit=("seed: 20261213", "seed: 5"), name="seed5.yaml")
    simulate(other_exp, tmp_path / "seed5")
    foreign = read_on_disk(csv_of(tmp_path / "seed5"))
    # take the seed-5 rows with this file's hash: only the schedule check can tell them apart
    sha = read_session(csv_path)[0].config_sha256
    lines = csv_of(tmp_path / "seed5").read_text().splitlines(keepends=True)[1:]
    csv_path.write_text(csv_path.read_text().splitlines(keepends=True)[0]
                        + "".join(ln.replace(foreign.records[0][1].config_sha256, sha) for ln in lines))  # fmt: skip
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 2 and "in this session's schedule" in err, err


def test_without_a_sidecar_only_the_same_file_resumes(tmp_path: Path) -> None:
    exp, csv_path = interrupted_session(tmp_path)
    csv_path.with_suffix(".json").unlink()
    exp.write_text(exp.read_text() + "# one more comment\n")
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 2 and "without the sidecar" in err, err
    exp.write_text(exp.read_text().replace("# one more comment\n", ""))
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 0 and "was missing" in err, err
    assert len(read_session(csv_path)) == 14


def test_a_damaged_sidecar_is_refused_not_replaced(tmp_path: Path) -> None:
    exp, csv_path = interrupted_session(tmp_path)
    side = csv_path.with_suffix(".json")
    side.write_text('{"starts": [')
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 2 and "cannot be read" in err and "move it aside" in err, err
    assert side.read_text() == '{"starts": ['


# --- 2. provenance ------------------------------------------------------------------------


def test_a_crlf_file_is_kept_byte_for_byte_and_every_start_is_appended(tmp_path: Path) -> None:
    exp, csv_path = interrupted_session(tmp_path, newline="\r\n")
    side_path = csv_path.with_suffix(".json")
    side = json.loads(side_path.read_text())
    side["starts"][-1]["status"] = "running"  # as a killed process leaves it
    side_path.write_text(json.dumps(side))
    assert simulate(exp, tmp_path / "data", "--resume")[0] == 0
    side = json.loads(side_path.read_text())
    assert "\r\n" in side["config"] and side["config"].encode() == exp.read_bytes()
    assert hashlib.sha256(side["config"].encode()).hexdigest() == side["config_sha256"]
    first, second = side["starts"]
    assert first["kind"] == "start" and first["status"] == "killed"
    assert second["kind"] == "resume" and second["previous_end"] == "killed"
    assert second["status"] == "completed" and second["trials_on_disk_at_start"] == 5
    for entry in side["starts"]:
        assert {"started_utc", "quadprobe", "host", "pid", "config_file_sha256"} <= set(entry)


# --- 3. unambiguous file names ------------------------------------------------------------


def test_the_old_colliding_pair_gets_two_names(tmp_path: Path) -> None:
    assert session_csv_path(tmp_path, "a_b", "c", 1) != session_csv_path(tmp_path, "a", "bc", 1)
    with pytest.raises(RecordingError, match="participant id"):
        session_csv_path(tmp_path, "a", "b_c", 1)


experiments = st.from_regex(SAFE_ID, fullmatch=True)
participants = st.from_regex(PARTICIPANT_PATTERN, fullmatch=True)


@settings(max_examples=300, deadline=None)
@given(a=st.tuples(experiments, participants, st.integers(1, 10**6)),
       b=st.tuples(experiments, participants, st.integers(1, 10**6)))  # fmt: skip
def test_file_names_are_one_to_one(a: tuple[str, str, int], b: tuple[str, str, int]) -> None:
    root = Path("/data")
    same_name = session_csv_path(root, a[0], a[1], a[2]) == session_csv_path(root, b[0], b[1], b[2])
    assert same_name == (a == b)


# --- 4. one writer per session ------------------------------------------------------------


def test_a_second_lock_is_refused_with_the_holder_and_a_dead_holder_never_blocks(
    tmp_path: Path,
) -> None:
    csv_path = tmp_path / "s.csv"
    with SessionLock(csv_path), pytest.raises(SessionBusyError, match=rf"process {os.getpid()} "):
        SessionLock(csv_path).acquire()
    assert not lock_path_of(csv_path).exists()  # released and removed
    # a lock file left by a killed process: present, but nobody holds it
    proc = subprocess.Popen([sys.executable, "-c", "import sys, time; from pathlib import Path;"
                             "from quadprobe.session.lock import SessionLock;"
                             "SessionLock(Path(sys.argv[1])).acquire(); print('held', flush=True); time.sleep(60)",
                             str(csv_path)], stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    with pytest.raises(SessionBusyError, match=rf"process {proc.pid} "):
        SessionLock(csv_path).acquire()
    proc.kill()
    proc.communicate()
    assert lock_path_of(csv_path).exists()
    with SessionLock(csv_path):
        pass


def _spawn_simulate(exp: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "quadprobe", "simulate", str(exp), "--participant", "P01", "--out-dir", str(out),
           "--no-draw", *extra]  # fmt: skip
    return subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip


def _wait_for_rows(
    csv_path: Path, n: int, proc: subprocess.Popen[str], seconds: float = 120
) -> None:
    deadline = time.time() + seconds
    while time.time() < deadline and proc.poll() is None:
        if csv_path.exists() and csv_path.read_bytes().count(b"\n") > n:
            return
        time.sleep(0.02)
    raise AssertionError(f"{csv_path} did not reach {n} rows")


def test_a_second_process_for_a_running_session_exits_2_at_once(tmp_path: Path) -> None:
    exp = experiment(tmp_path, repetitions=300)
    out = tmp_path / "data"
    proc = _spawn_simulate(exp, out)
    try:
        _wait_for_rows(csv_of(out), 20, proc)
        for args in ((), ("--resume",)):
            code, stdout, err = simulate(exp, out, *args)
            assert code == 2 and f"in use by process {proc.pid} " in err, err
            assert stdout == ""  # refused before any session work (a session reports on stdout)
    finally:
        proc.kill()
        proc.communicate()
    code, _, err = simulate(exp, out, "--resume")  # the killed holder's lock does not block
    assert code == 0, err
    rows = read_session(csv_of(out))
    assert len(rows) == len({r.trial_index for r in rows}) == 1802


# --- 5. nothing cut silently --------------------------------------------------------------


def test_a_complete_last_row_without_its_newline_is_kept(tmp_path: Path) -> None:
    exp, csv_path = interrupted_session(tmp_path)
    csv_path.write_bytes(csv_path.read_bytes()[:-1])
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 0 and "added the missing newline after line 6" in err, err
    rows = read_session(csv_path)
    assert len(rows) == 14 and [r.trial_index for r in rows][:5] == [0, 1, 2, 3, 4]
    assert not list(csv_path.parent.glob("*.torn-*"))


def test_a_torn_row_is_removed_saved_and_reported(tmp_path: Path) -> None:
    exp, csv_path = interrupted_session(tmp_path, rows=6)
    data = csv_path.read_bytes()
    cut = data[: len(data) - 25]  # the last row loses its end (the timestamp and more)
    csv_path.write_bytes(cut)
    torn = cut[cut.rfind(b"\n") + 1 :]
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 0, err
    assert f"removed {len(torn)} byte(s) of an incomplete row at line 7" in err
    (saved,) = csv_path.parent.glob("*.torn-*")
    assert saved.read_bytes() == torn
    side = json.loads(csv_path.with_suffix(".json").read_text())
    assert side["starts"][-1]["repair"] == {"removed_bytes": len(torn), "line": 7,
                                            "saved_to": saved.name, "newline_added": False}  # fmt: skip
    rows = read_session(csv_path)
    assert len(rows) == 14 and len({r.trial_index for r in rows}) == 14
    assert_valid_session(csv_path)


def test_a_damaged_row_before_the_last_is_refused_not_removed(tmp_path: Path) -> None:
    exp, csv_path = interrupted_session(tmp_path)
    lines = csv_path.read_bytes().splitlines(keepends=True)
    lines[3] = lines[3][:40] + b"\n"
    csv_path.write_bytes(b"".join(lines))
    before = csv_path.read_bytes()
    code, _, err = simulate(exp, tmp_path / "data", "--resume")
    assert code == 2 and "line 4 is not a valid trial row" in err, err
    assert csv_path.read_bytes() == before and not list(csv_path.parent.glob("*.torn-*"))


# --- 6. a failed start leaves no trap -----------------------------------------------------


@pytest.mark.parametrize(
    "args", [("--slant-gain", "0"), ("--noise-deg", "-1"), ("--slant-gain", "nan")]
)
def test_bad_observer_parameters_write_nothing(tmp_path: Path, args: tuple[str, str]) -> None:
    out = tmp_path / "data"
    code, _, err = simulate(DEMO, out, *args)
    assert code == 2 and "Traceback" not in err, err
    assert not csv_of(out).exists() and not csv_of(out).with_suffix(".json").exists()
    assert simulate(DEMO, out)[0] == 0  # the retry is not refused


def test_a_window_that_cannot_open_writes_nothing(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "data"
    proc = subprocess.run([sys.executable, "-m", "quadprobe", "run", str(DEMO), "--participant", "P01",
                           "--out-dir", str(out), "--windowed"], cwd=ROOT,
                          env={**env, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "cannot open the session window" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("content", [b"", b"participant,session,exp", None])
def test_a_file_without_trials_counts_as_no_data(tmp_path: Path, content: bytes | None) -> None:
    out = tmp_path / "data"
    path = csv_of(out)
    out.mkdir()
    path.write_bytes((",".join(COLUMNS) + "\n").encode() if content is None else content)
    code, _, err = simulate(DEMO, out)
    assert code == 0 and "holds no trials" in err, err
    assert len(read_session(path)) == 14


# --- 7. every way a session ends is recorded ----------------------------------------------


@pytest.mark.parametrize(
    ("sig", "name", "code"), [(signal.SIGTERM, "SIGTERM", 130), (signal.SIGINT, "Ctrl-C", 130)]
)
def test_a_signal_ends_the_session_as_interrupted_with_an_exact_count(tmp_path: Path, sig: int, name: str,
                                                                       code: int) -> None:  # fmt: skip
    exp = experiment(tmp_path, repetitions=300)
    out = tmp_path / "data"
    proc = _spawn_simulate(exp, out)
    _wait_for_rows(csv_of(out), 30, proc)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    n = len(read_session(csv_of(out)))
    assert (
        f"session interrupted ({name})" in stderr and f"{n} of 1802 trial(s) are safe in" in stderr
    ), stderr
    assert "Traceback" not in stderr
    side = json.loads(csv_of(out).with_suffix(".json").read_text())
    assert side["status"] == "interrupted" and side["trials_on_disk"] == n
    assert (
        side["starts"][-1]["message"] == name and side["starts"][-1]["trials_on_disk_at_end"] == n
    )


def _plan_and_state(tmp_path: Path):
    from quadprobe.session.runner import decide_start, plan_session

    plan = plan_session(DEMO, participant="P01", session=1, out_dir=str(tmp_path / "data"))
    return plan, decide_start(plan, resume=False)


def describe_error(plan) -> dict[str, object]:
    return {"window": "test"}


def test_a_closed_window_is_recorded_as_interrupted(tmp_path: Path) -> None:
    from quadprobe.session.machine import Key
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.runner import run_session
    from quadprobe.session.windows import HeadlessWindow

    plan, state = _plan_and_state(tmp_path)
    truths = truths_of(plan.probes)
    driver = ObserverDriver(SimulatedObserver(), truths)
    gauges = {"n": 0}

    def source(frame):
        if frame.phase == "gauge" and driver._target is None:
            gauges["n"] += 1
            if gauges["n"] == 4:
                return [Key("close")]
        return driver(frame)

    outcome = run_session(
        plan, state, lambda p: HeadlessWindow(60.0, source=source), describe_error, notify=print
    )
    assert outcome.status == "interrupted" and outcome.message == "window closed"
    assert outcome.on_disk == 3 and outcome.exit_code == 0
    assert "3 of 14 trial(s) are safe" in outcome.summary()
    side = json.loads(plan.sidecar_path.read_text())
    assert side["status"] == "interrupted" and side["starts"][-1]["message"] == "window closed"


def test_an_internal_failure_is_recorded_with_its_message(tmp_path: Path) -> None:
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.runner import run_session
    from quadprobe.session.windows import HeadlessWindow

    plan, state = _plan_and_state(tmp_path)
    truths = truths_of(plan.probes)

    class Failing(HeadlessWindow):
        def prepare(self, scene_id: str) -> None:
            if len(read_session(plan.csv_path)) == 4:
                raise RuntimeError("the renderer lost its context")

    window = Failing(60.0, source=ObserverDriver(SimulatedObserver(), truths))
    outcome = run_session(plan, state, lambda p: window, describe_error, notify=print)
    assert outcome.status == "failed" and outcome.exit_code == 1
    assert "RuntimeError: the renderer lost its context" in outcome.message
    assert outcome.on_disk == 4 and "4 of 14 trial(s) are safe" in outcome.summary()
    assert json.loads(plan.sidecar_path.read_text())["status"] == "failed"


def test_a_full_disk_stops_with_one_line_and_whole_rows(tmp_path: Path) -> None:
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.runner import open_writer, run_session
    from quadprobe.session.windows import HeadlessWindow

    plan, state = _plan_and_state(tmp_path)
    truths = truths_of(plan.probes)
    writes = {"n": 0}

    def write(fd: int, data: bytes) -> None:
        writes["n"] += 1
        if (
            writes["n"] == 6
        ):  # five rows fit (the header came before); half the sixth reaches the disk
            os.write(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        os.write(fd, data)

    def writer_factory(plan, state):
        writer, fixed = open_writer(plan, state)
        writer._write_bytes = write
        return writer, fixed

    window = HeadlessWindow(60.0, source=ObserverDriver(SimulatedObserver(), truths))
    outcome = run_session(
        plan, state, lambda p: window, describe_error, notify=print, writer_factory=writer_factory
    )
    assert outcome.status == "disk_full" and outcome.exit_code == 2
    assert outcome.on_disk == 5 and "5 of 14 trial(s) are safe" in outcome.summary()
    assert "the disk is full (No space left on device)" in outcome.summary()
    assert read_on_disk(plan.csv_path).tail == b""  # the half row was cut back
    assert json.loads(plan.sidecar_path.read_text())["status"] == "disk_full"


def test_a_file_size_limit_ends_a_real_process_with_one_line(tmp_path: Path) -> None:
    """The operating system refuses the bytes (RLIMIT_FSIZE: EFBIG, as a full disk refuses)."""
    exp = experiment(tmp_path, repetitions=50)
    out = tmp_path / "data"
    limit = 40_000

    def limit_file_size() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "quadprobe", "simulate", str(exp), "--participant", "P01",
                           "--out-dir", str(out), "--no-draw"], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1"},
                          preexec_fn=limit_file_size, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "the disk is full (File too large)" in proc.stderr
    on_disk = read_on_disk(csv_of(out))
    n = len(on_disk.records)
    assert on_disk.tail == b"" and 0 < n < 302 and csv_of(out).stat().st_size <= limit
    assert f"{n} of 302 trial(s) are safe in" in proc.stderr
    assert json.loads(csv_of(out).with_suffix(".json").read_text())["status"] == "disk_full"
    code, _, err = simulate(exp, out, "--resume")  # room again: the session continues
    assert code == 0, err
    assert len(read_session(csv_of(out))) == 302


def test_writer_refuses_to_replace_a_file_with_trials(tmp_path: Path) -> None:
    _exp, csv_path = interrupted_session(tmp_path)
    before = csv_path.read_bytes()
    with pytest.raises(RecordingError, match="already exists"):
        TrialWriter(csv_path)
    assert csv_path.read_bytes() == before
