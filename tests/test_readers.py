"""Every reader trusts only what resume trusts (`quadprobe.session.verify`): `analyze` and
`export-bids` take the rows a resume would take, refuse the files a resume refuses, say what
they left out, and answer damaged files with one line, never a traceback."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from quadprobe.session.lock import SessionLock
from tests.cli_run import DEMO, run

ROOT = Path(__file__).resolve().parent.parent
SHAPES = ROOT / "experiments" / "shapes.yaml"


def _session(folder: Path, participant: str = "P01", exp: Path = DEMO) -> Path:
    code, _, err = run("simulate", str(exp), "--participant", participant, "--out-dir",
                       str(folder), "--no-draw", "--noise-deg", "4")  # fmt: skip
    assert code == 0, err
    (csv_path,) = folder.glob(f"sub-{participant}_*.csv")
    return csv_path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One finished demo session (14 trials), copied afresh by `session`."""
    return _session(tmp_path_factory.mktemp("recorded"))


@pytest.fixture
def session(recorded: Path, tmp_path: Path) -> Path:
    for f in recorded.parent.iterdir():
        if f.suffix in (".csv", ".json"):
            (tmp_path / f.name).write_bytes(f.read_bytes())
    return tmp_path / recorded.name


def _lines(path: Path) -> list[bytes]:
    return path.read_bytes().split(b"\n")[:-1]


def _cells(line: bytes) -> list[str]:
    return next(csv.reader(io.StringIO(line.decode("utf-8"))))


def _row(cells: list[str]) -> bytes:
    out = io.StringIO()
    csv.writer(out, lineterminator="").writerow(cells)
    return out.getvalue().encode("utf-8")


def _edit(path: Path, line: int, column: str, value: str) -> None:
    """Set one cell of a session file (`line` counted from 1, the header)."""
    lines = _lines(path)
    header = _cells(lines[0])
    cells = _cells(lines[line - 1])
    cells[header.index(column)] = value
    lines[line - 1] = _row(cells)
    path.write_bytes(b"\n".join(lines) + b"\n")


def _analyze(path: Path, out: Path) -> tuple[int, str, list[dict[str, str]]]:
    code, _, err = run("analyze", str(path), "--out", str(out))
    rows = []
    if code == 0:
        with (out / "trials.csv").open(newline="") as f:
            rows = list(csv.DictReader(f))
    assert "Traceback" not in err
    return code, err, rows


def _export(path: Path, out: Path) -> tuple[int, str]:
    code, _, err = run("export-bids", str(path), "--out", str(out))
    assert "Traceback" not in err
    return code, err


def _resume(path: Path) -> tuple[int, str]:
    code, _, err = run("simulate", str(DEMO), "--participant", "P01", "--out-dir",
                       str(path.parent), "--no-draw", "--resume")  # fmt: skip
    return code, err


# --- 1. a torn last row ---------------------------------------------------------------------


@pytest.mark.parametrize(("column", "keep"), [("response_normal_z", 5), ("practice", 2)])
def test_a_torn_last_row_is_left_out_of_the_analysis_and_said_so(
    session: Path, tmp_path: Path, column: str, keep: int
) -> None:
    """Cut inside response_normal_z the row was analysed as a trial (its error from `-0.77`);
    cut inside `practice` the whole file was refused. Now the row is left out, as a resume
    removes it, and the note says so."""
    data = session.read_bytes()
    lines = _lines(session)
    header, last = _cells(lines[0]), _cells(lines[-1])
    start = len(_row(last[: header.index(column)])) + 1  # where the cell begins
    cut = len(data) - len(lines[-1]) - 1 + start + keep
    session.write_bytes(data[:cut])
    code, err, rows = _analyze(session, tmp_path / "a")
    assert code == 0, err
    assert (
        f"{session.name}:15: " in err and "incomplete row (a write cut short) are left out" in err
    )
    assert len(rows) == 13 and {r["trial_index"] for r in rows} == {str(i) for i in range(13)}


# --- 2. rows a resume refuses -----------------------------------------------------------------


def _append(path: Path, *rows: bytes) -> None:
    with path.open("ab") as f:
        f.write(b"".join(r + b"\n" for r in rows))


def test_a_trial_recorded_twice_is_refused_by_every_reader(session: Path, tmp_path: Path) -> None:
    _append(session, _lines(session)[3])  # line 4 again, as line 16
    for code, err in (_analyze(session, tmp_path / "a")[:2], _export(session, tmp_path / "b"),
                      _resume(session)):  # fmt: skip
        assert (
            code == 2 and f"{session.name}:16: trial 2 is recorded twice (also on line 4)" in err
        ), err
    assert not (tmp_path / "b").exists() or not any((tmp_path / "b").rglob("*_beh.tsv"))


def test_another_participants_rows_are_refused(session: Path, tmp_path: Path) -> None:
    other = _session(tmp_path / "other", participant="P02")
    _append(session, *_lines(other)[1:])
    for code, err in (_analyze(session, tmp_path / "a")[:2], _export(session, tmp_path / "b")):
        assert (
            code == 2 and f"{session.name}:16: not this session's row: participant 'P02'" in err
        ), err
        assert "and 2 more" in err  # 14 rows named, 12 listed


def test_a_trial_index_outside_the_schedule_is_refused(session: Path, tmp_path: Path) -> None:
    cells = _cells(_lines(session)[-1])
    cells[_cells(_lines(session)[0]).index("trial_index")] = "201000"
    _append(session, _row(cells))
    for code, err in (_analyze(session, tmp_path / "a")[:2], _export(session, tmp_path / "b")):
        assert code == 2 and "trial_index 201000 is outside the schedule (0 to 13)" in err, err


# --- 3. every column the engine or the row determines ---------------------------------------


@pytest.mark.parametrize(
    "column",
    ["true_slant_deg", "true_tilt_deg", "true_slant_axis_deg", "true_tilt_axis_deg",
     "response_slant_deg", "response_tilt_axis_deg", "angular_error_deg"],
)  # fmt: skip
def test_an_edited_truth_or_derived_cell_is_refused(
    session: Path, tmp_path: Path, column: str
) -> None:
    """These cells were not checked: a session resumed with an edited error, and the summary
    reported it."""
    header = _cells(_lines(session)[0])
    old = float(_cells(_lines(session)[5])[header.index(column)])
    new = old + 0.5 if old < 179 else old - 0.5
    _edit(session, 6, column, repr(new))
    for code, err in (_resume(session), _analyze(session, tmp_path / "a")[:2]):
        assert code == 2 and f"{session.name}:6: probe " in err, err
        assert f"{column} {new!r} on disk" in err, err


def test_a_recomputed_row_is_taken_as_written(session: Path, tmp_path: Path) -> None:
    """The checks are exact on an untouched file: all 14 rows, no refusal, no note but none."""
    code, err, rows = _analyze(session, tmp_path / "a")
    assert code == 0 and len(rows) == 14 and session.name not in err, (
        err
    )  # notes: only the reconstruction's


def test_an_edited_shape_answer_is_refused(tmp_path: Path) -> None:
    path = _session(tmp_path / "s", exp=SHAPES)
    header = _cells(_lines(path)[0])
    row = _cells(_lines(path)[3])
    flipped = "false" if row[header.index("correct")] == "true" else "true"
    _edit(path, 4, "correct", flipped)
    code, err, _ = _analyze(path, tmp_path / "a")
    assert code == 2 and f"{path.name}:4: probe " in err and "correct" in err, err


# --- 6. a session still being written -------------------------------------------------------


def test_a_session_being_written_or_never_ended_is_read_with_a_note(
    session: Path, tmp_path: Path
) -> None:
    with SessionLock(session):
        code, err, rows = _analyze(session, tmp_path / "a")
        assert code == 0 and len(rows) == 14 and "is being written now (process " in err, err
        code, err = _export(session, tmp_path / "b")
        assert code == 0 and "is being written now" in err, err
    side = session.with_suffix(".json")
    info = json.loads(side.read_text())
    info["status"] = "running"
    side.write_text(json.dumps(info))
    code, err, _ = _analyze(session, tmp_path / "c")
    assert code == 0 and "its last start never recorded its end" in err, err


# --- 7. damaged files -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "tail", [b"P01,1,demo," + b"x" * 200_000, b"\0" * 4096], ids=["a 200 KB cell", "zero bytes"]
)
def test_a_damaged_tail_is_a_torn_row_for_every_reader(
    session: Path, tmp_path: Path, tail: bytes
) -> None:
    """`_csv.Error: field larger than field limit` was a traceback, and the repair never ran."""
    with session.open("ab") as f:
        f.write(tail)
    code, err, rows = _analyze(session, tmp_path / "a")
    assert code == 0 and len(rows) == 14 and f"{session.name}:16: " in err, err
    code, err = _export(session, tmp_path / "b")
    assert code == 0 and "torn last row" in err, err
    code, err = _resume(session)
    assert code == 0, err
    (saved,) = session.parent.glob(f"{session.name}.torn-line16-*")
    assert saved.read_bytes() == tail


def test_a_damaged_line_before_the_last_is_refused_with_its_number(
    session: Path, tmp_path: Path
) -> None:
    lines = _lines(session)
    lines.insert(5, b"P01," + b"y" * 200_000)
    session.write_bytes(b"\n".join(lines) + b"\n")
    code, err, _ = _analyze(session, tmp_path / "a")
    assert code == 2 and f"{session.name}:6: session: 'yyyyyyyyy" in err, err[:300]
    assert "... (200000 characters) is not a finite number" in err and len(err) < 400, err[:300]
    code, err = _export(session, tmp_path / "b")
    assert code == 2 and "line 6 is not a valid trial row (not a CSV row" in err, err[:300]


@pytest.mark.parametrize(
    ("sidecar", "message"),
    [("[1, 2]", "the session's sidecar is not a JSON object"),
     ('{"status": "finished", "config": 7}', 'its "config" entry is not the experiment\'s text')],
)  # fmt: skip
def test_a_broken_sidecar_is_one_line_and_no_partial_dataset(
    session: Path, tmp_path: Path, sidecar: str, message: str
) -> None:
    session.with_suffix(".json").write_text(sidecar)
    for code, err in (_analyze(session, tmp_path / "a")[:2], _export(session, tmp_path / "b")):
        assert code == 2 and message in err, err
    assert not (tmp_path / "b").exists()


def test_a_header_and_one_torn_row_keeps_the_torn_bytes_when_the_session_starts_again(
    session: Path,
) -> None:
    lines = _lines(session)
    torn = lines[1][:40]
    session.write_bytes(lines[0] + b"\n" + torn)
    session.with_suffix(".json").unlink()
    code, _, err = run("simulate", str(DEMO), "--participant", "P01", "--out-dir",
                       str(session.parent), "--no-draw")  # fmt: skip
    assert code == 0, err
    (saved,) = session.parent.glob(f"{session.name}.torn-line2-*")
    assert saved.read_bytes() == torn
    assert len(_lines(session)) == 15  # the session ran from its first trial


# --- 5. another experiment given --------------------------------------------------------------


def test_analyze_refuses_an_experiment_file_the_sessions_were_not_recorded_with(
    session: Path, tmp_path: Path
) -> None:
    """grid.yaml's needle maps were drawn over a demo session, and its missing scenes dropped."""
    code, _, err = run("analyze", str(session), "--out", str(tmp_path / "a"), "--experiment",
                       str(ROOT / "experiments" / "grid.yaml"))  # fmt: skip
    assert code == 2 and "--experiment" in err, err
    assert "but the sessions were recorded with" in err and not (tmp_path / "a").exists()
    code, _, err = run("analyze", str(session), "--out", str(tmp_path / "b"), "--experiment",
                       str(DEMO))  # fmt: skip
    assert code == 0, err


# --- 4. experiments kept apart ----------------------------------------------------------------


def test_sessions_of_different_experiments_are_not_pooled(tmp_path: Path) -> None:
    """grid.yaml and stereo.yaml both have a scene `egg` (other surfaces): pooled, one summary
    row mixed them and reconstruction.csv listed `R,egg` twice."""
    grid = _session(tmp_path / "g", participant="R", exp=ROOT / "experiments" / "grid.yaml")
    stereo = _session(tmp_path / "s", participant="R2", exp=ROOT / "experiments" / "stereo.yaml")
    code, _, err = run("analyze", str(grid), str(stereo), "--out", str(tmp_path / "a"))
    assert code == 2 and "are of 2 different experiments (grid (trial inputs " in err, err
    assert grid.name in err and stereo.name in err and not (tmp_path / "a").exists()


def test_a_session_without_its_sidecar_joins_its_experiments_others(
    session: Path, tmp_path: Path
) -> None:
    """Without a sidecar a session is known by its configuration's sha256 alone; with another
    session of the same sha256 that has one, it is the same study, not another experiment."""
    other = _session(tmp_path / "other", participant="P02")
    other.with_suffix(".json").unlink()
    code, _, err = run("analyze", str(session), str(other), "--out", str(tmp_path / "a"))
    assert code == 0 and "different experiments" not in err, err
    assert f"{other.name}: no sidecar" in err
